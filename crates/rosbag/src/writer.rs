//! [`BagWriter`]: rosbag2-compatible MCAP output.
//!
//! The file has profile `ros2`, one `ros2msg` schema per type, channels with message encoding
//! `cdr` and metadata `offered_qos_profiles` (rosbag2's YAML) and `topic_type_hash`, zstd
//! chunks, message and chunk indexes, statistics and summary offsets, and a `rosbag2` metadata
//! record whose `serialized_metadata` is the bag's rosbag2 metadata YAML. Output is
//! deterministic: the same calls give the same bytes (single-threaded compression at a fixed
//! level, no clock read, topics and records in call order).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use crate::error::{Error, Place, Result};
use crate::info::{QosProfile, qos_profiles_yaml};

/// MCAP chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compression {
    /// zstd (what rosbag2 writes by default for MCAP chunks).
    Zstd,
    /// lz4.
    Lz4,
    /// Uncompressed chunks.
    None,
}

/// Options of a [`BagWriter`].
#[derive(Debug, Clone)]
pub struct WriterOptions {
    /// Chunk compression (default zstd).
    pub compression: Compression,
    /// Target uncompressed chunk size in bytes (default 768 KiB, rosbag2's MCAP default).
    pub chunk_size: u64,
    /// `ros_distro` written into the rosbag2 metadata (default `jazzy`).
    pub ros_distro: String,
    /// The MCAP header's library string.
    pub library: String,
}

impl Default for WriterOptions {
    fn default() -> Self {
        WriterOptions {
            compression: Compression::Zstd,
            chunk_size: 768 * 1024,
            ros_distro: "jazzy".into(),
            library: concat!("ste-rosbag ", env!("CARGO_PKG_VERSION")).into(),
        }
    }
}

/// A topic to write.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicSpec {
    /// Topic name.
    pub name: String,
    /// Type name, `pkg/msg/Type`.
    pub type_name: String,
    /// The `ros2msg` schema text (rosbag2 layout with dependencies).
    pub schema: String,
    /// `RIHS01_...` type hash (empty if unknown).
    pub type_hash: String,
    /// Offered QoS profiles recorded for the topic.
    pub qos: Vec<QosProfile>,
}

impl TopicSpec {
    /// The spec of a ste-msgs type, with one default (reliable, volatile) QoS profile.
    pub fn of<T: ste_msgs::RosMessage>(name: &str) -> Self {
        TopicSpec {
            name: name.to_string(),
            type_name: T::ROS_TYPE.to_string(),
            schema: T::schema(),
            type_hash: T::type_hash(),
            qos: vec![QosProfile::default()],
        }
    }
    /// Replace the QoS profiles.
    pub fn with_qos(mut self, qos: Vec<QosProfile>) -> Self {
        self.qos = qos;
        self
    }
}

struct TopicState {
    spec: TopicSpec,
    channel: u16,
    count: u64,
    seq: u32,
}

/// What [`BagWriter::finish`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WriteSummary {
    /// The MCAP file.
    pub mcap_path: PathBuf,
    /// The `metadata.yaml`, when writing a directory.
    pub metadata_path: Option<PathBuf>,
    /// Messages written.
    pub message_count: u64,
    /// First and last log time (0, 0 when empty).
    pub start_ns: u64,
    /// Last log time.
    pub end_ns: u64,
}

/// Writes a rosbag2 MCAP bag.
pub struct BagWriter {
    path: PathBuf,
    dir: Option<PathBuf>,
    w: Option<mcap::Writer<BufWriter<File>>>,
    opts: WriterOptions,
    topics: Vec<TopicState>,
    by_name: BTreeMap<String, usize>,
    schemas: BTreeMap<String, u16>,
    start: u64,
    end: u64,
    count: u64,
}

fn yaml_str(s: &str) -> String {
    let plain = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '/' | '_' | '-' | '.'))
        && s.chars()
            .next()
            .is_some_and(|c| c.is_ascii_alphabetic() || c == '/' || c == '_')
        && !matches!(
            s,
            "true" | "false" | "null" | "yes" | "no" | "on" | "off" | "~"
        );
    if plain {
        s.to_string()
    } else {
        serde_json::to_string(s).unwrap_or_else(|_| "\"\"".into())
    }
}

impl BagWriter {
    /// Create a bag. A path ending in `.mcap` is written as that single file; any other path is
    /// a rosbag2 directory (created; must not exist or be empty) holding `<dir name>_0.mcap` and
    /// a `metadata.yaml` written by [`finish`](Self::finish).
    pub fn create(path: impl AsRef<Path>, opts: WriterOptions) -> Result<BagWriter> {
        let path = path.as_ref();
        let (file, dir) = if path.extension().is_some_and(|e| e == "mcap") {
            (path.to_path_buf(), None)
        } else {
            if path.exists()
                && std::fs::read_dir(path)
                    .map_err(|e| Error::Io {
                        place: Place::file(path),
                        source: e,
                    })?
                    .next()
                    .is_some()
            {
                return Err(Error::Write {
                    place: Place::file(path),
                    cause: "output directory exists and is not empty".into(),
                });
            }
            std::fs::create_dir_all(path).map_err(|e| Error::Io {
                place: Place::file(path),
                source: e,
            })?;
            let name = path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| "bag".into());
            (
                path.join(format!("{name}_0.mcap")),
                Some(path.to_path_buf()),
            )
        };
        let f = File::create(&file).map_err(|e| Error::Io {
            place: Place::file(&file),
            source: e,
        })?;
        let compression = match opts.compression {
            Compression::Zstd => Some(mcap::Compression::Zstd),
            Compression::Lz4 => Some(mcap::Compression::Lz4),
            Compression::None => None,
        };
        let w = mcap::WriteOptions::new()
            .profile("ros2")
            .library(opts.library.clone())
            .compression(compression)
            .compression_threads(0)
            .compression_level(0)
            .chunk_size(Some(opts.chunk_size))
            .create(BufWriter::new(f))
            .map_err(|e| Error::Write {
                place: Place::file(&file),
                cause: e.to_string(),
            })?;
        Ok(BagWriter {
            path: file,
            dir,
            w: Some(w),
            opts,
            topics: Vec::new(),
            by_name: BTreeMap::new(),
            schemas: BTreeMap::new(),
            start: u64::MAX,
            end: 0,
            count: 0,
        })
    }

    fn err(&self, cause: impl Into<String>) -> Error {
        Error::Write {
            place: Place::file(&self.path),
            cause: cause.into(),
        }
    }

    fn writer(&mut self) -> Result<&mut mcap::Writer<BufWriter<File>>> {
        let place = Place::file(&self.path);
        self.w.as_mut().ok_or(Error::Write {
            place,
            cause: "writer already finished".into(),
        })
    }

    /// Add a topic (idempotent for an identical spec; a different spec for the same name is an error).
    pub fn add_topic(&mut self, spec: &TopicSpec) -> Result<()> {
        if let Some(&i) = self.by_name.get(&spec.name) {
            if self.topics[i].spec != *spec {
                return Err(self.err(format!(
                    "topic {} already added as {} with other settings",
                    spec.name, self.topics[i].spec.type_name
                )));
            }
            return Ok(());
        }
        if spec.name.is_empty() || spec.type_name.is_empty() {
            return Err(self.err("topic and type names must not be empty"));
        }
        let type_name = crate::schema::normalize_type_name(&spec.type_name);
        let schema_id = match self.schemas.get(&type_name) {
            Some(&id) => id,
            None => {
                let data = spec.schema.clone();
                let path = self.path.clone();
                let id = self
                    .writer()?
                    .add_schema(&type_name, "ros2msg", data.as_bytes())
                    .map_err(|e| Error::Write {
                        place: Place::file(&path),
                        cause: e.to_string(),
                    })?;
                self.schemas.insert(type_name.clone(), id);
                id
            }
        };
        let mut meta = BTreeMap::new();
        meta.insert(
            "offered_qos_profiles".to_string(),
            qos_profiles_yaml(&spec.qos, ""),
        );
        meta.insert("topic_type_hash".to_string(), spec.type_hash.clone());
        let path = self.path.clone();
        let channel = self
            .writer()?
            .add_channel(schema_id, &spec.name, "cdr", &meta)
            .map_err(|e| Error::Write {
                place: Place::file(&path),
                cause: e.to_string(),
            })?;
        let mut spec = spec.clone();
        spec.type_name = type_name;
        self.by_name.insert(spec.name.clone(), self.topics.len());
        self.topics.push(TopicState {
            spec,
            channel,
            count: 0,
            seq: 0,
        });
        Ok(())
    }

    /// Write serialized (CDR) bytes on an added topic. `publish_time_ns` defaults to the log time.
    pub fn write_raw(
        &mut self,
        topic: &str,
        log_time_ns: u64,
        publish_time_ns: Option<u64>,
        data: &[u8],
    ) -> Result<()> {
        let Some(&i) = self.by_name.get(topic) else {
            return Err(self.err(format!("topic {topic} was not added")));
        };
        let t = &mut self.topics[i];
        t.seq = t.seq.wrapping_add(1);
        t.count += 1;
        let header = mcap::records::MessageHeader {
            channel_id: t.channel,
            sequence: t.seq,
            log_time: log_time_ns,
            publish_time: publish_time_ns.unwrap_or(log_time_ns),
        };
        self.start = self.start.min(log_time_ns);
        self.end = self.end.max(log_time_ns);
        self.count += 1;
        let path = self.path.clone();
        self.writer()?
            .write_to_known_channel(&header, data)
            .map_err(|e| Error::Write {
                place: Place::file(&path),
                cause: e.to_string(),
            })
    }

    /// Serialize and write a ste-msgs message; the topic is added with [`TopicSpec::of`] on first use.
    pub fn write<T: ste_msgs::RosMessage>(
        &mut self,
        topic: &str,
        log_time_ns: u64,
        msg: &T,
    ) -> Result<()> {
        if !self.by_name.contains_key(topic) {
            self.add_topic(&TopicSpec::of::<T>(topic))?;
        } else if let Some(&i) = self.by_name.get(topic)
            && self.topics[i].spec.type_name != T::ROS_TYPE
        {
            return Err(self.err(format!(
                "topic {topic} has type {}, not {}",
                self.topics[i].spec.type_name,
                T::ROS_TYPE
            )));
        }
        let data = ste_msgs::try_to_cdr(msg)
            .map_err(|e| self.err(format!("serializing {}: {e}", T::ROS_TYPE)))?;
        self.write_raw(topic, log_time_ns, None, &data)
    }

    fn metadata_yaml(&self, file_name: &str, indent: &str) -> String {
        let (start, dur) = if self.count == 0 {
            (0, 0)
        } else {
            (self.start, self.end - self.start)
        };
        let mut order: Vec<&TopicState> = self.topics.iter().collect();
        order.sort_by(|a, b| a.spec.name.cmp(&b.spec.name));
        let i = indent;
        let mut y = String::new();
        y.push_str(&format!("{i}version: 9\n{i}storage_identifier: mcap\n"));
        y.push_str(&format!("{i}duration:\n{i}  nanoseconds: {dur}\n"));
        y.push_str(&format!(
            "{i}starting_time:\n{i}  nanoseconds_since_epoch: {start}\n"
        ));
        y.push_str(&format!("{i}message_count: {}\n", self.count));
        y.push_str(&format!("{i}topics_with_message_count:\n"));
        if order.is_empty() {
            y.push_str(&format!("{i}  []\n"));
        }
        for t in order {
            y.push_str(&format!("{i}  - topic_metadata:\n"));
            y.push_str(&format!("{i}      name: {}\n", yaml_str(&t.spec.name)));
            y.push_str(&format!("{i}      type: {}\n", yaml_str(&t.spec.type_name)));
            y.push_str(&format!("{i}      serialization_format: cdr\n"));
            let q = qos_profiles_yaml(&t.spec.qos, &format!("{i}        "));
            if t.spec.qos.is_empty() {
                y.push_str(&format!("{i}      offered_qos_profiles: []\n"));
            } else {
                y.push_str(&format!("{i}      offered_qos_profiles:\n{q}\n"));
            }
            y.push_str(&format!(
                "{i}      type_description_hash: {}\n",
                yaml_str(&t.spec.type_hash)
            ));
            y.push_str(&format!("{i}    message_count: {}\n", t.count));
        }
        y.push_str(&format!(
            "{i}compression_format: \"\"\n{i}compression_mode: \"\"\n"
        ));
        y.push_str(&format!(
            "{i}relative_file_paths:\n{i}  - {}\n",
            yaml_str(file_name)
        ));
        y.push_str(&format!(
            "{i}files:\n{i}  - path: {}\n",
            yaml_str(file_name)
        ));
        y.push_str(&format!(
            "{i}    starting_time:\n{i}      nanoseconds_since_epoch: {start}\n"
        ));
        y.push_str(&format!("{i}    duration:\n{i}      nanoseconds: {dur}\n"));
        y.push_str(&format!("{i}    message_count: {}\n", self.count));
        y.push_str(&format!(
            "{i}custom_data: ~\n{i}ros_distro: {}",
            yaml_str(&self.opts.ros_distro)
        ));
        y
    }

    /// Write the `rosbag2` metadata record, the summary and indexes; write `metadata.yaml` for
    /// directory bags.
    pub fn finish(mut self) -> Result<WriteSummary> {
        let file_name = self
            .path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let serialized = self.metadata_yaml(&file_name, "");
        let path = self.path.clone();
        let werr = |e: mcap::McapError| Error::Write {
            place: Place::file(&path),
            cause: e.to_string(),
        };
        let mut w = self
            .w
            .take()
            .ok_or_else(|| self.err("writer already finished"))?;
        let mut md = BTreeMap::new();
        md.insert("serialized_metadata".to_string(), serialized);
        w.write_metadata(&mcap::records::Metadata {
            name: "rosbag2".into(),
            metadata: md,
        })
        .map_err(werr)?;
        w.finish().map_err(werr)?;
        let mut inner = w.into_inner();
        std::io::Write::flush(&mut inner).map_err(|e| Error::Io {
            place: Place::file(&path),
            source: e,
        })?;
        let metadata_path = match &self.dir {
            Some(d) => {
                let p = d.join("metadata.yaml");
                let text = format!(
                    "rosbag2_bagfile_information:\n{}\n",
                    self.metadata_yaml(&file_name, "  ")
                );
                std::fs::write(&p, text).map_err(|e| Error::Io {
                    place: Place::file(&p),
                    source: e,
                })?;
                Some(p)
            }
            None => None,
        };
        let (start, end) = if self.count == 0 {
            (0, 0)
        } else {
            (self.start, self.end)
        };
        Ok(WriteSummary {
            mcap_path: path,
            metadata_path,
            message_count: self.count,
            start_ns: start,
            end_ns: end,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(path: &Path) -> Vec<u8> {
        let mut w = BagWriter::create(path, WriterOptions::default()).unwrap();
        let spec = TopicSpec {
            name: "/chatter".into(),
            type_name: "std_msgs/msg/String".into(),
            schema: "string data\n".into(),
            type_hash: String::new(),
            qos: vec![QosProfile::default()],
        };
        w.add_topic(&spec).unwrap();
        for i in 0..100u64 {
            let s = format!("message {i}");
            let mut d = vec![0, 1, 0, 0];
            d.extend(((s.len() + 1) as u32).to_le_bytes());
            d.extend(s.as_bytes());
            d.push(0);
            w.write_raw("/chatter", 1000 + i, None, &d).unwrap();
        }
        w.finish().unwrap();
        std::fs::read(path).unwrap()
    }

    #[test]
    fn same_calls_same_bytes() {
        let dir = tempfile::tempdir().unwrap();
        // The file name is part of the rosbag2 metadata, so use the same name twice.
        std::fs::create_dir(dir.path().join("a")).unwrap();
        std::fs::create_dir(dir.path().join("b")).unwrap();
        let a = write(&dir.path().join("a/x.mcap"));
        let b = write(&dir.path().join("b/x.mcap"));
        let first = a.iter().zip(&b).position(|(x, y)| x != y);
        assert_eq!((a.len(), first), (b.len(), None));
    }
}
