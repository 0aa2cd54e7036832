//! Camera panels, as in the paper's Figs. 9, 10 and 13: each arm's colour image with its
//! detections outlined, and its depth image. In a run they show the last frame each arm took,
//! as it sensed it, with its number and time; in a replay, both cameras rendered again from the
//! recorded poses of the moment shown. Nothing here touches the simulation.

use bevy::asset::RenderAssetUsages;
use bevy::prelude::*;
use bevy::render::render_resource::{Extent3d, TextureDimension, TextureFormat};

use bevy_egui::{EguiContexts, EguiPrimaryContextPass, EguiTextureHandle, EguiUserTextures, egui};

use crate::scene::ArmRole;
use crate::sensing::{Capture, output, preview};

pub(super) fn plugin(app: &mut App) {
    app.add_systems(Startup, spawn_panels).add_systems(EguiPrimaryContextPass, show_panels);
    if app.world().contains_resource::<super::playback::Player>() {
        app.add_systems(Update, render_replayed_moment);
    } else {
        app.add_systems(Update, show_last_frames);
    }
}

/// Panel width, share of the window's width (240 pixels in a 1280-pixel window).
const PANEL_WIDTH_SHARE: f32 = 0.1875;
const REFRESH_S: f32 = 0.5;

/// One arm's two panels: the images drawn into, egui's names for them, and the caption.
struct Panel {
    role: ArmRole,
    colour: (Handle<Image>, egui::TextureId),
    depth: (Handle<Image>, egui::TextureId),
    /// Image height over width.
    aspect: f32,
    label: String,
}

/// The panels, S's above G's.
#[derive(Resource)]
struct Panels(Vec<Panel>);

fn spawn_panels(mut commands: Commands, mut images: ResMut<Assets<Image>>, mut textures: ResMut<EguiUserTextures>, scene: Res<crate::sim::CurrentScene>) {
    let panels = [ArmRole::Search, ArmRole::Grasp]
        .into_iter()
        .map(|role| {
            let camera = &scene.0.spec.arms.iter().find(|a| a.role == role).expect("both arms").camera;
            let mut blank = || {
                let image = Image::new(
                    Extent3d { width: camera.width, height: camera.height, depth_or_array_layers: 1 },
                    TextureDimension::D2,
                    vec![0; (camera.width * camera.height * 4) as usize],
                    TextureFormat::Rgba8UnormSrgb,
                    RenderAssetUsages::default(),
                );
                let handle = images.add(image);
                let id = textures.add_image(EguiTextureHandle::Strong(handle.clone()));
                (handle, id)
            };
            let (colour, depth) = (blank(), blank());
            Panel { role, colour, depth, aspect: camera.height as f32 / camera.width as f32, label: format!("{} arm camera: colour | depth", role.name()) }
        })
        .collect();
    commands.insert_resource(Panels(panels));
}

/// Top right: each arm's caption, then its colour and depth images side by side.
fn show_panels(mut contexts: EguiContexts, panels: Res<Panels>) -> Result {
    let ctx = contexts.ctx_mut()?;
    let width = ctx.content_rect().width() * PANEL_WIDTH_SHARE;
    egui::Area::new(egui::Id::new("camera panels")).anchor(egui::Align2::RIGHT_TOP, [-8.0, 8.0]).interactable(false).show(ctx, |ui| {
        ui.spacing_mut().item_spacing = egui::vec2(4.0, 4.0);
        for panel in &panels.0 {
            ui.label(egui::RichText::new(&panel.label).size(13.0).color(egui::Color32::from_rgb(13, 13, 20)));
            ui.horizontal(|ui| {
                for (_, id) in [&panel.colour, &panel.depth] {
                    ui.image((*id, egui::vec2(width, width * panel.aspect)));
                }
            });
        }
    });
    Ok(())
}

/// Draws a capture into its role's two panels.
fn draw(world: &mut World, shot: &Capture) {
    let colour = output::outline_detections(&shot.frame, &shot.world_from_camera, &shot.detections);
    let depth = output::depth_colormap(&shot.frame, 0.2, 2.5);
    let Some(panel) = world.resource::<Panels>().0.iter().find(|p| p.role == shot.role) else { return };
    let targets = [(panel.colour.0.clone(), colour), (panel.depth.0.clone(), depth)];
    let mut images = world.resource_mut::<Assets<Image>>();
    for (handle, pixels) in targets {
        if let Some(mut image) = images.get_mut(&handle) {
            image.data = Some(pixels.iter().flat_map(|p| [p[0], p[1], p[2], 255]).collect());
        }
    }
}

fn set_label(world: &mut World, role: ArmRole, text: String) {
    if let Some(panel) = world.resource_mut::<Panels>().0.iter_mut().find(|p| p.role == role) {
        panel.label = text;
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
