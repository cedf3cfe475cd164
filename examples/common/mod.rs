//! What the inference examples and `benches/inference.rs` share: the examples' arguments and the
//! parity fixture's inputs (real, canonically ordered views, and their segment geometry for a
//! model that takes it). Each includer uses part of it.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use anyhow::Context;
use graspcaps::{
    model::{Geometry, Model},
    perception::prepare::{GEOMETRY, POINTS},
};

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

/// The parity fixture `export.py` writes beside the shipped model.
pub fn fixture_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/model/graspcaps-parity.safetensors")
}

/// The `f32` tensor `name` of the fixture, in rows of `width`.
fn rows(st: &safetensors::SafeTensors, name: &str, width: usize) -> anyhow::Result<Vec<Vec<f32>>> {
    let path = fixture_path();
    let t = st
        .tensor(name)
        .with_context(|| format!("{}: no `{name}` tensor", path.display()))?;
    anyhow::ensure!(
        t.dtype() == safetensors::Dtype::F32
            && t.shape().iter().skip(1).product::<usize>() == width,
        "{}: `{name}` is {:?} {:?}, expected F32 rows of {width}",
        path.display(),
        t.dtype(),
        t.shape()
    );
    let floats: Vec<f32> = t
        .data()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    Ok(floats.chunks_exact(width).map(<[f32]>::to_vec).collect())
}

/// Clouds and, for a geometry model, their segment geometry: what a pass takes.
pub type Inputs = (Vec<Vec<[f32; 3]>>, Option<Vec<Geometry>>);

/// `n` of the fixture's views in turn: their clouds, and for a model that takes the segment
/// geometry, theirs (the fixture's `geometry`, what `export.py` fed the network).
pub fn inputs(model: &Model, n: usize) -> anyhow::Result<Inputs> {
    let path = fixture_path();
    let bytes = std::fs::read(&path).with_context(|| format!("{}: cannot read", path.display()))?;
    let st = safetensors::SafeTensors::deserialize(&bytes)
        .with_context(|| format!("{}: not a safetensors file", path.display()))?;
    let clouds: Vec<Vec<[f32; 3]>> = rows(&st, "points", POINTS * 3)?
        .iter()
        .map(|r| r.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect())
        .collect();
    let geometry: Option<Vec<Geometry>> = model
        .geometry
        .then(|| rows(&st, "geometry", GEOMETRY.len()))
        .transpose()?
        .map(|g| {
            g.iter()
                .map(|r| r.as_slice().try_into().expect("6 values"))
                .collect()
        });
    let pick = |k: usize| k % clouds.len();
    Ok((
        (0..n).map(|k| clouds[pick(k)].clone()).collect(),
        geometry.map(|g| (0..n).map(|k| g[pick(k)]).collect()),
    ))
}
