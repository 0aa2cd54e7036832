//! The surfaces a camera sees at one instant, and how a camera renders them: the static layer
//! (tree, bin, ground, pedestals: built once), and the moving one (apples and arm links). Pure:
//! the simulation gathers the moving parts from its bodies (`plugin::surfaces`), a recording
//! from its records (`replay::mcap`), and both render the same frames.

use std::sync::Arc;

use glam::{DAffine3, Quat};
use rand::RngCore;
use serde_json::json;

use super::camera::{DepthRange, Frame, Intrinsics, Layer, Noise, apply_noise, render, render_reference};
use super::raycast::{RayScene, Shape};
use super::{link_shape, primitive_shape, srgb_to_linear};
use crate::robot::model::LinkShape;
use crate::scene::layout::{PartKind, Pose, Primitive, world_parts};
use crate::scene::{ArmRole, CameraSpec, Material, SceneGeometry, SceneSpec};

/// What a surface belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Surface {
    Part(PartKind),
    ArmLink { role: ArmRole, link: usize },
}

/// Primitives with their materials, colours and owners, and a BVH over them.
#[derive(Debug)]
pub struct SurfaceLayer {
    pub scene: RayScene,
    pub shapes: Vec<Shape>,
    pub materials: Vec<Material>,
    /// Linear RGB, for shading.
    pub colors: Vec<[f32; 3]>,
    pub owners: Vec<Surface>,
}

impl SurfaceLayer {
    pub fn new(items: Vec<(Shape, Material, [f32; 3], Surface)>) -> Self {
        let shapes: Vec<Shape> = items.iter().map(|i| i.0).collect();
        Self {
            scene: RayScene::new(&shapes),
            materials: items.iter().map(|i| i.1).collect(),
            colors: items.iter().map(|i| i.2.map(srgb_to_linear)).collect(),
            owners: items.iter().map(|i| i.3).collect(),
            shapes,
        }
    }
}

impl SurfaceLayer {
    /// The layer with the primitives of the parts `moved` names at their new shapes (the BVH
    /// refitted, not rebuilt): the static layer with its swung leaves where they are now.
    pub fn with_moved(&self, moved: &[(Surface, Shape)]) -> SurfaceLayer {
        let changes: Vec<(u32, Shape)> = moved.iter().filter_map(|(owner, shape)| Some((self.owners.iter().position(|o| o == owner)? as u32, *shape))).collect();
        let mut shapes = self.shapes.clone();
        for &(i, shape) in &changes {
            shapes[i as usize] = shape;
        }
        SurfaceLayer { scene: self.scene.refitted(&changes), shapes, materials: self.materials.clone(), colors: self.colors.clone(), owners: self.owners.clone() }
    }
}

/// Every surface at one instant: the static layer and the moving one.
#[derive(Debug)]
pub struct Surfaces {
    pub layers: [Arc<SurfaceLayer>; 2],
}

impl Surfaces {
    /// The owner of a frame's `hit` value.
    pub fn owner(&self, hit: u32) -> Option<Surface> {
        let layer = self.layers.get((hit >> 24) as usize)?;
        layer.owners.get((hit & 0x00FF_FFFF) as usize).copied()
    }

    /// The `hit` value pixels showing `surface` carry.
    pub fn hit_id(&self, surface: Surface) -> Option<u32> {
        self.layers.iter().enumerate().find_map(|(l, layer)| layer.owners.iter().position(|o| *o == surface).map(|i| ((l as u32) << 24) | i as u32))
    }

    pub fn render(&self, world_from_camera: &DAffine3, intrinsics: &Intrinsics, range: DepthRange) -> Frame {
        render(&self.as_layers(), &world_from_camera.as_affine3a(), intrinsics, range)
    }

    /// [`render`](Self::render) without the BVH (every ray tests every primitive): the reference.
    pub fn render_reference(&self, world_from_camera: &DAffine3, intrinsics: &Intrinsics, range: DepthRange) -> Frame {
        render_reference(&self.as_layers(), &world_from_camera.as_affine3a(), intrinsics, range)
    }

    fn as_layers(&self) -> Vec<Layer<'_>> {
        self.layers.iter().map(|l| Layer { scene: &l.scene, colors: &l.colors }).collect()
    }

    /// Every primitive the cameras see, in the world frame (the `colliders.json` format).
    pub fn to_json(&self) -> serde_json::Value {
        let list: Vec<serde_json::Value> = self
            .layers
            .iter()
            .flat_map(|l| l.shapes.iter().zip(&l.materials))
            .map(|(shape, material)| match *shape {
                Shape::Sphere { center, radius } => json!({"kind": "sphere", "center": center.to_array(), "radius": radius, "material": material.name()}),
                Shape::Capsule { a, b, radius } => json!({"kind": "capsule", "a": a.to_array(), "b": b.to_array(), "radius": radius, "material": material.name()}),
                Shape::Cuboid { center, rotation, half_extents } => json!({
                    "kind": "cuboid",
                    "center": center.to_array(),
                    "rotation": Quat::from_mat3(&rotation).to_array(),
                    "half_extents": half_extents.to_array(),
                    "material": material.name(),
                }),
            })
            .collect();
        serde_json::Value::Array(list)
    }
}

/// Everything but the apples and the arms: the layer that never moves.
pub fn static_layer(spec: &SceneSpec, geometry: &SceneGeometry) -> Arc<SurfaceLayer> {
    static_layer_of(world_parts(spec, geometry))
}

/// `layer` with the parts that moved where they are now (swung leaves, what the platform
/// carries): each part `moved` names, of `parts`, at its pose; refitted, not rebuilt (the
/// simulation's cameras and the export's share this).
pub fn with_parts_at(layer: &Arc<SurfaceLayer>, parts: &[crate::scene::layout::Part], moved: impl IntoIterator<Item = (PartKind, Pose)>) -> Arc<SurfaceLayer> {
    let moved: Vec<(Surface, Shape)> = moved
        .into_iter()
        .filter_map(|(kind, pose)| {
            let part = parts.iter().find(|p| p.kind == kind)?;
            Some((Surface::Part(part.kind), primitive_shape(part.primitive, &pose)))
        })
        .collect();
    if moved.is_empty() { layer.clone() } else { Arc::new(layer.with_moved(&moved)) }
}

/// The static layer with the tree as hands have bent it.
pub fn bent_static_layer(spec: &SceneSpec, geometry: &SceneGeometry, bends: &crate::scene::bend::Bends) -> Arc<SurfaceLayer> {
    static_layer_of(world_parts(spec, geometry).iter().map(|p| bends.bent(p)).collect())
}

fn static_layer_of(parts: Vec<crate::scene::layout::Part>) -> Arc<SurfaceLayer> {
    let items = parts
        .iter()
        .filter(|p| !matches!(p.kind, PartKind::Apple(_)))
        .map(|p| (primitive_shape(p.primitive, &p.pose), p.material, p.material.instance_color(p.kind.key()), Surface::Part(p.kind)))
        .collect();
    Arc::new(SurfaceLayer::new(items))
}

/// An apple where it is now: what it is, its pose, its shape.
pub type ApplePose = (PartKind, Pose, Primitive);
/// An arm link where it is now: the arm, the link's index, its world pose, its collision shapes.
pub type LinkPose = (ArmRole, usize, DAffine3, Vec<LinkShape>);

/// Every surface: the static layer, then the apples (in scene order) and the arms' links (by arm,
/// then link).
pub fn assemble(static_layer: Arc<SurfaceLayer>, mut apples: Vec<ApplePose>, mut links: Vec<LinkPose>) -> Surfaces {
    apples.sort_by_key(|a| a.0);
    links.sort_by_key(|l| (l.0, l.1));
    let mut items = Vec::new();
    for (kind, pose, primitive) in apples {
        items.push((primitive_shape(primitive, &pose), Material::Apple, Material::Apple.instance_color(kind.key()), Surface::Part(kind)));
    }
    for (role, link, pose, shapes) in links {
        let key = (6 << 32) | ((role as u64) << 16) | link as u64;
        for shape in shapes.iter().filter_map(|s| link_shape(s, &pose)) {
            items.push((shape, Material::Arm, Material::Arm.instance_color(key), Surface::ArmLink { role, link }));
        }
    }
    Surfaces { layers: [static_layer, Arc::new(SurfaceLayer::new(items))] }
}

/// The seed of the noise of `role`'s frame number `frame` in a run of seed `seed`: each frame
/// draws from its own stream, so any frame can be rendered again on its own.
pub fn noise_seed(seed: u64, role: ArmRole, frame: u64) -> u64 {
    crate::rng::derive(seed, &format!("sensing.noise.{}.{frame}", role.name())).next_u64()
}

/// What a camera of `camera`'s make at `world_from_camera` sees of `surfaces`, with the noise of
/// `noise_seed` if given.
pub fn render_camera(surfaces: &Surfaces, world_from_camera: &DAffine3, camera: &CameraSpec, noise_seed: Option<u64>) -> Frame {
    let range = DepthRange { min: camera.min_range_m as f32, max: camera.max_range_m as f32 };
    let mut frame = surfaces.render(world_from_camera, &Intrinsics::from_spec(camera), range);
    if let Some(seed) = noise_seed {
        apply_noise(&mut frame, &Noise::default(), seed);
    }
    frame
}
