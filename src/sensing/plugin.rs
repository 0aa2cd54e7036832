//! Gathers the scene's surfaces for the cameras and renders an arm's view. The tree, bin, ground
//! and pedestals stand still, so their BVH is built once, and again only after a hand pushed a
//! branch; apples and arm links are gathered from their bodies at each capture.

use std::sync::Arc;

use bevy::prelude::*;
use glam::DAffine3;

use super::camera::{DepthRange, Frame};
use super::classify::{PixelClass, classify, readings};
use super::detect::{Detection, detect};
use super::nearest::NearestDepth;
use super::surfaces::{ApplePose, LinkPose, Surface, Surfaces, SurfaceLayer, assemble, bent_static_layer, noise_seed, render_camera, static_layer};
use crate::sim::{CurrentScene, SimRng};
use crate::robot::{Arm, ArmLink};
use crate::scene::layout::{PartKind, Pose};
use crate::scene::ArmRole;
use crate::world::WorldPart;

pub fn plugin(app: &mut App) {
    let scene = app.world().resource::<CurrentScene>().0.clone();
    app.insert_resource(StaticSurfaces { layer: static_layer(&scene.spec, &scene.geometry), turns: 0, swung: None }).init_resource::<SensorFrames>();
}

/// The static layer, as of this many turns of hands on the tree's branches, and the same with
/// the swung leaves where they are, as of that version of the swings.
#[derive(Resource, Debug)]
struct StaticSurfaces {
    layer: Arc<SurfaceLayer>,
    turns: u64,
    swung: Option<(u64, Arc<SurfaceLayer>)>,
}

/// Frames rendered so far by each arm's camera: numbers each frame's noise draw.
#[derive(Resource, Debug, Default)]
pub struct SensorFrames {
    pub grasp: u64,
    pub search: u64,
}

/// The surfaces as they are now in `world`.
pub fn surfaces(world: &mut World) -> Surfaces {
    let turns = world.resource::<crate::world::hand::TreeBends>().bends.turns;
    if world.resource::<StaticSurfaces>().turns != turns {
        let scene = world.resource::<CurrentScene>().0.clone();
        let layer = bent_static_layer(&scene.spec, &scene.geometry, &world.resource::<crate::world::hand::TreeBends>().bends);
        *world.resource_mut::<StaticSurfaces>() = StaticSurfaces { layer, turns, swung: None };
    }
    let static_layer = with_swung_leaves(world);
    let apples: Vec<ApplePose> = world
        .query::<(&WorldPart, &Transform)>()
        .iter(world)
        .filter(|(p, _)| matches!(p.kind, PartKind::Apple(_)))
        .map(|(p, t)| (p.kind, Pose { translation: t.translation.as_dvec3(), rotation: t.rotation.as_dquat() }, p.primitive))
        .collect();
    let mut links: Vec<LinkPose> = Vec::new();
    let mut query = world.query::<(&ArmLink, &Transform)>();
    for (link, transform) in query.iter(world) {
        if let Some(arm) = world.get::<Arm>(link.arm) {
            let pose = DAffine3::from_rotation_translation(transform.rotation.as_dquat(), transform.translation.as_dvec3());
            links.push((arm.role, link.link, pose, arm.model.links[link.link].collisions.clone()));
        }
    }
    assemble(static_layer, apples, links)
}

/// The static layer with the leaves the arms swung where they are now: refitted from the layer
/// at rest once per change of the swings, not rebuilt.
fn with_swung_leaves(world: &mut World) -> Arc<SurfaceLayer> {
    let Some(swings) = world.get_resource::<crate::world::foliage::LeafSwings>() else { return world.resource::<StaticSurfaces>().layer.clone() };
    let cached = &world.resource::<StaticSurfaces>().swung;
    if let Some((version, layer)) = cached
        && *version == swings.version
    {
        return layer.clone();
    }
    let tree = world.resource::<crate::world::hand::TreeBends>();
    let scene = world.resource::<CurrentScene>().0.clone();
    let parts = crate::scene::layout::world_parts(&scene.spec, &scene.geometry);
    let moved: Vec<(Surface, crate::sensing::raycast::Shape)> = swings
        .foliage
        .swung()
        .filter_map(|i| {
            let part = parts.iter().find(|p| p.kind == PartKind::Leaf(i))?;
            Some((Surface::Part(part.kind), crate::sensing::primitive_shape(part.primitive, &swings.pose(tree, i)?)))
        })
        .collect();
    let version = swings.version;
    let layer = if moved.is_empty() { world.resource::<StaticSurfaces>().layer.clone() } else { Arc::new(world.resource::<StaticSurfaces>().layer.with_moved(&moved)) };
    world.resource_mut::<StaticSurfaces>().swung = Some((version, layer.clone()));
    layer
}

/// One camera frame with the pose it was taken from and the apples detected in it.
#[derive(Clone, Debug)]
pub struct Capture {
    pub role: ArmRole,
    /// The camera's frame number (0 for previews, which are not counted).
    pub index: u64,
    pub world_from_camera: DAffine3,
    /// The depth stream's range limits.
    pub range: DepthRange,
    pub frame: Frame,
    pub detections: Vec<Detection>,
    /// Each pixel's class, from the frame's colour and depth ([`classify`]).
    pub classes: Vec<PixelClass>,
    /// The depth up to which each pixel shows its ray free ([`readings`]).
    pub readings: Vec<f32>,
    /// `readings`, block by block, for quick free-space checks.
    pub nearest: Arc<NearestDepth>,
}

/// Seconds spent on one capture: gathering surfaces and rendering, then detecting and classifying.
#[derive(Clone, Copy, Debug, Default)]
pub struct CaptureTiming {
    pub render_s: f64,
    pub detect_s: f64,
}

/// Renders `role`'s camera now; `noise` overrides the scene's camera setting. Each noisy frame
/// draws its noise from its own stream of the run's seed.
pub fn capture(world: &mut World, role: ArmRole, noise: Option<bool>) -> Capture {
    capture_timed(world, role, noise).0
}

/// [`capture`], also telling how long rendering and detection took (wall clock; for reports only).
pub fn capture_timed(world: &mut World, role: ArmRole, noise: Option<bool>) -> (Capture, CaptureTiming) {
    let scene = world.resource::<CurrentScene>().0.clone();
    let arm_spec = scene.spec.arms.iter().find(|a| a.role == role).expect("a scene has both arms");
    let frame_index = {
        let mut frames = world.resource_mut::<SensorFrames>();
        let counter = match role {
            ArmRole::Grasp => &mut frames.grasp,
            ArmRole::Search => &mut frames.search,
        };
        *counter += 1;
        *counter
    };
    let noise_seed = noise.unwrap_or(arm_spec.camera.noise).then(|| noise_seed(world.resource::<SimRng>().seed, role, frame_index));
    let (mut capture, timing) = take(world, role, noise_seed);
    capture.index = frame_index;
    if let Some(mut split) = world.get_resource_mut::<crate::sim::TimeSplit>() {
        split.ray_casting_s += timing.render_s;
        split.detection_s += timing.detect_s;
    }
    (capture, timing)
}

/// What `role`'s camera sees now, without noise, leaving the simulation untouched (no frame is
/// counted): for the viewer's camera panels.
pub fn preview(world: &mut World, role: ArmRole) -> Capture {
    take(world, role, None).0
}

fn take(world: &mut World, role: ArmRole, noise_seed: Option<u64>) -> (Capture, CaptureTiming) {
    let started = std::time::Instant::now();
    let scene = world.resource::<CurrentScene>().0.clone();
    let arm_spec = scene.spec.arms.iter().find(|a| a.role == role).expect("a scene has both arms");
    let world_from_camera = {
        let mut arms = world.query::<&Arm>();
        arms.iter(world).find(|a| a.role == role).expect("both arms are spawned").world_from_camera
    };
    let range = DepthRange { min: arm_spec.camera.min_range_m as f32, max: arm_spec.camera.max_range_m as f32 };
    let frame = render_camera(&surfaces(world), &world_from_camera, &arm_spec.camera, noise_seed);
    let rendered = std::time::Instant::now();
    let detections = detect(&frame, &world_from_camera, &scene.spec.detection);
    let classes = classify(&frame, &scene.spec.detection);
    let timing = CaptureTiming { render_s: (rendered - started).as_secs_f64(), detect_s: rendered.elapsed().as_secs_f64() };
    let k = frame.intrinsics;
    let readings = readings(&frame.depth, &classes, k.width as usize, range.max);
    let nearest = Arc::new(NearestDepth::new(&readings, k.width as usize, k.height as usize));
    (Capture { role, index: 0, world_from_camera, range, frame, detections, classes, readings, nearest }, timing)
}
