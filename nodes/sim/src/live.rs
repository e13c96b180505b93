//! `sim run`: the simulator live over DDS, so `collision_gate`, the navigator, RViz or Foxglove
//! connect to it as they would to the Leo.
//!
//! Two parts:
//! - [`LiveSim`]: the I/O-free part. A [`SimCore`] stepped in fixed 10 ms steps of simulated time,
//!   plus what the Leo's base driver does with `/cmd_vel` (plain `geometry_msgs/Twist`, linear.x
//!   and angular.z, the Leo's limits and accelerations in [`crate::robot`]; no command timeout
//!   unless asked for; a non-finite command is dropped, counted and the base commanded zero),
//!   collision warnings, ground truth, status and the end-of-run summary.
//! - [`run`]: the transport. A ste-node [`RosNode`] (ROS 2 arguments, `ROS_DOMAIN_ID`,
//!   `qos_overrides`, parameter services, `/rosout`) publishing every topic of the README's table
//!   and `/clock`, subscribing `/cmd_vel`, and pacing simulated time to the wall clock by the
//!   real-time factor ([`Pacer`]). SIGINT/SIGTERM or the end of `duration_s` end the run; the
//!   summary is returned (and written by the binary).
//!
//! Names: sensor, odometry, command and `sim/*` topics are relative (`scan`, `odom`, `cmd_vel`,
//! `camera/camera/...`, `sim/ground_truth`, `sim/status`), so `-r __ns:=/robot1` moves them;
//! `/tf`, `/tf_static` and `/clock` are absolute, as tf2 and `use_sim_time` peers expect.
//!
//! # Does not
//! - render the camera off the physics thread: a frame is rendered inside the step that is due,
//!   so simulated time (and `/clock`) pauses while it renders; when the simulation falls behind
//!   the wall clock by more than [`MAX_LAG`] it stops catching up and runs slower than `rate`
//!   (the status and the summary report the achieved real-time factor);
//! - publish `/joint_states`, battery or IMU topics of the Leo.

use std::time::Duration;

use ste_msgs::geometry_msgs::{Point, Pose, PoseStamped, Quaternion, Twist};
use ste_msgs::nav_msgs::Odometry;
use ste_msgs::rosgraph_msgs::Clock;
use ste_msgs::sensor_msgs::{CameraInfo, Image, LaserScan};
use ste_msgs::std_msgs::{Header, String as StringMsg};
use ste_msgs::tf2_msgs::TFMessage;
use ste_node::{NodeError, Publisher, QosPreset, RosArgs, RosNode, Shutdown};

use crate::robot::{HALF_LENGTH, HALF_WIDTH};
use crate::sensors::{frames, stamp};
use crate::sim::{Msg, SimConfig, SimCore, Sink, StepEvents, topics};
use crate::world::World;

/// Topics `sim run` adds to the Leo's.
pub mod live_topics {
    /// `rosgraph_msgs/Clock`: simulated time, every physics step.
    pub const CLOCK: &str = "/clock";
    /// `geometry_msgs/PoseStamped` in `map`: the true pose (with `/odom`, 50 Hz).
    pub const GROUND_TRUTH: &str = "sim/ground_truth";
    /// `std_msgs/String`: one JSON object (see [`super::LiveSim::status`]), once per simulated
    /// second.
    pub const STATUS: &str = "sim/status";
}

/// The node's default name.
pub const NODE_NAME: &str = "sim";

/// Largest lag behind the wall clock the pacer catches up on, s (beyond it the run slows down).
pub const MAX_LAG: f64 = 0.25;

/// Settings of a live run.
#[derive(Debug, Clone)]
pub struct LiveConfig {
    /// Start pose in `map`: x, y (m), yaw (rad).
    pub start: [f64; 3],
    /// Seed: world variant (0 = the world as written) and sensor noise.
    pub seed: u64,
    /// Real-time factor: simulated seconds per wall second.
    pub rate: f64,
    /// Camera rate (colour, aligned depth, both `camera_info`), Hz; 0 = no camera.
    pub camera_hz: f64,
    /// Stop after this many simulated seconds (None: until a signal).
    pub duration_s: Option<f64>,
    /// Zero the base when no `/cmd_vel` arrived for this long, simulated s. None (the default)
    /// is the Leo's base driver: no timeout, the last command stays in force (DESIGN.md §1).
    pub cmd_vel_timeout_s: Option<f64>,
    /// `sim/status` period, simulated s.
    pub status_period_s: f64,
    /// Base, sensors, drift.
    pub sim: SimConfig,
}

impl Default for LiveConfig {
    fn default() -> Self {
        LiveConfig {
            start: [0.0; 3],
            seed: 0,
            rate: 1.0,
            camera_hz: 5.0,
            duration_s: None,
            cmd_vel_timeout_s: None,
            status_period_s: 1.0,
            sim: SimConfig::default(),
        }
    }
}

/// Errors of a live run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LiveError {
    /// A setting out of range.
    #[error("{0}")]
    Config(String),
    /// The start pose is outside the world or the footprint touches an obstacle there.
    #[error("start pose ({x:.3}, {y:.3}, {yaw:.3}): {why}")]
    Start {
        /// x, m.
        x: f64,
        /// y, m.
        y: f64,
        /// yaw, rad.
        yaw: f64,
        /// What is wrong.
        why: String,
    },
    /// The ROS 2 node or one of its topics could not be created.
    #[error(transparent)]
    Node(#[from] NodeError),
    /// SIGINT/SIGTERM handlers could not be installed.
    #[error("installing SIGINT/SIGTERM handlers: {0}")]
    Signals(std::io::Error),
}

/// What [`LiveSim::command`] did with a `/cmd_vel` message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandOutcome {
    /// Applied (the base clamps it to its limits).
    Applied,
    /// A non-finite component: dropped, counted, and the base commanded zero.
    Rejected,
}

/// What one [`LiveSim::step`] produced beyond the sensors.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LiveEvents {
    /// The sensors' events (odometry, scan, camera).
    pub sensors: StepEvents,
    /// A status message is due.
    pub status: bool,
    /// A collision started in this step.
    pub collision: bool,
    /// The command timeout zeroed the base in this step.
    pub timed_out: bool,
}

/// The simulator with the Leo base driver's handling of `/cmd_vel`, without I/O.
pub struct LiveSim {
    /// The simulation.
    pub core: SimCore,
    cfg: LiveConfig,
    last_cmd_ns: Option<i64>,
    timed_out: bool,
    collisions_seen: u32,
    next_status_ns: i64,
    /// `/cmd_vel` messages applied.
    pub cmd_applied: u64,
    /// `/cmd_vel` messages rejected (non-finite).
    pub cmd_rejected: u64,
    /// Times the command timeout zeroed the base.
    pub cmd_timeouts: u64,
    /// Wall seconds since the start, as the transport last reported them (for the rate).
    pub wall_s: f64,
}

fn finite(v: f64, what: &str) -> Result<f64, LiveError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(LiveError::Config(format!("{what} must be finite, got {v}")))
    }
}

impl LiveSim {
    /// A simulation of `world`'s variant `cfg.seed` with the robot at rest at `cfg.start`.
    pub fn new(world: &World, cfg: LiveConfig) -> Result<LiveSim, LiveError> {
        if finite(cfg.rate, "--rate")? <= 0.0 {
            return Err(LiveError::Config(format!(
                "--rate must be > 0, got {}",
                cfg.rate
            )));
        }
        if finite(cfg.camera_hz, "--camera-hz")? < 0.0 {
            return Err(LiveError::Config(format!(
                "--camera-hz must be >= 0, got {}",
                cfg.camera_hz
            )));
        }
        if let Some(d) = cfg.duration_s
            && finite(d, "--duration")? <= 0.0
        {
            return Err(LiveError::Config(format!(
                "--duration must be > 0, got {d}"
            )));
        }
        if let Some(d) = cfg.cmd_vel_timeout_s
            && finite(d, "--cmd-vel-timeout")? <= 0.0
        {
            return Err(LiveError::Config(format!(
                "--cmd-vel-timeout must be > 0, got {d}"
            )));
        }
        if finite(cfg.status_period_s, "status period")? <= 0.0 {
            return Err(LiveError::Config("status period must be > 0".into()));
        }
        let [x, y, yaw] = cfg.start;
        let bad = |why: &str| LiveError::Start {
            x,
            y,
            yaw,
            why: why.into(),
        };
        if !(x.is_finite() && y.is_finite() && yaw.is_finite()) {
            return Err(bad("not finite"));
        }
        let variant = world.variant(cfg.seed);
        if x < variant.min[0] || x > variant.max[0] || y < variant.min[1] || y > variant.max[1] {
            return Err(bad(&format!(
                "outside the world ({:.2}, {:.2})..({:.2}, {:.2})",
                variant.min[0], variant.min[1], variant.max[0], variant.max[1]
            )));
        }
        let mut sim = cfg.sim.clone();
        sim.camera_period_ns = (cfg.camera_hz > 0.0).then(|| (1e9 / cfg.camera_hz).round() as i64);
        let core = SimCore::new(variant, cfg.start, cfg.seed, sim);
        if core.base.contact().touches(x, y, yaw) {
            return Err(bad(&format!(
                "the {:.3} × {:.3} m footprint touches an obstacle",
                2.0 * HALF_LENGTH,
                2.0 * HALF_WIDTH
            )));
        }
        Ok(LiveSim {
            core,
            cfg,
            last_cmd_ns: None,
            timed_out: false,
            collisions_seen: 0,
            next_status_ns: 0,
            cmd_applied: 0,
            cmd_rejected: 0,
            cmd_timeouts: 0,
            wall_s: 0.0,
        })
    }

    /// The settings.
    pub fn config(&self) -> &LiveConfig {
        &self.cfg
    }

    /// Emit `/tf_static` (once, at the start; the DDS publisher keeps it for late joiners).
    pub fn start(&mut self, sink: &mut dyn Sink) {
        self.core.start(sink);
    }

    /// One `/cmd_vel` message, as the Leo's base driver takes it: linear.x and angular.z (the
    /// base clamps them to its limits). A message with any non-finite component is dropped and
    /// counted, and the base is commanded zero (fail safe).
    pub fn command(&mut self, m: &Twist) -> CommandOutcome {
        let all = [
            m.linear.x,
            m.linear.y,
            m.linear.z,
            m.angular.x,
            m.angular.y,
            m.angular.z,
        ];
        self.last_cmd_ns = Some(self.core.t_ns);
        self.timed_out = false;
        if all.iter().all(|v| v.is_finite()) {
            self.cmd_applied += 1;
            self.core.base.set_command(m.linear.x, m.angular.z);
            CommandOutcome::Applied
        } else {
            self.cmd_rejected += 1;
            tracing::warn!(
                rejected = self.cmd_rejected,
                linear_x = m.linear.x,
                angular_z = m.angular.z,
                "dropped a non-finite /cmd_vel: the base is commanded zero"
            );
            self.core.base.set_command(0.0, 0.0);
            CommandOutcome::Rejected
        }
    }

    /// Advance one physics step (10 ms) and emit the sensor messages that are due.
    pub fn step(&mut self, sink: &mut dyn Sink) -> LiveEvents {
        let mut ev = LiveEvents::default();
        if let Some(timeout) = self.cfg.cmd_vel_timeout_s
            && !self.timed_out
        {
            let since = self.last_cmd_ns.unwrap_or(0);
            if (self.core.t_ns - since) as f64 * 1e-9 > timeout {
                self.timed_out = true;
                if self.core.base.command != (0.0, 0.0) {
                    self.cmd_timeouts += 1;
                    ev.timed_out = true;
                    tracing::warn!(
                        timeout_s = timeout,
                        "no /cmd_vel for the command timeout: the base is commanded zero"
                    );
                }
                self.core.base.set_command(0.0, 0.0);
            }
        }
        ev.sensors = self.core.step(sink);
        let n = self.core.base.collisions;
        if n > self.collisions_seen {
            self.collisions_seen = n;
            ev.collision = true;
            let s = self.core.base.state;
            tracing::warn!(
                sim_time_s = self.sim_time_s(),
                x = s.x,
                y = s.y,
                yaw = s.yaw,
                collisions = n,
                "collision: the footprint touches an obstacle (the base stopped there)"
            );
        }
        if self.core.t_ns >= self.next_status_ns {
            self.next_status_ns += (self.cfg.status_period_s * 1e9).round() as i64;
            ev.status = true;
        }
        ev
    }

    /// Simulated seconds since the start.
    pub fn sim_time_s(&self) -> f64 {
        self.core.t_ns as f64 * 1e-9
    }

    /// True once `duration_s` of simulated time has passed.
    pub fn done(&self) -> bool {
        self.cfg
            .duration_s
            .is_some_and(|d| self.sim_time_s() >= d - 1e-9)
    }

    /// `/clock` now.
    pub fn clock(&self) -> Clock {
        Clock {
            clock: stamp(self.core.t_ns),
        }
    }

    /// The true pose in `map`.
    pub fn ground_truth(&self) -> PoseStamped {
        let s = self.core.base.state;
        PoseStamped {
            header: Header {
                stamp: stamp(self.core.t_ns),
                frame_id: frames::MAP.into(),
            },
            pose: Pose {
                position: Point {
                    x: s.x,
                    y: s.y,
                    z: 0.0,
                },
                orientation: Quaternion::from_yaw(s.yaw),
            },
        }
    }

    fn pose(&self) -> [f64; 3] {
        let s = self.core.base.state;
        [round6(s.x), round6(s.y), round6(s.yaw)]
    }

    fn rtf(&self) -> f64 {
        if self.wall_s > 0.0 {
            round6(self.sim_time_s() / self.wall_s)
        } else {
            0.0
        }
    }

    /// `sim/status`: `{"sim_time_s","pose":[x,y,yaw],"velocity":[v,w],"command":[v,w],
    /// "collisions","in_contact","distance_m","cmd_vel_applied","cmd_vel_rejected",
    /// "cmd_vel_timeouts","real_time_factor"}`.
    pub fn status(&self) -> serde_json::Value {
        let s = self.core.base.state;
        let c = self.core.base.command;
        serde_json::json!({
            "sim_time_s": round6(self.sim_time_s()),
            "pose": self.pose(),
            "velocity": [round6(s.v), round6(s.w)],
            "command": [round6(c.0), round6(c.1)],
            "collisions": self.core.base.collisions,
            "in_contact": self.core.base.in_contact,
            "distance_m": round6(self.core.driven_m),
            "cmd_vel_applied": self.cmd_applied,
            "cmd_vel_rejected": self.cmd_rejected,
            "cmd_vel_timeouts": self.cmd_timeouts,
            "real_time_factor": self.rtf(),
        })
    }

    /// The end-of-run summary: `{"sim_time_s","pose":[x,y,yaw],"collisions","distance_m"}` plus
    /// `world`, `seed`, `start`, the command counters, `wall_s` and `real_time_factor`.
    pub fn summary(&self) -> serde_json::Value {
        serde_json::json!({
            "sim_time_s": round6(self.sim_time_s()),
            "pose": self.pose(),
            "collisions": self.core.base.collisions,
            "distance_m": round6(self.core.driven_m),
            "world": self.core.world.name,
            "seed": self.cfg.seed,
            "start": self.cfg.start,
            "cmd_vel_applied": self.cmd_applied,
            "cmd_vel_rejected": self.cmd_rejected,
            "cmd_vel_timeouts": self.cmd_timeouts,
            "wall_s": round6(self.wall_s),
            "real_time_factor": self.rtf(),
        })
    }
}

fn round6(v: f64) -> f64 {
    if v.is_finite() {
        (v * 1e6).round() / 1e6
    } else {
        v
    }
}

/// Paces simulated time to the wall clock: simulated `t` is due at wall `t / rate` after the
/// start. Up to [`MAX_LAG`] of lag is caught up (steps run back to back); beyond that the
/// schedule restarts from now, so the run slows down instead of bursting.
#[derive(Debug, Clone)]
pub struct Pacer {
    rate: f64,
    /// (wall s, sim ns) the schedule counts from.
    origin: (f64, i64),
    /// Times the schedule restarted because the simulation fell behind.
    pub slips: u64,
}

impl Pacer {
    /// A schedule starting at wall 0, sim 0.
    pub fn new(rate: f64) -> Pacer {
        Pacer {
            rate,
            origin: (0.0, 0),
            slips: 0,
        }
    }

    /// How long to wait at wall time `wall_s` (since the start) before simulated `sim_ns` is due.
    pub fn wait(&mut self, wall_s: f64, sim_ns: i64) -> Duration {
        let due = self.origin.0 + (sim_ns - self.origin.1) as f64 * 1e-9 / self.rate;
        let ahead = due - wall_s;
        if ahead >= 0.0 {
            return Duration::from_secs_f64(ahead);
        }
        if -ahead > MAX_LAG {
            self.slips += 1;
            self.origin = (wall_s, sim_ns);
        }
        Duration::ZERO
    }
}

/// The DDS publishers, as a [`Sink`] for the simulator's messages.
struct Pubs {
    scan: Publisher<LaserScan>,
    odom: Publisher<Odometry>,
    tf: Publisher<TFMessage>,
    tf_static: Publisher<TFMessage>,
    color: Publisher<Image>,
    depth: Publisher<Image>,
    color_info: Publisher<CameraInfo>,
    depth_info: Publisher<CameraInfo>,
    errors: u64,
}

fn relative(topic: &str) -> &str {
    topic.trim_start_matches('/')
}

impl Pubs {
    fn new(node: &mut RosNode) -> Result<Pubs, NodeError> {
        Ok(Pubs {
            scan: node.publisher(relative(topics::SCAN), QosPreset::SensorData)?,
            odom: node.publisher(relative(topics::ODOM), QosPreset::Commands)?,
            tf: node.publisher(topics::TF, QosPreset::Commands)?,
            tf_static: node.publisher(topics::TF_STATIC, QosPreset::Latched)?,
            // Reliable: a 640×480 frame is ~15 UDP fragments, and best effort loses most frames
            // to one lost fragment on a busy machine (best-effort readers still match).
            color: node.publisher(relative(topics::COLOR), QosPreset::Commands)?,
            depth: node.publisher(relative(topics::DEPTH), QosPreset::Commands)?,
            color_info: node.publisher(relative(topics::COLOR_INFO), QosPreset::SensorData)?,
            depth_info: node.publisher(relative(topics::DEPTH_INFO), QosPreset::SensorData)?,
            errors: 0,
        })
    }

    fn failed(&mut self, e: &NodeError) {
        self.errors += 1;
        if self.errors == 1 || self.errors.is_power_of_two() {
            tracing::warn!(error = %e, failures = self.errors, "publish failed");
        }
    }
}

impl Sink for Pubs {
    fn emit(&mut self, topic: &str, _t_ns: i64, msg: Msg<'_>) {
        let r = match (topic, msg) {
            (topics::SCAN, Msg::Scan(m)) => self.scan.publish(m.clone()),
            (topics::ODOM, Msg::Odom(m)) => self.odom.publish(m.clone()),
            (topics::TF, Msg::Tf(m)) => self.tf.publish(m.clone()),
            (topics::TF_STATIC, Msg::Tf(m)) => self.tf_static.publish(m.clone()),
            (topics::COLOR, Msg::Image(m)) => self.color.publish(m.clone()),
            (topics::DEPTH, Msg::Image(m)) => self.depth.publish(m.clone()),
            (topics::COLOR_INFO, Msg::CameraInfo(m)) => self.color_info.publish(m.clone()),
            (topics::DEPTH_INFO, Msg::CameraInfo(m)) => self.depth_info.publish(m.clone()),
            (t, _) => {
                tracing::debug!(topic = t, "not published live");
                Ok(())
            }
        };
        if let Err(e) = r {
            self.failed(&e);
        }
    }
}

/// The wall clock of the transport (cores never read it).
#[allow(clippy::disallowed_methods)]
fn wall_start() -> std::time::Instant {
    std::time::Instant::now()
}

/// Run `world` live over DDS until SIGINT/SIGTERM or the end of `cfg.duration_s`; returns the
/// summary ([`LiveSim::summary`]). `args` are the ROS 2 arguments (`-r`, `-p`, `--params-file`,
/// `--log-level`); `ROS_DOMAIN_ID` is read. `use_sim_time:=true` is refused: the simulator is
/// the clock.
pub fn run(world: &World, cfg: LiveConfig, args: RosArgs) -> Result<serde_json::Value, LiveError> {
    let mut sim = LiveSim::new(world, cfg)?;
    let shutdown = Shutdown::install().map_err(LiveError::Signals)?;
    let mut node = RosNode::new(NODE_NAME, "/", Vec::new(), args)?;
    if node.params().bool("use_sim_time") == Some(true) {
        return Err(LiveError::Config(
            "use_sim_time:=true: the simulator publishes /clock and runs on its own time".into(),
        ));
    }
    let mut pubs = Pubs::new(&mut node)?;
    let clock = node.publisher::<Clock>(live_topics::CLOCK, QosPreset::Commands)?;
    let truth = node.publisher::<PoseStamped>(live_topics::GROUND_TRUTH, QosPreset::Commands)?;
    let status = node.publisher::<StringMsg>(live_topics::STATUS, QosPreset::Commands)?;
    let cmd = node.subscription::<Twist>(relative(topics::CMD_VEL), QosPreset::Commands)?;
    node.start()?;
    let c = sim.config().clone();
    tracing::info!(
        node = %node.fully_qualified_name(),
        world = %sim.core.world.name,
        seed = c.seed,
        x = c.start[0],
        y = c.start[1],
        yaw = c.start[2],
        rate = c.rate,
        camera_hz = c.camera_hz,
        cmd_vel = %cmd.topic(),
        "simulating"
    );
    let publish_status = |sim: &LiveSim, pubs: &mut Pubs| {
        let data = sim.status().to_string();
        if let Err(e) = status.publish(StringMsg { data }) {
            pubs.failed(&e);
        }
    };
    sim.start(&mut pubs);
    if let Err(e) = clock.publish(sim.clock()) {
        pubs.failed(&e);
    }
    let wall0 = wall_start();
    let mut pacer = Pacer::new(c.rate);
    let mut bad_seen = cmd.malformed();
    loop {
        if shutdown.requested() {
            tracing::info!("shutdown requested");
            break;
        }
        while let Some(m) = cmd.try_take() {
            sim.command(&m);
        }
        let bad = cmd.malformed();
        if bad > bad_seen {
            // undecodable samples: dropped (and warned) by the subscription; fail safe as for NaN
            bad_seen = bad;
            sim.cmd_rejected += 1;
            sim.core.base.set_command(0.0, 0.0);
        }
        let ev = sim.step(&mut pubs);
        if let Err(e) = clock.publish(sim.clock()) {
            pubs.failed(&e);
        }
        if ev.sensors.odom
            && let Err(e) = truth.publish(sim.ground_truth())
        {
            pubs.failed(&e);
        }
        sim.wall_s = wall0.elapsed().as_secs_f64();
        if ev.status {
            publish_status(&sim, &mut pubs);
        }
        if sim.done() {
            tracing::info!(sim_time_s = sim.sim_time_s(), "duration reached");
            break;
        }
        let wait = pacer.wait(sim.wall_s, sim.core.t_ns + sim.core.cfg.dt_ns);
        if !wait.is_zero() {
            std::thread::sleep(wait);
        }
    }
    sim.wall_s = wall0.elapsed().as_secs_f64();
    publish_status(&sim, &mut pubs);
    if pacer.slips > 0 {
        tracing::warn!(
            slips = pacer.slips,
            real_time_factor = sim.sim_time_s() / sim.wall_s.max(1e-9),
            wanted = c.rate,
            "the simulation fell behind the wall clock"
        );
    }
    // let the last reliable messages reach their subscribers before the participant goes away
    std::thread::sleep(Duration::from_millis(200));
    Ok(sim.summary())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{NullSink, twist};

    fn corridor() -> LiveConfig {
        LiveConfig {
            // corridor, facing the east wall (face at x = 19.95)
            start: [17.5, 6.0, 0.0],
            camera_hz: 0.0,
            ..Default::default()
        }
    }

    fn run_for(sim: &mut LiveSim, secs: f64) {
        let n = (secs / 0.01).round() as usize;
        for _ in 0..n {
            sim.step(&mut NullSink);
        }
    }

    #[test]
    fn start_pose_is_checked() {
        let w = World::office();
        let mut c = corridor();
        c.start = [19.8, 6.0, 0.0];
        assert!(matches!(
            LiveSim::new(&w, c.clone()),
            Err(LiveError::Start { .. })
        ));
        c.start = [50.0, 6.0, 0.0];
        assert!(LiveSim::new(&w, c.clone()).is_err());
        c.start = [f64::NAN, 6.0, 0.0];
        assert!(LiveSim::new(&w, c).is_err());
        let mut c = corridor();
        c.rate = 0.0;
        assert!(matches!(LiveSim::new(&w, c), Err(LiveError::Config(_))));
    }

    #[test]
    fn no_command_timeout_by_default_like_the_leo() {
        let w = World::office();
        let mut sim = LiveSim::new(&w, corridor()).expect("sim");
        sim.command(&twist(0.2, 0.0));
        run_for(&mut sim, 3.0);
        // still moving 3 s after the only command: 0.2 m/s reached after 1 s
        assert!((sim.core.base.state.v - 0.2).abs() < 1e-9);
        assert_eq!(sim.cmd_timeouts, 0);
    }

    #[test]
    fn command_timeout_zeroes_when_asked_for() {
        let w = World::office();
        let mut c = corridor();
        c.cmd_vel_timeout_s = Some(0.5);
        let mut sim = LiveSim::new(&w, c).expect("sim");
        sim.command(&twist(0.2, 0.0));
        let mut fired = 0;
        for _ in 0..300 {
            fired += u32::from(sim.step(&mut NullSink).timed_out);
        }
        assert_eq!(fired, 1);
        assert_eq!(sim.cmd_timeouts, 1);
        assert_eq!(sim.core.base.command, (0.0, 0.0));
        assert!(
            sim.core.base.state.v.abs() < 1e-9,
            "{}",
            sim.core.base.state.v
        );
    }

    #[test]
    fn nan_command_is_dropped_counted_and_zeroes() {
        let w = World::office();
        let mut sim = LiveSim::new(&w, corridor()).expect("sim");
        sim.command(&twist(0.2, 0.1));
        run_for(&mut sim, 1.0);
        assert!(sim.core.base.state.v > 0.1);
        assert_eq!(sim.command(&twist(f64::NAN, 0.0)), CommandOutcome::Rejected);
        let mut t = twist(0.1, 0.0);
        t.linear.y = f64::INFINITY;
        assert_eq!(sim.command(&t), CommandOutcome::Rejected);
        assert_eq!(sim.cmd_rejected, 2);
        assert_eq!(sim.cmd_applied, 1);
        run_for(&mut sim, 2.0);
        assert_eq!(sim.core.base.state.v, 0.0);
        assert_eq!(sim.core.base.state.w, 0.0);
        assert_eq!(sim.status()["cmd_vel_rejected"], 2);
    }

    #[test]
    fn driving_into_the_wall_is_one_collision_in_the_summary() {
        let w = World::office();
        let mut c = corridor();
        c.duration_s = Some(20.0);
        let mut sim = LiveSim::new(&w, c).expect("sim");
        sim.command(&twist(0.25, 0.0));
        let mut starts = 0;
        while !sim.done() {
            starts += u32::from(sim.step(&mut NullSink).collision);
        }
        assert_eq!(starts, 1);
        let s = sim.summary();
        assert_eq!(s["collisions"], 1);
        assert!((s["sim_time_s"].as_f64().expect("t") - 20.0).abs() < 1e-6);
        let x = s["pose"][0].as_f64().expect("x");
        // stopped against the wall face at 19.95, never through it
        assert!(
            x + HALF_LENGTH <= 19.95 + 1e-3 && x + HALF_LENGTH > 19.94,
            "{x}"
        );
        let d = s["distance_m"].as_f64().expect("d");
        assert!((d - (x - 17.5)).abs() < 1e-6, "{d} vs {}", x - 17.5);
    }

    #[test]
    fn clock_and_ground_truth_follow_sim_time() {
        let w = World::office();
        let mut sim = LiveSim::new(&w, corridor()).expect("sim");
        let mut statuses = 0;
        for _ in 0..250 {
            statuses += u32::from(sim.step(&mut NullSink).status);
        }
        // 2.5 s: status at 0.01 (first step), 1.0, 2.0
        assert_eq!(statuses, 3);
        let c = sim.clock().clock;
        let t = i64::from(c.sec) * 1_000_000_000 + i64::from(c.nanosec);
        assert_eq!(t, crate::sensors::EPOCH_NS + 2_500_000_000);
        let g = sim.ground_truth();
        assert_eq!(g.header.frame_id, "map");
        assert_eq!(g.header.stamp, c);
        assert!((g.pose.position.x - 17.5).abs() < 1e-12);
    }

    #[test]
    fn pacer_waits_catches_up_then_slips() {
        let mut p = Pacer::new(2.0);
        // sim 1 s at rate 2 is due at wall 0.5 s
        let w = p.wait(0.1, 1_000_000_000);
        assert!((w.as_secs_f64() - 0.4).abs() < 1e-9);
        // 0.1 s late: caught up (no wait, schedule kept)
        assert_eq!(p.wait(0.6, 1_000_000_000), Duration::ZERO);
        assert_eq!(p.slips, 0);
        // 1 s late: the schedule restarts from now
        assert_eq!(p.wait(1.5, 1_000_000_000), Duration::ZERO);
        assert_eq!(p.slips, 1);
        let w = p.wait(1.5, 1_200_000_000);
        assert!((w.as_secs_f64() - 0.1).abs() < 1e-9);
    }
}
