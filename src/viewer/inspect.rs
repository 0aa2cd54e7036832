//! The inspector: click an apple or a graph node to see what is known about it. For a node, the
//! planner's estimate and its history (which arm's frames showed it, when and from where, what
//! became of it) beside the truth; for an apple, where it really is and the nodes that stand
//! for it. The truth is shown here for people to compare; the planner never reads it. Esc
//! clears the selection.

use bevy::prelude::*;
use bevy_egui::{EguiContexts, EguiPrimaryContextPass, egui};
use glam::DVec3;
use petgraph::graph::NodeIndex;

use super::camera::PointerRay;
use super::controls::Overlays;
use crate::graph::{AppleNode, NodeKind, Sighting};
use crate::sim::{CurrentScene, Graph, SimSettings};
use crate::world::hand::{ByHand, InHand};
use crate::world::{Apple, Fallen, Falling, Held, InBin};

pub(super) fn plugin(app: &mut App) {
    app.init_resource::<Selected>()
        .add_systems(Update, (select.after(super::camera::aim_pointer), mark_selection).chain())
        .add_systems(EguiPrimaryContextPass, inspector);
}

/// What the inspector shows.
#[derive(Resource, Debug, Default, Clone, Copy, PartialEq)]
pub(super) enum Selected {
    #[default]
    Nothing,
    Apple(Entity),
    Node(NodeIndex),
}

/// A click is a press and release this close together on screen, pixels (more is a drag).
const CLICK_SLOP_PX: f32 = 4.0;

/// Where the left button went down, to tell a click from an orbit drag.
#[derive(Default)]
struct PressedAt(Option<Vec2>);

fn select(world: &mut World, mut pressed_at: Local<PressedAt>) {
    if world.resource::<ButtonInput<KeyCode>>().just_pressed(KeyCode::Escape) {
        *world.resource_mut::<Selected>() = Selected::Nothing;
    }
    let ctrl = world.resource::<ButtonInput<KeyCode>>().any_pressed([KeyCode::ControlLeft, KeyCode::ControlRight]);
    let cursor = world.query_filtered::<&Window, With<bevy::window::PrimaryWindow>>().iter(world).next().and_then(Window::cursor_position);
    let buttons = world.resource::<ButtonInput<MouseButton>>();
    if buttons.just_pressed(MouseButton::Left) {
        pressed_at.0 = cursor;
    }
    if !buttons.just_released(MouseButton::Left) || ctrl {
        return;
    }
    let clicked = matches!((pressed_at.0.take(), cursor), (Some(a), Some(b)) if a.distance(b) <= CLICK_SLOP_PX);
    let Some(ray) = world.resource::<PointerRay>().ray.filter(|_| clicked) else { return };
    let node = world.resource::<Overlays>().graph.then(|| node_under(ray, world.resource::<Graph>())).flatten();
    let spheres = super::sandbox::apple_spheres(world);
    let apple = super::sandbox::apple_under(ray, spheres.into_iter());
    *world.resource_mut::<Selected>() = match (node, apple) {
        // Nodes are drawn over the scene, so one under the pointer is what was clicked.
        (Some(n), _) => Selected::Node(n),
        (None, Some((apple, _))) => Selected::Apple(apple),
        (None, None) => Selected::Nothing,
    };
}

/// The nearest graph node whose drawn sphere the ray passes through.
fn node_under(ray: Ray3d, graph: &Graph) -> Option<NodeIndex> {
    graph
        .nodes()
        .filter_map(|(n, node)| {
            let radius = match node.kind {
                NodeKind::Apple { radius, .. } => radius as f32 * 1.3,
                NodeKind::Position { .. } => 0.02,
            };
            let to = node.position.as_vec3() - ray.origin;
            let along = to.dot(*ray.direction);
            (along > 0.0 && (to - *ray.direction * along).length() <= radius).then_some((n, along))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(n, _)| n)
}

/// A ring around what is selected.
fn mark_selection(selected: Res<Selected>, graph: Res<Graph>, apples: Query<&Transform, With<Apple>>, mut gizmos: Gizmos) {
    let (at, radius) = match *selected {
        Selected::Nothing => return,
        Selected::Apple(e) => match apples.get(e) {
            Ok(t) => (t.translation, 0.07),
            Err(_) => return,
        },
        Selected::Node(n) if n.index() < graph.node_count() => (graph.node(n).position.as_vec3(), 0.07),
        Selected::Node(_) => return,
    };
    gizmos.sphere(Isometry3d::from_translation(at), radius, Color::srgb(1.0, 0.95, 0.2));
}

fn mm(v: DVec3) -> String {
    format!("({:.0}, {:.0}, {:.0}) mm", v.x * 1e3, v.y * 1e3, v.z * 1e3)
}

fn sighting_line(s: &Sighting, timestep_s: f64) -> String {
    let arm = if s.camera == "grasp" { "G" } else { "S" };
    format!("{arm}'s frame {} at {:.1} s, from {}", s.frame, s.tick as f64 * timestep_s, mm(s.from))
}

/// The true apples, with their place markers.
type AppleQuery<'w, 's> = Query<'w, 's, (Entity, &'static Apple, &'static Transform, Has<Held>, Has<InBin>, Has<Fallen>, Has<Falling>, Has<InHand>, Option<&'static ByHand>)>;

fn whereabouts(held: bool, in_bin: bool, fallen: bool, falling: bool, in_hand: bool) -> &'static str {
    crate::audit::AppleWhere::of(held, in_bin, fallen, falling, in_hand).describe()
}

fn inspector(mut contexts: EguiContexts, mut selected: ResMut<Selected>, graph: Res<Graph>, scene: Res<CurrentScene>, settings: Res<SimSettings>, apples: AppleQuery) -> Result {
    if *selected == Selected::Nothing {
        return Ok(());
    }
    let ctx = contexts.ctx_mut()?;
    let mut lines: Vec<String> = Vec::new();
    let title;
    match *selected {
        Selected::Node(n) if n.index() < graph.node_count() => {
            let node = graph.node(n);
            title = format!("Node {}", n.index());
            match &node.kind {
                NodeKind::Apple { colour, radius, observations } => {
                    lines.push(match colour {
                        AppleNode::Red => "Red apple node: G saw it, or HPIRC joined it to C.".to_owned(),
                        AppleNode::Blue => "Blue apple node: seen only by S.".to_owned(),
                    });
                    lines.push(format!("Estimate: centre {}, radius {:.0} mm, from {observations} detections.", mm(node.position), radius * 1e3));
                }
                NodeKind::Position { joints } => {
                    lines.push(format!("Green position node at {}{}.", mm(node.position), if joints.is_some() { ", where G's hand has been" } else { "" }));
                }
            }
            if let Some(r) = &node.apple {
                lines.push(format!("Frames that showed it: {} of G's, {} of S's.", r.frames_grasp, r.frames_search));
                if let Some(s) = &r.first_seen {
                    lines.push(format!("First seen: {}.", sighting_line(s, settings.timestep_s)));
                }
                if let Some(s) = &r.last_seen {
                    lines.push(format!("Last seen: {}.", sighting_line(s, settings.timestep_s)));
                }
                lines.push(format!("Approach certified: {}; grasps tried: {}.", if r.certified { "yes" } else { "no" }, r.attempts));
                if let Some(b) = &r.blocked {
                    lines.push(format!("Blocked: {b}."));
                }
                lines.push(match &r.outcome {
                    Some(o) => format!("Outcome: {o}."),
                    None => "Outcome: none yet.".to_owned(),
                });
                // The truth, for the person looking: the true apple nearest the estimate.
                let nearest = apples.iter().map(|a| (a, a.2.translation.as_dvec3().distance(node.position))).min_by(|x, y| x.1.total_cmp(&y.1));
                match nearest {
                    Some(((_, apple, t, held, in_bin, fallen, falling, in_hand, _), d)) if d < 0.15 => {
                        let name = apple.label.clone().unwrap_or_else(|| format!("#{}", apple.index));
                        lines.push(format!("Truth: apple {name} is {} at {}; the estimate is {:.1} mm off.", whereabouts(held, in_bin, fallen, falling, in_hand), mm(t.translation.as_dvec3()), d * 1e3));
                    }
                    _ => lines.push("Truth: no real apple within 15 cm of the estimate.".to_owned()),
                }
            }
        }
        Selected::Apple(e) => {
            let Ok((_, apple, t, held, in_bin, fallen, falling, in_hand, by_hand)) = apples.get(e) else {
                *selected = Selected::Nothing;
                return Ok(());
            };
            title = format!("Apple {}", apple.label.clone().unwrap_or_else(|| format!("#{}", apple.index)));
            let grew = scene.0.geometry.apples[apple.index].position;
            let now = t.translation.as_dvec3();
            lines.push(format!("Truth: {} at {} (grew at {}).", whereabouts(held, in_bin, fallen, falling, in_hand), mm(now), mm(grew)));
            if let Some(h) = by_hand {
                lines.push(format!("A person's hand moved it at {:.1} s.", h.tick as f64 * settings.timestep_s));
            }
            let radius = scene.0.geometry.apples[apple.index].radius;
            let nodes: Vec<String> = graph
                .nodes()
                .filter(|(_, node)| node.apple.is_some() && (node.position.distance(grew) < 2.0 * radius || node.position.distance(now) < 2.0 * radius))
                .map(|(n, node)| {
                    let colour = match node.kind {
                        NodeKind::Apple { colour: AppleNode::Red, .. } => "red",
                        NodeKind::Apple { colour: AppleNode::Blue, .. } => "blue",
                        NodeKind::Position { .. } => "green (done with)",
                    };
                    format!("node {} ({colour}), {:.1} mm from where it is", n.index(), node.position.distance(now) * 1e3)
                })
                .collect();
            lines.push(if nodes.is_empty() { "No graph node stands for it: no frame has shown it yet.".to_owned() } else { format!("Graph: {}.", nodes.join("; ")) });
        }
        _ => {
            *selected = Selected::Nothing;
            return Ok(());
        }
    }
    egui::Window::new(title).anchor(egui::Align2::RIGHT_BOTTOM, [-8.0, -8.0]).resizable(false).collapsible(false).default_width(440.0).show(ctx, |ui| {
        for line in &lines {
            ui.label(line);
        }
        ui.small("Truth is shown for comparison; the planner never reads it. Esc clears.");
    });
    Ok(())
}
