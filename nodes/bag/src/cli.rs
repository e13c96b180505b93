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
    /// Record ROS 2 topics from the DDS graph into a rosbag2 bag, like `ros2 bag record`.
    ///
    /// Topics and types are discovered over DDS (ROS_DOMAIN_ID); each topic is subscribed with
    /// QoS compatible with its publishers (best effort when any is) and their offered QoS is
    /// recorded. Payloads are stored byte for byte. Ctrl-C or SIGTERM stops: everything
    /// already received is written and the files are closed validly.
    ///
    /// Example: bag record /scan /camera/camera/color/image_raw -o run1 --max-bag-duration 60
    Record(RecordArgs),
    /// Publish a bag's messages over DDS in log-time order with their original spacing, with
    /// the QoS recorded in the bag, like `ros2 bag play`.
    ///
    /// Space pauses and resumes (when stdin is a terminal). At the end it prints how far each
    /// publish was from its scheduled time (p50/p99/max).
    ///
    /// Example: bag play bags/office/office.mcap --rate 2 --clock 100 --remap /scan:=/scan_replay
    Play(PlayArgs),
}

/// Storage plugin of `bag record`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum StorageArg {
    /// MCAP files (`.mcap`), zstd chunks.
    Mcap,
    /// sqlite3 files (`.db3`).
    Sqlite3,
}

/// rosbag2 compression mode (zstd).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum CompressionMode {
    /// Compress each storage file when it is closed (`NAME_0.mcap.zstd`).
    File,
    /// Compress each message payload.
    Message,
}

/// `bag record`.
#[derive(Debug, Args)]
pub struct RecordArgs {
    /// Record every topic, including topics that appear later.
    #[arg(short = 'a', long = "all", conflicts_with = "topics")]
    pub all: bool,
    /// Topics to record, e.g. /scan (waited for until a publisher appears).
    #[arg(value_name = "TOPIC")]
    pub topics: Vec<String>,
    /// Output bag directory (default: rosbag2_YYYY_MM_DD-HH_MM_SS); must not exist or be empty.
    #[arg(short = 'o', long = "output", value_name = "DIR")]
    pub output: Option<PathBuf>,
    /// Storage plugin.
    #[arg(short = 's', long = "storage", value_enum, default_value_t = StorageArg::Mcap)]
    pub storage: StorageArg,
    /// Start a new file when the current one holds this many bytes of messages (0: never).
    #[arg(short = 'b', long, value_name = "BYTES", default_value_t = 0)]
    pub max_bag_size: u64,
    /// Start a new file when the current one spans this many seconds (0: never).
    #[arg(short = 'd', long, value_name = "SECONDS", default_value_t = 0.0)]
    pub max_bag_duration: f64,
    /// Compress each file or each message with zstd.
    #[arg(long, value_enum, value_name = "MODE")]
    pub compression_mode: Option<CompressionMode>,
    /// Compression format (only zstd).
    #[arg(long, value_name = "FORMAT", default_value = "zstd", value_parser = ["zstd"])]
    pub compression_format: String,
    /// YAML file of per-topic QoS for the subscriptions
    /// (`/scan: {reliability: best_effort, depth: 100}`).
    #[arg(long, value_name = "FILE")]
    pub qos_profile_overrides_path: Option<PathBuf>,
    /// History depth of each subscription (samples that can wait to be written).
    #[arg(long, value_name = "N", default_value_t = 1000, value_parser = clap::value_parser!(i32).range(1..))]
    pub reader_depth: i32,
    /// `ros_distro` written into the bag's metadata.
    #[arg(long, value_name = "DISTRO", default_value = "jazzy")]
    pub ros_distro: String,
}

/// `bag play`.
#[derive(Debug, Args)]
pub struct PlayArgs {
    /// The bag: `.mcap`, `.db3` or a rosbag2 directory.
    pub bag: PathBuf,
    /// Playback rate (2: twice as fast).
    #[arg(short = 'r', long, value_name = "R", default_value_t = 1.0)]
    pub rate: f64,
    /// Start again from the beginning when the bag ends (until Ctrl-C).
    #[arg(short = 'l', long = "loop")]
    pub loop_: bool,
    /// Skip the first S seconds of the bag.
    #[arg(long, value_name = "S", default_value_t = 0.0)]
    pub start_offset: f64,
    /// Play only these topics (default: all).
    #[arg(long, value_name = "TOPIC", num_args = 1..)]
    pub topics: Vec<String>,
    /// Publish topic FROM as TO (repeatable): --remap /scan:=/scan_replay.
    #[arg(long, value_name = "FROM:=TO", num_args = 1..)]
    pub remap: Vec<String>,
    /// Publish /clock (rosgraph_msgs/Clock) with the bag's time at HZ (default 40).
    #[arg(long, value_name = "HZ", num_args = 0..=1, default_missing_value = "40")]
    pub clock: Option<f64>,
    /// Also publish /clock with a message's log time immediately before each message (as
    /// rosbag2's `--clock-topics-all`): a node under `use_sim_time` then handles each message at
    /// its bag time, as a replay does. Publishes /clock even without `--clock`.
    #[arg(long)]
    pub clock_topics_all: bool,
    /// YAML file of per-topic QoS for the publishers, replacing the recorded offers.
    #[arg(long, value_name = "FILE")]
    pub qos_profile_overrides_path: Option<PathBuf>,
    /// Messages read ahead of playback.
    #[arg(long, value_name = "N", default_value_t = 1000, value_parser = clap::value_parser!(u64).range(1..))]
    pub read_ahead_queue_size: u64,
    /// Wait this many seconds after creating the publishers before playing (lets subscribers
    /// match).
    #[arg(short = 'd', long, value_name = "S", default_value_t = 0.0)]
    pub delay: f64,
    /// Do not read the keyboard (space pauses and resumes by default on a terminal).
    #[arg(long)]
    pub disable_keyboard_controls: bool,
    /// Print the summary as one JSON object.
    #[arg(long)]
    pub json: bool,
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
