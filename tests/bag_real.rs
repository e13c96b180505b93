//! Every real bag under `../shared/bags/real/` (except the MCAP conformance files) gives the same
//! per-topic counts and decoded values as the Python oracle (`rosbags`, else `mcap-ros2-support`,
//! else rosbags' CDR with the rosidl service-event layout), file by file.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value as Json;
use ste_rosbag::{Bag, Filter};

use crate::support;

/// Equality of our JSON (from `Value::to_json`) and the oracle's: exact numbers (floats compared
/// as f64, NaN as the string "NaN" on both sides), except that rosbags returns `byte` as int8,
/// so a negative oracle integer matches our unsigned byte with the same bits.
pub fn json_eq(ours: &Json, oracle: &Json) -> bool {
    match (ours, oracle) {
        (Json::Number(a), Json::Number(b)) => {
            if a == b {
                return true;
            }
            if let (Some(x), Some(y)) = (a.as_u64(), b.as_i64())
                && (128..=255).contains(&x)
                && (-128..0).contains(&y)
            {
                return (y as u8) as u64 == x;
            }
            match (a.as_f64(), b.as_f64()) {
                (Some(x), Some(y)) if a.is_f64() && b.is_f64() => x == y,
                _ => false,
            }
        }
        (Json::Array(a), Json::Array(b)) => {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| json_eq(x, y))
        }
        (Json::Object(a), Json::Object(b)) => {
            a.len() == b.len()
                && a.iter()
                    .all(|(k, v)| b.get(k).is_some_and(|w| json_eq(v, w)))
        }
        _ => ours == oracle,
    }
}

/// What the oracle produced for one bag.
pub struct OracleBag {
    pub oracle: Option<String>,
    pub error: Option<String>,
    pub counts: BTreeMap<String, u64>,
    /// topic -> [(log_time, msg)] in oracle order
    pub messages: BTreeMap<String, Vec<(u64, Json)>>,
}

/// Run `tests/oracles/bag_dump.py` once over `bags`.
pub fn run_oracle(python: &Path, bags: &[PathBuf]) -> Vec<OracleBag> {
    run_oracle_with(python, bags, None)
}

/// Run `tests/oracles/bag_dump.py` once over `bags`, with only the named oracle if given.
pub fn run_oracle_with(python: &Path, bags: &[PathBuf], only: Option<&str>) -> Vec<OracleBag> {
    let out = tempfile::tempdir().expect("tempdir");
    let mut cmd = Command::new(python);
    if let Some(o) = only {
        cmd.env("BAG_DUMP_ONLY", o);
    }
    let status = cmd
        .arg(support::oracle("bag_dump.py"))
        .arg(out.path())
        .args(bags)
        .status()
        .expect("run bag_dump.py");
    assert!(status.success(), "bag_dump.py failed: {status}");
    (0..bags.len())
        .map(|i| {
            let text = std::fs::read_to_string(out.path().join(format!("{i}.jsonl")))
                .expect("oracle output");
            let mut lines = text.lines();
            let head: Json =
                serde_json::from_str(lines.next().expect("head line")).expect("head json");
            let counts = head["counts"]
                .as_object()
                .map(|m| {
                    m.iter()
                        .map(|(k, v)| (k.clone(), v.as_u64().unwrap_or(0)))
                        .collect()
                })
                .unwrap_or_default();
            let mut messages: BTreeMap<String, Vec<(u64, Json)>> = BTreeMap::new();
            for l in lines {
                let v: Json = serde_json::from_str(l).expect("oracle message json");
                let topic = v[0].as_str().expect("topic").to_string();
                let t = v[1].as_u64().expect("time");
                messages.entry(topic).or_default().push((t, v[2].clone()));
            }
            OracleBag {
                oracle: head["oracle"].as_str().map(str::to_string),
                error: head["error"].as_str().map(str::to_string),
                counts,
                messages,
            }
        })
        .collect()
}

/// Compare our reading of `path` with the oracle's: counts per topic (topics with messages),
/// and every message's log time and decoded value, topic by topic in order (messages with the
/// same log time compared as a set). Returns the number of messages compared.
pub fn compare_bag(path: &Path, oracle: &OracleBag) -> usize {
    let bag = Bag::open(path).unwrap_or_else(|e| panic!("open {}: {e}", path.display()));
    let ours_counts: BTreeMap<String, u64> = bag
        .info()
        .topics
        .iter()
        .map(|t| (t.name.clone(), t.message_count))
        .collect();
    let nonzero = |m: &BTreeMap<String, u64>| -> BTreeMap<String, u64> {
        m.iter()
            .filter(|(_, n)| **n > 0)
            .map(|(k, v)| (k.clone(), *v))
            .collect()
    };
    assert_eq!(
        nonzero(&ours_counts),
        nonzero(&oracle.counts),
        "{}: per-topic counts",
        path.display()
    );
    let mut ours: BTreeMap<String, Vec<(u64, Json)>> = BTreeMap::new();
    let mut last = 0u64;
    for m in bag.messages(&Filter::all()).expect("messages") {
        let m = m.unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(
            m.log_time_ns >= last,
            "{}: not in log-time order",
            path.display()
        );
        last = m.log_time_ns;
        let v = bag.decode(&m).unwrap_or_else(|e| panic!("decode: {e}"));
        ours.entry(m.topic.to_string())
            .or_default()
            .push((m.log_time_ns, v.to_json()));
    }
    let mut compared = 0;
    for (topic, theirs) in &oracle.messages {
        let mine = ours.get(topic).map(Vec::as_slice).unwrap_or(&[]);
        assert_eq!(
            mine.len(),
            theirs.len(),
            "{}: {topic}: message count",
            path.display()
        );
        let (mut i, n) = (0, mine.len());
        while i < n {
            let t = theirs[i].0;
            let mut j = i;
            while j < n && theirs[j].0 == t {
                j += 1;
            }
            for k in i..j {
                assert_eq!(
                    mine[k].0,
                    theirs[k].0,
                    "{}: {topic}: log time of message {k}",
                    path.display()
                );
                let found = (i..j).any(|q| json_eq(&mine[q].1, &theirs[k].1));
                assert!(
                    found,
                    "{}: {topic}: message {k} at {t} differs\n ours:   {}\n oracle: {}",
                    path.display(),
                    mine[k].1,
                    theirs[k].1
                );
                compared += 1;
            }
            i = j;
        }
    }
    compared
}

/// The storage files under `real/` (not the conformance set); a `.mcap.zstd` is given by its
/// directory (rosbags reads file-compressed bags only through `metadata.yaml`).
fn real_bag_files(real: &Path) -> Vec<PathBuf> {
    fn walk(d: &Path, out: &mut Vec<PathBuf>) {
        let Ok(rd) = std::fs::read_dir(d) else { return };
        let mut entries: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
        entries.sort();
        for p in entries {
            let name = p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            if p.is_dir() {
                if name != "mcap_conformance" {
                    walk(&p, out);
                }
            } else if name.ends_with(".mcap") || name.ends_with(".db3") {
                out.push(p);
            } else if name.ends_with(".mcap.zstd") {
                out.push(d.to_path_buf());
            }
        }
    }
    let mut out = Vec::new();
    walk(real, &mut out);
    out
}

#[test]
fn bag_real_files_match_oracle() {
    let (Some(py), Some(shared)) = (support::python(), support::shared_dir()) else {
        return;
    };
    let real = shared.join("bags/real");
    let files = real_bag_files(&real);
    assert!(
        files.len() >= 20,
        "expected the real bag set, found {} files",
        files.len()
    );
    let oracle = run_oracle(&py, &files);
    let mut total = 0;
    for (f, o) in files.iter().zip(&oracle) {
        assert!(
            o.oracle.is_some(),
            "{}: no oracle could read it: {:?}",
            f.display(),
            o.error
        );
        let n = compare_bag(f, o);
        println!(
            "{}: {n} messages equal ({})",
            f.display(),
            o.oracle.as_deref().unwrap_or("")
        );
        total += n;
    }
    assert!(total > 10_000, "only {total} messages compared");
}

#[test]
fn bag_real_directories_match_their_files() {
    let Some(shared) = support::shared_dir() else {
        return;
    };
    let real = shared.join("bags/real");
    // Directories: with metadata.yaml (db3 and mcap) and without (a split bag of three files).
    let dirs = [
        "mumble/straight/db3",
        "mumble/straight/mcap",
        "rosbag2_test_resources/rosbag2_tests/resources/mcap/cdr_test",
        "rosbag2_test_resources/rosbag2_py/test/resources/mcap/reindex_test_bags/multiple_files",
    ];
    for d in dirs {
        let dir = real.join(d);
        let bag = Bag::open(&dir).unwrap_or_else(|e| panic!("{e}"));
        let mut from_files = Vec::new();
        for f in &bag.info().files {
            let b = Bag::open(f).unwrap_or_else(|e| panic!("{e}"));
            for m in b.messages(&Filter::all()).expect("messages") {
                let m = m.expect("message");
                from_files.push((m.topic.to_string(), m.log_time_ns, m.data));
            }
        }
        from_files.sort_by_key(|a| a.1);
        let mut ours = Vec::new();
        for m in bag.messages(&Filter::all()).expect("messages") {
            let m = m.expect("message");
            ours.push((m.topic.to_string(), m.log_time_ns, m.data));
        }
        assert_eq!(ours.len() as u64, bag.info().message_count, "{d}");
        assert_eq!(ours.len(), from_files.len(), "{d}");
        let key = |v: &Vec<(String, u64, Vec<u8>)>| {
            let mut k: Vec<_> = v
                .iter()
                .map(|(t, l, d)| (*l, t.clone(), d.clone()))
                .collect();
            k.sort();
            k
        };
        assert_eq!(key(&ours), key(&from_files), "{d}");
        println!(
            "{d}: {} files, {} messages",
            bag.info().files.len(),
            ours.len()
        );
    }
    let split = Bag::open(real.join(dirs[3])).expect("split bag");
    assert_eq!(split.info().files.len(), 3);
}

#[test]
fn bag_real_info_fields() {
    let Some(shared) = support::shared_dir() else {
        return;
    };
    let real = shared.join("bags/real");
    // db3 v5 without definitions: types from ste-msgs; QoS from metadata.yaml ("" there).
    let b = Bag::open(real.join("mumble/straight/db3")).expect("open");
    let i = b.info();
    assert_eq!(i.storage, ste_rosbag::StorageId::Sqlite3);
    assert_eq!(i.message_count, 737);
    assert_eq!(i.start_ns, 1_741_395_031_941_532_501);
    assert_eq!(i.duration_ns, 19_627_177_515);
    let scan = i.topic("/scan").expect("scan");
    assert_eq!(
        (scan.type_name.as_str(), scan.message_count),
        ("sensor_msgs/msg/LaserScan", 147)
    );
    assert!(!scan.definition.as_ref().expect("definition").from_bag);
    // MCAP from Rolling with QoS and hashes in channel metadata.
    let b = Bag::open(real.join("nav2_cm_moving_obstacle/mcap")).expect("open");
    let cm = b.info().topic("/local_costmap/costmap").expect("costmap");
    assert_eq!(cm.type_name, "nav2_msgs/msg/Costmap");
    assert_eq!(cm.offered_qos_profiles.len(), 1);
    assert_eq!(cm.offered_qos_profiles[0].reliability, "reliable");
    assert_eq!(
        cm.offered_qos_profiles[0].deadline,
        ste_rosbag::QosDuration::INFINITE
    );
    assert_eq!(
        cm.type_description_hash.as_deref(),
        Some("RIHS01_d51bf7aecafdbb3f8f98215de648abe6d53f8db69156d6e143125d2ad2bf0027")
    );
    assert_eq!(b.info().ros_distro.as_deref(), Some("rolling"));
    let schema = b.schema("/local_costmap/costmap").expect("schema");
    assert!(schema.get("nav2_msgs/msg/CostmapMetaData").is_some());
    // Old type name without /msg/ decodes with the definition in the bag.
    let b = Bag::open(
        real.join("rosbag2_test_resources/rosbag2_transport/test/resources/mcap/test_bag_for_seek"),
    )
    .expect("open");
    assert_eq!(b.info().topics[0].type_name, "test_msgs/BasicTypes");
    // Topic and time-range filters.
    let b = Bag::open(real.join("mumble/straight/mcap")).expect("open");
    for (storage, bag) in [
        ("mcap", &b),
        (
            "db3",
            &Bag::open(real.join("mumble/straight/db3")).expect("open"),
        ),
    ] {
        let all: Vec<_> = bag
            .messages(&Filter::topics(["/scan"]))
            .expect("msgs")
            .map(|m| m.expect("m"))
            .collect();
        assert_eq!(all.len(), 147, "{storage}");
        let (lo, hi) = (all[10].log_time_ns, all[20].log_time_ns);
        let some: Vec<_> = bag
            .messages(&Filter::topics(["/scan"]).time_range(Some(lo), Some(hi)))
            .expect("msgs")
            .map(|m| m.expect("m"))
            .collect();
        assert_eq!(some.len(), 10, "{storage}: [lo, hi) keeps messages 10..20");
        assert_eq!(some[0].log_time_ns, lo);
        assert!(some.iter().all(|m| &*m.topic == "/scan"));
        let typed: ste_msgs::sensor_msgs::LaserScan = bag.decode_typed(&some[0]).expect("typed");
        let dynamic = bag.decode(&some[0]).expect("dynamic");
        assert_eq!(typed.ranges.len(), 360);
        assert_eq!(
            dynamic
                .get("header")
                .and_then(|h| h.get("frame_id"))
                .and_then(|f| f.as_str()),
            Some(typed.header.frame_id.as_str())
        );
    }
    let e = b
        .messages(&Filter::topics(["/nope"]))
        .err()
        .expect("unknown topic is an error")
        .to_string();
    assert!(
        e.contains("/nope") && e.contains("mumble/straight/mcap"),
        "{e}"
    );
}

/// CRC-32 (IEEE 802.3, as Python's `zlib.crc32`) of `data`.
pub fn crc32(data: &[u8]) -> u32 {
    static TABLE: std::sync::OnceLock<[u32; 256]> = std::sync::OnceLock::new();
    let t = TABLE.get_or_init(|| {
        let mut t = [0u32; 256];
        for (i, e) in t.iter_mut().enumerate() {
            let mut c = i as u32;
            for _ in 0..8 {
                c = if c & 1 == 1 {
                    0xEDB8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
            *e = c;
        }
        t
    });
    !data.iter().fold(!0u32, |c, &b| {
        t[((c ^ u32::from(b)) & 0xff) as usize] ^ (c >> 8)
    })
}

/// One message as the raw-read checks compare it: topic, log time, publish time, sequence,
/// payload length and payload CRC-32.
pub type RawRow = (String, u64, u64, u32, usize, u32);

fn row(topic: &str, log: u64, publish: Option<u64>, seq: Option<u32>, data: &[u8]) -> RawRow {
    (
        topic.to_string(),
        log,
        publish.unwrap_or(0),
        seq.unwrap_or(0),
        data.len(),
        crc32(data),
    )
}

/// `Bag::for_each_raw` (borrowed payloads) compared with `Bag::messages` (owning) on `filter`:
/// the same messages in the same order, field by field (payload bytes, times, sequence, topic,
/// file index, record). Returns the rows.
pub fn borrowed_equals_owning(bag: &Bag, filter: &Filter) -> Vec<RawRow> {
    let owned: Vec<ste_rosbag::BagMessage> = bag
        .messages(filter)
        .expect("messages")
        .collect::<Result<_, _>>()
        .expect("owning read");
    let mut i = 0;
    let mut rows = Vec::new();
    bag.for_each_raw(filter, |m| {
        let o = owned.get(i).expect("borrowed path yields more messages");
        assert_eq!(m, o.as_raw(), "message {i}");
        assert_eq!(m.to_owned(), *o, "message {i}");
        rows.push(row(
            m.topic,
            m.log_time_ns,
            m.publish_time_ns,
            m.sequence,
            m.data,
        ));
        i += 1;
        std::ops::ControlFlow::Continue(())
    })
    .expect("borrowed read");
    assert_eq!(i, owned.len(), "borrowed path yields fewer messages");
    rows
}

/// What the Python `mcap` reader gives for `file` with `filter` (`tests/oracles/bag_raw_mcap.py`).
pub fn mcap_py_rows(py: &Path, file: &Path, filter: &Filter) -> Vec<RawRow> {
    let mut cmd = Command::new(py);
    cmd.arg(support::oracle("bag_raw_mcap.py")).arg(file);
    if !filter.topics.is_empty() {
        cmd.arg("--topics").arg(filter.topics.join(","));
    }
    if let Some(s) = filter.start_ns {
        cmd.arg("--start").arg(s.to_string());
    }
    if let Some(e) = filter.end_ns {
        cmd.arg("--end").arg(e.to_string());
    }
    let out = cmd.output().expect("bag_raw_mcap.py");
    assert!(
        out.status.success(),
        "bag_raw_mcap.py: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| {
            let v: Json = serde_json::from_str(l).expect("json");
            let n = |k: &str| v[k].as_u64().expect(k);
            (
                v["topic"].as_str().expect("topic").to_string(),
                n("log_time"),
                n("publish_time"),
                n("sequence") as u32,
                n("len") as usize,
                n("crc") as u32,
            )
        })
        .collect()
}

/// The filters the raw-read checks run: everything, one topic, the middle third of the time
/// range, and one topic in that range.
pub fn raw_filters(bag: &Bag) -> Vec<Filter> {
    let info = bag.info();
    let (s, d) = (info.start_ns, info.duration_ns);
    let mid = (Some(s + d / 3), Some(s + 2 * d / 3));
    let first = info
        .topics
        .first()
        .map(|t| t.name.clone())
        .unwrap_or_default();
    let last = info
        .topics
        .last()
        .map(|t| t.name.clone())
        .unwrap_or_default();
    vec![
        Filter::all(),
        Filter::topics([first]),
        Filter::all().time_range(mid.0, mid.1),
        Filter::topics([last]).time_range(mid.0, mid.1),
    ]
}

/// Borrowed iteration over every real Mumble MCAP file (uncompressed 1 MB chunks: payloads are
/// slices of the mapped file) equals the owning iterator and the Python `mcap` reader: same
/// topics, log and publish times, sequence numbers and payload bytes (CRC-32 and length), in
/// the same order, for several topic and time-range filters; a `Break` stops it.
#[test]
fn bag_real_borrowed_iteration_matches_owning_and_mcap() {
    let (Some(shared), Some(py)) = (support::shared_dir(), support::python()) else {
        return;
    };
    let mut files: Vec<PathBuf> = real_bag_files(&shared.join("bags/real"))
        .into_iter()
        .filter(|p| {
            p.to_string_lossy().contains("mumble") && p.extension().is_some_and(|e| e == "mcap")
        })
        .collect();
    files.sort();
    assert_eq!(files.len(), 5, "{files:?}");
    for f in &files {
        let bag = Bag::open(f).expect("open");
        for filter in raw_filters(&bag) {
            let ours = borrowed_equals_owning(&bag, &filter);
            let oracle = mcap_py_rows(&py, f, &filter);
            assert!(!ours.is_empty(), "{} {filter:?}", f.display());
            assert_eq!(ours, oracle, "{} {filter:?}", f.display());
        }
        let mut n = 0;
        bag.for_each_raw(&Filter::all(), |_| {
            n += 1;
            if n == 10 {
                std::ops::ControlFlow::Break(())
            } else {
                std::ops::ControlFlow::Continue(())
            }
        })
        .expect("read");
        assert_eq!(n, 10);
    }
    // Every other real bag (sqlite3, zstd-compressed files, directories of split files, MCAP
    // files from other writers): the borrowed path agrees with the owning one; plain MCAP files
    // agree with the Python reader too.
    for f in real_bag_files(&shared.join("bags/real")) {
        let Ok(bag) = Bag::open(&f) else { continue };
        let ours = borrowed_equals_owning(&bag, &Filter::all());
        if f.extension().is_some_and(|e| e == "mcap") && !files.contains(&f) {
            assert_eq!(
                ours,
                mcap_py_rows(&py, &f, &Filter::all()),
                "{}",
                f.display()
            );
        }
    }
}
