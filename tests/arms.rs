//! The two UR5s in the world: loaded from the lab scene's URDFs, moved through scripted joint and
//! Cartesian targets headless; the TCP ends within 1 mm and 1 mrad of every target, and the link
//! bodies really move through the physics world (their contacts are recorded).

mod common;

use common::{arm_mut, finish_move};

use bevy::prelude::*;
use glam::{DAffine3, DQuat, DVec3};
use pomona::app::{headless_app, step_ticks};
use pomona::sim::RunOptions;
use pomona::motion::MoveStatus;
use pomona::robot::kinematics::pose_error;
use pomona::robot::ArmContacts;
use pomona::scene::ArmRole;
use pomona::scene::layout::PartKind;



fn assert_at(app: &mut App, role: ArmRole, target: &DAffine3) {
    let (dp, dr) = pose_error(&arm_mut(app, role).world_from_tcp, target);
    assert!(dp < 1e-3 && dr < 1e-3, "{role:?} TCP is {dp:.2e} m and {dr:.2e} rad from its target");
}

#[test]
fn both_arms_follow_scripted_joint_and_cartesian_targets() {
    let mut app = headless_app(common::scene("scenes/lab.ron"), RunOptions::default());
    step_ticks(&mut app, 1);
    for role in [ArmRole::Grasp, ArmRole::Search] {
        let start_q = arm_mut(&mut app, role).q.clone();
        assert_eq!(start_q.len(), 6);
        // A joint move, then three straight-line moves: forward, up and turned, back.
        let mut goal_q = start_q.clone();
        goal_q[0] += 0.3;
        goal_q[3] -= 0.2;
        arm_mut(&mut app, role).move_joints(&goal_q).unwrap();
        assert_eq!(finish_move(&mut app, role), MoveStatus::Done);
        assert_eq!(arm_mut(&mut app, role).q, goal_q);
        let home = arm_mut(&mut app, role).world_from_tcp;
        let forward = home.matrix3.z_axis * 0.08;
        let targets = [
            DAffine3 { translation: home.translation + forward, ..home },
            DAffine3::from_rotation_translation(
                DQuat::from_mat3(&home.matrix3) * DQuat::from_rotation_x(0.3),
                home.translation + forward + DVec3::Z * 0.1,
            ),
            home,
        ];
        for target in targets {
            arm_mut(&mut app, role).move_tcp_to(target).unwrap();
            assert_eq!(finish_move(&mut app, role), MoveStatus::Done, "{role:?} towards {target:?}");
            assert_at(&mut app, role, &target);
        }
    }
}

#[test]
fn an_unreachable_target_fails_with_a_reason() {
    let mut app = headless_app(common::scene("scenes/lab.ron"), RunOptions::default());
    step_ticks(&mut app, 1);
    let far = DAffine3::from_translation(DVec3::new(3.0, 3.0, 1.0));
    let err = arm_mut(&mut app, ArmRole::Grasp).move_tcp_to(far).unwrap_err();
    assert!(err.to_string().contains("IK failed"), "{err}");
    assert!(matches!(arm_mut(&mut app, ArmRole::Grasp).status(), MoveStatus::Failed(_)));
}

#[test]
fn link_bodies_touching_an_apple_are_recorded_as_ground_truth() {
    let scene = common::scene("scenes/lab.ron");
    let (apple_a, radius) = (scene.geometry.apples[0].position, scene.geometry.apples[0].radius);
    let mut app = headless_app(scene, RunOptions::default());
    step_ticks(&mut app, 1);
    // Each arm's base stands on its pedestal; nothing else touches before anything moved.
    let resting = |c: &&pomona::robot::ArmContact| !(c.link == "base_link" && matches!(c.touched, pomona::robot::Touched::Part(PartKind::Pedestal(_))));
    assert!(app.world().resource::<ArmContacts>().0.iter().filter(resting).count() == 0, "contacts before anything moved");
    // Drive G's right finger (0.055 m off the TCP, which lies between the open fingers) into
    // apple A's centre, keeping the hand's orientation.
    let home = arm_mut(&mut app, ArmRole::Grasp).world_from_tcp;
    let finger_in_apple = apple_a + home.matrix3.x_axis * 0.055;
    arm_mut(&mut app, ArmRole::Grasp).move_tcp_to(DAffine3 { translation: finger_in_apple, ..home }).unwrap();
    finish_move(&mut app, ArmRole::Grasp);
    let contacts = &app.world().resource::<ArmContacts>().0;
    assert!(
        contacts.iter().any(|c| c.role == ArmRole::Grasp && c.touched == pomona::robot::Touched::Part(PartKind::Apple(0)) && c.started),
        "no contact of G with apple A recorded: {contacts:?}"
    );
    assert!(contacts.iter().filter(resting).all(|c| c.role == ArmRole::Grasp), "S never moved: {contacts:?}");
    // The event log names the apple and where on it the finger touched: on its surface.
    let log = &app.world().resource::<pomona::sim::EventLog>().0;
    let point = log
        .iter()
        .find_map(|e| match &e.event {
            pomona::sim::Event::Contact { with: "apple", part, point, .. } if part == "apple 0" => *point,
            _ => None,
        })
        .expect("a contact event with apple 0 and a point");
    let off_surface = (DVec3::from_array(point.map(f64::from)).distance(apple_a) - radius).abs();
    assert!(off_surface < 0.01, "the contact point {point:?} lies {off_surface} m off apple A's surface");
}

#[test]
fn a_near_miss_is_no_contact() {
    let scene = common::scene("scenes/lab.ron");
    let apple = scene.geometry.apples[0].clone();
    let mut app = headless_app(scene, RunOptions::default());
    step_ticks(&mut app, 1);
    // The fingers straddle apple A's centre with the TCP there: the inner face of each finger
    // (0.05 m off the axis) keeps 1 cm from the apple's surface. Rapier's prediction distance
    // (2 cm) reports such a pair; the ground truth must not.
    let home = arm_mut(&mut app, ArmRole::Grasp).world_from_tcp;
    assert!(0.055 - 0.005 - apple.radius >= 0.01, "the lab's apple A is narrower than the open gripper");
    arm_mut(&mut app, ArmRole::Grasp).move_tcp_to(DAffine3 { translation: apple.position, ..home }).unwrap();
    finish_move(&mut app, ArmRole::Grasp);
    step_ticks(&mut app, 5);
    let contacts = &app.world().resource::<ArmContacts>().0;
    assert!(!contacts.iter().any(|c| c.touched == pomona::robot::Touched::Part(PartKind::Apple(0))), "a 1 cm gap was recorded as a contact: {contacts:?}");
}
