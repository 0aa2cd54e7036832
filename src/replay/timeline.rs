//! A recording as a timeline to play and scrub: the state at any tick from the records alone
//! (never by simulating again). The arms' joints are in every tick's record; the apples' poses
//! and the graph are kept at a keyframe every [`KEYFRAME_TICKS`] ticks, so the state at any tick
//! is a keyframe and at most that many records after it. Pure: no Bevy.

use std::collections::BTreeMap;

use serde_json::Value;

use super::{ArmRecord, Recording};
use crate::planning::hpirc::{LatestTrees, TreeGrowth};

/// Ticks between keyframes: two simulated seconds.
pub const KEYFRAME_TICKS: usize = 120;

/// An apple's pose: translation, rotation (x, y, z, w).
pub type ApplePose = ([f32; 3], [f32; 4]);

/// The harvest graph as the events build it: node → (kind, position), and (a, b) → (edge kind,
/// provenance); and S's trees.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GraphView {
    pub nodes: BTreeMap<u64, (String, [f64; 3])>,
    pub edges: BTreeMap<(u64, u64), (String, String)>,
    /// S's trees for the apple node it grew them for last.
    pub trees: LatestTrees,
}

impl GraphView {
    /// Takes in one event; returns whether the graph changed.
    pub fn apply(&mut self, event: &Value) -> bool {
        let field = |k: &str| event.get(k);
        match field("event").and_then(Value::as_str) {
            Some("node") => {
                let position = field("position").and_then(|p| serde_json::from_value::<[f64; 3]>(p.clone()).ok());
                if let (Some(n), Some(kind), Some(p)) = (field("node").and_then(Value::as_u64), field("kind").and_then(Value::as_str), position) {
                    self.nodes.insert(n, (kind.to_owned(), p));
                    return true;
                }
            }
            Some("edge") => {
                if let (Some(a), Some(b), Some(kind)) = (field("a").and_then(Value::as_u64), field("b").and_then(Value::as_u64), field("kind").and_then(Value::as_str)) {
                    let provenance = field("provenance").and_then(Value::as_str).unwrap_or("").to_owned();
                    // A certified approach to a blue apple: HPIRC joined it, and it turned red.
                    if kind == "visibility"
                        && provenance.contains("certified")
                        && let Some(node) = self.nodes.get_mut(&b)
                        && node.0 == "blue_apple"
                    {
                        node.0 = "red_apple".into();
                    }
                    self.edges.insert((a, b), (kind.to_owned(), provenance));
                    return true;
                }
            }
            Some("hpirc_view") => {
                let growth = field("trees").and_then(|t| serde_json::from_value::<TreeGrowth>(t.clone()).ok());
                if let (Some(n), Some(growth)) = (field("node").and_then(Value::as_u64), growth) {
                    self.trees.grow(n as usize, &growth);
                    return true;
                }
            }
            // A row's platform set off: the arcs bound to the old stop's joints go
            // (`HarvestGraph::platform_moved`).
            Some("platform") if field("arrived").and_then(Value::as_bool) == Some(false) => {
                let before = self.edges.len();
                self.edges.retain(|_, (kind, provenance)| !(kind == "connectivity" && (provenance == "scan" || provenance == "travelled")));
                return self.edges.len() != before;
            }
            Some("outcome") => {
                let outcome = event.pointer("/outcome/outcome").and_then(Value::as_str);
                if let (Some(n), Some("released" | "gone")) = (field("node").and_then(Value::as_u64), outcome)
                    && let Some(node) = self.nodes.get_mut(&n)
                {
                    node.0 = "position".into();
                    return true;
                }
            }
            _ => {}
        }
        false
    }
}

/// Everything shown at one tick.
#[derive(Clone, Debug, PartialEq)]
pub struct Moment {
    /// Index into the recording's ticks, and the tick number.
    pub index: usize,
    pub tick: u64,
    pub arms: Vec<ArmRecord>,
    /// In scene order.
    pub apples: Vec<ApplePose>,
    pub graph: GraphView,
    /// G's and S's states after the tick.
    pub grasp_state: String,
    pub search_state: String,
    /// Apples at rest in the bin by then.
    pub picked: usize,
    /// The leaves swung aside then: their turn about the petiole (x, y, z, w), by scene index.
    pub leaves: Swings,
    /// Where a row's platform was then, metres along the row.
    pub platform_m: f64,
}

/// Leaves swung aside: their turn about the petiole (x, y, z, w), by scene index.
pub type Swings = BTreeMap<usize, [f32; 4]>;

#[derive(Clone, Debug)]
struct Keyframe {
    apples: Vec<ApplePose>,
    graph: GraphView,
    leaves: Swings,
}

/// A recording with its keyframes and, per tick, both machines' states and the apples picked.
pub struct Timeline {
    pub recording: Recording,
    keyframes: Vec<Keyframe>,
    states: Vec<(u16, u16, u16)>,
    state_names: Vec<String>,
    /// Every push of a branch, in order: (tick index, (branch, turn)).
    turns: Vec<(usize, (usize, [f32; 4]))>,
    /// Every move of the platform, in order: (tick index, metres along the row).
    platform: Vec<(usize, f64)>,
}

impl Timeline {
    /// `apples`: every apple's pose at the start, in scene order.
    pub fn new(recording: Recording, apples: Vec<ApplePose>) -> Self {
        let mut keyframes = Vec::with_capacity(recording.ticks.len() / KEYFRAME_TICKS + 1);
        let (mut apples, mut graph, mut leaves) = (apples, GraphView::default(), Swings::new());
        let mut names: Vec<String> = vec![String::new()];
        let id = |names: &mut Vec<String>, s: &str| names.iter().position(|n| n == s).unwrap_or_else(|| {
            names.push(s.to_owned());
            names.len() - 1
        }) as u16;
        let (mut g, mut s, mut picked) = (0u16, 0u16, 0u16);
        let mut states = Vec::with_capacity(recording.ticks.len());
        let mut turns = Vec::new();
        let mut platform = Vec::new();
        for (k, tick) in recording.ticks.iter().enumerate() {
            platform.extend(tick.platform_m.map(|at| (k, at)));
            turns.extend(tick.branch_turns().into_iter().map(|t| (k, t)));
            if k % KEYFRAME_TICKS == 0 {
                keyframes.push(Keyframe { apples: apples.clone(), graph: graph.clone(), leaves: leaves.clone() });
            }
            apply(tick, &mut apples, &mut graph, &mut leaves);
            for e in &tick.events {
                match e.get("event").and_then(Value::as_str) {
                    Some("state") => g = id(&mut names, e["to"].as_str().unwrap_or("")),
                    Some("search_state") => s = id(&mut names, e["to"].as_str().unwrap_or("")),
                    Some("rest") if e["in_bin"].as_bool() == Some(true) => picked += 1,
                    _ => {}
                }
            }
            states.push((g, s, picked));
        }
        Self { recording, keyframes, states, state_names: names, turns, platform }
    }

    /// Ticks recorded.
    pub fn len(&self) -> usize {
        self.recording.ticks.len()
    }

    pub fn is_empty(&self) -> bool {
        self.recording.ticks.is_empty()
    }

    /// The branches a hand pushed, up to and with tick index `k`, in order: (branch, turn), as
    /// `world::hand` made them (see `scene::bend`).
    pub fn branch_turns(&self, k: usize) -> &[(usize, (usize, [f32; 4]))] {
        &self.turns[..self.turns.partition_point(|(i, _)| *i <= k)]
    }

    /// The state after tick index `k` (clamped to the last): its keyframe, then at most
    /// [`KEYFRAME_TICKS`] records.
    pub fn moment(&self, k: usize) -> Option<Moment> {
        let k = k.min(self.len().checked_sub(1)?);
        let key = &self.keyframes[k / KEYFRAME_TICKS];
        let (mut apples, mut graph, mut leaves) = (key.apples.clone(), key.graph.clone(), key.leaves.clone());
        for tick in &self.recording.ticks[k / KEYFRAME_TICKS * KEYFRAME_TICKS..=k] {
            apply(tick, &mut apples, &mut graph, &mut leaves);
        }
        let (g, s, picked) = self.states[k];
        let tick = &self.recording.ticks[k];
        Some(Moment {
            index: k,
            tick: tick.tick,
            arms: tick.arms.clone(),
            apples,
            graph,
            grasp_state: self.state_names[g as usize].clone(),
            search_state: self.state_names[s as usize].clone(),
            picked: picked as usize,
            leaves,
            platform_m: self.platform[..self.platform.partition_point(|(i, _)| *i <= k)].last().map_or(0.0, |p| p.1),
        })
    }

    /// The contacts that began within `window` tick indices up to and with `k`, where the event
    /// says where (recordings before contact points were logged do not): (tick index, point,
    /// whether it was wood). An arm's base on its own pedestal is left out.
    pub fn contacts_near(&self, k: usize, window: usize) -> Vec<(usize, [f32; 3], bool)> {
        let ticks = &self.recording.ticks;
        let end = k.min(ticks.len().saturating_sub(1));
        (k.saturating_sub(window)..=end)
            .flat_map(|i| ticks[i].events.iter().map(move |e| (i, e)))
            .filter(|(_, e)| e.get("event").and_then(Value::as_str) == Some("contact") && e.get("with").and_then(Value::as_str) != Some("pedestal"))
            .filter_map(|(i, e)| {
                let p: Vec<f32> = e.get("point")?.as_array()?.iter().filter_map(|x| x.as_f64().map(|x| x as f32)).collect();
                let point: [f32; 3] = p.try_into().ok()?;
                Some((i, point, e.get("with").and_then(Value::as_str) == Some("wood")))
            })
            .collect()
    }

    /// The first tick index after `from` with an event of `kind` (`grasp`, `hpirc`, `contact`,
    /// `state`, ...), if any.
    pub fn next_event(&self, from: usize, kind: &str) -> Option<usize> {
        self.recording.ticks.iter().enumerate().skip(from + 1).find(|(_, t)| t.events.iter().any(|e| e.get("event").and_then(Value::as_str) == Some(kind))).map(|(k, _)| k)
    }
}

/// One tick's record applied to the apples, the graph and the leaves.
fn apply(tick: &super::TickRecord, apples: &mut [ApplePose], graph: &mut GraphView, leaves: &mut Swings) {
    for b in &tick.bodies {
        if let Some(a) = apples.get_mut(b.apple) {
            *a = (b.translation, b.rotation);
        }
    }
    for l in &tick.leaves {
        if l.swing == [0.0, 0.0, 0.0, 1.0] {
            leaves.remove(&l.leaf);
        } else {
            leaves.insert(l.leaf, l.swing);
        }
    }
    for e in &tick.events {
        graph.apply(e);
    }
}

#[cfg(test)]
mod tests {
    use super::super::{BodyRecord, Header, LeafRecord, TickRecord};
    use super::*;
    use crate::planning::hpirc::{GrownNodes, TreesView};
    use serde_json::json;

    fn recording(n: u64) -> Recording {
        let header = Header { format: 1, pomona: "test".into(), scene_path: "s".into(), scene_ron: String::new(), seed: 0, strategy: "hpirc".into(), max_sim_time_s: 1.0, timestep_s: 1.0 / 60.0, stopped_after_tick: None };
        let ticks = (0..n)
            .map(|t| {
                let mut events = vec![];
                if t == 5 {
                    events.push(json!({"event": "node", "node": 1, "kind": "blue_apple", "position": [0.0, 0.0, 1.0]}));
                }
                if t == 200 || t == 260 {
                    let from = if t == 200 { 0 } else { 2 };
                    let growth = TreeGrowth { start: GrownNodes { from, nodes: vec![([t as f64, 0.0, 0.0], from.checked_sub(1)), ([t as f64, 1.0, 0.0], Some(from))] }, ..TreeGrowth::default() };
                    events.push(json!({"event": "hpirc_view", "node": 1, "view": from / 2, "trees": growth}));
                }
                if t == 300 {
                    events.push(json!({"event": "edge", "a": 0, "b": 1, "kind": "visibility", "provenance": "approach certified (hpirc)"}));
                    events.push(json!({"event": "state", "from": "EXTEND", "to": "CONTINUE"}));
                }
                if t == 400 {
                    events.push(json!({"event": "rest", "apple": 0, "in_bin": true}));
                }
                // Apple 0 moves every 7th tick; leaf 3 swings from tick 100 and is back at rest at 290.
                let bodies = if t % 7 == 0 { vec![BodyRecord { apple: 0, translation: [t as f32, 0.0, 0.0], rotation: [0.0, 0.0, 0.0, 1.0] }] } else { vec![] };
                let leaves = match t {
                    100..290 if t % 3 == 0 => vec![LeafRecord { leaf: 3, swing: [0.0, (t as f32 / 1000.0).sin(), 0.0, (t as f32 / 1000.0).cos()] }],
                    290 => vec![LeafRecord { leaf: 3, swing: [0.0, 0.0, 0.0, 1.0] }],
                    _ => vec![],
                };
                TickRecord { tick: t, arms: vec![], bodies, leaves, platform_m: None, events, checksum: 0 }
            })
            .collect();
        Recording { header, ticks }
    }

    #[test]
    fn a_moment_is_the_records_up_to_it_whatever_keyframe_it_starts_from() {
        let timeline = Timeline::new(recording(1000), vec![([9.0; 3], [0.0, 0.0, 0.0, 1.0]); 2]);
        let (mut apples, mut graph, mut leaves) = (vec![([9.0; 3], [0.0, 0.0, 0.0, 1.0]); 2], GraphView::default(), Swings::new());
        for (k, tick) in timeline.recording.ticks.iter().enumerate() {
            apply(tick, &mut apples, &mut graph, &mut leaves);
            if k % 37 == 0 || k % KEYFRAME_TICKS == 0 || k % KEYFRAME_TICKS == KEYFRAME_TICKS - 1 {
                let m = timeline.moment(k).unwrap();
                assert_eq!((&m.apples, &m.graph, &m.leaves), (&apples, &graph, &leaves), "tick {k}");
            }
        }
        let m = timeline.moment(350).unwrap();
        assert_eq!(m.apples[0].0[0], 350.0);
        assert_eq!(m.graph.nodes[&1].0, "red_apple", "joined at tick 300");
        assert_eq!((m.grasp_state.as_str(), m.picked), ("CONTINUE", 0));
        assert_eq!(timeline.moment(400).unwrap().picked, 1);
        assert_eq!(timeline.moment(5000).unwrap().index, 999, "clamped to the end");
        assert_eq!(timeline.moment(4).unwrap().graph.nodes.len(), 0);
        // Both views' nodes, in one tree: the second view's root hangs from the first's leaf.
        let (node, trees) = m.graph.trees.0.clone().unwrap();
        assert_eq!((node, trees.start.len(), TreesView::edges(&trees.start).count()), (1, 4, 3));
        assert!(timeline.moment(230).unwrap().graph.trees.view().unwrap().start.len() == 2);
    }

    #[test]
    fn contacts_near_a_tick_are_those_that_began_in_the_window_before_it_with_a_point() {
        let mut rec = recording(100);
        rec.ticks[40].events.push(json!({"event": "contact", "arm": "grasp", "with": "wood", "part": "branch 3", "point": [0.5, 0.25, 1.0]}));
        rec.ticks[42].events.push(json!({"event": "contact", "arm": "grasp", "with": "leaf", "part": "leaf 1", "point": [0.0, 0.0, 0.5]}));
        rec.ticks[42].events.push(json!({"event": "contact", "arm": "grasp", "with": "other_arm", "part": "search arm wrist_1_link", "point": null}));
        rec.ticks[43].events.push(json!({"event": "contact", "arm": "grasp", "with": "pedestal", "part": "pedestal 0", "point": [0.5, 0.0, 0.6]}));
        let timeline = Timeline::new(rec, vec![]);
        assert_eq!(timeline.contacts_near(45, 10), vec![(40, [0.5, 0.25, 1.0], true), (42, [0.0, 0.0, 0.5], false)]);
        assert_eq!(timeline.contacts_near(41, 1), vec![(40, [0.5, 0.25, 1.0], true)]);
        assert_eq!(timeline.contacts_near(39, 10), vec![]);
        assert_eq!(timeline.contacts_near(60, 10), vec![]);
        assert_eq!(timeline.contacts_near(5000, 10000).len(), 2, "clamped to the end");
    }

    #[test]
    fn next_event_finds_the_next_tick_of_a_kind() {
        let timeline = Timeline::new(recording(1000), vec![]);
        assert_eq!(timeline.next_event(0, "state"), Some(300));
        assert_eq!(timeline.next_event(300, "state"), None);
        assert_eq!(timeline.next_event(0, "rest"), Some(400));
    }
}
