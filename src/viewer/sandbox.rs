//! The sandbox: a person's hand in the running harvest. Ctrl + left-drag an apple to take it off
//! its stem and carry it; let go to drop it, or let go while moving to throw it. Ctrl +
//! right-click an apple to knock it off its stem. Ctrl + left-drag a branch to push it aside: it
//! turns about its base, with all that grows from it, and stays where it is let go. The moves
//! are `world::hand`'s requests, made by the next tick, as the tests and `replay --verify` make
//! them; this module only turns the mouse into them.

use bevy::prelude::*;

use super::camera::PointerRay;
use crate::scene::layout::{PartKind, Pose, Primitive};
use crate::sensing::primitive_shape;
use crate::sim::CurrentScene;
use crate::sim::HandAction;
use crate::world::hand::{self, TreeBends};
use crate::world::{Apple, WorldPart};

pub(super) fn plugin(app: &mut App) {
    app.init_resource::<Hand>().add_systems(Update, use_hand.after(super::camera::aim_pointer));
}

/// What the hand holds, where it grabbed, and how fast it moves.
#[derive(Resource, Debug, Default)]
pub(super) struct Hand {
    holding: Option<Holding>,
    pushing: Option<Pushing>,
    /// The last thing the hand was refused, for the control panel.
    pub message: Option<String>,
}

/// A branch in the hand: the point grabbed (where it is now), moved in the plane this far in
/// front of the view, metres.
#[derive(Debug)]
struct Pushing {
    branch: usize,
    grip: Vec3,
    depth: f32,
}

#[derive(Debug)]
struct Holding {
    /// The apple's scene index.
    apple: usize,
    /// The apple is carried in the plane this far in front of the view, metres.
    depth: f32,
    at: Vec3,
    velocity: Vec3,
}

/// A throw is capped at this speed, m/s.
const MAX_THROW_SPEED: f32 = 8.0;

/// The nearest apple the ray passes through, with its distance along the ray.
pub(super) fn apple_under(ray: Ray3d, apples: impl Iterator<Item = (Entity, Vec3, f32)>) -> Option<(Entity, f32)> {
    apples
        .filter_map(|(entity, center, radius)| {
            let to = center - ray.origin;
            let along = to.dot(*ray.direction);
            let miss = (to - *ray.direction * along).length_squared();
            (along > 0.0 && miss <= radius * radius).then(|| (entity, along - (radius * radius - miss).sqrt()))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

/// Every apple: its body, centre and radius.
pub(super) fn apple_spheres(world: &mut World) -> Vec<(Entity, Vec3, f32)> {
    let mut q = world.query_filtered::<(Entity, &WorldPart, &Transform), With<Apple>>();
    q.iter(world)
        .filter_map(|(e, part, t)| match part.primitive {
            Primitive::Sphere { radius } => Some((e, t.translation, radius as f32)),
            _ => None,
        })
        .collect()
}

fn use_hand(world: &mut World) {
    let (ray, forward) = {
        let p = world.resource::<PointerRay>();
        (p.ray, p.forward)
    };
    let (left_down, left_pressed, right_pressed) = {
        let b = world.resource::<ButtonInput<MouseButton>>();
        (b.pressed(MouseButton::Left), b.just_pressed(MouseButton::Left), b.just_pressed(MouseButton::Right))
    };
    let ctrl = world.resource::<ButtonInput<KeyCode>>().any_pressed([KeyCode::ControlLeft, KeyCode::ControlRight]);
    let dt = world.resource::<Time<Real>>().delta_secs().max(1e-3);
    if let Some(pushing) = world.resource_mut::<Hand>().pushing.take() {
        if left_down {
            let pushing = match ray {
                Some(ray) => push(world, pushing, ray, forward),
                None => pushing,
            };
            world.resource_mut::<Hand>().pushing = Some(pushing);
        }
        return;
    }
    let holding = world.resource_mut::<Hand>().holding.take();
    if let Some(mut held) = holding {
        if !left_down {
            hand::request(world, held.apple, HandAction::LetGo(held.velocity.clamp_length_max(MAX_THROW_SPEED).to_array()));
            return;
        }
        if let Some(ray) = ray {
            let along = ray.direction.dot(forward);
            if along > 1e-3 {
                let at = ray.origin + *ray.direction * (held.depth / along);
                // Smoothed over a few frames, so a flick throws and a stop drops.
                held.velocity = held.velocity.lerp((at - held.at) / dt, 0.5);
                if at != held.at {
                    hand::request(world, held.apple, HandAction::CarryTo(at.to_array()));
                }
                held.at = at;
            }
        }
        world.resource_mut::<Hand>().holding = Some(held);
        return;
    }
    let Some(ray) = ray.filter(|_| ctrl && (left_pressed || right_pressed)) else { return };
    let spheres = apple_spheres(world);
    let apple = apple_under(ray, spheres.iter().copied());
    if left_pressed
        && let Some((branch, along)) = branch_under(world, ray)
        && apple.is_none_or(|(_, a)| along < a)
    {
        let grip = ray.origin + *ray.direction * along;
        world.resource_mut::<Hand>().pushing = Some(Pushing { branch, grip, depth: (grip - ray.origin).dot(forward) });
        return;
    }
    let Some((entity, _)) = apple else { return };
    if let Some(why) = hand::refusal(world, entity) {
        world.resource_mut::<Hand>().message = Some(format!("The hand cannot take that apple: {why}."));
        return;
    }
    let Some(index) = world.get::<Apple>(entity).map(|a| a.index) else { return };
    world.resource_mut::<Hand>().message = None;
    if left_pressed {
        let at = spheres.iter().find(|s| s.0 == entity).map_or(ray.origin, |s| s.1);
        hand::request(world, index, HandAction::Take);
        world.resource_mut::<Hand>().holding = Some(Holding { apple: index, depth: (at - ray.origin).dot(forward), at, velocity: Vec3::ZERO });
    } else {
        hand::request(world, index, HandAction::KnockOff);
    }
}

/// A branch is grabbed within this much of its surface, metres: twigs are a few pixels wide.
const GRAB_MARGIN_M: f64 = 0.015;

/// The nearest branch the ray meets (within [`GRAB_MARGIN_M`]), where it is now, with the
/// distance along the ray.
fn branch_under(world: &mut World, ray: Ray3d) -> Option<(usize, f32)> {
    let mut q = world.query::<(&WorldPart, &Transform)>();
    q.iter(world)
        .filter_map(|(part, t)| match (part.kind, part.primitive) {
            (PartKind::Branch(i), Primitive::Capsule { half_length, radius }) => {
                let grab = Primitive::Capsule { half_length, radius: radius + GRAB_MARGIN_M };
                let shape = primitive_shape(grab, &Pose { translation: t.translation.as_dvec3(), rotation: t.rotation.as_dquat() });
                shape.intersect(ray.origin, *ray.direction, 0.0, 100.0).map(|(along, _)| (i, along))
            }
            _ => None,
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

/// Turns the branch in the hand about its base so that the point grabbed follows the pointer
/// (kept at its distance from the base), and returns where that point is then.
fn push(world: &mut World, mut pushing: Pushing, ray: Ray3d, forward: Vec3) -> Pushing {
    let along = ray.direction.dot(forward);
    if along <= 1e-3 {
        return pushing;
    }
    let at = ray.origin + *ray.direction * (pushing.depth / along);
    let scene = world.resource::<CurrentScene>().0.clone();
    let Some(base) = world.resource::<TreeBends>().bends.base(&scene.geometry, pushing.branch).map(|b| b.as_vec3()) else { return pushing };
    let (from, to) = (pushing.grip - base, at - base);
    if from.length() < 0.01 || to.length() < 0.01 {
        return pushing;
    }
    let turn = Quat::from_rotation_arc(from.normalize(), to.normalize());
    if turn.angle_between(Quat::IDENTITY) > 1e-4 {
        hand::push_branch(world, pushing.branch, turn.to_array());
        pushing.grip = base + turn * from;
    }
    pushing
}
