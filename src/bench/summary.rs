//! The bench's rows and their summary. Pure: no Bevy. `summary.json` is computed from the rows
//! alone, so it can be recomputed from `results.csv`.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::metrics::{RunReport, Whereabouts};

/// Counts in one CSV cell, `key=n;key=n`.
mod packed_counts {
    use std::collections::BTreeMap;

    use serde::{Deserialize, Deserializer, Serializer};

    use crate::metrics::Whereabouts;

    pub fn serialize<S: Serializer>(counts: &BTreeMap<Whereabouts, u64>, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(&counts.iter().map(|(k, n)| format!("{k}={n}")).collect::<Vec<_>>().join(";"))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<BTreeMap<Whereabouts, u64>, D::Error> {
        let text = String::deserialize(d)?;
        text.split(';')
            .filter(|entry| !entry.is_empty())
            .map(|entry| {
                let (key, n) = entry.split_once('=').ok_or_else(|| format!("`{entry}` is not `where=count`"))?;
                Ok((key.parse()?, n.parse().map_err(|_| format!("`{n}` in `{entry}` is not a count"))?))
            })
            .collect::<Result<_, String>>()
            .map_err(serde::de::Error::custom)
    }
}

fn leaves_as_walls() -> String {
    "walls".into()
}

/// One episode, as a row of `results.csv`. Wall and CPU times (`wall_*`, `planning_time_ms`) are
/// the only columns that differ between runs of the same inputs.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Row {
    pub scene: String,
    pub seed: u64,
    pub strategy: String,
    /// The free-space check's leaf rule (`walls` in results written before there was a choice).
    #[serde(default = "leaves_as_walls")]
    pub leaves: String,
    /// The tree's kind (empty in results written before there were kinds).
    #[serde(default)]
    pub tree_kind: String,
    pub outcome: String,
    pub apples_total: usize,
    pub apples_in_reach: usize,
    /// Apples in reach with a hard-free approach, and of those the ones picked (0 in results
    /// written before they were counted).
    #[serde(default)]
    pub apples_accessible: usize,
    #[serde(default)]
    pub apples_accessible_picked: usize,
    pub apples_picked: usize,
    pub apples_detected_red: usize,
    pub apples_detected_blue: usize,
    pub apples_red_in_c: usize,
    /// Apples in reach that G or S detected.
    pub apples_in_reach_seen: usize,
    /// Where the apples in reach went, as `picked=2;hpirc_failed.no_goal=3` (empty in results
    /// written before it was recorded).
    #[serde(default, with = "packed_counts")]
    pub in_reach_whereabouts: BTreeMap<Whereabouts, u64>,
    pub search_frames: u32,
    pub pick_attempts: u32,
    pub pick_attempts_with_wood: u32,
    /// Leaves pushed aside: all, in pick attempts, to their limit; the largest swing (0 in
    /// results written before leaves yielded).
    #[serde(default)]
    pub leaf_pushes: u32,
    #[serde(default)]
    pub leaf_pushes_in_attempts: u32,
    #[serde(default)]
    pub leaf_pushes_at_limit: u32,
    #[serde(default)]
    pub largest_leaf_swing_deg: f64,
    /// Empty for strategies without HPIRC.
    pub hpirc_attempts: Option<u32>,
    pub hpirc_successes: Option<u32>,
    pub path_length_m: f64,
    /// G's contacts with wood.
    pub collisions: u32,
    pub contacts: u32,
    pub contacts_leaf: u32,
    pub contacts_apple: u32,
    pub contacts_other_arm: u32,
    pub search_contacts: u32,
    pub search_contacts_wood: u32,
    /// G's wood contacts by what G was doing (the edge kind it travelled, or reach, grasp, drop,
    /// stow).
    pub wood_scan: u32,
    pub wood_vantage: u32,
    pub wood_travelled: u32,
    pub wood_certified: u32,
    pub wood_reach: u32,
    pub wood_grasp: u32,
    pub wood_drop: u32,
    pub wood_idle: u32,
    /// Stowing for a row's drive, and carried on it.
    #[serde(default)]
    pub wood_stow: u32,
    pub sim_time_s: f64,
    pub ticks: u64,
    /// The time split: simulated seconds of scanning, and of everything after.
    pub scan_time_s: f64,
    pub harvest_time_s: f64,
    pub cycle_time_s: Option<f64>,
    pub wall_time_s: f64,
    /// The wall time split (`run --profile`): ray casting, detection, planning (HPIRC's, the
    /// oracle's or the map's), physics, the leaves' swings, mapping, and the rest.
    pub wall_ray_casting_s: f64,
    pub wall_detection_s: f64,
    pub wall_planning_s: f64,
    pub wall_physics_s: f64,
    #[serde(default)]
    pub wall_leaves_s: f64,
    /// Fusing frames into the occupancy map (`map`).
    #[serde(default)]
    pub wall_mapping_s: f64,
    pub wall_other_s: f64,
    /// HPIRC's CPU time per attempt, milliseconds, `;`-separated.
    pub planning_time_ms: String,
    pub accounting_breaches: u64,
    /// G's graph at the end, bytes.
    #[serde(default)]
    pub graph_bytes: u64,
    /// The occupancy map at the end (`map`), bytes.
    #[serde(default)]
    pub map_bytes: Option<u64>,
    /// G's wood contacts by link, `link=n;...`.
    #[serde(default)]
    pub wood_links: String,
}

impl Row {
    pub fn from_report(r: &RunReport) -> Self {
        let touched = |k: &str| r.contacts.by_touched.get(k).copied().unwrap_or(0);
        let wood = |k: &str| r.contacts.wood_by_activity.get(k).copied().unwrap_or(0);
        let scan = r.state_time_s.as_ref().and_then(|s| s.get("SIMPLESCAN").copied()).unwrap_or(0.0);
        Row {
            scene: r.scene.clone(),
            seed: r.seed,
            strategy: r.strategy.clone(),
            leaves: r.leaves.clone(),
            tree_kind: r.tree_kind.clone(),
            outcome: r.outcome.name().to_owned(),
            apples_total: r.apples_total,
            apples_in_reach: r.apples_in_reach.unwrap_or(0),
            apples_accessible: r.apples_accessible,
            apples_accessible_picked: r.apples_accessible_picked,
            apples_picked: r.apples_picked.unwrap_or(0),
            apples_detected_red: r.apples_detected_red.unwrap_or(0),
            apples_detected_blue: r.apples_detected_blue.unwrap_or(0),
            apples_red_in_c: r.apples_red_in_c,
            apples_in_reach_seen: r.apples_in_reach_seen,
            in_reach_whereabouts: r.apples.iter().filter(|a| a.in_reach).fold(BTreeMap::new(), |mut m, a| {
                *m.entry(a.whereabouts()).or_default() += 1;
                m
            }),
            search_frames: r.search_frames,
            pick_attempts: r.pick_attempts,
            pick_attempts_with_wood: r.pick_attempts_with_wood,
            leaf_pushes: r.leaf_pushes.total,
            leaf_pushes_in_attempts: r.leaf_pushes.in_pick_attempts,
            leaf_pushes_at_limit: r.leaf_pushes.at_limit,
            largest_leaf_swing_deg: r.leaf_pushes.largest_swing_deg,
            hpirc_attempts: r.hpirc_attempts,
            hpirc_successes: r.hpirc_successes,
            path_length_m: r.path_length_m.unwrap_or(0.0),
            collisions: r.collisions.unwrap_or(0),
            contacts: r.contacts.total,
            contacts_leaf: touched("leaf"),
            contacts_apple: touched("apple"),
            contacts_other_arm: touched("other_arm"),
            search_contacts: r.search_contacts.total,
            search_contacts_wood: r.search_contacts.by_touched.get("wood").copied().unwrap_or(0),
            wood_scan: wood("scan"),
            wood_vantage: wood("vantage"),
            wood_travelled: wood("travelled"),
            wood_certified: wood("certified"),
            wood_reach: wood("reach"),
            wood_grasp: wood("grasp"),
            wood_drop: wood("drop"),
            wood_idle: wood("idle"),
            wood_stow: wood("stow"),
            sim_time_s: r.sim_time_s,
            ticks: r.ticks,
            scan_time_s: scan,
            harvest_time_s: r.sim_time_s - scan,
            cycle_time_s: r.cycle_time_s,
            wall_time_s: r.wall_time_s,
            wall_ray_casting_s: r.time_split_s.ray_casting,
            wall_detection_s: r.time_split_s.detection,
            wall_planning_s: r.time_split_s.planning,
            wall_physics_s: r.time_split_s.physics,
            wall_leaves_s: r.time_split_s.leaves,
            wall_mapping_s: r.time_split_s.mapping,
            wall_other_s: r.time_split_s.other,
            planning_time_ms: r.planning_time_ms.as_ref().map_or_else(String::new, |p| p.per_attempt.iter().map(|t| format!("{t:.3}")).collect::<Vec<_>>().join(";")),
            accounting_breaches: r.accounting_breaches,
            graph_bytes: r.memory_bytes.graph as u64,
            map_bytes: r.memory_bytes.map.map(|b| b as u64),
            wood_links: r.contacts.wood_by_link.iter().map(|(link, n)| format!("{link}={n}")).collect::<Vec<_>>().join(";"),
        }
    }
}

/// `results.csv`, header first.
pub fn write_csv(rows: &[Row]) -> Result<String, csv::Error> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r)?;
    }
    let bytes = w.into_inner().map_err(|e| e.into_error())?;
    Ok(String::from_utf8(bytes).expect("the rows are UTF-8"))
}

/// `results.csv` read back.
pub fn rows_from_csv(text: &str) -> Result<Vec<Row>, csv::Error> {
    csv::Reader::from_reader(text.as_bytes()).deserialize().collect()
}

/// A proportion with its 95 % Wilson score interval.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rate {
    pub successes: u64,
    pub trials: u64,
    pub rate: Option<f64>,
    pub ci95: Option<[f64; 2]>,
}

impl Rate {
    pub fn new(successes: u64, trials: u64) -> Self {
        if trials == 0 {
            return Rate { successes, trials, rate: None, ci95: None };
        }
        let (n, p, z) = (trials as f64, successes as f64 / trials as f64, 1.959_963_984_540_054);
        let centre = (p + z * z / (2.0 * n)) / (1.0 + z * z / n);
        let half = z / (1.0 + z * z / n) * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
        // At 0 and at n the bound is exactly 0 or 1; rounding would leave a hair of it.
        let lo = if successes == 0 { 0.0 } else { (centre - half).max(0.0) };
        let hi = if successes == trials { 1.0 } else { (centre + half).min(1.0) };
        Rate { successes, trials, rate: Some(p), ci95: Some([lo, hi]) }
    }
}

/// Median and 95th percentile (nearest rank), `None` for no values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    pub n: usize,
    pub median: Option<f64>,
    pub p95: Option<f64>,
}

impl Spread {
    pub fn of(mut values: Vec<f64>) -> Self {
        values.sort_by(f64::total_cmp);
        let rank = |q: f64| values.get(((q * values.len() as f64).ceil() as usize).saturating_sub(1)).copied();
        Spread { n: values.len(), median: rank(0.5), p95: rank(0.95) }
    }
}

/// One strategy with one leaf rule on one scene, over its episodes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub strategy: String,
    pub leaves: String,
    pub scene: String,
    /// The scene's tree kind (its episodes'; empty for results without one).
    pub tree_kind: String,
    pub episodes: usize,
    /// Picked / in reach, pooled over the episodes, with its Wilson interval.
    pub harvest_rate: Rate,
    /// Accessible apples picked / accessible (in reach, with a hard-free approach), pooled.
    pub accessible_harvest_rate: Rate,
    /// Accessible / in reach, pooled.
    pub accessible_share: Rate,
    /// Apples in reach that G or S detected / in reach, pooled.
    pub coverage: Rate,
    /// Where the apples in reach went, pooled.
    pub in_reach_whereabouts: BTreeMap<Whereabouts, u64>,
    /// Frames S took per episode.
    pub search_frames_per_episode: f64,
    /// Joined / tried, pooled; `None` for strategies without HPIRC.
    pub hpirc_success_rate: Option<Rate>,
    pub planning_time_ms: Spread,
    /// All of G's contacts (wood, leaves, apples, bin, ground, the other arm) per episode.
    pub contacts_per_episode: f64,
    pub wood_contacts_per_episode: f64,
    pub search_wood_contacts_per_episode: f64,
    /// REACHGRAB attempts in which G touched wood / all attempts, pooled.
    pub pick_attempts_with_wood: Rate,
    /// Leaves pushed aside in pick attempts per attempt, pooled; those pushed to their limit
    /// (the link went through) per episode; the largest swing of any leaf, degrees.
    pub leaf_pushes_per_attempt: Option<f64>,
    pub leaf_pushes_at_limit_per_episode: f64,
    pub largest_leaf_swing_deg: f64,
    /// G's TCP path length per episode, metres.
    pub path_length_m: Spread,
    /// G's TCP path per picked apple over the oracle's on the same scene and seed, for the
    /// episodes where both picked some: absent when the oracle was not run.
    pub path_vs_oracle: Option<Spread>,
    pub cycle_time_s: Spread,
    pub wall_time_s_per_episode: f64,
    /// G's graph at the end of an episode, bytes: median and p95 over the episodes.
    pub graph_bytes: Spread,
    /// The occupancy map at the end of an episode, bytes, where the strategy keeps one.
    pub map_bytes: Option<Spread>,
    /// G's wood contacts by link, over all the episodes.
    pub wood_by_link: BTreeMap<String, u64>,
}

impl Summary {
    /// The strategy as plots and tables name it: its name, with `, leaves as walls` for that rule.
    pub fn label(&self) -> String {
        if self.leaves == "walls" { format!("{}, leaves as walls", self.strategy) } else { self.strategy.clone() }
    }

    /// The scene as report tables name it: its path, and its tree kind where known.
    pub fn scene_cell(&self) -> String {
        if self.tree_kind.is_empty() { format!("`{}`", self.scene) } else { format!("`{}` ({})", self.scene, self.tree_kind) }
    }
}

/// The summary of `rows`, per strategy, leaf rule and scene, in that order. The path cost is
/// set against the oracle's with the same leaf rule.
pub fn summarize(rows: &[Row]) -> Vec<Summary> {
    let per_apple = |r: &Row| (r.apples_picked > 0).then(|| r.path_length_m / r.apples_picked as f64);
    let oracle: BTreeMap<(&str, &str, u64), f64> = rows.iter().filter(|r| r.strategy == "oracle").filter_map(|r| Some(((r.scene.as_str(), r.leaves.as_str(), r.seed), per_apple(r)?))).collect();
    let ran_oracle = rows.iter().any(|r| r.strategy == "oracle");
    let mut groups: BTreeMap<(String, String, String), Vec<&Row>> = BTreeMap::new();
    for r in rows {
        groups.entry((r.strategy.clone(), r.leaves.clone(), r.scene.clone())).or_default().push(r);
    }
    groups
        .into_iter()
        .map(|((strategy, leaves, scene), rows)| {
            let n = rows.len();
            let sum = |f: &dyn Fn(&Row) -> u64| rows.iter().map(|r| f(r)).sum::<u64>();
            let mean = |f: &dyn Fn(&Row) -> f64| rows.iter().map(|r| f(r)).sum::<f64>() / n as f64;
            let hpirc = rows.iter().all(|r| r.hpirc_attempts.is_some()).then(|| {
                Rate::new(sum(&|r| r.hpirc_successes.unwrap_or(0) as u64), sum(&|r| r.hpirc_attempts.unwrap_or(0) as u64))
            });
            let times: Vec<f64> = rows.iter().flat_map(|r| r.planning_time_ms.split(';').filter_map(|t| t.parse().ok())).collect();
            Summary {
                strategy,
                leaves,
                tree_kind: rows[0].tree_kind.clone(),
                scene,
                episodes: n,
                harvest_rate: Rate::new(sum(&|r| r.apples_picked as u64), sum(&|r| r.apples_in_reach as u64)),
                accessible_harvest_rate: Rate::new(sum(&|r| r.apples_accessible_picked as u64), sum(&|r| r.apples_accessible as u64)),
                accessible_share: Rate::new(sum(&|r| r.apples_accessible as u64), sum(&|r| r.apples_in_reach as u64)),
                coverage: Rate::new(sum(&|r| r.apples_in_reach_seen as u64), sum(&|r| r.apples_in_reach as u64)),
                in_reach_whereabouts: rows.iter().flat_map(|r| &r.in_reach_whereabouts).fold(BTreeMap::new(), |mut m, (k, n)| {
                    *m.entry(*k).or_default() += n;
                    m
                }),
                search_frames_per_episode: mean(&|r| r.search_frames as f64),
                hpirc_success_rate: hpirc,
                planning_time_ms: Spread::of(times),
                contacts_per_episode: mean(&|r| r.contacts as f64),
                wood_contacts_per_episode: mean(&|r| r.collisions as f64),
                search_wood_contacts_per_episode: mean(&|r| r.search_contacts_wood as f64),
                pick_attempts_with_wood: Rate::new(sum(&|r| r.pick_attempts_with_wood as u64), sum(&|r| r.pick_attempts as u64)),
                leaf_pushes_per_attempt: (sum(&|r| r.pick_attempts as u64) > 0).then(|| sum(&|r| r.leaf_pushes_in_attempts as u64) as f64 / sum(&|r| r.pick_attempts as u64) as f64),
                leaf_pushes_at_limit_per_episode: mean(&|r| r.leaf_pushes_at_limit as f64),
                largest_leaf_swing_deg: rows.iter().map(|r| r.largest_leaf_swing_deg).fold(0.0, f64::max),
                path_length_m: Spread::of(rows.iter().map(|r| r.path_length_m).collect()),
                path_vs_oracle: ran_oracle.then(|| Spread::of(rows.iter().filter_map(|r| Some(per_apple(r)? / oracle.get(&(r.scene.as_str(), r.leaves.as_str(), r.seed))?)).collect())),
                cycle_time_s: Spread::of(rows.iter().filter_map(|r| r.cycle_time_s).collect()),
                wall_time_s_per_episode: mean(&|r| r.wall_time_s),
                graph_bytes: Spread::of(rows.iter().map(|r| r.graph_bytes as f64).collect()),
                map_bytes: rows.iter().all(|r| r.map_bytes.is_some()).then(|| Spread::of(rows.iter().filter_map(|r| r.map_bytes.map(|b| b as f64)).collect())),
                wood_by_link: rows.iter().flat_map(|r| r.wood_links.split(';').filter_map(|kv| kv.split_once('='))).fold(BTreeMap::new(), |mut m, (link, n)| {
                    *m.entry(link.to_owned()).or_default() += n.parse::<u64>().unwrap_or(0);
                    m
                }),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wilson_interval_matches_published_values() {
        // 8 of 10: 0.8, interval (0.490, 0.943) (Wilson, 1927; as tabulated by Newcombe, 1998).
        let r = Rate::new(8, 10);
        let [lo, hi] = r.ci95.unwrap();
        assert!((lo - 0.4902).abs() < 1e-3 && (hi - 0.9433).abs() < 1e-3, "{lo} {hi}");
        // 0 of 20 still has an upper bound above zero.
        let [lo, hi] = Rate::new(0, 20).ci95.unwrap();
        assert_eq!(lo, 0.0);
        assert!((hi - 0.1611).abs() < 1e-3, "{hi}");
        assert_eq!(Rate::new(0, 0).rate, None);
    }

    #[test]
    fn path_cost_is_per_apple_against_the_oracle_on_the_same_tree() {
        let row = |strategy: &str, seed: u64, picked: usize, path: f64| Row {
            scene: "scenes/orchard.ron".into(),
            seed,
            strategy: strategy.into(),
            apples_picked: picked,
            path_length_m: path,
            ..Default::default()
        };
        // Seed 0: hpirc 12 m for 3 apples against the oracle's 8 m for 4: 4/2 = 2. Seed 1: the
        // oracle picked nothing, so there is nothing to compare. Seed 2: hpirc picked nothing.
        let rows = [row("oracle", 0, 4, 8.0), row("hpirc", 0, 3, 12.0), row("oracle", 1, 0, 5.0), row("hpirc", 1, 2, 6.0), row("oracle", 2, 2, 4.0), row("hpirc", 2, 0, 9.0)];
        let summaries = summarize(&rows);
        let of = |strategy: &str| summaries.iter().find(|s| s.strategy == strategy).unwrap().path_vs_oracle.clone().unwrap();
        assert_eq!((of("hpirc").n, of("hpirc").median), (1, Some(2.0)));
        assert_eq!((of("oracle").n, of("oracle").median), (2, Some(1.0)));
        let without: Vec<Row> = rows.iter().filter(|r| r.strategy != "oracle").cloned().collect();
        assert_eq!(summarize(&without)[0].path_vs_oracle, None, "the oracle was not run");
    }

    #[test]
    fn where_the_apples_went_round_trips_through_the_csv_and_pools() {
        let key = |s: &str| s.parse::<Whereabouts>().unwrap();
        let row = |seed: u64, counts: &[(&str, u64)]| Row {
            scene: "scenes/orchard.ron".into(),
            seed,
            strategy: "hpirc".into(),
            in_reach_whereabouts: counts.iter().map(|&(k, n)| (key(k), n)).collect(),
            ..Default::default()
        };
        let rows = vec![row(0, &[("picked", 2), ("hpirc_failed.no_goal", 3)]), row(1, &[("hpirc_failed.no_goal", 1), ("hpirc_failed.not_seen", 5)])];
        let csv = write_csv(&rows).unwrap();
        assert!(csv.contains("picked=2;hpirc_failed.no_goal=3"), "{csv}");
        assert_eq!(rows_from_csv(&csv).unwrap(), rows);
        let pooled = &summarize(&rows)[0].in_reach_whereabouts;
        assert_eq!(pooled.iter().map(|(k, n)| (k.to_string(), *n)).collect::<Vec<_>>(), [("picked".to_owned(), 2), ("hpirc_failed.not_seen".to_owned(), 5), ("hpirc_failed.no_goal".to_owned(), 4)], "the fates' order, then the stage reached");
        let err = rows_from_csv(&csv.replace("no_goal=3", "lost=3")).unwrap_err().to_string();
        assert!(err.contains("`lost` is no HPIRC stage"), "{err}");
        let err = rows_from_csv(&csv.replace("picked=2", "picked")).unwrap_err().to_string();
        assert!(err.contains("`picked` is not `where=count`"), "{err}");
        // Results written before the column was recorded still read, with nothing in it.
        let mut reader = csv::Reader::from_reader(csv.as_bytes());
        let column = reader.headers().unwrap().iter().position(|h| h == "in_reach_whereabouts").unwrap();
        let drop_column = |record: &csv::StringRecord| record.iter().enumerate().filter(|(i, _)| *i != column).map(|(_, f)| f.to_owned()).collect::<Vec<_>>();
        let mut old = csv::Writer::from_writer(Vec::new());
        old.write_record(drop_column(reader.headers().unwrap())).unwrap();
        for record in reader.records() {
            old.write_record(drop_column(&record.unwrap())).unwrap();
        }
        let old = String::from_utf8(old.into_inner().unwrap()).unwrap();
        assert!(rows_from_csv(&old).unwrap().iter().all(|r| r.in_reach_whereabouts.is_empty()));
    }

    #[test]
    fn spreads_take_the_nearest_rank() {
        let s = Spread::of((1..=20).map(f64::from).collect());
        assert_eq!((s.median, s.p95), (Some(10.0), Some(19.0)));
        assert_eq!(Spread::of(vec![]).median, None);
    }
}
