//! The harvest graph of the paper's Section II-B: apple nodes (red: seen by G; blue: seen only by
//! S) and position nodes (green: where G's end effector has been or can go), joined by
//! connectivity edges (between positions G traversed) and visibility edges (from a position to an
//! apple G saw from there), weighted by Euclidean distance. G moves only within C, the connected
//! sub-graph holding its current node. Pure: no Bevy; depends on nothing of ours.

use std::collections::BTreeSet;

use glam::{DAffine3, DMat3, DVec3};
use petgraph::algo::astar;
use petgraph::graph::{DiGraph, NodeIndex};
use petgraph::visit::{Bfs, EdgeFiltered, EdgeRef};
use serde::{Deserialize, Serialize};

/// Colour of an apple node.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum AppleNode {
    /// Seen by G: a clear path to it is known.
    Red,
    /// Seen only by S: not connected to C.
    Blue,
}

/// What a node is.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum NodeKind {
    Apple { colour: AppleNode, radius: f64, observations: u32 },
    /// A green node: a position G's end effector was in (with the joints that put it there), or a
    /// former apple position.
    Position { joints: Option<Vec<f64>> },
}

/// What became of an apple node, as the planner knows it (never from the ground truth).
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum NodeOutcome {
    /// G carried it over the bin and let it go.
    Released,
    /// G looked where it should be and did not find it.
    Gone,
    /// No IK solution reaches it along its approach.
    Unreachable { reason: String },
    /// No image showed a clear corridor to it (or the last one no longer did).
    NoCertifiedApproach { reason: String },
    /// The gripper closed on nothing this many times.
    GraspMissed { attempts: u32 },
    /// HPIRC found no path to it from C within its budget (views grown in, iterations spent,
    /// and how far the search got).
    HpircFailed { views: usize, iterations: usize, stage: HpircStage, reason: String },
}

/// How far HPIRC got with an apple it gave up on, each stage past the one before: where the
/// search for it stopped short.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HpircStage {
    /// No pose S drew was one it reaches and may move to.
    #[default]
    NoPose,
    /// S looked from poses it reached, and no look showed the apple with nothing in front of it.
    NotSeen,
    /// Looks showed the apple, but with fewer than m of C's nodes beside it.
    FewNodes,
    /// Views were accepted, and none showed an approach to the apple free: τb had no root.
    NoGoal,
    /// Both trees grew, and they did not connect within the budget.
    NotConnected,
    /// They connected, and G cannot follow the path with the arm behind the hand.
    NotFollowed,
}

impl HpircStage {
    pub const ALL: [HpircStage; 6] = [HpircStage::NoPose, HpircStage::NotSeen, HpircStage::FewNodes, HpircStage::NoGoal, HpircStage::NotConnected, HpircStage::NotFollowed];

    /// Where the search stopped, in words.
    pub fn describe(self) -> &'static str {
        match self {
            HpircStage::NoPose => "no pose S drew was one it reaches and may move to",
            HpircStage::NotSeen => "no look of S's showed the apple with nothing in front of it",
            HpircStage::FewNodes => "S's looks showed the apple, but with too few of C's nodes",
            HpircStage::NoGoal => "no view of S's showed an approach to the apple free",
            HpircStage::NotConnected => "the trees did not connect",
            HpircStage::NotFollowed => "G cannot follow the paths found",
        }
    }
}

impl std::fmt::Display for NodeOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            NodeOutcome::Released => f.write_str("released over the bin"),
            NodeOutcome::Gone => f.write_str("gone: G looked where it was and did not find it"),
            NodeOutcome::Unreachable { reason } => write!(f, "unreachable: {reason}"),
            NodeOutcome::NoCertifiedApproach { reason } => write!(f, "no certified approach: {reason}"),
            NodeOutcome::GraspMissed { attempts } => write!(f, "the gripper closed on nothing {attempts} times"),
            NodeOutcome::HpircFailed { views, iterations, reason, .. } => write!(f, "HPIRC found no path in {views} views, {iterations} iterations: {reason}"),
        }
    }
}

/// The apple side of a node's history: kept when the node turns green, for the reports.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct AppleRecord {
    /// G saw it (it was red at some time).
    pub ever_red: bool,
    /// S found it before G did (it was blue at some time).
    pub ever_blue: bool,
    /// A certified approach to it was known at some time (it was in C, if G's node was).
    pub certified: bool,
    /// Grasps tried.
    pub attempts: u32,
    /// Set once the apple is done with: no longer a target.
    pub outcome: Option<NodeOutcome>,
    /// Why G has no usable approach to it (`Unreachable` or `NoCertifiedApproach`), while it
    /// has none.
    pub blocked: Option<NodeOutcome>,
    /// The first frame that showed it, and the latest.
    pub first_seen: Option<Sighting>,
    pub last_seen: Option<Sighting>,
    /// How many frames of G's and of S's camera showed it.
    pub frames_grasp: u32,
    pub frames_search: u32,
}

/// One frame that showed an apple: whose camera, which frame and when, from where, and where
/// that frame alone put the apple.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Sighting {
    /// `grasp` or `search`.
    pub camera: String,
    pub frame: u64,
    pub tick: u64,
    /// The camera's position, world metres.
    pub from: DVec3,
    /// This frame's estimate of the apple's centre.
    pub center: DVec3,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Node {
    /// Location in the world: an apple's centre, or G's TCP.
    pub position: DVec3,
    pub kind: NodeKind,
    /// For nodes that are or were apples.
    pub apple: Option<AppleRecord>,
}

/// Whose image certified a corridor, from where and when.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Certificate {
    /// `grasp` or `search`.
    pub camera: String,
    /// The camera's frame number.
    pub frame: u64,
    /// The fixed tick the image was taken at.
    pub tick: u64,
    /// The camera pose (world from optical frame).
    pub world_from_camera: DAffine3,
    /// Frames of G's that also showed parts of the corridor free, where this image did not
    /// (`hpirc-g-frames`: the grasp into the apple).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub also_grasp_frames: Vec<u64>,
}

/// A straight TCP segment, the hand at one orientation or turning on the way (slerped with the
/// TCP's progress, as a straight TCP move turns it), or a turn of the hand in place, whose
/// corridor passed the free-space check in one image, with the joints at its ends.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Corridor {
    /// The hand's rotation: all along, or at the end of a turn.
    pub rotation: DMat3,
    /// For a turn (in place where `start` = `end`, else on the way): the rotation at `start`.
    pub turn_from: Option<DMat3>,
    pub start: DVec3,
    pub end: DVec3,
    pub start_joints: Vec<f64>,
    pub end_joints: Vec<f64>,
    pub certificate: Certificate,
}

impl Corridor {
    pub fn pose(&self, at: DVec3) -> DAffine3 {
        DAffine3::from_mat3_translation(self.rotation, at)
    }

    fn reversed(&self) -> Self {
        let (rotation, turn_from) = match self.turn_from {
            Some(from) => (from, Some(self.rotation)),
            None => (self.rotation, None),
        };
        Self { rotation, turn_from, start: self.end, end: self.start, start_joints: self.end_joints.clone(), end_joints: self.start_joints.clone(), ..self.clone() }
    }
}

/// Why G may travel a connectivity edge: the evidence for the claim, and how to travel it.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "provenance", rename_all = "snake_case")]
pub enum Provenance {
    /// A move of the predetermined scan: a joint move between the two nodes' joints.
    Scan,
    /// A motion G made, replayed as it was: joint moves through these joint states, in order.
    Travelled { joints: Vec<Vec<f64>> },
    /// A straight TCP move whose corridor an image showed free.
    Certified { corridor: Corridor },
}

impl Provenance {
    pub fn name(&self) -> &'static str {
        match self {
            Provenance::Scan => "scan",
            Provenance::Travelled { .. } => "travelled",
            Provenance::Certified { .. } => "certified",
        }
    }

    /// The same evidence for travelling the other way.
    fn reversed(&self) -> Self {
        match self {
            Provenance::Scan => Provenance::Scan,
            Provenance::Travelled { joints } => Provenance::Travelled { joints: joints.iter().rev().cloned().collect() },
            Provenance::Certified { corridor } => Provenance::Certified { corridor: corridor.reversed() },
        }
    }
}

/// The two kinds of edge, as in the paper's Fig. 2.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum EdgeKind {
    /// Between positions G can travel between (drawn green), with the evidence.
    Connectivity(Provenance),
    /// From G's position to an apple it saw from there (drawn red); usable for travel only with
    /// an approach corridor certified in the image that saw it.
    Visibility { approach: Option<Corridor> },
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Edge {
    pub kind: EdgeKind,
    /// Euclidean distance between the nodes, metres.
    pub weight: f64,
}

impl Edge {
    pub fn is_connectivity(&self) -> bool {
        matches!(self.kind, EdgeKind::Connectivity(_))
    }
}

/// A path found by [`HarvestGraph::plan`]: the nodes from G's node to the goal, and its length.
#[derive(Clone, Debug, PartialEq)]
pub struct Path {
    pub nodes: Vec<NodeIndex>,
    pub cost: f64,
}

impl Path {
    pub fn target(&self) -> NodeIndex {
        *self.nodes.last().expect("a path has nodes")
    }

    /// The position node the target apple was seen from (the last one before it).
    pub fn parent(&self) -> NodeIndex {
        self.nodes[self.nodes.len().saturating_sub(2)]
    }
}

/// The graph. Each undirected edge is stored as two arcs, each carrying the evidence for its own
/// direction, so that paths can be kept from passing *through* apple nodes (an apple is a goal,
/// not a way-point).
#[derive(Clone, Debug, Default)]
pub struct HarvestGraph {
    graph: DiGraph<Node, Edge>,
}

impl HarvestGraph {
    /// The memory the graph holds for planning, bytes: petgraph's node and edge slots (each
    /// weight with its adjacency links) and what their evidence owns on the heap (joint states,
    /// certificates, travelled joint paths). The report's text (outcome reasons, sightings'
    /// camera names) is left out: it is bookkeeping, not the planner's representation.
    pub fn bytes(&self) -> usize {
        use std::mem::size_of;
        let joints = |q: &[f64]| size_of_val(q);
        let corridor = |c: &Corridor| joints(&c.start_joints) + joints(&c.end_joints) + c.certificate.camera.len() + size_of_val(c.certificate.also_grasp_frames.as_slice());
        let node_slot = size_of::<Node>() + 2 * size_of::<petgraph::graph::EdgeIndex>();
        let edge_slot = size_of::<Edge>() + 2 * (size_of::<petgraph::graph::EdgeIndex>() + size_of::<NodeIndex>());
        let nodes: usize = self.graph.node_weights().map(|n| node_slot + if let NodeKind::Position { joints: Some(q) } = &n.kind { joints(q) } else { 0 }).sum();
        let edges: usize = self
            .graph
            .edge_weights()
            .map(|e| {
                edge_slot
                    + match &e.kind {
                        EdgeKind::Connectivity(Provenance::Scan) | EdgeKind::Visibility { approach: None } => 0,
                        EdgeKind::Connectivity(Provenance::Travelled { joints: path }) => path.iter().map(|q| size_of::<Vec<f64>>() + joints(q)).sum(),
                        EdgeKind::Connectivity(Provenance::Certified { corridor: c }) | EdgeKind::Visibility { approach: Some(c) } => corridor(c),
                    }
            })
            .sum();
        nodes + edges
    }

    pub fn node(&self, n: NodeIndex) -> &Node {
        &self.graph[n]
    }

    pub fn nodes(&self) -> impl Iterator<Item = (NodeIndex, &Node)> {
        self.graph.node_indices().map(|n| (n, &self.graph[n]))
    }

    /// Each undirected edge once: (a, b, edge) with a < b, the edge as travelled from a to b.
    pub fn edges(&self) -> impl Iterator<Item = (NodeIndex, NodeIndex, &Edge)> + '_ {
        self.graph.edge_references().filter(|e| e.source() < e.target()).map(|e| (e.source(), e.target(), e.weight()))
    }

    /// The arc from `a` to `b`, with the evidence for travelling it that way.
    pub fn edge(&self, a: NodeIndex, b: NodeIndex) -> Option<&Edge> {
        self.graph.find_edge(a, b).map(|e| &self.graph[e])
    }

    pub fn node_count(&self) -> usize {
        self.graph.node_count()
    }

    /// Adds or replaces the edge between `a` and `b`; `kind` is the evidence from `a` to `b`.
    fn set_edge(&mut self, a: NodeIndex, b: NodeIndex, kind: EdgeKind, back: EdgeKind) {
        if a == b {
            return;
        }
        let weight = self.graph[a].position.distance(self.graph[b].position);
        for (from, to, kind) in [(a, b, kind), (b, a, back)] {
            match self.graph.find_edge(from, to) {
                Some(e) => self.graph[e] = Edge { kind, weight },
                None => {
                    self.graph.add_edge(from, to, Edge { kind, weight });
                }
            }
        }
    }

    /// A new green node where G's end effector is (with its joints), or can go.
    pub fn add_position(&mut self, position: DVec3, joints: Option<Vec<f64>>) -> NodeIndex {
        self.graph.add_node(Node { position, kind: NodeKind::Position { joints }, apple: None })
    }

    /// A connectivity edge between two position nodes, with the evidence for travelling it from
    /// `a` to `b` (the way back is derived). An edge already there keeps its evidence unless the
    /// new one is a certified corridor, which replaces what there was.
    pub fn connect_positions(&mut self, a: NodeIndex, b: NodeIndex, provenance: Provenance) {
        let known = self.edge(a, b).is_some_and(|e| e.is_connectivity());
        if !known || matches!(provenance, Provenance::Certified { .. }) {
            let back = provenance.reversed();
            self.set_edge(a, b, EdgeKind::Connectivity(provenance), EdgeKind::Connectivity(back));
        }
    }

    /// The apple node an observation at `center` belongs to: the nearest within 1.5 radii. This is
    /// how detections are tracked across frames: a detection near a known apple refines its node
    /// (running mean of position and size), anything else becomes a new node.
    pub fn find_apple(&self, center: DVec3, radius: f64) -> Option<NodeIndex> {
        self.graph
            .node_indices()
            .filter_map(|n| match self.graph[n].kind {
                NodeKind::Apple { radius: r, .. } => Some((n, self.graph[n].position.distance(center), 1.5 * r.max(radius))),
                NodeKind::Position { .. } => None,
            })
            .filter(|(_, d, gate)| d < gate)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(n, _, _)| n)
    }

    fn update_apple(&mut self, n: NodeIndex, center: DVec3, radius: f64) {
        let node = &mut self.graph[n];
        if let NodeKind::Apple { radius: r, observations, .. } = &mut node.kind {
            let k = *observations as f64;
            node.position = (node.position * k + center) / (k + 1.0);
            *r = (*r * k + radius) / (k + 1.0);
            *observations += 1;
        }
        // The node moved: its edges keep Euclidean weights.
        let position = self.graph[n].position;
        let touching: Vec<_> = self.graph.edges(n).map(|e| (e.id(), e.target())).collect();
        for (out_arc, other) in touching {
            let weight = position.distance(self.graph[other].position);
            self.graph[out_arc].weight = weight;
            if let Some(back) = self.graph.find_edge(other, n) {
                self.graph[back].weight = weight;
            }
        }
    }

    fn new_apple(&mut self, center: DVec3, radius: f64, colour: AppleNode) -> NodeIndex {
        let record = AppleRecord { ever_red: colour == AppleNode::Red, ever_blue: colour == AppleNode::Blue, ..Default::default() };
        self.graph.add_node(Node { position: center, kind: NodeKind::Apple { colour, radius, observations: 1 }, apple: Some(record) })
    }

    /// G sees an apple from its node `from`: a new red node, or the known apple node turned red;
    /// either way a visibility edge from `from`, with the approach corridor the image certified
    /// (a new certificate replaces an old one; `None` keeps what the edge had).
    pub fn grasp_sees_apple(&mut self, from: NodeIndex, center: DVec3, radius: f64, approach: Option<Corridor>) -> NodeIndex {
        let n = match self.find_apple(center, radius) {
            Some(n) => {
                self.update_apple(n, center, radius);
                self.promote_to_red(n);
                n
            }
            None => self.new_apple(center, radius, AppleNode::Red),
        };
        let approach = approach.or_else(|| match self.edge(from, n).map(|e| &e.kind) {
            Some(EdgeKind::Visibility { approach }) => approach.clone(),
            _ => None,
        });
        if approach.is_some()
            && let Some(record) = self.graph[n].apple.as_mut()
        {
            record.certified = true;
        }
        self.set_edge(from, n, EdgeKind::Visibility { approach }, EdgeKind::Visibility { approach: None });
        n
    }

    /// An apple known without being seen (the `oracle` strategy's): a new red node.
    pub fn add_known_apple(&mut self, center: DVec3, radius: f64) -> NodeIndex {
        self.new_apple(center, radius, AppleNode::Red)
    }

    /// HPIRC joined an apple to C: a visibility edge from the way-point `from` (the pre-grasp
    /// point), with the approach an image of S certified; the apple turns red.
    pub fn join_apple(&mut self, from: NodeIndex, apple: NodeIndex, approach: Corridor) {
        self.promote_to_red(apple);
        if let Some(record) = self.graph[apple].apple.as_mut() {
            record.certified = true;
            record.blocked = None;
        }
        self.set_edge(from, apple, EdgeKind::Visibility { approach: Some(approach) }, EdgeKind::Visibility { approach: None });
    }

    /// S sees an apple: a new blue node if no node has it yet; a known node is refined and keeps
    /// its colour.
    pub fn search_sees_apple(&mut self, center: DVec3, radius: f64) -> NodeIndex {
        match self.find_apple(center, radius) {
            Some(n) => {
                self.update_apple(n, center, radius);
                n
            }
            None => self.new_apple(center, radius, AppleNode::Blue),
        }
    }

    /// Notes that a frame showed apple node `n` (after the frame's detection was merged into it).
    pub fn note_sighting(&mut self, n: NodeIndex, sighting: Sighting) {
        let Some(record) = self.graph[n].apple.as_mut() else { return };
        match sighting.camera.as_str() {
            "grasp" => record.frames_grasp += 1,
            _ => record.frames_search += 1,
        }
        record.first_seen.get_or_insert_with(|| sighting.clone());
        record.last_seen = Some(sighting);
    }

    /// An apple node turns red (G saw it, or a path to it was found).
    pub fn promote_to_red(&mut self, n: NodeIndex) {
        let node = &mut self.graph[n];
        if let NodeKind::Apple { colour, .. } = &mut node.kind {
            *colour = AppleNode::Red;
            if let Some(record) = &mut node.apple {
                record.ever_red = true;
            }
        }
    }

    /// The apple is done with. Released or gone, it turns green (a former apple position, kept
    /// for the record); otherwise it stays red (it still hangs there) but is no longer a target.
    pub fn finish_apple(&mut self, n: NodeIndex, outcome: NodeOutcome) {
        let node = &mut self.graph[n];
        let Some(record) = &mut node.apple else { return };
        if record.outcome.is_some() {
            return;
        }
        if matches!(outcome, NodeOutcome::Released | NodeOutcome::Gone) {
            node.kind = NodeKind::Position { joints: None };
        }
        record.outcome = Some(outcome);
    }

    /// A row's platform carried G to another stop. Joints recorded at the old stop put G's
    /// hand somewhere else now: the joints stored at green nodes go, and so do the arcs whose
    /// evidence is joints (scan moves, travelled ways). The world-frame evidence stays: apples,
    /// certified corridors and approaches, which G follows by solving IK anew. Apples given up
    /// on as out of reach or without a clear approach, or by HPIRC, are to be tried again from
    /// the new stop; picked, gone and missed apples stay done with.
    pub fn platform_moved(&mut self) {
        self.graph.retain_edges(|g, e| !matches!(g[e].kind, EdgeKind::Connectivity(Provenance::Scan | Provenance::Travelled { .. })));
        for node in self.graph.node_weights_mut() {
            if let NodeKind::Position { joints } = &mut node.kind {
                *joints = None;
            }
            if let Some(record) = &mut node.apple
                && matches!(record.outcome, Some(NodeOutcome::Unreachable { .. } | NodeOutcome::NoCertifiedApproach { .. } | NodeOutcome::HpircFailed { .. }))
                && matches!(node.kind, NodeKind::Apple { .. })
            {
                record.outcome = None;
                record.blocked = None;
            }
        }
    }

    /// The approach from `from` to `apple` failed when G tried it: the visibility edge keeps no
    /// corridor, and the apple remembers why.
    pub fn revoke_approach(&mut self, from: NodeIndex, apple: NodeIndex, why: NodeOutcome) {
        if let Some(e) = self.graph.find_edge(from, apple)
            && let EdgeKind::Visibility { approach } = &mut self.graph[e].kind
        {
            *approach = None;
        }
        if let Some(record) = self.graph[apple].apple.as_mut() {
            record.blocked = Some(why);
        }
    }

    /// Mutable access to an apple node's record (attempts, why it has no approach).
    pub fn apple_record_mut(&mut self, n: NodeIndex) -> Option<&mut AppleRecord> {
        self.graph[n].apple.as_mut()
    }

    pub fn apple_colour(&self, n: NodeIndex) -> Option<AppleNode> {
        match self.graph[n].kind {
            NodeKind::Apple { colour, .. } => Some(colour),
            NodeKind::Position { .. } => None,
        }
    }

    /// Whether an apple node is still to be picked: an apple with no outcome yet.
    pub fn is_pending(&self, n: NodeIndex) -> bool {
        self.apple_colour(n).is_some() && self.graph[n].apple.as_ref().is_some_and(|r| r.outcome.is_none())
    }

    /// Pending apple nodes of a colour.
    pub fn apples(&self, colour: AppleNode) -> Vec<NodeIndex> {
        self.graph.node_indices().filter(|&n| self.apple_colour(n) == Some(colour) && self.is_pending(n)).collect()
    }

    /// Whether G may travel along an arc: connectivity arcs between positions, and visibility
    /// arcs from a position with a certified approach (apples are goals, never way-points).
    fn is_travel_arc(&self, source: NodeIndex, edge: &Edge) -> bool {
        matches!(self.graph[source].kind, NodeKind::Position { .. })
            && match &edge.kind {
                EdgeKind::Connectivity(_) => true,
                EdgeKind::Visibility { approach } => approach.is_some(),
            }
    }

    /// C: the nodes G can travel to from its node `from`, in index order.
    pub fn connected_subgraph(&self, from: NodeIndex) -> BTreeSet<NodeIndex> {
        let arcs = EdgeFiltered::from_fn(&self.graph, |e| self.is_travel_arc(e.source(), e.weight()));
        let mut bfs = Bfs::new(&arcs, from);
        let mut c = BTreeSet::new();
        while let Some(n) = bfs.next(&arcs) {
            c.insert(n);
        }
        c
    }

    /// PLAN: the shortest path within C from `from` to the nearest pending red apple (Dijkstra:
    /// A* with a zero heuristic, stopping at the first one settled), or `None` when C holds none.
    pub fn plan(&self, from: NodeIndex) -> Option<Path> {
        self.shortest_path(from, |n| self.apple_colour(n) == Some(AppleNode::Red) && self.is_pending(n))
    }

    /// The shortest path within C from `from` to `goal`.
    pub fn plan_to(&self, from: NodeIndex, goal: NodeIndex) -> Option<Path> {
        self.shortest_path(from, |n| n == goal)
    }

    fn shortest_path(&self, from: NodeIndex, is_goal: impl Fn(NodeIndex) -> bool) -> Option<Path> {
        let arcs = EdgeFiltered::from_fn(&self.graph, |e| self.is_travel_arc(e.source(), e.weight()));
        let (cost, nodes) = astar(&arcs, from, is_goal, |e| e.weight().weight, |_| 0.0)?;
        Some(Path { nodes, cost })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn p(x: f64, y: f64) -> DVec3 {
        DVec3::new(x, y, 0.0)
    }

    /// A stand-in certified corridor (its geometry does not matter to the graph).
    fn corridor() -> Option<Corridor> {
        let certificate = Certificate { camera: "grasp".into(), frame: 1, tick: 0, world_from_camera: DAffine3::IDENTITY, also_grasp_frames: Vec::new() };
        Some(Corridor { rotation: DMat3::IDENTITY, turn_from: None, start: DVec3::ZERO, end: DVec3::X, start_joints: vec![0.0], end_joints: vec![1.0], certificate })
    }

    /// A position node joined to `from` by a scan edge.
    fn scan_node(g: &mut HarvestGraph, at: DVec3, from: Option<NodeIndex>) -> NodeIndex {
        let n = g.add_position(at, Some(vec![0.0; 6]));
        if let Some(from) = from {
            g.connect_positions(from, n, Provenance::Scan);
        }
        n
    }

    #[test]
    fn the_graph_counts_its_slots_and_the_joint_states_its_evidence_holds() {
        use std::mem::size_of;
        let mut g = HarvestGraph::default();
        assert_eq!(g.bytes(), 0);
        let a = scan_node(&mut g, p(0.0, 0.0), None);
        let b = scan_node(&mut g, p(1.0, 0.0), Some(a));
        let node = size_of::<Node>() + 2 * size_of::<petgraph::graph::EdgeIndex>() + 6 * 8;
        let edge = size_of::<Edge>() + 2 * (size_of::<petgraph::graph::EdgeIndex>() + size_of::<NodeIndex>());
        // Two positions with six joints each, a scan edge each way.
        assert_eq!(g.bytes(), 2 * node + 2 * edge);
        // A travelled edge of three joint states to a node without joints, each way.
        let c = g.add_position(p(2.0, 0.0), None);
        g.connect_positions(b, c, Provenance::Travelled { joints: vec![vec![0.0; 6]; 3] });
        let travelled = 3 * (size_of::<Vec<f64>>() + 6 * 8);
        assert_eq!(g.bytes(), 2 * node + (node - 6 * 8) + 4 * edge + 2 * travelled);
    }

    #[test]
    fn a_turn_in_place_travelled_back_turns_the_hand_back() {
        let mut g = HarvestGraph::default();
        let a = g.add_position(DVec3::ZERO, Some(vec![0.0; 6]));
        let b = g.add_position(DVec3::ZERO, Some(vec![1.0; 6]));
        let (from, to) = (DMat3::IDENTITY, DMat3::from_rotation_z(1.0));
        let turn = Corridor { rotation: to, turn_from: Some(from), start: DVec3::ZERO, end: DVec3::ZERO, ..corridor().unwrap() };
        g.connect_positions(a, b, Provenance::Certified { corridor: turn });
        let rotation = |x: NodeIndex, y: NodeIndex| match &g.edge(x, y).unwrap().kind {
            EdgeKind::Connectivity(Provenance::Certified { corridor }) => (corridor.rotation, corridor.turn_from),
            other => panic!("{other:?}"),
        };
        assert_eq!(rotation(a, b), (to, Some(from)));
        assert_eq!(rotation(b, a), (from, Some(to)), "back at a, the hand is as it was at a");
    }

    #[test]
    fn grasp_and_search_follow_the_papers_rules() {
        let mut g = HarvestGraph::default();
        let a = scan_node(&mut g, p(0.0, 0.0), None);
        let b = scan_node(&mut g, p(1.0, 0.0), Some(a));
        let apple = g.grasp_sees_apple(b, p(1.0, 1.0), 0.04, corridor());
        assert_eq!(g.apple_colour(apple), Some(AppleNode::Red));
        // Seen again from elsewhere: same node, another visibility edge.
        assert_eq!(g.grasp_sees_apple(a, p(1.01, 1.0), 0.04, None), apple);
        let blue = g.search_sees_apple(p(3.0, 3.0), 0.04);
        assert_eq!(g.apple_colour(blue), Some(AppleNode::Blue));
        // S seeing a red apple leaves it red; G seeing a blue one turns it red.
        g.search_sees_apple(p(1.0, 1.0), 0.04);
        assert_eq!(g.apple_colour(apple), Some(AppleNode::Red));
        assert!(!g.connected_subgraph(a).contains(&blue));
        // Seen by G without a certified approach: red, but not in C.
        g.grasp_sees_apple(b, p(3.0, 3.0), 0.04, None);
        assert_eq!(g.apple_colour(blue), Some(AppleNode::Red));
        assert!(!g.connected_subgraph(a).contains(&blue));
        let record = g.node(blue).apple.clone().unwrap();
        assert!(record.ever_blue && record.ever_red);
        // A certificate from another image joins it to C.
        g.grasp_sees_apple(a, p(3.0, 3.0), 0.04, corridor());
        assert!(g.connected_subgraph(a).contains(&blue));
        let connectivity = g.edges().filter(|e| e.2.is_connectivity()).count();
        assert_eq!(connectivity, 1);
        assert_eq!(g.edges().count() - connectivity, 4);
        g.finish_apple(apple, NodeOutcome::Gone);
        assert_eq!(g.apple_colour(apple), None);
        assert_eq!(g.node(apple).apple.as_ref().unwrap().outcome, Some(NodeOutcome::Gone));
        // An outcome once set stays.
        g.finish_apple(apple, NodeOutcome::Released);
        assert_eq!(g.node(apple).apple.as_ref().unwrap().outcome, Some(NodeOutcome::Gone));
    }

    #[test]
    fn a_revoked_approach_leaves_c_and_a_missed_apple_stays_red() {
        let mut g = HarvestGraph::default();
        let a = scan_node(&mut g, p(0.0, 0.0), None);
        let apple = g.grasp_sees_apple(a, p(0.0, 1.0), 0.04, corridor());
        assert_eq!(g.plan(a).unwrap().target(), apple);
        g.revoke_approach(a, apple, NodeOutcome::NoCertifiedApproach { reason: "blocked".into() });
        assert_eq!(g.plan(a), None);
        assert_eq!(g.apple_colour(apple), Some(AppleNode::Red));
        assert!(g.node(apple).apple.as_ref().unwrap().blocked.is_some());
        g.grasp_sees_apple(a, p(0.0, 1.0), 0.04, corridor());
        g.apple_record_mut(apple).unwrap().attempts += 1;
        g.finish_apple(apple, NodeOutcome::GraspMissed { attempts: 1 });
        assert_eq!(g.apple_colour(apple), Some(AppleNode::Red), "it still hangs there");
        assert!(!g.is_pending(apple));
        assert_eq!(g.plan(a), None, "a finished apple is no target");
    }

    #[test]
    fn travelled_evidence_reverses_for_the_way_back_and_c_is_ordered() {
        let mut g = HarvestGraph::default();
        let a = g.add_position(p(0.0, 0.0), Some(vec![0.0]));
        let b = g.add_position(p(1.0, 0.0), Some(vec![2.0]));
        let path = vec![vec![0.0], vec![1.0], vec![2.0]];
        g.connect_positions(a, b, Provenance::Travelled { joints: path.clone() });
        let back = match &g.edge(b, a).unwrap().kind {
            EdgeKind::Connectivity(Provenance::Travelled { joints }) => joints.clone(),
            other => panic!("{other:?}"),
        };
        assert_eq!(back, path.into_iter().rev().collect::<Vec<_>>());
        // A later scan claim does not overwrite the travelled one; a certified one does.
        g.connect_positions(a, b, Provenance::Scan);
        assert_eq!(g.edge(a, b).unwrap().kind, EdgeKind::Connectivity(Provenance::Travelled { joints: vec![vec![0.0], vec![1.0], vec![2.0]] }));
        g.connect_positions(a, b, Provenance::Certified { corridor: corridor().unwrap() });
        assert!(matches!(&g.edge(b, a).unwrap().kind, EdgeKind::Connectivity(Provenance::Certified { corridor }) if corridor.start == DVec3::X));
        let c = scan_node(&mut g, p(2.0, 0.0), Some(b));
        assert_eq!(g.connected_subgraph(c).into_iter().collect::<Vec<_>>(), vec![a, b, c]);
        assert_eq!(g.plan_to(a, c).unwrap().nodes, vec![a, b, c]);
    }

    #[test]
    fn a_platform_move_keeps_world_evidence_and_drops_what_was_bound_to_the_old_joints() {
        let mut g = HarvestGraph::default();
        let a = scan_node(&mut g, p(0.0, 0.0), None);
        let b = scan_node(&mut g, p(1.0, 0.0), Some(a));
        let c = g.add_position(p(2.0, 0.0), Some(vec![3.0]));
        g.connect_positions(b, c, Provenance::Certified { corridor: corridor().unwrap() });
        let d = g.add_position(p(3.0, 0.0), Some(vec![4.0]));
        g.connect_positions(c, d, Provenance::Travelled { joints: vec![vec![3.0], vec![4.0]] });
        let picked = g.grasp_sees_apple(c, p(2.0, 1.0), 0.04, corridor());
        g.finish_apple(picked, NodeOutcome::Released);
        let given_up = g.grasp_sees_apple(b, p(1.0, 1.0), 0.04, corridor());
        g.finish_apple(given_up, NodeOutcome::Unreachable { reason: "no IK".into() });
        let missed = g.grasp_sees_apple(b, p(1.5, 1.0), 0.04, corridor());
        g.finish_apple(missed, NodeOutcome::GraspMissed { attempts: 1 });
        g.platform_moved();
        assert!(g.edge(a, b).is_none() && g.edge(b, a).is_none(), "scan arcs are joint moves of the old stop");
        assert!(g.edge(c, d).is_none(), "a travelled way is the old stop's joints");
        assert!(g.edge(b, c).is_some() && g.edge(c, b).is_some(), "a certified corridor is in the world frame");
        assert!(g.nodes().all(|(_, n)| !matches!(&n.kind, NodeKind::Position { joints: Some(_) })));
        assert!(g.is_pending(given_up), "to be tried again from the new stop");
        assert!(!g.is_pending(missed) && g.node(picked).apple.as_ref().unwrap().outcome == Some(NodeOutcome::Released));
        assert_eq!(g.plan(b).unwrap().target(), given_up);
    }

    #[test]
    fn plan_goes_to_the_nearest_red_apple_in_c() {
        let mut g = HarvestGraph::default();
        let a = scan_node(&mut g, p(0.0, 0.0), None);
        let b = scan_node(&mut g, p(1.0, 0.0), Some(a));
        let c = scan_node(&mut g, p(2.0, 0.0), Some(b));
        let far = g.grasp_sees_apple(c, p(2.0, 0.5), 0.04, corridor());
        let near = g.grasp_sees_apple(a, p(0.0, 3.0), 0.04, corridor());
        // Through b, c: 2.5; straight from a: 3.0.
        let path = g.plan(a).unwrap();
        assert_eq!(path.nodes, vec![a, b, c, far]);
        assert!((path.cost - 2.5).abs() < 1e-12);
        assert_eq!(path.parent(), c);
        g.finish_apple(far, NodeOutcome::Released);
        assert_eq!(g.plan(a).unwrap().target(), near);
        g.finish_apple(near, NodeOutcome::Gone);
        assert_eq!(g.plan(a), None);
    }

    #[test]
    fn paths_never_pass_through_an_apple() {
        let mut g = HarvestGraph::default();
        let a = scan_node(&mut g, p(0.0, 0.0), None);
        let b = scan_node(&mut g, p(5.0, 0.0), None);
        // The only link between a and b is a red apple both saw: b is not in C.
        let apple = g.grasp_sees_apple(a, p(2.5, 0.1), 0.04, corridor());
        g.grasp_sees_apple(b, p(2.5, 0.1), 0.04, corridor());
        assert!(g.connected_subgraph(a).contains(&apple));
        assert!(!g.connected_subgraph(a).contains(&b));
    }

    /// Brute force: Floyd–Warshall over the travel arcs, then the nearest red apple.
    fn brute_force(g: &HarvestGraph, from: NodeIndex) -> Option<f64> {
        let n = g.node_count();
        let mut d = vec![vec![f64::INFINITY; n]; n];
        for i in 0..n {
            d[i][i] = 0.0;
        }
        for e in g.graph.edge_references() {
            if g.is_travel_arc(e.source(), e.weight()) {
                let (s, t) = (e.source().index(), e.target().index());
                d[s][t] = d[s][t].min(e.weight().weight);
            }
        }
        for k in 0..n {
            for i in 0..n {
                for j in 0..n {
                    if d[i][k] + d[k][j] < d[i][j] {
                        d[i][j] = d[i][k] + d[k][j];
                    }
                }
            }
        }
        g.apples(AppleNode::Red).into_iter().map(|a| d[from.index()][a.index()]).filter(|c| c.is_finite()).min_by(f64::total_cmp)
    }

    #[test]
    fn dijkstra_matches_brute_force_on_random_graphs() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut with_path = 0;
        for _ in 0..300 {
            let mut g = HarvestGraph::default();
            let positions: Vec<NodeIndex> = (0..rng.random_range(2..12))
                .map(|_| scan_node(&mut g, p(rng.random_range(0.0..3.0), rng.random_range(0.0..3.0)), None))
                .collect();
            for _ in 0..rng.random_range(0..20) {
                let (a, b) = (positions[rng.random_range(0..positions.len())], positions[rng.random_range(0..positions.len())]);
                g.connect_positions(a, b, Provenance::Scan);
            }
            for _ in 0..rng.random_range(0..6) {
                let at = positions[rng.random_range(0..positions.len())];
                let center = p(rng.random_range(0.0..3.0), rng.random_range(0.0..3.0));
                if rng.random_bool(0.7) {
                    let approach = if rng.random_bool(0.7) { corridor() } else { None };
                    g.grasp_sees_apple(at, center, 0.04, approach);
                } else {
                    g.search_sees_apple(center, 0.04);
                }
            }
            let from = positions[0];
            let expected = brute_force(&g, from);
            let found = g.plan(from);
            match (expected, &found) {
                (None, None) => {}
                (Some(cost), Some(path)) => {
                    assert!((cost - path.cost).abs() < 1e-9, "{cost} vs {}", path.cost);
                    let walked: f64 = path.nodes.windows(2).map(|w| g.node(w[0]).position.distance(g.node(w[1]).position)).sum();
                    assert!((walked - path.cost).abs() < 1e-9);
                    with_path += 1;
                }
                other => panic!("plan and brute force disagree: {other:?}"),
            }
        }
        assert!(with_path > 50, "only {with_path} random graphs had a path");
    }
}
