//! Runs a model in a loop on the parity fixture's clouds (real, canonically ordered views), for
//! profilers such as perf or callgrind:
//! `cargo run --release --example infer_loop -- [MODEL.onnx [BATCH [RUNS]]]`.

use std::path::Path;

use graspcaps::model::{Model, read_clouds};

/// The allocator the `graspcaps` binary uses (src/main.rs).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> anyhow::Result<()> {
    // SAFETY: first thing in main, before any other thread.
    unsafe { graspcaps::model::keep_freed_memory() };
    let args: Vec<String> = std::env::args().collect();
    let path = args
        .get(1)
        .map(String::as_str)
        .unwrap_or("models/graspcaps.onnx");
    let batch: usize = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(8);
    let runs: usize = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(20);
    let model = Model::load(Path::new(path))?;
    let fixture =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/model/graspcaps-parity.safetensors");
    let all = read_clouds(&fixture)?;
    let clouds: Vec<_> = (0..batch).map(|i| all[i % all.len()].clone()).collect();
    model.run(&clouds)?;
    let t = std::time::Instant::now();
    for _ in 0..runs {
        std::hint::black_box(model.run(&clouds)?);
    }
    println!(
        "{path}: batch {batch} (passes of at most {}), {:.2} ms per run (mean of {runs})",
        model.max_batch,
        t.elapsed().as_secs_f64() * 1e3 / runs as f64
    );
    Ok(())
}
