//! Logs of real rigs written by peer writers (tests/data/real-rigs/generate.py: PyPI's
//! mcap-ros2-support and mcap-ros1-support, depth compressed with pypng and an RVL encoder of its
//! own): read with only the shipped topic map, each gives the attempts, depth frames and gripper
//! trace of the rig, the depth equal to its source to the millimetre.

use crate::common::{json, root};
use std::path::{Path, PathBuf};

use graspcaps::log::{ReadOptions, SegmentedBy, TopicMap, TrialLog};

fn data(name: &str) -> PathBuf {
    root().join("tests/data/real-rigs").join(name)
}

fn franka() -> ReadOptions {
    ReadOptions {
        topics: TopicMap::load(&root().join("topics/realsense-franka.toml")).unwrap(),
        ..Default::default()
    }
}

const T0: u64 = 1_765_000_000_000_000_000;
const PIXELS: usize = 64 * 48;

/// The generator's gripper opening at `t` seconds (see `opening` in generate.py).
fn opening(t: f64) -> f64 {
    let close = |t: f64, start: f64, end: f64, to: f64| {
        if t < start {
            0.08
        } else if t < end {
            0.08 + (to - 0.08) * (t - start) / (end - start)
        } else {
            to
        }
    };
    if t < 3.5 {
        close(t, 1.5, 2.0, 0.035)
    } else if t < 5.0 {
        0.08
    } else if t < 7.0 {
        close(t, 5.0, 5.5, 0.0)
    } else {
        0.08
    }
}

/// Source frame `k` in metres (NaN = no reading).
fn source(name: &str, k: usize) -> Vec<f32> {
    let (path, bytes) = if Path::new(&data(&format!("{name}.depth.f32"))).exists() {
        (format!("{name}.depth.f32"), 4)
    } else {
        (format!("{name}.depth.u16"), 2)
    };
    let raw = std::fs::read(data(&path)).unwrap();
    let frame = &raw[k * PIXELS * bytes..(k + 1) * PIXELS * bytes];
    frame
        .chunks_exact(bytes)
        .map(|b| match bytes {
            4 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
            _ => match u16::from_le_bytes([b[0], b[1]]) {
                0 => f32::NAN,
                mm => mm as f32 / 1000.0,
            },
        })
        .collect()
}

/// Two attempts split from the fingers' joints; each with intrinsics, a camera pose from
/// /tf_static, the tool pose, the gripper trace of the source, and its depth frame equal to the
/// source frame within `tolerance_m`.
fn check_rig_log(log: &TrialLog, name: &str, tolerance_m: f32) {
    assert_eq!(log.segmented_by, Some(SegmentedBy::Gripper), "{name}");
    assert_eq!(log.attempts.len(), 2, "{name}: {:?}", log.warnings);
    for (i, a) in log.attempts.iter().enumerate() {
        assert!(a.intrinsics.is_some(), "{name} #{}", a.attempt);
        assert!(
            a.camera_pose.is_some(),
            "{name} #{}: {:?}",
            a.attempt,
            log.warnings
        );
        assert!(a.tool_pose.is_some(), "{name} #{}", a.attempt);
        // Attempt 1 closes at 1.5 s, attempt 2 at 5.0 s.
        let grasp_s = (a.grasp_ns.unwrap() - T0) as f64 / 1e9;
        let want = [1.5, 5.0][i];
        assert!(
            (grasp_s - want).abs() <= 0.021,
            "{name}: grasp at {grasp_s} s"
        );
        assert!(a.gripper_trace.len() > 50, "{name}");
        for &(t, w) in &a.gripper_trace {
            let expect = opening((t - T0) as f64 / 1e9);
            assert!(
                (w - expect).abs() < 1e-9,
                "{name}: opening {w} at {t}, not {expect}"
            );
        }
        // The last frame before the grasp: frame k was recorded at k s + 8 ms.
        let k = ((a.depth_time_ns.unwrap() - T0) / 1_000_000_000) as usize;
        assert_eq!(k, [1, 4][i], "{name}");
        let img = log.depth_image(a).unwrap();
        assert_eq!((img.width, img.height), (64, 48));
        let want = source(name, k);
        let mut holes = 0;
        for (p, (got, want)) in img.depth_m.iter().zip(&want).enumerate() {
            if want.is_nan() {
                assert!(
                    got.is_nan(),
                    "{name} frame {k} pixel {p}: {got}, not a hole"
                );
                holes += 1;
            } else {
                assert!(
                    (got - want).abs() <= tolerance_m,
                    "{name} frame {k} pixel {p}: {got} m, not {want} m"
                );
            }
        }
        assert!(holes > 0 && holes < PIXELS / 10, "{name}: {holes} holes");
    }
    // The first attempt held something (35 mm), the second closed empty.
    let held: Vec<bool> = log
        .attempts
        .iter()
        .map(|a| {
            let closed: Vec<f64> = a
                .gripper_trace
                .iter()
                .filter(|(t, _)| *t > a.grasp_ns.unwrap() + 600_000_000)
                .map(|(_, w)| *w)
                .collect();
            closed.iter().cloned().fold(f64::MAX, f64::min) > 0.003
        })
        .collect();
    assert_eq!(held, [true, false], "{name}");
}

#[test]
fn compressed_depth_in_every_format_reads_like_raw_depth() {
    for (name, topic, tolerance) in [
        // Humble's bare "16UC1; compressedDepth" (PNG): exact millimetres.
        ("ros2-compressed-png", "compressedDepth", 1e-6),
        ("ros2-compressed-rvl", "compressedDepth", 1e-6),
        ("ros2-compressed-plain", "compressed", 1e-6),
        // 32FC1 as quantised inverse depth: a step is d^2 / A, 0.04 mm at 0.6 m.
        ("ros2-compressed-32f", "compressedDepth", 1e-4),
    ] {
        let log = TrialLog::open(&data(&format!("{name}.mcap")), &franka()).unwrap();
        assert_eq!(
            log.depth_topic.as_deref(),
            Some(format!("/camera/camera/aligned_depth_to_color/image_raw/{topic}").as_str())
        );
        assert!(log.warnings.is_empty(), "{name}: {:?}", log.warnings);
        check_rig_log(&log, name, tolerance);
        // Validating every message decodes every compressed frame.
        let all = ReadOptions {
            validate_all: true,
            ..franka()
        };
        let checked = TrialLog::open(&data(&format!("{name}.mcap")), &all).unwrap();
        assert!(
            checked.warnings.is_empty(),
            "{name}: {:?}",
            checked.warnings
        );
    }
}

#[test]
fn a_converted_ros1_log_reads_like_a_ros2_one() {
    let log = TrialLog::open(&data("ros1-raw.mcap"), &franka()).unwrap();
    assert!(
        log.channels.iter().all(|c| c.message_encoding == "ros1"),
        "{:?}",
        log.channels
    );
    assert!(log.warnings.is_empty(), "{:?}", log.warnings);
    check_rig_log(&log, "ros1-raw", 1e-6);
    let all = ReadOptions {
        validate_all: true,
        ..franka()
    };
    let checked = TrialLog::open(&data("ros1-raw.mcap"), &all).unwrap();
    assert!(checked.warnings.is_empty(), "{:?}", checked.warnings);
}

#[test]
fn bad_compressed_frames_are_counted_failures_naming_the_format() {
    use graspcaps::log::{
        rig::writer::{TrialWriter, WriterOptions},
        ros::{self, CompressedImage, Header},
    };
    // A rig log whose compressed frames are JPEG (which cannot hold 16-bit depth) or empty.
    let dir = tempfile::tempdir().unwrap();
    for (format, data, expect) in [
        (
            "16UC1; jpeg compressed mono8",
            vec![0xffu8, 0xd8, 0xff],
            "jpeg compressed",
        ),
        ("16UC1; compressedDepth", vec![], "0 bytes of data"),
    ] {
        let path = dir.path().join("bad.mcap");
        let msg = ros::cdr::encode(&CompressedImage {
            header: Header::default(),
            format: format.into(),
            data: &data,
        });
        let file = std::fs::File::create(&path).unwrap();
        let mut w =
            TrialWriter::new(file, &franka().topics, WriterOptions::default(), false).unwrap();
        for t in [1, 2] {
            w.write_raw(
                "/camera/camera/aligned_depth_to_color/image_raw/compressedDepth",
                ros::schema::COMPRESSED_IMAGE,
                "",
                t,
                &msg,
            )
            .unwrap();
        }
        w.finish().unwrap();
        let log = TrialLog::open(&path, &franka()).unwrap();
        let w = log.warnings.join("\n");
        assert!(
            w.contains("2 of 2 messages rejected") && w.contains(expect),
            "{w}"
        );
    }
}

const BAG: &str = "rosbag2_2026_12_14-10_00_00";

#[test]
fn a_split_rosbag2_folder_is_one_log() {
    let bag = data(BAG);
    let log = TrialLog::open(&bag, &franka()).unwrap();
    assert_eq!(log.path(), bag);
    assert_eq!(log.files().len(), 2);
    assert!(log.warnings.is_empty(), "{:?}", log.warnings);
    // Counted over both files: every message once.
    let count = |topic: &str| {
        log.channels
            .iter()
            .filter(|c| c.topic == topic)
            .map(|c| c.message_count)
            .sum::<u64>()
    };
    assert_eq!(count("/joint_states"), 400);
    assert_eq!(count("/tf_static"), 1);
    // Attempt 1 runs across the split (closes at 1.5 s, the split is at 2.6 s, re-opens at
    // 3.5 s); attempt 2 lies in the second file, its camera pose from the first file's
    // /tf_static.
    let split = T0 + 2_600_000_000;
    let a1 = &log.attempts[0];
    assert!(a1.start_ns < split && a1.end_ns > split, "{a1:?}");
    assert!(log.attempts[1].start_ns > split);
    check_rig_log(&log, BAG, 1e-6);

    // Without metadata.yaml (a crashed recording): the same log from the files' names, with a
    // warning; its fingerprint is the folder's content, not its name.
    let dir = tempfile::tempdir().unwrap();
    let crashed = dir.path().join(BAG);
    std::fs::create_dir(&crashed).unwrap();
    for f in log.files() {
        std::fs::copy(f, crashed.join(f.file_name().unwrap())).unwrap();
    }
    let again = TrialLog::open(&crashed, &franka()).unwrap();
    assert_eq!(again.warnings.len(), 1, "{:?}", again.warnings);
    assert!(again.warnings[0].contains("no metadata.yaml"));
    check_rig_log(&again, BAG, 1e-6);
    assert_eq!(again.fingerprint, log.fingerprint);
    assert_ne!(
        again.fingerprint,
        TrialLog::open(&data("ros2-compressed-png.mcap"), &franka())
            .unwrap()
            .fingerprint
    );
}

#[test]
fn info_takes_a_bag_folder() {
    let bag = data(BAG);
    let info = json(
        crate::common::bin()
            .args(["info", "--json", "--topics"])
            .arg(root().join("topics/realsense-franka.toml"))
            .arg(&bag),
    );
    assert_eq!(info["attempts"].as_array().unwrap().len(), 2);
    assert_eq!(info["file"].as_str().unwrap(), bag.display().to_string());
}
