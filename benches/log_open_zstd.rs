//! Opening a zstd-compressed trial log, as `graspcaps info` does, against the practical floor
//! (the `mcap` crate's own plain iteration over every message of the same file) and against
//! PyPI's Python `mcap` reader iterating every message (interpreter start-up included), all in
//! one run; and the second open, from the attempt index kept beside the log.
//!
//! The log is simulated (ray-cast depth, so it compresses like a real one):
//! `GRASPCAPS_BENCH_ZSTD_ATTEMPTS` attempts (default 100) with a planner that only picks the
//! target's highest point, so the log is written fast. `GRASPCAPS_BENCH_ZSTD_LOG=FILE` uses a log
//! of yours instead (the figure: `graspcaps simulate --scenario isolated --attempts 400
//! --seed 3`). The Python reader is `GRASPCAPS_BENCH_PYTHON`, else the test suite's virtual
//! environment (`$CARGO_TARGET_DIR/pyenv`, made by `tests/run`); without one it is left out and
//! the bench says so. In test mode (`cargo test --benches`) the log has 5 attempts and the
//! rounds are one.

use std::{
    hint::black_box,
    path::{Path, PathBuf},
    process::Command,
    time::{Duration, Instant},
};

use criterion::{Criterion, criterion_group, criterion_main};
use graspcaps::{
    grasp::{
        gripper::Grasp,
        planner::{Observation, Planner},
    },
    log::{ReadOptions, TrialLog},
    sim::{objects::builtin_catalog, scene::Scenario, trial},
};
use rand_chacha::ChaCha8Rng;

mod common;

/// Grasps the target's highest point from above: no search, so simulating is quick.
struct Highest;

impl Planner for Highest {
    fn name(&self) -> String {
        "highest point".into()
    }
    fn plan(&mut self, seen: &Observation, _: &mut ChaCha8Rng) -> Option<Grasp> {
        let top = seen
            .target
            .iter()
            .copied()
            .max_by(|a, b| a.z.total_cmp(&b.z))?;
        Some(Grasp {
            point: top,
            position: top,
            rotation: Default::default(),
            width: 0.08,
            quality: 0.5,
        })
    }
}

fn simulated(dir: &Path, attempts: u32) -> PathBuf {
    let path = dir.join("zstd.mcap");
    let spec = trial::TrialSpec {
        grip_n: graspcaps::grasp::gripper::DEFAULT_FORCE_N,
        camera: graspcaps::sim::sensor::CameraChoice::Rig,
        scenario: Scenario::Isolated,
        attempts,
        seed: 3,
        objects: builtin_catalog(),
        chunk_size: 4 << 20,
        rounds: None,
        segmentation: Default::default(),
    };
    let file = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
    trial::run(file, &spec, &mut Highest).unwrap();
    path
}

/// A Python that can `import mcap`, if there is one.
fn python() -> Option<PathBuf> {
    let candidates = std::env::var_os("GRASPCAPS_BENCH_PYTHON")
        .map(PathBuf::from)
        .into_iter()
        .chain(std::iter::once(
            PathBuf::from(std::env::var_os("CARGO_TARGET_DIR").unwrap_or("target".into()))
                .join("pyenv/bin/python"),
        ));
    for p in candidates {
        let ok = Command::new(&p)
            .args(["-c", "import mcap.reader"])
            .output()
            .is_ok_and(|o| o.status.success());
        if ok {
            return Some(p);
        }
    }
    None
}

const PY_ITER: &str = "import sys\nfrom mcap.reader import make_reader\nn = 0\nwith open(sys.argv[1], 'rb') as f:\n    for _ in make_reader(f).iter_messages():\n        n += 1\nprint(n)\n";

/// Every message through the `mcap` crate's plain iteration (it decompresses every chunk).
fn mcap_crate(path: &Path) -> usize {
    let file = std::fs::File::open(path).unwrap();
    // SAFETY: the bench's own file, not written while mapped.
    let map = unsafe { memmap2::Mmap::map(&file) }.unwrap();
    mcap::MessageStream::new(&map)
        .unwrap()
        .map(|m| black_box(m.unwrap().data.len()))
        .fold(0, |n, _| n + 1)
}

/// What `graspcaps info --no-cache` reads.
fn afresh() -> ReadOptions {
    ReadOptions {
        validate_all: true,
        ..Default::default()
    }
}

fn timed(f: impl FnOnce()) -> f64 {
    let s = Instant::now();
    f();
    s.elapsed().as_secs_f64()
}

fn median(mut t: Vec<f64>) -> f64 {
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let path = match std::env::var_os("GRASPCAPS_BENCH_ZSTD_LOG") {
        Some(p) => {
            // A copy, so the index written beside it stays in the temporary folder.
            let copy = dir.path().join("zstd.mcap");
            std::fs::copy(&p, &copy).unwrap();
            copy
        }
        None => {
            let n = std::env::var("GRASPCAPS_BENCH_ZSTD_ATTEMPTS")
                .ok()
                .and_then(|v| v.parse().ok())
                .unwrap_or(common::size(100, 5));
            let t = Instant::now();
            let p = simulated(dir.path(), n);
            eprintln!(
                "simulated {n} attempts in {:.1} s",
                t.elapsed().as_secs_f64()
            );
            p
        }
    };
    let size = std::fs::metadata(&path).unwrap().len();
    let messages = mcap_crate(&path);
    let attempts = TrialLog::open(&path, &afresh()).unwrap().attempts.len();
    eprintln!(
        "log: {:.1} MB, {messages} messages, {attempts} attempts, {} threads",
        size as f64 / 1e6,
        rayon::current_num_threads()
    );
    let open = |o: &ReadOptions| {
        let log = TrialLog::open(&path, o).unwrap();
        assert_eq!(log.attempts.len(), attempts);
        black_box(log.attempts.len());
    };
    let indexed = ReadOptions {
        index: true,
        ..afresh()
    };
    open(&indexed); // writes the index

    let mut g = c.benchmark_group(format!("open_{}MB_zstd_log", size >> 20));
    g.sample_size(10).measurement_time(Duration::from_secs(8));
    g.bench_function("graspcaps_info_afresh", |b| b.iter(|| open(&afresh())));
    g.bench_function("graspcaps_info_indexed", |b| b.iter(|| open(&indexed)));
    g.bench_function("mcap_crate_plain_iteration", |b| {
        b.iter(|| black_box(mcap_crate(&path)))
    });
    g.finish();

    // The same measured in turns, each reader once per round, so that the ratios come from one
    // run and a machine that speeds up or slows down during it weighs on every reader alike.
    let script = dir.path().join("iter.py");
    std::fs::write(&script, PY_ITER).unwrap();
    let py = python();
    let rounds = common::size(5, 1);
    let (mut ours, mut again, mut floor, mut py_times) = (vec![], vec![], vec![], vec![]);
    for _ in 0..rounds {
        ours.push(timed(|| open(&afresh())));
        again.push(timed(|| open(&indexed)));
        floor.push(timed(|| assert_eq!(mcap_crate(&path), messages)));
        if let Some(py) = &py {
            py_times.push(timed(|| {
                let out = Command::new(py).arg(&script).arg(&path).output().unwrap();
                assert!(out.status.success());
                let n: usize = String::from_utf8_lossy(&out.stdout).trim().parse().unwrap();
                assert_eq!(n, messages);
            }));
        }
    }
    let (ours, again, floor) = (median(ours), median(again), median(floor));
    eprintln!(
        "medians of {rounds} rounds: graspcaps afresh {ours:.3} s, from the index {:.1} ms, mcap crate plain iteration {floor:.3} s; afresh / mcap crate = {:.2}",
        again * 1e3,
        ours / floor
    );
    match py {
        Some(py) => {
            let py_time = median(py_times);
            eprintln!(
                "PyPI mcap reader ({}) {py_time:.3} s; PyPI / graspcaps afresh = {:.1}x, PyPI / from the index = {:.0}x",
                py.display(),
                py_time / ours,
                py_time / again
            );
        }
        None => eprintln!(
            "PyPI reader left out: no Python with `mcap` (set GRASPCAPS_BENCH_PYTHON, or run tests/run once to make $CARGO_TARGET_DIR/pyenv)"
        ),
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
