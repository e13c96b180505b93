//! `sim tour`: a scripted tour through every room (the shortest-path expert drives to each room in
//! turn, with the collision gate in the loop, and turns a full circle inside it), recorded with
//! colour, depth, camera_info, odom, tf, tf_static and scan: the input of `kg build --from-bag`.
//! The room polygons the images belong to are the world file's (`World::rooms_yaml`, written as
//! `ROOMS.yaml` beside the bag), in the `map` frame that `/tf` links to `odom`.

use std::path::Path;

use anyhow::{Context, Result, bail};
use ste_gate::{CollisionGate, CommandSource, GateInput, GateParams, Pose2, Time, Velocity};

use crate::agent::{Agent, Expert, Observation, Privileged};
use crate::episode::Episode;
use crate::grid::Grid;
use crate::metrics::{Goal, GoalSpace};
use crate::record::BagSink;
use crate::sensors::EPOCH_NS;
use crate::sim::{Msg, SimConfig, SimCore, Sink, gate_scan, topics, twist};
use crate::world::World;

/// What a tour did.
#[derive(Debug, Clone, PartialEq)]
pub struct TourSummary {
    /// Messages written.
    pub messages: u64,
    /// Colour images written.
    pub images: u64,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Rooms reached, in order.
    pub visited: Vec<String>,
    /// Collisions (should be 0).
    pub collisions: u32,
}

struct Counting<'a> {
    inner: &'a mut BagSink,
    images: u64,
}
impl Sink for Counting<'_> {
    fn emit(&mut self, topic: &str, t_ns: i64, msg: Msg<'_>) {
        if topic == topics::COLOR {
            self.images += 1;
        }
        self.inner.emit(topic, t_ns, msg);
    }
}

/// Drive the tour and write it to `out`.
pub fn tour(world: &World, out: &Path, camera_hz: f64, rooms: &[String]) -> Result<TourSummary> {
    let grid = Grid::new(world);
    let Some(root) = grid.root(world) else {
        bail!("no free cell in the first room");
    };
    let order: Vec<usize> = if rooms.is_empty() {
        (0..world.rooms.len()).collect()
    } else {
        rooms
            .iter()
            .map(|r| {
                world
                    .room_named(r)
                    .with_context(|| format!("--rooms: no room named `{r}`"))
            })
            .collect::<Result<_>>()?
    };
    let start = grid.center(root);
    let cfg = SimConfig {
        camera_period_ns: Some((1e9 / camera_hz) as i64),
        ..Default::default()
    };
    let mut core = SimCore::new(world.clone(), [start[0], start[1], 0.0], 1, cfg);
    let mut bag = BagSink::create(out).with_context(|| format!("creating {}", out.display()))?;
    let mut sink = Counting {
        inner: &mut bag,
        images: 0,
    };
    let params = GateParams::default();
    let mut gate = CollisionGate::new(params.clone()).map_err(|e| anyhow::anyhow!("{e}"))?;
    core.start(&mut sink);
    let gt = |t: i64| Time::from_nanos(EPOCH_NS + t);
    let tick = (params.control_period * 1e9) as i64;
    let (mut next_act, mut next_tick) = (0i64, 0i64);
    let mut visited = Vec::new();
    for &r in &order {
        let name = world.rooms[r].name.clone();
        let goal = GoalSpace::new(world, &grid, &Goal::Room(name.clone()))?;
        let ep = Episode {
            id: format!("tour_{name}"),
            world: world.name.clone(),
            seed: 0,
            start: [core.base.state.x, core.base.state.y, core.base.state.yaw],
            instruction: format!("Go to the {name}"),
            goal: Goal::Room(name.clone()),
        };
        let mut expert = Expert::new();
        expert.reset(
            &ep.instruction,
            &Privileged {
                world,
                grid: &grid,
                goal: &goal,
                episode: &ep,
            },
        );
        // Drive there, then turn one full circle (0.4 rad/s), then stand 1 s.
        let mut phase = 0u8;
        let mut turned = 0.0f64;
        let mut last_yaw = core.base.state.yaw;
        let mut stand_until = 0i64;
        let deadline = core.t_ns + 600_000_000_000;
        while core.t_ns < deadline {
            let ev = core.step(&mut sink);
            let t = core.t_ns;
            let mut outs = Vec::new();
            if ev.scan
                && let Some(s) = &core.last_scan
            {
                outs.push(gate.handle(gt(t), GateInput::Scan(gate_scan(s))));
            }
            if ev.odom {
                let p = core.odom.pose;
                outs.push(gate.handle(
                    gt(t),
                    GateInput::Odometry(Pose2 {
                        x: p[0],
                        y: p[1],
                        yaw: p[2],
                    }),
                ));
            }
            if phase == 1 {
                let y = core.base.state.yaw;
                turned += crate::robot::wrap(y - last_yaw).abs();
                last_yaw = y;
            }
            if t >= next_act {
                next_act += 100_000_000;
                let v = match phase {
                    0 => {
                        let obs = Observation {
                            t_ns: t,
                            odom: &core.last_odom,
                            tf: &core.last_tf,
                            scan: core.last_scan.as_ref(),
                            color: None,
                            depth: None,
                            camera_info: &core.info,
                            truth: core.base.state,
                        };
                        let a = expert.act(&obs);
                        if a.stop {
                            phase = 1;
                            last_yaw = core.base.state.yaw;
                            Velocity::ZERO
                        } else {
                            Velocity::new(a.linear, a.angular)
                        }
                    }
                    1 if turned < std::f64::consts::TAU => Velocity::new(0.0, 0.4),
                    1 => {
                        phase = 2;
                        stand_until = t + 1_000_000_000;
                        Velocity::ZERO
                    }
                    _ => Velocity::ZERO,
                };
                let tw = twist(v.linear, v.angular);
                sink.emit(topics::CMD_VEL_NAV, t, Msg::Twist(&tw));
                outs.push(gate.handle(gt(t), GateInput::NavigatorHeartbeat));
                outs.push(gate.handle(
                    gt(t),
                    GateInput::Command {
                        source: CommandSource::Navigator,
                        velocity: v,
                    },
                ));
            }
            if t >= next_tick {
                next_tick += tick;
                outs.push(gate.handle(gt(t), GateInput::Tick));
            }
            for o in outs {
                if let Some(v) = o.cmd_vel {
                    core.base.set_command(v.linear, v.angular);
                    let tw = twist(v.linear, v.angular);
                    sink.emit(topics::CMD_VEL, t, Msg::Twist(&tw));
                }
            }
            if phase == 2 && t >= stand_until {
                break;
            }
        }
        if goal.reached(world, [core.base.state.x, core.base.state.y]) {
            visited.push(name);
        } else {
            tracing::warn!(room = %name, "tour did not reach the room");
        }
    }
    let images = sink.images;
    let collisions = core.base.collisions;
    let sim_time_s = core.t_ns as f64 * 1e-9;
    let messages = bag
        .finish()
        .with_context(|| format!("writing {}", out.display()))?;
    Ok(TourSummary {
        messages,
        images,
        sim_time_s,
        visited,
        collisions,
    })
}
