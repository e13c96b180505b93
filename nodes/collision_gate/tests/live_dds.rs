//! `collision_gate --ros-args --params-file params/leo.yaml` live on DDS against an rclpy peer, inside
//! a private network namespace: passes a clear command, stops for an obstacle, publishes zero on
//! SIGTERM (oracle: `tests/oracles/node_gate_live.py`).

use std::path::PathBuf;
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn skip(why: &str) {
    assert!(
        std::env::var("STE_REQUIRE_ORACLES").map_or(true, |v| v != "1"),
        "{why} (STE_REQUIRE_ORACLES=1, so this fails)"
    );
    println!("SKIP: {why}");
}

#[test]
fn live_gate_passes_stops_and_zeroes_on_sigterm() {
    let py = std::env::var_os("STE_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join(".venv/bin/python"));
    let has_rclpy = Command::new(&py)
        .args(["-c", "import rclpy"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !has_rclpy {
        return skip("rclpy not importable from the oracle venv");
    }
    let netns = Command::new("unshare")
        .args(["-n", "true"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !netns {
        return skip("cannot create a network namespace (unshare -n)");
    }
    let o = Command::new("unshare")
        .args([
            "-n",
            "sh",
            "-c",
            "ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo; exec \"$@\"",
            "sh",
        ])
        .arg(&py)
        .arg(root().join("tests/oracles/node_gate_live.py"))
        .arg(env!("CARGO_BIN_EXE_collision_gate"))
        .arg(root().join("params/leo.yaml"))
        .env_remove("ROS_DOMAIN_ID")
        .output()
        .expect("run unshare");
    let out = String::from_utf8_lossy(&o.stdout);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{out}\n--- stderr ---\n{err}");
    for k in ["ok pass", "ok stop", "ok shutdown zero", "PASS"] {
        assert!(out.contains(k), "{k}: {out}");
    }
}
