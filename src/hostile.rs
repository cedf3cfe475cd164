//! One entry point per parser that a file can reach, taking raw bytes: the fuzz targets
//! (`fuzz/`) call them, and `tests/hostile.rs` calls them on every input the fuzzers ever
//! crashed, so each crash stays a regression test. Each must return, whatever the bytes; the
//! results are thrown away (what is checked is that nothing panics, aborts or allocates without
//! bound).
//!
//! Readers that take paths (logs are memory-mapped, meshes opened by name) get the bytes in a
//! scratch folder the caller owns.

use std::path::Path;

/// The targets, by the names `fuzz/run` and `tests/data/hostile/` use.
pub const TARGETS: [&str; 12] = [
    "container",
    "cdr",
    "depth",
    "events",
    "topics",
    "urdf",
    "journal",
    "catalog",
    "mesh",
    "cache",
    "index",
    "camera",
];

/// Runs target `name` on `data`, with `scratch` an existing folder for its files.
pub fn run(name: &str, data: &[u8], scratch: &Path) {
    match name {
        "container" => container(data, scratch),
        "cdr" => cdr(data),
        "depth" => depth(data),
        "events" => events(data),
        "topics" => topics(data),
        "urdf" => urdf(data),
        "journal" => journal(data),
        "catalog" => catalog(data, scratch),
        "mesh" => mesh(data, scratch),
        "cache" => cache(data),
        "index" => index(data, scratch),
        "camera" => camera(data, scratch),
        other => panic!("no fuzz target {other:?}"),
    }
}

/// The MCAP container and everything `graspcaps info` does with a log: the indexed and the
/// linear scan (each on one thread and through the parallel window), every message of a known
/// schema decoded and validated, the attempts resolved, every attempt's depth frame fetched
/// again and decoded.
pub fn container(data: &[u8], scratch: &Path) {
    let path = scratch.join("log.mcap");
    std::fs::write(&path, data).expect("scratch file");
    // The default limits read a file of fuzzing size on one thread; a small `parallel_bytes`
    // sends its chunks through the parallel window too.
    let small = crate::log::Limits {
        parallel_bytes: 64 << 10,
        ..Default::default()
    };
    for (force_linear, limits) in [
        (false, Default::default()),
        (true, Default::default()),
        (false, small),
        (true, small),
    ] {
        let options = crate::log::ReadOptions {
            validate_all: true,
            force_linear,
            limits,
            ..Default::default()
        };
        if let Ok(log) = crate::log::TrialLog::open(&path, &options) {
            let info = crate::info::Info::of(&log);
            let _ = info.to_json();
            for a in &log.attempts {
                let _ = log.depth_image(a);
            }
        }
    }
}

/// Decoding of every message type the reader decodes, from ROS 2 CDR and from ROS 1, each with
/// its validation, and a depth image converted to metres.
pub fn cdr(data: &[u8]) {
    use crate::log::ros::{self, Wire, schema};
    for wire in [Wire::Cdr, Wire::Ros1] {
        for s in [
            schema::IMAGE,
            schema::CAMERA_INFO,
            schema::JOINT_STATE,
            schema::TF_MESSAGE,
            schema::STRING,
            schema::POINT_CLOUD2,
            schema::COMPRESSED_IMAGE,
        ] {
            let _ = ros::validate_known(wire, s, data);
        }
        if let Ok(img) = ros::decode_wire::<ros::Image>(wire, data) {
            let _ = crate::log::DepthImage::from_ros(&img, 0);
        }
        if let Ok(img) = ros::decode_wire::<ros::CompressedImage>(wire, data) {
            let _ = crate::log::DepthImage::from_compressed(&img, 0);
        }
    }
}

/// The `format` strings the `depth` target picks from by its input's first byte.
pub const DEPTH_FORMATS: [&str; 6] = [
    "16UC1; compressedDepth",
    "16UC1; compressedDepth png",
    "16UC1; compressedDepth rvl",
    "32FC1; compressedDepth png",
    "32FC1; compressedDepth rvl",
    "16UC1; png compressed ",
];

/// A compressed depth frame (PNG, RVL, the compressedDepth header) decoded to metres: the first
/// byte picks the format from [`DEPTH_FORMATS`], the rest is the message's `data`.
pub fn depth(data: &[u8]) {
    let Some((&pick, rest)) = data.split_first() else {
        return;
    };
    let img = crate::log::ros::CompressedImage {
        header: Default::default(),
        format: DEPTH_FORMATS[pick as usize % DEPTH_FORMATS.len()].into(),
        data: rest,
    };
    let _ = crate::log::DepthImage::from_compressed(&img, 0);
}

/// The trial events' JSON.
pub fn events(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data)
        && let Ok(parsed) = crate::log::rig::events::parse(text)
    {
        let _ = format!("{parsed:?}");
    }
}

/// The topic map's TOML.
pub fn topics(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = crate::log::TopicMap::from_toml(text);
    }
}

/// A robot's URDF (`[robot] urdf`): its links' radii.
pub fn urdf(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = crate::log::rig::urdf::radii(text);
    }
}

/// The operator's labels journal (JSON lines, possibly cut off mid-write).
pub fn journal(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let loaded = crate::labels::journal::replay(&text, "fingerprint", Path::new("log.mcap"));
    let _ = format!("{:?}", loaded.warnings);
}

const BOX_OBJ: &str = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n\
f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n";

/// The object catalog's TOML, pointing at a mesh beside it (`box.obj`, a box).
pub fn catalog(data: &[u8], scratch: &Path) {
    std::fs::write(scratch.join("box.obj"), BOX_OBJ).expect("scratch file");
    let cat = scratch.join("catalog.toml");
    std::fs::write(&cat, data).expect("scratch file");
    let _ = crate::sim::objects::load_catalog(&cat);
}

/// A camera TOML file (`--camera FILE.toml`): the sensor and the pose it gives, and a frame of
/// a small scene rendered with it when it parses (intrinsics and pose are what the renderer
/// trusts).
pub fn camera(data: &[u8], scratch: &Path) {
    let path = scratch.join("camera.toml");
    std::fs::write(&path, data).expect("scratch file");
    if let Ok(crate::sim::sensor::CameraChoice::Sensor { sensor, pose }) =
        crate::sim::sensor::CameraChoice::from_file(&path)
    {
        // Only the image's corners and centre: a 4096-pixel side is allowed and slow to render.
        let cam = crate::sim::camera::Camera {
            pose: pose.unwrap_or_default(),
            sensor,
        };
        let scene = crate::sim::scene::Scene { objects: vec![] };
        let k = cam.k().clone();
        for (u, v) in [
            (0, 0),
            (k.width / 2, k.height / 2),
            (k.width - 1, k.height - 1),
        ] {
            let _ = crate::sim::camera::render_rect(&scene, &cam, (u, v, 1, 1), Some(1));
        }
    }
}

/// Catalog meshes: the same bytes as an STL and as an OBJ, each loaded as a catalog object.
pub fn mesh(data: &[u8], scratch: &Path) {
    for name in ["m.stl", "m.obj"] {
        std::fs::write(scratch.join(name), data).expect("scratch file");
        let cat = scratch.join("catalog.toml");
        std::fs::write(
            &cat,
            format!("[[object]]\nid = \"m\"\nclass = \"box\"\nmesh = \"{name}\"\nscale = 0.001\n"),
        )
        .expect("scratch file");
        let _ = crate::sim::objects::load_catalog(&cat);
    }
}

/// The attempt index beside a small log: read (parsed whatever its key), and the log opened
/// through it.
pub fn index(data: &[u8], scratch: &Path) {
    use crate::log::{
        ReadOptions, TrialLog,
        rig::{
            synthetic::{self, Spec},
            writer::WriterOptions,
        },
    };
    let log = scratch.join("indexed.mcap");
    if !log.exists() {
        let _ = std::fs::write(
            &log,
            synthetic::to_vec(&Spec::small(WriterOptions::default())),
        );
    }
    let place = &crate::log::index::places(&log)[0];
    if std::fs::write(place, data).is_err() {
        return;
    }
    let options = ReadOptions {
        index: true,
        ..Default::default()
    };
    if let Ok(l) = TrialLog::open(&log, &options) {
        for a in &l.attempts {
            let _ = l.depth_image(a);
        }
    }
}

/// The replay cache file next to a log.
pub fn cache(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = crate::replay::parse_cache(text);
    }
}
