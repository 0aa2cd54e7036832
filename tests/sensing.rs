//! Sensing on the orchard: the BVH renderer is exact against brute force, and detection from the
//! images alone finds the apples within the accuracy the issue asks for, noise on and off.

mod common;

use common::arm_mut;

use bevy::prelude::*;
use glam::DAffine3;
use pomona::app::{headless_app, step_ticks};
use pomona::sim::RunOptions;
use pomona::metrics::ground_truth::{DetectionScore, TrueApple, score_detections, visible_fractions};
use pomona::motion::scan;
use pomona::scene::ArmRole;
use pomona::scene::layout::PartKind;
use pomona::sensing::camera::{DepthRange, Intrinsics};
use pomona::sensing::{Surface, capture, surfaces};
use pomona::world::Apple;


/// The joint configurations of an arm's scan that IK reaches.
fn scan_configurations(app: &mut App, role: ArmRole) -> Vec<Vec<f64>> {
    let scene = app.world().resource::<pomona::sim::CurrentScene>().0.clone();
    let spec = scene.spec.arms.iter().find(|a| a.role == role).unwrap().scan();
    let arm = arm_mut(app, role);
    let poses = scan::camera_poses(&spec, &arm.world_from_base);
    scan::joint_targets(&arm.camera, &arm.world_from_base, &poses, &arm.q).into_iter().filter_map(Result::ok).collect()
}

fn true_apples(app: &mut App) -> Vec<TrueApple> {
    let surfaces = surfaces(app.world_mut());
    let world = app.world_mut();
    let mut apples: Vec<(usize, Vec3, f64)> = world
        .query::<(&Apple, &Transform, &pomona::world::WorldPart)>()
        .iter(world)
        .map(|(a, t, p)| {
            let pomona::scene::layout::Primitive::Sphere { radius } = p.primitive else { unreachable!() };
            (a.index, t.translation, radius)
        })
        .collect();
    apples.sort_by_key(|a| a.0);
    apples
        .into_iter()
        .map(|(i, c, r)| TrueApple { center: c.as_dvec3(), radius: r, hit_id: surfaces.hit_id(Surface::Part(PartKind::Apple(i))).unwrap() })
        .collect()
}

#[test]
fn bvh_renderer_is_exact_against_brute_force() {
    let mut app = headless_app(common::scene("scenes/orchard.ron"), RunOptions::default());
    step_ticks(&mut app, 1);
    let mut compared = 0;
    for role in [ArmRole::Grasp, ArmRole::Search] {
        let configurations = scan_configurations(&mut app, role);
        for q in configurations.iter().step_by(4) {
            arm_mut(&mut app, role).set_joints(q).unwrap();
            step_ticks(&mut app, 1);
            let pose: DAffine3 = arm_mut(&mut app, role).world_from_camera;
            let s = surfaces(app.world_mut());
            let k = Intrinsics::from_fov(160, 120, 87.0, 70.9);
            let range = DepthRange { min: 0.1, max: 10.0 };
            let fast = s.render(&pose, &k, range);
            let reference = s.render_reference(&pose, &k, range);
            let mut hits = 0;
            for i in 0..fast.depth.len() {
                assert_eq!(fast.hit[i], reference.hit[i], "pixel {i}: different surface");
                assert!((fast.depth[i] - reference.depth[i]).abs() <= 1e-5, "pixel {i}: {} vs {}", fast.depth[i], reference.depth[i]);
                hits += (fast.hit[i] != u32::MAX) as usize;
            }
            assert!(hits > fast.depth.len() / 4, "the view shows too little to compare");
            compared += 1;
        }
    }
    assert!(compared >= 4, "only {compared} views compared");
}

fn evaluate(noise: bool) -> (DetectionScore, usize) {
    let mut app = headless_app(common::scene("scenes/orchard.ron"), RunOptions::default());
    step_ticks(&mut app, 1);
    let mut total = DetectionScore::default();
    let mut views = 0;
    for role in [ArmRole::Grasp, ArmRole::Search] {
        for q in scan_configurations(&mut app, role) {
            arm_mut(&mut app, role).set_joints(&q).unwrap();
            step_ticks(&mut app, 1);
            let apples = true_apples(&mut app);
            let shot = capture(app.world_mut(), role, Some(noise));
            let visible = visible_fractions(&shot.frame, &shot.world_from_camera, &apples);
            let found: Vec<(glam::DVec3, f64)> = shot.detections.iter().map(|d| (d.center, d.radius)).collect();
            total.add(&score_detections(&found, &apples, &visible));
            views += 1;
        }
    }
    (total, views)
}

#[test]
fn detection_meets_the_accuracy_targets_with_and_without_noise() {
    for noise in [false, true] {
        let (score, views) = evaluate(noise);
        println!(
            "noise {}: {views} views, {} detections, {} half-visible apple sightings: precision {:.3}, recall {:.3}, median centre error {:.4} m, median radius error {:.3}",
            if noise { "on" } else { "off" },
            score.detections,
            score.targets,
            score.precision(),
            score.recall(),
            score.median_center_error_m(),
            score.median_radius_error()
        );
        assert!(views >= 12 && score.targets >= 20, "too little to judge: {views} views, {} targets", score.targets);
        assert!(score.precision() >= 0.95, "precision {}", score.precision());
        assert!(score.recall() >= 0.9, "recall {}", score.recall());
        assert!(score.median_center_error_m() < 0.01, "median centre error {}", score.median_center_error_m());
        assert!(score.median_radius_error() < 0.15, "median radius error {}", score.median_radius_error());
    }
}

/// Pixel classes from the image alone against the renderer's hit channel: 24 views of six
/// orchard trees (both arms, four scan poses each), noise on. Prints the confusion matrix
/// (the README's) and holds the classifier to it: a hard surface is almost never called a leaf
/// or sky (the one error that could let a plan through wood), and most leaves are found.
#[test]
fn pixel_classes_match_the_hit_channel_on_orchard_views() {
    use pomona::sensing::classify::{Confusion, PixelClass};
    let mut confusion = Confusion::default();
    let mut views = 0;
    for tree in 0..6 {
        let scene = std::sync::Arc::new(common::scene("scenes/orchard.ron").with_tree_seed(tree).unwrap());
        let mut app = headless_app(scene, RunOptions::default());
        step_ticks(&mut app, 1);
        for role in [ArmRole::Grasp, ArmRole::Search] {
            let configurations = scan_configurations(&mut app, role);
            let step = (configurations.len() / 2).max(1);
            for q in configurations.iter().step_by(step).take(2) {
                arm_mut(&mut app, role).set_joints(q).unwrap();
                step_ticks(&mut app, 1);
                let shot = capture(app.world_mut(), role, Some(true));
                confusion.add(&shot.frame, &shot.classes, &surfaces(app.world_mut()));
                views += 1;
            }
        }
    }
    println!("{views} views, noise on:\n{}", confusion.to_markdown());
    println!("hard pixels called leaf or sky: {:.4} %", 100.0 * confusion.hard_called_soft());
    assert!(views >= 20, "only {views} views");
    assert!(confusion.total(PixelClass::Leaf) > 100_000 && confusion.total(PixelClass::Wood) > 20_000, "too few leaf or wood pixels to judge");
    assert!(confusion.hard_called_soft() < 0.001, "{:.4} % of hard pixels called soft", 100.0 * confusion.hard_called_soft());
    assert!(confusion.rate(PixelClass::Leaf, PixelClass::Leaf) > 0.95, "leaf recall {}", confusion.rate(PixelClass::Leaf, PixelClass::Leaf));
    assert!(confusion.rate(PixelClass::Wood, PixelClass::Wood) > 0.9, "wood recall {}", confusion.rate(PixelClass::Wood, PixelClass::Wood));
    assert!(confusion.rate(PixelClass::Apple, PixelClass::Apple) > 0.9, "apple recall {}", confusion.rate(PixelClass::Apple, PixelClass::Apple));
    assert!(confusion.rate(PixelClass::Sky, PixelClass::Sky) > 0.99, "sky recall {}", confusion.rate(PixelClass::Sky, PixelClass::Sky));
}
