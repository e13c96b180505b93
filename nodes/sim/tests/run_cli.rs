//! `sim run`'s command line, without DDS: the help says the base has no `/cmd_vel` timeout by
//! default, and bad settings are refused before any participant is created (each error names the
//! setting).

use std::process::Command;

fn sim(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_sim"))
        .args(args)
        .env_remove("ROS_DOMAIN_ID")
        .output()
        .expect("run sim")
}

fn office() -> String {
    format!("{}/worlds/office.yaml", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn help_documents_the_leo_base_without_cmd_vel_timeout() {
    let o = sim(&["run", "--help"]);
    assert!(o.status.success());
    let h = String::from_utf8_lossy(&o.stdout);
    for k in [
        "--world",
        "--seed",
        "--start",
        "--rate",
        "--camera-hz",
        "--duration",
        "--summary-json",
        "--cmd-vel-timeout",
        "--ros-args",
        "NO /cmd_vel timeout",
        "use_sim_time",
        "/clock",
    ] {
        assert!(h.contains(k), "`{k}` missing from:\n{h}");
    }
}

#[test]
fn bad_settings_are_refused_with_the_setting_named() {
    let w = office();
    for (args, want) in [
        // 0.1 m from the east wall face (19.95): the 0.704 m footprint overlaps it
        (vec!["--start", "19.8,6,0"], "footprint touches an obstacle"),
        (vec!["--start", "40,6,0"], "outside the world"),
        (vec!["--start", "1,2"], "expected X,Y,YAW"),
        (vec!["--start", "nan,6,0"], "expected X,Y,YAW"),
        (vec!["--rate", "0"], "--rate must be > 0"),
        (vec!["--rate", "inf"], "--rate must be finite"),
        (vec!["--camera-hz", "-1"], "--camera-hz must be >= 0"),
        (vec!["--duration", "0"], "--duration must be > 0"),
        (
            vec!["--cmd-vel-timeout", "0"],
            "--cmd-vel-timeout must be > 0",
        ),
        (vec!["extra"], "unexpected argument"),
    ] {
        let mut a = vec!["run", "--world", w.as_str()];
        a.extend(args.iter().copied());
        let o = sim(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} accepted");
        assert!(err.contains(want), "{args:?}: `{want}` not in {err}");
    }
}

#[test]
fn a_missing_world_names_the_file() {
    let o = sim(&["run", "--world", "/nonexistent/w.yaml"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("/nonexistent/w.yaml"), "{err}");
}
