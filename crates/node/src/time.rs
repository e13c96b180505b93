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

/// The system clock, nanoseconds since the Unix epoch (the clock DDS source timestamps use).
#[allow(clippy::disallowed_methods)] // the live transport's own clock, never a core's
pub(crate) fn wall_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}

/// Under `use_sim_time`: which `/clock` value was current when a message was published. Each
/// `/clock` sample is kept with its DDS source timestamp (the publisher's system clock), so that
/// a message is timed by the clock sample its publisher sent before it, not by whichever samples
/// happened to arrive first: DDS keeps no order across topics, and a reliable sample can arrive
/// after a best-effort one published later (a player publishing each message's log time on
/// `/clock` just before the message, `bag play --clock`, then means exactly the log time).
#[derive(Debug, Default)]
pub struct ClockHistory {
    /// (source timestamp, clock value), ordered by source timestamp.
    samples: std::collections::VecDeque<(i64, i64)>,
}

impl ClockHistory {
    /// How far back samples are kept, by source timestamp (ns): far more than any reordering
    /// window, little memory (a few thousand samples at a player's rates).
    const KEEP_NS: i64 = 2_000_000_000;

    /// Record a `/clock` sample published at `source_ns` (system clock) with value `clock_ns`.
    pub fn push(&mut self, source_ns: i64, clock_ns: i64) {
        let at = self.samples.partition_point(|&(s, _)| s <= source_ns);
        self.samples.insert(at, (source_ns, clock_ns));
        let newest = self.samples.back().map_or(source_ns, |&(s, _)| s);
        // keep one sample older than the window, so that `at` still answers for its start
        while self.samples.len() > 1 && self.samples[1].0 < newest - Self::KEEP_NS {
            self.samples.pop_front();
        }
    }

    /// The clock value of the newest sample published at or before `source_ns`; `None` when
    /// none was (the message came before the first `/clock`, or the history is empty).
    pub fn at(&self, source_ns: i64) -> Option<i64> {
        let n = self.samples.partition_point(|&(s, _)| s <= source_ns);
        n.checked_sub(1).map(|i| self.samples[i].1)
    }
}

#[cfg(test)]
mod tests {
    use super::ClockHistory;

    #[test]
    fn a_message_gets_the_clock_its_publisher_sent_before_it() {
        let mut h = ClockHistory::default();
        assert_eq!(h.at(5), None);
        h.push(100, 1_000);
        h.push(300, 3_000);
        h.push(200, 2_000); // arrived late: still ordered by source time
        assert_eq!(h.at(99), None);
        assert_eq!(h.at(100), Some(1_000));
        assert_eq!(h.at(250), Some(2_000));
        assert_eq!(h.at(10_000), Some(3_000));
    }

    #[test]
    fn old_samples_are_dropped_but_the_window_start_still_answers() {
        let mut h = ClockHistory::default();
        let s = 1_000_000_000;
        for i in 0..100 {
            h.push(i * s / 10, i); // 10 s of samples at 10 Hz
        }
        assert!(h.samples.len() <= 22, "{} samples kept", h.samples.len());
        assert_eq!(h.at(99 * s / 10), Some(99));
        assert_eq!(h.at(99 * s / 10 - ClockHistory::KEEP_NS), Some(79));
    }
}
