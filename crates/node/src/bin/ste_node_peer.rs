//! Test peer of ste-node, driven by the crate's integration tests and the Python oracles in
//! `tests/oracles/node_*.py`. Not a product binary.
//!
//! - `ste_node_peer interop [--ros-args ...]`: a node `ste_peer` whose core ([`EchoCore`]) is run
//!   by the [`Driver`]. Every message on `py2rs/<kind>` is printed as `RECV <kind> <json>`;
//!   stdin lines `PUB <kind> <json>` publish on `rs2py/<kind>`, `LOG <text>` logs at info (so it
//!   reaches `/rosout`), `STAT` prints `STAT <malformed count> <params json>`, `NOW` prints the
//!   core's `now` (ns; `/clock` under `use_sim_time`). Prints `READY`
//!   once started. On SIGINT/SIGTERM it publishes a zero Twist on `cmd_vel` and prints `ZERO`.
//! - `ste_node_peer shm-send <service> <n> <period_ms>`: sends `n` [`Heartbeat`]s then idles.
//! - `ste_node_peer bench-echo`: echoes `ping` (Twist) to `pong` (latency benchmark).
//! - `ste_node_peer bench-ping <n>`, `bench-flood <scan|image> <secs> <hz>`, `bench-sink <scan|image>`:
//!   latency / throughput probes (see `tests/oracles/node_bench.py`); flood puts its sequence
//!   number in `header.frame_id`.

use std::io::{BufRead, Write};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use iceoryx2::prelude::ZeroCopySend;
use ste_msgs::geometry_msgs::{PoseStamped, Twist, TwistStamped};
use ste_msgs::nav_msgs::{OccupancyGrid, Odometry};
use ste_msgs::sensor_msgs::{Image, LaserScan};
use ste_msgs::std_msgs::String as RosString;
use ste_node::params::{ParamDecl, ParamValue, Range};
use ste_node::{Core, Driver, QosPreset, RosArgs, RosNode, Shutdown};

/// The iceoryx2 payload of the two-process test.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("ste_node_test_Heartbeat")]
pub struct Heartbeat {
    /// Sequence number.
    pub seq: u64,
    /// Sender's value.
    pub value: f64,
}

macro_rules! kinds {
    ($m:ident) => {
        $m!(
            (scan, LaserScan, SensorData),
            (image_rgb, Image, Commands),
            (image_depth, Image, Commands),
            (odom, Odometry, Commands),
            (string, RosString, Commands),
            (twist, Twist, Commands),
            (twist_stamped, TwistStamped, Commands),
            (pose, PoseStamped, Commands),
            (grid, OccupancyGrid, Commands)
        )
    };
}

/// Inputs of the echo core.
enum In {
    Recv(&'static str, String),
    Line(String),
    Tick,
}

/// Outputs (the sink does the I/O).
enum Out {
    None,
    Print(String),
    Publish(String, String),
    Log(String),
    Stat,
    Quit,
    Zero,
}

/// A clock-injected core: pure mapping of inputs to outputs.
#[derive(Default)]
struct EchoCore {
    ticks: u64,
}

impl Core for EchoCore {
    type Input = In;
    type Output = Out;
    fn handle(&mut self, now: ste_node::Time, input: In) -> Out {
        let now = now.nanos();
        match input {
            In::Recv(kind, json) => Out::Print(format!("RECV {kind} {json}")),
            In::Tick => {
                self.ticks += 1;
                Out::None
            }
            In::Line(l) => {
                let (cmd, rest) = l.split_once(' ').unwrap_or((l.as_str(), ""));
                match cmd {
                    "PUB" => match rest.split_once(' ') {
                        Some((k, j)) => Out::Publish(k.into(), j.into()),
                        None => Out::Print("ERR PUB needs <kind> <json>".into()),
                    },
                    "LOG" => Out::Log(rest.into()),
                    "STAT" => Out::Stat,
                    "NOW" => Out::Print(format!("NOW {now}")),
                    "QUIT" => Out::Quit,
                    _ => Out::Print(format!("ERR unknown command {cmd}")),
                }
            }
        }
    }
}

fn decls() -> Vec<ParamDecl> {
    vec![
        ParamDecl::new(
            "max_speed",
            ParamValue::Double(0.26),
            "m/s. Largest commanded speed",
        )
        .range(Range::Double(0.0, 1.5)),
        ParamDecl::new(
            "min_points",
            ParamValue::Integer(3),
            "Points inside a zone before it triggers",
        )
        .range(Range::Integer(1, 100)),
        ParamDecl::new("label", ParamValue::String("peer".into()), "Free text"),
        ParamDecl::new(
            "enabled",
            ParamValue::Bool(true),
            "Whether the peer is enabled",
        ),
        ParamDecl::new("frame_id", ParamValue::String("base_link".into()), "Frame").read_only(),
    ]
}

fn params_json(node: &RosNode) -> String {
    let p = node.params();
    serde_json::to_string(&serde_json::to_value(p.to_yaml()).unwrap_or_default())
        .unwrap_or_default()
}

fn interop(args: RosArgs) -> Result<()> {
    let shutdown = Shutdown::install().context("installing signal handlers")?;
    let mut node =
        RosNode::new("ste_peer", "/", decls(), args).context("starting node ste_peer")?;
    let mut driver: Driver<In> = Driver::new();
    macro_rules! subs {
        ($(($k:ident, $t:ty, $q:ident)),*) => {$(
            let sub = node.subscription::<$t>(concat!("py2rs/", stringify!($k)), QosPreset::$q)?;
            driver.subscribe(sub, |m: $t| serde_json::to_string(&m).ok().map(|j| In::Recv(stringify!($k), j)));
        )*};
    }
    kinds!(subs);
    struct Pubs {
        scan: ste_node::Publisher<LaserScan>,
        image_rgb: ste_node::Publisher<Image>,
        image_depth: ste_node::Publisher<Image>,
        odom: ste_node::Publisher<Odometry>,
        string: ste_node::Publisher<RosString>,
        twist: ste_node::Publisher<Twist>,
        twist_stamped: ste_node::Publisher<TwistStamped>,
        pose: ste_node::Publisher<PoseStamped>,
        grid: ste_node::Publisher<OccupancyGrid>,
    }
    macro_rules! pubs {
        ($(($k:ident, $t:ty, $q:ident)),*) => {
            Pubs { $($k: node.publisher::<$t>(concat!("rs2py/", stringify!($k)), QosPreset::$q)?,)* }
        };
    }
    let pubs = kinds!(pubs);
    let cmd_vel = node.publisher::<Twist>("cmd_vel", QosPreset::Commands)?;
    driver.timer(Duration::from_millis(100), || In::Tick);
    let tx = driver.sender();
    std::thread::spawn(move || {
        for line in std::io::stdin().lock().lines() {
            let Ok(line) = line else { break };
            if tx.send_blocking(In::Line(line)).is_err() {
                break;
            }
        }
    });
    node.start()?;
    println!("READY {}", node.fully_qualified_name());
    let _ = std::io::stdout().flush();
    let clock = node.clock();
    let mut core = EchoCore::default();
    let sd = shutdown.clone();
    driver.run(
        &mut core,
        clock,
        |out| {
            let mut o = std::io::stdout().lock();
            match out {
                Out::None => {}
                Out::Print(s) => {
                    let _ = writeln!(o, "{s}");
                }
                Out::Log(s) => tracing::info!("{s}"),
                Out::Stat => {
                    let _ = writeln!(o, "STAT {} {}", node.malformed(), params_json(&node));
                }
                Out::Quit => sd.request(),
                Out::Zero => {
                    let _ = cmd_vel.publish(Twist::default());
                    let _ = writeln!(o, "ZERO");
                }
                Out::Publish(k, j) => {
                    macro_rules! publish {
                        ($(($kk:ident, $t:ty, $q:ident)),*) => {
                            match k.as_str() {
                                $(stringify!($kk) => serde_json::from_str::<$t>(&j)
                                    .map_err(|e| e.to_string())
                                    .and_then(|m| pubs.$kk.publish(m).map_err(|e| e.to_string())),)*
                                other => Err(format!("unknown kind {other}")),
                            }
                        };
                    }
                    let r = kinds!(publish);
                    let _ = match r {
                        Ok(()) => writeln!(o, "SENT {k}"),
                        Err(e) => writeln!(o, "ERR {k}: {e}"),
                    };
                }
            }
            let _ = o.flush();
        },
        &shutdown,
        |_core, _now| Some(Out::Zero),
    );
    // give the reliable zero command time to be delivered before the participant goes away
    std::thread::sleep(Duration::from_millis(300));
    Ok(())
}

/// `latched [N]`: publish N strings "0".."N-1" on the latched (transient local, keep last 1)
/// topic `latched` while no reader is matched, wait past RustDDS's 6 s writer cache cleaning,
/// print READY and keep the publisher up for a late reader until SIGTERM.
fn latched(args: RosArgs) -> Result<()> {
    let n: u64 = args
        .program
        .get(1)
        .map_or(Ok(50), |s| s.parse())
        .context("count")?;
    let shutdown = Shutdown::install().context("installing signal handlers")?;
    let mut node = RosNode::new("latched_peer", "/", vec![], args)?;
    let publ = node.publisher::<RosString>("latched", QosPreset::Latched)?;
    node.start()?;
    for k in 0..n {
        publ.publish(RosString {
            data: k.to_string(),
        })?;
    }
    std::thread::sleep(Duration::from_secs(7));
    println!("READY {}", node.fully_qualified_name());
    let _ = std::io::stdout().flush();
    while !shutdown.requested() {
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok(())
}

fn shm_send(service: &str, n: u64, period_ms: u64) -> Result<()> {
    let tx = ste_node::shm::ShmSender::<Heartbeat>::new(service)?;
    println!("READY");
    let _ = std::io::stdout().flush();
    for seq in 0..n {
        tx.send(Heartbeat {
            seq,
            value: seq as f64 * 0.5,
        })?;
        std::thread::sleep(Duration::from_millis(period_ms));
    }
    println!("DONE");
    let _ = std::io::stdout().flush();
    // stay alive but silent until killed
    loop {
        std::thread::sleep(Duration::from_secs(1));
    }
}

fn main() -> Result<()> {
    let args = RosArgs::from_env()?;
    ste_node::init_tracing(args.log_level);
    let prog = args.program.clone();
    let r = match prog.first().map(String::as_str) {
        Some("interop") => interop(args),
        Some("shm-send") => {
            let svc = prog.get(1).context("service name")?;
            let n = prog.get(2).map_or(Ok(10), |s| s.parse()).context("count")?;
            let p = prog
                .get(3)
                .map_or(Ok(20), |s| s.parse())
                .context("period")?;
            shm_send(svc, n, p)
        }
        Some("latched") => latched(args),
        Some("bench-echo") => bench::echo(args),
        Some("bench-ping") => bench::ping(args),
        Some("bench-flood") => bench::flood(args),
        Some("bench-sink") => bench::sink(args),
        other => bail!(
            "usage: ste_node_peer interop|shm-send|latched|bench-echo|bench-ping|bench-flood (got {other:?})"
        ),
    };
    if let Err(e) = &r {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
    Ok(())
}

mod bench {
    //! Latency and throughput probes (run in release, inside a network namespace).
    #![allow(clippy::disallowed_methods)] // a benchmark measures wall time

    use std::time::Instant;

    use futures::FutureExt;

    use super::*;

    fn arg<T: std::str::FromStr>(args: &RosArgs, i: usize, default: T) -> T {
        args.program
            .get(i)
            .and_then(|s| s.parse().ok())
            .unwrap_or(default)
    }

    /// Echo every `ping` Twist back on `pong`.
    pub fn echo(args: RosArgs) -> Result<()> {
        let mut node = RosNode::new("bench_echo", "/", vec![], args)?;
        let sub = node.subscription::<Twist>("ping", QosPreset::Commands)?;
        let publ = node.publisher::<Twist>("pong", QosPreset::Commands)?;
        node.start()?;
        println!("READY");
        let _ = std::io::stdout().flush();
        smol::block_on(async {
            loop {
                let m = sub.next().await;
                let _ = publ.publish(m);
            }
        })
    }

    /// Send `n` pings one at a time, print `RTT p50_us p99_us mean_us n`.
    pub fn ping(args: RosArgs) -> Result<()> {
        let n: usize = arg(&args, 1, 2000);
        let mut node = RosNode::new("bench_ping", "/", vec![], args)?;
        let publ = node.publisher::<Twist>("ping", QosPreset::Commands)?;
        let sub = node.subscription::<Twist>("pong", QosPreset::Commands)?;
        node.start()?;
        let t0 = Instant::now();
        while publ.subscription_count(&node) == 0 {
            std::thread::sleep(Duration::from_millis(10));
            if t0.elapsed() > Duration::from_secs(20) {
                bail!("no echo peer matched");
            }
        }
        std::thread::sleep(Duration::from_millis(500));
        let mut rtts = Vec::with_capacity(n);
        let warm = 100;
        for seq in 0..(n + warm) {
            let mut m = Twist::default();
            m.linear.x = seq as f64;
            let t = Instant::now();
            publ.publish(m)?;
            let got = smol::block_on(async {
                loop {
                    futures::select! {
                        r = sub.next().fuse() => if r.linear.x == seq as f64 { return true },
                        _ = smol::Timer::after(Duration::from_secs(1)).fuse() => return false,
                    }
                }
            });
            let dt = t.elapsed();
            if got && seq >= warm {
                rtts.push(dt.as_secs_f64() * 1e6);
            }
        }
        rtts.sort_by(f64::total_cmp);
        if rtts.is_empty() {
            bail!("no pong received");
        }
        let q = |p: f64| rtts[((rtts.len() - 1) as f64 * p).round() as usize];
        let mean = rtts.iter().sum::<f64>() / rtts.len() as f64;
        println!(
            "RTT {:.1} {:.1} {:.1} {}",
            q(0.5),
            q(0.99),
            mean,
            rtts.len()
        );
        Ok(())
    }

    fn scan() -> LaserScan {
        LaserScan {
            angle_min: -1.85,
            angle_max: 1.85,
            angle_increment: 3.7 / 720.0,
            range_min: 0.01,
            range_max: 64.0,
            ranges: (0..720).map(|i| 1.0 + i as f32 * 0.01).collect(),
            intensities: vec![1.0; 720],
            ..Default::default()
        }
    }

    fn image() -> Image {
        Image {
            height: 480,
            width: 640,
            encoding: "rgb8".into(),
            step: 640 * 3,
            data: (0..640 * 480 * 3).map(|i| (i % 251) as u8).collect(),
            ..Default::default()
        }
    }

    /// Publish `kind` (scan|image) for `secs` at `rate` Hz (0: as fast as possible); print `SENT n`.
    pub fn flood(args: RosArgs) -> Result<()> {
        let kind: String = arg(&args, 1, "scan".to_string());
        let secs: f64 = arg(&args, 2, 3.0);
        let rate: f64 = arg(&args, 3, 0.0);
        let mut node = RosNode::new("bench_flood", "/", vec![], args)?;
        let t0 = Instant::now();
        let mut sent = 0u64;
        macro_rules! go {
            ($t:ty, $topic:literal, $q:ident, $make:expr) => {{
                let p = node.publisher::<$t>($topic, QosPreset::$q)?;
                node.start()?;
                while p.subscription_count(&node) == 0 && t0.elapsed() < Duration::from_secs(20) {
                    std::thread::sleep(Duration::from_millis(10));
                }
                std::thread::sleep(Duration::from_millis(500));
                let mut m = $make;
                let start = Instant::now();
                while start.elapsed().as_secs_f64() < secs {
                    // the sequence number in frame_id lets a sink find gaps and reordering
                    m.header.frame_id = sent.to_string();
                    p.publish(m.clone())?;
                    sent += 1;
                    if rate > 0.0 {
                        let next = Duration::from_secs_f64(sent as f64 / rate);
                        if let Some(d) = next.checked_sub(start.elapsed()) {
                            std::thread::sleep(d);
                        }
                    }
                }
            }};
        }
        match kind.as_str() {
            "scan" => go!(LaserScan, "bench_scan", SensorData, scan()),
            _ => go!(Image, "bench_image", Commands, image()),
        }
        println!("SENT {sent}");
        let _ = std::io::stdout().flush();
        std::thread::sleep(Duration::from_millis(500));
        Ok(())
    }

    /// Count `kind` messages; after `secs` of silence following the first, print
    /// `RATE msgs_per_s mb_per_s count`.
    pub fn sink(args: RosArgs) -> Result<()> {
        let kind: String = arg(&args, 1, "scan".to_string());
        let mut node = RosNode::new("bench_sink", "/", vec![], args)?;
        macro_rules! go {
            ($t:ty, $topic:literal, $q:ident, $size:expr) => {{
                let s = node.subscription::<$t>($topic, QosPreset::$q)?;
                node.start()?;
                println!("READY");
                let _ = std::io::stdout().flush();
                let mut first: Option<Instant> = None;
                let mut last = Instant::now();
                let mut n = 0u64;
                let mut bytes = 0u64;
                smol::block_on(async {
                    loop {
                        let idle = if first.is_some() { 1 } else { 60 };
                        futures::select! {
                            m = s.next().fuse() => {
                                let now = Instant::now();
                                if first.is_none() { first = Some(now); }
                                last = now; n += 1; let size = $size; bytes += size(&m) as u64;
                            }
                            _ = smol::Timer::after(Duration::from_secs(idle)).fuse() => break,
                        }
                    }
                });
                let dt = first.map_or(0.0, |f| (last - f).as_secs_f64()).max(1e-9);
                println!(
                    "RATE {:.1} {:.2} {}",
                    (n.saturating_sub(1)) as f64 / dt,
                    bytes as f64 / dt / 1e6,
                    n
                );
            }};
        }
        match kind.as_str() {
            "scan" => go!(LaserScan, "bench_scan", SensorData, |m: &LaserScan| m
                .ranges
                .len()
                * 8
                + 64),
            _ => go!(Image, "bench_image", Commands, |m: &Image| m.data.len()),
        }
        Ok(())
    }
}
