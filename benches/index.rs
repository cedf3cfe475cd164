//! Opening a log from its attempt index (issue 16: a second open in <= 50 ms) against reading
//! it afresh, on a synthetic zstd log of 300 attempts of 640x480 depth. One line at the end
//! gives both times and their ratio, measured in the same run. In test mode (`cargo test
//! --benches`) 10 attempts.

use std::{hint::black_box, time::Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use graspcaps::log::{
    ReadOptions, TrialLog,
    rig::synthetic::{self, Spec},
};

mod common;

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("archive.mcap");
    std::fs::write(
        &log,
        synthetic::to_vec(&Spec {
            attempts: common::size(300, 10),
            width: 640,
            height: 480,
            frames_per_attempt: 2,
            ..Default::default()
        }),
    )
    .unwrap();
    let fresh = ReadOptions::default();
    let indexed = ReadOptions {
        index: true,
        ..Default::default()
    };
    TrialLog::open(&log, &indexed).unwrap();
    let mut g = c.benchmark_group("open_300_attempts");
    g.bench_function("afresh", |b| {
        b.iter(|| black_box(TrialLog::open(&log, &fresh).unwrap()))
    });
    g.bench_function("from the index", |b| {
        b.iter(|| black_box(TrialLog::open(&log, &indexed).unwrap()))
    });
    g.finish();
    let time = |o: &ReadOptions| {
        let n = common::size(10, 1);
        let t = Instant::now();
        for _ in 0..n {
            black_box(TrialLog::open(&log, o).unwrap());
        }
        t.elapsed().as_secs_f64() / n as f64
    };
    let (a, b) = (time(&fresh), time(&indexed));
    println!(
        "{} bytes, 300 attempts: afresh {:.1} ms, from the index {:.1} ms ({:.0}x faster); goal <= 50 ms: {}",
        std::fs::metadata(&log).unwrap().len(),
        a * 1e3,
        b * 1e3,
        a / b,
        if b <= 0.05 { "met" } else { "NOT met" }
    );
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
