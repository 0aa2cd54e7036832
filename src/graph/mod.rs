//! The harvest graph of the paper's Section II-B: apple nodes (red: seen by G; blue: seen only by
//! S) and position nodes (green: where G's end effector has been or can go), joined by
//! connectivity edges (between positions G traversed) and visibility edges (from a position to an
//! apple G saw from there), weighted by Euclidean distance. G moves only within C, the connected
//! sub-graph holding its current node. Pure: no Bevy; depends on nothing of ours.

use std::collections::HashSet;

use glam::DVec3;
use petgraph::algo::astar;
use petgraph::graph::{DiGraph, NodeIndex};
use petgraph::visit::{Bfs, EdgeFiltered, EdgeRef};
use serde::Serialize;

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
    /// former apple position, reusable for planning.
    Position { joints: Option<Vec<f64>> },
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Node {
    /// Location in the world: an apple's centre, or G's TCP.
    pub position: DVec3,
    pub kind: NodeKind,
    /// Whether it was ever red (seen by G), for the reports.
    pub seen_by_grasp: bool,
}

/// The two kinds of edge, as in the paper's Fig. 2.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum EdgeKind {
    /// Between positions G traversed (drawn green).
    Connectivity,
    /// From G's position to an apple it saw from there (drawn red).
    Visibility,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Edge {
    pub kind: EdgeKind,
    /// Euclidean distance between the nodes, metres.
    pub weight: f64,
}

/// A path found by [`HarvestGraph::plan`]: the nodes from G's node to the apple, and its length.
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

/// The graph. Each undirected edge is stored as two arcs, so that paths can be kept from passing
/// *through* apple nodes (an apple is a goal, not a way-point).
#[derive(Clone, Debug, Default)]
pub struct HarvestGraph {
    graph: DiGraph<Node, Edge>,
}

impl HarvestGraph {
    pub fn node(&self, n: NodeIndex) -> &Node {
        &self.graph[n]
    }

    pub fn nodes(&self) -> impl Iterator<Item = (NodeIndex, &Node)> {
        self.graph.node_indices().map(|n| (n, &self.graph[n]))
    }

    /// Each undirected edge once: (a, b, edge) with a < b.
    pub fn edges(&self) -> impl Iterator<Item = (NodeIndex, NodeIndex, Edge)> + '_ {
        self.graph.edge_references().filter(|e| e.source() < e.target()).map(|e| (e.source(), e.target(), *e.weight()))
    }

    pub fn node_count(&self) -> usize {
        self.graph.node_count()
    }

    fn connect(&mut self, a: NodeIndex, b: NodeIndex, kind: EdgeKind) {
        if a == b || self.graph.find_edge(a, b).is_some() {
            return;
        }
        let weight = self.graph[a].position.distance(self.graph[b].position);
        self.graph.add_edge(a, b, Edge { kind, weight });
        self.graph.add_edge(b, a, Edge { kind, weight });
    }

    /// G moved to a novel position: a new green node, joined to where G came from.
    pub fn add_grasp_position(&mut self, position: DVec3, joints: Vec<f64>, from: Option<NodeIndex>) -> NodeIndex {
        let n = self.graph.add_node(Node { position, kind: NodeKind::Position { joints: Some(joints) }, seen_by_grasp: true });
        if let Some(from) = from {
            self.connect(from, n, EdgeKind::Connectivity);
        }
        n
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

    fn update_apple(&mut self, n: NodeIndex, center: DVec3, radius: f64, colour: Option<AppleNode>) {
        let node = &mut self.graph[n];
        if let NodeKind::Apple { colour: c, radius: r, observations } = &mut node.kind {
            let k = *observations as f64;
            node.position = (node.position * k + center) / (k + 1.0);
            *r = (*r * k + radius) / (k + 1.0);
            *observations += 1;
            if let Some(colour) = colour {
                *c = colour;
            }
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

    /// G sees an apple from its node `from`: a new red node, or the known apple node recoloured
    /// red; either way a visibility edge from `from`.
    pub fn grasp_sees_apple(&mut self, from: NodeIndex, center: DVec3, radius: f64) -> NodeIndex {
        let n = match self.find_apple(center, radius) {
            Some(n) => {
                self.update_apple(n, center, radius, Some(AppleNode::Red));
                n
            }
            None => self.graph.add_node(Node {
                position: center,
                kind: NodeKind::Apple { colour: AppleNode::Red, radius, observations: 1 },
                seen_by_grasp: true,
            }),
        };
        self.graph[n].seen_by_grasp = true;
        self.connect(from, n, EdgeKind::Visibility);
        n
    }

    /// S sees an apple: a new blue node if no node has it yet; a known node is refined and keeps
    /// its colour.
    pub fn search_sees_apple(&mut self, center: DVec3, radius: f64) -> NodeIndex {
        match self.find_apple(center, radius) {
            Some(n) => {
                self.update_apple(n, center, radius, None);
                n
            }
            None => self.graph.add_node(Node {
                position: center,
                kind: NodeKind::Apple { colour: AppleNode::Blue, radius, observations: 1 },
                seen_by_grasp: false,
            }),
        }
    }

    /// G did not find the apple where it expected it (or picked it): the node turns green, a
    /// position reusable for planning.
    pub fn apple_gone(&mut self, n: NodeIndex) {
        self.graph[n].kind = NodeKind::Position { joints: None };
    }

    pub fn apple_colour(&self, n: NodeIndex) -> Option<AppleNode> {
        match self.graph[n].kind {
            NodeKind::Apple { colour, .. } => Some(colour),
            NodeKind::Position { .. } => None,
        }
    }

    /// Apple nodes of a colour.
    pub fn apples(&self, colour: AppleNode) -> Vec<NodeIndex> {
        self.graph.node_indices().filter(|&n| self.apple_colour(n) == Some(colour)).collect()
    }

    /// Whether G may travel along an arc: only arcs leaving a position node (apples are goals,
    /// never way-points).
    fn is_travel_arc(&self, source: NodeIndex) -> bool {
        matches!(self.graph[source].kind, NodeKind::Position { .. })
    }

    /// C: the nodes reachable from G's node `from`.
    pub fn connected_subgraph(&self, from: NodeIndex) -> HashSet<NodeIndex> {
        let arcs = EdgeFiltered::from_fn(&self.graph, |e| self.is_travel_arc(e.source()));
        let mut bfs = Bfs::new(&arcs, from);
        let mut c = HashSet::new();
        while let Some(n) = bfs.next(&arcs) {
            c.insert(n);
        }
        c
    }

    /// PLAN: the shortest path within C from `from` to the nearest red apple (Dijkstra: A* with
    /// a zero heuristic, stopping at the first red apple settled), or `None` when C holds none.
    pub fn plan(&self, from: NodeIndex) -> Option<Path> {
        let arcs = EdgeFiltered::from_fn(&self.graph, |e| self.is_travel_arc(e.source()));
        let (cost, nodes) = astar(&arcs, from, |n| self.apple_colour(n) == Some(AppleNode::Red), |e| e.weight().weight, |_| 0.0)?;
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

    #[test]
    fn grasp_and_search_follow_the_papers_rules() {
        let mut g = HarvestGraph::default();
        let a = g.add_grasp_position(p(0.0, 0.0), vec![0.0; 6], None);
        let b = g.add_grasp_position(p(1.0, 0.0), vec![0.0; 6], Some(a));
        let apple = g.grasp_sees_apple(b, p(1.0, 1.0), 0.04);
        assert_eq!(g.apple_colour(apple), Some(AppleNode::Red));
        // Seen again from elsewhere: same node, another visibility edge.
        assert_eq!(g.grasp_sees_apple(a, p(1.01, 1.0), 0.04), apple);
        let blue = g.search_sees_apple(p(3.0, 3.0), 0.04);
        assert_eq!(g.apple_colour(blue), Some(AppleNode::Blue));
        // S seeing a red apple leaves it red; G seeing a blue one turns it red.
        g.search_sees_apple(p(1.0, 1.0), 0.04);
        assert_eq!(g.apple_colour(apple), Some(AppleNode::Red));
        assert!(!g.connected_subgraph(a).contains(&blue));
        g.grasp_sees_apple(b, p(3.0, 3.0), 0.04);
        assert_eq!(g.apple_colour(blue), Some(AppleNode::Red));
        assert!(g.connected_subgraph(a).contains(&blue));
        let kinds: Vec<EdgeKind> = g.edges().map(|e| e.2.kind).collect();
        assert_eq!(kinds.iter().filter(|k| **k == EdgeKind::Connectivity).count(), 1);
        assert_eq!(kinds.iter().filter(|k| **k == EdgeKind::Visibility).count(), 3);
        g.apple_gone(apple);
        assert_eq!(g.apple_colour(apple), None);
    }

    #[test]
    fn plan_goes_to_the_nearest_red_apple_in_c() {
        let mut g = HarvestGraph::default();
        let a = g.add_grasp_position(p(0.0, 0.0), vec![], None);
        let b = g.add_grasp_position(p(1.0, 0.0), vec![], Some(a));
        let c = g.add_grasp_position(p(2.0, 0.0), vec![], Some(b));
        let far = g.grasp_sees_apple(c, p(2.0, 0.5), 0.04);
        let near = g.grasp_sees_apple(a, p(0.0, 3.0), 0.04);
        // Through b, c: 2.5; straight from a: 3.0.
        let path = g.plan(a).unwrap();
        assert_eq!(path.nodes, vec![a, b, c, far]);
        assert!((path.cost - 2.5).abs() < 1e-12);
        assert_eq!(path.parent(), c);
        g.apple_gone(far);
        assert_eq!(g.plan(a).unwrap().target(), near);
        g.apple_gone(near);
        assert_eq!(g.plan(a), None);
    }

    #[test]
    fn paths_never_pass_through_an_apple() {
        let mut g = HarvestGraph::default();
        let a = g.add_grasp_position(p(0.0, 0.0), vec![], None);
        let b = g.add_grasp_position(p(5.0, 0.0), vec![], None);
        // The only link between a and b is a red apple both saw: b is not in C.
        let apple = g.grasp_sees_apple(a, p(2.5, 0.1), 0.04);
        g.grasp_sees_apple(b, p(2.5, 0.1), 0.04);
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
            if matches!(g.graph[e.source()].kind, NodeKind::Position { .. }) {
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
                .map(|_| g.add_grasp_position(p(rng.random_range(0.0..3.0), rng.random_range(0.0..3.0)), vec![], None))
                .collect();
            for _ in 0..rng.random_range(0..20) {
                let (a, b) = (positions[rng.random_range(0..positions.len())], positions[rng.random_range(0..positions.len())]);
                g.connect(a, b, EdgeKind::Connectivity);
            }
            for _ in 0..rng.random_range(0..6) {
                let at = positions[rng.random_range(0..positions.len())];
                let center = p(rng.random_range(0.0..3.0), rng.random_range(0.0..3.0));
                if rng.random_bool(0.7) {
                    g.grasp_sees_apple(at, center, 0.04);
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
