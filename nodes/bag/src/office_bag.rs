//! Turns the [`crate::office`] simulation into ROS 2 messages and writes `bags/office/office.mcap`
//! with ste-rosbag's MCAP writer.
//!
//! Topics (log time = header stamp + the latency given, all times from [`office::START_EPOCH_NS`]):
//!
//! | topic | type | rate | QoS offered | log time |
//! |---|---|---|---|---|
//! | `/scan` | sensor_msgs/msg/LaserScan, frame `laser_frame` | 10 Hz | best effort, volatile, keep_last 5 | stamp + 62 ms (end of the ±106° sweep + 3 ms) |
//! | `/odom` | nav_msgs/msg/Odometry, `odom` → `base_footprint` | 20 Hz | reliable, volatile, keep_last 10 | stamp + 1 ms |
//! | `/tf` | tf2_msgs/msg/TFMessage, `odom` → `base_footprint` | 20 Hz | reliable, volatile, keep_last 100 | stamp + 1.2 ms |
//! | `/tf_static` | tf2_msgs/msg/TFMessage, `base_footprint` → `base_link` → `laser_frame` | once at 0 s | reliable, transient_local, keep_last 1 | stamp |
//! | `/cmd_vel_nav` | geometry_msgs/msg/Twist | 15 Hz | reliable, volatile, keep_last 10 | (no header) |

use std::path::Path;

use anyhow::{Context, Result};
use ste_msgs::RosMessage;
use ste_msgs::builtin_interfaces::Time;
use ste_msgs::geometry_msgs::{
    Point, Pose, PoseWithCovariance, Quaternion, Transform, TransformStamped, Twist,
    TwistWithCovariance, Vector3,
};
use ste_msgs::nav_msgs::Odometry;
use ste_msgs::sensor_msgs::LaserScan;
use ste_msgs::std_msgs::Header;
use ste_msgs::tf2_msgs::TFMessage;
use ste_rosbag::{QosProfile, TopicSpec};

use crate::office::{self, NS, Office, SCANNER};
use crate::source::{McapSink, RawMessage};

/// Latency from a scan's stamp (first beam) to its log time, ns.
pub const SCAN_LATENCY_NS: u64 = 62_000_000;
/// Latency from an odometry stamp to its log time, ns.
pub const ODOM_LATENCY_NS: u64 = 1_000_000;
/// Latency from a `/tf` stamp to its log time, ns.
pub const TF_LATENCY_NS: u64 = 1_200_000;

fn time(t_ns: u64) -> Time {
    let abs = office::START_EPOCH_NS + t_ns;
    Time {
        sec: (abs / NS) as i32,
        nanosec: (abs % NS) as u32,
    }
}

fn yaw_quaternion(yaw: f64) -> Quaternion {
    Quaternion {
        x: 0.0,
        y: 0.0,
        z: libm::sin(yaw / 2.0),
        w: libm::cos(yaw / 2.0),
    }
}

fn identity() -> Quaternion {
    Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    }
}

fn topic<M: RosMessage>(name: &str, qos: QosProfile) -> TopicSpec {
    TopicSpec::of::<M>(name).with_qos(vec![qos])
}

fn qos(reliable: bool, transient_local: bool, depth: u64) -> QosProfile {
    let mut q = if reliable {
        QosProfile::default()
    } else {
        QosProfile::best_effort()
    };
    if transient_local {
        q.durability = "transient_local".into();
    }
    q.history = "keep_last".into();
    q.depth = depth;
    q
}

/// The bag's topics, in channel order.
pub fn topics() -> Vec<TopicSpec> {
    vec![
        topic::<LaserScan>("/scan", qos(false, false, 5)),
        topic::<Odometry>("/odom", qos(true, false, 10)),
        topic::<TFMessage>("/tf", qos(true, false, 100)),
        topic::<TFMessage>("/tf_static", qos(true, true, 1)),
        topic::<Twist>("/cmd_vel_nav", qos(true, false, 10)),
    ]
}

fn scan_message(office: &Office, index: u64) -> LaserScan {
    let s = office.scan(index);
    LaserScan {
        header: Header {
            stamp: time(s.stamp_ns),
            frame_id: "laser_frame".into(),
        },
        angle_min: SCANNER.angle_min as f32,
        angle_max: SCANNER.angle_max as f32,
        angle_increment: SCANNER.angle_increment() as f32,
        time_increment: SCANNER.time_increment as f32,
        scan_time: SCANNER.scan_time as f32,
        range_min: SCANNER.range_min as f32,
        range_max: SCANNER.range_max as f32,
        ranges: s.ranges,
        intensities: s.intensities,
    }
}

fn odom_message(office: &Office, t_ns: u64) -> Odometry {
    let s = office.trajectory.at(t_ns);
    let mut pose_cov = [0.0; 36];
    let mut twist_cov = [0.0; 36];
    for (i, (p, t)) in [
        (1e-3, 1e-3),
        (1e-3, 1e-3),
        (1e6, 1e6),
        (1e6, 1e6),
        (1e6, 1e6),
        (1e-2, 1e-2),
    ]
    .into_iter()
    .enumerate()
    {
        pose_cov[i * 7] = p;
        twist_cov[i * 7] = t;
    }
    Odometry {
        header: Header {
            stamp: time(t_ns),
            frame_id: "odom".into(),
        },
        child_frame_id: "base_footprint".into(),
        pose: PoseWithCovariance {
            pose: Pose {
                position: Point {
                    x: s.x,
                    y: s.y,
                    z: 0.0,
                },
                orientation: yaw_quaternion(s.yaw),
            },
            covariance: pose_cov,
        },
        twist: TwistWithCovariance {
            twist: Twist {
                linear: Vector3 {
                    x: s.v,
                    y: 0.0,
                    z: 0.0,
                },
                angular: Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: s.w,
                },
            },
            covariance: twist_cov,
        },
    }
}

fn tf_message(office: &Office, t_ns: u64) -> TFMessage {
    let s = office.trajectory.at(t_ns);
    TFMessage {
        transforms: vec![TransformStamped {
            header: Header {
                stamp: time(t_ns),
                frame_id: "odom".into(),
            },
            child_frame_id: "base_footprint".into(),
            transform: Transform {
                translation: Vector3 {
                    x: s.x,
                    y: s.y,
                    z: 0.0,
                },
                rotation: yaw_quaternion(s.yaw),
            },
        }],
    }
}

fn tf_static_message() -> TFMessage {
    let [lx, ly, lz] = office::LASER_XYZ_M;
    TFMessage {
        transforms: vec![
            TransformStamped {
                header: Header {
                    stamp: time(0),
                    frame_id: "base_footprint".into(),
                },
                child_frame_id: "base_link".into(),
                transform: Transform {
                    translation: Vector3 {
                        x: 0.0,
                        y: 0.0,
                        z: office::BASE_LINK_Z_M,
                    },
                    rotation: identity(),
                },
            },
            TransformStamped {
                header: Header {
                    stamp: time(0),
                    frame_id: "base_link".into(),
                },
                child_frame_id: "laser_frame".into(),
                transform: Transform {
                    translation: Vector3 {
                        x: lx,
                        y: ly,
                        z: lz,
                    },
                    rotation: identity(),
                },
            },
        ],
    }
}

fn cmd_message(t_ns: u64) -> Twist {
    let c = office::command_at(t_ns);
    Twist {
        linear: Vector3 {
            x: c.v,
            y: 0.0,
            z: 0.0,
        },
        angular: Vector3 {
            x: 0.0,
            y: 0.0,
            z: c.w,
        },
    }
}

/// Every message of the bag, sorted by log time (ties by topic order): (topic index into
/// [`topics`], log time since the epoch in ns, CDR payload).
pub fn messages() -> Vec<(usize, u64, Vec<u8>)> {
    let office = Office::new();
    let mut out = Vec::new();
    let end = office::DURATION_NS;
    let abs = |t: u64| office::START_EPOCH_NS + t;
    out.push((3, abs(0), ste_msgs::to_cdr(&tf_static_message())));
    let scan_period = (SCANNER.scan_time * NS as f64) as u64;
    for k in 0.. {
        let stamp = k * scan_period;
        if stamp + SCAN_LATENCY_NS > end {
            break;
        }
        out.push((
            0,
            abs(stamp + SCAN_LATENCY_NS),
            ste_msgs::to_cdr(&scan_message(&office, k)),
        ));
    }
    for t in (0..=end).step_by(50_000_000) {
        out.push((
            1,
            abs(t + ODOM_LATENCY_NS),
            ste_msgs::to_cdr(&odom_message(&office, t)),
        ));
        out.push((
            2,
            abs(t + TF_LATENCY_NS),
            ste_msgs::to_cdr(&tf_message(&office, t)),
        ));
    }
    for k in 0u64.. {
        let t = k * NS / 15;
        if t > end {
            break;
        }
        out.push((4, abs(t), ste_msgs::to_cdr(&cmd_message(t))));
    }
    out.retain(|m| m.1 <= abs(end + TF_LATENCY_NS));
    out.sort_by_key(|m| (m.1, m.0));
    out
}

/// Writes the office bag to `path` (rosbag2 MCAP, zstd chunks, summary and indexes); returns
/// the number of messages.
pub fn write(path: &Path) -> Result<u64> {
    let topics = topics();
    let mut sink = McapSink::create(path, None)?;
    for t in &topics {
        sink.add_topic(t)?;
    }
    let msgs = messages();
    let n = msgs.len() as u64;
    for (topic, log_time, data) in msgs {
        sink.write(&RawMessage {
            topic: topics[topic].name.clone(),
            log_time,
            publish_time: log_time,
            data,
        })?;
    }
    sink.finish()
        .with_context(|| format!("{}: finishing the office bag", path.display()))?;
    Ok(n)
}
