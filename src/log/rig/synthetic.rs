//! Deterministic synthetic trial logs that follow the contract, for tests and benchmarks of the
//! reader: a flat table with a box on it seen by a pinhole camera, a gripper that opens, closes
//! and re-opens once per attempt, TF for camera and tool, and the events. The depth is computed
//! analytically (no ray casting, no noise); the simulator writes realistic trials.

use std::io::{Seek, Write};

use super::{
    events::{Event, ExecutedGrasp, ObjectTruth, Outcome},
    topics::TopicMap,
    writer::{TrialWriter, WriterOptions},
};
use crate::log::{ros, types::Intrinsics};

/// What to put in a synthetic log.
#[derive(Debug, Clone)]
pub struct Spec {
    pub attempts: u32,
    pub width: u32,
    pub height: u32,
    /// Depth frames per attempt.
    pub frames_per_attempt: u32,
    /// Joint-state samples per attempt.
    pub joint_samples: u32,
    pub with_events: bool,
    pub events_json: bool,
    /// 32FC1 metres instead of 16UC1 millimetres.
    pub float_depth: bool,
    pub big_endian: bool,
    pub writer: WriterOptions,
    pub topics: TopicMap,
}

impl Spec {
    /// Two attempts of one 16 x 12 frame and 8 joint samples each: a few kilobytes, for fuzz
    /// seeds and mutation tests.
    pub fn small(writer: WriterOptions) -> Self {
        Spec {
            attempts: 2,
            width: 16,
            height: 12,
            frames_per_attempt: 1,
            joint_samples: 8,
            writer,
            ..Default::default()
        }
    }
}

impl Default for Spec {
    fn default() -> Self {
        Spec {
            attempts: 3,
            width: 64,
            height: 48,
            frames_per_attempt: 3,
            joint_samples: 40,
            with_events: true,
            events_json: false,
            float_depth: false,
            big_endian: false,
            writer: WriterOptions::default(),
            topics: TopicMap::default(),
        }
    }
}

/// Classes cycled through the synthetic attempts.
pub const CLASSES: [&str; 3] = ["box", "mug", "sphere"];
/// Attempt duration in nanoseconds.
pub const ATTEMPT_NS: u64 = 2_000_000_000;
/// Log start time.
pub const T0: u64 = 1_700_000_000_000_000_000;

/// The depth (metres) the synthetic camera sees: a table 0.8 m away with a box 0.1 m tall
/// covering the centre quarter of the image; no reading in the top-left corner pixel.
pub fn depth_at(u: u32, v: u32, w: u32, h: u32) -> f32 {
    if u == 0 && v == 0 {
        return f32::NAN;
    }
    let in_box = u >= w * 3 / 8 && u < w * 5 / 8 && v >= h * 3 / 8 && v < h * 5 / 8;
    if in_box { 0.7 } else { 0.8 }
}

/// The synthetic camera: the Xtion's focal length scaled to the image's width, the principal
/// point at the image's centre.
fn intrinsics(spec: &Spec) -> Intrinsics {
    let (w, h) = (spec.width as f64, spec.height as f64);
    let f = w * Intrinsics::xtion().fx / 640.0;
    Intrinsics {
        width: spec.width,
        height: spec.height,
        fx: f,
        fy: f,
        cx: w / 2.0,
        cy: h / 2.0,
        ..Intrinsics::xtion()
    }
}

fn image_bytes(spec: &Spec) -> (String, u32, Vec<u8>) {
    let (w, h) = (spec.width, spec.height);
    let mut data = Vec::new();
    for v in 0..h {
        for u in 0..w {
            let d = depth_at(u, v, w, h);
            if spec.float_depth {
                let b = if spec.big_endian {
                    d.to_be_bytes()
                } else {
                    d.to_le_bytes()
                };
                data.extend_from_slice(&b);
            } else {
                let mm = if d.is_finite() {
                    (d * 1000.0).round() as u16
                } else {
                    0
                };
                let b = if spec.big_endian {
                    mm.to_be_bytes()
                } else {
                    mm.to_le_bytes()
                };
                data.extend_from_slice(&b);
            }
        }
    }
    if spec.float_depth {
        ("32FC1".into(), w * 4, data)
    } else {
        ("16UC1".into(), w * 2, data)
    }
}

/// The gripper opening at fraction `f` of an attempt: open 0.08 m, closing at 40 %, holding the
/// object (0.04 m) until 80 %, then re-opening.
pub fn gripper_width(f: f64) -> f64 {
    if f < 0.4 {
        0.08
    } else if f < 0.45 {
        0.08 - (f - 0.4) / 0.05 * 0.04
    } else if f < 0.8 {
        0.04
    } else {
        0.08
    }
}

/// Writes a synthetic log.
pub fn write<W: Write + Seek>(w: W, spec: &Spec) -> Result<W, mcap::McapError> {
    let mut out = TrialWriter::new(w, &spec.topics, spec.writer, spec.events_json)?;
    let base = spec.topics.frames.base.clone();
    let tool = spec.topics.frames.tool.clone();
    let ci = ros::CameraInfo::pinhole(&intrinsics(spec), "camera_depth_optical_frame");
    let statics = ros::TfMessage {
        transforms: vec![
            ros::TransformStamped::new(
                &base,
                "camera_link",
                T0,
                [0.0, 0.0, 0.8],
                [0.0, 0.0, 0.0, 1.0],
            ),
            // Optical frame looks down (-z of the base): 180 degrees about x.
            ros::TransformStamped::new(
                "camera_link",
                "camera_depth_optical_frame",
                T0,
                [0.0; 3],
                [1.0, 0.0, 0.0, 0.0],
            ),
        ],
    };
    out.tf(T0, &statics, true)?;
    let (encoding, step, data) = image_bytes(spec);
    let joint = spec.topics.gripper.joint.clone();
    for a in 0..spec.attempts {
        let n = a + 1;
        let start = T0 + a as u64 * ATTEMPT_NS;
        let class = CLASSES[a as usize % CLASSES.len()];
        let id = format!("{class}_{n:02}");
        if spec.with_events {
            let objects = vec![ObjectTruth {
                id: id.clone(),
                class: class.into(),
                extra: Default::default(),
            }];
            let scenario = Some(if a % 2 == 0 { "isolated" } else { "pile" }.to_string());
            out.event(
                start,
                &Event::AttemptStart {
                    attempt: n,
                    scenario,
                    objects,
                    extra: Default::default(),
                },
            )?;
        }
        out.camera_info(start + 1, &ci)?;
        // Depth frames in the first 30 % of the attempt (before the gripper closes).
        for k in 0..spec.frames_per_attempt {
            let t = start
                + 2
                + (k as u64 * ATTEMPT_NS * 3 / 10) / spec.frames_per_attempt.max(1) as u64;
            let img = ros::Image {
                header: ros::Header {
                    stamp: ros::Time::from_ns(t),
                    frame_id: ci.header.frame_id.clone(),
                },
                height: spec.height,
                width: spec.width,
                encoding: encoding.clone(),
                is_bigendian: spec.big_endian as u8,
                step,
                data: &data,
            };
            out.depth(t, &img)?;
        }
        let grasp_t = start + ATTEMPT_NS * 4 / 10;
        for s in 0..spec.joint_samples {
            let f = s as f64 / spec.joint_samples as f64;
            let t = start + 3 + (f * ATTEMPT_NS as f64) as u64;
            let js = ros::JointState {
                header: ros::Header {
                    stamp: ros::Time::from_ns(t),
                    frame_id: String::new(),
                },
                name: vec!["shoulder".into(), joint.clone()],
                position: vec![f, gripper_width(f)],
                velocity: vec![],
                effort: vec![],
            };
            out.joint_state(t, &js)?;
            let z = 0.3 - 0.2 * (1.0 - (f - 0.4).abs() * 2.0).max(0.0);
            out.tf(
                t,
                &ros::TfMessage {
                    transforms: vec![ros::TransformStamped::new(
                        &base,
                        &tool,
                        t,
                        [0.5, 0.0, z],
                        [1.0, 0.0, 0.0, 0.0],
                    )],
                },
                false,
            )?;
        }
        if spec.with_events {
            let grasp = ExecutedGrasp {
                frame: base.clone(),
                position: [0.5, 0.0, 0.75 - 0.7 + 0.05],
                orientation_xyzw: [1.0, 0.0, 0.0, 0.0],
                width: 0.04,
            };
            out.event(grasp_t, &Event::Grasp { attempt: n, grasp })?;
            let outcome = Some(if a % 3 == 2 {
                Outcome::Failure
            } else {
                Outcome::Success
            });
            let end = Event::AttemptEnd {
                attempt: n,
                outcome,
                object_id: Some(id),
                extra: Default::default(),
            };
            out.event(start + ATTEMPT_NS - 1, &end)?;
        }
    }
    out.finish()
}

/// Writes a synthetic log into memory.
pub fn to_vec(spec: &Spec) -> Vec<u8> {
    write(std::io::Cursor::new(Vec::new()), spec)
        .expect("in-memory MCAP")
        .into_inner()
}
