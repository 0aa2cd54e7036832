//! The headless App steps a fixed timestep deterministically: two runs of the same scene and seed
//! reach the same state bit for bit. Rapier runs without `enhanced-determinism` here.

mod common;

use pomona::app::{RunOptions, SimClock, headless_app, step_ticks};
use pomona::world::part_poses;

fn state_after(rel: &str, ticks: u64) -> Vec<(pomona::scene::layout::PartKind, [u32; 7])> {
    let mut app = headless_app(common::scene(rel), RunOptions::default());
    step_ticks(&mut app, ticks);
    assert_eq!(app.world().resource::<SimClock>().tick, ticks);
    part_poses(app.world_mut())
        .into_iter()
        .map(|(kind, t, r)| (kind, [t.x, t.y, t.z, r.x, r.y, r.z, r.w].map(f32::to_bits)))
        .collect()
}

#[test]
fn six_hundred_ticks_twice_give_identical_state() {
    for rel in ["scenes/lab.ron", "scenes/orchard.ron"] {
        let a = state_after(rel, 600);
        let b = state_after(rel, 600);
        assert!(a.len() > 10, "{rel}: only {} parts", a.len());
        assert_eq!(a, b, "{rel}: two runs diverged");
    }
}

#[test]
fn the_simulation_really_moves() {
    // A state comparison is only worth something if the state changes: apples settle on their
    // stems, so their poses after 1 and 600 ticks differ, but only slightly (they hang).
    let early = state_after("scenes/lab.ron", 1);
    let late = state_after("scenes/lab.ron", 600);
    assert_ne!(early, late);
    let mut app = headless_app(common::scene("scenes/lab.ron"), RunOptions::default());
    let start = part_poses(app.world_mut());
    step_ticks(&mut app, 600);
    let end = part_poses(app.world_mut());
    for ((kind, t0, _), (_, t1, _)) in start.iter().zip(&end) {
        assert!(t0.distance(*t1) < 0.01, "{kind:?} moved {} m", t0.distance(*t1));
        assert!(t1.is_finite());
    }
}
