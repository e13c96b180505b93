//! `collision_gate replay`: the gate's codec ([`crate::node::GateNode`]) on the shared replay
//! transport (`ste_node::replay`): in-process over a bag, `now` = log time, ticks synthesised
//! every `control_period`, outputs, the input topics and `/diagnostics` written to an MCAP bag,
//! byte-identical on every run. A message that does not decode is dropped and counted, as live.

use std::fmt;
use std::path::{Path, PathBuf};

use ste_node::RosArgs;
pub use ste_node::replay::ReplayError;

use crate::node::{GateCounts, GateNode};

/// What a replay did.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ReplaySummary {
    /// Output bag.
    pub output: PathBuf,
    /// Input messages fed to the core.
    pub messages_in: u64,
    /// Of which scans.
    pub scans: u64,
    /// Of which commands (`cmd_vel_in_topic` and `teleop_topic`).
    pub commands: u64,
    /// Of which odometry.
    pub odometry: u64,
    /// Messages that failed to decode (dropped and counted, reported on `/diagnostics`).
    pub undecodable: u64,
    /// Synthesised ticks.
    pub ticks: u64,
    /// `/cmd_vel` messages written.
    pub outputs: u64,
    /// Outputs by action: pass, stop, slowdown, limit, approach.
    pub by_action: [u64; 5],
    /// Outputs that were fail-safe zeros (a fault).
    pub faults: u64,
    /// Non-zero commands stopped for an obstacle.
    pub obstacle_stops: u64,
    /// Smallest finite time to collision seen, s.
    pub min_time_to_collision: f64,
    /// Bag time covered, s.
    pub duration_s: f64,
    /// Written bag's message count.
    pub written: u64,
}

impl fmt::Display for ReplaySummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let [pass, stop, slow, limit, approach] = self.by_action;
        writeln!(f, "collision_gate replay -> {}", self.output.display())?;
        writeln!(
            f,
            "  in: {} messages over {:.2} s ({} scans, {} commands, {} odometry, {} undecodable), {} ticks",
            self.messages_in,
            self.duration_s,
            self.scans,
            self.commands,
            self.odometry,
            self.undecodable,
            self.ticks
        )?;
        writeln!(
            f,
            "  out: {} /cmd_vel: pass {pass}, stop {stop} ({} fail-safe, {} obstacle), slowdown {slow}, limit {limit}, approach {approach}",
            self.outputs, self.faults, self.obstacle_stops
        )?;
        if self.min_time_to_collision.is_finite() {
            writeln!(
                f,
                "  min time to collision {:.3} s",
                self.min_time_to_collision
            )?;
        }
        write!(f, "  wrote {} messages", self.written)
    }
}

/// Runs the gate over `input` and writes `output` (overwritten); parameters from `args`
/// (`--params-file`, `-p`, `-r`) exactly as the live node reads them.
pub fn replay(args: &RosArgs, input: &Path, output: &Path) -> Result<ReplaySummary, ReplayError> {
    let (report, codec, core) = ste_node::replay::replay::<GateNode>(args, input, output)?;
    let p = core.0.params();
    let node = args.node_name(crate::node::NODE_NAME);
    let ns = args.namespace(crate::node::NODE_NAME, "/");
    let abs = |t: &str| args.remap_topic(&node, &ns, t);
    let GateCounts {
        outputs,
        by_action,
        faults,
        obstacle_stops,
        min_time_to_collision,
    } = codec.counts;
    Ok(ReplaySummary {
        output: output.into(),
        messages_in: report.messages_in(),
        scans: report.count(&abs(&p.scan_topic)),
        commands: report.count(&abs(&p.cmd_vel_in_topic)) + report.count(&abs(&p.teleop_topic)),
        odometry: report.count(&abs(&p.odom_topic)),
        undecodable: report.malformed(),
        ticks: report.ticks,
        outputs,
        by_action,
        faults,
        obstacle_stops,
        min_time_to_collision,
        duration_s: report.duration_s(),
        written: report.written,
    })
}
