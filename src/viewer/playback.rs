//! `pomona replay FILE`: a recording played in the viewer from its records, never simulated
//! again. The scene is spawned as for a run, but no fixed tick runs: each frame puts the arms
//! and apples where the timeline says ([`Timeline`]) and draws the graph of that moment. The
//! camera panels render the recorded poses.
//!
//! Contacts flash where they touched, as in a run (for recordings that logged where).
//!
//! Keys: Space play/pause; Right/Left one tick (with Shift one second); Up/Down speed ×2/÷2;
//! Home/End; P, H, C, S the next pick, HPIRC attempt, contact, state change. The timeline at the
//! bottom is a slider to drag, with the same buttons.

use std::sync::Arc;

use bevy::prelude::*;

use crate::replay::timeline::{Moment, Timeline};
use crate::robot::Arm;
use crate::scene::layout::PartKind;
use crate::world::WorldPart;

/// The timeline, where it stands and how it plays.
#[derive(Resource)]
pub(super) struct Player {
    pub timeline: Arc<Timeline>,
    /// Tick index shown.
    pub at: usize,
    pub playing: bool,
    /// Ticks per frame (at 60 frames a second, 1 is real time); below 1, frames per tick.
    pub speed: f32,
    progress: f32,
    shown: Option<usize>,
    /// What the last jump looked for and whether it found it.
    pub note: String,
}

impl Player {
    pub fn new(timeline: Arc<Timeline>, at: usize) -> Self {
        Self { timeline, at, playing: false, speed: 1.0, progress: 0.0, shown: None, note: String::new() }
    }
}

/// The moment shown, for drawing.
#[derive(Resource, Default)]
pub(super) struct Shown(pub Option<Moment>);

pub(super) fn plugin(app: &mut App) {
    app.init_resource::<Shown>()
        .add_systems(Update, (controls.run_if(not(bevy_egui::input::egui_wants_any_keyboard_input)), advance, show, place_links).chain())
        .add_systems(Update, (draw_graph, draw_contacts).after(show))
        .add_systems(bevy_egui::EguiPrimaryContextPass, (timeline_panel, update_hud));
}

/// The timeline as a slider to drag, with the play and jump buttons.
fn timeline_panel(mut contexts: bevy_egui::EguiContexts, mut player: ResMut<Player>) -> Result {
    use bevy_egui::egui;
    let ctx = contexts.ctx_mut()?;
    let last = player.timeline.len().saturating_sub(1);
    let width = ctx.content_rect().width() - 24.0;
    egui::Window::new("timeline").title_bar(false).resizable(false).anchor(egui::Align2::CENTER_BOTTOM, [0.0, -8.0]).fixed_size([width, 24.0]).show(ctx, |ui| {
        ui.horizontal(|ui| {
            if ui.button(if player.playing { "pause" } else { "play" }).clicked() {
                player.playing = !player.playing;
            }
            let mut at = player.at;
            ui.spacing_mut().slider_width = (width - 420.0).max(100.0);
            if ui.add(egui::Slider::new(&mut at, 0..=last).text("tick")).changed() {
                player.at = at;
            }
            for (kind, what) in [("grasp", "pick"), ("hpirc", "HPIRC"), ("contact", "contact"), ("state", "state")] {
                if ui.button(format!("next {what}")).clicked() {
                    jump(&mut player, kind, what);
                }
            }
        });
    });
    Ok(())
}

/// Moves to the next tick with an event of `kind`, and says so.
fn jump(player: &mut Player, kind: &str, what: &str) {
    match player.timeline.next_event(player.at, kind) {
        Some(k) => {
            player.at = k;
            player.note = format!("next {what}: tick {}", player.timeline.recording.ticks[k].tick);
        }
        None => player.note = format!("no {what} after this"),
    }
}

fn controls(keys: Res<ButtonInput<KeyCode>>, mut player: ResMut<Player>) {
    let last = player.timeline.len().saturating_sub(1);
    let step = if keys.pressed(KeyCode::ShiftLeft) || keys.pressed(KeyCode::ShiftRight) { 60 } else { 1 };
    if keys.just_pressed(KeyCode::Space) {
        player.playing = !player.playing;
    }
    if keys.just_pressed(KeyCode::ArrowRight) {
        player.at = (player.at + step).min(last);
    }
    if keys.just_pressed(KeyCode::ArrowLeft) {
        player.at = player.at.saturating_sub(step);
    }
    if keys.just_pressed(KeyCode::ArrowUp) {
        player.speed = (player.speed * 2.0).min(64.0);
    }
    if keys.just_pressed(KeyCode::ArrowDown) {
        player.speed = (player.speed / 2.0).max(1.0 / 8.0);
    }
    if keys.just_pressed(KeyCode::Home) {
        player.at = 0;
    }
    if keys.just_pressed(KeyCode::End) {
        player.at = last;
    }
    for (key, kind, what) in [(KeyCode::KeyP, "grasp", "pick"), (KeyCode::KeyH, "hpirc", "HPIRC attempt"), (KeyCode::KeyC, "contact", "contact"), (KeyCode::KeyS, "state", "state change")] {
        if keys.just_pressed(key) {
            jump(&mut player, kind, what);
        }
    }
}

fn advance(mut player: ResMut<Player>) {
    if !player.playing {
        return;
    }
    player.progress += player.speed;
    let whole = player.progress.floor();
    player.progress -= whole;
    let last = player.timeline.len().saturating_sub(1);
    player.at = (player.at + whole as usize).min(last);
    if player.at == last {
        player.playing = false;
    }
}

/// Puts the arms and apples where the moment has them.
fn show(
    mut player: ResMut<Player>,
    mut shown: ResMut<Shown>,
    mut arms: Query<&mut Arm>,
    mut parts: Query<(&WorldPart, &mut Transform, Option<&crate::world::platform::OnPlatform>)>,
    scene: Res<crate::sim::CurrentScene>,
    platform: Option<ResMut<crate::world::platform::Platform>>,
    mut tree: ResMut<crate::world::hand::TreeBends>,
    swings: Res<crate::world::foliage::LeafSwings>,
    mut turns_shown: Local<usize>,
    mut leaves_shown: Local<crate::replay::timeline::Swings>,
) {
    if player.shown == Some(player.at) {
        return;
    }
    let Some(moment) = player.timeline.moment(player.at) else { return };
    // Branches a hand pushed aside, as they were at this moment.
    let turns = player.timeline.branch_turns(player.at);
    if turns.len() != *turns_shown {
        tree.bends.straighten();
        for (_, (branch, turn)) in turns {
            tree.bends.turn(&scene.0.geometry, *branch, glam::DQuat::from_array(turn.map(f64::from)));
        }
        for (part, mut transform, _) in &mut parts {
            if let Some(pose) = tree.pose_now(part.kind) {
                *transform = crate::world::pose_to_transform(pose);
            }
        }
        *turns_shown = turns.len();
    }
    if let Some(mut platform) = platform {
        // For the HUD: the stop the platform is at, or last left.
        platform.stop = platform.stops.iter().rposition(|s| *s <= moment.platform_m + 1e-9).unwrap_or(0);
        platform.at_m = moment.platform_m;
    }
    for mut arm in &mut arms {
        let carried = crate::scene::layout::carried_base(moment.platform_m, &scene.0.spec.arms[arm.index].world_from_base());
        if arm.world_from_base != carried {
            arm.world_from_base = carried;
            arm.update_poses();
        }
        if let Some(record) = moment.arms.iter().find(|r| r.role == arm.role.name()) {
            // A recording's joints are ones the arm had; `place_arm_links` is not running, so the
            // link transforms are written below.
            let _ = arm.set_joints(&record.q);
        }
    }
    for (part, mut transform, on) in &mut parts {
        match part.kind {
            PartKind::Pedestal(_) | PartKind::BinWall(_) => {
                if let Some(on) = on {
                    transform.translation = on.rest + Vec3::X * moment.platform_m as f32;
                }
            }
            PartKind::Apple(i) => {
                if let Some((t, r)) = moment.apples.get(i) {
                    transform.translation = Vec3::from(*t);
                    transform.rotation = Quat::from_array(*r);
                }
            }
            // Leaves swung aside then, and those swung when last shown (back at rest now).
            PartKind::Leaf(i) if moment.leaves.contains_key(&i) || leaves_shown.contains_key(&i) => {
                let swing = moment.leaves.get(&i).map_or(glam::DQuat::IDENTITY, |q| glam::DQuat::from_array(q.map(f64::from)).normalize());
                if let Some(rest) = tree.pose_now(part.kind) {
                    *transform = crate::world::pose_to_transform(swings.foliage.swung_pose(i, rest, swing));
                }
            }
            _ => {}
        }
    }
    *leaves_shown = moment.leaves.clone();
    player.shown = Some(player.at);
    shown.0 = Some(moment);
}

/// The arms' link bodies follow their arm's joints (as `robot::plugin` does in a run).
fn place_links(arms: Query<&Arm, Changed<Arm>>, mut transforms: Query<&mut Transform, (With<crate::robot::ArmLink>, Without<WorldPart>)>) {
    for arm in &arms {
        let poses = crate::robot::kinematics::link_poses(&arm.model, &arm.q);
        for (pose, entity) in poses.iter().zip(&arm.links) {
            if let Ok(mut transform) = transforms.get_mut(*entity) {
                *transform = crate::robot::affine_to_transform(&(arm.world_from_base * *pose));
            }
        }
    }
}

/// The contacts that began in the last [`FLASH_S`](super::overlays::FLASH_S) before the
/// moment shown, flashed where they touched as in a run.
fn draw_contacts(player: Res<Player>, settings: Res<crate::sim::SimSettings>, mut gizmos: Gizmos) {
    let window = (super::overlays::FLASH_S / settings.timestep_s).round() as usize;
    for (k, point, wood) in player.timeline.contacts_near(player.at, window) {
        super::overlays::flash(&mut gizmos, Vec3::from_array(point), (player.at - k) as f32 / window as f32, wood);
    }
}

const RED: Color = Color::srgb(0.95, 0.1, 0.1);
const BLUE: Color = Color::srgb(0.15, 0.35, 1.0);
const GREEN: Color = Color::srgb(0.1, 0.85, 0.2);

/// The graph of the moment: nodes coloured as in the paper, connectivity edges green,
/// visibility edges red; S's trees as the live viewer draws them.
fn draw_graph(shown: Res<Shown>, mut gizmos: Gizmos) {
    let Some(moment) = &shown.0 else { return };
    let graph = &moment.graph;
    for ((a, b), (kind, _)) in &graph.edges {
        let (Some(pa), Some(pb)) = (graph.nodes.get(a), graph.nodes.get(b)) else { continue };
        let colour = if kind == "visibility" { RED.with_alpha(0.7) } else { GREEN.with_alpha(0.8) };
        gizmos.line(Vec3::from_array(pa.1.map(|v| v as f32)), Vec3::from_array(pb.1.map(|v| v as f32)), colour);
    }
    for (kind, p) in graph.nodes.values() {
        let colour = match kind.as_str() {
            "red_apple" => RED,
            "blue_apple" => BLUE,
            _ => GREEN,
        };
        gizmos.sphere(Isometry3d::from_translation(Vec3::from_array(p.map(|v| v as f32))), 0.02, colour);
    }
    if let Some(trees) = graph.trees.view() {
        super::graph::draw_trees(trees, &mut gizmos);
    }
}

fn update_hud(mut contexts: bevy_egui::EguiContexts, player: Res<Player>, shown: Res<Shown>) -> Result {
    let Some(moment) = &shown.0 else { return Ok(()) };
    let dt = player.timeline.recording.header.timestep_s;
    let last = player.timeline.recording.ticks.last().map_or(0, |t| t.tick);
    let bar_width = 30;
    let filled = (player.at * bar_width) / player.timeline.len().max(1);
    let bar: String = (0..bar_width).map(|i| if i < filled { '=' } else if i == filled { '|' } else { '-' }).collect();
    let text = format!(
        "REPLAY {} (seed {}, {})\n[{bar}]\ntick {} of {last}, t = {:.2} s, {} x{}\nG {} | S {} | {} picked\ngraph: {} nodes | {}\nSpace play/pause, Left/Right tick (Shift: 1 s)\nUp/Down speed, Home/End\nP/H/C/S: next pick/HPIRC/contact/state",
        player.timeline.recording.header.scene_path,
        player.timeline.recording.header.seed,
        player.timeline.recording.header.strategy,
        moment.tick,
        moment.tick as f64 * dt,
        if player.playing { "playing" } else { "paused" },
        player.speed,
        moment.grasp_state,
        moment.search_state,
        moment.picked,
        moment.graph.nodes.len(),
        player.note,
    );
    super::hud::show_hud(contexts.ctx_mut()?, "timeline text", &text);
    Ok(())
}
