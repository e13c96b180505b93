//! Bag information: storage, time range, topics with types, counts, QoS and definitions.

use std::path::PathBuf;

/// The storage plugin of a bag file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StorageId {
    /// MCAP (`.mcap`), also zstd file-compressed (`.mcap.zstd`).
    Mcap,
    /// sqlite3 (`.db3`).
    Sqlite3,
}

impl StorageId {
    /// rosbag2's storage identifier: `mcap` or `sqlite3`.
    pub fn as_str(self) -> &'static str {
        match self {
            StorageId::Mcap => "mcap",
            StorageId::Sqlite3 => "sqlite3",
        }
    }
}

impl std::fmt::Display for StorageId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A QoS duration (`sec`, `nsec`); rosbag2 writes "infinite" as 9223372036 s 854775807 ns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct QosDuration {
    /// Seconds.
    pub sec: i64,
    /// Nanoseconds.
    pub nsec: i64,
}

impl QosDuration {
    /// rosbag2's "infinite" duration.
    pub const INFINITE: QosDuration = QosDuration {
        sec: 9_223_372_036,
        nsec: 854_775_807,
    };
    /// Zero (rmw's "default").
    pub const ZERO: QosDuration = QosDuration { sec: 0, nsec: 0 };
}

/// One offered QoS profile of a topic, as rosbag2 stores it. Enumerations are normalized to
/// rosbag2's (Jazzy) names: `keep_last`/`keep_all`/`system_default`/`unknown`,
/// `reliable`/`best_effort`, `volatile`/`transient_local`, `automatic`/`manual_by_topic`, even
/// when the bag stores the older numeric form.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct QosProfile {
    /// History policy.
    pub history: String,
    /// History depth.
    pub depth: u64,
    /// Reliability policy.
    pub reliability: String,
    /// Durability policy.
    pub durability: String,
    /// Deadline.
    pub deadline: QosDuration,
    /// Lifespan.
    pub lifespan: QosDuration,
    /// Liveliness policy.
    pub liveliness: String,
    /// Liveliness lease duration.
    pub liveliness_lease_duration: QosDuration,
    /// Whether ROS namespace conventions are avoided.
    pub avoid_ros_namespace_conventions: bool,
}

impl Default for QosProfile {
    /// What rosbag2 (Jazzy) records for a reliable, volatile publisher.
    fn default() -> Self {
        QosProfile {
            history: "unknown".into(),
            depth: 0,
            reliability: "reliable".into(),
            durability: "volatile".into(),
            deadline: QosDuration::INFINITE,
            lifespan: QosDuration::INFINITE,
            liveliness: "automatic".into(),
            liveliness_lease_duration: QosDuration::INFINITE,
            avoid_ros_namespace_conventions: false,
        }
    }
}

impl QosProfile {
    /// A best-effort profile (sensor data).
    pub fn best_effort() -> Self {
        QosProfile {
            reliability: "best_effort".into(),
            ..Default::default()
        }
    }
    /// A reliable, transient-local profile (latched topics such as `/map`, `/tf_static`).
    pub fn transient_local() -> Self {
        QosProfile {
            durability: "transient_local".into(),
            ..Default::default()
        }
    }
}

/// The message definition of a topic's type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Definition {
    /// Encoding: `ros2msg` (also `ros2idl` when a bag stores IDL, which is not decoded here).
    pub encoding: String,
    /// The schema text.
    pub text: String,
    /// True when the text came from the bag; false when it came from ste-msgs' known types.
    pub from_bag: bool,
}

/// One topic of a bag.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicInfo {
    /// Topic name (`/scan`).
    pub name: String,
    /// Type name as stored in the bag (`sensor_msgs/msg/LaserScan`, or old `sensor_msgs/LaserScan`).
    pub type_name: String,
    /// Serialization format / MCAP message encoding (`cdr`).
    pub serialization_format: String,
    /// Number of messages.
    pub message_count: u64,
    /// Offered QoS profiles (parsed).
    pub offered_qos_profiles: Vec<QosProfile>,
    /// The offered QoS profiles as stored (YAML text; empty when absent).
    pub offered_qos_yaml: String,
    /// `RIHS01_...` type hash when stored.
    pub type_description_hash: Option<String>,
    /// The definition (schema), from the bag or else from ste-msgs.
    pub definition: Option<Definition>,
}

/// What a bag holds (what `ros2 bag info` shows).
#[derive(Debug, Clone, PartialEq)]
pub struct BagInfo {
    /// The path that was opened.
    pub path: PathBuf,
    /// Storage plugin.
    pub storage: StorageId,
    /// The storage files, in order.
    pub files: Vec<PathBuf>,
    /// Log time of the first message (ns since epoch; 0 for an empty bag).
    pub start_ns: u64,
    /// Log time of the last message (ns; 0 for an empty bag).
    pub end_ns: u64,
    /// `end_ns - start_ns`.
    pub duration_ns: u64,
    /// Total number of messages.
    pub message_count: u64,
    /// Topics, sorted by name.
    pub topics: Vec<TopicInfo>,
    /// ROS distribution named by the bag's metadata, if any.
    pub ros_distro: Option<String>,
    /// rosbag2 compression format / mode from metadata (`zstd` / `FILE` or `MESSAGE`), if any.
    pub compression: Option<(String, String)>,
}

impl BagInfo {
    /// A topic by name.
    pub fn topic(&self, name: &str) -> Option<&TopicInfo> {
        self.topics.iter().find(|t| t.name == name)
    }
}

fn enum_name(v: &serde_yaml_ng::Value, names: &[&str]) -> String {
    match v {
        serde_yaml_ng::Value::Number(n) => n
            .as_u64()
            .and_then(|i| names.get(i as usize))
            .map_or_else(|| "unknown".to_string(), |s| s.to_string()),
        serde_yaml_ng::Value::String(s) => s.clone(),
        _ => "unknown".into(),
    }
}

fn duration(v: Option<&serde_yaml_ng::Value>) -> QosDuration {
    let get = |k: &str| {
        v.and_then(|d| d.get(k))
            .and_then(serde_yaml_ng::Value::as_i64)
            .unwrap_or(0)
    };
    QosDuration {
        sec: get("sec"),
        nsec: get("nsec"),
    }
}

/// Parse offered QoS profiles from rosbag2 YAML (a list, possibly given as a YAML string).
pub fn parse_qos_profiles(v: &serde_yaml_ng::Value) -> Result<Vec<QosProfile>, String> {
    let owned;
    let v = match v {
        serde_yaml_ng::Value::String(s) if s.trim().is_empty() => return Ok(Vec::new()),
        serde_yaml_ng::Value::String(s) => {
            owned = crate::yaml::from_str(s).map_err(|e| e.to_string())?;
            &owned
        }
        serde_yaml_ng::Value::Null => return Ok(Vec::new()),
        other => other,
    };
    let seq = v
        .as_sequence()
        .ok_or("offered_qos_profiles is not a list")?;
    const HISTORY: &[&str] = &["system_default", "keep_last", "keep_all", "unknown"];
    const RELIABILITY: &[&str] = &["system_default", "reliable", "best_effort", "unknown"];
    const DURABILITY: &[&str] = &["system_default", "transient_local", "volatile", "unknown"];
    const LIVELINESS: &[&str] = &[
        "system_default",
        "automatic",
        "manual_by_node",
        "manual_by_topic",
        "unknown",
    ];
    seq.iter()
        .map(|p| {
            if !p.is_mapping() {
                return Err("a QoS profile is not a mapping".to_string());
            }
            let g = |k: &str| p.get(k).cloned().unwrap_or(serde_yaml_ng::Value::Null);
            Ok(QosProfile {
                history: enum_name(&g("history"), HISTORY),
                depth: g("depth").as_u64().unwrap_or(0),
                reliability: enum_name(&g("reliability"), RELIABILITY),
                durability: enum_name(&g("durability"), DURABILITY),
                deadline: duration(p.get("deadline")),
                lifespan: duration(p.get("lifespan")),
                liveliness: enum_name(&g("liveliness"), LIVELINESS),
                liveliness_lease_duration: duration(p.get("liveliness_lease_duration")),
                avoid_ros_namespace_conventions: g("avoid_ros_namespace_conventions")
                    .as_bool()
                    .unwrap_or(false),
            })
        })
        .collect()
}

fn push_duration(out: &mut String, indent: &str, name: &str, d: QosDuration) {
    out.push_str(&format!(
        "{indent}{name}:\n{indent}  sec: {}\n{indent}  nsec: {}\n",
        d.sec, d.nsec
    ));
}

/// Write QoS profiles as rosbag2 (Jazzy) writes them into MCAP channel metadata and
/// `metadata.yaml`, each line prefixed by `indent` (no trailing newline). An empty list is `[]`.
pub fn qos_profiles_yaml(profiles: &[QosProfile], indent: &str) -> String {
    if profiles.is_empty() {
        return format!("{indent}[]");
    }
    let mut out = String::new();
    for p in profiles {
        let i2 = format!("{indent}  ");
        out.push_str(&format!("{indent}- history: {}\n", p.history));
        out.push_str(&format!("{i2}depth: {}\n", p.depth));
        out.push_str(&format!("{i2}reliability: {}\n", p.reliability));
        out.push_str(&format!("{i2}durability: {}\n", p.durability));
        push_duration(&mut out, &i2, "deadline", p.deadline);
        push_duration(&mut out, &i2, "lifespan", p.lifespan);
        out.push_str(&format!("{i2}liveliness: {}\n", p.liveliness));
        push_duration(
            &mut out,
            &i2,
            "liveliness_lease_duration",
            p.liveliness_lease_duration,
        );
        out.push_str(&format!(
            "{i2}avoid_ros_namespace_conventions: {}\n",
            p.avoid_ros_namespace_conventions
        ));
    }
    out.pop();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn qos_round_trip_and_numeric() {
        let p = vec![QosProfile::default(), QosProfile::best_effort()];
        let y = qos_profiles_yaml(&p, "");
        let back = parse_qos_profiles(&serde_yaml_ng::Value::String(y.clone())).unwrap();
        assert_eq!(back, p);
        assert!(y.starts_with("- history: unknown\n  depth: 0\n  reliability: reliable\n"));
        let old = "- history: 3\n  depth: 4\n  reliability: 1\n  durability: 1\n  deadline:\n    sec: 0\n    nsec: 0\n  lifespan:\n    sec: 0\n    nsec: 0\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n  avoid_ros_namespace_conventions: false";
        let q = parse_qos_profiles(&serde_yaml_ng::Value::String(old.into())).unwrap();
        assert_eq!(q[0].history, "unknown");
        assert_eq!(q[0].reliability, "reliable");
        assert_eq!(q[0].durability, "transient_local");
        assert_eq!(q[0].depth, 4);
    }
}
