//! EXTEND: C holds no red apple to plan to, so G waits for the search arm, which runs HPIRC
//! (the paper's Algorithm 1) concurrently (`search`) on the apples not in C: the blue ones, and
//! red ones G has no certified approach to. When a path joins one to C, back to CONTINUE; when
//! none is left to try, the harvest is over. With `--strategy grasp-only` S connects nothing,
//! and EXTEND ends the run with the apples outside C left. With `--strategy oracle` the oracle
//! plans again for the apples it could not join, once per apple picked since its last pass;
//! with `--strategy map` G plans in the occupancy map whenever it took a frame or an apple was
//! picked since its last pass.

use bevy::prelude::*;

use super::{HarvestState, Harvester, conclude, go, on_enter_record};
use crate::metrics::Outcome;
use crate::sim::{Graph, SimSettings, Strategy};

pub(super) fn plugin(app: &mut App) {
    on_enter_record(app, HarvestState::Extend);
    app.add_systems(FixedUpdate, extend.in_set(super::StateSystems).run_if(in_state(HarvestState::Extend)));
}

fn extend(world: &mut World) {
    let from = world.resource::<Harvester>().grasp_node;
    let graph = world.resource::<Graph>();
    if from.is_some_and(|n| graph.plan(n).is_some()) {
        return go(world, HarvestState::Continue);
    }
    let strategy = world.resource::<SimSettings>().strategy;
    if strategy == Strategy::Oracle && super::oracle::pass_due(world) && super::oracle::pass(world) > 0 {
        return go(world, HarvestState::Continue);
    }
    if strategy == Strategy::Map && super::map::pass_due(world) && super::map::pass(world) > 0 {
        return go(world, HarvestState::Continue);
    }
    let outside = super::search::unconnected_apples(world);
    if strategy.searches() && !outside.is_empty() {
        // S is at work on them; each ends joined to C or with the outcome `hpirc_failed` (with
        // the map, `no_certified_approach` after S's looks).
        return;
    }
    let outcome = if outside.is_empty() { Outcome::Harvested } else { Outcome::ApplesOutsideC };
    conclude(world, outcome);
}
