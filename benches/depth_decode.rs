//! Decoding a 640x480 depth frame to metres: raw `16UC1` (the baseline, no decompression) against
//! each compressed format a rig records (`compressedDepth` PNG and RVL, 32FC1 inverse depth, the
//! `compressed` transport's PNG). Issue 14's goal: <= 3 ms per compressed frame. After the
//! criterion groups, one line per format gives its time as a ratio of the raw decode's, measured
//! in the same run.

use std::{hint::black_box, time::Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use graspcaps::log::{
    DepthImage,
    ros::{
        CompressedImage, Header, Image,
        depth::{encode_png16, inverse_depth_params, rvl, with_config_header},
    },
};

mod common;

const W: u32 = 640;
const H: u32 = 480;

/// A tilted table 0.8-0.9 m away with a 10 cm box, sensor noise of a few millimetres and
/// holes, so the frame compresses like a real one rather than like two flat values.
fn millimetres() -> Vec<u16> {
    (0..H)
        .flat_map(|v| (0..W).map(move |u| (u, v)))
        .map(|(u, v)| {
            let hash = (u.wrapping_mul(2_654_435_761) ^ v.wrapping_mul(40_503)).rotate_left(7);
            if hash % 23 == 0 {
                return 0;
            }
            let table = 800.0 + u as f32 * 0.05 + v as f32 * 0.15;
            let in_box = (240..400).contains(&u) && (180..300).contains(&v);
            let d = if in_box { table - 100.0 } else { table };
            (d + (hash % 7) as f32 - 3.0).round() as u16
        })
        .collect()
}

struct Frames {
    raw: Vec<u8>,
    compressed: Vec<(&'static str, Vec<u8>)>,
}

fn frames() -> Frames {
    let mm = millimetres();
    let raw: Vec<u8> = mm.iter().flat_map(|v| v.to_le_bytes()).collect();
    let png = encode_png16(W, H, &mm);
    let mut rvl_payload = W.to_le_bytes().to_vec();
    rvl_payload.extend_from_slice(&H.to_le_bytes());
    rvl_payload.extend_from_slice(&rvl::encode(&mm));
    let (a, b) = inverse_depth_params(100.0, 10.0);
    let inverse: Vec<u16> = mm
        .iter()
        .map(|&v| {
            if v == 0 {
                0
            } else {
                (a / (v as f32 / 1000.0) + b) as u16
            }
        })
        .collect();
    Frames {
        raw,
        compressed: vec![
            (
                "16UC1; compressedDepth png",
                with_config_header((0.0, 0.0), &png),
            ),
            (
                "16UC1; compressedDepth rvl",
                with_config_header((0.0, 0.0), &rvl_payload),
            ),
            (
                "32FC1; compressedDepth png",
                with_config_header((a, b), &encode_png16(W, H, &inverse)),
            ),
            ("16UC1; png compressed ", png),
        ],
    }
}

fn raw_image(data: &[u8]) -> Image<'_> {
    Image {
        header: Header::default(),
        height: H,
        width: W,
        encoding: "16UC1".into(),
        is_bigendian: 0,
        step: W * 2,
        data,
    }
}

fn compressed<'a>(format: &str, data: &'a [u8]) -> CompressedImage<'a> {
    CompressedImage {
        header: Header::default(),
        format: format.into(),
        data,
    }
}

fn bench(c: &mut Criterion) {
    let f = frames();
    let mut g = c.benchmark_group("depth_decode_640x480");
    g.bench_function("raw 16UC1", |b| {
        b.iter(|| DepthImage::from_ros(black_box(&raw_image(&f.raw)), 0).unwrap())
    });
    for (format, data) in &f.compressed {
        g.bench_function(*format, |b| {
            b.iter(|| DepthImage::from_compressed(black_box(&compressed(format, data)), 0).unwrap())
        });
    }
    g.finish();

    // Ratios against the raw decode, timed here in the same run.
    let time = |run: &dyn Fn()| {
        run();
        let n = common::size(100, 2);
        let t = Instant::now();
        for _ in 0..n {
            run();
        }
        t.elapsed().as_secs_f64() / n as f64
    };
    let raw = time(&|| {
        black_box(DepthImage::from_ros(&raw_image(&f.raw), 0).unwrap());
    });
    println!(
        "raw 16UC1: {:.3} ms per frame ({} bytes)",
        raw * 1e3,
        f.raw.len()
    );
    for (format, data) in &f.compressed {
        let t = time(&|| {
            black_box(DepthImage::from_compressed(&compressed(format, data), 0).unwrap());
        });
        println!(
            "{format:<28} {:.3} ms per frame = {:.1}x raw ({} bytes, {:.1}x smaller); goal <= 3 ms: {}",
            t * 1e3,
            t / raw,
            data.len(),
            f.raw.len() as f64 / data.len() as f64,
            if t <= 3e-3 { "met" } else { "NOT met" }
        );
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
