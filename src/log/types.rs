//! The log layer's shared types, below everything else in it: what goes wrong
//! ([`LogError`], [`DecodeError`]), the depth frames and camera intrinsics an attempt carries,
//! the channels and message locations a scan finds, the recorded outcome and objects, and the
//! fingerprints caches, label journals and the attempt index key a log by.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

/// A problem with a log file: which file, and what (with the byte offset or topic inside).
#[derive(Debug, Clone, thiserror::Error)]
#[error("{}: {problem}", path.display())]
pub struct LogError {
    pub path: PathBuf,
    pub problem: String,
}

impl LogError {
    pub fn new(path: &Path, problem: impl Into<String>) -> Self {
        LogError {
            path: path.to_path_buf(),
            problem: problem.into(),
        }
    }
}

/// What is wrong inside a log, before the caller says where: a message that does not decode or
/// fails its checks, a depth frame, an event, a chunk; or a file beside the log (a topic map, a
/// bag's metadata) that does not parse. [`LogError`] names the file and the place.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    #[error("CDR payload of {0} bytes is shorter than its 4-byte encapsulation header")]
    NoHeader(usize),
    #[error(
        "unsupported CDR encapsulation 0x{0:02x}{1:02x} (only plain CDR, big or little endian)"
    )]
    Encapsulation(u8, u8),
    #[error("CDR decode failed: {0}")]
    Cdr(String),
    #[error("{0}")]
    Invalid(String),
}

/// A depth frame in metres, row-major; NaN where the sensor gave no reading.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthImage {
    pub width: u32,
    pub height: u32,
    pub frame_id: String,
    pub stamp_ns: u64,
    pub depth_m: Vec<f32>,
}

impl DepthImage {
    /// Share of pixels with a reading.
    pub fn valid_fraction(&self) -> f64 {
        if self.depth_m.is_empty() {
            return 0.0;
        }
        self.depth_m.iter().filter(|d| d.is_finite()).count() as f64 / self.depth_m.len() as f64
    }

    /// Whether pixel `(u, v)` (inside the frame) has a reading: a finite depth above 0.
    pub fn has_reading(&self, u: u32, v: u32) -> bool {
        let z = self.depth_m[(v * self.width + u) as usize];
        z.is_finite() && z > 0.0
    }
}

/// Pinhole intrinsics of the depth camera.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Intrinsics {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub distortion_model: String,
    pub d: Vec<f64>,
    pub frame_id: String,
}

impl Intrinsics {
    /// The pixel `p` (base frame) falls on, seen from `pose` (base <- optical), pinhole (the
    /// distortion left out); none behind the camera or outside the frame.
    pub fn project(&self, pose: &nalgebra::Isometry3<f64>, p: [f64; 3]) -> Option<(u32, u32)> {
        let c = pose.inverse() * nalgebra::Point3::new(p[0], p[1], p[2]);
        if c.z <= 1e-6 {
            return None;
        }
        // The nearest pixel (pixel u's centre is at u).
        let u = (self.fx * c.x / c.z + self.cx).round();
        let v = (self.fy * c.y / c.z + self.cy).round();
        (u >= 0.0 && v >= 0.0 && u < self.width as f64 && v < self.height as f64)
            .then_some((u as u32, v as u32))
    }

    /// ASUS Xtion PRO Live depth at VGA (the values OpenNI reports), the simulator's camera. The
    /// focal length is the `f32` nearest 570.3422, the value simulated logs have always recorded.
    pub fn xtion() -> Self {
        let f = 570.3422_f32 as f64;
        Intrinsics {
            width: 640,
            height: 480,
            fx: f,
            fy: f,
            cx: 319.5,
            cy: 239.5,
            distortion_model: "plumb_bob".into(),
            d: vec![0.0; 5],
            frame_id: "camera".into(),
        }
    }
}

/// A fingerprint of a log's bytes: SHA-256 over its length and its first and last MiB. Cheap on
/// large logs, and it changes whenever a recording is rewritten or appended to.
pub fn fingerprint(bytes: &[u8]) -> String {
    fingerprint_ends(bytes, 1 << 20)
}

/// SHA-256 of the length and the first and last `n` bytes, in hex (32 digits).
fn fingerprint_ends(bytes: &[u8], n: usize) -> String {
    use sha2::Digest;
    let mut h = sha2::Sha256::new();
    h.update((bytes.len() as u64).to_le_bytes());
    h.update(&bytes[..bytes.len().min(n)]);
    h.update(&bytes[bytes.len().saturating_sub(n)..]);
    format!("{:x}", h.finalize())[..32].to_string()
}

/// What the attempt index checks a file by, besides its size and time: `fingerprint_ends` of
/// its first and last 64 KiB, where an MCAP file keeps its header and its summary (the chunk
/// indexes, the Statistics, the footer's CRC), cheap enough for archives of thousands of logs.
pub fn quick_fingerprint(bytes: &[u8]) -> String {
    fingerprint_ends(bytes, 64 << 10)
}

/// A channel as the log declares it, with the number of messages actually found on it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ChannelInfo {
    #[serde(skip)]
    pub id: u16,
    pub topic: String,
    /// Schema name, e.g. `sensor_msgs/msg/Image`; empty when the channel has no schema.
    pub schema: String,
    #[serde(skip)]
    pub schema_encoding: String,
    pub message_encoding: String,
    pub message_count: u64,
}

/// Where a message's bytes are, so it can be fetched again without rescanning.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Locator {
    /// A message record outside any chunk, at this file offset.
    Record { offset: u64 },
    /// The `ordinal`-th message record of the chunk at `chunk_offset`.
    InChunk { chunk_offset: u64, ordinal: u32 },
    /// A message at `offset` in the decompressed chunk at `chunk_offset` (from a message index).
    Indexed { chunk_offset: u64, offset: u64 },
}

/// A message's identity and timing, without its payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct MessageMeta {
    /// Which file of a log made of several (a rosbag2 bag's splits); 0 for a single file.
    pub file: u16,
    pub channel: u16,
    pub log_time: u64,
    pub publish_time: u64,
    pub at: Locator,
}

/// A recorded grasp outcome.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    Success,
    Failure,
}

impl std::fmt::Display for Outcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Outcome::Success => "success",
            Outcome::Failure => "failure",
        })
    }
}

/// A ground-truth object of an attempt.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectTruth {
    pub id: String,
    /// The class as the object lies (the simulator: `ObjectModel::class_as_placed`).
    pub class: String,
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

/// A link of the robot at the depth frame's time (from the TF tree): where its frame is in the
/// base frame, the link before it on the robot (`parent`, an index into the same list), and the
/// radius around it and the line to its parent that is the robot's body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotLink {
    pub name: String,
    pub position: [f64; 3],
    pub parent: Option<usize>,
    pub radius: f64,
}

/// The grasp the robot executed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExecutedGrasp {
    pub frame: String,
    pub position: [f64; 3],
    pub orientation_xyzw: [f64; 4],
    pub width: f64,
}

/// How an attempt's boundaries were found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SegmentedBy {
    /// `attempt_start` / `attempt_end` events.
    Events,
    /// The gripper width trace (close, then re-open).
    Gripper,
}

impl std::fmt::Display for SegmentedBy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            SegmentedBy::Events => "events",
            SegmentedBy::Gripper => "gripper",
        })
    }
}
