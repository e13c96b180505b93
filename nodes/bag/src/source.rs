//! The one place the bag tool calls ste-rosbag: opening bags, selecting messages, writing MCAP.
//!
//! Entry points: [`open`], [`Selection`] (the CLI's inclusive time range mapped onto the reader's
//! half-open [`Filter`]), and [`McapSink`] (the rosbag2 MCAP writer behind `convert`/`filter`
//! and the office bag generator).

use std::path::Path;

use anyhow::Result;
pub use ste_rosbag::{Bag, BagMessage, Filter};
use ste_rosbag::{BagWriter, TopicInfo, TopicSpec, WriteSummary, WriterOptions};

/// Opens a bag (`.mcap`, `.mcap.zstd`, `.db3` or a rosbag2 directory). The error names the file
/// and the cause.
pub fn open(path: &Path) -> Result<Bag> {
    Ok(Bag::open(path)?)
}

/// Which messages a command reads: topics (`None`: all) and an inclusive log-time range.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Selection {
    /// Topic names to keep; `None` keeps every topic.
    pub topics: Option<Vec<String>>,
    /// Keep messages with log time >= this, ns since the epoch.
    pub start_ns: Option<u64>,
    /// Keep messages with log time <= this, ns since the epoch.
    pub end_ns: Option<u64>,
}

impl Selection {
    /// The reader's filter (its end is exclusive: `end_ns + 1`).
    pub fn to_filter(&self) -> Filter {
        Filter {
            topics: self.topics.clone().unwrap_or_default(),
            start_ns: self.start_ns,
            end_ns: self.end_ns.map(|e| e.saturating_add(1)),
        }
    }
}

/// One message to write: topic, times, and the serialized bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct RawMessage {
    /// Topic name.
    pub topic: String,
    /// Log time, ns since the epoch.
    pub log_time: u64,
    /// Publish time, ns since the epoch.
    pub publish_time: u64,
    /// The serialized message, copied as is.
    pub data: Vec<u8>,
}

impl From<BagMessage> for RawMessage {
    fn from(m: BagMessage) -> Self {
        RawMessage {
            topic: m.topic.to_string(),
            log_time: m.log_time_ns,
            publish_time: m.publish_time_ns.unwrap_or(m.log_time_ns),
            data: m.data,
        }
    }
}

/// The writer's description of a topic of an existing bag: its definition from the bag or else
/// ste-msgs (an empty schema, with a warning, when neither has one), its type hash and QoS.
pub fn topic_spec(topic: &TopicInfo) -> TopicSpec {
    let schema = match &topic.definition {
        Some(d) if d.encoding == "ros2msg" || d.encoding == "msg" => d.text.clone(),
        _ => {
            tracing::warn!(topic = %topic.name, type_name = %topic.type_name, "no ros2msg definition known: writing an empty schema");
            String::new()
        }
    };
    let type_hash = topic
        .type_description_hash
        .clone()
        .or_else(|| ste_msgs::type_hash(&topic.type_name))
        .unwrap_or_default();
    TopicSpec {
        name: topic.name.clone(),
        type_name: topic.type_name.clone(),
        schema,
        type_hash,
        qos: topic.offered_qos_profiles.clone(),
    }
}

/// A rosbag2 MCAP file being written (ste-rosbag's [`BagWriter`]: zstd chunks, indexes, summary,
/// the `rosbag2` metadata record). A path not ending in `.mcap` becomes a rosbag2 directory.
pub struct McapSink {
    writer: BagWriter,
}

impl McapSink {
    /// Creates the bag at `path`, recording `ros_distro` (default: the writer's) in its metadata.
    pub fn create(path: &Path, ros_distro: Option<&str>) -> Result<Self> {
        let mut opts = WriterOptions::default();
        if let Some(d) = ros_distro {
            opts.ros_distro = d.to_string();
        }
        Ok(McapSink {
            writer: BagWriter::create(path, opts)?,
        })
    }

    /// Declares a topic.
    pub fn add_topic(&mut self, spec: &TopicSpec) -> Result<()> {
        Ok(self.writer.add_topic(spec)?)
    }

    /// Writes one message on a declared topic, payload and times as given.
    pub fn write(&mut self, msg: &RawMessage) -> Result<()> {
        Ok(self
            .writer
            .write_raw(&msg.topic, msg.log_time, Some(msg.publish_time), &msg.data)?)
    }

    /// Writes the summary, indexes and footer (and `metadata.yaml` for a directory).
    pub fn finish(self) -> Result<WriteSummary> {
        Ok(self.writer.finish()?)
    }
}
