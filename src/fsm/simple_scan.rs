//! SIMPLESCAN: G pitches its camera up and down while stepping towards S; S runs its own scan at
//! the same time. At each pose the arm's camera frame is searched for apples: G adds a green node
//! where it stands and red nodes (with visibility edges) for the apples it sees; S adds blue nodes
//! for apples nobody has seen yet. Only apples within G's reach count (G's configuration space).

use bevy::prelude::*;

use super::{HarvestState, Harvester, PREGRASP_STANDOFF_M, arm, go, on_enter_record, tick};
use crate::app::{CurrentScene, SimSystems};
use crate::motion::grasp::reachable_pregrasp;
use crate::motion::{MoveStatus, scan};
use crate::scene::ArmRole;
use crate::sensing::capture;

pub(super) fn plugin(app: &mut App) {
    on_enter_record(app, HarvestState::SimpleScan);
    app.add_systems(FixedUpdate, scan_step.in_set(SimSystems::Decide).run_if(in_state(HarvestState::SimpleScan)));
}

/// One arm's scan: joint targets, the next one to go to, and whether a move is under way.
#[derive(Debug, Default)]
struct ArmScan {
    targets: Vec<Vec<f64>>,
    next: usize,
    moving: bool,
}

/// Both arms' scans.
#[derive(Resource, Debug, Default)]
pub(super) struct ScanPlan {
    grasp: ArmScan,
    search: ArmScan,
}

impl ScanPlan {
    /// The reachable poses of each arm's scan, as joint targets.
    pub(super) fn for_scene(world: &mut World) -> Self {
        let scene = world.resource::<CurrentScene>().0.clone();
        let mut plan = ScanPlan::default();
        for role in [ArmRole::Grasp, ArmRole::Search] {
            let spec = scene.spec.arms.iter().find(|a| a.role == role).expect("both arms").scan();
            let a = arm(world, role);
            let poses = scan::camera_poses(&spec, &a.world_from_base);
            let targets = scan::joint_targets(&a.camera, &a.world_from_base, &poses, &a.q).into_iter().filter_map(Result::ok).collect();
            *plan.arm_mut(role) = ArmScan { targets, next: 0, moving: false };
        }
        plan
    }

    fn arm_mut(&mut self, role: ArmRole) -> &mut ArmScan {
        match role {
            ArmRole::Grasp => &mut self.grasp,
            ArmRole::Search => &mut self.search,
        }
    }
}

fn scan_step(world: &mut World) {
    let mut done = true;
    for role in [ArmRole::Grasp, ArmRole::Search] {
        let status = arm(world, role).status().clone();
        if status == MoveStatus::Moving {
            done = false;
            continue;
        }
        let mut plan = world.resource_mut::<ScanPlan>();
        let state = plan.arm_mut(role);
        if state.moving {
            state.moving = false;
            look_and_record(world, role);
        }
        let mut plan = world.resource_mut::<ScanPlan>();
        let state = plan.arm_mut(role);
        if state.next < state.targets.len() {
            let target = state.targets[state.next].clone();
            state.next += 1;
            state.moving = true;
            done = false;
            // Scan targets were solved within the joint limits, so the move starts.
            let _ = arm(world, role).move_joints(&target);
        }
    }
    if done {
        let now = tick(world);
        world.resource_mut::<Harvester>().scan_done_tick = Some(now);
        go(world, HarvestState::Continue);
    }
}

/// Takes the arm's camera frame where it stands and adds what it shows to the graph.
pub(super) fn look_and_record(world: &mut World, role: ArmRole) {
    let shot = capture(world, role, None);
    let g = arm(world, ArmRole::Grasp);
    let (tcp, q, kin, base) = (g.world_from_tcp.translation, g.q.clone(), g.tcp.clone(), g.world_from_base);
    let in_reach = |c: glam::DVec3, r: f64| reachable_pregrasp(&kin, &base, c, r, PREGRASP_STANDOFF_M, &q).is_some();
    let mut harvester = world.resource_mut::<Harvester>();
    match role {
        ArmRole::Grasp => {
            let here = record_grasp_position(&mut harvester, tcp, q.clone());
            for d in shot.detections.iter().filter(|d| in_reach(d.center, d.radius)) {
                harvester.graph.grasp_sees_apple(here, d.center, d.radius);
            }
        }
        ArmRole::Search => {
            for d in shot.detections.iter().filter(|d| in_reach(d.center, d.radius)) {
                harvester.graph.search_sees_apple(d.center, d.radius);
            }
        }
    }
}

/// G is at a novel position: a green node joined to where it was.
pub(super) fn record_grasp_position(harvester: &mut Harvester, tcp: glam::DVec3, q: Vec<f64>) -> petgraph::graph::NodeIndex {
    let from = harvester.grasp_node;
    let here = harvester.graph.add_grasp_position(tcp, q, from);
    harvester.grasp_node = Some(here);
    here
}
