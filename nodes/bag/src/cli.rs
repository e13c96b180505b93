//! Command-line flags of `bag`, parsed as written (clap), then validated by each command.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

/// The ste-vln bag tool: inspect, print, convert and filter rosbag2 bags (MCAP and sqlite3).
///
/// BAG may be a `.mcap` file, a `.db3` file, or a rosbag2 directory (with or without
/// `metadata.yaml`). Times are in nanoseconds since the Unix epoch (log time, when the bag
/// recorded the message). Every command has `--json` for machine-readable output on stdout.
/// Progress bars go to stderr and are off when stderr is not a terminal. Errors name the file and
/// the cause, and exit with status 1 (2 for bad flags).
#[derive(Debug, Parser)]
#[command(name = "bag", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// What `ros2 bag info` shows: files, storage, duration, start and end, message count, and per
    /// topic its type, count, serialization format and offered QoS.
    ///
    /// With --json, one object: {path, storage, files: [{path, size}], duration_ns, start_ns,
    /// end_ns, message_count, topics: [{name, type, count, serialization_format,
    /// offered_qos_profiles, type_description_hash}]}.
    Info(InfoArgs),
    /// Print the messages of one topic, decoded from the bag's schema (or ste-msgs' definition
    /// when the bag has none), as YAML like `ros2 topic echo`, separated by `---`.
    ///
    /// With --json, one object per line: {"topic", "log_time_ns", "msg"} with ROS field names;
    /// byte arrays are arrays of integers and non-finite floats the strings "NaN", "Infinity",
    /// "-Infinity".
    Echo(EchoArgs),
    /// Convert a bag (a `.db3`, a rosbag2 directory, or an MCAP) into one rosbag2 MCAP file:
    /// every payload and timestamp is copied byte for byte; schemas come from the bag or else from
    /// ste-msgs' known definitions.
    Convert(ConvertArgs),
    /// Copy the messages of some topics and/or a log-time range into a new rosbag2 MCAP file.
    ///
    /// A message is kept when its topic is one of the --topic values (all topics when none is
    /// given) and its log time t satisfies start <= t <= end (both inclusive).
    Filter(FilterArgs),
}

/// `bag info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// The bag.
    pub bag: PathBuf,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `bag echo`.
#[derive(Debug, Args)]
pub struct EchoArgs {
    /// The bag.
    pub bag: PathBuf,
    /// Topic name, e.g. /scan.
    pub topic: String,
    /// Print at most N messages.
    #[arg(long, short = 'n', value_name = "N")]
    pub limit: Option<u64>,
    /// One JSON object per line instead of YAML text.
    #[arg(long)]
    pub json: bool,
    /// Text only: cut strings and arrays after N elements (0: never cut).
    #[arg(long, value_name = "N", default_value_t = 128)]
    pub truncate_length: usize,
    /// Text only: print array lengths instead of their elements.
    #[arg(long)]
    pub no_arr: bool,
    /// Skip messages logged before this time (ns since epoch, inclusive).
    #[arg(long, value_name = "NS")]
    pub start: Option<u64>,
    /// Skip messages logged after this time (ns since epoch, inclusive).
    #[arg(long, value_name = "NS")]
    pub end: Option<u64>,
}

/// `bag convert`.
#[derive(Debug, Args)]
pub struct ConvertArgs {
    /// Input bag: `.db3`, rosbag2 directory or `.mcap`.
    pub input: PathBuf,
    /// Output MCAP file (replaced if it exists; never the input).
    pub output: PathBuf,
    /// Print a JSON summary object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `bag filter`.
#[derive(Debug, Args)]
pub struct FilterArgs {
    /// Input bag: `.db3`, rosbag2 directory or `.mcap`.
    pub input: PathBuf,
    /// Output MCAP file (replaced if it exists; never the input).
    pub output: PathBuf,
    /// Keep this topic (repeat for more; default: every topic).
    #[arg(long = "topic", short = 't', value_name = "TOPIC")]
    pub topics: Vec<String>,
    /// Keep messages logged at or after this time, ns since the Unix epoch.
    #[arg(long, value_name = "NS", conflicts_with = "start_offset")]
    pub start: Option<u64>,
    /// Keep messages logged at or before this time, ns since the Unix epoch.
    #[arg(long, value_name = "NS", conflicts_with = "end_offset")]
    pub end: Option<u64>,
    /// Keep messages logged at or after the bag's first log time plus this many seconds.
    #[arg(long, value_name = "SECONDS")]
    pub start_offset: Option<f64>,
    /// Keep messages logged at or before the bag's first log time plus this many seconds.
    #[arg(long, value_name = "SECONDS")]
    pub end_offset: Option<f64>,
    /// Print a JSON summary object instead of text.
    #[arg(long)]
    pub json: bool,
}
