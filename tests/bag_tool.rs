//! The office fixture bag (`bags/office/office.mcap`, written by `nodes/bag`'s generator) as
//! `rosbags` and `mcap-ros2-support` read it (oracle `tests/oracles/bag_tool_office.py`): topics,
//! counts, QoS, frames, and the timeline `bags/README.md` promises to the replay tests.
//! (The byte-for-byte reproducibility test and the CLI tests are in `nodes/bag/tests/cli.rs`.)

use std::process::Command;

use crate::support;

const START_NS: u64 = 1_767_225_600_000_000_000;

fn secs(v: &serde_json::Value, key: &str) -> f64 {
    (v[key].as_u64().expect("a time") - START_NS) as f64 / 1e9
}

fn f(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} is a number in {v}"))
}

#[test]
fn office_bag_reads_in_rosbags_and_keeps_its_timeline() {
    let Some(py) = support::python() else { return };
    let bag = support::repo_root().join("bags/office/office.mcap");
    let out = Command::new(&py)
        .arg(support::oracle("bag_tool_office.py"))
        .arg(&bag)
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "oracle failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let o: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");

    // Topics, counts, types, QoS, as rosbags sees them; every message decodes in mcap-ros2-support.
    let counts = [
        ("/scan", 300),
        ("/odom", 601),
        ("/tf", 601),
        ("/tf_static", 1),
        ("/cmd_vel_nav", 451),
    ];
    for (topic, n) in counts {
        assert_eq!(o["counts"][topic].as_u64(), Some(n), "{topic}");
    }
    assert_eq!(o["mcap_ros2_decoded"].as_u64(), Some(1954));
    assert_eq!(o["types"]["/scan"], "sensor_msgs/msg/LaserScan");
    assert_eq!(o["types"]["/odom"], "nav_msgs/msg/Odometry");
    assert_eq!(o["types"]["/cmd_vel_nav"], "geometry_msgs/msg/Twist");
    assert_eq!(o["qos"]["/scan"]["reliability"], "BEST_EFFORT");
    assert_eq!(o["qos"]["/tf_static"]["durability"], "TRANSIENT_LOCAL");

    // The LiDAR: YDLIDAR G6-like, ±106°, 425 beams 0.5° apart, 0.01–64 m, 10 Hz, laser_frame.
    let scans = o["scans"].as_array().expect("scans");
    for s in scans {
        assert_eq!(s["beams"].as_u64(), Some(425));
        assert_eq!(s["frame_id"], "laser_frame");
        assert!((f(s, "angle_min") + 1.85).abs() < 1e-6 && (f(s, "angle_max") - 1.85).abs() < 1e-6);
        assert!((f(s, "angle_increment").to_degrees() - 0.5).abs() < 1e-4);
        assert!((f(s, "range_min") - 0.01).abs() < 1e-6 && f(s, "range_max") == 64.0);
    }
    for pair in scans.windows(2) {
        assert!(
            (secs(&pair[1], "stamp_ns") - secs(&pair[0], "stamp_ns") - 0.1).abs() < 1e-6,
            "10 Hz"
        );
    }

    // Timeline (scan stamps): 0-3 s nothing within 3 m ahead (±10°); 3-8 s the box, 0.295 m ahead
    // of the laser once the robot has stopped (ranges carry σ = 1 cm noise; the minimum over the
    // cone is a little lower); from 8 s clear again until the turn.
    for s in scans {
        let t = secs(s, "stamp_ns");
        let ahead = f(s, "ahead_min");
        if t < 3.0 || (8.0..17.0).contains(&t) {
            assert!(ahead > 3.0, "t = {t}: {ahead} m ahead, want clear");
        } else if (3.2..8.0).contains(&t) {
            assert!(
                (0.24..0.30).contains(&ahead),
                "t = {t}: box at {ahead} m, want ~0.295 m"
            );
        }
    }

    // Odometry: held still from 3.2 s to 8 s while /cmd_vel_nav keeps asking for 0.2 m/s.
    for od in o["odom"].as_array().expect("odom") {
        let t = secs(od, "stamp_ns");
        assert_eq!(od["frame_id"], "odom");
        assert_eq!(od["child_frame_id"], "base_footprint");
        if (3.2..8.0).contains(&t) {
            assert_eq!(f(od, "v"), 0.0, "t = {t}");
            assert!(
                (f(od, "x") - 0.58).abs() < 0.005,
                "t = {t}: x = {}",
                f(od, "x")
            );
        }
        if t >= 29.0 {
            assert!(
                f(od, "y") > 1.2 + 0.352
                    && (f(od, "yaw") - std::f64::consts::FRAC_PI_2).abs() < 0.02
            );
        }
    }
    for c in o["cmd"].as_array().expect("cmd") {
        let t = secs(c, "log_time_ns");
        if t < 8.0 {
            assert_eq!(f(c, "v"), 0.2, "t = {t}");
        }
        if t >= 28.5 {
            assert_eq!((f(c, "v"), f(c, "w")), (0.0, 0.0));
        }
    }

    // Static frames of the Leo: base_link 0.0354 m above base_footprint, the laser at
    // (0.285, -0.002, 0.195) m in base_link.
    let tf = o["tf_static"].as_array().expect("tf_static");
    assert_eq!(tf.len(), 2);
    assert_eq!(tf[1]["parent"], "base_link");
    assert_eq!(tf[1]["child"], "laser_frame");
    assert_eq!(tf[1]["xyz"], serde_json::json!([0.285, -0.002, 0.195]));
}
