//! Test support for the bag tool's tests: the built `bag` binary, the Python oracles, the shared
//! fixtures, with the workspace's SKIP rules (`tests/support.rs`): a missing venv or shared dir
//! prints `SKIP: ...` and passes, unless `STE_REQUIRE_ORACLES=1`, which makes it fail.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Root of the repository (two levels above this package).
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// True when missing oracles/fixtures must fail the test instead of skipping it.
pub fn oracles_required() -> bool {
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

/// The oracle venv's Python: `STE_PYTHON`, else `<repo>/.venv/bin/python`.
pub fn python() -> Option<PathBuf> {
    let p = std::env::var_os("STE_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join(".venv/bin/python"));
    if p.exists() {
        Some(p)
    } else {
        missing(&format!("python oracle venv absent at {}", p.display()))
    }
}

/// The read-only shared fixtures: `STE_SHARED_DIR`, else `<repo>/../shared`.
pub fn shared_dir() -> Option<PathBuf> {
    let p = std::env::var_os("STE_SHARED_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join("../shared"));
    if p.is_dir() {
        Some(p)
    } else {
        missing(&format!("shared dir absent at {}", p.display()))
    }
}

/// Runs the built `bag` binary.
pub fn bag<I, S>(args: I) -> Output
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    Command::new(env!("CARGO_BIN_EXE_bag"))
        .args(args)
        .output()
        .expect("the bag binary runs")
}

/// Runs `bag`, asserts success, returns stdout.
pub fn bag_ok<I, S>(args: I) -> String
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    let args: Vec<std::ffi::OsString> = args.into_iter().map(|a| a.as_ref().to_owned()).collect();
    let out = bag(&args);
    assert!(
        out.status.success(),
        "bag {args:?} failed ({}): {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("UTF-8 output")
}

/// Runs an oracle script `tests/oracles/NAME` with `args`, asserts success, returns stdout.
pub fn oracle<I, S>(python: &Path, name: &str, args: I) -> String
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    let out = Command::new(python)
        .arg(repo_root().join("tests/oracles").join(name))
        .args(args)
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "oracle {name} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("UTF-8 oracle output")
}

/// Parses JSON lines.
pub fn json_lines(text: &str) -> Vec<serde_json::Value> {
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("bad JSON line {l:?}: {e}")))
        .collect()
}
