//! Writes the synthetic office bag (see `bags/README.md` for its timeline):
//!
//! ```text
//! cargo run -p bag --example gen_office -- bags/office/office.mcap
//! ```
//!
//! The output is deterministic: the same bytes on every run (checked by `nodes/bag/tests/cli.rs`).
use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let Some(path) = std::env::args_os().nth(1).map(PathBuf::from) else {
        eprintln!("usage: gen_office OUT.mcap");
        return ExitCode::from(2);
    };
    match bag::office_bag::write(&path) {
        Ok(n) => {
            println!("wrote {n} messages to {}", path.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("gen_office: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
