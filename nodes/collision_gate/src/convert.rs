//! ROS messages ↔ the core's plain types. The only place that knows both.

use ste_gate::{GateAction, GateState, LocalGrid, Pose2, Scan, Time, Velocity};
use ste_msgs::builtin_interfaces::Time as RosTime;
use ste_msgs::geometry_msgs::{Point, Pose, Quaternion, Twist, TwistStamped, Vector3};
use ste_msgs::nav_msgs::{MapMetaData, OccupancyGrid, Odometry};
use ste_msgs::sensor_msgs::LaserScan;
use ste_msgs::std_msgs::Header;
use ste_msgs::ste_vln_msgs::GateState as GateStateMsg;
use ste_msgs::tf2_msgs::TFMessage;

/// `builtin_interfaces/Time` → core time (ns). Negative seconds are kept as such.
pub fn time_from_ros(t: &RosTime) -> Time {
    Time::from_nanos(i64::from(t.sec) * 1_000_000_000 + i64::from(t.nanosec))
}

/// Core time → `builtin_interfaces/Time` (saturating at the i32 range).
pub fn time_to_ros(t: Time) -> RosTime {
    let ns = t.nanos();
    let sec = ns.div_euclid(1_000_000_000);
    let nanosec = ns.rem_euclid(1_000_000_000) as u32;
    RosTime {
        sec: sec.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32,
        nanosec,
    }
}

/// `sensor_msgs/LaserScan` → [`Scan`] (validated later by the core).
pub fn scan_from_msg(m: &LaserScan) -> Scan {
    Scan {
        stamp: time_from_ros(&m.header.stamp),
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

/// Twist → [`Velocity`]: `linear.x`, `angular.z`. The lateral and out-of-plane parts are dropped (a
/// differential drive cannot follow them), but a non-finite value in any of them makes the whole
/// command non-finite, so it is rejected rather than silently cleaned.
pub fn velocity_from_twist(t: &Twist) -> Velocity {
    let rest = [t.linear.y, t.linear.z, t.angular.x, t.angular.y];
    if rest.iter().any(|v| !v.is_finite()) {
        return Velocity::new(f64::NAN, f64::NAN);
    }
    Velocity::new(t.linear.x, t.angular.z)
}

/// [`Velocity`] → Twist.
pub fn twist_from_velocity(v: Velocity) -> Twist {
    Twist {
        linear: Vector3 {
            x: v.linear,
            y: 0.0,
            z: 0.0,
        },
        angular: Vector3 {
            x: 0.0,
            y: 0.0,
            z: v.angular,
        },
    }
}

/// [`Velocity`] → TwistStamped in `frame_id` at `now`.
pub fn twist_stamped_from_velocity(v: Velocity, now: Time, frame_id: &str) -> TwistStamped {
    TwistStamped {
        header: Header {
            stamp: time_to_ros(now),
            frame_id: frame_id.to_string(),
        },
        twist: twist_from_velocity(v),
    }
}

/// Yaw (rad) of a quaternion.
pub fn yaw_of(q: &Quaternion) -> f64 {
    (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z))
}

/// Odometry → robot pose in the odometry frame.
pub fn pose_from_odometry(o: &Odometry) -> Pose2 {
    let p = &o.pose.pose;
    Pose2::new(p.position.x, p.position.y, yaw_of(&p.orientation))
}

/// Static transforms seen so far, `(parent, child, pose)`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StaticTf {
    edges: Vec<(String, String, Pose2)>,
}

impl StaticTf {
    /// Adds every transform of a `/tf_static` message (later ones replace earlier ones).
    pub fn add(&mut self, m: &TFMessage) {
        for t in &m.transforms {
            let tr = &t.transform;
            let pose = Pose2::new(tr.translation.x, tr.translation.y, yaw_of(&tr.rotation));
            let parent = t.header.frame_id.trim_start_matches('/').to_string();
            let child = t.child_frame_id.trim_start_matches('/').to_string();
            self.edges.retain(|(_, c, _)| *c != child);
            self.edges.push((parent, child, pose));
        }
    }

    /// Pose of `child` in `root`, following parents (at most 16 links).
    pub fn lookup(&self, root: &str, child: &str) -> Option<Pose2> {
        let mut pose = Pose2::IDENTITY;
        let mut frame = child.to_string();
        for _ in 0..16 {
            if frame == root {
                return Some(pose);
            }
            let (parent, _, p) = self.edges.iter().find(|(_, c, _)| *c == frame)?;
            pose = p.compose(&pose);
            frame = parent.clone();
        }
        None
    }
}

/// Core state → `ste_vln_msgs/GateState`.
pub fn state_to_msg(s: &GateState, ages: &[(&str, f64)], frame_id: &str) -> GateStateMsg {
    let action = if s.reason.is_fault() {
        GateStateMsg::FAULT
    } else {
        match s.action {
            GateAction::Pass => GateStateMsg::NONE,
            GateAction::Stop => GateStateMsg::STOP,
            GateAction::Slowdown => GateStateMsg::SLOWDOWN,
            GateAction::Limit => GateStateMsg::LIMIT,
            GateAction::Approach => GateStateMsg::APPROACH,
        }
    };
    let reason = match (s.reason, s.detail.is_empty()) {
        (ste_gate::GateReason::Clear, _) => String::new(),
        (r, true) => r.as_str().to_string(),
        (r, false) => format!("{}: {}", r.as_str(), s.detail),
    };
    let polygon = if s.reason == ste_gate::GateReason::Zone {
        s.detail.clone()
    } else {
        String::new()
    };
    let nearest = s.nearest_obstacle.map_or(Point::default(), |p| Point {
        x: p.x,
        y: p.y,
        z: 0.0,
    });
    GateStateMsg {
        header: Header {
            stamp: time_to_ros(s.stamp),
            frame_id: frame_id.to_string(),
        },
        action,
        reason,
        time_to_collision: s.time_to_collision,
        nearest_obstacle_distance: s.nearest_distance,
        nearest_obstacle: nearest,
        cmd_vel_in: twist_from_velocity(s.commanded),
        cmd_vel_out: twist_from_velocity(s.output),
        polygon,
        source_names: ages.iter().map(|(n, _)| n.to_string()).collect(),
        source_ages: ages.iter().map(|(_, a)| *a).collect(),
    }
}

/// The grid → `nav_msgs/OccupancyGrid` in `odom_frame_id`.
pub fn grid_to_msg(g: &LocalGrid, now: Time, odom_frame_id: &str) -> OccupancyGrid {
    let o = g.origin();
    let w = g.width() as u32;
    OccupancyGrid {
        header: Header {
            stamp: time_to_ros(now),
            frame_id: odom_frame_id.to_string(),
        },
        info: MapMetaData {
            map_load_time: time_to_ros(now),
            resolution: g.resolution() as f32,
            width: w,
            height: w,
            origin: Pose {
                position: Point {
                    x: o.x,
                    y: o.y,
                    z: 0.0,
                },
                orientation: Quaternion::default(),
            },
        },
        data: g.occupancy_data(now),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_roundtrip_and_yaw() {
        let t = Time::from_nanos(1_700_000_000_123_456_789);
        assert_eq!(time_from_ros(&time_to_ros(t)), t);
        let q = Quaternion {
            x: 0.0,
            y: 0.0,
            z: (0.3f64).sin(),
            w: (0.3f64).cos(),
        };
        assert!((yaw_of(&q) - 0.6).abs() < 1e-12);
    }

    fn link(parent: &str, child: &str, x: f64) -> ste_msgs::geometry_msgs::TransformStamped {
        let mut t = ste_msgs::geometry_msgs::TransformStamped::default();
        t.header.frame_id = parent.into();
        t.child_frame_id = child.into();
        t.transform.translation.x = x;
        t.transform.rotation.w = 1.0;
        t
    }

    /// Chains compose (leading `/` dropped), a later transform replaces an earlier one, and a
    /// broken chain or a cycle in a bad `/tf_static` gives None instead of hanging.
    #[test]
    fn static_tf_chains_replaces_and_survives_cycles() {
        let mut tf = StaticTf::default();
        tf.add(&TFMessage {
            transforms: vec![
                link("/base_footprint", "base_link", 0.1),
                link("base_link", "laser", 0.2),
            ],
        });
        let p = tf.lookup("base_footprint", "laser").expect("chain");
        assert!((p.x - 0.3).abs() < 1e-12 && p.yaw == 0.0);
        tf.add(&TFMessage {
            transforms: vec![link("base_link", "laser", 0.5)],
        });
        let p = tf.lookup("base_footprint", "laser").expect("chain");
        assert!(
            (p.x - 0.6).abs() < 1e-12,
            "the later transform did not replace: {p:?}"
        );
        assert_eq!(tf.lookup("odom", "laser"), None, "no path to odom");
        tf.add(&TFMessage {
            transforms: vec![link("a", "b", 1.0), link("b", "a", 1.0)],
        });
        assert_eq!(tf.lookup("base_footprint", "a"), None, "a cycle");
    }

    #[test]
    fn lateral_nan_rejects_command() {
        let mut t = twist_from_velocity(Velocity::new(0.1, 0.2));
        assert_eq!(velocity_from_twist(&t), Velocity::new(0.1, 0.2));
        t.linear.y = f64::NAN;
        assert!(velocity_from_twist(&t).linear.is_nan());
    }
}
