//! The paper's finite state machine (Fig. 6) as a Bevy `State`, one file of systems per state:
//! INITIALIZE → SIMPLESCAN → CONTINUE ⇄ PLAN → TOAPPLE → REACHGRAB → DROP → CONTINUE, and
//! PLAN → EXTEND when C holds no red apple. In a row, a stop's harvest ends in DRIVE, which
//! carries both arms to the next stop and begins again there as INITIALIZE does.
//!
//! The state systems run in `SimSystems::Decide`. State transitions are applied at the end of
//! every fixed tick (not once per rendered frame), so a run steps the same way headless and in the
//! viewer.

mod continue_state;
mod drive;
mod drop;
mod extend;
mod from_c;
mod initialize;
mod look;
mod map;
mod moves;
mod oracle;
mod plan;
mod reach_grab;
mod search;
mod simple_scan;
mod to_apple;

use std::collections::BTreeMap;

use bevy::prelude::*;
use bevy::state::state::StateTransition;
use glam::DVec3;
use petgraph::graph::NodeIndex;

use crate::graph::Path;
use crate::robot::Arm;
use crate::scene::ArmRole;
use crate::sim::{Event, EventLog, SimClock, SimSystems};

pub use look::{last_frame, mask_own_geometry};
pub use map::MapRun;
pub use oracle::{Approachable, OracleRun, approachable_apples};
pub use search::{ProblemRecord, SearchArm, SearchState, ViewRecord, forget_arm_facts};

/// G's per-state systems, in `Decide`. Each runs only in its own state, and the state changes
/// only at the end of a tick, so no two of them run in one tick: their order cannot matter.
#[derive(SystemSet, Clone, Copy, Debug, PartialEq, Eq, Hash)]
struct StateSystems;

pub fn plugin(app: &mut App) {
    app.configure_sets(FixedUpdate, StateSystems.in_set(SimSystems::Decide).ambiguous_with(StateSystems));
    // When both machines change state in one tick, G's exit, transition and entry run before
    // S's, whatever order the schedule would otherwise pick (it follows type hashes, so an
    // unrelated new type could reorder them and change the run).
    {
        use bevy::state::state::{EnterSchedules, ExitSchedules, TransitionSchedules};
        app.configure_sets(
            StateTransition,
            (
                ExitSchedules::<search::SearchState>::default().after(ExitSchedules::<HarvestState>::default()),
                TransitionSchedules::<search::SearchState>::default().after(TransitionSchedules::<HarvestState>::default()),
                EnterSchedules::<search::SearchState>::default().after(EnterSchedules::<HarvestState>::default()),
            ),
        );
    }
    app.init_state::<HarvestState>()
        .init_resource::<Harvester>()
        .init_resource::<moves::GraspMoves>()
        .init_resource::<look::KeptFrames>()
        .init_resource::<look::OwnHandMasks>()
        .add_plugins((
            initialize::plugin,
            simple_scan::plugin,
            continue_state::plugin,
            plan::plugin,
            to_apple::plugin,
            reach_grab::plugin,
            drop::plugin,
            drive::plugin,
            extend::plugin,
            search::plugin,
            oracle::plugin,
            map::plugin,
        ))
        .add_systems(FixedUpdate, (account_tick, apply_state_transition).chain().in_set(SimSystems::Record));
}

/// The eight states of the paper's Fig. 6, and a row's DRIVE from stop to stop.
#[derive(States, Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum HarvestState {
    #[default]
    Initialize,
    SimpleScan,
    Continue,
    Plan,
    ToApple,
    ReachGrab,
    Drop,
    Extend,
    Drive,
}

impl HarvestState {
    pub const ALL: [HarvestState; 9] = [
        HarvestState::Initialize,
        HarvestState::SimpleScan,
        HarvestState::Continue,
        HarvestState::Plan,
        HarvestState::ToApple,
        HarvestState::ReachGrab,
        HarvestState::Drop,
        HarvestState::Extend,
        HarvestState::Drive,
    ];

    pub fn name(self) -> &'static str {
        match self {
            HarvestState::Initialize => "INITIALIZE",
            HarvestState::SimpleScan => "SIMPLESCAN",
            HarvestState::Continue => "CONTINUE",
            HarvestState::Plan => "PLAN",
            HarvestState::ToApple => "TOAPPLE",
            HarvestState::ReachGrab => "REACHGRAB",
            HarvestState::Drop => "DROP",
            HarvestState::Extend => "EXTEND",
            HarvestState::Drive => "DRIVE",
        }
    }
}

/// What the state machine is doing: G's node, the plan, and the accounts. The graph is the
/// [`Graph`] resource.
#[derive(Resource, Debug, Default)]
pub struct Harvester {
    /// The node G's end effector is at.
    pub grasp_node: Option<NodeIndex>,
    /// The node of the bin's drop pose, once G has been there.
    pub bin_node: Option<NodeIndex>,
    pub path: Option<Path>,
    /// The apple node being picked.
    pub target: Option<NodeIndex>,
    /// Simulated ticks spent in each state.
    pub state_ticks: BTreeMap<&'static str, u64>,
    /// Every state entered, in order, with the tick it was entered at (for tests and reports).
    pub history: Vec<(HarvestState, u64)>,
    /// Distance G's TCP travelled, metres.
    pub path_length_m: f64,
    last_tcp: Option<DVec3>,
    /// Tick at which SIMPLESCAN ended (the start of picking, for cycle times).
    pub scan_done_tick: Option<u64>,
}

/// The arm with `role`.
fn arm(world: &mut World, role: ArmRole) -> Mut<'_, Arm> {
    let mut q = world.query::<(Entity, &Arm)>();
    let entity = q.iter(world).find(|(_, a)| a.role == role).map(|(e, _)| e).expect("both arms are spawned");
    world.get_mut::<Arm>(entity).expect("an arm")
}

fn go(world: &mut World, next: HarvestState) {
    world.resource_mut::<NextState<HarvestState>>().set(next);
}

fn account_tick(state: Res<State<HarvestState>>, mut harvester: ResMut<Harvester>, arms: Query<&Arm>) {
    *harvester.state_ticks.entry(state.get().name()).or_default() += 1;
    if let Some(g) = arms.iter().find(|a| a.role == ArmRole::Grasp) {
        let tcp = g.world_from_tcp.translation;
        if let Some(last) = harvester.last_tcp {
            harvester.path_length_m += last.distance(tcp);
        }
        harvester.last_tcp = Some(tcp);
    }
}

/// Applies a requested state change now, at the end of this tick.
fn apply_state_transition(world: &mut World) {
    let _ = world.try_run_schedule(StateTransition);
}

fn record_entry(state: HarvestState) -> impl Fn(ResMut<Harvester>, ResMut<EventLog>, Res<SimClock>) {
    move |mut h: ResMut<Harvester>, mut log: ResMut<EventLog>, clock: Res<SimClock>| {
        let from = h.history.last().map_or("", |(s, _)| s.name()).to_owned();
        h.history.push((state, clock.tick));
        log.push(clock.tick, Event::State { from, to: state.name().to_owned() });
    }
}

/// Adds an event to the log at this tick.
fn log(world: &mut World, event: Event) {
    let now = tick(world);
    world.resource_mut::<EventLog>().push(now, event);
}

/// Registers the entry record of a state: entering a state is recorded first, before the state's
/// own entry systems ([`EntryRecorded`]).
fn on_enter_record(app: &mut App, state: HarvestState) {
    app.add_systems(OnEnter(state), record_entry(state).in_set(EntryRecorded));
}

/// The entry into a state has been recorded: a state's own entry systems run after it.
#[derive(SystemSet, Clone, Copy, Debug, PartialEq, Eq, Hash)]
struct EntryRecorded;

fn tick(world: &World) -> u64 {
    world.resource::<SimClock>().tick
}

/// Ends the harvest at this stop, once every dropped apple has come to rest (an apple counts
/// as picked only in the bin, so the run waits for those still falling): on to the row's next
/// stop, or, at the last, the episode's end with `outcome`.
fn conclude(world: &mut World, outcome: crate::metrics::Outcome) {
    let falling = world.query_filtered::<(), With<crate::world::Falling>>().iter(world).count();
    if falling > 0 {
        return;
    }
    let now = tick(world);
    let mut platform = world.resource_mut::<crate::world::platform::Platform>();
    platform.outcomes.push(outcome);
    if platform.next_stop().is_some() {
        return go(world, HarvestState::Drive);
    }
    world.resource_mut::<crate::sim::EpisodeStatus>().finish(outcome, now);
}
