//! [`Bag`]: one entry point for `.mcap`, `.mcap.zstd`, `.db3` files and rosbag2 directories.

use std::collections::BTreeMap;
use std::io::Read;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

use crate::error::{Error, Place, RecordRef, Result};
use crate::info::{BagInfo, Definition, StorageId, TopicInfo, parse_qos_profiles};
use crate::mcap_read::{MAGIC, McapFile, Source};
use crate::schema::Schema;
use crate::sqlite_read::{SqliteFile, row_ref};
use crate::value::MessageValue;

const SQLITE_MAGIC: &[u8; 16] = b"SQLite format 3\0";

/// One message read from a bag: topic, times, and the raw serialized (CDR) bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct BagMessage {
    /// Topic name.
    pub topic: Arc<str>,
    /// Index of the topic in [`BagInfo::topics`].
    pub topic_index: usize,
    /// Log (receive) time in ns since the epoch.
    pub log_time_ns: u64,
    /// Publish time in ns, when the storage records one (MCAP; `None` for sqlite3).
    pub publish_time_ns: Option<u64>,
    /// MCAP sequence number (`None` for sqlite3).
    pub sequence: Option<u32>,
    /// The serialized message (CDR with its encapsulation header for ROS 2 bags).
    pub data: Vec<u8>,
    /// Index of the storage file in [`BagInfo::files`].
    pub file_index: usize,
    /// The record or row the message came from (for error messages).
    pub record: RecordRef,
}

/// One message borrowed from a bag by [`Bag::for_each_raw`]: topic, times and the raw
/// serialized bytes, pointing into the memory-mapped file (uncompressed MCAP chunks) or a
/// decompression buffer. Valid only during the visitor call; [`RawMessage::to_owned`] copies it.
#[derive(Debug, Clone, PartialEq)]
pub struct RawMessage<'a> {
    /// Topic name.
    pub topic: &'a str,
    /// Index of the topic in [`BagInfo::topics`].
    pub topic_index: usize,
    /// Log (receive) time in ns since the epoch.
    pub log_time_ns: u64,
    /// Publish time in ns, when the storage records one (MCAP; `None` for sqlite3).
    pub publish_time_ns: Option<u64>,
    /// MCAP sequence number (`None` for sqlite3).
    pub sequence: Option<u32>,
    /// The serialized message (CDR with its encapsulation header for ROS 2 bags).
    pub data: &'a [u8],
    /// Index of the storage file in [`BagInfo::files`].
    pub file_index: usize,
    /// The record or row the message came from (for error messages).
    pub record: RecordRef,
}

impl RawMessage<'_> {
    /// An owning copy.
    pub fn to_owned(&self) -> BagMessage {
        BagMessage {
            topic: Arc::from(self.topic),
            topic_index: self.topic_index,
            log_time_ns: self.log_time_ns,
            publish_time_ns: self.publish_time_ns,
            sequence: self.sequence,
            data: self.data.to_vec(),
            file_index: self.file_index,
            record: self.record.clone(),
        }
    }
}

impl BagMessage {
    /// A borrowed view (what [`Bag::for_each_raw`] hands out).
    pub fn as_raw(&self) -> RawMessage<'_> {
        RawMessage {
            topic: &self.topic,
            topic_index: self.topic_index,
            log_time_ns: self.log_time_ns,
            publish_time_ns: self.publish_time_ns,
            sequence: self.sequence,
            data: &self.data,
            file_index: self.file_index,
            record: self.record.clone(),
        }
    }
}

/// Which messages to read: topics (all when empty) and a log-time range `[start_ns, end_ns)`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Filter {
    /// Topic names to keep; empty keeps every topic.
    pub topics: Vec<String>,
    /// Keep messages with `log_time_ns >= start_ns`.
    pub start_ns: Option<u64>,
    /// Keep messages with `log_time_ns < end_ns`.
    pub end_ns: Option<u64>,
}

impl Filter {
    /// Every message.
    pub fn all() -> Self {
        Filter::default()
    }
    /// Only these topics.
    pub fn topics<I: IntoIterator<Item = S>, S: Into<String>>(topics: I) -> Self {
        Filter {
            topics: topics.into_iter().map(Into::into).collect(),
            ..Default::default()
        }
    }
    /// Restrict to `[start_ns, end_ns)`.
    pub fn time_range(mut self, start_ns: Option<u64>, end_ns: Option<u64>) -> Self {
        self.start_ns = start_ns;
        self.end_ns = end_ns;
        self
    }
}

#[allow(clippy::large_enum_variant)] // one per storage file, built once
enum Storage {
    Mcap(McapFile),
    Sqlite(SqliteFile),
}

/// Per storage file: topic index by channel id (MCAP) or topic id (sqlite).
struct FileMap {
    storage: Storage,
    topic_of: BTreeMap<i64, usize>,
}

/// An open bag.
pub struct Bag {
    info: BagInfo,
    files: Vec<FileMap>,
    topic_names: Vec<Arc<str>>,
    schemas: Vec<OnceLock<Arc<Schema>>>,
    /// rosbag2 per-message compression (`compression_mode: MESSAGE`).
    message_zstd: bool,
}

impl std::fmt::Debug for Bag {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bag")
            .field("info", &self.info)
            .finish_non_exhaustive()
    }
}

fn io(path: &Path, e: std::io::Error) -> Error {
    Error::Io {
        place: Place::file(path),
        source: e,
    }
}

fn not_a_bag(path: &Path, cause: impl Into<String>) -> Error {
    Error::NotABag {
        place: Place::file(path),
        cause: cause.into(),
    }
}

/// The trailing number of a file stem (`bag_12.db3` -> 12) for ordering split bags.
fn split_index(p: &Path) -> (u64, String) {
    let name = p
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let stem = name.split('.').next().unwrap_or("");
    let digits: String = stem
        .chars()
        .rev()
        .take_while(char::is_ascii_digit)
        .collect();
    let n = digits
        .chars()
        .rev()
        .collect::<String>()
        .parse()
        .unwrap_or(0);
    (n, name)
}

fn is_storage_name(n: &str) -> bool {
    n.ends_with(".mcap") || n.ends_with(".db3") || n.ends_with(".mcap.zstd")
}

/// The rosbag2 metadata of a directory (`metadata.yaml`), loosely parsed.
struct DirMetadata {
    files: Vec<String>,
    storage: Option<String>,
    compression: Option<(String, String)>,
    ros_distro: Option<String>,
    /// topic -> (qos value, type hash)
    topics: BTreeMap<String, (serde_yaml_ng::Value, Option<String>)>,
}

fn parse_metadata(text: &str, place: &Place) -> Result<DirMetadata> {
    let err = |c: String| Error::Metadata {
        place: place.clone(),
        cause: c,
    };
    let doc: serde_yaml_ng::Value = crate::yaml::from_str(text).map_err(|e| err(e.to_string()))?;
    let info = doc.get("rosbag2_bagfile_information").unwrap_or(&doc);
    if !info.is_mapping() {
        return Err(err("not a mapping".into()));
    }
    let s = |k: &str| {
        info.get(k)
            .and_then(serde_yaml_ng::Value::as_str)
            .map(str::to_string)
    };
    let files = match info.get("relative_file_paths") {
        None | Some(serde_yaml_ng::Value::Null) => Vec::new(),
        Some(v) => v
            .as_sequence()
            .ok_or_else(|| err("relative_file_paths is not a list".into()))?
            .iter()
            .map(|f| {
                f.as_str()
                    .map(str::to_string)
                    .ok_or_else(|| err("a relative file path is not a string".into()))
            })
            .collect::<Result<_>>()?,
    };
    let mut topics = BTreeMap::new();
    if let Some(list) = info
        .get("topics_with_message_count")
        .and_then(serde_yaml_ng::Value::as_sequence)
    {
        for t in list {
            let Some(tm) = t.get("topic_metadata") else {
                continue;
            };
            let Some(name) = tm.get("name").and_then(serde_yaml_ng::Value::as_str) else {
                continue;
            };
            let qos = tm
                .get("offered_qos_profiles")
                .cloned()
                .unwrap_or(serde_yaml_ng::Value::Null);
            let hash = tm
                .get("type_description_hash")
                .and_then(serde_yaml_ng::Value::as_str)
                .filter(|h| !h.is_empty())
                .map(str::to_string);
            topics.insert(name.to_string(), (qos, hash));
        }
    }
    let compression = match (s("compression_format"), s("compression_mode")) {
        (Some(f), Some(m)) if !f.is_empty() => Some((f, m)),
        _ => None,
    };
    Ok(DirMetadata {
        files,
        storage: s("storage_identifier"),
        compression,
        ros_distro: s("ros_distro"),
        topics,
    })
}

fn read_zstd_file(path: &Path) -> Result<Vec<u8>> {
    let f = std::fs::File::open(path).map_err(|e| io(path, e))?;
    let mut out = Vec::new();
    zstd::stream::read::Decoder::new(f)
        .and_then(|mut d| d.read_to_end(&mut out))
        .map_err(|e| Error::Mcap {
            place: Place::file(path),
            cause: format!("zstd file compression: {e}"),
        })?;
    Ok(out)
}

fn sniff(path: &Path) -> Result<Option<StorageId>> {
    let mut f = std::fs::File::open(path).map_err(|e| io(path, e))?;
    let mut head = [0u8; 16];
    let mut n = 0;
    while n < 16 {
        match f.read(&mut head[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) => return Err(io(path, e)),
        }
    }
    if n >= 8 && &head[..8] == MAGIC {
        return Ok(Some(StorageId::Mcap));
    }
    if n == 16 && &head == SQLITE_MAGIC {
        return Ok(Some(StorageId::Sqlite3));
    }
    Ok(None)
}

fn open_storage(path: &Path) -> Result<Storage> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    if name.ends_with(".zstd") {
        let bytes = read_zstd_file(path)?;
        if bytes.starts_with(SQLITE_MAGIC) {
            return Err(not_a_bag(
                path,
                "zstd file-compressed sqlite3 files are not supported",
            ));
        }
        return Ok(Storage::Mcap(McapFile::open(
            path,
            Source::Memory(bytes.into()),
        )?));
    }
    match sniff(path)? {
        Some(StorageId::Mcap) => Ok(Storage::Mcap(McapFile::open(path, Source::map(path)?)?)),
        Some(StorageId::Sqlite3) => Ok(Storage::Sqlite(SqliteFile::open(path)?)),
        None if name.ends_with(".mcap") => {
            // Let the MCAP reader produce its precise error (empty, wrong magic).
            Ok(Storage::Mcap(McapFile::open(path, Source::map(path)?)?))
        }
        None if name.ends_with(".db3") => Ok(Storage::Sqlite(SqliteFile::open(path)?)),
        None => Err(not_a_bag(
            path,
            "neither MCAP nor sqlite3 (unknown magic bytes)",
        )),
    }
}

/// The definition ste-msgs knows for a type (rosbag2 schema layout with dependencies).
pub fn known_definition(type_name: &str) -> Option<String> {
    ste_msgs::schema(type_name)
}

impl Bag {
    /// Open a bag: a `.mcap` / `.mcap.zstd` / `.db3` file, or a rosbag2 directory (with a
    /// `metadata.yaml` naming its files, or without one: every storage file in it, ordered by
    /// the split index in the name).
    pub fn open(path: impl AsRef<Path>) -> Result<Bag> {
        let path = path.as_ref();
        let meta = std::fs::metadata(path).map_err(|e| io(path, e))?;
        let mut dir_meta = None;
        let files: Vec<PathBuf> = if meta.is_dir() {
            let yaml = path.join("metadata.yaml");
            let listed = if yaml.is_file() {
                let text = std::fs::read_to_string(&yaml).map_err(|e| io(&yaml, e))?;
                let m = parse_metadata(&text, &Place::file(&yaml))?;
                let files: Vec<PathBuf> = m.files.iter().map(|f| path.join(f)).collect();
                dir_meta = Some(m);
                files
                    .into_iter()
                    .filter(|f| f.is_file())
                    .collect::<Vec<_>>()
            } else {
                Vec::new()
            };
            if listed.is_empty() {
                let mut found: Vec<PathBuf> = std::fs::read_dir(path)
                    .map_err(|e| io(path, e))?
                    .filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| {
                        p.is_file()
                            && p.file_name()
                                .is_some_and(|n| is_storage_name(&n.to_string_lossy()))
                    })
                    .collect();
                found.sort_by_key(|p| split_index(p));
                found
            } else {
                listed
            }
        } else {
            // A single file; pick up a metadata.yaml beside it for QoS/hashes if it names the file.
            let yaml = path.parent().map(|d| d.join("metadata.yaml"));
            if let Some(y) = yaml.filter(|y| y.is_file())
                && let Ok(text) = std::fs::read_to_string(&y)
                && let Ok(m) = parse_metadata(&text, &Place::file(&y))
                && path
                    .file_name()
                    .is_some_and(|n| m.files.iter().any(|f| Path::new(f).file_name() == Some(n)))
            {
                dir_meta = Some(m);
            }
            vec![path.to_path_buf()]
        };
        if files.is_empty() {
            return Err(not_a_bag(
                path,
                "directory holds no .mcap, .mcap.zstd or .db3 file",
            ));
        }
        let storages: Vec<Storage> = files
            .iter()
            .map(|f| open_storage(f))
            .collect::<Result<_>>()?;
        let kind = match &storages[0] {
            Storage::Mcap(_) => StorageId::Mcap,
            Storage::Sqlite(_) => StorageId::Sqlite3,
        };
        if storages
            .iter()
            .any(|s| matches!(s, Storage::Mcap(_)) != (kind == StorageId::Mcap))
        {
            return Err(not_a_bag(path, "directory mixes MCAP and sqlite3 files"));
        }
        Self::assemble(path, files, storages, kind, dir_meta)
    }

    /// Open an MCAP file held in memory (`name` is used in error messages).
    pub fn from_mcap_bytes(name: impl AsRef<Path>, bytes: Vec<u8>) -> Result<Bag> {
        let path = name.as_ref().to_path_buf();
        let f = McapFile::open(&path, Source::Memory(bytes.into()))?;
        Self::assemble(
            &path,
            vec![path.clone()],
            vec![Storage::Mcap(f)],
            StorageId::Mcap,
            None,
        )
    }

    fn assemble(
        path: &Path,
        files: Vec<PathBuf>,
        storages: Vec<Storage>,
        kind: StorageId,
        dir_meta: Option<DirMetadata>,
    ) -> Result<Bag> {
        let mut topics: Vec<TopicInfo> = Vec::new();
        let mut by_name: BTreeMap<String, usize> = BTreeMap::new();
        let mut maps = Vec::new();
        let mut start = u64::MAX;
        let mut end = 0u64;
        let mut total = 0u64;
        let mut ros_distro = dir_meta.as_ref().and_then(|m| m.ros_distro.clone());
        let mut compression = dir_meta.as_ref().and_then(|m| m.compression.clone());
        let mut add_topic = |t: TopicInfo, topics: &mut Vec<TopicInfo>| -> usize {
            if let Some(&i) = by_name.get(&t.name) {
                let e = &mut topics[i];
                e.message_count = e.message_count.saturating_add(t.message_count);
                if e.definition.is_none() {
                    e.definition = t.definition;
                }
                if e.offered_qos_yaml.is_empty() {
                    e.offered_qos_yaml = t.offered_qos_yaml;
                    e.offered_qos_profiles = t.offered_qos_profiles;
                }
                if e.type_description_hash.is_none() {
                    e.type_description_hash = t.type_description_hash;
                }
                i
            } else {
                by_name.insert(t.name.clone(), topics.len());
                topics.push(t);
                topics.len() - 1
            }
        };
        for (file, storage) in files.iter().zip(storages) {
            let mut topic_of = BTreeMap::new();
            match &storage {
                Storage::Mcap(m) => {
                    if let Some((_, md)) = m.metadata.iter().rev().find(|(n, _)| n == "rosbag2")
                        && let Some(sm) = md.get("serialized_metadata")
                        && let Ok(parsed) = parse_metadata(sm, &Place::file(file))
                    {
                        if ros_distro.is_none() {
                            ros_distro = parsed.ros_distro;
                        }
                        if compression.is_none() {
                            compression = parsed.compression.filter(|(_, m)| m == "MESSAGE");
                        }
                    }
                    for (id, ch) in &m.channels {
                        let count = m.counts.get(id).copied().unwrap_or(0);
                        let qos_yaml = ch
                            .metadata
                            .get("offered_qos_profiles")
                            .cloned()
                            .unwrap_or_default();
                        let qos =
                            parse_qos_profiles(&serde_yaml_ng::Value::String(qos_yaml.clone()))
                                .map_err(|c| Error::Mcap {
                                    place: Place {
                                        file: Some(file.clone()),
                                        record: Some(RecordRef::Topic(ch.topic.clone())),
                                    },
                                    cause: format!("channel {id} offered_qos_profiles: {c}"),
                                })?;
                        let definition =
                            ch.schema
                                .as_ref()
                                .filter(|s| !s.data.is_empty())
                                .map(|s| Definition {
                                    encoding: s.encoding.clone(),
                                    text: String::from_utf8_lossy(&s.data).into_owned(),
                                    from_bag: true,
                                });
                        let t = TopicInfo {
                            name: ch.topic.clone(),
                            type_name: ch
                                .schema
                                .as_ref()
                                .map(|s| s.name.clone())
                                .unwrap_or_default(),
                            serialization_format: ch.message_encoding.clone(),
                            message_count: count,
                            offered_qos_profiles: qos,
                            offered_qos_yaml: qos_yaml,
                            type_description_hash: ch.metadata.get("topic_type_hash").cloned(),
                            definition,
                        };
                        topic_of.insert(i64::from(*id), add_topic(t, &mut topics));
                    }
                    if let (Some(s), Some(e)) = (m.start, m.end) {
                        start = start.min(s);
                        end = end.max(e);
                    }
                    total = m.counts.values().fold(total, |a, &b| a.saturating_add(b));
                }
                Storage::Sqlite(s) => {
                    if ros_distro.is_none() {
                        ros_distro.clone_from(&s.ros_distro);
                    }
                    if ros_distro.is_none()
                        && let Some(y) = &s.metadata_yaml
                        && let Ok(m) = parse_metadata(y, &Place::sqlite(file, "metadata", None))
                    {
                        ros_distro = m.ros_distro;
                    }
                    for (id, t) in &s.topics {
                        let (count, lo, hi) = s.stats.get(id).copied().unwrap_or((0, u64::MAX, 0));
                        if count > 0 {
                            start = start.min(lo);
                            end = end.max(hi);
                        }
                        total = total.saturating_add(count);
                        let qos = parse_qos_profiles(&serde_yaml_ng::Value::String(
                            t.offered_qos_profiles.clone(),
                        ))
                        .map_err(|c| Error::Sqlite {
                            place: Place::sqlite(file, "topics", Some(*id)),
                            cause: format!("offered_qos_profiles: {c}"),
                        })?;
                        let definition =
                            s.definitions
                                .get(&t.type_name)
                                .map(|(enc, text)| Definition {
                                    encoding: enc.clone(),
                                    text: text.clone(),
                                    from_bag: true,
                                });
                        let ti = TopicInfo {
                            name: t.name.clone(),
                            type_name: t.type_name.clone(),
                            serialization_format: t.serialization_format.clone(),
                            message_count: count,
                            offered_qos_profiles: qos,
                            offered_qos_yaml: t.offered_qos_profiles.clone(),
                            type_description_hash: t.type_description_hash.clone(),
                            definition,
                        };
                        topic_of.insert(*id, add_topic(ti, &mut topics));
                    }
                }
            }
            maps.push(FileMap { storage, topic_of });
        }
        // metadata.yaml fills QoS and hashes the storage lacks.
        if let Some(m) = &dir_meta {
            for t in &mut topics {
                if let Some((qos, hash)) = m.topics.get(&t.name) {
                    if t.offered_qos_profiles.is_empty()
                        && let Ok(q) = parse_qos_profiles(qos)
                        && !q.is_empty()
                    {
                        t.offered_qos_yaml = match qos {
                            serde_yaml_ng::Value::String(s) => s.clone(),
                            other => serde_yaml_ng::to_string(other).unwrap_or_default(),
                        };
                        t.offered_qos_profiles = q;
                    }
                    if t.type_description_hash.is_none() {
                        t.type_description_hash.clone_from(hash);
                    }
                }
            }
            if m.storage.as_deref().is_some_and(|s| s != kind.as_str()) {
                tracing::warn!(
                    "{}: metadata.yaml says storage {:?}, files are {kind}",
                    path.display(),
                    m.storage
                );
            }
        }
        // Known definitions for topics without one.
        for t in &mut topics {
            if t.definition.is_none()
                && let Some(text) = known_definition(&t.type_name)
            {
                t.definition = Some(Definition {
                    encoding: "ros2msg".into(),
                    text,
                    from_bag: false,
                });
            }
        }
        // Sort topics by name, remapping indices.
        let mut order: Vec<usize> = (0..topics.len()).collect();
        order.sort_by(|&a, &b| topics[a].name.cmp(&topics[b].name));
        let mut new_index = vec![0; topics.len()];
        for (new, &old) in order.iter().enumerate() {
            new_index[old] = new;
        }
        let mut slots: Vec<Option<TopicInfo>> = topics.into_iter().map(Some).collect();
        let topics: Vec<TopicInfo> = order.iter().filter_map(|&i| slots[i].take()).collect();
        for m in &mut maps {
            for v in m.topic_of.values_mut() {
                *v = new_index[*v];
            }
        }
        if total == 0 {
            start = 0;
            end = 0;
        }
        let message_zstd = compression
            .as_ref()
            .is_some_and(|(f, m)| f == "zstd" && m == "MESSAGE");
        let info = BagInfo {
            path: path.to_path_buf(),
            storage: kind,
            files,
            start_ns: start,
            end_ns: end,
            duration_ns: end.saturating_sub(start),
            message_count: total,
            topics,
            ros_distro,
            compression,
        };
        let topic_names = info
            .topics
            .iter()
            .map(|t| Arc::<str>::from(t.name.as_str()))
            .collect();
        let schemas = info.topics.iter().map(|_| OnceLock::new()).collect();
        Ok(Bag {
            info,
            files: maps,
            topic_names,
            schemas,
            message_zstd,
        })
    }

    /// What the bag holds.
    pub fn info(&self) -> &BagInfo {
        &self.info
    }

    fn topic_index(&self, name: &str) -> Result<usize> {
        self.info
            .topics
            .iter()
            .position(|t| t.name == name)
            .ok_or_else(|| Error::UnknownTopic {
                place: Place::file(&self.info.path),
                topic: name.to_string(),
            })
    }

    /// The parsed schema of a topic's type (from the bag, else from ste-msgs), cached.
    pub fn schema(&self, topic: &str) -> Result<Arc<Schema>> {
        let i = self.topic_index(topic)?;
        self.schema_at(i)
    }

    fn schema_at(&self, i: usize) -> Result<Arc<Schema>> {
        if let Some(s) = self.schemas[i].get() {
            return Ok(s.clone());
        }
        let t = &self.info.topics[i];
        let place = Place {
            file: Some(self.info.path.clone()),
            record: Some(RecordRef::Topic(t.name.clone())),
        };
        let Some(def) = &t.definition else {
            return Err(Error::UnknownType {
                place,
                type_name: t.type_name.clone(),
            });
        };
        if def.encoding != "ros2msg" && def.encoding != "msg" {
            return Err(Error::Schema {
                place,
                type_name: t.type_name.clone(),
                line: 0,
                cause: format!(
                    "schema encoding `{}` is not supported (only ros2msg)",
                    def.encoding
                ),
            });
        }
        let schema = Schema::parse_with(&t.type_name, &def.text, &|n| known_definition(n))
            .map(Arc::new)
            .map_err(|e| e.at(&place))?;
        Ok(self.schemas[i].get_or_init(|| schema).clone())
    }

    /// Decode a message with the schema-driven decoder.
    pub fn decode(&self, msg: &BagMessage) -> Result<MessageValue> {
        self.decode_raw(&msg.as_raw())
    }

    /// Decode a borrowed message with the schema-driven decoder.
    pub fn decode_raw(&self, msg: &RawMessage<'_>) -> Result<MessageValue> {
        let schema = self.schema_at(msg.topic_index)?;
        schema.decode(msg.data).map_err(|e| {
            e.at(&Place {
                file: self.info.files.get(msg.file_index).cloned(),
                record: Some(msg.record.clone()),
            })
        })
    }

    /// Decode a message into a ste-msgs type. The topic's type must be `T` (also when stored
    /// under its old name without `/msg/`).
    pub fn decode_typed<T: ste_msgs::RosMessage>(&self, msg: &BagMessage) -> Result<T> {
        self.decode_typed_raw(&msg.as_raw())
    }

    /// [`Bag::decode_typed`] for a borrowed message.
    pub fn decode_typed_raw<T: ste_msgs::RosMessage>(&self, msg: &RawMessage<'_>) -> Result<T> {
        let place = || Place {
            file: self.info.files.get(msg.file_index).cloned(),
            record: Some(msg.record.clone()),
        };
        let t = &self.info.topics[msg.topic_index];
        if t.type_name != T::ROS_TYPE {
            let want = crate::schema::normalize_type_name(T::ROS_TYPE);
            if crate::schema::normalize_type_name(&t.type_name) != want {
                return Err(Error::Cdr {
                    place: place(),
                    type_name: want,
                    offset: 0,
                    field: "<root>".into(),
                    cause: format!("topic {} has type {}", t.name, t.type_name),
                });
            }
        }
        decode_typed::<T>(msg.data).map_err(|e| e.at(&place()))
    }

    /// The place (file + record/row) of a message.
    pub fn place_of(&self, msg: &BagMessage) -> Place {
        Place {
            file: self.info.files.get(msg.file_index).cloned(),
            record: Some(msg.record.clone()),
        }
    }

    fn wanted(&self, filter: &Filter) -> Result<Vec<usize>> {
        if filter.topics.is_empty() {
            Ok((0..self.info.topics.len()).collect())
        } else {
            filter.topics.iter().map(|t| self.topic_index(t)).collect()
        }
    }

    /// Visit the messages passing `filter` with borrowed payloads, in the order of
    /// [`Bag::messages`] (log time; ties: file order, then storage order), until `visit`
    /// returns [`ControlFlow::Break`]. The first read error ends the walk and is returned.
    ///
    /// The zero-copy path: MCAP files with a usable summary are walked chunk by chunk; an
    /// uncompressed chunk's payloads are slices of the memory-mapped file, a compressed chunk
    /// is decompressed once into a buffer reused for the next chunks; no allocation per
    /// message. Chunk CRCs are checked when the chunk header has one. sqlite3 files are
    /// queried on the calling thread, each `data` blob borrowed from sqlite's row. Bags this
    /// path cannot serve in order without copying (MCAP without summary, split bags whose files
    /// overlap in time, per-message compression) go through [`Bag::messages`] and hand out
    /// views of its owned messages.
    ///
    /// ```no_run
    /// use std::ops::ControlFlow;
    /// use ste_rosbag::{Bag, Filter};
    /// let bag = Bag::open("bags/office_run")?;
    /// let mut bytes = 0;
    /// bag.for_each_raw(&Filter::topics(["/scan"]), |m| {
    ///     bytes += m.data.len();
    ///     ControlFlow::Continue(())
    /// })?;
    /// # Ok::<(), ste_rosbag::Error>(())
    /// ```
    pub fn for_each_raw<F>(&self, filter: &Filter, mut visit: F) -> Result<()>
    where
        F: FnMut(RawMessage<'_>) -> ControlFlow<()>,
    {
        let wanted = self.wanted(filter)?;
        // (file index, ids, start, end) of every file holding selected topics
        let mut plan: Vec<(usize, Vec<i64>, u64, u64)> = Vec::new();
        let mut fast = !self.message_zstd;
        for (fi, fm) in self.files.iter().enumerate() {
            let ids: Vec<i64> = fm
                .topic_of
                .iter()
                .filter(|(_, t)| wanted.contains(t))
                .map(|(id, _)| *id)
                .collect();
            if ids.is_empty() {
                continue;
            }
            let (lo, hi) = match &fm.storage {
                Storage::Mcap(m) => {
                    fast &= m.indexed();
                    (m.start.unwrap_or(0), m.end.unwrap_or(0))
                }
                Storage::Sqlite(s) => ids
                    .iter()
                    .filter_map(|id| s.stats.get(id))
                    .filter(|st| st.0 > 0)
                    .fold((u64::MAX, 0), |(lo, hi), st| (lo.min(st.1), hi.max(st.2))),
            };
            plan.push((fi, ids, lo, hi));
        }
        // Files must follow each other in time (ties resolved by file order, as the merge does).
        plan.sort_by_key(|p| (p.2, p.0));
        fast &= plan
            .windows(2)
            .all(|w| w[0].3 < w[1].2 || (w[0].3 == w[1].2 && w[0].0 < w[1].0));
        if !fast {
            for m in self.messages(filter)? {
                if visit(m?.as_raw()).is_break() {
                    break;
                }
            }
            return Ok(());
        }
        for (fi, ids, _, _) in &plan {
            let fm = &self.files[*fi];
            let topics: Vec<(i64, usize)> = ids
                .iter()
                .map(|c| (*c, fm.topic_of.get(c).copied().unwrap_or(0)))
                .collect();
            let topic = |id: i64| topics.iter().find(|(c, _)| *c == id).map_or(0, |t| t.1);
            let flow = match &fm.storage {
                Storage::Mcap(m) => {
                    let chans: Vec<u16> =
                        ids.iter().filter_map(|&i| u16::try_from(i).ok()).collect();
                    let mut f = |r: crate::mcap_read::RawRec<'_>| {
                        let ti = topic(i64::from(r.channel_id));
                        visit(RawMessage {
                            topic: &self.topic_names[ti],
                            topic_index: ti,
                            log_time_ns: r.log_time,
                            publish_time_ns: Some(r.publish_time),
                            sequence: Some(r.sequence),
                            data: r.data,
                            file_index: *fi,
                            record: r.record,
                        })
                    };
                    match m.for_each_indexed(&chans, filter.start_ns, filter.end_ns, &mut f) {
                        Some(r) => r?,
                        None => {
                            return Err(Error::NotABag {
                                place: Place::file(&m.path),
                                cause: "summary vanished".into(),
                            });
                        }
                    }
                }
                Storage::Sqlite(s) => {
                    let mut f = |r: crate::sqlite_read::SqlRef<'_>| {
                        let ti = topic(r.topic_id);
                        visit(RawMessage {
                            topic: &self.topic_names[ti],
                            topic_index: ti,
                            log_time_ns: r.timestamp,
                            publish_time_ns: None,
                            sequence: None,
                            data: r.data,
                            file_index: *fi,
                            record: row_ref(r.row),
                        })
                    };
                    s.for_each(ids, filter.start_ns, filter.end_ns, &mut f)?
                }
            };
            if flow.is_break() {
                return Ok(());
            }
        }
        Ok(())
    }

    /// Messages passing `filter`, in log-time order (ties: file order, then storage order).
    pub fn messages(&self, filter: &Filter) -> Result<Messages<'_>> {
        let wanted = self.wanted(filter)?;
        let mut sources = Vec::new();
        for (fi, fm) in self.files.iter().enumerate() {
            let ids: Vec<i64> = fm
                .topic_of
                .iter()
                .filter(|(_, t)| wanted.contains(t))
                .map(|(id, _)| *id)
                .collect();
            if ids.is_empty() {
                continue;
            }
            let topic_of = fm.topic_of.clone();
            let it: Box<dyn Iterator<Item = Result<BagMessage>> + Send + '_> = match &fm.storage {
                Storage::Mcap(m) => {
                    let chans: Vec<u16> =
                        ids.iter().filter_map(|&i| u16::try_from(i).ok()).collect();
                    let names = self.topic_names.clone();
                    Box::new(
                        m.messages(&chans, filter.start_ns, filter.end_ns)?
                            .map(move |r| {
                                r.map(|m| {
                                    let ti = topic_of
                                        .get(&i64::from(m.channel_id))
                                        .copied()
                                        .unwrap_or(0);
                                    BagMessage {
                                        topic: names[ti].clone(),
                                        topic_index: ti,
                                        log_time_ns: m.log_time,
                                        publish_time_ns: Some(m.publish_time),
                                        sequence: Some(m.sequence),
                                        data: m.data,
                                        file_index: fi,
                                        record: m.record,
                                    }
                                })
                            }),
                    )
                }
                Storage::Sqlite(s) => {
                    let names = self.topic_names.clone();
                    Box::new(
                        s.messages(&ids, filter.start_ns, filter.end_ns)?
                            .map(move |r| {
                                r.map(|m| {
                                    let ti = topic_of.get(&m.topic_id).copied().unwrap_or(0);
                                    BagMessage {
                                        topic: names[ti].clone(),
                                        topic_index: ti,
                                        log_time_ns: m.timestamp,
                                        publish_time_ns: None,
                                        sequence: None,
                                        data: m.data,
                                        file_index: fi,
                                        record: row_ref(m.row),
                                    }
                                })
                            }),
                    )
                }
            };
            sources.push(it);
        }
        let heads = sources.iter().map(|_| None).collect();
        Ok(Messages {
            bag: self,
            sources,
            heads,
            primed: false,
            failed: false,
            pending: None,
        })
    }
}

/// Decode CDR bytes into a ste-msgs type, with this crate's error type.
pub fn decode_typed<T: ste_msgs::RosMessage>(data: &[u8]) -> Result<T> {
    ste_msgs::from_cdr::<T>(data).map_err(|e| Error::Cdr {
        place: Place::default(),
        type_name: T::ROS_TYPE.to_string(),
        offset: 0,
        field: "<root>".into(),
        cause: e.to_string(),
    })
}

type Source2<'a> = Box<dyn Iterator<Item = Result<BagMessage>> + Send + 'a>;

/// Iterator over a bag's messages in log-time order (a merge of the storage files).
pub struct Messages<'a> {
    bag: &'a Bag,
    sources: Vec<Source2<'a>>,
    heads: Vec<Option<BagMessage>>,
    primed: bool,
    failed: bool,
    /// A read error met while refilling a head: returned after the message taken before it.
    pending: Option<Error>,
}

impl Iterator for Messages<'_> {
    type Item = Result<BagMessage>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        if let Some(e) = self.pending.take() {
            self.failed = true;
            return Some(Err(e));
        }
        if !self.primed {
            self.primed = true;
            for i in 0..self.sources.len() {
                match self.sources[i].next() {
                    Some(Ok(m)) => self.heads[i] = Some(m),
                    Some(Err(e)) => {
                        self.failed = true;
                        return Some(Err(e));
                    }
                    None => {}
                }
            }
        }
        let (i, _) = self
            .heads
            .iter()
            .enumerate()
            .filter_map(|(i, h)| h.as_ref().map(|m| (i, m.log_time_ns)))
            .min_by_key(|&(i, t)| (t, i))?;
        let mut out = self.heads[i].take()?;
        match self.sources[i].next() {
            Some(Ok(m)) => self.heads[i] = Some(m),
            // hand out the message already read; the error comes next
            Some(Err(e)) => self.pending = Some(e),
            None => {}
        }
        if self.bag.message_zstd {
            match zstd::stream::decode_all(&out.data[..]) {
                Ok(d) => out.data = d,
                Err(e) => {
                    return Some(Err(Error::Cdr {
                        place: self.bag.place_of(&out),
                        type_name: self.bag.info.topics[out.topic_index].type_name.clone(),
                        offset: 0,
                        field: "<root>".into(),
                        cause: format!("zstd message compression: {e}"),
                    }));
                }
            }
        }
        Some(Ok(out))
    }
}
