//! QoS presets after REP-2003 and the Leo's drivers, overridable per topic by parameter.
//!
//! Overrides follow ROS 2's `qos_overrides` parameter names:
//! `qos_overrides./scan.subscription.reliability: reliable | best_effort`,
//! `...durability: volatile | transient_local`, `...history: keep_last | keep_all`,
//! `...depth: N` (`publisher` instead of `subscription` for writers).

use ros2_client::QosProfile;

use crate::params::{ParamStore, ParamValue, QOS_PREFIX};

/// A QoS preset.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QosPreset {
    /// Sensor data (REP-2003, the YDLIDAR's SensorDataQoS): best effort, volatile, keep last 5.
    SensorData,
    /// Commands and state: reliable, volatile, keep last 10.
    Commands,
    /// Latched (maps, static config): reliable, transient local, keep last 1.
    Latched,
}

/// A resolved QoS (what the DDS entity gets).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Reliable (else best effort).
    pub reliable: bool,
    /// Transient local (else volatile).
    pub transient_local: bool,
    /// Keep last `depth` (None: keep all).
    pub depth: Option<i32>,
}

impl QosPreset {
    /// The preset's values.
    pub fn qos(self) -> Qos {
        match self {
            Self::SensorData => Qos {
                reliable: false,
                transient_local: false,
                depth: Some(5),
            },
            Self::Commands => Qos {
                reliable: true,
                transient_local: false,
                depth: Some(10),
            },
            Self::Latched => Qos {
                reliable: true,
                transient_local: true,
                depth: Some(1),
            },
        }
    }
}

/// Entity direction, for the override key.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// A writer.
    Publisher,
    /// A reader.
    Subscription,
}

/// Errors in `qos_overrides.*` parameters.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("parameter `{key}`: {msg}")]
pub struct QosError {
    /// The parameter.
    pub key: String,
    /// What was expected.
    pub msg: String,
}

impl Qos {
    /// Apply `qos_overrides.<topic>.<publisher|subscription>.*` from the parameters.
    pub fn with_overrides(
        mut self,
        params: &ParamStore,
        topic: &str,
        dir: Direction,
    ) -> Result<Self, QosError> {
        let d = match dir {
            Direction::Publisher => "publisher",
            Direction::Subscription => "subscription",
        };
        let base = format!("{QOS_PREFIX}{topic}.{d}.");
        for name in params.names().filter(|n| n.starts_with(&base)) {
            let key = &name[base.len()..];
            let v = params.get(name).cloned();
            let err = |msg: &str| QosError {
                key: name.to_string(),
                msg: msg.to_string(),
            };
            match (key, v) {
                ("reliability", Some(ParamValue::String(s))) => match s.as_str() {
                    "reliable" => self.reliable = true,
                    "best_effort" => self.reliable = false,
                    _ => return Err(err("expected reliable or best_effort")),
                },
                ("durability", Some(ParamValue::String(s))) => match s.as_str() {
                    "transient_local" => self.transient_local = true,
                    "volatile" => self.transient_local = false,
                    _ => return Err(err("expected volatile or transient_local")),
                },
                ("history", Some(ParamValue::String(s))) => match s.as_str() {
                    "keep_all" => self.depth = None,
                    "keep_last" => self.depth = Some(self.depth.unwrap_or(10)),
                    _ => return Err(err("expected keep_last or keep_all")),
                },
                ("depth", Some(ParamValue::Integer(n))) => {
                    let n = i32::try_from(n)
                        .ok()
                        .filter(|n| *n >= 1)
                        .ok_or_else(|| err("expected an integer >= 1"))?;
                    self.depth = Some(n);
                }
                _ => {
                    return Err(err(
                        "expected reliability, durability, history (strings) or depth (integer)",
                    ));
                }
            }
        }
        Ok(self)
    }

    /// As a ros2-client QoS profile.
    pub fn profile(&self) -> QosProfile {
        use ros2_client::qos::{Durability, History, Reliability, WhenFull};
        QosProfile {
            reliability: if self.reliable {
                Reliability::Reliable {
                    when_full: WhenFull::DEFAULT,
                }
            } else {
                Reliability::BestEffort
            },
            durability: if self.transient_local {
                Durability::TransientLocal
            } else {
                Durability::Volatile
            },
            history: match self.depth {
                Some(depth) => History::KeepLast {
                    depth: usize::try_from(depth).unwrap_or(1),
                },
                None => History::KeepAll,
            },
            ..QosProfile::subscription_default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::args::RosArgs;

    #[test]
    fn presets() {
        assert_eq!(
            QosPreset::SensorData.qos(),
            Qos {
                reliable: false,
                transient_local: false,
                depth: Some(5)
            }
        );
        assert_eq!(
            QosPreset::Commands.qos(),
            Qos {
                reliable: true,
                transient_local: false,
                depth: Some(10)
            }
        );
        assert!(QosPreset::Latched.qos().transient_local);
    }

    #[test]
    fn overrides() {
        let args = RosArgs::parse([
            "--ros-args",
            "-p",
            "qos_overrides./scan.subscription.reliability:=reliable",
            "-p",
            "qos_overrides./scan.subscription.depth:=1",
            "-p",
            "qos_overrides./map.publisher.durability:=bogus",
        ])
        .expect("args");
        let p = ParamStore::load(vec![], &args, "/n").expect("load");
        let q = QosPreset::SensorData
            .qos()
            .with_overrides(&p, "/scan", Direction::Subscription)
            .expect("ok");
        assert_eq!(
            q,
            Qos {
                reliable: true,
                transient_local: false,
                depth: Some(1)
            }
        );
        let q = QosPreset::SensorData
            .qos()
            .with_overrides(&p, "/scan", Direction::Publisher)
            .expect("ok");
        assert_eq!(q, QosPreset::SensorData.qos());
        assert!(
            QosPreset::Latched
                .qos()
                .with_overrides(&p, "/map", Direction::Publisher)
                .is_err()
        );
    }
}
