//! Replaying one pile attempt (issue 13's goal: under 500 ms with the shipped model): a simulated
//! pile log (`GRASPCAPS_BENCH_ATTEMPTS` attempts, default 6, of the annealing planner, seed
//! `GRASPCAPS_BENCH_SEED`, default 11, as `graspcaps simulate --scenario pile` writes it) replayed
//! attempt by attempt as `graspcaps replay` does (`replay::attempt`: perception with the pile's
//! default segmentation, eight permutations through the network, grasp selection and judging),
//! with the shipped GraspCaps and, as its peer in the same run, the shipped baseline. Prints each
//! model's mean and slowest attempt and GraspCaps' time as a ratio of the baseline's. In test
//! mode (`cargo test --benches`) the log has 2 attempts.

use std::{
    hint::black_box,
    path::Path,
    time::{Duration, Instant},
};

use criterion::{Criterion, criterion_group, criterion_main};
use graspcaps::{grasp::Settings, model::Model, replay};

mod common;

fn env(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn bench(c: &mut Criterion) {
    let (_dir, log) = common::simulated_pile(
        env("GRASPCAPS_BENCH_ATTEMPTS", common::size(6, 2)) as u32,
        env("GRASPCAPS_BENCH_SEED", 11),
    );
    let models = ["graspcaps", "baseline"].map(|name| {
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("models/{name}.onnx"));
        (name, Model::load(&file).unwrap())
    });
    let settings = Settings::default();
    // One pass over every attempt per model first: the figures the goal is about.
    let mut means = Vec::new();
    for (name, model) in &models {
        let ms: Vec<f64> = log
            .attempts
            .iter()
            .map(|a| {
                let t = Instant::now();
                let r = replay::attempt(&log, a, model, &settings, 1);
                assert!(
                    r.problem.is_none(),
                    "attempt {}: {:?}",
                    a.attempt,
                    r.problem
                );
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        let mean = ms.iter().sum::<f64>() / ms.len() as f64;
        let max = ms.iter().copied().fold(0.0, f64::max);
        eprintln!(
            "{name}: {} pile attempts, {mean:.0} ms mean, slowest {max:.0} ms",
            ms.len()
        );
        means.push(mean);
    }
    eprintln!(
        "graspcaps / baseline: {:.2}x the baseline's time per attempt",
        means[0] / means[1]
    );
    let mut g = c.benchmark_group("replay_pile_attempt");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    for (name, model) in &models {
        let mut next = 0;
        g.bench_function(*name, |b| {
            b.iter(|| {
                let a = &log.attempts[next % log.attempts.len()];
                next += 1;
                black_box(replay::attempt(&log, a, model, &settings, 1))
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
