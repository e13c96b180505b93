//! `builtin_interfaces`: [`Time`] and [`Duration`] (from ros2/rcl_interfaces).

use serde::{Deserialize, Serialize};

/// `builtin_interfaces/msg/Time`: a point in ROS time.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default, Serialize, Deserialize,
)]
pub struct Time {
    /// Seconds, any int32 value.
    pub sec: i32,
    /// Nanoseconds in [0, 1e9), added to `sec`.
    pub nanosec: u32,
}

impl Time {
    /// Builds a time from nanoseconds since the epoch (floor division: -1 ns is {-1, 999999999}).
    /// Values outside the int32 seconds range saturate.
    pub fn from_nanos(ns: i64) -> Self {
        let sec = ns.div_euclid(1_000_000_000);
        let nanosec = ns.rem_euclid(1_000_000_000) as u32;
        match i32::try_from(sec) {
            Ok(sec) => Self { sec, nanosec },
            Err(_) if sec < 0 => Self {
                sec: i32::MIN,
                nanosec: 0,
            },
            Err(_) => Self {
                sec: i32::MAX,
                nanosec: 999_999_999,
            },
        }
    }

    /// Nanoseconds since the epoch.
    pub fn as_nanos(self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }
}

/// `builtin_interfaces/msg/Duration`: a signed span of ROS time.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default, Serialize, Deserialize,
)]
pub struct Duration {
    /// Seconds, any int32 value.
    pub sec: i32,
    /// Nanoseconds in [0, 1e9), added to `sec`.
    pub nanosec: u32,
}

impl Duration {
    /// Builds a duration from nanoseconds (floor division, saturating like [`Time::from_nanos`]).
    pub fn from_nanos(ns: i64) -> Self {
        let t = Time::from_nanos(ns);
        Self {
            sec: t.sec,
            nanosec: t.nanosec,
        }
    }

    /// Total nanoseconds.
    pub fn as_nanos(self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }
}

crate::ros_message!(Time, "builtin_interfaces");
crate::ros_message!(Duration, "builtin_interfaces");
