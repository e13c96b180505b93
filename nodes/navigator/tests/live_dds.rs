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

/// A managed node (issue 15): with `autostart:=false` the navigator starts unconfigured and
/// refuses instructions; a real rclpy lifecycle client configures and activates it (the
/// instruction is taken), deactivates it mid-task (the task stops, zero intent), and
/// `~/transition_event` reports every step (tests/oracles/nav_lifecycle.py).
#[test]
fn lifecycle_client_activates_and_deactivates_the_navigator() {
    let Some(_) = minilm() else { return };
    let Some(py) = python("rclpy, lifecycle_msgs.srv, sensor_msgs.msg, diagnostic_msgs.msg") else {
        return;
    };
    let Some(()) = netns_ok() else { return };
    let o = in_netns()
        .arg(py)
        .arg(repo_root().join("tests/oracles/nav_lifecycle.py"))
        .arg(navigator_bin())
        .arg(repo_root().join("params/leo.yaml"))
        .arg(demo_kg())
        .env("RUST_LOG", "info")
        .output()
        .expect("run tests/oracles/nav_lifecycle.py");
    let out = String::from_utf8_lossy(&o.stdout);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.success() && out.contains("nav_lifecycle: OK"),
        "nav_lifecycle failed ({}):\n{out}\n--- stderr ---\n{err}",
        o.status
    );
    for k in [
        "ok unconfigured: instruction refused",
        "ok configure, activate -> active; instruction taken",
        "ok deactivate -> inactive: task stopped, /cmd_vel_nav zero",
        "ok 6 transition events",
    ] {
        assert!(out.contains(k), "{k}: {out}");
    }
}
