//! The simulation core shared by headless runs and the viewer: settings, the fixed-step clock, the
//! ordered `SimSystems` chain, and the headless App and episode runner.

use std::sync::Arc;
use std::time::{Duration, Instant};

use bevy::prelude::*;
use bevy::state::app::StatesPlugin;
use bevy::time::TimeUpdateStrategy;
use bevy_rapier3d::prelude::*;
use bevy_rapier3d::rapier::dynamics::IntegrationParameters;
use serde::{Deserialize, Serialize};

use crate::graph::{AppleNode, NodeKind};
use crate::metrics::{AppleOutcome, Outcome, RunReport};
use crate::scene::ArmRole;
use crate::scene::layout::PartKind;
use crate::scene::LoadedScene;

/// How G gets to apples: the paper's cooperative method, G alone, or an oracle baseline.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Strategy {
    /// S finds hidden apples and connects them to G's graph with HPIRC (the paper).
    Hpirc,
    /// S only scans; G picks what it can see itself.
    GraspOnly,
    /// Perfect knowledge of apples and free space: an upper bound for comparison.
    Oracle,
}

impl Strategy {
    pub fn name(self) -> &'static str {
        match self {
            Strategy::Hpirc => "hpirc",
            Strategy::GraspOnly => "grasp-only",
            Strategy::Oracle => "oracle",
        }
    }
}

/// What a run overrides of its scene.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Replaces the scene's `simulation.seed`.
    pub seed: Option<u64>,
    /// Default `hpirc`.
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
            max_sim_time_s: options.max_sim_time_s.unwrap_or(sim.max_sim_time_s),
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

/// One fixed tick, in order. Rapier's own sets run inside `Physics`.
#[derive(SystemSet, Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SimSystems {
    Sense,
    Detect,
    Graph,
    Decide,
    Plan,
    Act,
    Physics,
    Audit,
    Record,
}

/// The headless simulation core. The viewer adds drawing and input on top; both run these systems.
pub struct SimPlugin {
    pub scene: Arc<LoadedScene>,
    pub options: RunOptions,
}

impl Plugin for SimPlugin {
    fn build(&self, app: &mut App) {
        let settings = SimSettings::new(&self.scene, &self.options);
        let gravity = self.scene.spec.simulation.gravity as f32;
        app.insert_resource(Time::<Fixed>::from_duration(settings.timestep()))
            .insert_resource(TimestepMode::Fixed { dt: settings.timestep_s as f32, substeps: 1 })
            .add_plugins(
                RapierPhysicsPlugin::<NoUserData>::default()
                    .with_custom_initialization(RapierContextInitialization::InitializeDefaultRapierContext {
                        integration_parameters: IntegrationParameters::default(),
                        rapier_configuration: RapierConfiguration {
                            gravity: Vec3::new(0.0, 0.0, -gravity),
                            ..RapierConfiguration::new(1.0)
                        },
                    })
                    .in_fixed_schedule(),
            )
            .insert_resource(SimRng { seed: settings.seed })
            .insert_resource(settings)
            .insert_resource(CurrentScene(self.scene.clone()))
            .init_resource::<SimClock>()
            .init_resource::<EpisodeStatus>()
            .configure_sets(
                FixedUpdate,
                (PhysicsSet::SyncBackend, PhysicsSet::StepSimulation, PhysicsSet::Writeback).in_set(SimSystems::Physics),
            )
            .configure_sets(
                FixedUpdate,
                (
                    SimSystems::Sense,
                    SimSystems::Detect,
                    SimSystems::Graph,
                    SimSystems::Decide,
                    SimSystems::Plan,
                    SimSystems::Act,
                    SimSystems::Physics,
                    SimSystems::Audit,
                    SimSystems::Record,
                )
                    .chain(),
            )
            .add_systems(FixedUpdate, advance_clock.in_set(SimSystems::Record))
            .add_plugins((crate::world::plugin, crate::robot::plugin, crate::sensing::plugin, crate::audit::plugin, crate::fsm::plugin));
    }
}

/// Counts the tick and ends the episode at the time limit.
fn advance_clock(mut clock: ResMut<SimClock>, settings: Res<SimSettings>, mut status: ResMut<EpisodeStatus>) {
    clock.tick += 1;
    if clock.seconds(&settings) >= settings.max_sim_time_s - 1e-9 {
        status.finish(Outcome::TimeLimit, clock.tick);
    }
}

/// A headless App, ready to step: `MinimalPlugins` + states + transforms + Rapier + `SimPlugin`.
/// Every `update()` advances simulated time by exactly one fixed tick.
pub fn headless_app(scene: Arc<LoadedScene>, options: RunOptions) -> App {
    let timestep = SimSettings::new(&scene, &options).timestep();
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, StatesPlugin, TransformPlugin))
        .insert_resource(TimeUpdateStrategy::ManualDuration(timestep))
        .add_plugins(SimPlugin { scene, options });
    app.finish();
    app.cleanup();
    app
}

/// Steps a headless App until `ticks` more fixed ticks have run.
pub fn step_ticks(app: &mut App, ticks: u64) {
    let target = app.world().resource::<SimClock>().tick + ticks;
    // The first update only starts the clocks, so allow a few updates more than ticks.
    let mut guard = ticks + 10;
    while app.world().resource::<SimClock>().tick < target && guard > 0 {
        app.update();
        guard -= 1;
    }
}

/// Runs one episode headless and reports it. `progress` is called with the fraction of the time
/// limit simulated so far.
pub fn run_episode(scene: Arc<LoadedScene>, options: RunOptions, mut progress: impl FnMut(f64)) -> RunReport {
    let started = Instant::now();
    let mut app = headless_app(scene, options);
    let max_ticks = {
        let settings = app.world().resource::<SimSettings>();
        (settings.max_sim_time_s / settings.timestep_s).ceil() as u64
    };
    while app.world().resource::<EpisodeStatus>().outcome.is_none() {
        step_ticks(&mut app, 1);
        let tick = app.world().resource::<SimClock>().tick;
        if tick % 60 == 0 {
            progress(tick as f64 / max_ticks.max(1) as f64);
        }
    }
    report(app.world(), started.elapsed().as_secs_f64())
}

/// The report of a finished episode (fields not computed yet are `None`).
pub fn report(world: &World, wall_time_s: f64) -> RunReport {
    let scene = &world.resource::<CurrentScene>().0;
    let settings = world.resource::<SimSettings>();
    let status = world.resource::<EpisodeStatus>();
    let clock = SimClock { tick: status.end_tick };
    let truth = &world.resource::<crate::audit::GroundTruth>().apples;
    let harvester = world.resource::<crate::fsm::Harvester>();
    let picked: Vec<usize> = world.resource::<crate::world::Harvest>().picked.iter().filter(|(_, t)| *t <= status.end_tick).map(|(i, _)| *i).collect();
    RunReport {
        scene: scene.path.display().to_string(),
        seed: settings.seed,
        strategy: settings.strategy.name().to_owned(),
        apples_total: scene.geometry.apples.len(),
        apples_in_reach: Some(truth.iter().filter(|a| a.in_reach).count()),
        apples_picked: Some(picked.len()),
        apples_detected_red: Some(harvester.graph.nodes().filter(|(_, n)| n.seen_by_grasp && !matches!(n.kind, NodeKind::Position { joints: Some(_) })).count()),
        apples_detected_blue: Some(harvester.graph.apples(AppleNode::Blue).len()),
        hpirc_attempts: None,
        hpirc_successes: None,
        planning_time_ms: None,
        path_length_m: Some(harvester.path_length_m),
        collisions: Some(
            world.resource::<crate::robot::ArmContacts>().0.iter().filter(|c| c.started && c.tick <= status.end_tick && c.role == ArmRole::Grasp && matches!(c.part, PartKind::Branch(_))).count() as u32,
        ),
        sim_time_s: clock.seconds(settings),
        wall_time_s,
        state_time_s: Some(harvester.state_ticks.iter().map(|(k, t)| ((*k).to_owned(), *t as f64 * settings.timestep_s)).collect()),
        cycle_time_s: harvester
            .scan_done_tick
            .filter(|_| !picked.is_empty())
            .map(|t| (status.end_tick.saturating_sub(t)) as f64 * settings.timestep_s / picked.len() as f64),
        outcome: status.outcome.unwrap_or(Outcome::TimeLimit),
        ticks: status.end_tick,
        apples: truth
            .iter()
            .map(|a| AppleOutcome {
                label: a.label.clone(),
                in_reach: a.in_reach,
                in_grasp_start_view: a.in_grasp_start_view,
                visible_from_grasp_start: a.visible_from_grasp_start,
                picked: picked.contains(&a.index),
            })
            .collect(),
    }
}
