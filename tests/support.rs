//! Test support shared by the integration modules: where the Python oracles and the shared fixtures are.
//!
//! A missing oracle or fixture directory makes a test print `SKIP: ...` and return, unless
//! `STE_REQUIRE_ORACLES=1` (set by `scripts/test` and CI), in which case it fails.

use std::path::PathBuf;

/// Root of the repository (the workspace root).
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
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

/// The Python interpreter of the oracle venv: `STE_PYTHON`, else `<repo>/.venv/bin/python`.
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

/// The read-only shared fixture directory: `STE_SHARED_DIR`, else `<repo>/../shared`.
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

/// A path inside the oracle scripts directory `tests/oracles/`.
pub fn oracle(name: &str) -> PathBuf {
    repo_root().join("tests/oracles").join(name)
}
