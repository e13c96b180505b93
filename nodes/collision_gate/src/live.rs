//! Live mode: `collision_gate --ros-args [-r ..] [-p ..] [--params-file ..]` on DDS via `ste-node`.
//!
//! The same [`CollisionGate`] core as replay, fed by live subscriptions (scan and odometry best
//! effort, commands and `/tf_static` reliable) and a `control_period` timer; `now` is the node's
//! clock (`/clock` under `use_sim_time`). On SIGINT/SIGTERM the core's `Shutdown` output (zero)
//! is published before the process exits. Parameters: every key of the node's
//! `ros__parameters` block is served through the ROS 2 parameter services; a rejected set names
//! the `GateParams` check that failed. Errors at start-up name the file, line and key.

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
use ste_node::{Core, Driver, QosPreset, RosArgs, RosNode, Shutdown};

use crate::convert;

/// Node name of the gate (`__node:=` renames it).
pub const NODE_NAME: &str = "collision_gate";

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

/// Run the gate live until SIGINT/SIGTERM.
pub fn run(args: RosArgs) -> anyhow::Result<()> {
    let shutdown = Shutdown::install().context("installing SIGINT/SIGTERM handlers")?;
    let mut node = RosNode::new_open(NODE_NAME, "/", vec![], args)
        .context("starting the collision_gate node")?;
    let params = gate_params(&node.params()).context("collision_gate parameters")?;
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
    for (topic, source) in [
        (&params.cmd_vel_in_topic, ste_gate::CommandSource::CmdVelIn),
        (&params.teleop_topic, ste_gate::CommandSource::Teleop),
    ] {
        let sub = node.subscription::<Twist>(topic, QosPreset::Commands)?;
        driver.subscribe(sub, move |m| {
            Some(GateInput::Command {
                source,
                velocity: convert::velocity_from_twist(&m),
            })
        });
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

    let stamped = params.enable_stamped_cmd_vel;
    let cmd_twist = (!stamped)
        .then(|| node.publisher::<Twist>(&params.cmd_vel_out_topic, QosPreset::Commands))
        .transpose()?;
    let cmd_stamped = stamped
        .then(|| node.publisher::<TwistStamped>(&params.cmd_vel_out_topic, QosPreset::Commands))
        .transpose()?;
    let state_pub = node.publisher::<GateStateMsg>(&params.state_topic, QosPreset::Commands)?;
    let grid_pub = node.publisher::<OccupancyGrid>(&params.grid_topic, QosPreset::Commands)?;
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
                let level = if s.action == GateStateMsg::FAULT {
                    DiagLevel::Error
                } else {
                    DiagLevel::Ok
                };
                let _ = diag.publish(e.now.nanos(), NODE_NAME, level, &s.reason, &[]);
                let _ = state_pub.publish(s);
            }
            if let Some(g) = e.grid {
                let _ = grid_pub.publish(g);
            }
        },
        &shutdown,
        |c, now| Some(c.handle(now, GateInput::Shutdown)),
    );
    // let the reliable zero command reach its subscribers before the participant goes away
    std::thread::sleep(Duration::from_millis(300));
    tracing::info!("collision_gate stopped after publishing zero");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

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
