//! The README's commands, taken from README.md itself. The main job, `cargo run --release`, is the
//! closed-loop demo: run here as the `ste-vln` binary this test build already holds (a second,
//! release build of the whole stack would double CI's build), with the README's arguments; it must
//! reach the water dispenser, tell the story (retrieval, decisions, result) and write an episode
//! bag that the `mcap` package reads. The gate replay line is run as written (with the cargo that
//! runs this test): it must build, replay the bundled bag and print its summary, which guards
//! against e.g. a second binary in the package making `cargo run -p collision_gate` ambiguous.

use std::process::Command;

use crate::support::{oracle, oracles_required, python, repo_root};

#[test]
fn readme_main_job_is_the_demo_and_it_reaches_the_water() {
    let readme = std::fs::read_to_string(repo_root().join("README.md")).expect("README.md");
    let first = readme
        .lines()
        .find(|l| l.starts_with("cargo run"))
        .expect("README.md has a `cargo run` line");
    let args = first
        .strip_prefix("cargo run --release")
        .map(str::trim)
        .filter(|rest| rest.is_empty() || rest.starts_with("-- "))
        .unwrap_or_else(|| {
            panic!("the README's first command is `cargo run --release`, not {first:?}")
        });
    let args: Vec<&str> = args
        .strip_prefix("--")
        .unwrap_or(args)
        .split_whitespace()
        .collect();
    let models = repo_root().join(".cache/models");
    for m in ["all-MiniLM-L6-v2", "efficientnet-lite0"] {
        if !models.join(m).join("model.onnx").is_file() {
            assert!(
                !oracles_required(),
                "{m} absent in {} (STE_REQUIRE_ORACLES=1)",
                models.display()
            );
            println!(
                "SKIP: {m} absent in {} (run scripts/setup)",
                models.display()
            );
            return;
        }
    }
    let out = Command::new(env!("CARGO_BIN_EXE_ste-vln"))
        .args(&args)
        .current_dir(repo_root())
        .output()
        .expect("run the demo");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "the demo failed ({}):\n{stdout}\n{stderr}",
        out.status
    );
    for want in [
        "ste-vln demo: \"I am thirsty, find the water for me\"",
        "coarse retrieval",
        "water dispenser",
        "decision 1: waypoint",
        "arrived: policy chose STOP",
        "result: SUCCESS",
        "collisions 0",
        "episode bag: ",
        "top-down path: ",
    ] {
        assert!(
            stdout.contains(want),
            "the demo's output lacks {want:?}:\n{stdout}"
        );
    }
    let line = |p: &str| {
        stdout
            .lines()
            .find_map(|l| l.strip_prefix(p))
            .unwrap_or_else(|| panic!("no {p:?} line"))
            .to_string()
    };
    let bag_line = line("episode bag: ");
    let (bag, count) = bag_line
        .split_once(" (")
        .expect("episode bag: PATH (N messages)");
    let count: u64 = count
        .trim_end_matches(" messages)")
        .parse()
        .expect("message count");
    let png = std::fs::read(repo_root().join(line("top-down path: "))).expect("the PNG");
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "the path image is a PNG");
    let Some(py) = python() else { return };
    let o = Command::new(py)
        .arg(oracle("bag_inspect.py"))
        .arg(repo_root().join(bag))
        .output()
        .expect("bag_inspect.py");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("bag_inspect JSON");
    assert_eq!(
        v["statistics"]["message_count"].as_u64(),
        Some(count),
        "{v}"
    );
    let topics: Vec<&str> = v["channels"]
        .as_array()
        .expect("channels")
        .iter()
        .filter_map(|c| c["topic"].as_str())
        .collect();
    for t in ["/cmd_vel", "/odom", "/scan", "/tf"] {
        assert!(topics.contains(&t), "the episode bag lacks {t}: {topics:?}");
    }
}

#[test]
fn readme_main_job_runs_and_prints_its_summary() {
    let readme = std::fs::read_to_string(repo_root().join("README.md")).expect("README.md");
    let cmd = readme
        .lines()
        .find(|l| l.starts_with("cargo run ") && l.contains("collision_gate"))
        .expect("README.md names the main job as a `cargo run ... collision_gate` line");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let cmd = cmd.replacen("cargo", &cargo, 1);
    let out = Command::new("sh")
        .args(["-c", &cmd])
        .current_dir(repo_root())
        .output()
        .expect("run the README main job");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "`{cmd}` failed ({}):\n{stdout}\n{stderr}",
        out.status
    );
    for want in ["collision_gate replay ->", "/cmd_vel: pass", "wrote "] {
        assert!(stdout.contains(want), "summary lacks {want:?}:\n{stdout}");
    }
}
