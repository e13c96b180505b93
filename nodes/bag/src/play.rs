//! `bag play`: publish a bag over DDS like `ros2 bag play`.
//!
//! - One raw CDR writer per played topic ([`crate::rawdds`]), with the QoS the bag recorded
//!   (rosbag2's adaptation of the offered profiles: reliable only if every offer was, transient
//!   local only if every offer was), or the `--qos-profile-overrides-path` profile.
//! - Messages go out in log-time order; message k is due at
//!   `start + (t_k - t_first) / rate` on the monotonic clock (plus time spent paused). The
//!   player sleeps until 1 ms before that, then spins, so the error is the OS wake-up plus the
//!   write call; the summary reports its p50/p99/max.
//! - A reader thread fills a bounded queue (`--read-ahead-queue-size`) from the bag.
//! - `--clock HZ` publishes `/clock` (`rosgraph_msgs/msg/Clock`, best effort like rclcpp's
//!   ClockQoS) with the bag time, between messages at that rate; `--clock-topics-all` also
//!   publishes each message's log time on `/clock` just before the message (rosbag2's option).
//! - Space on a terminal pauses and resumes (`--disable-keyboard-controls` turns it off);
//!   Ctrl-C / SIGTERM stops.

// A driver, like the node runtime: it owns the wall and monotonic clocks.
#![allow(clippy::disallowed_methods)]

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use ste_rosbag::{Bag, BagMessage, Filter, QosProfile};

use crate::cli::PlayArgs;
use crate::rawdds::{self, RawCdr};
use crate::record::{load_qos_overrides, normalize_topic, stop_flag};

/// Parse `FROM:=TO` remaps.
pub fn parse_remaps(remaps: &[String]) -> anyhow::Result<BTreeMap<String, String>> {
    let mut m = BTreeMap::new();
    for r in remaps {
        let Some((from, to)) = r.split_once(":=") else {
            bail!("--remap `{r}`: expected FROM:=TO, e.g. /scan:=/scan_replay");
        };
        if from.is_empty() || to.is_empty() {
            bail!("--remap `{r}`: both FROM and TO must be topic names");
        }
        m.insert(normalize_topic(from), normalize_topic(to));
    }
    Ok(m)
}

/// rosbag2's player rule for several recorded offers: reliable only when all were, transient
/// local only when all were; history from the first offer.
pub fn adapt_offers(offers: &[QosProfile]) -> QosProfile {
    let mut q = offers.first().cloned().unwrap_or_default();
    if offers.iter().any(|o| o.reliability == "best_effort") {
        q.reliability = "best_effort".into();
    }
    if offers.iter().any(|o| o.durability != "transient_local") {
        q.durability = "volatile".into();
    }
    q
}

/// Timing errors of a run, in ns (actual publish minus scheduled time).
#[derive(Debug, Default, Clone)]
pub struct TimingStats {
    errors: Vec<i64>,
}

impl TimingStats {
    /// Add one error.
    pub fn push(&mut self, ns: i64) {
        self.errors.push(ns);
    }
    /// Count.
    pub fn len(&self) -> usize {
        self.errors.len()
    }
    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.errors.is_empty()
    }
    /// The q-quantile (0..=1) of the absolute error, ns (nearest rank).
    pub fn quantile(&self, q: f64) -> i64 {
        if self.errors.is_empty() {
            return 0;
        }
        let mut v: Vec<i64> = self.errors.iter().map(|e| e.abs()).collect();
        v.sort_unstable();
        let rank = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
        v[rank - 1]
    }
}

/// Pause state shared with the keyboard thread.
#[derive(Default)]
struct Pause {
    paused: AtomicBool,
}

/// Puts the terminal into non-canonical, no-echo mode for single key presses; restores it on
/// drop. Signals (Ctrl-C) still work since ISIG stays on.
struct RawTerminal {
    saved: rustix::termios::Termios,
}

impl RawTerminal {
    fn new() -> Option<RawTerminal> {
        let stdin = std::io::stdin();
        let saved = rustix::termios::tcgetattr(&stdin).ok()?;
        let mut t = saved.clone();
        t.local_modes
            .remove(rustix::termios::LocalModes::ICANON | rustix::termios::LocalModes::ECHO);
        rustix::termios::tcsetattr(&stdin, rustix::termios::OptionalActions::Now, &t).ok()?;
        Some(RawTerminal { saved })
    }
}

impl Drop for RawTerminal {
    fn drop(&mut self) {
        let _ = rustix::termios::tcsetattr(
            std::io::stdin(),
            rustix::termios::OptionalActions::Now,
            &self.saved,
        );
    }
}

fn keyboard(pause: Arc<Pause>) {
    use std::io::Read;
    let mut stdin = std::io::stdin();
    let mut b = [0u8; 1];
    while let Ok(1) = stdin.read(&mut b) {
        if b[0] == b' ' {
            let was = pause.paused.fetch_xor(true, Ordering::SeqCst);
            eprint!(
                "\r\x1b[2K{}",
                if was {
                    "resumed"
                } else {
                    "paused (space resumes)"
                }
            );
        }
    }
}

/// Sleep until `deadline`, the last millisecond by spinning.
fn wait_until(deadline: Instant) {
    loop {
        let now = Instant::now();
        if now >= deadline {
            return;
        }
        let left = deadline - now;
        if left > Duration::from_micros(1500) {
            std::thread::sleep(left - Duration::from_millis(1));
        } else {
            std::hint::spin_loop();
        }
    }
}

fn clock_cdr(ns: u64) -> Vec<u8> {
    let sec = i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX);
    let nanosec = (ns % 1_000_000_000) as u32;
    let mut v = vec![0, 1, 0, 0];
    v.extend(sec.to_le_bytes());
    v.extend(nanosec.to_le_bytes());
    v
}

struct Played {
    writer: rawdds::RawWriter,
    name: String,
}

/// Runs `bag play`.
pub fn run(a: &PlayArgs, out: &mut dyn std::io::Write) -> anyhow::Result<()> {
    if !(a.rate.is_finite() && a.rate > 0.0) {
        bail!("--rate {}: must be a positive number", a.rate);
    }
    if !(a.start_offset.is_finite() && a.start_offset >= 0.0) {
        bail!(
            "--start-offset {}: must be zero or more seconds",
            a.start_offset
        );
    }
    if let Some(hz) = a.clock
        && !(hz.is_finite() && hz > 0.0)
    {
        bail!("--clock {hz}: the rate must be a positive number of Hz");
    }
    let remaps = parse_remaps(&a.remap)?;
    let overrides = match &a.qos_profile_overrides_path {
        Some(p) => load_qos_overrides(p)?,
        None => BTreeMap::new(),
    };
    let bag = Bag::open(&a.bag).with_context(|| format!("opening {}", a.bag.display()))?;
    let info = bag.info().clone();
    let wanted: Vec<String> = a.topics.iter().map(|t| normalize_topic(t)).collect();
    for t in &wanted {
        if info.topic(t).is_none() {
            bail!(
                "--topics {t}: not in {} (its topics: {})",
                a.bag.display(),
                info.topics
                    .iter()
                    .map(|t| t.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
    }
    let dp = rawdds::participant()?;
    let mut writers: BTreeMap<String, Played> = BTreeMap::new();
    for t in &info.topics {
        if !wanted.is_empty() && !wanted.contains(&t.name) {
            continue;
        }
        let mut q = adapt_offers(&t.offered_qos_profiles);
        if let Some(o) = overrides.get(&t.name) {
            o.apply(&t.name, &mut q)?;
        }
        let name = remaps
            .get(&t.name)
            .cloned()
            .unwrap_or_else(|| t.name.clone());
        let type_name = ste_rosbag::schema::normalize_type_name(&t.type_name);
        let writer = rawdds::create_writer(&dp, &name, &type_name, &rawdds::writer_qos(&q, 100))?;
        tracing::info!(
            topic = t.name,
            as_ = name,
            reliability = q.reliability,
            durability = q.durability,
            "advertised"
        );
        writers.insert(t.name.clone(), Played { writer, name });
    }
    let clock = match a.clock.or(a.clock_topics_all.then_some(0.0)) {
        Some(_) => {
            // best effort as rosbag2's ClockQoS, but not depth 1: RustDDS sends a sample from
            // the writer's history after write() returns, so with depth 1 a /clock sample written
            // just before the next one (a message's time right after a periodic tick) was lost
            let q = QosProfile {
                history: "keep_last".into(),
                depth: 100,
                ..QosProfile::best_effort()
            };
            Some(rawdds::create_writer(
                &dp,
                "/clock",
                "rosgraph_msgs/msg/Clock",
                &rawdds::writer_qos(&q, 1),
            )?)
        }
        None => None,
    };
    let stop = stop_flag()?;
    let pause = Arc::new(Pause::default());
    let tty_in = std::io::IsTerminal::is_terminal(&std::io::stdin());
    let _raw = if tty_in && !a.disable_keyboard_controls {
        let r = RawTerminal::new();
        let p = Arc::clone(&pause);
        std::thread::spawn(move || keyboard(p));
        eprintln!("bag play: space pauses and resumes, Ctrl-C stops");
        r
    } else {
        None
    };
    if a.delay > 0.0 {
        std::thread::sleep(Duration::from_secs_f64(a.delay.min(3600.0)));
    }
    let first = info.start_ns + (a.start_offset * 1e9) as u64;
    let filter = Filter {
        topics: writers.keys().cloned().collect(),
        start_ns: Some(first),
        end_ns: None,
    };
    let mut stats = TimingStats::default();
    let mut played = 0u64;
    let tty = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let mut last_progress = Instant::now();
    'outer: loop {
        let (tx, rx) = std::sync::mpsc::sync_channel::<BagMessage>(
            usize::try_from(a.read_ahead_queue_size).unwrap_or(1000),
        );
        let path = a.bag.clone();
        let f = filter.clone();
        let reader = std::thread::spawn(move || -> anyhow::Result<()> {
            let bag = Bag::open(&path)?;
            for m in bag.messages(&f)? {
                if tx.send(m?).is_err() {
                    break;
                }
            }
            Ok(())
        });
        let mut origin: Option<(u64, Instant)> = None;
        let mut next_clock: Option<Instant> = None;
        let mut paused_since: Option<Instant> = None;
        // Time spent paused: everything after a pause moves later by it.
        let mut paused_total = Duration::ZERO;
        let clock_period = a.clock.map(|hz| Duration::from_secs_f64(1.0 / hz));
        for m in rx.iter() {
            let (t0, start) = *origin.get_or_insert((m.log_time_ns, Instant::now()));
            let offset = Duration::from_secs_f64((m.log_time_ns - t0) as f64 / 1e9 / a.rate);
            // Wait for the message's time, publishing /clock and honouring pause and stop.
            let mut due = start + paused_total + offset;
            loop {
                if stop.load(Ordering::Relaxed) {
                    break 'outer;
                }
                if pause.paused.load(Ordering::Relaxed) {
                    paused_since.get_or_insert_with(Instant::now);
                    std::thread::sleep(Duration::from_millis(10));
                    continue;
                }
                if let Some(since) = paused_since.take() {
                    paused_total += since.elapsed();
                    due = start + paused_total + offset;
                    next_clock = None;
                }
                let now = Instant::now();
                if let (Some(c), Some(period)) = (&clock, clock_period) {
                    let tick = *next_clock.get_or_insert(now);
                    if tick <= due {
                        wait_until(tick);
                        let played_for = Instant::now()
                            .saturating_duration_since(start + paused_total)
                            .as_secs_f64();
                        let mut bag_ns = t0 + (played_for * a.rate * 1e9) as u64;
                        if a.clock_topics_all {
                            // never past the next message's time: /clock stays monotonic
                            bag_ns = bag_ns.min(m.log_time_ns);
                        }
                        if let Err(e) = c.write(
                            RawCdr(clock_cdr(bag_ns)),
                            Some(rawdds::timestamp_from_ns(rawdds::now_ns())),
                        ) {
                            tracing::warn!(error = ?e, "publishing /clock failed");
                        }
                        next_clock = Some(tick + period);
                        continue;
                    }
                }
                if due.saturating_duration_since(now) > Duration::from_millis(20) {
                    // Sleep in steps so that pause, stop and /clock stay responsive.
                    std::thread::sleep(
                        (due.saturating_duration_since(now) - Duration::from_millis(15))
                            .min(Duration::from_millis(10)),
                    );
                    continue;
                }
                wait_until(due);
                break;
            }
            let Some(p) = writers.get(m.topic.as_ref()) else {
                continue;
            };
            if a.clock_topics_all
                && let Some(c) = &clock
                && let Err(e) = c.write(
                    RawCdr(clock_cdr(m.log_time_ns)),
                    // a source timestamp, as every rmw sends: a node under sim time times the
                    // message that follows by this sample (ste-node's ClockHistory)
                    Some(rawdds::timestamp_from_ns(rawdds::now_ns())),
                )
            {
                tracing::warn!(error = ?e, "publishing /clock failed");
            }
            let sent = Instant::now();
            if let Err(e) = p.writer.write(
                RawCdr(m.data),
                Some(rawdds::timestamp_from_ns(rawdds::now_ns())),
            ) {
                tracing::warn!(topic = p.name, error = ?e, "publish failed");
            }
            let err = if sent >= due {
                i64::try_from((sent - due).as_nanos()).unwrap_or(i64::MAX)
            } else {
                -i64::try_from((due - sent).as_nanos()).unwrap_or(i64::MAX)
            };
            stats.push(err);
            played += 1;
            if tty && last_progress.elapsed() >= Duration::from_millis(250) {
                last_progress = Instant::now();
                eprint!(
                    "\r\x1b[2Kplaying {}: {played} messages, bag time {:.1} s / {:.1} s{}",
                    a.bag.display(),
                    (m.log_time_ns - info.start_ns) as f64 / 1e9,
                    info.duration_ns as f64 / 1e9,
                    if pause.paused.load(Ordering::Relaxed) {
                        " [paused]"
                    } else {
                        ""
                    }
                );
            }
        }
        match reader.join() {
            Ok(r) => r?,
            Err(_) => bail!("the bag reader thread panicked"),
        }
        if !a.loop_ || stop.load(Ordering::Relaxed) {
            break;
        }
    }
    if tty {
        eprintln!();
    }
    report(out, &a.bag, played, &stats, a.json)
}

fn report(
    out: &mut dyn std::io::Write,
    bag: &Path,
    played: u64,
    stats: &TimingStats,
    json: bool,
) -> anyhow::Result<()> {
    let (p50, p99, max) = (
        stats.quantile(0.5),
        stats.quantile(0.99),
        stats.quantile(1.0),
    );
    if json {
        writeln!(
            out,
            "{}",
            serde_json::json!({
                "command": "play", "bag": bag.display().to_string(), "played": played,
                "timing_error_ns": {"p50": p50, "p99": p99, "max": max},
            })
        )?;
    } else {
        writeln!(
            out,
            "played {played} messages from {}; timing error p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
            bag.display(),
            p50 as f64 / 1e6,
            p99 as f64 / 1e6,
            max as f64 / 1e6
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn remaps_parse_and_explain_mistakes() {
        let m = parse_remaps(&["scan:=/scan_replay".into(), "/a:=b".into()]).unwrap();
        assert_eq!(m["/scan"], "/scan_replay");
        assert_eq!(m["/a"], "/b");
        let e = parse_remaps(&["/scan=/x".into()]).unwrap_err().to_string();
        assert!(e.contains("FROM:=TO"), "{e}");
        assert!(parse_remaps(&[":=/x".into()]).is_err());
    }

    #[test]
    fn offers_adapt_like_rosbag2() {
        let q = adapt_offers(&[QosProfile::transient_local(), QosProfile::default()]);
        assert_eq!(
            (q.reliability.as_str(), q.durability.as_str()),
            ("reliable", "volatile")
        );
        let q = adapt_offers(&[QosProfile::best_effort(), QosProfile::default()]);
        assert_eq!(q.reliability, "best_effort");
        let q = adapt_offers(&[QosProfile::transient_local()]);
        assert_eq!(q.durability, "transient_local");
    }

    #[test]
    fn quantiles_are_nearest_rank_of_absolute_errors() {
        let mut s = TimingStats::default();
        for e in 1..=100 {
            s.push(if e % 2 == 0 { e } else { -e });
        }
        assert_eq!(s.quantile(0.5), 50);
        assert_eq!(s.quantile(0.99), 99);
        assert_eq!(s.quantile(1.0), 100);
        assert_eq!(TimingStats::default().quantile(0.99), 0);
    }

    #[test]
    fn clock_is_rosgraph_clock_cdr() {
        assert_eq!(
            clock_cdr(1_700_000_000_123_456_789),
            ste_msgs::try_to_cdr(&ste_msgs::rosgraph_msgs::Clock {
                clock: ste_msgs::builtin_interfaces::Time {
                    sec: 1_700_000_000,
                    nanosec: 123_456_789
                }
            })
            .unwrap()
        );
    }
}
