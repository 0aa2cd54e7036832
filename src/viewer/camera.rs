//! A free orbit camera: left-drag orbits, right- or middle-drag pans, the wheel zooms. Keys 1 and
//! 2 look through G's and S's camera instead (following it as the arm moves); R goes back to the
//! orbit as it was at the start.

use bevy::input::mouse::{AccumulatedMouseMotion, AccumulatedMouseScroll, MouseScrollUnit};
use bevy::prelude::*;

use crate::scene::ArmRole;
use crate::sim::CurrentScene;

pub(super) fn plugin(app: &mut App) {
    // The camera that draws into the window hosts the panels, whichever camera draws the scene.
    app.world_mut().get_resource_or_init::<bevy_egui::EguiGlobalSettings>().auto_create_primary_context = false;
    app.add_systems(Update, fit_scaled_target).add_systems(bevy_egui::EguiPrimaryContextPass, show_scaled_target);
    app.init_resource::<ViewFrom>().init_resource::<PointerRay>().init_resource::<PointerTaken>().add_systems(Startup, spawn_camera_and_light).add_systems(
        Update,
        (
            // The pointer's ray first, from the view as drawn, so tools can take the mouse
            // before the orbit does.
            aim_pointer,
            choose_view.run_if(not(bevy_egui::input::egui_wants_any_keyboard_input)),
            // Ctrl with the mouse is the sandbox's hand, not the camera.
            orbit.run_if(not(bevy_egui::input::egui_wants_any_pointer_input)).run_if(|v: Res<ViewFrom>| *v == ViewFrom::Orbit).run_if(|k: Res<ButtonInput<KeyCode>>| !k.any_pressed([KeyCode::ControlLeft, KeyCode::ControlRight])).run_if(|t: Res<PointerTaken>| !t.0),
            follow_arm,
        )
            .chain(),
    );
}

/// Set while a tool has the mouse (the editor's gizmo being dragged): the view stays put.
#[derive(Resource, Debug, Default)]
pub(super) struct PointerTaken(pub bool);

/// The ray under the mouse pointer, in the world (None when the pointer is off the window or
/// over a panel), and the view's forward direction.
#[derive(Resource, Debug, Default)]
pub(super) struct PointerRay {
    pub ray: Option<Ray3d>,
    pub forward: Vec3,
}

pub(super) fn aim_pointer(
    windows: Query<&Window, With<bevy::window::PrimaryWindow>>,
    cameras: Query<(&Camera, &GlobalTransform), With<OrbitCamera>>,
    over_panel: Res<bevy_egui::input::EguiWantsInput>,
    mut pointer: ResMut<PointerRay>,
) {
    pointer.ray = None;
    let (Ok(window), Ok((camera, at))) = (windows.single(), cameras.single()) else { return };
    pointer.forward = at.forward().as_vec3();
    if over_panel.wants_any_pointer_input() {
        return;
    }
    pointer.ray = window.cursor_position().and_then(|cursor| camera.viewport_to_world(at, cursor_in_view(window, camera, cursor)).ok());
}

/// What the 3D view looks from.
#[derive(Resource, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) enum ViewFrom {
    #[default]
    Orbit,
    /// Through an arm's camera, as it moves.
    Arm(ArmRole),
}

impl ViewFrom {
    /// From `--look-through`: `grasp`, `search`, or the orbit.
    pub(super) fn named(arm: Option<&str>) -> Self {
        match arm {
            Some("grasp") => ViewFrom::Arm(ArmRole::Grasp),
            Some("search") => ViewFrom::Arm(ArmRole::Search),
            _ => ViewFrom::Orbit,
        }
    }
}

/// The orbit the view starts from, which R goes back to.
#[derive(Component, Clone, Debug)]
struct HomeOrbit(OrbitCamera);

fn choose_view(keys: Res<ButtonInput<KeyCode>>, mut from: ResMut<ViewFrom>, mut cameras: Query<(&mut OrbitCamera, &HomeOrbit, &mut Transform)>) {
    if keys.just_pressed(KeyCode::Digit1) {
        *from = ViewFrom::Arm(ArmRole::Grasp);
    }
    if keys.just_pressed(KeyCode::Digit2) {
        *from = ViewFrom::Arm(ArmRole::Search);
    }
    if keys.just_pressed(KeyCode::KeyR) {
        *from = ViewFrom::Orbit;
        for (mut cam, home, mut transform) in &mut cameras {
            *cam = home.0.clone();
            *transform = cam.transform();
        }
    }
}

/// Puts the view where the chosen arm's camera is, with that camera's vertical field of view
/// (the orbit has Bevy's 45°). The camera's optical frame looks along +Z with +Y down; a Bevy
/// camera looks along −Z with +Y up: a half turn about X between them.
fn follow_arm(from: Res<ViewFrom>, scene: Res<CurrentScene>, arms: Query<&crate::robot::Arm>, mut cameras: Query<(&mut Transform, &mut Projection), With<OrbitCamera>>) {
    let fov = match *from {
        ViewFrom::Orbit => std::f32::consts::FRAC_PI_4,
        ViewFrom::Arm(role) => scene.0.spec.arms.iter().find(|a| a.role == role).map_or(std::f32::consts::FRAC_PI_4, |a| a.camera.vfov_deg().to_radians() as f32),
    };
    let pose = match *from {
        ViewFrom::Arm(role) => arms.iter().find(|a| a.role == role).map(|arm| arm.world_from_camera.to_scale_rotation_translation()),
        ViewFrom::Orbit => None,
    };
    for (mut transform, mut projection) in &mut cameras {
        if let Projection::Perspective(p) = &mut *projection
            && p.fov != fov
        {
            p.fov = fov;
        }
        if let Some((_, rotation, translation)) = pose {
            transform.translation = translation.as_vec3();
            transform.rotation = rotation.as_quat() * Quat::from_rotation_x(std::f32::consts::PI);
        }
    }
}

/// Where the camera looks and from how far; Z is up.
#[derive(Component, Clone, Debug)]
pub struct OrbitCamera {
    pub focus: Vec3,
    pub distance: f32,
    /// Angle about Z, radians.
    pub yaw: f32,
    /// Angle above the horizontal, radians.
    pub pitch: f32,
}

impl OrbitCamera {
    fn transform(&self) -> Transform {
        let dir = Vec3::new(self.pitch.cos() * self.yaw.cos(), self.pitch.cos() * self.yaw.sin(), self.pitch.sin());
        Transform::from_translation(self.focus + dir * self.distance).looking_at(self.focus, Vec3::Z)
    }
}

/// With `--quality low` the scene is drawn in at most this many pixels, then stretched to fill
/// the window (a software rasterizer's time goes with the pixels it shades): 448×280 for a
/// 1280×800 window, a scale of 0.35.
const LOW_RENDER_PIXELS: f32 = 448.0 * 280.0;

/// The image the scene is drawn into at low quality, shown across the window under the panels.
#[derive(Resource, Debug)]
struct ScaledTarget {
    image: Handle<Image>,
    texture: bevy_egui::egui::TextureId,
}

/// Paints the low-quality image across the window, beneath every panel.
fn show_scaled_target(target: Option<Res<ScaledTarget>>, mut contexts: bevy_egui::EguiContexts) -> Result {
    use bevy_egui::egui;
    let Some(target) = target else { return Ok(()) };
    let ctx = contexts.ctx_mut()?;
    let whole = egui::Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0));
    ctx.layer_painter(egui::LayerId::background()).image(target.texture, ctx.content_rect(), whole, egui::Color32::WHITE);
    Ok(())
}

fn scaled_size(window: &Window) -> (u32, u32) {
    let scale = (LOW_RENDER_PIXELS / (window.physical_width() * window.physical_height()).max(1) as f32).sqrt().min(1.0);
    let scaled = |n: u32| ((n as f32 * scale).round() as u32).max(1);
    (scaled(window.physical_width()), scaled(window.physical_height()))
}

fn spawn_camera_and_light(
    mut commands: Commands,
    scene: Res<CurrentScene>,
    quality: Res<super::Quality>,
    windows: Query<&Window, With<bevy::window::PrimaryWindow>>,
    mut images: ResMut<Assets<Image>>,
    mut textures: ResMut<bevy_egui::EguiUserTextures>,
) {
    // Frame the arms and the tree, from behind and above the arms.
    let scene = &scene.0;
    let mut points: Vec<Vec3> = scene.spec.arms.iter().map(|a| a.base.position.as_vec3()).collect();
    points.extend(scene.geometry.branches.iter().flat_map(|b| [b.a.as_vec3(), b.b.as_vec3()]));
    let (lo, hi) = points.iter().fold((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    let orbit = OrbitCamera { focus: (lo + hi) / 2.0, distance: ((hi - lo).length() * 1.25).max(3.4), yaw: -1.85, pitch: 0.35 };
    let low = *quality == super::Quality::Low;
    let mut camera = commands.spawn((Camera3d::default(), orbit.transform(), HomeOrbit(orbit.clone()), orbit, if low { Msaa::Off } else { Msaa::Sample4 }));
    match windows.single() {
        Ok(window) if low => {
            let (w, h) = scaled_size(window);
            let mut image = Image::new_target_texture(w, h, bevy::render::render_resource::TextureFormat::Rgba8UnormSrgb, None);
            // Stretched pixel for pixel: thin lines keep their colours.
            image.sampler = bevy::image::ImageSampler::nearest();
            let image = images.add(image);
            camera.insert(bevy::camera::RenderTarget::Image(image.clone().into()));
            // The window's own camera shows the image under the panels. On its own render
            // layer, so the scene's gizmos are not drawn a second time, flat.
            commands.spawn((
                Camera2d,
                Camera { order: 1, clear_color: ClearColorConfig::None, ..default() },
                Msaa::Off,
                bevy::camera::visibility::RenderLayers::layer(1),
                bevy_egui::PrimaryEguiContext,
            ));
            let texture = textures.add_image(bevy_egui::EguiTextureHandle::Strong(image.clone()));
            commands.insert_resource(ScaledTarget { image, texture });
        }
        _ => {
            camera.insert(bevy_egui::PrimaryEguiContext);
        }
    }
    commands.spawn((
        DirectionalLight { illuminance: 9000.0, shadow_maps_enabled: !low, ..default() },
        Transform::from_xyz(1.0, -2.0, 4.0).looking_at(Vec3::ZERO, Vec3::Z),
    ));
}

/// Keeps the low-quality image at its share of the window as the window is resized.
fn fit_scaled_target(target: Option<Res<ScaledTarget>>, windows: Query<&Window, With<bevy::window::PrimaryWindow>>, mut images: ResMut<Assets<Image>>) {
    let (Some(target), Ok(window)) = (target, windows.single()) else { return };
    let (w, h) = scaled_size(window);
    if let Some(image) = images.get(&target.image)
        && (image.width(), image.height()) != (w, h)
        && let Some(mut image) = images.get_mut(&target.image)
    {
        image.resize(bevy::render::render_resource::Extent3d { width: w, height: h, depth_or_array_layers: 1 });
    }
}

/// `cursor` (window coordinates) in the coordinates of `camera`'s viewport, which is smaller
/// than the window when the scene is drawn at a reduced scale.
pub(super) fn cursor_in_view(window: &Window, camera: &Camera, cursor: Vec2) -> Vec2 {
    let view = camera.logical_viewport_size().unwrap_or(window.size());
    cursor * view / window.size().max(Vec2::ONE)
}

pub(super) fn orbit(
    buttons: Res<ButtonInput<MouseButton>>,
    motion: Res<AccumulatedMouseMotion>,
    scroll: Res<AccumulatedMouseScroll>,
    mut cameras: Query<(&mut OrbitCamera, &mut Transform)>,
) {
    for (mut cam, mut transform) in &mut cameras {
        let delta = motion.delta;
        if buttons.pressed(MouseButton::Left) {
            cam.yaw -= delta.x * 0.005;
            cam.pitch = (cam.pitch + delta.y * 0.005).clamp(-1.5, 1.5);
        }
        if buttons.pressed(MouseButton::Right) || buttons.pressed(MouseButton::Middle) {
            let scale = cam.distance * 0.0015;
            let right = transform.right();
            let up = transform.up();
            cam.focus += (-right * delta.x + up * delta.y) * scale;
        }
        let lines = match scroll.unit {
            MouseScrollUnit::Line => scroll.delta.y,
            MouseScrollUnit::Pixel => scroll.delta.y / 40.0,
        };
        cam.distance = (cam.distance * (1.0 - lines * 0.1)).clamp(0.2, 30.0);
        *transform = cam.transform();
    }
}
