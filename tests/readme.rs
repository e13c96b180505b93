//! The README's main-job command, taken from README.md itself and run as written (with the cargo
//! that runs this test): it must build, replay the bundled bag and print its summary. Guards
//! against e.g. a second binary in the package making `cargo run -p collision_gate` ambiguous.

use std::process::Command;

use crate::support::repo_root;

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
