//! `sim tour`: a scripted tour through every room (the shortest-path expert drives to each room in
//! turn, with the collision gate in the loop, and turns a full circle inside it), then to each of
//! the room's objects (to a free spot 1.0–1.3 m from the camera to the object's centre, turns to
//! face it and stands for [`OBJECT_PAUSE_FRAMES`] camera frames, so that the graph gets a close-up
//! Scene of every object), recorded with colour, depth, camera_info, odom, tf, tf_static and scan:
//! the input of `kg build --from-bag`. The room polygons and the objects the images belong to are
//! the world's ([`rooms_yaml`], written as `ROOMS.yaml` beside the bag), in the `map` frame that
//! `/tf` links to `odom`.

use std::path::Path;

use anyhow::{Context, Result, bail};
use ste_gate::{CollisionGate, CommandSource, GateInput, GateParams, Pose2, Time, Velocity};

use crate::agent::{Agent, Expert, Observation, Privileged};
use crate::episode::Episode;
use crate::grid::Grid;
use crate::metrics::{Goal, GoalSpace};
use crate::record::BagSink;
use crate::robot::CAMERA_XYZ;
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
    /// Objects visited (stood in front of, facing), in order.
    pub objects_visited: Vec<String>,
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

/// Camera frames the tour stands still facing each object.
pub const OBJECT_PAUSE_FRAMES: u32 = 4;

/// Distance band from the camera to an object's centre where the tour stops to look at it, m.
pub const OBJECT_VIEW_M: [f64; 2] = [1.0, 1.3];

/// `ROOMS.yaml` for a tour of `world`: the room polygons (`World::rooms_yaml`) and the objects
/// (`objects: [{name, room, position}]`, map frame), as `kg build --from-bag --rooms` reads them.
pub fn rooms_yaml(world: &World) -> String {
    let mut s = world.rooms_yaml();
    if !world.objects.is_empty() {
        s.push_str("objects:\n");
        for o in &world.objects {
            s.push_str(&format!(
                "  - {{name: {}, room: {}, position: [{}, {}]}}\n",
                serde_json::to_string(&o.name).unwrap_or_default(),
                serde_json::to_string(&world.rooms[o.room].name).unwrap_or_default(),
                o.position[0],
                o.position[1]
            ));
        }
    }
    s
}

/// The free cells of `object`'s room from which the camera (mounted `CAMERA_XYZ[0]` ahead of the
/// base centre) is `band` from the object's centre when the base faces it.
fn view_region(world: &World, grid: &Grid, object: usize, band: [f64; 2]) -> Vec<usize> {
    let o = &world.objects[object];
    let (lo, hi) = (band[0] + CAMERA_XYZ[0], band[1] + CAMERA_XYZ[0]);
    (0..grid.width * grid.height)
        .filter(|&c| {
            let p = grid.center(c);
            let d = (p[0] - o.position[0]).hypot(p[1] - o.position[1]);
            grid.free(c) && grid.room[c] == o.room as u16 && d >= lo && d <= hi
        })
        .collect()
}

/// What a leg of the tour does once the expert has arrived.
#[derive(Clone, Copy)]
enum Arrive {
    /// Turn a full circle, then stand 1 s.
    Circle,
    /// Turn to face this point, then stand `pause_ns`.
    Face([f64; 2], i64),
}

struct Driver<'a, 'b> {
    world: &'a World,
    grid: &'a Grid,
    core: SimCore,
    gate: CollisionGate,
    sink: Counting<'b>,
    tick: i64,
    next_act: i64,
    next_tick: i64,
}

impl Driver<'_, '_> {
    /// Drive to `goal` with the expert, then do `arrive`; true when the robot ends in the goal
    /// region (`goal.region` sorted, as `Grid` builds it).
    fn leg(&mut self, id: &str, goal: &GoalSpace, arrive: Arrive) -> bool {
        let gt = |t: i64| Time::from_nanos(EPOCH_NS + t);
        let core = &mut self.core;
        let ep = Episode {
            id: id.to_owned(),
            world: self.world.name.clone(),
            seed: 0,
            start: [core.base.state.x, core.base.state.y, core.base.state.yaw],
            instruction: format!("Go to {id}"),
            goal: goal.goal.clone(),
        };
        let mut expert = Expert::new();
        expert.reset(
            &ep.instruction,
            &Privileged {
                world: self.world,
                grid: self.grid,
                goal,
                episode: &ep,
            },
        );
        // 0: drive; 1: turn (circle or face); 2: stand
        let mut phase = 0u8;
        let mut turned = 0.0f64;
        let mut last_yaw = core.base.state.yaw;
        let mut stand_until = 0i64;
        let deadline = core.t_ns + 600_000_000_000;
        while core.t_ns < deadline {
            let ev = core.step(&mut self.sink);
            let t = core.t_ns;
            let mut outs = Vec::new();
            if ev.scan
                && let Some(s) = &core.last_scan
            {
                outs.push(self.gate.handle(gt(t), GateInput::Scan(gate_scan(s))));
            }
            if ev.odom {
                let p = core.odom.pose;
                outs.push(self.gate.handle(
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
            if t >= self.next_act {
                self.next_act += 100_000_000;
                let st = core.base.state;
                let v = match (phase, arrive) {
                    (0, _) => {
                        let obs = Observation {
                            t_ns: t,
                            odom: &core.last_odom,
                            tf: &core.last_tf,
                            scan: core.last_scan.as_ref(),
                            color: None,
                            depth: None,
                            camera_info: &core.info,
                            truth: st,
                        };
                        let a = expert.act(&obs);
                        if a.stop {
                            phase = 1;
                            last_yaw = st.yaw;
                            Velocity::ZERO
                        } else {
                            Velocity::new(a.linear, a.angular)
                        }
                    }
                    (1, Arrive::Circle) if turned < std::f64::consts::TAU => {
                        Velocity::new(0.0, 0.4)
                    }
                    (1, Arrive::Face(q, pause_ns)) => {
                        let e = crate::robot::wrap((q[1] - st.y).atan2(q[0] - st.x) - st.yaw);
                        if e.abs() < 0.03 && st.w.abs() < 0.05 {
                            phase = 2;
                            stand_until = t + pause_ns;
                            Velocity::ZERO
                        } else {
                            // proportional, at least 0.08 rad/s until within the tolerance
                            let w = (1.0 * e).clamp(-0.4, 0.4);
                            let w = if e.abs() >= 0.03 && w.abs() < 0.08 {
                                0.08f64.copysign(e)
                            } else if e.abs() < 0.03 {
                                0.0
                            } else {
                                w
                            };
                            Velocity::new(0.0, w)
                        }
                    }
                    (1, Arrive::Circle) => {
                        phase = 2;
                        stand_until = t + 1_000_000_000;
                        Velocity::ZERO
                    }
                    _ => Velocity::ZERO,
                };
                let tw = twist(v.linear, v.angular);
                self.sink.emit(topics::CMD_VEL_NAV, t, Msg::Twist(&tw));
                outs.push(self.gate.handle(gt(t), GateInput::NavigatorHeartbeat));
                outs.push(self.gate.handle(
                    gt(t),
                    GateInput::Command {
                        source: CommandSource::Navigator,
                        velocity: v,
                    },
                ));
            }
            if t >= self.next_tick {
                self.next_tick += self.tick;
                outs.push(self.gate.handle(gt(t), GateInput::Tick));
            }
            for o in outs {
                if let Some(v) = o.cmd_vel {
                    core.base.set_command(v.linear, v.angular);
                    let tw = twist(v.linear, v.angular);
                    self.sink.emit(topics::CMD_VEL, t, Msg::Twist(&tw));
                }
            }
            if phase == 2 && t >= stand_until {
                break;
            }
        }
        let here = [core.base.state.x, core.base.state.y];
        goal.reached(self.world, here)
            || self
                .grid
                .cell(here)
                .is_some_and(|c| goal.region.binary_search(&c).is_ok())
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
    let camera_period_ns = (1e9 / camera_hz) as i64;
    let cfg = SimConfig {
        camera_period_ns: Some(camera_period_ns),
        ..Default::default()
    };
    let mut core = SimCore::new(world.clone(), [start[0], start[1], 0.0], 1, cfg);
    let mut bag = BagSink::create(out).with_context(|| format!("creating {}", out.display()))?;
    let mut sink = Counting {
        inner: &mut bag,
        images: 0,
    };
    let params = GateParams::default();
    let gate = CollisionGate::new(params.clone()).map_err(|e| anyhow::anyhow!("{e}"))?;
    core.start(&mut sink);
    let mut d = Driver {
        world,
        grid: &grid,
        core,
        gate,
        sink,
        tick: (params.control_period * 1e9) as i64,
        next_act: 0,
        next_tick: 0,
    };
    let mut visited = Vec::new();
    let mut objects_visited = Vec::new();
    let pause_ns = i64::from(OBJECT_PAUSE_FRAMES) * camera_period_ns + 200_000_000;
    for &r in &order {
        let name = world.rooms[r].name.clone();
        let goal = GoalSpace::new(world, &grid, &Goal::Room(name.clone()))?;
        if d.leg(&format!("tour_{name}"), &goal, Arrive::Circle) {
            visited.push(name.clone());
        } else {
            tracing::warn!(room = %name, "tour did not reach the room");
            continue;
        }
        for (oi, o) in world
            .objects
            .iter()
            .enumerate()
            .filter(|(_, o)| o.room == r)
        {
            let mut region = view_region(world, &grid, oi, OBJECT_VIEW_M);
            if region.is_empty() {
                region = view_region(
                    world,
                    &grid,
                    oi,
                    [OBJECT_VIEW_M[0] - 0.3, OBJECT_VIEW_M[1] + 0.5],
                );
            }
            if region.is_empty() {
                tracing::warn!(object = %o.name, room = %name, "no free spot to view the object from");
                continue;
            }
            let field = grid.field(&region);
            let goal = GoalSpace {
                goal: Goal::Object(o.name.clone()),
                objects: vec![oi],
                room: None,
                region,
                field,
            };
            if d.leg(
                &format!("tour_{name}_{}", o.name),
                &goal,
                Arrive::Face(o.position, pause_ns),
            ) {
                objects_visited.push(o.name.clone());
            } else {
                tracing::warn!(object = %o.name, room = %name, "tour did not reach the object's viewing spot");
            }
        }
    }
    let images = d.sink.images;
    let collisions = d.core.base.collisions;
    let sim_time_s = d.core.t_ns as f64 * 1e-9;
    drop(d);
    let messages = bag
        .finish()
        .with_context(|| format!("writing {}", out.display()))?;
    Ok(TourSummary {
        messages,
        images,
        sim_time_s,
        visited,
        objects_visited,
        collisions,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rooms_yaml_lists_the_objects() {
        let w = World::office();
        let y = rooms_yaml(&w);
        assert!(y.contains("objects:\n"), "{y}");
        assert!(
            y.contains("  - {name: \"water dispenser\", room: \"pantry\", position: [14, 0.35]}"),
            "{y}"
        );
    }

    #[test]
    fn every_office_object_has_a_viewing_spot() {
        let w = World::office();
        let g = Grid::new(&w);
        for (i, o) in w.objects.iter().enumerate() {
            let r = view_region(&w, &g, i, OBJECT_VIEW_M);
            let r = if r.is_empty() {
                view_region(&w, &g, i, [OBJECT_VIEW_M[0] - 0.3, OBJECT_VIEW_M[1] + 0.5])
            } else {
                r
            };
            assert!(!r.is_empty(), "{}", o.name);
        }
    }
}
