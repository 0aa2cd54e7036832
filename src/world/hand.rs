//! A person's hand in the running scene (the viewer's sandbox): an apple taken off its stem,
//! carried, then dropped or thrown; knocked off its stem; or a branch pushed aside, with all that
//! grows from it (`scene::bend`). The harvest must cope, as the
//! paper says it should: an apple missing where G expects it turns its node green, and one that
//! was moved is found again as a new detection. An apple a hand moved never counts as picked,
//! wherever it comes to rest, unless a gripper takes it up again afterwards.
//!
//! A hand's moves are requests ([`request`]) that the next fixed tick makes, first thing, and
//! logs as `Event::Hand`: whatever the frame rate or speed in the viewer, a move acts at one
//! point of one tick, so the event log and recordings hold the hand's every move, and
//! `replay --verify` makes them again in the same ticks. Tests request moves exactly as the
//! viewer does.

use bevy::prelude::*;
use bevy_rapier3d::prelude::*;

use glam::DQuat;

use super::{Apple, Fallen, Falling, Harvest, Held, InBin, WorldPart, groups, groups_of, stem_joint};
use crate::scene::bend::Bends;
use crate::scene::layout::{PartKind, Pose, world_parts};
use crate::scene::tree::stem_top;
use crate::scene::Material;
use crate::sim::{CurrentScene, Event, EventLog, HandAction, SimClock, SimSystems};

pub(super) fn plugin(app: &mut App) {
    let scene = app.world().resource::<CurrentScene>().0.clone();
    app.init_resource::<HandRequests>()
        .insert_resource(TreeBends::new(&scene))
        .add_systems(FixedUpdate, make_requested_moves.in_set(SimSystems::Hand));
}

/// A hand's move: on an apple, or a push of a branch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum HandMove {
    /// On the apple of this scene index.
    Apple(usize, HandAction),
    /// Turns the branch of this scene index, and all that grows from it, about the branch's base
    /// by this rotation (a unit quaternion, x y z w).
    Branch(usize, [f32; 4]),
}

/// Moves asked for since the last tick, in order; and the last move refused, with why.
#[derive(Resource, Debug, Default)]
pub struct HandRequests {
    pending: Vec<HandMove>,
    pub last_refused: Option<(HandMove, HandRefused)>,
}

/// The tree as hands have bent it, and the poses its branches and leaves grew in.
#[derive(Resource, Debug)]
pub struct TreeBends {
    pub bends: Bends,
    grown: std::collections::BTreeMap<PartKind, Pose>,
}

impl TreeBends {
    fn new(scene: &crate::scene::LoadedScene) -> Self {
        let grown = world_parts(&scene.spec, &scene.geometry).into_iter().filter(|p| matches!(p.kind, PartKind::Branch(_) | PartKind::Leaf(_))).map(|p| (p.kind, p.pose)).collect();
        TreeBends { bends: Bends::new(&scene.geometry), grown }
    }

    /// Where branch or leaf `kind` is now; `None` for any other part.
    pub fn pose_now(&self, kind: PartKind) -> Option<Pose> {
        self.grown.get(&kind).map(|grown| self.bends.pose(kind, *grown))
    }
}

/// Asks for `action` on the apple of scene index `apple`, at the next tick.
pub fn request(world: &mut World, apple: usize, action: HandAction) {
    ask(world, HandMove::Apple(apple, action));
}

/// Asks for branch `branch` to be turned about its base by `turn` (x y z w), at the next tick.
pub fn push_branch(world: &mut World, branch: usize, turn: [f32; 4]) {
    ask(world, HandMove::Branch(branch, turn));
}

/// Asks for `what`, at the next tick.
pub fn ask(world: &mut World, what: HandMove) {
    world.resource_mut::<HandRequests>().pending.push(what);
}

fn make_requested_moves(world: &mut World) {
    let pending = std::mem::take(&mut world.resource_mut::<HandRequests>().pending);
    for what in pending {
        let done = match what {
            HandMove::Apple(apple, action) => act(world, apple, action),
            HandMove::Branch(branch, turn) => push(world, branch, turn),
        };
        if let Err(why) = done {
            world.resource_mut::<HandRequests>().last_refused = Some((what, why));
        }
    }
}

/// An apple in a person's hand: a kinematic body moved to `target` each tick.
#[derive(Component, Debug)]
pub struct InHand {
    pub target: Vec3,
}

/// An apple a person moved, and the tick they first touched it.
#[derive(Component, Debug)]
pub struct ByHand {
    pub tick: u64,
}


/// Does `action` to the apple of scene index `apple`.
fn act(world: &mut World, apple: usize, action: HandAction) -> Result<(), HandRefused> {
    let entity = world.query::<(Entity, &Apple)>().iter(world).find(|(_, a)| a.index == apple).map(|(e, _)| e).ok_or(HandRefused::NotAnApple)?;
    match action {
        HandAction::Take => take(world, entity),
        HandAction::CarryTo(at) => {
            carry_to(world, entity, Vec3::from_array(at));
            Ok(())
        }
        HandAction::LetGo(velocity) => {
            let_go(world, entity, Vec3::from_array(velocity));
            Ok(())
        }
        HandAction::KnockOff => knock_off(world, entity),
    }
}

/// Why a hand cannot take an apple.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum HandRefused {
    #[error("that is not an apple")]
    NotAnApple,
    #[error("a gripper holds it")]
    HeldByGripper,
    #[error("it rests in the bin: it is picked")]
    InBin,
    #[error("that is not a branch")]
    NotABranch,
    #[error("that turn is not a rotation")]
    NotATurn,
}

/// A stem joint with no locked axis: the apple hangs from nothing. Freed rather than removed,
/// since bevy_rapier applies joint changes every tick but removals only once per frame, which
/// would make a run in the viewer differ from the same run headless.
pub(crate) fn cut_stem(parent: Entity) -> ImpulseJoint {
    ImpulseJoint::new(parent, TypedJoint::GenericJoint(GenericJointBuilder::new(JointAxesMask::empty()).build()))
}

/// Takes `apple` off wherever it is (its stem, the ground, the air) into no one's place: cuts
/// the stem, and forgets that it had fallen. Refuses an apple a gripper holds or the bin has.
fn free_apple(world: &mut World, apple: Entity) -> Result<usize, HandRefused> {
    if let Some(why) = refusal(world, apple) {
        return Err(why);
    }
    let entity = world.entity(apple);
    let index = entity.get::<Apple>().ok_or(HandRefused::NotAnApple)?.index;
    let parent = entity.get::<ImpulseJoint>().map_or(apple, |j| j.parent);
    if entity.contains::<Fallen>() {
        world.resource_mut::<Harvest>().fallen.retain(|(i, _)| *i != index);
    }
    let tick = world.resource::<SimClock>().tick;
    let mut entity = world.entity_mut(apple);
    entity.remove::<(Fallen, Falling)>().insert(cut_stem(parent));
    if !entity.contains::<ByHand>() {
        entity.insert(ByHand { tick });
    }
    Ok(index)
}

/// Why a hand may not take `apple`, if it may not.
pub fn refusal(world: &World, apple: Entity) -> Option<HandRefused> {
    let Ok(entity) = world.get_entity(apple) else { return Some(HandRefused::NotAnApple) };
    if !entity.contains::<Apple>() {
        Some(HandRefused::NotAnApple)
    } else if entity.contains::<Held>() {
        Some(HandRefused::HeldByGripper)
    } else if entity.contains::<InBin>() {
        Some(HandRefused::InBin)
    } else {
        None
    }
}

fn log(world: &mut World, apple: usize, action: HandAction) {
    let tick = world.resource::<SimClock>().tick;
    world.resource_mut::<EventLog>().push(tick, Event::Hand { apple, action });
}

/// Takes `apple` in the hand, where it is.
fn take(world: &mut World, apple: Entity) -> Result<(), HandRefused> {
    if world.get::<InHand>(apple).is_some() {
        return Ok(());
    }
    let index = free_apple(world, apple)?;
    let target = world.get::<Transform>(apple).map_or(Vec3::ZERO, |t| t.translation);
    // Carried, it pushes other apples and lands in the bin or on the ground, but not the arms.
    world.entity_mut(apple).insert((InHand { target }, RigidBody::KinematicPositionBased, CollisionGroups::new(groups::APPLE, groups::APPLE | groups::BIN | groups::GROUND)));
    log(world, index, HandAction::Take);
    Ok(())
}

/// Moves the apple in the hand to `target` (it is put there in the arms' step of the tick).
fn carry_to(world: &mut World, apple: Entity, target: Vec3) {
    let Some(index) = world.get::<Apple>(apple).map(|a| a.index) else { return };
    let Some(mut hand) = world.get_mut::<InHand>(apple) else { return };
    if hand.target != target {
        hand.target = target;
        log(world, index, HandAction::CarryTo(target.to_array()));
    }
}

/// Lets go of the apple in the hand, moving at `velocity`: it drops, or is thrown.
fn let_go(world: &mut World, apple: Entity, velocity: Vec3) {
    let Some(index) = world.get::<Apple>(apple).map(|a| a.index) else { return };
    if world.get::<InHand>(apple).is_none() {
        return;
    }
    world.entity_mut(apple).remove::<InHand>().insert((RigidBody::Dynamic, Velocity::linear(velocity), Falling { still_ticks: 0 }, groups_of(Material::Apple)));
    log(world, index, HandAction::LetGo(velocity.to_array()));
}

/// Knocks `apple` off its stem: it falls where it hangs.
fn knock_off(world: &mut World, apple: Entity) -> Result<(), HandRefused> {
    if world.get::<InHand>(apple).is_some() {
        let_go(world, apple, Vec3::ZERO);
        return Ok(());
    }
    let index = free_apple(world, apple)?;
    world.entity_mut(apple).insert(Falling { still_ticks: 0 });
    log(world, index, HandAction::KnockOff);
    Ok(())
}

/// Turns branch `branch` and all that grows from it about the branch's base. Branches and leaves
/// go to their bent poses (computed from where they grew, in f64); apples still on their stems
/// turn with them and their stems' anchors move. Transforms and global transforms are both set,
/// so that rapier takes the new poses in this very tick, whatever the frame rate.
fn push(world: &mut World, branch: usize, turn: [f32; 4]) -> Result<(), HandRefused> {
    let rotation = DQuat::from_array(turn.map(f64::from));
    if !rotation.is_finite() || (rotation.length() - 1.0).abs() > 1e-3 {
        return Err(HandRefused::NotATurn);
    }
    let scene = world.resource::<CurrentScene>().0.clone();
    let geometry = &scene.geometry;
    let (pivot, beyond) = {
        let mut tree = world.resource_mut::<TreeBends>();
        let pivot = tree.bends.base(geometry, branch).ok_or(HandRefused::NotABranch)?;
        (pivot, tree.bends.turn(geometry, branch, rotation).ok_or(HandRefused::NotABranch)?.clone())
    };
    let rotation = rotation.normalize();
    let moved = |kind: PartKind| match kind {
        PartKind::Branch(i) => beyond.branches.binary_search(&i).is_ok(),
        PartKind::Leaf(i) => beyond.leaves.binary_search(&i).is_ok(),
        _ => false,
    };
    let poses: Vec<(PartKind, Pose)> = {
        let tree = world.resource::<TreeBends>();
        tree.grown.keys().copied().filter(|k| moved(*k)).filter_map(|k| tree.pose_now(k).map(|pose| (k, pose))).collect()
    };
    let mut parts = world.query::<(&WorldPart, &mut Transform, &mut GlobalTransform)>();
    for (part, mut transform, mut global) in parts.iter_mut(world) {
        if let Ok(i) = poses.binary_search_by_key(&part.kind, |(k, _)| *k) {
            *transform = super::pose_to_transform(poses[i].1);
            *global = GlobalTransform::from(*transform);
        }
    }
    let anchors: Vec<(usize, glam::DVec3)> = {
        let tree = world.resource::<TreeBends>();
        beyond.apples.iter().map(|&i| (i, tree.bends.with_stem(i, stem_top(&geometry.apples[i])))).collect()
    };
    let mut on_stems = world.query_filtered::<(&Apple, &mut Transform, &mut GlobalTransform, &mut ImpulseJoint), (Without<Held>, Without<InHand>, Without<InBin>, Without<Fallen>, Without<Falling>, Without<ByHand>)>();
    for (apple, mut transform, mut global, mut joint) in on_stems.iter_mut(world) {
        let Some(&(_, anchor)) = anchors.iter().find(|(i, _)| *i == apple.index) else { continue };
        transform.translation = (pivot + rotation * (transform.translation.as_dvec3() - pivot)).as_vec3();
        transform.rotation = (rotation * transform.rotation.as_dquat()).normalize().as_quat();
        *global = GlobalTransform::from(*transform);
        let grown = &geometry.apples[apple.index];
        *joint = stem_joint(joint.parent, anchor, stem_top(grown) - grown.position);
    }
    let tick = world.resource::<SimClock>().tick;
    world.resource_mut::<EventLog>().push(tick, Event::HandBranch { branch, turn });
    Ok(())
}

/// Apples in a hand go where it is (in the arms' chain of the tick, after the grippers carry
/// theirs: both move apple bodies).
pub(crate) fn carry_in_hand(mut apples: Query<(&InHand, &mut Transform)>) {
    for (hand, mut transform) in &mut apples {
        transform.translation = hand.target;
    }
}
