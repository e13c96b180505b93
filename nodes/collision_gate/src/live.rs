//! Live mode: `collision_gate --ros-args [-r ..] [-p ..] [--params-file ..]` on DDS via `ste-node`.
//!
//! The same [`CollisionGate`] core as replay, fed by live subscriptions (scan and odometry best
//! effort, commands and `/tf_static` reliable) and a `control_period` timer; `now` is the node's
//! clock (`/clock` under `use_sim_time`). On SIGINT/SIGTERM the core's `Shutdown` output (zero)
//! is published before the process exits. Parameters: every key of the node's
//! `ros__parameters` block is served through the ROS 2 parameter services; a rejected set names
//! the `GateParams` check that failed. Errors at start-up name the file, line and key.
//!
//! The navigator's iceoryx2 intent ([`crate::intent`]) is polled on a thread of its own every
//! `navigator_poll_period` with the node clock and fed into the same input queue: intents become
//! `Command { source: Navigator }`, heartbeats `NavigatorHeartbeat`, a dead or departed sender
//! `NavigatorDead` (found within `ste_node::shm::NODE_SCAN_PERIOD`, 0.1 s, plus one poll); silence
//! is judged by the core (`navigator_timeout`). Node-level parameters
//! (not the core's, see [`NODE_PARAM_KEYS`]): `navigator_intent_service` (string, default
//! `ste_vln/navigator/intent`, empty disables) and `navigator_poll_period` (s, default 0.01).
//!
//! `/diagnostics` carries one status per gated output: level OK for a pass, WARN for an
//! obstacle-driven stop or scaling, ERROR for a fail-safe fault; message = the state's reason;
//! values `action`, `reason`, `cmd_vel_in`, `cmd_vel_out`, `time_to_collision`, `nearest_obstacle_distance`.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::Context;
use ste_gate::{CollisionGate, GateInput, GateOutputs, GateParams, Time};
use ste_msgs::geometry_msgs::{Twist, TwistStamped};
use ste_msgs::nav_msgs::{OccupancyGrid, Odometry};
use ste_msgs::sensor_msgs::LaserScan;
use ste_msgs::ste_vln_msgs::GateState as GateStateMsg;
use ste_msgs::tf2_msgs::TFMessage;
use ste_node::dds::DiagLevel;
use ste_node::params::{ParamError, ParamStore};
use ste_node::shm::ShmReceiver;
use ste_node::{Core, Driver, ParamDecl, ParamValue, QosPreset, Range, RosArgs, RosNode, Shutdown};

use crate::convert;
use crate::intent::{self, IntentTracker, NavigatorIntent};

/// Node name of the gate (`__node:=` renames it).
pub const NODE_NAME: &str = "collision_gate";

/// Parameters of the live node itself, not of the core (removed before `GateParams` is read).
pub const NODE_PARAM_KEYS: &[&str] = &["navigator_intent_service", "navigator_poll_period"];

/// The live node's own parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct LiveParams {
    /// iceoryx2 service of the navigator's intent; empty: no navigator input.
    pub navigator_intent_service: String,
    /// s, how often the intent receiver is polled (and the sender's liveness judged).
    pub navigator_poll_period: f64,
}

/// Declarations of [`NODE_PARAM_KEYS`] (types, defaults, ranges, descriptions).
pub fn live_param_decls() -> Vec<ParamDecl> {
    vec![
        ParamDecl::new(
            "navigator_intent_service",
            ParamValue::String(intent::DEFAULT_SERVICE.into()),
            "iceoryx2 service of the navigator's velocity intent (ste_vln::NavigatorIntent); empty disables",
        )
        .read_only(),
        ParamDecl::new(
            "navigator_poll_period",
            ParamValue::Double(0.01),
            "s, period of polling the navigator intent receiver and judging its liveness",
        )
        .range(Range::Double(0.001, 1.0))
        .read_only(),
    ]
}

/// The live node's own parameters from the served store.
pub fn live_params(store: &ParamStore) -> LiveParams {
    LiveParams {
        navigator_intent_service: store
            .str("navigator_intent_service")
            .unwrap_or(intent::DEFAULT_SERVICE)
            .to_string(),
        navigator_poll_period: store.f64("navigator_poll_period").unwrap_or(0.01),
    }
}

/// The core plus the pure conversions its outputs need (ages, grid message).
struct LiveGate {
    gate: CollisionGate,
    params: GateParams,
}

/// One handled event, ready to publish.
struct Emit {
    now: Time,
    out: GateOutputs,
    state: Option<GateStateMsg>,
    grid: Option<OccupancyGrid>,
}

impl Core for LiveGate {
    type Input = GateInput;
    type Output = Emit;
    fn handle(&mut self, now_ns: i64, input: GateInput) -> Emit {
        let now = Time::from_nanos(now_ns);
        let out = self.gate.handle(now, input);
        let state = out.state.as_ref().map(|s| {
            let ages = self.gate.source_ages(now);
            convert::state_to_msg(s, &ages, &self.params.base_frame_id)
        });
        let grid = out
            .grid_due
            .then(|| convert::grid_to_msg(self.gate.grid(), now, &self.params.odom_frame_id));
        Emit {
            now,
            out,
            state,
            grid,
        }
    }
}

/// `collision_gate.<key>...` in a params error message → `<key>`.
fn key_of(msg: &str) -> Option<String> {
    let rest = msg.split("collision_gate.").nth(1)?;
    let end = rest
        .find(|c: char| c == ':' || c.is_whitespace())
        .unwrap_or(rest.len());
    Some(rest[..end].to_string())
}

/// The typed parameters from the served store (`qos_overrides.*` are the runtime's, not the gate's).
fn gate_params(store: &ParamStore) -> Result<GateParams, ParamError> {
    let mut y = store.to_yaml();
    if let Some(m) = y.as_mapping_mut() {
        m.remove("qos_overrides");
        for k in NODE_PARAM_KEYS {
            m.remove(*k);
        }
    }
    let p: GateParams = serde_yaml::from_value(y).map_err(|e| {
        let msg = e.to_string();
        let key = key_of(&msg).unwrap_or_default();
        store.error_at(&key, msg)
    })?;
    p.validate()
        .map_err(|e| store.error_at(&e.key, e.to_string()))?;
    Ok(p)
}

/// Parameters for a replay from ROS 2 arguments (`--ros-args [--params-file P] [-p k:=v]
/// [-r from:=to]`), read as the live node reads them (node name `__node`, default
/// `collision_gate`); `-r` rules rename the topic parameters as they would rename the live
/// node's topics.
pub fn params_from_ros_args(args: &RosArgs) -> Result<GateParams, ParamError> {
    let node = args.node_name(NODE_NAME);
    let ns = args.namespace(NODE_NAME, "/");
    let fqn = ste_node::args::expand(&ns, &node, "~");
    let store = ParamStore::load_open(live_param_decls(), args, &fqn)?;
    let mut p = gate_params(&store)?;
    for topic in [
        &mut p.scan_topic,
        &mut p.odom_topic,
        &mut p.cmd_vel_in_topic,
        &mut p.teleop_topic,
        &mut p.cmd_vel_out_topic,
        &mut p.state_topic,
        &mut p.grid_topic,
        &mut p.diagnostics_topic,
    ] {
        // Only a matching rule changes the name (as written, it also names the topic in states).
        let remapped = args.remap_topic(&node, &ns, topic);
        if remapped != ste_node::args::expand(&ns, &node, topic) {
            *topic = remapped;
        }
    }
    Ok(p)
}

/// Run the gate live until SIGINT/SIGTERM.
pub fn run(args: RosArgs) -> anyhow::Result<()> {
    let shutdown = Shutdown::install().context("installing SIGINT/SIGTERM handlers")?;
    let mut node = RosNode::new_open(NODE_NAME, "/", live_param_decls(), args)
        .context("starting the collision_gate node")?;
    let params = gate_params(&node.params()).context("collision_gate parameters")?;
    let live = live_params(&node.params());
    node.set_validator(|s| gate_params(s).map(|_| ()).map_err(|e| e.to_string()));
    let gate = CollisionGate::new(params.clone()).context("building the gate")?;
    tracing::info!(node = %node.fully_qualified_name(), "parameters loaded");

    let mut driver: Driver<GateInput> = Driver::new();
    let scan = node.subscription::<LaserScan>(&params.scan_topic, QosPreset::SensorData)?;
    driver.subscribe(scan, |m| Some(GateInput::Scan(convert::scan_from_msg(&m))));
    let odom = node.subscription::<Odometry>(&params.odom_topic, QosPreset::SensorData)?;
    driver.subscribe(odom, |m| {
        Some(GateInput::Odometry(convert::pose_from_odometry(&m)))
    });
    for (topic, source, stamped) in [
        (
            &params.cmd_vel_in_topic,
            ste_gate::CommandSource::CmdVelIn,
            params.enable_stamped_cmd_vel,
        ),
        (
            &params.teleop_topic,
            ste_gate::CommandSource::Teleop,
            params.enable_stamped_teleop,
        ),
    ] {
        let command = move |t: &Twist| {
            Some(GateInput::Command {
                source,
                velocity: convert::velocity_from_twist(t),
            })
        };
        if stamped {
            let sub = node.subscription::<TwistStamped>(topic, QosPreset::Commands)?;
            driver.subscribe(sub, move |m| command(&m.twist));
        } else {
            let sub = node.subscription::<Twist>(topic, QosPreset::Commands)?;
            driver.subscribe(sub, move |m| command(&m));
        }
    }
    if params.use_tf_static {
        let tf = node.subscription::<TFMessage>("/tf_static", QosPreset::Latched)?;
        let (base, laser) = (params.base_frame_id.clone(), params.laser_frame_id.clone());
        let mut tree = convert::StaticTf::default();
        driver.subscribe(tf, move |m| {
            tree.add(&m);
            tree.lookup(&base, &laser).map(GateInput::LaserTransform)
        });
    }
    driver.timer(Duration::from_secs_f64(params.control_period), || {
        GateInput::Tick
    });
    let navigator = (!live.navigator_intent_service.is_empty())
        .then(|| {
            spawn_intent_poller(
                &live,
                params.navigator_timeout,
                node.clock(),
                driver.sender(),
            )
        })
        .transpose()?;

    let stamped = params.enable_stamped_cmd_vel;
    let cmd_twist = (!stamped)
        .then(|| node.publisher::<Twist>(&params.cmd_vel_out_topic, QosPreset::Commands))
        .transpose()?;
    let cmd_stamped = stamped
        .then(|| node.publisher::<TwistStamped>(&params.cmd_vel_out_topic, QosPreset::Commands))
        .transpose()?;
    let state_pub = node.publisher::<GateStateMsg>(&params.state_topic, QosPreset::Commands)?;
    // Latched like Nav2's costmaps: a late RViz (transient local, as Nav2's rviz config sets for
    // costmaps) gets the latest grid at once, and volatile subscribers still match.
    let grid_pub = node.publisher::<OccupancyGrid>(&params.grid_topic, QosPreset::Latched)?;
    let diag = node.diagnostics(NODE_NAME)?;
    node.start()?;

    let base_frame = params.base_frame_id.clone();
    let mut core = LiveGate { gate, params };
    let clock = node.clock();
    driver.run(
        &mut core,
        clock,
        |e: Emit| {
            if let Some(v) = e.out.cmd_vel {
                let r = match (&cmd_twist, &cmd_stamped) {
                    (Some(p), _) => p.publish(convert::twist_from_velocity(v)),
                    (_, Some(p)) => {
                        p.publish(convert::twist_stamped_from_velocity(v, e.now, &base_frame))
                    }
                    _ => Ok(()),
                };
                if let Err(err) = r {
                    tracing::error!(error = %err, "cannot publish the gated command");
                }
            }
            if let Some(s) = e.state {
                let (level, message, values) = diagnostic(&s);
                let values: Vec<(&str, String)> =
                    values.iter().map(|(k, v)| (*k, v.clone())).collect();
                let _ = diag.publish(e.now.nanos(), NODE_NAME, level, &message, &values);
                let _ = state_pub.publish(s);
            }
            if let Some(g) = e.grid {
                let _ = grid_pub.publish(g);
            }
        },
        &shutdown,
        |c, now| Some(c.handle(now, GateInput::Shutdown)),
    );
    if let Some(p) = navigator {
        p.stop();
    }
    // let the reliable zero command reach its subscribers before the participant goes away
    std::thread::sleep(Duration::from_millis(300));
    tracing::info!("collision_gate stopped after publishing zero");
    Ok(())
}

/// Level, message and key values of the `/diagnostics` status for one state.
pub fn diagnostic(s: &GateStateMsg) -> (DiagLevel, String, Vec<(&'static str, String)>) {
    let level = match s.action {
        GateStateMsg::FAULT => DiagLevel::Error,
        GateStateMsg::NONE => DiagLevel::Ok,
        _ => DiagLevel::Warn,
    };
    let action = match s.action {
        GateStateMsg::NONE => "pass",
        GateStateMsg::STOP => "stop",
        GateStateMsg::SLOWDOWN => "slowdown",
        GateStateMsg::LIMIT => "limit",
        GateStateMsg::APPROACH => "approach",
        GateStateMsg::FAULT => "fault",
        _ => "unknown",
    };
    let message = if s.reason.is_empty() {
        "clear".to_string()
    } else {
        s.reason.clone()
    };
    let reason = message.split(':').next().unwrap_or_default().to_string();
    let twist = |t: &Twist| format!("{} {}", t.linear.x, t.angular.z);
    let values = vec![
        ("action", action.to_string()),
        ("reason", reason),
        ("cmd_vel_in", twist(&s.cmd_vel_in)),
        ("cmd_vel_out", twist(&s.cmd_vel_out)),
        ("time_to_collision", s.time_to_collision.to_string()),
        (
            "nearest_obstacle_distance",
            s.nearest_obstacle_distance.to_string(),
        ),
    ];
    (level, message, values)
}

/// The thread polling the navigator's intent receiver.
struct IntentPoller {
    stop: Arc<AtomicBool>,
    thread: std::thread::JoinHandle<()>,
}

impl IntentPoller {
    /// Stop polling and drop the receiver (its iceoryx2 node is removed cleanly).
    fn stop(self) {
        self.stop.store(true, Ordering::Relaxed);
        if self.thread.join().is_err() {
            tracing::error!("navigator intent poller panicked");
        }
    }
}

/// Open the intent receiver on a thread of its own (iceoryx2 ports stay on the thread that made
/// them) and feed its inputs to the driver every `navigator_poll_period`, at the node clock.
fn spawn_intent_poller(
    live: &LiveParams,
    navigator_timeout: f64,
    clock: impl Fn() -> i64 + Send + 'static,
    tx: async_channel::Sender<GateInput>,
) -> anyhow::Result<IntentPoller> {
    let service = live.navigator_intent_service.clone();
    let period = Duration::from_secs_f64(live.navigator_poll_period);
    let silence = Duration::from_secs_f64(navigator_timeout);
    let stop = Arc::new(AtomicBool::new(false));
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let flag = stop.clone();
    let thread = std::thread::Builder::new()
        .name("navigator-intent".into())
        .spawn(move || {
            let mut rx = match ShmReceiver::<NavigatorIntent>::new(&service, silence) {
                Ok(rx) => {
                    let _ = ready_tx.send(Ok(()));
                    rx
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                    return;
                }
            };
            let mut tracker = IntentTracker::new();
            let mut last_err = String::new();
            while !flag.load(Ordering::Relaxed) {
                let now = Duration::from_nanos(u64::try_from(clock()).unwrap_or(0));
                match rx.poll(now) {
                    Ok((samples, liveness)) => {
                        for input in tracker.inputs(&samples, liveness) {
                            if tx.send_blocking(input).is_err() {
                                return; // the driver has stopped
                            }
                        }
                    }
                    Err(e) => {
                        // the fail-safe is the core's: no samples means the navigator goes silent
                        let msg = e.to_string();
                        if msg != last_err {
                            tracing::error!(error = %msg, "navigator intent receiver");
                            last_err = msg;
                        }
                    }
                }
                std::thread::sleep(period);
            }
        })
        .context("spawning the navigator intent thread")?;
    let service = &live.navigator_intent_service;
    match ready_rx.recv() {
        Ok(Ok(())) => {
            tracing::info!(%service, "navigator intent receiver open");
            Ok(IntentPoller { stop, thread })
        }
        Ok(Err(e)) => Err(anyhow::Error::new(e))
            .with_context(|| format!("parameter navigator_intent_service `{service}`")),
        Err(_) => anyhow::bail!("navigator intent thread ended before opening `{service}`"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diagnostics_of_a_stop_and_a_fault() {
        let mut s = GateStateMsg {
            action: GateStateMsg::STOP,
            reason: "collision: cannot brake before contact in 0.300 s".into(),
            ..Default::default()
        };
        let (level, msg, values) = diagnostic(&s);
        assert_eq!(level, DiagLevel::Warn);
        assert!(msg.starts_with("collision"));
        assert!(values.contains(&("action", "stop".to_string())));
        assert!(values.contains(&("reason", "collision".to_string())));
        s.action = GateStateMsg::FAULT;
        s.reason = "navigator_dead: navigator process died".into();
        let (level, _, values) = diagnostic(&s);
        assert_eq!(level, DiagLevel::Error);
        assert!(values.contains(&("reason", "navigator_dead".to_string())));
        s.action = GateStateMsg::NONE;
        s.reason.clear();
        assert_eq!(diagnostic(&s).0, DiagLevel::Ok);
    }

    #[test]
    fn keys_from_messages() {
        assert_eq!(
            key_of("collision_gate.stop_zone.min_points must be >= 1 (got 0)").as_deref(),
            Some("stop_zone.min_points")
        );
        assert_eq!(
            key_of("collision_gate.max_sped: unknown parameter").as_deref(),
            Some("max_sped")
        );
        assert_eq!(key_of("nothing"), None);
    }
}
