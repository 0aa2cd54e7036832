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
use super::surfaces::{ApplePose, LinkPose, Surfaces, SurfaceLayer, assemble, bent_static_layer, noise_seed, with_parts_at, render_camera, static_layer};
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
    swung: Option<((u64, u64), Arc<SurfaceLayer>)>,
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

/// The static layer with the leaves the arms swung, and what the platform carries, where they
/// are now: refitted from the layer at rest once per change of the swings or move of the
/// platform, not rebuilt.
fn with_swung_leaves(world: &mut World) -> Arc<SurfaceLayer> {
    let swings = world.get_resource::<crate::world::foliage::LeafSwings>();
    let at_m = world.get_resource::<crate::world::platform::Platform>().map_or(0.0, |p| p.at_m);
    if swings.is_none() && at_m == 0.0 {
        return world.resource::<StaticSurfaces>().layer.clone();
    }
    let version = (swings.map_or(0, |s| s.version), at_m.to_bits());
    if let Some((cached, layer)) = &world.resource::<StaticSurfaces>().swung
        && *cached == version
    {
        return layer.clone();
    }
    let started = std::time::Instant::now();
    let tree = world.resource::<crate::world::hand::TreeBends>();
    let scene = world.resource::<CurrentScene>().0.clone();
    let parts = crate::scene::layout::world_parts(&scene.spec, &scene.geometry);
    let swung: Vec<(PartKind, crate::scene::layout::Pose)> = swings.map(|s| s.foliage.swung().filter_map(|i| Some((PartKind::Leaf(i), s.pose(tree, i)?))).collect()).unwrap_or_default();
    let moved = swung.into_iter().chain(crate::scene::layout::carried_parts(&parts, at_m));
    let layer = with_parts_at(&world.resource::<StaticSurfaces>().layer, &parts, moved);
    world.resource_mut::<StaticSurfaces>().swung = Some((version, layer.clone()));
    if let Some(mut split) = world.get_resource_mut::<crate::sim::TimeSplit>() {
        split.leaves_s += started.elapsed().as_secs_f64();
    }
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
    /// The pixels (returns of class other, or without return) that show the arms where they
    /// stood, from their own joints
    /// ([`showing`](super::camera::showing)): a self filter, so that S's links do not take the
    /// arms, seen in the frames, for something in their way (the arms keep off each other by
    /// their kinematics). The camera's own hand is left out (links within `OWN_HAND_REACH_M`,
    /// 0.3 m): it fills the near field, where the filter would cost more than the
    /// rest of the frame.
    pub robot: Arc<Vec<bool>>,
}

/// Seconds spent on one capture: gathering surfaces and rendering, then detecting, classifying
/// and the self filter.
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

/// How near the arms' links what a pixel reads must lie to show them, metres: depth noise and
/// the flying pixels round their edges (MoveIt pads its self filter by a few centimetres).
const ROBOT_PADDING_M: f32 = 0.03;

/// The links of the camera's own arm whose origins lie this near the camera, metres, are its
/// hand (wrist and gripper), which the self filter leaves out.
const OWN_HAND_REACH_M: f64 = 0.3;

fn take(world: &mut World, role: ArmRole, noise_seed: Option<u64>) -> (Capture, CaptureTiming) {
    let started = std::time::Instant::now();
    let scene = world.resource::<CurrentScene>().0.clone();
    let arm_spec = scene.spec.arms.iter().find(|a| a.role == role).expect("a scene has both arms");
    let (world_from_camera, robot) = {
        let mut arms = world.query::<&Arm>();
        let camera = arms.iter(world).find(|a| a.role == role).expect("both arms are spawned").world_from_camera;
        let links: Vec<super::raycast::Shape> = arms.iter(world).flat_map(|a| {
            let poses = crate::robot::kinematics::link_poses(&a.model, &a.q);
            let own = a.role == role;
            a.model.links.iter().zip(poses).filter(move |(_, pose)| !own || (a.world_from_base * *pose).translation.distance(camera.translation) > OWN_HAND_REACH_M).flat_map(|(link, pose)| link.collisions.iter().filter_map(move |c| super::link_shape(c, &(a.world_from_base * pose)))).collect::<Vec<_>>()
        }).collect();
        (camera, super::raycast::RayScene::new(&links))
    };
    let range = DepthRange { min: arm_spec.camera.min_range_m as f32, max: arm_spec.camera.max_range_m as f32 };
    // The leaves' refit, if any, is counted as the leaves' time, not the rendering's.
    let leaves_s = |world: &World| world.get_resource::<crate::sim::TimeSplit>().map_or(0.0, |s| s.leaves_s);
    let before = leaves_s(world);
    let surfaces = surfaces(world);
    let refit_s = leaves_s(world) - before;
    let frame = render_camera(&surfaces, &world_from_camera, &arm_spec.camera, noise_seed);
    let rendered = std::time::Instant::now();
    let detections = detect(&frame, &world_from_camera, &scene.spec.detection);
    let classes = classify(&frame, &scene.spec.detection);
    let k = frame.intrinsics;
    let readings = readings(&frame.depth, &classes, k.width as usize, range.max);
    let nearest = Arc::new(NearestDepth::new(&readings, k.width as usize, k.height as usize));
    // The arms are neither leaf nor wood in colour: a return of those classes keeps showing
    // itself, however near an arm it lies. A pixel without return reads what its neighbours
    // show (its colour may be the background's round an arm's edge): each of those is judged
    // on its own.
    let pose = world_from_camera.as_affine3a();
    let mut robot = super::camera::showing(&robot, &pose, &k, &readings, ROBOT_PADDING_M);
    for ((shown, class), &depth) in robot.iter_mut().zip(&classes).zip(&frame.depth) {
        *shown &= *class == PixelClass::Other || depth <= 0.0;
    }
    let robot = Arc::new(robot);
    let timing = CaptureTiming { render_s: (rendered - started).as_secs_f64() - refit_s, detect_s: rendered.elapsed().as_secs_f64() };
    (Capture { role, index: 0, world_from_camera, range, frame, detections, classes, readings, nearest, robot }, timing)
}
