//! Spawns the scene's tree, leaves, apples, bin and ground as Rapier bodies.
//!
//! Branches are colliders of one fixed `TreeBody`; leaves are parts of it without colliders,
//! moved by the foliage model (`foliage`), which is their physics; each apple is a dynamic ball
//! hanging from its stem by a spherical joint to the tree. Collision groups keep wood from
//! pushing apples: an apple touches only the ground, the bin, other apples and the arms.

use bevy::prelude::*;
use bevy_rapier3d::prelude::*;

use crate::sim::{CurrentScene, Event, EventLog, SimClock, SimSystems, spawn_body};
use crate::scene::layout::{Part, PartKind, Pose, Primitive, world_parts};
use crate::scene::tree::stem_top;
use crate::scene::Material;

pub mod foliage;
pub mod hand;
pub mod platform;

pub(crate) fn plugin(app: &mut App) {
    app.add_plugins((hand::plugin, foliage::plugin, platform::plugin))
        .init_resource::<Harvest>()
        .add_systems(Startup, spawn_world.in_set(crate::sim::SpawnSystems::World))
        .add_systems(FixedUpdate, settle_falling_apples.in_set(SimSystems::Settle));
}

/// An apple held by a gripper (its stem is cut): a kinematic body kept at `offset` in the TCP frame.
#[derive(Component, Debug)]
pub struct Held {
    pub offset: glam::DVec3,
}

/// An apple let go, falling or rolling, not yet at rest in the bin.
#[derive(Component, Debug)]
pub struct Falling {
    /// Consecutive ticks at rest inside the bin so far.
    pub still_ticks: u32,
}

/// An apple at rest in the bin: picked.
#[derive(Component, Debug)]
pub struct InBin {
    pub tick: u64,
}

/// An apple let go that came to rest outside the bin: fallen, not picked.
#[derive(Component, Debug)]
pub struct Fallen {
    pub tick: u64,
}

/// Apples at rest in the bin, and let-go apples at rest elsewhere, in the order they came to
/// rest: (scene index, tick).
#[derive(Resource, Debug, Default)]
pub struct Harvest {
    pub picked: Vec<(usize, u64)>,
    pub fallen: Vec<(usize, u64)>,
}

/// An apple is at rest once it has moved slower than this for [`REST_TICKS`] ticks, m/s.
const REST_SPEED: f32 = 0.02;
const REST_TICKS: u32 = 30;

/// A dropped apple counts as picked only once it rests inside the bin; one that comes to rest
/// anywhere else has fallen, and so has one a person's hand moved, wherever it rests.
fn settle_falling_apples(
    mut commands: Commands,
    scene: Res<CurrentScene>,
    clock: Res<SimClock>,
    mut harvest: ResMut<Harvest>,
    mut log: ResMut<EventLog>,
    platform: Res<platform::Platform>,
    mut falling: Query<(Entity, &Apple, &Transform, &Velocity, &mut Falling, Has<hand::ByHand>)>,
) {
    let bin = &platform.bin(&scene.0.spec.bin);
    let (center, half) = (bin.position.as_vec3(), bin.half_extents.as_vec3());
    let mut settled: Vec<(usize, Entity, bool)> = Vec::new();
    for (entity, apple, transform, velocity, mut state, by_hand) in &mut falling {
        let d = transform.translation - center;
        let inside = !by_hand && d.x.abs() < half.x && d.y.abs() < half.y && d.z > 0.0 && d.z < 2.0 * half.z;
        if velocity.linear.length() < REST_SPEED {
            state.still_ticks += 1;
            if state.still_ticks >= REST_TICKS {
                settled.push((apple.index, entity, inside));
            }
        } else {
            state.still_ticks = 0;
        }
    }
    settled.sort();
    for (index, entity, in_bin) in settled {
        let mut apple = commands.entity(entity);
        apple.remove::<Falling>();
        if in_bin {
            apple.insert((InBin { tick: clock.tick }, groups_of(Material::Apple)));
            harvest.picked.push((index, clock.tick));
        } else {
            apple.insert(Fallen { tick: clock.tick });
            harvest.fallen.push((index, clock.tick));
        }
        log.push(clock.tick, Event::Rest { apple: index, in_bin });
    }
}

/// A piece of the scene: what it is, its shape in its own frame, and its material.
#[derive(Component, Clone, Debug)]
pub struct WorldPart {
    pub kind: PartKind,
    pub primitive: Primitive,
    pub material: Material,
}

/// The fixed body that branches and leaves belong to, and that apples hang from.
#[derive(Component, Debug)]
pub struct TreeBody;

/// An apple, with its index and label in the scene.
#[derive(Component, Clone, Debug)]
pub struct Apple {
    pub index: usize,
    pub label: Option<String>,
}

/// Collision group memberships.
pub mod groups {
    use bevy_rapier3d::prelude::Group;
    pub const GROUND: Group = Group::GROUP_1;
    pub const BARK: Group = Group::GROUP_2;
    pub const LEAF: Group = Group::GROUP_3;
    pub const APPLE: Group = Group::GROUP_4;
    pub const BIN: Group = Group::GROUP_5;
    /// The grasp arm's links, and the search arm's: each arm touches the other, never itself.
    pub const GRASP_ARM: Group = Group::GROUP_6;
    pub const SEARCH_ARM: Group = Group::GROUP_7;
    pub const ARM: Group = GRASP_ARM.union(SEARCH_ARM);
}

/// Density of apple flesh, kg/m³.
const APPLE_DENSITY: f32 = 800.0;

pub fn pose_to_transform(pose: Pose) -> Transform {
    Transform { translation: pose.translation.as_vec3(), rotation: pose.rotation.as_quat(), scale: Vec3::ONE }
}

pub fn primitive_collider(primitive: Primitive) -> Collider {
    match primitive {
        Primitive::Sphere { radius } => Collider::ball(radius as f32),
        Primitive::Capsule { half_length, radius } => Collider::capsule_z(half_length as f32, radius as f32),
        Primitive::Cuboid { half_extents: h } => Collider::cuboid(h.x as f32, h.y as f32, h.z as f32),
    }
}

fn groups_of(material: Material) -> CollisionGroups {
    use groups::*;
    match material {
        Material::Apple => CollisionGroups::new(APPLE, GROUND | APPLE | BIN | ARM),
        Material::Leaf => CollisionGroups::new(LEAF, ARM),
        Material::Bark => CollisionGroups::new(BARK, ARM),
        Material::Bin => CollisionGroups::new(BIN, APPLE | ARM),
        Material::Ground => CollisionGroups::new(GROUND, APPLE | ARM),
        Material::Arm => CollisionGroups::new(ARM, Group::ALL),
    }
}

/// Spawns the scene's parts one by one, each handed to rapier at once: see
/// [`crate::sim::TakeInBodies`].
fn spawn_world(world: &mut World) {
    let scene = world.resource::<CurrentScene>().0.clone();
    let tree = spawn_body(world, (Name::new("tree"), TreeBody, RigidBody::Fixed, Transform::IDENTITY));
    for part in world_parts(&scene.spec, &scene.geometry) {
        let Part { kind, primitive, pose, material } = part;
        let common = (
            WorldPart { kind, primitive, material },
            primitive_collider(primitive),
            groups_of(material),
            pose_to_transform(pose),
        );
        match kind {
            PartKind::Ground => {
                spawn_body(world, (Name::new(format!("{kind:?}")), RigidBody::Fixed, common));
            }
            PartKind::BinWall(_) | PartKind::Pedestal(_) => {
                let on = platform::OnPlatform { rest: pose.translation.as_vec3() };
                spawn_body(world, (Name::new(format!("{kind:?}")), RigidBody::Fixed, on, common));
            }
            PartKind::Branch(_) => {
                spawn_body(world, (common, ChildOf(tree)));
            }
            // A leaf's physics is the foliage model's (`foliage`): no Rapier collider, which
            // Rapier would fold into the tree body's mass properties again at every swing, and
            // no parent, whose whole hierarchy each swing would mark for transform propagation.
            PartKind::Leaf(_) => {
                world.spawn((WorldPart { kind, primitive, material }, pose_to_transform(pose)));
            }
            PartKind::Apple(index) => {
                let apple = &scene.geometry.apples[index];
                let stem = stem_top(apple);
                spawn_body(world, (
                    Name::new(apple.label.clone().map_or(format!("apple {index}"), |l| format!("apple {l}"))),
                    Apple { index, label: apple.label.clone() },
                    RigidBody::Dynamic,
                    ColliderMassProperties::Density(APPLE_DENSITY),
                    Damping { linear_damping: 0.5, angular_damping: 2.0 },
                    Velocity::default(),
                    stem_joint(tree, stem, stem - apple.position),
                    common,
                ));
            }
        }
    }
}

/// An apple's stem: a spherical joint from `anchor` in the tree's frame (the world's) to
/// `on_apple` in the apple's.
fn stem_joint(tree: Entity, anchor: glam::DVec3, on_apple: glam::DVec3) -> ImpulseJoint {
    ImpulseJoint::new(tree, SphericalJointBuilder::new().local_anchor1(anchor.as_vec3()).local_anchor2(on_apple.as_vec3()))
}

/// Pose of every scene part, sorted by part: the simulation state the determinism checks compare.
pub fn part_poses(world: &mut World) -> Vec<(PartKind, Vec3, Quat)> {
    let mut query = world.query::<(&WorldPart, &Transform)>();
    let mut poses: Vec<_> = query.iter(world).map(|(p, t)| (p.kind, t.translation, t.rotation)).collect();
    poses.sort_by_key(|(kind, _, _)| *kind);
    poses
}
