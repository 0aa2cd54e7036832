//! One 640 × 480 RGB-D frame of a procedural tree (2,426 primitives: 282 branch capsules, 2,094
//! thin leaf boxes, 50 apple balls), rendered by Pomona's tiled caster on one and on two threads,
//! by the same BVH walked ray by ray, and by a loop
//! of Rapier's `cast_ray` per pixel (the baseline), in the same run. Prints the rays per second of
//! each, their ratios, and how often Rapier's depth disagrees with the exact caster.
//!
//! With `--features embree-baseline` (and Debian's `libembree-dev`) it also times Intel Embree 3
//! on the same frame and thread: `rtcIntersect1` per pixel on the same balls (`SPHERE_POINT`),
//! capsules (`ROUND_LINEAR_CURVE`) and boxes (12 triangles each), as incoherent and as coherent
//! rays, and prints Pomona's single-thread speed as a ratio of Embree's.

use std::hint::black_box;
use std::time::Instant;

use bevy_rapier3d::rapier::prelude::{ColliderBuilder, PhysicsWorld, QueryFilter, Ray};
use criterion::{Criterion, criterion_group, criterion_main};
use glam::{Affine3A, DVec3, Quat, Vec3};
use pomona::motion::scan::look_pose;
use pomona::scene::layout::{LEAF_ASPECT, LEAF_THICKNESS};
use pomona::scene::tree::{generate_tree, hang_apples};
use pomona::scene::{ProceduralApples, TreeParams};
use pomona::sensing::camera::{DepthRange, Frame, Intrinsics, Layer, render, render_ray_by_ray};
use pomona::sensing::raycast::{RayScene, Shape};

fn scene() -> Vec<Shape> {
    let tree = generate_tree(&TreeParams { branching_depth: 4, leaf_density: 300.0, seed: 3, ..TreeParams::default() });
    let apples = hang_apples(&tree.branches, &ProceduralApples { count: 50, seed: 2, ..Default::default() }).expect("50 apples fit");
    assert!(tree.branches.len() >= 200 && tree.leaves.len() >= 2000, "{} branches, {} leaves", tree.branches.len(), tree.leaves.len());
    let mut shapes: Vec<Shape> = tree.branches.iter().map(|b| Shape::Capsule { a: b.a.as_vec3(), b: b.b.as_vec3(), radius: b.radius as f32 }).collect();
    shapes.extend(tree.leaves.iter().map(|l| {
        let rotation = glam::Mat3::from_quat(Quat::from_rotation_arc(Vec3::Z, l.normal.normalize().as_vec3()));
        let half = Vec3::new(l.size as f32 / 2.0, (l.size * LEAF_ASPECT) as f32 / 2.0, LEAF_THICKNESS as f32 / 2.0);
        Shape::Cuboid { center: l.center.as_vec3(), rotation, half_extents: half }
    }));
    shapes.extend(apples.iter().map(|a| Shape::Sphere { center: a.position.as_vec3(), radius: a.radius as f32 }));
    shapes
}

/// The two views timed: the whole tree from the alley, and a close look into the crown (most rays
/// hit leaves there).
fn views() -> [(&'static str, Affine3A); 2] {
    let pose = |at: DVec3, forward: DVec3| look_pose(at, forward).as_affine3a();
    [("whole tree", pose(DVec3::new(0.6, 0.1, 1.0), DVec3::new(0.0, 1.0, 0.6))), ("into the crown", pose(DVec3::new(0.1, 0.45, 1.6), DVec3::new(0.0, 1.0, 0.0)))]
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
    let k = Intrinsics::from_fov(640, 480, 87.0, 70.9);
    let range = DepthRange { min: 0.0, max: 100.0 };
    let pixels = (k.width * k.height) as f64;
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let world = rapier_world(&shapes);
    #[cfg(feature = "embree-baseline")]
    let embree_scene = embree::Scene::new(&shapes);

    let (_, pose) = views()[0];
    let mut group = c.benchmark_group("raycast_640x480");
    group.sample_size(10);
    group.bench_function("pomona_tiles_1_thread", |b| b.iter(|| one.install(|| black_box(render(&layers, &pose, &k, range)))));
    group.bench_function("pomona_ray_by_ray_1_thread", |b| b.iter(|| one.install(|| black_box(render_ray_by_ray(&layers, &pose, &k, range)))));
    group.bench_function("pomona_tiles_2_threads", |b| b.iter(|| two.install(|| black_box(render(&layers, &pose, &k, range)))));
    group.bench_function("rapier_cast_ray_1_thread", |b| b.iter(|| black_box(render_rapier(&world, &pose, &k))));
    group.finish();

    // Each view timed directly, for a summary with ratios.
    let time = |f: &dyn Fn()| {
        let runs = 5;
        let start = Instant::now();
        for _ in 0..runs {
            f();
        }
        start.elapsed().as_secs_f64() / runs as f64
    };
    for (name, pose) in views() {
        // Agreement with Rapier (information): pixels where depth differs by more than 1 mm.
        let exact: Frame = render(&layers, &pose, &k, range);
        let hit_pixels = exact.depth.iter().filter(|z| **z > 0.0).count();
        let disagreeing = |depth: &[f32]| 100.0 * exact.depth.iter().zip(depth).filter(|(a, b)| (**a - **b).abs() > 1e-3).count() as f64 / hit_pixels as f64;
        println!("view \"{name}\": {} primitives; frame 640x480, {:.1} % of pixels hit something", shapes.len(), 100.0 * hit_pixels as f64 / pixels);
        println!("  (Rapier's depth differs from the exact caster's by > 1 mm on {:.2} % of hit pixels)", disagreeing(&render_rapier(&world, &pose, &k)));
        let t1 = time(&|| one.install(|| drop(black_box(render(&layers, &pose, &k, range)))));
        let t2 = time(&|| two.install(|| drop(black_box(render(&layers, &pose, &k, range)))));
        let t1_ray_by_ray = time(&|| one.install(|| drop(black_box(render_ray_by_ray(&layers, &pose, &k, range)))));
        let tr = time(&|| drop(black_box(render_rapier(&world, &pose, &k))));
        println!("  rapier cast_ray, 1 thread       : {:7.1} ms  {:5.2} Mrays/s  (baseline)", tr * 1e3, pixels / tr / 1e6);
        println!("  pomona BVH ray by ray, 1 thread : {:7.1} ms  {:5.2} Mrays/s  {:4.1}x the baseline", t1_ray_by_ray * 1e3, pixels / t1_ray_by_ray / 1e6, tr / t1_ray_by_ray);
        println!("  pomona tiles, 1 thread          : {:7.1} ms  {:5.2} Mrays/s  {:4.1}x the baseline, {:.2}x ray by ray", t1 * 1e3, pixels / t1 / 1e6, tr / t1, t1_ray_by_ray / t1);
        println!("  pomona tiles, 2 threads         : {:7.1} ms  {:5.2} Mrays/s  {:4.1}x the baseline, {:.2}x one thread", t2 * 1e3, pixels / t2 / 1e6, tr / t2, t1 / t2);
        #[cfg(feature = "embree-baseline")]
        {
            println!("  (Embree's depth differs from the exact caster's by > 1 mm on {:.2} % of hit pixels)", disagreeing(&embree_scene.render(&pose, &k, false)));
            for (coherent, kind) in [(false, "incoherent"), (true, "coherent  ")] {
                let te = time(&|| drop(black_box(embree_scene.render(&pose, &k, coherent))));
                println!("  embree rtcIntersect1 {kind}, 1 thread: {:7.1} ms  {:5.2} Mrays/s; pomona tiles = {:.2}x, ray by ray = {:.2}x Embree", te * 1e3, pixels / te / 1e6, te / t1, te / t1_ray_by_ray);
            }
        }
    }
}

/// Intel Embree 3 through its C API (the few calls the baseline needs).
#[cfg(feature = "embree-baseline")]
mod embree {
    use std::ffi::c_void;

    use glam::{Affine3A, Vec3};
    use pomona::sensing::camera::Intrinsics;
    use pomona::sensing::raycast::Shape;

    type Handle = *mut c_void;

    #[repr(C)]
    struct Context {
        flags: u32,
        filter: *const c_void,
        inst_id: [u32; 1],
    }

    #[repr(C, align(16))]
    struct RayHit {
        org: [f32; 3],
        tnear: f32,
        dir: [f32; 3],
        time: f32,
        tfar: f32,
        mask: u32,
        id: u32,
        flags: u32,
        ng: [f32; 3],
        u: f32,
        v: f32,
        prim_id: u32,
        geom_id: u32,
        inst_id: [u32; 1],
    }

    #[link(name = "embree3")]
    unsafe extern "C" {
        fn rtcNewDevice(config: *const u8) -> Handle;
        fn rtcNewScene(device: Handle) -> Handle;
        fn rtcSetSceneBuildQuality(scene: Handle, quality: u32);
        fn rtcNewGeometry(device: Handle, kind: u32) -> Handle;
        fn rtcSetNewGeometryBuffer(geometry: Handle, kind: u32, slot: u32, format: u32, stride: usize, count: usize) -> *mut c_void;
        fn rtcCommitGeometry(geometry: Handle);
        fn rtcAttachGeometry(scene: Handle, geometry: Handle) -> u32;
        fn rtcReleaseGeometry(geometry: Handle);
        fn rtcCommitScene(scene: Handle);
        fn rtcIntersect1(scene: Handle, context: *mut Context, ray: *mut RayHit);
    }

    const TRIANGLE: u32 = 0;
    const ROUND_LINEAR_CURVE: u32 = 16;
    const SPHERE_POINT: u32 = 50;
    const INDEX: u32 = 0;
    const VERTEX: u32 = 1;
    const UINT: u32 = 0x5001;
    const UINT3: u32 = 0x5003;
    const FLOAT3: u32 = 0x9003;
    const FLOAT4: u32 = 0x9004;
    const BUILD_QUALITY_HIGH: u32 = 2;
    const COHERENT: u32 = 1;
    const INVALID: u32 = u32::MAX;

    pub struct Scene(Handle);

    /// Copies `items` into a new buffer of `geometry`.
    unsafe fn fill<T: Copy>(geometry: Handle, kind: u32, format: u32, items: &[T]) {
        unsafe {
            let buffer = rtcSetNewGeometryBuffer(geometry, kind, 0, format, size_of::<T>(), items.len()) as *mut T;
            std::ptr::copy_nonoverlapping(items.as_ptr(), buffer, items.len());
        }
    }

    impl Scene {
        pub fn new(shapes: &[Shape]) -> Self {
            let (mut balls, mut curve, mut corners, mut triangles) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            for s in shapes {
                match *s {
                    Shape::Sphere { center, radius } => balls.push([center.x, center.y, center.z, radius]),
                    Shape::Capsule { a, b, radius } => {
                        curve.push([a.x, a.y, a.z, radius]);
                        curve.push([b.x, b.y, b.z, radius]);
                    }
                    Shape::Cuboid { center, rotation, half_extents } => {
                        let first = corners.len() as u32;
                        for k in 0..8 {
                            let sign = Vec3::new(if k & 1 == 0 { -1.0 } else { 1.0 }, if k & 2 == 0 { -1.0 } else { 1.0 }, if k & 4 == 0 { -1.0 } else { 1.0 });
                            corners.push((center + rotation * (sign * half_extents)).to_array());
                        }
                        for [a, b, c, d] in [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]] {
                            triangles.push([first + a, first + b, first + c]);
                            triangles.push([first + a, first + c, first + d]);
                        }
                    }
                }
            }
            let segments: Vec<u32> = (0..curve.len() as u32 / 2).map(|i| 2 * i).collect();
            unsafe {
                let device = rtcNewDevice(std::ptr::null());
                assert!(!device.is_null(), "Embree could not make a device");
                let scene = rtcNewScene(device);
                rtcSetSceneBuildQuality(scene, BUILD_QUALITY_HIGH);
                let add = |kind: u32, buffers: &dyn Fn(Handle)| {
                    let geometry = rtcNewGeometry(device, kind);
                    buffers(geometry);
                    rtcCommitGeometry(geometry);
                    rtcAttachGeometry(scene, geometry);
                    rtcReleaseGeometry(geometry);
                };
                add(SPHERE_POINT, &|g| fill(g, VERTEX, FLOAT4, &balls));
                add(ROUND_LINEAR_CURVE, &|g| {
                    fill(g, VERTEX, FLOAT4, &curve);
                    fill(g, INDEX, UINT, &segments);
                });
                add(TRIANGLE, &|g| {
                    fill(g, VERTEX, FLOAT3, &corners);
                    fill(g, INDEX, UINT3, &triangles);
                });
                rtcCommitScene(scene);
                Scene(scene)
            }
        }

        /// Depth along the optical axis, pixel by pixel on this thread, as Pomona's frame has it.
        pub fn render(&self, pose: &Affine3A, k: &Intrinsics, coherent: bool) -> Vec<f32> {
            let mut context = Context { flags: if coherent { COHERENT } else { 0 }, filter: std::ptr::null(), inst_id: [INVALID] };
            let origin = Vec3::from(pose.translation).to_array();
            let mut depth = Vec::with_capacity((k.width * k.height) as usize);
            for v in 0..k.height {
                for u in 0..k.width {
                    let ray_cam = k.ray(u as f64, v as f64);
                    let dir = Vec3::from(pose.matrix3 * glam::Vec3A::from(ray_cam.normalize()));
                    let mut ray = RayHit { org: origin, tnear: 1e-4, dir: dir.to_array(), time: 0.0, tfar: f32::INFINITY, mask: u32::MAX, id: 0, flags: 0, ng: [0.0; 3], u: 0.0, v: 0.0, prim_id: INVALID, geom_id: INVALID, inst_id: [INVALID] };
                    unsafe { rtcIntersect1(self.0, &mut context, &mut ray) };
                    depth.push(if ray.geom_id == INVALID { 0.0 } else { ray.tfar / ray_cam.length() });
                }
            }
            depth
        }
    }
}

criterion_group!(benches, frames);
criterion_main!(benches);
