//! `bag record`: subscribe to ROS 2 topics over DDS and write a rosbag2 bag, like
//! `ros2 bag record`.
//!
//! - Topics and their types come from DDS discovery (every ROS publisher another participant
//!   announces); `-a` records all of them, including ones that appear later, otherwise only the
//!   named topics (waited for until they appear).
//! - Each topic is subscribed with QoS compatible with every publisher seen when it was first
//!   discovered (best effort if any of them is best effort, transient local only if all are),
//!   and their offered profiles are recorded as rosbag2's `offered_qos_profiles`;
//!   `--qos-profile-overrides-path` replaces the subscription's profile per topic.
//! - Payloads are recorded byte for byte (raw CDR, [`crate::rawdds`]); log time is when the
//!   sample was received, publish time the writer's source timestamp.
//! - Output: a rosbag2 directory (`metadata.yaml` + `<dir>_<n>.mcap` or `.db3`), a new file
//!   when the current one reaches `--max-bag-size` bytes of payload or spans
//!   `--max-bag-duration` seconds. `--compression-mode file` zstd-compresses each closed file
//!   (`.mcap.zstd`), `message` each payload.
//! - SIGINT / SIGTERM: every sample already received by DDS is taken and written, then the
//!   files are closed (MCAP summary, sqlite commit) and `metadata.yaml` written.
//!
//! The storage side ([`BagSink`]) is I/O on files only and is unit-tested without DDS.

// A driver, like the node runtime: it owns the wall and monotonic clocks.
#![allow(clippy::disallowed_methods)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use ste_rosbag::{BagWriter, Compression, QosProfile, SqliteWriter, TopicSpec, WriterOptions};

use crate::cli::{CompressionMode, RecordArgs, StorageArg};
use crate::rawdds;

/// One storage file being written.
enum FileWriter {
    Mcap(Box<BagWriter>),
    Sqlite(SqliteWriter),
}

/// One finished (or current) storage file, as `metadata.yaml` lists it.
#[derive(Debug, Clone)]
pub struct FileEntry {
    /// File name relative to the bag directory.
    pub path: String,
    /// First log time.
    pub start_ns: u64,
    /// Last log time.
    pub end_ns: u64,
    /// Messages in it.
    pub message_count: u64,
}

/// Storage settings of a [`BagSink`].
#[derive(Debug, Clone)]
pub struct SinkOptions {
    /// `mcap` or `sqlite3`.
    pub storage: StorageArg,
    /// Split when the current file holds this many payload bytes (0: never).
    pub max_bag_size: u64,
    /// Split when the current file spans this many ns of log time (0: never).
    pub max_bag_duration_ns: u64,
    /// Compression, if any (always zstd).
    pub compression: Option<CompressionMode>,
    /// `ros_distro` written into the metadata.
    pub ros_distro: String,
}

/// The storage side of the recorder: topics, files, splitting, compression, metadata.
pub struct BagSink {
    dir: PathBuf,
    name: String,
    opts: SinkOptions,
    topics: BTreeMap<String, (TopicSpec, u64)>,
    order: Vec<String>,
    files: Vec<FileEntry>,
    current: Option<FileWriter>,
    current_bytes: u64,
    count: u64,
    bytes: u64,
}

fn yq(s: &str) -> String {
    serde_json::to_string(s).unwrap_or_else(|_| "\"\"".into())
}

impl BagSink {
    /// Create the bag directory (it must not exist, or be empty).
    pub fn create(dir: &Path, opts: SinkOptions) -> anyhow::Result<BagSink> {
        if dir.exists()
            && std::fs::read_dir(dir)
                .with_context(|| format!("reading {}", dir.display()))?
                .next()
                .is_some()
        {
            bail!(
                "output directory {} exists and is not empty: choose another with -o",
                dir.display()
            );
        }
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let name = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "bag".into());
        Ok(BagSink {
            dir: dir.to_path_buf(),
            name,
            opts,
            topics: BTreeMap::new(),
            order: Vec::new(),
            files: Vec::new(),
            current: None,
            current_bytes: 0,
            count: 0,
            bytes: 0,
        })
    }

    /// Messages written.
    pub fn message_count(&self) -> u64 {
        self.count
    }
    /// Payload bytes written.
    pub fn bytes(&self) -> u64 {
        self.bytes
    }
    /// Storage files started so far.
    pub fn file_count(&self) -> usize {
        self.files.len()
    }

    /// Register a topic (written into every storage file from now on).
    pub fn add_topic(&mut self, spec: TopicSpec) -> anyhow::Result<()> {
        if self.topics.contains_key(&spec.name) {
            return Ok(());
        }
        if let Some(w) = &mut self.current {
            add_to(w, &spec)?;
        }
        self.order.push(spec.name.clone());
        self.topics.insert(spec.name.clone(), (spec, 0));
        Ok(())
    }

    fn ext(&self) -> &'static str {
        match self.opts.storage {
            StorageArg::Mcap => "mcap",
            StorageArg::Sqlite3 => "db3",
        }
    }

    fn open_next(&mut self, log_time_ns: u64) -> anyhow::Result<()> {
        let file = format!("{}_{}.{}", self.name, self.files.len(), self.ext());
        let path = self.dir.join(&file);
        let mut w = match self.opts.storage {
            StorageArg::Mcap => {
                let compression = if self.opts.compression.is_some() {
                    Compression::None
                } else {
                    Compression::Zstd
                };
                FileWriter::Mcap(Box::new(BagWriter::create(
                    &path,
                    WriterOptions {
                        compression,
                        ros_distro: self.opts.ros_distro.clone(),
                        ..WriterOptions::default()
                    },
                )?))
            }
            StorageArg::Sqlite3 => {
                FileWriter::Sqlite(SqliteWriter::create(&path, &self.opts.ros_distro)?)
            }
        };
        for t in &self.order {
            if let Some((spec, _)) = self.topics.get(t) {
                add_to(&mut w, spec)?;
            }
        }
        self.current = Some(w);
        self.current_bytes = 0;
        self.files.push(FileEntry {
            path: file,
            start_ns: log_time_ns,
            end_ns: log_time_ns,
            message_count: 0,
        });
        Ok(())
    }

    fn close_current(&mut self) -> anyhow::Result<()> {
        let Some(w) = self.current.take() else {
            return Ok(());
        };
        let Some(entry) = self.files.last().cloned() else {
            return Ok(());
        };
        let path = self.dir.join(&entry.path);
        match w {
            FileWriter::Mcap(w) => {
                w.finish()?;
            }
            FileWriter::Sqlite(w) => {
                let yaml = self.metadata_yaml("");
                w.finish(&yaml)?;
            }
        }
        if self.opts.compression == Some(CompressionMode::File) {
            let zpath = self.dir.join(format!("{}.zstd", entry.path));
            let src = std::fs::File::open(&path)
                .with_context(|| format!("reading {} to compress it", path.display()))?;
            let dst = std::fs::File::create(&zpath)
                .with_context(|| format!("creating {}", zpath.display()))?;
            zstd::stream::copy_encode(src, dst, 0)
                .with_context(|| format!("compressing {}", path.display()))?;
            std::fs::remove_file(&path)
                .with_context(|| format!("removing {} after compressing it", path.display()))?;
            if let Some(e) = self.files.last_mut() {
                e.path = format!("{}.zstd", entry.path);
            }
        }
        self.write_metadata()?;
        Ok(())
    }

    /// Write one serialized message, starting a new file first when the current one is full.
    pub fn write(
        &mut self,
        topic: &str,
        log_time_ns: u64,
        publish_time_ns: Option<u64>,
        data: &[u8],
    ) -> anyhow::Result<()> {
        if !self.topics.contains_key(topic) {
            bail!("topic {topic} was not added");
        }
        if let (Some(_), Some(f)) = (&self.current, self.files.last()) {
            let full = self.opts.max_bag_size > 0 && self.current_bytes >= self.opts.max_bag_size;
            let long = self.opts.max_bag_duration_ns > 0
                && log_time_ns.saturating_sub(f.start_ns) >= self.opts.max_bag_duration_ns;
            if f.message_count > 0 && (full || long) {
                self.close_current()?;
            }
        }
        if self.current.is_none() {
            self.open_next(log_time_ns)?;
        }
        let compressed;
        let payload = if self.opts.compression == Some(CompressionMode::Message) {
            compressed = zstd::bulk::compress(data, 0).context("compressing a message")?;
            &compressed[..]
        } else {
            data
        };
        match &mut self.current {
            Some(FileWriter::Mcap(w)) => {
                w.write_raw(topic, log_time_ns, publish_time_ns, payload)?
            }
            Some(FileWriter::Sqlite(w)) => w.write_raw(topic, log_time_ns, payload)?,
            None => bail!("no open storage file"),
        }
        self.current_bytes += payload.len() as u64;
        self.bytes += payload.len() as u64;
        self.count += 1;
        if let Some((_, n)) = self.topics.get_mut(topic) {
            *n += 1;
        }
        if let Some(f) = self.files.last_mut() {
            f.start_ns = f.start_ns.min(log_time_ns);
            f.end_ns = f.end_ns.max(log_time_ns);
            f.message_count += 1;
        }
        Ok(())
    }

    /// rosbag2 metadata (version 9), each line prefixed by `i`.
    pub fn metadata_yaml(&self, i: &str) -> String {
        let start = self
            .files
            .iter()
            .filter(|f| f.message_count > 0)
            .map(|f| f.start_ns)
            .min()
            .unwrap_or(0);
        let end = self
            .files
            .iter()
            .filter(|f| f.message_count > 0)
            .map(|f| f.end_ns)
            .max()
            .unwrap_or(0);
        let storage = match self.opts.storage {
            StorageArg::Mcap => "mcap",
            StorageArg::Sqlite3 => "sqlite3",
        };
        let mut y = String::new();
        y.push_str(&format!(
            "{i}version: 9\n{i}storage_identifier: {storage}\n"
        ));
        y.push_str(&format!(
            "{i}duration:\n{i}  nanoseconds: {}\n",
            end - start
        ));
        y.push_str(&format!(
            "{i}starting_time:\n{i}  nanoseconds_since_epoch: {start}\n"
        ));
        y.push_str(&format!("{i}message_count: {}\n", self.count));
        y.push_str(&format!("{i}topics_with_message_count:\n"));
        if self.topics.is_empty() {
            y.push_str(&format!("{i}  []\n"));
        }
        for (spec, n) in self.topics.values() {
            y.push_str(&format!("{i}  - topic_metadata:\n"));
            y.push_str(&format!("{i}      name: {}\n", yq(&spec.name)));
            y.push_str(&format!("{i}      type: {}\n", yq(&spec.type_name)));
            y.push_str(&format!("{i}      serialization_format: cdr\n"));
            if spec.qos.is_empty() {
                y.push_str(&format!("{i}      offered_qos_profiles: []\n"));
            } else {
                let q = ste_rosbag::info::qos_profiles_yaml(&spec.qos, &format!("{i}        "));
                y.push_str(&format!("{i}      offered_qos_profiles:\n{q}\n"));
            }
            y.push_str(&format!(
                "{i}      type_description_hash: {}\n",
                yq(&spec.type_hash)
            ));
            y.push_str(&format!("{i}    message_count: {n}\n"));
        }
        let (format, mode) = match self.opts.compression {
            None => ("", ""),
            Some(CompressionMode::File) => ("zstd", "FILE"),
            Some(CompressionMode::Message) => ("zstd", "MESSAGE"),
        };
        y.push_str(&format!(
            "{i}compression_format: {}\n{i}compression_mode: {}\n",
            yq(format),
            yq(mode)
        ));
        y.push_str(&format!("{i}relative_file_paths:\n"));
        if self.files.is_empty() {
            y.push_str(&format!("{i}  []\n"));
        }
        for f in &self.files {
            y.push_str(&format!("{i}  - {}\n", yq(&f.path)));
        }
        y.push_str(&format!("{i}files:\n"));
        if self.files.is_empty() {
            y.push_str(&format!("{i}  []\n"));
        }
        for f in &self.files {
            let (s, d) = if f.message_count == 0 {
                (0, 0)
            } else {
                (f.start_ns, f.end_ns - f.start_ns)
            };
            y.push_str(&format!("{i}  - path: {}\n", yq(&f.path)));
            y.push_str(&format!(
                "{i}    starting_time:\n{i}      nanoseconds_since_epoch: {s}\n"
            ));
            y.push_str(&format!("{i}    duration:\n{i}      nanoseconds: {d}\n"));
            y.push_str(&format!("{i}    message_count: {}\n", f.message_count));
        }
        y.push_str(&format!(
            "{i}custom_data: ~\n{i}ros_distro: {}\n",
            yq(&self.opts.ros_distro)
        ));
        y
    }

    fn write_metadata(&self) -> anyhow::Result<()> {
        let p = self.dir.join("metadata.yaml");
        let tmp = self.dir.join(".metadata.yaml.tmp");
        let text = format!("rosbag2_bagfile_information:\n{}", self.metadata_yaml("  "));
        std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
        std::fs::rename(&tmp, &p).with_context(|| format!("writing {}", p.display()))?;
        Ok(())
    }

    /// Close the current file and write `metadata.yaml`.
    pub fn finish(mut self) -> anyhow::Result<(PathBuf, Vec<FileEntry>, u64)> {
        self.close_current()?;
        self.write_metadata()?;
        Ok((self.dir, self.files, self.count))
    }
}

fn add_to(w: &mut FileWriter, spec: &TopicSpec) -> anyhow::Result<()> {
    match w {
        FileWriter::Mcap(w) => w.add_topic(spec)?,
        FileWriter::Sqlite(w) => w.add_topic(spec)?,
    }
    Ok(())
}

/// One entry of a rosbag2 QoS override file (`TOPIC: {history, depth, reliability, ...}`).
#[derive(Debug, Clone, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QosOverride {
    /// `keep_last` / `keep_all` / `system_default`.
    pub history: Option<String>,
    /// History depth.
    pub depth: Option<u64>,
    /// `reliable` / `best_effort` / `system_default`.
    pub reliability: Option<String>,
    /// `volatile` / `transient_local` / `system_default`.
    pub durability: Option<String>,
    /// Deadline `{sec, nsec}` (recorded, not enforced).
    pub deadline: Option<serde_yaml_ng::Value>,
    /// Lifespan `{sec, nsec}` (recorded, not enforced).
    pub lifespan: Option<serde_yaml_ng::Value>,
    /// Liveliness kind.
    pub liveliness: Option<String>,
    /// Liveliness lease duration.
    pub liveliness_lease_duration: Option<serde_yaml_ng::Value>,
    /// ROS namespace conventions.
    pub avoid_ros_namespace_conventions: Option<bool>,
}

impl QosOverride {
    /// Apply to a profile; an unknown enumeration value is an error naming it.
    pub fn apply(&self, topic: &str, q: &mut QosProfile) -> anyhow::Result<()> {
        fn pick(
            topic: &str,
            field: &str,
            v: &Option<String>,
            ok: &[&str],
            out: &mut String,
        ) -> anyhow::Result<()> {
            if let Some(v) = v {
                let v = v.to_ascii_lowercase();
                if !ok.contains(&v.as_str()) {
                    bail!("{topic}.{field}: `{v}` is not one of {}", ok.join(", "));
                }
                *out = v;
            }
            Ok(())
        }
        pick(
            topic,
            "history",
            &self.history,
            &["keep_last", "keep_all", "system_default"],
            &mut q.history,
        )?;
        pick(
            topic,
            "reliability",
            &self.reliability,
            &["reliable", "best_effort", "system_default"],
            &mut q.reliability,
        )?;
        pick(
            topic,
            "durability",
            &self.durability,
            &["volatile", "transient_local", "system_default"],
            &mut q.durability,
        )?;
        if q.reliability == "system_default" {
            q.reliability = "reliable".into();
        }
        if q.durability == "system_default" {
            q.durability = "volatile".into();
        }
        if let Some(d) = self.depth {
            q.depth = d;
            if q.history == "unknown" {
                q.history = "keep_last".into();
            }
        }
        if let Some(a) = self.avoid_ros_namespace_conventions {
            q.avoid_ros_namespace_conventions = a;
        }
        Ok(())
    }
}

/// Read a QoS override file: a map from topic name to [`QosOverride`].
pub fn load_qos_overrides(path: &Path) -> anyhow::Result<BTreeMap<String, QosOverride>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading QoS overrides {}", path.display()))?;
    let m: BTreeMap<String, QosOverride> = serde_yaml_ng::from_str(&text).with_context(|| {
        format!(
            "{}: expected `TOPIC: {{history, depth, reliability, durability, ...}}` entries",
            path.display()
        )
    })?;
    Ok(m.into_iter()
        .map(|(k, v)| (normalize_topic(&k), v))
        .collect())
}

/// `scan` → `/scan`.
pub fn normalize_topic(t: &str) -> String {
    if t.starts_with('/') {
        t.to_string()
    } else {
        format!("/{t}")
    }
}

/// rosbag2's default directory name: `rosbag2_YYYY_MM_DD-HH_MM_SS` (UTC here).
pub fn default_dir_name(now_ns: u64) -> String {
    let secs = now_ns / 1_000_000_000;
    let days = i64::try_from(secs / 86_400).unwrap_or(0);
    let rem = secs % 86_400;
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "rosbag2_{y:04}_{m:02}_{d:02}-{:02}_{:02}_{:02}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

struct Subscribed {
    topic: String,
    reader: rawdds::RawReader,
}

/// The `TopicSpec` of a discovered topic: its type's definition and hash from ste-msgs when
/// known (a warning otherwise: the bag then has an empty schema, as `ros2 bag` without the
/// package installed would fail to record it at all).
fn topic_spec(topic: &str, pubs: &[rawdds::DiscoveredPublisher]) -> TopicSpec {
    let type_name = pubs
        .first()
        .map(|p| p.type_name.clone())
        .unwrap_or_default();
    if pubs.iter().any(|p| p.type_name != type_name) {
        tracing::warn!(
            topic,
            "publishers disagree on the type; recording {type_name}"
        );
    }
    let schema = ste_msgs::schema(&type_name).unwrap_or_else(|| {
        tracing::warn!(
            topic,
            type_name,
            "type unknown to ste-msgs: recorded with an empty schema (payloads are still exact)"
        );
        String::new()
    });
    let type_hash = pubs
        .iter()
        .find_map(|p| p.type_hash.clone())
        .or_else(|| ste_msgs::type_hash(&type_name))
        .unwrap_or_default();
    TopicSpec {
        name: topic.to_string(),
        type_name,
        schema,
        type_hash,
        qos: pubs
            .iter()
            .filter(|p| p.type_name == pubs[0].type_name)
            .map(|p| p.qos.clone())
            .collect(),
    }
}

/// Install SIGINT/SIGTERM handlers that set the returned flag.
pub fn stop_flag() -> anyhow::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&stop))
            .with_context(|| format!("installing the handler of signal {sig}"))?;
    }
    Ok(stop)
}

/// Runs `bag record`.
pub fn run(a: &RecordArgs, out: &mut dyn std::io::Write) -> anyhow::Result<()> {
    if !a.all && a.topics.is_empty() {
        bail!("nothing to record: name TOPICs or pass -a (--all) for every topic");
    }
    let wanted: BTreeSet<String> = a.topics.iter().map(|t| normalize_topic(t)).collect();
    let overrides = match &a.qos_profile_overrides_path {
        Some(p) => load_qos_overrides(p)?,
        None => BTreeMap::new(),
    };
    let dir = a
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from(default_dir_name(rawdds::now_ns())));
    let mut sink = BagSink::create(
        &dir,
        SinkOptions {
            storage: a.storage,
            max_bag_size: a.max_bag_size,
            max_bag_duration_ns: (a.max_bag_duration.max(0.0) * 1e9) as u64,
            compression: a.compression_mode,
            ros_distro: a.ros_distro.clone(),
        },
    )?;
    let stop = stop_flag()?;
    let dp = rawdds::participant()?;
    let mut poll = rawdds::mio1::Poll::new().context("creating the reader poll")?;
    let mut subs: Vec<Subscribed> = Vec::new();
    let mut seen: BTreeSet<String> = BTreeSet::new();
    let mut events = rawdds::mio1::Events::with_capacity(64);
    let mut last_discovery = Instant::now() - Duration::from_secs(1);
    let mut last_progress = Instant::now();
    let tty = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let t0 = Instant::now();
    if !tty {
        tracing::info!(dir = %dir.display(), "recording");
    }
    // After SIGINT/SIGTERM, keep taking for a short grace period: samples that DDS is still
    // reassembling or delivering when the signal comes are part of what was received.
    let mut stop_at: Option<Instant> = None;
    let mut last_sample = Instant::now();
    loop {
        let stopping = stop.load(Ordering::Relaxed);
        if stopping && stop_at.is_none() {
            stop_at = Some(Instant::now());
        }
        if !stopping && last_discovery.elapsed() >= Duration::from_millis(100) {
            last_discovery = Instant::now();
            for (topic, pubs) in rawdds::by_topic(rawdds::discovered_publishers(&dp)) {
                if seen.contains(&topic) || !(a.all || wanted.contains(&topic)) {
                    continue;
                }
                seen.insert(topic.clone());
                let spec = topic_spec(&topic, &pubs);
                let mut sub_qos = spec.qos.clone();
                let mut depth = a.reader_depth;
                if let Some(o) = overrides.get(&topic) {
                    let mut q = sub_qos.first().cloned().unwrap_or_default();
                    o.apply(&topic, &mut q)?;
                    if q.depth > 0 {
                        depth = i32::try_from(q.depth).unwrap_or(i32::MAX);
                    }
                    sub_qos = vec![q];
                }
                let qos = rawdds::reader_qos(&sub_qos, depth);
                let mut reader = rawdds::create_reader(&dp, &topic, &spec.type_name, &qos)?;
                let token = rawdds::mio1::Token(subs.len());
                poll.registry()
                    .register(&mut reader, token, rawdds::mio1::Interest::READABLE)
                    .with_context(|| format!("registering the reader of {topic}"))?;
                tracing::info!(
                    topic,
                    type_name = spec.type_name,
                    reliable = qos.is_reliable(),
                    "subscribed"
                );
                if tty {
                    eprint!("\r\x1b[2K");
                }
                eprintln!(
                    "bag record: subscribed to {topic} ({}, {})",
                    spec.type_name,
                    if qos.is_reliable() {
                        "reliable"
                    } else {
                        "best effort"
                    }
                );
                sink.add_topic(spec)?;
                subs.push(Subscribed { topic, reader });
            }
        }
        // Take everything that has arrived, on every reader (cheap when empty).
        let mut took = 0u64;
        for s in &subs {
            s.reader.drain_read_notifications();
            loop {
                match s.reader.try_take_one() {
                    Ok(Some(dcc)) => {
                        let log = rawdds::timestamp_ns(dcc.receive_instant);
                        let publish = dcc
                            .write_options
                            .source_timestamp()
                            .map(rawdds::timestamp_ns);
                        sink.write(&s.topic, log, publish, &dcc.sample.0)?;
                        took += 1;
                    }
                    Ok(None) => break,
                    Err(e) => {
                        tracing::warn!(topic = s.topic, error = ?e, "dropped a sample that could not be read");
                    }
                }
            }
        }
        if took > 0 && stop_at.is_some() {
            // Still arriving: wait for a quiet 300 ms again (bounded below).
            last_sample = Instant::now();
        }
        if let Some(t) = stop_at
            && took == 0
            && (last_sample.max(t).elapsed() >= Duration::from_millis(300)
                || t.elapsed() >= Duration::from_secs(5))
        {
            break;
        }
        if tty && last_progress.elapsed() >= Duration::from_millis(250) {
            last_progress = Instant::now();
            eprint!(
                "\r\x1b[2Krecording {}: {} topics, {} messages, {:.1} MB, {} file(s), {:.0} s (Ctrl-C stops)",
                dir.display(),
                subs.len(),
                sink.message_count(),
                sink.bytes() as f64 / 1e6,
                sink.file_count(),
                t0.elapsed().as_secs_f64()
            );
        }
        if took == 0 {
            // Wake on data or after 20 ms (discovery and the stop flag are polled).
            let wait = if stopping { 10 } else { 20 };
            match poll.poll(&mut events, Some(Duration::from_millis(wait))) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e).context("waiting for samples"),
            }
        }
    }
    if tty {
        eprintln!();
    }
    let (dir, files, count) = sink.finish()?;
    writeln!(
        out,
        "recorded {count} messages on {} topics into {} ({} file(s))",
        subs.len(),
        dir.display(),
        files.len()
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(name: &str) -> TopicSpec {
        TopicSpec {
            name: name.into(),
            type_name: "std_msgs/msg/String".into(),
            schema: "string data\n".into(),
            type_hash: String::new(),
            qos: vec![QosProfile::best_effort()],
        }
    }

    fn cdr_string(s: &str) -> Vec<u8> {
        let mut d = vec![0, 1, 0, 0];
        d.extend(((s.len() + 1) as u32).to_le_bytes());
        d.extend(s.as_bytes());
        d.push(0);
        d
    }

    fn opts(storage: StorageArg) -> SinkOptions {
        SinkOptions {
            storage,
            max_bag_size: 0,
            max_bag_duration_ns: 0,
            compression: None,
            ros_distro: "jazzy".into(),
        }
    }

    fn all_payloads(dir: &Path) -> Vec<(u64, Vec<u8>)> {
        let bag = ste_rosbag::Bag::open(dir).unwrap();
        bag.messages(&ste_rosbag::Filter::all())
            .unwrap()
            .map(|m| {
                let m = m.unwrap();
                (m.log_time_ns, m.data)
            })
            .collect()
    }

    #[test]
    fn splits_by_duration_and_size_in_both_storages() {
        for storage in [StorageArg::Mcap, StorageArg::Sqlite3] {
            let tmp = tempfile::tempdir().unwrap();
            let dir = tmp.path().join("b");
            let mut o = opts(storage);
            o.max_bag_duration_ns = 1_000_000_000;
            let mut s = BagSink::create(&dir, o).unwrap();
            s.add_topic(spec("/chatter")).unwrap();
            let mut want = Vec::new();
            for i in 0..35u64 {
                let d = cdr_string(&format!("m{i}"));
                let t = 1_000_000_000_000 + i * 100_000_000;
                s.write("/chatter", t, None, &d).unwrap();
                want.push((t, d));
            }
            let (_, files, n) = s.finish().unwrap();
            assert_eq!(n, 35);
            assert_eq!(files.len(), 4, "{storage:?}: 3.5 s in 1 s files");
            assert_eq!(files.iter().map(|f| f.message_count).sum::<u64>(), 35);
            assert_eq!(all_payloads(&dir), want, "{storage:?}");
        }
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("b");
        let mut o = opts(StorageArg::Mcap);
        o.max_bag_size = 1000;
        let mut s = BagSink::create(&dir, o).unwrap();
        s.add_topic(spec("/c")).unwrap();
        for i in 0..100u64 {
            let mut d = vec![0u8; 100];
            d[1] = 1;
            s.write("/c", 10 + i, None, &d).unwrap();
        }
        let (_, files, _) = s.finish().unwrap();
        // 100 bytes each: a new file after every 10 messages.
        assert_eq!(files.len(), 10);
        assert_eq!(all_payloads(&dir).len(), 100);
    }

    #[test]
    fn compression_modes_read_back_exactly() {
        for mode in [CompressionMode::File, CompressionMode::Message] {
            let tmp = tempfile::tempdir().unwrap();
            let dir = tmp.path().join("z");
            let mut o = opts(StorageArg::Mcap);
            o.compression = Some(mode);
            let mut s = BagSink::create(&dir, o).unwrap();
            s.add_topic(spec("/chatter")).unwrap();
            let mut want = Vec::new();
            for i in 0..50u64 {
                let d = cdr_string(&"x".repeat(i as usize));
                s.write("/chatter", 5 + i, Some(4 + i), &d).unwrap();
                want.push((5 + i, d));
            }
            let (_, files, _) = s.finish().unwrap();
            if mode == CompressionMode::File {
                assert!(files[0].path.ends_with(".mcap.zstd"));
                assert!(!dir.join("z_0.mcap").exists());
            }
            assert_eq!(all_payloads(&dir), want, "{mode:?}");
        }
    }

    #[test]
    fn refuses_a_non_empty_directory_and_unknown_topics() {
        let tmp = tempfile::tempdir().unwrap();
        std::fs::write(tmp.path().join("x"), b"").unwrap();
        let e = BagSink::create(tmp.path(), opts(StorageArg::Mcap))
            .err()
            .unwrap();
        assert!(e.to_string().contains("not empty"), "{e}");
        let mut s = BagSink::create(&tmp.path().join("n"), opts(StorageArg::Mcap)).unwrap();
        assert!(s.write("/nope", 1, None, &[0, 1, 0, 0]).is_err());
    }

    #[test]
    fn qos_override_applies_and_names_bad_values() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("q.yaml");
        std::fs::write(
            &p,
            "scan:\n  reliability: best_effort\n  depth: 50\n/x:\n  durability: transient_local\n",
        )
        .unwrap();
        let m = load_qos_overrides(&p).unwrap();
        let mut q = QosProfile::default();
        m["/scan"].apply("/scan", &mut q).unwrap();
        assert_eq!(
            (q.reliability.as_str(), q.depth, q.history.as_str()),
            ("best_effort", 50, "keep_last")
        );
        std::fs::write(&p, "/scan:\n  reliability: sometimes\n").unwrap();
        let m = load_qos_overrides(&p).unwrap();
        let e = m["/scan"].apply("/scan", &mut q).unwrap_err().to_string();
        assert!(
            e.contains("/scan.reliability") && e.contains("sometimes"),
            "{e}"
        );
        std::fs::write(&p, "/scan:\n  reliabilty: reliable\n").unwrap();
        assert!(load_qos_overrides(&p).is_err());
    }

    #[test]
    fn default_name_is_rosbag2s() {
        assert_eq!(
            default_dir_name(1_765_976_400_000_000_000),
            "rosbag2_2025_12_17-13_00_00"
        );
        assert_eq!(default_dir_name(0), "rosbag2_1970_01_01-00_00_00");
    }
}
