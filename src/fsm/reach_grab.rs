//! REACHGRAB: G first looks at the target apple to confirm it is there (detection near the node);
//! if it is not, the node turns green and the machine goes to CONTINUE. If it is, G approaches by
//! open-loop visual servoing (move to a pre-grasp pose, then re-detect and halve the distance,
//! repeatedly, along the approach line) and closes the gripper on it.

use bevy::prelude::*;
use glam::{DAffine3, DVec3};

use super::simple_scan::record_grasp_position;
use super::{HarvestState, Harvester, PREGRASP_STANDOFF_M, arm, go, on_enter_record};
use crate::app::SimSystems;
use crate::graph::NodeKind;
use crate::motion::MoveStatus;
use crate::motion::grasp::reachable_pregrasp;
use crate::motion::scan::look_pose;
use crate::robot::{Gripper, GripperCommand};
use crate::scene::ArmRole;
use crate::sensing::capture;

pub(super) fn plugin(app: &mut App) {
    on_enter_record(app, HarvestState::ReachGrab);
    app.init_resource::<Reach>()
        .add_systems(OnEnter(HarvestState::ReachGrab), |mut r: ResMut<Reach>| *r = Reach::Look)
        .add_systems(FixedUpdate, reach.in_set(SimSystems::Decide).run_if(in_state(HarvestState::ReachGrab)));
}

/// Servoing stops halving once the TCP is this close to the apple's estimated centre, metres.
const FINAL_APPROACH_M: f64 = 0.035;

#[derive(Resource, Debug, Default, Clone, Copy, PartialEq)]
enum Reach {
    /// Turn the camera towards the apple.
    #[default]
    Look,
    /// Confirm it by detection; if there, move to the pre-grasp pose.
    Confirm,
    /// Re-detect and step closer, until close enough.
    Servo { estimate: DVec3, radius: f64 },
    /// Straight in to the estimated centre.
    Final,
    /// The gripper was told to close.
    Closing,
}

fn reach(world: &mut World) {
    let status = arm(world, ArmRole::Grasp).status().clone();
    if status == MoveStatus::Moving {
        return;
    }
    let harvester = world.resource::<Harvester>();
    let target = harvester.target.expect("PLAN chose a target");
    let expected = harvester.graph.node(target).clone();
    let expected_radius = match expected.kind {
        NodeKind::Apple { radius, .. } => radius,
        NodeKind::Position { .. } => return give_up(world, target),
    };
    match *world.resource::<Reach>() {
        Reach::Look => {
            let mut g = arm(world, ArmRole::Grasp);
            let camera = g.world_from_camera.translation;
            let pose = look_pose(camera, expected.position - camera);
            let goal = g.camera.solve_nearest(&(g.world_from_base.inverse() * pose), &g.q);
            if let Ok(q) = goal {
                let _ = g.move_joints(&q);
            }
            *world.resource_mut::<Reach>() = Reach::Confirm;
        }
        Reach::Confirm => {
            let Some((center, radius)) = detect_near(world, expected.position, expected_radius) else {
                return give_up(world, target);
            };
            let mut g = arm(world, ArmRole::Grasp);
            let (kin, base, q) = (g.tcp.clone(), g.world_from_base, g.q.clone());
            let Some((pregrasp, _)) = reachable_pregrasp(&kin, &base, center, radius, PREGRASP_STANDOFF_M, &q) else {
                return give_up(world, target);
            };
            if g.move_tcp_to(pregrasp).is_err() && g.move_joints_to_tcp(pregrasp).is_err() {
                return give_up(world, target);
            }
            *world.resource_mut::<Reach>() = Reach::Servo { estimate: center, radius };
        }
        Reach::Servo { estimate, radius } => {
            if matches!(status, MoveStatus::Failed(_)) {
                return give_up(world, target);
            }
            // Open-loop visual servoing: re-detect from here, then step closer along the line.
            let (estimate, radius) = detect_near(world, estimate, radius).unwrap_or((estimate, radius));
            let mut g = arm(world, ArmRole::Grasp);
            let tcp = g.world_from_tcp;
            let left = tcp.translation.distance(estimate);
            let (next, phase) = if left > FINAL_APPROACH_M {
                (tcp.translation.lerp(estimate, 0.5), Reach::Servo { estimate, radius })
            } else {
                (estimate, Reach::Final)
            };
            if g.move_tcp_to(DAffine3 { translation: next, ..tcp }).is_err() {
                return give_up(world, target);
            }
            *world.resource_mut::<Reach>() = phase;
        }
        Reach::Final => {
            if matches!(status, MoveStatus::Failed(_)) {
                return give_up(world, target);
            }
            world.write_message(GripperCommand { role: ArmRole::Grasp, close: true });
            *world.resource_mut::<Reach>() = Reach::Closing;
        }
        Reach::Closing => {
            let holding = {
                let mut q = world.query::<&Gripper>();
                q.iter(world).any(|g| g.holding.is_some())
            };
            if holding {
                go(world, HarvestState::Drop);
            } else {
                give_up(world, target);
            }
        }
    }
}

/// G's camera frame from here: adds G's position to the graph and returns the detection near
/// `expected` (updating the apple's node), if any.
fn detect_near(world: &mut World, expected: DVec3, radius: f64) -> Option<(DVec3, f64)> {
    let shot = capture(world, ArmRole::Grasp, None);
    let g = arm(world, ArmRole::Grasp);
    let (tcp, q) = (g.world_from_tcp.translation, g.q.clone());
    let found = shot
        .detections
        .iter()
        .filter(|d| d.center.distance(expected) < 1.5 * radius.max(d.radius) + 0.02)
        .min_by(|a, b| a.center.distance(expected).total_cmp(&b.center.distance(expected)))
        .map(|d| (d.center, d.radius));
    let mut harvester = world.resource_mut::<Harvester>();
    let here = record_grasp_position(&mut harvester, tcp, q);
    if let Some((center, r)) = found {
        harvester.graph.grasp_sees_apple(here, center, r);
    }
    found
}

/// The apple is not where expected (or cannot be reached): its node turns green.
fn give_up(world: &mut World, target: petgraph::graph::NodeIndex) {
    world.resource_mut::<Harvester>().graph.apple_gone(target);
    go(world, HarvestState::Continue);
}
