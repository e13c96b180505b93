//! The replay transport: runs any [`NodeCodec`] in-process over a bag (MCAP or sqlite3, via
//! `ste-rosbag`), as fast as the CPU allows. `now` is each message's log time; each timer's
//! ticks are synthesised every period from the first message on, before any message after their
//! time (ties between timers: declaration order). A tick due at a message's very log time comes
//! after it, as live: a player publishes `/clock` up to the message's time and then the message,
//! so the live node handles the message before its clock reaches the tick. The shutdown input follows
//! the last message. The input topics (as recorded), the outputs and `/diagnostics` are written
//! to an MCAP bag. Same bag, parameters and code: the same output bytes.

use std::path::{Path, PathBuf};

use ste_msgs::RosMessage;
use ste_rosbag::{Bag, BagWriter, Filter, TopicSpec, WriterOptions, known_definition};

use crate::dds::{DiagLevel, diagnostic_array};
use crate::driver::Core;
use crate::runtime::{MalformedReport, NodeCodec, Output, Sink, Wiring, load_params, resolve};
use crate::time::Time;
use crate::{ParamStore, RosArgs};

/// Replay errors.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReplayError {
    /// Reading or writing a bag.
    #[error(transparent)]
    Bag(Box<ste_rosbag::Error>),
    /// Parameters (file, line and key named).
    #[error(transparent)]
    Params(#[from] crate::params::ParamError),
    /// The node refused its parameters.
    #[error("{0}")]
    Build(String),
    /// A required input topic is not in the bag.
    #[error("{path}: no topic `{topic}` ({what}) in the bag; topics: {topics}")]
    MissingTopic {
        /// Bag.
        path: PathBuf,
        /// Expected topic.
        topic: String,
        /// What names it (e.g. the parameter).
        what: String,
        /// What the bag has.
        topics: String,
    },
    /// An input topic was recorded with another type than the node subscribes.
    #[error(
        "{path}: topic `{topic}` has type `{type_name}`, the node subscribes `{expected}` (live it would receive nothing)"
    )]
    TopicType {
        /// Bag.
        path: PathBuf,
        /// Topic.
        topic: String,
        /// Its type in the bag.
        type_name: String,
        /// The node's type.
        expected: &'static str,
    },
}

impl From<ste_rosbag::Error> for ReplayError {
    fn from(e: ste_rosbag::Error) -> Self {
        ReplayError::Bag(Box::new(e))
    }
}

/// Per input topic: messages read and dropped as malformed.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct TopicCount {
    /// Absolute topic name.
    pub topic: String,
    /// Messages read from the bag.
    pub messages: u64,
    /// Of which malformed (dropped and counted).
    pub malformed: u64,
}

/// What a replay did.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ReplayReport {
    /// Output bag.
    pub output: PathBuf,
    /// Input topics found in the bag, in declaration order.
    pub inputs: Vec<TopicCount>,
    /// Synthesised timer ticks.
    pub ticks: u64,
    /// Log time of the first and last input message, ns.
    pub first_ns: i64,
    /// See `first_ns`.
    pub last_ns: i64,
    /// Messages written to the output bag.
    pub written: u64,
}

impl ReplayReport {
    /// Input messages read.
    pub fn messages_in(&self) -> u64 {
        self.inputs.iter().map(|t| t.messages).sum()
    }
    /// Malformed input messages dropped.
    pub fn malformed(&self) -> u64 {
        self.inputs.iter().map(|t| t.malformed).sum()
    }
    /// Bag time covered, s.
    pub fn duration_s(&self) -> f64 {
        (self.last_ns - self.first_ns) as f64 * 1e-9
    }
    /// Messages read on `topic` (absolute name), 0 if absent.
    pub fn count(&self, topic: &str) -> u64 {
        self.inputs
            .iter()
            .find(|t| t.topic == topic)
            .map_or(0, |t| t.messages)
    }
}

struct BagSink {
    writer: BagWriter,
    outputs: Vec<String>,
    diagnostics: String,
    hardware_id: String,
    error: Option<ste_rosbag::Error>,
}

impl BagSink {
    fn keep(&mut self, r: Result<(), ste_rosbag::Error>) {
        if let Err(e) = r
            && self.error.is_none()
        {
            self.error = Some(e);
        }
    }
}

fn log_time(now: Time) -> u64 {
    u64::try_from(now.0).unwrap_or(0)
}

impl Sink for BagSink {
    fn put<M: RosMessage>(&mut self, topic: &Output<M>, now: Time, msg: &M) {
        let Some(name) = self.outputs.get(topic.id).cloned() else {
            return;
        };
        let r = self.writer.write(&name, log_time(now), msg);
        self.keep(r);
    }
    fn diagnostic(
        &mut self,
        now: Time,
        name: &str,
        level: DiagLevel,
        message: &str,
        values: &[(&str, String)],
    ) {
        let m = diagnostic_array(now.0, &self.hardware_id, name, level, message, values);
        let topic = self.diagnostics.clone();
        let r = self.writer.write(&topic, log_time(now), &m);
        self.keep(r);
    }
}

/// Run node `N` over `input`, writing `output` (overwritten). Parameters come from `args`
/// exactly as the live node reads them. Returns the report, the codec (with whatever it
/// counted) and the core in their final state.
pub fn replay<N: NodeCodec>(
    args: &RosArgs,
    input: &Path,
    output: &Path,
) -> Result<(ReplayReport, N, N::Core), ReplayError> {
    let params: ParamStore = load_params::<N>(args)?;
    let node = args.node_name(N::NAME);
    let ns = args.namespace(N::NAME, "/");
    let mut wiring: Wiring<crate::runtime::CoreInput<N>> = Wiring::default();
    let (mut codec, mut core) = N::build(&params, &mut wiring).map_err(ReplayError::Build)?;
    let bag = Bag::open(input)?;
    let info = bag.info().clone();
    let topics_text = || {
        info.topics
            .iter()
            .map(|t| t.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let out_names: Vec<String> = wiring
        .outputs
        .iter()
        .map(|o| resolve(args, &node, &ns, &o.topic))
        .collect();
    let diag_topic = resolve(args, &node, &ns, &wiring.diagnostics_topic);
    // inputs present in the bag (outputs replace any recorded topic of the same name)
    let mut inputs = Vec::new();
    for spec in wiring.inputs {
        let abs = resolve(args, &node, &ns, &spec.topic);
        let Some(ti) = info.topics.iter().find(|t| t.name == abs) else {
            if let Some(what) = spec.required {
                return Err(ReplayError::MissingTopic {
                    path: input.into(),
                    topic: abs,
                    what,
                    topics: topics_text(),
                });
            }
            continue;
        };
        if out_names.contains(&abs) || abs == diag_topic {
            continue;
        }
        if ti.type_name.replace("/msg/", "/") != spec.ros_type.replace("/msg/", "/") {
            return Err(ReplayError::TopicType {
                path: input.into(),
                topic: abs,
                type_name: ti.type_name.clone(),
                expected: spec.ros_type,
            });
        }
        inputs.push((abs, ti.clone(), spec.decode));
    }
    let mut writer = BagWriter::create(output, WriterOptions::default())?;
    for (abs, ti, _) in &inputs {
        let schema = ti
            .definition
            .as_ref()
            .map(|d| d.text.clone())
            .or_else(|| known_definition(ti.type_name.as_str()))
            .unwrap_or_default();
        writer.add_topic(&TopicSpec {
            name: abs.clone(),
            type_name: ti.type_name.clone(),
            schema,
            type_hash: ti.type_description_hash.clone().unwrap_or_default(),
            qos: ti.offered_qos_profiles.clone(),
        })?;
    }
    for (o, name) in wiring.outputs.iter().zip(&out_names) {
        let mut spec = (o.make_spec)(name);
        if o.qos == crate::QosPreset::Latched {
            spec = spec.with_qos(vec![ste_rosbag::QosProfile::transient_local()]);
        }
        writer.add_topic(&spec)?;
    }
    if !out_names.contains(&diag_topic) {
        writer
            .add_topic(&TopicSpec::of::<ste_msgs::diagnostic_msgs::DiagnosticArray>(&diag_topic))?;
    }
    let mut sink = BagSink {
        writer,
        outputs: out_names,
        diagnostics: diag_topic,
        hardware_id: node.clone(),
        error: None,
    };
    let mut report = ReplayReport {
        output: output.into(),
        inputs: inputs
            .iter()
            .map(|(t, _, _)| TopicCount {
                topic: t.clone(),
                ..Default::default()
            })
            .collect(),
        ..Default::default()
    };
    let topic_names: Vec<String> = inputs.iter().map(|(t, _, _)| t.clone()).collect();
    let mut malformed = MalformedReport::default();
    let timers: Vec<(i64, _)> = wiring
        .timers
        .into_iter()
        .map(|t| {
            (
                i64::try_from(t.period.as_nanos())
                    .unwrap_or(i64::MAX)
                    .max(1),
                t.make,
            )
        })
        .collect();
    let mut next: Vec<Option<i64>> = vec![None; timers.len()];
    let mut first: Option<i64> = None;
    let mut last = 0i64;
    for msg in bag.messages(&Filter::topics(topic_names.clone()))? {
        let msg = msg?;
        let t = i64::try_from(msg.log_time_ns).unwrap_or(i64::MAX);
        if first.is_none()
            && !params.bool("autostart").unwrap_or(true)
            && let Some(i) = N::lifecycle_input(crate::lifecycle::Primary::Unconfigured)
        {
            // a managed node under `autostart: false`, as live without a lifecycle manager:
            // it stays unconfigured
            let out = core.handle(Time(t), i);
            codec.encode(&core, Time(t), out, &mut sink);
        }
        first.get_or_insert(t);
        last = t;
        // ticks due before the message, in time order (ties: declaration order)
        loop {
            let due = next
                .iter_mut()
                .zip(&timers)
                .enumerate()
                .map(|(i, (n, (p, _)))| (*n.get_or_insert(t + p), i))
                .filter(|(d, _)| *d < t)
                .min();
            let Some((d, i)) = due else { break };
            let out = core.handle(Time(d), (timers[i].1)());
            report.ticks += 1;
            codec.encode(&core, Time(d), out, &mut sink);
            next[i] = Some(d + timers[i].0);
        }
        let Some(k) = topic_names.iter().position(|n| n.as_str() == &*msg.topic) else {
            continue;
        };
        sink.writer
            .write_raw(&msg.topic, msg.log_time_ns, msg.publish_time_ns, &msg.data)?;
        report.inputs[k].messages += 1;
        let now = Time(t);
        match (inputs[k].2)(&msg.data) {
            Ok(Some(input)) => {
                let out = core.handle(now, input);
                codec.encode(&core, now, out, &mut sink);
            }
            Ok(None) => {}
            Err(e) => {
                tracing::warn!(topic = %msg.topic, error = %e, "dropped a malformed message");
                report.inputs[k].malformed += 1;
            }
        }
        let counts: Vec<u64> = report.inputs.iter().map(|c| c.malformed).collect();
        malformed.check(&node, &topic_names, &counts, now, &mut sink);
        if let Some(e) = sink.error.take() {
            return Err(e.into());
        }
    }
    if let Some(i) = codec.shutdown_input() {
        let out = core.handle(Time(last), i);
        codec.encode(&core, Time(last), out, &mut sink);
    }
    if let Some(e) = sink.error.take() {
        return Err(e.into());
    }
    report.first_ns = first.unwrap_or(0);
    report.last_ns = last;
    report.written = sink.writer.finish()?.message_count;
    Ok((report, codec, core))
}
