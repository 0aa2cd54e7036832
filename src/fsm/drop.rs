//! DROP: G backs out with the apple exactly the way it came in, to the parent node; then to the
//! bin along the graph. The first trip to the bin is a new motion: G first goes back along the
//! graph to the node it started its scan from (outside the canopy: leave it the way you came in),
//! and the move from there is recorded as a travelled edge, so that every later trip, and the way
//! back into the canopy, replays it. There G lets the apple go; the picked apple's node turns
//! green.

use bevy::prelude::*;
use glam::DVec3;

use super::moves::{Drive, GraspMoves, Target, drive, queue_path};
use super::{HarvestState, Harvester, arm, go, log, on_enter_record};
use crate::graph::{NodeOutcome, Provenance};
use crate::motion::scan::look_pose;
use crate::robot::GripperCommand;
use crate::scene::ArmRole;
use crate::sim::{CurrentScene, Event, GraspActivity, Graph};

pub(super) fn plugin(app: &mut App) {
    on_enter_record(app, HarvestState::Drop);
    app.init_resource::<DropPhase>()
        .add_systems(OnEnter(HarvestState::Drop), |mut p: ResMut<DropPhase>, mut moves: ResMut<GraspMoves>| {
            moves.retreat();
            *p = DropPhase::BackOut;
        })
        .add_systems(FixedUpdate, drop_apple.in_set(super::StateSystems).run_if(in_state(HarvestState::Drop)));
}

#[derive(Resource, Debug, Default, Clone, PartialEq)]
enum DropPhase {
    #[default]
    BackOut,
    /// First trip: going back along the graph to the node the scan started from.
    ToExit,
    /// On the way to the bin; `first_from` is the node the first trip started at.
    ToBin { first_from: Option<(petgraph::graph::NodeIndex, Vec<f64>)> },
    Release,
}

fn drop_apple(world: &mut World) {
    match drive(world) {
        Drive::Busy => return,
        Drive::Failed(_) => {
            // Let go where G is: the apple falls, and the audit files it.
            *world.resource_mut::<DropPhase>() = DropPhase::Release;
        }
        Drive::Done => {}
    }
    match world.resource::<DropPhase>().clone() {
        DropPhase::BackOut => {
            let harvester = world.resource::<Harvester>();
            let (node, bin) = (harvester.grasp_node.expect("G backed out to its node"), harvester.bin_node);
            let path = bin.and_then(|bin| world.resource::<Graph>().plan_to(node, bin));
            match path {
                Some(path) => {
                    queue_path(world, &path.nodes);
                    *world.resource_mut::<DropPhase>() = DropPhase::ToBin { first_from: None };
                }
                None => {
                    // The first position node is where G's scan began, in the open.
                    let graph = world.resource::<Graph>();
                    let exit = graph.nodes().find(|(_, n)| matches!(n.kind, crate::graph::NodeKind::Position { joints: Some(_) })).map(|(i, _)| i);
                    if let Some(way_out) = exit.filter(|e| *e != node).and_then(|e| graph.plan_to(node, e)) {
                        queue_path(world, &way_out.nodes);
                        world.resource_mut::<Harvester>().grasp_node = exit;
                        *world.resource_mut::<DropPhase>() = DropPhase::ToExit;
                    } else {
                        to_bin_first(world, node);
                    }
                }
            }
        }
        DropPhase::ToExit => {
            let node = world.resource::<Harvester>().grasp_node.expect("G reached the way out");
            to_bin_first(world, node);
        }
        DropPhase::ToBin { first_from } => {
            let (tcp, q) = {
                let g = arm(world, ArmRole::Grasp);
                (g.world_from_tcp.translation, g.q.clone())
            };
            if let Some((from, from_joints)) = first_from {
                let mut graph = world.resource_mut::<Graph>();
                let bin = graph.add_position(tcp, Some(q.clone()));
                graph.connect_positions(from, bin, Provenance::Travelled { joints: vec![from_joints, q.clone()] });
                log(world, Event::Node { node: bin.index(), kind: "bin", position: tcp.to_array() });
                log(world, Event::Edge { a: from.index(), b: bin.index(), kind: "connectivity", provenance: "travelled".into() });
                world.resource_mut::<Harvester>().bin_node = Some(bin);
            }
            let mut harvester = world.resource_mut::<Harvester>();
            harvester.grasp_node = harvester.bin_node;
            world.resource_mut::<GraspMoves>().at_node(q);
            *world.resource_mut::<DropPhase>() = DropPhase::Release;
        }
        DropPhase::Release => {
            world.write_message(GripperCommand { role: ArmRole::Grasp, close: false });
            *world.resource_mut::<GraspActivity>() = GraspActivity::Drop;
            if let Some(target) = world.resource_mut::<Harvester>().target.take() {
                log(world, Event::Release { node: target.index() });
                world.resource_mut::<Graph>().finish_apple(target, NodeOutcome::Released);
                log(world, Event::Outcome { node: target.index(), outcome: NodeOutcome::Released });
            }
            go(world, HarvestState::Continue);
        }
    }
}

/// The first trip's move from `node` to over the bin, whose start is remembered so that the move
/// is recorded as a travelled edge when it ends.
fn to_bin_first(world: &mut World, node: petgraph::graph::NodeIndex) {
    let home = world.resource::<crate::world::platform::Platform>().bin(&world.resource::<CurrentScene>().0.spec.bin).home;
    let g = arm(world, ArmRole::Grasp);
    let over_bin = look_pose(home, DVec3::NEG_Z);
    let base_from_world = g.world_from_base.inverse();
    // Pointing down if G can; any orientation will do to drop an apple.
    let goal = g.tcp.solve_nearest(&(base_from_world * over_bin), &g.q).or_else(|_| {
        let level = glam::DAffine3 { translation: home, ..g.world_from_tcp };
        g.tcp.solve_nearest(&(base_from_world * level), &g.q)
    });
    let from = g.q.clone();
    if let Ok(q) = goal {
        world.resource_mut::<GraspMoves>().push(Target::Joints(q), GraspActivity::Drop);
    }
    *world.resource_mut::<DropPhase>() = DropPhase::ToBin { first_from: Some((node, from)) };
}
