//! TOAPPLE: G moves along the planned path's position nodes until it reaches the parent node of
//! the target apple (the position it saw the apple from).

use bevy::prelude::*;
use glam::DAffine3;

use super::{HarvestState, Harvester, arm, go, on_enter_record};
use crate::app::SimSystems;
use crate::graph::NodeKind;
use crate::motion::MoveStatus;
use crate::scene::ArmRole;

pub(super) fn plugin(app: &mut App) {
    on_enter_record(app, HarvestState::ToApple);
    app.init_resource::<Progress>()
        .add_systems(OnEnter(HarvestState::ToApple), |mut p: ResMut<Progress>| *p = Progress { next: 1, moving: false })
        .add_systems(FixedUpdate, follow_path.in_set(SimSystems::Decide).run_if(in_state(HarvestState::ToApple)));
}

/// The index in the path of the node G goes to next.
#[derive(Resource, Debug, Default)]
struct Progress {
    next: usize,
    moving: bool,
}

fn follow_path(world: &mut World) {
    let status = arm(world, ArmRole::Grasp).status().clone();
    if status == MoveStatus::Moving {
        return;
    }
    let harvester = world.resource::<Harvester>();
    let path = harvester.path.clone().expect("PLAN found a path");
    let target = harvester.target.expect("PLAN chose a target");
    let progress = world.resource::<Progress>();
    let (next, was_moving) = (progress.next, progress.moving);
    if was_moving {
        if let MoveStatus::Failed(_) = status {
            // G cannot get there: give the apple up like one that is not where expected.
            world.resource_mut::<Harvester>().graph.apple_gone(target);
            go(world, HarvestState::Continue);
            return;
        }
        world.resource_mut::<Harvester>().grasp_node = Some(path.nodes[next - 1]);
    }
    // The last node is the apple; the one before it is its parent, where REACHGRAB starts.
    if next + 1 >= path.nodes.len() {
        go(world, HarvestState::ReachGrab);
        return;
    }
    let node = world.resource::<Harvester>().graph.node(path.nodes[next]).clone();
    let mut g = arm(world, ArmRole::Grasp);
    let started = match node.kind {
        NodeKind::Position { joints: Some(q) } => g.move_joints(&q),
        _ => {
            let pose = DAffine3 { translation: node.position, ..g.world_from_tcp };
            g.move_joints_to_tcp(pose)
        }
    };
    let mut progress = world.resource_mut::<Progress>();
    progress.next += 1;
    progress.moving = started.is_ok();
    if started.is_err() {
        world.resource_mut::<Harvester>().graph.apple_gone(target);
        go(world, HarvestState::Continue);
    }
}
