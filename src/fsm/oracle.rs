//! The `oracle` strategy, an upper bound for the others. It knows where the apples truly are and
//! which space is truly free (the true colliders, [`planning::oracle`](crate::planning::oracle)).
//! For each apple hanging in G's workspace it chooses a goal whose pre-grasp point and grasp are
//! free of every collider (the apple's own surface aside), grows HPIRC's RRT-Connect for G's
//! hand from C's nodes to it, checked exactly, and joins the path to the graph as HPIRC joins
//! its paths. G then harvests with the same PLAN (Dijkstra in C), moves, grasp and drop as every
//! strategy; where G would look at the apple (REACHGRAB), it reads its true position instead.
//!
//! No arm scans: the oracle needs no image. A pass runs at INITIALIZE, and again in EXTEND
//! whenever an apple was picked since the last one (an apple gone leaves space free).

use std::collections::BTreeMap;

use bevy::prelude::*;
use glam::{DAffine3, DVec3};
use petgraph::graph::NodeIndex;
use rand_chacha::ChaCha8Rng;

use super::from_c::{Evidence, plan_from_c, settle};
use super::search::{arm_facts, goals_for, thread_cpu_seconds};
use super::log;
use crate::planning::free_space::segment_points;
use crate::planning::hpirc::{BallFree, HandRotation, TcpSpace, Volume};
use crate::planning::oracle::TrueColliders;
use crate::robot::Arm;
use crate::robot::kinematics::link_balls;
use crate::scene::{ArmRole, LeafRule};
use crate::scene::layout::{PartKind, Primitive};
use crate::sensing::raycast::{RayScene, Shape};
use crate::sensing::{Surface, surfaces};
use crate::sim::{Attempt, CurrentScene, Event, Graph, SimRng};
use crate::world::{Apple, Fallen, Falling, Held, InBin, WorldPart};

pub(super) fn plugin(app: &mut App) {
    app.init_resource::<OracleRun>();
}

/// The oracle's work so far.
#[derive(Resource, Default)]
pub struct OracleRun {
    /// The run's "oracle" stream, taken up by the first pass.
    rng: Option<ChaCha8Rng>,
    /// The node of each apple (by scene index) a pass has taken up.
    nodes: BTreeMap<usize, NodeIndex>,
    /// Apples in the bin when the last pass ran.
    picked_at_last_pass: Option<usize>,
    /// One entry per apple and pass, in order.
    pub attempts: Vec<Attempt>,
}

/// What the certificate of an oracle's edge names: no camera, the true colliders.
pub const ORACLE_EVIDENCE: &str = "oracle";

/// Whether a pass could find something new: none has run, or an apple was picked since.
pub(super) fn pass_due(world: &World) -> bool {
    let picked = world.resource::<crate::world::Harvest>().picked.len();
    world.resource::<OracleRun>().picked_at_last_pass != Some(picked)
}

/// Every primitive but G's own links, as they are now, with its owner; the hanging apples
/// among them: (scene index, primitive id, centre, radius), in index order; and the pedestals.
struct TrueScene {
    scene: RayScene,
    owners: Vec<Surface>,
    apples: Vec<(usize, u32, DVec3, f64)>,
    pedestals: Vec<u32>,
}

impl TrueScene {
    fn is_leaf(&self, id: u32) -> bool {
        matches!(self.owners[id as usize], Surface::Part(PartKind::Leaf(_)))
    }
}

fn true_scene(world: &mut World) -> TrueScene {
    let hanging: Vec<usize> = world
        .query_filtered::<&Apple, (Without<Held>, Without<Falling>, Without<InBin>, Without<Fallen>)>()
        .iter(world)
        .map(|a| a.index)
        .collect();
    let all = surfaces(world);
    let (mut shapes, mut owners, mut apples, mut pedestals) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for layer in &all.layers {
        for (shape, owner) in layer.shapes.iter().zip(&layer.owners) {
            let id = shapes.len() as u32;
            match (owner, shape) {
                (Surface::ArmLink { role: ArmRole::Grasp, .. }, _) => continue,
                (Surface::Part(PartKind::Apple(i)), Shape::Sphere { center, radius }) if hanging.contains(i) => apples.push((*i, id, center.as_dvec3(), *radius as f64)),
                (Surface::Part(PartKind::Pedestal(_)), _) => pedestals.push(id),
                _ => {}
            }
            shapes.push(*shape);
            owners.push(*owner);
        }
    }
    apples.sort_by_key(|a| a.0);
    TrueScene { scene: RayScene::new(&shapes), owners, apples, pedestals }
}

/// One pass over the hanging apples in G's workspace that no pass has joined yet. Returns how
/// many joined C.
pub(super) fn pass(world: &mut World) -> usize {
    let picked = world.resource::<crate::world::Harvest>().picked.len();
    world.resource_mut::<OracleRun>().picked_at_last_pass = Some(picked);
    let truth = true_scene(world);
    let shell = arm_facts(world).grasp_shell;
    let mut joined = 0;
    for &(index, id, center, radius) in &truth.apples {
        if !shell.contains(center) {
            continue;
        }
        let known = world.resource::<OracleRun>().nodes.get(&index).copied();
        // An apple taken up before is planned for again only if no path was found to it.
        let unjoined = |n: NodeIndex| world.resource::<Graph>().node(n).apple.as_ref().is_some_and(|r| r.blocked.is_some() && r.outcome.is_none());
        let node = match known {
            Some(n) if !unjoined(n) => continue,
            Some(n) => n,
            None => {
                let n = world.resource_mut::<Graph>().add_known_apple(center, radius);
                log(world, Event::Node { node: n.index(), kind: "red_apple", position: center.to_array() });
                world.resource_mut::<OracleRun>().nodes.insert(index, n);
                n
            }
        };
        joined += connect(world, &truth, node, id, center, radius) as usize;
    }
    joined
}

/// Plans for one apple (node `node`, primitive `id`) on the true colliders ([`plan_from_c`]).
fn connect(world: &mut World, truth: &TrueScene, node: NodeIndex, id: u32, center: DVec3, radius: f64) -> bool {
    let started = thread_cpu_seconds();
    let spec = world.resource::<CurrentScene>().0.spec.clone();
    // With soft leaves the hand may push through leaves, as the physics lets it.
    let yields = |i: u32| spec.planning.leaves == LeafRule::Soft && truth.is_leaf(i);
    // The rest of G, beyond the hand its balls stand for, at every joint state along the way:
    // clear of all but leaves (which every strategy lets the arm behind the hand brush, as no
    // image vouches for it), the apple and G's own pedestal.
    let brushed = |i: u32| i == id || truth.pedestals.contains(&i) || truth.is_leaf(i);
    let for_the_arm = TrueColliders { scene: &truth.scene, skip: &brushed };
    let margin = spec.planning.margin_m;
    // The hand's links, which its balls stand for: the same at every joint state.
    let hand_links = {
        let g = super::arm(world, ArmRole::Grasp);
        g.model.hand_links(g.model.link(&g.tcp.chain.tip).expect("the TCP link exists"))
    };
    let arm_free = |g: &Arm, q: &[f64]| -> Result<(), String> {
        match link_balls(&g.model, q, &hand_links).into_iter().find_map(|(c, r)| for_the_arm.overlapping(g.world_from_base.transform_point3(c), r + margin)) {
            Some(hit) => Err(format!("G's arm would touch {:?}", truth.owners[hit as usize])),
            None => Ok(()),
        }
    };
    let evidence = Evidence {
        hand: TrueColliders { scene: &truth.scene, skip: &yields },
        grasp: TrueColliders { scene: &truth.scene, skip: &|i| i == id || yields(i) },
        arm: &arm_free,
        described: "free of the true colliders",
    };
    let stream = world.resource::<SimRng>().stream("oracle");
    let mut rng = world.resource_mut::<OracleRun>().rng.take().unwrap_or(stream);
    let planned = plan_from_c(world, (center, radius), &evidence, &mut rng);
    world.resource_mut::<OracleRun>().rng = Some(rng);
    let attempt = settle(world, node, planned, (ORACLE_EVIDENCE, 0), "free of the true colliders", started);
    let ok = attempt.found;
    log(world, Event::Oracle { attempt: attempt.clone() });
    world.resource_mut::<OracleRun>().attempts.push(attempt);
    ok
}

/// How G may come at an apple, from the truth: `reachable`, some approach
/// ([`approach_frames`](crate::planning::approach::approach_frames)) has an IK solution with the
/// forearm behind the hand, whatever stands in the way (in G's reach from any side, as every
/// strategy may approach); `accessible`, one of those also has its pre-grasp point and grasp
/// free of everything hard (wood, other apples, posts, the bin, the arms; with either leaf
/// rule, leaves yield): Abundant Robotics' "accessible fruit".
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Approachable {
    pub reachable: bool,
    pub accessible: bool,
}

/// [`Approachable`] for every apple (scene order) in G's workspace, from one view of the truth.
/// Asked at the start of every run, whatever the strategy; the report's `apples_in_reach` and
/// `apples_accessible` count them.
pub fn approachable_apples(world: &mut World) -> Vec<Approachable> {
    let truth = true_scene(world);
    let count = world.resource::<CurrentScene>().0.geometry.apples.len();
    let step = world.resource::<CurrentScene>().0.spec.planning.check_step_m;
    let facts = arm_facts(world);
    let (shell, hand) = (facts.grasp_shell, &facts.grasp_hand);
    let mut out = vec![Approachable::default(); count];
    for &(index, id, center, radius) in &truth.apples {
        if !shell.contains(center) {
            continue;
        }
        let hard = TrueColliders { scene: &truth.scene, skip: &|i| truth.is_leaf(i) };
        let hard_but_the_apple = TrueColliders { scene: &truth.scene, skip: &|i| i == id || truth.is_leaf(i) };
        let space = |rotation| TcpSpace { view: hard, shell, volume: Volume::EVERYWHERE, hand, rotation: HandRotation::fixed(rotation), step };
        let some_goal = |world: &mut World, hard_free: bool| {
            goals_for(
                world,
                (center, radius),
                shell,
                if hard_free { "free of everything hard" } else { "in reach" },
                |rotation, p| !hard_free || space(rotation).hand_free(p),
                |profile, rotation, pregrasp| !hard_free || segment_points(pregrasp, center, step).all(|p| profile.profile_at(&DAffine3::from_mat3_translation(rotation, p)).all(|(c, r)| hard_but_the_apple.ball_free(c, r))),
                1,
                &[],
            )
            .is_ok()
        };
        let reachable = some_goal(world, false);
        // A hard-free approach with IK is one with IK: only a reachable apple can be accessible.
        out[index] = Approachable { reachable, accessible: reachable && some_goal(world, true) };
    }
    out
}

/// Where the apple expected at `expected` (`radius`) truly is, if it still hangs there: what
/// the oracle has in place of a look.
pub(super) fn apple_at(world: &mut World, expected: DVec3, radius: f64) -> Option<(DVec3, f64)> {
    world
        .query_filtered::<(&WorldPart, &Transform), (With<Apple>, Without<Held>, Without<Falling>, Without<InBin>, Without<Fallen>)>()
        .iter(world)
        .filter_map(|(part, t)| match part.primitive {
            Primitive::Sphere { radius } => Some((t.translation.as_dvec3(), radius)),
            _ => None,
        })
        .filter(|(c, r)| c.distance(expected) < 1.5 * radius.max(*r) + 0.02)
        .min_by(|a, b| a.0.distance(expected).total_cmp(&b.0.distance(expected)))
}
