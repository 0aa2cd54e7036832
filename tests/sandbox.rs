//! The viewer's sandbox, headless: a hand takes, throws and knocks off apples through the same
//! `world::hand` operations the viewer's mouse drives, and the harvest copes as the paper says
//! it should.

mod common;

use bevy::prelude::*;
use glam::DVec3;
use pomona::app::{headless_app, report, step_ticks};
use pomona::fsm::{HarvestState, Harvester};
use pomona::graph::NodeOutcome;
use pomona::metrics::Fate;
use pomona::sim::{EpisodeStatus, EventLog, Graph, RunOptions};
use pomona::world::{Apple, Harvest, hand};

fn apple(app: &mut App, index: usize) -> Entity {
    let world = app.world_mut();
    world.query::<(Entity, &Apple)>().iter(world).find(|(_, a)| a.index == index).map(|(e, _)| e).unwrap()
}

fn run_to_end(app: &mut App) {
    for _ in 0..60 * 300 {
        step_ticks(app, 1);
        if app.world().resource::<EpisodeStatus>().outcome.is_some() {
            return;
        }
    }
    panic!("the episode did not end");
}

/// The node G is heading for, if it stands for the lab's apple `grew_at`.
fn heading_for(app: &App, grew_at: DVec3) -> Option<petgraph::graph::NodeIndex> {
    let target = app.world().resource::<Harvester>().target?;
    (app.world().resource::<Graph>().node(target).position.distance(grew_at) < 0.05).then_some(target)
}

#[test]
fn an_apple_thrown_to_the_ground_before_g_reaches_it_turns_its_node_green_and_is_not_picked() {
    let scene = common::scene("scenes/lab.ron");
    let grew_at = scene.geometry.apples[0].position;
    let mut app = headless_app(scene, RunOptions { seed: Some(5), ..Default::default() });
    // G is on its way to A.
    let node = loop {
        step_ticks(&mut app, 1);
        if *app.world().resource::<State<HarvestState>>().get() == HarvestState::ToApple
            && let Some(n) = heading_for(&app, grew_at)
        {
            break n;
        }
        assert!(app.world().resource::<EpisodeStatus>().outcome.is_none(), "G never set out for A");
    };
    let a = apple(&mut app, 0);
    hand::take(app.world_mut(), a).unwrap();
    // Carried half a metre away from the tree, then thrown down and away.
    for k in 1..=20 {
        let at = grew_at.as_vec3() + Vec3::new(0.0, -0.025 * k as f32, 0.0);
        hand::carry_to(app.world_mut(), a, at);
        step_ticks(&mut app, 1);
    }
    hand::let_go(app.world_mut(), a, Vec3::new(0.0, -2.0, -1.0));
    run_to_end(&mut app);
    let outcome = app.world().resource::<Graph>().node(node).apple.as_ref().unwrap().outcome.clone();
    assert_eq!(outcome, Some(NodeOutcome::Gone), "G looked for A where it was and found it gone");
    assert!(!app.world().resource::<Harvest>().picked.iter().any(|p| p.0 == 0), "A is not picked");
    let actions: Vec<&str> = app.world().resource::<EventLog>().0.iter().filter_map(|e| match e.event {
        pomona::sim::Event::Hand { apple: 0, action } => Some(action),
        _ => None,
    }).collect();
    assert_eq!(actions, ["taken", "let go"]);
    let report = report(app.world_mut(), 0.0);
    assert_eq!(report.apples[0].outcome, Fate::MovedByHand, "{:?}", report.apples[0]);
    assert!(report.apples[1].picked, "B is still picked: {:?}", report.apples[1]);
    assert_eq!(report.accounting_breaches, 0, "{:?}", report.accounting_first_breaches);
}

#[test]
fn an_apple_a_hand_drops_into_the_bin_is_not_counted_as_picked() {
    let scene = common::scene("scenes/lab.ron");
    let bin_top = (scene.spec.bin.position + DVec3::new(0.0, 0.0, 2.0 * scene.spec.bin.half_extents.z + 0.1)).as_vec3();
    let mut app = headless_app(scene, RunOptions { seed: Some(5), ..Default::default() });
    step_ticks(&mut app, 5);
    let d = apple(&mut app, 3);
    hand::take(app.world_mut(), d).unwrap();
    hand::carry_to(app.world_mut(), d, bin_top);
    step_ticks(&mut app, 2);
    hand::let_go(app.world_mut(), d, Vec3::ZERO);
    step_ticks(&mut app, 180);
    let harvest = app.world().resource::<Harvest>();
    assert!(harvest.fallen.iter().any(|f| f.0 == 3), "D came to rest, as fallen: {harvest:?}");
    assert!(!harvest.picked.iter().any(|p| p.0 == 3), "a hand's apple is not the robots' harvest");
    // And the bin refuses a hand: what rests there is picked.
    let report = report(app.world_mut(), 0.0);
    assert_eq!(report.apples[3].outcome, Fate::MovedByHand);
    assert_eq!(report.accounting_breaches, 0, "{:?}", report.accounting_first_breaches);
}

#[test]
fn an_apple_knocked_off_falls_and_an_apple_held_elsewhere_is_detected_there_as_new() {
    let scene = common::scene("scenes/lab.ron");
    let (grew_a, grew_b) = (scene.geometry.apples[0].position, scene.geometry.apples[1].position);
    let mut app = headless_app(scene, RunOptions { seed: Some(5), ..Default::default() });
    step_ticks(&mut app, 2);
    // B is knocked off: it falls from its stem to the ground.
    let b = apple(&mut app, 1);
    hand::knock_off(app.world_mut(), b).unwrap();
    // A is held 12 cm lower and 10 cm nearer the arms than where it grew, in the open.
    let a = apple(&mut app, 0);
    let moved_to = grew_a + DVec3::new(0.0, -0.10, -0.12);
    let moved_at = app.world().resource::<pomona::sim::SimClock>().tick;
    hand::take(app.world_mut(), a).unwrap();
    hand::carry_to(app.world_mut(), a, moved_to.as_vec3());
    while *app.world().resource::<State<HarvestState>>().get() != HarvestState::Continue {
        step_ticks(&mut app, 1);
        assert!(app.world().resource::<pomona::sim::SimClock>().tick < 60 * 120, "the scan never ended");
    }
    let world = app.world_mut();
    let b_at = world.query::<(&Apple, &Transform)>().iter(world).find(|(a, _)| a.index == 1).map(|(_, t)| t.translation.as_dvec3()).unwrap();
    assert!(b_at.z < grew_b.z - 0.5, "B fell from {grew_b:?} to {b_at:?}");
    let graph = app.world().resource::<Graph>();
    let near = |p: DVec3| graph.nodes().filter(move |(_, n)| n.apple.is_some() && n.position.distance(p) < 0.03).map(|(_, n)| n.apple.clone().unwrap());
    let found: Vec<_> = near(moved_to).collect();
    assert_eq!(found.len(), 1, "the scan found A where the hand holds it");
    assert!(found[0].first_seen.as_ref().unwrap().tick > moved_at, "as a new detection: {:?}", found[0].first_seen);
    // Frames before the move may have shown A where it grew; none after it.
    for record in near(grew_a) {
        assert!(record.last_seen.as_ref().unwrap().tick <= moved_at, "seen where it grew after the move: {:?}", record.last_seen);
    }
}
