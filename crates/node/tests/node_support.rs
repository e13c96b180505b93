//! Helpers of the ste-node integration tests: the oracle venv, the private network namespace.

#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Command, Output};

/// Repository root.
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// True when a missing oracle must fail the test (CI sets `STE_REQUIRE_ORACLES=1`).
pub fn required() -> bool {
    std::env::var("STE_REQUIRE_ORACLES").is_ok_and(|v| v == "1")
}

/// Print `SKIP: why` (or fail under `STE_REQUIRE_ORACLES=1`).
pub fn skip(why: &str) {
    assert!(!required(), "{why} (STE_REQUIRE_ORACLES=1, so this fails)");
    println!("SKIP: {why}");
}

/// The oracle venv's Python with rclpy and cyclonedds importable, else None (after `skip`).
pub fn python() -> Option<PathBuf> {
    let p = std::env::var_os("STE_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join(".venv/bin/python"));
    if !p.exists() {
        skip(&format!("python oracle venv absent at {}", p.display()));
        return None;
    }
    let ok = Command::new(&p)
        .args([
            "-c",
            "import rclpy, cyclonedds, sensor_msgs.msg, nav_msgs.msg, geometry_msgs.msg",
        ])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        skip("rclpy/cyclonedds not importable (pip install -r tests/oracles/requirements.txt)");
        return None;
    }
    Some(p)
}

/// Whether `unshare -n` works here (root or user namespaces), else None (after `skip`).
pub fn netns_ok() -> Option<()> {
    let ok = Command::new("unshare")
        .args(["-n", "sh", "-c", "ip link set lo up"])
        .output()
        .is_ok_and(|o| o.status.success());
    if ok {
        Some(())
    } else {
        skip(
            "cannot create a network namespace (unshare -n; needs root or user namespaces, and iproute2)",
        );
        None
    }
}

/// The peer binary.
pub fn peer() -> String {
    env!("CARGO_BIN_EXE_ste_node_peer").to_string()
}

/// A path in `tests/oracles/`.
pub fn oracle(name: &str) -> String {
    repo_root()
        .join("tests/oracles")
        .join(name)
        .display()
        .to_string()
}

/// Run `argv` inside a fresh private network namespace (loopback with multicast), with `env`.
pub fn in_netns(argv: &[String], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new("unshare");
    c.args([
        "-n",
        "sh",
        "-c",
        "ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo; exec \"$@\"",
        "sh",
    ]);
    c.args(argv);
    c.env_remove("ROS_DOMAIN_ID");
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("running unshare")
}

/// Run and assert success, printing the output.
pub fn run_ok(argv: &[String], env: &[(&str, &str)]) -> String {
    let o = in_netns(argv, env);
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    println!("{out}");
    assert!(
        o.status.success(),
        "failed ({}):\n{out}\n--- stderr ---\n{err}",
        o.status
    );
    out
}
