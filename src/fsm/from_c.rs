//! G's path from C to one apple, planned on some evidence of free space: HPIRC's RRT-Connect
//! for G's hand in TCP space, goals in turn, each with the whole budget (J views of K
//! iterations), and G following the path with the whole arm checked at every joint state. The
//! oracle plans so on the true colliders ([`oracle`](super::oracle)), the map strategy on the
//! fused occupancy map ([`map`](super::map)); only the evidence differs.

use bevy::prelude::*;
use glam::{DAffine3, DVec3};
use rand_chacha::ChaCha8Rng;

use petgraph::graph::NodeIndex;

use super::search::{arm_facts, c_roots, goals_for, join_path, path_joints, roots_g_can_turn_at, sampling_volume, thread_cpu_seconds};
use super::{Harvester, log, tick};
use crate::graph::{Certificate, NodeOutcome};
use crate::planning::free_space::segment_points;
use crate::planning::hpirc::{BallFree, Found, HandRotation, Search, TcpSpace, Volume};
use crate::planning::rrt::Params;
use crate::robot::Arm;
use crate::sim::{Attempt, CurrentScene, Event, Graph};

/// What a plan from C rests on.
pub(super) struct Evidence<'a, H, A> {
    /// Free space for G's hand on the way and at the pre-grasp point.
    pub hand: H,
    /// Free space for the grasp into the apple (the apple's own surface aside).
    pub grasp: A,
    /// The rest of G, beyond the hand its balls stand for, at a joint state: `Err` names what
    /// it would meet.
    pub arm: &'a dyn Fn(&Arm, &[f64]) -> Result<(), String>,
    /// The evidence in goal reasons: "free of the true colliders", "free in the map".
    pub described: &'static str,
}

/// A path G can follow from C to the apple: the search's, G's joints along it, and the hand's
/// rotation on the way.
pub(super) type Joinable = (Found, Vec<Vec<f64>>, HandRotation);

/// What one plan for an apple came to: the path, or why each goal failed; the goals tried and
/// the RRT iterations spent.
pub(super) struct Planned {
    pub found: Result<Joinable, String>,
    pub goals: usize,
    pub iterations: usize,
}

/// Plans from C's nodes to the apple (centre, radius) on `evidence`, drawing on `rng`.
pub(super) fn plan_from_c<H: BallFree + Copy, A: BallFree + Copy>(world: &mut World, (center, radius): (DVec3, f64), evidence: &Evidence<H, A>, rng: &mut ChaCha8Rng) -> Planned {
    let spec = world.resource::<CurrentScene>().0.spec.clone();
    let facts = arm_facts(world);
    let (shell, hand) = (facts.grasp_shell, &facts.grasp_hand);
    let step = spec.planning.check_step_m;
    let space = |view, rotation, volume| TcpSpace { view, shell, volume, hand, rotation, step };
    let goals = goals_for(
        world,
        (center, radius),
        shell,
        evidence.described,
        |rotation, p| space(evidence.hand, HandRotation::fixed(rotation), Volume::EVERYWHERE).hand_free(p),
        |profile, rotation, pregrasp| segment_points(pregrasp, center, step).all(|p| profile.profile_at(&DAffine3::from_mat3_translation(rotation, p)).all(|(c, r)| evidence.grasp.ball_free(c, r))),
        spec.hpirc.goals as usize,
        &[],
    );
    let roots = c_roots(world);
    let params = Params { epsilon: spec.hpirc.epsilon_m, max_iterations: (spec.hpirc.k * spec.hpirc.j) as usize };
    // Goals in turn, each with the whole budget, until one gives a path G can follow; each
    // goal's failure is kept for the reason.
    let mut tried = Vec::new();
    let mut iterations = 0;
    let found = goals.and_then(|goals| {
        let volume = sampling_volume(&spec, &roots, goals[0].pregrasp).ok_or("C has no node with joints")?;
        for goal in goals {
            let mut search = Search::default();
            let turning = HandRotation::to_goal(&goal, shell.center);
            let roots = roots_g_can_turn_at(world, roots.clone(), &turning);
            let attempt = search
                .grow_in(&space(evidence.hand, turning, volume), Some(goal), &roots, params, rng)
                .map_err(|e| format!("{e:?}"))
                .and_then(|found| {
                    debug_assert!(found.waypoints.windows(2).all(|w| space(evidence.hand, turning, volume).hand_free_along(w[0].0, w[1].0)));
                    let joints = path_joints(world, &found, center, &turning, evidence.arm).map_err(|e| format!("G cannot follow the path: {e}"))?;
                    Ok((found, joints, turning))
                });
            iterations += search.iterations;
            match attempt {
                Ok(found) => return Ok(found),
                Err(why) => tried.push(why),
            }
        }
        Err(match tried.as_slice() {
            [only] => only.clone(),
            all => format!("{} goals tried: {}", all.len(), all.iter().enumerate().map(|(i, why)| format!("{}. {why}", i + 1)).collect::<Vec<_>>().join("; ")),
        })
    });
    let goals = tried.len() + found.is_ok() as usize;
    Planned { found, goals, iterations }
}

/// Joins `planned`'s path for apple `node` to C, its certificate naming `evidence` (and `frame`,
/// the frames it rested on), or records why not (`no path {described} from C: ...`). Returns the
/// attempt, its planning time counted from `started` (thread CPU seconds).
pub(super) fn settle(world: &mut World, node: NodeIndex, planned: Planned, (evidence, frame): (&str, u64), described: &str, started: f64) -> Attempt {
    let found = match planned.found {
        Ok((found, joints, rotation)) => {
            let certificate = Certificate { camera: evidence.to_owned(), frame, tick: tick(world), world_from_camera: DAffine3::IDENTITY, also_grasp_frames: Vec::new() };
            join_path(world, node, &found, &joints, &rotation, |_| certificate.clone(), &[], evidence);
            true
        }
        Err(why) => {
            let reason = format!("no path {described} from C: {why}");
            if let Some(record) = world.resource_mut::<Graph>().apple_record_mut(node) {
                record.blocked = Some(NodeOutcome::NoCertifiedApproach { reason: reason.clone() });
            }
            log(world, Event::NoApproach { node: node.index(), from: world.resource::<Harvester>().grasp_node.map_or(0, |n| n.index()), reason });
            false
        }
    };
    Attempt { node: node.index(), found, views: 1, looks: 0, goals: planned.goals, iterations: planned.iterations, planning_time_ms: (thread_cpu_seconds() - started) * 1e3 }
}
