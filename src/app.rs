//! The composition root: `SimPlugin` (every simulation plugin, in the fixed-step `SimSystems`
//! chain), the headless App, the episode runner and its report. Nothing below imports it; the
//! types the plugins share live in [`crate::sim`].

use std::sync::Arc;
use std::time::Instant;

use bevy::prelude::*;
use bevy::state::app::StatesPlugin;
use bevy::time::TimeUpdateStrategy;
use bevy_rapier3d::prelude::*;
use bevy_rapier3d::rapier::dynamics::IntegrationParameters;

use crate::metrics::{AppleOutcome, ContactCounts, Outcome, PlanningTime, RunReport};
use crate::robot::Touched;
use crate::scene::ArmRole;
use crate::scene::layout::PartKind;
use crate::scene::LoadedScene;
use crate::sim::{CurrentScene, EpisodeStatus, EventLog, GraspActivity, Graph, LoggedEvent, RunOptions, SimClock, SimRng, SimSettings, SimSystems, SpawnSystems, Strategy, TakeInBodies};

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
            .insert_resource(crate::world::platform::Platform::of_scene(&self.scene.spec))
            .init_resource::<SimClock>()
            .init_resource::<EpisodeStatus>()
            .init_resource::<Graph>()
            .init_resource::<GraspActivity>()
            .init_resource::<EventLog>()
            .init_resource::<TickOpen>()
            .init_resource::<crate::sim::TimeSplit>()
            .configure_sets(Startup, (SpawnSystems::World, SpawnSystems::Arms).chain())
            .add_schedule(take_in_bodies())
            .add_systems(FixedFirst, open_tick)
            .add_systems(FixedUpdate, (physics_starts.after(crate::world::foliage::swing_leaves).before(SimSystems::Physics), physics_ends.after(SimSystems::Physics).before(SimSystems::Audit)))
            .configure_sets(
                FixedUpdate,
                (PhysicsSet::SyncBackend, PhysicsSet::StepSimulation, PhysicsSet::Writeback).in_set(SimSystems::Physics),
            )
            .configure_sets(
                FixedUpdate,
                (
                    SimSystems::Hand,
                    SimSystems::Sense,
                    SimSystems::Detect,
                    SimSystems::Graph,
                    SimSystems::Decide,
                    SimSystems::Plan,
                    SimSystems::Search,
                    SimSystems::Act,
                    SimSystems::Physics,
                    SimSystems::Audit,
                    SimSystems::Settle,
                    SimSystems::Clock,
                    SimSystems::Record,
                    SimSystems::Replay,
                )
                    .chain()
                    .distributive_run_if(|open: Res<TickOpen>| open.0),
            )
            .add_systems(
                FixedUpdate,
                (advance_clock.in_set(SimSystems::Clock), crate::replay::record::record_tick.run_if(resource_exists::<crate::replay::record::Recorder>).in_set(SimSystems::Replay)),
            )
            .add_plugins((crate::world::plugin, crate::robot::plugin, crate::sensing::plugin, crate::audit::plugin, crate::fsm::plugin));
    }
}

/// See [`TakeInBodies`]. The same systems run again at the start of every tick (in
/// `PhysicsSet::SyncBackend`), where they find nothing left to take in.
fn take_in_bodies() -> Schedule {
    use bevy::transform::systems::{mark_dirty_trees, propagate_parent_transforms, sync_simple_transforms};
    use bevy_rapier3d::plugin::systems::{init_colliders, init_joints, init_rigid_bodies};
    let mut schedule = Schedule::new(TakeInBodies);
    schedule
        .set_executor(bevy::ecs::schedule::SingleThreadedExecutor::new())
        .add_systems((mark_dirty_trees, propagate_parent_transforms, sync_simple_transforms, init_rigid_bodies, init_colliders, init_joints).chain());
    schedule
}

/// Whether this fixed tick simulates: decided once, as it starts, so the tick that ends the
/// episode runs to its end and no tick runs after it. A viewer that runs several ticks in one
/// frame thus stops where a headless run stops.
#[derive(Resource, Debug, Default)]
struct TickOpen(bool);

fn open_tick(status: Res<EpisodeStatus>, mut open: ResMut<TickOpen>) {
    open.0 = status.outcome.is_none();
}

fn physics_starts(mut split: ResMut<crate::sim::TimeSplit>) {
    split.physics_started = Some(Instant::now());
}

fn physics_ends(mut split: ResMut<crate::sim::TimeSplit>) {
    if let Some(t) = split.physics_started.take() {
        split.physics_s += t.elapsed().as_secs_f64();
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
    // One small simulation gains nothing from spreading its systems over threads: on a 2-core
    // machine the lab episode runs 1.45x faster with every schedule single-threaded (physics
    // alone 5x), with the same ticks (the shipped recordings verify either way). Every schedule:
    // the state machines' transitions and their entry and exit schedules run in every tick too,
    // and a multi-threaded executor wakes and parks the task pool's threads each time. Ray
    // casting keeps its own parallelism.
    for label in schedule_labels(app.world()) {
        app.edit_schedule(label, |s| {
            s.set_executor(bevy::ecs::schedule::SingleThreadedExecutor::new());
        });
    }
    app.finish();
    app.cleanup();
    app
}

/// Every schedule of `world`'s app.
pub fn schedule_labels(world: &World) -> Vec<bevy::ecs::schedule::InternedScheduleLabel> {
    world.resource::<Schedules>().iter().map(|(_, s)| s.label()).collect()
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
pub fn run_episode(scene: Arc<LoadedScene>, options: RunOptions, progress: impl FnMut(f64)) -> RunReport {
    run_episode_logged(scene, options, false, progress).report
}

/// A finished headless episode: its report, its event log, and its recording if one was asked for.
pub struct EpisodeRun {
    pub report: RunReport,
    pub events: Vec<LoggedEvent>,
    pub recording: Option<crate::replay::Recording>,
}

/// [`run_episode`], also returning the episode's event log, and recording it if `record`.
pub fn run_episode_logged(scene: Arc<LoadedScene>, options: RunOptions, record: bool, progress: impl FnMut(f64)) -> EpisodeRun {
    run_episode_with_hand(scene, options, record, &HandInputs::new(), None, progress)
}

/// A person's hand's moves, by the tick that makes them, in order.
pub type HandInputs = std::collections::BTreeMap<u64, Vec<crate::world::hand::HandMove>>;

/// The hand's moves a recording holds, by the tick that made them.
pub fn recorded_hand(recording: &crate::replay::Recording) -> HandInputs {
    use crate::sim::HandAction;
    use crate::world::hand::HandMove;
    #[derive(serde::Deserialize)]
    struct OnApple {
        apple: usize,
        action: HandAction,
    }
    let mut inputs = HandInputs::new();
    for t in &recording.ticks {
        for e in &t.events {
            let what = match e.get("event").and_then(|v| v.as_str()) {
                Some("hand") => serde_json::from_value::<OnApple>(e.clone()).ok().map(|h| HandMove::Apple(h.apple, h.action)),
                _ => crate::replay::branch_turn(e).map(|(branch, turn)| HandMove::Branch(branch, turn)),
            };
            if let Some(what) = what {
                inputs.entry(t.tick).or_default().push(what);
            }
        }
    }
    inputs
}

/// [`run_episode_logged`], with a hand making `hand`'s moves in their ticks, and stopped after
/// tick `stop_after` if it has not ended by then (as a viewer's window closed early stops it).
pub fn run_episode_with_hand(scene: Arc<LoadedScene>, options: RunOptions, record: bool, hand: &HandInputs, stop_after: Option<u64>, mut progress: impl FnMut(f64)) -> EpisodeRun {
    let started = Instant::now();
    let header = record.then(|| recording_header(&scene, &options));
    let mut app = headless_app(scene, options);
    if let Some(header) = header {
        app.insert_resource(crate::replay::record::Recorder::new(header));
    }
    let max_ticks = {
        let settings = app.world().resource::<SimSettings>();
        (settings.max_sim_time_s / settings.timestep_s).ceil() as u64
    };
    while app.world().resource::<EpisodeStatus>().outcome.is_none() {
        let next = app.world().resource::<SimClock>().tick + 1;
        for &what in hand.get(&next).into_iter().flatten() {
            crate::world::hand::ask(app.world_mut(), what);
        }
        step_ticks(&mut app, 1);
        let tick = app.world().resource::<SimClock>().tick;
        if tick.is_multiple_of(60) {
            progress(tick as f64 / max_ticks.max(1) as f64);
        }
        if stop_after.is_some_and(|last| tick >= last) {
            app.world_mut().resource_mut::<EpisodeStatus>().finish(Outcome::Stopped, tick);
        }
    }
    let report = report(app.world_mut(), started.elapsed().as_secs_f64());
    let recording = app.world().get_resource::<crate::replay::record::Recorder>().map(|r| r.recording());
    EpisodeRun { report, events: std::mem::take(&mut app.world_mut().resource_mut::<EventLog>().0), recording }
}

/// What a recording of this run starts with: the scene as RON, the seed, strategy and limits.
pub fn recording_header(scene: &LoadedScene, options: &RunOptions) -> crate::replay::Header {
    let settings = SimSettings::new(scene, options);
    crate::replay::Header {
        format: crate::replay::FORMAT,
        pomona: crate::bench::manifest::build_version(),
        scene_path: scene.path.display().to_string(),
        scene_ron: crate::scene::scene_to_ron(&scene.spec),
        seed: settings.seed,
        strategy: settings.strategy.name().to_owned(),
        max_sim_time_s: settings.max_sim_time_s,
        timestep_s: settings.timestep_s,
        stopped_after_tick: None,
    }
}

/// Why a recording cannot be re-run.
#[derive(Debug, thiserror::Error)]
pub enum VerifyError {
    #[error("{0}")]
    Replay(#[from] crate::replay::ReplayError),
    #[error("{file}: the recorded scene does not load: {error}")]
    Scene { file: String, error: crate::scene::SceneError },
    #[error("{file}: unknown strategy {strategy:?} in the header")]
    Strategy { file: String, strategy: String },
}

/// Re-simulates a recording headless from its header, and returns the first tick at which the
/// re-run differs (`None`: every tick's state matches). `file` names the recording in errors.
pub fn verify_recording(recording: &crate::replay::Recording, file: &str, assets_dir: &std::path::Path) -> Result<Option<crate::replay::Divergence>, VerifyError> {
    let h = &recording.header;
    let scene = recorded_scene(recording, file, assets_dir)?;
    let strategy = Strategy::ALL.into_iter().find(|s| s.name() == h.strategy).ok_or_else(|| VerifyError::Strategy { file: file.to_owned(), strategy: h.strategy.clone() })?;
    let options = RunOptions { seed: Some(h.seed), strategy: Some(strategy), max_sim_time_s: Some(h.max_sim_time_s) };
    let rerun = run_episode_with_hand(Arc::new(scene), options, true, &recorded_hand(recording), h.stopped_after_tick, |_| {}).recording.expect("recorded");
    Ok(crate::replay::first_divergence(&recording.ticks, &rerun.ticks))
}

/// The scene a recording carries, loaded (its URDFs from `assets_dir`).
pub fn recorded_scene(recording: &crate::replay::Recording, file: &str, assets_dir: &std::path::Path) -> Result<crate::scene::LoadedScene, VerifyError> {
    let h = &recording.header;
    let label = format!("{file} (scene {})", h.scene_path);
    let mut scene = crate::scene::load_scene_str(&h.scene_ron, &label, assets_dir).map_err(|error| VerifyError::Scene { file: file.to_owned(), error })?;
    scene.path = h.scene_path.clone().into();
    Ok(scene)
}

/// The report of a finished episode (fields not computed yet are `None`).
pub fn report(world: &mut World, wall_time_s: f64) -> RunReport {
    let (fates, unmatched_nodes) = crate::audit::apple_fates(world);
    let scene = &world.resource::<CurrentScene>().0;
    let settings = world.resource::<SimSettings>();
    let status = world.resource::<EpisodeStatus>();
    let clock = SimClock { tick: status.end_tick };
    let truth = &world.resource::<crate::audit::GroundTruth>().apples;
    let harvester = world.resource::<crate::fsm::Harvester>();
    let graph = world.resource::<Graph>();
    let records: Vec<&crate::graph::AppleRecord> = graph.nodes().filter_map(|(_, n)| n.apple.as_ref()).collect();
    let picked: Vec<usize> = world.resource::<crate::world::Harvest>().picked.iter().filter(|(_, t)| *t <= status.end_tick).map(|(i, _)| *i).collect();
    // An arm's base standing on its own pedestal is no contact to report; any other link
    // touching it is.
    let arm_contacts = |role: ArmRole| {
        let index = scene.spec.arms.iter().position(|a| a.role == role).expect("both arms");
        let own_pedestal = Touched::Part(PartKind::Pedestal(index));
        let model = &scene.robots[index];
        let base = &model.links[model.root].name;
        let mut counts = ContactCounts::default();
        let contacts = world.resource::<crate::robot::ArmContacts>().0.iter();
        for c in contacts.filter(|c| c.started && c.tick <= status.end_tick && c.role == role && !(c.touched == own_pedestal && &c.link == base)) {
            counts.add(&c.link, c.touched.name(), if role == ArmRole::Search { "search" } else { c.activity.name() });
        }
        counts
    };
    let contacts = arm_contacts(ArmRole::Grasp);
    let search_contacts = arm_contacts(ArmRole::Search);
    // A pick attempt runs from entering REACHGRAB to entering the next state (or the end).
    let entries = &harvester.history;
    let attempts: Vec<(u64, u64)> = entries
        .iter()
        .enumerate()
        .filter(|(_, (s, _))| *s == crate::fsm::HarvestState::ReachGrab)
        .map(|(i, (_, start))| (*start, entries.get(i + 1).map_or(status.end_tick, |(_, t)| *t)))
        .collect();
    let wood_ticks: Vec<u64> = world
        .resource::<crate::robot::ArmContacts>()
        .0
        .iter()
        .filter(|c| c.started && c.role == ArmRole::Grasp && c.touched.name() == "wood")
        .map(|c| c.tick)
        .collect();
    let attempts_with_wood = attempts.iter().filter(|(a, b)| wood_ticks.iter().any(|t| (*a..=*b).contains(t))).count();
    let leaf_pushes = {
        let mut pushes: Vec<&(u64, crate::scene::foliage::Push)> = world.resource::<crate::world::foliage::LeafSwings>().pushes.iter().filter(|(t, _)| *t <= status.end_tick).collect();
        pushes.sort_by_key(|(t, p)| (p.leaf, *t));
        // One push: the ticks in a row in which one leaf is pushed.
        let mut counts = crate::metrics::LeafPushes::default();
        let mut last: Option<(usize, u64)> = None;
        let mut run_at_limit = false;
        for (tick, push) in &pushes {
            let continues = last.is_some_and(|(leaf, t)| leaf == push.leaf && t + 1 == *tick);
            if !continues {
                counts.total += 1;
                counts.in_pick_attempts += attempts.iter().any(|(a, b)| (*a..=*b).contains(tick)) as u32;
                run_at_limit = false;
            }
            if push.at_limit && !run_at_limit {
                counts.at_limit += 1;
                run_at_limit = true;
            }
            counts.largest_swing_deg = counts.largest_swing_deg.max(push.swing_rad.to_degrees());
            last = Some((push.leaf, *tick));
        }
        counts
    };
    let search_frames = world.resource::<EventLog>().0.iter().filter(|e| matches!(e.event, crate::sim::Event::Frame { camera: "search", .. })).count();
    let hpirc = settings.strategy.runs_hpirc().then(|| &world.resource::<crate::fsm::SearchArm>().attempts);
    // Planning time is HPIRC's, the oracle's or the map's; G alone plans nothing but its approaches.
    let planned = match settings.strategy {
        crate::sim::Strategy::Hpirc | crate::sim::Strategy::HpircGFrames => hpirc,
        crate::sim::Strategy::Oracle => Some(&world.resource::<crate::fsm::OracleRun>().attempts),
        crate::sim::Strategy::Map => Some(&world.resource::<crate::fsm::MapRun>().attempts),
        crate::sim::Strategy::GraspOnly => None,
    };
    RunReport {
        scene: scene.path.display().to_string(),
        seed: settings.seed,
        strategy: settings.strategy.name().to_owned(),
        leaves: scene.spec.planning.leaves.name().to_owned(),
        tree_kind: scene.spec.tree.kind_name().to_owned(),
        apples_total: scene.geometry.apples.len(),
        apples_in_reach: Some(truth.iter().filter(|a| a.in_reach).count()),
        apples_accessible: truth.iter().filter(|a| a.accessible).count(),
        apples_accessible_picked: truth.iter().filter(|a| a.accessible && picked.contains(&a.index)).count(),
        apples_picked: Some(picked.len()),
        apples_detected_red: Some(records.iter().filter(|r| r.ever_red).count()),
        apples_detected_blue: Some(records.iter().filter(|r| r.ever_blue).count()),
        apples_red_in_c: records.iter().filter(|r| r.ever_red && r.certified).count(),
        apples_in_reach_seen: truth.iter().zip(&fates).filter(|(a, f)| a.in_reach && !f.nodes.is_empty()).count(),
        search_frames: search_frames as u32,
        pick_attempts: attempts.len() as u32,
        pick_attempts_with_wood: attempts_with_wood as u32,
        leaf_pushes,
        hpirc_attempts: hpirc.map(|a| a.len() as u32),
        hpirc_successes: hpirc.map(|a| a.iter().filter(|a| a.found).count() as u32),
        planning_time_ms: planned.map(|a| PlanningTime { total: a.iter().map(|a| a.planning_time_ms).fold(0.0, |t, ms| t + ms), per_attempt: a.iter().map(|a| a.planning_time_ms).collect() }),
        path_length_m: Some(harvester.path_length_m),
        collisions: Some(contacts.by_touched.get("wood").copied().unwrap_or(0)),
        contacts,
        search_contacts,
        sim_time_s: clock.seconds(settings),
        wall_time_s,
        time_split_s: {
            let split = world.resource::<crate::sim::TimeSplit>();
            let planning = planned.map_or(0.0, |a| a.iter().map(|a| a.planning_time_ms).sum::<f64>() / 1e3);
            crate::metrics::WallSplit::new(wall_time_s, split, planning)
        },
        state_time_s: Some(harvester.state_ticks.iter().map(|(k, t)| ((*k).to_owned(), *t as f64 * settings.timestep_s)).collect()),
        cycle_time_s: harvester
            .scan_done_tick
            .filter(|_| !picked.is_empty())
            .map(|t| (status.end_tick.saturating_sub(t)) as f64 * settings.timestep_s / picked.len() as f64),
        outcome: status.outcome.unwrap_or(Outcome::TimeLimit),
        ticks: status.end_tick,
        apples: truth
            .iter()
            .zip(fates)
            .map(|(a, f)| AppleOutcome {
                label: a.label.clone(),
                in_reach: a.in_reach,
                accessible: a.accessible,
                in_grasp_start_view: a.in_grasp_start_view,
                visible_from_grasp_start: a.visible_from_grasp_start,
                picked: picked.contains(&a.index),
                outcome: f.fate,
                hpirc_stage: f.hpirc_stage,
                reason: f.reason,
                nodes: f.nodes,
            })
            .collect(),
        unmatched_nodes,
        accounting_breaches: world.resource::<crate::audit::AppleAccounting>().breaches,
        accounting_first_breaches: world.resource::<crate::audit::AppleAccounting>().first.clone(),
        memory_bytes: crate::metrics::MemoryBytes {
            graph: world.resource::<crate::sim::Graph>().bytes(),
            map: (settings.strategy == crate::sim::Strategy::Map).then(|| world.resource::<crate::fsm::MapRun>().map.bytes()),
        },
        row: scene.spec.row.as_ref().map(|row| {
            let platform = world.resource::<crate::world::platform::Platform>();
            let picked_ticks: Vec<u64> = world.resource::<crate::world::Harvest>().picked.iter().map(|(_, t)| *t).filter(|t| *t <= status.end_tick).collect();
            crate::metrics::row_report(row.trees, scene.spec.tree_spacing_m(), &platform.stops, &platform.arrivals, &platform.outcomes, &picked_ticks, status.end_tick, settings.timestep_s)
        }),
    }
}
