//! The MCAP conformance files (foxglove/mcap `tests/conformance/data`) read as their JSON says:
//! the messages (channel, sequence, log and publish time, bytes), the channels and schemas
//! (topic, message encoding, schema name), and the statistics' message count.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde_json::Value as Json;
use ste_rosbag::{Bag, Filter};

use crate::support;

fn field<'a>(rec: &'a Json, name: &str) -> &'a Json {
    rec["fields"]
        .as_array()
        .and_then(|f| f.iter().find(|kv| kv[0] == name))
        .map(|kv| &kv[1])
        .unwrap_or(&Json::Null)
}

fn num(v: &Json) -> u64 {
    v.as_str()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("not a number string: {v}"))
}

fn bytes(v: &Json) -> Vec<u8> {
    v.as_array()
        .expect("byte array")
        .iter()
        .map(|b| num(b) as u8)
        .collect()
}

#[test]
fn bag_conformance_files_read_as_their_json_expects() {
    let Some(shared) = support::shared_dir() else {
        return;
    };
    let root = shared.join("bags/real/mcap_conformance");
    let mut files: Vec<PathBuf> = Vec::new();
    for d in std::fs::read_dir(&root).expect("conformance dir").flatten() {
        for f in std::fs::read_dir(d.path()).expect("test dir").flatten() {
            if f.path().extension().is_some_and(|e| e == "mcap") {
                files.push(f.path());
            }
        }
    }
    files.sort();
    assert!(
        files.len() > 100,
        "found only {} conformance files",
        files.len()
    );
    let mut checked_messages = 0;
    for mcap in &files {
        let spec: Json = serde_json::from_str(
            &std::fs::read_to_string(mcap.with_extension("json")).expect("expected json"),
        )
        .expect("json");
        let records = spec["records"].as_array().expect("records");
        let mut schemas: BTreeMap<u64, String> = BTreeMap::new();
        let mut channels: BTreeMap<u64, (String, String, u64)> = BTreeMap::new();
        let mut expected = Vec::new();
        let mut stats_count = None;
        for r in records {
            match r["type"].as_str().unwrap_or("") {
                "Schema" => {
                    schemas.insert(
                        num(field(r, "id")),
                        field(r, "name").as_str().unwrap_or("").to_string(),
                    );
                }
                "Channel" => {
                    channels.insert(
                        num(field(r, "id")),
                        (
                            field(r, "topic").as_str().unwrap_or("").to_string(),
                            field(r, "message_encoding")
                                .as_str()
                                .unwrap_or("")
                                .to_string(),
                            num(field(r, "schema_id")),
                        ),
                    );
                }
                "Message" => expected.push((
                    num(field(r, "log_time")),
                    num(field(r, "channel_id")),
                    num(field(r, "sequence")),
                    num(field(r, "publish_time")),
                    bytes(field(r, "data")),
                )),
                "Statistics" => stats_count = Some(num(field(r, "message_count"))),
                _ => {}
            }
        }
        let bag = Bag::open(mcap).unwrap_or_else(|e| panic!("{}: {e}", mcap.display()));
        let info = bag.info();
        // channels and schemas
        for (topic, enc, sid) in channels.values() {
            let t = info
                .topic(topic)
                .unwrap_or_else(|| panic!("{}: topic {topic} missing", mcap.display()));
            assert_eq!(&t.serialization_format, enc, "{}", mcap.display());
            let want_type = schemas.get(sid).cloned().unwrap_or_default();
            assert_eq!(t.type_name, want_type, "{}: schema name", mcap.display());
        }
        assert_eq!(
            info.topics.len(),
            channels.len(),
            "{}: topic count",
            mcap.display()
        );
        assert_eq!(
            info.message_count,
            expected.len() as u64,
            "{}: message count",
            mcap.display()
        );
        if let Some(n) = stats_count {
            assert_eq!(info.message_count, n, "{}: statistics", mcap.display());
        }
        // messages, in log-time order
        let topic_of: BTreeMap<String, u64> = channels
            .iter()
            .map(|(id, (t, _, _))| (t.clone(), *id))
            .collect();
        let mut ours = Vec::new();
        for m in bag.messages(&Filter::all()).expect("messages") {
            let m = m.unwrap_or_else(|e| panic!("{}: {e}", mcap.display()));
            ours.push((
                m.log_time_ns,
                topic_of[&*m.topic],
                u64::from(m.sequence.expect("mcap has sequence")),
                m.publish_time_ns.expect("mcap has publish time"),
                m.data,
            ));
        }
        let mut expected_sorted = expected.clone();
        expected_sorted.sort_by_key(|e| e.0);
        assert_eq!(ours, expected_sorted, "{}: messages", mcap.display());
        checked_messages += ours.len();
        // time filter: only messages at or after the last log time
        if let Some(last) = expected_sorted.last().map(|e| e.0) {
            let n = bag
                .messages(&Filter::all().time_range(Some(last), None))
                .expect("messages")
                .filter_map(Result::ok)
                .count();
            assert_eq!(
                n,
                expected_sorted.iter().filter(|e| e.0 >= last).count(),
                "{}",
                mcap.display()
            );
        }
    }
    assert!(
        checked_messages > 100,
        "only {checked_messages} messages checked"
    );
    println!(
        "{} conformance files, {checked_messages} messages",
        files.len()
    );
}
