//! The search arm S's own state machine, run concurrently with G's (the paper: "the HPIRC
//! algorithm is run concurrently on the search arm to continuously seek blue nodes"):
//! SCAN (during SIMPLESCAN) → WATCH ⇄ POSITION → GROW → COMMIT → WATCH.
//!
//! - WATCH picks the next blue apple (strategy `hpirc` only).
//! - POSITION draws perturbed poses of S's camera, ranks them by the graph nodes they would see
//!   (Algorithms 3–4), moves S to the best and looks; a pose is accepted when the image shows the
//!   apple and at least m position nodes of C.
//! - GROW runs K iterations of RRT-Connect in that image (`planning::hpirc`), on the trees kept
//!   from the apple's earlier poses; J poses in all.
//! - COMMIT writes the path into the graph: way-points as position nodes, certified connectivity
//!   edges with S's images as certificates, the apple red, joined to C.
//!
//! The arms never move at once: S starts a move only while G stands still, and G's moves wait
//! while S moves (`moves::drive`). S's moves keep off G's links and G's graph, from the robot's
//! own kinematics and plans.

use bevy::prelude::*;
use glam::{DAffine3, DMat3, DQuat, DVec3};
use petgraph::graph::NodeIndex;
use rand_chacha::ChaCha8Rng;

use super::look::{depth_view, look, search_saw, with_hand};
use super::{Harvester, arm, log};
use crate::graph::{Certificate, Corridor, HpircStage, NodeKind, NodeOutcome, Provenance};
use crate::motion::MoveStatus;
use crate::planning::approach::{Hand, forearm_behind_hand, grasp_free_in, track};
use crate::planning::free_space::DepthView;
use crate::planning::hpirc::{CameraModel, Found, check_projection, Goal, GoalChecks, GraspShell, HandBalls, HandRotation, InImage, NoPath, Root, LatestTrees, Search, TreeGrowth, TreesView, Volume, perturbed_poses, rank_poses, seen_free, sees, sees_apple, segment_balls, turned};
use crate::planning::rrt::Params;
use crate::robot::Arm;
use crate::robot::kinematics::link_balls;
use crate::scene::{ArmRole, LeafRule};
use crate::sensing::Capture;
use crate::sensing::detect::Detection;
use crate::sensing::camera::Intrinsics;
use crate::sim::{Attempt, CurrentScene, Event, Graph, PoseRefused, SimClock, SimRng, SimSettings, SimSystems, Strategy};

pub(super) fn plugin(app: &mut App) {
    app.init_state::<SearchState>()
        .init_resource::<SearchArm>()
        .init_resource::<SearchSwept>()
        .add_systems(Startup, seed_search.after(crate::sim::SpawnSystems::Arms))
        .add_systems(FixedUpdate, search_step.in_set(SimSystems::Search));
}

/// S's states.
#[derive(States, Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum SearchState {
    /// Its scan, during G's SIMPLESCAN.
    #[default]
    Scan,
    /// Waiting for a blue apple to connect.
    Watch,
    /// Moving to a pose from which to plan, and looking.
    Position,
    /// Growing the trees in the current image.
    Grow,
    /// Writing a found path into the graph.
    Commit,
}

impl SearchState {
    pub fn name(self) -> &'static str {
        match self {
            SearchState::Scan => "SCAN",
            SearchState::Watch => "WATCH",
            SearchState::Position => "POSITION",
            SearchState::Grow => "GROW",
            SearchState::Commit => "COMMIT",
        }
    }
}

/// One view HPIRC grew in, kept with the apple's search for `pomona hpirc`'s export: S's frame
/// and joints there, both trees after the view's iterations, and what came of it.
#[derive(Clone, Debug)]
pub struct ViewRecord {
    pub capture: Capture,
    pub joints: Vec<f64>,
    pub trees: TreesView,
    pub result: String,
}

/// The planning problem of the apple S works on, as the export writes it (`problem.json`).
#[derive(Clone, Debug, serde::Serialize)]
pub struct ProblemRecord {
    /// C's nodes offered as τa's roots (world metres).
    pub starts: Vec<[f64; 3]>,
    /// τb's root: the pre-grasp point, once an approach was found free.
    pub goal: Option<[f64; 3]>,
    pub bounds_h: Option<Volume>,
    pub epsilon_m: f64,
    /// Free space beyond the hand's balls; each ball's radius below already includes it.
    pub clearance_m: f64,
    pub check_step_m: f64,
    pub min_range_m: f64,
    pub max_range_m: f64,
    pub grasp_shell: GraspShell,
    pub iterations_per_view: usize,
    /// The hand's orientation at the goal (rows of the world rotation matrix) and its balls
    /// (centre in the TCP frame, radius): a state q is free when every ball, placed at q with
    /// the hand's rotation there, passes CHECK_VISIBLE.
    pub hand_rotation: [[f64; 3]; 3],
    /// Where the wrist turns on the way ([`HandRotation`]): the rotation (rows) the hand tilts
    /// to far from the goal. Absent: `hand_rotation` all along.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hand_rotation_far: Option<[[f64; 3]; 3]>,
    pub hand_balls: Vec<([f64; 3], f64)>,
    /// How leaf pixels count (`classes.png` of each view gives the classes). S's planner also
    /// took its other kept frames as witnesses; they are not exported, so a view alone shows
    /// at most the free space S had.
    pub leaves: LeafRule,
}


/// S's work: the apple it is connecting, the search so far, the poses still to try.
#[derive(Resource, Default)]
pub struct SearchArm {
    rng: Option<ChaCha8Rng>,
    facts: Option<ArmFacts>,
    pub target: Option<NodeIndex>,
    search: Search,
    /// Ranked camera poses still to try from the current draw, the next last.
    candidates: Vec<DAffine3>,
    /// Draws made for the target (a pose grown in, or a draw with no accepted pose, uses one of J).
    draws: u32,
    looks: usize,
    moving: bool,
    /// The last frame S took at a pose, and the certificate each view grown in gives its edges.
    shot: Option<Capture>,
    certificates: Vec<Certificate>,
    /// S's joints when the candidates were drawn (the draw checked their moves from there).
    drawn_from: Vec<f64>,
    /// A path found and G's joints at its way-points, to commit.
    found: Option<(Found, Vec<Vec<f64>>)>,
    /// CPU time spent on the target so far, seconds.
    cpu_s: f64,
    /// The target was joined to C.
    found_any: bool,
    /// How far the search for the target has got.
    stage: HpircStage,
    /// G's frames that vouched for part of the target's grasp, where S's image did not
    /// (`hpirc-g-frames`).
    goal_frames: Vec<u64>,
    /// Goals for the target taken up so far, the one being grown included; the rotations of
    /// those given up; views the current goal's trees have grown in.
    goals_taken: usize,
    given_up_goals: Vec<DMat3>,
    goal_views: u32,
    /// One entry per apple HPIRC was run for, in order.
    pub attempts: Vec<Attempt>,
    /// The trees of the apple S last grew them for, as its views' `hpirc_view` events record
    /// them (the viewer draws them).
    pub trees: LatestTrees,
    /// The current apple's views and problem, for the export.
    pub views: Vec<ViewRecord>,
    pub problem: Option<ProblemRecord>,
}

fn seed_search(rng: Res<SimRng>, mut s: ResMut<SearchArm>) {
    s.rng = Some(rng.stream("hpirc"));
}

/// How far a perturbed pose's camera may be from S's current one on each axis, metres, and how
/// far it may look away from the apple, radians.
const PERTURB_REACH_M: f64 = 0.2;
const PERTURB_TILT_RAD: f64 = 0.25;

/// Poses looked from per draw before it counts as spent.
const LOOKS_PER_DRAW: usize = 3;

/// With `--strategy map`, S scores a pose by the unknown cells within this distance of the
/// apple that it would see (the hand's reach round the grasp), and takes the best it may go to:
/// one look a draw, `hpirc.j` draws an apple.
const MAP_VIEW_RADIUS_M: f64 = 0.15;

/// Room kept between any link of S and any link of G (both as segments between joints), metres.
const ARM_CLEARANCE_M: f64 = 0.15;

/// Room kept between S's links and the places G goes (graph nodes), metres: G's hand around them.
const GRAPH_CLEARANCE_M: f64 = 0.2;

/// H, when the scene gives none: the box around C's nodes and the pre-grasp point, grown by this.
const VOLUME_MARGIN_M: f64 = 0.15;

/// H: the scene's sampling volume, or the box around the roots and the pre-grasp point.
pub(super) fn sampling_volume(spec: &crate::scene::SceneSpec, roots: &[Root], pregrasp: DVec3) -> Option<Volume> {
    spec.hpirc.sampling_volume.as_ref().map(|v| Volume { min: v.min, max: v.max }).or_else(|| Volume::around(roots.iter().map(|r| r.position).chain([pregrasp]), VOLUME_MARGIN_M))
}

fn set(world: &mut World, next: SearchState) {
    let from = *world.resource::<State<SearchState>>().get();
    if from != next {
        log(world, Event::SearchState { from: from.name().to_owned(), to: next.name().to_owned() });
        world.resource_mut::<NextState<SearchState>>().set(next);
    }
}

fn search_step(world: &mut World) {
    let state = *world.resource::<State<SearchState>>().get();
    match state {
        SearchState::Scan => {
            if world.resource::<Harvester>().scan_done_tick.is_some() {
                set(world, SearchState::Watch);
            }
        }
        SearchState::Watch => watch(world),
        SearchState::Position => position(world),
        SearchState::Grow => grow_here(world),
        SearchState::Commit => commit(world),
    }
}

/// The apples HPIRC is to join to C, in index order: the blue ones, and the red ones G saw but
/// has no certified approach to (seeing is not a clear path here: G's image may not show one).
pub(super) fn unconnected_apples(world: &World) -> Vec<NodeIndex> {
    let graph = world.resource::<Graph>();
    let c = world.resource::<Harvester>().grasp_node.map(|n| graph.connected_subgraph(n)).unwrap_or_default();
    let mut apples: Vec<NodeIndex> = graph.apples(crate::graph::AppleNode::Blue).into_iter().chain(graph.apples(crate::graph::AppleNode::Red)).filter(|n| !c.contains(n)).collect();
    apples.sort();
    apples
}

/// Whether `role` is moving.
fn moving(world: &mut World, role: ArmRole) -> bool {
    *arm(world, role).status() == MoveStatus::Moving
}

/// What S knows of the arms' reach and hands goes: G's base moved (a row's ground truth asks
/// from each stop before the run starts).
pub fn forget_arm_facts(world: &mut World) {
    world.resource_mut::<SearchArm>().facts = None;
}

/// A row's platform drives on: S drops what it was at and scans again with G at the next
/// stop; what it knew of G's reach stays with the old one.
pub(super) fn park_for_drive(world: &mut World) {
    forget_arm_facts(world);
    let mut s = world.resource_mut::<SearchArm>();
    s.target = None;
    s.moving = false;
    s.found = None;
    set(world, SearchState::Scan);
}

/// Picks the next apple to connect to C, if S is to connect any.
fn watch(world: &mut World) {
    if !world.resource::<SimSettings>().strategy.searches() {
        return;
    }
    let Some(target) = unconnected_apples(world).first().copied() else { return };
    let mut s = world.resource_mut::<SearchArm>();
    s.target = Some(target);
    s.search = Search::default();
    s.candidates.clear();
    s.certificates.clear();
    s.draws = 0;
    s.looks = 0;
    s.found = None;
    s.found_any = false;
    s.stage = HpircStage::NoPose;
    s.goal_frames.clear();
    s.goals_taken = 0;
    s.given_up_goals.clear();
    s.goal_views = 0;
    s.cpu_s = 0.0;
    s.views.clear();
    s.problem = None;
    set(world, SearchState::Position);
}

fn position(world: &mut World) {
    if moving(world, ArmRole::Search) {
        return;
    }
    let Some(target) = world.resource::<SearchArm>().target else { return set(world, SearchState::Watch) };
    if !unconnected_apples(world).contains(&target) {
        // Picked, gone, or joined to C by G's own looks meanwhile.
        return finish_target(world, None);
    }
    if std::mem::take(&mut world.resource_mut::<SearchArm>().moving) {
        return arrived(world, target);
    }
    if moving(world, ArmRole::Grasp) {
        return;
    }
    let budget = world.resource::<CurrentScene>().0.spec.hpirc.j;
    if world.resource::<SearchArm>().candidates.is_empty() {
        if world.resource::<SearchArm>().draws >= budget {
            if world.resource::<SimSettings>().strategy == Strategy::Map {
                return finish_target(world, Some("every draw of the budget was taken"));
            }
            let stage = world.resource::<SearchArm>().stage;
            return finish_target(world, Some(&format!("every pose of the budget was tried: {}", stage.describe())));
        }
        let started = thread_cpu_seconds();
        let candidates = draw(world, target);
        world.resource_mut::<SearchArm>().cpu_s += thread_cpu_seconds() - started;
        let q = arm(world, ArmRole::Search).q.clone();
        let mut s = world.resource_mut::<SearchArm>();
        s.draws += 1;
        s.drawn_from = q;
        s.candidates = candidates.into_iter().rev().collect();
        if s.candidates.is_empty() {
            return;
        }
    }
    let Some(pose) = world.resource_mut::<SearchArm>().candidates.pop() else { return };
    // The draw checked each candidate's move from where S stood then. S has moved since (to the
    // candidates before), and so may G: the move from here is checked again (unchecked, S once
    // swung its forearm through the canopy on its way to a second candidate). If it is refused
    // there, S goes back to where it drew, when that move is allowed too, and tries again.
    let here = arm(world, ArmRole::Search).q.clone();
    let drawn_from = world.resource::<SearchArm>().drawn_from.clone();
    match search_pose_allowed(world, &pose) {
        Ok(q) => {
            if move_search(world, &q) {
                world.resource_mut::<SearchArm>().moving = true;
            }
        }
        Err(_) if here != drawn_from && search_move_seen_free(world, &drawn_from) && move_search(world, &drawn_from) => world.resource_mut::<SearchArm>().candidates.push(pose),
        Err(_) => {}
    }
}

/// S arrived at a pose: it looks; the pose is accepted when the image shows the apple and at
/// least m nodes of C; otherwise the next candidate is tried.
fn arrived(world: &mut World, target: NodeIndex) {
    let shot = look(world, ArmRole::Search);
    search_saw(world, &shot);
    if world.resource::<SimSettings>().strategy == Strategy::Map {
        // The look went into the map; G plans in it next (EXTEND).
        world.resource_mut::<SearchArm>().looks += 1;
        return;
    }
    let m = world.resource::<CurrentScene>().0.spec.hpirc.m as usize;
    let (center, radius) = apple_estimate(world, target);
    let c = c_roots(world);
    let rule = world.resource::<CurrentScene>().0.spec.planning.leaves;
    let kept = std::mem::take(&mut world.resource_mut::<super::look::KeptFrames>().0);
    let witnesses = super::look::witnesses(&kept, &shot);
    let view = super::look::ruled(depth_view(&shot), rule, &witnesses);
    // The apple is seen when this frame detects it and shows its near side with nothing in
    // front, its own face aside ([`own_surface`](super::look::own_surface)). Tested at the
    // graph's estimate with every pixel counting, the apple's own face (read nearer by depth
    // noise and by the estimate's error) hid it in most of S's looks.
    let apple_seen = nearest_detection(&shot, center, radius).is_some_and(|d| {
        let own = super::look::own_surface_mask(&shot, d);
        sees_apple(&DepthView { ignore: Some(&own), ..view }, d.center, d.radius)
    });
    let nodes_seen = c.iter().filter(|r| sees(&view, r.position)).count();
    let accepted = apple_seen && nodes_seen >= m;
    drop(witnesses);
    world.resource_mut::<super::look::KeptFrames>().0 = kept;
    log(world, Event::HpircLook { node: target.index(), apple_seen, nodes_seen, accepted });
    let mut s = world.resource_mut::<SearchArm>();
    s.looks += 1;
    s.stage = s.stage.max(if accepted {
        HpircStage::NoGoal
    } else if apple_seen {
        HpircStage::FewNodes
    } else {
        HpircStage::NotSeen
    });
    s.shot = Some(shot);
    if accepted {
        set(world, SearchState::Grow);
    }
}

/// The apple node's estimate: centre and radius.
pub(super) fn apple_estimate(world: &World, n: NodeIndex) -> (DVec3, f64) {
    let node = world.resource::<Graph>().node(n);
    match node.kind {
        NodeKind::Apple { radius, .. } => (node.position, radius),
        NodeKind::Position { .. } => (node.position, 0.0),
    }
}

/// τa's roots: C's position nodes with joints, each with G's TCP position and rotation there.
pub(super) fn c_roots(world: &mut World) -> Vec<Root> {
    let Some(from) = world.resource::<Harvester>().grasp_node else { return Vec::new() };
    let c: Vec<(NodeIndex, DVec3, Vec<f64>)> = {
        let graph = world.resource::<Graph>();
        graph
            .connected_subgraph(from)
            .into_iter()
            .filter_map(|n| match &graph.node(n).kind {
                NodeKind::Position { joints: Some(q) } => Some((n, graph.node(n).position, q.clone())),
                _ => None,
            })
            .collect()
    };
    let g = arm(world, ArmRole::Grasp);
    c.iter().map(|(n, p, q)| Root { node: n.index(), position: *p, rotation: (g.world_from_base * g.tcp.chain.forward(q)).matrix3 }).collect()
}

/// POSITION_SEARCH_ARM's candidates: perturbed poses of S's camera, ranked by the graph nodes
/// they would see, and of those, in order, the first [`LOOKS_PER_DRAW`] that S reaches and may
/// move to.
fn draw(world: &mut World, target: NodeIndex) -> Vec<DAffine3> {
    let scene = world.resource::<CurrentScene>().0.clone();
    let spec = scene.spec.arms.iter().find(|a| a.role == ArmRole::Search).expect("both arms");
    let intrinsics = Intrinsics::from_spec(&spec.camera);
    let (min_range, max_range) = (spec.camera.min_range_m, spec.camera.max_range_m);
    let (center, _) = apple_estimate(world, target);
    let current = arm(world, ArmRole::Search).world_from_camera;
    let n = scene.spec.hpirc.pose_samples as usize;
    let mut rng = world.resource_mut::<SearchArm>().rng.take().expect("seeded at startup");
    let poses = perturbed_poses(&current, center, n, PERTURB_REACH_M, PERTURB_TILT_RAD, &mut rng);
    world.resource_mut::<SearchArm>().rng = Some(rng);
    let nodes: Vec<DVec3> = world.resource::<Graph>().nodes().map(|(_, n)| n.position).collect();
    let model = |pose| CameraModel { world_from_camera: pose, intrinsics, min_range, max_range };
    let mut ranked = rank_poses(poses, center, &nodes, model);
    let map_views = world.resource::<SimSettings>().strategy == Strategy::Map;
    if map_views {
        // The map's next best view: the most unknown space round the apple in sight.
        let leaves_yield = scene.spec.planning.leaves == crate::scene::LeafRule::Soft;
        let map = &world.resource::<super::map::MapRun>().map;
        let score = |pose: &DAffine3| {
            let camera = model(*pose);
            crate::planning::occupancy::unknown_in_view(map, center, MAP_VIEW_RADIUS_M, pose.translation, leaves_yield, |p| check_projection(p, &camera))
        };
        let mut scored: Vec<(usize, (DAffine3, usize))> = ranked.into_iter().map(|r| (score(&r.0), r)).collect();
        scored.sort_by_key(|(unknown, _)| std::cmp::Reverse(*unknown));
        ranked = scored.into_iter().map(|(_, r)| r).collect();
    }
    let projecting = ranked.len();
    let mut refused = std::collections::BTreeMap::new();
    let mut out = Vec::new();
    for (pose, _) in ranked {
        if out.len() == if map_views { 1 } else { LOOKS_PER_DRAW } {
            break;
        }
        match search_pose_allowed(world, &pose) {
            Ok(_) => out.push(pose),
            Err(why) => *refused.entry(why).or_insert(0) += 1,
        }
    }
    log(world, Event::HpircDraw { node: target.index(), drawn: n, projecting, allowed: out.len(), refused });
    out
}


/// S's joints for a camera pose, if S reaches it and may go there (or why not): its links clear
/// of G's and of G's graph at every sampled joint state of the move, and the move seen free in
/// S's own frames ([`search_move_seen_free`]).
fn search_pose_allowed(world: &mut World, pose: &DAffine3) -> Result<Vec<f64>, PoseRefused> {
    let (q, goal) = {
        let s = arm(world, ArmRole::Search);
        let goal = s.camera.solve_nearest(&(s.world_from_base.inverse() * *pose), &s.q).map_err(|_| PoseRefused::Unreachable)?;
        (s.q.clone(), goal)
    };
    let g_links = arm_segments(world, ArmRole::Grasp, None);
    let places: Vec<DVec3> = {
        let graph = world.resource::<Graph>();
        let red = graph.apples(crate::graph::AppleNode::Red);
        graph.nodes().filter(|(n, node)| matches!(node.kind, NodeKind::Position { .. }) || red.contains(n)).map(|(_, node)| node.position).collect()
    };
    let (model, base, margin) = {
        let s = arm(world, ArmRole::Search);
        (s.model.clone(), s.world_from_base, world.resource::<CurrentScene>().0.spec.planning.margin_m)
    };
    let mount = model.mount_links();
    for qi in joint_path(&q, &goal) {
        if !crate::scene::layout::clear_of_pedestal(base.translation, link_balls(&model, &qi, &mount).into_iter().map(|(c, r)| (base.transform_point3(c), r)), margin) {
            return Err(PoseRefused::NearOwnPedestal);
        }
        let s_links = arm_segments(world, ArmRole::Search, Some(&qi));
        if !clear_of_grasp(&s_links, &g_links) {
            return Err(PoseRefused::NearGrasp);
        }
        if s_links.iter().any(|a| places.iter().any(|&p| segment_distance(a.0, a.1, p, p) < GRAPH_CLEARANCE_M)) {
            return Err(PoseRefused::NearGraspPlaces);
        }
    }
    if !move_seen_free(world, &goal) {
        return Err(PoseRefused::NotSeenFree);
    }
    Ok(goal)
}

/// Joint states sampled along a joint move, the goal included.
fn joint_path(q: &[f64], goal: &[f64]) -> Vec<Vec<f64>> {
    const SAMPLES: usize = 12;
    (1..=SAMPLES).map(|i| q.iter().zip(goal).map(|(a, b)| a + (b - a) * i as f64 / SAMPLES as f64).collect()).collect()
}

/// Radius of the balls S's links are checked as, and their spacing along each link, metres: a
/// UR5 link (radius up to 0.06 m) is inside them.
const LINK_BALL_RADIUS_M: f64 = 0.07;
const LINK_BALL_SPACING_M: f64 = 0.07;

/// How near a ball must lie to one S's hand has already swept to count as inside it, metres.
const SWEPT_TOLERANCE_M: f64 = 0.02;

/// Where S's hand has been: its balls at its start and along every move it made. Each move's
/// hand was seen free before it was made, so what it swept is free (of what does not move); the
/// start pose is the scene's.
#[derive(Resource, Debug, Default)]
pub(super) struct SearchSwept(Vec<(DVec3, f64)>);

/// Balls: world centre, radius.
type Balls = Vec<(DVec3, f64)>;

/// What HPIRC plans with that never changes in a run, taken from the arms' URDFs once: G's
/// workspace shell, G's hand balls and S's (TCP frame, with the scene's margin).
#[derive(Clone, Debug)]
pub(super) struct ArmFacts {
    pub(super) grasp_shell: GraspShell,
    pub(super) grasp_hand: HandBalls,
    search_hand: Balls,
}

pub(super) fn arm_facts(world: &mut World) -> ArmFacts {
    if let Some(facts) = world.resource::<SearchArm>().facts.clone() {
        return facts;
    }
    let hand_balls = |hand: &crate::planning::approach::Hand| -> Balls { hand.extent.balls().into_iter().map(|(c, r)| (c, r + hand.margin)).collect() };
    let (grasp_shell, grasp_hand) = with_hand(world, ArmRole::Grasp, |hand, g| (GraspShell::of_chain(&g.tcp.chain, &g.world_from_base), HandBalls { balls: hand_balls(hand) }));
    let search_hand = with_hand(world, ArmRole::Search, |hand, _| hand_balls(hand));
    let facts = ArmFacts { grasp_shell, grasp_hand, search_hand };
    world.resource_mut::<SearchArm>().facts = Some(facts.clone());
    facts
}

/// S's link balls and hand balls (`hand`, TCP frame) at joints `q` (world).
fn search_balls(world: &mut World, hand: &Balls, q: &[f64]) -> (Balls, Balls) {
    let links = arm_segments(world, ArmRole::Search, Some(q));
    let s = arm(world, ArmRole::Search);
    let tcp = s.world_from_base * s.tcp.chain.forward(q);
    (segment_balls(&links, LINK_BALL_RADIUS_M, LINK_BALL_SPACING_M), hand.iter().map(|&(c, r)| (tcp.transform_point3(c), r)).collect())
}

/// Whether S's links (`s_links`) keep [`ARM_CLEARANCE_M`] from G's (`g_links`), by kinematics.
fn clear_of_grasp(s_links: &[(DVec3, DVec3)], g_links: &[(DVec3, DVec3)]) -> bool {
    s_links.iter().all(|a| g_links.iter().all(|b| segment_distance(a.0, a.1, b.0, b.1) >= ARM_CLEARANCE_M))
}

/// Whether S's joint move from where it stands to `goal` may be made: clear of G's links at
/// every sampled joint state ([`clear_of_grasp`]) and seen free ([`move_seen_free`]).
pub(super) fn search_move_seen_free(world: &mut World, goal: &[f64]) -> bool {
    let g_links = arm_segments(world, ArmRole::Grasp, None);
    let q = arm(world, ArmRole::Search).q.clone();
    joint_path(&q, goal).iter().all(|qi| clear_of_grasp(&arm_segments(world, ArmRole::Search, Some(qi)), &g_links)) && move_seen_free(world, goal)
}

/// Whether S's joint move from where it stands to `goal` is seen free, from S's own frames
/// and G's ([`KeptFrames`]) and where its hand has been ([`SearchSwept`]), at each sampled
/// joint state:
/// - every ball of its hand (camera and wrist, from its URDF) lies where the hand has been,
///   or in the camera's blind near field as it stands now (nearer than its least range: where
///   the hand itself is), or passes CHECK_VISIBLE in one of the frames;
/// - no ball of the rest of its arm is seen occupied in a frame. An eye-in-hand camera never
///   sees its own arm, which trails it: that part is exploration, as G's scan is, not a claim.
///   (Holding it to the hand's rule refuses nearly every pose: the wrist and forearm sit behind
///   S's camera, where no frame, S's or G's, looks.)
///
/// G's arm, in those frames, blocks S's hand like anything else. The arms, where the frames
/// show them as they stood then, do not block S's links (a self filter, [`Capture::robot`]):
/// unfiltered, the arms' links in G's frames refused most of S's moves on orchard trees.
/// Instead S's links keep [`ARM_CLEARANCE_M`] from G's, from the arms' kinematics
/// ([`clear_of_grasp`], checked by the callers).
fn move_seen_free(world: &mut World, goal: &[f64]) -> bool {
    let hand = arm_facts(world).search_hand;
    if world.resource::<SearchSwept>().0.is_empty() {
        let q = arm(world, ArmRole::Search).q.clone();
        let start = search_balls(world, &hand, &q).1;
        world.resource_mut::<SearchSwept>().0 = start;
    }
    let frames = std::mem::take(&mut world.resource_mut::<super::look::KeptFrames>().0);
    let swept = std::mem::take(&mut world.resource_mut::<SearchSwept>().0);
    let strict: Vec<DepthView> = frames.iter().map(depth_view).collect();
    let rule = world.resource::<CurrentScene>().0.spec.planning.leaves;
    let views: Vec<DepthView> = strict.iter().map(|&v| super::look::ruled(v, rule, &strict)).collect();
    let (q, camera) = {
        let s = arm(world, ArmRole::Search);
        (s.q.clone(), s.world_from_camera)
    };
    let near_field = frames.iter().rev().find(|f| f.role == ArmRole::Search).map_or(0.0, |f| f.range.min as f64);
    let camera_from_world = camera.inverse();
    let in_near_field = |c: DVec3| {
        let p = camera_from_world.transform_point3(c);
        p.z <= near_field && p.truncate().length() <= near_field
    };
    let hand_ok = |c: DVec3, r: f64| swept.iter().any(|&(s, rs)| rs >= r && s.distance(c) <= SWEPT_TOLERANCE_M + (rs - r)) || in_near_field(c) || seen_free(&views, c, r);
    // The arms, where the frames show them, are not in the links' way ([`Capture::robot`]).
    let self_filtered: Vec<DepthView> = views.iter().zip(&frames).map(|(&v, f)| DepthView { ignore: Some(&f.robot), ..v }).collect();
    let arm_ok = |c: DVec3, r: f64| !self_filtered.iter().any(|v| matches!(crate::planning::free_space::check_visible(c, v, r), Err(crate::planning::free_space::Blocked::Occupied { .. })));
    let free = joint_path(&q, goal).iter().all(|qi| {
        let (link_balls, hand_balls) = search_balls(world, &hand, qi);
        hand_balls.iter().all(|&(c, r)| hand_ok(c, r)) && link_balls.iter().all(|&(c, r)| arm_ok(c, r))
    });
    drop(self_filtered);
    drop(views);
    drop(strict);
    world.resource_mut::<super::look::KeptFrames>().0 = frames;
    world.resource_mut::<SearchSwept>().0 = swept;
    free
}

/// Starts S's joint move to `goal`, adding where its hand goes to [`SearchSwept`]. Returns
/// whether it started.
pub(super) fn move_search(world: &mut World, goal: &[f64]) -> bool {
    let q = arm(world, ArmRole::Search).q.clone();
    if arm(world, ArmRole::Search).move_joints(goal).is_err() {
        return false;
    }
    let hand = arm_facts(world).search_hand;
    let balls: Balls = joint_path(&q, goal).iter().flat_map(|qi| search_balls(world, &hand, qi).1).collect();
    world.resource_mut::<SearchSwept>().0.extend(balls);
    true
}

/// An arm's links as segments between its joints and on to its TCP (world), at `q` (or where
/// it stands).
fn arm_segments(world: &mut World, role: ArmRole, q: Option<&[f64]>) -> Vec<(DVec3, DVec3)> {
    let a = arm(world, role);
    let q = q.map_or_else(|| a.q.clone(), <[f64]>::to_vec);
    let mut points: Vec<DVec3> = a.tcp.chain.joint_origins(&q).into_iter().map(|p| a.world_from_base.transform_point3(p)).collect();
    points.insert(0, a.world_from_base.translation);
    points.push((a.world_from_base * a.tcp.chain.forward(&q)).translation);
    points.windows(2).map(|w| (w[0], w[1])).collect()
}

/// The least distance between segments a0–a1 and b0–b1.
fn segment_distance(a0: DVec3, a1: DVec3, b0: DVec3, b1: DVec3) -> f64 {
    let (d1, d2, r) = (a1 - a0, b1 - b0, a0 - b0);
    let (a, e, f) = (d1.length_squared(), d2.length_squared(), d2.dot(r));
    let (s, t) = if a <= 1e-12 && e <= 1e-12 {
        (0.0, 0.0)
    } else if a <= 1e-12 {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(r);
        if e <= 1e-12 {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(d2);
            let denom = a * e - b * b;
            let mut s = if denom > 1e-12 { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    (a0 + d1 * s).distance(b0 + d2 * t)
}

/// GROW: K iterations in S's current image, on the trees kept from this apple's earlier views,
/// for the goal kept from them or, where there is none, the best goal this image shows that was
/// not given up. Goals in turn: a goal G cannot follow the path of is given up and the next
/// is grown at once, in the same image; a goal whose trees have not met in
/// `hpirc.views_per_goal` views is given up for the next view; `hpirc.goals` goals at most.
fn grow_here(world: &mut World) {
    let Some(target) = world.resource::<SearchArm>().target else { return set(world, SearchState::Watch) };
    let Some(shot) = world.resource::<SearchArm>().shot.clone() else { return set(world, SearchState::Position) };
    let hpirc = world.resource::<CurrentScene>().0.spec.hpirc.clone();
    loop {
        match grow_once(world, target, &shot) {
            Grown::Found(found, joints) => {
                world.resource_mut::<SearchArm>().found = Some((found, joints));
                return set(world, SearchState::Commit);
            }
            Grown::NotFollowed => {
                let mut s = world.resource_mut::<SearchArm>();
                let given_up = s.search.goal.expect("a path ends at the goal").rotation;
                s.given_up_goals.push(given_up);
                s.search.drop_goal();
                if s.goals_taken >= hpirc.goals as usize {
                    break;
                }
            }
            Grown::NotMet => {
                let mut s = world.resource_mut::<SearchArm>();
                s.goal_views += 1;
                if s.goal_views >= hpirc.views_per_goal {
                    let given_up = s.search.goal.expect("trees grew to a goal").rotation;
                    s.given_up_goals.push(given_up);
                    s.search.drop_goal();
                }
                break;
            }
            Grown::NoGoal => break,
        }
    }
    set(world, SearchState::Position)
}

/// What one growth in a view came to.
enum Grown {
    /// A path G can follow, with G's joints at its way-points.
    Found(Found, Vec<Vec<f64>>),
    /// The trees met, and G cannot follow the path.
    NotFollowed,
    /// The trees did not meet.
    NotMet,
    /// No goal: none kept, none free in this view, or the budget of goals spent.
    NoGoal,
}

/// K iterations in S's image `shot` for the kept goal, or for the best new one it shows; logged
/// as one `hpirc_view` event (with the goal's number in the attempt) and kept for the export.
fn grow_once(world: &mut World, target: NodeIndex, shot: &Capture) -> Grown {
    let started = thread_cpu_seconds();
    let scene = world.resource::<CurrentScene>().0.clone();
    let (center, radius) = apple_estimate(world, target);
    let ArmFacts { grasp_shell: shell, grasp_hand: hand_balls, .. } = arm_facts(world);
    let roots = c_roots(world);
    let known_goal = world.resource::<SearchArm>().search.goal;
    let seen = nearest_detection(shot, center, radius);
    let goals_left = world.resource::<SearchArm>().goals_taken < scene.spec.hpirc.goals as usize;
    let chosen = match (known_goal, seen) {
        (Some(g), _) => Ok(g),
        (None, _) if !goals_left => Err(format!("all {} goals of the budget were given up", scene.spec.hpirc.goals)),
        (None, Some(d)) => choose_goal(world, shot, d, shell, &hand_balls),
        (None, None) => Err("the apple is not detected in this view".to_owned()),
    };
    let goal = chosen.as_ref().ok().copied();
    let turning = goal.map(|g| HandRotation::to_goal(&g, shell.center));
    let roots = match &turning {
        Some(t) => roots_g_can_turn_at(world, roots, t),
        None => roots,
    };
    let step = scene.spec.planning.check_step_m;
    let volume = sampling_volume(&scene.spec, &roots, goal.map_or(center, |g| g.pregrasp));
    let params = Params { epsilon: scene.spec.hpirc.epsilon_m, max_iterations: scene.spec.hpirc.k as usize };
    let view_index = world.resource::<SearchArm>().search.views;
    let mut rng = world.resource_mut::<SearchArm>().rng.take().expect("seeded at startup");
    let kept = std::mem::take(&mut world.resource_mut::<super::look::KeptFrames>().0);
    let witnesses = super::look::witnesses(&kept, shot);
    let result = match volume {
        Some(volume) => {
            let view = super::look::ruled(depth_view(shot), scene.spec.planning.leaves, &witnesses);
            let space = InImage { view, shell, volume, hand: &hand_balls, rotation: turning.unwrap_or(HandRotation::fixed(DMat3::IDENTITY)), step };
            let mut s = world.resource_mut::<SearchArm>();
            let before = s.search.sizes();
            let result = s.search.grow_in(&space, goal, &roots, params, &mut rng);
            if known_goal.is_none() && s.search.goal.is_some() {
                s.goals_taken += 1;
                s.goal_views = 0;
            }
            (result.clone(), s.search.growth(before, result.as_ref().ok()))
        }
        None => (Err(NoPath::NoRoot), TreeGrowth::default()),
    };
    drop(witnesses);
    world.resource_mut::<super::look::KeptFrames>().0 = kept;
    let (result, growth) = result;
    world.resource_mut::<SearchArm>().trees.grow(target.index(), &growth);
    world.resource_mut::<SearchArm>().rng = Some(rng);
    let tick = world.resource::<SimClock>().tick;
    let certificate = Certificate { camera: ArmRole::Search.name().to_owned(), frame: shot.index, tick, world_from_camera: shot.world_from_camera, also_grasp_frames: Vec::new() };
    let iterations = world.resource::<SearchArm>().search.iterations;
    {
        let mut s = world.resource_mut::<SearchArm>();
        // Growths are numbered as the search counts them: a growth's certificate is at its index.
        s.certificates.resize(view_index, certificate.clone());
        s.certificates.push(certificate);
        s.candidates.clear();
    }
    let reached = match (&chosen, &result) {
        (_, Ok(_)) => HpircStage::NotFollowed,
        (Ok(_), Err(_)) => HpircStage::NotConnected,
        (Err(_), Err(_)) => HpircStage::NoGoal,
    };
    {
        let mut s = world.resource_mut::<SearchArm>();
        s.stage = s.stage.max(reached);
    }
    let met = result.is_ok();
    let result = result.map_err(|e| format!("{e:?}")).and_then(|found| path_joints(world, &found, center, &turning.expect("a path ends at the goal"), |_, _| Ok(())).map(|joints| (found, joints)).map_err(|e| format!("G cannot follow the path: {e}")));
    world.resource_mut::<SearchArm>().cpu_s += thread_cpu_seconds() - started;
    let outcome = match (&result, &chosen) {
        (Ok(_), _) => "found".to_owned(),
        (Err(_), Err(why)) => format!("NoGoal: no approach free ({why})"),
        (Err(e), Ok(_)) => e.clone(),
    };
    let goal_number = world.resource::<SearchArm>().search.goal.map(|_| world.resource::<SearchArm>().goals_taken);
    log(world, Event::HpircView { node: target.index(), view: view_index, goal: goal_number, iterations, result: outcome.clone(), trees: growth });
    let joints = arm(world, ArmRole::Search).q.clone();
    let scene_camera = &scene.spec.arms.iter().find(|a| a.role == ArmRole::Search).expect("both arms").camera;
    let problem = ProblemRecord {
        starts: roots.iter().map(|r| r.position.to_array()).collect(),
        goal: goal.map(|g| g.pregrasp.to_array()),
        bounds_h: volume,
        epsilon_m: params.epsilon,
        clearance_m: scene.spec.planning.margin_m,
        check_step_m: step,
        min_range_m: scene_camera.min_range_m,
        max_range_m: scene_camera.max_range_m,
        grasp_shell: shell,
        iterations_per_view: params.max_iterations,
        hand_rotation: goal.map_or(DMat3::IDENTITY, |g| g.rotation).transpose().to_cols_array_2d(),
        hand_rotation_far: turning.filter(|t| t.far != t.goal).map(|t| t.far.transpose().to_cols_array_2d()),
        hand_balls: hand_balls.balls.iter().map(|(c, r)| (c.to_array(), *r)).collect(),
        leaves: scene.spec.planning.leaves,
    };
    {
        let mut s = world.resource_mut::<SearchArm>();
        let trees = s.trees.view().cloned().unwrap_or_default();
        s.views.push(ViewRecord { capture: shot.clone(), joints, trees, result: outcome });
        s.problem = Some(problem);
    }
    match result {
        Ok((found, joints)) => Grown::Found(found, joints),
        Err(_) if met => Grown::NotFollowed,
        Err(_) if goal.is_some() && world.resource::<SearchArm>().search.goal.is_some() => Grown::NotMet,
        Err(_) => Grown::NoGoal,
    }
}

/// The detection in `shot` of the apple expected at `center`, if it is there.
fn nearest_detection(shot: &Capture, center: DVec3, radius: f64) -> Option<&Detection> {
    shot.detections
        .iter()
        .filter(|d| d.center.distance(center) < 1.5 * radius.max(d.radius) + 0.02)
        .min_by(|a, b| a.center.distance(center).total_cmp(&b.center.distance(center)))
}

/// τb's root in this view (from `seen`, S's detection of the apple in it): the first approach
/// whose grasp S's image shows free (the apple's own surface aside), whose pre-grasp point it
/// shows free for the whole hand, and that G reaches with the arm behind the hand. With
/// `hpirc-g-frames` the grasp may also be seen free in G's kept frames, each with the apple's
/// own surface in it aside; those that vouched are kept for the approach's certificate.
fn choose_goal(world: &mut World, shot: &Capture, seen: &Detection, shell: GraspShell, hand_balls: &HandBalls) -> Result<Goal, String> {
    let (center, radius) = (seen.center, seen.radius);
    let step = world.resource::<CurrentScene>().0.spec.planning.check_step_m;
    let plain = depth_view(shot);
    let ignore = super::look::own_surface_mask(shot, seen);
    let kept = std::mem::take(&mut world.resource_mut::<super::look::KeptFrames>().0);
    let witnesses = super::look::witnesses(&kept, shot);
    let rule = world.resource::<CurrentScene>().0.spec.planning.leaves;
    let target_view = super::look::ruled(DepthView { ignore: Some(&ignore), ..plain }, rule, &witnesses);
    // G's frames, near the tree: their depth noise is a few millimetres, and so is the error of
    // the apple's own surface they set aside. S's older frames, from 1-1.7 m, are left out: with
    // them too, G's fingers twice met the twig an apple hangs from (orchard trees 45 and 52),
    // where a sphere detected that far off, a centimetre or two out, may set that twig aside.
    let g_frames = world.resource::<SimSettings>().strategy == Strategy::HpircGFrames;
    let grasp_frames: Vec<&Capture> = kept.iter().filter(|f| g_frames && f.role == ArmRole::Grasp).collect();
    let masks: Vec<Option<Vec<bool>>> = grasp_frames.iter().map(|f| nearest_detection(f, center, radius).map(|d| super::look::own_surface_mask(f, d))).collect();
    let views: Vec<DepthView> = std::iter::once(target_view).chain(grasp_frames.iter().zip(&masks).map(|(f, m)| DepthView { ignore: m.as_deref(), ..depth_view(f) })).collect();
    let pregrasp_free = |rotation, pregrasp| InImage { view: super::look::ruled(plain, rule, &witnesses), shell, volume: Volume::EVERYWHERE, hand: hand_balls, rotation: HandRotation::fixed(rotation), step }.free(pregrasp);
    let grasp_seen_free = |hand: &Hand, rotation, pregrasp| grasp_free_in(&views, step, center, pregrasp, rotation, hand).is_ok();
    let given_up = world.resource::<SearchArm>().given_up_goals.clone();
    let chosen = goals_for(world, (center, radius), shell, "seen free", pregrasp_free, grasp_seen_free, 1, &given_up).and_then(|goals| {
        let goal = goals[0];
        let vouched = with_hand(world, ArmRole::Grasp, |hand, _| grasp_free_in(&views, step, center, goal.pregrasp, goal.rotation, hand)).map_err(|e| e.to_string())?;
        Ok((goal, vouched.iter().map(|&k| grasp_frames[k - 1].index).collect()))
    });
    drop(views);
    drop(witnesses);
    world.resource_mut::<super::look::KeptFrames>().0 = kept;
    let (goal, vouched) = chosen?;
    world.resource_mut::<SearchArm>().goal_frames = vouched;
    Ok(goal)
}

/// The first `max` goals for the apple (centre, radius) whose pre-grasp point and grasp pass
/// the checks given (G's hand, the rotation, the pre-grasp point), on `evidence`, and that G
/// reaches with the forearm behind the hand, in rank
/// ([`hpirc::choose_goals`](crate::planning::hpirc::choose_goals)).
pub(super) fn goals_for(
    world: &mut World,
    (center, radius): (DVec3, f64),
    shell: GraspShell,
    evidence: &'static str,
    pregrasp_free: impl Fn(DMat3, DVec3) -> bool,
    grasp_free: impl Fn(&Hand, DMat3, DVec3) -> bool,
    max: usize,
    skip: &[DMat3],
) -> Result<Vec<Goal>, String> {
    with_hand(world, ArmRole::Grasp, |hand, g| {
        let base_from_world = g.world_from_base.inverse();
        let reaches = |rotation: DMat3, p: DVec3| {
            let pose = DAffine3::from_mat3_translation(rotation, p);
            g.tcp.solve_nearest(&(base_from_world * pose), &g.q).is_ok_and(|q| forearm_behind_hand(hand, &q, &pose).is_ok())
        };
        let checks = GoalChecks { evidence, pregrasp_free, grasp_free: |rotation, pregrasp| grasp_free(hand, rotation, pregrasp), reaches };
        crate::planning::hpirc::choose_goals(center, radius, &shell, checks, max, skip)
    })
}

/// TCP poses sampled per metre along each edge when checking that G can follow a path.
const FOLLOW_SAMPLES_PER_M: f64 = 50.0;

/// Before G commits: G's joints along the whole way from the root's joints, turning in place,
/// then along each straight edge (the hand turning on the way as `rotation` says), and on into
/// the apple at the goal's rotation; each IK solution nearest the last, and the arm behind the
/// hand at every way-point and all along, no joint needing more than 90 % of its speed limit at
/// the moves' pace, and `arm_free` passing at every joint state sampled (HPIRC's images vouch for
/// the hand only; the oracle checks the whole arm).
/// Returns the joints at each way-point (the first: the root, turned).
pub(super) fn path_joints(world: &mut World, found: &Found, center: DVec3, rotation: &HandRotation, arm_free: impl Fn(&Arm, &[f64]) -> Result<(), String>) -> Result<Vec<Vec<f64>>, String> {
    let root = NodeIndex::new(found.root);
    let NodeKind::Position { joints: Some(q_root) } = world.resource::<Graph>().node(root).kind.clone() else { return Err("the root has no joints".into()) };
    with_hand(world, ArmRole::Grasp, |hand, g| {
        let followed = |samples: Vec<Vec<f64>>| -> Result<Vec<f64>, String> {
            samples.iter().try_for_each(|q| arm_free(g, q))?;
            Ok(samples.last().expect("samples").clone())
        };
        let mut q = followed(turn_at_root(hand, g, &q_root, rotation)?)?;
        let mut joints = vec![q.clone()];
        let points: Vec<DVec3> = found.waypoints.iter().map(|w| w.0).chain([center]).collect();
        for (k, pair) in points.windows(2).enumerate() {
            let n = ((pair[0].distance(pair[1]) * FOLLOW_SAMPLES_PER_M).ceil() as usize).max(1);
            // Into the apple the hand keeps the goal's rotation.
            let into_apple = k + 1 == found.waypoints.len();
            let (ra, rb) = (rotation.at(pair[0]), rotation.at(pair[1]));
            let turned = |s: f64| if into_apple { rotation.goal } else { turned(ra, rb, s) };
            let poses: Vec<DAffine3> = (1..=n).map(|i| i as f64 / n as f64).map(|s| DAffine3::from_mat3_translation(turned(s), pair[0].lerp(pair[1], s))).collect();
            let along = track(hand, &q, &poses, |qi, pose| forearm_behind_hand(hand, qi, pose)).map_err(|e| e.to_string())?;
            if !into_apple {
                within_speed(g, &q, &along, &DAffine3::from_mat3_translation(turned(0.0), pair[0]), poses.last().expect("samples"))?;
            }
            q = followed(along)?;
            // The last pair runs into the apple: its end is no way-point.
            if k + 1 < found.waypoints.len() {
                joints.push(q.clone());
            }
        }
        Ok(joints)
    })
}

/// G's joints turning its hand in place at a root (joints `q_root`) into the path's rotation
/// there: IK that follows the turn without a jump, no joint beyond its speed limit, the forearm
/// behind the hand at its end.
fn turn_at_root(hand: &Hand, g: &Arm, q_root: &[f64], rotation: &HandRotation) -> Result<Vec<Vec<f64>>, String> {
    let start = g.world_from_base * g.tcp.chain.forward(q_root);
    let end = rotation.at(start.translation);
    let (a, b) = (DQuat::from_mat3(&start.matrix3), DQuat::from_mat3(&end));
    let turn: Vec<DAffine3> = (1..=24).map(|i| DAffine3::from_rotation_translation(a.slerp(b, i as f64 / 24.0), start.translation)).collect();
    let turned = track(hand, q_root, &turn, |_, _| Ok(())).map_err(|e| e.to_string())?;
    within_speed(g, q_root, &turned, &start, turn.last().expect("samples"))?;
    forearm_behind_hand(hand, turned.last().expect("samples"), &DAffine3::from_mat3_translation(end, start.translation)).map_err(|e| e.to_string())?;
    Ok(turned)
}

/// The roots of `roots` where G can turn its hand in place into the path's rotation
/// ([`turn_at_root`]): τa grows from those only, so that a path found starts where G can take
/// it up.
pub(super) fn roots_g_can_turn_at(world: &mut World, roots: Vec<Root>, rotation: &HandRotation) -> Vec<Root> {
    let joints: Vec<Option<Vec<f64>>> = {
        let graph = world.resource::<Graph>();
        roots
            .iter()
            .map(|r| match &graph.node(NodeIndex::new(r.node)).kind {
                NodeKind::Position { joints } => joints.clone(),
                NodeKind::Apple { .. } => None,
            })
            .collect()
    };
    with_hand(world, ArmRole::Grasp, |hand, g| roots.into_iter().zip(joints).filter(|(_, q)| q.as_ref().is_some_and(|q| turn_at_root(hand, g, q, rotation).is_ok())).map(|(r, _)| r).collect())
}

/// Share of a joint's speed limit a planned move may need at its samples: between them the
/// speed can be higher (a move of orchard tree 60 planned at 3.1 rad/s needed 3.15 on the way).
const SPEED_MARGIN: f64 = 0.9;

/// A straight TCP move from `from` to `to` runs at the motion limits' pace (linear, or turning):
/// the joints `samples` along it (evenly spaced, after `from_q`) must not need more than
/// [`SPEED_MARGIN`] of their own speed limits at that pace.
fn within_speed(g: &Arm, from_q: &[f64], samples: &[Vec<f64>], from: &DAffine3, to: &DAffine3) -> Result<(), String> {
    let (distance, angle) = crate::robot::kinematics::pose_error(from, to);
    let pace = (g.limits.linear_speed / distance).min(g.limits.angular_speed / angle);
    if !pace.is_finite() {
        return Ok(());
    }
    let per_sample = pace * samples.len() as f64;
    let mut last = from_q;
    for (q, k) in samples.iter().zip(1..) {
        for (i, (a, b)) in q.iter().zip(last).enumerate() {
            let needed = (a - b).abs() * per_sample;
            if needed > SPEED_MARGIN * g.tcp.chain.velocities[i] {
                let at = from.translation.lerp(to.translation, k as f64 / samples.len() as f64);
                return Err(format!("the move would turn {} at {needed:.2} rad/s, beyond 90 % of its limit of {:.2} rad/s, at ({:.3}, {:.3}, {:.3})", g.tcp.chain.joint_names[i], g.tcp.chain.velocities[i], at.x, at.y, at.z));
            }
        }
        last = q;
    }
    Ok(())
}

/// COMMIT: the found path joins the apple to C, each edge certified by the image of S that
/// showed it free.
fn commit(world: &mut World) {
    let Some(target) = world.resource::<SearchArm>().target else { return set(world, SearchState::Watch) };
    let Some((found, joints)) = world.resource_mut::<SearchArm>().found.take() else { return set(world, SearchState::Position) };
    let goal = world.resource::<SearchArm>().search.goal.expect("a path ends at the goal");
    let rotation = HandRotation::to_goal(&goal, arm_facts(world).grasp_shell.center);
    let certificates = world.resource::<SearchArm>().certificates.clone();
    let also = world.resource::<SearchArm>().goal_frames.clone();
    join_path(world, target, &found, &joints, &rotation, |view| certificates[view].clone(), &also, "hpirc");
    world.resource_mut::<SearchArm>().found_any = true;
    finish_target(world, None);
}

/// A found path joins the apple `target` to C: the root, turned to the path's orientation, and
/// each way-point become position nodes; each edge is a certified corridor whose certificate
/// `certificate` gives by the view that certified it, the hand turning along it from its start's
/// rotation to its end's (`rotation`); the last way-point (the pre-grasp point) sees the apple,
/// with the approach certified there at the goal's rotation (and by G's frames `also`, where
/// they vouched for part of it); the apple turns red. `by` names the planner in the event log.
pub(super) fn join_path(world: &mut World, target: NodeIndex, found: &Found, joints: &[Vec<f64>], rotation: &HandRotation, certificate: impl Fn(usize) -> Certificate, also: &[u64], by: &str) {
    let root = NodeIndex::new(found.root);
    let root_joints = match &world.resource::<Graph>().node(root).kind {
        NodeKind::Position { joints: Some(q) } => q.clone(),
        _ => unreachable!("roots are C's nodes with joints"),
    };
    let root_rotation = {
        let g = arm(world, ArmRole::Grasp);
        (g.world_from_base * g.tcp.chain.forward(&root_joints)).matrix3
    };
    let mut from = (root, root_joints);
    let mut last_start = found.waypoints[0].0;
    for (k, ((p, view), q)) in found.waypoints.iter().zip(joints).enumerate() {
        // The first edge turns the hand at the root; the others turn it on the way where the
        // path's rotation differs at their ends.
        let (start, from_rotation) = if k == 0 { (*p, root_rotation) } else { (last_start, rotation.at(last_start)) };
        let to_rotation = rotation.at(*p);
        let turn_from = (from_rotation != to_rotation).then_some(from_rotation);
        let corridor = Corridor { rotation: to_rotation, turn_from, start, end: *p, start_joints: from.1.clone(), end_joints: q.clone(), certificate: certificate(*view) };
        let node = world.resource_mut::<Graph>().add_position(*p, Some(q.clone()));
        log(world, Event::Node { node: node.index(), kind: "position", position: p.to_array() });
        world.resource_mut::<Graph>().connect_positions(from.0, node, Provenance::Certified { corridor });
        log(world, Event::Edge { a: from.0.index(), b: node.index(), kind: "connectivity", provenance: format!("certified ({by})") });
        from = (node, q.clone());
        last_start = *p;
    }
    let (pregrasp, pregrasp_view) = *found.waypoints.last().expect("a path has way-points");
    let approach = Corridor { rotation: rotation.goal, turn_from: None, start: pregrasp, end: pregrasp, start_joints: from.1.clone(), end_joints: from.1.clone(), certificate: Certificate { also_grasp_frames: also.to_vec(), ..certificate(pregrasp_view) } };
    world.resource_mut::<Graph>().join_apple(from.0, target, approach);
    let with = if also.is_empty() { String::new() } else { format!(", with G's frames {also:?}") };
    log(world, Event::Edge { a: from.0.index(), b: target.index(), kind: "visibility", provenance: format!("approach certified ({by}{with})") });
}

/// The search for the target is over: joined (`failure` None, the apple red) or given up, with
/// the outcome `hpirc_failed`.
fn finish_target(world: &mut World, failure: Option<&str>) {
    let Some(target) = world.resource_mut::<SearchArm>().target.take() else { return set(world, SearchState::Watch) };
    let joined = world.resource::<SearchArm>().found_any;
    let attempt = {
        let s = world.resource::<SearchArm>();
        Attempt { node: target.index(), found: joined, views: s.search.views, looks: s.looks, goals: s.goals_taken, iterations: s.search.iterations, planning_time_ms: s.cpu_s * 1e3 }
    };
    if world.resource::<SimSettings>().strategy == Strategy::Map {
        if let Some(failure) = failure {
            let looks = attempt.looks;
            let planned = match world.resource::<Graph>().node(target).apple.as_ref().and_then(|r| r.blocked.clone()) {
                Some(NodeOutcome::Unreachable { reason } | NodeOutcome::NoCertifiedApproach { reason }) => reason,
                _ => "G never planned for it in the map".to_owned(),
            };
            let outcome = NodeOutcome::NoCertifiedApproach { reason: format!("{failure}, after {looks} looks of S into the map: {planned}") };
            world.resource_mut::<Graph>().finish_apple(target, outcome.clone());
            log(world, Event::Outcome { node: target.index(), outcome });
        }
        return set(world, SearchState::Watch);
    }
    if let Some(reason) = failure.filter(|_| !joined) {
        // A red apple keeps why G's own images gave it no approach.
        let blocked = world.resource::<Graph>().node(target).apple.as_ref().and_then(|r| r.blocked.clone());
        let reason = match blocked {
            Some(NodeOutcome::Unreachable { reason: why } | NodeOutcome::NoCertifiedApproach { reason: why }) => format!("{reason}; G's own view: {why}"),
            _ => reason.to_owned(),
        };
        let stage = world.resource::<SearchArm>().stage;
        let outcome = NodeOutcome::HpircFailed { views: attempt.views, iterations: attempt.iterations, stage, reason };
        world.resource_mut::<Graph>().finish_apple(target, outcome.clone());
        log(world, Event::Outcome { node: target.index(), outcome });
    }
    log(world, Event::Hpirc { attempt: attempt.clone() });
    world.resource_mut::<SearchArm>().attempts.push(attempt);
    set(world, SearchState::Watch);
}

/// This thread's CPU time, seconds: planning time is computation, not wall time.
pub(super) fn thread_cpu_seconds() -> f64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes one timespec through a valid pointer.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc == 0 { ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9 } else { 0.0 }
}
