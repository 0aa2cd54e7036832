//! Episode metrics: the report `pomona run --json` prints (DESIGN.md §5). Pure: no Bevy.
//!
//! Fields the current build does not compute yet are `None`, printed as `null`, so that tools
//! reading the JSON see every key from the start and can tell "not measured" from zero.

pub mod ground_truth;

use std::collections::BTreeMap;
use std::fmt;

use serde::{Deserialize, Serialize};

/// How an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// No apple is left in the graph: every one found was picked or given up.
    Harvested,
    /// G picked all it could reach in C; blue apples remain for HPIRC (EXTEND).
    BlueApplesLeft,
    /// The scene's `max_sim_time_s` (or `--max-sim-time`) ran out.
    TimeLimit,
}

impl Outcome {
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Harvested => "harvested",
            Outcome::BlueApplesLeft => "blue_apples_left",
            Outcome::TimeLimit => "time_limit",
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
    pub apples_total: usize,
    pub apples_in_reach: Option<usize>,
    pub apples_picked: Option<usize>,
    pub apples_detected_red: Option<usize>,
    pub apples_detected_blue: Option<usize>,
    pub hpirc_attempts: Option<u32>,
    pub hpirc_successes: Option<u32>,
    pub planning_time_ms: Option<PlanningTime>,
    pub path_length_m: Option<f64>,
    /// Ground-truth contacts of G's links with branches.
    pub collisions: Option<u32>,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    /// Simulated seconds spent in each harvest state.
    pub state_time_s: Option<BTreeMap<String, f64>>,
    /// Simulated seconds per picked apple, from the end of SIMPLESCAN to the end of the episode.
    pub cycle_time_s: Option<f64>,
    pub outcome: Outcome,
    pub ticks: u64,
    /// Per apple, in scene order: ground truth and what became of it.
    pub apples: Vec<AppleOutcome>,
}

/// One apple's ground truth and fate in an episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AppleOutcome {
    pub label: Option<String>,
    /// G could reach a pre-grasp pose in front of it.
    pub in_reach: bool,
    /// Its centre is in the field of view of G's start camera.
    pub in_grasp_start_view: bool,
    /// Share of it G's start camera sees.
    pub visible_from_grasp_start: f64,
    /// It came to rest in the bin.
    pub picked: bool,
}

fn or_dash<T: fmt::Display>(v: &Option<T>) -> String {
    v.as_ref().map_or_else(|| "—".to_owned(), |v| v.to_string())
}

impl fmt::Display for RunReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "scene     {} (seed {}, strategy {})", self.scene, self.seed, self.strategy)?;
        writeln!(
            f,
            "apples    {} in scene, {} in reach, {} picked",
            self.apples_total,
            or_dash(&self.apples_in_reach),
            or_dash(&self.apples_picked)
        )?;
        writeln!(f, "detected  {} red, {} blue", or_dash(&self.apples_detected_red), or_dash(&self.apples_detected_blue))?;
        writeln!(f, "time      {:.2} s simulated in {} ticks, {:.2} s wall", self.sim_time_s, self.ticks, self.wall_time_s)?;
        write!(f, "outcome   {}", self.outcome.name())
    }
}
