//! `bag record` and `bag play` against real rclpy (Fast DDS) peers, each run inside a private
//! network namespace (`unshare -n`, loopback with multicast). The Python scripts in
//! `tests/oracles/bag_record_rclpy.py` and `bag_play_rclpy.py` drive the peers and check the
//! bags with `rosbags` and `mcap-ros2-support`. They skip (printing `SKIP:`) without the venv
//! or network namespaces, unless `STE_REQUIRE_ORACLES=1`.

mod support;

use std::process::Command;

fn netns_ok() -> bool {
    let ok = Command::new("unshare")
        .args(["-n", "sh", "-c", "ip link set lo up"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        assert!(
            !support::oracles_required(),
            "cannot create a network namespace (STE_REQUIRE_ORACLES=1, so this fails)"
        );
        println!(
            "SKIP: cannot create a network namespace (unshare -n needs root or user namespaces)"
        );
    }
    ok
}

fn rclpy_ok(py: &std::path::Path) -> bool {
    let ok = Command::new(py)
        .args(["-c", "import rclpy, sensor_msgs.msg, rosbags, mcap_ros2"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        assert!(
            !support::oracles_required(),
            "rclpy/rosbags/mcap_ros2 not importable (STE_REQUIRE_ORACLES=1, so this fails)"
        );
        println!("SKIP: rclpy/rosbags/mcap_ros2 not importable in the oracle venv");
    }
    ok
}

/// Run an oracle script inside a fresh network namespace; assert it passes.
fn oracle(script: &str, args: &[&str]) {
    let Some(py) = support::python() else { return };
    if !netns_ok() || !rclpy_ok(&py) {
        return;
    }
    let script = support::repo_root().join("tests/oracles").join(script);
    let out = Command::new("unshare")
        .args([
            "-n",
            "sh",
            "-c",
            "ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo; exec \"$@\"",
            "sh",
        ])
        .arg(&py)
        .arg(&script)
        .args(args)
        .env_remove("ROS_DOMAIN_ID")
        .env("PYTHONUNBUFFERED", "1")
        .output()
        .expect("running unshare");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    println!("{stdout}");
    assert!(
        out.status.success(),
        "{} {args:?} failed ({}):\n{stdout}\n--- stderr ---\n{stderr}",
        script.display(),
        out.status
    );
}

const BAG: &str = env!("CARGO_BIN_EXE_bag");

#[test]
fn record_scan_1khz_and_images_30hz_nothing_lost() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rec");
    oracle(
        "bag_record_rclpy.py",
        &["rates", BAG, out.to_str().unwrap()],
    );
}

#[test]
fn record_sqlite3_split_by_duration() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rec");
    oracle(
        "bag_record_rclpy.py",
        &["sqlite", BAG, out.to_str().unwrap()],
    );
}

#[test]
fn record_sigterm_closes_the_bag() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rec");
    oracle(
        "bag_record_rclpy.py",
        &["sigterm", BAG, out.to_str().unwrap()],
    );
}

#[test]
fn play_into_rclpy_with_recorded_timing_qos_and_clock() {
    let dir = tempfile::tempdir().unwrap();
    oracle(
        "bag_play_rclpy.py",
        &["timing", BAG, dir.path().to_str().unwrap()],
    );
}

#[test]
fn record_play_record_round_trip_is_byte_identical() {
    let dir = tempfile::tempdir().unwrap();
    oracle(
        "bag_play_rclpy.py",
        &["roundtrip", BAG, dir.path().to_str().unwrap()],
    );
}
