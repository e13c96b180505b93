//! Parameters of `collision_gate`: one typed struct, deserialised from the `ros__parameters` map of a
//! ROS 2 params file (`collision_gate: ros__parameters: ...`, see `params/leo.yaml`), then validated.
//!
//! Entry points: [`GateParams`], [`GateParams::validate`], [`ZoneParams`], [`ParamError`].
//!
//! Names follow Nav2 where the meaning is the same: `base_frame_id`, `cmd_vel_in_topic`,
//! `cmd_vel_out_topic`, `state_topic`, `source_timeout`, `enable_stamped_cmd_vel` (collision_monitor);
//! `footprint`, `footprint_padding` (costmap); `max_velocity`, `min_velocity`, `max_accel`, `max_decel`
//! as `[x, y, theta]` (velocity_smoother); and the zone list `polygons: [names]` followed by one block per
//! name with `type`, `points`/`radius`, `action_type`, `min_points`, `slowdown_ratio`, `linear_limit`,
//! `angular_limit`, `time_before_collision`, `enabled` (collision_monitor). Unknown keys are errors
//! (the equivalent of `deny_unknown_fields`; the struct is read by a hand-written visitor because the
//! zone blocks have user-chosen names).

use std::fmt;

use serde::Deserialize;
use serde::de::{self, Deserializer, MapAccess, Visitor};

use crate::geom::{Polygon, Shape, Vec2};

/// A parameter that failed validation: `collision_gate.<key> <reason> (got <value>)`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("collision_gate.{key} {reason} (got {value})")]
pub struct ParamError {
    /// Dotted key, e.g. `stop_zone.min_points`.
    pub key: String,
    /// The offending value as text.
    pub value: String,
    /// What it must be.
    pub reason: String,
}

fn err(key: impl Into<String>, value: impl fmt::Debug, reason: impl Into<String>) -> ParamError {
    ParamError {
        key: key.into(),
        value: format!("{value:?}"),
        reason: reason.into(),
    }
}

/// What a zone does when at least `min_points` obstacle cells are inside it (Nav2 `action_type`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ZoneAction {
    /// Zero velocity.
    #[default]
    Stop,
    /// Multiply the command by `slowdown_ratio`.
    Slowdown,
    /// Scale the command so that |v| ≤ `linear_limit` and |ω| ≤ `angular_limit`.
    Limit,
    /// Scale the command so that the time to collision of the zone shape is ≥ `time_before_collision`
    /// (exact arc time to collision, not Nav2's Euler simulation).
    Approach,
}

/// Zone shape kind (Nav2 `type`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ZoneType {
    /// `points` give the vertices.
    #[default]
    Polygon,
    /// A disc of `radius` about the base frame origin.
    Circle,
}

/// Polygon vertices as Nav2 writes them: a flat list `[x1, y1, x2, y2, ...]` (Humble) or the string
/// `"[[x1, y1], [x2, y2], ...]"` (Iron and later).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum PointsParam {
    /// Flat list.
    Flat(Vec<f64>),
    /// Nested list in a string.
    Text(String),
}

impl Default for PointsParam {
    fn default() -> Self {
        PointsParam::Flat(Vec::new())
    }
}

impl PointsParam {
    /// The flat coordinate list, or why it cannot be read.
    pub fn flat(&self) -> Result<Vec<f64>, String> {
        match self {
            PointsParam::Flat(v) => Ok(v.clone()),
            PointsParam::Text(s) => s
                .split(|c: char| c == '[' || c == ']' || c == ',' || c.is_whitespace())
                .filter(|t| !t.is_empty())
                .map(|t| t.parse::<f64>().map_err(|e| format!("`{t}`: {e}")))
                .collect(),
        }
    }
}

/// One Nav2-style zone block.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ZoneParams {
    /// `polygon` or `circle`.
    #[serde(rename = "type")]
    pub zone_type: ZoneType,
    /// m, polygon vertices in `base_frame_id`; for `approach` an empty list means the robot footprint
    /// (Nav2's `footprint_topic`).
    pub points: PointsParam,
    /// m, circle radius (> 0).
    pub radius: f64,
    /// What the zone does.
    pub action_type: ZoneAction,
    /// Obstacle cells inside the zone needed to trigger it (≥ 1). Nav2 default 4 can hide a thin pole;
    /// ours is 1.
    pub min_points: usize,
    /// Fraction of the command kept in a `slowdown` zone, in (0, 1].
    pub slowdown_ratio: f64,
    /// m/s, `limit` zone linear bound (≥ 0).
    pub linear_limit: f64,
    /// rad/s, `limit` zone angular bound (≥ 0).
    pub angular_limit: f64,
    /// s, `approach` zone: keep at least this time to collision (> 0).
    pub time_before_collision: f64,
    /// s, accepted for Nav2 file compatibility; unused (time to collision is exact).
    pub simulation_time_step: f64,
    /// Whether the zone is active.
    pub enabled: bool,
    /// Accepted for Nav2 file compatibility; unused.
    pub visualize: bool,
    /// Accepted for Nav2 file compatibility (approach zones use the robot footprint); unused.
    pub footprint_topic: String,
    /// Accepted for Nav2 file compatibility; unused.
    pub polygon_pub_topic: String,
}

impl Default for ZoneParams {
    fn default() -> Self {
        Self {
            zone_type: ZoneType::Polygon,
            points: PointsParam::default(),
            radius: 0.0,
            action_type: ZoneAction::Stop,
            min_points: 1,
            slowdown_ratio: 0.5,
            linear_limit: 0.5,
            angular_limit: 0.5,
            time_before_collision: 2.0,
            simulation_time_step: 0.1,
            enabled: true,
            visualize: false,
            footprint_topic: String::new(),
            polygon_pub_topic: String::new(),
        }
    }
}

macro_rules! gate_params {
    ($( $(#[$doc:meta])* $name:ident : $ty:ty = $default:expr, )*) => {
        /// Parameters of `collision_gate` (the `ros__parameters` map of `params/leo.yaml`).
        /// Defaults (see `impl Default`) are the NXROBO Leo's (DESIGN.md §1).
        #[derive(Debug, Clone, PartialEq)]
        pub struct GateParams {
            $( $(#[$doc])* pub $name: $ty, )*
            /// Zone names in order (Nav2 `polygons`); each has a block in `zones`.
            pub polygons: Vec<String>,
            /// Zone blocks, in the order of `polygons`.
            pub zones: Vec<(String, ZoneParams)>,
        }

        impl Default for GateParams {
            fn default() -> Self {
                Self { $( $name: $default, )* polygons: Vec::new(), zones: Vec::new() }
            }
        }

        /// Known top-level keys (besides `polygons` and the zone blocks).
        pub const GATE_PARAM_KEYS: &[&str] = &[$( stringify!($name), )*];

        impl GateParams {
            /// Every top-level parameter (besides `polygons` and the zone blocks) with its
            /// value as YAML text, e.g. `("max_velocity", "[0.26, 0.0, 0.4]")`: what a node
            /// declares so that each is listed and described.
            pub fn entries(&self) -> Vec<(&'static str, String)> {
                vec![$( (stringify!($name), YamlText::yaml(&self.$name)), )*]
            }
        }

        struct GateParamsVisitor;

        impl<'de> Visitor<'de> for GateParamsVisitor {
            type Value = GateParams;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("the collision_gate ros__parameters map")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<GateParams, A::Error> {
                let mut out = GateParams::default();
                let mut blocks: Vec<(String, ZoneParams)> = Vec::new();
                let mut polygons: Option<Vec<String>> = None;
                while let Some(key) = map.next_key::<String>()? {
                    match key.as_str() {
                        $( stringify!($name) => {
                            out.$name = map.next_value().map_err(|e| {
                                de::Error::custom(format!("collision_gate.{}: {e}", stringify!($name)))
                            })?;
                        } )*
                        "polygons" => polygons = Some(map.next_value()?),
                        other => {
                            let block = map.next_value::<ZoneParams>().map_err(|e| {
                                de::Error::custom(format!(
                                    "collision_gate.{other}: unknown parameter, and not a polygon block ({e})"
                                ))
                            })?;
                            blocks.push((other.to_string(), block));
                        }
                    }
                }
                let polygons = polygons.unwrap_or_default();
                for (name, _) in &blocks {
                    if !polygons.contains(name) {
                        return Err(de::Error::custom(format!(
                            "collision_gate.{name}: unknown parameter (a block not listed in `polygons`)"
                        )));
                    }
                }
                for name in &polygons {
                    let Some(pos) = blocks.iter().position(|(n, _)| n == name) else {
                        return Err(de::Error::custom(format!(
                            "collision_gate.polygons names `{name}` but there is no `{name}` block"
                        )));
                    };
                    out.zones.push(blocks.swap_remove(pos));
                }
                out.polygons = polygons;
                Ok(out)
            }
        }
    };
}

/// A parameter value as YAML text (flow style).
trait YamlText {
    fn yaml(&self) -> String;
}
impl YamlText for String {
    fn yaml(&self) -> String {
        format!("{self:?}")
    }
}
impl YamlText for bool {
    fn yaml(&self) -> String {
        self.to_string()
    }
}
impl YamlText for f64 {
    fn yaml(&self) -> String {
        format!("{self:?}")
    }
}
impl YamlText for [f64] {
    fn yaml(&self) -> String {
        let items: Vec<String> = self.iter().map(|v| format!("{v:?}")).collect();
        format!("[{}]", items.join(", "))
    }
}
impl YamlText for Vec<f64> {
    fn yaml(&self) -> String {
        self.as_slice().yaml()
    }
}
impl YamlText for [f64; 3] {
    fn yaml(&self) -> String {
        self.as_slice().yaml()
    }
}

gate_params! {
    /// Frame of footprint, zones and `/cmd_vel` (Leo: `base_footprint`).
    base_frame_id: String = "base_footprint".into(),
    /// Odometry frame (grid frame).
    odom_frame_id: String = "odom".into(),
    /// LaserScan topic (best effort).
    scan_topic: String = "scan".into(),
    /// nav_msgs/Odometry topic for motion compensation.
    odom_topic: String = "odom".into(),
    /// Command input from Nav2 / the local controller (Twist, or TwistStamped with
    /// `enable_stamped_cmd_vel`).
    cmd_vel_in_topic: String = "cmd_vel_nav".into(),
    /// Teleop command input (Twist, or TwistStamped with `enable_stamped_teleop`); has priority
    /// while fresh.
    teleop_topic: String = "cmd_vel_teleop".into(),
    /// Gated output, the only writer of it.
    cmd_vel_out_topic: String = "cmd_vel".into(),
    /// TwistStamped instead of Twist on `cmd_vel_in_topic` and `cmd_vel_out_topic`, as in Nav2's
    /// collision_monitor (Jazzy); the Leo (Humble) base takes Twist.
    enable_stamped_cmd_vel: bool = false,
    /// TwistStamped instead of Twist on `teleop_topic` (teleop_twist_keyboard's `stamped`).
    enable_stamped_teleop: bool = false,
    /// `ste_vln_msgs/GateState` output.
    state_topic: String = "collision_gate/state".into(),
    /// nav_msgs/OccupancyGrid output (low rate).
    grid_topic: String = "collision_gate/grid".into(),
    /// diagnostic_msgs/DiagnosticArray output.
    diagnostics_topic: String = "diagnostics".into(),
    /// s, period of the grid output (0 disables it).
    grid_publish_period: f64 = 1.0,
    /// s, control period: `/cmd_vel` is republished (zero when stopped) at this period (> 0).
    control_period: f64 = 0.05,
    /// s, a scan older than this (by arrival time) stops the robot (> 0). Leo's shipped value 0.8.
    source_timeout: f64 = 0.8,
    /// s, a `cmd_vel_in_topic` or navigator command older than this is dropped and zero is sent (> 0).
    cmd_vel_timeout: f64 = 0.5,
    /// s, teleop keeps priority for this long after its last message (> 0).
    teleop_timeout: f64 = 0.5,
    /// s, a navigator with no heartbeat or intent for this long is silent: every non-teleop command
    /// stops (> 0). At most `cmd_vel_timeout`: longer, and `cmd_vel_in_topic` takes over for the
    /// difference after a silent navigator's last intent before the silence is judged.
    navigator_timeout: f64 = 0.5,
    /// Stop non-teleop commands until the navigator has been seen alive.
    require_navigator: bool = false,
    /// m, footprint polygon `[x1, y1, x2, y2, ...]` in `base_frame_id` (Leo 0.704 × 0.540 m).
    footprint: Vec<f64> = vec![0.352, 0.27, -0.352, 0.27, -0.352, -0.27, 0.352, -0.27],
    /// m, safety margin added around the footprint (≥ 0). Obstacle cells count by their centres, so
    /// this should be at least half a cell diagonal (`grid_resolution` · 0.7071).
    footprint_padding: f64 = 0.05,
    /// m/s and rad/s `[x, y, theta]`: largest forward / counter-clockwise command (Leo 0.26, 0.4).
    max_velocity: [f64; 3] = [0.26, 0.0, 0.4],
    /// m/s and rad/s `[x, y, theta]`: most negative command (≤ 0).
    min_velocity: [f64; 3] = [-0.26, 0.0, -0.4],
    /// m/s² and rad/s² `[x, y, theta]`: largest increase of |command| per second (> 0).
    max_accel: [f64; 3] = [0.2, 0.0, 0.2],
    /// m/s² and rad/s² `[x, y, theta]`: braking the robot can do (< 0); used to decide whether it can
    /// stop before contact.
    max_decel: [f64; 3] = [-0.2, 0.0, -0.2],
    /// s, delay between a decision and the base starting to brake (≥ 0): one control period plus
    /// the base's latency.
    reaction_time: f64 = 0.1,
    /// s, slowdown band beyond the braking need: the command is scaled down smoothly while the spare
    /// time to collision is below this (≥ 0; 0 = stop/pass only).
    time_before_collision: f64 = 1.0,
    /// m/s, a command with |linear| above this is absurd: fault, zero (> max_velocity).
    absurd_linear_limit: f64 = 5.0,
    /// rad/s, a command with |angular| above this is absurd: fault, zero.
    absurd_angular_limit: f64 = 10.0,
    /// Allow reversing when the scan does not see behind the robot (the Leo's rear ~148° is blind).
    allow_reverse_in_blind_sector: bool = false,
    /// Expected LaserScan frame.
    laser_frame_id: String = "laser_frame".into(),
    /// m, laser position `[x, y, z]` in `base_frame_id` (Leo: 0.285, -0.002, 0.195 from base_link).
    laser_translation: [f64; 3] = [0.285, -0.002, 0.195],
    /// rad, laser yaw in `base_frame_id`.
    laser_yaw: f64 = 0.0,
    /// Take the laser pose from `/tf_static` when it is published (overrides the two above).
    use_tf_static: bool = true,
    /// m, grid cell edge (> 0).
    grid_resolution: f64 = 0.05,
    /// m, grid window edge (≥ 10 cells, ≤ 2000 cells).
    grid_size: f64 = 6.0,
    /// s, an occupied cell not re-hit for this long is forgotten (0 = never).
    grid_decay_time: f64 = 0.0,
    /// Treat a return closer than `range_min` as an obstacle in that direction (Nav2 drops it).
    block_below_range_min: bool = true,
    /// Standard ROS parameter; the transport uses it, the core ignores it.
    use_sim_time: bool = false,
}

impl<'de> Deserialize<'de> for GateParams {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_map(GateParamsVisitor)
    }
}

fn positive(key: &str, v: f64) -> Result<(), ParamError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(err(key, v, "must be > 0 and finite"))
    }
}

fn non_negative(key: &str, v: f64) -> Result<(), ParamError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(err(key, v, "must be >= 0 and finite"))
    }
}

fn polygon_from_flat(key: &str, flat: &[f64]) -> Result<Polygon, ParamError> {
    if !flat.len().is_multiple_of(2) || flat.len() < 6 {
        return Err(err(
            key,
            flat,
            "must be an even list of at least 3 (x, y) pairs",
        ));
    }
    let v = flat.chunks(2).map(|c| Vec2::new(c[0], c[1])).collect();
    Polygon::new(v).map_err(|e| err(key, flat, format!("is not a valid footprint: {e}")))
}

/// A validated zone, ready for the gate.
#[derive(Debug, Clone, PartialEq)]
pub struct Zone {
    /// Name from `polygons`.
    pub name: String,
    /// Shape in the base frame (approach zones without points: the padded footprint).
    pub shape: Shape,
    /// The block.
    pub params: ZoneParams,
}

impl GateParams {
    /// The footprint polygon without padding.
    pub fn footprint_polygon(&self) -> Result<Polygon, ParamError> {
        polygon_from_flat("footprint", &self.footprint)
    }

    /// The footprint grown by `footprint_padding`.
    pub fn padded_footprint(&self) -> Result<Polygon, ParamError> {
        self.footprint_polygon()?
            .inflate(self.footprint_padding)
            .map_err(|e| err("footprint_padding", self.footprint_padding, e.to_string()))
    }

    /// The enabled zones with their shapes.
    pub fn compiled_zones(&self) -> Result<Vec<Zone>, ParamError> {
        let mut out = Vec::new();
        for (name, z) in &self.zones {
            let shape = match z.zone_type {
                ZoneType::Circle => {
                    positive(&format!("{name}.radius"), z.radius)?;
                    Shape::Circle(z.radius)
                }
                ZoneType::Polygon => {
                    let key = format!("{name}.points");
                    let flat = z.points.flat().map_err(|e| err(&key, &z.points, e))?;
                    if flat.is_empty() && z.action_type == ZoneAction::Approach {
                        Shape::Polygon(self.padded_footprint()?)
                    } else {
                        Shape::Polygon(polygon_from_flat(&key, &flat)?)
                    }
                }
            };
            if z.enabled {
                out.push(Zone {
                    name: name.clone(),
                    shape,
                    params: z.clone(),
                });
            }
        }
        Ok(out)
    }

    /// Checks every value; the error names the key and the value.
    pub fn validate(&self) -> Result<(), ParamError> {
        for (k, v) in [
            ("control_period", self.control_period),
            ("source_timeout", self.source_timeout),
            ("cmd_vel_timeout", self.cmd_vel_timeout),
            ("teleop_timeout", self.teleop_timeout),
            ("navigator_timeout", self.navigator_timeout),
            ("grid_resolution", self.grid_resolution),
            ("grid_size", self.grid_size),
            ("max_velocity[0]", self.max_velocity[0]),
            ("max_velocity[2]", self.max_velocity[2]),
            ("max_accel[0]", self.max_accel[0]),
            ("max_accel[2]", self.max_accel[2]),
            ("max_decel[0]", -self.max_decel[0]),
            ("max_decel[2]", -self.max_decel[2]),
            ("absurd_linear_limit", self.absurd_linear_limit),
            ("absurd_angular_limit", self.absurd_angular_limit),
        ] {
            positive(k, v).map_err(|mut e| {
                if k.starts_with("max_decel") {
                    e.reason = "must be < 0 (a deceleration) and finite".into();
                    e.value = format!("{:?}", -v);
                }
                e
            })?;
        }
        for (k, v) in [
            ("footprint_padding", self.footprint_padding),
            ("reaction_time", self.reaction_time),
            ("time_before_collision", self.time_before_collision),
            ("grid_decay_time", self.grid_decay_time),
            ("grid_publish_period", self.grid_publish_period),
            ("min_velocity[0]", -self.min_velocity[0]),
            ("min_velocity[2]", -self.min_velocity[2]),
        ] {
            non_negative(k, v)?;
        }
        let cells = self.grid_size / self.grid_resolution;
        if !(10.0..=2000.0).contains(&cells) {
            return Err(err(
                "grid_size",
                self.grid_size,
                "must span 10 to 2000 cells of grid_resolution",
            ));
        }
        if self.absurd_linear_limit < self.max_velocity[0].max(-self.min_velocity[0]) {
            return Err(err(
                "absurd_linear_limit",
                self.absurd_linear_limit,
                "must be >= the max_velocity",
            ));
        }
        if self.absurd_angular_limit < self.max_velocity[2].max(-self.min_velocity[2]) {
            return Err(err(
                "absurd_angular_limit",
                self.absurd_angular_limit,
                "must be >= the max_velocity",
            ));
        }
        if !(self.laser_translation.iter().all(|v| v.is_finite()) && self.laser_yaw.is_finite()) {
            return Err(err(
                "laser_translation",
                self.laser_translation,
                "must be finite",
            ));
        }
        let fp = self.padded_footprint()?;
        if !fp.contains_point(Vec2::new(0.0, 0.0)) {
            return Err(err(
                "footprint",
                &self.footprint,
                "must contain the base frame origin",
            ));
        }
        for (name, z) in &self.zones {
            if z.min_points < 1 {
                return Err(err(
                    format!("{name}.min_points"),
                    z.min_points,
                    "must be >= 1",
                ));
            }
            if !(z.slowdown_ratio > 0.0 && z.slowdown_ratio <= 1.0) {
                return Err(err(
                    format!("{name}.slowdown_ratio"),
                    z.slowdown_ratio,
                    "must be in (0, 1]",
                ));
            }
            non_negative(&format!("{name}.linear_limit"), z.linear_limit)?;
            non_negative(&format!("{name}.angular_limit"), z.angular_limit)?;
            if z.action_type == ZoneAction::Approach {
                positive(
                    &format!("{name}.time_before_collision"),
                    z.time_before_collision,
                )?;
            }
        }
        self.compiled_zones()?;
        if self.navigator_timeout > self.cmd_vel_timeout {
            tracing::warn!(
                navigator_timeout = self.navigator_timeout,
                cmd_vel_timeout = self.cmd_vel_timeout,
                "navigator_timeout is above cmd_vel_timeout: after a silent navigator's last intent \
                 goes stale, cmd_vel_in_topic commands pass (gated) until navigator_timeout"
            );
        }
        if self.footprint_padding < self.grid_resolution * std::f64::consts::FRAC_1_SQRT_2 {
            tracing::warn!(
                footprint_padding = self.footprint_padding,
                grid_resolution = self.grid_resolution,
                "footprint_padding is below half a cell diagonal: cell-centre discretisation is not covered"
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(y: &str) -> Result<GateParams, serde_yaml::Error> {
        serde_yaml::from_str(y)
    }

    #[test]
    fn defaults_are_valid() {
        GateParams::default().validate().expect("defaults valid");
    }

    #[test]
    fn nav2_style_zones_parse() {
        let p = parse(
            r#"
source_timeout: 0.5
polygons: ["Stop", "Slow", "Approach"]
Stop: {type: polygon, points: "[[0.5, 0.4], [0.5, -0.4], [-0.5, -0.4], [-0.5, 0.4]]", action_type: stop, min_points: 2}
Slow: {type: polygon, points: [1.0, 1.0, 1.0, -1.0, -1.0, -1.0, -1.0, 1.0], action_type: slowdown, slowdown_ratio: 0.3}
Approach: {type: circle, radius: 0.6, action_type: approach, time_before_collision: 1.2, simulation_time_step: 0.1}
"#,
        )
        .expect("parses");
        p.validate().expect("valid");
        assert_eq!(p.source_timeout, 0.5);
        let z = p.compiled_zones().expect("zones");
        assert_eq!(z.len(), 3);
        assert_eq!(z[0].params.min_points, 2);
        assert_eq!(z[2].shape, Shape::Circle(0.6));
    }

    #[test]
    fn unknown_keys_and_orphan_blocks_are_errors() {
        let e = parse("sourc_timeout: 0.5").expect_err("unknown");
        assert!(e.to_string().contains("sourc_timeout"), "{e}");
        let e = parse("polygons: []\nStop: {type: polygon}").expect_err("orphan");
        assert!(e.to_string().contains("not listed in `polygons`"), "{e}");
        let e = parse("polygons: [Stop]").expect_err("missing block");
        assert!(e.to_string().contains("no `Stop` block"), "{e}");
        let e = parse("polygons: [S]\nS: {type: polygon, bogus: 1}").expect_err("zone field");
        assert!(e.to_string().contains("bogus"), "{e}");
    }

    #[test]
    fn impossible_footprints_are_named() {
        let mut p = GateParams {
            footprint: vec![0.1, 0.1, 0.2, 0.2, 0.3, 0.3],
            ..Default::default()
        };
        let e = p.validate().expect_err("collinear");
        assert_eq!(e.key, "footprint");
        assert!(
            e.to_string()
                .starts_with("collision_gate.footprint is not a valid footprint"),
            "{e}"
        );
        p.footprint = vec![0.3, 0.3, -0.3];
        assert_eq!(p.validate().expect_err("odd").key, "footprint");
        p.footprint = vec![0.0, 0.0, 1.0, 1.0, 1.0, 0.0, 0.0, 1.0];
        assert!(p.validate().expect_err("bowtie").reason.contains("cross"));
        p.footprint = vec![1.0, 1.0, 2.0, 1.0, 2.0, 2.0];
        assert!(p.validate().expect_err("offset").reason.contains("origin"));
        let p = GateParams {
            max_decel: [0.2, 0.0, -0.2],
            ..Default::default()
        };
        assert_eq!(
            p.validate().expect_err("decel").to_string(),
            "collision_gate.max_decel[0] must be < 0 (a deceleration) and finite (got 0.2)"
        );
        let p = GateParams {
            control_period: f64::NAN,
            ..Default::default()
        };
        assert_eq!(p.validate().expect_err("nan").key, "control_period");
    }
}
