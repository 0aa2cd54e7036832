//! INITIALIZE: G's start position becomes the first green node; both arms' scans are planned
//! (with `--strategy oracle`, no scan: the oracle's first pass plans to every apple instead).
//! A row's DRIVE begins each later stop the same way.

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
    begin_at_stop(world);
}

/// G's position becomes a green node and the stop's work begins: the scans (or the oracle's
/// pass). At a row's later stops G looks first, from where the drive left it, so that its
/// first scan move is checked against that frame as every later one is against the last.
pub(super) fn begin_at_stop(world: &mut World) {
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
    if world.resource::<crate::world::platform::Platform>().stop > 0 {
        plan.grasp_looked(super::look::look(world, ArmRole::Grasp));
    }
    // S looks before it moves: its first scan move is then checked against this frame.
    plan.search_looked(super::look::search_looks(world));
    world.insert_resource(plan);
    go(world, HarvestState::SimpleScan);
}
