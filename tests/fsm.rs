//! The paper's state machine, headless: every transition of Fig. 6, the paper scenes' outcomes,
//! and identical reports from two runs of the same seed.

mod common;

use std::sync::Arc;

use bevy::prelude::*;
use pomona::app::{headless_app, run_episode, step_ticks};
use pomona::sim::{EpisodeStatus, RunOptions, Strategy};
use pomona::fsm::{HarvestState, Harvester};
use pomona::metrics::{Fate, Outcome};
use pomona::scene::{LeafRule, default_assets_dir, load_scene_str};
use pomona::world::Apple;

use HarvestState::*;

fn grasp_only() -> RunOptions {
    RunOptions { strategy: Some(Strategy::GraspOnly), ..Default::default() }
}

/// Steps until the episode ends; returns the states entered, in order.
fn run_to_end(app: &mut App) -> Vec<HarvestState> {
    for _ in 0..60 * 300 {
        step_ticks(app, 1);
        if app.world().resource::<EpisodeStatus>().outcome.is_some() {
            break;
        }
    }
    app.world().resource::<Harvester>().history.iter().map(|(s, _)| *s).collect()
}

fn has_transition(history: &[HarvestState], from: HarvestState, to: HarvestState) -> bool {
    history.windows(2).any(|w| w[0] == from && w[1] == to)
}

#[test]
fn lab_grasp_only_picks_what_g_certifies_and_leaves_d_outside_c_where_its_images_show_no_way() {
    // With leaves as walls (the paper's check), at seed 7 G certifies A, B and C from its own
    // images (C from a vantage look under the curtain) but no image of its shows a way to D.
    // (With soft leaves, at every seed from 0 to 40, it certifies all four.)
    let scene = Arc::new(common::scene("scenes/lab.ron").with_leaves(LeafRule::Walls));
    let mut app = headless_app(scene, RunOptions { seed: Some(7), ..grasp_only() });
    let history = run_to_end(&mut app);
    for (from, to) in [
        (Initialize, SimpleScan),
        (SimpleScan, Continue),
        (Continue, Plan),
        (Plan, ToApple),
        (ToApple, ReachGrab),
        (ReachGrab, Drop),
        (Drop, Continue),
        (Plan, Extend),
    ] {
        assert!(has_transition(&history, from, to), "no {from:?} → {to:?} in {history:?}");
    }
    assert_eq!(app.world().resource::<EpisodeStatus>().outcome, Some(Outcome::ApplesOutsideC));
    let mut picked: Vec<usize> = app.world().resource::<pomona::world::Harvest>().picked.iter().map(|p| p.0).collect();
    picked.sort();
    assert_eq!(picked, vec![0, 1, 2], "A, B and C rest in the bin");
    // D is left with a node outside C: G sees it, but its images never show a way in.
    let graph = app.world().resource::<pomona::sim::Graph>();
    let start = app.world().resource::<Harvester>().grasp_node.unwrap();
    let c = graph.connected_subgraph(start);
    let scene = common::scene("scenes/lab.ron");
    let d = &scene.geometry.apples[3];
    let node = graph.find_apple(d.position, d.radius).expect("D has a node");
    assert!(graph.is_pending(node) && !c.contains(&node), "D: {:?}", graph.node(node));
    assert!(!graph.node(node).apple.as_ref().unwrap().certified, "D never had a certified approach");
}

#[test]
fn an_apple_missing_where_expected_turns_green_and_the_machine_continues() {
    let mut app = headless_app(common::scene("scenes/lab.ron"), grasp_only());
    // Let the scan find A and B, then take A away before G reaches it.
    while *app.world().resource::<State<HarvestState>>().get() != ToApple {
        step_ticks(&mut app, 1);
    }
    let world = app.world_mut();
    let a = world.query::<(Entity, &Apple)>().iter(world).find(|(_, a)| a.index == 0).map(|(e, _)| e).unwrap();
    world.despawn(a);
    let history = run_to_end(&mut app);
    assert!(has_transition(&history, ReachGrab, Continue), "{history:?}");
    let mut picked: Vec<usize> = app.world().resource::<pomona::world::Harvest>().picked.iter().map(|p| p.0).collect();
    picked.sort();
    assert_eq!(picked, vec![1, 2, 3], "B, C and D are still picked");
}

#[test]
fn with_every_apple_picked_the_harvest_concludes() {
    // One apple in the open in front of G: nothing for S to add, nothing left after the pick.
    let text = std::fs::read_to_string(common::repo_path("scenes/paper_sim.ron")).unwrap();
    let start = text.find("    apples: Explicit([").unwrap();
    let end = text[start..].find("]),").unwrap() + start + 3;
    let text = format!("{}    apples: Explicit([(label: \"A\", position: (0.42, 0.68, 0.84), radius: 0.04)]),{}", &text[..start], &text[end..]);
    let scene = Arc::new(load_scene_str(&text, "one_apple.ron", &default_assets_dir()).unwrap());
    let mut app = headless_app(scene, grasp_only());
    let history = run_to_end(&mut app);
    assert_eq!(app.world().resource::<EpisodeStatus>().outcome, Some(Outcome::Harvested), "{history:?}");
    assert_eq!(history.last(), Some(&Continue));
    assert!(!history.contains(&Extend));
}

#[test]
fn two_runs_with_the_same_seed_report_the_same() {
    for strategy in Strategy::ALL {
        let run = || {
            let mut report = run_episode(common::scene("scenes/lab.ron"), RunOptions { seed: Some(5), strategy: Some(strategy), ..Default::default() }, |_| {});
            // Wall-clock and CPU times are reported, never decided on.
            report.wall_time_s = 0.0;
            report.time_split_s = Default::default();
            report.planning_time_ms = None;
            serde_json::to_string(&report).unwrap()
        };
        assert_eq!(run(), run(), "{strategy:?}");
    }
}

#[test]
fn hpirc_harvests_the_paper_scenes_without_touching_wood_or_the_other_arm() {
    // At the lab's own seed G certifies all four apples itself; with leaves as walls (the
    // paper's check), at seed 7 HPIRC joins D from S's images; paper_sim's B, which G's scan
    // never sees, HPIRC joins through S as in the paper (README, "HPIRC").
    for (path, seed, leaves, joined) in [("scenes/lab.ron", None, LeafRule::Soft, 0), ("scenes/lab.ron", Some(7), LeafRule::Walls, 1), ("scenes/paper_sim.ron", None, LeafRule::Soft, 1)] {
        let report = run_episode(Arc::new(common::scene(path).with_leaves(leaves)), RunOptions { seed, ..Default::default() }, |_| {});
        assert_eq!(report.strategy, "hpirc");
        assert!(report.apples.iter().all(|a| a.picked), "{path}: {:?}", report.apples);
        assert_eq!(report.outcome, Outcome::Harvested, "{path}");
        assert_eq!(report.hpirc_successes, Some(joined), "{path}");
        assert_eq!(report.collisions, Some(0), "{path}: {:?}", report.contacts);
        for (arm, contacts) in [("G", &report.contacts), ("S", &report.search_contacts)] {
            for kind in ["wood", "other_arm"] {
                assert_eq!(contacts.by_touched.get(kind), None, "{path}: {arm} touched {kind}: {contacts:?}");
            }
        }
        let planning = report.planning_time_ms.as_ref().expect("HPIRC reports its planning time");
        assert_eq!(planning.per_attempt.len() as u32, report.hpirc_attempts.unwrap(), "{path}");
    }
}

#[test]
fn s_keeps_its_links_off_its_own_pedestal() {
    // On the fruiting wall at its own seed, S's upper arm met the top edge of its pedestal three
    // times while HPIRC positioned it (builds up to 76dd2b4): S's moves were checked against
    // what the images show, and the pedestal under S's shoulder is in none of them. Its poses
    // are now refused where a link of its URDF would come near its own mount.
    let report = run_episode(common::scene("scenes/fruiting_wall.ron"), RunOptions::default(), |_| {});
    assert!(report.hpirc_attempts.unwrap() > 0, "S positioned itself for HPIRC");
    assert_eq!(report.search_contacts.by_touched.get("pedestal"), None, "{:?}", report.search_contacts);
    assert_eq!(report.collisions, Some(0), "{:?}", report.contacts);
}

#[test]
fn in_the_paper_scene_g_alone_picks_a_and_b_stays_blue_as_in_the_papers_fig_9() {
    let report = run_episode(common::scene("scenes/paper_sim.ron"), grasp_only(), |_| {});
    let fate = |label: &str| report.apples.iter().find(|a| a.label.as_deref() == Some(label)).unwrap().clone();
    assert!(fate("A").picked, "{:?}", fate("A"));
    let b = fate("B");
    assert_eq!(b.outcome, Fate::NotAttempted, "{b:?}");
    assert!(b.reason.contains("seen only by S"), "{b:?}");
    assert_eq!((report.apples_detected_red, report.apples_red_in_c), (Some(1), 1), "G's scan sees A alone");
    assert_eq!(report.collisions, Some(0), "{:?}", report.contacts);
}

#[test]
fn hpirc_g_frames_joins_an_apple_whose_grasp_g_saw_free_and_says_so_in_its_certificate() {
    // Orchard trees 2 and 4 (each at its own seed, as the bench runs them): HPIRC's grasp into
    // the apple certified in S's image (with its witnesses for what that image hides) joins
    // none; with G's kept frames as further evidence for the grasp it joins three, and G picks
    // them, without touching wood. Of the calibrated natural trees 0..8 (session 37), 2, 4 and 6
    // show it; on tree 1 hpirc joins more, on the others the two tie.
    let (mut plain_joined, mut g_joined, mut plain_picked, mut g_picked) = (0, 0, 0, 0);
    for tree in [2, 4] {
        let scene = Arc::new(common::scene("scenes/orchard.ron").with_tree_seed(tree).unwrap());
        let with = |strategy| pomona::app::run_episode_logged(scene.clone(), RunOptions { seed: Some(tree), strategy: Some(strategy), ..Default::default() }, false, |_| {});
        let vouched_by_g = |run: &pomona::app::EpisodeRun| {
            run.events.iter().filter(|e| matches!(&e.event, pomona::sim::Event::Edge { kind: "visibility", provenance, .. } if provenance.contains("with G's frames"))).count()
        };
        let plain = with(Strategy::Hpirc);
        assert_eq!(vouched_by_g(&plain), 0, "tree {tree}: HPIRC's certificates name S's image only");
        let g_frames = with(Strategy::HpircGFrames);
        assert_eq!(g_frames.report.strategy, "hpirc-g-frames");
        assert!(vouched_by_g(&g_frames) >= 1, "tree {tree}: {:?}", g_frames.report.apples);
        for run in [&plain, &g_frames] {
            assert_eq!(run.report.collisions, Some(0), "tree {tree}, {}: {:?}", run.report.strategy, run.report.contacts);
        }
        plain_joined += plain.report.hpirc_successes.unwrap();
        g_joined += g_frames.report.hpirc_successes.unwrap();
        plain_picked += plain.report.apples_picked.unwrap();
        g_picked += g_frames.report.apples_picked.unwrap();
    }
    assert!(g_joined > plain_joined, "joined {g_joined} vs {plain_joined}");
    assert!(g_picked > plain_picked, "picked {g_picked} vs {plain_picked}");
}

#[test]
fn the_map_strategy_plans_in_the_fused_map_where_g_alone_finds_no_way() {
    // Orchard tree 0 at its own seed (as the bench runs it): G's own images certify no approach
    // to any apple; planning in the map both arms' frames fused into (S looking where it is
    // unknown round the apples) joins some, G picks them, and no link touches wood.
    let scene = Arc::new(common::scene("scenes/orchard.ron").with_tree_seed(0).unwrap());
    let with = |strategy| pomona::app::run_episode_logged(scene.clone(), RunOptions { seed: Some(0), strategy: Some(strategy), ..Default::default() }, false, |_| {});
    let alone = with(Strategy::GraspOnly);
    assert_eq!(alone.report.apples_picked, Some(0), "{:?}", alone.report.apples);
    let map = with(Strategy::Map);
    assert_eq!(map.report.strategy, "map");
    let by_map = map.events.iter().filter(|e| matches!(&e.event, pomona::sim::Event::Edge { kind: "visibility", provenance, .. } if provenance.contains("(map)"))).count();
    assert!(by_map >= 2, "{:?}", map.report.apples);
    assert!(map.report.apples_picked.unwrap() >= 2, "{:?}", map.report.apples);
    assert_eq!(map.report.collisions, Some(0), "{:?}", map.report.contacts);
    assert_eq!(map.report.pick_attempts_with_wood, 0);
    let looks = map.events.iter().filter(|e| matches!(&e.event, pomona::sim::Event::Frame { camera: "search", .. })).count();
    assert!(looks > alone.events.iter().filter(|e| matches!(&e.event, pomona::sim::Event::Frame { camera: "search", .. })).count(), "S looked into the map after its scan");
    let planning = map.report.planning_time_ms.as_ref().expect("the map's planning time");
    assert!(!planning.per_attempt.is_empty());
}

#[test]
fn the_oracle_harvests_the_paper_scenes_from_the_truth_without_a_single_image() {
    for path in ["scenes/lab.ron", "scenes/paper_sim.ron"] {
        let options = RunOptions { strategy: Some(Strategy::Oracle), ..Default::default() };
        let run = pomona::app::run_episode_logged(common::scene(path), options, false, |_| {});
        let report = &run.report;
        assert_eq!(report.strategy, "oracle");
        assert!(report.apples.iter().all(|a| a.picked), "{path}: {:?}", report.apples);
        assert_eq!(report.outcome, Outcome::Harvested, "{path}");
        assert_eq!(report.collisions, Some(0), "{path}: {:?}", report.contacts);
        assert_eq!(report.contacts.by_touched.get("other_arm"), None, "{path}: {:?}", report.contacts);
        // No camera is used: neither arm takes a frame, and nothing scans.
        assert!(!run.events.iter().any(|e| matches!(e.event, pomona::sim::Event::Frame { .. })), "{path}");
        assert_eq!(report.state_time_s.as_ref().unwrap().get("SIMPLESCAN"), None, "{path}");
        // The numbers are the oracle's, never HPIRC's.
        assert_eq!((report.hpirc_attempts, report.hpirc_successes), (None, None), "{path}");
        let planning = report.planning_time_ms.as_ref().expect("the oracle reports its planning time");
        assert!(planning.per_attempt.len() >= report.apples_total, "{path}: one attempt per apple and pass");
        // Every edge the oracle added names it as its evidence.
        let oracle_edges = run.events.iter().filter(|e| matches!(&e.event, pomona::sim::Event::Edge { provenance, .. } if provenance.contains("(oracle)"))).count();
        assert!(oracle_edges >= 2 * report.apples_total, "{path}: {oracle_edges} edges");
    }
}

#[test]
fn every_apple_of_procedural_orchards_is_accounted_for() {
    let oracle = RunOptions { strategy: Some(Strategy::Oracle), ..Default::default() };
    let orchard = "scenes/orchard.ron";
    // The trained kinds too: their apples hang in clusters, each from a spur or a bourse stub.
    let runs = [(orchard, 0, grasp_only()), (orchard, 4, grasp_only()), (orchard, 9, grasp_only()), (orchard, 4, RunOptions::default()), (orchard, 4, oracle), ("scenes/fruiting_wall.ron", 0, grasp_only()), ("scenes/tall_spindle.ron", 0, grasp_only())];
    for (path, tree_seed, options) in runs {
        let scene = Arc::new(common::scene(path).with_tree_seed(tree_seed).unwrap());
        let report = run_episode(scene, options, |_| {});
        let at = format!("{path}, tree seed {tree_seed}, {}", report.strategy);
        assert_eq!(report.apples.len(), report.apples_total, "{at}");
        assert_eq!((report.accounting_breaches, &report.accounting_first_breaches), (0, &vec![]), "{at}");
        let picked = report.apples.iter().filter(|a| a.picked).count();
        assert_eq!(Some(picked), report.apples_picked, "{at}");
        assert!(picked <= report.apples_red_in_c, "{at}: picked {picked} of {} red in C", report.apples_red_in_c);
        for a in &report.apples {
            assert_eq!(a.picked, a.outcome == Fate::Picked, "{at}: {a:?}");
            assert!(!a.reason.is_empty(), "{at}: no reason for {a:?}");
            // An apple the planner gave up on was one it had a node for.
            if matches!(a.outcome, Fate::Unreachable | Fate::NoCertifiedApproach | Fate::GraspMissed | Fate::Gone | Fate::HpircFailed) {
                assert!(!a.nodes.is_empty(), "{at}: {a:?}");
            }
            // An apple HPIRC gave up on says how far the search got, in its stage and its reason.
            assert_eq!(a.hpirc_stage.is_some(), a.outcome == Fate::HpircFailed, "{at}: {a:?}");
            if let Some(stage) = a.hpirc_stage {
                assert!(a.reason.contains(stage.describe()), "{at}: {a:?}");
            }
        }
        // Every contact is counted once, in each breakdown.
        let c = &report.contacts;
        for (name, breakdown) in [("link", &c.by_link), ("touched", &c.by_touched), ("activity", &c.by_activity)] {
            assert_eq!(breakdown.values().sum::<u32>(), c.total, "{at}: by {name}: {c:?}");
        }
        assert_eq!(Some(c.wood_by_activity.values().sum::<u32>()), report.collisions, "{at}: {c:?}");
    }
}

#[test]
fn a_row_is_harvested_stop_by_stop_with_the_graph_going_on_and_replays() {
    let run = pomona::app::run_episode_logged(common::scene("scenes/row.ron"), grasp_only(), true, |_| {});
    let report = &run.report;
    let row = report.row.as_ref().expect("a row's report has its bays");
    assert_eq!((row.trees, row.bays.len()), (3, 3));
    assert!((row.row_m - 3.6).abs() < 1e-9);
    assert_eq!(row.bays.iter().map(|b| b.at_m).collect::<Vec<_>>(), [0.0, 1.2, 2.4]);
    assert_eq!(row.bays.iter().map(|b| b.apples_picked).sum::<usize>(), report.apples_picked.unwrap());
    assert!(row.bays.iter().all(|b| b.outcome.is_some() && b.sim_time_s > 0.0), "{row:?}");
    // The platform left each stop but the last and got to the next, at its speed (0.5 m/s).
    let platform: Vec<(u64, usize, bool)> = run.events.iter().filter_map(|e| match e.event { pomona::sim::Event::Platform { stop, arrived, .. } => Some((e.tick, stop, arrived)), _ => None }).collect();
    assert_eq!(platform.iter().map(|p| (p.1, p.2)).collect::<Vec<_>>(), [(1, false), (1, true), (2, false), (2, true)]);
    // Stowing the arms takes a while; then 1.2 m at 0.5 m/s is 2.4 s, 144 ticks at 60 Hz.
    let recording = run.recording.as_ref().expect("recorded");
    let moving: Vec<u64> = recording.ticks.iter().filter(|t| t.platform_m.is_some()).map(|t| t.tick).collect();
    for (departed, arrived) in [(platform[0].0, platform[1].0), (platform[2].0, platform[3].0)] {
        let ticks = moving.iter().filter(|t| (departed..=arrived).contains(t)).count();
        assert!((144..=145).contains(&ticks), "{ticks} ticks to drive 1.2 m");
    }
    assert_eq!(moving.len(), moving.iter().filter(|t| platform.iter().any(|p| !p.2 && p.0 <= **t) ).count());
    // At each new stop G begins anew: a scan, after a drive.
    let states: Vec<&str> = run.events.iter().filter_map(|e| match &e.event { pomona::sim::Event::State { to, .. } => Some(to.as_str()), _ => None }).collect();
    assert_eq!(states.iter().filter(|s| **s == "DRIVE").count(), 2);
    assert_eq!(states.iter().filter(|s| **s == "SIMPLESCAN").count(), 3);
    // The graph goes on: apples G found before the first drive are nodes at the end too, and
    // apples on the second and third trees were found from their stops.
    let first_drive = platform[0].0;
    assert!(moving[0] > first_drive, "the platform waits for the arms to stow");
    let early: Vec<usize> = run.events.iter().filter(|e| e.tick < first_drive).filter_map(|e| match &e.event { pomona::sim::Event::Node { node, kind, .. } if kind.contains("apple") => Some(*node), _ => None }).collect();
    assert!(!early.is_empty());
    assert!(report.apples.iter().filter(|a| !a.nodes.is_empty()).any(|a| a.nodes.iter().any(|n| early.contains(n))));
    let found_on = |tree: std::ops::Range<usize>| report.apples[tree].iter().filter(|a| !a.nodes.is_empty()).count();
    assert!(found_on(50..100) > 0 && found_on(100..150) > 0, "{} {}", found_on(50..100), found_on(100..150));
    // Every apple accounted for, the bin carried with its apples; no arm touched wood stowing
    // or on the drive.
    assert_eq!(report.accounting_breaches, 0, "{:?}", report.accounting_first_breaches);
    assert_eq!(report.contacts.by_activity.get("stow"), None, "{:?}", report.contacts);
    // The recording holds the platform's moves and reproduces the run.
    assert_eq!(recording.ticks.iter().rev().find_map(|t| t.platform_m), Some(2.4));
    assert_eq!(pomona::app::verify_recording(recording, "row.replay", &default_assets_dir()).unwrap(), None);
}
