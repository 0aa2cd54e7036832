//! `report.md`: the summary as tables, the plots, and the cycle times beside published robots'.
//! Pure: no Bevy.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write;

use super::manifest::Manifest;
use super::summary::{Rate, Spread, Summary};
use crate::graph::HpircStage;
use crate::metrics::{Fate, Whereabouts};

/// A harvesting robot's published cycle time, as cited in the README's table.
pub struct Published {
    pub robot: &'static str,
    pub citation: &'static str,
    pub seconds: f64,
    pub success: &'static str,
}

/// Field figures from the papers' abstracts (README, "Published cycle times").
pub const PUBLISHED_CYCLE_TIMES: &[Published] = &[
    Published {
        robot: "Silwal et al. 2017",
        citation: "Design, integration, and field evaluation of a robotic apple harvester. J. Field Robotics 34(6), 1140–1159",
        seconds: 6.0,
        success: "84 % of attempted fruit",
    },
    Published {
        robot: "Bulanon & Kataoka 2010",
        citation: "Fruit detection system and an end effector for robotic harvesting of Fuji apples. CIGR Journal 12(1), 203–210",
        seconds: 7.1,
        success: "over 90 % detached (end effector test)",
    },
    Published {
        robot: "Hohimer et al. 2019",
        citation: "Design and field evaluation of a robotic apple harvesting system with a 3D-printed soft-robotic end-effector. Trans. ASABE",
        seconds: 7.3,
        success: "67 % of attempted fruit",
    },
];

fn rate(r: &Rate) -> String {
    match (r.rate, r.ci95) {
        (Some(p), Some([lo, hi])) => format!("{:.0} % ({}/{}; {:.0}–{:.0} %)", p * 100.0, r.successes, r.trials, lo * 100.0, hi * 100.0),
        _ => format!("— (0/{})", r.trials),
    }
}

fn spread(s: &Spread, digits: usize) -> String {
    match (s.median, s.p95) {
        (Some(m), Some(p)) => format!("{m:.digits$} / {p:.digits$}"),
        _ => "—".to_owned(),
    }
}

/// The results per tree kind: every scene of a procedural kind (a row of fruiting walls beside
/// the single wall) pooled, per strategy and leaf rule; explicit trees are each their own and
/// stay out. Only where some kind has more than one scene, or there are several kinds:
/// otherwise it repeats the table above.
fn kinds_table(md: &mut String, summaries: &[Summary]) {
    let mut kinds: BTreeMap<(&str, String), Vec<&Summary>> = BTreeMap::new();
    for s in summaries.iter().filter(|s| !s.tree_kind.is_empty() && s.tree_kind != "explicit") {
        kinds.entry((s.tree_kind.as_str(), s.label())).or_default().push(s);
    }
    let scenes_per_kind = |kind: &str| summaries.iter().filter(|s| s.tree_kind == kind).map(|s| &s.scene).collect::<BTreeSet<_>>().len();
    let distinct: BTreeSet<&str> = kinds.keys().map(|k| k.0).collect();
    if distinct.len() < 2 && !distinct.iter().any(|k| scenes_per_kind(k) > 1) {
        return;
    }
    let _ = writeln!(md, "Per tree kind, the scenes of each kind pooled:\n");
    let _ = writeln!(md, "| tree kind | strategy | scenes | episodes | harvest rate | accessible / in reach | picked / accessible | pick attempts touching wood |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|");
    let pooled = |list: &[&Summary], f: &dyn Fn(&Summary) -> &Rate| Rate::new(list.iter().map(|s| f(s).successes).sum(), list.iter().map(|s| f(s).trials).sum());
    for ((kind, label), list) in &kinds {
        let _ = writeln!(
            md,
            "| {kind} | {label} | {} | {} | {} | {} | {} | {} |",
            list.len(),
            list.iter().map(|s| s.episodes).sum::<usize>(),
            rate(&pooled(list, &|s| &s.harvest_rate)),
            rate(&pooled(list, &|s| &s.accessible_share)),
            rate(&pooled(list, &|s| &s.accessible_harvest_rate)),
            rate(&pooled(list, &|s| &s.pick_attempts_with_wood)),
        );
    }
    let _ = writeln!(md);
}

/// Where the apples in reach went, per scene and strategy; nothing for results that did not
/// record it.
fn whereabouts_table(md: &mut String, summaries: &[Summary]) {
    let columns: BTreeSet<Whereabouts> = summaries.iter().flat_map(|s| s.in_reach_whereabouts.keys().copied()).collect();
    if columns.is_empty() {
        return;
    }
    let _ = writeln!(md, "## Where the apples in reach went\n");
    let _ = writeln!(md, "Apples in reach at the start, by their fate at the end of the episode, pooled. `hpirc_failed` is split by how far HPIRC got with the apple:\n");
    for stage in HpircStage::ALL {
        let _ = writeln!(md, "- `{}`: {}", Whereabouts { fate: Fate::HpircFailed, hpirc_stage: Some(stage) }, stage.describe());
    }
    let header: Vec<String> = columns.iter().map(|c| format!("`{c}`")).collect();
    let _ = writeln!(md, "\n| scene | strategy | in reach | {} |", header.join(" | "));
    let _ = writeln!(md, "|---|---|---|{}", "---|".repeat(columns.len()));
    for s in summaries {
        let total: u64 = s.in_reach_whereabouts.values().sum();
        let cells: Vec<String> = columns
            .iter()
            .map(|c| match s.in_reach_whereabouts.get(c) {
                Some(&n) => format!("{n} ({:.0} %)", 100.0 * n as f64 / total as f64),
                None => "0".to_owned(),
            })
            .collect();
        let _ = writeln!(md, "| {} | {} | {total} | {} |", s.scene_cell(), s.label(), cells.join(" | "));
    }
    let _ = writeln!(md);
}

/// The report, with `plots` (file stem, title) embedded as `stem.png`.
pub fn report(manifest: &Manifest, summaries: &[Summary], plots: &[(&str, &str)]) -> String {
    let mut md = String::new();
    let inputs = &manifest.inputs;
    let _ = writeln!(md, "# Pomona bench report\n");
    let scenes: Vec<String> = inputs.scenes.iter().map(|s| format!("`{}`", s.path)).collect();
    let _ = writeln!(
        md,
        "{} episodes: scenes {}, seeds {}..{} (seed N runs as `--seed N --tree-seed N`), strategies {}, leaves {}; pomona {}.\n",
        inputs.episodes,
        scenes.join(", "),
        inputs.seeds[0],
        inputs.seeds[1],
        inputs.strategies.join(", "),
        if inputs.leaves.is_empty() { "as the scenes say".to_owned() } else { inputs.leaves.join(", ") },
        manifest.version
    );
    let _ = writeln!(md, "Rates are pooled over the episodes, with 95 % Wilson score intervals. Times are simulated seconds, except planning (CPU milliseconds) and wall time.\n");
    let _ = writeln!(md, "Path per apple is G's TCP path per picked apple over the oracle's on the same scene and seed (median / p95, over the episodes where both picked some).\n");
    let _ = writeln!(md, "| scene | strategy | episodes | harvest rate | accessible / in reach | picked / accessible | coverage (seen / in reach) | HPIRC joined / tried | planning ms median / p95 | path per apple vs oracle | G wood contacts per episode | pick attempts touching wood | leaves pushed per attempt (largest swing) | cycle s median / p95 | wall s per episode |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for s in summaries {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.2} | {} | {} | {} | {:.1} |",
            s.scene_cell(),
            s.label(),
            s.episodes,
            rate(&s.harvest_rate),
            rate(&s.accessible_share),
            rate(&s.accessible_harvest_rate),
            rate(&s.coverage),
            s.hpirc_success_rate.as_ref().map_or_else(|| "—".to_owned(), rate),
            spread(&s.planning_time_ms, 1),
            s.path_vs_oracle.as_ref().map_or_else(|| "not run".to_owned(), |p| spread(p, 2)),
            s.wood_contacts_per_episode,
            rate(&s.pick_attempts_with_wood),
            s.leaf_pushes_per_attempt.map_or_else(|| "—".to_owned(), |p| format!("{p:.1} ({:.0}°)", s.largest_leaf_swing_deg)),
            spread(&s.cycle_time_s, 1),
            s.wall_time_s_per_episode
        );
    }
    let _ = writeln!(md);
    memory_table(&mut md, summaries);
    kinds_table(&mut md, summaries);
    whereabouts_table(&mut md, summaries);
    for (stem, title) in plots {
        let _ = writeln!(md, "## {title}\n\n![{title}]({stem}.png)\n\n([SVG]({stem}.svg))\n");
    }
    let _ = writeln!(md, "## Cycle times of published robots\n");
    let _ = writeln!(md, "Field figures, per apple; Pomona's are simulated seconds from the end of the scan to the end of the episode, per picked apple.\n");
    let _ = writeln!(md, "| robot | s per apple | success | source |\n|---|---|---|---|");
    for p in PUBLISHED_CYCLE_TIMES {
        let _ = writeln!(md, "| {} | {} | {} | {} |", p.robot, p.seconds, p.success, p.citation);
    }
    md
}

/// What each strategy's representation holds (medians over the episodes, at each episode's
/// end), and which of G's links touched wood: the map baseline against the paper's graph.
fn memory_table(md: &mut String, summaries: &[Summary]) {
    let _ = writeln!(md, "## Memory and wood by link\n");
    let _ = writeln!(md, "The planner's representation at the end of each episode: G's graph (its nodes and edges with the joint states and certificates they hold) and, for `map`, the occupancy map (2.5 cm cells, which only grow). Wood contacts are G's, by link, over all the episodes.\n");
    let _ = writeln!(md, "| scene | strategy | graph kB, median | map kB, median | map / graph (medians) | G's wood contacts by link |");
    let _ = writeln!(md, "|---|---|---|---|---|---|");
    for s in summaries {
        let kb = |b: Option<f64>| b.map_or_else(|| "—".to_owned(), |b| format!("{:.1}", b / 1024.0));
        let graph = s.graph_bytes.median;
        let map = s.map_bytes.as_ref().and_then(|m| m.median);
        let ratio = match (map, graph) {
            (Some(m), Some(g)) if g > 0.0 => format!("{:.0}×", m / g),
            _ => "—".to_owned(),
        };
        let wood = if s.wood_by_link.is_empty() { "none".to_owned() } else { s.wood_by_link.iter().map(|(link, n)| format!("{link} {n}")).collect::<Vec<_>>().join(", ") };
        let _ = writeln!(md, "| {} | {} | {} | {} | {} | {} |", s.scene_cell(), s.label(), kb(graph), kb(map), ratio, wood);
    }
    let _ = writeln!(md);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::summary::{Row, summarize};

    #[test]
    fn a_kind_pools_its_scenes_and_explicit_trees_stay_out() {
        let row = |scene: &str, kind: &str, picked: usize, in_reach: usize| Row {
            scene: scene.into(),
            tree_kind: kind.into(),
            strategy: "oracle".into(),
            leaves: "soft".into(),
            apples_picked: picked,
            apples_in_reach: in_reach,
            ..Default::default()
        };
        let rows = [row("scenes/fruiting_wall.ron", "fruiting_wall", 8, 10), row("scenes/row.ron", "fruiting_wall", 20, 30), row("scenes/lab.ron", "explicit", 4, 4), row("scenes/paper_sim.ron", "explicit", 2, 2)];
        let mut md = String::new();
        kinds_table(&mut md, &summarize(&rows));
        let lines: Vec<&str> = md.lines().filter(|l| l.starts_with("| ") && !l.starts_with("| tree kind")).collect();
        assert_eq!(lines.len(), 1, "{md}");
        assert!(lines[0].starts_with("| fruiting_wall | oracle | 2 | 2 | 70 % (28/40;"), "{md}");
        let mut one = String::new();
        kinds_table(&mut one, &summarize(&rows[..1]));
        assert!(one.is_empty(), "one scene of one kind repeats the table above: {one}");
    }
}
