//! `sim run` live over DDS, each test inside a private network namespace of its own, with rclpy
//! peers (`tests/oracles/*.py` of this package):
//! - the real `collision_gate` (params/leo.yaml, use_sim_time:=true) between a forward command
//!   on `/cmd_vel_nav` and the simulated base: the robot moves, the gate stops it short of the
//!   corridor's east wall, 0 collisions (`sim_run_gate.py`);
//! - every topic of the Leo's table with its type, QoS, frame and size, `/clock`, a late
//!   `/tf_static`, no `/cmd_vel` timeout, a NaN `/cmd_vel` dropped and zeroed, `--duration`
//!   (`sim_run_topics.py`).
//!
//! The gate binary comes from the shared target directory (`cargo build -p collision_gate`;
//! `cargo test --workspace` builds it). `STE_PYTHON` names the oracle interpreter (default
//! `.venv/bin/python`); with `STE_REQUIRE_ORACLES=1` a missing peer fails instead of skipping.

use std::path::{Path, PathBuf};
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

/// One live run at a time: two simulators, a gate and two Python peers at once on a 2-core
/// machine would only measure the machine.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn sim() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_sim"))
}

/// `collision_gate` next to `sim` in the target directory.
fn gate() -> Option<PathBuf> {
    let p = sim().with_file_name(format!("collision_gate{}", std::env::consts::EXE_SUFFIX));
    if p.is_file() {
        Some(p)
    } else {
        skip(&format!(
            "{} is missing: build it with `cargo build -p collision_gate`",
            p.display()
        ));
        None
    }
}

/// Runs `oracles/<script>` with `args` under rclpy inside a fresh network namespace (loopback
/// with multicast, no ROS_DOMAIN_ID); None (after printing SKIP) when rclpy or `unshare -n` is
/// unavailable.
fn run_oracle(script: &str, args: &[&Path]) -> Option<String> {
    let _one = ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let py = std::env::var_os("STE_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join(".venv/bin/python"));
    let has_rclpy = Command::new(&py)
        .args(["-c", "import rclpy, rosgraph_msgs.msg, cyclonedds"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !has_rclpy {
        skip("rclpy (with rosgraph_msgs) or cyclonedds not importable from the oracle venv");
        return None;
    }
    // root: a network namespace alone; otherwise inside a user namespace of our own
    let Some(flag) = ["-n", "-rn"].into_iter().find(|f| {
        Command::new("unshare")
            .args([*f, "true"])
            .output()
            .is_ok_and(|o| o.status.success())
    }) else {
        skip("cannot create a network namespace (unshare -n or -rn)");
        return None;
    };
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/oracles")
        .join(script);
    let o = Command::new("unshare")
        .args([
            flag,
            "sh",
            "-c",
            "ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo; exec \"$@\"",
            "sh",
        ])
        .arg(&py)
        .arg(script)
        .args(args)
        .env_remove("ROS_DOMAIN_ID")
        .env("RUST_LOG", "info")
        .output()
        .expect("run unshare");
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{out}\n--- stderr ---\n{err}");
    println!("{out}");
    Some(out)
}

fn office() -> PathBuf {
    root().join("nodes/sim/worlds/office.yaml")
}

/// Issue 12's "done when": `sim run` drives the real `collision_gate` over DDS in a private
/// network namespace. 0.25 m/s forward toward the corridor's east wall, 2.1 m ahead: the gate
/// passes it, then stops the robot before contact; 0 collisions in the summary.
#[test]
fn gate_stops_the_simulated_leo_before_the_wall() {
    let Some(gate) = gate() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let summary = dir.path().join("summary.json");
    let leo = root().join("params/leo.yaml");
    let Some(out) = run_oracle(
        "sim_run_gate.py",
        &[&sim(), &gate, &leo, &office(), &summary, Path::new("2.0")],
    ) else {
        return;
    };
    for k in [
        "ok clock and ground truth",
        "ok gate passes the command",
        "ok moved to",
        "ok gate stopped",
        "ok sim exits 0 on SIGINT",
        "ok summary: collisions 0",
        "PASS",
    ] {
        assert!(out.contains(k), "{k}: {out}");
    }
}

/// The Leo's topics from `sim run` as an independent rclpy subscriber sees them, and the base
/// driver's command handling.
#[test]
fn topics_clock_and_cmd_vel_handling() {
    let dir = tempfile::tempdir().expect("tempdir");
    let summary = dir.path().join("summary.json");
    let Some(out) = run_oracle(
        "sim_run_topics.py",
        &[
            &sim(),
            &office(),
            &summary,
            Path::new("2.0"),
            Path::new("30"),
        ],
    ) else {
        return;
    };
    for k in [
        "ok /scan best effort",
        "ok /odom, /tf",
        "ok colour rgb8 and depth 16UC1",
        "ok /tf_static transient local",
        "ok no /cmd_vel timeout",
        "ok NaN /cmd_vel dropped",
        "ok --duration 30: exit 0",
        "PASS",
    ] {
        assert!(out.contains(k), "{k}: {out}");
    }
}
