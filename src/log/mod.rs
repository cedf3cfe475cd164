//! Trial logs: reading a recorded MCAP trial (ROS 2 CDR messages) into its grasp attempts.
//!
//! This module owns everything between the bytes of a log file and a list of [`Attempt`]s:
//! the container ([`container`]), the message types ([`ros`]), the topic map ([`topics`]), the
//! events ([`events`]), transforms ([`tf`]) and the attempt split ([`attempts`]). The contract it
//! reads is written down in `docs/trial-log.md`. Depth images are located during the scan and
//! decoded only when an attempt's frame is asked for, so opening a large log stays cheap.

pub mod attempts;
pub mod bag;
pub mod container;
pub mod depth;
pub mod events;
pub mod follow;
pub mod index;
pub mod ros;
pub mod ros1;
pub mod synthetic;
pub mod tf;
pub mod topics;
pub mod writer;

use std::{
    collections::BTreeMap,
    path::{Path, PathBuf},
};

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

pub use attempts::SegmentedBy;
pub use container::{ChannelInfo, Limits, MessageMeta, ReadMode};
pub use events::{ExecutedGrasp, ObjectTruth, Outcome};
pub use topics::TopicMap;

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

/// How to read a log.
#[derive(Debug, Clone, Default)]
pub struct ReadOptions {
    pub topics: TopicMap,
    pub limits: Limits,
    /// Decode and validate every message of a known schema (not only those the attempts need).
    pub validate_all: bool,
    /// Ignore the summary and walk the file linearly.
    pub force_linear: bool,
    /// Use and keep the attempt index between runs ([`index`]).
    pub index: bool,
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
    /// Converts a validated ROS image (`16UC1` millimetres or `32FC1` metres) to metres.
    /// Everything [`DepthImage::from_ros`] checks, without converting a pixel: a raw image that
    /// passes always decodes.
    pub fn check_ros(img: &ros::Image<'_>) -> Result<(), String> {
        img.validate().map_err(|e| e.to_string())?;
        let (w, h) = (img.width, img.height);
        if w == 0 || h == 0 {
            // Also keeps `chunks_exact` in `from_ros` from a zero step (found by fuzzing).
            return Err(format!("empty depth image ({w} x {h})"));
        }
        match img.encoding.as_str() {
            "16UC1" | "mono16" | "32FC1" => Ok(()),
            other => Err(format!(
                "depth encoding {other:?} is not supported (expected 16UC1 or 32FC1)"
            )),
        }
    }

    pub fn from_ros(img: &ros::Image<'_>, stamp_ns: u64) -> Result<Self, String> {
        Self::check_ros(img)?;
        let (w, h, step) = (img.width as usize, img.height as usize, img.step as usize);
        let mut depth = Vec::with_capacity(w * h);
        let big = img.is_bigendian != 0;
        match img.encoding.as_str() {
            "16UC1" | "mono16" => {
                for row in img.data.chunks_exact(step).take(h) {
                    for px in row[..w * 2].chunks_exact(2) {
                        let mm = if big {
                            u16::from_be_bytes([px[0], px[1]])
                        } else {
                            u16::from_le_bytes([px[0], px[1]])
                        };
                        depth.push(if mm == 0 {
                            f32::NAN
                        } else {
                            mm as f32 / 1000.0
                        });
                    }
                }
            }
            "32FC1" => {
                for row in img.data.chunks_exact(step).take(h) {
                    for px in row[..w * 4].chunks_exact(4) {
                        let b = [px[0], px[1], px[2], px[3]];
                        let m = if big {
                            f32::from_be_bytes(b)
                        } else {
                            f32::from_le_bytes(b)
                        };
                        depth.push(if m.is_finite() && m > 0.0 {
                            m
                        } else {
                            f32::NAN
                        });
                    }
                }
            }
            other => {
                return Err(format!(
                    "depth encoding {other:?} is not supported (expected 16UC1 or 32FC1)"
                ));
            }
        }
        Ok(DepthImage {
            width: img.width,
            height: img.height,
            frame_id: img.header.frame_id.clone(),
            stamp_ns,
            depth_m: depth,
        })
    }

    /// Share of pixels with a reading.
    pub fn valid_fraction(&self) -> f64 {
        if self.depth_m.is_empty() {
            return 0.0;
        }
        self.depth_m.iter().filter(|d| d.is_finite()).count() as f64 / self.depth_m.len() as f64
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

/// A grasp attempt resolved from a log (serialised whole in the attempt index, [`index`]).
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct Attempt {
    pub attempt: u32,
    pub scenario: Option<String>,
    pub classes: Vec<String>,
    pub objects: Vec<ObjectTruth>,
    pub outcome: Option<Outcome>,
    pub object_id: Option<String>,
    pub start_ns: u64,
    pub end_ns: u64,
    pub grasp_ns: Option<u64>,
    pub depth_time_ns: Option<u64>,
    pub depth: Option<MessageMeta>,
    pub intrinsics: Option<Intrinsics>,
    /// Camera optical frame in the base frame at the depth frame's time.
    #[serde(with = "pose")]
    pub camera_pose: Option<Isometry3<f64>>,
    /// Tool frame in the base frame at the grasp time.
    #[serde(with = "pose")]
    pub tool_pose: Option<Isometry3<f64>>,
    pub executed_grasp: Option<ExecutedGrasp>,
    /// Gripper opening (metres) over the attempt.
    pub gripper_trace: Vec<(u64, f64)>,
    /// Joint names and positions at the grasp time, when joint states were recorded.
    pub joints_at_grasp: Vec<(String, f64)>,
    pub segmented_by: SegmentedBy,
    /// Still being recorded: a followed log's last attempt that has not ended yet.
    pub in_progress: bool,
}

/// Poses in the attempt index as `[x, y, z, qx, qy, qz, qw]` (nalgebra is built without serde).
mod pose {
    use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(p: &Option<Isometry3<f64>>, s: S) -> Result<S::Ok, S::Error> {
        p.map(|p| {
            let (t, q) = (p.translation.vector, p.rotation.into_inner());
            [t.x, t.y, t.z, q.i, q.j, q.k, q.w]
        })
        .serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(
        d: D,
    ) -> Result<Option<Isometry3<f64>>, D::Error> {
        Ok(Option::<[f64; 7]>::deserialize(d)?.map(|v| {
            Isometry3::from_parts(
                Translation3::new(v[0], v[1], v[2]),
                UnitQuaternion::new_unchecked(Quaternion::new(v[6], v[3], v[4], v[5])),
            )
        }))
    }
}

/// Per-channel validation failures.
#[derive(Debug, Clone, Default)]
struct Failures {
    count: u64,
    first: Option<(u64, String)>,
}

/// An opened trial log: its channels, attempts and what went wrong reading it ([`Found`], which
/// it dereferences to), and the mapped files to fetch its messages from. One MCAP file, or the
/// files of a rosbag2 bag folder ([`bag`]) read as one time line.
pub struct TrialLog {
    path: PathBuf,
    files: Vec<container::McapFile>,
    pub topics: TopicMap,
    found: Found,
}

/// What opening a log found: all of it but the mapped files, as the attempt index ([`index`])
/// keeps it between runs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Found {
    /// Each file's channels by id (ids are per file).
    pub file_channels: Vec<BTreeMap<u16, ChannelInfo>>,
    /// Channels by topic, schema and encoding, counted over every file.
    pub channels: Vec<ChannelInfo>,
    pub attempts: Vec<Attempt>,
    pub warnings: Vec<String>,
    pub start_ns: Option<u64>,
    pub end_ns: Option<u64>,
    pub segmented_by: Option<SegmentedBy>,
    /// The topic depth frames were taken from: the map's depth topic, or where that was not
    /// recorded its `/compressedDepth` or `/compressed` sub-topic.
    pub depth_topic: Option<String>,
    /// Identifies the log's content (see [`fingerprint`]): keys caches, label journals and the
    /// attempt index.
    pub fingerprint: String,
}

impl std::ops::Deref for TrialLog {
    type Target = Found;
    fn deref(&self) -> &Found {
        &self.found
    }
}

impl std::ops::DerefMut for TrialLog {
    fn deref_mut(&mut self) -> &mut Found {
        &mut self.found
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

/// What the attempt index checks a file by, besides its size and time: [`fingerprint_ends`] of
/// its first and last 64 KiB, where an MCAP file keeps its header and its summary (the chunk
/// indexes, the Statistics, the footer's CRC), cheap enough for archives of thousands of logs.
pub fn quick_fingerprint(bytes: &[u8]) -> String {
    fingerprint_ends(bytes, 64 << 10)
}

impl TrialLog {
    /// The log's file, or its bag folder: what labels, caches and reports are keyed by.
    pub fn path(&self) -> &Path {
        &self.path
    }
    /// How the (first) file was read.
    pub fn mode(&self) -> ReadMode {
        self.files[0].mode()
    }
    /// The file's length, for a log of one file.
    pub fn file_len(&self) -> Option<u64> {
        (self.files.len() == 1).then(|| self.files[0].len())
    }
    /// The fingerprint of the log's first `n` bytes, for a log of one file at least `n` long:
    /// what [`fingerprint`] was when the file was that long.
    pub fn prefix_fingerprint(&self, n: u64) -> Option<String> {
        (self.files.len() == 1)
            .then(|| self.files[0].fingerprint_prefix(n))
            .flatten()
    }
    /// The MCAP files the log was read from, in order.
    pub fn files(&self) -> Vec<&Path> {
        self.files.iter().map(|f| f.path()).collect()
    }

    /// Opens and indexes a log (an MCAP file or a bag folder): scans every message once and
    /// splits the attempts.
    pub fn open(path: &Path, options: &ReadOptions) -> Result<Self, LogError> {
        let (paths, mut warnings) = if path.is_dir() {
            let b = bag::files(path)?;
            (b.files, b.warnings)
        } else {
            (vec![path.to_path_buf()], Vec::new())
        };
        if paths.len() > u16::MAX as usize {
            return Err(LogError::new(
                path,
                format!("{} files are too many for one log", paths.len()),
            ));
        }
        let mut files = Vec::with_capacity(paths.len());
        for p in &paths {
            let mut file = container::McapFile::open(p, options.limits)?;
            if options.force_linear {
                file.force_linear();
            }
            files.push(file);
        }
        let key = index_key(&files, options);
        let total: u64 = files.iter().map(|f| f.len()).sum();
        let mut index_warnings = Vec::new();
        if let Some(k) = &key {
            let (cached, w) = index::load(path, k, total);
            if let Some(c) = cached {
                files.iter().for_each(container::McapFile::release);
                let mut log = TrialLog::from_cached(path, files, c, options);
                log.warnings.extend(w);
                return Ok(log);
            }
            index_warnings = w;
        }
        let mut scan = Scan::new(options);
        for (i, file) in files.iter().enumerate() {
            let report = scan.scan_file(i as u16, file, options)?;
            if files.len() > 1 {
                let name = file
                    .path()
                    .file_name()
                    .unwrap_or_default()
                    .to_string_lossy();
                warnings.extend(report.warnings.iter().map(|w| format!("{name}: {w}")));
            } else {
                warnings.extend(report.warnings.iter().cloned());
            }
            scan.file_channels.push(report.channels);
            file.release();
        }
        let mut log = scan.build(path, files, warnings, options, false);
        // The fingerprint was read after the scan.
        log.files.iter().for_each(container::McapFile::release);
        if let Some(k) = key
            && let Err(w) = index::store(path, &k, &log.found, total)
        {
            index_warnings.push(w);
        }
        log.warnings.extend(index_warnings);
        Ok(log)
    }

    /// Stores the attempt index of a log read by other means than [`TrialLog::open`] (a followed
    /// log once its recording ended), so that opening it next comes from the index; a warning
    /// when it cannot be written.
    pub fn store_index(&self, options: &ReadOptions) -> Result<(), String> {
        let Some(key) = index_key(&self.files, options) else {
            return Ok(());
        };
        let total = self.files.iter().map(|f| f.len()).sum();
        index::store(&self.path, &key, &self.found, total)
    }

    fn from_cached(
        path: &Path,
        files: Vec<container::McapFile>,
        found: Found,
        options: &ReadOptions,
    ) -> TrialLog {
        TrialLog {
            path: path.to_path_buf(),
            files,
            topics: options.topics.clone(),
            found,
        }
    }

    /// Decodes an attempt's depth frame.
    pub fn depth_image(&self, attempt: &Attempt) -> Result<DepthImage, LogError> {
        let meta = attempt.depth.ok_or_else(|| {
            LogError::new(
                self.path(),
                format!("attempt {} has no depth frame", attempt.attempt),
            )
        })?;
        let file = self.files.get(meta.file as usize).ok_or_else(|| {
            LogError::new(self.path(), format!("no file {} in this log", meta.file))
        })?;
        let bytes = file.fetch(&meta);
        // The frame's pages go back to the page cache: replaying every attempt of an archive
        // would otherwise keep all of it resident.
        file.release();
        let bytes = bytes?;
        let channel = self
            .file_channels
            .get(meta.file as usize)
            .and_then(|c| c.get(&meta.channel));
        let topic = channel.map_or(self.topics.topics.depth.as_str(), |c| c.topic.as_str());
        let err = |e: String| {
            LogError::new(
                self.path(),
                format!("{topic} at log time {} ns: {e}", meta.log_time),
            )
        };
        let wire = channel
            .and_then(|c| ros::Wire::of(&c.message_encoding))
            .unwrap_or(ros::Wire::Cdr);
        let compressed = channel
            .is_some_and(|c| ros::schema::canonical(&c.schema) == ros::schema::COMPRESSED_IMAGE);
        if compressed {
            let img = ros::decode_wire::<ros::CompressedImage>(wire, &bytes)
                .map_err(|e| err(e.to_string()))?;
            DepthImage::from_compressed(&img, meta.log_time).map_err(err)
        } else {
            let img =
                ros::decode_wire::<ros::Image>(wire, &bytes).map_err(|e| err(e.to_string()))?;
            DepthImage::from_ros(&img, meta.log_time).map_err(err)
        }
    }
}

/// What a scan of a log's messages has gathered so far: the time lines the attempts are split
/// and resolved from. [`TrialLog::open`] fills one from every file, then builds the log; a
/// followed log ([`follow`]) keeps it and feeds it what the recorder appends.
struct Scan {
    depth_topics: [String; 3],
    depth_frames: Vec<MessageMeta>,
    /// Frames of the `/compressedDepth` and `/compressed` sub-topics.
    compressed_frames: [Vec<MessageMeta>; 2],
    camera_infos: Vec<(u64, ros::CameraInfo)>,
    gripper: Vec<(u64, f64)>,
    joint_states: Vec<(u64, Vec<(String, f64)>)>,
    tf: tf::TfBuffer,
    events: Vec<(u64, events::Event)>,
    failures: BTreeMap<String, Failures>,
    unknown_events: BTreeMap<String, u64>,
    start: u64,
    end: u64,
    file_channels: Vec<BTreeMap<u16, ChannelInfo>>,
}

impl Scan {
    fn new(options: &ReadOptions) -> Self {
        Scan {
            depth_topics: depth_topics(&options.topics.topics.depth),
            depth_frames: Vec::new(),
            compressed_frames: Default::default(),
            camera_infos: Vec::new(),
            gripper: Vec::new(),
            joint_states: Vec::new(),
            tf: tf::TfBuffer::default(),
            events: Vec::new(),
            failures: BTreeMap::new(),
            unknown_events: BTreeMap::new(),
            start: u64::MAX,
            end: 0,
            file_channels: Vec::new(),
        }
    }

    fn wants_data(options: &ReadOptions, c: &ChannelInfo) -> bool {
        options.validate_all || c.topic != options.topics.topics.depth
    }

    /// Scans every message of `file` (file number `file` of the log).
    fn scan_file(
        &mut self,
        index: u16,
        file: &container::McapFile,
        options: &ReadOptions,
    ) -> Result<container::ScanReport, LogError> {
        file.scan(&|c| Self::wants_data(options, c), &mut |c, m, data| {
            self.visit(options, index, c, m, data)
        })
    }

    /// Takes in one message.
    fn visit(
        &mut self,
        options: &ReadOptions,
        file: u16,
        c: &ChannelInfo,
        m: &MessageMeta,
        data: Option<&[u8]>,
    ) {
        let t = &options.topics.topics;
        let gripper_map = &options.topics.gripper;
        let depth_topics = &self.depth_topics;
        let m = &MessageMeta { file, ..*m };
        self.start = self.start.min(m.log_time);
        self.end = self.end.max(m.log_time);
        let mut fail = |problem: String| {
            let f = self.failures.entry(c.topic.clone()).or_default();
            f.count += 1;
            f.first.get_or_insert((m.log_time, problem));
        };
        let topic = c.topic.as_str();
        let wire = ros::Wire::of(&c.message_encoding);
        let schema = ros::schema::canonical(&c.schema);
        if let Some(wire) = wire {
            if topic == t.depth && schema == ros::schema::IMAGE {
                if let Some(d) = data {
                    let r = ros::decode_wire::<ros::Image>(wire, d)
                        .map_err(|e| e.to_string())
                        .and_then(|img| DepthImage::check_ros(&img));
                    if let Err(e) = r {
                        fail(e);
                        return;
                    }
                }
                self.depth_frames.push(*m);
                return;
            }
            if let Some(k) = depth_topics[1..].iter().position(|d| d == topic)
                && schema == ros::schema::COMPRESSED_IMAGE
            {
                // The format and the data's size are checked on every frame (cheap); the
                // whole frame is decoded only when validating everything.
                let Some(d) = data else { return };
                let r = ros::decode_wire::<ros::CompressedImage>(wire, d)
                    .map_err(|e| e.to_string())
                    .and_then(|img| {
                        if options.validate_all {
                            DepthImage::from_compressed(&img, m.log_time).map(|_| ())
                        } else {
                            depth::check(&img).map(|_| ())
                        }
                    });
                match r {
                    Ok(()) => self.compressed_frames[k].push(*m),
                    Err(e) => fail(e),
                }
                return;
            }
        }
        let Some(data) = data else { return };
        if topic == t.events
            && (c.message_encoding == "json" || (schema == ros::schema::STRING && wire.is_some()))
        {
            let text = match wire {
                Some(wire) => ros::decode_wire::<ros::StringMsg>(wire, data)
                    .map(|s| s.data)
                    .map_err(|e| e.to_string()),
                None => std::str::from_utf8(data)
                    .map(str::to_string)
                    .map_err(|e| e.to_string()),
            };
            match text.and_then(|s| events::parse(&s)) {
                Ok(events::Parsed::Event(e)) => self.events.push((m.log_time, e)),
                Ok(events::Parsed::Unknown(name)) => {
                    *self.unknown_events.entry(name).or_default() += 1
                }
                Err(e) => fail(e),
            }
            return;
        }
        let Some(wire) = wire else { return };
        match &*schema {
            ros::schema::CAMERA_INFO if topic == t.camera_info => {
                match ros::decode_wire::<ros::CameraInfo>(wire, data)
                    .and_then(|ci| ci.validate().map(|_| ci))
                {
                    Ok(ci) => {
                        if self.camera_infos.last().is_none_or(|(_, last)| *last != ci) {
                            self.camera_infos.push((m.log_time, ci));
                        }
                    }
                    Err(e) => fail(e.to_string()),
                }
            }
            ros::schema::JOINT_STATE if topic == t.joint_states => {
                match ros::decode_wire::<ros::JointState>(wire, data)
                    .and_then(|js| js.validate().map(|_| js))
                {
                    Ok(js) => {
                        if let Some(w) = gripper_map.opening(&js.name, &js.position) {
                            self.gripper.push((m.log_time, w));
                        }
                        let pairs = js
                            .name
                            .iter()
                            .cloned()
                            .zip(js.position.iter().copied())
                            .collect();
                        self.joint_states.push((m.log_time, pairs));
                    }
                    Err(e) => fail(e.to_string()),
                }
            }
            ros::schema::TF_MESSAGE if topic == t.tf || topic == t.tf_static => {
                match ros::decode_wire::<ros::TfMessage>(wire, data)
                    .and_then(|tfm| tfm.validate().map(|_| tfm))
                {
                    Ok(tfm) => {
                        for tr in &tfm.transforms {
                            self.tf.insert(m.log_time, tr, topic == t.tf_static);
                        }
                    }
                    Err(e) => fail(e.to_string()),
                }
            }
            schema => {
                if let Some(Err(e)) = ros::validate_known(wire, schema, data) {
                    fail(e.to_string());
                }
            }
        }
    }

    /// The log as gathered so far (sorting the time lines in place; nothing is consumed).
    fn build(
        &mut self,
        path: &Path,
        files: Vec<container::McapFile>,
        mut warnings: Vec<String>,
        options: &ReadOptions,
        growing: bool,
    ) -> TrialLog {
        let t = &options.topics.topics;
        let gripper_map = &options.topics.gripper;
        let depth_topics = self.depth_topics.clone();
        self.tf.finish();

        let channels = merge_channels(&self.file_channels);
        for (topic, f) in &self.failures {
            let total = channels
                .iter()
                .find(|c| &c.topic == topic)
                .map_or(0, |c| c.message_count);
            let (time, first) = f.first.clone().unwrap_or_default();
            warnings.push(format!(
                "topic {topic}: {} of {total} messages rejected; first at log time {time} ns: {first}",
                f.count
            ));
        }
        for (name, n) in &self.unknown_events {
            warnings.push(format!(
                "{n} events of unknown type {name:?} on {} ignored",
                t.events
            ));
        }
        check_contract_channels(&channels, &options.topics, &mut warnings);

        let mut depth_topic = (!self.depth_frames.is_empty()).then(|| t.depth.clone());
        let mut frames_of = 0;
        if self.depth_frames.is_empty() {
            // The raw topic was not recorded: its compressedDepth, else its compressed sub-topic.
            if let Some(k) = (0..2).find(|&k| !self.compressed_frames[k].is_empty()) {
                frames_of = k + 1;
                depth_topic = Some(depth_topics[k + 1].clone());
            }
        }
        for f in std::iter::once(&mut self.depth_frames).chain(&mut self.compressed_frames) {
            f.sort_by_key(|m| m.log_time);
        }
        let depth_frames = match frames_of {
            0 => &self.depth_frames,
            k => &self.compressed_frames[k - 1],
        };
        self.events.sort_by_key(|e| e.0);
        self.gripper.sort_by_key(|g| g.0);
        self.joint_states.sort_by_key(|j| j.0);
        let (start_ns, end_ns) = if self.start <= self.end {
            (Some(self.start), Some(self.end))
        } else {
            (None, None)
        };
        let delta = options.topics.gripper.close_delta_m;
        let (windows, segmented_by) = if !self.events.is_empty() {
            let (w, warn) = attempts::from_events(&self.events, &self.gripper, delta, self.end);
            warnings.extend(warn);
            (w, Some(SegmentedBy::Events))
        } else if !self.gripper.is_empty() {
            (
                attempts::from_gripper(&self.gripper, delta, self.start, self.end),
                Some(SegmentedBy::Gripper),
            )
        } else {
            (Vec::new(), None)
        };
        if segmented_by.is_none() && channels.iter().any(|c| depth_topics.contains(&c.topic)) {
            warnings.push(format!(
                "no self.events on {} and no {} on {}: the log cannot be split into attempts",
                t.events,
                gripper_map.describe(),
                t.joint_states
            ));
        }
        let frames = &options.topics.frames;
        let attempts = windows
            .into_iter()
            .map(|w| {
                let open_ended = w.open_ended;
                let mut a = resolve(
                    w,
                    depth_frames,
                    &self.camera_infos,
                    &self.gripper,
                    &self.joint_states,
                    &self.tf,
                    frames,
                    &mut warnings,
                );
                a.in_progress = growing && open_ended;
                a
            })
            .collect();
        let fingerprint = log_fingerprint(&files);
        TrialLog {
            path: path.to_path_buf(),
            files,
            topics: options.topics.clone(),
            found: Found {
                file_channels: self.file_channels.clone(),
                channels,
                attempts,
                warnings,
                start_ns,
                end_ns,
                segmented_by,
                depth_topic,
                fingerprint,
            },
        }
    }
}

/// A log's fingerprint: its file's, or for a bag, one made from its files'.
/// The attempt index's key for `files` as they are now, when `options` use the index.
fn index_key(files: &[container::McapFile], options: &ReadOptions) -> Option<index::Key> {
    if !options.index {
        return None;
    }
    let paths: Vec<PathBuf> = files.iter().map(|f| f.path().to_path_buf()).collect();
    let quick: Vec<String> = files.iter().map(|f| f.quick_fingerprint()).collect();
    index::key(&paths, &quick.join(" "), options)
}

fn log_fingerprint(files: &[container::McapFile]) -> String {
    if files.len() == 1 {
        files[0].fingerprint()
    } else {
        let all: Vec<String> = files.iter().map(|f| f.fingerprint()).collect();
        fingerprint(all.join("\n").as_bytes())
    }
}

/// One row per topic, schema and encoding over every file's channels, counts summed, in the
/// order first seen.
fn merge_channels(file_channels: &[BTreeMap<u16, ChannelInfo>]) -> Vec<ChannelInfo> {
    let mut out: Vec<ChannelInfo> = Vec::new();
    for c in file_channels.iter().flat_map(|f| f.values()) {
        match out.iter_mut().find(|o| {
            o.topic == c.topic && o.schema == c.schema && o.message_encoding == c.message_encoding
        }) {
            Some(o) => o.message_count += c.message_count,
            None => out.push(c.clone()),
        }
    }
    out
}

fn check_contract_channels(channels: &[ChannelInfo], map: &TopicMap, warnings: &mut Vec<String>) {
    let t = &map.topics;
    let expected = [
        (&t.depth, ros::schema::IMAGE),
        (&t.camera_info, ros::schema::CAMERA_INFO),
        (&t.joint_states, ros::schema::JOINT_STATE),
        (&t.tf, ros::schema::TF_MESSAGE),
        (&t.tf_static, ros::schema::TF_MESSAGE),
    ];
    let [_, compressed_depth, compressed] = depth_topics(&t.depth);
    let expected = expected.into_iter().chain([
        (&compressed_depth, ros::schema::COMPRESSED_IMAGE),
        (&compressed, ros::schema::COMPRESSED_IMAGE),
    ]);
    let decoded = |c: &ChannelInfo| ros::Wire::of(&c.message_encoding).is_some();
    for (topic, schema) in expected {
        for c in channels.iter().filter(|c| &c.topic == topic) {
            if ros::schema::canonical(&c.schema) != schema || !decoded(c) {
                warnings.push(format!(
                    "topic {topic} has schema {:?} with {} encoding; expected {schema} in cdr or ros1: ignored",
                    c.schema, c.message_encoding
                ));
            }
        }
    }
    for c in channels.iter().filter(|c| c.topic == t.events) {
        if !(c.message_encoding == "json"
            || (ros::schema::canonical(&c.schema) == ros::schema::STRING && decoded(c)))
        {
            warnings.push(format!(
                "topic {} has schema {:?} with {} encoding; expected std_msgs/msg/String in cdr or ros1, or json: ignored",
                t.events, c.schema, c.message_encoding
            ));
        }
    }
    let unsupported: Vec<&str> = channels
        .iter()
        .filter(|c| !matches!(c.message_encoding.as_str(), "cdr" | "ros1" | "json"))
        .map(|c| c.message_encoding.as_str())
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    if !unsupported.is_empty() {
        warnings.push(format!(
            "messages in {} encoding are counted but not decoded (graspcaps decodes ROS 2 cdr, ROS 1 and json)",
            unsupported.join(", ")
        ));
    }
}

/// The depth topic and its image_transport sub-topics, in the order they are preferred.
pub fn depth_topics(depth: &str) -> [String; 3] {
    [
        depth.to_string(),
        format!("{depth}/compressedDepth"),
        format!("{depth}/compressed"),
    ]
}

#[allow(clippy::too_many_arguments)]
fn resolve(
    w: attempts::Window,
    depth_frames: &[MessageMeta],
    camera_infos: &[(u64, ros::CameraInfo)],
    gripper: &[(u64, f64)],
    joint_states: &[(u64, Vec<(String, f64)>)],
    tf: &tf::TfBuffer,
    frames: &topics::Frames,
    warnings: &mut Vec<String>,
) -> Attempt {
    let n = w.attempt;
    let before = w.grasp_ns.unwrap_or(w.end_ns);
    let i = depth_frames.partition_point(|m| m.log_time <= before);
    let depth = (i > 0)
        .then(|| depth_frames[i - 1])
        .filter(|m| m.log_time >= w.start_ns);
    if depth.is_none() {
        warnings.push(format!(
            "attempt {n}: no depth frame between its start and its grasp"
        ));
    }
    let depth_time_ns = depth.map(|d| d.log_time);
    let at = depth_time_ns.unwrap_or(before);
    let ci = {
        let j = camera_infos.partition_point(|(t, _)| *t <= at);
        if j > 0 {
            camera_infos.get(j - 1)
        } else {
            camera_infos.first()
        }
        .map(|(_, ci)| ci)
    };
    let intrinsics = ci.map(|ci| Intrinsics {
        width: ci.width,
        height: ci.height,
        fx: ci.fx(),
        fy: ci.fy(),
        cx: ci.cx(),
        cy: ci.cy(),
        distortion_model: ci.distortion_model.clone(),
        d: ci.d.clone(),
        frame_id: ci.header.frame_id.clone(),
    });
    if intrinsics.is_none() && depth.is_some() {
        warnings.push(format!("attempt {n}: no camera info"));
    }
    let camera_pose =
        intrinsics
            .as_ref()
            .and_then(|k| match tf.lookup(&frames.base, &k.frame_id, at) {
                Ok(p) => Some(p),
                Err(e) => {
                    warnings.push(format!("attempt {n}: camera pose unknown: {e}"));
                    None
                }
            });
    let tool_pose = w
        .grasp_ns
        .and_then(|g| tf.lookup(&frames.base, &frames.tool, g).ok());
    // `gripper` is sorted by time: the attempt's samples are one run of it.
    let from = gripper.partition_point(|(t, _)| *t < w.start_ns);
    let to = from + gripper[from..].partition_point(|(t, _)| *t <= w.end_ns);
    let gripper_trace = gripper[from..to].to_vec();
    let joints_at_grasp = w
        .grasp_ns
        .and_then(|g| {
            let j = joint_states.partition_point(|(t, _)| *t <= g);
            (j > 0).then(|| joint_states[j - 1].1.clone())
        })
        .unwrap_or_default();
    let mut classes: Vec<String> = w.objects.iter().map(|o| o.class.clone()).collect();
    classes.dedup();
    Attempt {
        attempt: n,
        scenario: w.scenario,
        classes,
        objects: w.objects,
        outcome: w.outcome,
        object_id: w.object_id,
        start_ns: w.start_ns,
        end_ns: w.end_ns,
        grasp_ns: w.grasp_ns,
        depth_time_ns,
        depth,
        intrinsics,
        camera_pose,
        tool_pose,
        executed_grasp: w.grasp,
        gripper_trace,
        joints_at_grasp,
        segmented_by: w.segmented_by,
        in_progress: false,
    }
}
