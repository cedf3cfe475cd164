//! Time per attempt on real frames (issue 30's goals: mean <= 200 ms at 640x480 and <= 300 ms at
//! 1280x720 on 2 cores, the slowest <= 500 ms), with a simulated pile attempt as the peer in the
//! same run: every attempt of the real-frame benchmark (`tests/data/real-frames/`) replayed with
//! the shipped GraspCaps as `graspcaps replay` replays it (`replay::attempt`: perception, eight
//! permutations, grasp selection), grouped by frame size, and the attempts of a simulated pile log
//! (6 attempts, seed 11, as `benches/replay.rs`). Prints each group's mean and slowest attempt
//! and its mean as a ratio of the simulated one's, then the benchmark's scores
//! (`real_frames::evaluate`, both models). In test mode (`cargo test --benches`) one frame of each
//! size and a 2-attempt pile, and no scores.

use std::{
    collections::BTreeMap,
    hint::black_box,
    path::Path,
    time::{Duration, Instant},
};

use criterion::{Criterion, criterion_group, criterion_main};
use graspcaps::{
    grasp::Settings,
    log::{ReadOptions, TrialLog},
    model::Model,
    real_frames, replay,
};

mod common;

fn bench(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = root.join("tests/data/real-frames");
    let model = Model::load(&root.join("models/graspcaps.onnx")).unwrap();
    let settings = Settings::default();
    let mut logs: Vec<TrialLog> = real_frames::logs(&dir)
        .unwrap()
        .into_iter()
        .map(|(p, _)| TrialLog::open(&p, &ReadOptions::default()).unwrap())
        .collect();
    if !common::measuring() {
        // One frame of each size.
        let mut seen = std::collections::BTreeSet::new();
        logs.retain(|l| {
            let k = l.attempts[0].intrinsics.as_ref().unwrap();
            seen.insert((k.width, k.height))
        });
    }
    let (_tmp, sim) = common::simulated_pile(common::size(6, 2), 11);
    // Every attempt once: the figures the goals are about.
    let time = |log: &TrialLog, a: &graspcaps::log::Attempt| {
        let t = Instant::now();
        let r = replay::attempt(log, a, &model, &settings, 1);
        // Perceived and classified (a grasp may not be found: that is a replay's answer too).
        assert!(
            r.predicted_class.is_some(),
            "attempt {}: {:?}",
            a.attempt,
            r.problem
        );
        t.elapsed().as_secs_f64() * 1e3
    };
    let stats = |ms: &[f64]| {
        (
            ms.iter().sum::<f64>() / ms.len() as f64,
            ms.iter().copied().fold(0.0, f64::max),
        )
    };
    let sim_ms: Vec<f64> = sim.attempts.iter().map(|a| time(&sim, a)).collect();
    let (sim_mean, sim_max) = stats(&sim_ms);
    eprintln!(
        "simulated pile 640x480: {} attempts, {sim_mean:.0} ms mean, slowest {sim_max:.0} ms",
        sim_ms.len()
    );
    let mut by_size: BTreeMap<(u32, u32), Vec<f64>> = BTreeMap::new();
    for log in &logs {
        for a in &log.attempts {
            let k = a.intrinsics.as_ref().unwrap();
            by_size
                .entry((k.width, k.height))
                .or_default()
                .push(time(log, a));
        }
    }
    for ((w, h), ms) in &by_size {
        let (mean, max) = stats(ms);
        eprintln!(
            "real {w}x{h}: {} attempts, {mean:.0} ms mean, slowest {max:.0} ms; {:.2}x the simulated attempt's mean",
            ms.len(),
            mean / sim_mean
        );
    }
    if common::measuring() {
        let baseline = Model::load(&root.join("models/baseline.onnx")).unwrap();
        let e = real_frames::evaluate(
            &dir,
            &[&model, &baseline],
            &["graspcaps".into(), "baseline".into()],
            &settings,
            1,
            &|| {},
        )
        .unwrap();
        let text = e.text();
        let summary = &text[text.find("Summary").unwrap_or(0)..];
        eprintln!("{summary}");
    }
    let mut g = c.benchmark_group("real_frame_attempt");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    for log in &logs {
        let k = log.attempts[0].intrinsics.as_ref().unwrap();
        let name = format!("{}x{}", k.width, k.height);
        if earlier_of_same_size(&logs, log) {
            continue;
        }
        let mut next = 0;
        g.bench_function(name, |b| {
            b.iter(|| {
                let a = &log.attempts[next % log.attempts.len()];
                next += 1;
                black_box(replay::attempt(log, a, &model, &settings, 1))
            })
        });
    }
    let mut next = 0;
    g.bench_function("simulated 640x480", |b| {
        b.iter(|| {
            let a = &sim.attempts[next % sim.attempts.len()];
            next += 1;
            black_box(replay::attempt(&sim, a, &model, &settings, 1))
        })
    });
    g.finish();
}

/// Whether an earlier log than `log` has the same frame size (one criterion bench per size).
fn earlier_of_same_size(logs: &[TrialLog], log: &TrialLog) -> bool {
    let size = |l: &TrialLog| {
        let k = l.attempts[0].intrinsics.as_ref().unwrap();
        (k.width, k.height)
    };
    logs.iter()
        .take_while(|l| !std::ptr::eq(*l, log))
        .any(|l| size(l) == size(log))
}

criterion_group!(benches, bench);
criterion_main!(benches);
