//! A person's hand in the running scene (the viewer's sandbox): an apple taken off its stem,
//! carried, then dropped or thrown; or knocked off its stem. The harvest must cope, as the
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

use super::{Apple, Fallen, Falling, Harvest, Held, InBin, groups, groups_of};
use crate::scene::Material;
use crate::sim::{Event, EventLog, SimClock, SimSystems};

pub(super) fn plugin(app: &mut App) {
    app.init_resource::<HandRequests>().add_systems(FixedUpdate, make_requested_moves.in_set(SimSystems::Hand));
}

/// Moves asked for since the last tick, in order: (apple's scene index, move); and the last move
/// refused, with why.
#[derive(Resource, Debug, Default)]
pub struct HandRequests {
    pending: Vec<(usize, HandAction)>,
    pub last_refused: Option<(usize, HandRefused)>,
}

/// Asks for `action` on the apple of scene index `apple`, at the next tick.
pub fn request(world: &mut World, apple: usize, action: HandAction) {
    world.resource_mut::<HandRequests>().pending.push((apple, action));
}

fn make_requested_moves(world: &mut World) {
    let pending = std::mem::take(&mut world.resource_mut::<HandRequests>().pending);
    for (apple, action) in pending {
        if let Err(why) = act(world, apple, action) {
            world.resource_mut::<HandRequests>().last_refused = Some((apple, why));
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

/// What a hand did to an apple, as logged and replayed.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HandAction {
    Take,
    /// Carry the apple in the hand to this point.
    CarryTo([f32; 3]),
    /// Let go, moving at this velocity.
    LetGo([f32; 3]),
    KnockOff,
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

/// Apples in a hand go where it is (in the arms' chain of the tick, after the grippers carry
/// theirs: both move apple bodies).
pub(crate) fn carry_in_hand(mut apples: Query<(&InHand, &mut Transform)>) {
    for (hand, mut transform) in &mut apples {
        transform.translation = hand.target;
    }
}
