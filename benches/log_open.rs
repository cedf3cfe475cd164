//! Opening a large trial log and listing its attempts, indexed (through the summary) against a
//! linear scan of the same file, with the heap high-water mark of each.
//!
//! The log is synthetic, 640x480 16UC1 depth in uncompressed chunks so its size on disk is real;
//! `GRASPCAPS_BENCH_LOG_MB` sets the size (default 1024; 16 in test mode, `cargo test --benches`).

use std::{
    alloc::{GlobalAlloc, Layout, System},
    hint::black_box,
    sync::atomic::{AtomicUsize, Ordering},
    time::Instant,
};

use criterion::{Criterion, criterion_group, criterion_main};
use graspcaps::log::{
    ReadOptions, TrialLog,
    rig::{
        synthetic::{self, Spec},
        writer::WriterOptions,
    },
};

mod common;

struct Counting;
static CURRENT: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let now = CURRENT.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        CURRENT.fetch_sub(layout.size(), Ordering::Relaxed);
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

fn peak_heap_during(f: impl FnOnce()) -> usize {
    let base = CURRENT.load(Ordering::Relaxed);
    PEAK.store(base, Ordering::Relaxed);
    f();
    PEAK.load(Ordering::Relaxed) - base
}

fn bench(c: &mut Criterion) {
    let mb: u64 = std::env::var("GRASPCAPS_BENCH_LOG_MB")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(common::size(1024, 16));
    let frame = 640 * 480 * 2;
    let frames_per_attempt = 10u32;
    let attempts = ((mb << 20) / (frame * frames_per_attempt as u64)).max(1) as u32;
    let spec = Spec {
        attempts,
        width: 640,
        height: 480,
        frames_per_attempt,
        joint_samples: 100,
        writer: WriterOptions {
            compression: None,
            chunk_size: 4 << 20,
            summary: true,
        },
        ..Default::default()
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("big.mcap");
    let t = Instant::now();
    synthetic::write(
        std::io::BufWriter::new(std::fs::File::create(&path).unwrap()),
        &spec,
    )
    .unwrap();
    let size = std::fs::metadata(&path).unwrap().len();
    eprintln!(
        "wrote {} ({:.0} MB, {attempts} attempts) in {:.1} s",
        path.display(),
        size as f64 / 1e6,
        t.elapsed().as_secs_f64()
    );

    let indexed = ReadOptions::default();
    let linear = ReadOptions {
        force_linear: true,
        ..Default::default()
    };
    let open = |o: &ReadOptions| {
        let log = TrialLog::open(&path, o).unwrap();
        assert_eq!(log.attempts.len(), attempts as usize);
        black_box(log.attempts.len());
    };
    let heap_indexed = peak_heap_during(|| open(&indexed));
    let heap_linear = peak_heap_during(|| open(&linear));
    eprintln!(
        "peak heap while opening: indexed {:.1} MB, linear {:.1} MB (file {:.0} MB; linear/indexed = {:.2})",
        heap_indexed as f64 / 1e6,
        heap_linear as f64 / 1e6,
        size as f64 / 1e6,
        heap_linear as f64 / heap_indexed.max(1) as f64
    );

    let mut g = c.benchmark_group(format!("open_{}MB_log_and_list_attempts", size >> 20));
    g.sample_size(10);
    g.bench_function("indexed", |b| b.iter(|| open(&indexed)));
    g.bench_function("linear", |b| b.iter(|| open(&linear)));
    g.finish();

    // The same two measured back to back here, so the ratio comes from one run.
    let time = |o: &ReadOptions| {
        let t = Instant::now();
        for _ in 0..3 {
            open(o);
        }
        t.elapsed().as_secs_f64() / 3.0
    };
    let (ti, tl) = (time(&indexed), time(&linear));
    eprintln!(
        "open + list: indexed {ti:.3} s, linear {tl:.3} s; linear/indexed = {:.2}",
        tl / ti
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
