//! The orchard as physics and as a scene: labelled apples where the paper puts them, occlusion,
//! apples hanging still, and a scripted pick that carries an apple into the bin.

mod common;

use common::{arm_mut, finish_move};

use bevy::prelude::*;
use glam::{DAffine3, DVec3};
use pomona::app::{headless_app, step_ticks};
use pomona::sim::{CurrentScene, RunOptions};
use pomona::metrics::ground_truth::{TrueApple, visible_fractions};
use pomona::motion::{MoveStatus, scan};
use pomona::robot::GripperCommand;
use pomona::scene::ArmRole;
use pomona::scene::layout::PartKind;
use pomona::sensing::{Surface, preview, surfaces};
use pomona::audit::AppleAccounting;
use pomona::world::{Apple, Harvest, part_poses};


/// For each apple, the most of it an arm's camera sees over that arm's whole scan.
fn best_visibility_over_scan(app: &mut App, role: ArmRole) -> Vec<f64> {
    let scene = app.world().resource::<CurrentScene>().0.clone();
    let spec = scene.spec.arms.iter().find(|a| a.role == role).unwrap().scan();
    let targets: Vec<Vec<f64>> = {
        let arm = arm_mut(app, role);
        let poses = scan::camera_poses(&spec, &arm.world_from_base);
        scan::joint_targets(&arm.camera, &arm.world_from_base, &poses, &arm.q).into_iter().filter_map(Result::ok).collect()
    };
    assert!(targets.len() >= 6, "{role:?}: only {} scan poses reachable", targets.len());
    let s = surfaces(app.world_mut());
    let apples: Vec<TrueApple> = scene
        .geometry
        .apples
        .iter()
        .enumerate()
        .map(|(i, a)| TrueApple { center: a.position, radius: a.radius, hit_id: s.hit_id(Surface::Part(PartKind::Apple(i))).unwrap() })
        .collect();
    let mut best = vec![0.0f64; apples.len()];
    for q in targets {
        arm_mut(app, role).set_joints(&q).unwrap();
        step_ticks(app, 1);
        let shot = preview(app.world_mut(), role);
        for (b, v) in best.iter_mut().zip(visible_fractions(&shot.frame, &shot.world_from_camera, &apples)) {
            *b = b.max(v);
        }
    }
    best
}

fn visibility(rel: &str) -> Vec<(String, f64, f64)> {
    let scene = common::scene(rel);
    let labels: Vec<String> = scene.geometry.apples.iter().map(|a| a.label.clone().unwrap_or_default()).collect();
    let mut app = headless_app(scene, RunOptions::default());
    step_ticks(&mut app, 1);
    let g = best_visibility_over_scan(&mut app, ArmRole::Grasp);
    let s = best_visibility_over_scan(&mut app, ArmRole::Search);
    let out: Vec<(String, f64, f64)> = labels.into_iter().zip(g).zip(s).map(|((l, g), s)| (l, g, s)).collect();
    println!("{rel}: (apple, best seen by G, best seen by S): {out:?}");
    out
}

#[test]
fn paper_sim_a_is_seen_by_g_and_b_only_by_s() {
    let v = visibility("scenes/paper_sim.ron");
    let (a, b) = (&v[0], &v[1]);
    assert!(a.1 >= 0.5, "G should see A: {a:?}");
    assert!(b.1 < 0.1, "B should be hidden from G: {b:?}");
    assert!(b.2 >= 0.5, "S should see B: {b:?}");
}

#[test]
fn lab_a_and_b_are_seen_by_g_c_and_d_only_by_s() {
    let v = visibility("scenes/lab.ron");
    for apple in &v[..2] {
        assert!(apple.1 >= 0.5, "G should see {apple:?}");
    }
    for apple in &v[2..] {
        assert!(apple.1 < 0.1, "{apple:?} should be hidden from G");
    }
    // From S's scan D hangs in front of C: S sees all of D and a part of C (HPIRC's poses see
    // the rest).
    assert!(v[3].2 >= 0.5, "S should see {:?}", v[3]);
    assert!(v[2].2 >= 0.1, "S should see a part of {:?}", v[2]);
}

#[test]
fn orchard_hides_a_good_share_of_apples_from_g() {
    let scene = common::scene("scenes/orchard.ron");
    let mut app = headless_app(scene, RunOptions::default());
    step_ticks(&mut app, 1);
    let truth = app.world().resource::<pomona::audit::GroundTruth>().apples.clone();
    let in_view: Vec<_> = truth.iter().filter(|a| a.in_grasp_start_view).collect();
    let fully = in_view.iter().filter(|a| a.visible_from_grasp_start == 0.0).count();
    let mostly = in_view.iter().filter(|a| a.visible_from_grasp_start < 0.5).count();
    let in_reach = truth.iter().filter(|a| a.in_reach).count();
    println!(
        "orchard: {} apples, {in_reach} in G's reach; {} in G's start view, of which {fully} fully and {mostly} fully or mostly (< 50 % visible) occluded",
        truth.len(),
        in_view.len()
    );
    // The calibrated natural tree stands higher and deeper than one arm reaches (over trees
    // 0..100 a median 11 of its 40 apples are in G's reach): a quarter at least.
    assert!(truth.len() >= 20 && in_reach >= truth.len() / 4, "{in_reach} of {} in reach", truth.len());
    assert!(in_view.len() >= 6, "only {} apples in G's start view", in_view.len());
    assert!(mostly * 10 >= in_view.len() * 3, "only {mostly} of {} apples in view are mostly occluded", in_view.len());
}

#[test]
fn untouched_apples_hang_still_for_ten_minutes() {
    let mut app = headless_app(common::scene("scenes/orchard.ron"), RunOptions { max_sim_time_s: Some(700.0), ..Default::default() });
    step_ticks(&mut app, 1);
    let start = part_poses(app.world_mut());
    step_ticks(&mut app, 36_000);
    let end = part_poses(app.world_mut());
    // G harvests meanwhile: apples it touched or picked do not count.
    let touched: Vec<PartKind> = app
        .world()
        .resource::<pomona::robot::ArmContacts>()
        .0
        .iter()
        .filter_map(|c| match c.touched {
            pomona::robot::Touched::Part(p) => Some(p),
            pomona::robot::Touched::Arm(_) => None,
        })
        .collect();
    let picked: Vec<PartKind> = app.world().resource::<Harvest>().picked.iter().map(|p| PartKind::Apple(p.0)).collect();
    let mut worst = 0.0f32;
    let mut untouched = 0;
    for ((kind, t0, _), (_, t1, _)) in start.iter().zip(&end) {
        if matches!(kind, PartKind::Apple(_)) && !touched.contains(kind) && !picked.contains(kind) {
            worst = worst.max(t0.distance(*t1));
            untouched += 1;
        }
    }
    println!("largest displacement of the {untouched} untouched apples over 10 min: {:.2e} m", worst);
    assert!(untouched >= 10, "only {untouched} apples left untouched");
    assert!(worst < 0.001, "an apple moved {worst} m");
}


#[test]
fn a_scripted_pick_carries_apple_a_into_the_bin() {
    let scene = common::scene("scenes/lab.ron");
    let apple = scene.geometry.apples[0].clone();
    let home = scene.spec.bin.home;
    let mut app = headless_app(scene, RunOptions { max_sim_time_s: Some(120.0), ..Default::default() });
    step_ticks(&mut app, 1);
    // Pre-grasp in front of A, straight in, close, back out, over the bin, open.
    let base = arm_mut(&mut app, ArmRole::Grasp).world_from_base.translation;
    let approach = (apple.position - base).with_z(0.0).normalize();
    let pose_at = |p: DVec3| {
        let f = scan::look_pose(p, approach);
        DAffine3::from_mat3_translation(f.matrix3, p)
    };
    let pregrasp = pose_at(apple.position - approach * (apple.radius + 0.06));
    arm_mut(&mut app, ArmRole::Grasp).move_tcp_to(pregrasp).unwrap();
    assert_eq!(finish_move(&mut app, ArmRole::Grasp), MoveStatus::Done);
    arm_mut(&mut app, ArmRole::Grasp).move_tcp_to(pose_at(apple.position)).unwrap();
    assert_eq!(finish_move(&mut app, ArmRole::Grasp), MoveStatus::Done);
    app.world_mut().write_message(GripperCommand { role: ArmRole::Grasp, close: true });
    step_ticks(&mut app, 2);
    let held = app.world_mut().query_filtered::<&Apple, With<pomona::world::Held>>().iter(app.world()).map(|a| a.index).collect::<Vec<_>>();
    assert_eq!(held, vec![0], "the gripper holds apple A");
    arm_mut(&mut app, ArmRole::Grasp).move_tcp_to(pregrasp).unwrap();
    assert_eq!(finish_move(&mut app, ArmRole::Grasp), MoveStatus::Done);
    let over_bin = pose_at(home);
    arm_mut(&mut app, ArmRole::Grasp).move_joints_to_tcp(over_bin).unwrap();
    assert_eq!(finish_move(&mut app, ArmRole::Grasp), MoveStatus::Done);
    // The apple came along: it hangs at the TCP, far from its branch.
    let apple_now = {
        let world = app.world_mut();
        world.query::<(&Apple, &Transform)>().iter(world).find(|(a, _)| a.index == 0).unwrap().1.translation
    };
    assert!(apple_now.as_dvec3().distance(home) < 0.03, "apple A is {} m from the TCP over the bin", apple_now.as_dvec3().distance(home));
    assert!(app.world().resource::<Harvest>().picked.is_empty(), "not counted before it rests in the bin");
    app.world_mut().write_message(GripperCommand { role: ArmRole::Grasp, close: false });
    step_ticks(&mut app, 300);
    let harvest = &app.world().resource::<Harvest>().picked;
    assert_eq!(harvest.iter().map(|p| p.0).collect::<Vec<_>>(), vec![0], "apple A rests in the bin");
    let bin = app.world().resource::<CurrentScene>().0.spec.bin.clone();
    let world = app.world_mut();
    let p = world.query::<(&Apple, &Transform)>().iter(world).find(|(a, _)| a.index == 0).unwrap().1.translation.as_dvec3() - bin.position;
    assert!(p.x.abs() < bin.half_extents.x && p.y.abs() < bin.half_extents.y && p.z > 0.0 && p.z < bin.half_extents.z, "apple A at {p} from the bin's floor centre");
    // Held, falling, in the bin: every tick of it kept the apple accounting.
    let accounting = |app: &App| (app.world().resource::<AppleAccounting>().breaches, app.world().resource::<AppleAccounting>().first.clone());
    assert_eq!(accounting(&app), (0, vec![]));
    // An apple marked fallen that no one let go (nor listed) is caught in the next tick.
    let world = app.world_mut();
    let b = world.query::<(Entity, &Apple)>().iter(world).find(|(_, a)| a.index == 1).unwrap().0;
    world.entity_mut(b).insert(pomona::world::Fallen { tick: 0 });
    step_ticks(&mut app, 1);
    let (breaches, first) = accounting(&app);
    assert!(breaches >= 2, "{first:?}");
    assert!(first.iter().any(|(_, b)| b.contains("apple 1") && b.contains("stem")) && first.iter().any(|(_, b)| b.contains("listed as fallen 0 times")), "{first:?}");
}
