//! `sim episodes`, `sim eval --json`, `sim eval --record` and `sim tour` end to end; recorded bags
//! and pictures are checked with rosbags and Pillow (`tests/oracles/sim_bag_check.py`).

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn world() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("worlds/office.yaml")
}

fn sim(args: &[&str]) -> (bool, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_sim"))
        .args(args)
        .output()
        .expect("run sim");
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn skip(why: &str) {
    assert!(
        std::env::var("STE_REQUIRE_ORACLES").map_or(true, |v| v != "1"),
        "{why} (STE_REQUIRE_ORACLES=1, so this fails)"
    );
    println!("SKIP: {why}");
}

fn oracle(args: &[&Path]) -> Option<serde_json::Value> {
    let py = std::env::var_os("STE_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join(".venv/bin/python"));
    let ok = Command::new(&py)
        .args(["-c", "import rosbags, PIL, numpy"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        skip("rosbags / Pillow not importable from the oracle venv");
        return None;
    }
    let o = Command::new(&py)
        .arg(root().join("tests/oracles/sim_bag_check.py"))
        .args(args)
        .output()
        .expect("oracle");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    Some(serde_json::from_slice(&o.stdout).expect("oracle json"))
}

#[test]
fn episodes_then_eval_json() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path().to_str().expect("utf8");
    let w = world();
    let w = w.to_str().expect("utf8");
    let (ok, out, err) = sim(&[
        "episodes", "--world", w, "--out", d, "--train", "4", "--val", "3",
    ]);
    assert!(ok, "{out}{err}");
    let val = dir.path().join("val_unseen.jsonl");
    let (ok, out, err) = sim(&[
        "eval",
        "--world",
        w,
        "--episodes",
        val.to_str().expect("utf8"),
        "--json",
    ]);
    assert!(ok, "{out}{err}");
    let lines: Vec<serde_json::Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).expect("json line"))
        .collect();
    assert_eq!(lines.len(), 4, "{out}");
    for l in &lines[..3] {
        for k in [
            "id",
            "instruction",
            "success",
            "oracle_success",
            "spl",
            "ne_m",
            "tl_m",
            "steps",
            "collisions",
            "stop_reason",
        ] {
            assert!(l.get(k).is_some(), "{k} missing in {l}");
        }
        assert_eq!(l["collisions"], 0, "{l}");
        assert_eq!(l["success"], true, "expert failed: {l}");
    }
    let s = &lines[3]["summary"];
    for k in ["episodes", "sr", "osr", "spl", "ne_m", "collisions"] {
        assert!(s.get(k).is_some(), "{k} missing in {s}");
    }
    assert_eq!(s["episodes"], 3);
    assert_eq!(s["sr"], 1.0);
    // Deterministic: a second run prints the same lines.
    let (_, out2, _) = sim(&[
        "eval",
        "--world",
        w,
        "--episodes",
        val.to_str().expect("utf8"),
        "--json",
    ]);
    assert_eq!(out, out2);
}

#[test]
fn eval_record_writes_bag_and_picture() {
    let dir = tempfile::tempdir().expect("tmp");
    let eps = dir.path().join("e.jsonl");
    std::fs::write(
        &eps,
        "{\"id\":\"demo\",\"world\":\"office\",\"seed\":0,\"start\":[14.0,6.0,-1.57],\"instruction\":\"Go to the pantry\",\"goal\":{\"room\":\"pantry\"}}\n",
    )
    .expect("write");
    let rec = dir.path().join("rec");
    let w = world();
    let (ok, out, err) = sim(&[
        "eval",
        "--world",
        w.to_str().expect("utf8"),
        "--episodes",
        eps.to_str().expect("utf8"),
        "--record",
        rec.to_str().expect("utf8"),
        "--camera-hz",
        "1",
    ]);
    assert!(ok, "{out}{err}");
    let bag = rec.join("demo.mcap");
    let png = rec.join("demo.png");
    assert!(bag.exists() && png.exists());
    let Some(v) = oracle(&[&bag, &png]) else {
        return;
    };
    for t in [
        "/scan",
        "/odom",
        "/tf",
        "/tf_static",
        "/camera/camera/color/image_raw",
        "/camera/camera/aligned_depth_to_color/image_raw",
        "/camera/camera/color/camera_info",
        "/cmd_vel",
        "/cmd_vel_nav",
    ] {
        assert!(v["topics"][t].as_u64().unwrap_or(0) > 0, "{t}: {v}");
    }
    assert_eq!(v["types"]["/scan"], "sensor_msgs/msg/LaserScan");
    assert_eq!(v["color"]["encoding"], "rgb8");
    assert_eq!(v["color"]["w"], 640);
    assert_eq!(v["color"]["h"], 480);
    assert!(v["color"]["std"].as_f64().unwrap_or(0.0) > 10.0, "{v}");
    assert_eq!(v["depth"]["encoding"], "16UC1");
    assert!(v["depth"]["valid"].as_f64().unwrap_or(0.0) > 0.5, "{v}");
    assert_eq!(v["k"][0], 615.0);
    assert_eq!(v["scan"]["n"], 425);
    assert_eq!(v["scan"]["frame"], "laser_frame");
    let tf: Vec<&str> = v["tf_static"]
        .as_array()
        .expect("tf_static")
        .iter()
        .filter_map(|x| x.as_str())
        .collect();
    for f in ["base_link", "laser_frame", "camera_color_optical_frame"] {
        assert!(tf.contains(&f), "{tf:?}");
    }
    assert_eq!(v["png"]["mode"], "RGB");
    assert!(v["png"]["w"].as_u64().unwrap_or(0) > 700);
}

#[test]
fn tour_visits_rooms_and_writes_rooms_yaml() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("tour.mcap");
    let w = world();
    let (ok, o, err) = sim(&[
        "tour",
        "--world",
        w.to_str().expect("utf8"),
        "--out",
        out.to_str().expect("utf8"),
        "--camera-hz",
        "0.5",
        "--rooms",
        "corridor",
        "--rooms",
        "pantry",
    ]);
    assert!(ok, "{o}{err}");
    assert!(o.contains("rooms visited: corridor, pantry"), "{o}");
    let rooms = std::fs::read_to_string(dir.path().join("ROOMS.yaml")).expect("ROOMS.yaml");
    assert!(
        rooms.contains("\"pantry\"") && rooms.contains("frame_id: map"),
        "{rooms}"
    );
    let Some(v) = oracle(&[&out]) else {
        return;
    };
    assert!(
        v["topics"]["/camera/camera/color/image_raw"]
            .as_u64()
            .unwrap_or(0)
            >= 10,
        "{v}"
    );
}

#[test]
fn bad_world_names_the_line() {
    let dir = tempfile::tempdir().expect("tmp");
    let p = dir.path().join("w.yaml");
    std::fs::write(
        &p,
        "name: x\nrooms:\n  - name: a\n    polygon: [[0, 0], [1, 0]]\n",
    )
    .expect("w");
    let eps = dir.path().join("e.jsonl");
    std::fs::write(&eps, "").expect("w");
    let (ok, _, err) = sim(&[
        "eval",
        "--world",
        p.to_str().expect("utf8"),
        "--episodes",
        eps.to_str().expect("utf8"),
    ]);
    assert!(!ok);
    assert!(err.contains("w.yaml:3: rooms[0] (a).polygon"), "{err}");
}
