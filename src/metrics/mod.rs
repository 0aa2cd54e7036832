//! Episode metrics: the report `pomona run --json` prints (DESIGN.md §5). Pure: no Bevy.
//!
//! Fields the current build does not compute yet are `None`, printed as `null`, so that tools
//! reading the JSON see every key from the start and can tell "not measured" from zero.

pub mod crop;
pub mod ground_truth;

use std::collections::BTreeMap;
use std::fmt;

use serde::{Deserialize, Serialize};

use crate::graph::HpircStage;

/// How an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// No apple is left in the graph: every one found was picked or given up.
    Harvested,
    /// G picked all it could reach in C; apples outside C remain (blue ones, or red ones with no
    /// certified approach) that no strategy at work will join to C: `grasp-only` reached EXTEND.
    ApplesOutsideC,
    /// The scene's `max_sim_time_s` (or `--max-sim-time`) ran out.
    TimeLimit,
    /// The viewer's window was closed before the episode ended.
    Stopped,
}

impl Outcome {
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Harvested => "harvested",
            Outcome::ApplesOutsideC => "apples_outside_c",
            Outcome::TimeLimit => "time_limit",
            Outcome::Stopped => "stopped",
        }
    }
}

/// Planning time, milliseconds of computation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanningTime {
    pub total: f64,
    pub per_attempt: Vec<f64>,
}

/// One episode's results.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunReport {
    pub scene: String,
    pub seed: u64,
    pub strategy: String,
    /// The free-space check's leaf rule (`soft` or `walls`).
    pub leaves: String,
    /// The tree's kind (`natural`, `fruiting_wall`, `tall_spindle`), or `explicit`.
    pub tree_kind: String,
    pub apples_total: usize,
    pub apples_in_reach: Option<usize>,
    /// Apples in reach with an approach free of everything hard at the start (leaves yield):
    /// Abundant Robotics' "accessible fruit".
    pub apples_accessible: usize,
    /// Of those, the apples picked.
    pub apples_accessible_picked: usize,
    pub apples_picked: Option<usize>,
    pub apples_detected_red: Option<usize>,
    pub apples_detected_blue: Option<usize>,
    pub hpirc_attempts: Option<u32>,
    pub hpirc_successes: Option<u32>,
    pub planning_time_ms: Option<PlanningTime>,
    pub path_length_m: Option<f64>,
    /// Ground-truth contacts of G's links with branches.
    pub collisions: Option<u32>,
    /// G's contacts (ground truth), broken down.
    pub contacts: ContactCounts,
    /// S's contacts (ground truth), broken down the same way, all under the activity `search`.
    pub search_contacts: ContactCounts,
    /// Red apple nodes that had a certified approach (were in C) at some time.
    pub apples_red_in_c: usize,
    /// Apples in reach that either arm detected (the audit matched a node to them).
    pub apples_in_reach_seen: usize,
    /// Frames S's camera took.
    pub search_frames: u32,
    /// Times G entered REACHGRAB, and how many of those times it touched wood before leaving it.
    pub pick_attempts: u32,
    pub pick_attempts_with_wood: u32,
    /// Leaves the arms pushed aside (a push: the ticks in a row in which links push one leaf).
    pub leaf_pushes: LeafPushes,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    /// Where the wall time went (`run --profile` prints it).
    pub time_split_s: WallSplit,
    /// Simulated seconds spent in each harvest state.
    pub state_time_s: Option<BTreeMap<String, f64>>,
    /// Simulated seconds per picked apple, from the end of SIMPLESCAN to the end of the episode.
    pub cycle_time_s: Option<f64>,
    pub outcome: Outcome,
    pub ticks: u64,
    /// Per apple, in scene order: ground truth and what became of it.
    pub apples: Vec<AppleOutcome>,
    /// Apple nodes that match no real apple (false detections), with what became of them.
    pub unmatched_nodes: Vec<NodeReport>,
    /// Breaches of the apple accounting checked in every tick (every apple one body in exactly
    /// one place, the bin's and the ground's apples the harvest's lists): 0 expected. The first
    /// few, with their ticks, in `accounting_first_breaches`.
    pub accounting_breaches: u64,
    /// What the planner's representation held at the end of the episode, bytes: G's graph, and
    /// with `--strategy map` the occupancy map (which only grows).
    #[serde(default)]
    pub memory_bytes: MemoryBytes,
    pub accounting_first_breaches: Vec<(u64, String)>,
    /// A row's episode, stop by stop and as a whole (none without a row).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub row: Option<RowReport>,
}

/// A row's harvest: per stop of the platform (a bay) and over the row.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RowReport {
    pub trees: usize,
    /// The row's length: its trees times their spacing, metres.
    pub row_m: f64,
    pub apples_picked: usize,
    /// Apples picked per hour of simulated time, drives included.
    pub picked_per_hour: f64,
    /// Metres of row harvested per hour of simulated time (the stops reached).
    pub metres_per_hour: f64,
    pub bays: Vec<BayReport>,
}

/// One stop of the platform: from the tick it arrived (the run's start for the first) to the
/// next arrival, or the end; the drive on to the next stop counts to this bay.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BayReport {
    pub stop: usize,
    /// Where the platform stood, metres along the row.
    pub at_m: f64,
    /// The row this stop serves: up to the next stop, the tree spacing for the last, metres.
    pub row_m: f64,
    pub apples_picked: usize,
    pub sim_time_s: f64,
    pub picked_per_hour: f64,
    /// How the harvest at the stop ended (none if the time ran out there).
    pub outcome: Option<Outcome>,
}

#[cfg(test)]
mod row_tests {
    use super::*;

    #[test]
    fn bays_count_the_picks_between_arrivals_and_the_row_its_hours() {
        // Stops 0 and 1.5 m; the second began at tick 600 (10 s at 60 Hz); the run ended at 1200.
        let picked = [100, 599, 600, 1200];
        let r = row_report(2, 1.5, &[0.0, 1.5], &[0, 600], &[Outcome::Harvested], &picked, 1200, 1.0 / 60.0);
        assert_eq!(r.bays.iter().map(|b| b.apples_picked).collect::<Vec<_>>(), [2, 2]);
        assert_eq!(r.bays[0].outcome, Some(Outcome::Harvested));
        assert_eq!(r.bays[1].outcome, None, "the time ran out at the last stop");
        assert!((r.bays[0].sim_time_s - 10.0).abs() < 1e-9 && (r.bays[0].picked_per_hour - 720.0).abs() < 1e-6);
        assert_eq!((r.row_m, r.apples_picked), (3.0, 4));
        assert!((r.picked_per_hour - 720.0).abs() < 1e-6 && (r.metres_per_hour - 540.0).abs() < 1e-6);
    }
}

/// The stops reached as bays. `arrivals`: the tick each stop reached began; `picked_ticks`:
/// when each picked apple came to rest in the bin; `end_tick`: the episode's end.
pub fn row_report(trees: usize, spacing_m: f64, stops: &[f64], arrivals: &[u64], outcomes: &[Outcome], picked_ticks: &[u64], end_tick: u64, timestep_s: f64) -> RowReport {
    let per_hour = |n: f64, s: f64| if s > 0.0 { n * 3600.0 / s } else { 0.0 };
    let bays: Vec<BayReport> = arrivals
        .iter()
        .enumerate()
        .map(|(i, &from)| {
            let to = arrivals.get(i + 1).copied().unwrap_or(end_tick);
            // An apple resting in the bin at the tick the next stop began was dropped at this one.
            let apples_picked = picked_ticks.iter().filter(|&&t| t >= from && (t < to || (i + 1 == arrivals.len() && t <= to))).count();
            let sim_time_s = to.saturating_sub(from) as f64 * timestep_s;
            let row_m = stops.get(i + 1).map_or(spacing_m, |next| next - stops[i]);
            BayReport { stop: i, at_m: stops[i], row_m, apples_picked, sim_time_s, picked_per_hour: per_hour(apples_picked as f64, sim_time_s), outcome: outcomes.get(i).copied() }
        })
        .collect();
    let sim_time_s = end_tick as f64 * timestep_s;
    let apples_picked = bays.iter().map(|b| b.apples_picked).sum::<usize>();
    let metres: f64 = bays.iter().map(|b| b.row_m).sum();
    RowReport { trees, row_m: trees as f64 * spacing_m, apples_picked, picked_per_hour: per_hour(apples_picked as f64, sim_time_s), metres_per_hour: per_hour(metres, sim_time_s), bays }
}

/// Leaves the arms' links pushed aside ([`scene::foliage`](crate::scene::foliage)).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LeafPushes {
    /// Pushes in the whole episode, by either arm.
    pub total: u32,
    /// Pushes that began during a pick attempt (REACHGRAB).
    pub in_pick_attempts: u32,
    /// Pushes in which the leaf reached its swing limit and the link went through it.
    pub at_limit: u32,
    /// The largest swing of any leaf from where it hangs, degrees.
    pub largest_swing_deg: f64,
}

/// An episode's wall time, split: ray casting (rendering the cameras' depth and colour),
/// detection, HPIRC's planning (its thread's CPU time), physics (Rapier), the leaves' swings
/// (and the refits of the cameras' layer for them: what yielding leaves cost over fixed ones),
/// and the rest (the state machines, the audit, Bevy's scheduling and the episode loop).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WallSplit {
    pub ray_casting: f64,
    pub detection: f64,
    pub planning: f64,
    pub physics: f64,
    #[serde(default)]
    pub leaves: f64,
    #[serde(default)]
    pub mapping: f64,
    pub other: f64,
}

impl WallSplit {
    pub fn new(wall: f64, split: &crate::sim::TimeSplit, planning: f64) -> Self {
        let known = split.ray_casting_s + split.detection_s + planning + split.physics_s + split.leaves_s + split.mapping_s;
        WallSplit { ray_casting: split.ray_casting_s, detection: split.detection_s, planning, physics: split.physics_s, leaves: split.leaves_s, mapping: split.mapping_s, other: (wall - known).max(0.0) }
    }

    /// The parts, named, in order.
    pub fn parts(&self) -> [(&'static str, f64); 7] {
        [("ray casting", self.ray_casting), ("detection", self.detection), ("planning", self.planning), ("physics", self.physics), ("leaves", self.leaves), ("mapping", self.mapping), ("other", self.other)]
    }
}

/// A representation's memory, bytes ([`HarvestGraph::bytes`](crate::graph::HarvestGraph::bytes),
/// [`OccupancyMap::bytes`](crate::planning::occupancy::OccupancyMap::bytes)).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MemoryBytes {
    pub graph: usize,
    pub map: Option<usize>,
}

/// Contacts that began, counted by G's link, by what it touched (`wood`, `leaf`, `apple`, `bin`,
/// `ground`, `other_arm`), and by what G was doing (the edge kind it travelled, or `reach`,
/// `grasp`, `drop`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ContactCounts {
    pub total: u32,
    pub by_link: BTreeMap<String, u32>,
    pub by_touched: BTreeMap<String, u32>,
    pub by_activity: BTreeMap<String, u32>,
    /// Contacts with wood, by activity.
    pub wood_by_activity: BTreeMap<String, u32>,
    /// Contacts with wood, by link.
    #[serde(default)]
    pub wood_by_link: BTreeMap<String, u32>,
}

impl ContactCounts {
    pub fn add(&mut self, link: &str, touched: &str, activity: &str) {
        self.total += 1;
        *self.by_link.entry(link.to_owned()).or_default() += 1;
        *self.by_touched.entry(touched.to_owned()).or_default() += 1;
        *self.by_activity.entry(activity.to_owned()).or_default() += 1;
        if touched == "wood" {
            *self.wood_by_activity.entry(activity.to_owned()).or_default() += 1;
            *self.wood_by_link.entry(link.to_owned()).or_default() += 1;
        }
    }
}

/// What became of an apple: `picked`, `gone` (G re-detected it absent), `unreachable`,
/// `no_certified_approach`, `grasp_missed`, `knocked_off`, `dropped_outside_bin`,
/// `moved_by_hand` (in the viewer's sandbox), `out_of_time`, or `not_attempted`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fate {
    Picked,
    Gone,
    Unreachable,
    NoCertifiedApproach,
    GraspMissed,
    /// HPIRC found no path to it within its budget.
    HpircFailed,
    KnockedOff,
    DroppedOutsideBin,
    /// A person's hand in the viewer took it, threw it or knocked it off.
    MovedByHand,
    /// In C when the episode's time limit ran out, not yet reached.
    OutOfTime,
    NotAttempted,
}

/// An apple node of the graph, as reported.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NodeReport {
    pub node: usize,
    pub position: [f64; 3],
    pub ever_red: bool,
    pub ever_blue: bool,
    pub attempts: u32,
    /// The planner's outcome for it, if it has one.
    pub outcome: Option<String>,
}

/// One apple's ground truth and fate in an episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AppleOutcome {
    pub label: Option<String>,
    /// G could reach a pre-grasp pose in front of it and the grasp there.
    pub in_reach: bool,
    /// In reach, with an approach free of everything hard at the start (the truth's answer).
    #[serde(default)]
    pub accessible: bool,
    /// Its centre is in the field of view of G's start camera.
    pub in_grasp_start_view: bool,
    /// Share of it G's start camera sees.
    pub visible_from_grasp_start: f64,
    /// It came to rest in the bin.
    pub picked: bool,
    pub outcome: Fate,
    /// For `hpirc_failed`: how far HPIRC got with it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hpirc_stage: Option<HpircStage>,
    /// Why, in words.
    pub reason: String,
    /// The graph's apple nodes matched to it (the audit matches them; the planner never does).
    pub nodes: Vec<usize>,
}

impl AppleOutcome {
    /// Where it went, as the bench tallies it.
    pub fn whereabouts(&self) -> Whereabouts {
        Whereabouts { fate: self.outcome, hpirc_stage: self.hpirc_stage }
    }
}

/// Where an apple went, as the bench tallies it: its fate, and for `hpirc_failed` how far HPIRC
/// got. Written `picked`, `no_certified_approach`, `hpirc_failed.no_goal`; ordered as [`Fate`],
/// then by the stage reached.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Whereabouts {
    pub fate: Fate,
    pub hpirc_stage: Option<HpircStage>,
}

/// A unit enum's serde name.
fn serde_name<T: Serialize>(value: T) -> String {
    serde_json::to_value(value).ok().and_then(|v| v.as_str().map(str::to_owned)).unwrap_or_default()
}

impl fmt::Display for Whereabouts {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&serde_name(self.fate))?;
        match self.hpirc_stage {
            Some(stage) => write!(f, ".{}", serde_name(stage)),
            None => Ok(()),
        }
    }
}

impl std::str::FromStr for Whereabouts {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let named = |name: &str| serde_json::Value::String(name.to_owned());
        let (fate, stage) = s.split_once('.').map_or((s, None), |(f, st)| (f, Some(st)));
        let fate: Fate = serde_json::from_value(named(fate)).map_err(|_| format!("`{fate}` is no apple fate"))?;
        let hpirc_stage = stage.map(|st| serde_json::from_value(named(st)).map_err(|_| format!("`{st}` is no HPIRC stage"))).transpose()?;
        Ok(Whereabouts { fate, hpirc_stage })
    }
}

impl Serialize for Whereabouts {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for Whereabouts {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        String::deserialize(d)?.parse().map_err(serde::de::Error::custom)
    }
}

fn or_dash<T: fmt::Display>(v: &Option<T>) -> String {
    v.as_ref().map_or_else(|| "—".to_owned(), |v| v.to_string())
}

impl fmt::Display for RunReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "scene     {} (seed {}, strategy {}, leaves {})", self.scene, self.seed, self.strategy, self.leaves)?;
        writeln!(
            f,
            "apples    {} in scene, {} in reach ({} accessible), {} picked ({} of the accessible)",
            self.apples_total,
            or_dash(&self.apples_in_reach),
            self.apples_accessible,
            or_dash(&self.apples_picked),
            self.apples_accessible_picked
        )?;
        writeln!(f, "detected  {} red ({} in C), {} blue", or_dash(&self.apples_detected_red), self.apples_red_in_c, or_dash(&self.apples_detected_blue))?;
        let mut fates: BTreeMap<Fate, usize> = BTreeMap::new();
        for a in &self.apples {
            *fates.entry(a.outcome).or_default() += 1;
        }
        let fates: Vec<String> = fates.iter().map(|(k, n)| format!("{n} {}", serde_name(k))).collect();
        writeln!(f, "apples    {}", fates.join(", "))?;
        if let (Some(attempts), Some(successes)) = (self.hpirc_attempts, self.hpirc_successes) {
            let ms = self.planning_time_ms.as_ref().map_or(0.0, |p| p.total);
            writeln!(f, "hpirc     {successes} of {attempts} apples outside C joined to it, {ms:.0} ms planning (CPU)")?;
        }
        if self.hpirc_attempts.is_none()
            && let Some(p) = &self.planning_time_ms
        {
            writeln!(f, "planning  {} attempts, {:.0} ms (CPU)", p.per_attempt.len(), p.total)?;
        }
        let kb = |b: usize| b as f64 / 1024.0;
        match self.memory_bytes.map {
            Some(map) => writeln!(f, "memory    graph {:.1} kB, map {:.1} kB", kb(self.memory_bytes.graph), kb(map))?,
            None => writeln!(f, "memory    graph {:.1} kB", kb(self.memory_bytes.graph))?,
        }
        writeln!(f, "contacts  {} of G ({} with wood)", self.contacts.total, or_dash(&self.collisions))?;
        let l = &self.leaf_pushes;
        writeln!(f, "leaves    {} pushed aside ({} in pick attempts, {} to their limit), largest swing {:.0}°", l.total, l.in_pick_attempts, l.at_limit, l.largest_swing_deg)?;
        let s_wood = self.search_contacts.by_touched.get("wood").copied().unwrap_or(0);
        writeln!(f, "contacts  {} of S ({s_wood} with wood)", self.search_contacts.total)?;
        if let (Some((tick, first)), n) = (self.accounting_first_breaches.first(), self.accounting_breaches) {
            writeln!(f, "ACCOUNTING {n} breaches of the apple accounting; the first, at tick {tick}: {first}")?;
        }
        if let Some(row) = &self.row {
            writeln!(f, "row       {} trees, {:.1} m: {} picked, {:.0} an hour, {:.0} m of row an hour", row.trees, row.row_m, row.apples_picked, row.picked_per_hour, row.metres_per_hour)?;
            for b in &row.bays {
                let outcome = b.outcome.map_or("time ran out", |o| o.name());
                writeln!(f, "  bay {}   at {:.2} m ({:.2} m of row): {} picked in {:.1} s, {:.0} an hour, {}", b.stop, b.at_m, b.row_m, b.apples_picked, b.sim_time_s, b.picked_per_hour, outcome)?;
            }
        }
        writeln!(f, "time      {:.2} s simulated in {} ticks, {:.2} s wall", self.sim_time_s, self.ticks, self.wall_time_s)?;
        write!(f, "outcome   {}", self.outcome.name())
    }
}
