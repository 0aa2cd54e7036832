//! Ground truth for the metrics and the audit: which apples G could reach and how much of each its
//! start camera sees, computed once the world is spawned. Only reports read this; perception and
//! planning never do.

use bevy::prelude::*;
use serde::Serialize;

use crate::fsm::Harvester;
use crate::graph::{AppleRecord, HpircStage, NodeOutcome};
use crate::metrics::{Fate, NodeReport};
use crate::robot::GripperEvent;
use crate::sim::{CurrentScene, Graph, SimClock, SimSystems};
use crate::world::hand::{ByHand, InHand};
use crate::world::{Apple, Fallen, Falling, Held, InBin};
use glam::DVec3;
use petgraph::graph::NodeIndex;
use crate::metrics::ground_truth::{TrueApple, visible_fractions};
use crate::motion::grasp::reachable_grasp;
use crate::robot::Arm;
use crate::scene::ArmRole;
use crate::scene::layout::PartKind;
use crate::sensing::{Surface, preview, surfaces};

pub(crate) fn plugin(app: &mut App) {
    app.init_resource::<GroundTruth>()
        .init_resource::<GraspMisses>()
        .init_resource::<AppleAccounting>()
        .add_systems(PostStartup, compute_ground_truth.after(bevy::transform::TransformSystems::Propagate))
        .add_systems(FixedUpdate, (record_grasp_misses, check_apple_accounting).chain().in_set(SimSystems::Audit));
}

/// Breaches of the apple accounting, from the truth, tick by tick: every apple of the scene is
/// one body in exactly one place (on its stem, held, falling, fallen, in the bin); the apples
/// held are the grippers' and hang from no stem; those in the bin and fallen are the harvest's
/// lists, each once; an apple in the bin lies inside it. The first few are kept, with their
/// tick; `breaches` counts them all.
#[derive(Resource, Debug, Default)]
pub struct AppleAccounting {
    pub breaches: u64,
    pub first: Vec<(u64, String)>,
}

const BREACHES_KEPT: usize = 10;

#[allow(clippy::type_complexity)]
fn check_apple_accounting(
    clock: Res<SimClock>,
    scene: Res<CurrentScene>,
    harvest: Res<crate::world::Harvest>,
    apples: Query<(Entity, &Apple, &Transform, Has<Held>, Has<InBin>, Has<Fallen>, Has<Falling>, Has<InHand>, Option<&bevy_rapier3d::prelude::ImpulseJoint>)>,
    grippers: Query<&crate::robot::Gripper>,
    platform: Res<crate::world::platform::Platform>,
    mut accounting: ResMut<AppleAccounting>,
) {
    let total = scene.0.geometry.apples.len();
    let mut breaches = Vec::new();
    let mut seen = vec![0u32; total];
    let held_by_grippers: Vec<Entity> = grippers.iter().filter_map(|g| g.holding.map(|h| h.0)).collect();
    let bin = &platform.bin(&scene.0.spec.bin);
    let listed = |list: &[(usize, u64)], i: usize| list.iter().filter(|(a, _)| *a == i).count();
    for (entity, apple, transform, held, in_bin, fallen, falling, in_hand, stem) in &apples {
        let i = apple.index;
        // A cut stem is a joint with no locked axis (see `robot::gripper`).
        let on_stem = stem.is_some_and(|j| !AsRef::<bevy_rapier3d::prelude::GenericJoint>::as_ref(&j.data).locked_axes().is_empty());
        if i >= total {
            breaches.push(format!("an apple body has index {i}; the scene has {total}"));
            continue;
        }
        seen[i] += 1;
        let places = [held, in_bin, fallen, falling, in_hand].iter().filter(|f| **f).count();
        if places > 1 {
            breaches.push(format!("apple {i} is in {places} places at once (held {held}, in bin {in_bin}, fallen {fallen}, falling {falling}, in a hand {in_hand})"));
        }
        if held != held_by_grippers.contains(&entity) {
            breaches.push(format!("apple {i}: held {held}, but {} gripper holds it", if held { "no" } else { "a" }));
        }
        if on_stem && places > 0 {
            breaches.push(format!("apple {i} is off its tree (held {held}, in bin {in_bin}, fallen {fallen}, falling {falling}, in a hand {in_hand}) yet hangs from its stem"));
        }
        if in_bin != (listed(&harvest.picked, i) == 1) || listed(&harvest.picked, i) > 1 {
            breaches.push(format!("apple {i}: in the bin {in_bin}, listed as picked {} times", listed(&harvest.picked, i)));
        }
        if fallen != (listed(&harvest.fallen, i) == 1) || listed(&harvest.fallen, i) > 1 {
            breaches.push(format!("apple {i}: fallen {fallen}, listed as fallen {} times", listed(&harvest.fallen, i)));
        }
        let d = transform.translation.as_dvec3() - bin.position;
        let half = bin.half_extents;
        if in_bin && !(d.x.abs() < half.x && d.y.abs() < half.y && d.z > 0.0 && d.z < 2.0 * half.z) {
            breaches.push(format!("apple {i} counts as picked but lies outside the bin, at {:.3?}", transform.translation.to_array()));
        }
    }
    for (i, n) in seen.iter().enumerate().filter(|(_, n)| **n != 1) {
        breaches.push(format!("apple {i} is {n} bodies"));
    }
    accounting.breaches += breaches.len() as u64;
    let room = BREACHES_KEPT.saturating_sub(accounting.first.len());
    accounting.first.extend(breaches.into_iter().take(room).map(|b| (clock.tick, b)));
}

/// For each grasp that closed on nothing: the tick, the nearest apple (scene index) and how far
/// G's TCP was from its centre (ground truth).
#[derive(Resource, Debug, Default)]
pub struct GraspMisses(pub Vec<(u64, usize, f64)>);

fn record_grasp_misses(mut events: MessageReader<GripperEvent>, clock: Res<SimClock>, arms: Query<&Arm>, apples: Query<(&Apple, &Transform)>, mut misses: ResMut<GraspMisses>) {
    for event in events.read() {
        if let GripperEvent::Missed { role } = event
            && let Some(arm) = arms.iter().find(|a| a.role == *role)
        {
            let tcp = arm.world_from_tcp.translation;
            let nearest = apples.iter().map(|(a, t)| (a.index, t.translation.as_dvec3().distance(tcp))).min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
            if let Some((apple, distance)) = nearest {
                misses.0.push((clock.tick, apple, distance));
            }
        }
    }
}

/// Where a real apple is now: the simulation's truth.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum AppleWhere {
    OnTree,
    Held,
    InBin,
    Fallen,
    /// Let go and still moving.
    Falling,
    /// In a person's hand (the viewer's sandbox).
    InHand,
}

impl AppleWhere {
    /// From an apple body's place markers (at most one is set; a gripper's hold wins).
    pub fn of(held: bool, in_bin: bool, fallen: bool, falling: bool, in_hand: bool) -> Self {
        match (held, in_bin, fallen, falling, in_hand) {
            (true, ..) => AppleWhere::Held,
            (_, true, ..) => AppleWhere::InBin,
            (_, _, true, ..) => AppleWhere::Fallen,
            (_, _, _, true, _) => AppleWhere::Falling,
            (.., true) => AppleWhere::InHand,
            _ => AppleWhere::OnTree,
        }
    }

    /// In words, for people.
    pub fn describe(self) -> &'static str {
        match self {
            AppleWhere::OnTree => "on the tree",
            AppleWhere::Held => "held by a gripper",
            AppleWhere::InBin => "in the bin (picked)",
            AppleWhere::Fallen => "fallen",
            AppleWhere::Falling => "falling",
            AppleWhere::InHand => "in a person's hand",
        }
    }
}

/// Every real apple's whereabouts, in scene order; each apple is in exactly one place.
pub fn apple_whereabouts(world: &mut World) -> Vec<AppleWhere> {
    let n = world.resource::<CurrentScene>().0.geometry.apples.len();
    let mut out = vec![AppleWhere::OnTree; n];
    let mut q = world.query::<(&Apple, Has<Held>, Has<InBin>, Has<Fallen>, Has<Falling>, Has<InHand>)>();
    for (apple, held, in_bin, fallen, falling, in_hand) in q.iter(world) {
        out[apple.index] = AppleWhere::of(held, in_bin, fallen, falling, in_hand);
    }
    out
}

/// How far an apple still on its stem may swing from where it grew before it counts as knocked
/// off, metres.
const KNOCKED_OFF_M: f64 = 0.1;

/// A real apple's fate, why, and the apple nodes matched to it.
#[derive(Clone, Debug)]
pub struct AppleFate {
    pub fate: Fate,
    /// For `hpirc_failed`: how far HPIRC got.
    pub hpirc_stage: Option<HpircStage>,
    pub reason: String,
    pub nodes: Vec<usize>,
}

/// Each real apple's fate, and the apple nodes that match none. Nodes are matched to the nearest
/// real apple (where it grew, or where a pushed branch carried its stem) within two of its radii.
pub fn apple_fates(world: &mut World) -> (Vec<AppleFate>, Vec<NodeReport>) {
    let scene = world.resource::<CurrentScene>().0.clone();
    let whereabouts = apple_whereabouts(world);
    let positions: Vec<DVec3> = {
        let mut q = world.query::<(&Apple, &Transform)>();
        let mut p = vec![DVec3::ZERO; scene.geometry.apples.len()];
        for (a, t) in q.iter(world) {
            p[a.index] = t.translation.as_dvec3();
        }
        p
    };
    let moved_by_hand: Vec<Option<u64>> = {
        let mut q = world.query::<(&Apple, Option<&ByHand>)>();
        let mut m = vec![None; scene.geometry.apples.len()];
        for (a, by_hand) in q.iter(world) {
            m[a.index] = by_hand.map(|h| h.tick);
        }
        m
    };
    // Where each apple hangs from its stem now: where it grew, unless a hand pushed its branch.
    let hangs_at: Vec<DVec3> = {
        let bends = &world.resource::<crate::world::hand::TreeBends>().bends;
        (0..scene.geometry.apples.len()).map(|i| bends.hangs_at(&scene.geometry, i)).collect()
    };
    let misses = world.resource::<GraspMisses>().0.clone();
    let harvester = world.resource::<Harvester>();
    let graph = world.resource::<Graph>();
    let in_c = harvester.grasp_node.map(|n| graph.connected_subgraph(n)).unwrap_or_default();
    let mut matched: Vec<Vec<usize>> = vec![Vec::new(); scene.geometry.apples.len()];
    let mut unmatched = Vec::new();
    for (n, node) in graph.nodes() {
        let Some(record) = &node.apple else { continue };
        let nearest = scene.geometry.apples.iter().enumerate().map(|(i, a)| (i, hangs_at[i].distance(node.position), a.radius)).min_by(|a, b| a.1.total_cmp(&b.1));
        match nearest {
            Some((i, d, r)) if d < 2.0 * r => matched[i].push(n.index()),
            _ => unmatched.push(NodeReport {
                node: n.index(),
                position: node.position.to_array(),
                ever_red: record.ever_red,
                ever_blue: record.ever_blue,
                attempts: record.attempts,
                outcome: record.outcome.as_ref().map(|o| format!("{o:?}")),
            }),
        }
    }
    let time_limit = (world.resource::<crate::sim::EpisodeStatus>().outcome == Some(crate::metrics::Outcome::TimeLimit)).then(|| world.resource::<crate::sim::SimSettings>().max_sim_time_s);
    let fates = (0..scene.geometry.apples.len())
        .map(|i| {
            let nodes = matched[i].clone();
            let (fate, reason) = match whereabouts[i] {
                AppleWhere::InBin => (Fate::Picked, "rests in the bin".to_owned()),
                _ if let Some(tick) = moved_by_hand[i] => (Fate::MovedByHand, format!("a person's hand moved it at tick {tick}")),
                AppleWhere::Fallen | AppleWhere::Falling => (Fate::DroppedOutsideBin, "let go, it missed the bin".to_owned()),
                AppleWhere::Held => (Fate::NotAttempted, "still held when the episode ended".to_owned()),
                AppleWhere::InHand => (Fate::MovedByHand, "in a person's hand when the episode ended".to_owned()),
                AppleWhere::OnTree if positions[i].distance(hangs_at[i]) > KNOCKED_OFF_M => {
                    (Fate::KnockedOff, format!("{:.2} m from where it hangs from its stem", positions[i].distance(hangs_at[i])))
                }
                AppleWhere::OnTree => {
                    let missed_by: Vec<f64> = misses.iter().filter(|m| m.1 == i).map(|m| m.2).collect();
                    node_fate(graph, &nodes, &in_c, &missed_by, time_limit)
                }
            };
            let hpirc_stage = if fate == Fate::HpircFailed { hpirc_stage(graph, &nodes) } else { None };
            AppleFate { fate, hpirc_stage, reason, nodes }
        })
        .collect();
    (fates, unmatched)
}

/// The fate of an apple still on the tree, from what the planner made of its nodes; `missed_by`
/// holds how far off each grasp that missed it was.
/// `time_limit`: the episode's limit, if it ended there.
fn node_fate(graph: &crate::graph::HarvestGraph, nodes: &[usize], in_c: &std::collections::BTreeSet<NodeIndex>, missed_by: &[f64], time_limit: Option<f64>) -> (Fate, String) {
    if nodes.is_empty() {
        return (Fate::NotAttempted, "never detected in G's space".to_owned());
    }
    let records: Vec<(NodeIndex, &AppleRecord)> = nodes.iter().map(|&n| NodeIndex::new(n)).filter_map(|n| graph.node(n).apple.as_ref().map(|r| (n, r))).collect();
    for (_, r) in &records {
        match &r.outcome {
            Some(NodeOutcome::Gone) => return (Fate::Gone, "G looked for it and did not find it".to_owned()),
            Some(NodeOutcome::Unreachable { reason }) => return (Fate::Unreachable, reason.clone()),
            Some(NodeOutcome::NoCertifiedApproach { reason }) => return (Fate::NoCertifiedApproach, reason.clone()),
            Some(NodeOutcome::GraspMissed { attempts }) => {
                let by = missed_by.iter().map(|m| format!("{m:.3}")).collect::<Vec<_>>().join(", ");
                return (Fate::GraspMissed, format!("{attempts} grasps closed on nothing; the TCP was off its centre by {by} m"));
            }
            Some(NodeOutcome::HpircFailed { views, iterations, reason, .. }) => {
                return (Fate::HpircFailed, format!("{reason} ({views} views, {iterations} RRT-Connect iterations)"));
            }
            Some(NodeOutcome::Released) | None => {}
        }
    }
    if records.iter().all(|(_, r)| !r.ever_red) {
        return (Fate::NotAttempted, "not in C: seen only by S, and not joined to C".to_owned());
    }
    if records.iter().any(|(n, _)| in_c.contains(n)) {
        return match time_limit {
            Some(limit) => (Fate::OutOfTime, format!("in C, not reached before the episode's time limit, {limit:.0} s")),
            None => (Fate::NotAttempted, "in C, not reached before the episode ended".to_owned()),
        };
    }
    match records.iter().find_map(|(_, r)| r.blocked.as_ref()) {
        Some(NodeOutcome::Unreachable { reason }) => (Fate::Unreachable, reason.clone()),
        Some(NodeOutcome::NoCertifiedApproach { reason }) => (Fate::NoCertifiedApproach, reason.clone()),
        _ => (Fate::NoCertifiedApproach, "no image certified an approach to it".to_owned()),
    }
}

/// How far HPIRC got with the first of `nodes` it gave up on.
fn hpirc_stage(graph: &crate::graph::HarvestGraph, nodes: &[usize]) -> Option<HpircStage> {
    nodes.iter().find_map(|&n| match graph.node(NodeIndex::new(n)).apple.as_ref()?.outcome.as_ref()? {
        NodeOutcome::HpircFailed { stage, .. } => Some(*stage),
        _ => None,
    })
}

/// What is true of one apple at the start.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AppleTruth {
    pub index: usize,
    pub label: Option<String>,
    /// G reaches it: a pre-grasp pose in front of it and the grasp there (`reachable_grasp`), or
    /// some other approach with IK, whatever stands in the way (`Approachable::reachable`); in a row,
    /// from any stop.
    pub in_reach: bool,
    /// In reach, and some approach has its pre-grasp point and grasp free of everything hard,
    /// with an IK solution ([`Approachable::accessible`](crate::fsm::Approachable)).
    pub accessible: bool,
    /// Its centre lies in the field of view of G's start camera.
    pub in_grasp_start_view: bool,
    /// Share of its disc G's start camera sees (0 outside the view).
    pub visible_from_grasp_start: f64,
}

/// Puts G's base where the platform `at_m` along the row would carry it (the ground truth
/// asks what G reaches from each stop before the run starts), and returns it.
fn grasp_base_at(world: &mut World, at_m: f64) -> glam::DAffine3 {
    let scene = world.resource::<CurrentScene>().0.clone();
    let mut arms = world.query::<&mut Arm>();
    let mut g = arms.iter_mut(world).find(|a| a.role == ArmRole::Grasp).expect("a scene has a grasp arm");
    let base = crate::scene::layout::carried_base(at_m, &scene.spec.arms[g.index].world_from_base());
    if g.world_from_base != base {
        g.world_from_base = base;
        g.update_poses();
    }
    crate::fsm::forget_arm_facts(world);
    base
}

#[derive(Resource, Debug, Default)]
pub struct GroundTruth {
    pub apples: Vec<AppleTruth>,
}

fn compute_ground_truth(world: &mut World) {
    let scene = world.resource::<CurrentScene>().0.clone();
    let tcp = {
        let mut arms = world.query::<&Arm>();
        arms.iter(world).find(|a| a.role == ArmRole::Grasp).expect("a scene has a grasp arm").tcp.clone()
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
    // An apple is in reach when G reaches its straight approach from its base or some other
    // approach (every strategy may take any open side); in a row, from any stop.
    let stops = world.resource::<crate::world::platform::Platform>().stops.clone();
    let mut accessible = vec![false; apples.len()];
    let mut in_reach = vec![false; apples.len()];
    for &stop in &stops {
        let base = grasp_base_at(world, stop);
        for (i, a) in scene.geometry.apples.iter().enumerate() {
            in_reach[i] |= reachable_grasp(&tcp, &base, a.position, a.radius, &vec![0.0; tcp.chain.dof()]).is_some();
        }
        for (i, a) in crate::fsm::approachable_apples(world).into_iter().enumerate() {
            in_reach[i] |= a.reachable;
            accessible[i] |= a.accessible;
        }
    }
    grasp_base_at(world, stops[0]);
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
            in_reach: in_reach[i],
            accessible: false,
            in_grasp_start_view: {
                let c = start.world_from_camera.inverse().transform_point3(a.position).as_vec3();
                start.frame.intrinsics.project(c).is_some_and(|(u, v)| start.frame.intrinsics.contains(u, v))
            },
            visible_from_grasp_start: visible[i],
        })
        .map(|t: AppleTruth| AppleTruth { accessible: t.in_reach && accessible[t.index], ..t })
        .collect();
    world.resource_mut::<GroundTruth>().apples = truth;
}
