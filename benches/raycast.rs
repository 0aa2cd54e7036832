//! One 640 × 480 RGB-D frame of a tree-like scene of 3,360 primitives (300 capsules, 3,000 thin
//! boxes, 60 balls), rendered by Pomona's BVH ray caster on one and on two threads, and by a loop
//! of Rapier's `cast_ray` per pixel (the baseline), in the same run. Prints the rays per second of
//! each, their ratios, and how often Rapier's depth disagrees with the exact caster.

use std::hint::black_box;
use std::time::Instant;

use bevy_rapier3d::rapier::prelude::{ColliderBuilder, PhysicsWorld, QueryFilter, Ray};
use criterion::{Criterion, criterion_group, criterion_main};
use glam::{Affine3A, DVec3, Quat, Vec3};
use pomona::motion::scan::look_pose;
use pomona::scene::layout::{LEAF_ASPECT, LEAF_THICKNESS};
use pomona::scene::tree::{generate_tree, hang_apples};
use pomona::scene::{ProceduralApples, TreeParams};
use pomona::sensing::camera::{DepthRange, Frame, Intrinsics, Layer, render};
use pomona::sensing::raycast::{RayScene, Shape};

fn scene() -> Vec<Shape> {
    let tree = generate_tree(&TreeParams { branching_depth: 4, leaf_density: 300.0, seed: 3, ..TreeParams::default() });
    let apples = hang_apples(&tree.branches, &ProceduralApples { count: 60, seed: 2, ..Default::default() }).expect("60 apples fit");
    assert!(tree.branches.len() >= 300 && tree.leaves.len() >= 3000, "{} branches, {} leaves", tree.branches.len(), tree.leaves.len());
    let mut shapes: Vec<Shape> = tree.branches[..300].iter().map(|b| Shape::Capsule { a: b.a.as_vec3(), b: b.b.as_vec3(), radius: b.radius as f32 }).collect();
    shapes.extend(tree.leaves[..3000].iter().map(|l| {
        let rotation = glam::Mat3::from_quat(Quat::from_rotation_arc(Vec3::Z, l.normal.normalize().as_vec3()));
        let half = Vec3::new(l.size as f32 / 2.0, (l.size * LEAF_ASPECT) as f32 / 2.0, LEAF_THICKNESS as f32 / 2.0);
        Shape::Cuboid { center: l.center.as_vec3(), rotation, half_extents: half }
    }));
    shapes.extend(apples.iter().map(|a| Shape::Sphere { center: a.position.as_vec3(), radius: a.radius as f32 }));
    shapes
}

fn camera() -> (Affine3A, Intrinsics) {
    let pose = look_pose(DVec3::new(0.6, 0.1, 1.0), DVec3::new(0.0, 1.0, 0.6));
    (Affine3A::from_mat3_translation(pose.matrix3.as_mat3(), pose.translation.as_vec3()), Intrinsics::from_fov(640, 480, 87.0, 70.9))
}

fn rapier_world(shapes: &[Shape]) -> PhysicsWorld {
    let mut world = PhysicsWorld::new();
    for s in shapes {
        let builder = match *s {
            Shape::Sphere { center, radius } => ColliderBuilder::ball(radius).translation(center),
            Shape::Capsule { a, b, radius } => ColliderBuilder::capsule_from_endpoints(a, b, radius),
            Shape::Cuboid { center, rotation, half_extents } => ColliderBuilder::cuboid(half_extents.x, half_extents.y, half_extents.z)
                .position(bevy_rapier3d::rapier::math::Pose::from_parts(center, Quat::from_mat3(&rotation))),
        };
        world.insert_collider(builder, None);
    }
    world.step();
    world
}

/// Depth by Rapier's `cast_ray`, pixel by pixel on one thread.
fn render_rapier(world: &PhysicsWorld, pose: &Affine3A, k: &Intrinsics) -> Vec<f32> {
    let origin = Vec3::from(pose.translation);
    let mut depth = Vec::with_capacity((k.width * k.height) as usize);
    for v in 0..k.height {
        for u in 0..k.width {
            let ray_cam = k.ray(u as f64, v as f64);
            let dir = Vec3::from(pose.matrix3 * glam::Vec3A::from(ray_cam.normalize()));
            let hit = world.cast_ray(&Ray::new(origin, dir), 100.0, true, QueryFilter::default());
            depth.push(hit.map_or(0.0, |(_, t)| t / ray_cam.length()));
        }
    }
    depth
}

fn frames(c: &mut Criterion) {
    let shapes = scene();
    let colors = vec![[0.5, 0.4, 0.3]; shapes.len()];
    let bvh = RayScene::new(&shapes);
    let layers = [Layer { scene: &bvh, colors: &colors }];
    let (pose, k) = camera();
    let range = DepthRange { min: 0.0, max: 100.0 };
    let pixels = (k.width * k.height) as f64;
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let world = rapier_world(&shapes);

    // Agreement with Rapier (information): pixels where depth differs by more than 1 mm.
    let exact: Frame = render(&layers, &pose, &k, range);
    let rapier_depth = render_rapier(&world, &pose, &k);
    let hit_pixels = exact.depth.iter().filter(|z| **z > 0.0).count();
    let off = exact.depth.iter().zip(&rapier_depth).filter(|(a, b)| (**a - **b).abs() > 1e-3).count();
    println!("scene: {} primitives; frame 640x480, {:.1} % of pixels hit something", shapes.len(), 100.0 * hit_pixels as f64 / pixels);
    println!("Rapier cast_ray disagrees with the exact caster by > 1 mm on {off} pixels ({:.2} % of hit pixels)", 100.0 * off as f64 / hit_pixels as f64);

    let mut group = c.benchmark_group("raycast_640x480");
    group.sample_size(10);
    group.bench_function("pomona_bvh_1_thread", |b| b.iter(|| one.install(|| black_box(render(&layers, &pose, &k, range)))));
    group.bench_function("pomona_bvh_2_threads", |b| b.iter(|| two.install(|| black_box(render(&layers, &pose, &k, range)))));
    group.bench_function("rapier_cast_ray_1_thread", |b| b.iter(|| black_box(render_rapier(&world, &pose, &k))));
    group.finish();

    // The same three, timed directly for a summary with ratios.
    let time = |f: &dyn Fn()| {
        let runs = 5;
        let start = Instant::now();
        for _ in 0..runs {
            f();
        }
        start.elapsed().as_secs_f64() / runs as f64
    };
    let t1 = time(&|| one.install(|| drop(black_box(render(&layers, &pose, &k, range)))));
    let t2 = time(&|| two.install(|| drop(black_box(render(&layers, &pose, &k, range)))));
    let tr = time(&|| drop(black_box(render_rapier(&world, &pose, &k))));
    println!("summary (ms per frame, Mrays/s):");
    println!("  rapier cast_ray, 1 thread : {:7.1} ms  {:5.2} Mrays/s  (baseline)", tr * 1e3, pixels / tr / 1e6);
    println!("  pomona BVH, 1 thread      : {:7.1} ms  {:5.2} Mrays/s  {:4.1}x the baseline", t1 * 1e3, pixels / t1 / 1e6, tr / t1);
    println!("  pomona BVH, 2 threads     : {:7.1} ms  {:5.2} Mrays/s  {:4.1}x the baseline, {:.2}x one thread", t2 * 1e3, pixels / t2 / 1e6, tr / t2, t1 / t2);
}

criterion_group!(benches, frames);
criterion_main!(benches);
