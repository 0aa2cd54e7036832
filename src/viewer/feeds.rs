//! Camera panels, as in the paper's Figs. 9, 10 and 13: each arm's colour image with its
//! detections outlined, and its depth image, refreshed twice a second. The panels preview the
//! cameras without noise and without touching the simulation.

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

fn refresh_panels(world: &mut World, mut since: Local<Option<f32>>) {
    let now = world.resource::<Time>().elapsed_secs();
    if since.is_some_and(|t| now - t < REFRESH_S) {
        return;
    }
    *since = Some(now);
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
