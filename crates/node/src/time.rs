//! Time as a core sees it: integer nanoseconds on the clock the transport chose (the system clock
//! live, `/clock` under `use_sim_time`, the log time in replay). Integer, so that replay is
//! bit-for-bit deterministic.

/// A point in time, nanoseconds since the epoch of the driving clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Time(pub i64);

impl Time {
    /// From nanoseconds.
    pub const fn from_nanos(ns: i64) -> Self {
        Time(ns)
    }
    /// From seconds (rounded to the nearest nanosecond; saturating).
    pub fn from_secs_f64(s: f64) -> Self {
        Time((s * 1e9).round() as i64)
    }
    /// Nanoseconds.
    pub const fn nanos(self) -> i64 {
        self.0
    }
    /// Seconds as f64.
    pub fn as_secs_f64(self) -> f64 {
        self.0 as f64 * 1e-9
    }
    /// `self + d` (saturating).
    pub fn after(self, d: std::time::Duration) -> Time {
        Time(
            self.0
                .saturating_add(i64::try_from(d.as_nanos()).unwrap_or(i64::MAX)),
        )
    }
    /// As `builtin_interfaces/Time`.
    pub fn to_msg(self) -> ste_msgs::builtin_interfaces::Time {
        crate::dds::ros_time(self.0)
    }
}
