//! Where the Python oracle and the shared data are (the pattern of the root `tests/support.rs`):
//! a missing one prints `SKIP: ...` and the test returns, unless `STE_REQUIRE_ORACLES=1`.

#![allow(dead_code)]

use std::path::PathBuf;
use std::process::Command;

/// The workspace root.
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn oracles_required() -> bool {
    std::env::var("STE_REQUIRE_ORACLES").is_ok_and(|v| v == "1")
}

fn missing(what: &str) -> Option<PathBuf> {
    assert!(
        !oracles_required(),
        "{what} (STE_REQUIRE_ORACLES=1, so this fails)"
    );
    println!("SKIP: {what}");
    None
}

/// `$STE_PYTHON`, else `<repo>/.venv/bin/python`.
pub fn python() -> Option<PathBuf> {
    let p = std::env::var_os("STE_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join(".venv/bin/python"));
    if p.exists() {
        Some(p)
    } else {
        missing(&format!(
            "python oracle venv absent at {} (run scripts/setup)",
            p.display()
        ))
    }
}

/// `$STE_SHARED_DIR`, else `<repo>/../shared`.
pub fn shared_dir() -> Option<PathBuf> {
    let p = std::env::var_os("STE_SHARED_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join("../shared"));
    if p.join("data/real-rgbd").is_dir() {
        Some(p)
    } else {
        missing(&format!(
            "shared data absent at {}/data/real-rgbd",
            p.display()
        ))
    }
}

/// Runs `tests/oracles/vision_oracle.py CMD OUT SHARED`; returns OUT, or None when skipped.
pub fn run_oracle(cmd: &str) -> Option<(tempfile::TempDir, PathBuf)> {
    let py = python()?;
    let shared = shared_dir()?;
    let dir = tempfile::Builder::new()
        .prefix(&format!("ste-vision-{cmd}-"))
        .tempdir()
        .expect("temp dir");
    let script = repo_root().join("tests/oracles/vision_oracle.py");
    let out = Command::new(py)
        .arg(&script)
        .arg(cmd)
        .arg(dir.path())
        .arg(&shared)
        .output()
        .expect("run the oracle");
    assert!(
        out.status.success(),
        "oracle failed: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let p = dir.path().to_path_buf();
    Some((dir, p))
}
