//! G's moves, queued and run one after another, each filed under the activity it belongs to;
//! and the trail of moves since G left its node, so that it can go back exactly the way it came.

use std::collections::VecDeque;

use bevy::prelude::*;
use glam::DAffine3;
use petgraph::graph::NodeIndex;

use super::{arm, log};
use crate::graph::{EdgeKind, HarvestGraph, NodeKind, Provenance};
use crate::motion::{MoveError, MoveStatus};
use crate::scene::ArmRole;
use crate::sim::{Event, GraspActivity, Graph};

/// One move of G: to joint positions (a joint-space move, as scan and travelled edges were
/// made), or of the TCP in a straight line to a world pose.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Target {
    Joints(Vec<f64>),
    Tcp(DAffine3),
}

#[derive(Clone, Debug, PartialEq)]
pub(super) struct PlannedMove {
    pub target: Target,
    pub activity: GraspActivity,
}

/// The moves still to make, and the way back to the node G last stood at.
#[derive(Resource, Debug, Default)]
pub(super) struct GraspMoves {
    queue: VecDeque<PlannedMove>,
    /// A move was started and has not been seen to end yet.
    started: bool,
    /// For each move made since the node, the move that undoes it (latest last).
    trail: Vec<PlannedMove>,
    /// The node's joints, where the way back ends.
    node_joints: Vec<f64>,
}

/// Where the queue stands.
#[derive(Debug, PartialEq)]
pub(super) enum Drive {
    /// A move is under way.
    Busy,
    /// Every queued move is done.
    Done,
    /// A move failed; the rest of the queue was dropped.
    Failed(MoveError),
}

impl GraspMoves {
    pub(super) fn push(&mut self, target: Target, activity: GraspActivity) {
        self.queue.push_back(PlannedMove { target, activity });
    }

    /// G stands at a node with these joints: the trail starts afresh.
    pub(super) fn at_node(&mut self, joints: Vec<f64>) {
        self.trail.clear();
        self.node_joints = joints;
    }

    /// Queues the way back to the node: every move since, undone in reverse order, then the
    /// node's joints exactly.
    pub(super) fn retreat(&mut self) {
        self.queue.clear();
        while let Some(back) = self.trail.pop() {
            self.queue.push_back(back);
        }
        let activity = self.queue.back().map_or(GraspActivity::Reach, |m| m.activity);
        self.queue.push_back(PlannedMove { target: Target::Joints(self.node_joints.clone()), activity });
    }
}

/// Queues G's moves along the arc `from` → `to` of the graph, exactly as its evidence says.
pub(super) fn queue_arc(graph: &HarvestGraph, moves: &mut GraspMoves, from: NodeIndex, to: NodeIndex) {
    let Some(edge) = graph.edge(from, to) else { return };
    match &edge.kind {
        EdgeKind::Connectivity(Provenance::Scan) => {
            if let NodeKind::Position { joints: Some(q) } = &graph.node(to).kind {
                moves.push(Target::Joints(q.clone()), GraspActivity::Scan);
            }
        }
        EdgeKind::Connectivity(Provenance::Travelled { joints }) => {
            for q in joints.iter().skip(1) {
                moves.push(Target::Joints(q.clone()), GraspActivity::Travelled);
            }
        }
        EdgeKind::Connectivity(Provenance::Certified { corridor }) => {
            moves.push(Target::Tcp(corridor.pose(corridor.end)), GraspActivity::Certified);
        }
        // Approaches are REACHGRAB's, which re-certifies them first.
        EdgeKind::Visibility { .. } => {}
    }
}

/// Runs G's queue: starts the next move once the last one is over.
pub(super) fn drive(world: &mut World) -> Drive {
    let status = arm(world, ArmRole::Grasp).status().clone();
    if status == MoveStatus::Moving {
        return Drive::Busy;
    }
    // The arms never move at once: G's next move waits while S moves.
    if *arm(world, ArmRole::Search).status() == MoveStatus::Moving {
        return Drive::Busy;
    }
    let mut moves = world.resource_mut::<GraspMoves>();
    if std::mem::take(&mut moves.started)
        && let MoveStatus::Failed(e) = status
    {
        moves.queue.clear();
        *world.resource_mut::<GraspActivity>() = GraspActivity::Idle;
        log(world, Event::MoveFailed { reason: e.to_string() });
        return Drive::Failed(e);
    }
    let Some(next) = moves.queue.pop_front() else {
        *world.resource_mut::<GraspActivity>() = GraspActivity::Idle;
        return Drive::Done;
    };
    let (back, started) = {
        let mut g = arm(world, ArmRole::Grasp);
        let back = match next.target {
            Target::Joints(_) => Target::Joints(g.q.clone()),
            Target::Tcp(_) => Target::Tcp(g.world_from_tcp),
        };
        let started = match &next.target {
            Target::Joints(q) => g.move_joints(q),
            Target::Tcp(pose) => g.move_tcp_to(*pose),
        };
        (back, started)
    };
    let target = match &next.target {
        Target::Joints(q) => format!("joints {q:.3?}"),
        Target::Tcp(pose) => format!("tcp {:.3?}", pose.translation.to_array()),
    };
    log(world, Event::MoveStarted { activity: next.activity, target });
    *world.resource_mut::<GraspActivity>() = next.activity;
    let mut moves = world.resource_mut::<GraspMoves>();
    match started {
        Ok(()) => {
            moves.started = true;
            moves.trail.push(PlannedMove { target: back, activity: next.activity });
            Drive::Busy
        }
        Err(e) => {
            moves.queue.clear();
            *world.resource_mut::<GraspActivity>() = GraspActivity::Idle;
            log(world, Event::MoveFailed { reason: e.to_string() });
            Drive::Failed(e)
        }
    }
}

/// Queues the arcs of a path of position nodes.
pub(super) fn queue_path(world: &mut World, nodes: &[NodeIndex]) {
    world.resource_scope(|world, graph: Mut<Graph>| {
        let mut moves = world.resource_mut::<GraspMoves>();
        for pair in nodes.windows(2) {
            queue_arc(&graph, &mut moves, pair[0], pair[1]);
        }
    });
}
