//! The shared simulation types: the run's settings and options, the fixed-step clock, the
//! episode status, the run's seed, and the ordered `SimSystems` chain. A leaf: every plugin may
//! import it, and it imports none of them.

use std::sync::Arc;
use std::time::Duration;

use bevy::prelude::*;
use serde::{Deserialize, Serialize};

use crate::metrics::Outcome;
use crate::scene::LoadedScene;

/// How G gets to apples: the paper's cooperative method, G alone, an oracle baseline, or the
/// baseline a robotics user would reach for (a fused occupancy map).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Strategy {
    /// S finds hidden apples and connects them to G's graph with HPIRC (the paper).
    Hpirc,
    /// HPIRC, where τb's root (the target's approach) may also be seen free in G's kept frames:
    /// the grasp into the apple passes where each of the hand's balls is seen free in S's
    /// current image or in one of G's, taken near the tree. An option beside the paper's
    /// method, which uses S's current image alone.
    HpircGFrames,
    /// S only scans; G picks what it can see itself.
    GraspOnly,
    /// Perfect knowledge of apples and free space: an upper bound for comparison.
    Oracle,
    /// MoveIt's way: both arms' frames fused into an occupancy map, G's picks planned with RRT-Connect in it, the whole arm checked
    Map,
}

impl Strategy {
    pub const ALL: [Strategy; 5] = [Strategy::Hpirc, Strategy::HpircGFrames, Strategy::GraspOnly, Strategy::Oracle, Strategy::Map];

    /// S runs HPIRC.
    pub fn runs_hpirc(self) -> bool {
        matches!(self, Strategy::Hpirc | Strategy::HpircGFrames)
    }

    /// S goes on looking for the apples outside C after the scan: HPIRC's views, or the map's
    /// next best views.
    pub fn searches(self) -> bool {
        self.runs_hpirc() || self == Strategy::Map
    }

    pub fn name(self) -> &'static str {
        match self {
            Strategy::Hpirc => "hpirc",
            Strategy::HpircGFrames => "hpirc-g-frames",
            Strategy::GraspOnly => "grasp-only",
            Strategy::Oracle => "oracle",
            Strategy::Map => "map",
        }
    }
}

/// What a run overrides of its scene.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Replaces the scene's `simulation.seed`.
    pub seed: Option<u64>,
    /// Default `hpirc`, the paper's method.
    pub strategy: Option<Strategy>,
    /// Replaces the scene's `simulation.max_sim_time_s`.
    pub max_sim_time_s: Option<f64>,
}

/// The scene being simulated.
#[derive(Resource, Clone, Debug)]
pub struct CurrentScene(pub Arc<LoadedScene>);

/// Settings of this run, resolved from the scene and the options.
#[derive(Resource, Clone, Debug)]
pub struct SimSettings {
    pub seed: u64,
    pub strategy: Strategy,
    /// Seconds of simulated time per fixed tick.
    pub timestep_s: f64,
    pub max_sim_time_s: f64,
}

impl SimSettings {
    pub fn new(scene: &LoadedScene, options: &RunOptions) -> Self {
        let sim = &scene.spec.simulation;
        Self {
            seed: options.seed.unwrap_or(sim.seed),
            strategy: options.strategy.unwrap_or(Strategy::Hpirc),
            timestep_s: sim.timestep_s,
            max_sim_time_s: options.max_sim_time_s.unwrap_or_else(|| sim.time_limit_s(scene.geometry.apples.len())),
        }
    }

    pub fn timestep(&self) -> Duration {
        Duration::from_secs_f64(self.timestep_s)
    }
}

/// The run's one source of randomness: its seed. Subsystems take their own stream from it with
/// [`SimRng::stream`] once, at startup, and keep it in their own resource.
#[derive(Resource, Clone, Copy, Debug)]
pub struct SimRng {
    pub seed: u64,
}

impl SimRng {
    pub fn stream(&self, name: &str) -> rand_chacha::ChaCha8Rng {
        crate::rng::derive(self.seed, name)
    }
}

/// Simulated time, counted in fixed ticks. No wall clock enters the simulation.
#[derive(Resource, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SimClock {
    pub tick: u64,
}

impl SimClock {
    pub fn seconds(&self, settings: &SimSettings) -> f64 {
        self.tick as f64 * settings.timestep_s
    }
}

/// Set when the episode is over; the simulation may go on (the viewer keeps drawing it), but the
/// report is taken at `end_tick`.
#[derive(Resource, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EpisodeStatus {
    pub outcome: Option<Outcome>,
    pub end_tick: u64,
}

impl EpisodeStatus {
    /// Ends the episode, unless it already ended.
    pub fn finish(&mut self, outcome: Outcome, tick: u64) {
        if self.outcome.is_none() {
            self.outcome = Some(outcome);
            self.end_tick = tick;
        }
    }
}

/// Where an episode's wall time went, for `run --profile` and the bench's columns (reported
/// only: nothing decides on it). Ray casting and detection are summed over the arms' camera
/// frames (the viewer's previews aside); physics is Rapier's sets.
#[derive(Resource, Clone, Copy, Debug, Default)]
pub struct TimeSplit {
    pub ray_casting_s: f64,
    pub detection_s: f64,
    pub physics_s: f64,
    /// The leaves' swings (`world::foliage`) and the refits of the cameras' layer for them.
    pub leaves_s: f64,
    /// Fusing frames into the occupancy map (`--strategy map`).
    pub mapping_s: f64,
    /// When the current tick's physics began.
    pub physics_started: Option<std::time::Instant>,
}

/// The start-up spawns, in one order: the world, then the arms.
#[derive(SystemSet, Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SpawnSystems {
    World,
    Arms,
}

/// Rapier's intake of what was spawned since its last run: bevy_rapier's own start-of-tick
/// systems that create bodies, colliders and joints, after the transform propagation they read.
/// [`spawn_body`] runs it after each spawn, so that rapier numbers the parts in the order we spawn
/// them. The order in which it meets contacts follows those numbers, and so do the last bits of
/// any contact-rich motion (an apple landing on the bin's floor and wall at once). Left to its
/// first tick, it would take them all in at once, in the order Bevy's queries meet their
/// archetypes: that follows hashes of archetype ids, which differ wherever an app has other
/// types (the viewer), so the viewer's run would part from the headless one.
#[derive(bevy::ecs::schedule::ScheduleLabel, Clone, Debug, PartialEq, Eq, Hash)]
pub struct TakeInBodies;

/// Spawns a physical part and hands it to rapier at once (see [`TakeInBodies`]).
pub fn spawn_body(world: &mut World, bundle: impl Bundle) -> Entity {
    let entity = world.spawn(bundle).id();
    world.run_schedule(TakeInBodies);
    entity
}

/// One fixed tick, in order. Rapier's own sets run inside `Physics`.
#[derive(SystemSet, Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SimSystems {
    /// A person's hand's moves asked for since the last tick (the viewer's sandbox).
    Hand,
    Sense,
    Detect,
    Graph,
    Decide,
    Plan,
    /// S's own state machine (HPIRC), after G's planning in the same tick.
    Search,
    Act,
    Physics,
    /// Ground truth: contacts, missed grasps.
    Audit,
    /// Dropped apples coming to rest, in the bin or not.
    Settle,
    /// The clock counts the tick.
    Clock,
    /// Bookkeeping of the tick's states, and the state transitions asked for in it (their events
    /// carry the tick's count).
    Record,
    /// The recorder, last, so that a tick's record holds all of its events.
    Replay,
}

/// The harvest graph, shared by the state machine, the search arm, the viewer and the report.
#[derive(Resource, Debug, Default, Deref, DerefMut)]
pub struct Graph(pub crate::graph::HarvestGraph);

/// What G is doing, for the audit to file each contact under; set by the state machine.
#[derive(Resource, Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum GraspActivity {
    /// Standing still.
    #[default]
    Idle,
    /// Moving along the predetermined scan.
    Scan,
    /// From a scan node to a vantage look at an apple (the way back is a travelled edge).
    Vantage,
    /// Replaying a travelled edge.
    Travelled,
    /// Along a certified corridor.
    Certified,
    /// From a position node into the start of an approach corridor, and back.
    Reach,
    /// From the pre-grasp point into the apple, closing, and back.
    Grasp,
    /// To the bin the first time (before that way is a travelled edge), and letting go.
    Drop,
    /// Into the pose it started the run in, and carried by the platform to a row's next stop.
    Stow,
}

impl GraspActivity {
    pub fn name(self) -> &'static str {
        match self {
            GraspActivity::Idle => "idle",
            GraspActivity::Scan => "scan",
            GraspActivity::Vantage => "vantage",
            GraspActivity::Travelled => "travelled",
            GraspActivity::Certified => "certified",
            GraspActivity::Reach => "reach",
            GraspActivity::Grasp => "grasp",
            GraspActivity::Drop => "drop",
            GraspActivity::Stow => "stow",
        }
    }
}

/// One entry of the episode's event log (`pomona run --events FILE`, one JSON object a line).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LoggedEvent {
    pub tick: u64,
    #[serde(flatten)]
    pub event: Event,
}

/// What happened: enough to tell, for every apple, why it was picked or lost.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum Event {
    /// The harvest state machine changed state.
    State { from: String, to: String },
    /// An arm's camera frame and the apples detected in it (after masking the robot's own
    /// gripper and bin).
    Frame { camera: &'static str, frame: u64, detections: Vec<([f64; 3], f64)> },
    /// A node entered the graph.
    Node { node: usize, kind: &'static str, position: [f64; 3] },
    /// An edge entered the graph (or its evidence changed): `provenance` for connectivity
    /// edges; for visibility edges whether the approach is certified.
    Edge { a: usize, b: usize, kind: &'static str, provenance: String },
    /// An approach could not be certified (or was revoked).
    NoApproach { node: usize, from: usize, reason: String },
    /// An arm skipped a pose of its scan (its index in the scan): its last frame showed
    /// something in the hand's way there.
    ScanPoseSkipped { arm: &'static str, pose: usize },
    /// G started a move.
    MoveStarted { activity: GraspActivity, target: String },
    /// G's move ended other than as planned.
    MoveFailed { reason: String },
    /// A contact of an arm link began: with what kind of thing, which `part` (`branch 12`, or
    /// the other arm's link), and where (`point`, world, on the touched part's surface; none on
    /// the other arm, whose links are compound shapes).
    Contact { arm: &'static str, link: String, with: &'static str, part: String, point: Option<[f32; 3]>, activity: GraspActivity },
    /// The gripper closed: on the apple of this scene index, or on nothing.
    Grasp { node: usize, apple: Option<usize> },
    /// The gripper opened over the bin, letting go of this apple node.
    Release { node: usize },
    /// An apple came to rest in the bin (picked) or elsewhere (fallen).
    Rest { apple: usize, in_bin: bool },
    /// A person's hand in the viewer moved an apple (scene index): `take`, `carry_to` a point,
    /// `let_go` at a velocity, or `knock_off`. Logged before the tick it acts in.
    Hand { apple: usize, action: HandAction },
    /// A person's hand in the viewer pushed a branch (scene index) aside: it turned, with all
    /// that grows from it, about its base by `turn` (a unit quaternion, x y z w). Logged before
    /// the tick it acts in.
    HandBranch { branch: usize, turn: [f32; 4] },
    /// The search arm's state machine changed state.
    SearchState { from: String, to: String },
    /// HPIRC grew its trees for the apple node in one view of S (growths numbered from 0 for
    /// that apple; a view that gives up a goal G cannot follow grows the next goal too): for
    /// the attempt's `goal`-th goal (from 1; none without a goal), `found`, or why not; the
    /// nodes the growth added to both trees, and the path found.
    HpircView { node: usize, view: usize, goal: Option<usize>, iterations: usize, result: String, trees: crate::planning::hpirc::TreeGrowth },
    /// S drew poses to look at the apple node from (Algorithm 4): how many, how many would see
    /// it, how many S may take, and why the others were refused.
    HpircDraw { node: usize, drawn: usize, projecting: usize, allowed: usize, refused: std::collections::BTreeMap<PoseRefused, usize> },
    /// S looked from a candidate pose: whether its image shows the apple's near side and how
    /// many of C's position nodes, and so whether the pose is accepted.
    HpircLook { node: usize, apple_seen: bool, nodes_seen: usize, accepted: bool },
    /// HPIRC is done with an apple node.
    Hpirc { attempt: Attempt },
    /// The oracle planned for an apple node (once per pass that took it up).
    Oracle { attempt: Attempt },
    /// The map strategy planned for an apple node (once per pass that took it up).
    MapPlan { attempt: Attempt },
    /// An apple node got its outcome.
    Outcome { node: usize, outcome: crate::graph::NodeOutcome },
    /// A row's platform set off for its stop `stop` (`arrived` false) or got there, `at_m`
    /// metres along the row.
    Platform { stop: usize, at_m: f64, arrived: bool },
}

/// The episode's events, in order.
#[derive(Resource, Debug, Default)]
pub struct EventLog(pub Vec<LoggedEvent>);

impl EventLog {
    pub fn push(&mut self, tick: u64, event: Event) {
        self.0.push(LoggedEvent { tick, event });
    }
}

/// What HPIRC (or the oracle) did for one apple: the `hpirc` and `oracle` events carry it.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Attempt {
    pub node: usize,
    pub found: bool,
    /// Views grown in (poses where RRT-Connect ran) and poses looked from.
    pub views: usize,
    pub looks: usize,
    /// Goals (τb's roots) whose trees were grown, in turn.
    pub goals: usize,
    pub iterations: usize,
    /// Computation, milliseconds of this thread's CPU time (reported, never decided on).
    pub planning_time_ms: f64,
}

/// Why S may not take a candidate pose.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PoseRefused {
    /// S's IK has no solution.
    Unreachable,
    /// S's links would come near G's.
    NearGrasp,
    /// S's links would come near where G goes (its position nodes, its red apples).
    NearGraspPlaces,
    /// S's links would come near its own pedestal (from its URDF and its mount).
    NearOwnPedestal,
    /// No frame of S shows the whole move free.
    NotSeenFree,
}

/// What a hand did to an apple, as logged and replayed.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HandAction {
    Take,
    /// Carry the apple in the hand to this point.
    CarryTo([f32; 3]),
    /// Let go, moving at this velocity.
    LetGo([f32; 3]),
    KnockOff,
}
