//! HPIRC, the paper's Algorithms 1–5: heuristic positioning of the search arm S, and
//! RRT-Connect grown in S's depth images to join a blue apple to G's connected sub-graph C.
//! Pure: no Bevy. The Bevy side (`fsm::search`) moves S, takes its images and writes the result
//! into the graph.
//!
//! Free space is what S's current depth image shows free ([`check_visible`]) for G's whole hand
//! (its ball cover from the URDF, at one fixed orientation: the approach frame of the target),
//! inside G's workspace shell and the sampling volume H. The trees are kept from one view of S to
//! the next; each node remembers the view that certified the edge to its parent, so that a path
//! found across views carries, edge by edge, the image that vouched for it.

use glam::{DAffine3, DMat3, DQuat, DVec3};
use rand::Rng;
use rand::SeedableRng;

use super::approach::approach_frames;
use super::free_space::{DepthView, check_visible, segment_points};
use super::rrt::{Params, Space, Tree, grow};
use crate::scene::PREGRASP_STANDOFF_M;
use crate::robot::kinematics::Chain;
use crate::sensing::camera::Intrinsics;

/// G's Cartesian workspace, the paper's 𝒢: the shell r_min ≤ |q − shoulder| ≤ r_max around the
/// point of the first joint's axis level with the second joint.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GraspShell {
    pub center: DVec3,
    pub r_min: f64,
    pub r_max: f64,
}

/// Joint states sampled (uniformly within the limits, from a fixed seed) to find the shell.
const SHELL_SAMPLES: usize = 20_000;

impl GraspShell {
    /// The shell of the TCP positions `chain` reaches, from its URDF geometry: the least and
    /// greatest distance of the tip from the shoulder over [`SHELL_SAMPLES`] joint states.
    /// Sampled bounds lie inside the true ones, so the shell errs on the side of reach.
    pub fn of_chain(chain: &Chain, world_from_base: &DAffine3) -> Self {
        let zero = vec![0.0; chain.dof()];
        let origins = chain.joint_origins(&zero);
        let shoulder = DVec3::new(0.0, 0.0, origins.get(1).map_or(0.0, |o| o.z));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let (mut r_min, mut r_max) = (f64::INFINITY, 0.0f64);
        for _ in 0..SHELL_SAMPLES {
            let q: Vec<f64> = chain.limits.iter().map(|&(lo, hi)| rng.random_range(lo.max(-std::f64::consts::PI)..=hi.min(std::f64::consts::PI))).collect();
            let r = chain.forward(&q).translation.distance(shoulder);
            r_min = r_min.min(r);
            r_max = r_max.max(r);
        }
        Self { center: world_from_base.transform_point3(shoulder), r_min, r_max }
    }

    pub fn contains(&self, q: DVec3) -> bool {
        let r = q.distance(self.center);
        r >= self.r_min && r <= self.r_max
    }
}

/// An axis-aligned box: H, the volume RRT samples are drawn from.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Volume {
    pub min: DVec3,
    pub max: DVec3,
}

impl Volume {
    /// The box around `points`, grown by `margin` on every side.
    pub fn around(points: impl IntoIterator<Item = DVec3>, margin: f64) -> Option<Self> {
        let mut it = points.into_iter();
        let first = it.next()?;
        let (min, max) = it.fold((first, first), |(lo, hi), p| (lo.min(p), hi.max(p)));
        Some(Self { min: min - DVec3::splat(margin), max: max + DVec3::splat(margin) })
    }

    pub fn contains(&self, p: DVec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }

    /// No bound at all: for checks that are not about H.
    pub const EVERYWHERE: Volume = Volume { min: DVec3::NEG_INFINITY, max: DVec3::INFINITY };

    fn sample(&self, rng: &mut impl Rng) -> DVec3 {
        DVec3::new(rng.random_range(self.min.x..=self.max.x), rng.random_range(self.min.y..=self.max.y), rng.random_range(self.min.z..=self.max.z))
    }
}

/// A camera without its image: where it is and how it projects.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraModel {
    pub world_from_camera: DAffine3,
    pub intrinsics: Intrinsics,
    pub min_range: f64,
    pub max_range: f64,
}

/// CHECK_PROJECTION: whether `q` would be seen by `camera` were nothing in the way: in range,
/// and projecting into the image.
pub fn check_projection(q: DVec3, camera: &CameraModel) -> bool {
    let p = camera.world_from_camera.inverse().transform_point3(q);
    if !(p.z >= camera.min_range && p.z <= camera.max_range) {
        return false;
    }
    let k = &camera.intrinsics;
    let (u, v) = (k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy);
    u >= 0.0 && v >= 0.0 && u < k.width as f64 && v < k.height as f64
}

/// Clearance of a line-of-sight check, metres: the window of pixels around a point that must
/// show nothing in front of it.
pub const LINE_OF_SIGHT_CLEARANCE_M: f64 = 0.01;

/// Whether `view` shows a clear line of sight to the point `q` (nothing in front of it).
pub fn sees(view: &DepthView, q: DVec3) -> bool {
    check_visible(q, view, LINE_OF_SIGHT_CLEARANCE_M).is_ok()
}

/// Whether `view` shows the near side of an apple (centre, radius) with nothing in front of it.
pub fn sees_apple(view: &DepthView, center: DVec3, radius: f64) -> bool {
    let camera = view.camera_from_world.inverse().translation;
    let toward_camera = (camera - center).normalize_or_zero();
    sees(view, center + toward_camera * (radius + 2.0 * LINE_OF_SIGHT_CLEARANCE_M))
}

/// Whether some view of `views` shows the ball (centre, radius) free: the union of what an arm's
/// own images showed free, for the arm's own moves in a scene that does not move.
pub fn seen_free(views: &[DepthView], center: DVec3, radius: f64) -> bool {
    views.iter().any(|v| check_visible(center, v, radius).is_ok())
}

/// Balls of `radius` centred along each segment at most `spacing` apart, ends included: a
/// capsule of radius r is inside them when radius² ≥ r² + (spacing / 2)².
pub fn segment_balls(segments: &[(DVec3, DVec3)], radius: f64, spacing: f64) -> Vec<(DVec3, f64)> {
    segments.iter().flat_map(|&(a, b)| segment_points(a, b, spacing).map(move |p| (p, radius))).collect()
}

/// SAMPLE_SEARCH (Algorithm 4): `n` camera poses drawn by perturbing `current` (its position
/// by up to `reach` metres on each axis), each looking at `target` give or take `tilt` radians.
pub fn perturbed_poses(current: &DAffine3, target: DVec3, n: usize, reach: f64, tilt: f64, rng: &mut impl Rng) -> Vec<DAffine3> {
    (0..n)
        .map(|_| {
            let offset = DVec3::new(rng.random_range(-reach..=reach), rng.random_range(-reach..=reach), rng.random_range(-reach..=reach));
            let at = current.translation + offset;
            let look = (target - at).normalize_or(DVec3::X);
            let axis = look.any_orthonormal_vector();
            let axis = DQuat::from_axis_angle(look, rng.random_range(0.0..std::f64::consts::TAU)) * axis;
            let forward = DQuat::from_axis_angle(axis, rng.random_range(0.0..=tilt)) * look;
            crate::motion::scan::look_pose(at, forward)
        })
        .collect()
}

/// POSITION_SEARCH_ARM's ranking (Algorithm 3): of `poses`, those from which the target passes
/// CHECK_PROJECTION, each with the number of `nodes` that project into its image (the upper
/// bound on what it would see), best first (ties in drawing order).
pub fn rank_poses(poses: Vec<DAffine3>, target: DVec3, nodes: &[DVec3], camera: impl Fn(DAffine3) -> CameraModel) -> Vec<(DAffine3, usize)> {
    let mut ranked: Vec<(DAffine3, usize)> = poses
        .into_iter()
        .filter_map(|pose| {
            let model = camera(pose);
            check_projection(target, &model).then(|| (pose, nodes.iter().filter(|&&n| check_projection(n, &model)).count()))
        })
        .collect();
    ranked.sort_by_key(|r| std::cmp::Reverse(r.1));
    ranked
}

/// G's hand for planning: its ball cover (TCP frame: centre, radius with the margin) at a fixed
/// orientation.
#[derive(Clone, Debug)]
pub struct HandBalls {
    pub balls: Vec<(DVec3, f64)>,
}

impl HandBalls {
    fn at<'a>(&'a self, rotation: &'a DMat3, tcp: DVec3) -> impl Iterator<Item = (DVec3, f64)> + 'a {
        self.balls.iter().map(move |&(c, r)| (tcp + *rotation * c, r))
    }

    /// The farthest any ball reaches from the TCP.
    fn reach(&self) -> f64 {
        self.balls.iter().map(|(c, r)| c.length() + r).fold(0.0, f64::max)
    }
}

/// The evidence a planner's free space rests on: which balls of space are free.
pub trait BallFree {
    fn ball_free(&self, center: DVec3, radius: f64) -> bool;
}

/// HPIRC's evidence: CHECK_VISIBLE in S's depth image.
impl BallFree for DepthView<'_> {
    fn ball_free(&self, center: DVec3, radius: f64) -> bool {
        check_visible(center, self, radius).is_ok()
    }
}

/// How G's hand is turned at each point of a path to a goal: the wrist turns on the way. Within
/// [`HOLD_M`] of the pre-grasp point the hand is at the goal's rotation; from there out, over
/// [`BLEND_M`], it tilts (smoothly) to `far`: the goal's rotation turned the least way that
/// points its axis out from G's shoulder, as an arm reaching out holds its hand. An approach
/// from below or from the side is so taken up near the apple, not all the way from C. Along an
/// edge the hand turns between its ends' rotations as a straight TCP move does (slerp).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandRotation {
    pub goal: DMat3,
    pub pregrasp: DVec3,
    pub far: DMat3,
}

/// How far beyond the pre-grasp point the hand keeps the goal's rotation, metres.
pub const HOLD_M: f64 = 0.05;
/// Over how much more it tilts to the reaching-out rotation, metres.
pub const BLEND_M: f64 = 0.25;

impl HandRotation {
    /// One rotation everywhere.
    pub fn fixed(rotation: DMat3) -> Self {
        Self { goal: rotation, pregrasp: DVec3::ZERO, far: rotation }
    }

    /// For the way to `goal` of an arm whose shoulder is at `shoulder`.
    pub fn to_goal(goal: &Goal, shoulder: DVec3) -> Self {
        let out = (goal.pregrasp - shoulder).normalize_or(goal.rotation.z_axis);
        let tilt = DQuat::from_rotation_arc(goal.rotation.z_axis, out);
        Self { goal: goal.rotation, pregrasp: goal.pregrasp, far: DMat3::from_quat(tilt) * goal.rotation }
    }

    /// The hand's rotation with the TCP at `p`.
    pub fn at(&self, p: DVec3) -> DMat3 {
        let w = ((p.distance(self.pregrasp) - HOLD_M) / BLEND_M).clamp(0.0, 1.0);
        if w == 0.0 || self.far == self.goal {
            return self.goal;
        }
        let w = w * w * (3.0 - 2.0 * w);
        DMat3::from_quat(DQuat::from_mat3(&self.goal).slerp(DQuat::from_mat3(&self.far), w))
    }

}

/// The hand's rotation a fraction `s` of the way from rotation `ra` to `rb`, as a straight TCP
/// move turns it (slerp), each end exactly. For moves whose ends' rotations are known already.
pub fn turned(ra: DMat3, rb: DMat3, s: f64) -> DMat3 {
    if ra == rb || s <= 0.0 {
        return ra;
    }
    if s >= 1.0 {
        return rb;
    }
    DMat3::from_quat(DQuat::from_mat3(&ra).slerp(DQuat::from_mat3(&rb), s))
}

/// RRT-Connect's space for G's hand: TCP positions of G with its hand turned as `rotation`
/// gives, free where every ball of the hand is free in `view` and the position lies in G's
/// shell and in H.
pub struct TcpSpace<'a, F> {
    pub view: F,
    pub shell: GraspShell,
    pub volume: Volume,
    pub hand: &'a HandBalls,
    pub rotation: HandRotation,
    /// Largest spacing of the states tested along a motion, metres.
    pub step: f64,
}

/// RANDOM_CONFIG's tries at a sample in 𝒢 that S sees free before it hands back the last one
/// (which the tree then rejects).
const RANDOM_CONFIG_TRIES: usize = 50;

/// S's image as RRT-Connect's space: the paper's HPIRC.
pub type InImage<'a> = TcpSpace<'a, DepthView<'a>>;

impl<F: BallFree> TcpSpace<'_, F> {
    /// CHECK_VISIBLE of a TCP position (in S's image; or the evidence `F` stands for), for the
    /// whole hand, with membership of 𝒢 and H.
    pub fn free(&self, p: DVec3) -> bool {
        self.shell.contains(p) && self.volume.contains(p) && self.hand_free(p)
    }

    /// The hand's balls at `p` free, wherever `p` is.
    pub fn hand_free(&self, p: DVec3) -> bool {
        self.hand_free_at(&self.rotation.at(p), p)
    }

    fn hand_free_at(&self, rotation: &DMat3, p: DVec3) -> bool {
        self.hand.at(rotation, p).all(|(c, r)| self.view.ball_free(c, r))
    }

    /// The hand's balls free at every state of the straight move from `a` to `b`
    /// ([`TcpSpace::motion_states`]), wherever they are.
    pub fn hand_free_along(&self, a: DVec3, b: DVec3) -> bool {
        self.motion_states(a, b).all(|(p, r)| self.hand_free_at(&r, p))
    }

    /// The states tested along the straight move from `a` to `b`, as (TCP, rotation): spaced so
    /// that no ball of the hand moves more than `step` from one to the next, with the hand
    /// turning between the ends' rotations ([`turned`]).
    pub fn motion_states(&self, a: DVec3, b: DVec3) -> impl Iterator<Item = (DVec3, DMat3)> + '_ {
        let (ra, rb) = (self.rotation.at(a), self.rotation.at(b));
        let angle = DQuat::from_mat3(&ra).angle_between(DQuat::from_mat3(&rb));
        let n = ((a.distance(b) + angle * self.hand.reach()) / self.step).ceil().max(1.0) as usize;
        (0..=n).map(move |i| {
            let s = i as f64 / n as f64;
            (a.lerp(b, s), turned(ra, rb, s))
        })
    }

    /// Whether G's hand can turn in place at `p` from `from` to this space's rotation there: the
    /// balls are checked at orientations spaced so that none moves more than `step` between them.
    pub fn turn_free(&self, p: DVec3, from: DMat3) -> bool {
        let (a, b) = (DQuat::from_mat3(&from), DQuat::from_mat3(&self.rotation.at(p)));
        let n = ((a.angle_between(b) * self.hand.reach() / self.step).ceil() as usize).max(1);
        self.shell.contains(p)
            && (0..=n).all(|i| {
                let r = DMat3::from_quat(a.slerp(b, i as f64 / n as f64));
                self.hand.at(&r, p).all(|(c, radius)| self.view.ball_free(c, radius))
            })
    }
}

impl<F: BallFree> Space<3> for TcpSpace<'_, F> {
    type State = DVec3;

    fn point(&self, s: &DVec3) -> [f64; 3] {
        s.to_array()
    }

    /// RANDOM_CONFIG (Algorithm 5): uniform in H, kept only if in 𝒢 and CHECK_VISIBLE.
    fn sample(&self, rng: &mut impl Rng) -> DVec3 {
        let mut q = self.volume.sample(rng);
        for _ in 1..RANDOM_CONFIG_TRIES {
            if self.free(q) {
                break;
            }
            q = self.volume.sample(rng);
        }
        q
    }

    fn distance(&self, a: &DVec3, b: &DVec3) -> f64 {
        a.distance(*b)
    }

    fn steer(&self, from: &DVec3, to: &DVec3, epsilon: f64) -> DVec3 {
        let d = from.distance(*to);
        if d <= epsilon { *to } else { *from + (*to - *from) * (epsilon / d) }
    }

    fn state_free(&self, s: &DVec3) -> bool {
        self.free(*s)
    }

    fn motion_free(&self, a: &DVec3, b: &DVec3) -> bool {
        self.motion_states(*a, *b).all(|(p, r)| self.shell.contains(p) && self.volume.contains(p) && self.hand_free_at(&r, p))
    }
}

/// Where G's hand ends up: the pre-grasp point, τb's root, with the hand at `rotation`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Goal {
    pub rotation: DMat3,
    pub pregrasp: DVec3,
}

/// What a goal must pass, each at the hand's rotation for the approach: the pre-grasp point
/// free for the whole hand, the grasp from it into the apple free, and G reaching both.
pub struct GoalChecks<P, Q, R> {
    /// What "free" rests on, for the failure counts: `seen free`, say.
    pub evidence: &'static str,
    pub pregrasp_free: P,
    /// Given the rotation and the pre-grasp point.
    pub grasp_free: Q,
    pub reaches: R,
}

/// τb's roots in turn: the first `max` approaches to the apple at `center` (`radius`) of
/// [`approach_frames`] round the line from G's shoulder (`shell.center`), in their rank, that
/// pass every check, one per direction (its first roll that passes), leaving out those turned
/// within [`SAME_GOAL_RAD`] of one of `skip` (goals given up before). Returns them, or (none passing) how many approaches failed on which check.
pub fn choose_goals<P, Q, R>(center: DVec3, radius: f64, shell: &GraspShell, checks: GoalChecks<P, Q, R>, max: usize, skip: &[DMat3]) -> Result<Vec<Goal>, String>
where
    P: Fn(DMat3, DVec3) -> bool,
    Q: Fn(DMat3, DVec3) -> bool,
    R: Fn(DMat3, DVec3) -> bool,
{
    let mut failed = std::collections::BTreeMap::new();
    let mut goals: Vec<Goal> = Vec::new();
    for frame in approach_frames(center - shell.center) {
        if goals.len() >= max {
            break;
        }
        let (rotation, pregrasp) = (frame.rotation, center - frame.direction * (radius + PREGRASP_STANDOFF_M));
        // One goal per direction: another roll of a direction taken up moves the arm the same way.
        if skip.iter().any(|s| same_goal(s, &rotation)) || goals.iter().any(|g| g.rotation.z_axis == frame.direction) {
            continue;
        }
        let why = if !(checks.pregrasp_free)(rotation, pregrasp) {
            format!("pre-grasp point not {}", checks.evidence)
        } else if !(checks.grasp_free)(rotation, pregrasp) {
            format!("grasp not {}", checks.evidence)
        } else if !((checks.reaches)(rotation, pregrasp) && (checks.reaches)(rotation, center)) {
            "G cannot reach it with the forearm behind the hand".to_owned()
        } else {
            goals.push(Goal { rotation, pregrasp });
            continue;
        };
        *failed.entry(why).or_insert(0) += 1;
    }
    if goals.is_empty() {
        let counts: Vec<String> = failed.iter().map(|(why, n)| format!("{why} ×{n}")).collect();
        return Err(counts.join(", "));
    }
    Ok(goals)
}

/// Goals turned less than this apart are one goal: an apple's approaches lie about 20° apart,
/// and the same approach from another view of the apple (its centre a centimetre or two off)
/// turns a degree or two.
pub const SAME_GOAL_RAD: f64 = 0.1;

/// Whether two hand rotations are the same goal's ([`SAME_GOAL_RAD`]).
pub fn same_goal(a: &DMat3, b: &DMat3) -> bool {
    DQuat::from_mat3(a).angle_between(DQuat::from_mat3(b)) < SAME_GOAL_RAD
}

/// A root of τa: a node of C (its id in the caller's graph), where G's TCP is and how it is
/// turned there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Root {
    pub node: usize,
    pub position: DVec3,
    pub rotation: DMat3,
}

/// A path found: from a root of C to the goal, each way-point with the view that certified the
/// edge into it (the root: the view that certified turning the hand there).
#[derive(Clone, Debug, PartialEq)]
pub struct Found {
    pub root: usize,
    pub waypoints: Vec<(DVec3, usize)>,
    /// Iterations in the view that joined the trees.
    pub iterations: usize,
}

/// A tree node as recorded and drawn: its position, rounded to 0.1 mm (it is for looking at;
/// the planner keeps its own), and its parent's index (none for a root).
pub type DrawnNode = ([f64; 3], Option<usize>);

/// The nodes one view appended to a tree: the index of the first, then the nodes in order.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GrownNodes {
    pub from: usize,
    pub nodes: Vec<DrawnNode>,
}

/// What one view added to S's trees (the `hpirc_view` event carries it): τa's and τb's new
/// nodes, and the path if the view found one.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TreeGrowth {
    pub start: GrownNodes,
    pub goal: GrownNodes,
    pub path: Vec<[f64; 3]>,
}

/// One apple's trees as its views grew them, rebuilt from [`TreeGrowth`]s: what the viewer, a
/// replay and an export draw (Figs. 10–11).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TreesView {
    pub start: Vec<DrawnNode>,
    pub goal: Vec<DrawnNode>,
    pub path: Vec<[f64; 3]>,
}

impl TreesView {
    pub fn grow(&mut self, growth: &TreeGrowth) {
        for (tree, grown) in [(&mut self.start, &growth.start), (&mut self.goal, &growth.goal)] {
            tree.truncate(grown.from);
            tree.extend_from_slice(&grown.nodes);
        }
        self.path.clone_from(&growth.path);
    }

    /// A tree's edges, child to parent.
    pub fn edges(tree: &[DrawnNode]) -> impl Iterator<Item = ([f64; 3], [f64; 3])> + '_ {
        tree.iter().filter_map(|(p, parent)| parent.and_then(|i| tree.get(i)).map(|q| (*p, q.0)))
    }
}

/// The trees of the apple node they were last grown for, kept (for drawing) until another
/// apple's are grown: the live viewer's, a replay's and an export's, from the same records.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LatestTrees(pub Option<(usize, TreesView)>);

impl LatestTrees {
    /// Takes in one view's growth for apple `node`: on its trees, or on fresh ones for another.
    pub fn grow(&mut self, node: usize, growth: &TreeGrowth) {
        let trees = match &mut self.0 {
            Some((n, trees)) if *n == node => trees,
            other => &mut other.insert((node, TreesView::default())).1,
        };
        trees.grow(growth);
    }

    pub fn view(&self) -> Option<&TreesView> {
        self.0.as_ref().map(|(_, t)| t)
    }
}

/// One blue apple's search: the goal, both trees across views, and the budget spent.
#[derive(Default)]
pub struct Search {
    pub goal: Option<Goal>,
    /// τa, rooted at C's nodes, and for each node the view that certified it.
    pub start: Option<(Tree<DVec3, 3>, Vec<usize>)>,
    /// Root nodes added to τa, by the caller's node id (each root once), and their tree index.
    roots: Vec<(usize, usize)>,
    /// τb, rooted at the pre-grasp point.
    pub goal_tree: Option<(Tree<DVec3, 3>, Vec<usize>)>,
    /// Views grown in so far.
    pub views: usize,
    /// RRT-Connect iterations spent so far, all views together.
    pub iterations: usize,
}

/// Why a view gave no path.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum NoPath {
    /// No approach to the apple is free in any view yet: τb has no root.
    NoGoal,
    /// No node of C is free in any view yet: τa has no root.
    NoRoot,
    /// The trees did not meet within the view's iterations.
    BudgetExhausted,
}

impl Search {
    /// Gives up the goal and both trees (τa's states were checked with the hand turned for this
    /// goal): the next goal grows new ones. The views and iterations spent are kept.
    pub fn drop_goal(&mut self) {
        self.goal = None;
        self.goal_tree = None;
        self.start = None;
        self.roots.clear();
    }

    /// Nodes in τa and τb so far.
    pub fn sizes(&self) -> (usize, usize) {
        let len = |t: &Option<(Tree<DVec3, 3>, Vec<usize>)>| t.as_ref().map_or(0, |(t, _)| t.len());
        (len(&self.start), len(&self.goal_tree))
    }

    /// What the trees grew since they had `before` nodes (from [`Search::sizes`]), with the path
    /// `found`.
    pub fn growth(&self, before: (usize, usize), found: Option<&Found>) -> TreeGrowth {
        let round = |p: DVec3| (p * 1e4).round().to_array().map(|c| c / 1e4);
        let grown = |t: &Option<(Tree<DVec3, 3>, Vec<usize>)>, from: usize| GrownNodes {
            from,
            nodes: t.as_ref().map_or_else(Vec::new, |(t, _)| (from..t.len()).map(|i| (round(t.states()[i]), t.parents()[i])).collect()),
        };
        TreeGrowth {
            start: grown(&self.start, before.0),
            goal: grown(&self.goal_tree, before.1),
            path: found.map_or_else(Vec::new, |f| f.waypoints.iter().map(|w| round(w.0)).collect()),
        }
    }

    /// Grows the search in one more view, `space` (whose rotation is the goal's, once there is
    /// one): τb's root if it has none yet and `goal` is free here, C's nodes that are free
    /// here as new roots of τa, then at most `params.max_iterations` iterations.
    pub fn grow_in<F: BallFree>(&mut self, space: &TcpSpace<F>, goal: Option<Goal>, roots: &[Root], params: Params, rng: &mut impl Rng) -> Result<Found, NoPath> {
        let view = self.views;
        self.views += 1;
        if self.goal.is_none()
            && let Some(g) = goal
            && space.free(g.pregrasp)
        {
            self.goal = Some(g);
            self.goal_tree = Some((Tree::new(space, g.pregrasp), vec![view]));
        }
        let Some(_) = self.goal else { return Err(NoPath::NoGoal) };
        for root in roots {
            if self.roots.iter().any(|(n, _)| *n == root.node) || !space.free(root.position) || !space.turn_free(root.position, root.rotation) {
                continue;
            }
            let index = match &mut self.start {
                Some((tree, views)) => {
                    views.push(view);
                    tree.add_root(space, root.position)
                }
                None => {
                    self.start = Some((Tree::new(space, root.position), vec![view]));
                    0
                }
            };
            self.roots.push((root.node, index));
        }
        let (Some((a, a_views)), Some((b, b_views))) = (self.start.as_mut(), self.goal_tree.as_mut()) else { return Err(NoPath::NoRoot) };
        let met = grow(space, a, b, params, rng);
        a_views.resize(a.len(), view);
        b_views.resize(b.len(), view);
        self.iterations += met.map_or(params.max_iterations, |m| m.iterations);
        let met = met.ok_or(NoPath::BudgetExhausted)?;
        let (from_a, from_b) = met.nodes(a, b);
        let root_index = from_a[0];
        let root = self.roots.iter().find(|(_, i)| *i == root_index).map(|(n, _)| *n).expect("τa's roots are C's nodes");
        // τa's edges are certified by their child's view; τb's by theirs, the child being the
        // node before on the way to τb's root.
        let mut waypoints: Vec<(DVec3, usize)> = from_a.iter().map(|&i| (a.states()[i], a_views[i])).collect();
        let mut child = met.goal_node;
        for &j in &from_b {
            waypoints.push((b.states()[j], b_views[child]));
            child = j;
        }
        Ok(Found { root, waypoints, iterations: met.iterations })
    }
}

/// One view's single-view problem, solved afresh (for `pomona hpirc replan`): τa rooted at each
/// of `starts` that is free in `space`, τb at `goal`, at most `params.max_iterations` iterations.
/// Returns the path and the iterations it took.
pub fn solve_view(space: &InImage, starts: &[DVec3], goal: DVec3, params: Params, rng: &mut impl Rng) -> Option<(Vec<DVec3>, usize)> {
    if !space.free(goal) {
        return None;
    }
    let mut free = starts.iter().copied().filter(|&s| space.free(s));
    let mut a = Tree::new(space, free.next()?);
    for s in free {
        a.add_root(space, s);
    }
    let mut b = Tree::new(space, goal);
    let met = grow(space, &mut a, &mut b, params, rng)?;
    Some((met.path(&a, &b), met.iterations))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planning::free_space::DepthView;
    use rand_chacha::ChaCha8Rng;

    const W: u32 = 160;
    const H: u32 = 120;

    fn intrinsics() -> Intrinsics {
        Intrinsics::from_fov(W, H, 87.0, 70.0)
    }

    /// A camera at the origin looking along +Z (world = optical frame).
    fn view(depth: &[f32]) -> DepthView<'_> {
        DepthView::plain(depth, intrinsics(), DAffine3::IDENTITY, 0.1, 10.0)
    }

    fn hand() -> HandBalls {
        HandBalls { balls: vec![(DVec3::ZERO, 0.03), (DVec3::new(0.0, 0.0, -0.05), 0.03)] }
    }

    fn shell() -> GraspShell {
        GraspShell { center: DVec3::new(0.0, 0.0, 1.0), r_min: 0.0, r_max: 10.0 }
    }

    /// A wall at 2 m with a post at `post` metres across columns `cols`.
    fn wall_with_post(cols: std::ops::Range<u32>, post: f32) -> Vec<f32> {
        let mut depth = vec![2.0f32; (W * H) as usize];
        for v in 0..H {
            for u in cols.clone() {
                depth[(v * W + u) as usize] = post;
            }
        }
        depth
    }

    #[test]
    fn the_wrist_keeps_the_goals_rotation_near_it_and_reaches_out_far_from_it() {
        let shoulder = DVec3::new(0.0, 0.0, 0.7);
        // An approach from below: the hand's axis straight up.
        let goal = Goal { rotation: DMat3::IDENTITY, pregrasp: DVec3::new(0.1, 0.6, 0.9) };
        let turning = HandRotation::to_goal(&goal, shoulder);
        assert_eq!(turning.at(goal.pregrasp), goal.rotation);
        assert_eq!(turning.at(goal.pregrasp + DVec3::new(0.0, -0.03, -0.03)), goal.rotation, "within the hold");
        let far = goal.pregrasp + DVec3::new(0.0, -0.4, 0.0);
        let out = (goal.pregrasp - shoulder).normalize();
        assert!((turning.at(far).z_axis - out).length() < 1e-9, "far out the axis points away from the shoulder");
        // The least turn: the hand's x axis, across both, is not spun.
        assert!((turning.at(far).x_axis - goal.rotation.x_axis).length() < 0.2);
        // Smooth: 1 mm of travel turns the hand by at most 0.01 rad.
        let mut last = turning.at(goal.pregrasp);
        for i in 1..=400 {
            let r = turning.at(goal.pregrasp.lerp(far, i as f64 / 400.0));
            assert!(DQuat::from_mat3(&r).angle_between(DQuat::from_mat3(&last)) < 0.01, "step {i}");
            last = r;
        }
        // Along a move the hand turns between the ends' rotations; a fixed rotation never turns.
        assert_eq!(turned(turning.at(far), turning.at(goal.pregrasp), 0.0), turning.at(far));
        assert!(DQuat::from_mat3(&turned(turning.at(far), turning.at(goal.pregrasp), 1.0)).angle_between(DQuat::from_mat3(&goal.rotation)) < 1e-9);
        let fixed = HandRotation::fixed(goal.rotation);
        assert_eq!(fixed.at(far), goal.rotation);
        assert_eq!(turned(fixed.at(far), fixed.at(goal.pregrasp), 0.5), goal.rotation);
    }

    #[test]
    fn a_turning_hand_is_checked_as_it_stands_at_every_state_along_a_move() {
        let depth = vec![2.0f32; (W * H) as usize];
        let hand = hand();
        let volume = Volume { min: DVec3::splat(-1.0), max: DVec3::splat(2.0) };
        let goal = Goal { rotation: DMat3::IDENTITY, pregrasp: DVec3::new(0.0, 0.0, 1.0) };
        let turning = HandRotation::to_goal(&goal, DVec3::new(-1.0, 0.0, 1.0));
        let space = InImage { view: view(&depth), shell: shell(), volume, hand: &hand, rotation: turning, step: 0.01 };
        let (a, b) = (DVec3::new(0.0, 0.0, 1.4), goal.pregrasp);
        let states: Vec<(DVec3, DMat3)> = space.motion_states(a, b).collect();
        assert_eq!(states.first().unwrap().1, turning.at(a));
        assert_eq!(states.last().unwrap().1, turning.at(b));
        // No ball of the hand moves more than the step from one state to the next.
        for w in states.windows(2) {
            for &(c, _) in &hand.balls {
                let moved = (w[0].0 + w[0].1 * c).distance(w[1].0 + w[1].1 * c);
                assert!(moved <= 0.01 + 1e-9, "{moved}");
            }
        }
    }

    #[test]
    fn the_shell_of_a_ur5_holds_its_reach() {
        let assets = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
        let model = crate::robot::model::RobotModel::load(&assets.join("urdf/ur5_gripper.urdf"), &assets).unwrap();
        let chain = Chain::new(&model, "tcp").unwrap();
        let shell = GraspShell::of_chain(&chain, &DAffine3::IDENTITY);
        // The published reach is 0.85 m to the flange; the gripper adds 0.15 m beyond it.
        assert!(shell.r_max > 0.85 && shell.r_max < 1.1, "{shell:?}");
        assert!(shell.r_min < 0.2, "{shell:?}");
        assert!((shell.center.z - 0.089159).abs() < 1e-6);
        assert!(shell.contains(DVec3::new(0.5, 0.2, 0.3)) && !shell.contains(DVec3::new(1.2, 0.0, 0.0)));
    }

    #[test]
    fn projection_ignores_depth_and_visibility_does_not() {
        let depth = wall_with_post(70..90, 1.0);
        let v = view(&depth);
        let camera = CameraModel { world_from_camera: DAffine3::IDENTITY, intrinsics: intrinsics(), min_range: 0.1, max_range: 10.0 };
        // Behind the post: projects, is not seen. Beside it: both. Behind the camera: neither.
        let behind_post = DVec3::new(0.0, 0.0, 1.5);
        assert!(check_projection(behind_post, &camera) && !sees(&v, behind_post));
        let beside = DVec3::new(-0.6, 0.0, 1.5);
        assert!(check_projection(beside, &camera) && sees(&v, beside));
        assert!(!check_projection(DVec3::new(0.0, 0.0, -1.0), &camera));
    }

    #[test]
    fn poses_are_ranked_by_the_nodes_they_would_see() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let current = crate::motion::scan::look_pose(DVec3::ZERO, DVec3::Z);
        let target = DVec3::new(0.0, 0.0, 1.0);
        let poses = perturbed_poses(&current, target, 40, 0.3, 0.3, &mut rng);
        let nodes = [DVec3::new(0.8, 0.0, 1.0), DVec3::new(0.9, 0.1, 1.0), DVec3::new(-0.8, 0.0, 1.0)];
        let camera = |pose| CameraModel { world_from_camera: pose, intrinsics: intrinsics(), min_range: 0.1, max_range: 10.0 };
        let ranked = rank_poses(poses, target, &nodes, camera);
        assert!(!ranked.is_empty());
        assert!(ranked.windows(2).all(|w| w[0].1 >= w[1].1));
        for (pose, count) in &ranked {
            assert!(check_projection(target, &camera(*pose)));
            assert_eq!(*count, nodes.iter().filter(|&&n| check_projection(n, &camera(*pose))).count());
        }
    }

    #[test]
    fn a_search_goes_around_a_post_and_every_edge_is_free_in_its_view() {
        let depth = wall_with_post(70..90, 1.0);
        let v = view(&depth);
        let hand = hand();
        let volume = Volume { min: DVec3::new(-0.8, -0.5, 0.5), max: DVec3::new(0.8, 0.5, 1.9) };
        let space = InImage { view: v, shell: shell(), volume, hand: &hand, rotation: HandRotation::fixed(DMat3::IDENTITY), step: 0.01 };
        // From left of the post to right of it, 1.5 m out: the straight line passes behind the
        // post, where the image shows nothing; the way is in front of it.
        let roots = [Root { node: 7, position: DVec3::new(-0.5, 0.0, 1.5), rotation: DMat3::IDENTITY }];
        let goal = Goal { rotation: DMat3::IDENTITY, pregrasp: DVec3::new(0.5, 0.0, 1.5) };
        assert!(space.free(roots[0].position) && space.free(goal.pregrasp));
        assert!(!space.motion_free(&roots[0].position, &goal.pregrasp));
        let mut search = Search::default();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let found = search.grow_in(&space, Some(goal), &roots, Params { epsilon: 0.05, max_iterations: 2000 }, &mut rng).unwrap();
        assert_eq!(found.root, 7);
        assert_eq!(found.waypoints.first().unwrap().0, roots[0].position);
        assert_eq!(found.waypoints.last().unwrap().0, goal.pregrasp);
        for pair in found.waypoints.windows(2) {
            assert!(space.motion_free(&pair[0].0, &pair[1].0));
            assert_eq!(pair[1].1, 0);
        }
    }

    #[test]
    fn a_single_view_problem_is_solved_from_whichever_start_is_free() {
        let depth = wall_with_post(70..90, 1.0);
        let hand = hand();
        let volume = Volume { min: DVec3::new(-0.8, -0.5, 0.5), max: DVec3::new(0.8, 0.5, 1.9) };
        let space = InImage { view: view(&depth), shell: shell(), volume, hand: &hand, rotation: HandRotation::fixed(DMat3::IDENTITY), step: 0.01 };
        // The first start lies behind the post, where the image shows nothing.
        let starts = [DVec3::new(0.0, 0.0, 1.5), DVec3::new(-0.5, 0.0, 1.5)];
        assert!(!space.free(starts[0]));
        let goal = DVec3::new(0.5, 0.0, 1.5);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let (path, _) = solve_view(&space, &starts, goal, Params { epsilon: 0.05, max_iterations: 2000 }, &mut rng).unwrap();
        assert_eq!(path[0], starts[1]);
        assert_eq!(*path.last().unwrap(), goal);
        assert!(path.windows(2).all(|w| space.motion_free(&w[0], &w[1])));
        // Nothing free to start from, or a goal behind the post: no path.
        assert!(solve_view(&space, &starts[..1], goal, Params { epsilon: 0.05, max_iterations: 200 }, &mut rng).is_none());
        assert!(solve_view(&space, &starts, starts[0], Params { epsilon: 0.05, max_iterations: 200 }, &mut rng).is_none());
    }

    #[test]
    fn trees_grow_on_in_a_new_view_and_edges_keep_the_view_that_certified_them() {
        // View 0 has a near post over the middle that seals the volume; view 1 is open.
        let blocked = wall_with_post(70..90, 0.5);
        let open = vec![2.0f32; (W * H) as usize];
        let hand = hand();
        let volume = Volume { min: DVec3::new(-0.8, -0.5, 0.5), max: DVec3::new(0.8, 0.5, 1.0) };
        let roots = [Root { node: 3, position: DVec3::new(-0.4, 0.0, 0.8), rotation: DMat3::IDENTITY }];
        let goal = Goal { rotation: DMat3::IDENTITY, pregrasp: DVec3::new(0.4, 0.0, 0.8) };
        let mut search = Search::default();
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let params = Params { epsilon: 0.05, max_iterations: 200 };
        let first = InImage { view: view(&blocked), shell: shell(), volume, hand: &hand, rotation: HandRotation::fixed(DMat3::IDENTITY), step: 0.01 };
        let mut drawn = TreesView::default();
        let before = search.sizes();
        assert_eq!(search.grow_in(&first, Some(goal), &roots, params, &mut rng), Err(NoPath::BudgetExhausted));
        drawn.grow(&search.growth(before, None));
        let grown = search.start.as_ref().unwrap().0.len();
        assert!(grown > 1, "τa grew in the first view");
        let second = InImage { view: view(&open), ..first };
        let before = search.sizes();
        let found = search.grow_in(&second, Some(goal), &roots, params, &mut rng).unwrap();
        let growth = search.growth(before, Some(&found));
        assert_eq!(growth.start.from, grown, "the second view's record holds only its own nodes");
        drawn.grow(&growth);
        assert_eq!(search.views, 2);
        for pair in found.waypoints.windows(2) {
            let certifier = if pair[1].1 == 0 { &first } else { &second };
            assert!(certifier.motion_free(&pair[0].0, &pair[1].0), "{pair:?} not free in its view");
        }
        // The views' records rebuild both trees, to 0.1 mm, and the path.
        for ((tree, _), view) in [(search.start.as_ref().unwrap(), &drawn.start), (search.goal_tree.as_ref().unwrap(), &drawn.goal)] {
            assert_eq!(tree.len(), view.len());
            for (i, (p, parent)) in view.iter().enumerate() {
                assert!(tree.states()[i].distance(DVec3::from(*p)) <= 1e-4 && tree.parents()[i] == *parent, "node {i}");
            }
        }
        assert_eq!(TreesView::edges(&drawn.start).count(), tree_edges(&search.start));
        assert_eq!(drawn.path.len(), found.waypoints.len());
    }

    fn tree_edges(tree: &Option<(Tree<DVec3, 3>, Vec<usize>)>) -> usize {
        tree.as_ref().unwrap().0.parents().iter().filter(|p| p.is_some()).count()
    }
}
