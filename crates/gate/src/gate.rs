//! The collision gate core: `(now, input) -> outputs`, clock-injected and I/O-free.
//!
//! Entry points: [`CollisionGate::new`], [`CollisionGate::handle`], [`GateInput`], [`GateOutputs`],
//! [`GateState`], [`brake_decision`].
//!
//! # Decision for one command
//! 1. Sanitise: NaN/inf or beyond `absurd_*_limit` → fault, zero. Clamp to `min_velocity`/`max_velocity`.
//! 2. Reverse into an unseen rear (the scan does not cover the bearing π) → linear part refused unless
//!    `allow_reverse_in_blind_sector`.
//! 3. Nav2-style zones (`stop`, `slowdown`, `limit`, `approach`): each gives a uniform scale; the smallest
//!    wins (uniform scales keep the arc's curvature).
//! 4. Acceleration limit against the previous output (`max_accel`, per axis, increases only).
//! 5. Braking check ([`brake_decision`]) on the result against the padded footprint and the occupied
//!    cells: exact arc time to collision `t_c`; stop if the robot cannot brake (reaction time plus
//!    constant-curvature braking at `max_decel`) before contact; scale smoothly within the
//!    `time_before_collision` band; otherwise pass.
//!
//! # Fail-safe
//! Missing or stale scan, invalid scan, scan frame or geometry change, stale or invalid command, dead
//! or silent navigator, shutdown: zero velocity, republished on every `Tick`, with the reason in
//! [`GateState`]. Teleop keeps working (gated) when only the navigator has failed.

use crate::geom::{Polygon, Pose2, Shape, Vec2};
use crate::grid::{GridConfig, LocalGrid, ScanStats};
use crate::params::{GateParams, ParamError, Zone, ZoneAction};
use crate::scan::{Scan, ScanGeometry};
use crate::time::Time;

/// A planar velocity command for a differential drive: `linear` m/s along x, `angular` rad/s about z.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Velocity {
    /// m/s, forward positive.
    pub linear: f64,
    /// rad/s, counter-clockwise positive.
    pub angular: f64,
}

impl Velocity {
    /// Zero.
    pub const ZERO: Velocity = Velocity {
        linear: 0.0,
        angular: 0.0,
    };
    /// From components.
    pub const fn new(linear: f64, angular: f64) -> Self {
        Self { linear, angular }
    }
    fn scaled(self, k: f64) -> Velocity {
        Velocity::new(self.linear * k, self.angular * k)
    }
}

/// Where a command came from, in priority order (teleop highest).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum CommandSource {
    /// `cmd_vel_in_topic` (Nav2 / a local controller over DDS).
    CmdVelIn,
    /// The navigator's velocity intent (iceoryx2).
    Navigator,
    /// `teleop_topic` (a person).
    Teleop,
}

/// One input event, built by the transport.
#[derive(Debug, Clone, PartialEq)]
pub enum GateInput {
    /// A LaserScan (converted field by field).
    Scan(Scan),
    /// Robot pose in the odometry frame (`odom` → `base_footprint`).
    Odometry(Pose2),
    /// A velocity command. Lateral components of a Twist are dropped by the transport.
    Command {
        /// Origin.
        source: CommandSource,
        /// The command.
        velocity: Velocity,
    },
    /// The navigator is alive (iceoryx2 heartbeat).
    NavigatorHeartbeat,
    /// The navigator process died (iceoryx2 dead-node report).
    NavigatorDead,
    /// Laser pose in the base frame from `/tf_static`.
    LaserTransform(Pose2),
    /// New parameters at run time (`ros2 param set`), applied at once and atomically; checked
    /// beforehand with [`CollisionGate::check_reconfigure`].
    Reconfigure(Box<GateParams>),
    /// The control timer fired.
    Tick,
    /// The node is shutting down: publish zero.
    Shutdown,
    /// The node's lifecycle state changed (managed node): zero unless active.
    Lifecycle {
        /// The state is `active`.
        active: bool,
        /// The state's label (`unconfigured`, `inactive`, `active`, `finalized`).
        label: &'static str,
    },
}

/// What the gate did to the command (Nav2 `action_type` plus `Pass`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GateAction {
    /// Passed unchanged (Nav2 DO_NOTHING).
    #[default]
    Pass,
    /// Zero velocity.
    Stop,
    /// Scaled by a slowdown zone.
    Slowdown,
    /// Scaled to a limit.
    Limit,
    /// Scaled to keep a time to collision (approach zone or braking band).
    Approach,
}

/// Why.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GateReason {
    /// Nothing restricted the command.
    #[default]
    Clear,
    /// No command received yet.
    NoCommand,
    /// The active command source went silent.
    CommandStale,
    /// The last command was NaN, inf or absurd.
    CommandInvalid,
    /// No scan received yet.
    ScanMissing,
    /// The last scan is older than `source_timeout`.
    ScanStale,
    /// The last scan was malformed.
    ScanInvalid,
    /// The scan's frame or geometry changed from the first scan's.
    ScanGeometryChanged,
    /// Scan frame is not `laser_frame_id`.
    ScanFrameUnknown,
    /// The navigator died.
    NavigatorDead,
    /// The navigator sent no heartbeat or intent for `navigator_timeout`.
    NavigatorSilent,
    /// `require_navigator` and the navigator was never seen.
    NavigatorMissing,
    /// The robot could not brake before contact at this command.
    Collision,
    /// Slowed within the braking band.
    ObstacleAhead,
    /// A zone acted (its name is in `detail`).
    Zone,
    /// Speed or acceleration limits.
    SpeedLimit,
    /// Reversing into the unseen rear sector.
    BlindSectorReverse,
    /// Shutting down.
    Shutdown,
    /// The managed node is not active (lifecycle).
    Inactive,
}

impl GateReason {
    /// snake_case name for messages and diagnostics.
    pub fn as_str(self) -> &'static str {
        match self {
            GateReason::Clear => "clear",
            GateReason::NoCommand => "no_command",
            GateReason::CommandStale => "command_stale",
            GateReason::CommandInvalid => "command_invalid",
            GateReason::ScanMissing => "scan_missing",
            GateReason::ScanStale => "scan_stale",
            GateReason::ScanInvalid => "scan_invalid",
            GateReason::ScanGeometryChanged => "scan_geometry_changed",
            GateReason::ScanFrameUnknown => "scan_frame_unknown",
            GateReason::NavigatorDead => "navigator_dead",
            GateReason::NavigatorSilent => "navigator_silent",
            GateReason::NavigatorMissing => "navigator_missing",
            GateReason::Collision => "collision",
            GateReason::ObstacleAhead => "obstacle_ahead",
            GateReason::Zone => "zone",
            GateReason::SpeedLimit => "speed_limit",
            GateReason::BlindSectorReverse => "blind_sector_reverse",
            GateReason::Shutdown => "shutdown",
            GateReason::Inactive => "inactive",
        }
    }

    /// True for the fail-safe reasons (faults), false for obstacle-driven decisions.
    pub fn is_fault(self) -> bool {
        !matches!(
            self,
            GateReason::Clear
                | GateReason::Collision
                | GateReason::ObstacleAhead
                | GateReason::Zone
                | GateReason::SpeedLimit
                | GateReason::BlindSectorReverse
        )
    }
}

impl GateAction {
    /// snake_case name.
    pub fn as_str(self) -> &'static str {
        match self {
            GateAction::Pass => "pass",
            GateAction::Stop => "stop",
            GateAction::Slowdown => "slowdown",
            GateAction::Limit => "limit",
            GateAction::Approach => "approach",
        }
    }
}

/// The gate's account of one output (`/collision_gate/state`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GateState {
    /// When it was decided (`now`).
    pub stamp: Time,
    /// What was done.
    pub action: GateAction,
    /// Why.
    pub reason: GateReason,
    /// Details: the zone name, the error message, the stale age.
    pub detail: String,
    /// Active command source, if any.
    pub source: Option<CommandSource>,
    /// The command before gating (zero when none).
    pub commanded: Velocity,
    /// The command sent.
    pub output: Velocity,
    /// s, time to collision of the footprint at the checked velocity (∞ if none within the horizon).
    pub time_to_collision: f64,
    /// Nearest occupied cell centre in the base frame (m), if any.
    pub nearest_obstacle: Option<Vec2>,
    /// m, its distance from the padded footprint (0 inside, ∞ if none).
    pub nearest_distance: f64,
}

/// What `handle` returns.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GateOutputs {
    /// The velocity to publish on `/cmd_vel`.
    pub cmd_vel: Option<Velocity>,
    /// The state to publish on `/collision_gate/state`.
    pub state: Option<GateState>,
    /// True when the grid should be published now (every `grid_publish_period`, on ticks).
    pub grid_due: bool,
}

/// Result of the braking check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BrakeDecision {
    /// Uniform scale applied to the command, in [0, 1].
    pub scale: f64,
    /// s, time to collision at the unscaled velocity (∞ if none within the horizon).
    pub time_to_collision: f64,
}

/// Braking model of [`brake_decision`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BrakeModel {
    /// m/s², > 0.
    pub linear_decel: f64,
    /// rad/s², > 0.
    pub angular_decel: f64,
    /// s, ≥ 0.
    pub reaction_time: f64,
    /// s, ≥ 0, the smooth slowdown band.
    pub band: f64,
}

impl BrakeModel {
    /// s, time to brake from `vel` to rest with both axes ramping down together (curvature kept).
    pub fn stop_time(&self, vel: Velocity) -> f64 {
        (vel.linear.abs() / self.linear_decel).max(vel.angular.abs() / self.angular_decel)
    }
}

/// The braking check: with `t_c` the exact time to collision at constant `vel`, the robot at scale `k`
/// (0 < k ≤ 1) covers the arc up to contact in `t_c / k`, and needs `reaction_time + k · T_s / 2` of
/// constant-speed-equivalent time to stop (`T_s` = [`BrakeModel::stop_time`] at k = 1: braking at
/// constant curvature covers the distance of `T_s/2` at full speed). The spare time is
/// `m = t_c - (reaction_time + T_s/2)`. `m ≤ 0` → stop; `m ≥ band` → pass; otherwise
/// `k = min(1, k_safe · m / band)` where `k_safe` is the largest scale that can still brake, so the
/// output can always brake and falls continuously to zero at `m = 0`.
pub fn brake_decision(
    footprint: &Shape,
    model: &BrakeModel,
    vel: Velocity,
    points: &[Vec2],
) -> BrakeDecision {
    let ts = model.stop_time(vel);
    if ts == 0.0 {
        return BrakeDecision {
            scale: 1.0,
            time_to_collision: f64::INFINITY,
        };
    }
    let need = model.reaction_time + ts / 2.0;
    let horizon = need + model.band + 1e-6;
    let q = footprint.arc_query(vel.linear, vel.angular, horizon);
    let mut tc = f64::INFINITY;
    for p in points {
        if let Some(t) = footprint.time_to_collision_arc(&q, *p) {
            tc = tc.min(t);
            if tc == 0.0 {
                break;
            }
        }
    }
    let spare = tc - need;
    let scale = if spare >= model.band {
        1.0
    } else if spare <= 0.0 {
        0.0
    } else {
        let tr = model.reaction_time;
        let k_safe = (-tr + (tr * tr + 2.0 * ts * tc).sqrt()) / ts;
        (k_safe * spare / model.band).min(1.0)
    };
    BrakeDecision {
        scale,
        time_to_collision: tc,
    }
}

#[derive(Debug, Clone, PartialEq)]
struct CommandSlot {
    at: Time,
    /// Err holds why the command was rejected.
    velocity: Result<Velocity, String>,
}

/// Parameters fixed at start-up (read-only at run time), with the reason a change is refused.
pub const FIXED_AT_START: &[(&str, &str)] = &[
    (
        "base_frame_id",
        "frames name the transforms looked up at start-up",
    ),
    (
        "odom_frame_id",
        "frames name the transforms looked up at start-up",
    ),
    (
        "laser_frame_id",
        "frames name the transforms looked up at start-up",
    ),
    ("scan_topic", "the subscriptions are made at start-up"),
    ("odom_topic", "the subscriptions are made at start-up"),
    ("cmd_vel_in_topic", "the subscriptions are made at start-up"),
    ("teleop_topic", "the subscriptions are made at start-up"),
    ("cmd_vel_out_topic", "the publishers are made at start-up"),
    ("state_topic", "the publishers are made at start-up"),
    ("grid_topic", "the publishers are made at start-up"),
    ("diagnostics_topic", "the publishers are made at start-up"),
    (
        "enable_stamped_cmd_vel",
        "the message types of the topics are fixed at start-up",
    ),
    (
        "enable_stamped_teleop",
        "the message types of the topics are fixed at start-up",
    ),
    ("control_period", "the control timer is made at start-up"),
    (
        "use_tf_static",
        "the /tf_static subscription is made at start-up",
    ),
    (
        "grid_resolution",
        "changing the grid would forget every obstacle seen",
    ),
    (
        "grid_size",
        "changing the grid would forget every obstacle seen",
    ),
    ("grid_decay_time", "the grid is configured at start-up"),
    (
        "block_below_range_min",
        "the grid is configured at start-up",
    ),
    (
        "polygons",
        "the zone list is fixed at start-up (a zone's own values may change)",
    ),
];

/// The collision gate. Plain data (`Clone + Debug + PartialEq`) so tests can snapshot it.
#[derive(Debug, Clone, PartialEq)]
pub struct CollisionGate {
    params: GateParams,
    footprint: Shape,
    zones: Vec<Zone>,
    brake: BrakeModel,
    grid: LocalGrid,
    laser_in_base: Pose2,
    robot_in_odom: Pose2,
    have_odom: bool,
    reference: Option<ScanGeometry>,
    last_scan: Option<Time>,
    scan_fault: Option<(GateReason, String)>,
    rear_covered: bool,
    last_stats: ScanStats,
    commands: [Option<CommandSlot>; 3],
    navigator_seen: Option<Time>,
    navigator_dead: bool,
    last_output: Velocity,
    last_output_at: Option<Time>,
    last_grid_at: Option<Time>,
    shutdown: bool,
    /// The lifecycle state's label when not active (`None`: active, as unmanaged).
    inactive: Option<&'static str>,
    points_odom: Vec<Vec2>,
    points_base: Vec<Vec2>,
    points_dirty: bool,
    /// [`Self::nearest`] of `points_base`, refreshed with them.
    nearest_cache: (Option<Vec2>, f64),
    /// Axis-aligned bounds (x_min, x_max, y_min, y_max) of the footprint, for a cheap lower bound.
    footprint_box: [f64; 4],
}

fn slot(source: CommandSource) -> usize {
    match source {
        CommandSource::CmdVelIn => 0,
        CommandSource::Navigator => 1,
        CommandSource::Teleop => 2,
    }
}

impl CollisionGate {
    /// Validates `params` and builds the gate.
    pub fn new(params: GateParams) -> Result<Self, ParamError> {
        params.validate()?;
        let footprint = Shape::Polygon(params.padded_footprint()?);
        let footprint_box = shape_box(&footprint);
        let zones = params.compiled_zones()?;
        let grid = LocalGrid::new(GridConfig {
            resolution: params.grid_resolution,
            size: params.grid_size,
            decay_time: params.grid_decay_time,
            block_below_range_min: params.block_below_range_min,
        });
        let brake = BrakeModel {
            linear_decel: -params.max_decel[0],
            angular_decel: -params.max_decel[2],
            reaction_time: params.reaction_time,
            band: params.time_before_collision,
        };
        let laser_in_base = Pose2::new(
            params.laser_translation[0],
            params.laser_translation[1],
            params.laser_yaw,
        );
        Ok(Self {
            params,
            footprint,
            zones,
            brake,
            grid,
            laser_in_base,
            robot_in_odom: Pose2::IDENTITY,
            have_odom: false,
            reference: None,
            last_scan: None,
            scan_fault: None,
            rear_covered: false,
            last_stats: ScanStats::default(),
            commands: [None, None, None],
            navigator_seen: None,
            navigator_dead: false,
            last_output: Velocity::ZERO,
            last_output_at: None,
            last_grid_at: None,
            shutdown: false,
            inactive: None,
            points_odom: Vec::new(),
            points_base: Vec::new(),
            points_dirty: true,
            nearest_cache: (None, f64::INFINITY),
            footprint_box,
        })
    }

    /// Whether `new` may replace `old` at run time: valid, and equal in every parameter of
    /// [`FIXED_AT_START`] (`Err`: the first one that differs, with why it cannot change).
    pub fn check_reconfigure(old: &GateParams, new: &GateParams) -> Result<(), ParamError> {
        new.validate()?;
        let differs = |k: &str| -> bool {
            match k {
                "base_frame_id" => old.base_frame_id != new.base_frame_id,
                "odom_frame_id" => old.odom_frame_id != new.odom_frame_id,
                "laser_frame_id" => old.laser_frame_id != new.laser_frame_id,
                "scan_topic" => old.scan_topic != new.scan_topic,
                "odom_topic" => old.odom_topic != new.odom_topic,
                "cmd_vel_in_topic" => old.cmd_vel_in_topic != new.cmd_vel_in_topic,
                "teleop_topic" => old.teleop_topic != new.teleop_topic,
                "cmd_vel_out_topic" => old.cmd_vel_out_topic != new.cmd_vel_out_topic,
                "state_topic" => old.state_topic != new.state_topic,
                "grid_topic" => old.grid_topic != new.grid_topic,
                "diagnostics_topic" => old.diagnostics_topic != new.diagnostics_topic,
                "enable_stamped_cmd_vel" => {
                    old.enable_stamped_cmd_vel != new.enable_stamped_cmd_vel
                }
                "enable_stamped_teleop" => old.enable_stamped_teleop != new.enable_stamped_teleop,
                "control_period" => old.control_period != new.control_period,
                "use_tf_static" => old.use_tf_static != new.use_tf_static,
                "grid_resolution" => old.grid_resolution != new.grid_resolution,
                "grid_size" => old.grid_size != new.grid_size,
                "grid_decay_time" => old.grid_decay_time != new.grid_decay_time,
                "block_below_range_min" => old.block_below_range_min != new.block_below_range_min,
                "polygons" => old.polygons != new.polygons,
                _ => false,
            }
        };
        for (k, why) in FIXED_AT_START {
            if differs(k) {
                return Err(ParamError {
                    key: (*k).into(),
                    value: "a new value".into(),
                    reason: format!("cannot change at run time: {why}"),
                });
            }
        }
        Ok(())
    }

    /// Apply new parameters at run time: the footprint, zones, braking model, limits and
    /// timeouts change at once; the grid, the inputs seen and their times are kept. `Err` (and
    /// nothing changed) when [`CollisionGate::check_reconfigure`] refuses them.
    pub fn reconfigure(&mut self, new: GateParams) -> Result<(), ParamError> {
        Self::check_reconfigure(&self.params, &new)?;
        let footprint = Shape::Polygon(new.padded_footprint()?);
        let zones = new.compiled_zones()?;
        if new.laser_translation != self.params.laser_translation
            || new.laser_yaw != self.params.laser_yaw
        {
            // a new mount moves every point seen so far
            self.laser_in_base = Pose2::new(
                new.laser_translation[0],
                new.laser_translation[1],
                new.laser_yaw,
            );
            self.grid.clear();
        }
        self.footprint_box = shape_box(&footprint);
        self.footprint = footprint;
        self.zones = zones;
        self.brake = BrakeModel {
            linear_decel: -new.max_decel[0],
            angular_decel: -new.max_decel[2],
            reaction_time: new.reaction_time,
            band: new.time_before_collision,
        };
        self.params = new;
        self.points_dirty = true;
        tracing::info!("parameters applied");
        Ok(())
    }

    /// The parameters in force.
    pub fn params(&self) -> &GateParams {
        &self.params
    }

    /// The local grid (for `/collision_gate/grid`).
    pub fn grid(&self) -> &LocalGrid {
        &self.grid
    }

    /// The padded footprint used by the braking check.
    pub fn footprint(&self) -> &Shape {
        &self.footprint
    }

    /// The braking model.
    pub fn brake_model(&self) -> &BrakeModel {
        &self.brake
    }

    /// What the last valid scan contributed.
    pub fn last_scan_stats(&self) -> ScanStats {
        self.last_stats
    }

    /// Occupied cell centres in the base frame at `now` (what the braking check sees).
    pub fn obstacles(&mut self, now: Time) -> &[Vec2] {
        self.refresh_points(now);
        &self.points_base
    }

    /// The padded footprint polygon.
    pub fn footprint_polygon(&self) -> Option<&Polygon> {
        match &self.footprint {
            Shape::Polygon(p) => Some(p),
            Shape::Circle(_) => None,
        }
    }

    /// Age in s of each input's newest data at `now` (∞ when never received), in the order
    /// `scan`, `cmd_vel_in`, `navigator`, `teleop` (for `GateState.source_names/ages`).
    pub fn source_ages(&self, now: Time) -> [(&'static str, f64); 4] {
        let age = |t: Option<Time>| t.map_or(f64::INFINITY, |t| now.secs_since(t));
        let cmd = |s: CommandSource| age(self.commands[slot(s)].as_ref().map(|c| c.at));
        [
            ("scan", age(self.last_scan)),
            ("cmd_vel_in", cmd(CommandSource::CmdVelIn)),
            ("navigator", age(self.navigator_seen)),
            ("teleop", cmd(CommandSource::Teleop)),
        ]
    }

    /// Handles one input at `now` and returns what to publish.
    pub fn handle(&mut self, now: Time, input: GateInput) -> GateOutputs {
        let mut grid_due = false;
        match input {
            GateInput::Scan(scan) => self.on_scan(now, &scan),
            GateInput::Odometry(pose) => {
                if pose.is_finite() {
                    self.robot_in_odom = pose;
                    self.have_odom = true;
                    self.points_dirty = true;
                } else {
                    tracing::warn!("non-finite odometry pose ignored");
                }
                return GateOutputs::default();
            }
            GateInput::Command { source, velocity } => {
                let checked = self.check_command(velocity);
                if let Err(why) = &checked {
                    tracing::warn!(?source, why = %why, "invalid command, gating to zero");
                }
                self.commands[slot(source)] = Some(CommandSlot {
                    at: now,
                    velocity: checked,
                });
                if source == CommandSource::Navigator {
                    self.navigator_seen = Some(now);
                    self.navigator_dead = false;
                }
            }
            GateInput::Reconfigure(p) => {
                if let Err(e) = self.reconfigure(*p) {
                    tracing::error!(error = %e, "parameters refused; the old ones stay");
                }
                return GateOutputs::default();
            }
            GateInput::NavigatorHeartbeat => {
                self.navigator_seen = Some(now);
                self.navigator_dead = false;
                return GateOutputs::default();
            }
            GateInput::NavigatorDead => {
                tracing::warn!("navigator reported dead");
                self.navigator_dead = true;
            }
            GateInput::LaserTransform(pose) => {
                if !pose.is_finite() {
                    tracing::warn!("non-finite laser transform ignored");
                } else if self.params.use_tf_static && pose != self.laser_in_base {
                    tracing::info!(
                        x = pose.x,
                        y = pose.y,
                        yaw = pose.yaw,
                        "laser pose from /tf_static"
                    );
                    self.laser_in_base = pose;
                    self.grid.clear();
                    self.points_dirty = true;
                }
                return GateOutputs::default();
            }
            GateInput::Tick => {
                let period = self.params.grid_publish_period;
                if period > 0.0
                    && self
                        .last_grid_at
                        .is_none_or(|t| now.secs_since(t) >= period - 1e-9)
                {
                    self.last_grid_at = Some(now);
                    grid_due = true;
                }
            }
            GateInput::Shutdown => self.shutdown = true,
            GateInput::Lifecycle { active, label } => {
                self.inactive = (!active).then_some(label);
            }
        }
        let state = self.decide(now);
        self.last_output = state.output;
        self.last_output_at = Some(now);
        GateOutputs {
            cmd_vel: Some(state.output),
            state: Some(state),
            grid_due,
        }
    }

    fn check_command(&self, v: Velocity) -> Result<Velocity, String> {
        if !v.linear.is_finite() || !v.angular.is_finite() {
            return Err(format!(
                "non-finite command (linear {}, angular {})",
                v.linear, v.angular
            ));
        }
        if v.linear.abs() > self.params.absurd_linear_limit {
            return Err(format!(
                "linear {} m/s beyond absurd_linear_limit {}",
                v.linear, self.params.absurd_linear_limit
            ));
        }
        if v.angular.abs() > self.params.absurd_angular_limit {
            return Err(format!(
                "angular {} rad/s beyond absurd_angular_limit {}",
                v.angular, self.params.absurd_angular_limit
            ));
        }
        Ok(v)
    }

    fn on_scan(&mut self, now: Time, scan: &Scan) {
        if let Err(e) = scan.validate() {
            tracing::warn!(error = %e, "invalid scan, gating to stop");
            self.scan_fault = Some((GateReason::ScanInvalid, e.to_string()));
            return;
        }
        if scan.frame_id != self.params.laser_frame_id {
            self.scan_fault = Some((
                GateReason::ScanFrameUnknown,
                format!(
                    "scan frame `{}` is not laser_frame_id `{}`",
                    scan.frame_id, self.params.laser_frame_id
                ),
            ));
            return;
        }
        let geometry = scan.geometry();
        match &self.reference {
            None => self.reference = Some(geometry),
            Some(r) if *r != geometry => {
                tracing::warn!("scan geometry changed, gating to stop");
                self.scan_fault = Some((
                    GateReason::ScanGeometryChanged,
                    format!(
                        "scan changed from {} beams [{}, {}] step {} to {} beams [{}, {}] step {}",
                        r.beams,
                        r.angle_min,
                        r.angle_max,
                        r.angle_increment,
                        geometry.beams,
                        geometry.angle_min,
                        geometry.angle_max,
                        geometry.angle_increment
                    ),
                ));
                return;
            }
            Some(_) => {}
        }
        self.scan_fault = None;
        self.last_scan = Some(now);
        let robot = if self.have_odom {
            self.robot_in_odom
        } else {
            Pose2::IDENTITY
        };
        if !self.have_odom {
            // Without odometry old cells cannot be placed relative to the robot: keep one scan only.
            self.grid.clear();
        }
        let laser_in_odom = robot.compose(&self.laser_in_base);
        self.last_stats = self
            .grid
            .update(scan, &laser_in_odom, Vec2::new(robot.x, robot.y), now);
        self.rear_covered = covers_bearing(scan, self.laser_in_base.yaw, std::f64::consts::PI);
        self.points_dirty = true;
    }

    fn refresh_points(&mut self, now: Time) {
        if !self.points_dirty && self.params.grid_decay_time <= 0.0 {
            return;
        }
        self.points_odom.clear();
        self.grid.occupied_points(now, &mut self.points_odom);
        let robot = if self.have_odom {
            self.robot_in_odom
        } else {
            Pose2::IDENTITY
        };
        let inv = robot.inverse();
        // `inv.transform_point` with the rotation computed once.
        let (s, c) = inv.yaw.sin_cos();
        self.points_base.clear();
        self.points_base.extend(
            self.points_odom
                .iter()
                .map(|p| Vec2::new(inv.x + c * p.x - s * p.y, inv.y + s * p.x + c * p.y)),
        );
        self.points_dirty = false;
        self.nearest_cache = self.nearest();
    }

    fn fault(&self, now: Time) -> Option<(GateReason, String)> {
        if self.shutdown {
            return Some((GateReason::Shutdown, "node shutting down".into()));
        }
        if let Some(label) = self.inactive {
            return Some((
                GateReason::Inactive,
                format!("lifecycle state `{label}`: commands zero until activated"),
            ));
        }
        if let Some(f) = &self.scan_fault {
            return Some(f.clone());
        }
        match self.last_scan {
            None => Some((
                GateReason::ScanMissing,
                format!("no scan on `{}` yet", self.params.scan_topic),
            )),
            Some(t) if now.secs_since(t) > self.params.source_timeout => Some((
                GateReason::ScanStale,
                format!(
                    "last scan {:.3} s ago > source_timeout {}",
                    now.secs_since(t),
                    self.params.source_timeout
                ),
            )),
            Some(_) => None,
        }
    }

    fn navigator_fault(&self, now: Time) -> Option<(GateReason, String)> {
        match self.navigator_seen {
            _ if self.navigator_dead => {
                Some((GateReason::NavigatorDead, "navigator process died".into()))
            }
            Some(t) if now.secs_since(t) > self.params.navigator_timeout => Some((
                GateReason::NavigatorSilent,
                format!(
                    "navigator silent {:.3} s > navigator_timeout {}",
                    now.secs_since(t),
                    self.params.navigator_timeout
                ),
            )),
            None if self.params.require_navigator => Some((
                GateReason::NavigatorMissing,
                "navigator not seen yet".into(),
            )),
            _ => None,
        }
    }

    /// The command to gate: Ok((source, velocity)) or the reason for zero.
    fn active_command(
        &self,
        now: Time,
    ) -> Result<(CommandSource, Velocity), (GateReason, String, Option<CommandSource>)> {
        let fresh = |s: CommandSource, timeout: f64| {
            self.commands[slot(s)]
                .as_ref()
                .filter(|c| now.secs_since(c.at) <= timeout)
        };
        let take = |s: CommandSource, c: &CommandSlot| match &c.velocity {
            Ok(v) => Ok((s, *v)),
            Err(why) => Err((GateReason::CommandInvalid, why.clone(), Some(s))),
        };
        if let Some(c) = fresh(CommandSource::Teleop, self.params.teleop_timeout) {
            return take(CommandSource::Teleop, c);
        }
        let nav = fresh(CommandSource::Navigator, self.params.cmd_vel_timeout);
        let cin = fresh(CommandSource::CmdVelIn, self.params.cmd_vel_timeout);
        if (nav.is_some() || cin.is_some())
            && let Some((r, d)) = self.navigator_fault(now)
        {
            return Err((
                r,
                d,
                nav.map(|_| CommandSource::Navigator)
                    .or(Some(CommandSource::CmdVelIn)),
            ));
        }
        if let Some(c) = nav {
            return take(CommandSource::Navigator, c);
        }
        if let Some(c) = cin {
            return take(CommandSource::CmdVelIn, c);
        }
        if self.commands.iter().any(Option::is_some) {
            Err((
                GateReason::CommandStale,
                "every command source is older than its timeout".into(),
                None,
            ))
        } else {
            Err((
                GateReason::NoCommand,
                "no command received yet".into(),
                None,
            ))
        }
    }

    fn decide(&mut self, now: Time) -> GateState {
        self.refresh_points(now);
        let (nearest_obstacle, nearest_distance) = self.nearest_cache;
        let mut state = GateState {
            stamp: now,
            action: GateAction::Stop,
            reason: GateReason::Clear,
            detail: String::new(),
            source: None,
            commanded: Velocity::ZERO,
            output: Velocity::ZERO,
            time_to_collision: f64::INFINITY,
            nearest_obstacle,
            nearest_distance,
        };
        let command = self.active_command(now);
        if let Ok((s, v)) = &command {
            state.source = Some(*s);
            state.commanded = *v;
        }
        if let Some((reason, detail)) = self.fault(now) {
            state.reason = reason;
            state.detail = detail;
            return state;
        }
        let (source, cmd) = match command {
            Ok(c) => c,
            Err((reason, detail, source)) => {
                state.reason = reason;
                state.detail = detail;
                state.source = source;
                return state;
            }
        };
        let _ = source;
        let p = &self.params;
        // 1. Robot limits.
        let mut v = Velocity::new(
            cmd.linear.clamp(p.min_velocity[0], p.max_velocity[0]),
            cmd.angular.clamp(p.min_velocity[2], p.max_velocity[2]),
        );
        state.action = GateAction::Pass;
        if v != cmd {
            state.action = GateAction::Limit;
            state.reason = GateReason::SpeedLimit;
        }
        // 2. Blind rear sector.
        if v.linear < 0.0 && !self.rear_covered && !p.allow_reverse_in_blind_sector {
            v.linear = 0.0;
            state.action = GateAction::Limit;
            state.reason = GateReason::BlindSectorReverse;
            state.detail = "the scan does not cover the rear; reversing refused".into();
        }
        // 3. Zones: the smallest uniform scale wins.
        let mut zone_scale = 1.0;
        let mut zone_hit: Option<(usize, GateAction)> = None;
        for (i, z) in self.zones.iter().enumerate() {
            let (scale, action) = zone_scale_for(z, v, &self.points_base);
            if scale < zone_scale {
                zone_scale = scale;
                zone_hit = Some((i, action));
            }
        }
        if let Some((i, action)) = zone_hit {
            v = v.scaled(zone_scale);
            state.action = action;
            state.reason = GateReason::Zone;
            state.detail = self.zones[i].name.clone();
        }
        // 4. Acceleration limit (magnitude increases only; braking is always allowed).
        let dt = self.last_output_at.map_or(p.control_period, |t| {
            now.secs_since(t).clamp(0.0, p.control_period)
        });
        let limited = Velocity::new(
            accel_limit(self.last_output.linear, v.linear, p.max_accel[0] * dt),
            accel_limit(self.last_output.angular, v.angular, p.max_accel[2] * dt),
        );
        if limited != v && state.action == GateAction::Pass {
            state.action = GateAction::Limit;
            state.reason = GateReason::SpeedLimit;
            state.detail = "acceleration limit".into();
        }
        v = limited;
        // 5. Braking check on what would be sent.
        let b = brake_decision(&self.footprint, &self.brake, v, &self.points_base);
        state.time_to_collision = b.time_to_collision;
        if b.scale < 1.0 {
            v = v.scaled(b.scale);
            if b.scale == 0.0 {
                state.action = GateAction::Stop;
                state.reason = GateReason::Collision;
                state.detail = format!(
                    "cannot brake before contact in {:.3} s",
                    b.time_to_collision
                );
            } else if state.action != GateAction::Stop {
                state.action = GateAction::Approach;
                state.reason = GateReason::ObstacleAhead;
                state.detail = format!(
                    "scaled to {:.3}, contact in {:.3} s",
                    b.scale, b.time_to_collision
                );
            }
        }
        if v == Velocity::ZERO && cmd != Velocity::ZERO && state.action != GateAction::Stop {
            state.action = GateAction::Stop;
        }
        state.output = v;
        state
    }

    fn nearest(&self) -> (Option<Vec2>, f64) {
        let mut best: Option<Vec2> = None;
        let mut best_d = f64::INFINITY;
        let [x0, x1, y0, y1] = self.footprint_box;
        for p in &self.points_base {
            // The distance to the footprint's bounding box is a lower bound of the distance to the
            // footprint: skip points that cannot be nearer (the margin keeps rounding on the safe
            // side, so the first nearest point in order is still the one reported).
            let (dx, dy) = ((x0 - p.x).max(p.x - x1), (y0 - p.y).max(p.y - y1));
            let (dx, dy) = (dx.max(0.0), dy.max(0.0));
            let reach = best_d + 1e-9;
            if dx * dx + dy * dy > reach * reach {
                continue;
            }
            let d = self.footprint.distance_point(*p);
            if d < best_d {
                best_d = d;
                best = Some(*p);
            }
        }
        (best, best_d)
    }
}

/// Axis-aligned bounds `[x_min, x_max, y_min, y_max]` of a shape.
fn shape_box(shape: &Shape) -> [f64; 4] {
    match shape {
        Shape::Polygon(p) => p.vertices().iter().fold(
            [
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
            ],
            |[a, b, c, d], v| [a.min(v.x), b.max(v.x), c.min(v.y), d.max(v.y)],
        ),
        Shape::Circle(r) => [-r, *r, -r, *r],
    }
}

fn accel_limit(prev: f64, next: f64, max_step: f64) -> f64 {
    if next.abs() <= prev.abs() && next * prev >= 0.0 {
        return next; // slowing down
    }
    let from = if next * prev >= 0.0 { prev } else { 0.0 };
    if next > from {
        next.min(from + max_step)
    } else {
        next.max(from - max_step)
    }
}

fn zone_scale_for(z: &Zone, v: Velocity, points: &[Vec2]) -> (f64, GateAction) {
    let zp = &z.params;
    match zp.action_type {
        ZoneAction::Approach => {
            let tbc = zp.time_before_collision;
            let q = z.shape.arc_query(v.linear, v.angular, tbc);
            let mut times: Vec<f64> = points
                .iter()
                .filter_map(|p| z.shape.time_to_collision_arc(&q, *p))
                .collect();
            if times.len() < zp.min_points {
                return (1.0, GateAction::Approach);
            }
            times.sort_by(f64::total_cmp);
            let t = times[zp.min_points - 1];
            ((t / tbc).min(1.0), GateAction::Approach)
        }
        action => {
            let inside = points
                .iter()
                .filter(|p| z.shape.contains_point(**p))
                .count();
            if inside < zp.min_points {
                return (1.0, GateAction::Pass);
            }
            match action {
                ZoneAction::Stop => (0.0, GateAction::Stop),
                ZoneAction::Slowdown => (zp.slowdown_ratio, GateAction::Slowdown),
                _ => {
                    let mut k: f64 = 1.0;
                    if v.linear.abs() > zp.linear_limit {
                        k = k.min(zp.linear_limit / v.linear.abs());
                    }
                    if v.angular.abs() > zp.angular_limit {
                        k = k.min(zp.angular_limit / v.angular.abs());
                    }
                    (k, GateAction::Limit)
                }
            }
        }
    }
}

/// True when some beam of `scan` (laser at `laser_yaw` in the base frame) points within one angle
/// increment of `bearing` (rad, base frame).
pub fn covers_bearing(scan: &Scan, laser_yaw: f64, bearing: f64) -> bool {
    let inc = f64::from(scan.angle_increment);
    let a = f64::from(scan.angle_min) + laser_yaw - inc;
    let b = f64::from(scan.angle_max) + laser_yaw + inc;
    let tau = std::f64::consts::TAU;
    let k = ((a - bearing) / tau).ceil();
    bearing + k * tau <= b
}
