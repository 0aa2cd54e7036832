//! RGB-D sensing by ray casting, and apple detection from the images.
//!
//! `raycast`, `camera`, `surfaces` and `detect` are pure; `plugin` gathers the surfaces from the
//! ECS and renders an arm's camera. Detection sees only colour and depth, never which body a ray hit.

pub mod camera;
pub mod classify;
pub mod detect;
pub mod nearest;
pub mod output;
mod plugin;
pub mod raycast;
pub mod surfaces;

pub use plugin::{Capture, CaptureTiming, SensorFrames, capture, capture_timed, plugin, preview, surfaces};
pub use surfaces::{Surface, Surfaces};

use glam::{DAffine3, DQuat, Mat3, Vec3};

use crate::robot::model::{LinkGeometry, LinkShape};
use crate::scene::layout::{Pose, Primitive};
use raycast::Shape;

/// A scene primitive at a world pose, as a ray-cast shape.
pub fn primitive_shape(primitive: Primitive, pose: &Pose) -> Shape {
    let center = pose.translation.as_vec3();
    let rotation = Mat3::from_quat(pose.rotation.as_quat());
    match primitive {
        Primitive::Sphere { radius } => Shape::Sphere { center, radius: radius as f32 },
        Primitive::Capsule { half_length, radius } => {
            let axis = rotation * Vec3::Z * half_length as f32;
            Shape::Capsule { a: center - axis, b: center + axis, radius: radius as f32 }
        }
        Primitive::Cuboid { half_extents } => Shape::Cuboid { center, rotation, half_extents: half_extents.as_vec3() },
    }
}

/// An arm link's collision shape at the link's world pose. Cylinders are seen as capsules of the
/// same length (the ray caster's primitives are spheres, capsules and boxes); mesh geometry is
/// not seen.
pub fn link_shape(shape: &LinkShape, world_from_link: &DAffine3) -> Option<Shape> {
    let pose = *world_from_link * shape.origin;
    let to_pose = |translation| Pose { translation, rotation: DQuat::from_mat3(&pose.matrix3) };
    Some(match &shape.geometry {
        LinkGeometry::Sphere { radius } => primitive_shape(Primitive::Sphere { radius: *radius }, &to_pose(pose.translation)),
        LinkGeometry::Capsule { radius, length } => {
            primitive_shape(Primitive::Capsule { half_length: length / 2.0, radius: *radius }, &to_pose(pose.translation))
        }
        LinkGeometry::Cylinder { radius, length } => {
            let half_length = (length / 2.0 - radius).max(0.0);
            primitive_shape(Primitive::Capsule { half_length, radius: *radius }, &to_pose(pose.translation))
        }
        LinkGeometry::Box { size } => primitive_shape(Primitive::Cuboid { half_extents: *size / 2.0 }, &to_pose(pose.translation)),
        LinkGeometry::Mesh { .. } => return None,
    })
}

/// sRGB component (0–1) to linear light, for shading.
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.040_45 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }
}
