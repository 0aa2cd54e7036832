//! REACHGRAB: G first looks at the target apple from its parent node to confirm it is there; if
//! it is not, the node turns green and the machine goes to CONTINUE. If it is, the approach is
//! certified again in this fresh image (or, where HPIRC joined the apple and G stands at its
//! pre-grasp point, too near for its own image, S's certificate stands), and G enters the
//! corridor and travels it to the pre-grasp point. Then open-loop visual servoing: re-detect,
//! halve the distance along the corridor's axis, repeat; and close the gripper on the apple.
//! With `--strategy oracle` the apple's true position stands in for every look, and the
//! oracle's approach for the certificate. A grasp that misses goes back out
//! the way it came; the node stays red and may be tried again.

use bevy::prelude::*;
use glam::DVec3;
use petgraph::graph::NodeIndex;

use super::look::{certify_approach, look, why_not};
use super::moves::{Drive, GraspMoves, Target, drive};
use super::{HarvestState, Harvester, arm, go, log, on_enter_record};
use crate::graph::{Corridor, EdgeKind, NodeKind, NodeOutcome};
use crate::robot::{Gripper, GripperCommand};
use crate::scene::ArmRole;
use crate::planning::approach::NoApproach;
use crate::sim::{Event, GraspActivity, Graph, SimSettings, Strategy};

pub(super) fn plugin(app: &mut App) {
    on_enter_record(app, HarvestState::ReachGrab);
    app.init_resource::<Reach>()
        .add_systems(OnEnter(HarvestState::ReachGrab), |mut r: ResMut<Reach>| *r = Reach::Confirm)
        .add_systems(FixedUpdate, reach.in_set(super::StateSystems).run_if(in_state(HarvestState::ReachGrab)));
}

/// Servoing stops halving once the TCP is this close to the apple's estimated centre, metres.
const FINAL_APPROACH_M: f64 = 0.035;

/// A re-detected apple may lie this far off the corridor's axis and still be grasped along it:
/// the fingers close on an apple up to this far from the TCP.
const AXIS_TOLERANCE_M: f64 = crate::robot::GRASP_TOLERANCE_M as f64;

/// Grasps tried on one apple before it is given up.
const MAX_GRASP_ATTEMPTS: u32 = 2;

#[derive(Resource, Debug, Default, Clone, PartialEq)]
enum Reach {
    /// Look from the parent node: is the apple there, and is its corridor still clear?
    #[default]
    Confirm,
    /// Along the corridor, and servoing towards the apple on its axis.
    Servo { corridor: Box<Corridor>, estimate: DVec3, radius: f64 },
    /// At the apple: close the gripper.
    Close,
    /// The gripper was told to close.
    Closing,
    /// Going back out the way G came, then CONTINUE.
    Retreat,
}

fn reach(world: &mut World) {
    let harvester = world.resource::<Harvester>();
    let target = harvester.target.expect("PLAN chose a target");
    let parent = harvester.grasp_node.expect("G stands at the target's parent node");
    let phase = world.resource::<Reach>().clone();
    let driving = drive(world);
    if driving == Drive::Busy {
        return;
    }
    if let Drive::Failed(e) = &driving
        && phase != Reach::Retreat
    {
        let why = NodeOutcome::Unreachable { reason: format!("the approach move failed: {e}") };
        world.resource_mut::<Graph>().revoke_approach(parent, target, why.clone());
        log(world, Event::NoApproach { node: target.index(), from: parent.index(), reason: format!("{why:?}") });
        return retreat(world);
    }
    match phase {
        Reach::Confirm => {
            let (expected, expected_radius) = match world.resource::<Graph>().node(target) {
                node @ crate::graph::Node { kind: NodeKind::Apple { radius, .. }, .. } => (node.position, *radius),
                _ => return finish(world, target, NodeOutcome::Gone),
            };
            // An approach certified on other evidence stands: S's image, where HPIRC joined the
            // apple and G stands at its pre-grasp point, too near for its own image; or the
            // oracle's true colliders.
            let stored = match world.resource::<Graph>().edge(parent, target).map(|e| &e.kind) {
                Some(EdgeKind::Visibility { approach: Some(c) }) if c.certificate.camera != ArmRole::Grasp.name() => Some(c.clone()),
                _ => None,
            };
            let confirmed = if oracle(world) {
                let Some((center, radius)) = super::oracle::apple_at(world, expected, expected_radius) else {
                    return finish(world, target, NodeOutcome::Gone);
                };
                let none = || NoApproach::Unreachable { at: center.to_array(), reason: "the oracle left no approach to it".into() };
                stored.ok_or_else(none).map(|c| (center, radius, c))
            } else {
                let shot = look(world, ArmRole::Grasp);
                let Some(d) = nearest(&shot.detections, expected, expected_radius).cloned() else {
                    return finish(world, target, NodeOutcome::Gone);
                };
                let seen = super::look::sighting(world.resource::<crate::sim::SimClock>().tick, &shot, &d);
                world.resource_mut::<Graph>().note_sighting(target, seen);
                certify_approach(world, &shot, &d).or_else(|e| stored.ok_or(e)).map(|c| (d.center, d.radius, c))
            };
            match confirmed {
                Err(e) => {
                    world.resource_mut::<Graph>().revoke_approach(parent, target, why_not(&e));
                    log(world, Event::NoApproach { node: target.index(), from: parent.index(), reason: e.to_string() });
                    go(world, HarvestState::Continue);
                }
                Ok((center, radius, corridor)) => {
                    world.resource_mut::<Graph>().grasp_sees_apple(parent, center, radius, Some(corridor.clone()));
                    let mut moves = world.resource_mut::<GraspMoves>();
                    moves.push(Target::Tcp(corridor.pose(corridor.start)), GraspActivity::Reach);
                    moves.push(Target::Tcp(corridor.pose(corridor.end)), GraspActivity::Certified);
                    *world.resource_mut::<Reach>() = Reach::Servo { corridor: Box::new(corridor), estimate: center, radius };
                }
            }
        }
        Reach::Servo { corridor, estimate, radius } => {
            // Open-loop visual servoing: re-detect from here, then step closer along the axis.
            let seen = if oracle(world) {
                super::oracle::apple_at(world, estimate, radius)
            } else {
                let shot = look(world, ArmRole::Grasp);
                nearest(&shot.detections, estimate, radius).map(|d| (d.center, d.radius))
            };
            let (estimate, radius) = seen.unwrap_or((estimate, radius));
            let axis = corridor.rotation.z_axis;
            let on_axis = corridor.end + axis * (estimate - corridor.end).dot(axis);
            let off_axis = on_axis.distance(estimate);
            if off_axis > AXIS_TOLERANCE_M {
                let why = NodeOutcome::NoCertifiedApproach { reason: format!("seen closer, the apple lies {off_axis:.3} m off its corridor's axis") };
                world.resource_mut::<Graph>().revoke_approach(parent, target, why.clone());
                log(world, Event::NoApproach { node: target.index(), from: parent.index(), reason: format!("{why:?}") });
                return retreat(world);
            }
            let tcp = arm(world, ArmRole::Grasp).world_from_tcp.translation;
            let left = tcp.distance(on_axis);
            let (next, phase) = if left > FINAL_APPROACH_M {
                (tcp.lerp(on_axis, 0.5), Reach::Servo { corridor: corridor.clone(), estimate, radius })
            } else {
                (on_axis, Reach::Close)
            };
            world.resource_mut::<GraspMoves>().push(Target::Tcp(corridor.pose(next)), GraspActivity::Grasp);
            *world.resource_mut::<Reach>() = phase;
        }
        Reach::Close => {
            world.write_message(GripperCommand { role: ArmRole::Grasp, close: true });
            *world.resource_mut::<GraspActivity>() = GraspActivity::Grasp;
            *world.resource_mut::<Reach>() = Reach::Closing;
        }
        Reach::Closing => {
            let holding = world.query::<&Gripper>().iter(world).find_map(|g| g.holding);
            log(world, Event::Grasp { node: target.index(), apple: holding.map(|h| h.1) });
            if holding.is_some() {
                return go(world, HarvestState::Drop);
            }
            let attempts = {
                let mut graph = world.resource_mut::<Graph>();
                let record = graph.apple_record_mut(target).expect("the target is an apple");
                record.attempts += 1;
                record.attempts
            };
            if attempts >= MAX_GRASP_ATTEMPTS {
                let outcome = NodeOutcome::GraspMissed { attempts };
                world.resource_mut::<Graph>().finish_apple(target, outcome.clone());
                log(world, Event::Outcome { node: target.index(), outcome });
            }
            retreat(world);
        }
        Reach::Retreat => {
            *world.resource_mut::<GraspActivity>() = GraspActivity::Idle;
            go(world, HarvestState::Continue);
        }
    }
}

/// Whether the oracle stands in for G's camera (`--strategy oracle`).
fn oracle(world: &World) -> bool {
    world.resource::<SimSettings>().strategy == Strategy::Oracle
}

/// The detection nearest where the apple is expected, if near enough to be it.
fn nearest(detections: &[crate::sensing::detect::Detection], expected: DVec3, radius: f64) -> Option<&crate::sensing::detect::Detection> {
    detections
        .iter()
        .filter(|d| d.center.distance(expected) < 1.5 * radius.max(d.radius) + 0.02)
        .min_by(|a, b| a.center.distance(expected).total_cmp(&b.center.distance(expected)))
}

/// Back out the way G came, to the parent node.
fn retreat(world: &mut World) {
    world.resource_mut::<GraspMoves>().retreat();
    *world.resource_mut::<Reach>() = Reach::Retreat;
}

/// The apple is done with; the machine goes on.
fn finish(world: &mut World, target: NodeIndex, outcome: NodeOutcome) {
    world.resource_mut::<Graph>().finish_apple(target, outcome.clone());
    log(world, Event::Outcome { node: target.index(), outcome });
    go(world, HarvestState::Continue);
}
