//! Ground truth for the metrics and the audit: which apples G could reach and how much of each its
//! start camera sees, computed once the world is spawned. Only reports read this; perception and
//! planning never do.

use bevy::prelude::*;
use serde::Serialize;

use crate::app::CurrentScene;
use crate::metrics::ground_truth::{TrueApple, visible_fractions};
use crate::motion::grasp::reachable_pregrasp;
use crate::robot::Arm;
use crate::scene::ArmRole;
use crate::scene::layout::PartKind;
use crate::sensing::{Surface, preview, surfaces};

pub(crate) fn plugin(app: &mut App) {
    app.init_resource::<GroundTruth>().add_systems(PostStartup, compute_ground_truth);
}

/// How far short of the apple's surface G's pre-grasp pose is, metres.
pub const PREGRASP_STANDOFF_M: f64 = 0.05;

/// What is true of one apple at the start.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AppleTruth {
    pub index: usize,
    pub label: Option<String>,
    /// G can reach a pre-grasp pose in front of it.
    pub in_reach: bool,
    /// Its centre lies in the field of view of G's start camera.
    pub in_grasp_start_view: bool,
    /// Share of its disc G's start camera sees (0 outside the view).
    pub visible_from_grasp_start: f64,
}

#[derive(Resource, Debug, Default)]
pub struct GroundTruth {
    pub apples: Vec<AppleTruth>,
}

fn compute_ground_truth(world: &mut World) {
    let scene = world.resource::<CurrentScene>().0.clone();
    let (tcp, world_from_base) = {
        let mut arms = world.query::<&Arm>();
        let g = arms.iter(world).find(|a| a.role == ArmRole::Grasp).expect("a scene has a grasp arm");
        (g.tcp.clone(), g.world_from_base)
    };
    let surfaces = surfaces(world);
    let apples: Vec<TrueApple> = scene
        .geometry
        .apples
        .iter()
        .enumerate()
        .map(|(i, a)| TrueApple {
            center: a.position,
            radius: a.radius,
            hit_id: surfaces.hit_id(Surface::Part(PartKind::Apple(i))).expect("every apple is a surface"),
        })
        .collect();
    let start = preview(world, ArmRole::Grasp);
    let visible = visible_fractions(&start.frame, &start.world_from_camera, &apples);
    let truth = scene
        .geometry
        .apples
        .iter()
        .enumerate()
        .map(|(i, a)| AppleTruth {
            index: i,
            label: a.label.clone(),
            in_reach: reachable_pregrasp(&tcp, &world_from_base, a.position, a.radius, PREGRASP_STANDOFF_M, &vec![0.0; tcp.chain.dof()]).is_some(),
            in_grasp_start_view: {
                let c = start.world_from_camera.inverse().transform_point3(a.position).as_vec3();
                start.frame.intrinsics.project(c).is_some_and(|(u, v)| start.frame.intrinsics.contains(u, v))
            },
            visible_from_grasp_start: visible[i],
        })
        .collect();
    world.resource_mut::<GroundTruth>().apples = truth;
}
