//! The viewer's sandbox, headless: a hand takes, throws and knocks off apples through the same
//! `world::hand` requests the viewer's mouse makes, and the harvest copes as the paper says it
//! should.

mod common;

use bevy::prelude::*;
use glam::DVec3;
use pomona::app::{headless_app, report, step_ticks};
use pomona::fsm::{HarvestState, Harvester};
use pomona::graph::NodeOutcome;
use pomona::metrics::Fate;
use pomona::sim::{EpisodeStatus, EventLog, Graph, RunOptions};
use pomona::sim::HandAction;
use pomona::world::hand;
use pomona::world::{Apple, Harvest};

/// Asks for a hand's move, as the viewer does: the next tick makes it.
fn ask(app: &mut App, apple: usize, action: HandAction) {
    hand::request(app.world_mut(), apple, action);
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
    ask(&mut app, 0, HandAction::Take);
    // Carried half a metre away from the tree, then thrown down and away.
    for k in 1..=20 {
        let at = grew_at.as_vec3() + Vec3::new(0.0, -0.025 * k as f32, 0.0);
        ask(&mut app, 0, HandAction::CarryTo(at.to_array()));
        step_ticks(&mut app, 1);
    }
    ask(&mut app, 0, HandAction::LetGo([0.0, -2.0, -1.0]));
    run_to_end(&mut app);
    let outcome = app.world().resource::<Graph>().node(node).apple.as_ref().unwrap().outcome.clone();
    assert_eq!(outcome, Some(NodeOutcome::Gone), "G looked for A where it was and found it gone");
    assert!(!app.world().resource::<Harvest>().picked.iter().any(|p| p.0 == 0), "A is not picked");
    let actions: Vec<HandAction> = app.world().resource::<EventLog>().0.iter().filter_map(|e| match e.event {
        pomona::sim::Event::Hand { apple: 0, action } => Some(action),
        _ => None,
    }).collect();
    assert_eq!(actions.len(), 22, "taken, carried 20 times, let go: {actions:?}");
    assert_eq!((actions[0], actions[21]), (HandAction::Take, HandAction::LetGo([0.0, -2.0, -1.0])));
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
    ask(&mut app, 3, HandAction::Take);
    ask(&mut app, 3, HandAction::CarryTo(bin_top.to_array()));
    step_ticks(&mut app, 2);
    ask(&mut app, 3, HandAction::LetGo([0.0; 3]));
    step_ticks(&mut app, 180);
    let harvest = app.world().resource::<Harvest>();
    assert!(harvest.fallen.iter().any(|f| f.0 == 3), "D came to rest, as fallen: {harvest:?}");
    assert!(!harvest.picked.iter().any(|p| p.0 == 3), "a hand's apple is not the robots' harvest");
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
    ask(&mut app, 1, HandAction::KnockOff);
    // A is held 12 cm lower and 10 cm nearer the arms than where it grew, in the open.
    let moved_to = grew_a + DVec3::new(0.0, -0.10, -0.12);
    let moved_at = app.world().resource::<pomona::sim::SimClock>().tick;
    ask(&mut app, 0, HandAction::Take);
    ask(&mut app, 0, HandAction::CarryTo(moved_to.as_vec3().to_array()));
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

#[test]
fn a_recording_holds_the_hands_moves_and_verifies() {
    let scene = common::scene("scenes/paper_sim.ron");
    let options = RunOptions { seed: Some(3), max_sim_time_s: Some(40.0), ..Default::default() };
    let mut app = headless_app(scene.clone(), options.clone());
    app.insert_resource(pomona::replay::record::Recorder::new(pomona::app::recording_header(&scene, &options)));
    step_ticks(&mut app, 300);
    ask(&mut app, 0, HandAction::Take);
    for k in 1..=10 {
        ask(&mut app, 0, HandAction::CarryTo((scene.geometry.apples[0].position.as_vec3() - Vec3::Y * 0.03 * k as f32).to_array()));
        step_ticks(&mut app, 1);
    }
    ask(&mut app, 0, HandAction::LetGo([0.5, -1.5, 0.0]));
    step_ticks(&mut app, 5);
    ask(&mut app, 1, HandAction::KnockOff);
    // And a branch pushed aside, with the apple on it.
    let twig = twig_of(&scene, 1);
    for _ in 0..3 {
        hand::push_branch(app.world_mut(), twig, Quat::from_rotation_x(-0.05).to_array());
        step_ticks(&mut app, 1);
    }
    run_to_end(&mut app);
    let recording = app.world().resource::<pomona::replay::record::Recorder>().recording();
    let moves: usize = pomona::app::recorded_hand(&recording).values().map(Vec::len).sum();
    assert_eq!(moves, 16, "take, 10 carries, let go, knock off, 3 pushes");
    let bytes = recording.encode();
    let read = pomona::replay::Recording::decode(&bytes, "hand.replay").unwrap();
    assert_eq!(pomona::app::verify_recording(&read, "hand.replay", &pomona::scene::default_assets_dir()).unwrap(), None, "the hand's moves are made again, before the same ticks");
}

#[test]
fn a_hand_cannot_take_an_apple_from_a_gripper_or_the_bin() {
    let mut app = headless_app(common::scene("scenes/lab.ron"), RunOptions { seed: Some(5), ..Default::default() });
    // Run until the first apple rests in the bin.
    while app.world().resource::<Harvest>().picked.is_empty() {
        step_ticks(&mut app, 60);
        assert!(app.world().resource::<EpisodeStatus>().outcome.is_none(), "nothing was picked");
    }
    let picked = app.world().resource::<Harvest>().picked[0].0;
    ask(&mut app, picked, HandAction::Take);
    step_ticks(&mut app, 1);
    assert_eq!(app.world().resource::<hand::HandRequests>().last_refused, Some((hand::HandMove::Apple(picked, HandAction::Take), hand::HandRefused::InBin)));
    assert!(!app.world().resource::<EventLog>().0.iter().any(|e| matches!(e.event, pomona::sim::Event::Hand { .. })), "a refused move is not logged");
}

/// The smallest branch of the scene that apple `apple` grows from (not the trunk).
fn twig_of(scene: &pomona::scene::LoadedScene, apple: usize) -> usize {
    let bends = pomona::scene::bend::Bends::new(&scene.geometry);
    (0..scene.geometry.branches.len())
        .filter(|&b| bends.beyond(b).unwrap().apples.contains(&apple))
        .min_by_key(|&b| bends.beyond(b).unwrap().branches.len())
        .expect("the apple grows from a branch")
}

#[test]
fn a_pushed_branch_carries_its_apples_collider_and_camera_surface_along() {
    use bevy_rapier3d::prelude::RapierColliderHandle;
    use pomona::scene::layout::PartKind;
    use pomona::sensing::Surface;
    let scene = common::scene("scenes/lab.ron");
    let twig = twig_of(&scene, 0);
    let mut app = headless_app(scene.clone(), RunOptions { seed: Some(5), ..Default::default() });
    step_ticks(&mut app, 2);
    let grown = pomona::scene::bend::grown_branch_pose(&scene.geometry, twig);
    // Pushed sideways a little at a time, as a drag does: 0.3 rad about the vertical.
    let step = Quat::from_rotation_z(0.03).to_array();
    for _ in 0..10 {
        hand::push_branch(app.world_mut(), twig, step);
        step_ticks(&mut app, 1);
    }
    step_ticks(&mut app, 120);
    let world = app.world_mut();
    let bends = world.resource::<hand::TreeBends>().bends.clone();
    assert_eq!(bends.turns, 10);
    let logged = world.resource::<EventLog>().0.iter().filter(|e| matches!(e.event, pomona::sim::Event::HandBranch { .. })).count();
    assert_eq!(logged, 10, "every push is logged");
    let now = bends.pose(PartKind::Branch(twig), grown);
    assert!(now.translation.distance(grown.translation) > 0.01, "the twig moved: {:?} to {:?}", grown.translation, now.translation);
    // The twig's body and its rapier collider are where the bend says.
    let (transform, handle) = world
        .query::<(&pomona::world::WorldPart, &Transform, &RapierColliderHandle)>()
        .iter(world)
        .find(|(p, _, _)| p.kind == PartKind::Branch(twig))
        .map(|(_, t, h)| (*t, *h))
        .unwrap();
    assert!(transform.translation.as_dvec3().distance(now.translation) < 1e-5);
    let collider_at = {
        let mut q = world.query::<&bevy_rapier3d::plugin::context::RapierContextColliders>();
        let colliders = q.single(world).unwrap();
        colliders.colliders.get(handle.0).unwrap().position().translation
    };
    assert!(Vec3::new(collider_at.x, collider_at.y, collider_at.z).as_dvec3().distance(now.translation) < 1e-4, "rapier's collider is at {collider_at:?}");
    // The apple went with it, and still hangs from its stem: not knocked off.
    let a_at = world.query::<(&Apple, &Transform)>().iter(world).find(|(a, _)| a.index == 0).map(|(_, t)| t.translation.as_dvec3()).unwrap();
    assert!(a_at.distance(bends.hangs_at(&scene.geometry, 0)) < 0.01, "A at {a_at:?}, its stem now at {:?}", bends.hangs_at(&scene.geometry, 0));
    assert!(a_at.distance(scene.geometry.apples[0].position) > 0.01, "A moved with its twig");
    let (fates, _) = pomona::audit::apple_fates(world);
    assert_ne!(fates[0].fate, Fate::KnockedOff, "{:?}", fates[0]);
    // The cameras' static layer has the twig where it is now, and no longer where it grew.
    let surfaces = pomona::sensing::surfaces(world);
    let layer = &surfaces.layers[0];
    let shape = &layer.shapes[layer.owners.iter().position(|o| *o == Surface::Part(PartKind::Branch(twig))).unwrap()];
    let down = |at: DVec3| shape.intersect((at + DVec3::Z).as_vec3(), Vec3::NEG_Z, 0.0, 2.0).is_some();
    assert!(down(now.translation), "a ray down onto the twig's middle now meets it");
    assert!(!down(grown.translation), "a ray down onto where its middle grew misses it");
}

#[test]
fn a_push_of_no_branch_or_by_no_rotation_is_refused_and_not_logged() {
    let mut app = headless_app(common::scene("scenes/lab.ron"), RunOptions { seed: Some(5), ..Default::default() });
    step_ticks(&mut app, 2);
    hand::push_branch(app.world_mut(), 10_000, Quat::from_rotation_z(0.1).to_array());
    step_ticks(&mut app, 1);
    assert_eq!(app.world().resource::<hand::HandRequests>().last_refused.map(|r| r.1), Some(hand::HandRefused::NotABranch));
    hand::push_branch(app.world_mut(), 0, [0.0; 4]);
    step_ticks(&mut app, 1);
    assert_eq!(app.world().resource::<hand::HandRequests>().last_refused.map(|r| r.1), Some(hand::HandRefused::NotATurn));
    assert_eq!(app.world().resource::<hand::TreeBends>().bends.turns, 0);
    assert!(!app.world().resource::<EventLog>().0.iter().any(|e| matches!(e.event, pomona::sim::Event::HandBranch { .. })));
}
