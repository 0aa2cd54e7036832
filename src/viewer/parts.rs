//! Meshes for the scene's parts and the arms' links, made from the same primitives as their
//! colliders.
//!
//! Each mesh is an entity of its own that follows its body every frame. Giving the bodies child
//! entities instead would change the simulation: Rapier refreshes the global transforms of bodies
//! with children only once per frame, so kinematic links would lag when a frame runs several
//! fixed ticks, and a run in the viewer would differ from the same run headless.

use std::collections::HashMap;
use std::f32::consts::FRAC_PI_2;

use bevy::prelude::*;

use crate::scene::Material;
use crate::scene::layout::Primitive;
use crate::robot::ArmLink;
use crate::robot::model::LinkGeometry;
use crate::world::WorldPart;

pub(super) fn plugin(app: &mut App) {
    app.add_systems(Update, (add_part_meshes, add_arm_link_meshes))
        .add_systems(PostUpdate, (drop_orphans, follow_bodies).chain().before(TransformSystems::Propagate));
}

/// A mesh drawn at its body's pose times `local`.
#[derive(Component, Debug)]
struct FollowBody {
    body: Entity,
    local: Transform,
}

/// A mesh whose body is gone goes too (the editor draws its scene anew after each edit).
fn drop_orphans(mut commands: Commands, bodies: Query<(), Without<FollowBody>>, meshes: Query<(Entity, &FollowBody)>) {
    for (entity, follow) in &meshes {
        if !bodies.contains(follow.body) {
            commands.entity(entity).despawn();
        }
    }
}

fn follow_bodies(bodies: Query<&Transform, Without<FollowBody>>, mut meshes: Query<(&FollowBody, &mut Transform)>) {
    for (follow, mut transform) in &mut meshes {
        if let Ok(body) = bodies.get(follow.body) {
            *transform = *body * follow.local;
        }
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
    quality: Res<super::Quality>,
) {
    // Coarser meshes for a software rasterizer.
    let (subdivisions, latitudes, longitudes) = if *quality == super::Quality::Low { (2, 4, 8) } else { (4, 8, 12) };
    for (entity, part) in &parts {
        let material = cache.materials.entry(part.material).or_insert_with(|| materials.add(standard_material(part.material))).clone();
        let (mesh, transform) = match part.primitive {
            Primitive::Sphere { radius } => {
                let mesh = cache.sphere.get_or_insert_with(|| meshes.add(Sphere::new(1.0).mesh().ico(subdivisions).expect("few subdivisions"))).clone();
                (mesh, Transform::from_scale(Vec3::splat(radius as f32)))
            }
            Primitive::Capsule { half_length, radius } => {
                let mesh = meshes.add(Capsule3d::new(radius as f32, 2.0 * half_length as f32).mesh().rings(1).latitudes(latitudes).longitudes(longitudes));
                (mesh, Transform::from_rotation(Quat::from_rotation_x(FRAC_PI_2)))
            }
            Primitive::Cuboid { half_extents } => {
                let mesh = cache.cube.get_or_insert_with(|| meshes.add(Cuboid::new(1.0, 1.0, 1.0))).clone();
                (mesh, Transform::from_scale(2.0 * half_extents.as_vec3()))
            }
        };
        commands.spawn((Mesh3d(mesh), MeshMaterial3d(material), Transform::IDENTITY, FollowBody { body: entity, local: transform }));
    }
}

/// Arm links drawn from their URDF visual geometry (primitives; mesh files are not drawn).
fn add_arm_link_meshes(
    mut commands: Commands,
    links: Query<(Entity, &ArmLink), Added<ArmLink>>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
    mut cache: Local<MeshCache>,
) {
    for (entity, link) in &links {
        let material = cache.materials.entry(Material::Arm).or_insert_with(|| materials.add(standard_material(Material::Arm))).clone();
        let mut children = Vec::new();
        for shape in &link.visuals {
            let origin = crate::robot::affine_to_transform(&shape.origin);
            let (mesh, local) = match &shape.geometry {
                LinkGeometry::Cylinder { radius, length } => {
                    (meshes.add(Cylinder::new(*radius as f32, *length as f32)), Transform::from_rotation(Quat::from_rotation_x(FRAC_PI_2)))
                }
                LinkGeometry::Capsule { radius, length } => {
                    (meshes.add(Capsule3d::new(*radius as f32, *length as f32)), Transform::from_rotation(Quat::from_rotation_x(FRAC_PI_2)))
                }
                LinkGeometry::Box { size } => (meshes.add(Cuboid::new(size.x as f32, size.y as f32, size.z as f32)), Transform::IDENTITY),
                LinkGeometry::Sphere { radius } => (meshes.add(Sphere::new(*radius as f32)), Transform::IDENTITY),
                LinkGeometry::Mesh { .. } => continue,
            };
            children.push((Mesh3d(mesh), MeshMaterial3d(material.clone()), origin * local));
        }
        for (mesh, material, local) in children {
            commands.spawn((mesh, material, Transform::IDENTITY, FollowBody { body: entity, local }));
        }
    }
}
