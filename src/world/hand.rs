//! A person's hand in the running scene (the viewer's sandbox): an apple taken off its stem,
//! carried, then dropped or thrown; or knocked off its stem. The harvest must cope, as the
//! paper says it should: an apple missing where G expects it turns its node green, and one that
//! was moved is found again as a new detection. An apple a hand moved never counts as picked,
//! wherever it comes to rest, unless a gripper takes it up again afterwards.
//!
//! These are plain operations on the world, so tests drive them exactly as the viewer does.

use bevy::prelude::*;
use bevy_rapier3d::prelude::*;

use super::{Apple, Fallen, Falling, Harvest, Held, InBin, groups, groups_of};
use crate::scene::Material;
use crate::sim::{Event, EventLog, SimClock};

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

/// Why a hand cannot take an apple.
#[derive(Debug, PartialEq, Eq, thiserror::Error)]
pub enum HandRefused {
    #[error("that is not an apple")]
    NotAnApple,
    #[error("a gripper holds it")]
    HeldByGripper,
    #[error("it rests in the bin: it is picked")]
    InBin,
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
    let entity = world.get_entity(apple).map_err(|_| HandRefused::NotAnApple)?;
    let index = entity.get::<Apple>().ok_or(HandRefused::NotAnApple)?.index;
    if entity.contains::<Held>() {
        return Err(HandRefused::HeldByGripper);
    }
    if entity.contains::<InBin>() {
        return Err(HandRefused::InBin);
    }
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

fn log(world: &mut World, apple: usize, action: &'static str) {
    let tick = world.resource::<SimClock>().tick;
    world.resource_mut::<EventLog>().push(tick, Event::Hand { apple, action });
}

/// Takes `apple` in the hand, where it is.
pub fn take(world: &mut World, apple: Entity) -> Result<(), HandRefused> {
    if world.get::<InHand>(apple).is_some() {
        return Ok(());
    }
    let index = free_apple(world, apple)?;
    let target = world.get::<Transform>(apple).map_or(Vec3::ZERO, |t| t.translation);
    // Carried, it pushes other apples and lands in the bin or on the ground, but not the arms.
    world.entity_mut(apple).insert((InHand { target }, RigidBody::KinematicPositionBased, CollisionGroups::new(groups::APPLE, groups::APPLE | groups::BIN | groups::GROUND)));
    log(world, index, "taken");
    Ok(())
}

/// Moves the apple in the hand towards `target` (it gets there at the next tick).
pub fn carry_to(world: &mut World, apple: Entity, target: Vec3) {
    if let Some(mut hand) = world.get_mut::<InHand>(apple) {
        hand.target = target;
    }
}

/// Lets go of the apple in the hand, moving at `velocity`: it drops, or is thrown.
pub fn let_go(world: &mut World, apple: Entity, velocity: Vec3) {
    let Some(index) = world.get::<Apple>(apple).map(|a| a.index) else { return };
    if world.get::<InHand>(apple).is_none() {
        return;
    }
    world.entity_mut(apple).remove::<InHand>().insert((RigidBody::Dynamic, Velocity::linear(velocity), Falling { still_ticks: 0 }, groups_of(Material::Apple)));
    log(world, index, "let go");
}

/// Knocks `apple` off its stem: it falls where it hangs.
pub fn knock_off(world: &mut World, apple: Entity) -> Result<(), HandRefused> {
    if world.get::<InHand>(apple).is_some() {
        let_go(world, apple, Vec3::ZERO);
        return Ok(());
    }
    let index = free_apple(world, apple)?;
    world.entity_mut(apple).insert(Falling { still_ticks: 0 });
    log(world, index, "knocked off");
    Ok(())
}

/// Apples in a hand go where it is (in the arms' chain of the tick, after the grippers carry
/// theirs: both move apple bodies).
pub(crate) fn carry_in_hand(mut apples: Query<(&InHand, &mut Transform)>) {
    for (hand, mut transform) in &mut apples {
        transform.translation = hand.target;
    }
}
