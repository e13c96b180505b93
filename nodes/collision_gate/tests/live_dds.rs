//! `collision_gate --ros-args --params-file params/leo.yaml` live on DDS against rclpy (and Cyclone
//! DDS for `/collision_gate/state`), each test inside a private network namespace of its own:
//! pass, stop, zero on SIGTERM (`tests/oracles/node_gate_live.py`); an obstacle ahead within one scan
//! period, state and diagnostics, stale scan (`node_gate_dds.py`); the navigator's iceoryx2 intent,
//! its `kill -9` and its silence (`node_gate_intent.py`).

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

/// One oracle at a time: each one times the gate to a control period (50 ms), and four gates,
/// four Python peers and their DDS discovery at once on a 2-core CI machine delayed a tick past it.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// `program` to run inside a fresh network namespace (loopback with multicast, no ROS_DOMAIN_ID);
/// None (after printing SKIP) when `unshare -n` is unavailable.
fn in_netns(program: &std::path::Path) -> Option<Command> {
    let netns = Command::new("unshare")
        .args(["-n", "true"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !netns {
        skip("cannot create a network namespace (unshare -n)");
        return None;
    }
    let mut cmd = Command::new("unshare");
    cmd.args([
        "-n",
        "sh",
        "-c",
        "ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo; exec \"$@\"",
        "sh",
    ])
    .arg(program)
    .env_remove("ROS_DOMAIN_ID");
    Some(cmd)
}

/// Runs `tests/oracles/<script>` with `args` under rclpy inside a fresh network namespace; None
/// (after printing SKIP) when rclpy or `unshare -n` is unavailable.
fn run_oracle(script: &str, args: &[PathBuf]) -> Option<String> {
    // A failed oracle poisons the lock; the next one still runs.
    let _one = ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let py = std::env::var_os("STE_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join(".venv/bin/python"));
    let has_rclpy = Command::new(&py)
        .args(["-c", "import rclpy, cyclonedds"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !has_rclpy {
        skip("rclpy or cyclonedds not importable from the oracle venv");
        return None;
    }
    let mut cmd = in_netns(&py)?;
    let o = cmd
        .arg(root().join("tests/oracles").join(script))
        .args(args)
        .output()
        .expect("run unshare");
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{out}\n--- stderr ---\n{err}");
    println!("{out}");
    Some(out)
}

fn gate() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_collision_gate"))
}

fn leo() -> PathBuf {
    root().join("params/leo.yaml")
}

#[test]
fn live_gate_passes_stops_and_zeroes_on_sigterm() {
    let Some(out) = run_oracle("node_gate_live.py", &[gate(), leo()]) else {
        return;
    };
    for k in ["ok pass", "ok stop", "ok shutdown zero", "PASS"] {
        assert!(out.contains(k), "{k}: {out}");
    }
}

/// `enable_stamped_cmd_vel` (Nav2 Jazzy): TwistStamped in on /cmd_vel_nav and out on /cmd_vel.
#[test]
fn live_gate_stamped_in_and_out() {
    let stamped = PathBuf::from("stamped");
    let Some(out) = run_oracle("node_gate_live.py", &[gate(), leo(), stamped]) else {
        return;
    };
    for k in [
        "ok pass",
        "ok stop",
        "ok shutdown zero",
        "ok stamped in and out",
        "PASS",
    ] {
        assert!(out.contains(k), "{k}: {out}");
    }
}

/// Issue 4's DDS check: rclpy publishes /scan best effort at 10 Hz and /cmd_vel_nav, reads
/// /cmd_vel: an obstacle appearing ahead (outside the footprint, inside the braking distance) stops
/// forward motion within one scan period; /collision_gate/state and /diagnostics say why; a stale
/// scan gives zero within source_timeout + one control period.
#[test]
fn obstacle_ahead_stops_within_one_scan_period_and_stale_scan_zeroes() {
    let Some(out) = run_oracle("node_gate_dds.py", &[gate(), leo()]) else {
        return;
    };
    for k in [
        "ok pass",
        "ok stop within",
        "ok state STOP `collision",
        "ok diagnostics WARN `collision",
        "ok resume",
        "ok stale scan",
        "PASS",
    ] {
        assert!(out.contains(k), "{k}: {out}");
    }
}

/// The navigator's iceoryx2 intent across processes (`collision_gate_peer intents`): passes gated;
/// `kill -9` of the sender → zero and `navigator_dead`; a new heartbeat-only sender revives it;
/// silence → zero within navigator_timeout + one control period and `navigator_silent`.
#[test]
fn navigator_intent_passes_and_death_or_silence_zeroes() {
    let peer = PathBuf::from(env!("CARGO_BIN_EXE_collision_gate_peer"));
    let Some(out) = run_oracle("node_gate_intent.py", &[gate(), peer, leo()]) else {
        return;
    };
    for k in [
        "ok intent passes gated",
        "ok kill -9: zero",
        "`navigator_dead",
        "ok heartbeat",
        "ok silent: zero",
        "`navigator_silent",
        "PASS",
    ] {
        assert!(out.contains(k), "{k}: {out}");
    }
}

/// `/collision_gate/grid` for RViz and Foxglove: a late transient-local subscriber (Nav2's rviz
/// setting for costmaps) gets the latest grid at once, with the scan's wall and floor in place;
/// `/tf_static` moving the laser forward changes where the same scan puts an obstacle (stop →
/// motion again, and the grid's obstacle cell moves).
#[test]
fn live_grid_latched_and_laser_pose_from_tf_static() {
    let Some(out) = run_oracle("node_gate_tf_grid.py", &[gate(), leo()]) else {
        return;
    };
    for k in [
        "ok late grid",
        "ok stop with the laser",
        "ok /tf_static laser",
        "PASS",
    ] {
        assert!(out.contains(k), "{k}: {out}");
    }
}

/// The DDS latency benchmark (`collision_gate_peer bench`) still runs end to end: a short run
/// must get every sample of every path back (it broke silently once, when
/// `enable_stamped_cmd_vel` came to type the input topic too). No timing is asserted.
#[test]
fn dds_latency_bench_runs_and_loses_nothing() {
    let _one = ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let Some(mut cmd) = in_netns(std::path::Path::new(env!(
        "CARGO_BIN_EXE_collision_gate_peer"
    ))) else {
        return;
    };
    let o = cmd
        .arg("bench")
        .arg(gate())
        .arg(leo())
        .args(["60", "720"])
        .output()
        .expect("run unshare");
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{out}\n--- stderr ---\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let rows: Vec<&str> = out.lines().filter(|l| l.contains("| 60 |")).collect();
    assert_eq!(rows.len(), 5, "five paths of 60 samples: {out}");
    for r in rows {
        assert!(r.trim_end().ends_with("| 0 |"), "samples lost: {r}");
    }
}

/// `ros2 param set` through a real rclpy client: a lower `max_velocity` is applied (the gated
/// `/cmd_vel` drops to it), a start-up parameter and an invalid value are refused with reasons,
/// and the refused set leaves the applied one in force (`tests/oracles/node_gate_params.py`).
#[test]
fn parameter_set_is_applied_or_refused_with_a_reason() {
    let Some(out) = run_oracle("node_gate_params.py", &[gate(), leo()]) else {
        return;
    };
    for k in [
        "ok applied max_velocity 0.1",
        "ok refused scan_topic",
        "ok refused footprint_padding",
        "ok limit kept",
        "PASS",
    ] {
        assert!(out.contains(k), "{k}: {out}");
    }
}

/// A managed node (issue 15): with `autostart:=false` the gate starts unconfigured and commands
/// zero; a real rclpy lifecycle client (the `lifecycle_msgs` services `ros2 lifecycle` and Nav2's
/// lifecycle manager call) configures, activates (the command passes), deactivates (zero again),
/// re-activates and shuts it down, an impossible transition is refused, and
/// `~/transition_event` reports every step (`tests/oracles/node_gate_lifecycle.py`).
#[test]
fn lifecycle_client_configures_activates_deactivates_and_shuts_down_the_gate() {
    let Some(out) = run_oracle("node_gate_lifecycle.py", &[gate(), leo()]) else {
        return;
    };
    for k in [
        "ok unconfigured: /cmd_vel 0",
        "ok configure -> inactive",
        "ok activate -> active, /cmd_vel 0.2",
        "ok activate again refused; deactivate -> inactive, /cmd_vel 0",
        "ok shutdown -> finalized",
        "ok 10 transition events",
        "PASS",
    ] {
        assert!(out.contains(k), "{k}: {out}");
    }
}
