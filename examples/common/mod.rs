//! What the inference examples and `benches/inference.rs` share: the examples' arguments and the
//! parity fixture's clouds (real, canonically ordered views). Each includer uses part of it.
#![allow(dead_code)]

use std::path::Path;

use graspcaps::model::read_clouds;

/// `[MODEL.onnx [BATCH [RUNS]]]`, with the defaults given for batch and runs.
pub struct Args {
    pub path: String,
    pub batch: usize,
    pub runs: usize,
}

pub fn args(batch: usize, runs: usize) -> anyhow::Result<Args> {
    let args: Vec<String> = std::env::args().collect();
    let number = |i: usize, default: usize| -> anyhow::Result<usize> {
        Ok(args
            .get(i)
            .map(|s| s.parse())
            .transpose()?
            .unwrap_or(default))
    };
    Ok(Args {
        path: args
            .get(1)
            .cloned()
            .unwrap_or("models/graspcaps.onnx".into()),
        batch: number(2, batch)?,
        runs: number(3, runs)?,
    })
}

/// `n` clouds, the fixture's in turn.
pub fn clouds(n: usize) -> anyhow::Result<Vec<Vec<[f32; 3]>>> {
    let fixture =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/model/graspcaps-parity.safetensors");
    let all = read_clouds(&fixture)?;
    Ok((0..n).map(|i| all[i % all.len()].clone()).collect())
}
