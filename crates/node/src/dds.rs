//! The live DDS transport on `ros2-client` / RustDDS: a ROS 2 node with remapped names, typed
//! publishers and subscriptions over `ste-msgs`, the six `rcl_interfaces` parameter services
//! (descriptions and ranges served, a rejected set says why), `use_sim_time` with `/clock`,
//! `/rosout` and `/diagnostics`.
//!
//! Background work (discovery, parameter services, `/clock`, `/rosout`) runs on one thread
//! started by [`RosNode::start`].

use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use futures::{FutureExt, StreamExt};
use ros2_client::parameters::raw;
use ros2_client::rcl_interfaces as rcl;
use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, NodeName, NodeOptions, ParameterValue,
    ServiceMapping, ServiceTypeName,
};
use serde::Serialize;
use serde::de::DeserializeOwned;
use ste_msgs::RosMessage;
use ste_msgs::builtin_interfaces::Time as RosTime;
use ste_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use ste_msgs::rcl_interfaces::Log;
use ste_msgs::rosgraph_msgs::Clock;
use ste_msgs::std_msgs::Header;

use crate::args::RosArgs;
use crate::params::{ParamDecl, ParamError, ParamStore, ParamValue, Range};
use crate::qos::{Direction, Qos, QosError, QosPreset};
use crate::time::ClockHistory;

/// Errors of the DDS transport.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum NodeError {
    /// Parameters failed to load.
    #[error(transparent)]
    Params(#[from] ParamError),
    /// Bad `qos_overrides.*`.
    #[error(transparent)]
    Qos(#[from] QosError),
    /// Bad environment (`ROS_DOMAIN_ID`).
    #[error(transparent)]
    Env(#[from] crate::EnvError),
    /// An invalid node, namespace or topic name.
    #[error("invalid ROS name `{name}`: {cause}")]
    Name {
        /// The name.
        name: String,
        /// Why.
        cause: String,
    },
    /// ros2-client / RustDDS refused to create something.
    #[error("cannot create {what}: {cause}")]
    Create {
        /// What.
        what: String,
        /// Why.
        cause: String,
    },
    /// A publish failed.
    #[error("publish on {topic}: {cause}")]
    Publish {
        /// Topic.
        topic: String,
        /// Why.
        cause: String,
    },
}

fn create(what: impl Into<String>) -> impl FnOnce(ros2_client::CreateError) -> NodeError {
    let what = what.into();
    move |e| NodeError::Create {
        what,
        cause: format!("{e:?}"),
    }
}

/// Split `pkg/msg/Type` into a ros2-client type name.
fn type_name<M: RosMessage>() -> MessageTypeName {
    let mut parts = M::ROS_TYPE.split('/');
    let pkg = parts.next().unwrap_or_default();
    let ty = parts.next_back().unwrap_or_default();
    MessageTypeName::new(pkg, ty)
}

/// A typed publisher.
pub struct Publisher<M: RosMessage> {
    inner: ros2_client::Publisher<M>,
    topic: String,
}

impl<M: RosMessage + Serialize> Publisher<M> {
    /// Publish one message.
    pub fn publish(&self, msg: M) -> Result<(), NodeError> {
        self.inner.publish(msg).map_err(|e| NodeError::Publish {
            topic: self.topic.clone(),
            cause: format!("{e:?}"),
        })
    }
    /// The absolute (remapped) topic name.
    pub fn topic(&self) -> &str {
        &self.topic
    }
    /// Number of matched subscriptions.
    pub fn subscription_count(&self, node: &RosNode) -> usize {
        self.inner.get_subscription_count(&node.node)
    }
}

/// A typed subscription that drops and counts malformed samples.
pub struct Subscription<M: RosMessage> {
    inner: ros2_client::Subscription<M>,
    topic: String,
    malformed: Arc<AtomicU64>,
    node_malformed: Arc<AtomicU64>,
}

impl<M: RosMessage + DeserializeOwned> Subscription<M> {
    /// The absolute (remapped) topic name.
    pub fn topic(&self) -> &str {
        &self.topic
    }
    /// Samples dropped because they did not decode as `M`.
    pub fn malformed(&self) -> u64 {
        self.malformed.load(Ordering::Relaxed)
    }
    /// The counter behind [`Subscription::malformed`], readable after the subscription moved
    /// into a driver.
    pub fn malformed_counter(&self) -> Arc<AtomicU64> {
        self.malformed.clone()
    }
    fn count_bad(&self, e: &dyn std::fmt::Debug) {
        self.malformed.fetch_add(1, Ordering::Relaxed);
        self.node_malformed.fetch_add(1, Ordering::Relaxed);
        tracing::warn!(topic = %self.topic, error = ?e, "dropped a malformed sample");
    }
    /// Take one message without waiting.
    pub fn try_take(&self) -> Option<M> {
        loop {
            match self.inner.take() {
                Ok(Some((m, _))) => return Some(m),
                Ok(None) => return None,
                Err(e) => self.count_bad(&e),
            }
        }
    }
    /// Wait for the next well-formed message.
    pub async fn next(&self) -> M {
        self.next_stamped().await.0
    }
    /// Wait for the next well-formed message, with its DDS source timestamp (the publisher's
    /// system clock, ns; `None` when the publisher sent none).
    pub async fn next_stamped(&self) -> (M, Option<i64>) {
        loop {
            match self.inner.async_take().await {
                Ok((m, info)) => return (m, info.source_timestamp().map(|t| t.to_nanos())),
                Err(e) => self.count_bad(&e),
            }
        }
    }
    /// [`Subscription::try_take`] with the DDS source timestamp.
    pub fn try_take_stamped(&self) -> Option<(M, Option<i64>)> {
        loop {
            match self.inner.take() {
                Ok(Some((m, info))) => {
                    return Some((m, info.source_timestamp().map(|t| t.to_nanos())));
                }
                Ok(None) => return None,
                Err(e) => self.count_bad(&e),
            }
        }
    }
}

/// The `/diagnostics` helper: one component's status, published as a `DiagnosticArray`.
pub struct Diagnostics {
    publisher: Publisher<DiagnosticArray>,
    hardware_id: String,
}

/// Diagnostic level.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DiagLevel {
    /// OK.
    Ok,
    /// WARN.
    Warn,
    /// ERROR.
    Error,
    /// STALE.
    Stale,
}

impl Diagnostics {
    /// Publish one status for component `name`.
    pub fn publish(
        &self,
        now_ns: i64,
        name: &str,
        level: DiagLevel,
        message: &str,
        values: &[(&str, String)],
    ) -> Result<(), NodeError> {
        self.publisher.publish(diagnostic_array(
            now_ns,
            &self.hardware_id,
            name,
            level,
            message,
            values,
        ))
    }
}

/// The `DiagnosticArray` of one status, as [`Diagnostics::publish`] sends it (also what replay
/// writes to `/diagnostics`).
pub fn diagnostic_array(
    now_ns: i64,
    hardware_id: &str,
    name: &str,
    level: DiagLevel,
    message: &str,
    values: &[(&str, String)],
) -> DiagnosticArray {
    let level = match level {
        DiagLevel::Ok => DiagnosticStatus::OK,
        DiagLevel::Warn => DiagnosticStatus::WARN,
        DiagLevel::Error => DiagnosticStatus::ERROR,
        DiagLevel::Stale => DiagnosticStatus::STALE,
    };
    DiagnosticArray {
        header: Header {
            stamp: ros_time(now_ns),
            frame_id: String::new(),
        },
        status: vec![DiagnosticStatus {
            level,
            name: name.into(),
            message: message.into(),
            hardware_id: hardware_id.into(),
            values: values
                .iter()
                .map(|(k, v)| KeyValue {
                    key: (*k).into(),
                    value: v.clone(),
                })
                .collect(),
        }],
    }
}

/// Nanoseconds to `builtin_interfaces/Time`.
pub fn ros_time(ns: i64) -> RosTime {
    RosTime {
        sec: i32::try_from(ns.div_euclid(1_000_000_000)).unwrap_or(i32::MAX),
        nanosec: u32::try_from(ns.rem_euclid(1_000_000_000)).unwrap_or(0),
    }
}

/// `builtin_interfaces/Time` to nanoseconds.
pub fn time_ns(t: &RosTime) -> i64 {
    i64::from(t.sec) * 1_000_000_000 + i64::from(t.nanosec)
}

/// Store a `/clock` sample as the node's sim time and in its history (keyed by the source
/// timestamp, or the arrival time when the publisher sent none).
fn apply_clock(sim: &AtomicI64, history: &Mutex<ClockHistory>, m: &Clock, src: Option<i64>) {
    let v = time_ns(&m.clock);
    sim.store(v, Ordering::Relaxed);
    history
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .push(src.unwrap_or_else(crate::time::wall_ns), v);
}

struct ParamServers {
    get: ros2_client::Server<rcl::GetParametersRequest, rcl::GetParametersResponse>,
    types: ros2_client::Server<rcl::GetParameterTypesRequest, rcl::GetParameterTypesResponse>,
    set: ros2_client::Server<rcl::SetParametersRequest, rcl::SetParametersResponse>,
    set_atomic:
        ros2_client::Server<rcl::SetParametersRequest, rcl::SetParametersAtomicallyResponse>,
    list: ros2_client::Server<rcl::ListParametersRequest, rcl::ListParametersResponse>,
    describe: ros2_client::Server<rcl::DescribeParametersRequest, rcl::DescribeParametersResponse>,
}

type ChangeTx = async_channel::Sender<(String, ParamValue)>;
type Validator = Box<dyn Fn(&ParamStore) -> Result<(), String> + Send>;
type SharedValidator = Arc<Mutex<Option<Validator>>>;

/// A ROS 2 node on DDS.
pub struct RosNode {
    node: ros2_client::Node,
    name: String,
    namespace: String,
    args: RosArgs,
    params: Arc<Mutex<ParamStore>>,
    malformed: Arc<AtomicU64>,
    sim_time: Arc<AtomicI64>,
    /// `/clock` samples by source timestamp (see [`ClockHistory`]).
    clock_history: Arc<Mutex<ClockHistory>>,
    use_sim_time: Arc<AtomicBool>,
    servers: Option<ParamServers>,
    clock: Option<Arc<Subscription<Clock>>>,
    rosout: Option<Publisher<Log>>,
    param_changes: (ChangeTx, async_channel::Receiver<(String, ParamValue)>),
    validator: SharedValidator,
    bg: Option<std::thread::JoinHandle<()>>,
    stop: Option<async_channel::Sender<()>>,
}

fn to_client(v: &ParamValue) -> ParameterValue {
    match v.clone() {
        ParamValue::Bool(b) => ParameterValue::Boolean(b),
        ParamValue::Integer(i) => ParameterValue::Integer(i),
        ParamValue::Double(d) => ParameterValue::Double(d),
        ParamValue::String(s) => ParameterValue::String(s),
        ParamValue::ByteArray(b) => ParameterValue::ByteArray(b),
        ParamValue::BoolArray(b) => ParameterValue::BooleanArray(b),
        ParamValue::IntegerArray(b) => ParameterValue::IntegerArray(b),
        ParamValue::DoubleArray(b) => ParameterValue::DoubleArray(b),
        ParamValue::StringArray(b) => ParameterValue::StringArray(b),
    }
}

fn from_client(v: ParameterValue) -> Option<ParamValue> {
    Some(match v {
        ParameterValue::NotSet => return None,
        ParameterValue::Boolean(b) => ParamValue::Bool(b),
        ParameterValue::Integer(i) => ParamValue::Integer(i),
        ParameterValue::Double(d) => ParamValue::Double(d),
        ParameterValue::String(s) => ParamValue::String(s),
        ParameterValue::ByteArray(b) => ParamValue::ByteArray(b),
        ParameterValue::BooleanArray(b) => ParamValue::BoolArray(b),
        ParameterValue::IntegerArray(b) => ParamValue::IntegerArray(b),
        ParameterValue::DoubleArray(b) => ParamValue::DoubleArray(b),
        ParameterValue::StringArray(b) => ParamValue::StringArray(b),
    })
}

fn raw_value(v: Option<&ParamValue>) -> raw::ParameterValue {
    v.map_or(ParameterValue::NotSet, to_client).into()
}

fn type_code(v: Option<&ParamValue>) -> u8 {
    ParameterValue::to_parameter_type_raw(&v.map_or(ParameterValue::NotSet, to_client))
}

#[allow(clippy::disallowed_methods)] // the node runtime owns the wall clock
fn system_now_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}

impl RosNode {
    /// Create the node: name and namespace from `__node`/`__ns` remapping (defaults given),
    /// parameters from defaults, `--params-file`s and `-p`, domain from `ROS_DOMAIN_ID`.
    pub fn new(
        default_name: &str,
        default_namespace: &str,
        decls: Vec<ParamDecl>,
        args: RosArgs,
    ) -> Result<Self, NodeError> {
        Self::build(default_name, default_namespace, args, |a, f| {
            ParamStore::load(decls, a, f)
        })
    }

    /// Like [`RosNode::new`], but every parameter found in the files and `-p` for this node is
    /// accepted and served (see [`ParamStore::load_open`]); the caller checks them with its typed
    /// struct and installs [`RosNode::set_validator`] for run-time sets.
    pub fn new_open(
        default_name: &str,
        default_namespace: &str,
        decls: Vec<ParamDecl>,
        args: RosArgs,
    ) -> Result<Self, NodeError> {
        Self::build(default_name, default_namespace, args, |a, f| {
            ParamStore::load_open(decls, a, f)
        })
    }

    /// Check every parameter set received through the services against all parameters as they
    /// would be after it (e.g. the typed struct's `validate()`); `Err` is the reason sent back.
    pub fn set_validator(&self, f: impl Fn(&ParamStore) -> Result<(), String> + Send + 'static) {
        if let Ok(mut v) = self.validator.lock() {
            *v = Some(Box::new(f));
        }
    }

    fn build(
        default_name: &str,
        default_namespace: &str,
        args: RosArgs,
        load: impl FnOnce(&RosArgs, &str) -> Result<ParamStore, ParamError>,
    ) -> Result<Self, NodeError> {
        let name = args.node_name(default_name);
        let namespace = args.namespace(default_name, default_namespace);
        let fqn = crate::args::expand(&namespace, &name, "~");
        let params = load(&args, &fqn)?;
        let use_sim = params.bool("use_sim_time").unwrap_or(false);
        let domain = crate::domain_id_from_env()?;
        let ctx = Context::with_options(ContextOptions::new().domain_id(domain))
            .map_err(create(format!("DDS participant in domain {domain}")))?;
        let node_name = NodeName::new(&namespace, &name).map_err(|e| NodeError::Name {
            name: fqn.clone(),
            cause: format!("{e:?}"),
        })?;
        let node = ctx
            .new_node(
                node_name,
                NodeOptions::new()
                    .enable_rosout(false)
                    .start_parameter_services(false),
            )
            .map_err(|e| NodeError::Create {
                what: format!("node {fqn}"),
                cause: format!("{e:?}"),
            })?;
        let mut me = Self {
            node,
            name,
            namespace,
            args,
            params: Arc::new(Mutex::new(params)),
            malformed: Arc::new(AtomicU64::new(0)),
            sim_time: Arc::new(AtomicI64::new(0)),
            clock_history: Arc::default(),
            use_sim_time: Arc::new(AtomicBool::new(use_sim)),
            servers: None,
            clock: None,
            rosout: None,
            param_changes: async_channel::unbounded(),
            validator: Arc::new(Mutex::new(None)),
            bg: None,
            stop: None,
        };
        me.servers = Some(me.create_param_servers()?);
        me.clock = Some(Arc::new(
            // best effort as rclcpp's ClockQoS, but deep: every sample goes into the clock
            // history, also when the background thread is slow to take them
            me.subscription_qos::<Clock>(
                "/clock",
                Qos {
                    depth: Some(1000),
                    ..QosPreset::SensorData.qos()
                },
            )?,
        ));
        let rosout_qos = Qos {
            reliable: true,
            transient_local: true,
            depth: Some(1000),
        };
        me.rosout = Some(me.publisher_qos::<Log>("/rosout", rosout_qos)?);
        Ok(me)
    }

    fn create_param_servers(&mut self) -> Result<ParamServers, NodeError> {
        Ok(ParamServers {
            get: self.service_server("get_parameters", "rcl_interfaces", "GetParameters")?,
            types: self.service_server(
                "get_parameter_types",
                "rcl_interfaces",
                "GetParameterTypes",
            )?,
            set: self.service_server("set_parameters", "rcl_interfaces", "SetParameters")?,
            set_atomic: self.service_server(
                "set_parameters_atomically",
                "rcl_interfaces",
                "SetParametersAtomically",
            )?,
            list: self.service_server("list_parameters", "rcl_interfaces", "ListParameters")?,
            describe: self.service_server(
                "describe_parameters",
                "rcl_interfaces",
                "DescribeParameters",
            )?,
        })
    }

    /// Node name (after `__node` remapping).
    pub fn name(&self) -> &str {
        &self.name
    }
    /// Namespace (after `__ns` remapping, absolute).
    pub fn namespace(&self) -> &str {
        &self.namespace
    }
    /// `/ns/name`.
    pub fn fully_qualified_name(&self) -> String {
        crate::args::expand(&self.namespace, &self.name, "~")
    }
    /// The parsed command line.
    pub fn args(&self) -> &RosArgs {
        &self.args
    }
    /// A snapshot of the parameters.
    pub fn params(&self) -> ParamStore {
        self.params
            .lock()
            .map(|p| p.clone())
            .unwrap_or_else(|e| e.into_inner().clone())
    }
    /// A closure returning a snapshot of the served parameters (for other threads).
    pub fn params_handle(&self) -> impl Fn() -> ParamStore + Send + 'static {
        let p = self.params.clone();
        move || {
            p.lock()
                .map(|p| p.clone())
                .unwrap_or_else(|e| e.into_inner().clone())
        }
    }
    /// Change the served parameters in place (e.g. mark some read-only after loading).
    pub fn edit_params(&self, f: impl FnOnce(&mut ParamStore)) {
        let mut p = self.params.lock().unwrap_or_else(|e| e.into_inner());
        f(&mut p);
    }
    /// Parameters accepted through the set services since the last call (name, new value).
    pub fn param_changes(&self) -> async_channel::Receiver<(String, ParamValue)> {
        self.param_changes.1.clone()
    }
    /// Malformed samples dropped by all subscriptions of this node.
    pub fn malformed(&self) -> u64 {
        self.malformed.load(Ordering::Relaxed)
    }
    /// A topic name as this node sees it (expanded and remapped).
    pub fn resolve(&self, topic: &str) -> String {
        self.args.remap_topic(&self.name, &self.namespace, topic)
    }
    /// Current time in nanoseconds: `/clock` when `use_sim_time`, else the system clock.
    pub fn now_ns(&self) -> i64 {
        if self.use_sim_time.load(Ordering::Relaxed) {
            self.sim_time.load(Ordering::Relaxed)
        } else {
            system_now_ns()
        }
    }
    /// The `/clock` time (ns; 0 before the first message) when the node started with
    /// `use_sim_time`, for timers on sim time; `None` on the system clock.
    pub fn sim_clock(&self) -> Option<Arc<AtomicI64>> {
        self.use_sim_time
            .load(Ordering::Relaxed)
            .then(|| self.sim_time.clone())
    }
    /// Under `use_sim_time`: a function that takes every `/clock` sample already received and
    /// stores the newest, for a driver to call before it reads the clock for an input. The
    /// background thread applies `/clock` too, but it may not have woken yet when an input that
    /// arrived after a `/clock` sample is handled (a player publishing each message's time just
    /// before it, `bag play --clock-topics-all`, would see the input handled at the previous time).
    pub fn sim_clock_sync(&self) -> Option<impl Fn() + Send + 'static> {
        let sub = self.clock.clone()?;
        let sim = self.sim_time.clone();
        let history = self.clock_history.clone();
        self.use_sim_time
            .load(Ordering::Relaxed)
            .then_some(move || {
                while let Some((m, src)) = sub.try_take_stamped() {
                    apply_clock(&sim, &history, &m, src);
                }
            })
    }
    /// Under `use_sim_time`: the `/clock` value that was current when a message with this DDS
    /// source timestamp was published ([`ClockHistory::at`]), for a driver that times each
    /// input by its publication rather than its arrival.
    pub fn sim_clock_at(&self) -> Option<impl Fn(i64) -> Option<i64> + Send + 'static> {
        let history = self.clock_history.clone();
        self.use_sim_time
            .load(Ordering::Relaxed)
            .then_some(move |src: i64| {
                history
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner)
                    .at(src)
            })
    }
    /// A clock closure for drivers and the tracing bridge.
    pub fn clock(&self) -> impl Fn() -> i64 + Send + Sync + 'static {
        let sim = self.sim_time.clone();
        let use_sim = self.use_sim_time.clone();
        move || {
            if use_sim.load(Ordering::Relaxed) {
                sim.load(Ordering::Relaxed)
            } else {
                system_now_ns()
            }
        }
    }

    fn resolved_qos(
        &self,
        topic: &str,
        preset: QosPreset,
        dir: Direction,
    ) -> Result<Qos, NodeError> {
        let p = self.params.lock().unwrap_or_else(|e| e.into_inner());
        Ok(preset.qos().with_overrides(&p, topic, dir)?)
    }

    fn topic<M: RosMessage>(
        &self,
        abs: &str,
        qos: &Qos,
    ) -> Result<ros2_client::dds::rustdds::Topic, NodeError> {
        let name = Name::parse(abs).map_err(|e| NodeError::Name {
            name: abs.into(),
            cause: format!("{e:?}"),
        })?;
        self.node
            .create_topic(&name, type_name::<M>(), &qos.profile())
            .map_err(create(format!("topic {abs}")))
    }

    /// A service server `<node>/<service>` of type `pkg/srv/ty` (reliable, keep last 10; the
    /// request mapping of rmw_fastrtps), e.g. the lifecycle services. Poll it from any thread
    /// once [`RosNode::start`] runs the spinner.
    pub fn service_server<Req, Resp>(
        &mut self,
        service: &str,
        pkg: &str,
        ty: &str,
    ) -> Result<ros2_client::Server<Req, Resp>, NodeError>
    where
        Req: ros2_client::Message + Clone + 'static,
        Resp: ros2_client::Message + 'static,
    {
        let fqn = self.fully_qualified_name();
        let n = Name::new(&fqn, service).map_err(|e| NodeError::Name {
            name: format!("{fqn}/{service}"),
            cause: format!("{e:?}"),
        })?;
        let qos = ros2_client::QosProfile::publisher_default()
            .history(ros2_client::qos::History::KeepLast { depth: 10 });
        self.node
            .create_server(
                ServiceMapping::Enhanced,
                &n,
                &ServiceTypeName::new(pkg, ty),
                qos.clone(),
                qos,
            )
            .map_err(create(format!("service {fqn}/{service}")))
    }

    /// A publisher on `topic` (remapped) with a preset, overridable by `qos_overrides.<topic>.publisher.*`.
    pub fn publisher<M: RosMessage>(
        &mut self,
        topic: &str,
        preset: QosPreset,
    ) -> Result<Publisher<M>, NodeError> {
        let abs = self.resolve(topic);
        let qos = self.resolved_qos(&abs, preset, Direction::Publisher)?;
        self.publisher_qos(&abs, qos)
    }

    fn publisher_qos<M: RosMessage>(
        &mut self,
        abs: &str,
        qos: Qos,
    ) -> Result<Publisher<M>, NodeError> {
        let t = self.topic::<M>(abs, &qos)?;
        let inner = self
            .node
            .create_publisher::<M>(&t, Some(qos.profile()))
            .map_err(create(format!("publisher on {abs}")))?;
        Ok(Publisher {
            inner,
            topic: abs.into(),
        })
    }

    /// A subscription on `topic` (remapped), overridable by `qos_overrides.<topic>.subscription.*`.
    pub fn subscription<M: RosMessage>(
        &mut self,
        topic: &str,
        preset: QosPreset,
    ) -> Result<Subscription<M>, NodeError> {
        let abs = self.resolve(topic);
        let qos = self.resolved_qos(&abs, preset, Direction::Subscription)?;
        self.subscription_qos(&abs, qos)
    }

    fn subscription_qos<M: RosMessage>(
        &mut self,
        abs: &str,
        qos: Qos,
    ) -> Result<Subscription<M>, NodeError> {
        let t = self.topic::<M>(abs, &qos)?;
        let inner = self
            .node
            .create_subscription::<M>(&t, Some(qos.profile()))
            .map_err(create(format!("subscription on {abs}")))?;
        Ok(Subscription {
            inner,
            topic: abs.into(),
            malformed: Arc::new(AtomicU64::new(0)),
            node_malformed: self.malformed.clone(),
        })
    }

    /// A diagnostics publisher on `topic` (remapped; commands QoS).
    pub fn diagnostics_on(
        &mut self,
        topic: &str,
        hardware_id: &str,
    ) -> Result<Diagnostics, NodeError> {
        Ok(Diagnostics {
            publisher: self.publisher(topic, QosPreset::Commands)?,
            hardware_id: hardware_id.into(),
        })
    }

    /// The `/diagnostics` publisher (commands QoS).
    pub fn diagnostics(&mut self, hardware_id: &str) -> Result<Diagnostics, NodeError> {
        Ok(Diagnostics {
            publisher: self.publisher("/diagnostics", QosPreset::Commands)?,
            hardware_id: hardware_id.into(),
        })
    }

    /// Start the background thread: discovery spinner, parameter services, `/clock`, and the
    /// `/rosout` bridge (tracing events recorded by [`crate::rosout_layer`] go out from now on).
    pub fn start(&mut self) -> Result<(), NodeError> {
        if self.bg.is_some() {
            return Ok(());
        }
        let spinner = self.node.spinner().map_err(create("spinner"))?;
        let Some(servers) = self.servers.take() else {
            return Ok(());
        };
        let clock = self.clock.clone();
        let rosout = self.rosout.take();
        let (stop_tx, stop_rx) = async_channel::bounded::<()>(1);
        let (log_tx, log_rx) = async_channel::bounded::<Log>(1000);
        // rcl logger name: the fully qualified name with dots (`robot1.peer2`)
        let logger = self
            .fully_qualified_name()
            .trim_start_matches('/')
            .replace('/', ".");
        crate::logging::attach(log_tx, logger, self.clock());
        let params = self.params.clone();
        let changes = self.param_changes.0.clone();
        let validator = self.validator.clone();
        let sim = self.sim_time.clone();
        let clock_history = self.clock_history.clone();
        let use_sim = self.use_sim_time.clone();
        let fqn = self.fully_qualified_name();
        let h = std::thread::Builder::new()
            .name("ste-node-bg".into())
            .spawn(move || {
                smol::block_on(background(BgTask {
                    spinner,
                    servers,
                    clock,
                    rosout,
                    log_rx,
                    stop_rx,
                    params,
                    changes,
                    validator,
                    sim,
                    clock_history,
                    use_sim,
                    fqn,
                }))
            })
            .map_err(|e| NodeError::Create {
                what: "background thread".into(),
                cause: e.to_string(),
            })?;
        self.bg = Some(h);
        self.stop = Some(stop_tx);
        Ok(())
    }
}

impl Drop for RosNode {
    fn drop(&mut self) {
        crate::logging::detach();
        if self.bg.is_some() {
            self.node.stop_spinner();
        }
        if let Some(s) = self.stop.take() {
            let _ = s.try_send(());
        }
        if let Some(h) = self.bg.take() {
            let _ = h.join();
        }
    }
}

struct BgTask {
    spinner: ros2_client::Spinner,
    servers: ParamServers,
    clock: Option<Arc<Subscription<Clock>>>,
    rosout: Option<Publisher<Log>>,
    log_rx: async_channel::Receiver<Log>,
    stop_rx: async_channel::Receiver<()>,
    params: Arc<Mutex<ParamStore>>,
    changes: async_channel::Sender<(String, ParamValue)>,
    validator: SharedValidator,
    sim: Arc<AtomicI64>,
    clock_history: Arc<Mutex<ClockHistory>>,
    use_sim: Arc<AtomicBool>,
    fqn: String,
}

fn descriptor(store: &ParamStore, name: &str) -> raw::ParameterDescriptor {
    let (description, range, read_only) = store
        .decl(name)
        .map(|d| (d.description.clone(), d.range, d.read_only))
        .unwrap_or_else(|| (String::new(), None, false));
    let (floating_point_range, integer_range) = match range {
        Some(Range::Double(a, b)) => (
            vec![raw::FloatingPointRange {
                from_value: a,
                to_value: b,
                step: 0.0,
            }],
            vec![],
        ),
        Some(Range::Integer(a, b)) => (
            vec![],
            vec![raw::IntegerRange {
                from_value: a,
                to_value: b,
                step: 0,
            }],
        ),
        None => (vec![], vec![]),
    };
    raw::ParameterDescriptor {
        name: name.into(),
        r#type: type_code(store.get(name)),
        description,
        additional_constraints: String::new(),
        read_only,
        dynamic_typing: false,
        floating_point_range,
        integer_range,
    }
}

fn list(store: &ParamStore, prefixes: &[String], depth: u64) -> rcl::ListParametersResult {
    let within = |s: &str| depth == 0 || (s.matches('.').count() as u64) < depth;
    let mut names = Vec::new();
    let mut pre: Vec<String> = Vec::new();
    for n in store.names() {
        let ok = (prefixes.is_empty() && within(n))
            || prefixes.iter().any(|p| {
                n == p
                    || n.strip_prefix(p.as_str())
                        .and_then(|r| r.strip_prefix('.'))
                        .is_some_and(&within)
            });
        if ok {
            names.push(n.to_string());
            if let Some((ns, _)) = n.rsplit_once('.')
                && !pre.iter().any(|p| p == ns)
            {
                pre.push(ns.into());
            }
        }
    }
    rcl::ListParametersResult {
        names,
        prefixes: pre,
    }
}

async fn background(t: BgTask) {
    // Move the spinner out; the rest stays borrowed by the loop.
    let (spinner, t) = {
        let BgTask {
            spinner,
            servers,
            clock,
            rosout,
            log_rx,
            stop_rx,
            params,
            changes,
            validator,
            sim,
            clock_history,
            use_sim,
            fqn,
        } = t;
        (
            spinner,
            BgTask2 {
                servers,
                clock,
                rosout,
                log_rx,
                stop_rx,
                inner: BgTaskState {
                    params,
                    changes,
                    validator,
                    use_sim,
                },
                sim,
                clock_history,
                fqn,
            },
        )
    };
    let spin = spinner.spin().fuse();
    futures::pin_mut!(spin);
    let s = &t.servers;
    let get = s.get.receive_request_stream();
    let types = s.types.receive_request_stream();
    let set = s.set.receive_request_stream();
    let set_atomic = s.set_atomic.receive_request_stream();
    let lst = s.list.receive_request_stream();
    let desc = s.describe.receive_request_stream();
    futures::pin_mut!(get, types, set, set_atomic, lst, desc);
    let clock_fut = async {
        match &t.clock {
            Some(c) => loop {
                let (m, src) = c.next_stamped().await;
                apply_clock(&t.sim, &t.clock_history, &m, src);
            },
            None => futures::future::pending::<()>().await,
        }
    }
    .fuse();
    futures::pin_mut!(clock_fut);
    let st = &t.inner;
    tracing::debug!(node = %t.fqn, "background started");
    loop {
        futures::select! {
            _ = t.stop_rx.recv().fuse() => break,
            r = spin => { if let Err(e) = r { tracing::error!(error = ?e, "spinner stopped"); } break; }
            () = clock_fut => {}
            log = t.log_rx.recv().fuse() => {
                if let (Ok(log), Some(p)) = (log, &t.rosout) { let _ = p.inner.publish(log); }
            }
            r = get.select_next_some() => if let Ok((id, req)) = r {
                let values = { let s = st.store(); req.names.iter().map(|n| raw_value(s.get(n))).collect() };
                let _ = t.servers.get.async_send_response(id, rcl::GetParametersResponse { values }).await;
            },
            r = types.select_next_some() => if let Ok((id, req)) = r {
                let values = { let s = st.store(); req.names.iter().map(|n| type_code(s.get(n))).collect() };
                let _ = t.servers.types.async_send_response(id, rcl::GetParameterTypesResponse { values }).await;
            },
            r = set.select_next_some() => if let Ok((id, req)) = r {
                let results = req.parameter.into_iter().map(|p| st.set_one(p)).collect();
                let _ = t.servers.set.async_send_response(id, rcl::SetParametersResponse { results }).await;
            },
            r = set_atomic.select_next_some() => if let Ok((id, req)) = r {
                let result = st.set_all(req.parameter);
                let _ = t.servers.set_atomic.async_send_response(id, rcl::SetParametersAtomicallyResponse { result }).await;
            },
            r = lst.select_next_some() => if let Ok((id, req)) = r {
                let result = list(&st.store(), &req.prefixes, req.depth);
                let _ = t.servers.list.async_send_response(id, rcl::ListParametersResponse { result }).await;
            },
            r = desc.select_next_some() => if let Ok((id, req)) = r {
                let values = { let s = st.store(); req.names.iter().map(|n| descriptor(&s, n)).collect() };
                let _ = t.servers.describe.async_send_response(id, rcl::DescribeParametersResponse { values }).await;
            },
        }
    }
}

struct BgTask2 {
    servers: ParamServers,
    clock: Option<Arc<Subscription<Clock>>>,
    rosout: Option<Publisher<Log>>,
    log_rx: async_channel::Receiver<Log>,
    stop_rx: async_channel::Receiver<()>,
    inner: BgTaskState,
    sim: Arc<AtomicI64>,
    clock_history: Arc<Mutex<ClockHistory>>,
    fqn: String,
}

struct BgTaskState {
    params: Arc<Mutex<ParamStore>>,
    changes: async_channel::Sender<(String, ParamValue)>,
    validator: SharedValidator,
    use_sim: Arc<AtomicBool>,
}

impl BgTaskState {
    fn store(&self) -> std::sync::MutexGuard<'_, ParamStore> {
        self.params.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn check(&self, trial: &ParamStore) -> Result<(), String> {
        match self.validator.lock() {
            Ok(v) => v.as_ref().map_or(Ok(()), |f| f(trial)),
            Err(_) => Ok(()),
        }
    }

    fn apply_ok(&self, name: String, v: ParamValue) {
        if name == "use_sim_time"
            && let ParamValue::Bool(b) = v
        {
            self.use_sim.store(b, Ordering::Relaxed);
        }
        tracing::info!(param = %name, value = %v, "parameter set");
        let _ = self.changes.try_send((name, v));
    }

    fn set_one(&self, p: raw::Parameter) -> raw::SetParametersResult {
        let name = p.name.clone();
        let r = match from_client(p.value.into()) {
            None => Err(format!(
                "parameter `{name}`: cannot unset a declared parameter"
            )),
            Some(v) => {
                let mut s = self.store();
                let mut trial = s.clone();
                trial
                    .set(&name, v.clone())
                    .and_then(|()| self.check(&trial))
                    .map(|()| {
                        *s = trial;
                        v
                    })
            }
        };
        match r {
            Ok(v) => {
                self.apply_ok(name, v);
                raw::SetParametersResult {
                    successful: true,
                    reason: String::new(),
                }
            }
            Err(reason) => {
                tracing::warn!(param = %name, %reason, "parameter set rejected");
                raw::SetParametersResult {
                    successful: false,
                    reason,
                }
            }
        }
    }

    fn set_all(&self, ps: Vec<raw::Parameter>) -> raw::SetParametersResult {
        let mut s = self.store();
        let mut trial = s.clone();
        let mut applied = Vec::new();
        for p in ps {
            let name = p.name.clone();
            let r = match from_client(p.value.into()) {
                None => Err(format!(
                    "parameter `{name}`: cannot unset a declared parameter"
                )),
                Some(v) => trial.set(&name, v.clone()).map(|()| v),
            };
            match r {
                Ok(v) => applied.push((name, v)),
                Err(reason) => {
                    return raw::SetParametersResult {
                        successful: false,
                        reason,
                    };
                }
            }
        }
        if let Err(reason) = self.check(&trial) {
            return raw::SetParametersResult {
                successful: false,
                reason,
            };
        }
        *s = trial;
        drop(s);
        for (n, v) in applied {
            self.apply_ok(n, v);
        }
        raw::SetParametersResult {
            successful: true,
            reason: String::new(),
        }
    }
}
