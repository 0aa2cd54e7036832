//! The harvest graph drawn over the scene, as in the paper's Figs. 2 and 9: red apple nodes (seen
//! by G), blue ones (seen only by S), green position nodes; green connectivity and red visibility
//! edges (visibility edges with a certified approach solid, without it faint). G's current node
//! has a ring, and the planned path is drawn bright. S's two RRT-Connect trees for the apple it
//! is working on (τa from C in orange, τb from the pre-grasp point in cyan) and the path they
//! found (magenta) as in Figs. 10 and 11.

use bevy::prelude::*;

use super::controls::Overlays;
use crate::fsm::{Harvester, SearchArm};
use crate::graph::{AppleNode, EdgeKind, NodeKind};
use crate::planning::hpirc::TreesView;
use crate::sim::Graph;

pub(super) fn plugin(app: &mut App) {
    app.add_systems(Startup, draw_on_top).add_systems(Update, (draw_graph.run_if(|o: Res<Overlays>| o.graph), draw_search_trees.run_if(|o: Res<Overlays>| o.trees)));
}

/// Overlays stay readable against the tree: gizmos are drawn over the scene's geometry.
pub(super) fn draw_on_top(mut store: ResMut<GizmoConfigStore>) {
    let (config, _) = store.config_mut::<DefaultGizmoConfigGroup>();
    config.depth_bias = -1.0;
}

const RED: Color = Color::srgb(0.95, 0.1, 0.1);
const BLUE: Color = Color::srgb(0.15, 0.35, 1.0);
const GREEN: Color = Color::srgb(0.1, 0.85, 0.2);

fn draw_graph(harvester: Res<Harvester>, graph: Res<Graph>, mut gizmos: Gizmos) {
    for (a, b, edge) in graph.edges() {
        let colour = match &edge.kind {
            EdgeKind::Connectivity(_) => GREEN.with_alpha(0.8),
            EdgeKind::Visibility { approach: Some(_) } => RED.with_alpha(0.7),
            EdgeKind::Visibility { approach: None } => RED.with_alpha(0.15),
        };
        gizmos.line(graph.node(a).position.as_vec3(), graph.node(b).position.as_vec3(), colour);
    }
    for (n, node) in graph.nodes() {
        let (colour, radius) = match node.kind {
            NodeKind::Apple { colour: AppleNode::Red, radius, .. } => (RED, radius as f32 * 1.3),
            NodeKind::Apple { colour: AppleNode::Blue, radius, .. } => (BLUE, radius as f32 * 1.3),
            NodeKind::Position { .. } => (GREEN, 0.015),
        };
        let at = Isometry3d::from_translation(node.position.as_vec3());
        gizmos.sphere(at, radius, colour);
        if Some(n) == harvester.grasp_node {
            gizmos.sphere(at, 0.035, Color::WHITE);
        }
    }
    if let Some(path) = &harvester.path {
        for w in path.nodes.windows(2) {
            gizmos.line(graph.node(w[0]).position.as_vec3(), graph.node(w[1]).position.as_vec3(), Color::srgb(1.0, 0.9, 0.1));
        }
    }
}

const ORANGE: Color = Color::srgb(1.0, 0.55, 0.1);
const CYAN: Color = Color::srgb(0.1, 0.85, 0.95);
const MAGENTA: Color = Color::srgb(0.95, 0.2, 0.9);

fn draw_search_trees(search: Res<SearchArm>, mut gizmos: Gizmos) {
    if let Some(trees) = search.trees.view() {
        draw_trees(trees, &mut gizmos);
    }
}

/// S's trees (τa orange, τb cyan) and the path found (magenta), as in Figs. 10–11.
pub(super) fn draw_trees(trees: &TreesView, gizmos: &mut Gizmos) {
    let point = |p: [f64; 3]| Vec3::from_array(p.map(|c| c as f32));
    for (tree, colour) in [(&trees.start, ORANGE.with_alpha(0.6)), (&trees.goal, CYAN.with_alpha(0.6))] {
        for (a, b) in TreesView::edges(tree) {
            gizmos.line(point(a), point(b), colour);
        }
    }
    for w in trees.path.windows(2) {
        gizmos.line(point(w[0]), point(w[1]), MAGENTA);
    }
    for p in &trees.path {
        gizmos.sphere(Isometry3d::from_translation(point(*p)), 0.01, MAGENTA);
    }
}
