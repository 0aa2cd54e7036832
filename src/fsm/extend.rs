//! EXTEND: hands the blue apples to the search arm (HPIRC, the paper's Algorithm 1). HPIRC lands
//! with its own issue; until then, and always under `--strategy grasp-only`, EXTEND ends the run
//! with the blue apples left.

use bevy::prelude::*;

use super::{HarvestState, Harvester, conclude, on_enter_record};
use crate::app::SimSystems;
use crate::graph::AppleNode;
use crate::metrics::Outcome;

pub(super) fn plugin(app: &mut App) {
    on_enter_record(app, HarvestState::Extend);
    app.add_systems(FixedUpdate, extend.in_set(SimSystems::Decide).run_if(in_state(HarvestState::Extend)));
}

fn extend(world: &mut World) {
    let blue = world.resource::<Harvester>().graph.apples(AppleNode::Blue).len();
    let outcome = if blue > 0 { Outcome::BlueApplesLeft } else { Outcome::Harvested };
    conclude(world, outcome);
}
