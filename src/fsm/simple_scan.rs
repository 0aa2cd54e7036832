//! SIMPLESCAN: G pitches its camera up and down while stepping towards S; S runs its own scan at
//! the same time. At each pose the arm's camera frame is searched for apples: G adds a green node
//! where it stands (joined to the last by a scan edge) and red nodes with visibility edges, each
//! with the approach its image certifies; S adds blue nodes for apples nobody has seen yet.

use bevy::prelude::*;

use super::look::{grasp_looks, move_looks_clear, search_looks, vantage_joints};
use super::{HarvestState, Harvester, arm, go, log, on_enter_record, tick};
use crate::graph::Provenance;
use crate::motion::{MoveStatus, scan};
use crate::scene::ArmRole;
use crate::sim::{CurrentScene, Event, GraspActivity};

pub(super) fn plugin(app: &mut App) {
    on_enter_record(app, HarvestState::SimpleScan);
    app.add_systems(FixedUpdate, scan_step.in_set(super::StateSystems).run_if(in_state(HarvestState::SimpleScan)));
}

/// One arm's scan: joint targets, the next one to go to, and whether a move is under way.
#[derive(Debug, Default)]
struct ArmScan {
    targets: Vec<Vec<f64>>,
    next: usize,
    moving: bool,
    /// G only: a look aside from the scan node under way, the looks still to take there, and
    /// the apples a vantage look was taken for (or found for none), so each gets one.
    aside: Option<Aside>,
    looks: Vec<Vec<f64>>,
    vantaged: Vec<glam::DVec3>,
    /// Its last frame at a scan pose, against which its next scan move is checked.
    last_shot: Option<crate::sensing::Capture>,
}

/// G going from a scan node to a vantage look at an apple it could not certify an approach to,
/// and back: the move is recorded as a travelled edge, and the look may certify the approach.
#[derive(Debug, Clone)]
struct Aside {
    node: petgraph::graph::NodeIndex,
    node_joints: Vec<f64>,
    phase: AsidePhase,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum AsidePhase {
    /// At the scan node: take the next look, or go on with the scan.
    AtNode,
    /// Going to a vantage.
    Away,
    /// Looked; to go back to the node.
    ReturnPending,
    /// Going back to the node.
    Returning,
}

/// Detections this close are taken for the same apple when deciding on vantage looks, metres.
const VANTAGE_SAME_APPLE_M: f64 = 0.05;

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
            *plan.arm_mut(role) = ArmScan { targets, ..Default::default() };
        }
        plan
    }

    /// S's frame from where it stands, against which its next scan move is checked.
    pub(super) fn search_looked(&mut self, shot: crate::sensing::Capture) {
        self.search.last_shot = Some(shot);
    }

    /// G's frame from where it stands, against which its first scan move is checked.
    pub(super) fn grasp_looked(&mut self, shot: crate::sensing::Capture) {
        self.grasp.last_shot = Some(shot);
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
        if std::mem::take(&mut state.moving) {
            match role {
                ArmRole::Grasp => grasp_arrived(world),
                ArmRole::Search => {
                    let shot = search_looks(world);
                    world.resource_mut::<ScanPlan>().search_looked(shot);
                }
            }
        }
        if role == ArmRole::Grasp && grasp_aside(world) {
            done = false;
            continue;
        }
        let mut plan = world.resource_mut::<ScanPlan>();
        let state = plan.arm_mut(role);
        if state.next < state.targets.len() {
            let target = state.targets[state.next].clone();
            state.next += 1;
            if let Some(shot) = state.last_shot.take() {
                // S's moves are taken only where its own frames showed them free; G's scan
                // explores, vetoed only by what its last frame shows in the hand's way.
                let clear = match role {
                    ArmRole::Grasp => move_looks_clear(world, role, &shot, &target),
                    ArmRole::Search => super::search::search_move_seen_free(world, &target),
                };
                let mut plan = world.resource_mut::<ScanPlan>();
                let state = plan.arm_mut(role);
                state.last_shot = Some(shot);
                if !clear {
                    let pose = state.next - 1;
                    log(world, Event::ScanPoseSkipped { arm: role.name(), pose });
                    done = false;
                    continue;
                }
            }
            let mut plan = world.resource_mut::<ScanPlan>();
            let state = plan.arm_mut(role);
            state.moving = true;
            done = false;
            // Scan targets were solved within the joint limits, so the move starts.
            match role {
                ArmRole::Grasp => {
                    let _ = arm(world, role).move_joints(&target);
                }
                ArmRole::Search => {
                    super::search::move_search(world, &target);
                }
            }
            if role == ArmRole::Grasp {
                *world.resource_mut::<GraspActivity>() = GraspActivity::Scan;
            }
        } else if role == ArmRole::Grasp {
            *world.resource_mut::<GraspActivity>() = GraspActivity::Idle;
        }
    }
    if done {
        let now = tick(world);
        world.resource_mut::<Harvester>().scan_done_tick = Some(now);
        go(world, HarvestState::Continue);
    }
}

/// G arrived at a scan pose, at a look aside, or back from one.
fn grasp_arrived(world: &mut World) {
    let aside = world.resource::<ScanPlan>().grasp.aside.clone();
    let phase = match aside {
        None => {
            let (node, shot, uncertified) = grasp_looks(world, Provenance::Scan);
            let node_joints = arm(world, ArmRole::Grasp).q.clone();
            let mut looks = Vec::new();
            for target in uncertified {
                if world.resource::<ScanPlan>().grasp.vantaged.iter().any(|v| v.distance(target) < VANTAGE_SAME_APPLE_M) {
                    continue;
                }
                world.resource_mut::<ScanPlan>().grasp.vantaged.push(target);
                looks.extend(vantage_joints(world, &shot, target));
            }
            // Taken in the order found.
            looks.reverse();
            let scan = &mut world.resource_mut::<ScanPlan>().grasp;
            scan.looks = looks;
            scan.last_shot = Some(shot);
            scan.aside = Some(Aside { node, node_joints, phase: AsidePhase::AtNode });
            return;
        }
        Some(Aside { phase: AsidePhase::Away, node_joints, .. }) => {
            let q = arm(world, ArmRole::Grasp).q.clone();
            grasp_looks(world, Provenance::Travelled { joints: vec![node_joints, q] });
            AsidePhase::ReturnPending
        }
        Some(Aside { phase: AsidePhase::Returning, node, .. }) => {
            // Back at the scan node, by the travelled edge's way back.
            world.resource_mut::<Harvester>().grasp_node = Some(node);
            AsidePhase::AtNode
        }
        Some(Aside { phase, .. }) => phase,
    };
    if let Some(a) = world.resource_mut::<ScanPlan>().grasp.aside.as_mut() {
        a.phase = phase;
    }
}

/// Starts G's next move aside from its scan node, if any: turning back after a look, or the next
/// look. Returns whether a move started.
fn grasp_aside(world: &mut World) -> bool {
    let mut plan = world.resource_mut::<ScanPlan>();
    let scan = &mut plan.grasp;
    let Some(aside) = scan.aside.as_mut() else { return false };
    let (target, activity) = match aside.phase {
        AsidePhase::ReturnPending => {
            aside.phase = AsidePhase::Returning;
            (aside.node_joints.clone(), GraspActivity::Travelled)
        }
        AsidePhase::AtNode => match scan.looks.pop() {
            Some(q) => {
                aside.phase = AsidePhase::Away;
                (q, GraspActivity::Vantage)
            }
            None => {
                scan.aside = None;
                return false;
            }
        },
        AsidePhase::Away | AsidePhase::Returning => return false,
    };
    scan.moving = true;
    let _ = arm(world, ArmRole::Grasp).move_joints(&target);
    *world.resource_mut::<GraspActivity>() = activity;
    true
}
