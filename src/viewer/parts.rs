//! Meshes for the scene's parts, made from the same primitives as their colliders.
//!
//! The mesh goes on a child entity: scaling a unit mesh there leaves the physics body's own
//! transform unscaled (Rapier would scale the collider too).

use std::collections::HashMap;
use std::f32::consts::FRAC_PI_2;

use bevy::prelude::*;

use crate::scene::Material;
use crate::scene::layout::Primitive;
use crate::world::{TreeBody, WorldPart};

pub(super) fn plugin(app: &mut App) {
    app.add_systems(Update, (make_tree_visible, add_part_meshes));
}

/// Branches and leaves are children of the tree body; it must take part in visibility too.
fn make_tree_visible(mut commands: Commands, trees: Query<Entity, Added<TreeBody>>) {
    for tree in &trees {
        commands.entity(tree).insert(Visibility::default());
    }
}

/// One shared material per surface kind, and the unit meshes.
#[derive(Default)]
struct MeshCache {
    materials: HashMap<Material, Handle<StandardMaterial>>,
    sphere: Option<Handle<Mesh>>,
    cube: Option<Handle<Mesh>>,
}

fn standard_material(material: Material) -> StandardMaterial {
    let [r, g, b] = material.base_color();
    StandardMaterial {
        base_color: Color::srgb(r, g, b),
        perceptual_roughness: if material == Material::Apple { 0.45 } else { 0.85 },
        double_sided: material == Material::Leaf,
        cull_mode: if material == Material::Leaf { None } else { Some(bevy::render::render_resource::Face::Back) },
        ..default()
    }
}

fn add_part_meshes(
    mut commands: Commands,
    parts: Query<(Entity, &WorldPart), Added<WorldPart>>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
    mut cache: Local<MeshCache>,
) {
    for (entity, part) in &parts {
        let material = cache.materials.entry(part.material).or_insert_with(|| materials.add(standard_material(part.material))).clone();
        let (mesh, transform) = match part.primitive {
            Primitive::Sphere { radius } => {
                let mesh = cache.sphere.get_or_insert_with(|| meshes.add(Sphere::new(1.0).mesh().ico(4).unwrap())).clone();
                (mesh, Transform::from_scale(Vec3::splat(radius as f32)))
            }
            Primitive::Capsule { half_length, radius } => {
                let mesh = meshes.add(Capsule3d::new(radius as f32, 2.0 * half_length as f32).mesh().rings(1).latitudes(8).longitudes(12));
                (mesh, Transform::from_rotation(Quat::from_rotation_x(FRAC_PI_2)))
            }
            Primitive::Cuboid { half_extents } => {
                let mesh = cache.cube.get_or_insert_with(|| meshes.add(Cuboid::new(1.0, 1.0, 1.0))).clone();
                (mesh, Transform::from_scale(2.0 * half_extents.as_vec3()))
            }
        };
        commands.entity(entity).insert(Visibility::default()).with_child((Mesh3d(mesh), MeshMaterial3d(material), transform));
    }
}
