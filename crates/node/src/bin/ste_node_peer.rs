//! Test peer of ste-node, driven by the crate's integration tests and the Python oracles in
//! `tests/oracles/node_*.py`. Not a product binary.
//!
//! - `ste_node_peer interop [--ros-args ...]`: a node `ste_peer` whose core ([`EchoCore`]) is run
//!   by the [`Driver`]. Every message on `py2rs/<kind>` is printed as `RECV <kind> <json>`;
//!   stdin lines `PUB <kind> <json>` publish on `rs2py/<kind>`, `LOG <text>` logs at info (so it
//!   reaches `/rosout`), `STAT` prints `STAT <malformed count> <params json>`. Prints `READY`
//!   once started. On SIGINT/SIGTERM it publishes a zero Twist on `cmd_vel` and prints `ZERO`.
//! - `ste_node_peer shm-send <service> <n> <period_ms>`: sends `n` [`Heartbeat`]s then idles.
//! - `ste_node_peer bench-echo`: echoes `ping` (Twist) to `pong` (latency benchmark).
//! - `ste_node_peer bench-ping <n>` / `bench-flood <kind> <n>`: latency / throughput probes.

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
    fn handle(&mut self, _now: i64, input: In) -> Out {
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
        Some("bench-echo") => bench::echo(args),
        Some("bench-ping") => bench::ping(args),
        Some("bench-flood") => bench::flood(args),
        other => bail!(
            "usage: ste_node_peer interop|shm-send|bench-echo|bench-ping|bench-flood (got {other:?})"
        ),
    };
    if let Err(e) = &r {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
    Ok(())
}

mod bench {
    use super::*;

    pub fn echo(args: RosArgs) -> Result<()> {
        bail!("bench-echo: not built yet {:?}", args.program)
    }
    pub fn ping(args: RosArgs) -> Result<()> {
        bail!("bench-ping: not built yet {:?}", args.program)
    }
    pub fn flood(args: RosArgs) -> Result<()> {
        bail!("bench-flood: not built yet {:?}", args.program)
    }
}
