//! Camera panels, as in the paper's Figs. 9, 10 and 13: each arm's colour image with its
//! detections outlined, and its depth image. In a run they show the last frame each arm took,
//! as it sensed it, with its number and time; in a replay, both cameras rendered again from the
//! recorded poses of the moment shown. Nothing here touches the simulation.

use bevy::asset::RenderAssetUsages;
use bevy::prelude::*;
use bevy::render::render_resource::{Extent3d, TextureDimension, TextureFormat};

use crate::scene::ArmRole;
use crate::sensing::{Capture, output, preview};

pub(super) fn plugin(app: &mut App) {
    app.add_systems(Startup, spawn_panels);
    if app.world().contains_resource::<super::playback::Player>() {
        app.add_systems(Update, render_replayed_moment);
    } else {
        app.add_systems(Update, show_last_frames);
    }
}

/// Panel width, percent of the window's width (240 pixels in a 1280-pixel window).
const PANEL_WIDTH_VW: f32 = 18.75;
const REFRESH_S: f32 = 0.5;

/// A panel's caption.
#[derive(Component)]
struct FeedLabel(ArmRole);

#[derive(Component)]
struct Feed {
    role: ArmRole,
    depth: bool,
}

fn spawn_panels(mut commands: Commands, mut images: ResMut<Assets<Image>>, scene: Res<crate::sim::CurrentScene>) {
    let column = commands
        .spawn(Node {
            position_type: PositionType::Absolute,
            top: px(8),
            right: px(8),
            flex_direction: FlexDirection::Column,
            row_gap: px(4),
            ..default()
        })
        .id();
    for role in [ArmRole::Search, ArmRole::Grasp] {
        let camera = &scene.0.spec.arms.iter().find(|a| a.role == role).expect("both arms").camera;
        let aspect = camera.height as f32 / camera.width as f32;
        let label = commands
            .spawn((
                FeedLabel(role),
                Text::new(format!("{} arm camera: colour | depth", role.name())),
                TextFont { font_size: FontSize::Px(13.0), ..default() },
                TextColor(Color::srgb(0.05, 0.05, 0.08)),
            ))
            .id();
        commands.entity(column).add_child(label);
        let row = commands.spawn(Node { flex_direction: FlexDirection::Row, column_gap: px(4), ..default() }).id();
        commands.entity(column).add_child(row);
        for depth in [false, true] {
            let image = Image::new(
                Extent3d { width: camera.width, height: camera.height, depth_or_array_layers: 1 },
                TextureDimension::D2,
                vec![0; (camera.width * camera.height * 4) as usize],
                TextureFormat::Rgba8UnormSrgb,
                RenderAssetUsages::default(),
            );
            let panel = commands
                .spawn((Feed { role, depth }, ImageNode::new(images.add(image)), Node { width: vw(PANEL_WIDTH_VW), aspect_ratio: Some(1.0 / aspect), ..default() }))
                .id();
            commands.entity(row).add_child(panel);
        }
    }
}

/// Draws a capture into its role's two panels.
fn draw(world: &mut World, shot: &Capture) {
    let colour = output::outline_detections(&shot.frame, &shot.world_from_camera, &shot.detections);
    let depth = output::depth_colormap(&shot.frame, 0.2, 2.5);
    let mut feeds = world.query::<(&Feed, &ImageNode)>();
    let targets: Vec<(bool, Handle<Image>)> = feeds.iter(world).filter(|(f, _)| f.role == shot.role).map(|(f, n)| (f.depth, n.image.clone())).collect();
    let mut images = world.resource_mut::<Assets<Image>>();
    for (is_depth, handle) in targets {
        if let Some(mut image) = images.get_mut(&handle) {
            let pixels = if is_depth { &depth } else { &colour };
            image.data = Some(pixels.iter().flat_map(|p| [p[0], p[1], p[2], 255]).collect());
        }
    }
}

fn set_label(world: &mut World, role: ArmRole, text: String) {
    let mut labels = world.query::<(&FeedLabel, &mut Text)>();
    for (label, mut t) in labels.iter_mut(world) {
        if label.0 == role && t.0 != text {
            t.0.clone_from(&text);
        }
    }
}

/// A run: each arm's last frame, as it sensed it (noise and all), with its number and time.
/// Nothing is rendered for the panels.
fn show_last_frames(world: &mut World, mut shown: Local<[Option<u64>; 2]>) {
    for (k, role) in [ArmRole::Grasp, ArmRole::Search].into_iter().enumerate() {
        let Some(shot) = crate::fsm::last_frame(world, role).filter(|s| shown[k] != Some(s.index)).cloned() else { continue };
        shown[k] = Some(shot.index);
        draw(world, &shot);
        let tick = world.resource::<crate::sim::EventLog>().0.iter().rev().find(|e| matches!(&e.event, crate::sim::Event::Frame { camera, frame, .. } if *camera == role.name() && *frame == shot.index)).map(|e| e.tick);
        let settings = world.resource::<crate::sim::SimSettings>();
        let at = tick.map_or_else(String::new, |t| format!(" at t = {:.1} s", t as f64 * settings.timestep_s));
        set_label(world, role, format!("{} arm: frame {}{at} | colour, depth", role.name(), shot.index));
    }
}

/// A replay: both cameras rendered (without noise) from the recorded poses of the moment shown,
/// when it changed: at once when it has held still for a frame (paused or scrubbed), else at
/// most every `REFRESH_S` of wall time while it plays.
fn render_replayed_moment(world: &mut World, mut drawn: Local<Option<(u64, std::time::Instant)>>, mut previous: Local<Option<u64>>) {
    let Some(tick) = world.resource::<super::playback::Shown>().0.as_ref().map(|m| m.tick) else { return };
    let settled = *previous == Some(tick);
    *previous = Some(tick);
    let due = drawn.is_none_or(|(t, at)| t != tick && (settled || at.elapsed().as_secs_f32() >= REFRESH_S));
    if !due {
        return;
    }
    *drawn = Some((tick, std::time::Instant::now()));
    for role in [ArmRole::Grasp, ArmRole::Search] {
        let shot = preview(world, role);
        draw(world, &shot);
        set_label(world, role, format!("{} arm camera at tick {tick}: colour | depth", role.name()));
    }
}
