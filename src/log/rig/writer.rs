//! Writing trial logs to the contract: the recorder the simulator uses, and the generator of test
//! logs. Messages are ROS 2 CDR with full `ros2msg` schema texts, so other tools read them too.

use std::{
    collections::{BTreeMap, HashMap},
    io::{Seek, Write},
};

use mcap::{Compression, WriteOptions, records::MessageHeader};

use super::{events::Event, topics::TopicMap};
use crate::log::ros;

/// Where simulated logs put the instance-id image of each depth frame: `16UC1`, the same size
/// and stamp as the depth frame, 0 where the pixel saw the table or nothing, `k + 1` where it saw
/// object `k` of the attempt's `attempt_start` objects.
pub const INSTANCES_TOPIC: &str = "/graspcaps/sim/instances";

/// Container options for a written log.
#[derive(Debug, Clone, Copy)]
pub struct WriterOptions {
    /// `None` writes uncompressed chunks.
    pub compression: Option<Compression>,
    pub chunk_size: u64,
    /// Write the summary section (chunk and message indexes, Statistics).
    pub summary: bool,
}

impl Default for WriterOptions {
    fn default() -> Self {
        WriterOptions {
            compression: Some(Compression::Zstd),
            chunk_size: 4 << 20,
            summary: true,
        }
    }
}

/// Records trial messages on the contract's topics.
pub struct TrialWriter<W: Write + Seek> {
    inner: mcap::Writer<W>,
    channels: HashMap<String, u16>,
    sequence: u32,
    topics: TopicMap,
    events_json: bool,
}

type Result<T> = std::result::Result<T, mcap::McapError>;

impl<W: Write + Seek> TrialWriter<W> {
    /// Starts a log; `events_json` puts the events on a `json`-encoded channel instead of
    /// `std_msgs/msg/String`.
    pub fn new(w: W, topics: &TopicMap, options: WriterOptions, events_json: bool) -> Result<Self> {
        let mut o = WriteOptions::new()
            .compression(options.compression)
            .chunk_size(Some(options.chunk_size))
            .profile("ros2")
            .library(concat!("graspcaps ", env!("CARGO_PKG_VERSION")));
        if !options.summary {
            o = o
                .emit_summary_records(false)
                .emit_summary_offsets(false)
                .emit_statistics(false)
                .emit_message_indexes(false)
                .emit_chunk_indexes(false);
        }
        let inner = o.create(w)?;
        Ok(TrialWriter {
            inner,
            channels: HashMap::new(),
            sequence: 0,
            topics: topics.clone(),
            events_json,
        })
    }

    fn channel(
        &mut self,
        topic: &str,
        schema: &str,
        encoding: &str,
        text: &str,
        message_encoding: &str,
    ) -> Result<u16> {
        if let Some(id) = self.channels.get(topic) {
            return Ok(*id);
        }
        let schema_id = if schema.is_empty() {
            0
        } else {
            self.inner.add_schema(schema, encoding, text.as_bytes())?
        };
        let id = self
            .inner
            .add_channel(schema_id, topic, message_encoding, &BTreeMap::new())?;
        self.channels.insert(topic.to_string(), id);
        Ok(id)
    }

    /// Writes raw bytes on a topic (creating a CDR channel of `schema` on first use).
    pub fn write_raw(
        &mut self,
        topic: &str,
        schema: &str,
        definition: &str,
        t_ns: u64,
        data: &[u8],
    ) -> Result<()> {
        let id = self.channel(topic, schema, "ros2msg", definition, "cdr")?;
        self.write_on(id, t_ns, data)
    }

    fn write_on(&mut self, channel_id: u16, t_ns: u64, data: &[u8]) -> Result<()> {
        self.sequence += 1;
        let header = MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time: t_ns,
            publish_time: t_ns,
        };
        self.inner.write_to_known_channel(&header, data)
    }

    pub fn depth(&mut self, t_ns: u64, img: &ros::Image<'_>) -> Result<()> {
        let topic = self.topics.topics.depth.clone();
        self.write_raw(
            &topic,
            ros::schema::IMAGE,
            &ros::definitions::image(),
            t_ns,
            &ros::cdr::encode(img),
        )
    }

    /// The simulator's instance-id image of a depth frame (`docs/trial-log.md`, simulator only).
    pub fn instances(&mut self, t_ns: u64, img: &ros::Image<'_>) -> Result<()> {
        self.write_raw(
            INSTANCES_TOPIC,
            ros::schema::IMAGE,
            &ros::definitions::image(),
            t_ns,
            &ros::cdr::encode(img),
        )
    }

    pub fn camera_info(&mut self, t_ns: u64, ci: &ros::CameraInfo) -> Result<()> {
        let topic = self.topics.topics.camera_info.clone();
        self.write_raw(
            &topic,
            ros::schema::CAMERA_INFO,
            &ros::definitions::camera_info(),
            t_ns,
            &ros::cdr::encode(ci),
        )
    }

    pub fn joint_state(&mut self, t_ns: u64, js: &ros::JointState) -> Result<()> {
        let topic = self.topics.topics.joint_states.clone();
        self.write_raw(
            &topic,
            ros::schema::JOINT_STATE,
            &ros::definitions::joint_state(),
            t_ns,
            &ros::cdr::encode(js),
        )
    }

    pub fn tf(&mut self, t_ns: u64, msg: &ros::TfMessage, is_static: bool) -> Result<()> {
        let topics = &self.topics.topics;
        let topic = if is_static {
            topics.tf_static.clone()
        } else {
            topics.tf.clone()
        };
        self.write_raw(
            &topic,
            ros::schema::TF_MESSAGE,
            &ros::definitions::tf_message(),
            t_ns,
            &ros::cdr::encode(msg),
        )
    }

    pub fn event(&mut self, t_ns: u64, event: &Event) -> Result<()> {
        let topic = self.topics.topics.events.clone();
        let json = event.to_json();
        if self.events_json {
            let id = self.channel(&topic, "", "", "", "json")?;
            self.write_on(id, t_ns, json.as_bytes())
        } else {
            let data = ros::cdr::encode(&ros::StringMsg { data: json });
            self.write_raw(
                &topic,
                ros::schema::STRING,
                &ros::definitions::string(),
                t_ns,
                &data,
            )
        }
    }

    /// Writes a metadata record (e.g. operator labels exported into a copy of a log).
    pub fn metadata(&mut self, name: &str, entries: BTreeMap<String, String>) -> Result<()> {
        self.inner.write_metadata(&mcap::records::Metadata {
            name: name.to_string(),
            metadata: entries,
        })
    }

    /// Finishes the file (summary and footer).
    pub fn finish(mut self) -> Result<W> {
        self.inner.finish()?;
        Ok(self.inner.into_inner())
    }
}
