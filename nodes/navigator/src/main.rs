//! `navigator`: language command in, YE-KG retrieval and the policy each step, goal poses and
//! velocity intents out.
//!
//! - `navigator --ros-args --params-file params/leo.yaml [-p kg_file:=... -p policy_dir:=...]`:
//!   live on DDS (see `live.rs`).
//! - `navigator replay --input IN.mcap|IN.db3 --output OUT.mcap [--params-file P] [--ros-args ...]`:
//!   the same core over a bag in bag time; byte-identical output on every run.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};

mod bench;
mod live;

#[derive(Parser)]
#[command(
    name = "navigator",
    about = "ste-vln navigator: instruction in, knowledge retrieval and the policy each step, goal poses and velocity intents out",
    after_help = "Example: navigator --ros-args --params-file params/leo.yaml -p kg_file:=data/demo_kg/demo.kg"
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
    /// Run the navigator over a bag (instruction, camera, scan, odometry, TF) in bag time.
    #[command(
        after_help = "Example: navigator replay --input run.mcap --output out.mcap --params-file params/leo.yaml"
    )]
    Replay {
        /// Input bag (.mcap, .db3 or a rosbag2 directory).
        #[arg(long)]
        input: PathBuf,
        /// Output MCAP bag (overwritten).
        #[arg(long)]
        output: PathBuf,
        /// ROS 2 params file with a `navigator: ros__parameters:` block.
        #[arg(long)]
        params_file: Option<PathBuf>,
        /// ROS 2 arguments read as the live node reads them: `--ros-args [-p key:=value] ...`.
        #[arg(
            trailing_var_arg = true,
            allow_hyphen_values = true,
            value_name = "--ros-args ..."
        )]
        ros_args: Vec<String>,
    },
    /// Time the core on synthetic inputs (BENCHMARKS.md; build with --release).
    Bench {
        /// Instructions to time.
        #[arg(long, default_value_t = 20)]
        runs: usize,
        /// ROS 2 params file with a `navigator: ros__parameters:` block.
        #[arg(long)]
        params_file: Option<PathBuf>,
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
            ste_node::init_tracing(None);
            let mut args = if ros_args.is_empty() {
                ste_node::RosArgs::default()
            } else {
                ste_node::RosArgs::parse(ros_args).context("parsing --ros-args")?
            };
            if let Some(unexpected) = args.program.first() {
                anyhow::bail!(
                    "unexpected argument `{unexpected}` (ROS arguments follow `--ros-args`)"
                );
            }
            if let Some(p) = params_file {
                args.params_files.insert(0, p);
            }
            let params = navigator::params::from_ros_args(&args).context("navigator parameters")?;
            let nav = navigator::setup::navigator(&params).context("navigator start-up")?;
            let summary = navigator::replay::replay(&input, &output, &params, nav)
                .with_context(|| format!("replaying {}", input.display()))?;
            println!("{summary}");
            Ok(ExitCode::SUCCESS)
        }
        Some(Command::Bench { runs, params_file }) => {
            let mut args = ste_node::RosArgs::default();
            if let Some(p) = params_file {
                args.params_files.push(p);
            }
            let params = navigator::params::from_ros_args(&args).context("navigator parameters")?;
            bench::run(&params, runs.max(1))?;
            Ok(ExitCode::SUCCESS)
        }
        None => {
            let args = ste_node::RosArgs::parse(cli.ros_args).context("parsing --ros-args")?;
            ste_node::init_tracing(args.log_level);
            live::run(args)?;
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("navigator: error: {e:#}");
            ExitCode::from(2)
        }
    }
}
