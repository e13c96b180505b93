//! The [`Agent`] trait (what the navigator core implements to run inside `sim eval`), the
//! shortest-path [`Expert`] and the [`RandomWalk`] baseline.
//!
//! # Contract
//! Each episode the simulator calls [`Agent::reset`] once, then [`Agent::act`] every
//! [`Agent::control_period_ns`] of simulated time with an [`Observation`]: the time and the
//! newest sensor messages, exactly as they would arrive on the robot's topics (`/odom`, `/scan`,
//! colour and aligned depth with `camera_info`, `/tf`). The returned [`Action`] is a velocity
//! intent (m/s, rad/s, base frame) that goes through the collision gate core before it reaches the
//! base, and a `stop` flag: once an agent says stop the episode ends where the robot comes to
//! rest. [`Privileged`] carries ground truth for experts and baselines; a navigator must ignore it.

use ste_msgs::nav_msgs::Odometry;
use ste_msgs::sensor_msgs::{CameraInfo, Image, LaserScan};
use ste_msgs::tf2_msgs::TFMessage;

use crate::episode::Episode;
use crate::grid::{Field, Grid};
use crate::metrics::{GoalSpace, SUCCESS_RADIUS};
use crate::rng::Rng;
use crate::robot::{BaseState, wrap};
use crate::world::{P2, World};

/// Ground truth an agent may use only when it is an expert or a baseline.
#[derive(Debug, Clone, Copy)]
pub struct Privileged<'a> {
    /// The episode's world variant.
    pub world: &'a World,
    /// Its free space.
    pub grid: &'a Grid,
    /// The goal, resolved.
    pub goal: &'a GoalSpace,
    /// The episode.
    pub episode: &'a Episode,
}

/// What an agent sees at one decision.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    /// Sim time, ns since the episode's start (message stamps are [`crate::sensors::EPOCH_NS`] later).
    pub t_ns: i64,
    /// The newest `/odom`.
    pub odom: &'a Odometry,
    /// The newest `/tf` (`map` → `odom`, `odom` → `base_footprint`).
    pub tf: &'a TFMessage,
    /// The newest `/scan`, if one arrived.
    pub scan: Option<&'a LaserScan>,
    /// The newest colour image (`rgb8`), when the agent asked for the camera.
    pub color: Option<&'a Image>,
    /// The newest aligned depth (`16UC1`, mm).
    pub depth: Option<&'a Image>,
    /// Intrinsics of both images.
    pub camera_info: &'a CameraInfo,
    /// True pose (map frame): for experts and baselines only.
    pub truth: BaseState,
}

/// Optional account of a decision (recorded, never used by the simulator).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Decision {
    /// The waypoint or goal the agent is heading for (map frame), if it has one.
    pub goal: Option<P2>,
    /// Free text (`"candidate 3 of 8, score 0.71"`).
    pub note: String,
}

/// An agent's output.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Action {
    /// Forward speed intent, m/s.
    pub linear: f64,
    /// Turn-rate intent, rad/s.
    pub angular: f64,
    /// The agent believes it has arrived: end the episode.
    pub stop: bool,
    /// Optional decision info.
    pub decision: Option<Decision>,
}

/// A navigation agent driven by the simulator in lockstep.
pub trait Agent {
    /// Short name (`expert`, `random`, `navigator`).
    fn name(&self) -> &str;
    /// Period of [`Agent::act`] calls, ns (default 100 ms: the gate expects ≥ 10 Hz).
    fn control_period_ns(&self) -> i64 {
        100_000_000
    }
    /// Period at which the camera is rendered for this agent, ns (None: never, unless recording;
    /// rendering is the simulator's largest cost).
    fn camera_period_ns(&self) -> Option<i64> {
        None
    }
    /// Start an episode with this instruction.
    fn reset(&mut self, instruction: &str, privileged: &Privileged<'_>);
    /// One decision.
    fn act(&mut self, obs: &Observation<'_>) -> Action;
}

/// Shortest-path expert: follows the geodesic (with a clearance preference) to a point well
/// inside the goal region, then stops. Privileged; an upper bound and a source of training data.
#[derive(Debug, Clone, Default)]
pub struct Expert {
    field: Field,
    grid: Option<Grid>,
    /// Cruise speed, m/s.
    pub speed: f64,
    /// Largest turn rate, rad/s.
    pub turn: f64,
}

impl Expert {
    /// The expert with the Leo's gate limits (0.26 m/s, 0.4 rad/s).
    pub fn new() -> Expert {
        Expert {
            speed: 0.26,
            turn: 0.4,
            ..Default::default()
        }
    }

    /// The expert's target field: geodesic distance (clearance-weighted) to the inner goal region.
    pub fn target_field(world: &World, grid: &Grid, goal: &GoalSpace) -> Field {
        let inner: Vec<usize> = if goal.room.is_some() {
            // at least 0.6 m inside the room: geodesically from any free cell outside it
            let outside: Vec<usize> = (0..grid.width * grid.height)
                .filter(|&c| grid.free(c) && goal.region.binary_search(&c).is_err())
                .collect();
            let from_out = grid.field(&outside);
            goal.region
                .iter()
                .copied()
                .filter(|&c| from_out[c] >= 0.6)
                .collect()
        } else {
            goal.region
                .iter()
                .copied()
                .filter(|&c| {
                    let p = grid.center(c);
                    goal.objects.iter().any(|&o| {
                        let q = world.objects[o].position;
                        (p[0] - q[0]).hypot(p[1] - q[1]) <= SUCCESS_RADIUS - 0.2
                    })
                })
                .collect()
        };
        let inner = if inner.is_empty() {
            goal.region.clone()
        } else {
            inner
        };
        // Prefer cells with room to turn: cost grows below 0.75 m of clearance.
        grid.field_with(&inner, |c| {
            let cl = grid.clearance[c];
            1.0 + 6.0 * ((0.75 - cl).max(0.0) / 0.3)
        })
    }
}

impl Agent for Expert {
    fn name(&self) -> &str {
        "expert"
    }

    fn reset(&mut self, _instruction: &str, p: &Privileged<'_>) {
        self.field = Expert::target_field(p.world, p.grid, p.goal);
        self.grid = Some(p.grid.clone());
    }

    fn act(&mut self, obs: &Observation<'_>) -> Action {
        let Some(grid) = &self.grid else {
            return Action {
                stop: true,
                ..Default::default()
            };
        };
        let s = obs.truth;
        let here = grid.cell([s.x, s.y]).map(|c| self.field[c]);
        if here.is_some_and(|d| d <= 0.0) {
            return Action {
                stop: true,
                ..Default::default()
            };
        }
        let path = grid.descend(&self.field, [s.x, s.y]);
        if path.len() < 2 {
            // nowhere to go (blocked or already there)
            return Action {
                stop: true,
                ..Default::default()
            };
        }
        // Look 0.6 m ahead along the path.
        let mut acc = 0.0;
        let mut target = path[path.len() - 1];
        for w in path.windows(2) {
            acc += (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
            if acc >= 0.6 {
                target = w[1];
                break;
            }
        }
        let remaining: f64 = path
            .windows(2)
            .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
            .sum();
        let bearing = (target[1] - s.y).atan2(target[0] - s.x);
        let e = wrap(bearing - s.yaw);
        let angular = (1.2 * e).clamp(-self.turn, self.turn);
        let linear = if e.abs() > 0.5 {
            0.0
        } else {
            // slow down to arrive (brakes at 0.2 m/s²) and on turns
            let v_stop = (2.0 * 0.2 * remaining).sqrt().max(0.05);
            self.speed.min(v_stop) * e.cos().max(0.0)
        };
        Action {
            linear,
            angular,
            stop: false,
            decision: Some(Decision {
                goal: Some(target),
                note: format!("{remaining:.2} m to go"),
            }),
        }
    }
}

/// Random-walk baseline: drives straight, turns away (by a random angle) from anything within
/// 0.9 m ahead on the scan, and stops at a random time (20–120 s). Uses only `/scan`.
#[derive(Debug, Clone)]
pub struct RandomWalk {
    rng: Rng,
    seed: u64,
    stop_at_ns: i64,
    turn_until_ns: i64,
    turn_dir: f64,
}

impl RandomWalk {
    /// A random walker from a seed (each episode reseeds from it and the episode seed).
    pub fn new(seed: u64) -> RandomWalk {
        RandomWalk {
            rng: Rng::new(seed),
            seed,
            stop_at_ns: 0,
            turn_until_ns: 0,
            turn_dir: 1.0,
        }
    }
}

impl Agent for RandomWalk {
    fn name(&self) -> &str {
        "random"
    }

    fn reset(&mut self, _instruction: &str, p: &Privileged<'_>) {
        self.rng = Rng::stream(self.seed ^ p.episode.seed, "random walk");
        self.stop_at_ns = (self.rng.range(20.0, 120.0) * 1e9) as i64;
        self.turn_until_ns = 0;
    }

    fn act(&mut self, obs: &Observation<'_>) -> Action {
        if obs.t_ns >= self.stop_at_ns {
            return Action {
                stop: true,
                ..Default::default()
            };
        }
        if obs.t_ns < self.turn_until_ns {
            return Action {
                linear: 0.0,
                angular: 0.4 * self.turn_dir,
                ..Default::default()
            };
        }
        let blocked = obs.scan.is_some_and(|m| {
            m.ranges.iter().enumerate().any(|(i, &r)| {
                let a = m.angle_min + i as f32 * m.angle_increment;
                a.abs() < 0.6 && r.is_finite() && r < 0.9
            })
        });
        if blocked {
            self.turn_dir = if self.rng.uniform() < 0.5 { -1.0 } else { 1.0 };
            let angle = self.rng.range(0.6, 2.6);
            self.turn_until_ns = obs.t_ns + (angle / 0.4 * 1e9) as i64;
            return Action {
                linear: 0.0,
                angular: 0.4 * self.turn_dir,
                ..Default::default()
            };
        }
        Action {
            linear: 0.2,
            angular: 0.0,
            ..Default::default()
        }
    }
}
