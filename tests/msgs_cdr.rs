//! ste-msgs against the `rosbags` oracle (`tests/oracles/msgs_cdr_oracle.py`, Humble type store):
//! CDR values both ways, trailing padding, schema layout and RIHS01 type hashes, for every type.
//!
//! Each test starts ONE oracle process and batches all its requests through it (JSONL).

use std::io::{BufRead, BufReader, Write};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

use ste_msgs::json_text::to_json_text;
use ste_msgs::random::random_message;
use ste_msgs::{RosMessage, from_cdr, to_cdr};

use crate::support;

/// Random instances per type and direction.
const CASES: u64 = 48;

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn unhex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).expect("oracle sends hex"))
        .collect()
}

/// One running oracle process; requests go in batches, each batch answered line by line.
struct Oracle {
    child: Child,
    stdin: Option<ChildStdin>,
    stdout: BufReader<ChildStdout>,
}

impl Oracle {
    /// Starts the oracle, or `None` (after printing SKIP) when the venv is absent.
    fn start() -> Option<Self> {
        let python = support::python()?;
        let mut child = Command::new(python)
            .arg(support::oracle("msgs_cdr_oracle.py"))
            .arg(support::repo_root())
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start msgs_cdr_oracle.py");
        let stdin = child.stdin.take();
        let stdout = BufReader::new(child.stdout.take().expect("piped stdout"));
        Some(Self {
            child,
            stdin,
            stdout,
        })
    }

    /// Sends `requests` (one JSON object per line) and returns one response per request.
    /// Responses are standard JSON (the oracle never sends NaN back).
    fn batch(&mut self, requests: &[String]) -> Vec<serde_json::Value> {
        let stdin = self.stdin.as_mut().expect("oracle stdin open");
        let stdout = &mut self.stdout;
        std::thread::scope(|s| {
            s.spawn(move || {
                for r in requests {
                    stdin.write_all(r.as_bytes()).expect("write oracle request");
                    stdin.write_all(b"\n").expect("write oracle request");
                }
                stdin.flush().expect("flush oracle requests");
            });
            (0..requests.len())
                .map(|_| {
                    let mut line = String::new();
                    let n = stdout.read_line(&mut line).expect("read oracle response");
                    assert!(n > 0, "oracle exited early");
                    serde_json::from_str(&line).expect("oracle JSON")
                })
                .collect()
        })
    }
}

impl Drop for Oracle {
    fn drop(&mut self) {
        drop(self.stdin.take());
        let _ = self.child.wait();
    }
}

/// One oracle process for a single batch.
fn oracle(requests: &[String]) -> Option<Vec<serde_json::Value>> {
    Some(Oracle::start()?.batch(requests))
}

fn req(op: &str, ty: &str, extra: &str) -> String {
    format!("{{\"op\": \"{op}\", \"type\": \"{ty}\"{extra}}}")
}

/// Asserts every response says ok, listing all failures with their request.
fn assert_all_ok(requests: &[String], responses: &[serde_json::Value]) {
    let failures: Vec<String> = requests
        .iter()
        .zip(responses)
        .filter(|(_, r)| r["ok"] != serde_json::Value::Bool(true))
        .map(|(q, r)| format!("{}\n  request: {}", r["error"], &q[..q.len().min(600)]))
        .collect();
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

fn decode_requests<T: RosMessage>(out: &mut Vec<String>) {
    for seed in 0..CASES {
        let v: T = random_message(seed ^ 0x5eed_0000);
        let expected = to_json_text(&v).expect("messages write as JSON text");
        let extra = format!(
            ", \"cdr\": \"{}\", \"expected\": {expected}",
            hex(&to_cdr(&v))
        );
        out.push(req("decode", T::ROS_TYPE, &extra));
    }
}

macro_rules! all_decode_requests {
    ($($t:ty),*) => {{
        let mut out = Vec::new();
        $(decode_requests::<$t>(&mut out);)*
        out
    }};
}

/// Random values serialized by us decode in rosbags to the same values (NaN = NaN, exact floats,
/// empty and long sequences, non-ASCII strings).
#[test]
fn msgs_ours_decode_in_rosbags_to_the_same_values() {
    let requests = ste_msgs::for_each_message_type!(all_decode_requests);
    assert!(requests.len() >= 44 * CASES as usize);
    let Some(responses) = oracle(&requests) else {
        return;
    };
    assert_all_ok(&requests, &responses);
}

/// One step of the reverse direction for type `T`: decode rosbags' bytes (with 0..=3 bytes of
/// trailing padding), re-serialize identically, and queue a value check of our decoding.
fn check_generated<T: RosMessage>(cdrs: &[serde_json::Value], checks: &mut Vec<String>) {
    for (i, c) in cdrs.iter().enumerate() {
        let bytes = unhex(c.as_str().expect("hex string"));
        for pad in 0..=3usize {
            let mut padded = bytes.clone();
            padded.extend(std::iter::repeat_n(0u8, pad));
            let v: T = from_cdr(&padded).unwrap_or_else(|e| {
                panic!("{} #{i} (+{pad} pad): {e}\n{}", T::ROS_TYPE, hex(&bytes))
            });
            assert_eq!(
                hex(&to_cdr(&v)),
                hex(&bytes),
                "{} #{i}: re-serialized bytes differ",
                T::ROS_TYPE
            );
            if pad == 0 {
                let value = to_json_text(&v).expect("messages write as JSON text");
                checks.push(req(
                    "check",
                    T::ROS_TYPE,
                    &format!(", \"index\": {i}, \"value\": {value}"),
                ));
            }
        }
    }
}

macro_rules! all_generate {
    ($($t:ty),*) => {{
        let mut gens = Vec::new();
        $(gens.push(req("generate", <$t>::ROS_TYPE, &format!(", \"seed\": {}, \"count\": {CASES}", gens.len())));)*
        gens
    }};
}

macro_rules! all_check {
    ($($t:ty),*) => {
        |responses: &[serde_json::Value]| {
            let mut checks = Vec::new();
            let mut k = 0;
            $(
                let cdrs = responses[k]["cdrs"].as_array().unwrap_or_else(|| panic!("{}: {}", <$t>::ROS_TYPE, responses[k]));
                check_generated::<$t>(cdrs, &mut checks);
                k += 1;
            )*
            let _ = k;
            checks
        }
    };
}

/// Bytes serialized by rosbags decode into ours (also with 1..3 bytes of trailing padding),
/// re-serialize to identical bytes, and hold the values rosbags serialized.
#[test]
fn msgs_rosbags_bytes_decode_into_ours_and_reserialize_identically() {
    let gens = ste_msgs::for_each_message_type!(all_generate);
    let Some(mut oracle) = Oracle::start() else {
        return;
    };
    let generated = oracle.batch(&gens);
    let checks = (ste_msgs::for_each_message_type!(all_check))(&generated);
    assert!(checks.len() >= 44 * CASES as usize);
    let responses = oracle.batch(&checks);
    assert_all_ok(&checks, &responses);
}

macro_rules! all_schema_and_hash {
    ($($t:ty),*) => {{
        let mut out = Vec::new();
        $(
            let schema = serde_json::to_string(&<$t>::schema()).expect("string");
            out.push(req("schema", <$t>::ROS_TYPE, &format!(", \"schema\": {schema}")));
        )*
        out
    }};
}

/// Our rosbag2 schema text of every type registers in rosbags (`get_types_from_msg`) with the
/// field layout and constants of rosbags' own Humble definitions, for the type and every
/// dependency in it.
#[test]
fn msgs_schemas_register_in_rosbags_with_the_same_layout() {
    let requests = ste_msgs::for_each_message_type!(all_schema_and_hash);
    let Some(responses) = oracle(&requests) else {
        return;
    };
    assert_all_ok(&requests, &responses);
    // Marker's schema must bring all of its dependencies.
    let marker = responses
        .iter()
        .zip(&requests)
        .find(|(_, q)| q.contains("visualization_msgs/msg/Marker\""))
        .map(|(r, _)| r["types"].clone())
        .expect("Marker was asked");
    for dep in [
        "sensor_msgs/msg/CompressedImage",
        "visualization_msgs/msg/MeshFile",
        "builtin_interfaces/msg/Duration",
    ] {
        assert!(
            marker
                .as_array()
                .is_some_and(|a| a.iter().any(|t| t == dep)),
            "{dep} in {marker}"
        );
    }
}

macro_rules! all_hashes {
    ($($t:ty),*) => { vec![$((<$t>::ROS_TYPE, <$t>::type_hash())),*] };
}

/// RIHS01 type hashes equal rosbags' `hash_rihs01` for every type (also via the by-name lookup,
/// old names included).
#[test]
fn msgs_type_hashes_equal_rosbags() {
    let ours: Vec<(&str, String)> = ste_msgs::for_each_message_type!(all_hashes);
    let requests: Vec<String> = ours.iter().map(|(t, _)| req("hash", t, "")).collect();
    let Some(responses) = oracle(&requests) else {
        return;
    };
    let mut bad = Vec::new();
    for ((ty, hash), resp) in ours.iter().zip(&responses) {
        if resp["hash"] != serde_json::Value::String(hash.clone()) {
            bad.push(format!("{ty}: ours {hash}, rosbags {}", resp));
        }
        let old = ty.replace("/msg/", "/");
        assert_eq!(ste_msgs::type_hash(&old).as_ref(), Some(hash), "{old}");
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// Schemas that a real rosbag2 wrote into the shared bags, for types whose `.msg` texts in that
/// ROS distribution equal our Humble files. The nav2 bag (metadata v9, current rosbag2) must match
/// byte for byte (text, sorted depth-first dependency order, delimiters, the blank line before each
/// delimiter). The talker bag was written by an older `rosbag2_storage_mcap` that put no blank
/// line between a definition and the next delimiter; it must match after that one normalization.
#[test]
fn msgs_schemas_equal_what_rosbag2_recorded() {
    let Some(shared) = support::shared_dir() else {
        return;
    };
    let cases = [
        (
            "bags/real/nav2_cm_moving_obstacle/mcap/_tmp_cm_bag_0.mcap",
            "geometry_msgs/msg/Twist",
            false,
        ),
        (
            "bags/real/rosbag2_test_resources/rosbag2_py/test/resources/mcap/talker/talker.mcap",
            "rcl_interfaces/msg/Log",
            true,
        ),
        (
            "bags/real/rosbag2_test_resources/rosbag2_py/test/resources/mcap/talker/talker.mcap",
            "std_msgs/msg/String",
            true,
        ),
    ];
    let requests: Vec<String> = cases
        .iter()
        .map(|(path, _, _)| {
            let p = serde_json::to_string(&shared.join(path).display().to_string()).expect("path");
            format!("{{\"op\": \"mcap_schemas\", \"path\": {p}}}")
        })
        .collect();
    let Some(responses) = oracle(&requests) else {
        return;
    };
    for ((path, ty, old_recorder), resp) in cases.iter().zip(&responses) {
        let schemas = resp["schemas"]
            .as_array()
            .unwrap_or_else(|| panic!("{path}: {resp}"));
        let recorded = schemas
            .iter()
            .find(|s| s["name"] == *ty)
            .unwrap_or_else(|| panic!("{path} has no schema {ty}"));
        assert_eq!(recorded["encoding"], "ros2msg", "{path}");
        let delimiter = format!("\n{}\nMSG: ", "=".repeat(80));
        let mut ours = ste_msgs::schema(ty).expect("known type");
        if *old_recorder {
            ours = ours.replace(&format!("\n{delimiter}"), &delimiter);
        }
        assert_eq!(
            recorded["data"].as_str(),
            Some(ours.as_str()),
            "{ty}: our schema differs from the one rosbag2 wrote into {path}"
        );
    }
}
