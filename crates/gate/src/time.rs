//! Time as the core sees it: integer nanoseconds on the clock the transport chose (system time live,
//! `log_time` in replay). Integer so that replay is bit-for-bit deterministic.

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
    /// `self - earlier` in seconds (negative if `earlier` is later).
    pub fn secs_since(self, earlier: Time) -> f64 {
        (self.0.saturating_sub(earlier.0)) as f64 * 1e-9
    }
    /// `self + s` seconds.
    pub fn add_secs(self, s: f64) -> Time {
        Time(self.0.saturating_add((s * 1e9).round() as i64))
    }
}
