//! Reviewing an archive: `GRASPCAPS_BENCH_ARCHIVE_LOGS` logs (default 500) of 20 attempts each
//! (10,000 attempts; copies of one synthetic zstd log with 640x480 depth, each its own file with
//! its own index) opened by the review's background loader and added to the review list, as
//! `graspcaps review DIR` does: the first time (every log indexed) and then from the indexes,
//! in one run, with the process's peak resident memory for each (`VmHWM`, reset in between).
//! Goals: the indexed list under 1 s, under 500 MB. In test mode (`cargo test --benches`) 5 logs.

use std::{hint::black_box, path::PathBuf, time::Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use graspcaps::{
    log::{
        ReadOptions,
        rig::{
            synthetic::{self, Spec},
            writer::WriterOptions,
        },
    },
    review::{app::App, loader},
};

mod common;

/// Peak resident memory of this process so far, in MB, and resets it (Linux).
fn peak_mb_and_reset() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let kb: f64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))?
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    std::fs::write("/proc/self/clear_refs", "5").ok()?;
    Some(kb / 1024.0)
}

/// Opens every log with the review's loader and adds it to the list; the attempts listed.
fn list(paths: &[PathBuf]) -> usize {
    let options = ReadOptions {
        index: true,
        ..Default::default()
    };
    let l = loader::spawn(paths.to_vec(), options);
    let mut app = App::shared(Vec::new());
    app.loading.total = paths.len();
    while !app.loading.finished() {
        let (added, failed) = app.add_loaded(l.ready());
        assert!(failed.is_empty(), "{failed:?}");
        if added.is_empty() {
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }
    black_box(app.visible.len())
}

fn bench(c: &mut Criterion) {
    let n: usize = std::env::var("GRASPCAPS_BENCH_ARCHIVE_LOGS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(common::size(500, 5));
    let dir = tempfile::tempdir().unwrap();
    let spec = Spec {
        attempts: 20,
        width: 640,
        height: 480,
        frames_per_attempt: 1,
        joint_samples: 150,
        writer: WriterOptions::default(),
        ..Default::default()
    };
    let first = dir.path().join("log0000.mcap");
    synthetic::write(
        std::io::BufWriter::new(std::fs::File::create(&first).unwrap()),
        &spec,
    )
    .unwrap();
    let mut paths = vec![first.clone()];
    for i in 1..n {
        let p = dir.path().join(format!("log{i:04}.mcap"));
        std::fs::copy(&first, &p).unwrap();
        paths.push(p);
    }
    let size = std::fs::metadata(&first).unwrap().len();
    eprintln!(
        "archive: {n} logs of {:.1} MB, {} attempts",
        size as f64 / 1e6,
        n * spec.attempts as usize
    );
    peak_mb_and_reset();
    let t = Instant::now();
    let attempts = list(&paths);
    let afresh = t.elapsed().as_secs_f64();
    let afresh_mb = peak_mb_and_reset();
    assert_eq!(attempts, n * spec.attempts as usize);
    let t = Instant::now();
    assert_eq!(list(&paths), attempts);
    let indexed = t.elapsed().as_secs_f64();
    let indexed_mb = peak_mb_and_reset();
    let mb = |m: Option<f64>| m.map_or("?".to_string(), |m| format!("{m:.0} MB"));
    eprintln!(
        "review list of {attempts} attempts: first time (indexing) {afresh:.2} s, peak {}; from the indexes {indexed:.3} s, peak {}; first / indexed = {:.1}",
        mb(afresh_mb),
        mb(indexed_mb),
        afresh / indexed
    );
    let mut g = c.benchmark_group(format!("review_archive_{n}_logs"));
    g.sample_size(10);
    g.bench_function("list_from_indexes", |b| b.iter(|| list(&paths)));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
