//! The lockstep simulator: [`SimCore`] steps the base and produces the sensor messages when
//! they are due; [`run_episode`] closes the loop agent → collision gate core → base for one
//! episode and scores it.
//!
//! Rates (simulated time): physics 100 Hz, `/odom` and `/tf` 50 Hz, `/scan` 10 Hz, agent 10 Hz
//! (its [`Agent::control_period_ns`]), gate control tick 20 Hz (`control_period`), camera when the
//! agent or the recorder asks. Everything is a pure function of the episode (seeded noise, no
//! wall clock), so a run repeats exactly.

use ste_gate::{
    CollisionGate, CommandSource, GateAction, GateInput, GateParams, GateReason, Pose2,
};
use ste_gate::{Scan, Time, Velocity};
use ste_msgs::geometry_msgs::{Twist, Vector3};
use ste_msgs::nav_msgs::Odometry;
use ste_msgs::sensor_msgs::{CameraInfo, Image, LaserScan};
use ste_msgs::tf2_msgs::TFMessage;

use crate::agent::{Agent, Observation, Privileged};
use crate::episode::Episode;
use crate::grid::Grid;
use crate::metrics::{GoalError, GoalSpace, evaluate};
use crate::rng::Rng;
use crate::robot::{Base, BaseLimits};
use crate::sensors::{self, CameraSpec, Drift, LidarSpec, OdomModel, Renderer};
use crate::world::{P2, World};

/// Topic names (the Leo's, DESIGN.md §1).
pub mod topics {
    /// LaserScan, best effort.
    pub const SCAN: &str = "/scan";
    /// Odometry.
    pub const ODOM: &str = "/odom";
    /// TF.
    pub const TF: &str = "/tf";
    /// Static TF (latched).
    pub const TF_STATIC: &str = "/tf_static";
    /// Colour image.
    pub const COLOR: &str = "/camera/camera/color/image_raw";
    /// Colour camera info.
    pub const COLOR_INFO: &str = "/camera/camera/color/camera_info";
    /// Aligned depth.
    pub const DEPTH: &str = "/camera/camera/aligned_depth_to_color/image_raw";
    /// Aligned depth camera info.
    pub const DEPTH_INFO: &str = "/camera/camera/aligned_depth_to_color/camera_info";
    /// Gated command to the base.
    pub const CMD_VEL: &str = "/cmd_vel";
    /// The agent's (navigator's) velocity intent, before the gate.
    pub const CMD_VEL_NAV: &str = "/cmd_vel_nav";
}

/// A message the simulator emits.
#[derive(Debug, Clone, Copy)]
pub enum Msg<'a> {
    /// `/scan`.
    Scan(&'a LaserScan),
    /// `/odom`.
    Odom(&'a Odometry),
    /// `/tf` or `/tf_static`.
    Tf(&'a TFMessage),
    /// A camera image.
    Image(&'a Image),
    /// A `camera_info`.
    CameraInfo(&'a CameraInfo),
    /// A velocity command.
    Twist(&'a Twist),
}

/// Where emitted messages go (a bag writer, DDS publishers, nothing).
pub trait Sink {
    /// One message on `topic` at sim time `t_ns`.
    fn emit(&mut self, topic: &str, t_ns: i64, msg: Msg<'_>);
}

/// A sink that drops everything.
#[derive(Debug, Default)]
pub struct NullSink;
impl Sink for NullSink {
    fn emit(&mut self, _: &str, _: i64, _: Msg<'_>) {}
}

/// Simulator settings.
#[derive(Debug, Clone)]
pub struct SimConfig {
    /// Physics step, ns.
    pub dt_ns: i64,
    /// `/odom` and `/tf` period, ns.
    pub odom_period_ns: i64,
    /// LiDAR.
    pub lidar: LidarSpec,
    /// Camera.
    pub camera: CameraSpec,
    /// Camera period, ns (None: no images).
    pub camera_period_ns: Option<i64>,
    /// Odometry drift.
    pub drift: Drift,
    /// Base limits.
    pub limits: BaseLimits,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            dt_ns: 10_000_000,
            odom_period_ns: 20_000_000,
            lidar: LidarSpec::default(),
            camera: CameraSpec::default(),
            camera_period_ns: None,
            drift: Drift::default(),
            limits: BaseLimits::default(),
        }
    }
}

/// What a step produced.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StepEvents {
    /// A new scan.
    pub scan: bool,
    /// A new odometry message.
    pub odom: bool,
    /// New images.
    pub camera: bool,
}

/// The world, the base and its sensors, stepped in simulated time.
pub struct SimCore {
    /// The world variant.
    pub world: World,
    /// The base.
    pub base: Base,
    /// Wheel odometry.
    pub odom: OdomModel,
    /// Sim time, ns since the start.
    pub t_ns: i64,
    /// Settings.
    pub cfg: SimConfig,
    renderer: Renderer,
    rng: Rng,
    next_scan: i64,
    next_odom: i64,
    next_camera: i64,
    /// Newest scan.
    pub last_scan: Option<LaserScan>,
    /// Newest odometry.
    pub last_odom: Odometry,
    /// Newest `/tf`.
    pub last_tf: TFMessage,
    /// Newest colour image.
    pub last_color: Option<Image>,
    /// Newest depth image.
    pub last_depth: Option<Image>,
    /// Camera info.
    pub info: CameraInfo,
    /// True positions driven (start first; a point per cm).
    pub path: Vec<P2>,
    /// Distance driven, m.
    pub driven_m: f64,
}

impl SimCore {
    /// A simulation of `world` with the robot at `start`; `seed` drives the sensor noise.
    pub fn new(world: World, start: [f64; 3], seed: u64, cfg: SimConfig) -> SimCore {
        let base = Base::new(&world, start, cfg.limits);
        let odom = OdomModel::new(start, cfg.drift, seed);
        let renderer = Renderer::new(&world);
        let last_odom = odom.message(0);
        let last_tf = odom.tf(&base.state, 0);
        let info = cfg.camera.info(0);
        SimCore {
            world,
            base,
            odom,
            t_ns: 0,
            renderer,
            rng: Rng::stream(seed, "lidar"),
            next_scan: 0,
            next_odom: 0,
            next_camera: 0,
            last_scan: None,
            last_odom,
            last_tf,
            last_color: None,
            last_depth: None,
            info,
            path: vec![[start[0], start[1]]],
            driven_m: 0.0,
            cfg,
        }
    }

    /// Emit `/tf_static` (call once at the start).
    pub fn start(&mut self, sink: &mut dyn Sink) {
        let m = sensors::tf_static(0);
        sink.emit(topics::TF_STATIC, 0, Msg::Tf(&m));
    }

    /// Render and emit the camera now.
    pub fn capture(&mut self, sink: &mut dyn Sink) {
        let frame = self
            .renderer
            .render(&self.world, &self.base.state, &self.cfg.camera);
        let (c, d) = sensors::images(&frame, &self.cfg.camera, self.t_ns);
        self.info = self.cfg.camera.info(self.t_ns);
        sink.emit(topics::COLOR, self.t_ns, Msg::Image(&c));
        sink.emit(topics::COLOR_INFO, self.t_ns, Msg::CameraInfo(&self.info));
        sink.emit(topics::DEPTH, self.t_ns, Msg::Image(&d));
        sink.emit(topics::DEPTH_INFO, self.t_ns, Msg::CameraInfo(&self.info));
        self.last_color = Some(c);
        self.last_depth = Some(d);
    }

    /// Advance one physics step and emit what is due.
    pub fn step(&mut self, sink: &mut dyn Sink) -> StepEvents {
        let dt = self.cfg.dt_ns as f64 * 1e-9;
        let d = self.base.step(dt);
        self.odom.step(&self.base.state, dt);
        self.t_ns += self.cfg.dt_ns;
        self.driven_m += d;
        let s = self.base.state;
        if let Some(last) = self.path.last()
            && (s.x - last[0]).hypot(s.y - last[1]) >= 0.01
        {
            self.path.push([s.x, s.y]);
        }
        let mut ev = StepEvents::default();
        let t = self.t_ns;
        if t >= self.next_odom {
            self.next_odom += self.cfg.odom_period_ns;
            self.last_odom = self.odom.message(t);
            self.last_tf = self.odom.tf(&s, t);
            sink.emit(topics::ODOM, t, Msg::Odom(&self.last_odom));
            sink.emit(topics::TF, t, Msg::Tf(&self.last_tf));
            ev.odom = true;
        }
        if t >= self.next_scan {
            self.next_scan += (self.cfg.lidar.scan_time * 1e9) as i64;
            let m = sensors::scan(&self.world, &s, &self.cfg.lidar, &mut self.rng, t);
            sink.emit(topics::SCAN, t, Msg::Scan(&m));
            self.last_scan = Some(m);
            ev.scan = true;
        }
        if let Some(p) = self.cfg.camera_period_ns
            && t >= self.next_camera
        {
            self.next_camera += p;
            self.capture(sink);
            ev.camera = true;
        }
        ev
    }
}

/// Convert a LaserScan for the gate core.
pub fn gate_scan(m: &LaserScan) -> Scan {
    Scan {
        stamp: Time::from_nanos(m.header.stamp.as_nanos()),
        frame_id: m.header.frame_id.clone(),
        angle_min: m.angle_min,
        angle_max: m.angle_max,
        angle_increment: m.angle_increment,
        range_min: m.range_min,
        range_max: m.range_max,
        ranges: m.ranges.clone(),
        intensities_len: m.intensities.len(),
    }
}

/// A Twist from (linear, angular).
pub fn twist(linear: f64, angular: f64) -> Twist {
    Twist {
        linear: Vector3 {
            x: linear,
            y: 0.0,
            z: 0.0,
        },
        angular: Vector3 {
            x: 0.0,
            y: 0.0,
            z: angular,
        },
    }
}

/// Episode settings.
#[derive(Debug, Clone)]
pub struct EvalConfig {
    /// Simulator settings.
    pub sim: SimConfig,
    /// Collision gate parameters (the Leo's by default).
    pub gate: GateParams,
    /// An episode ends after this much simulated time, s.
    pub max_time_s: f64,
    /// After the agent stops, wait at most this long for the base to come to rest, s.
    pub settle_s: f64,
    /// Render the camera at this period even if the agent does not ask (recording), ns.
    pub camera_period_ns: Option<i64>,
}

impl Default for EvalConfig {
    fn default() -> Self {
        EvalConfig {
            sim: SimConfig::default(),
            gate: GateParams::default(),
            max_time_s: 300.0,
            settle_s: 3.0,
            camera_period_ns: None,
        }
    }
}

/// Why an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// The agent said stop.
    AgentStop,
    /// `max_time_s` ran out.
    Timeout,
}

impl StopReason {
    /// `agent_stop` / `timeout`.
    pub fn as_str(self) -> &'static str {
        match self {
            StopReason::AgentStop => "agent_stop",
            StopReason::Timeout => "timeout",
        }
    }
}

/// The outcome of one episode.
#[derive(Debug, Clone)]
pub struct EpisodeResult {
    /// Episode id.
    pub id: String,
    /// Instruction.
    pub instruction: String,
    /// Metrics.
    pub metrics: crate::metrics::PathMetrics,
    /// Agent decisions.
    pub steps: u64,
    /// Collisions (contact starts).
    pub collisions: u32,
    /// Times the gate stopped a moving command because of an obstacle.
    pub gate_stops: u32,
    /// Why it ended.
    pub stop_reason: StopReason,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Driven path (true positions).
    pub path: Vec<P2>,
    /// A geodesic shortest path from the start to the goal region.
    pub shortest_path: Vec<P2>,
}

impl EpisodeResult {
    /// The `--json` line.
    pub fn json(&self) -> serde_json::Value {
        let m = &self.metrics;
        serde_json::json!({
            "id": self.id,
            "instruction": self.instruction,
            "success": m.success,
            "oracle_success": m.oracle_success,
            "spl": round4(m.spl),
            "ne_m": round4(m.ne_m),
            "tl_m": round4(m.tl_m),
            "steps": self.steps,
            "collisions": self.collisions,
            "stop_reason": self.stop_reason.as_str(),
            "gate_stops": self.gate_stops,
            "shortest_m": round4(m.shortest_m),
            "sim_time_s": round4(self.sim_time_s),
        })
    }
}

fn round4(v: f64) -> f64 {
    if v.is_finite() {
        (v * 1e4).round() / 1e4
    } else {
        v
    }
}

/// Aggregate metrics.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Summary {
    /// Episodes.
    pub episodes: usize,
    /// Success rate.
    pub sr: f64,
    /// Oracle success rate.
    pub osr: f64,
    /// Mean SPL.
    pub spl: f64,
    /// Mean NE, m (finite values).
    pub ne_m: f64,
    /// Mean TL, m.
    pub tl_m: f64,
    /// Total collisions.
    pub collisions: u64,
    /// Total gate stops.
    pub gate_stops: u64,
    /// Total simulated time, s.
    pub sim_time_s: f64,
}

impl Summary {
    /// Aggregate results.
    pub fn of(results: &[EpisodeResult]) -> Summary {
        let n = results.len();
        if n == 0 {
            return Summary::default();
        }
        let mean =
            |f: &dyn Fn(&EpisodeResult) -> f64| results.iter().map(f).sum::<f64>() / n as f64;
        let finite_ne: Vec<f64> = results
            .iter()
            .map(|r| r.metrics.ne_m)
            .filter(|v| v.is_finite())
            .collect();
        Summary {
            episodes: n,
            sr: mean(&|r| f64::from(u8::from(r.metrics.success))),
            osr: mean(&|r| f64::from(u8::from(r.metrics.oracle_success))),
            spl: mean(&|r| r.metrics.spl),
            ne_m: finite_ne.iter().sum::<f64>() / finite_ne.len().max(1) as f64,
            tl_m: mean(&|r| r.metrics.tl_m),
            collisions: results.iter().map(|r| u64::from(r.collisions)).sum(),
            gate_stops: results.iter().map(|r| u64::from(r.gate_stops)).sum(),
            sim_time_s: results.iter().map(|r| r.sim_time_s).sum(),
        }
    }

    /// The `--json` summary line.
    pub fn json(&self) -> serde_json::Value {
        serde_json::json!({"summary": {
            "episodes": self.episodes,
            "sr": round4(self.sr),
            "osr": round4(self.osr),
            "spl": round4(self.spl),
            "ne_m": round4(self.ne_m),
            "collisions": self.collisions,
            "gate_stops": self.gate_stops,
            "tl_m": round4(self.tl_m),
            "sim_time_s": round4(self.sim_time_s),
        }})
    }
}

/// Run one episode: `world` is the base world (the episode's seed picks the variant).
pub fn run_episode(
    world: &World,
    ep: &Episode,
    agent: &mut dyn Agent,
    cfg: &EvalConfig,
    sink: &mut dyn Sink,
) -> Result<EpisodeResult, GoalError> {
    let variant = world.variant(ep.seed);
    let grid = Grid::new(&variant);
    let goal = GoalSpace::new(&variant, &grid, &ep.goal)?;
    let shortest_path = grid.descend(&goal.field, [ep.start[0], ep.start[1]]);
    let mut sim_cfg = cfg.sim.clone();
    let cam = match (agent.camera_period_ns(), cfg.camera_period_ns) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    };
    sim_cfg.camera_period_ns = cam;
    agent.reset(
        &ep.instruction,
        &Privileged {
            world: &variant,
            grid: &grid,
            goal: &goal,
            episode: ep,
        },
    );
    let mut core = SimCore::new(variant.clone(), ep.start, ep.seed, sim_cfg);
    let mut gate = match CollisionGate::new(cfg.gate.clone()) {
        Ok(g) => g,
        Err(e) => {
            tracing::error!("gate params: {e}");
            return Err(GoalError::Empty(format!("gate parameters: {e}")));
        }
    };
    core.start(sink);
    let gt = |t: i64| Time::from_nanos(sensors::EPOCH_NS + t);
    let control = agent.control_period_ns().max(cfg.sim.dt_ns);
    let tick = (cfg.gate.control_period * 1e9) as i64;
    let (mut next_act, mut next_tick) = (0i64, 0i64);
    let max_ns = (cfg.max_time_s * 1e9) as i64;
    let mut steps = 0u64;
    let mut stopping: Option<i64> = None;
    let mut gate_stops = 0u32;
    let mut was_stopped = false;
    let mut reason = StopReason::Timeout;
    let mut intent = Velocity::ZERO;
    let mut fresh_scan = false;
    while core.t_ns < max_ns {
        let ev = core.step(sink);
        let t = core.t_ns;
        let mut outs = Vec::new();
        if ev.scan
            && let Some(s) = &core.last_scan
        {
            fresh_scan = true;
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
        if t >= next_act {
            next_act += control;
            if stopping.is_none() {
                let obs = Observation {
                    t_ns: t,
                    odom: &core.last_odom,
                    tf: &core.last_tf,
                    scan: if fresh_scan {
                        core.last_scan.as_ref()
                    } else {
                        None
                    },
                    color: core.last_color.as_ref(),
                    depth: core.last_depth.as_ref(),
                    camera_info: &core.info,
                    truth: core.base.state,
                };
                fresh_scan = false;
                let a = agent.act(&obs);
                steps += 1;
                if a.stop {
                    stopping = Some(t);
                    intent = Velocity::ZERO;
                } else {
                    intent = Velocity::new(a.linear, a.angular);
                }
            }
            let tw = twist(intent.linear, intent.angular);
            sink.emit(topics::CMD_VEL_NAV, t, Msg::Twist(&tw));
            outs.push(gate.handle(gt(t), GateInput::NavigatorHeartbeat));
            outs.push(gate.handle(
                gt(t),
                GateInput::Command {
                    source: CommandSource::Navigator,
                    velocity: intent,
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
            if let Some(st) = o.state {
                let moving = st.commanded.linear != 0.0 || st.commanded.angular != 0.0;
                let stopped = st.action == GateAction::Stop
                    && moving
                    && matches!(st.reason, GateReason::Collision | GateReason::Zone);
                if stopped && !was_stopped {
                    gate_stops += 1;
                }
                was_stopped = stopped;
            }
        }
        if let Some(t0) = stopping {
            let s = core.base.state;
            let rest = s.v.abs() < 1e-6 && s.w.abs() < 1e-6;
            if rest || (t - t0) as f64 * 1e-9 >= cfg.settle_s {
                reason = StopReason::AgentStop;
                break;
            }
        }
    }
    let metrics = evaluate(&variant, &grid, &goal, &core.path);
    Ok(EpisodeResult {
        id: ep.id.clone(),
        instruction: ep.instruction.clone(),
        metrics,
        steps,
        collisions: core.base.collisions,
        gate_stops,
        stop_reason: reason,
        sim_time_s: core.t_ns as f64 * 1e-9,
        path: core.path,
        shortest_path,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::{Expert, RandomWalk};
    use crate::metrics::Goal;

    fn demo() -> Episode {
        Episode {
            id: "demo".into(),
            world: "office".into(),
            seed: 0,
            start: [2.0, 6.0, 0.0],
            instruction: "I am thirsty, find the water for me".into(),
            goal: Goal::Object("water dispenser".into()),
        }
    }

    #[test]
    fn expert_reaches_the_water_without_collisions() {
        let w = World::office();
        let r = run_episode(
            &w,
            &demo(),
            &mut Expert::new(),
            &EvalConfig::default(),
            &mut NullSink,
        )
        .expect("episode");
        assert!(r.metrics.success, "{:?}", r.json());
        assert_eq!(r.collisions, 0);
        assert_eq!(r.stop_reason, StopReason::AgentStop);
        assert!(r.metrics.spl > 0.8, "{:?}", r.json());
        // deterministic
        let r2 = run_episode(
            &w,
            &demo(),
            &mut Expert::new(),
            &EvalConfig::default(),
            &mut NullSink,
        )
        .expect("episode");
        assert_eq!(r.path, r2.path);
    }

    #[test]
    fn random_walk_runs_and_stops() {
        let w = World::office();
        let cfg = EvalConfig {
            max_time_s: 30.0,
            ..Default::default()
        };
        let r = run_episode(&w, &demo(), &mut RandomWalk::new(3), &cfg, &mut NullSink).expect("ep");
        assert!(r.steps > 100);
        assert!(r.sim_time_s <= 30.0 + 1e-9);
    }
}
