//! Camera panels, as in the paper's Figs. 9, 10 and 13: each arm's colour image with its
//! detections outlined, and its depth image, redrawn when the moment shown changes (at most twice
//! a second while it runs). The panels preview the cameras without noise and without touching the
//! simulation.

use bevy::asset::RenderAssetUsages;
use bevy::prelude::*;
use bevy::render::render_resource::{Extent3d, TextureDimension, TextureFormat};

use crate::scene::ArmRole;
use crate::sensing::{output, preview};

pub(super) fn plugin(app: &mut App) {
    app.add_systems(Startup, spawn_panels).add_systems(Update, refresh_panels);
}

/// Panel width on screen, pixels.
const PANEL_WIDTH: f32 = 240.0;
const REFRESH_S: f32 = 0.5;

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
                .spawn((Feed { role, depth }, ImageNode::new(images.add(image)), Node { width: px(PANEL_WIDTH), height: px(PANEL_WIDTH * aspect), ..default() }))
                .id();
            commands.entity(row).add_child(panel);
        }
    }
}

/// Which moment the panels show and when they were drawn.
#[derive(Default)]
struct PanelClock {
    /// Tick the panels were last drawn at, and when (wall clock).
    drawn: Option<(u64, f32)>,
    /// Tick seen in the previous frame.
    previous: Option<u64>,
}

/// The tick on screen: the replay's moment in playback, else the simulation's clock.
fn shown_tick(world: &World) -> Option<u64> {
    match world.get_resource::<super::playback::Shown>() {
        Some(shown) => shown.0.as_ref().map(|m| m.tick),
        None => Some(world.resource::<crate::sim::SimClock>().tick),
    }
}

/// Redraws the panels when the moment on screen changed: at once when it has held still for a
/// frame (a paused or scrubbed replay, an ended run), else at most every `REFRESH_S` of wall
/// time. Wall time, because a replay's virtual clock does not run.
fn refresh_panels(world: &mut World, mut clock: Local<PanelClock>) {
    let now = world.resource::<Time<Real>>().elapsed_secs();
    let Some(tick) = shown_tick(world) else { return };
    let settled = clock.previous == Some(tick);
    clock.previous = Some(tick);
    let due = match clock.drawn {
        None => true,
        Some((drawn_tick, at)) => drawn_tick != tick && (settled || now - at >= REFRESH_S),
    };
    if !due {
        return;
    }
    clock.drawn = Some((tick, now));
    for role in [ArmRole::Grasp, ArmRole::Search] {
        let shot = preview(world, role);
        let colour = output::outline_detections(&shot.frame, &shot.world_from_camera, &shot.detections);
        let depth = output::depth_colormap(&shot.frame, 0.2, 2.5);
        let mut feeds = world.query::<(&Feed, &ImageNode)>();
        let targets: Vec<(bool, Handle<Image>)> = feeds.iter(world).filter(|(f, _)| f.role == role).map(|(f, n)| (f.depth, n.image.clone())).collect();
        let mut images = world.resource_mut::<Assets<Image>>();
        for (is_depth, handle) in targets {
            if let Some(mut image) = images.get_mut(&handle) {
                let pixels = if is_depth { &depth } else { &colour };
                image.data = Some(pixels.iter().flat_map(|p| [p[0], p[1], p[2], 255]).collect());
            }
        }
    }
}
