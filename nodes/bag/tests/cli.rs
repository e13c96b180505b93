//! End-to-end tests of the `bag` binary against independent oracles (`rosbags`, `mcap` +
//! `mcap-ros2-support`, via the scripts in `tests/oracles/bag_tool_*.py`) on the real bags in
//! `../shared/bags/real/` and on our own `bags/office/office.mcap`.

mod support;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_json::Value as J;
use support::{bag, bag_ok, json_lines, oracle, python, repo_root, shared_dir};

fn office_bag() -> PathBuf {
    repo_root().join("bags/office/office.mcap")
}

/// Bags (paths relative to `bags/real/`) whose `info --json` is compared with rosbags'.
const INFO_BAGS: &[&str] = &[
    "mumble/straight/db3",
    "mumble/straight/mcap",
    "mumble/kitchen_1/db3",
    "mumble/kitchen_1/mcap/mumble_out_kitchen_1.mcap",
    "mumble/hallway_room_loop/db3/my_data_bag_0.db3",
    "mumble/hallway_room_loop/mcap",
    "mumble/no_loop_room/db3",
    "mumble/no_loop_room/mcap",
    "mumble/slow_half_hallway/db3",
    "mumble/slow_half_hallway/mcap",
    "autoware_ego_trajectory/db3/bag_ego_trajectory.db3",
    "autoware_ego_trajectory/mcap",
    "nav2_cm_moving_obstacle/mcap/_tmp_cm_bag_0.mcap",
    // The talker's file, not its directory: rosbags iterates no message from that directory
    // (its 2020 metadata.yaml confuses rosbags' MCAP connection mapping), though it lists 20.
    "rosbag2_test_resources/rosbag2_py/test/resources/mcap/talker/talker.mcap",
    "rosbag2_test_resources/rosbag2_tests/resources/mcap/cdr_test",
    "rosbag2_test_resources/rosbag2_tests/resources/mcap/bag_with_topics_and_service_events",
    "rosbag2_test_resources/rosbag2_transport/test/resources/mcap/test_bag_for_seek",
    "rosbag2_test_resources/rosbag2_cpp/test/rosbag2_cpp/bags/only_topics.mcap",
    "rosbag2_test_resources/rosbag2_cpp/test/rosbag2_cpp/bags/only_services.mcap",
    "rosbag2_test_resources/rosbag2_cpp/test/rosbag2_cpp/bags/topics_and_services.mcap",
    "rosbag2_test_resources/rosbag2_py/test/resources/mcap/reindex_test_bags/multiple_files/multiple_files_0.mcap",
    "rosbag2_test_resources/rosbag2_py/test/resources/mcap/reindex_test_bags/multiple_files/multiple_files_1.mcap",
    "rosbag2_test_resources/rosbag2_py/test/resources/mcap/reindex_test_bags/multiple_files/multiple_files_2.mcap",
];

fn topics_of(v: &J) -> BTreeMap<String, (String, u64)> {
    v["topics"]
        .as_array()
        .expect("topics is an array")
        .iter()
        .map(|t| {
            (
                t["name"].as_str().expect("name").to_string(),
                (
                    t["type"].as_str().expect("type").to_string(),
                    t["count"].as_u64().expect("count"),
                ),
            )
        })
        .collect()
}

fn assert_info_matches(path: &Path, ours: &J, want: &J) {
    for key in ["message_count", "start_ns", "end_ns", "duration_ns"] {
        assert_eq!(ours[key], want[key], "{}: {key}", path.display());
    }
    assert_eq!(
        topics_of(ours),
        topics_of(want),
        "{}: topics (name -> type, count)",
        path.display()
    );
}

#[test]
fn info_json_matches_rosbags_on_every_real_bag() {
    let (Some(py), Some(shared)) = (python(), shared_dir()) else {
        return;
    };
    let real = shared.join("bags/real");
    let paths: Vec<PathBuf> = INFO_BAGS.iter().map(|p| real.join(p)).collect();
    let want = json_lines(&oracle(&py, "bag_tool_info.py", &paths));
    assert_eq!(want.len(), paths.len());
    for (path, want) in paths.iter().zip(&want) {
        let ours: J = serde_json::from_str(&bag_ok([Path::new("info"), Path::new("--json"), path]))
            .expect("info --json is one JSON object");
        assert_info_matches(path, &ours, want);
        assert!(
            ours["storage"] == "mcap" || ours["storage"] == "sqlite3",
            "{}",
            path.display()
        );
        assert!(
            ours["files"].as_array().is_some_and(|f| !f.is_empty()),
            "{}: files",
            path.display()
        );
    }
    // A split bag without metadata.yaml (rosbags cannot open the directory): the union of its files.
    let dir = real.join(
        "rosbag2_test_resources/rosbag2_py/test/resources/mcap/reindex_test_bags/multiple_files",
    );
    let ours: J = serde_json::from_str(&bag_ok([Path::new("info"), Path::new("--json"), &dir]))
        .expect("one JSON object");
    let parts = &want[want.len() - 3..];
    let sum: u64 = parts
        .iter()
        .map(|p| p["message_count"].as_u64().expect("count"))
        .sum();
    assert_eq!(ours["message_count"].as_u64(), Some(sum));
    assert_eq!(ours["start_ns"], parts[0]["start_ns"]);
    assert_eq!(ours["end_ns"], parts[2]["end_ns"]);
    assert_eq!(ours["files"].as_array().map(Vec::len), Some(3));
}

#[test]
fn info_json_reports_qos_and_office_bag_topics() {
    let ours: J = serde_json::from_str(&bag_ok([
        Path::new("info"),
        Path::new("--json"),
        &office_bag(),
    ]))
    .expect("one JSON object");
    let topics = topics_of(&ours);
    assert_eq!(
        topics["/scan"],
        ("sensor_msgs/msg/LaserScan".to_string(), 300)
    );
    assert_eq!(topics["/tf_static"].1, 1);
    let scan = ours["topics"]
        .as_array()
        .and_then(|t| t.iter().find(|t| t["name"] == "/scan"))
        .expect("/scan");
    assert_eq!(
        scan["offered_qos_profiles"][0]["reliability"],
        "best_effort"
    );
    assert_eq!(scan["serialization_format"], "cdr");
    assert_eq!(
        ours["duration_ns"].as_u64(),
        Some(ours["end_ns"].as_u64().expect("end") - ours["start_ns"].as_u64().expect("start"))
    );
}

#[test]
fn info_text_has_the_ros2_bag_info_lines() {
    let text = bag_ok([Path::new("info"), &office_bag()]);
    for line in [
        "Storage id:        mcap",
        "Duration:          30.001200000s",
        "Start:             Jan  1 2026 00:00:00.000000000 UTC (1767225600.000000000)",
        "Messages:          1954",
        "Topic: /scan | Type: sensor_msgs/msg/LaserScan | Count: 300 | Serialization Format: cdr",
        "Offered QoS: best_effort, volatile, keep_last 5",
    ] {
        assert!(text.contains(line), "missing {line:?} in:\n{text}");
    }
}

/// Compares a JSON value printed by `bag echo --json` with the oracle's. Numbers are equal when
/// they are the same f64, or both finite and the same f32 (float32 fields: we print the exact
/// f32 value, rosbags' f64 of it may differ in the last digits only if printed differently);
/// an octet is equal to rosbags' int8 reading of it (rosbags returns `byte` as int8).
fn assert_json_eq(ours: &J, want: &J, at: &str) {
    match (ours, want) {
        (J::Number(a), J::Number(b)) => {
            if let (Some(x), Some(y)) = (a.as_i64(), b.as_i64()) {
                assert!(
                    x == y || ((128..=255).contains(&x) && y == x - 256),
                    "{at}: {x} != {y}"
                );
            } else if let (Some(x), Some(y)) = (a.as_u64(), b.as_u64()) {
                assert_eq!(x, y, "{at}");
            } else {
                let (x, y) = (a.as_f64().expect("number"), b.as_f64().expect("number"));
                assert!(x == y || (x as f32) == (y as f32), "{at}: {x} != {y}");
            }
        }
        (J::Array(a), J::Array(b)) => {
            assert_eq!(a.len(), b.len(), "{at}: array length");
            for (i, (x, y)) in a.iter().zip(b).enumerate() {
                assert_json_eq(x, y, &format!("{at}[{i}]"));
            }
        }
        (J::Object(a), J::Object(b)) => {
            let ka: Vec<&String> = a.keys().collect();
            let kb: Vec<&String> = b.keys().collect();
            assert_eq!(ka, kb, "{at}: field names");
            for (k, x) in a {
                assert_json_eq(x, &b[k], &format!("{at}.{k}"));
            }
        }
        _ => assert_eq!(ours, want, "{at}"),
    }
}

#[test]
fn echo_json_matches_rosbags_values() {
    let (Some(py), Some(shared)) = (python(), shared_dir()) else {
        return;
    };
    let real = shared.join("bags/real");
    let office = office_bag();
    let cases: Vec<(PathBuf, &str, u64)> = vec![
        (real.join("mumble/straight/db3"), "/scan", 5),
        (real.join("mumble/straight/db3"), "/imu_data", 5),
        (real.join("mumble/kitchen_1/mcap"), "/scan", 3),
        (
            real.join("autoware_ego_trajectory/mcap"),
            "/localization/kinematic_state",
            3,
        ),
        (
            real.join("nav2_cm_moving_obstacle/mcap/_tmp_cm_bag_0.mcap"),
            "/local_costmap/costmap",
            2,
        ),
        (
            real.join("nav2_cm_moving_obstacle/mcap/_tmp_cm_bag_0.mcap"),
            "/cmd_vel_smoothed",
            3,
        ),
        (
            real.join("nav2_cm_moving_obstacle/mcap/_tmp_cm_bag_0.mcap"),
            "/clock",
            3,
        ),
        (
            real.join("rosbag2_test_resources/rosbag2_tests/resources/mcap/cdr_test"),
            "/test_topic",
            3,
        ),
        (
            real.join("rosbag2_test_resources/rosbag2_tests/resources/mcap/cdr_test"),
            "/array_topic",
            4,
        ),
        (
            real.join("rosbag2_test_resources/rosbag2_py/test/resources/mcap/talker/talker.mcap"),
            "/topic",
            3,
        ),
        (
            real.join("rosbag2_test_resources/rosbag2_py/test/resources/mcap/talker/talker.mcap"),
            "/rosout",
            3,
        ),
        (office.clone(), "/scan", 3),
        (office.clone(), "/odom", 3),
        (office.clone(), "/tf_static", 1),
        (office, "/cmd_vel_nav", 3),
    ];
    for (path, topic, limit) in cases {
        let limit_s = limit.to_string();
        let want = json_lines(&oracle(
            &py,
            "bag_tool_echo.py",
            [path.as_os_str(), topic.as_ref(), limit_s.as_ref()],
        ));
        let ours = json_lines(&bag_ok([
            "echo".as_ref(),
            path.as_os_str(),
            topic.as_ref(),
            "--json".as_ref(),
            "--limit".as_ref(),
            limit_s.as_ref(),
        ]));
        assert_eq!(
            ours.len() as u64,
            limit,
            "{} {topic}: number of messages",
            path.display()
        );
        assert_eq!(ours.len(), want.len(), "{} {topic}", path.display());
        for (i, (o, w)) in ours.iter().zip(&want).enumerate() {
            assert_json_eq(o, w, &format!("{} {topic} #{i}", path.display()));
        }
    }
}

#[test]
fn echo_text_is_ros2_topic_echo_yaml() {
    let text = bag_ok([
        Path::new("echo"),
        &office_bag(),
        Path::new("/cmd_vel_nav"),
        Path::new("-n"),
        Path::new("2"),
    ]);
    assert_eq!(
        text,
        "linear:\n  x: 0.2\n  y: 0.0\n  z: 0.0\nangular:\n  x: 0.0\n  y: 0.0\n  z: 0.0\n---\n"
            .repeat(2)
    );
    let scan = bag_ok([
        Path::new("echo"),
        &office_bag(),
        Path::new("/scan"),
        Path::new("-n"),
        Path::new("1"),
    ]);
    assert!(scan.starts_with(
        "header:\n  stamp:\n    sec: 1767225600\n    nanosec: 0\n  frame_id: laser_frame\n"
    ));
    assert!(
        scan.contains("ranges:\n- ") && scan.contains("\n- '...'\n"),
        "{scan}"
    );
    let short = bag_ok([
        Path::new("echo"),
        &office_bag(),
        Path::new("/scan"),
        Path::new("-n"),
        Path::new("1"),
        Path::new("--no-arr"),
    ]);
    assert!(short.contains("ranges: '<array of length 425>'"), "{short}");
}

fn payloads(py: &Path, mode: &str, path: &Path) -> Vec<(String, u64, String)> {
    let mut v: Vec<_> = json_lines(&oracle(
        py,
        "bag_tool_payloads.py",
        [mode.as_ref(), path.as_os_str()],
    ))
    .into_iter()
    .map(|m| {
        if mode == "mcap" {
            assert_eq!(m["decoded"], true);
            assert_eq!(
                m["publish_time_ns"], m["log_time_ns"],
                "publish time kept (db3 has none: log time)"
            );
        }
        (
            m["topic"].as_str().expect("topic").to_string(),
            m["log_time_ns"].as_u64().expect("time"),
            m["sha256"].as_str().expect("sha").to_string(),
        )
    })
    .collect();
    v.sort();
    v
}

#[test]
fn convert_db3_to_mcap_keeps_every_payload_and_timestamp() {
    let (Some(py), Some(shared)) = (python(), shared_dir()) else {
        return;
    };
    let dir = tempfile::tempdir().expect("tempdir");
    for (input, name) in [
        (
            shared.join("bags/real/mumble/straight/db3"),
            "straight.mcap",
        ),
        (
            shared.join("bags/real/autoware_ego_trajectory/db3/bag_ego_trajectory.db3"),
            "autoware.mcap",
        ),
    ] {
        let out = dir.path().join(name);
        let summary: J = serde_json::from_str(&bag_ok([
            "convert".as_ref(),
            input.as_os_str(),
            out.as_os_str(),
            "--json".as_ref(),
        ]))
        .expect("one JSON summary");
        let original = payloads(&py, "rosbags", &input);
        assert_eq!(
            summary["message_count"].as_u64(),
            Some(original.len() as u64)
        );
        assert_eq!(
            payloads(&py, "rosbags", &out),
            original,
            "{}: rosbags reads the same messages",
            input.display()
        );
        assert_eq!(
            payloads(&py, "mcap", &out),
            original,
            "{}: mcap + mcap-ros2-support",
            input.display()
        );
        let a: J = serde_json::from_str(&bag_ok([Path::new("info"), Path::new("--json"), &input]))
            .expect("json");
        let b: J = serde_json::from_str(&bag_ok([Path::new("info"), Path::new("--json"), &out]))
            .expect("json");
        assert_eq!(topics_of(&a), topics_of(&b));
        assert_eq!(b["storage"], "mcap");
    }
    // No partial files are left beside the output.
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .expect("dir")
        .filter_map(|e| e.ok())
        .collect();
    assert_eq!(names.len(), 2);
}

#[test]
fn filter_keeps_exactly_the_selected_topics_and_inclusive_time_range() {
    let (Some(py), Some(shared)) = (python(), shared_dir()) else {
        return;
    };
    let input = shared.join("bags/real/mumble/straight/mcap/mumble_straight.mcap");
    let original = payloads(&py, "rosbags", &input);
    let scans: Vec<u64> = {
        let mut t: Vec<u64> = original
            .iter()
            .filter(|m| m.0 == "/scan")
            .map(|m| m.1)
            .collect();
        t.sort();
        t
    };
    let (start, end) = (scans[10], scans[50]);
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("scan.mcap");
    let (s, e) = (start.to_string(), end.to_string());
    let summary: J = serde_json::from_str(&bag_ok([
        "filter".as_ref(),
        input.as_os_str(),
        out.as_os_str(),
        "--topic".as_ref(),
        "/scan".as_ref(),
        "--start".as_ref(),
        s.as_ref(),
        "--end".as_ref(),
        e.as_ref(),
        "--json".as_ref(),
    ]))
    .expect("one JSON summary");
    let want: Vec<_> = original
        .iter()
        .filter(|m| m.0 == "/scan" && (start..=end).contains(&m.1))
        .cloned()
        .collect();
    assert_eq!(want.len(), 41, "both ends inclusive");
    assert_eq!(payloads(&py, "rosbags", &out), want);
    assert_eq!(payloads(&py, "mcap", &out), want);
    assert_eq!(summary["message_count"].as_u64(), Some(41));
    assert_eq!(summary["start_ns"].as_u64(), Some(start));
    assert_eq!(summary["end_ns"].as_u64(), Some(end));

    // Offsets in seconds from the bag start, two topics.
    let out2 = dir.path().join("window.mcap");
    bag_ok([
        "filter".as_ref(),
        input.as_os_str(),
        out2.as_os_str(),
        "-t".as_ref(),
        "/scan".as_ref(),
        "-t".as_ref(),
        "/imu_data".as_ref(),
        "--start-offset".as_ref(),
        "2.5".as_ref(),
        "--end-offset".as_ref(),
        "7".as_ref(),
    ]);
    let t0 = original.iter().map(|m| m.1).min().expect("messages");
    let want2: Vec<_> = original
        .iter()
        .filter(|m| (t0 + 2_500_000_000..=t0 + 7_000_000_000).contains(&m.1))
        .cloned()
        .collect();
    assert!(!want2.is_empty());
    assert_eq!(payloads(&py, "rosbags", &out2), want2);

    // An unknown topic is an error that names it.
    let bad = bag([
        "filter".as_ref(),
        input.as_os_str(),
        out.as_os_str(),
        "--topic".as_ref(),
        "/nope".as_ref(),
    ]);
    assert_eq!(bad.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("/nope"));
}

fn assert_clean_failure(args: &[&std::ffi::OsStr], names: &str) {
    let out = bag(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(1),
        "bag {args:?}: want exit 1, stderr: {err}"
    );
    assert!(
        err.contains(names),
        "bag {args:?}: error does not name {names:?}: {err}"
    );
    assert!(
        !err.contains("panicked") && !err.contains("RUST_BACKTRACE"),
        "bag {args:?} panicked: {err}"
    );
    assert_eq!(
        err.matches("bag: error: ").count(),
        1,
        "the chain is printed once: {err}"
    );
    assert!(
        err.lines()
            .last()
            .is_some_and(|l| l.starts_with("bag: error: ")),
        "{err}"
    );
}

#[test]
fn bad_input_fails_with_a_clear_error_and_no_panic() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let real_mcap = std::fs::read(office_bag()).expect("office bag");
    let write = |name: &str, bytes: &[u8]| {
        let p = d.join(name);
        std::fs::write(&p, bytes).expect("write fixture");
        p
    };
    let mut cases: Vec<(PathBuf, &str)> = vec![
        (d.join("missing.mcap"), "missing.mcap"),
        (write("empty.mcap", b""), "empty.mcap"),
        (write("empty.db3", b""), "empty.db3"),
        (
            write(
                "magic.mcap",
                b"this is not an MCAP file at all, just text\n",
            ),
            "magic.mcap",
        ),
        (
            write(
                "magic.db3",
                b"neither is this an sqlite3 database........\n",
            ),
            "magic.db3",
        ),
        (
            write("truncated.mcap", &real_mcap[..real_mcap.len() / 2]),
            "truncated.mcap",
        ),
    ];
    let empty_dir = d.join("nothing_here");
    std::fs::create_dir(&empty_dir).expect("mkdir");
    cases.push((empty_dir, "nothing_here"));
    if let Some(shared) = shared_dir() {
        let db3 =
            std::fs::read(shared.join("bags/real/mumble/straight/db3/mumble_imu_lidar_bag_0.db3"))
                .expect("db3");
        cases.push((
            write("truncated.db3", &db3[..db3.len() / 3]),
            "truncated.db3",
        ));
    }
    let out = d.join("out.mcap");
    for (path, name) in &cases {
        let p = path.as_os_str();
        // Reading every message must fail (a truncated file cannot be read to the end).
        assert_clean_failure(&["convert".as_ref(), p, out.as_os_str()], name);
        assert_clean_failure(
            &["echo".as_ref(), p, "/scan".as_ref(), "--json".as_ref()],
            name,
        );
        if *name != "truncated.mcap" && *name != "truncated.db3" {
            assert_clean_failure(&["info".as_ref(), p], name);
        } else {
            // Info may be recoverable from what is left; if it fails, it fails cleanly.
            let o = bag(["info".as_ref(), p]);
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(
                o.status.success() || (o.status.code() == Some(1) && err.contains(*name)),
                "{err}"
            );
            assert!(!err.contains("panicked"), "{err}");
        }
        assert!(
            !out.exists(),
            "no output left behind after a failed convert"
        );
    }
    // Usage errors are clap's (exit 2); the output may never be the input.
    assert_eq!(bag(["frobnicate"]).status.code(), Some(2));
    assert_eq!(
        bag([
            "filter",
            "a.mcap",
            "b.mcap",
            "--start",
            "5",
            "--start-offset",
            "1"
        ])
        .status
        .code(),
        Some(2)
    );
    let same = bag([
        "convert".as_ref(),
        office_bag().as_os_str(),
        office_bag().as_os_str(),
    ]);
    assert_eq!(same.status.code(), Some(1));
    let unknown = bag(["echo".as_ref(), office_bag().as_os_str(), "/nope".as_ref()]);
    assert!(String::from_utf8_lossy(&unknown.stderr).contains("no topic \"/nope\""));
}

#[test]
fn echo_into_a_closed_pipe_ends_quietly() {
    use std::io::{BufRead, BufReader};
    use std::process::{Command, Stdio};
    let mut child = Command::new(env!("CARGO_BIN_EXE_bag"))
        .args([
            "echo".as_ref(),
            office_bag().as_os_str(),
            "/scan".as_ref(),
            "--json".as_ref(),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    let mut line = String::new();
    BufReader::new(child.stdout.take().expect("stdout"))
        .read_line(&mut line)
        .expect("one line");
    assert!(line.starts_with("{\"topic\":\"/scan\",\"log_time_ns\":"));
    let out = child.wait_with_output().expect("wait");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn office_generator_reproduces_the_committed_bag_byte_for_byte() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("office.mcap");
    let n = bag::office_bag::write(&path).expect("generator runs");
    let ours = std::fs::read(&path).expect("generated bag");
    let committed = std::fs::read(office_bag()).expect("bags/office/office.mcap is committed");
    assert_eq!(n, 1954);
    assert!(
        ours == committed,
        "regenerate with `cargo run -p bag --example gen_office -- bags/office/office.mcap`"
    );
    assert!(committed.len() < 4 << 20, "a few MB at most");
}
