//! Runs a model in a loop on the parity fixture's clouds (real, canonically ordered views), for
//! profilers such as perf or callgrind:
//! `cargo run --release --example infer_loop -- [MODEL.onnx [BATCH [RUNS]]]`.

use std::path::Path;

use graspcaps::model::Model;

mod common;

/// The allocator the `graspcaps` binary uses (src/main.rs).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> anyhow::Result<()> {
    // SAFETY: first thing in main, before any other thread.
    unsafe { graspcaps::model::keep_freed_memory() };
    let common::Args { path, batch, runs } = common::args(8, 20)?;
    let model = Model::load(Path::new(&path))?;
    let (clouds, geometry) = common::inputs(&model, batch)?;
    let run = || model.run_with(&clouds, geometry.as_deref());
    run()?;
    let t = std::time::Instant::now();
    for _ in 0..runs {
        std::hint::black_box(run()?);
    }
    println!(
        "{path}: batch {batch} (passes of at most {}), {:.2} ms per run (mean of {runs})",
        model.max_batch,
        t.elapsed().as_secs_f64() * 1e3 / runs as f64
    );
    Ok(())
}
