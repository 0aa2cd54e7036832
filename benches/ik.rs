//! FK and IK per call on the UR5 (tool0): the analytic solver (all solutions) against the
//! damped-least-squares numeric solver as the baseline, measured in the same run.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use glam::DAffine3;
use pomona::robot::kinematics::{ArmKinematics, numeric_ik};
use pomona::robot::model::RobotModel;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn setup() -> (ArmKinematics, Vec<[f64; 6]>, Vec<DAffine3>) {
    let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
    let model = RobotModel::load(&assets.join("urdf/ur5.urdf"), &assets).unwrap();
    let arm = ArmKinematics::new(&model, "tool0").unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let qs: Vec<[f64; 6]> = (0..256).map(|_| std::array::from_fn(|i| rng.random_range(arm.chain.limits[i].0..arm.chain.limits[i].1))).collect();
    let targets = qs.iter().map(|q| arm.chain.forward(q)).collect();
    (arm, qs, targets)
}

fn kinematics(c: &mut Criterion) {
    let (arm, qs, targets) = setup();
    let ur = arm.analytic.clone().expect("UR5 is analytic");
    let mut group = c.benchmark_group("ur5");
    let mut i = 0;
    group.bench_function("fk", |b| {
        b.iter(|| {
            i = (i + 1) % qs.len();
            black_box(arm.chain.forward(black_box(&qs[i])))
        })
    });
    group.bench_function("ik_analytic_all_solutions", |b| {
        b.iter(|| {
            i = (i + 1) % qs.len();
            black_box(ur.solve_all(&arm.chain, black_box(&targets[i]), &qs[i]).unwrap())
        })
    });
    // The baseline: numeric IK from a seed 0.1 rad off in every joint (one solution only).
    let seeds: Vec<Vec<f64>> = qs.iter().map(|q| q.iter().map(|v| v + 0.1).collect()).collect();
    group.bench_function("ik_numeric_dls_one_solution", |b| {
        b.iter(|| {
            i = (i + 1) % qs.len();
            black_box(numeric_ik(&arm.chain, black_box(&targets[i]), &seeds[i]).ok())
        })
    });
    group.finish();
}

criterion_group!(benches, kinematics);
criterion_main!(benches);
