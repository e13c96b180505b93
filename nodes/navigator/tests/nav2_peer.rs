//! `goal_output: nav2` against a ROS 2 peer outside our code (issue 14): `sim run` + the real
//! `collision_gate` + the `navigator` with `-p goal_output:=nav2`, and a stand-in Nav2
//! (tests/oracles/nav2_peer.py): an rclpy `ActionServer` of `nav2_msgs/action/NavigateToPose`
//! (the rclpy package tests/oracles/build_interfaces.py generates from
//! msgs/action/nav2_msgs/NavigateToPose.action) that drives the simulated Leo through the gate's
//! `cmd_vel_nav`, sends feedback and succeeds. Passes when the navigator's goals equal its
//! `/goal_pose`, it goes on after a goal's result, a new instruction and "Stop!" each cancel the
//! outstanding goal, and the simulator counted no collision.
//!
//! `sim` and `collision_gate` come from the target directory beside `navigator`. The run's logs
//! stay in `target/nav2_peer/`.

mod support;

use support::*;

fn sibling(name: &str) -> Option<std::path::PathBuf> {
    let p = navigator_bin().with_file_name(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    if p.is_file() {
        Some(p)
    } else {
        skip(&format!(
            "{} is missing: build it with `cargo build -p {name}`",
            p.display()
        ));
        None
    }
}

#[test]
fn nav2_goals_are_followed_and_cancelled_by_a_new_instruction_and_by_stop() {
    let Some(_) = minilm() else { return };
    let Some(_) = view_model(ste_infer::ViewModel::EfficientNetLite0) else {
        return;
    };
    let Some(py) = python("rclpy, diagnostic_msgs.msg, geometry_msgs.msg, nav_msgs.msg") else {
        return;
    };
    let ok = std::process::Command::new(&py)
        .args(["-c", "import rclpy.action, nav2_msgs.action"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        skip(
            "the venv has no rclpy package for nav2_msgs: run scripts/setup \
             (tests/oracles/build_interfaces.py)",
        );
        return;
    }
    let Some(()) = netns_ok() else { return };
    let (Some(sim), Some(gate)) = (sibling("sim"), sibling("collision_gate")) else {
        return;
    };
    let out_dir = navigator_bin()
        .parent()
        .and_then(|d| d.parent())
        .map_or_else(std::env::temp_dir, |t| t.join("nav2_peer"));
    let o = in_netns()
        .arg(py)
        .arg(repo_root().join("tests/oracles/nav2_peer.py"))
        .arg(sim)
        .arg(gate)
        .arg(navigator_bin())
        .arg(repo_root())
        .arg(&out_dir)
        .env("RUST_LOG", "info")
        .output()
        .expect("run tests/oracles/nav2_peer.py");
    let out = String::from_utf8_lossy(&o.stdout);
    let err = String::from_utf8_lossy(&o.stderr);
    let log = |n: &str| {
        let s = std::fs::read_to_string(out_dir.join(format!("{n}.log"))).unwrap_or_default();
        let tail: Vec<&str> = s.lines().rev().take(30).collect();
        tail.into_iter().rev().collect::<Vec<_>>().join("\n")
    };
    assert!(
        o.status.success() && out.contains("nav2: OK"),
        "nav2_peer failed ({}):\n{out}\n--- stderr ---\n{err}\n--- navigator.log (tail) ---\n{}\n--- sim.log (tail) ---\n{}",
        o.status,
        log("navigator"),
        log("sim")
    );
    println!("{}", out.trim());
}
