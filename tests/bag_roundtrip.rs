//! Bags written by `rosbags` (sqlite3 and MCAP) are read by ours with the values rosbags
//! decodes; bags written by ours are read by `rosbags` and by `mcap` + `mcap-ros2-support` with
//! the values our decoder gives, and have the rosbag2 MCAP layout (checked with `mcap`).

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value as Json;
use ste_msgs::{geometry_msgs, sensor_msgs, std_msgs, tf2_msgs};
use ste_rosbag::{Bag, BagWriter, Filter, QosProfile, TopicSpec, WriterOptions};

use crate::bag_real::{compare_bag, run_oracle, run_oracle_with};
use crate::support;

#[test]
fn bag_roundtrip_rosbags_written_bags_read_by_ours() {
    let Some(py) = support::python() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let st = Command::new(&py)
        .arg(support::oracle("bag_write.py"))
        .arg(dir.path())
        .status()
        .expect("bag_write.py");
    assert!(st.success());
    let bags = vec![
        dir.path().join("rosbags_sqlite3"),
        dir.path().join("rosbags_mcap"),
    ];
    let oracle = run_oracle(&py, &bags);
    for (b, o) in bags.iter().zip(&oracle) {
        assert_eq!(o.oracle.as_deref(), Some("rosbags"), "{:?}", o.error);
        let n = compare_bag(b, o);
        assert_eq!(n, 21, "{}", b.display());
        let bag = Bag::open(b).expect("open");
        assert_eq!(bag.info().topics.len(), 6);
        // typed decoding of the same messages agrees with the dynamic decoder
        for m in bag.messages(&Filter::topics(["/scan"])).expect("msgs") {
            let m = m.expect("msg");
            let typed: sensor_msgs::LaserScan = bag.decode_typed(&m).expect("typed");
            let dynamic = bag.decode(&m).expect("dynamic");
            let Some(ste_rosbag::Value::F32s(r)) = dynamic.get("ranges") else {
                panic!("ranges")
            };
            assert_eq!(r.len(), typed.ranges.len());
            for (a, b) in r.iter().zip(&typed.ranges) {
                assert!(a.to_bits() == b.to_bits());
            }
            let ranges = dynamic.get("ranges").expect("ranges");
            assert_eq!(ranges.len(), Some(typed.ranges.len()));
            if let Some(last) = typed.ranges.last() {
                let e = ranges.elem(typed.ranges.len() - 1).expect("elem");
                assert_eq!(e, ste_rosbag::Value::F32(*last));
                assert_eq!(
                    e.as_f64().map(f64::to_bits),
                    Some(f64::from(*last).to_bits())
                );
            }
        }
    }
}

fn typed_messages(w: &mut BagWriter) {
    let t0 = 1_600_000_000_000_000_000u64;
    for (i, s) in ["", "plain", "ünïcødé ✓ 你好", &"long ".repeat(200)]
        .iter()
        .enumerate()
    {
        w.write(
            "/chatter",
            t0 + i as u64,
            &std_msgs::String {
                data: s.to_string(),
            },
        )
        .expect("write");
    }
    let mut scan = sensor_msgs::LaserScan::default();
    scan.header.frame_id = "laser_frame".into();
    scan.header.stamp.sec = 12;
    scan.header.stamp.nanosec = 345;
    scan.range_min = 0.1;
    scan.range_max = 12.0;
    scan.ranges = vec![
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        0.5,
        -0.0,
        f32::MIN_POSITIVE,
        1e-45,
    ];
    scan.intensities = (0..720).map(|i| i as f32 * 0.25).collect();
    w.write("/scan", t0 + 10, &scan).expect("write");
    scan.ranges.clear();
    scan.intensities.clear();
    w.write("/scan", t0 + 11, &scan).expect("write");
    let mut tw = geometry_msgs::Twist::default();
    tw.linear.x = 0.25;
    tw.angular.z = -1.5;
    w.write("/cmd_vel", t0 + 5, &tw).expect("write");
    let mut tf = tf2_msgs::TFMessage::default();
    let mut t = geometry_msgs::TransformStamped {
        child_frame_id: "base_link".into(),
        ..Default::default()
    };
    t.header.frame_id = "odom".into();
    t.transform.rotation.w = 1.0;
    tf.transforms = vec![t.clone(), t];
    w.write("/tf", t0 + 7, &tf).expect("write");
}

/// Copy every message of a real bag into our writer with `write_raw`.
fn copy_real(w: &mut BagWriter, src: &Path) -> usize {
    let bag = Bag::open(src).expect("open source");
    for t in &bag.info().topics {
        let def = t.definition.as_ref().expect("definition");
        w.add_topic(&TopicSpec {
            name: t.name.clone(),
            type_name: t.type_name.clone(),
            schema: def.text.clone(),
            type_hash: t.type_description_hash.clone().unwrap_or_default(),
            qos: if t.offered_qos_profiles.is_empty() {
                vec![QosProfile::best_effort()]
            } else {
                t.offered_qos_profiles.clone()
            },
        })
        .expect("add topic");
    }
    let mut n = 0;
    for m in bag.messages(&Filter::all()).expect("msgs") {
        let m = m.expect("msg");
        w.write_raw(&m.topic, m.log_time_ns, m.publish_time_ns, &m.data)
            .expect("write_raw");
        n += 1;
    }
    n
}

#[test]
fn bag_roundtrip_ours_read_by_rosbags_and_mcap_ros2() {
    let (Some(py), Some(shared)) = (support::python(), support::shared_dir()) else {
        return;
    };
    let real = shared.join("bags/real");
    let dir = tempfile::tempdir().expect("tempdir");
    // 1. typed ste-msgs messages, single file; 2. real db3 bags copied (directory output);
    // 3. the Costmap bag (a type with no Rust struct).
    let typed = dir.path().join("typed.mcap");
    let mut w = BagWriter::create(&typed, WriterOptions::default()).expect("create");
    typed_messages(&mut w);
    w.finish().expect("finish");
    let mut outs = vec![typed.clone()];
    for (name, src) in [
        ("mumble_dir", real.join("mumble/kitchen_1/db3")),
        (
            "autoware_dir",
            real.join("autoware_ego_trajectory/db3/bag_ego_trajectory.db3"),
        ),
        ("costmap_dir", real.join("nav2_cm_moving_obstacle/mcap")),
    ] {
        let out = dir.path().join(name);
        let mut w = BagWriter::create(
            &out,
            WriterOptions {
                chunk_size: 64 * 1024,
                ..Default::default()
            },
        )
        .expect("create");
        let n = copy_real(&mut w, &src);
        let s = w.finish().expect("finish");
        assert_eq!(s.message_count, n as u64);
        assert!(s.metadata_path.is_some());
        // byte-identical payloads and times
        let a = Bag::open(&src).expect("src");
        let b = Bag::open(&out).expect("ours");
        let ma: Vec<_> = a
            .messages(&Filter::all())
            .expect("m")
            .map(|m| m.expect("m"))
            .map(|m| (m.log_time_ns, m.topic.to_string(), m.data))
            .collect();
        let mb: Vec<_> = b
            .messages(&Filter::all())
            .expect("m")
            .map(|m| m.expect("m"))
            .map(|m| (m.log_time_ns, m.topic.to_string(), m.data))
            .collect();
        assert_eq!(ma, mb, "{name}: payloads survive the copy");
        outs.push(out);
    }
    for only in ["rosbags", "mcap_ros2"] {
        let oracle = run_oracle_with(&py, &outs, Some(only));
        for (b, o) in outs.iter().zip(&oracle) {
            assert_eq!(
                o.oracle.as_deref(),
                Some(only),
                "{}: {:?}",
                b.display(),
                o.error
            );
            let n = compare_bag(b, o);
            println!("{} read by {only}: {n} messages equal", b.display());
            assert!(n > 0);
        }
    }
    // Layout, checked with the `mcap` package.
    let files: Vec<PathBuf> = vec![
        typed.clone(),
        dir.path().join("mumble_dir/mumble_dir_0.mcap"),
    ];
    let out = Command::new(&py)
        .arg(support::oracle("bag_inspect.py"))
        .args(&files)
        .output()
        .expect("inspect");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let v: Json = serde_json::from_str(line).expect("json");
        assert_eq!(v["profile"], "ros2");
        assert!(
            v["schemas"]
                .as_array()
                .expect("schemas")
                .iter()
                .all(|s| s["encoding"] == "ros2msg")
        );
        for c in v["channels"].as_array().expect("channels") {
            assert_eq!(c["message_encoding"], "cdr");
            let q = c["metadata"]["offered_qos_profiles"].as_str().expect("qos");
            assert!(q.starts_with("- history: "), "{q}");
            assert!(
                q.contains("\n  reliability: ") && q.contains("\n  deadline:\n    sec: "),
                "{q}"
            );
            let h = c["metadata"]["topic_type_hash"].as_str().expect("hash");
            assert!(h.is_empty() || h.starts_with("RIHS01_"), "{h}");
        }
        assert_eq!(v["chunk_compression"], serde_json::json!(["zstd"]));
        assert!(v["chunk_count"].as_u64().expect("chunks") >= 1);
        assert_eq!(
            v["message_index_channels"].as_array().expect("mx").len(),
            v["channels"].as_array().expect("ch").len()
        );
        let md = v["metadata"].as_array().expect("metadata");
        let r = md
            .iter()
            .find(|m| m["name"] == "rosbag2")
            .expect("rosbag2 metadata record");
        let sm = r["metadata"]["serialized_metadata"]
            .as_str()
            .expect("serialized_metadata");
        assert!(
            sm.starts_with("version: 9\nstorage_identifier: mcap\n"),
            "{sm}"
        );
        assert!(
            sm.contains(&format!(
                "message_count: {}",
                v["statistics"]["message_count"]
            )),
            "{sm}"
        );
    }
    // Typed hash of a known type is what ste-msgs computes.
    let b = Bag::open(&typed).expect("open");
    let t = b.info().topic("/scan").expect("scan");
    assert_eq!(
        t.type_description_hash.as_deref(),
        Some(
            ste_msgs::type_hash("sensor_msgs/msg/LaserScan")
                .expect("hash")
                .as_str()
        )
    );
    assert_eq!(t.offered_qos_profiles, vec![QosProfile::default()]);
}

#[test]
fn bag_roundtrip_writer_is_deterministic() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut bytes = Vec::new();
    for i in 0..2 {
        // same file name (it is part of the rosbag2 metadata), different directories
        std::fs::create_dir(dir.path().join(format!("d{i}"))).expect("mkdir");
        let p = dir.path().join(format!("d{i}/same.mcap"));
        let mut w = BagWriter::create(&p, WriterOptions::default()).expect("create");
        typed_messages(&mut w);
        w.finish().expect("finish");
        bytes.push(std::fs::read(&p).expect("read"));
    }
    assert_eq!(bytes[0], bytes[1], "same input, same bytes");
    // and the directory form writes the same MCAP content plus metadata.yaml
    let d = dir.path().join("as_dir");
    let mut w = BagWriter::create(&d, WriterOptions::default()).expect("create");
    typed_messages(&mut w);
    w.finish().expect("finish");
    let yaml = std::fs::read_to_string(d.join("metadata.yaml")).expect("metadata.yaml");
    assert!(
        yaml.starts_with("rosbag2_bagfile_information:\n  version: 9\n"),
        "{yaml}"
    );
    let bag = Bag::open(&d).expect("open dir");
    // typed_messages writes 4 strings, 2 scans, 1 twist and 1 TF message
    assert_eq!(bag.info().message_count, 8);
    assert_eq!(bag.info().ros_distro.as_deref(), Some("jazzy"));
}

/// Borrowed iteration on compressed and overlapping chunks: every message of a Mumble bag
/// rewritten with zstd, lz4 and no chunk compression into 64 KiB chunks, with every fifth
/// message's log time moved 40 ms back (so chunks overlap in time and hold messages out of
/// order). `Bag::for_each_raw` equals `Bag::messages` and the Python `mcap` reader (log-time
/// order) for several filters.
#[test]
fn bag_roundtrip_borrowed_iteration_on_compressed_and_overlapping_chunks() {
    use ste_rosbag::Compression;
    let (Some(shared), Some(py)) = (support::shared_dir(), support::python()) else {
        return;
    };
    let src = shared.join("bags/real/mumble/kitchen_1/mcap/mumble_out_kitchen_1.mcap");
    let bag = Bag::open(&src).expect("open");
    let msgs: Vec<ste_rosbag::BagMessage> = bag
        .messages(&Filter::all())
        .expect("messages")
        .collect::<Result<_, _>>()
        .expect("read");
    let dir = tempfile::tempdir().expect("tempdir");
    for (name, compression) in [
        ("zstd", Compression::Zstd),
        ("lz4", Compression::Lz4),
        ("none", Compression::None),
    ] {
        let out = dir.path().join(format!("{name}.mcap"));
        let mut w = BagWriter::create(
            &out,
            WriterOptions {
                compression,
                chunk_size: 64 * 1024,
                ..WriterOptions::default()
            },
        )
        .expect("create");
        for t in &bag.info().topics {
            w.add_topic(&TopicSpec {
                name: t.name.clone(),
                type_name: t.type_name.clone(),
                schema: t
                    .definition
                    .as_ref()
                    .map(|d| d.text.clone())
                    .unwrap_or_default(),
                type_hash: t.type_description_hash.clone().unwrap_or_default(),
                qos: vec![QosProfile::default()],
            })
            .expect("topic");
        }
        for (i, m) in msgs.iter().enumerate() {
            let t = if i % 5 == 4 {
                m.log_time_ns - 40_000_000
            } else {
                m.log_time_ns
            };
            w.write_raw(&m.topic, t, m.publish_time_ns, &m.data)
                .expect("write");
        }
        w.finish().expect("finish");
        let ours = Bag::open(&out).expect("open ours");
        for filter in crate::bag_real::raw_filters(&ours) {
            let rows = crate::bag_real::borrowed_equals_owning(&ours, &filter);
            assert!(!rows.is_empty(), "{name} {filter:?}");
            assert_eq!(
                rows,
                crate::bag_real::mcap_py_rows(&py, &out, &filter),
                "{name} {filter:?}"
            );
        }
    }
}

/// The dynamic decoder against ROS 2's own serializer: `test_msgs` messages (`wstring` with
/// non-BMP characters, `char`, `byte`, bounded strings and bounded sequences, nested bounded
/// sequences of messages) serialized by `rclpy.serialization` with rmw_fastrtps_cpp
/// (`tests/oracles/bag_wide_cdr.py`) decode to the values that went in. The same payloads with
/// tightened bounds in the schema fail with an error naming the field and the bound.
#[test]
fn bag_roundtrip_dynamic_decoder_matches_ros2_serialization() {
    let Some(py) = support::python() else { return };
    let out = Command::new(&py)
        .arg(support::oracle("bag_wide_cdr.py"))
        .output()
        .expect("bag_wide_cdr.py");
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        if err.contains("No module named 'test_msgs'") && !support::oracles_required() {
            println!(
                "SKIP: test_msgs wheel absent (pip install -r tests/oracles/requirements.txt)"
            );
            return;
        }
        panic!("bag_wide_cdr.py: {err}");
    }
    let hex = |s: &str| -> Vec<u8> {
        (0..s.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&s[i..i + 2], 16).expect("hex"))
            .collect()
    };
    let mut seen = std::collections::BTreeMap::<String, usize>::new();
    let mut bound_errors = 0;
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let v: Json = serde_json::from_str(line).expect("json");
        let ty = v["type"].as_str().expect("type");
        let text = v["schema"].as_str().expect("schema");
        let cdr = hex(v["cdr_hex"].as_str().expect("cdr"));
        let schema = ste_rosbag::Schema::parse(ty, text).expect("schema parses");
        // rclpy hands back a buffer longer than the message (uninitialized tail), so decode
        // the message at its start and check it ends inside the buffer.
        let (msg, used) = schema.decode_prefix(&cdr).expect("decodes");
        assert!(used <= cdr.len());
        let ours = msg.to_json();
        assert!(
            crate::bag_real::json_eq(&ours, &v["expect"]),
            "{ty}: ours {ours}\noracle {}",
            v["expect"]
        );
        *seen.entry(ty.to_string()).or_default() += 1;
        // Tightened bounds: every payload that exceeds them is rejected, naming the field.
        let tight: &[(&str, &str, &str)] = &[
            (
                "WStrings",
                "wstring wstring_value\n",
                "wstring<=3 wstring_value\n",
            ),
            (
                "Strings",
                "string<=22 bounded_string_value\n",
                "string<=21 bounded_string_value\n",
            ),
            (
                "UnboundedSequences",
                "int32[] int32_values\n",
                "int32[<=3] int32_values\n",
            ),
            (
                "BoundedPlainSequences",
                "int16[<=3] int16_values\n",
                "int16[<=1] int16_values\n",
            ),
        ];
        for (t, from, to) in tight {
            if ty != format!("test_msgs/msg/{t}") {
                continue;
            }
            let field = from.trim().split(' ').nth(1).expect("field");
            let len = match &ours[field] {
                Json::Array(a) => a.len(),
                Json::String(s) if *t == "WStrings" => s.encode_utf16().count(),
                Json::String(s) => s.len(),
                other => panic!("{ty}.{field}: {other}"),
            };
            let bound: usize = to
                .split("<=")
                .nth(1)
                .and_then(|b| b.split([' ', ']']).next())
                .and_then(|b| b.parse().ok())
                .expect("bound");
            let tightened =
                ste_rosbag::Schema::parse(ty, &text.replacen(from, to, 1)).expect("parse");
            match tightened.decode_prefix(&cdr) {
                Ok(_) => assert!(len <= bound, "{ty}: {field} of {len} passed bound {bound}"),
                Err(e) => {
                    let e = e.to_string();
                    assert!(len > bound, "{ty}: {e}");
                    assert!(
                        e.contains(field) && e.contains(&format!("exceeds bound {bound}")),
                        "{e}"
                    );
                    bound_errors += 1;
                }
            }
        }
    }
    assert_eq!(seen.values().sum::<usize>(), 27, "{seen:?}");
    assert!(bound_errors >= 4, "{bound_errors}");
}
