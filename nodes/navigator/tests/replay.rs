//! `navigator replay` over synthetic bags: byte-identical output on every run, and the output
//! checked by an independent reader (rosbags) against the instruction and the Leo's limits.

mod support;

use std::process::Command;

use support::*;

fn replay(input: &std::path::Path, output: &std::path::Path, extra: &[&str]) -> String {
    let params = repo_root().join("params/leo.yaml");
    let mut args: Vec<String> = vec![
        "replay".into(),
        "--input".into(),
        input.display().to_string(),
        "--output".into(),
        output.display().to_string(),
        "--params-file".into(),
        params.display().to_string(),
        "--ros-args".into(),
        "-p".into(),
        format!("kg_file:={}", demo_kg().display()),
    ];
    for e in extra {
        args.push("-p".into());
        args.push((*e).into());
    }
    let o = Command::new(navigator_bin()).args(&args).output().unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(o.status.success(), "navigator replay failed:\n{text}");
    text
}

const FORWARD: &[&str] = &["panorama_mode:=forward", "waypoint_timeout:=2.0"];

#[test]
fn replay_is_byte_identical_and_follows_the_instruction() {
    let Some(_) = minilm() else { return };
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("run.mcap");
    write_run_bag(
        &input,
        12.0,
        2.5,
        "I am thirsty, find the water for me",
        &[],
    );
    // same file name: rosbag2's metadata record names the file
    std::fs::create_dir_all(dir.path().join("a")).unwrap();
    std::fs::create_dir_all(dir.path().join("b")).unwrap();
    let (a, b) = (dir.path().join("a/out.mcap"), dir.path().join("b/out.mcap"));
    let log = replay(&input, &a, FORWARD);
    replay(&input, &b, FORWARD);
    let (ba, bb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert!(ba.len() > 1000);
    if ba != bb {
        let _ = std::fs::copy(&a, std::env::temp_dir().join("nav_replay_a.mcap"));
        let _ = std::fs::copy(&b, std::env::temp_dir().join("nav_replay_b.mcap"));
    }
    assert!(
        ba == bb,
        "two replays of the same bag differ (kept as nav_replay_[ab].mcap in the temp dir)"
    );
    assert!(
        log.contains("knowledge-guided baseline"),
        "the start says the baseline runs:\n{log}"
    );

    let Some(py) = python("rosbags") else { return };
    let o = Command::new(py)
        .arg(repo_root().join("tests/oracles/nav_replay_check.py"))
        .arg(&a)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // the thirsty instruction's knowledge is about the kitchen (DESIGN: demo KG)
    let rooms: Vec<&str> = v["seed_rooms"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r.as_str().unwrap())
        .collect();
    assert!(!rooms.is_empty());
    assert_eq!(rooms[0], "kitchen", "{rooms:?}");
    assert!(v["augmented"].as_str().unwrap().contains("<EVENT>"));
    // decisions every waypoint_timeout: goal poses in odom, ahead and short of the wall
    let goals = v["goals"].as_array().unwrap();
    assert!(goals.len() >= 3, "{v}");
    for (g, f) in goals.iter().zip(v["goal_frames"].as_array().unwrap()) {
        assert_eq!(f, "odom");
        let x = g[0].as_f64().unwrap();
        assert!(x > 0.3 && x < 2.5 - 0.352, "goal {g} inside the wall");
    }
    // states in order: idle, retrieving, observing, deciding, moving, observing ...
    let states: Vec<u64> = v["states"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_u64().unwrap())
        .collect();
    assert_eq!(&states[..5], &[0, 1, 6, 7, 8], "{states:?}");
    // the intent at 20 Hz, within the Leo's limits
    let period = v["intent_period_s"].as_f64().unwrap();
    assert!((period - 0.05).abs() < 1e-6, "{period}");
    assert!(v["max_linear"].as_f64().unwrap() <= 0.26 + 1e-9);
    assert!(v["max_angular"].as_f64().unwrap() <= 0.4 + 1e-9);
    for t in [
        "/goal_pose",
        "/ste_vln/status",
        "/ste_vln/knowledge",
        "/ste_vln/markers",
        "/diagnostics",
        "/instruction",
    ] {
        assert!(v["topics"][t].as_u64().unwrap_or(0) > 0, "no {t}: {v}");
    }
}

#[test]
fn stop_and_preemption_in_replay() {
    let Some(_) = minilm() else { return };
    let Some(py) = python("rosbags") else { return };
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("run.mcap");
    write_run_bag(
        &input,
        8.0,
        3.0,
        "find the sink",
        &[(3.0, "I want to take a nap"), (5.0, "  STOP! ")],
    );
    let out = dir.path().join("o.mcap");
    replay(&input, &out, FORWARD);
    let o = Command::new(py)
        .arg(repo_root().join("tests/oracles/nav_replay_check.py"))
        .arg(&out)
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let msgs: Vec<&str> = v["status_messages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap())
        .collect();
    assert!(
        msgs.iter()
            .any(|m| m.contains("preempted by \"I want to take a nap\"")),
        "{msgs:?}"
    );
    let states: Vec<u64> = v["states"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_u64().unwrap())
        .collect();
    assert_eq!(*states.last().unwrap(), 4, "ends stopped: {states:?}");
}

#[test]
fn bad_parameters_and_missing_kg_refuse_to_start() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("run.mcap");
    write_run_bag(&input, 2.0, 3.0, "find the sink", &[]);
    let run = |p: &[&str]| {
        let mut args = vec![
            "replay".to_string(),
            "--input".into(),
            input.display().to_string(),
            "--output".into(),
            dir.path().join("x.mcap").display().to_string(),
            "--ros-args".into(),
        ];
        for x in p {
            args.push("-p".into());
            args.push((*x).into());
        }
        let o = Command::new(navigator_bin()).args(&args).output().unwrap();
        assert!(!o.status.success());
        String::from_utf8_lossy(&o.stderr).to_string()
    };
    let e = run(&["kg_file:=/nonexistent/x.kg"]);
    assert!(
        e.contains("/nonexistent/x.kg") && e.contains("no such file"),
        "{e}"
    );
    let bad = dir.path().join("bad.kg");
    std::fs::write(&bad, b"not a kg").unwrap();
    let e = run(&[&format!("kg_file:={}", bad.display())]);
    assert!(e.contains(&bad.display().to_string()), "{e}");
    let e = run(&["max_vel_theta:=2.0"]);
    assert!(e.contains("max_vel_theta"), "{e}");
    let e = run(&["goal_output:=teleport"]);
    assert!(e.contains("goal_output"), "{e}");
    let e = run(&[
        "policy_dir:=/nonexistent/policy",
        &format!("kg_file:={}", demo_kg().display()),
    ]);
    assert!(
        e.contains("/nonexistent/policy") && e.contains("no such directory"),
        "{e}"
    );
}

/// `autostart:=false` is applied in replay as live: with no lifecycle manager the navigator stays
/// unconfigured and refuses the instruction (no goal pose, the status says why).
#[test]
fn replay_applies_autostart_false_as_an_unconfigured_navigator() {
    let Some(_) = minilm() else { return };
    let Some(py) = python("rosbags") else { return };
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("run.mcap");
    write_run_bag(&input, 4.0, 3.0, "find the sink", &[]);
    let out = dir.path().join("o.mcap");
    let mut extra = FORWARD.to_vec();
    extra.push("autostart:=false");
    replay(&input, &out, &extra);
    let o = Command::new(py)
        .arg(repo_root().join("tests/oracles/nav_replay_check.py"))
        .arg(&out)
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["goals"].as_array().unwrap().is_empty(), "{v}");
    assert!(
        v["status_messages"].as_array().unwrap().iter().any(|m| m
            .as_str()
            .unwrap()
            .contains("instruction refused: lifecycle state `unconfigured`")),
        "{v}"
    );
}
