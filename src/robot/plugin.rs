//! The arms in the world: one kinematic Rapier body per URDF link, placed from the joint state
//! each fixed tick; the eye-in-hand camera and TCP poses; and the ground-truth record of the
//! links' contacts with the tree and apples (read only by metrics and the collision audit).

use std::collections::BTreeSet;
use std::sync::Arc;

use bevy::prelude::*;
use bevy_rapier3d::prelude::*;
use glam::{DAffine3, DQuat};

use super::kinematics::{ArmKinematics, link_poses};
use super::model::{LinkGeometry, LinkShape, RobotModel};
use crate::sim::{CurrentScene, Event, EventLog, GraspActivity, SimClock, SimSettings, SimSystems, spawn_body};
use crate::motion::{MotionLimits, Motion, MoveError, MoveStatus};
use crate::scene::layout::PartKind;
use crate::scene::{ArmRole, ScanSpec};
use crate::world::{WorldPart, groups};

pub(crate) fn plugin(app: &mut App) {
    app.init_resource::<ArmContacts>()
        .add_systems(Startup, spawn_arms.in_set(crate::sim::SpawnSystems::Arms))
        .add_plugins(super::gripper::plugin)
        .add_systems(FixedUpdate, (step_arm_motion, place_arm_links, super::gripper::operate_grippers, super::gripper::carry_held_apples, crate::world::hand::carry_in_hand).chain().in_set(SimSystems::Act))
        .add_systems(FixedUpdate, record_arm_contacts.in_set(SimSystems::Audit));
}

/// An arm: its role and index in the scene, model, kinematics and joint state.
#[derive(Component, Debug)]
pub struct Arm {
    pub role: ArmRole,
    pub index: usize,
    pub model: Arc<RobotModel>,
    /// Base frame in the world.
    pub world_from_base: DAffine3,
    /// IK and FK of the TCP link.
    pub tcp: ArmKinematics,
    /// IK and FK of the camera link.
    pub camera: ArmKinematics,
    /// Optical frame in the camera link frame.
    camera_mount: DAffine3,
    pub limits: MotionLimits,
    /// Joint positions, in the order of the model's actuated joints.
    pub q: Vec<f64>,
    pub motion: Motion,
    /// World poses, updated every tick from `q`.
    pub world_from_tcp: DAffine3,
    pub world_from_camera: DAffine3,
    /// The body of each link, by link index.
    /// The link bodies, in the model's link order.
    pub links: Vec<Entity>,
}

/// A link's body: which arm and link it is, and its visual shapes for the viewer.
#[derive(Component, Debug)]
pub struct ArmLink {
    pub arm: Entity,
    pub link: usize,
    pub visuals: Vec<LinkShape>,
}

/// What an arm link touched.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Touched {
    Part(PartKind),
    /// A link of the other arm.
    Arm(ArmRole),
}

impl Touched {
    /// What a contact touched, as reports and event logs name it.
    pub fn name(self) -> &'static str {
        match self {
            Touched::Part(PartKind::Branch(_)) => "wood",
            Touched::Part(PartKind::Leaf(_)) => "leaf",
            Touched::Part(PartKind::Apple(_)) => "apple",
            Touched::Part(PartKind::BinWall(_)) => "bin",
            Touched::Part(PartKind::Ground) => "ground",
            Touched::Part(PartKind::Pedestal(_)) => "pedestal",
            Touched::Arm(_) => "other_arm",
        }
    }
}

/// A contact between an arm link and a scene part or the other arm, as Rapier reported it, with
/// what G was doing at the time.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmContact {
    pub tick: u64,
    pub role: ArmRole,
    pub link: String,
    pub touched: Touched,
    pub activity: GraspActivity,
    /// True when the contact began, false when it ended.
    pub started: bool,
}

/// Ground truth: every contact of an arm link with the scene. Perception and planning never read it.
#[derive(Resource, Debug, Default)]
pub struct ArmContacts(pub Vec<ArmContact>);

pub fn affine_to_transform(a: &DAffine3) -> Transform {
    Transform { translation: a.translation.as_vec3(), rotation: DQuat::from_mat3(&a.matrix3).as_quat(), scale: Vec3::ONE }
}

/// A link's collision shapes as one compound Rapier collider (`None` if it has none).
fn link_collider(shapes: &[LinkShape]) -> Option<Collider> {
    let parts: Vec<(Vec3, Quat, Collider)> = shapes
        .iter()
        .filter_map(|s| {
            let rotation = DQuat::from_mat3(&s.origin.matrix3);
            let translation = s.origin.translation.as_vec3();
            let (shape, turn) = match &s.geometry {
                // Rapier's cylinders run along Y, URDF's along Z.
                LinkGeometry::Cylinder { radius, length } => {
                    (Collider::cylinder(*length as f32 / 2.0, *radius as f32), DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2))
                }
                LinkGeometry::Capsule { radius, length } => (Collider::capsule_z(*length as f32 / 2.0, *radius as f32), DQuat::IDENTITY),
                LinkGeometry::Box { size } => (Collider::cuboid(size.x as f32 / 2.0, size.y as f32 / 2.0, size.z as f32 / 2.0), DQuat::IDENTITY),
                LinkGeometry::Sphere { radius } => (Collider::ball(*radius as f32), DQuat::IDENTITY),
                LinkGeometry::Mesh { path, .. } => {
                    warn!("mesh collision geometry is not simulated: {}", path.display());
                    return None;
                }
            };
            Some((translation, (rotation * turn).as_quat(), shape))
        })
        .collect();
    (!parts.is_empty()).then(|| Collider::compound(parts))
}

/// Spawns both arms' links one by one, each handed to rapier at once: see
/// [`crate::sim::TakeInBodies`].
fn spawn_arms(world: &mut World) {
    let scene = world.resource::<CurrentScene>().0.clone();
    for (index, (spec, model)) in scene.spec.arms.iter().zip(&scene.robots).enumerate() {
        // Scene validation checked that both links exist.
        let tcp = ArmKinematics::new(model, spec.tcp_link(model)).expect("validated TCP link");
        let camera = ArmKinematics::new(model, &spec.camera.link).expect("validated camera link");
        let world_from_base = spec.world_from_base();
        let q = start_joints(spec, model);
        let camera_mount = spec.camera.mount();
        let mut arm = Arm {
            role: spec.role,
            index,
            model: Arc::new(model.clone()),
            world_from_base,
            tcp,
            camera,
            camera_mount,
            limits: MotionLimits::from(&scene.spec.motion),
            q,
            motion: Motion::default(),
            world_from_tcp: DAffine3::IDENTITY,
            world_from_camera: DAffine3::IDENTITY,
            links: Vec::with_capacity(model.links.len()),
        };
        arm.update_poses();
        let poses = link_poses(model, &arm.q);
        let world_from_base = arm.world_from_base;
        let arm_entity = world.spawn((Name::new(format!("{} arm", spec.role.name())), Transform::IDENTITY)).id();
        for (link_index, link) in model.links.iter().enumerate() {
            let transform = affine_to_transform(&(world_from_base * poses[link_index]));
            let body = (
                Name::new(format!("{} {}", spec.role.name(), link.name)),
                ArmLink { arm: arm_entity, link: link_index, visuals: link.visuals.clone() },
                RigidBody::KinematicPositionBased,
                transform,
            );
            let entity = match link_collider(&link.collisions) {
                Some(collider) => spawn_body(
                    world,
                    (
                        body,
                        collider,
                        arm_groups(spec.role),
                        ActiveCollisionTypes::default() | ActiveCollisionTypes::KINEMATIC_STATIC | ActiveCollisionTypes::KINEMATIC_KINEMATIC,
                    ),
                ),
                None => spawn_body(world, body),
            };
            arm.links.push(entity);
        }
        let role = arm.role;
        world.entity_mut(arm_entity).insert(arm);
        // Only G carries a gripper (the paper's S "is identical to G, except it is not equipped with a gripper").
        if role == ArmRole::Grasp {
            world.entity_mut(arm_entity).insert(super::gripper::Gripper::default());
        }
    }
}

/// An arm's links touch the scene and the other arm, not each other.
fn arm_groups(role: ArmRole) -> CollisionGroups {
    let (own, other) = match role {
        ArmRole::Grasp => (groups::GRASP_ARM, groups::SEARCH_ARM),
        ArmRole::Search => (groups::SEARCH_ARM, groups::GRASP_ARM),
    };
    CollisionGroups::new(own, groups::BARK | groups::LEAF | groups::APPLE | groups::BIN | groups::GROUND | other)
}

/// Where an arm without `initial_joints` starts: its camera at the first step of its scan, looking
/// level (elbow up), or all joints zero if IK cannot reach that.
/// The arm's joints at the start of a run: the scene's `initial_joints`, or the first pose of its
/// scan.
pub fn start_joints(spec: &crate::scene::ArmSpec, model: &RobotModel) -> Vec<f64> {
    if !spec.initial_joints.is_empty() {
        return spec.initial_joints.clone();
    }
    match ArmKinematics::new(model, &spec.camera.link) {
        Ok(camera) => scan_start(spec, &camera, &spec.world_from_base()),
        Err(_) => vec![0.0; model.joints.iter().filter(|j| j.is_actuated()).count()],
    }
}

fn scan_start(spec: &crate::scene::ArmSpec, camera: &ArmKinematics, world_from_base: &DAffine3) -> Vec<f64> {
    const ELBOW_UP: [f64; 6] = [0.0, -2.0, 2.0, 0.0, 1.0, -3.1];
    let scan = ScanSpec { pitches_deg: vec![0.0], steps: 1, ..spec.scan() };
    let pose = crate::motion::scan::camera_poses(&scan, world_from_base)[0];
    let seed = &ELBOW_UP[..camera.chain.dof().min(6)];
    let mut seed = seed.to_vec();
    seed.resize(camera.chain.dof(), 0.0);
    camera.solve_nearest(&(world_from_base.inverse() * pose), &seed).unwrap_or_else(|_| vec![0.0; camera.chain.dof()])
}

impl Arm {
    /// Recomputes the TCP and camera world poses from `q`.
    pub(crate) fn update_poses(&mut self) {
        self.world_from_tcp = self.world_from_base * self.tcp.chain.forward(&self.q);
        self.world_from_camera = self.world_from_base * self.base_from_camera(&self.q);
    }

    /// The camera's optical frame in the base frame at joints `q`.
    pub fn base_from_camera(&self, q: &[f64]) -> DAffine3 {
        self.camera.chain.forward(q) * self.camera_mount
    }

    /// Starts a joint-space move.
    pub fn move_joints(&mut self, goal: &[f64]) -> Result<(), MoveError> {
        let q = self.q.clone();
        self.motion.move_joints(&self.tcp, &self.limits, &q, goal)
    }

    /// Starts a straight-line TCP move to a world pose.
    pub fn move_tcp_to(&mut self, world_target: DAffine3) -> Result<(), MoveError> {
        let q = self.q.clone();
        let target = self.world_from_base.inverse() * world_target;
        self.motion.move_cartesian(&self.tcp, &self.limits, &q, target)
    }

    /// Starts a joint-space move to the configuration (nearest the current one) that puts the TCP
    /// at a world pose: for long moves, where a straight TCP line is neither needed nor always
    /// possible.
    pub fn move_joints_to_tcp(&mut self, world_target: DAffine3) -> Result<(), MoveError> {
        let target = self.world_from_base.inverse() * world_target;
        let goal = self.tcp.solve_nearest(&target, &self.q).map_err(|source| MoveError::Ik { progress: 100.0, source })?;
        self.move_joints(&goal)
    }

    /// Puts the arm at `q` at once (no motion), e.g. to look from a given configuration.
    pub fn set_joints(&mut self, q: &[f64]) -> Result<(), MoveError> {
        let chain = &self.tcp.chain;
        if q.len() != chain.dof() {
            return Err(MoveError::WrongJointCount { expected: chain.dof(), got: q.len() });
        }
        for (i, (v, (lo, hi))) in q.iter().zip(&chain.limits).enumerate() {
            if !v.is_finite() || v < lo || v > hi {
                return Err(MoveError::JointLimit { joint: chain.joint_names[i].clone(), value: *v, lower: *lo, upper: *hi });
            }
        }
        self.q = q.to_vec();
        self.update_poses();
        Ok(())
    }

    pub fn status(&self) -> &MoveStatus {
        &self.motion.status
    }
}

pub(crate) fn step_arm_motion(settings: Res<SimSettings>, mut arms: Query<&mut Arm>) {
    for arm in &mut arms {
        // Only a moving arm is touched, so `Changed<Arm>` means "moved this tick".
        if arm.motion.is_moving() {
            let arm = arm.into_inner();
            arm.motion.step(&arm.tcp, settings.timestep_s, &mut arm.q);
            arm.update_poses();
        }
    }
}

/// Moves every link body of an arm that moved to where its joint state puts it (kinematic
/// bodies follow `Transform`).
fn place_arm_links(arms: Query<&Arm, Changed<Arm>>, mut transforms: Query<&mut Transform, With<ArmLink>>) {
    for arm in &arms {
        let poses = link_poses(&arm.model, &arm.q);
        for (pose, entity) in poses.iter().zip(&arm.links) {
            if let Ok(mut transform) = transforms.get_mut(*entity) {
                *transform = affine_to_transform(&(arm.world_from_base * *pose));
            }
        }
    }
}

/// Records contacts as they begin and end, each beginning logged with the part touched and the
/// point where (Rapier's deepest contact point, on the part). A link and a part (or the other
/// arm's link) touch when Rapier's deepest contact point between them is at zero distance or
/// less. Rapier's own collision events are not used: they fire for pairs within its prediction
/// distance (2 cm by default), so near misses would count as contacts.
#[allow(clippy::too_many_arguments)]
fn record_arm_contacts(
    rapier: ReadRapierContext,
    clock: Res<SimClock>,
    activity: Res<GraspActivity>,
    links: Query<(Entity, &ArmLink)>,
    arms: Query<&Arm>,
    parts: Query<&WorldPart>,
    mut touching: Local<BTreeSet<(Entity, Entity)>>,
    mut contacts: ResMut<ArmContacts>,
    mut log: ResMut<EventLog>,
    poses: Query<&GlobalTransform>,
) {
    let Ok(context) = rapier.single() else { return };
    // The pairs touching now, each with where it touches, in the other collider's local frame.
    let mut now = std::collections::BTreeMap::new();
    for (this, _) in &links {
        for pair in context.contact_pairs_with(this) {
            let this_first = pair.collider1() == Some(this);
            let other = if this_first { pair.collider2() } else { pair.collider1() };
            let Some(other) = other else { continue };
            if let Some((_, contact)) = pair.find_deepest_contact().filter(|(_, contact)| contact.dist() <= 0.0) {
                now.insert((this, other), if this_first { contact.local_p2() } else { contact.local_p1() });
            }
        }
    }
    let began = now.keys().filter(|p| !touching.contains(p)).map(|p| (p, true));
    let ended = touching.iter().filter(|p| !now.contains_key(p)).map(|p| (p, false));
    let mut found = Vec::new();
    for (&(this, other), started) in began.chain(ended) {
        let Ok((_, link)) = links.get(this) else { continue };
        let Ok(arm) = arms.get(link.arm) else { continue };
        let (touched, part) = match (parts.get(other), links.get(other).and_then(|(_, l)| arms.get(l.arm).map(|a| (a, l)))) {
            (Ok(part), _) => (Touched::Part(part.kind), part.kind.label()),
            (_, Ok((other_arm, l))) if other_arm.role != arm.role => (Touched::Arm(other_arm.role), format!("{} arm {}", other_arm.role.name(), other_arm.model.links[l.link].name)),
            _ => continue,
        };
        // A part is one simple collider on its entity, so its local frame is the entity's.
        let point = matches!(touched, Touched::Part(_)).then(|| now.get(&(this, other)).zip(poses.get(other).ok())).flatten().map(|(p, pose)| pose.transform_point(*p).to_array());
        found.push((ArmContact { tick: clock.tick, role: arm.role, link: arm.model.links[link.link].name.clone(), touched, activity: *activity, started }, part, point));
    }
    *touching = now.into_keys().collect();
    // Entities carry no meaning: sort so that every run records the same list.
    found.sort_by(|(x, px, _), (y, py, _)| (x.role, &x.link, x.touched, x.started, px).cmp(&(y.role, &y.link, y.touched, y.started, py)));
    for (c, part, point) in found.iter().filter(|(c, ..)| c.started) {
        log.push(clock.tick, Event::Contact { arm: c.role.name(), link: c.link.clone(), with: c.touched.name(), part: part.clone(), point: *point, activity: c.activity });
    }
    contacts.0.extend(found.into_iter().map(|(c, ..)| c));
}
