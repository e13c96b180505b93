//! `bag`: the ste-vln bag tool (`bag info|echo|convert|filter`, see `bag --help`).
//!
//! Parses the flags, runs the command, prints an error chain once (`bag: error: ...`) and exits 1
//! on failure (clap exits 2 on bad flags). A closed stdout (`bag echo ... | head`) ends quietly.

use std::io::{BufWriter, Write};
use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = bag::cli::Cli::parse();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    let stdout = std::io::stdout();
    let mut out = BufWriter::new(stdout.lock());
    let result = bag::run(&cli, &mut out).and_then(|()| out.flush().map_err(Into::into));
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if bag::is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("bag: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
