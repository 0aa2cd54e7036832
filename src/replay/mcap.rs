//! `pomona replay FILE --export OUT.mcap`: a recording as MCAP, which Foxglove opens and Rerun
//! imports. Every message is JSON with a JSON schema named after Foxglove's well-known types:
//!
//! - `/tf` (`foxglove.FrameTransforms`): each arm link (`grasp/<link>`, `search/<link>`) and
//!   each apple (`apple/<i>`) in `world`, at 10 Hz of simulated time and at the last tick;
//! - `/scene` (`foxglove.SceneUpdate`): at the start, the tree, leaves, bin, ground and
//!   pedestals in `world`, and the arms' links and the apples, each locked to its frame; each
//!   leaf the arms swing aside is an entity of its own (`leaf/<i>`), sent again at 10 Hz while
//!   it moves;
//! - `/graph` (`foxglove.SceneUpdate`): the harvest graph and S's trees whenever they changed:
//!   red, blue and green nodes, connectivity and visibility edges; τa, τb and the path found;
//! - `/grasp/color`, `/grasp/depth`, `/search/color`, `/search/depth`
//!   (`foxglove.CompressedImage`): every frame an arm took, rendered again from the recorded
//!   poses with the frame's own noise: the images the arms sensed (colour as JPEG, 8-bit sRGB;
//!   depth as PNG, 16-bit millimetres, 0 = no return, as in `depth.png`);
//! - `/log` (`foxglove.Log`): every event of the run, one JSON object each; state changes of
//!   either machine at level INFO, contacts at WARNING.
//!
//! Log time is simulated time from the start. Chunks are zstd-compressed. Pure: no Bevy.

use std::collections::{BTreeMap, BTreeSet};
use std::io::{Seek, Write};

use glam::{DAffine3, DQuat, DVec3};
use serde_json::{Value, json};

use super::timeline::GraphView;
use crate::planning::hpirc::TreesView;
use super::{Recording, TickRecord};
use crate::robot::kinematics::{ArmKinematics, link_poses};
use crate::robot::model::LinkGeometry;
use crate::scene::layout::{Part, PartKind, Pose, Primitive, world_parts};
use crate::scene::{ArmRole, LoadedScene};
use crate::sensing::surfaces::{ApplePose, LinkPose, assemble, noise_seed, render_camera, static_layer};


#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error("{0}: cannot write the MCAP file: {1}")]
    Write(String, String),
    #[error("the recording's scene has no {0} arm")]
    NoArm(&'static str),
    #[error("the recording's arm {role} has {got} joints; its URDF, {expected}")]
    Joints { role: String, got: usize, expected: usize },
}

/// Simulated time between two `/tf` messages, seconds.
const TF_PERIOD_S: f64 = 0.1;

/// What was written: messages per topic.
pub type Counts = BTreeMap<String, u64>;

/// Writes `recording` (of `scene`, the recording's own scene loaded) as MCAP to `out`; `name`
/// names the output in errors.
pub fn export<W: Write + Seek>(recording: &Recording, scene: &LoadedScene, out: W, name: &str) -> Result<Counts, ExportError> {
    let fail = |e: ::mcap::McapError| ExportError::Write(name.to_owned(), e.to_string());
    // zstd chunks: the JSON (most of all `/tf`) shrinks tenfold, and the images' base64 back to
    // their own size.
    let mut writer = ::mcap::WriteOptions::new().compression(Some(::mcap::Compression::Zstd)).profile("").create(out).map_err(fail)?;
    let mut topics = Topics::default();
    let mut counts = Counts::new();
    let mut send = |writer: &mut ::mcap::Writer<W>, topics: &mut Topics, topic: &str, schema: Schema, tick: u64, message: &Value| -> Result<(), ExportError> {
        let channel = topics.channel(writer, topic, schema).map_err(fail)?;
        let time = nanos(tick, recording.header.timestep_s);
        let data = serde_json::to_vec(message).expect("JSON values serialize");
        *counts.entry(topic.to_owned()).or_default() += 1;
        writer.write_to_known_channel(&::mcap::records::MessageHeader { channel_id: channel, sequence: counts[topic] as u32, log_time: time, publish_time: time }, &data).map_err(fail)
    };
    let dt = recording.header.timestep_s;
    let parts = world_parts(&scene.spec, &scene.geometry);
    let mut playback = Playback::new(recording, scene)?;
    let tf_every = ((TF_PERIOD_S / dt).round() as u64).max(1);
    // Leaves that swing at some time are entities of their own, sent again as they move.
    let swinging: BTreeSet<usize> = recording.ticks.iter().flat_map(|t| t.leaves.iter().map(|l| l.leaf)).collect();
    send(&mut writer, &mut topics, "/scene", Schema::SceneUpdate, 0, &scene_update(0, dt, &parts, &swinging, &playback.arms))?;
    let mut graph = GraphView::default();
    for (k, tick) in recording.ticks.iter().enumerate() {
        // A hand's push of a branch acts first thing in its tick, before the cameras.
        if playback.take_turns(tick) {
            let bent: Vec<Part> = parts.iter().map(|p| playback.leaf_now(p)).collect();
            send(&mut writer, &mut topics, "/scene", Schema::SceneUpdate, tick.tick, &scene_update(tick.tick, dt, &bent, &swinging, &playback.arms))?;
        }
        let mut changed = false;
        for event in &tick.events {
            if let Some((role, frame)) = frame_event(event) {
                let (_, image) = playback.sensed(role, frame);
                for (kind, message) in compressed_images(tick.tick, dt, role, &image) {
                    send(&mut writer, &mut topics, &format!("/{}/{kind}", role.name()), Schema::CompressedImage, tick.tick, &message)?;
                }
            }
            send(&mut writer, &mut topics, "/log", Schema::Log, tick.tick, &log_message(tick.tick, dt, event))?;
            changed |= graph.apply(event);
        }
        if changed {
            send(&mut writer, &mut topics, "/graph", Schema::SceneUpdate, tick.tick, &graph_update(&graph, tick.tick, dt))?;
        }
        let moved = playback.advance(tick)?;
        let last = k + 1 == recording.ticks.len();
        if k == 0 || tick.tick % tf_every == 0 || last {
            let apple_frames = playback.apples.iter().filter(|a| k == 0 || last || moved.contains(&apple_index(a.0)));
            send(&mut writer, &mut topics, "/tf", Schema::FrameTransforms, tick.tick, &transforms(tick.tick, dt, &playback.arms, &playback.q, apple_frames))?;
            let moved = playback.take_moved_leaves();
            if !moved.is_empty() {
                let leaves: Vec<Value> = parts.iter().filter(|p| matches!(p.kind, PartKind::Leaf(i) if moved.contains(&i))).map(|p| leaf_entity(tick.tick, dt, &playback.leaf_now(p))).collect();
                send(&mut writer, &mut topics, "/scene", Schema::SceneUpdate, tick.tick, &json!({"deletions": [], "entities": leaves}))?;
            }
        }
    }
    writer.finish().map_err(fail)?;
    Ok(counts)
}

/// A recording walked tick by tick, from the records alone: the arms' joints and the apples'
/// poses as the last tick left them, which is what a frame taken in the next tick saw (the
/// arms and the physics move after the cameras in a tick).
pub struct Playback<'a> {
    arms: ArmPoser<'a>,
    seed: u64,
    statics: std::sync::Arc<crate::sensing::surfaces::SurfaceLayer>,
    /// The branches hands pushed so far.
    bends: crate::scene::bend::Bends,
    scene: &'a LoadedScene,
    /// In scene order.
    apples: Vec<ApplePose>,
    /// Per arm, in the order of the scene's arms.
    q: Vec<Vec<f64>>,
    /// The leaves' hinges, and the leaves swung now (their turn about the hinge).
    foliage: crate::scene::foliage::Foliage,
    swings: BTreeMap<usize, DQuat>,
    /// `statics` with the swung leaves where they are, once asked for since they last moved.
    swung_statics: Option<std::sync::Arc<crate::sensing::surfaces::SurfaceLayer>>,
    /// Leaves whose swing changed since [`take_moved_leaves`](Self::take_moved_leaves).
    moved_leaves: BTreeSet<usize>,
}

impl<'a> Playback<'a> {
    /// At the start: the scene's apples, and the arms as the first tick left them (the arms do
    /// not move in INITIALIZE's tick).
    pub fn new(recording: &Recording, scene: &'a LoadedScene) -> Result<Self, ExportError> {
        let arms = ArmPoser::new(scene)?;
        let mut apples: Vec<ApplePose> = world_parts(&scene.spec, &scene.geometry).into_iter().filter(|p| matches!(p.kind, PartKind::Apple(_))).map(|p| (p.kind, p.pose, p.primitive)).collect();
        apples.sort_by_key(|a| a.0);
        let q = match recording.ticks.first() {
            Some(t) => arms.q_of(t)?,
            None => scene.robots.iter().map(|m| vec![0.0; m.actuated_joints().len()]).collect(),
        };
        Ok(Self {
            arms,
            seed: recording.header.seed,
            statics: static_layer(&scene.spec, &scene.geometry),
            bends: crate::scene::bend::Bends::new(&scene.geometry),
            scene,
            apples,
            q,
            foliage: crate::scene::foliage::Foliage::new(&scene.geometry),
            swings: BTreeMap::new(),
            swung_statics: None,
            moved_leaves: BTreeSet::new(),
        })
    }

    /// Leaf `part` (as `world_parts` gives it) where it is now: bent with its branch, swung.
    pub fn leaf_now(&self, part: &Part) -> Part {
        let bent = self.bends.bent(part);
        match part.kind {
            PartKind::Leaf(i) => Part { pose: self.foliage.swung_pose(i, bent.pose, self.swings.get(&i).copied().unwrap_or(DQuat::IDENTITY)), ..bent },
            _ => bent,
        }
    }

    /// The leaves whose swing changed since the last call, in index order.
    pub fn take_moved_leaves(&mut self) -> BTreeSet<usize> {
        std::mem::take(&mut self.moved_leaves)
    }

    /// `role`'s frame number `frame`, taken in the tick after the state held now: the camera's
    /// pose and the image, with that frame's own noise.
    pub fn sensed(&mut self, role: ArmRole, frame: u64) -> (DAffine3, crate::sensing::camera::Frame) {
        if self.swung_statics.is_none() {
            let parts = world_parts(&self.scene.spec, &self.scene.geometry);
            let swung = parts.iter().filter_map(|p| match p.kind {
                PartKind::Leaf(i) if self.swings.contains_key(&i) => Some((p.kind, self.leaf_now(p).pose)),
                _ => None,
            });
            let moved: Vec<_> = swung.chain(crate::scene::layout::carried_parts(&parts, self.arms.platform_m)).collect();
            self.swung_statics = Some(crate::sensing::surfaces::with_parts_at(&self.statics, &parts, moved));
        }
        let statics = self.swung_statics.clone().expect("set above");
        let surfaces = assemble(statics, self.apples.clone(), self.arms.links(&self.q));
        let (spec, world_from_camera) = self.arms.camera(role, &self.q[role_index(&self.arms, role)]);
        let seed = spec.noise.then(|| noise_seed(self.seed, role, frame));
        (world_from_camera, render_camera(&surfaces, &world_from_camera, spec, seed))
    }

    /// Takes in the pushes of branches a tick's record logs (made first thing in that tick);
    /// returns whether there were any.
    pub fn take_turns(&mut self, tick: &TickRecord) -> bool {
        let turns = tick.branch_turns();
        for &(branch, turn) in &turns {
            self.bends.turn(&self.scene.geometry, branch, DQuat::from_array(turn.map(f64::from)));
        }
        if !turns.is_empty() {
            self.statics = crate::sensing::surfaces::bent_static_layer(&self.scene.spec, &self.scene.geometry, &self.bends);
            self.swung_statics = None;
        }
        !turns.is_empty()
    }

    /// Takes in a tick's record; returns the apples (scene indices) it moved.
    pub fn advance(&mut self, tick: &TickRecord) -> Result<BTreeSet<usize>, ExportError> {
        for b in &tick.bodies {
            if let Some(a) = self.apples.iter_mut().find(|a| a.0 == PartKind::Apple(b.apple)) {
                a.1 = Pose { translation: glam::Vec3::from(b.translation).as_dvec3(), rotation: glam::Quat::from_array(b.rotation).as_dquat() };
            }
        }
        for l in &tick.leaves {
            let swing = DQuat::from_array(l.swing.map(f64::from)).normalize();
            if l.swing == [0.0, 0.0, 0.0, 1.0] {
                self.swings.remove(&l.leaf);
            } else {
                self.swings.insert(l.leaf, swing);
            }
            self.moved_leaves.insert(l.leaf);
            self.swung_statics = None;
        }
        if let Some(at) = tick.platform_m {
            self.arms.platform_m = at;
            self.swung_statics = None;
        }
        self.q = self.arms.q_of(tick)?;
        Ok(tick.bodies.iter().map(|b| b.apple).collect())
    }
}

fn apple_index(kind: PartKind) -> usize {
    match kind {
        PartKind::Apple(i) => i,
        _ => usize::MAX,
    }
}

fn nanos(tick: u64, dt: f64) -> u64 {
    (tick as f64 * dt * 1e9).round() as u64
}

fn stamp(tick: u64, dt: f64) -> Value {
    let ns = nanos(tick, dt);
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

/// The arms as the recording knows them: models, bases, cameras.
struct ArmPoser<'a> {
    scene: &'a LoadedScene,
    cameras: Vec<ArmKinematics>,
    /// Where a row's platform has carried the arms, metres along the row.
    platform_m: f64,
}

impl<'a> ArmPoser<'a> {
    fn new(scene: &'a LoadedScene) -> Result<Self, ExportError> {
        for role in [ArmRole::Grasp, ArmRole::Search] {
            if !scene.spec.arms.iter().any(|a| a.role == role) {
                return Err(ExportError::NoArm(role.name()));
            }
        }
        // Scene validation checked that each camera link exists.
        let cameras = scene.spec.arms.iter().zip(&scene.robots).map(|(spec, model)| ArmKinematics::new(model, &spec.camera.link).expect("validated camera link")).collect();
        Ok(Self { scene, cameras, platform_m: 0.0 })
    }

    /// An arm's base frame in the world, where the platform has carried it.
    fn base(&self, spec: &crate::scene::ArmSpec) -> DAffine3 {
        crate::scene::layout::carried_base(self.platform_m, &spec.world_from_base())
    }

    /// Each arm's joints (in the order of the scene's arms) after `tick`.
    fn q_of(&self, tick: &TickRecord) -> Result<Vec<Vec<f64>>, ExportError> {
        self.scene
            .spec
            .arms
            .iter()
            .zip(&self.scene.robots)
            .map(|(spec, model)| {
                let record = tick.arms.iter().find(|a| a.role == spec.role.name()).ok_or(ExportError::NoArm(spec.role.name()))?;
                let expected = model.actuated_joints().len();
                if record.q.len() != expected {
                    return Err(ExportError::Joints { role: record.role.clone(), got: record.q.len(), expected });
                }
                Ok(record.q.clone())
            })
            .collect()
    }

    /// Every link of both arms at joints `q`: role, link index, world pose, collision shapes.
    fn links(&self, q: &[Vec<f64>]) -> Vec<LinkPose> {
        let mut out = Vec::new();
        for ((spec, model), q) in self.scene.spec.arms.iter().zip(&self.scene.robots).zip(q) {
            let base = self.base(spec);
            for (i, pose) in link_poses(model, q).into_iter().enumerate() {
                out.push((spec.role, i, base * pose, model.links[i].collisions.clone()));
            }
        }
        out
    }

    /// `role`'s camera and its optical frame in the world at joints `q`.
    fn camera(&self, role: ArmRole, q: &[f64]) -> (&crate::scene::CameraSpec, DAffine3) {
        let index = self.scene.spec.arms.iter().position(|a| a.role == role).expect("checked in new");
        let spec = &self.scene.spec.arms[index];
        (&spec.camera, self.base(spec) * self.cameras[index].chain.forward(q) * spec.camera.mount())
    }
}

/// A `frame` event's camera and frame number.
pub fn frame_event(event: &Value) -> Option<(ArmRole, u64)> {
    if event.get("event")?.as_str()? != "frame" {
        return None;
    }
    let role = match event.get("camera")?.as_str()? {
        "grasp" => ArmRole::Grasp,
        "search" => ArmRole::Search,
        _ => return None,
    };
    Some((role, event.get("frame")?.as_u64()?))
}

/// A frame's colour and depth as `foxglove.CompressedImage`s: colour as JPEG ([`color_jpeg`],
/// lossy), depth as PNG ([`depth_png`]: 16-bit millimetres, 0 = no return, as `sense` writes
/// `depth.png`, lossless).
///
/// [`color_jpeg`]: crate::sensing::output::color_jpeg
/// [`depth_png`]: crate::sensing::output::depth_png
fn compressed_images(tick: u64, dt: f64, role: ArmRole, frame: &crate::sensing::camera::Frame) -> [(&'static str, Value); 2] {
    use crate::sensing::output::{EXPORT_JPEG_QUALITY, color_jpeg, depth_png};
    let frame_id = format!("{}/camera_optical", role.name());
    let image = |format: &str, data: Vec<u8>| json!({"timestamp": stamp(tick, dt), "frame_id": frame_id, "format": format, "data": base64(&data)});
    [("color", image("jpeg", color_jpeg(frame, EXPORT_JPEG_QUALITY))), ("depth", image("png", depth_png(frame)))]
}

fn log_message(tick: u64, dt: f64, event: &Value) -> Value {
    let kind = event.get("event").and_then(Value::as_str).unwrap_or("event");
    let level = match kind {
        "state" | "search_state" => 2,
        "contact" | "move_failed" => 3,
        _ => 1,
    };
    json!({"timestamp": stamp(tick, dt), "level": level, "message": event.to_string(), "name": kind, "file": "", "line": 0})
}

fn vec3(v: DVec3) -> Value {
    json!({"x": v.x, "y": v.y, "z": v.z})
}

fn quat(q: DQuat) -> Value {
    json!({"x": q.x, "y": q.y, "z": q.z, "w": q.w})
}

fn pose_json(translation: DVec3, rotation: DQuat) -> Value {
    json!({"position": vec3(translation), "orientation": quat(rotation)})
}

fn rgba(c: [f32; 3], a: f32) -> Value {
    json!({"r": c[0], "g": c[1], "b": c[2], "a": a})
}

fn transforms<'p>(tick: u64, dt: f64, arms: &ArmPoser, q: &[Vec<f64>], apples: impl Iterator<Item = &'p ApplePose>) -> Value {
    let t = |child: String, pose: DAffine3| json!({"timestamp": stamp(tick, dt), "parent_frame_id": "world", "child_frame_id": child, "translation": vec3(pose.translation), "rotation": quat(DQuat::from_mat3(&pose.matrix3))});
    // Only the frames: the links' poses, not their shapes (`ArmPoser::links` is for rendering).
    let mut list = Vec::new();
    for ((spec, model), q) in arms.scene.spec.arms.iter().zip(&arms.scene.robots).zip(q) {
        let base = arms.base(spec);
        list.extend(link_poses(model, q).into_iter().zip(&model.links).map(|(pose, link)| t(format!("{}/{}", spec.role.name(), link.name), base * pose)));
    }
    for role in [ArmRole::Grasp, ArmRole::Search] {
        list.push(t(format!("{}/camera_optical", role.name()), arms.camera(role, &q[role_index(arms, role)]).1));
    }
    list.extend(apples.map(|a| t(format!("apple/{}", apple_index(a.0)), DAffine3::from_rotation_translation(a.1.rotation, a.1.translation))));
    json!({"transforms": list})
}

fn role_index(arms: &ArmPoser, role: ArmRole) -> usize {
    arms.scene.spec.arms.iter().position(|a| a.role == role).expect("checked in new")
}

/// Foxglove primitives for a scene part at `pose` in `frame`: `(kind, primitive)` pairs, where
/// kind is `spheres`, `cubes` or `cylinders` (a capsule is a cylinder and two spheres).
fn primitives(primitive: Primitive, translation: DVec3, rotation: DQuat, color: Value) -> Vec<(&'static str, Value)> {
    let sized = |t: DVec3, size: DVec3| json!({"pose": pose_json(t, rotation), "size": vec3(size), "color": color});
    match primitive {
        Primitive::Sphere { radius } => vec![("spheres", sized(translation, DVec3::splat(2.0 * radius)))],
        Primitive::Cuboid { half_extents } => vec![("cubes", sized(translation, 2.0 * half_extents))],
        Primitive::Capsule { half_length, radius } => {
            let axis = rotation * DVec3::Z * half_length;
            let mut cylinder = sized(translation, DVec3::new(2.0 * radius, 2.0 * radius, 2.0 * half_length));
            cylinder["bottom_scale"] = json!(1.0);
            cylinder["top_scale"] = json!(1.0);
            vec![("cylinders", cylinder), ("spheres", sized(translation + axis, DVec3::splat(2.0 * radius))), ("spheres", sized(translation - axis, DVec3::splat(2.0 * radius)))]
        }
    }
}

fn entity(tick: u64, dt: f64, id: String, frame_id: String, frame_locked: bool, prims: Vec<(&'static str, Value)>) -> Value {
    let mut e = json!({
        "timestamp": stamp(tick, dt), "frame_id": frame_id, "id": id, "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": frame_locked, "metadata": [],
        "arrows": [], "cubes": [], "spheres": [], "cylinders": [], "lines": [], "triangles": [], "texts": [], "models": [],
    });
    for (kind, p) in prims {
        e[kind].as_array_mut().expect("listed above").push(p);
    }
    e
}

/// A part's colour in the scene: its instance colour, leaves a little transparent.
fn part_colour(p: &Part) -> Value {
    rgba(p.material.instance_color(p.kind.key()), if matches!(p.kind, PartKind::Leaf(_)) { 0.8 } else { 1.0 })
}

/// A leaf that swings, as an entity of its own (`leaf/<i>`) in `world`.
fn leaf_entity(tick: u64, dt: f64, leaf: &Part) -> Value {
    entity(tick, dt, format!("leaf/{}", leaf.kind.key() & 0xFFFF_FFFF), "world".into(), false, primitives(leaf.primitive, leaf.pose.translation, leaf.pose.rotation, part_colour(leaf)))
}

/// The scene at the start: the static parts in `world` (each leaf of `swinging` an entity of
/// its own), and the arms' links and the apples locked to their frames (which `/tf` moves).
fn scene_update(tick: u64, dt: f64, parts: &[Part], swinging: &BTreeSet<usize>, arms: &ArmPoser) -> Value {
    let apart = |p: &Part| matches!(p.kind, PartKind::Apple(_)) || matches!(p.kind, PartKind::Leaf(i) if swinging.contains(&i));
    let statics: Vec<(&str, Value)> = parts.iter().filter(|p| !apart(p)).flat_map(|p| primitives(p.primitive, p.pose.translation, p.pose.rotation, part_colour(p))).collect();
    let mut entities = vec![entity(tick, dt, "scene".into(), "world".into(), false, statics)];
    entities.extend(parts.iter().filter(|p| matches!(p.kind, PartKind::Leaf(i) if swinging.contains(&i))).map(|p| leaf_entity(tick, dt, p)));
    for p in parts.iter().filter(|p| matches!(p.kind, PartKind::Apple(_))) {
        let i = apple_index(p.kind);
        entities.push(entity(tick, dt, format!("apple/{i}"), format!("apple/{i}"), true, primitives(p.primitive, DVec3::ZERO, DQuat::IDENTITY, part_colour(p))));
    }
    for (spec, model) in arms.scene.spec.arms.iter().zip(&arms.scene.robots) {
        for link in &model.links {
            let prims: Vec<(&str, Value)> = link
                .collisions
                .iter()
                .filter_map(|s| {
                    let (t, r) = (s.origin.translation, DQuat::from_mat3(&s.origin.matrix3));
                    let grey = rgba([0.75, 0.75, 0.78], 1.0);
                    let sized = |kind: &'static str, size: DVec3| (kind, json!({"pose": pose_json(t, r), "size": vec3(size), "color": grey, "bottom_scale": 1.0, "top_scale": 1.0}));
                    Some(match s.geometry {
                        LinkGeometry::Box { size } => sized("cubes", size),
                        LinkGeometry::Cylinder { radius, length } => sized("cylinders", DVec3::new(2.0 * radius, 2.0 * radius, length)),
                        LinkGeometry::Capsule { radius, length } => sized("cylinders", DVec3::new(2.0 * radius, 2.0 * radius, length + 2.0 * radius)),
                        LinkGeometry::Sphere { radius } => sized("spheres", DVec3::splat(2.0 * radius)),
                        LinkGeometry::Mesh { .. } => return None,
                    })
                })
                .collect();
            let frame = format!("{}/{}", spec.role.name(), link.name);
            entities.push(entity(tick, dt, frame.clone(), frame, true, prims));
        }
    }
    json!({"deletions": [], "entities": entities})
}

/// The graph as Foxglove primitives: nodes as spheres, edges as lines; and S's trees.
fn graph_update(graph: &GraphView, tick: u64, dt: f64) -> Value {
    let colour = |kind: &str| match kind {
        "red_apple" => [0.9, 0.1, 0.1],
        "blue_apple" => [0.15, 0.35, 0.95],
        _ => [0.1, 0.8, 0.2],
    };
    let mut prims: Vec<(&str, Value)> = graph
        .nodes
        .values()
        .map(|(kind, p)| ("spheres", json!({"pose": pose_json(DVec3::from(*p), DQuat::IDENTITY), "size": vec3(DVec3::splat(0.03)), "color": rgba(colour(kind), 1.0)})))
        .collect();
    for ((a, b), (kind, provenance)) in &graph.edges {
        let (Some(pa), Some(pb)) = (graph.nodes.get(a), graph.nodes.get(b)) else { continue };
        let c = match (kind.as_str(), provenance.contains("hpirc") || provenance.contains("oracle")) {
            ("visibility", _) => [1.0, 0.85, 0.1],
            (_, true) => [0.9, 0.2, 0.9],
            _ => [0.9, 0.9, 0.9],
        };
        let points = [vec3(DVec3::from(pa.1)), vec3(DVec3::from(pb.1))];
        prims.push(("lines", json!({"type": 2, "pose": pose_json(DVec3::ZERO, DQuat::IDENTITY), "thickness": 3.0, "scale_invariant": true, "points": points, "color": rgba(c, 1.0), "colors": [], "indices": []})));
    }
    // S's trees as line lists (τa orange, τb cyan), the path found as a magenta strip.
    let mut trees: Vec<(&str, Value)> = Vec::new();
    if let Some(view) = graph.trees.view() {
        let line = |kind: u8, points: Vec<Value>, c: [f32; 3]| ("lines", json!({"type": kind, "pose": pose_json(DVec3::ZERO, DQuat::IDENTITY), "thickness": 1.5, "scale_invariant": true, "points": points, "color": rgba(c, 0.8), "colors": [], "indices": []}));
        for (tree, c) in [(&view.start, [1.0, 0.55, 0.1]), (&view.goal, [0.1, 0.85, 0.95])] {
            let points = TreesView::edges(tree).flat_map(|(a, b)| [vec3(DVec3::from(a)), vec3(DVec3::from(b))]).collect();
            trees.push(line(2, points, c));
        }
        trees.push(line(0, view.path.iter().map(|p| vec3(DVec3::from(*p))).collect(), [0.95, 0.2, 0.9]));
    }
    json!({"deletions": [], "entities": [entity(tick, dt, "graph".into(), "world".into(), false, prims), entity(tick, dt, "search_trees".into(), "world".into(), false, trees)]})
}

/// Standard base64 (RFC 4648, with padding): how JSON carries a CompressedImage's bytes.
fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [chunk[0], *chunk.get(1).unwrap_or(&0), *chunk.get(2).unwrap_or(&0)];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            out.push(if k <= chunk.len() { ALPHABET[(n >> (18 - 6 * k)) as usize & 63] as char } else { '=' });
        }
    }
    out
}

#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Schema {
    FrameTransforms,
    SceneUpdate,
    CompressedImage,
    Log,
}

impl Schema {
    fn name(self) -> &'static str {
        match self {
            Schema::FrameTransforms => "foxglove.FrameTransforms",
            Schema::SceneUpdate => "foxglove.SceneUpdate",
            Schema::CompressedImage => "foxglove.CompressedImage",
            Schema::Log => "foxglove.Log",
        }
    }

    /// The message's JSON schema: the fields Pomona writes, with their types.
    fn json_schema(self) -> Value {
        let num = || json!({"type": "number"});
        let int = || json!({"type": "integer"});
        let string = || json!({"type": "string"});
        let object = |fields: &[(&str, Value)]| {
            let props: serde_json::Map<String, Value> = fields.iter().map(|(k, v)| ((*k).to_owned(), v.clone())).collect();
            json!({"type": "object", "properties": props})
        };
        let array = |items: Value| json!({"type": "array", "items": items});
        let time = object(&[("sec", int()), ("nsec", int())]);
        let vector = object(&[("x", num()), ("y", num()), ("z", num())]);
        let quaternion = object(&[("x", num()), ("y", num()), ("z", num()), ("w", num())]);
        let pose = object(&[("position", vector.clone()), ("orientation", quaternion.clone())]);
        let color = object(&[("r", num()), ("g", num()), ("b", num()), ("a", num())]);
        let shape = object(&[("pose", pose.clone()), ("size", vector.clone()), ("color", color.clone())]);
        let cylinder = object(&[("pose", pose.clone()), ("size", vector.clone()), ("bottom_scale", num()), ("top_scale", num()), ("color", color.clone())]);
        let line = object(&[("type", int()), ("pose", pose.clone()), ("thickness", num()), ("scale_invariant", json!({"type": "boolean"})), ("points", array(vector.clone())), ("color", color.clone()), ("colors", array(color.clone())), ("indices", array(int()))]);
        let mut schema = match self {
            Schema::FrameTransforms => object(&[(
                "transforms",
                array(object(&[("timestamp", time.clone()), ("parent_frame_id", string()), ("child_frame_id", string()), ("translation", vector.clone()), ("rotation", quaternion.clone())])),
            )]),
            Schema::SceneUpdate => {
                let entity = object(&[
                    ("timestamp", time.clone()),
                    ("frame_id", string()),
                    ("id", string()),
                    ("lifetime", time.clone()),
                    ("frame_locked", json!({"type": "boolean"})),
                    ("metadata", array(object(&[("key", string()), ("value", string())]))),
                    ("arrows", array(json!({"type": "object"}))),
                    ("cubes", array(shape.clone())),
                    ("spheres", array(shape.clone())),
                    ("cylinders", array(cylinder)),
                    ("lines", array(line)),
                    ("triangles", array(json!({"type": "object"}))),
                    ("texts", array(json!({"type": "object"}))),
                    ("models", array(json!({"type": "object"}))),
                ]);
                object(&[("deletions", array(json!({"type": "object"}))), ("entities", array(entity))])
            }
            Schema::CompressedImage => object(&[("timestamp", time.clone()), ("frame_id", string()), ("format", string()), ("data", json!({"type": "string", "contentEncoding": "base64"}))]),
            Schema::Log => object(&[("timestamp", time.clone()), ("level", int()), ("message", string()), ("name", string()), ("file", string()), ("line", int())]),
        };
        schema["title"] = json!(self.name());
        schema
    }
}

/// The channels written so far, by topic.
#[derive(Default)]
struct Topics(BTreeMap<String, u16>);

impl Topics {
    fn channel<W: Write + Seek>(&mut self, writer: &mut ::mcap::Writer<W>, topic: &str, schema: Schema) -> Result<u16, ::mcap::McapError> {
        if let Some(&id) = self.0.get(topic) {
            return Ok(id);
        }
        let data = serde_json::to_vec(&schema.json_schema()).expect("JSON values serialize");
        let schema_id = writer.add_schema(schema.name(), "jsonschema", &data)?;
        let id = writer.add_channel(schema_id, topic, "json", &BTreeMap::new())?;
        self.0.insert(topic.to_owned(), id);
        Ok(id)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_the_rfc_test_vectors() {
        for (plain, coded) in [("", ""), ("f", "Zg=="), ("fo", "Zm8="), ("foo", "Zm9v"), ("foob", "Zm9vYg=="), ("fooba", "Zm9vYmE="), ("foobar", "Zm9vYmFy")] {
            assert_eq!(base64(plain.as_bytes()), coded);
        }
    }
}
