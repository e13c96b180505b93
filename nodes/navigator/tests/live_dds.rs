//! The live navigator against a real rclpy + Fast DDS peer in a private network namespace
//! (tests/oracles/nav_live.py): instruction → panorama → goal pose → driving; bad input, a stale
//! camera, preemption, "Stop!", SIGTERM.

mod support;

use support::*;

#[test]
fn live_instruction_to_motion_with_rclpy() {
    let Some(_) = minilm() else { return };
    let Some(py) = python("rclpy, sensor_msgs.msg, nav_msgs.msg, diagnostic_msgs.msg") else {
        return;
    };
    let Some(()) = netns_ok() else { return };
    let o = in_netns()
        .arg(py)
        .arg(repo_root().join("tests/oracles/nav_live.py"))
        .arg(navigator_bin())
        .arg(repo_root().join("params/leo.yaml"))
        .arg(demo_kg())
        .env("RUST_LOG", "info")
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.success() && out.contains("nav_live: OK"),
        "nav_live failed ({}):\n{out}\n--- stderr ---\n{err}",
        o.status
    );
}
