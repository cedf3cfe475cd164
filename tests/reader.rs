//! The reader against real MCAP files from other projects (tests/data/mcap, see PROVENANCE.md)
//! and against generated logs: compression kinds, no summary, truncation, corruption.

use std::{io::Write, path::PathBuf};

use graspcaps::log::{
    Outcome, ReadMode, ReadOptions, SegmentedBy, TrialLog,
    file::container::{Limits, McapFile},
    rig::{
        synthetic::{self, Spec},
        writer::WriterOptions,
    },
    ros,
};

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/mcap")
        .join(name)
}

fn count(log: &TrialLog, topic: &str) -> u64 {
    log.channels
        .iter()
        .find(|c| c.topic == topic)
        .map(|c| c.message_count)
        .unwrap_or_else(|| panic!("no {topic}"))
}

fn open(path: &std::path::Path) -> TrialLog {
    TrialLog::open(
        path,
        &ReadOptions {
            validate_all: true,
            ..Default::default()
        },
    )
    .unwrap()
}

/// Every payload of one topic, in file order.
fn payloads(path: &std::path::Path, topic: &str) -> Vec<Vec<u8>> {
    let f = McapFile::open(path, Limits::default()).unwrap();
    let mut out = Vec::new();
    f.scan(&|_| true, &mut |c, _, d| {
        if c.topic == topic {
            out.push(d.unwrap().to_vec());
        }
    })
    .unwrap();
    out
}

fn write_temp(bytes: &[u8]) -> tempfile::NamedTempFile {
    let mut f = tempfile::Builder::new().suffix(".mcap").tempfile().unwrap();
    f.write_all(bytes).unwrap();
    f.flush().unwrap();
    f
}

#[test]
fn rosbag2_recording_counts_and_decodes() {
    let path = fixture("rerun_rosbag2_2025_09_10-13_03_56_0.mcap");
    let log = open(&path);
    assert_eq!(log.mode(), ReadMode::Indexed);
    assert_eq!(log.channels.len(), 32);
    assert_eq!(count(&log, "/joint_state"), 15);
    assert_eq!(count(&log, "/rosout"), 117);
    assert_eq!(count(&log, "/parameter_events"), 0);
    assert!(log.warnings.is_empty(), "{:?}", log.warnings);

    let img = &payloads(&path, "/image")[0];
    let img: ros::Image = ros::cdr::decode(img).unwrap();
    assert_eq!(
        (img.width, img.height, img.encoding.as_str(), img.step),
        (640, 480, "rgb8", 1920)
    );
    img.validate().unwrap();

    let ci: ros::CameraInfo = ros::cdr::decode(&payloads(&path, "/camera_info")[0]).unwrap();
    assert_eq!(ci.distortion_model, "plumb_bob");
    ci.validate().unwrap();
    assert_eq!(ci.d.len(), 5);

    let js: ros::JointState = ros::cdr::decode(&payloads(&path, "/joint_state")[0]).unwrap();
    js.validate().unwrap();
    assert!(
        js.name.iter().any(|n| n == "gripper_joint"),
        "{:?}",
        js.name
    );
    assert!(js.position_of("gripper_joint").is_some());

    let clouds = payloads(&path, "/point_cloud2");
    let pc: ros::PointCloud2 = ros::cdr::decode(&clouds[0]).unwrap();
    pc.validate().unwrap();
}

#[test]
fn rosbags_file_without_statistics_rejects_the_short_image() {
    let path = fixture("rosbags-rs_test_bag_mcap.mcap");
    let log = open(&path);
    assert_eq!(log.channels.len(), 94);
    assert!(
        log.warnings
            .iter()
            .any(|w| w == "no Statistics record in the summary"),
        "{:?}",
        log.warnings
    );
    let short = log
        .warnings
        .iter()
        .find(|w| w.contains("/test/sensor_msgs/image"))
        .expect("short image warned");
    assert!(
        short.contains("image data has 30 bytes but step 1920 x height 480 = 921600 bytes"),
        "{short}"
    );

    let tf: ros::TfMessage =
        ros::cdr::decode(&payloads(&path, "/test/tf2_msgs/tf_message")[0]).unwrap();
    assert!(!tf.transforms.is_empty());
    tf.validate().unwrap();
}

#[test]
fn zstd_talker_strings_decode() {
    let path = fixture("rosbag2_talker.mcap");
    let log = open(&path);
    assert_eq!(count(&log, "/topic"), 10);
    let texts: Vec<String> = payloads(&path, "/topic")
        .iter()
        .map(|p| ros::cdr::decode::<ros::StringMsg>(p).unwrap().data)
        .collect();
    assert_eq!(texts.len(), 10);
    assert_eq!(texts[0], "Hello, world! 0");
    assert_eq!(texts[9], "Hello, world! 9");
}

/// A real ROS 1 file (the mcap crate's demo, converted from a .bag): every /tf message decodes
/// and validates (a rejected one would be a warning); protobuf is only counted.
#[test]
fn ros1_files_decode_and_protobuf_is_listed_not_decoded() {
    let path = fixture("mcap-crate_demo_tf_compressed.mcap");
    let log = open(&path);
    assert_eq!(count(&log, "/tf"), 774);
    assert!(log.warnings.is_empty(), "{:?}", log.warnings);
    let tfs = payloads(&path, "/tf");
    let first: ros::TfMessage = graspcaps::log::ros::ros1::decode(&tfs[0]).unwrap();
    assert!(!first.transforms.is_empty());
    first.validate().unwrap();
    assert!(!first.transforms[0].header.frame_id.is_empty());
    for p in &tfs {
        ros::validate_known(ros::Wire::Ros1, "tf2_msgs/TFMessage", p)
            .unwrap()
            .unwrap();
    }
    let log = open(&fixture("rerun_simple-protobuf.mcap"));
    assert_eq!(count(&log, "mouse"), 292);
    assert!(log.warnings.iter().any(|w| w.contains("protobuf")));
}

#[test]
fn linear_scan_agrees_with_indexed_reads_on_real_files() {
    for name in [
        "rerun_rosbag2_2025_09_10-13_03_56_0.mcap",
        "mcap-crate_demo_tf_compressed.mcap",
        "rosbag2_talker.mcap",
    ] {
        let path = fixture(name);
        let indexed = open(&path);
        let linear = TrialLog::open(
            &path,
            &ReadOptions {
                force_linear: true,
                validate_all: true,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(linear.mode(), ReadMode::Linear);
        let counts = |l: &TrialLog| {
            l.channels
                .iter()
                .map(|c| (c.topic.clone(), c.message_count))
                .collect::<Vec<_>>()
        };
        assert_eq!(counts(&indexed), counts(&linear), "{name}");
    }
}

fn check_contract_log(log: &TrialLog, spec: &Spec) {
    assert_eq!(log.segmented_by, Some(SegmentedBy::Events));
    assert_eq!(log.attempts.len(), spec.attempts as usize);
    for (i, a) in log.attempts.iter().enumerate() {
        assert_eq!(a.attempt, i as u32 + 1);
        assert_eq!(a.classes, vec![synthetic::CLASSES[i % 3].to_string()]);
        assert_eq!(
            a.outcome,
            Some(if i % 3 == 2 {
                Outcome::Failure
            } else {
                Outcome::Success
            })
        );
        // The latest depth frame before the grasp event.
        let start = synthetic::T0 + i as u64 * synthetic::ATTEMPT_NS;
        assert!(
            a.depth_time_ns.unwrap() >= start && a.depth_time_ns.unwrap() < a.grasp_ns.unwrap()
        );
        let k = a.intrinsics.as_ref().unwrap();
        assert_eq!((k.width, k.height), (spec.width, spec.height));
        let cam = a.camera_pose.unwrap();
        assert!((cam.translation.z - 0.8).abs() < 1e-9);
        assert!(a.tool_pose.is_some());
        assert!(a.gripper_trace.len() as u32 >= spec.joint_samples - 1);
        assert!(a.executed_grasp.is_some());
        let depth = log.depth_image(a).unwrap();
        assert_eq!(depth.depth_m.len() as u32, spec.width * spec.height);
        assert!(depth.depth_m[0].is_nan(), "no reading is NaN");
        let centre = (spec.height / 2 * spec.width + spec.width / 2) as usize;
        assert!((depth.depth_m[centre] - 0.7).abs() < 1e-6);
        assert!((depth.depth_m[1] - 0.8).abs() < 1e-6);
    }
    assert!(log.warnings.is_empty(), "{:?}", log.warnings);
}

#[test]
fn contract_logs_in_every_compression_and_layout() {
    use mcap::Compression;
    let layouts = [
        (Some(Compression::Zstd), true, ReadMode::Indexed),
        (Some(Compression::Lz4), true, ReadMode::Indexed),
        (None, true, ReadMode::Indexed),
        (Some(Compression::Lz4), false, ReadMode::Linear),
        (Some(Compression::Zstd), false, ReadMode::Linear),
    ];
    for (compression, summary, mode) in layouts {
        let spec = Spec {
            writer: WriterOptions {
                compression,
                chunk_size: 16 << 10,
                summary,
            },
            ..Default::default()
        };
        let file = write_temp(&synthetic::to_vec(&spec));
        for validate_all in [false, true] {
            let log = TrialLog::open(
                file.path(),
                &ReadOptions {
                    validate_all,
                    ..Default::default()
                },
            )
            .unwrap();
            assert_eq!(log.mode(), mode, "{compression:?} summary={summary}");
            if summary {
                check_contract_log(&log, &spec);
            } else {
                assert!(
                    log.warnings.iter().all(|w| w.contains("no summary")),
                    "{:?}",
                    log.warnings
                );
            }
        }
    }
}

#[test]
fn float_depth_big_endian_and_json_events() {
    let spec = Spec {
        float_depth: true,
        big_endian: true,
        events_json: true,
        ..Default::default()
    };
    let file = write_temp(&synthetic::to_vec(&spec));
    let log = open(file.path());
    check_contract_log(&log, &spec);
    let events = log
        .channels
        .iter()
        .find(|c| c.topic == "/graspcaps/events")
        .unwrap();
    assert_eq!(events.message_encoding, "json");
}

#[test]
fn without_events_attempts_come_from_the_gripper() {
    let spec = Spec {
        with_events: false,
        attempts: 4,
        ..Default::default()
    };
    let file = write_temp(&synthetic::to_vec(&spec));
    let log = open(file.path());
    assert_eq!(log.segmented_by, Some(SegmentedBy::Gripper));
    assert_eq!(log.attempts.len(), 4);
    for a in &log.attempts {
        assert!(a.depth.is_some(), "attempt {} has a depth frame", a.attempt);
        assert_eq!(a.outcome, None);
        assert!(a.classes.is_empty());
    }
}

#[test]
fn topic_map_renames_topics_joint_and_frames() {
    let toml = "[topics]\ndepth = \"/xtion/depth/image\"\nevents = \"/trial/events\"\n[gripper]\njoint = \"finger_joint\"\n[frames]\nbase = \"world\"\n";
    let topics = graspcaps::log::TopicMap::from_toml(toml).unwrap();
    let spec = Spec {
        topics: topics.clone(),
        ..Default::default()
    };
    let file = write_temp(&synthetic::to_vec(&spec));
    let log = TrialLog::open(
        file.path(),
        &ReadOptions {
            topics,
            ..Default::default()
        },
    )
    .unwrap();
    check_contract_log(&log, &spec);
    // With the default map the same log has no events and no gripper joint.
    let plain = open(file.path());
    assert_eq!(plain.segmented_by, None);
    assert!(
        plain.warnings.iter().any(|w| w.contains("cannot be split")) || plain.attempts.is_empty()
    );
}

#[test]
fn truncated_files_recover_complete_chunks_and_never_panic() {
    let spec = Spec {
        attempts: 4,
        writer: WriterOptions {
            compression: Some(mcap::Compression::Zstd),
            chunk_size: 8 << 10,
            summary: true,
        },
        ..Default::default()
    };
    let bytes = synthetic::to_vec(&spec);
    let full = write_temp(&bytes);
    let total: u64 = open(full.path())
        .channels
        .iter()
        .map(|c| c.message_count)
        .sum();
    let mut previous = 0u64;
    let step = (bytes.len() / 97).max(1);
    for cut in (8..bytes.len())
        .step_by(step)
        .chain([bytes.len() - 1, bytes.len() - 8])
    {
        let f = write_temp(&bytes[..cut]);
        let log = TrialLog::open(f.path(), &ReadOptions::default()).unwrap();
        assert_eq!(log.mode(), ReadMode::Linear, "cut at {cut}");
        let found: u64 = log.channels.iter().map(|c| c.message_count).sum();
        assert!(
            found <= total && found >= previous,
            "cut at {cut}: {found} after {previous}"
        );
        previous = found;
        assert!(
            log.warnings
                .iter()
                .any(|w| w.contains("truncated") || w.contains("no footer")),
            "cut at {cut}: {:?}",
            log.warnings
        );
    }
    // Cut just before the summary: every message survives.
    assert_eq!(previous, total);
    // Too short to be an MCAP file at all: an error naming the file.
    let tiny = write_temp(&bytes[..5]);
    let err = TrialLog::open(tiny.path(), &ReadOptions::default())
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains(&tiny.path().display().to_string()) && err.contains("not an MCAP file"),
        "{err}"
    );
}

#[test]
fn a_flipped_byte_in_a_chunk_loses_only_that_chunk() {
    let spec = Spec {
        attempts: 4,
        writer: WriterOptions {
            compression: Some(mcap::Compression::Zstd),
            chunk_size: 8 << 10,
            summary: false,
        },
        ..Default::default()
    };
    let bytes = synthetic::to_vec(&spec);
    let good = write_temp(&bytes);
    let total: u64 = open(good.path())
        .channels
        .iter()
        .map(|c| c.message_count)
        .sum();
    // Find the second chunk record (opcode 0x06) by walking the records.
    let mut offset = 8usize;
    let mut chunks = Vec::new();
    while offset + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[offset + 1..offset + 9].try_into().unwrap()) as usize;
        if bytes[offset] == 0x06 {
            chunks.push((offset, len));
        }
        if bytes[offset] == 0x02 {
            break;
        }
        offset += 9 + len;
    }
    assert!(chunks.len() >= 3, "{} chunks", chunks.len());
    let (at, len) = chunks[1];
    let mut bad = bytes.clone();
    bad[at + 9 + len - 10] ^= 0x5a; // inside the compressed data
    let f = write_temp(&bad);
    let log = TrialLog::open(f.path(), &ReadOptions::default()).unwrap();
    let found: u64 = log.channels.iter().map(|c| c.message_count).sum();
    assert!(found < total && found > 0, "{found} of {total}");
    let w = log
        .warnings
        .iter()
        .find(|w| w.contains("corrupt"))
        .expect("corruption reported");
    assert!(w.contains(&format!("chunk at byte {at}")), "{w}");
}

/// Byte offsets and lengths of the chunk records (opcode 0x06) in the data section.
fn chunk_records(bytes: &[u8]) -> Vec<(usize, usize)> {
    let mut offset = 8usize;
    let mut chunks = Vec::new();
    while offset + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[offset + 1..offset + 9].try_into().unwrap()) as usize;
        match bytes[offset] {
            0x06 => chunks.push((offset, len)),
            0x02 => break,
            _ => {}
        }
        offset += 9 + len;
    }
    chunks
}

/// The crash of issue 15: a chunk claiming 7.5 EB uncompressed made the `mcap` crate's
/// decompression allocate it. In every compression, with and without a summary, the chunk must be
/// reported (when it is read: an indexed read decompresses a chunk of depth images only when an
/// attempt's frame is fetched, and then that fetch fails naming the limit), the other chunks'
/// messages kept, and nothing abort.
#[test]
fn a_chunk_claiming_a_huge_uncompressed_size_loses_only_that_chunk() {
    for (compression, summary) in [
        (Some(mcap::Compression::Zstd), false),
        (Some(mcap::Compression::Zstd), true),
        (Some(mcap::Compression::Lz4), false),
        (Some(mcap::Compression::Lz4), true),
        (None, false),
    ] {
        let spec = Spec {
            attempts: 4,
            frames_per_attempt: 1,
            writer: WriterOptions {
                compression,
                chunk_size: 8 << 10,
                summary,
            },
            ..Default::default()
        };
        let bytes = synthetic::to_vec(&spec);
        let total: u64 = open(write_temp(&bytes).path())
            .channels
            .iter()
            .map(|c| c.message_count)
            .sum();
        let chunks = chunk_records(&bytes);
        assert!(chunks.len() >= 3, "{} chunks", chunks.len());
        let claims = [7_566_047_373_982_433_293u64, u64::MAX, (128 << 20) + 1];
        for (k, &(at, _)) in chunks.iter().enumerate() {
            let claim = claims[k % claims.len()];
            let mut bad = bytes.clone();
            // Chunk body: start time, end time, then the uncompressed size.
            bad[at + 9 + 16..at + 9 + 24].copy_from_slice(&claim.to_le_bytes());
            let f = write_temp(&bad);
            let case = format!("{compression:?}, summary {summary}, chunk {k} at byte {at}");
            let log = TrialLog::open(f.path(), &ReadOptions::default())
                .unwrap_or_else(|e| panic!("{case}: {e}"));
            let named = log.warnings.iter().any(|w| {
                w.contains(&format!("chunk at byte {at}")) && w.contains("over the limit")
            });
            let fetch_failed = log
                .attempts
                .iter()
                .filter_map(|a| log.depth_image(a).err())
                .any(|e| e.to_string().contains("over the limit"));
            assert!(named || fetch_failed, "{case}: {:?}", log.warnings);
            let found: u64 = log.channels.iter().map(|c| c.message_count).sum();
            assert!(found > 0 && found <= total, "{case}: {found} of {total}");
            let linear = TrialLog::open(
                f.path(),
                &ReadOptions {
                    force_linear: true,
                    ..Default::default()
                },
            )
            .unwrap();
            let found: u64 = linear.channels.iter().map(|c| c.message_count).sum();
            assert!(
                found > 0 && found < total,
                "{case}, linear: {found} of {total}"
            );
            assert!(
                linear
                    .warnings
                    .iter()
                    .any(|w| w.contains(&format!("chunk at byte {at}"))
                        && w.contains("over the limit")),
                "{case}, linear: {:?}",
                linear.warnings
            );
        }
    }
}

#[test]
fn crafted_lengths_are_refused_before_allocating() {
    let spec = Spec {
        writer: WriterOptions {
            summary: false,
            ..Default::default()
        },
        ..Default::default()
    };
    let mut bytes = synthetic::to_vec(&spec);
    // The first record after the magic is the Header; claim an absurd length for it.
    bytes[9..17].copy_from_slice(&(u64::MAX / 2).to_le_bytes());
    let f = write_temp(&bytes);
    let log = TrialLog::open(f.path(), &ReadOptions::default()).unwrap();
    assert!(
        log.warnings.iter().any(|w| w.contains("over the limit")),
        "{:?}",
        log.warnings
    );
    // A file over the size limit is refused outright.
    let limits = Limits {
        max_file_bytes: 100,
        ..Limits::default()
    };
    let err = TrialLog::open(
        f.path(),
        &ReadOptions {
            limits,
            ..Default::default()
        },
    )
    .err()
    .unwrap();
    assert!(err.to_string().contains("over the limit"), "{err}");
}

#[test]
fn nan_and_garbage_in_messages_are_reported_per_topic() {
    use graspcaps::log::rig::{topics::TopicMap, writer::TrialWriter};
    let mut w = TrialWriter::new(
        std::io::Cursor::new(Vec::new()),
        &TopicMap::default(),
        WriterOptions::default(),
        false,
    )
    .unwrap();
    let mut ci = ros::CameraInfo {
        k: [f64::NAN, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0],
        ..Default::default()
    };
    ci.header.frame_id = "cam".into();
    w.camera_info(1, &ci).unwrap();
    w.write_raw(
        "/camera/depth/image_raw",
        ros::schema::IMAGE,
        "",
        2,
        &[0, 1, 0, 0, 9],
    )
    .unwrap();
    w.write_raw(
        "/graspcaps/events",
        ros::schema::STRING,
        "",
        3,
        &ros::cdr::encode(&ros::StringMsg {
            data: "{oops".into(),
        }),
    )
    .unwrap();
    let bytes = w.finish().unwrap().into_inner();
    let f = write_temp(&bytes);
    let log = open(f.path());
    let joined = log.warnings.join("\n");
    assert!(
        joined.contains("topic /camera/depth/camera_info: 1 of 1 messages rejected")
            && joined.contains("NaN"),
        "{joined}"
    );
    assert!(
        joined.contains("topic /camera/depth/image_raw: 1 of 1 messages rejected"),
        "{joined}"
    );
    assert!(
        joined.contains("topic /graspcaps/events: 1 of 1 messages rejected")
            && joined.contains("not JSON"),
        "{joined}"
    );
}

/// Chunks are decompressed on every core, a batch at a time within `Limits::parallel_bytes`,
/// and delivered in file order, in indexed and linear scans: with budgets that make batches of
/// one, two and all chunks (the next batch decompressed while one is delivered, or not), the log
/// read is the same as a linear scan's one chunk at a time, and a corrupt chunk loses only its
/// own messages, reported the same way.
#[test]
fn parallel_chunk_decompression_reads_what_a_sequential_scan_reads() {
    let spec = Spec {
        attempts: 6,
        writer: WriterOptions {
            compression: Some(mcap::Compression::Zstd),
            chunk_size: 16 << 10,
            summary: true,
        },
        ..Default::default()
    };
    let bytes = synthetic::to_vec(&spec);
    let chunks = chunk_records(&bytes);
    assert!(chunks.len() >= 8, "{} chunks", chunks.len());
    let mut corrupt = bytes.clone();
    let (at, len) = chunks[3];
    corrupt[at + 9 + len - 10] ^= 0x5a;
    let read = |bytes: &[u8], parallel_bytes: u64, force_linear: bool| {
        let f = write_temp(bytes);
        let log = TrialLog::open(
            f.path(),
            &ReadOptions {
                validate_all: true,
                force_linear,
                limits: Limits {
                    parallel_bytes,
                    ..Limits::default()
                },
                ..Default::default()
            },
        )
        .unwrap();
        (
            format!("{:?}", log.attempts),
            format!("{:?}", log.channels),
            log.warnings.clone(),
        )
    };
    for file in [&bytes, &corrupt] {
        // The reference: a linear scan one chunk at a time.
        let (attempts, channels, warnings) = read(file, 0, true);
        for (budget, linear) in [0, 40 << 10, 80 << 10, 64 << 20]
            .into_iter()
            .flat_map(|b| [(b, false), (b, true)])
        {
            let (a, c, w) = read(file, budget, linear);
            assert_eq!(a, attempts, "budget {budget}");
            assert_eq!(c, channels, "budget {budget}");
            let corrupt_warnings = |w: &[String]| -> Vec<String> {
                w.iter()
                    .filter(|w| w.contains("corrupt"))
                    .cloned()
                    .collect()
            };
            assert_eq!(
                corrupt_warnings(&w),
                corrupt_warnings(&warnings),
                "budget {budget}"
            );
        }
    }
    let (_, _, w) = read(&corrupt, 40 << 10, false);
    assert!(
        w.iter()
            .any(|w| w.contains(&format!("chunk at byte {at} is corrupt"))),
        "{w:?}"
    );
}
