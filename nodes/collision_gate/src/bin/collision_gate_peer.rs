//! `collision_gate_peer`: the gate's test and benchmark peer (not part of the robot's graph).
//!
//! - `collision_gate_peer intents <service> <velocity|heartbeat> <n> <period_ms> [linear angular]`:
//!   an iceoryx2 navigator stand-in: prints `READY`, sends `n` [`NavigatorIntent`]s (0: forever)
//!   every `period_ms`, prints `DONE`, then stays alive and silent until killed.
//! - `collision_gate_peer bench <collision_gate binary> <params file> [samples] [beams]`: starts the
//!   gate (TwistStamped output, acceleration limit lifted so each output is the decision of one
//!   input) and measures, one sample in flight at a time, `/scan` in → `/cmd_vel` out (each scan
//!   alternates between clear and an obstacle that needs braking, so the first output with the
//!   expected value is that scan's) and `/cmd_vel_nav` in → `/cmd_vel` out (alternating 0.1 and
//!   0.2 m/s); baseline in the same run: a Twist round trip through `collision_gate_peer echo`.
//!   Prints a markdown table. Run every process inside one private network namespace.
//! - `collision_gate_peer echo`: echoes `bench_ping` (Twist) to `bench_pong`.
#![allow(clippy::disallowed_methods)] // a test peer and benchmark: it owns wall clocks

use std::io::Write;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result, bail};
use collision_gate::intent::NavigatorIntent;
use futures::FutureExt;
use ste_msgs::geometry_msgs::{Twist, TwistStamped};
use ste_msgs::sensor_msgs::LaserScan;
use ste_node::shm::ShmSender;
use ste_node::{QosPreset, RosArgs, RosNode, Subscription};

fn wall_ns() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}

fn say(line: &str) {
    println!("{line}");
    let _ = std::io::stdout().flush();
}

fn intents(prog: &[String]) -> Result<()> {
    let service = prog.get(1).context("service name")?;
    let kind = prog.get(2).map_or("velocity", String::as_str);
    let n: u64 = prog.get(3).map_or(Ok(0), |s| s.parse()).context("count")?;
    let period: u64 = prog
        .get(4)
        .map_or(Ok(50), |s| s.parse())
        .context("period_ms")?;
    let lin: f64 = prog
        .get(5)
        .map_or(Ok(0.15), |s| s.parse())
        .context("linear")?;
    let ang: f64 = prog
        .get(6)
        .map_or(Ok(0.05), |s| s.parse())
        .context("angular")?;
    let tx = ShmSender::<NavigatorIntent>::new(service)?;
    say("READY");
    let mut seq = 0u64;
    while n == 0 || seq < n {
        let m = match kind {
            "velocity" => NavigatorIntent::velocity(wall_ns(), seq, lin, ang),
            "heartbeat" => NavigatorIntent::heartbeat(wall_ns(), seq),
            k => bail!("kind `{k}`: expected velocity or heartbeat"),
        };
        tx.send(m)?;
        seq += 1;
        std::thread::sleep(Duration::from_millis(period));
    }
    say("DONE");
    loop {
        std::thread::sleep(Duration::from_secs(1));
    }
}

fn echo(args: RosArgs) -> Result<()> {
    let mut node = RosNode::new("gate_bench_echo", "/", vec![], args)?;
    let sub = node.subscription::<Twist>("bench_ping", QosPreset::Commands)?;
    let publ = node.publisher::<Twist>("bench_pong", QosPreset::Commands)?;
    node.start()?;
    say("READY");
    smol::block_on(async {
        loop {
            let m = sub.next().await;
            let _ = publ.publish(m);
        }
    })
}

/// Latencies in µs of one measured path.
struct Stats {
    name: String,
    us: Vec<f64>,
    lost: usize,
}

impl Stats {
    fn new(name: &str) -> Self {
        Self {
            name: name.into(),
            us: Vec::new(),
            lost: 0,
        }
    }
    fn row(&mut self) -> String {
        self.us.sort_by(f64::total_cmp);
        if self.us.is_empty() {
            return format!("| {} | 0 | - | - | - | - | {} |", self.name, self.lost);
        }
        let q = |p: f64| self.us[((self.us.len() - 1) as f64 * p).round() as usize];
        let mean = self.us.iter().sum::<f64>() / self.us.len() as f64;
        format!(
            "| {} | {} | {:.0} | {:.0} | {:.0} | {:.0} | {} |",
            self.name,
            self.us.len(),
            q(0.5),
            q(0.99),
            mean,
            q(1.0),
            self.lost
        )
    }
    fn p99(&mut self) -> f64 {
        self.us.sort_by(f64::total_cmp);
        self.us
            .get(((self.us.len().max(1) - 1) as f64 * 0.99).round() as usize)
            .copied()
            .unwrap_or(f64::INFINITY)
    }
}

/// A 720-beam (or `beams`) scan like the Leo's: a room at 2.5 m, optionally an obstacle straight
/// ahead 0.195 m from the laser (0.08 m in front of the padded footprint: outside it, but closer
/// than the braking distance at 0.2 m/s).
fn scan(beams: usize, obstacle: bool, seq: u32) -> LaserScan {
    let (amin, amax) = (-1.85f32, 1.85f32);
    let inc = (amax - amin) / (beams as f32 - 1.0);
    let mut m = LaserScan {
        angle_min: amin,
        angle_max: amax,
        angle_increment: inc,
        scan_time: 0.1,
        range_min: 0.01,
        range_max: 64.0,
        ranges: (0..beams)
            .map(|i| {
                let a = amin + i as f32 * inc;
                if obstacle && a.abs() < 0.2 {
                    0.195
                } else {
                    2.5
                }
            })
            .collect(),
        ..Default::default()
    };
    m.header.frame_id = "laser_frame".into();
    m.header.stamp.sec = 1_000 + (seq as i32);
    m.header.stamp.nanosec = seq;
    m
}

fn twist(v: f64) -> Twist {
    let mut t = Twist::default();
    t.linear.x = v;
    t
}

fn stamped(v: f64) -> TwistStamped {
    let mut t = TwistStamped::default();
    t.header.frame_id = "base_link".into();
    t.twist = twist(v);
    t
}

/// Wait up to `limit` for a message satisfying `f`.
fn wait_for<M: ste_msgs::RosMessage>(
    sub: &Subscription<M>,
    limit: Duration,
    mut f: impl FnMut(&M) -> bool,
) -> Option<M> {
    smol::block_on(async {
        let deadline = smol::Timer::after(limit).fuse();
        futures::pin_mut!(deadline);
        loop {
            futures::select! {
                m = sub.next().fuse() => if f(&m) { return Some(m) },
                _ = deadline => return None,
            }
        }
    })
}

struct Kill(Child);
impl Drop for Kill {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The 1-minute load average (`/proc/loadavg`), for the record.
fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().map(str::to_string))
        .unwrap_or_else(|| "?".into())
}

fn bench(args: RosArgs) -> Result<()> {
    let load_start = load_average();
    let prog = args.program.clone();
    let gate_bin = prog.get(1).context("collision_gate binary")?;
    let params = prog.get(2).context("params file")?;
    let n: usize = prog
        .get(3)
        .map_or(Ok(1000), |s| s.parse())
        .context("samples")?;
    let beams: usize = prog
        .get(4)
        .map_or(Ok(720), |s| s.parse())
        .context("beams")?;
    // the intent receiver stays open, on a service of this run: shared memory is not private to
    // a network namespace, and a navigator running beside the benchmark would steer its gate
    let service = format!(
        "navigator_intent_service:=ste_vln/bench_{}",
        std::process::id()
    );
    let gate = Kill(
        Command::new(gate_bin)
            .args([
                "--ros-args",
                "--params-file",
                params,
                "-p",
                "enable_stamped_cmd_vel:=true",
                "-p",
                "max_accel:=[1000000.0, 0.0, 1000000.0]",
                "-p",
                &service,
                "--log-level",
                "error",
            ])
            .stdin(Stdio::null())
            .spawn()
            .with_context(|| format!("starting {gate_bin}"))?,
    );
    let me = std::env::current_exe().context("own path")?;
    let _echo = Kill(
        Command::new(&me)
            .arg("echo")
            .stdout(Stdio::null())
            .spawn()
            .context("starting the echo peer")?,
    );
    let mut node = RosNode::new("gate_bench", "/", vec![], args)?;
    let scan_pub = node.publisher::<LaserScan>("scan", QosPreset::SensorData)?;
    // enable_stamped_cmd_vel types both ends (Nav2 Jazzy): TwistStamped in as well as out
    let cmd_pub = node.publisher::<TwistStamped>("cmd_vel_nav", QosPreset::Commands)?;
    let out = node.subscription::<TwistStamped>("cmd_vel", QosPreset::Commands)?;
    let ping = node.publisher::<Twist>("bench_ping", QosPreset::Commands)?;
    let pong = node.subscription::<Twist>("bench_pong", QosPreset::Commands)?;
    node.start()?;
    let t0 = Instant::now();
    while scan_pub.subscription_count(&node) == 0
        || cmd_pub.subscription_count(&node) == 0
        || ping.subscription_count(&node) == 0
    {
        if t0.elapsed() > Duration::from_secs(30) {
            bail!("the gate or the echo peer did not match within 30 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    // warm up: drive at 0.2 m/s with a clear scan
    let mut seq = 0u32;
    loop {
        seq += 1;
        scan_pub.publish(scan(beams, false, seq))?;
        cmd_pub.publish(stamped(0.2))?;
        if wait_for(&out, Duration::from_millis(50), |m| m.twist.linear.x == 0.2).is_some() {
            break;
        }
        if t0.elapsed() > Duration::from_secs(30) {
            bail!("no 0.2 m/s /cmd_vel from the gate within 30 s");
        }
    }
    std::thread::sleep(Duration::from_millis(300));
    let drain = |s: &Subscription<TwistStamped>| while s.try_take().is_some() {};
    let limit = Duration::from_secs(1);

    let mut scan_total = Stats::new(&format!("`/scan` ({beams} beams) → `/cmd_vel`"));
    let mut scan_in = Stats::new("… of which `/scan` publish → gate decision");
    let mut scan_out = Stats::new("… of which gate decision → `/cmd_vel` received");
    let mut last_cmd = Instant::now();
    for i in 0..n + 50 {
        if last_cmd.elapsed() > Duration::from_millis(100) {
            cmd_pub.publish(stamped(0.2))?;
            last_cmd = Instant::now();
            std::thread::sleep(Duration::from_millis(2));
        }
        drain(&out);
        let obstacle = i % 2 == 0;
        seq += 1;
        let m = scan(beams, obstacle, seq);
        let (w, t) = (wall_ns(), Instant::now());
        scan_pub.publish(m)?;
        let got = wait_for(&out, limit, |o| (o.twist.linear.x == 0.0) == obstacle);
        let (dt, w_rx) = (t.elapsed(), wall_ns());
        if i < 50 {
            continue;
        }
        match got {
            Some(o) => {
                let decided = i64::from(o.header.stamp.sec) * 1_000_000_000
                    + i64::from(o.header.stamp.nanosec);
                scan_total.us.push(dt.as_secs_f64() * 1e6);
                scan_in.us.push((decided - w) as f64 / 1e3);
                scan_out.us.push((w_rx - decided) as f64 / 1e3);
            }
            None => scan_total.lost += 1,
        }
        std::thread::sleep(Duration::from_millis(1));
    }

    let mut cmd_total = Stats::new("`/cmd_vel_nav` → `/cmd_vel`");
    let mut last_scan = Instant::now();
    for i in 0..n + 50 {
        if last_scan.elapsed() > Duration::from_millis(100) {
            seq += 1;
            scan_pub.publish(scan(beams, false, seq))?;
            last_scan = Instant::now();
            std::thread::sleep(Duration::from_millis(3));
        }
        drain(&out);
        let v = if i % 2 == 0 { 0.1 } else { 0.2 };
        let t = Instant::now();
        cmd_pub.publish(stamped(v))?;
        let got = wait_for(&out, limit, |o| o.twist.linear.x == v);
        let dt = t.elapsed();
        if i >= 50 {
            match got {
                Some(_) => cmd_total.us.push(dt.as_secs_f64() * 1e6),
                None => cmd_total.lost += 1,
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }

    let mut rtt = Stats::new("Twist round trip via a Rust echo (baseline: 2 DDS hops)");
    for i in 0..n + 50 {
        let t = Instant::now();
        ping.publish(twist(i as f64))?;
        let got = wait_for(&pong, limit, |o| o.linear.x == i as f64);
        let dt = t.elapsed();
        if i >= 50 {
            match got {
                Some(_) => rtt.us.push(dt.as_secs_f64() * 1e6),
                None => rtt.lost += 1,
            }
        }
    }
    drop(gate);

    let (sp, cp, bp) = (scan_total.p99(), cmd_total.p99(), rtt.p99());
    let mut sm = scan_total.us.clone();
    sm.sort_by(f64::total_cmp);
    let mut bm = rtt.us.clone();
    bm.sort_by(f64::total_cmp);
    let med = |v: &[f64]| v.get(v.len() / 2).copied().unwrap_or(f64::NAN);
    say(&format!(
        "collision_gate DDS latency, {beams} beams, {n} samples per path, one in flight; load average {load_start} at start, {} at end",
        load_average()
    ));
    say("");
    say("| path | samples | p50 µs | p99 µs | mean µs | max µs | lost |");
    say("|---|---|---|---|---|---|---|");
    for s in [
        &mut scan_total,
        &mut scan_in,
        &mut scan_out,
        &mut cmd_total,
        &mut rtt,
    ] {
        say(&s.row());
    }
    say("");
    say(&format!(
        "scan → /cmd_vel p50 vs baseline round trip: {:.2}×; p99 {:.0} µs (goal ≤ 2000 µs: {}); command p99 {:.0} µs; baseline p99 {:.0} µs",
        med(&sm) / med(&bm),
        sp,
        if sp <= 2000.0 { "met" } else { "NOT met" },
        cp,
        bp
    ));
    Ok(())
}

fn main() -> Result<()> {
    let args = RosArgs::from_env()?;
    ste_node::init_tracing(args.log_level);
    let prog = args.program.clone();
    let r = match prog.first().map(String::as_str) {
        Some("intents") => intents(&prog),
        Some("bench") => bench(args),
        Some("echo") => echo(args),
        other => bail!("usage: collision_gate_peer intents|bench|echo ... (got {other:?})"),
    };
    if let Err(e) = &r {
        eprintln!("collision_gate_peer: error: {e:#}");
    }
    r
}
