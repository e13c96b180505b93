//! `collision_gate`: the only writer of `/cmd_vel`.
//!
//! - `collision_gate --ros-args [--params-file P] [-p k:=v] [-r a:=b]`: live on DDS (the shared
//!   runtime `ste_node::live` running the codec `collision_gate::node::GateNode`).
//! - `collision_gate replay --input IN.mcap --output OUT.mcap [--params-file P] [--ros-args ...]`:
//!   the same core over a bag in bag time.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "collision_gate",
    about = "ste-vln collision gate: the only writer of /cmd_vel"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// ROS 2 arguments for the live node (`--ros-args ...`).
    #[arg(trailing_var_arg = true, allow_hyphen_values = true, hide = true)]
    ros_args: Vec<String>,
}

#[derive(Subcommand)]
enum Command {
    /// Run the gate over a bag's /scan, odometry and command topics in bag time.
    Replay {
        /// Input bag (.mcap, .db3 or a rosbag2 directory).
        #[arg(long)]
        input: PathBuf,
        /// Output MCAP bag (overwritten).
        #[arg(long)]
        output: PathBuf,
        /// ROS 2 params file with a `collision_gate: ros__parameters:` block.
        #[arg(long)]
        params_file: Option<PathBuf>,
        /// ROS 2 arguments read as the live node reads them, after `--params-file`:
        /// `--ros-args [--params-file P] [-p key:=value] [-r from:=to]` (`-r` renames topics).
        #[arg(
            trailing_var_arg = true,
            allow_hyphen_values = true,
            value_name = "--ros-args ..."
        )]
        ros_args: Vec<String>,
    },
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Some(Command::Replay {
            input,
            output,
            params_file,
            ros_args,
        }) => {
            // the same loader as the live node: `--params-file` first, then the ROS arguments
            let mut args = ste_node::RosArgs::parse(ros_args).context("parsing --ros-args")?;
            if let Some(unexpected) = args.program.first() {
                anyhow::bail!(
                    "unexpected argument `{unexpected}` (ROS arguments follow `--ros-args`)"
                );
            }
            if let Some(p) = params_file {
                args.params_files.insert(0, p);
            }
            let summary = collision_gate::replay::replay(&args, &input, &output)
                .with_context(|| format!("replaying {}", input.display()))?;
            println!("{summary}");
            Ok(ExitCode::SUCCESS)
        }
        None => {
            // live DDS mode (ste-node): `collision_gate --ros-args ...`
            let args = ste_node::RosArgs::parse(cli.ros_args).context("parsing --ros-args")?;
            ste_node::live::run::<collision_gate::node::GateNode>(args)?;
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if cli.command.is_none() {
        // live: fmt to stderr plus the /rosout bridge, level from RUST_LOG or --log-level
        let level = ste_node::RosArgs::parse(cli.ros_args.clone())
            .ok()
            .and_then(|a| a.log_level);
        ste_node::init_tracing(level);
    } else {
        tracing_subscriber::fmt()
            .with_env_filter(
                tracing_subscriber::EnvFilter::try_from_default_env()
                    .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
            )
            .with_writer(std::io::stderr)
            .init();
    }
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("collision_gate: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
