//! A free orbit camera: left-drag orbits, right- or middle-drag pans, the wheel zooms. Keys 1 and
//! 2 look through G's and S's camera instead (following it as the arm moves); R goes back to the
//! orbit as it was at the start.

use bevy::input::mouse::{AccumulatedMouseMotion, AccumulatedMouseScroll, MouseScrollUnit};
use bevy::prelude::*;

use crate::scene::ArmRole;
use crate::sim::CurrentScene;

pub(super) fn plugin(app: &mut App) {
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
    pointer.ray = window.cursor_position().and_then(|cursor| camera.viewport_to_world(at, cursor).ok());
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

/// Puts the view where the chosen arm's camera is. The camera's optical frame looks along +Z
/// with +Y down; a Bevy camera looks along −Z with +Y up: a half turn about X between them.
fn follow_arm(from: Res<ViewFrom>, arms: Query<&crate::robot::Arm>, mut cameras: Query<&mut Transform, With<OrbitCamera>>) {
    let ViewFrom::Arm(role) = *from else { return };
    let Some(arm) = arms.iter().find(|a| a.role == role) else { return };
    let (_, rotation, translation) = arm.world_from_camera.to_scale_rotation_translation();
    for mut transform in &mut cameras {
        transform.translation = translation.as_vec3();
        transform.rotation = rotation.as_quat() * Quat::from_rotation_x(std::f32::consts::PI);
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

fn spawn_camera_and_light(mut commands: Commands, scene: Res<CurrentScene>, quality: Res<super::Quality>) {
    // Frame the arms and the tree, from behind and above the arms.
    let scene = &scene.0;
    let mut points: Vec<Vec3> = scene.spec.arms.iter().map(|a| a.base.position.as_vec3()).collect();
    points.extend(scene.geometry.branches.iter().flat_map(|b| [b.a.as_vec3(), b.b.as_vec3()]));
    let (lo, hi) = points.iter().fold((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    let orbit = OrbitCamera { focus: (lo + hi) / 2.0, distance: ((hi - lo).length() * 1.25).max(3.4), yaw: -1.85, pitch: 0.35 };
    let low = *quality == super::Quality::Low;
    commands.spawn((Camera3d::default(), orbit.transform(), HomeOrbit(orbit.clone()), orbit, if low { Msaa::Off } else { Msaa::Sample4 }));
    commands.spawn((
        DirectionalLight { illuminance: 9000.0, shadow_maps_enabled: !low, ..default() },
        Transform::from_xyz(1.0, -2.0, 4.0).looking_at(Vec3::ZERO, Vec3::Z),
    ));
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
