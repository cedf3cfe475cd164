//! Hostile input (issue 15): every input the fuzzers ever crashed on (`tests/data/hostile/TARGET/`)
//! and the fuzz seeds run through the fuzz targets' entry points (`graspcaps::hostile`); mutated
//! logs never panic. Bounded memory on crafted logs is measured in `tests/memory.rs`.

use crate::common::root;
use std::path::{Path, PathBuf};

use graspcaps::{
    hostile,
    log::rig::{
        synthetic::{self, Spec},
        writer::WriterOptions,
    },
};

fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| {
            d.flatten()
                .map(|e| e.path())
                .filter(|p| p.is_file())
                .collect()
        })
        .unwrap_or_default();
    out.sort();
    out
}

#[test]
fn committed_crashes_and_seeds_return() {
    let scratch = tempfile::tempdir().unwrap();
    let mut ran = 0;
    for target in hostile::TARGETS {
        let inputs: Vec<PathBuf> = files(&root().join("tests/data/hostile").join(target))
            .into_iter()
            .chain(files(&root().join("fuzz/seeds").join(target)))
            .collect();
        assert!(
            !inputs.is_empty(),
            "{target}: no seeds in fuzz/seeds/{target}"
        );
        for input in inputs {
            let data = std::fs::read(&input).unwrap();
            eprintln!("{target}: {}", input.display());
            hostile::run(target, &data, scratch.path());
            ran += 1;
        }
    }
    assert!(ran >= hostile::TARGETS.len());
}

/// The mutations that aborted `info` before issue 15 (bit flips, byte runs, huge length fields,
/// truncation, duplicated ranges), a few hundred of them, deterministic.
#[test]
fn mutated_logs_never_panic() {
    let scratch = tempfile::tempdir().unwrap();
    let mut bases = Vec::new();
    for (compression, summary) in [
        (Some(mcap::Compression::Zstd), true),
        (Some(mcap::Compression::Lz4), false),
        (None, true),
    ] {
        bases.push(synthetic::to_vec(&Spec::small(WriterOptions {
            compression,
            chunk_size: 2048,
            summary,
        })));
    }
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    for i in 0..300 {
        let mut b = bases[i % bases.len()].clone();
        let n = b.len();
        let at = (next() as usize) % n;
        match i % 5 {
            0 => b[at] ^= 1 << (next() % 8),
            1 => {
                let end = (at + 16).min(n);
                for byte in &mut b[at..end] {
                    *byte = next() as u8;
                }
            }
            2 => {
                let end = (at + 8).min(n);
                let huge = [u64::MAX, u64::MAX / 2, 7_566_047_373_982_433_293][i % 3];
                b[at..end].copy_from_slice(&huge.to_le_bytes()[..end - at]);
            }
            3 => b.truncate(at),
            _ => {
                let len = (next() as usize % 256).min(n - at);
                let run = b[at..at + len].to_vec();
                let to = (next() as usize) % n;
                b.splice(to..to, run);
            }
        }
        hostile::container(&b, scratch.path());
    }
}

/// Found by the `cdr` fuzzer: an image of width 0 and step 0 (and so 0 bytes of data) passed
/// validation, and the conversion to metres split its data into rows of 0 bytes and panicked.
#[test]
fn an_empty_depth_image_is_an_error() {
    let data = std::fs::read(root().join("tests/data/hostile/cdr/zero-step-image.cdr")).unwrap();
    let img = graspcaps::log::ros::cdr::decode::<graspcaps::log::ros::Image>(&data).unwrap();
    assert_eq!(img.step, 0);
    let err = graspcaps::log::DepthImage::from_ros(&img, 0).unwrap_err();
    assert!(err.to_string().contains("empty depth image"), "{err}");
}
