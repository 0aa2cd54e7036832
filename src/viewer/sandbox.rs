//! The sandbox: a person's hand in the running harvest. Ctrl + left-drag an apple to take it off
//! its stem and carry it; let go to drop it, or let go while moving to throw it. Ctrl +
//! right-click an apple to knock it off its stem. The operations are `world::hand`'s, the same
//! ones the tests drive; this module only turns the mouse into them.

use bevy::prelude::*;

use super::camera::PointerRay;
use crate::scene::layout::Primitive;
use crate::world::hand;
use crate::world::{Apple, WorldPart};

pub(super) fn plugin(app: &mut App) {
    app.init_resource::<Hand>().add_systems(Update, use_hand.after(super::camera::aim_pointer));
}

/// What the hand holds, where it grabbed, and how fast it moves.
#[derive(Resource, Debug, Default)]
pub(super) struct Hand {
    holding: Option<Holding>,
    /// The last thing the hand was refused, for the control panel.
    pub message: Option<String>,
}

#[derive(Debug)]
struct Holding {
    apple: Entity,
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
    let holding = world.resource_mut::<Hand>().holding.take();
    if let Some(mut held) = holding {
        if !left_down {
            hand::let_go(world, held.apple, held.velocity.clamp_length_max(MAX_THROW_SPEED));
            return;
        }
        if let Some(ray) = ray {
            let along = ray.direction.dot(forward);
            if along > 1e-3 {
                let at = ray.origin + *ray.direction * (held.depth / along);
                // Smoothed over a few frames, so a flick throws and a stop drops.
                held.velocity = held.velocity.lerp((at - held.at) / dt, 0.5);
                held.at = at;
                hand::carry_to(world, held.apple, at);
            }
        }
        world.resource_mut::<Hand>().holding = Some(held);
        return;
    }
    let Some(ray) = ray.filter(|_| ctrl && (left_pressed || right_pressed)) else { return };
    let spheres = apple_spheres(world);
    let centers: Vec<(Entity, Vec3)> = spheres.iter().map(|s| (s.0, s.1)).collect();
    let Some((apple, _)) = apple_under(ray, spheres.into_iter()) else { return };
    let result = if left_pressed {
        hand::take(world, apple).map(|()| {
            let at = centers.iter().find(|c| c.0 == apple).map_or(ray.origin, |c| c.1);
            world.resource_mut::<Hand>().holding = Some(Holding { apple, depth: (at - ray.origin).dot(forward), at, velocity: Vec3::ZERO });
        })
    } else {
        hand::knock_off(world, apple)
    };
    world.resource_mut::<Hand>().message = result.err().map(|e| format!("The hand cannot take that apple: {e}."));
}
