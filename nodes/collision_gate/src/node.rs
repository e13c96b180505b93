//! The gate's codec on the shared runtime (`ste_node::runtime`): its parameters, its topics, and
//! how ROS messages become [`GateInput`]s and [`GateOutputs`] become messages. The same codec runs
//! live (`ste_node::live::run`) and in replay (`ste_node::replay::replay`).
//!
//! Inputs: `scan_topic` (LaserScan, best effort), `odom_topic` (Odometry, best effort),
//! `cmd_vel_in_topic` and `teleop_topic` (Twist, or TwistStamped by `enable_stamped_cmd_vel` /
//! `enable_stamped_teleop`, in replay too), `/tf_static` (when `use_tf_static`), the control
//! timer (`control_period`), and the navigator's iceoryx2 intent, recorded as
//! `/collision_gate/navigator_intent` (`ste_vln_msgs/NavigatorIntent`) and read from there in
//! replay. Outputs: `cmd_vel_out_topic`, `state_topic`, `grid_topic` (latched), and one
//! `/diagnostics` status per gated output: OK for a pass, WARN for an obstacle-driven stop or
//! scaling, ERROR for a fail-safe fault; message = the state's reason; values `action`,
//! `reason`, `cmd_vel_in`, `cmd_vel_out`, `time_to_collision`, `nearest_obstacle_distance`.
//!
//! Parameters: every key of [`GateParams`] is declared (listed and described); those in
//! [`ste_gate::FIXED_AT_START`] and the node's own (`navigator_intent_service`,
//! `navigator_poll_period`) are read-only, and `ros2 param set` on them gets `successful: false`
//! with the reason. Any other change is checked as a whole ([`CollisionGate::check_reconfigure`])
//! and reaches the core as one `GateInput::Reconfigure`, applied at once.

use std::time::Duration;

use ste_gate::{CollisionGate, CommandSource, GateAction, GateInput, GateParams, Time, Velocity};
use ste_msgs::geometry_msgs::{Twist, TwistStamped};
use ste_msgs::nav_msgs::{OccupancyGrid, Odometry};
use ste_msgs::sensor_msgs::LaserScan;
use ste_msgs::ste_vln_msgs::{GateState as GateStateMsg, NavigatorIntent as IntentMsg};
use ste_msgs::tf2_msgs::TFMessage;
use ste_node::dds::DiagLevel;
use ste_node::lifecycle::Primary;
use ste_node::params::{ParamError, ParamStore};
use ste_node::shm::{Liveness, ShmReceiver};
use ste_node::{Core, NodeCodec, Output, ParamDecl, ParamValue, QosPreset, Range, Sink, Wiring};

use crate::convert;
use crate::intent::{self, NavigatorIntent};

/// Node name of the gate (`__node:=` renames it).
pub const NODE_NAME: &str = "collision_gate";

/// Topic on which the live gate records the navigator intents it receives.
pub const INTENT_TOPIC: &str = "/collision_gate/navigator_intent";

/// Parameters of the node itself, not of the core (removed before `GateParams` is read).
pub const NODE_PARAM_KEYS: &[&str] = &[
    "navigator_intent_service",
    "navigator_poll_period",
    "autostart",
];

/// Declarations of [`NODE_PARAM_KEYS`] and of every top-level [`GateParams`] key.
pub fn param_decls() -> Vec<ParamDecl> {
    let mut v = vec![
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
        ParamDecl::new(
            "autostart",
            ParamValue::Bool(true),
            "true: configured and active at start; false: a managed node that starts unconfigured, commanding zero until a lifecycle manager (or `ros2 lifecycle set`) activates it",
        )
        .read_only(),
    ];
    for (k, text) in GateParams::default().entries() {
        if k == "use_sim_time" {
            continue; // the runtime declares it
        }
        let Ok(y) = serde_yaml_ng::from_str::<serde_yaml_ng::Value>(&text) else {
            continue;
        };
        if let Some(val) = ParamValue::from_yaml(&y) {
            v.push(ParamDecl::new(
                k,
                val,
                "collision_gate parameter (see params/leo.yaml)",
            ));
        }
    }
    v
}

/// `collision_gate.<key>...` in a params error message → `<key>`.
fn key_of(msg: &str) -> Option<String> {
    let rest = msg.split("collision_gate.").nth(1)?;
    let end = rest
        .find(|c: char| c == ':' || c.is_whitespace())
        .unwrap_or(rest.len());
    Some(rest[..end].to_string())
}

/// The typed core parameters from a store (`qos_overrides.*` and the node's own keys removed).
pub fn gate_params(store: &ParamStore) -> Result<GateParams, ParamError> {
    let mut y = store.to_yaml();
    if let Some(m) = y.as_mapping_mut() {
        m.remove("qos_overrides");
        for k in NODE_PARAM_KEYS {
            m.remove(*k);
        }
    }
    let p: GateParams = serde_yaml_ng::from_value(y).map_err(|e| {
        let msg = e.to_string();
        let key = key_of(&msg).unwrap_or_default();
        store.error_at(&key, msg)
    })?;
    p.validate()
        .map_err(|e| store.error_at(&e.key, e.to_string()))?;
    Ok(p)
}

/// What a replay (or a run) did, counted by the codec from the outputs.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GateCounts {
    /// `/cmd_vel` messages sent.
    pub outputs: u64,
    /// Outputs by action: pass, stop, slowdown, limit, approach.
    pub by_action: [u64; 5],
    /// Outputs that were fail-safe zeros (a fault).
    pub faults: u64,
    /// Non-zero commands stopped for an obstacle.
    pub obstacle_stops: u64,
    /// Smallest finite time to collision seen, s.
    pub min_time_to_collision: f64,
}

/// The core as the runtime drives it (`ste_node::Time` ↔ `ste_gate::Time`).
pub struct GateCore(pub CollisionGate);

impl Core for GateCore {
    type Input = GateInput;
    type Output = ste_gate::GateOutputs;
    fn handle(&mut self, now: ste_node::Time, input: GateInput) -> ste_gate::GateOutputs {
        self.0.handle(Time::from_nanos(now.nanos()), input)
    }
}

enum CmdOut {
    Plain(Output<Twist>),
    Stamped(Output<TwistStamped>),
}

/// The gate's codec.
pub struct GateNode {
    cmd: CmdOut,
    state: Output<GateStateMsg>,
    grid: Output<OccupancyGrid>,
    base_frame: String,
    odom_frame: String,
    /// Counted outputs.
    pub counts: GateCounts,
}

/// Polls the intent receiver and turns samples and liveness into recorded messages.
struct IntentSource {
    rx: ShmReceiver<NavigatorIntent>,
    last_err: String,
    lost: LossLatch,
}

/// A loss is reported once per sender (as [`IntentTracker`] does).
#[derive(Default)]
struct LossLatch {
    seen: bool,
    lost: bool,
}

impl ste_node::Source<IntentMsg> for IntentSource {
    fn poll(&mut self, now: ste_node::Time) -> Vec<IntentMsg> {
        let at = Duration::from_nanos(u64::try_from(now.nanos()).unwrap_or(0));
        match self.rx.poll(at) {
            Ok((samples, live)) => {
                let mut out: Vec<IntentMsg> = samples
                    .iter()
                    .map(|s| IntentMsg {
                        stamp: convert::time_to_ros(Time::from_nanos(s.stamp_ns)),
                        kind: u8::try_from(s.kind).unwrap_or(u8::MAX),
                        linear_x: s.linear_x,
                        angular_z: s.angular_z,
                        seq: s.seq,
                    })
                    .collect();
                let l = &mut self.lost;
                match live {
                    Liveness::SenderDied | Liveness::SenderLeft => {
                        if (l.seen || !samples.is_empty()) && !l.lost {
                            l.lost = true;
                            out.push(IntentMsg {
                                kind: IntentMsg::LOST,
                                ..Default::default()
                            });
                        }
                    }
                    Liveness::Alive | Liveness::Silent { .. } => {
                        l.seen = true;
                        l.lost = false;
                    }
                    Liveness::NoSender => {}
                }
                out
            }
            Err(e) => {
                // the fail-safe is the core's: no samples means the navigator goes silent
                let msg = e.to_string();
                if msg != self.last_err {
                    tracing::error!(error = %msg, "navigator intent receiver");
                    self.last_err = msg;
                }
                Vec::new()
            }
        }
    }
}

/// A recorded intent message → gate inputs (the same mapping live and in replay).
fn intent_input(m: IntentMsg) -> Option<GateInput> {
    match m.kind {
        IntentMsg::VELOCITY => Some(GateInput::Command {
            source: CommandSource::Navigator,
            velocity: Velocity::new(m.linear_x, m.angular_z),
        }),
        IntentMsg::HEARTBEAT => Some(GateInput::NavigatorHeartbeat),
        IntentMsg::LOST => Some(GateInput::NavigatorDead),
        k => {
            tracing::warn!(
                kind = k,
                seq = m.seq,
                "navigator sample of unknown kind dropped"
            );
            None
        }
    }
}

impl NodeCodec for GateNode {
    type Core = GateCore;
    const NAME: &'static str = NODE_NAME;

    fn declare() -> Vec<ParamDecl> {
        param_decls()
    }

    fn finish_params(store: &mut ParamStore) {
        for (k, why) in ste_gate::FIXED_AT_START {
            store.set_read_only(k, why);
        }
        for k in ["navigator_intent_service", "navigator_poll_period"] {
            store.set_read_only(k, "the navigator receiver is opened at start-up");
        }
        store.set_read_only(
            "autostart",
            "it chooses the start-up state; change the state with the lifecycle services",
        );
    }

    fn build(store: &ParamStore, w: &mut Wiring<GateInput>) -> Result<(Self, GateCore), String> {
        let p = gate_params(store).map_err(|e| e.to_string())?;
        let gate = CollisionGate::new(p.clone()).map_err(|e| e.to_string())?;
        w.input::<LaserScan>(&p.scan_topic, QosPreset::SensorData, |m| {
            Some(GateInput::Scan(convert::scan_from_msg(&m)))
        })
        .required("scan_topic");
        w.input::<Odometry>(&p.odom_topic, QosPreset::SensorData, |m| {
            Some(GateInput::Odometry(convert::pose_from_odometry(&m)))
        });
        for (topic, source, stamped) in [
            (
                &p.cmd_vel_in_topic,
                CommandSource::CmdVelIn,
                p.enable_stamped_cmd_vel,
            ),
            (
                &p.teleop_topic,
                CommandSource::Teleop,
                p.enable_stamped_teleop,
            ),
        ] {
            let command = move |t: &Twist| {
                Some(GateInput::Command {
                    source,
                    velocity: convert::velocity_from_twist(t),
                })
            };
            if stamped {
                w.input::<TwistStamped>(topic, QosPreset::Commands, move |m| command(&m.twist));
            } else {
                w.input::<Twist>(topic, QosPreset::Commands, move |m| command(&m));
            }
        }
        if p.use_tf_static {
            let (base, laser) = (p.base_frame_id.clone(), p.laser_frame_id.clone());
            let mut tree = convert::StaticTf::default();
            w.input::<TFMessage>("/tf_static", QosPreset::Latched, move |m| {
                tree.add(&m);
                tree.lookup(&base, &laser).map(GateInput::LaserTransform)
            });
        }
        w.timer(Duration::from_secs_f64(p.control_period), || {
            GateInput::Tick
        });
        let service = store
            .str("navigator_intent_service")
            .unwrap_or(intent::DEFAULT_SERVICE)
            .to_string();
        if !service.is_empty() {
            let period =
                Duration::from_secs_f64(store.f64("navigator_poll_period").unwrap_or(0.01));
            let silence = Duration::from_secs_f64(p.navigator_timeout);
            let open: ste_node::runtime::OpenSource<IntentMsg> = Box::new(move || {
                let rx = ShmReceiver::<NavigatorIntent>::new(&service, silence)
                    .map_err(|e| format!("parameter navigator_intent_service `{service}`: {e}"))?;
                tracing::info!(%service, "navigator intent receiver open");
                Ok(Box::new(IntentSource {
                    rx,
                    last_err: String::new(),
                    lost: LossLatch::default(),
                }) as Box<dyn ste_node::Source<IntentMsg>>)
            });
            w.recorded_source::<IntentMsg>(INTENT_TOPIC, period, open, intent_input);
        } else {
            // no receiver live; a recorded topic still replays
            w.input::<IntentMsg>(INTENT_TOPIC, QosPreset::Commands, intent_input);
        }
        let cmd = if p.enable_stamped_cmd_vel {
            CmdOut::Stamped(w.output(&p.cmd_vel_out_topic, QosPreset::Commands))
        } else {
            CmdOut::Plain(w.output(&p.cmd_vel_out_topic, QosPreset::Commands))
        };
        let state = w.output(&p.state_topic, QosPreset::Commands);
        // Latched like Nav2's costmaps: a late RViz gets the latest grid at once.
        let grid = w.output(&p.grid_topic, QosPreset::Latched);
        w.diagnostics_topic(&p.diagnostics_topic);
        let codec = GateNode {
            cmd,
            state,
            grid,
            base_frame: p.base_frame_id.clone(),
            odom_frame: p.odom_frame_id.clone(),
            counts: GateCounts {
                min_time_to_collision: f64::INFINITY,
                ..Default::default()
            },
        };
        Ok((codec, GateCore(gate)))
    }

    fn reconfigure(store: &ParamStore) -> Result<Option<GateInput>, String> {
        let p = gate_params(store).map_err(|e| e.to_string())?;
        // the read-only keys are refused by the store before this; the check covers the rest
        Ok(Some(GateInput::Reconfigure(Box::new(p))))
    }

    fn encode<S: Sink>(
        &mut self,
        core: &GateCore,
        now: ste_node::Time,
        out: ste_gate::GateOutputs,
        sink: &mut S,
    ) {
        let gate = &core.0;
        let t = Time::from_nanos(now.nanos());
        if let Some(v) = out.cmd_vel {
            match &self.cmd {
                CmdOut::Plain(o) => sink.put(o, now, &convert::twist_from_velocity(v)),
                CmdOut::Stamped(o) => sink.put(
                    o,
                    now,
                    &convert::twist_stamped_from_velocity(v, t, &self.base_frame),
                ),
            }
            self.counts.outputs += 1;
        }
        if let Some(s) = &out.state {
            let c = &mut self.counts;
            let idx = match s.action {
                GateAction::Pass => 0,
                GateAction::Stop => 1,
                GateAction::Slowdown => 2,
                GateAction::Limit => 3,
                GateAction::Approach => 4,
            };
            c.by_action[idx] += 1;
            if s.reason.is_fault() {
                c.faults += 1;
            } else if s.output == Velocity::ZERO && s.commanded != Velocity::ZERO {
                c.obstacle_stops += 1;
            }
            if s.time_to_collision.is_finite() {
                c.min_time_to_collision = c.min_time_to_collision.min(s.time_to_collision);
            }
            let ages = gate.source_ages(t);
            let m = convert::state_to_msg(s, &ages, &self.base_frame);
            let (level, message, values) = diagnostic(&m);
            let values: Vec<(&str, String)> = values.iter().map(|(k, v)| (*k, v.clone())).collect();
            sink.diagnostic(now, NODE_NAME, level, &message, &values);
            sink.put(&self.state, now, &m);
        }
        if out.grid_due {
            let m = convert::grid_to_msg(gate.grid(), t, &self.odom_frame);
            sink.put(&self.grid, now, &m);
        }
    }

    fn shutdown_input(&self) -> Option<GateInput> {
        Some(GateInput::Shutdown)
    }

    fn lifecycle_input(state: Primary) -> Option<GateInput> {
        Some(GateInput::Lifecycle {
            active: state == Primary::Active,
            label: state.label(),
        })
    }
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
        assert_eq!(key_of("nothing"), None);
    }

    #[test]
    fn every_gate_key_is_declared_and_the_fixed_ones_are_read_only() {
        let mut store = ste_node::runtime::load_params::<GateNode>(&ste_node::RosArgs::default())
            .expect("defaults load");
        assert_eq!(gate_params(&store).expect("typed"), GateParams::default());
        for k in ste_gate::params::GATE_PARAM_KEYS {
            assert!(store.get(k).is_some(), "{k} not declared");
        }
        let e = store
            .set("scan_topic", ParamValue::String("x".into()))
            .expect_err("read-only");
        assert!(
            e.contains("read-only: the subscriptions are made at start-up"),
            "{e}"
        );
        store
            .set("max_velocity", ParamValue::DoubleArray(vec![0.1, 0.0, 0.4]))
            .expect("dynamic");
        match GateNode::reconfigure(&store) {
            Ok(Some(GateInput::Reconfigure(p))) => assert_eq!(p.max_velocity, [0.1, 0.0, 0.4]),
            _ => panic!("no reconfigure input"),
        }
        store
            .set("footprint_padding", ParamValue::Double(-1.0))
            .expect("type ok");
        let e = GateNode::reconfigure(&store).expect_err("invalid");
        assert!(e.contains("footprint_padding"), "{e}");
    }

    #[test]
    fn recorded_intents_map_like_the_tracker() {
        let v = IntentMsg {
            kind: IntentMsg::VELOCITY,
            linear_x: 0.2,
            angular_z: -0.1,
            ..Default::default()
        };
        assert_eq!(
            intent_input(v),
            Some(GateInput::Command {
                source: CommandSource::Navigator,
                velocity: Velocity::new(0.2, -0.1)
            })
        );
        let h = IntentMsg {
            kind: IntentMsg::HEARTBEAT,
            ..Default::default()
        };
        assert_eq!(intent_input(h), Some(GateInput::NavigatorHeartbeat));
        let l = IntentMsg {
            kind: IntentMsg::LOST,
            ..Default::default()
        };
        assert_eq!(intent_input(l), Some(GateInput::NavigatorDead));
        let bad = IntentMsg {
            kind: 9,
            ..Default::default()
        };
        assert_eq!(intent_input(bad), None);
    }
}
