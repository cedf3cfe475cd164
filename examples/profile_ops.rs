//! Prints where a forward pass spends its time, node by node and summed by operator, on the
//! parity fixture's clouds: `cargo run --release --example profile_ops -- [MODEL.onnx [BATCH [RUNS]]]`.

use std::{collections::BTreeMap, path::Path};

use graspcaps::model::Model;

mod common;

/// The allocator the `graspcaps` binary uses (src/main.rs).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> anyhow::Result<()> {
    // SAFETY: first thing in main, before any other thread.
    unsafe { graspcaps::model::keep_freed_memory() };
    let common::Args { path, batch, runs } = common::args(1, 10)?;
    let model = Model::load(Path::new(&path))?;
    let (clouds, geometry) = common::inputs(&model, batch)?;
    let nodes = model.profile(&clouds, geometry.as_deref(), runs)?;
    let total: f64 = nodes.iter().map(|n| n.seconds).sum();
    println!(
        "{path}: batch {batch}, {:.2} ms per pass in nodes (mean of {runs})",
        total * 1e3
    );
    let mut by_op: BTreeMap<&str, (f64, usize)> = BTreeMap::new();
    for n in &nodes {
        let e = by_op.entry(&n.op).or_default();
        e.0 += n.seconds;
        e.1 += 1;
    }
    let mut ops: Vec<_> = by_op.into_iter().collect();
    ops.sort_by(|a, b| b.1.0.total_cmp(&a.1.0));
    println!("\nby operator:");
    for (op, (s, count)) in ops {
        println!(
            "{:>6.1}% {:>9.3} ms  {count:>3} x {op}",
            100.0 * s / total,
            s * 1e3
        );
    }
    println!("\nslowest nodes:");
    for n in nodes.iter().take(25) {
        println!(
            "{:>6.1}% {:>9.3} ms  {} ({}) -> {}",
            100.0 * n.seconds / total,
            n.seconds * 1e3,
            n.name,
            n.op,
            n.output
        );
    }
    Ok(())
}
