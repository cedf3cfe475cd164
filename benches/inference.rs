//! GraspCaps inference with tract at batch 1 and batch 8 (the permutations of one attempt), on
//! the parity fixture's clouds: as shipped (`model::fast` ops, automatic threads: one per core, one for small passes) and
//! stock (tract's own ops, one thread, the whole batch in one pass), the baseline; stock/ours is printed as a ratio. With `GRASPCAPS_PYTHON` pointing at a Python that has
//! onnxruntime (models/training/requirements.txt), the same model and inputs are timed with
//! onnxruntime in the same run and tract/onnxruntime is printed as a ratio.
//! `GRASPCAPS_BENCH_MODEL=FILE.onnx` times another export (for example a paper-size one) instead
//! of `models/graspcaps.onnx`.

use std::{hint::black_box, path::PathBuf, process::Command, time::Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use graspcaps::model::{Model, Options};

/// The allocator the `graspcaps` binary uses (src/main.rs), so the figures are the tool's.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The parity fixture's clouds, shared with the examples.
#[path = "../examples/common/mod.rs"]
mod common;

fn clouds(n: usize) -> Vec<Vec<[f32; 3]>> {
    common::clouds(n).unwrap()
}

fn model_path() -> PathBuf {
    std::env::var_os("GRASPCAPS_BENCH_MODEL")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("models/graspcaps.onnx"))
}

fn bench(c: &mut Criterion) {
    // SAFETY: before this bench starts any thread of its own (criterion runs benches in turn on
    // the main thread).
    unsafe { graspcaps::model::keep_freed_memory() };
    let path = model_path();
    eprintln!("model: {}", path.display());
    let model = Model::load(&path).unwrap();
    let stock = Model::load_with(
        &path,
        Options {
            stock_ops: true,
            threads: 1,
            max_batch: usize::MAX,
        },
    )
    .unwrap();
    let mut g = c.benchmark_group("graspcaps_inference");
    g.sample_size(10);
    for batch in [1usize, 8] {
        let input = clouds(batch);
        model.run(&input).unwrap();
        stock.run(&input).unwrap();
        g.bench_function(format!("tract_batch_{batch}"), |b| {
            b.iter(|| black_box(model.run(&input).unwrap()))
        });
        g.bench_function(format!("tract_stock_batch_{batch}"), |b| {
            b.iter(|| black_box(stock.run(&input).unwrap()))
        });
    }
    g.finish();
    let mean_ms = |m: &Model, input: &[Vec<[f32; 3]>]| {
        let t = Instant::now();
        let n = 10;
        for _ in 0..n {
            black_box(m.run(input).unwrap());
        }
        t.elapsed().as_secs_f64() * 1e3 / n as f64
    };
    for batch in [1usize, 8] {
        let input = clouds(batch);
        let (ours, theirs) = (mean_ms(&model, &input), mean_ms(&stock, &input));
        eprintln!(
            "batch {batch}: tract as shipped {ours:.2} ms, stock tract (its TopK and Reduce, one thread) {theirs:.2} ms; stock/ours = {:.2}",
            theirs / ours
        );
    }

    let Ok(python) = std::env::var("GRASPCAPS_PYTHON") else {
        eprintln!(
            "set GRASPCAPS_PYTHON to a Python with onnxruntime to print tract/onnxruntime ratios"
        );
        return;
    };
    for batch in [1usize, 8] {
        let input = clouds(batch);
        let tract_ms = mean_ms(&model, &input);
        let out = Command::new(&python)
            .arg(root().join("models/training/time_onnxruntime.py"))
            .arg(&path)
            .arg(root().join("tests/data/model/graspcaps-parity.safetensors"))
            .arg(batch.to_string())
            .output()
            .expect("run the onnxruntime timing script");
        let line = String::from_utf8_lossy(&out.stdout).trim().to_string();
        let ort_ms: Option<f64> = line
            .split(": ")
            .nth(1)
            .and_then(|r| r.split(' ').next())
            .and_then(|v| v.parse().ok());
        match ort_ms {
            Some(o) => eprintln!(
                "batch {batch}: tract {tract_ms:.2} ms, {line}; tract/onnxruntime = {:.2}",
                tract_ms / o
            ),
            None => eprintln!(
                "batch {batch}: tract {tract_ms:.2} ms; onnxruntime script said: {line} {}",
                String::from_utf8_lossy(&out.stderr)
            ),
        }
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
