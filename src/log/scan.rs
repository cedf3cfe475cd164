//! The scan of a log's messages: the time lines attempts are split and resolved from (depth
//! frames, camera infos, the gripper, joint states, TF, events), gathered file by file
//! ([`Scan`]) and turned into an opened [`super::TrialLog`] with its channels, attempts and warnings.

use std::{collections::BTreeMap, path::PathBuf};

use super::{
    file::container,
    found::{Attempt, Found, ReadOptions},
    index,
    rig::{
        attempts::{self, SegmentedBy},
        events, robot, tf,
        topics::{self, TopicMap},
    },
    ros::{self, depth},
    types::{ChannelInfo, DecodeError, DepthImage, Intrinsics, LogError, MessageMeta, fingerprint},
};

/// Per-channel validation failures.
#[derive(Debug, Clone, Default)]
struct Failures {
    count: u64,
    first: Option<(u64, String)>,
}

/// What a scan of a log's messages has gathered so far: the time lines the attempts are split
/// and resolved from. [`super::TrialLog::open`] fills one from every file, then builds the log; a
/// followed log ([`super::follow`]) keeps it and feeds it what the recorder appends.
pub struct Scan {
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
    pub file_channels: Vec<BTreeMap<u16, ChannelInfo>>,
}

impl Scan {
    pub fn new(options: &ReadOptions) -> Self {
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

    pub fn wants_data(options: &ReadOptions, c: &ChannelInfo) -> bool {
        options.validate_all || c.topic != options.topics.topics.depth
    }

    /// Scans every message of `file` (file number `file` of the log).
    pub fn scan_file(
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
    pub fn visit(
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
                        .and_then(|img| DepthImage::check_ros(&img));
                    if let Err(e) = r {
                        fail(e.to_string());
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
                let r = ros::decode_wire::<ros::CompressedImage>(wire, d).and_then(|img| {
                    if options.validate_all {
                        DepthImage::from_compressed(&img, m.log_time).map(|_| ())
                    } else {
                        depth::check(&img).map(|_| ())
                    }
                });
                match r {
                    Ok(()) => self.compressed_frames[k].push(*m),
                    Err(e) => fail(e.to_string()),
                }
                return;
            }
        }
        let Some(data) = data else { return };
        if topic == t.events
            && (c.message_encoding == "json" || (schema == ros::schema::STRING && wire.is_some()))
        {
            let text = match wire {
                Some(wire) => ros::decode_wire::<ros::StringMsg>(wire, data).map(|s| s.data),
                None => std::str::from_utf8(data)
                    .map(str::to_string)
                    .map_err(|e| DecodeError::Invalid(e.to_string())),
            };
            match text.and_then(|s| events::parse(&s)) {
                Ok(events::Parsed::Event(e)) => self.events.push((m.log_time, e)),
                Ok(events::Parsed::Unknown(name)) => {
                    *self.unknown_events.entry(name).or_default() += 1
                }
                Err(e) => fail(e.to_string()),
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
    /// What the scan found in `files`: channels, attempts (`growing`: the last may not have
    /// ended) and warnings, `warnings` first.
    pub fn build(
        &mut self,
        files: &[container::McapFile],
        mut warnings: Vec<String>,
        options: &ReadOptions,
        growing: bool,
    ) -> Found {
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
                "no events on {} and no {} on {}: the log cannot be split into attempts",
                t.events,
                gripper_map.describe(),
                t.joint_states
            ));
        }
        let frames = &options.topics.frames;
        let camera_frame = self
            .camera_infos
            .first()
            .map(|(_, ci)| ci.header.frame_id.clone());
        let (links, link_warnings) = robot::links(
            &self.tf,
            frames,
            &options.topics.robot,
            camera_frame.as_deref(),
        );
        warnings.extend(link_warnings);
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
                let at = a.depth_time_ns.or(a.grasp_ns).unwrap_or(a.end_ns);
                a.robot = robot::at(&self.tf, &frames.base, &links, at);
                a
            })
            .collect();
        Found {
            file_channels: self.file_channels.clone(),
            channels,
            attempts,
            warnings,
            start_ns,
            end_ns,
            segmented_by,
            depth_topic,
            fingerprint: log_fingerprint(files),
        }
    }
}

/// The attempt index's key for `files` as they are now, when `options` use the index.
pub fn index_key(files: &[container::McapFile], options: &ReadOptions) -> Option<index::Key> {
    if !options.index {
        return None;
    }
    let paths: Vec<PathBuf> = files.iter().map(|f| f.path().to_path_buf()).collect();
    let quick: Vec<String> = files.iter().map(|f| f.quick_fingerprint()).collect();
    index::key(&paths, &quick.join(" "), options)
}

/// A log's fingerprint: its file's, or for a bag, one made from its files'.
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
        robot: Vec::new(),
        executed_grasp: w.grasp,
        gripper_trace,
        joints_at_grasp,
        segmented_by: w.segmented_by,
        in_progress: false,
    }
}
