//! The headless App steps a fixed timestep deterministically: two runs of the same scene and seed
//! reach the same state bit for bit. Rapier runs without `enhanced-determinism` here.

mod common;

use bevy::prelude::*;
use bevy_rapier3d::prelude::{ImpulseJoint, Velocity};
use pomona::app::{headless_app, schedule_labels, step_ticks};
use pomona::sim::{RunOptions, SimClock};
use pomona::scene::layout::PartKind;
use pomona::world::{Apple, part_poses};

type State = Vec<(PartKind, [u32; 7])>;

fn bits(poses: Vec<(PartKind, Vec3, Quat)>) -> State {
    poses.into_iter().map(|(kind, t, r)| (kind, [t.x, t.y, t.z, r.x, r.y, r.z, r.w].map(f32::to_bits))).collect()
}

/// Runs `ticks` ticks; with `drop_apples` every apple is cut from its stem after the first tick and
/// thrown sideways, so that it falls, bounces and rolls: contact-rich motion, where any
/// nondeterminism would show.
fn run(rel: &str, ticks: u64, drop_apples: bool) -> (State, State) {
    let mut app = headless_app(common::scene(rel), RunOptions::default());
    step_ticks(&mut app, 1);
    if drop_apples {
        let world = app.world_mut();
        let mut apples: Vec<(Entity, usize)> = world.query::<(Entity, &Apple)>().iter(world).map(|(e, a)| (e, a.index)).collect();
        apples.sort_by_key(|(_, i)| *i);
        for (entity, i) in apples {
            let side = Vec3::new((i as f32 * 1.7).sin(), (i as f32 * 2.3).cos(), 0.5) * 0.8;
            world.entity_mut(entity).remove::<ImpulseJoint>().insert(Velocity { linear: side, angular: Vec3::new(1.0, -2.0, 0.5) });
        }
    }
    let start = bits(part_poses(app.world_mut()));
    step_ticks(&mut app, ticks - 1);
    assert_eq!(app.world().resource::<SimClock>().tick, ticks);
    (start, bits(part_poses(app.world_mut())))
}

#[test]
fn six_hundred_ticks_twice_give_identical_state() {
    for rel in ["scenes/lab.ron", "scenes/orchard.ron"] {
        let (_, a) = run(rel, 600, false);
        let (_, b) = run(rel, 600, false);
        assert!(a.len() > 10, "{rel}: only {} parts", a.len());
        assert_eq!(a, b, "{rel}: two runs diverged");
    }
}

#[test]
fn falling_bouncing_apples_are_deterministic() {
    let (start, a) = run("scenes/orchard.ron", 600, true);
    let (_, b) = run("scenes/orchard.ron", 600, true);
    let moved = start.iter().zip(&a).filter(|(s, e)| s != e).count();
    let apples = common::scene("scenes/orchard.ron").geometry.apples.len();
    assert!(moved >= apples, "only {moved} parts moved: the {apples} apples did not all fall");
    assert_eq!(a, b, "two runs of falling apples diverged");
}

#[test]
fn apples_on_their_stems_hang_still() {
    let mut app = headless_app(common::scene("scenes/lab.ron"), RunOptions::default());
    let start = part_poses(app.world_mut());
    step_ticks(&mut app, 600);
    for ((kind, t0, _), (_, t1, _)) in start.iter().zip(&part_poses(app.world_mut())) {
        assert!(t0.distance(*t1) < 0.001, "{kind:?} moved {} m", t0.distance(*t1));
    }
}

#[test]
fn no_two_of_our_systems_run_in_an_order_left_to_chance_in_any_schedule() {
    // Outside the fixed tick too: state transitions (both machines may change state in one
    // tick), entry and exit systems, start-up. The schedule's choice among unordered systems
    // follows type hashes, so an unrelated new type could otherwise reorder them. Pairs inside
    // bevy_state's own entity-scoping systems (which we do not use) are left out.
    use bevy::ecs::schedule::{LogLevel, ScheduleBuildSettings};
    let mut app = headless_app(common::scene("scenes/lab.ron"), RunOptions::default());
    let mut found = Vec::new();
    for label in schedule_labels(app.world()) {
        app.edit_schedule(label, |s| {
            s.set_build_settings(ScheduleBuildSettings { ambiguity_detection: LogLevel::Error, ..Default::default() });
        });
        if let Err(e) = app.world_mut().schedule_scope(label, |world, s| s.initialize(world).map_err(|e| e.to_string(s.graph(), world))) {
            found.extend(e.lines().filter(|l| l.starts_with(" -- ") && !l.contains("_entities_")).map(|l| format!("{label:?}: {l}")));
        }
    }
    assert!(found.is_empty(), "{}", found.join("\n"));
}

#[test]
fn no_two_systems_of_the_tick_run_in_an_order_left_to_chance() {
    // Two systems with conflicting access and no order between them run in whichever order the
    // executor picks: a change elsewhere in the schedule could then change the run. Bevy's
    // ambiguity check, made an error, must find none in the fixed tick.
    use bevy::ecs::schedule::{LogLevel, ScheduleBuildSettings};
    let mut app = headless_app(common::scene("scenes/lab.ron"), RunOptions::default());
    app.edit_schedule(FixedUpdate, |s| {
        s.set_build_settings(ScheduleBuildSettings { ambiguity_detection: LogLevel::Error, ..Default::default() });
    });
    let built = app.world_mut().schedule_scope(FixedUpdate, |world, s| s.initialize(world).map_err(|e| e.to_string(s.graph(), world)));
    if let Err(e) = built {
        panic!("{e}");
    }
}

/// Records every pair of our (or rapier's) systems that both defer commands and have no order
/// between them.
/// Bevy's ambiguity check does not see these (commands are not an access), yet the schedule
/// applies their commands in its own order among them, which follows type hashes: the order in
/// which bodies and colliders reach rapier, and so a run, could then change with an unrelated
/// new type.
#[derive(Clone, Debug, Default)]
struct UnorderedCommands(std::sync::Arc<std::sync::Mutex<Vec<String>>>);

impl bevy::ecs::schedule::ScheduleBuildPass for UnorderedCommands {
    type EdgeOptions = ();

    fn add_dependency(&mut self, _: bevy::ecs::schedule::NodeId, _: bevy::ecs::schedule::NodeId, _: Option<&()>) {}

    fn collapse_set(
        &mut self,
        _: bevy::ecs::schedule::SystemSetKey,
        _: &indexmap::IndexSet<bevy::ecs::schedule::SystemKey, bevy::platform::hash::FixedHasher>,
        _: &bevy::ecs::schedule::graph::DiGraph<bevy::ecs::schedule::NodeId>,
    ) -> impl Iterator<Item = (bevy::ecs::schedule::NodeId, bevy::ecs::schedule::NodeId)> {
        std::iter::empty()
    }

    fn build(
        &mut self,
        _: &mut World,
        graph: &mut bevy::ecs::schedule::ScheduleGraph,
        dependencies: bevy::ecs::schedule::FlattenedDependencies<'_>,
    ) -> Result<(), bevy::ecs::schedule::ScheduleBuildError> {
        use bevy::ecs::system::System;
        let mut dag = bevy::ecs::schedule::graph::Dag::new();
        *dag.graph_mut() = dependencies.graph().clone();
        let analysis = dag.analyze().expect("the dependencies have no cycle");
        // Ours and rapier's: bevy's own systems among themselves (a state's resources inserted,
        // its scoped entities) spawn no body.
        let deferring = |key| {
            graph.systems.get(key).is_some_and(|s| {
                let name = s.name().to_string();
                s.has_deferred() && (name.starts_with("pomona::") || name.starts_with("bevy_rapier3d::"))
            })
        };
        let mut found = self.0.lock().unwrap();
        for &(a, b) in analysis.disconnected() {
            if deferring(a) && deferring(b) {
                let name = |key| graph.systems.get(key).map(|s| s.name().to_string()).unwrap_or_default();
                found.push(format!("{} / {}", name(a), name(b)));
            }
        }
        Ok(())
    }
}

#[test]
fn no_two_systems_that_defer_commands_run_in_an_order_left_to_chance() {
    let mut app = headless_app(common::scene("scenes/lab.ron"), RunOptions::default());
    let mut found = Vec::new();
    for label in schedule_labels(app.world()) {
        let pairs = UnorderedCommands::default();
        let seen = pairs.0.clone();
        app.edit_schedule(label, |s| {
            s.add_build_pass(pairs.clone());
        });
        app.world_mut().schedule_scope(label, |world, s| s.initialize(world).expect("the schedule builds"));
        found.extend(seen.lock().unwrap().iter().map(|p| format!("{label:?}: {p}")));
    }
    assert!(found.is_empty(), "{}", found.join("\n"));
}

#[test]
fn rapier_numbers_bodies_and_colliders_in_the_order_the_scene_spawns_them() {
    // Not in the order Bevy's queries meet their archetypes, which follows hashes of archetype
    // ids and so differs between the viewer and a headless run (rapier's order of contacts
    // follows these numbers).
    use bevy_rapier3d::plugin::context::{RapierContextColliders, RapierRigidBodySet};
    use pomona::robot::ArmLink;
    use pomona::world::WorldPart;
    for rel in ["scenes/lab.ron", "scenes/orchard.ron"] {
        let scene = common::scene(rel);
        let mut app = headless_app(scene.clone(), RunOptions::default());
        step_ticks(&mut app, 1);
        let world = app.world_mut();
        let arm_of: Vec<(Entity, usize)> = world.query::<(Entity, &pomona::robot::Arm)>().iter(world).map(|(e, a)| (e, a.index)).collect();
        let mut parts = world.query::<(Option<&WorldPart>, Option<&ArmLink>, Has<pomona::world::TreeBody>)>();
        let mut contexts = world.query::<(&RapierContextColliders, &RapierRigidBodySet)>();
        let (colliders, bodies) = contexts.single(world).unwrap();
        let mut name = |entity: Option<Entity>| -> String {
            let (part, link, tree) = parts.get(world, entity.expect("an entity per handle")).unwrap();
            match (part, link, tree) {
                (Some(p), _, _) => format!("{:?}", p.kind),
                (_, Some(l), _) => format!("arm {} link {}", arm_of.iter().find(|(e, _)| *e == l.arm).unwrap().1, l.link),
                (_, _, true) => "tree".into(),
                _ => "something else".into(),
            }
        };
        let collider_order: Vec<String> = colliders.colliders.iter().map(|(h, _)| name(colliders.collider_entity(h))).collect();
        let body_order: Vec<String> = bodies.bodies.iter().map(|(h, _)| name(bodies.rigid_body_entity(h))).collect();
        let all_parts: Vec<String> = pomona::scene::layout::world_parts(&scene.spec, &scene.geometry).iter().map(|p| format!("{:?}", p.kind)).collect();
        // Leaves have no colliders: the foliage model is their physics.
        let world_parts: Vec<String> = all_parts.into_iter().filter(|k| !k.starts_with("Leaf")).collect();
        let mut links = Vec::new();
        for (index, model) in scene.robots.iter().enumerate() {
            for (link, l) in model.links.iter().enumerate() {
                links.push((format!("arm {index} link {link}"), !l.collisions.is_empty()));
            }
        }
        let expected_colliders: Vec<String> = world_parts.iter().cloned().chain(links.iter().filter(|(_, c)| *c).map(|(n, _)| n.clone())).collect();
        assert_eq!(collider_order, expected_colliders, "{rel}: colliders");
        let fixed_or_apple = world_parts.iter().filter(|k| !k.starts_with("Branch") && !k.starts_with("Leaf")).cloned();
        let expected_bodies: Vec<String> = std::iter::once("tree".to_string()).chain(fixed_or_apple).chain(links.iter().map(|(n, _)| n.clone())).collect();
        assert_eq!(body_order, expected_bodies, "{rel}: bodies");
    }
}
