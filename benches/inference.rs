//! GraspCaps inference with tract at batch 1 and batch 8 (the permutations of one attempt), on
//! the parity fixture's views with every input the model takes (the segment geometry of a
//! geometry model): as shipped (`model::fast` ops, automatic threads: one per core, one for small
//! passes), stock (tract's own ops, one thread, the whole batch in one pass), as shipped but with
//! each k-NN unfused (`Options::unfused_knn`: a score product, then a selection) and the shipped
//! baseline, all in one run, printed as ratios. Then the batch-8 pass against its floor: the
//! multiply-adds tract's cost model counts in the plan ([`Model::fmas`]), at the rate tract
//! multiplies large matrices on this machine, measured in the same rounds (below).
//!
//! With `GRASPCAPS_PYTHON` pointing at a Python that has onnxruntime
//! (`models/training/requirements.txt`), the same models and inputs are timed with onnxruntime
//! (`models/training/time_onnxruntime.py`) and tract/onnxruntime is printed. With
//! `GRASPCAPS_BENCH_JSON=FILE` the bench's own figures are also written there as JSON (the model
//! card reads `models/training/logs/bench-inference.json`): after criterion's, three rounds that
//! each time both models with tract (the median of 20 passes) and with onnxruntime, each figure
//! the median over the rounds. `GRASPCAPS_BENCH_MODEL=FILE.onnx` times another
//! export instead of `models/graspcaps.onnx`. In test mode (`cargo test --benches`)
//! each figure is one pass.

use std::{hint::black_box, path::PathBuf, process::Command, time::Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use graspcaps::model::{Model, Options};
use tract_onnx::prelude::*;

/// The allocator the `graspcaps` binary uses (src/main.rs), so the figures are the tool's.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

mod common;

/// The parity fixture's inputs, shared with the examples.
#[path = "../examples/common/mod.rs"]
mod inputs;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn model_path() -> PathBuf {
    std::env::var_os("GRASPCAPS_BENCH_MODEL")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("models/graspcaps.onnx"))
}

/// A model with its fixture inputs at batch 1 and 8.
struct Timed {
    name: &'static str,
    model: Model,
    /// Per batch size: the batch, and its inputs.
    batches: Vec<(usize, inputs::Inputs)>,
}

impl Timed {
    fn new(name: &'static str, model: Model) -> Self {
        let batches = [1usize, 8]
            .map(|b| (b, inputs::inputs(&model, b).unwrap()))
            .into();
        Timed {
            name,
            model,
            batches,
        }
    }

    fn run(&self, k: usize) {
        let (_, (c, g)) = &self.batches[k];
        black_box(self.model.run_with(c, g.as_deref()).unwrap());
    }

    /// Median milliseconds of `n` passes at batch index `k` (after one untimed pass), as
    /// `time_onnxruntime.py` times onnxruntime: one slow pass (the machine's other work) moves
    /// a mean, not a median.
    fn median_ms(&self, k: usize, n: usize) -> f64 {
        self.run(k);
        median(
            (0..n.max(1))
                .map(|_| {
                    let t = Instant::now();
                    self.run(k);
                    t.elapsed().as_secs_f64() * 1e3
                })
                .collect(),
        )
    }
}

/// The median of `v` (not empty).
fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len().is_multiple_of(2) {
        (v[m - 1] + v[m]) / 2.0
    } else {
        v[m]
    }
}

/// Multiply-adds per second of tract multiplying two 512 x 512 `f32` matrices, on the thread
/// pool the shipped plans use (one thread per core): what the floor of a pass is computed at.
fn matmul_rate(runs: usize) -> f64 {
    let n = 512usize;
    let mut m = TypedModel::default();
    let a = m.add_source("a", f32::fact([n, n])).unwrap();
    let b: Tensor = tract_ndarray::Array2::<f32>::from_shape_fn((n, n), |(i, j)| {
        ((i * 31 + j * 17) % 13) as f32 / 13.0
    })
    .into();
    let b = m.add_const("b", b).unwrap();
    let product = m
        .wire_node(
            "product",
            tract_onnx::tract_core::ops::einsum::EinSum::new(
                "mk,kn->mn".parse().unwrap(),
                f32::datum_type(),
            ),
            &[a, b],
        )
        .unwrap();
    m.select_output_outlets(&product).unwrap();
    let plan = m.into_optimized().unwrap().into_runnable().unwrap();
    let x: Tensor = tract_ndarray::Array2::<f32>::from_elem((n, n), 0.5).into();
    let pool = tract_linalg::multithread::Executor::multithread(rayon::current_num_threads());
    tract_linalg::multithread::multithread_tract_scope(pool, || {
        plan.run(tvec!(x.clone().into())).unwrap();
        let t = Instant::now();
        for _ in 0..runs {
            black_box(plan.run(tvec!(x.clone().into())).unwrap());
        }
        (n * n * n * runs) as f64 / t.elapsed().as_secs_f64()
    })
}

/// onnxruntime's time (ms) for `path` at `batch`, from `time_onnxruntime.py`, or why not.
fn onnxruntime_ms(python: &str, path: &std::path::Path, batch: usize) -> Result<f64, String> {
    let out = Command::new(python)
        .arg(root().join("models/training/time_onnxruntime.py"))
        .arg(path)
        .arg(inputs::fixture_path())
        .arg(batch.to_string())
        .output()
        .map_err(|e| e.to_string())?;
    let line = String::from_utf8_lossy(&out.stdout).trim().to_string();
    line.split(": ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|v| v.parse().ok())
        .ok_or_else(|| format!("{line} {}", String::from_utf8_lossy(&out.stderr)))
}

fn bench(c: &mut Criterion) {
    // SAFETY: before this bench starts any thread of its own (criterion runs benches in turn on
    // the main thread).
    unsafe { graspcaps::model::keep_freed_memory() };
    let path = model_path();
    let baseline_path = root().join("models/baseline.onnx");
    eprintln!("model: {}", path.display());
    let shipped = Timed::new("graspcaps", Model::load(&path).unwrap());
    let stock = Timed::new(
        "graspcaps_stock",
        Model::load_with(
            &path,
            Options {
                stock_ops: true,
                threads: 1,
                max_batch: usize::MAX,
                ..Options::default()
            },
        )
        .unwrap(),
    );
    // The shipped plan with each k-NN as a score product and a selection (before KnnTopk).
    let unfused = Timed::new(
        "graspcaps_unfused_knn",
        Model::load_with(
            &path,
            Options {
                unfused_knn: true,
                ..Options::default()
            },
        )
        .unwrap(),
    );
    let baseline = Timed::new("baseline", Model::load(&baseline_path).unwrap());
    let timed = [&shipped, &stock, &unfused, &baseline];
    let mut g = c.benchmark_group("inference");
    g.sample_size(10);
    for (k, batch) in [1usize, 8].into_iter().enumerate() {
        for t in timed {
            g.bench_function(format!("{}_batch_{batch}", t.name), |b| b.iter(|| t.run(k)));
        }
    }
    g.finish();

    // The bench's own figures, per batch in rounds: each round times both models with tract,
    // then (with a Python) with onnxruntime, so that each ratio's two sides are minutes, not
    // moments, apart only as much as one round takes; each figure is the median over the
    // rounds (this machine's speed drifts by 10-20% between minutes). Stock tract, ten times
    // slower, is timed once.
    let runs = common::size(20, 1);
    let rounds = common::size(3, 1);
    let mut figures = serde_json::Map::new();
    let python = std::env::var("GRASPCAPS_PYTHON").ok();
    let mut rates = Vec::new();
    for (k, batch) in [1usize, 8].into_iter().enumerate() {
        let theirs = stock.median_ms(k, runs);
        let models = [(&shipped, &path), (&baseline, &baseline_path)];
        let mut tract: [Vec<f64>; 2] = Default::default();
        let mut onnxruntime: [Vec<f64>; 2] = Default::default();
        let mut apart = Vec::new();
        let mut said = Vec::new();
        for _ in 0..rounds {
            apart.push(unfused.median_ms(k, runs));
            if batch == 8 {
                // The floor's rate, in the same rounds as the pass it is held against.
                rates.push(matmul_rate(common::size(20, 1)));
            }
            for (m, (t, p)) in models.iter().enumerate() {
                tract[m].push(t.median_ms(k, runs));
                if let Some(py) = &python {
                    match onnxruntime_ms(py, p, batch) {
                        Ok(o) => onnxruntime[m].push(o),
                        Err(e) => {
                            said.push(format!("batch {batch}: {}: onnxruntime said: {e}", t.name))
                        }
                    }
                }
            }
        }
        for line in said {
            eprintln!("{line}");
        }
        let [ours, base] = tract.clone().map(median);
        eprintln!(
            "batch {batch}: graspcaps as shipped {ours:.2} ms, stock tract (its TopK and Reduce, one thread) {theirs:.2} ms, baseline {base:.2} ms; stock/ours = {:.2}, graspcaps/baseline = {:.2} (medians of {rounds} rounds)",
            theirs / ours,
            ours / base
        );
        let apart = median(apart);
        eprintln!(
            "batch {batch}: graspcaps as shipped {ours:.2} ms, with each k-NN unfused (a score product, then a selection) {apart:.2} ms; shipped/unfused = {:.2}",
            ours / apart
        );
        let mut f = serde_json::json!({
            "graspcaps_ms": ours, "stock_ms": theirs, "baseline_ms": base, "rounds": rounds,
            "unfused_knn_ms": apart,
        });
        for (m, (t, _)) in models.iter().enumerate() {
            if onnxruntime[m].len() == rounds {
                let o = median(onnxruntime[m].clone());
                let ms = [ours, base][m];
                eprintln!(
                    "batch {batch}: {} tract {ms:.2} ms, onnxruntime {o:.2} ms; tract/onnxruntime = {:.2} (rounds: {})",
                    t.name,
                    ms / o,
                    tract[m]
                        .iter()
                        .zip(&onnxruntime[m])
                        .map(|(a, b)| format!("{:.2}", a / b))
                        .collect::<Vec<_>>()
                        .join(", ")
                );
                f[format!("{}_onnxruntime_ms", t.name)] = o.into();
            }
        }
        figures.insert(format!("batch_{batch}"), f);
    }
    if python.is_none() {
        eprintln!(
            "set GRASPCAPS_PYTHON to a Python with onnxruntime to print tract/onnxruntime ratios"
        );
    }
    // The batch-8 pass against the arithmetic it cannot do without, at the median rate of the
    // rounds.
    let fmas = shipped.model.fmas(8).unwrap();
    let rate = median(rates);
    let floor_ms = fmas as f64 / rate * 1e3;
    let pass_ms = figures["batch_8"]["graspcaps_ms"].as_f64().unwrap();
    eprintln!(
        "batch 8: {:.1} M multiply-adds in the plan; tract multiplies 512x512 matrices at {:.2} G multiply-adds/s here, a floor of {floor_ms:.2} ms; pass / floor = {:.2}",
        fmas as f64 / 1e6,
        rate / 1e9,
        pass_ms / floor_ms
    );
    figures.insert(
        "floor".into(),
        serde_json::json!({
            "batch": 8, "fmas": fmas, "matmul_fmas_per_s": rate, "floor_ms": floor_ms,
            "pass_ms": pass_ms, "threads": rayon::current_num_threads(),
        }),
    );
    if let Some(out) = std::env::var_os("GRASPCAPS_BENCH_JSON") {
        let shown = path.strip_prefix(root()).unwrap_or(&path);
        figures.insert("model".into(), shown.display().to_string().into());
        let text = serde_json::to_string_pretty(&figures).unwrap();
        std::fs::write(&out, text + "\n").unwrap();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
