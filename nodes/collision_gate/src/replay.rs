//! Bag replay: the gate core over a bag's scan, odometry, `/tf_static` and command topics, in bag
//! time, writing the gated command and the state (plus the input topics) to an MCAP bag.
//!
//! `now` is each message's log time; `Tick`s are synthesised every `control_period` from the first
//! message on, before any message at or after their time; a `Shutdown` follows the last message. A
//! message that cannot be decoded is fed to the core as a malformed input (an empty scan, a NaN
//! command), so it fails safe exactly as it would live. Same input and params → same output bytes.

use std::fmt;
use std::path::{Path, PathBuf};

use ste_gate::{
    CollisionGate, CommandSource, GateAction, GateInput, GateOutputs, GateParams, Scan, Time,
    Velocity,
};
use ste_msgs::geometry_msgs::{Twist, TwistStamped};
use ste_msgs::nav_msgs::Odometry;
use ste_msgs::sensor_msgs::LaserScan;
use ste_msgs::ste_vln_msgs::GateState as GateStateMsg;
use ste_msgs::tf2_msgs::TFMessage;
use ste_rosbag::{Bag, BagWriter, Filter, TopicSpec, WriterOptions, known_definition};

use crate::convert;

/// Replay errors.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReplayError {
    /// Reading or writing a bag.
    #[error(transparent)]
    Bag(Box<ste_rosbag::Error>),
    /// Parameters rejected by the core.
    #[error(transparent)]
    Params(#[from] ste_gate::ParamError),
    /// The bag has no scan topic.
    #[error("{path}: no topic `{topic}` (scan_topic) in the bag; topics: {topics}")]
    NoScanTopic {
        /// Bag.
        path: PathBuf,
        /// Expected topic.
        topic: String,
        /// What the bag has.
        topics: String,
    },
    /// An input topic has a type the gate cannot read.
    #[error("{path}: topic `{topic}` has type `{type_name}`, expected {expected}")]
    TopicType {
        /// Bag.
        path: PathBuf,
        /// Topic.
        topic: String,
        /// Its type.
        type_name: String,
        /// Accepted types.
        expected: &'static str,
    },
}

impl From<ste_rosbag::Error> for ReplayError {
    fn from(e: ste_rosbag::Error) -> Self {
        ReplayError::Bag(Box::new(e))
    }
}

/// What a replay did.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ReplaySummary {
    /// Output bag.
    pub output: PathBuf,
    /// Input messages fed to the core.
    pub messages_in: u64,
    /// Of which scans.
    pub scans: u64,
    /// Of which commands.
    pub commands: u64,
    /// Of which odometry.
    pub odometry: u64,
    /// Messages that failed to decode (fed as malformed inputs).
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

fn norm(topic: &str) -> String {
    if topic.starts_with('/') {
        topic.to_string()
    } else {
        format!("/{topic}")
    }
}

fn plain_type(t: &str) -> String {
    t.replace("/msg/", "/")
}

#[derive(Clone, Copy, PartialEq)]
enum Role {
    Scan,
    Odom,
    Tf,
    Cmd(CommandSource, bool),
}

struct Sink<'a> {
    writer: BagWriter,
    params: &'a GateParams,
    cmd_topic: String,
    state_topic: String,
    grid_topic: String,
    summary: ReplaySummary,
}

impl Sink<'_> {
    fn emit(
        &mut self,
        gate: &CollisionGate,
        now: Time,
        out: GateOutputs,
    ) -> Result<(), ReplayError> {
        let log = now.nanos().max(0) as u64;
        if let Some(v) = out.cmd_vel {
            if self.params.enable_stamped_cmd_vel {
                let m = convert::twist_stamped_from_velocity(v, now, &self.params.base_frame_id);
                self.writer.write(&self.cmd_topic, log, &m)?;
            } else {
                self.writer
                    .write(&self.cmd_topic, log, &convert::twist_from_velocity(v))?;
            }
            self.summary.outputs += 1;
        }
        if let Some(s) = &out.state {
            let idx = match s.action {
                GateAction::Pass => 0,
                GateAction::Stop => 1,
                GateAction::Slowdown => 2,
                GateAction::Limit => 3,
                GateAction::Approach => 4,
            };
            self.summary.by_action[idx] += 1;
            if s.reason.is_fault() {
                self.summary.faults += 1;
            } else if s.output == Velocity::ZERO && s.commanded != Velocity::ZERO {
                self.summary.obstacle_stops += 1;
            }
            if s.time_to_collision.is_finite() {
                self.summary.min_time_to_collision =
                    self.summary.min_time_to_collision.min(s.time_to_collision);
            }
            let ages = gate.source_ages(now);
            let m = convert::state_to_msg(s, &ages, &self.params.base_frame_id);
            self.writer.write(&self.state_topic, log, &m)?;
        }
        if out.grid_due {
            let m = convert::grid_to_msg(gate.grid(), now, &self.params.odom_frame_id);
            self.writer.write(&self.grid_topic, log, &m)?;
        }
        Ok(())
    }
}

/// Runs the gate over `input` and writes `output` (overwritten).
pub fn replay(
    input: &Path,
    output: &Path,
    params: GateParams,
) -> Result<ReplaySummary, ReplayError> {
    let mut gate = CollisionGate::new(params.clone())?;
    let bag = Bag::open(input)?;
    let info = bag.info().clone();
    let scan_topic = norm(&params.scan_topic);
    let mut roles: Vec<(String, Role)> = vec![
        (scan_topic.clone(), Role::Scan),
        (norm(&params.odom_topic), Role::Odom),
        ("/tf_static".to_string(), Role::Tf),
        (
            norm(&params.cmd_vel_in_topic),
            Role::Cmd(CommandSource::CmdVelIn, false),
        ),
        (
            norm(&params.teleop_topic),
            Role::Cmd(CommandSource::Teleop, false),
        ),
    ];
    roles.retain(|(t, _)| info.topics.iter().any(|ti| ti.name == *t));
    if !roles.iter().any(|(_, r)| *r == Role::Scan) {
        return Err(ReplayError::NoScanTopic {
            path: input.to_path_buf(),
            topic: scan_topic,
            topics: info
                .topics
                .iter()
                .map(|t| t.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        });
    }
    let cmd_topic = norm(&params.cmd_vel_out_topic);
    let state_topic = norm(&params.state_topic);
    let grid_topic = norm(&params.grid_topic);
    let outputs = [cmd_topic.clone(), state_topic.clone(), grid_topic.clone()];
    // Outputs replace any recorded topic of the same name.
    roles.retain(|(t, _)| !outputs.contains(t));
    let mut writer = BagWriter::create(output, WriterOptions::default())?;
    for (topic, role) in roles.iter_mut() {
        let Some(ti) = info.topics.iter().find(|ti| ti.name == *topic) else {
            continue;
        };
        let ty = plain_type(&ti.type_name);
        let (ok, expected) = match role {
            Role::Scan => (ty == "sensor_msgs/LaserScan", "sensor_msgs/msg/LaserScan"),
            Role::Odom => (ty == "nav_msgs/Odometry", "nav_msgs/msg/Odometry"),
            Role::Tf => (ty == "tf2_msgs/TFMessage", "tf2_msgs/msg/TFMessage"),
            Role::Cmd(src, stamped) => {
                *stamped = ty == "geometry_msgs/TwistStamped";
                let _ = src;
                (
                    ty == "geometry_msgs/Twist" || ty == "geometry_msgs/TwistStamped",
                    "geometry_msgs/msg/Twist or TwistStamped",
                )
            }
        };
        if !ok {
            return Err(ReplayError::TopicType {
                path: input.to_path_buf(),
                topic: topic.clone(),
                type_name: ti.type_name.clone(),
                expected,
            });
        }
        let full_type = if ti.type_name.contains("/msg/") {
            ti.type_name.clone()
        } else {
            ti.type_name.replacen('/', "/msg/", 1)
        };
        let schema = ti
            .definition
            .as_ref()
            .map(|d| d.text.clone())
            .or_else(|| known_definition(&full_type))
            .unwrap_or_default();
        writer.add_topic(&TopicSpec {
            name: topic.clone(),
            type_name: full_type,
            schema,
            type_hash: ti.type_description_hash.clone().unwrap_or_default(),
            qos: ti.offered_qos_profiles.clone(),
        })?;
    }
    if params.enable_stamped_cmd_vel {
        writer.add_topic(&TopicSpec::of::<TwistStamped>(&cmd_topic))?;
    } else {
        writer.add_topic(&TopicSpec::of::<Twist>(&cmd_topic))?;
    }
    writer.add_topic(&TopicSpec::of::<GateStateMsg>(&state_topic))?;
    // recorded with the live node's offered QoS (latched), so `ros2 bag play` republishes it so
    writer.add_topic(
        &TopicSpec::of::<ste_msgs::nav_msgs::OccupancyGrid>(&grid_topic)
            .with_qos(vec![ste_rosbag::QosProfile::transient_local()]),
    )?;
    let mut sink = Sink {
        writer,
        params: &params,
        cmd_topic,
        state_topic,
        grid_topic,
        summary: ReplaySummary {
            output: output.to_path_buf(),
            min_time_to_collision: f64::INFINITY,
            ..Default::default()
        },
    };
    let period = Time::from_secs_f64(params.control_period).nanos().max(1);
    let mut next_tick: Option<i64> = None;
    let mut first: Option<i64> = None;
    let mut last = 0i64;
    let mut tf = convert::StaticTf::default();
    let topics: Vec<String> = roles.iter().map(|(t, _)| t.clone()).collect();
    for msg in bag.messages(&Filter::topics(topics))? {
        let msg = msg?;
        let t = i64::try_from(msg.log_time_ns).unwrap_or(i64::MAX);
        first.get_or_insert(t);
        last = t;
        let nt = next_tick.get_or_insert(t + period);
        while *nt <= t {
            let out = gate.handle(Time::from_nanos(*nt), GateInput::Tick);
            sink.summary.ticks += 1;
            sink.emit(&gate, Time::from_nanos(*nt), out)?;
            *nt += period;
        }
        let Some((_, role)) = roles.iter().find(|(name, _)| **name == *msg.topic) else {
            continue;
        };
        sink.writer
            .write_raw(&msg.topic, msg.log_time_ns, msg.publish_time_ns, &msg.data)?;
        sink.summary.messages_in += 1;
        let now = Time::from_nanos(t);
        let input = match *role {
            Role::Scan => {
                sink.summary.scans += 1;
                match bag.decode_typed::<LaserScan>(&msg) {
                    Ok(m) => GateInput::Scan(convert::scan_from_msg(&m)),
                    Err(e) => {
                        tracing::warn!(error = %e, "undecodable scan, fed as an empty scan");
                        sink.summary.undecodable += 1;
                        GateInput::Scan(Scan::default())
                    }
                }
            }
            Role::Odom => {
                sink.summary.odometry += 1;
                match bag.decode_typed::<Odometry>(&msg) {
                    Ok(m) => GateInput::Odometry(convert::pose_from_odometry(&m)),
                    Err(e) => {
                        tracing::warn!(error = %e, "undecodable odometry skipped");
                        sink.summary.undecodable += 1;
                        continue;
                    }
                }
            }
            Role::Tf => match bag.decode_typed::<TFMessage>(&msg) {
                Ok(m) => {
                    tf.add(&m);
                    match tf.lookup(&params.base_frame_id, &params.laser_frame_id) {
                        Some(p) => GateInput::LaserTransform(p),
                        None => continue,
                    }
                }
                Err(e) => {
                    tracing::warn!(error = %e, "undecodable /tf_static skipped");
                    sink.summary.undecodable += 1;
                    continue;
                }
            },
            Role::Cmd(source, stamped) => {
                sink.summary.commands += 1;
                let v = if stamped {
                    bag.decode_typed::<TwistStamped>(&msg).map(|m| m.twist)
                } else {
                    bag.decode_typed::<Twist>(&msg)
                };
                let velocity = match v {
                    Ok(tw) => convert::velocity_from_twist(&tw),
                    Err(e) => {
                        tracing::warn!(error = %e, "undecodable command, fed as NaN");
                        sink.summary.undecodable += 1;
                        Velocity::new(f64::NAN, f64::NAN)
                    }
                };
                GateInput::Command { source, velocity }
            }
        };
        let out = gate.handle(now, input);
        sink.emit(&gate, now, out)?;
    }
    let end = Time::from_nanos(last);
    let out = gate.handle(end, GateInput::Shutdown);
    sink.emit(&gate, end, out)?;
    let mut summary = sink.summary;
    summary.duration_s = first.map_or(0.0, |f| (last - f) as f64 * 1e-9);
    let written = sink.writer.finish()?;
    summary.written = written.message_count;
    Ok(summary)
}
