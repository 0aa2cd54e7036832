//! INITIALIZE: G's start position becomes the first green node; both arms' scans are planned
//! (with `--strategy oracle`, no scan: the oracle's first pass plans to every apple instead).

use bevy::prelude::*;

use super::simple_scan::ScanPlan;
use super::{HarvestState, Harvester, arm, go, on_enter_record};
use crate::sim::{Graph, SimSettings, Strategy};
use crate::scene::ArmRole;

pub(super) fn plugin(app: &mut App) {
    on_enter_record(app, HarvestState::Initialize);
    app.add_systems(FixedUpdate, initialize.in_set(super::StateSystems).run_if(in_state(HarvestState::Initialize)));
}

fn initialize(world: &mut World) {
    let (tcp, q) = {
        let g = arm(world, ArmRole::Grasp);
        (g.world_from_tcp.translation, g.q.clone())
    };
    let start = world.resource_mut::<Graph>().add_position(tcp, Some(q));
    world.resource_mut::<Harvester>().grasp_node = Some(start);
    if world.resource::<SimSettings>().strategy == Strategy::Oracle {
        // The oracle needs no scan: it knows the apples and plans on the true colliders.
        let now = world.resource::<crate::sim::SimClock>().tick;
        world.resource_mut::<Harvester>().scan_done_tick = Some(now);
        super::oracle::pass(world);
        return go(world, HarvestState::Continue);
    }
    let mut plan = ScanPlan::for_scene(world);
    // S looks before it moves: its first scan move is then checked against this frame.
    plan.search_looked(super::look::search_looks(world));
    world.insert_resource(plan);
    go(world, HarvestState::SimpleScan);
}
