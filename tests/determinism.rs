//! The headless App steps a fixed timestep deterministically: two runs of the same scene and seed
//! reach the same state bit for bit. Rapier runs without `enhanced-determinism` here.

mod common;

use bevy::prelude::*;
use bevy_rapier3d::prelude::{ImpulseJoint, Velocity};
use pomona::app::{headless_app, step_ticks};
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
    let labels: Vec<_> = app.world().resource::<Schedules>().iter().map(|(_, s)| s.label()).collect();
    let mut found = Vec::new();
    for label in labels {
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
