//! `navigator replay --input IN.mcap|IN.db3 --output OUT.mcap [--params-file P]`: the same core
//! over a bag, in bag time, as fast as the CPU allows.
//!
//! `now` is each message's log time; `Tick`s are synthesised every `control_period` from the
//! first message on, before any message at or after their time. Inputs go through the same
//! codec as live ([`crate::convert`]): a message that does not decode is a bad input, counted
//! and reported. Written: the instruction topic (copied), `/goal_pose`, `/ste_vln/status`,
//! `/ste_vln/knowledge`, `/ste_vln/markers`, `/diagnostics`, the intent on `/navigator/intent`
//! (TwistStamped; frame `heartbeat` for a heartbeat) and `cmd_vel_topic` when
//! `publish_cmd_vel`. Same bag and parameters → the same bytes (nothing reads a clock).

use std::fmt;
use std::path::{Path, PathBuf};

use ste_msgs::diagnostic_msgs::DiagnosticArray;
use ste_msgs::geometry_msgs::{PoseStamped, Twist, TwistStamped};
use ste_msgs::nav_msgs::Odometry;
use ste_msgs::sensor_msgs::{CompressedImage, Image, LaserScan};
use ste_msgs::std_msgs::String as StringMsg;
use ste_msgs::ste_vln_msgs::{NavigatorStatus, RetrievedKnowledge};
use ste_msgs::tf2_msgs::TFMessage;
use ste_msgs::visualization_msgs::MarkerArray;
use ste_rosbag::{Bag, BagWriter, Filter, QosProfile, TopicSpec, WriterOptions};

use crate::convert;
use crate::core::{Input, InputKind, Navigator, Outputs};
use crate::params::NavigatorParams;

/// Topic of the recorded intent.
pub const INTENT_TOPIC: &str = "/navigator/intent";

/// Replay errors.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReplayError {
    /// Reading or writing a bag.
    #[error(transparent)]
    Bag(#[from] Box<ste_rosbag::Error>),
    /// The bag has no instruction topic.
    #[error("{path}: no topic `{topic}` (instruction_topic) in the bag; topics: {topics}")]
    NoInstruction {
        /// Bag.
        path: PathBuf,
        /// Expected topic.
        topic: String,
        /// What the bag has.
        topics: String,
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
    /// Input messages fed.
    pub messages_in: u64,
    /// Instructions among them.
    pub instructions: u64,
    /// Messages that did not decode.
    pub undecodable: u64,
    /// Synthesised ticks.
    pub ticks: u64,
    /// `/goal_pose` messages written.
    pub goals: u64,
    /// Decisions made.
    pub decisions: u64,
    /// Final state.
    pub final_state: String,
    /// Final status message.
    pub final_message: String,
    /// Messages written.
    pub written: u64,
}

impl fmt::Display for ReplaySummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "navigator replay -> {}", self.output.display())?;
        writeln!(
            f,
            "  in: {} messages ({} instructions, {} undecodable), {} ticks",
            self.messages_in, self.instructions, self.undecodable, self.ticks
        )?;
        writeln!(
            f,
            "  out: {} decisions, {} /goal_pose; final state {}: {}",
            self.decisions, self.goals, self.final_state, self.final_message
        )?;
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

#[derive(Clone, Copy, PartialEq)]
enum Role {
    Instruction,
    Odom,
    Scan,
    Colour,
    ColourCompressed,
    Depth,
    DepthCompressed,
    Tf,
    TfStatic,
}

struct Topics {
    goal: String,
    status: String,
    knowledge: String,
    markers: String,
    diagnostics: String,
    cmd_vel: Option<String>,
    base: String,
}

fn emit(
    w: &mut BagWriter,
    t: &Topics,
    now: i64,
    o: Outputs,
    s: &mut ReplaySummary,
) -> Result<(), ReplayError> {
    let log = now.max(0) as u64;
    if let Some(i) = o.intent {
        w.write(INTENT_TOPIC, log, &convert::intent_stamped(i, now, &t.base))?;
        if let Some(c) = &t.cmd_vel {
            w.write(c, log, &convert::intent_twist(i))?;
        }
    }
    if let Some(g) = &o.goal_pose {
        w.write(&t.goal, log, g)?;
        s.goals += 1;
    }
    for st in &o.status {
        w.write(&t.status, log, st)?;
    }
    if let Some(k) = &o.knowledge {
        w.write(&t.knowledge, log, k)?;
    }
    if let Some(m) = &o.markers {
        w.write(&t.markers, log, m)?;
    }
    for d in &o.diagnostics {
        w.write(&t.diagnostics, log, d)?;
    }
    Ok(())
}

/// Runs `nav` over `input`, writing `output` (overwritten).
pub fn replay(
    input: &Path,
    output: &Path,
    p: &NavigatorParams,
    mut nav: Navigator,
) -> Result<ReplaySummary, ReplayError> {
    let bag = Bag::open(input)?;
    let info = bag.info().clone();
    let typ = |name: &str| {
        info.topics
            .iter()
            .find(|t| t.name == name)
            .map(|t| t.type_name.replace("/msg/", "/"))
    };
    let instr = norm(&p.instruction_topic);
    if typ(&instr).is_none() {
        return Err(ReplayError::NoInstruction {
            path: input.into(),
            topic: instr,
            topics: info
                .topics
                .iter()
                .map(|t| t.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        });
    }
    let mut roles: Vec<(String, Role)> = vec![
        (instr.clone(), Role::Instruction),
        (norm(&p.odom_topic), Role::Odom),
        (norm(&p.scan_topic), Role::Scan),
        (norm(&p.depth_topic), Role::Depth),
        ("/tf".into(), Role::Tf),
        ("/tf_static".into(), Role::TfStatic),
    ];
    let depth = norm(&p.depth_topic);
    if typ(&depth).is_none() {
        roles.push((format!("{depth}/compressedDepth"), Role::DepthCompressed));
    }
    let colour = norm(&p.color_topic);
    let compressed = format!("{colour}/compressed");
    if typ(&colour).is_some() {
        roles.push((colour, Role::Colour));
    } else if typ(&compressed).is_some() {
        roles.push((compressed, Role::ColourCompressed));
    }
    roles.retain(|(t, _)| typ(t).is_some());

    let topics = Topics {
        goal: norm(&p.goal_pose_topic),
        status: norm(&p.status_topic),
        knowledge: norm(&p.knowledge_topic),
        markers: norm(&p.markers_topic),
        diagnostics: norm(&p.diagnostics_topic),
        cmd_vel: p.publish_cmd_vel.then(|| norm(&p.cmd_vel_topic)),
        base: p.base_frame_id.clone(),
    };
    let mut w = BagWriter::create(output, WriterOptions::default())?;
    w.add_topic(&TopicSpec::of::<StringMsg>(&instr))?;
    w.add_topic(&TopicSpec::of::<TwistStamped>(INTENT_TOPIC))?;
    if let Some(c) = &topics.cmd_vel {
        w.add_topic(&TopicSpec::of::<Twist>(c))?;
    }
    w.add_topic(&TopicSpec::of::<PoseStamped>(&topics.goal))?;
    w.add_topic(&TopicSpec::of::<NavigatorStatus>(&topics.status))?;
    w.add_topic(
        &TopicSpec::of::<RetrievedKnowledge>(&topics.knowledge)
            .with_qos(vec![QosProfile::transient_local()]),
    )?;
    w.add_topic(&TopicSpec::of::<MarkerArray>(&topics.markers))?;
    w.add_topic(&TopicSpec::of::<DiagnosticArray>(&topics.diagnostics))?;

    let mut s = ReplaySummary {
        output: output.into(),
        ..Default::default()
    };
    let period = (p.control_period * 1e9).round() as i64;
    let mut next_tick: Option<i64> = None;
    let names: Vec<String> = roles.iter().map(|(t, _)| t.clone()).collect();
    for msg in bag.messages(&Filter::topics(names))? {
        let msg = msg?;
        let t = i64::try_from(msg.log_time_ns).unwrap_or(i64::MAX);
        if next_tick.is_none() && !p.autostart {
            // as live without a lifecycle manager: the node stays unconfigured
            let o = nav.handle(
                t,
                Input::Lifecycle {
                    active: false,
                    label: "unconfigured",
                },
            );
            emit(&mut w, &topics, t, o, &mut s)?;
        }
        let nt = next_tick.get_or_insert(t);
        while *nt <= t {
            let now = *nt;
            let o = nav.handle(now, Input::Tick);
            s.ticks += 1;
            emit(&mut w, &topics, now, o, &mut s)?;
            *nt += period.max(1);
        }
        let Some(&(_, role)) = roles.iter().find(|(n, _)| **n == *msg.topic) else {
            continue;
        };
        s.messages_in += 1;
        let undecodable = |kind: InputKind, e: ste_rosbag::Error| Input::BadInput {
            kind,
            reason: format!("undecodable message: {e}"),
        };
        let inputs: Vec<Input> = match role {
            Role::Instruction => {
                s.instructions += 1;
                w.write_raw(&msg.topic, msg.log_time_ns, msg.publish_time_ns, &msg.data)?;
                match bag.decode_typed::<StringMsg>(&msg) {
                    Ok(m) => vec![Input::Instruction(m.data)],
                    Err(e) => vec![undecodable(InputKind::Instruction, e)],
                }
            }
            Role::Odom => match bag.decode_typed::<Odometry>(&msg) {
                Ok(m) => vec![convert::odometry(&m)],
                Err(e) => vec![undecodable(InputKind::Odometry, e)],
            },
            Role::Scan => match bag.decode_typed::<LaserScan>(&msg) {
                Ok(m) => vec![convert::scan(&m)],
                Err(e) => vec![undecodable(InputKind::Scan, e)],
            },
            Role::Colour => match bag.decode_typed::<Image>(&msg) {
                Ok(m) => vec![convert::colour_image(&m)],
                Err(e) => vec![undecodable(InputKind::Camera, e)],
            },
            Role::ColourCompressed => match bag.decode_typed::<CompressedImage>(&msg) {
                Ok(m) => vec![convert::compressed(&m)],
                Err(e) => vec![undecodable(InputKind::Camera, e)],
            },
            Role::Depth => match bag.decode_typed::<Image>(&msg) {
                Ok(m) => convert::depth_image(&m).into_iter().collect(),
                Err(e) => vec![undecodable(InputKind::Camera, e)],
            },
            Role::DepthCompressed => match bag.decode_typed::<CompressedImage>(&msg) {
                Ok(m) => convert::compressed_depth(&m).into_iter().collect(),
                Err(e) => vec![undecodable(InputKind::Camera, e)],
            },
            Role::Tf | Role::TfStatic => match bag.decode_typed::<TFMessage>(&msg) {
                Ok(m) => convert::map_to_odom(
                    &m,
                    &p.map_frame_id,
                    &p.odom_frame_id,
                    role == Role::TfStatic,
                ),
                Err(e) => vec![undecodable(InputKind::Tf, e)],
            },
        };
        for i in inputs {
            if matches!(i, Input::BadInput { .. }) {
                s.undecodable += 1;
            }
            let o = nav.handle(t, i);
            emit(&mut w, &topics, t, o, &mut s)?;
        }
    }
    s.decisions = nav.counters().decisions;
    s.final_state = nav.state().name().into();
    s.final_message = nav.message().into();
    let written = w.finish()?;
    s.written = written.message_count;
    Ok(s)
}
