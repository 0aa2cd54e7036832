//! RRT-Connect: Pomona's (`planning::rrt`) beside the `rrt` crate's (openrr) `dual_rrt_connect`,
//! in one run, on the same problems with the same free-space check: each new state is tested, as
//! the crate does, with the same ε and iteration budget. ε (2 cm) is under the wall's thickness
//! (4 cm), so that no step can jump the wall unchecked. Prints both planners' median solve
//! times, success rates and the ratio; criterion then times one solve of each.

use std::cell::RefCell;
use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use glam::DVec3;
use pomona::planning::rrt::analytic::BallsAndBoxes;
use pomona::planning::rrt::{Params, Space, Tree, rrt_connect};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const START: DVec3 = DVec3::new(0.1, 0.1, 0.1);
const GOAL: DVec3 = DVec3::new(0.9, 0.9, 0.9);
const PARAMS: Params = Params { epsilon: 0.02, max_iterations: 5000 };
const SEEDS: u64 = 40;

fn problems() -> Vec<(&'static str, BallsAndBoxes)> {
    // Check step 0: only each new state is tested, as the `rrt` crate tests it.
    vec![("window_15cm", BallsAndBoxes::wall_with_window(0.15, 0.0)), ("window_8cm", BallsAndBoxes::wall_with_window(0.08, 0.0))]
}

fn ours(w: &BallsAndBoxes, seed: u64) -> bool {
    let (mut a, mut b) = (Tree::new(w, START), Tree::new(w, GOAL));
    rrt_connect(w, &mut a, &mut b, PARAMS, &mut ChaCha8Rng::seed_from_u64(seed)).is_ok()
}

fn theirs(w: &BallsAndBoxes, seed: u64) -> bool {
    let rng = RefCell::new(ChaCha8Rng::seed_from_u64(seed));
    let sample = || {
        let mut r = rng.borrow_mut();
        vec![r.random::<f64>(), r.random(), r.random()]
    };
    let free = |p: &[f64]| w.state_free(&DVec3::new(p[0], p[1], p[2]));
    rrt::dual_rrt_connect(&START.to_array(), &GOAL.to_array(), free, sample, PARAMS.epsilon, PARAMS.max_iterations).is_ok()
}

/// Median seconds per solve and the share solved, over the seeds.
fn measure(w: &BallsAndBoxes, planner: fn(&BallsAndBoxes, u64) -> bool) -> (f64, f64) {
    let mut times = Vec::new();
    let mut solved = 0;
    for seed in 0..SEEDS {
        let t = Instant::now();
        solved += planner(w, seed) as u32;
        times.push(t.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    (times[times.len() / 2], solved as f64 / SEEDS as f64)
}

fn rrt_connect_against_the_rrt_crate(c: &mut Criterion) {
    for (name, w) in problems() {
        let (ours_t, ours_ok) = measure(&w, ours);
        let (theirs_t, theirs_ok) = measure(&w, theirs);
        println!(
            "{name}: pomona median {:.3} ms, solved {:.0} %; rrt crate median {:.3} ms, solved {:.0} %; rrt crate / pomona time {:.2}",
            ours_t * 1e3,
            ours_ok * 100.0,
            theirs_t * 1e3,
            theirs_ok * 100.0,
            theirs_t / ours_t
        );
        let mut group = c.benchmark_group(name);
        let mut seed = 0;
        group.bench_function("pomona", |b| {
            b.iter(|| {
                seed = (seed + 1) % SEEDS;
                black_box(ours(&w, seed))
            })
        });
        group.bench_function("rrt_crate", |b| {
            b.iter(|| {
                seed = (seed + 1) % SEEDS;
                black_box(theirs(&w, seed))
            })
        });
        group.finish();
    }
}

criterion_group!(benches, rrt_connect_against_the_rrt_crate);
criterion_main!(benches);
