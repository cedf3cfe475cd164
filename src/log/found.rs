//! What reading a log takes ([`ReadOptions`]) and what it finds ([`Found`]: channels, the
//! [`Attempt`]s with everything resolved for each, warnings): what the attempt index stores and
//! an opened [`super::TrialLog`] dereferences to.

use std::collections::BTreeMap;

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use super::{
    file::container::Limits,
    rig::topics::TopicMap,
    types::{
        ChannelInfo, ExecutedGrasp, Intrinsics, MessageMeta, ObjectTruth, Outcome, RobotLink,
        SegmentedBy,
    },
};

/// How to read a log.
#[derive(Debug, Clone, Default)]
pub struct ReadOptions {
    pub topics: TopicMap,
    pub limits: Limits,
    /// Decode and validate every message of a known schema (not only those the attempts need).
    pub validate_all: bool,
    /// Ignore the summary and walk the file linearly.
    pub force_linear: bool,
    /// Use and keep the attempt index between runs ([`super::index`]).
    pub index: bool,
}

/// A grasp attempt resolved from a log (serialised whole in the attempt index, [`super::index`]).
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
    /// The robot's links at the depth frame's time (the topic map's `[robot]`), empty where the
    /// TF tree has none of them.
    #[serde(default)]
    pub robot: Vec<RobotLink>,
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

/// What opening a log found: all of it but the mapped files, as the attempt index ([`super::index`])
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
    /// Identifies the log's content (see [`super::types::fingerprint`]): keys caches, label journals and the
    /// attempt index.
    pub fingerprint: String,
}
