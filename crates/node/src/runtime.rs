//! One runtime for live and replay: a node supplies a [`Core`] and a codec ([`NodeCodec`]: ROS
//! messages → inputs, outputs → ROS messages); the transports run any such pair:
//! [`crate::live::run`] (DDS subscriptions, timers, iceoryx2 sources, `/clock` under
//! `use_sim_time`) and [`crate::replay::replay`] (in-process over a bag, `now` = log time, ticks
//! synthesised, outputs to an MCAP bag).
//!
//! Both transports share, by construction:
//! - the parameter loader ([`ParamStore::load_open`] over the node's declarations, files, `-p`);
//! - the topic names (`--ros-args -r` remapping through [`crate::RosArgs::remap_topic`]);
//! - the malformed-input policy: a message that does not decode as its topic's type is dropped,
//!   counted per topic, and reported on `/diagnostics` (status `<node>: inputs`, level WARN,
//!   one value per topic with drops) right after the next handled input;
//! - `/diagnostics` output ([`Sink::diagnostic`]);
//! - sources that exist only live (iceoryx2) are recorded as a topic of their own
//!   ([`Wiring::recorded_source`]), so a replay feeds the core what it saw live.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use ste_msgs::RosMessage;

use crate::dds::DiagLevel;
use crate::driver::Core;
use crate::params::{ParamDecl, ParamStore};
use crate::qos::QosPreset;
use crate::time::Time;

/// A node's codec: its parameters, its topics and how messages become inputs and outputs
/// become messages. Implemented once per node; both transports use it.
pub trait NodeCodec: Sized + 'static {
    /// The node's core.
    type Core: Core;
    /// Default node name (`__node:=` renames it).
    const NAME: &'static str;

    /// Parameter declarations (types, defaults, ranges, read-only). Keys found in files for
    /// this node but not declared are accepted too (open loading); `build` checks them.
    fn declare() -> Vec<ParamDecl>;

    /// Mark read-only parameters or declare more, once the files are loaded (default: nothing).
    fn finish_params(_store: &mut ParamStore) {}

    /// Build the codec and the core from the loaded parameters and declare the topics, timers
    /// and sources on `wiring`. `Err` names the parameter at fault.
    fn build(
        params: &ParamStore,
        wiring: &mut Wiring<CoreInput<Self>>,
    ) -> Result<(Self, Self::Core), String>;

    /// A run-time parameter change, given the whole store as it would be after it: the input
    /// that applies it atomically, or `Err(reason)` to refuse it (`ros2 param set` then gets
    /// `successful: false` with that reason). Pure: it also serves as the validator, so a
    /// change answered `successful` is one the core will apply.
    fn reconfigure(params: &ParamStore) -> Result<Option<CoreInput<Self>>, String>;

    /// Turn one output into messages on the wiring's outputs.
    fn encode<S: Sink>(
        &mut self,
        core: &Self::Core,
        now: Time,
        out: CoreOutput<Self>,
        sink: &mut S,
    );

    /// The last input, at shutdown (e.g. the gate's zero command); default none.
    fn shutdown_input(&self) -> Option<CoreInput<Self>> {
        None
    }

    /// The input that tells the core its lifecycle state (the gate: zero unless active). A
    /// codec that returns `Some` is a managed node live: it offers the `lifecycle_msgs`
    /// services and starts active, or unconfigured under `autostart: false`
    /// ([`crate::lifecycle`]). Default: not managed.
    fn lifecycle_input(_state: crate::lifecycle::Primary) -> Option<CoreInput<Self>> {
        None
    }
}

/// The input type of a codec's core.
pub type CoreInput<N> = <<N as NodeCodec>::Core as Core>::Input;
/// The output type of a codec's core.
pub type CoreOutput<N> = <<N as NodeCodec>::Core as Core>::Output;

/// Where encoded outputs go: DDS publishers live, an MCAP bag in replay.
pub trait Sink {
    /// Send `msg` on `topic` (stamped `now` in a bag).
    fn put<M: RosMessage>(&mut self, topic: &Output<M>, now: Time, msg: &M);
    /// Publish one `/diagnostics` status of this node (hardware id = node name).
    fn diagnostic(
        &mut self,
        now: Time,
        name: &str,
        level: DiagLevel,
        message: &str,
        values: &[(&str, String)],
    );
}

/// A typed handle of an output topic declared on a [`Wiring`].
#[derive(Debug)]
pub struct Output<M> {
    pub(crate) id: usize,
    _m: std::marker::PhantomData<fn(M)>,
}

impl<M> Clone for Output<M> {
    fn clone(&self) -> Self {
        Self {
            id: self.id,
            _m: std::marker::PhantomData,
        }
    }
}

type SharedMap<M, I> = Arc<Mutex<Box<dyn FnMut(M) -> Option<I> + Send>>>;

fn call<M, I>(map: &SharedMap<M, I>, m: M) -> Option<I> {
    let mut f = map.lock().unwrap_or_else(|e| e.into_inner());
    f(m)
}

/// Decodes CDR bytes of one topic into an input (replay); `Err` = malformed.
pub(crate) type Decode<I> = Box<dyn FnMut(&[u8]) -> Result<Option<I>, String> + Send>;

/// Makes the live subscription of one topic and returns its malformed counter.
pub(crate) type Subscribe<I> = Box<
    dyn FnOnce(
            &mut crate::dds::RosNode,
            &mut crate::driver::Driver<I>,
            &str,
        ) -> Result<Arc<std::sync::atomic::AtomicU64>, crate::NodeError>
        + Send,
>;

/// One input topic.
pub(crate) struct InputSpec<I: Send + 'static> {
    pub topic: String,
    pub ros_type: &'static str,
    #[allow(dead_code)] // kept for a future play transport (offered QoS)
    pub qos: QosPreset,
    pub required: Option<String>,
    pub decode: Decode<I>,
    /// None for a recorded source (live it comes from the source, not DDS).
    pub subscribe: Option<Subscribe<I>>,
}

/// One output topic.
pub(crate) struct OutputSpec {
    pub topic: String,
    pub qos: QosPreset,
    pub make_spec: fn(&str) -> ste_rosbag::TopicSpec,
    pub make_pub: MakePub,
}

pub(crate) type MakePub = fn(
    &mut crate::dds::RosNode,
    &str,
    QosPreset,
) -> Result<Box<dyn std::any::Any + Send>, crate::NodeError>;

/// A live-only source polled on a thread of its own (e.g. an iceoryx2 receiver): `poll(now)`
/// returns the messages it has (in the recorded topic's type).
pub trait Source<M>: 'static {
    /// Take what arrived by `now` (the node's clock).
    fn poll(&mut self, now: Time) -> Vec<M>;
}

/// Opens a [`Source`] on its polling thread (iceoryx2 ports stay on the thread that made them).
pub type OpenSource<M> = Box<dyn FnOnce() -> Result<Box<dyn Source<M>>, String> + Send>;

pub(crate) type SpawnSource<I> = Box<
    dyn FnOnce(
            &mut crate::dds::RosNode,
            async_channel::Sender<I>,
        ) -> Result<crate::live::SourceThread, crate::NodeError>
        + Send,
>;

/// A live source, recorded on a topic.
pub(crate) struct SourceSpec<I> {
    pub name: String,
    pub spawn: SpawnSource<I>,
}

/// A timer.
pub(crate) struct TimerSpec<I> {
    pub period: Duration,
    pub make: Box<dyn Fn() -> I + Send>,
}

/// The topics, timers and sources of a node, declared by [`NodeCodec::build`].
pub struct Wiring<I: Send + 'static> {
    pub(crate) inputs: Vec<InputSpec<I>>,
    pub(crate) outputs: Vec<OutputSpec>,
    pub(crate) timers: Vec<TimerSpec<I>>,
    pub(crate) sources: Vec<SourceSpec<I>>,
    pub(crate) diagnostics_topic: String,
}

impl<I: Send + 'static> Default for Wiring<I> {
    fn default() -> Self {
        Self {
            inputs: Vec::new(),
            outputs: Vec::new(),
            timers: Vec::new(),
            sources: Vec::new(),
            diagnostics_topic: "/diagnostics".into(),
        }
    }
}

fn decoder<M: RosMessage, I: 'static>(map: SharedMap<M, I>) -> Decode<I> {
    Box::new(move |bytes: &[u8]| {
        let m = ste_msgs::from_cdr::<M>(bytes).map_err(|e| e.to_string())?;
        Ok(call(&map, m))
    })
}

impl<I: Send + 'static> Wiring<I> {
    /// An input topic of type `M` (name as written: relative names resolve in the node's
    /// namespace, `-r` remaps): each well-formed message goes through `map` (None: ignored).
    pub fn input<M: RosMessage>(
        &mut self,
        topic: &str,
        qos: QosPreset,
        map: impl FnMut(M) -> Option<I> + Send + 'static,
    ) -> &mut Self {
        let map: SharedMap<M, I> = Arc::new(Mutex::new(Box::new(map)));
        let live = map.clone();
        let subscribe: Subscribe<I> = Box::new(move |node, driver, abs| {
            let sub = node.subscription::<M>(abs, qos)?;
            let counter = sub.malformed_counter();
            driver.subscribe(sub, move |m| call(&live, m));
            Ok(counter)
        });
        self.inputs.push(InputSpec {
            topic: topic.into(),
            ros_type: M::ROS_TYPE,
            qos,
            required: None,
            decode: decoder(map),
            subscribe: Some(subscribe),
        });
        self
    }

    /// Make the last declared input required in replay: a bag without it is an error that
    /// names `what` (e.g. the parameter naming the topic).
    pub fn required(&mut self, what: &str) -> &mut Self {
        if let Some(i) = self.inputs.last_mut() {
            i.required = Some(what.into());
        }
        self
    }

    /// A periodic input: every `period` live (on `/clock` under `use_sim_time`), synthesised
    /// at the same period from the first message in replay.
    pub fn timer(&mut self, period: Duration, make: impl Fn() -> I + Send + 'static) -> &mut Self {
        self.timers.push(TimerSpec {
            period,
            make: Box::new(make),
        });
        self
    }

    /// An output topic of type `M`.
    pub fn output<M: RosMessage>(&mut self, topic: &str, qos: QosPreset) -> Output<M> {
        fn spec<M: RosMessage>(name: &str) -> ste_rosbag::TopicSpec {
            ste_rosbag::TopicSpec::of::<M>(name)
        }
        fn make<M: RosMessage>(
            node: &mut crate::dds::RosNode,
            abs: &str,
            qos: QosPreset,
        ) -> Result<Box<dyn std::any::Any + Send>, crate::NodeError> {
            Ok(Box::new(node.publisher::<M>(abs, qos)?))
        }
        self.outputs.push(OutputSpec {
            topic: topic.into(),
            qos,
            make_spec: spec::<M>,
            make_pub: make::<M>,
        });
        Output {
            id: self.outputs.len() - 1,
            _m: std::marker::PhantomData,
        }
    }

    /// The `/diagnostics` topic (default `/diagnostics`).
    pub fn diagnostics_topic(&mut self, topic: &str) -> &mut Self {
        self.diagnostics_topic = topic.into();
        self
    }

    /// A source that exists only live (e.g. the navigator's iceoryx2 intent), polled every
    /// `period` on a thread of its own. Live, each of its messages is published on `topic` (so
    /// `ros2 bag record` keeps it) and fed through `map`; in replay, `topic` is read from the bag
    /// like any input. `open` runs on the polling thread; its error stops the start-up.
    pub fn recorded_source<M: RosMessage>(
        &mut self,
        topic: &str,
        period: Duration,
        open: OpenSource<M>,
        map: impl FnMut(M) -> Option<I> + Send + 'static,
    ) -> &mut Self {
        let map: SharedMap<M, I> = Arc::new(Mutex::new(Box::new(map)));
        let live = map.clone();
        let name = topic.to_string();
        let topic_owned = topic.to_string();
        let spawn: SpawnSource<I> = Box::new(move |node, tx| {
            let publisher = node.publisher::<M>(&topic_owned, QosPreset::Commands)?;
            crate::live::spawn_source(
                &topic_owned,
                period,
                node.clock(),
                open,
                publisher,
                move |m| match call(&live, m) {
                    Some(i) => tx.send_blocking(i).map_err(|_| ()),
                    None => Ok(()),
                },
            )
        });
        self.inputs.push(InputSpec {
            topic: topic.into(),
            ros_type: M::ROS_TYPE,
            qos: QosPreset::Commands,
            required: None,
            decode: decoder(map),
            subscribe: None,
        });
        self.sources.push(SourceSpec { name, spawn });
        self
    }
}

/// Malformed-input counts per topic, and the `/diagnostics` status that reports them.
#[derive(Debug, Default)]
pub(crate) struct MalformedReport {
    reported: Vec<u64>,
}

impl MalformedReport {
    /// If any count grew since the last report, the status to publish.
    pub fn check<S: Sink>(
        &mut self,
        node: &str,
        topics: &[String],
        counts: &[u64],
        now: Time,
        sink: &mut S,
    ) {
        if self.reported.len() != counts.len() {
            self.reported = vec![0; counts.len()];
        }
        if counts == self.reported.as_slice() {
            return;
        }
        self.reported = counts.to_vec();
        let total: u64 = counts.iter().sum();
        let values: Vec<(&str, String)> = topics
            .iter()
            .zip(counts)
            .filter(|(_, n)| **n > 0)
            .map(|(t, n)| (t.as_str(), n.to_string()))
            .collect();
        let name = format!("{node}: inputs");
        let message = format!("dropped {total} malformed message(s)");
        sink.diagnostic(now, &name, DiagLevel::Warn, &message, &values);
    }
}

/// Resolve a node's topic name as the live node does (namespace, `~`, `-r` rules).
pub(crate) fn resolve(args: &crate::RosArgs, node: &str, ns: &str, topic: &str) -> String {
    args.remap_topic(node, ns, topic)
}

/// Load a node's parameters exactly as both transports do.
pub fn load_params<N: NodeCodec>(
    args: &crate::RosArgs,
) -> Result<ParamStore, crate::params::ParamError> {
    let node = args.node_name(N::NAME);
    let ns = args.namespace(N::NAME, "/");
    let fqn = crate::args::expand(&ns, &node, "~");
    let mut store = ParamStore::load_open(N::declare(), args, &fqn)?;
    N::finish_params(&mut store);
    Ok(store)
}
