//! TOAPPLE: G travels the planned path's connectivity edges, each exactly as its evidence says,
//! to the parent node of the target apple (the position it saw the apple from).

use bevy::prelude::*;

use super::moves::{Drive, GraspMoves, drive, queue_path};
use super::{HarvestState, Harvester, go, on_enter_record};
use crate::graph::{NodeKind, NodeOutcome};
use crate::sim::{Event, Graph};

pub(super) fn plugin(app: &mut App) {
    on_enter_record(app, HarvestState::ToApple);
    app.add_systems(OnEnter(HarvestState::ToApple), start.after(super::EntryRecorded))
        .add_systems(FixedUpdate, follow_path.in_set(super::StateSystems).run_if(in_state(HarvestState::ToApple)));
}

fn start(world: &mut World) {
    let path = world.resource::<Harvester>().path.clone().expect("PLAN found a path");
    // The last node is the apple; the one before it is its parent, where REACHGRAB starts.
    queue_path(world, &path.nodes[..path.nodes.len() - 1]);
}

fn follow_path(world: &mut World) {
    let path = world.resource::<Harvester>().path.clone().expect("PLAN found a path");
    match drive(world) {
        Drive::Busy => {}
        Drive::Done => {
            let parent = path.parent();
            let joints = match &world.resource::<Graph>().node(parent).kind {
                NodeKind::Position { joints: Some(q) } => q.clone(),
                _ => unreachable!("travel arcs leave position nodes G stood at"),
            };
            world.resource_mut::<GraspMoves>().at_node(joints);
            world.resource_mut::<Harvester>().grasp_node = Some(parent);
            go(world, HarvestState::ReachGrab);
        }
        Drive::Failed(e) => {
            // A recorded edge that cannot be replayed: G stops where it is and gives the apple up.
            let target = path.target();
            let outcome = NodeOutcome::Unreachable { reason: format!("the way to it failed: {e}") };
            world.resource_mut::<Graph>().finish_apple(target, outcome.clone());
            super::log(world, Event::Outcome { node: target.index(), outcome });
            go(world, HarvestState::Continue);
        }
    }
}
