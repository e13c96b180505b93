//! The ste-vln bag tool: the commands behind the `bag` binary, and the office bag generator.
//!
//! Commands ([`run`] dispatches a parsed [`cli::Cli`]):
//! - [`info`]: what `ros2 bag info` shows (text or one JSON object);
//! - [`echo`]: one topic's messages decoded by schema (YAML text or JSON lines);
//! - [`copy`]: `convert` (any bag to rosbag2 MCAP) and `filter` (topics, log-time range);
//! - [`record`] and [`play`]: `ros2 bag record` / `ros2 bag play` over DDS, raw CDR through
//!   [`rawdds`] (RustDDS).
//!
//! The bag I/O itself is `ste-rosbag`'s; [`source`] is the one place this crate calls it.
//! [`office`] and [`office_bag`] simulate and write `bags/office/office.mcap`.
//!
//! # Does not
//! - write sqlite3 bags except from `record -s sqlite3` (`convert`/`filter` write MCAP);
//! - offer `bag play`'s `~/pause` / `~/resume` services (space on the terminal pauses).
#![cfg_attr(not(test), deny(clippy::unwrap_used))]
#![deny(missing_docs)]

use std::io::Write;

pub mod cli;
pub mod copy;
pub mod echo;
pub mod info;
pub mod office;
pub mod office_bag;
pub mod play;
pub mod progress;
pub mod rawdds;
pub mod record;
pub mod source;
pub mod text;

/// Runs one parsed command line, writing its output to `out`.
pub fn run(cli: &cli::Cli, out: &mut dyn Write) -> anyhow::Result<()> {
    match &cli.command {
        cli::Command::Info(a) => info::run(a, out),
        cli::Command::Echo(a) => echo::run(a, out),
        cli::Command::Convert(a) => copy::run_convert(a, out),
        cli::Command::Filter(a) => copy::run_filter(a, out),
        cli::Command::Record(a) => record::run(a, out),
        cli::Command::Play(a) => play::run(a, out),
    }
}

/// True when the error is a write to a closed pipe (the reader went away: not a failure).
pub fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}
