//! `sim`: the closed-loop office simulator (see `nodes/sim/README.md`).
//!
//! ```text
//! sim eval --world W.yaml --episodes E.jsonl [--json] [--record DIR] [--agent expert|random|navigator]
//! sim tour --world W.yaml --out tour.mcap [--camera-hz 2]
//! sim episodes --world W.yaml --out DIR [--train N] [--val N] [--seed S]
//! sim run --world W.yaml [--seed N] [--start X,Y,YAW] [--rate R] [--camera-hz H] [--duration S]
//!         [--summary-json PATH] [--cmd-vel-timeout S] --ros-args [-r ...] [-p ...]
//! ```
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand, ValueEnum};

use sim::agent::{Agent, Expert, RandomWalk};
use sim::episode::{self, Split};
use sim::grid::Grid;
use sim::sim::{EvalConfig, NullSink, Summary, run_episode};
use sim::world::World;

#[derive(Parser)]
#[command(name = "sim", about = "ste-vln closed-loop office simulator")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Clone, Copy, ValueEnum)]
enum AgentKind {
    /// Shortest-path expert (privileged upper bound).
    Expert,
    /// Random walk baseline.
    Random,
    /// The navigator core (retrieval, view encoder, policy), as on the robot.
    Navigator,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run episodes in-process, lockstep, gate in the loop, and score them.
    Eval {
        /// World YAML.
        #[arg(long)]
        world: PathBuf,
        /// Episodes (.jsonl).
        #[arg(long)]
        episodes: PathBuf,
        /// One JSON line per episode, then a summary line.
        #[arg(long)]
        json: bool,
        /// Write each episode's MCAP bag and top-down PNG here.
        #[arg(long)]
        record: Option<PathBuf>,
        /// Agent.
        #[arg(long, value_enum, default_value = "expert")]
        agent: AgentKind,
        /// Simulated seconds before an episode times out.
        #[arg(long, default_value_t = 300.0)]
        max_time: f64,
        /// Camera rate while recording, Hz.
        #[arg(long, default_value_t = 2.0)]
        camera_hz: f64,
        /// Only the first N episodes.
        #[arg(long)]
        limit: Option<usize>,
        /// `--agent navigator`: ROS 2 params file with a `navigator:` block.
        #[arg(long, default_value = "params/leo.yaml")]
        params_file: PathBuf,
        /// `--agent navigator`: a parameter override `name:=value` (repeatable), as `-p` after
        /// `--ros-args`.
        #[arg(short = 'p', long = "param", value_name = "NAME:=VALUE")]
        param: Vec<String>,
    },
    /// A scripted tour through every room, recorded as an MCAP bag (+ ROOMS.yaml beside it).
    Tour {
        /// World YAML.
        #[arg(long)]
        world: PathBuf,
        /// Output bag (.mcap).
        #[arg(long)]
        out: PathBuf,
        /// Camera rate, Hz.
        #[arg(long, default_value_t = 2.0)]
        camera_hz: f64,
        /// Only these rooms, in this order (default: every room, in file order).
        #[arg(long)]
        rooms: Vec<String>,
    },
    /// Time rendering (colour + depth) and scanning in the bundled office world.
    Bench {
        /// Frames and scans to time.
        #[arg(long, default_value_t = 50)]
        frames: usize,
    },
    /// Live over DDS with /clock: the Leo's topics out, /cmd_vel (plain Twist) in, so
    /// collision_gate, the navigator, RViz or Foxglove connect as they would to the robot.
    ///
    /// Peers run with use_sim_time:=true. Ends on SIGINT/SIGTERM or after --duration; then
    /// prints the summary {"sim_time_s","pose":[x,y,yaw],"collisions","distance_m",...} (and
    /// writes it to --summary-json) and exits 0. Like the Leo's base driver, the simulated base
    /// has NO /cmd_vel timeout by default: the last command stays in force until another one
    /// arrives (DESIGN.md §1; collision_gate republishes at 20 Hz and zeroes on shutdown).
    Run {
        /// World YAML.
        #[arg(long)]
        world: PathBuf,
        /// World variant (0 = the world as written) and sensor noise seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Start pose in map, `X,Y,YAW` (m, m, rad); default: the first room's centroid, yaw 0.
        #[arg(long, value_parser = parse_pose, allow_hyphen_values = true)]
        start: Option<[f64; 3]>,
        /// Real-time factor: simulated seconds per wall second.
        #[arg(long, default_value_t = 1.0)]
        rate: f64,
        /// Camera rate (colour, aligned depth, camera_info), Hz; 0 = no camera.
        #[arg(long, default_value_t = 5.0)]
        camera_hz: f64,
        /// Stop cleanly after this many simulated seconds.
        #[arg(long)]
        duration: Option<f64>,
        /// Write the end-of-run summary (JSON) here.
        #[arg(long)]
        summary_json: Option<PathBuf>,
        /// Zero the base when no /cmd_vel arrived for this many simulated seconds. Default:
        /// none, as on the real Leo base.
        #[arg(long)]
        cmd_vel_timeout: Option<f64>,
        /// ROS 2 arguments: `--ros-args [-r from:=to] [-p key:=value] [--params-file P]
        /// [--log-level L]` (ROS_DOMAIN_ID is read from the environment).
        #[arg(
            trailing_var_arg = true,
            allow_hyphen_values = true,
            value_name = "--ros-args ..."
        )]
        ros_args: Vec<String>,
    },
    /// Generate train and held-out (val_unseen) episode files.
    Episodes {
        /// World YAML.
        #[arg(long)]
        world: PathBuf,
        /// Output directory (train.jsonl, val_unseen.jsonl).
        #[arg(long)]
        out: PathBuf,
        /// Training episodes.
        #[arg(long, default_value_t = 200)]
        train: usize,
        /// Held-out episodes.
        #[arg(long, default_value_t = 100)]
        val: usize,
        /// Seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // `sim run` logs through ste-node (stderr and /rosout, `--log-level`); it installs its own.
    if !matches!(cli.cmd, Cmd::Run { .. }) {
        tracing_subscriber::fmt()
            .with_writer(std::io::stderr)
            .with_env_filter(
                tracing_subscriber::EnvFilter::try_from_default_env()
                    .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
            )
            .init();
    }
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("sim: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.cmd {
        Cmd::Eval {
            world,
            episodes,
            json,
            record,
            agent,
            max_time,
            camera_hz,
            limit,
            params_file,
            param,
        } => {
            let w = World::load(&world)?;
            let mut eps = episode::read_jsonl(&episodes, &w)?;
            if let Some(n) = limit {
                eps.truncate(n);
            }
            if !(max_time.is_finite() && max_time > 0.0) {
                bail!("--max-time must be > 0");
            }
            let mut cfg = EvalConfig {
                max_time_s: max_time,
                ..Default::default()
            };
            if let Some(dir) = &record {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("creating {}", dir.display()))?;
                if camera_hz > 0.0 {
                    cfg.camera_period_ns = Some((1e9 / camera_hz) as i64);
                }
            }
            let mut agent: Box<dyn Agent> = match agent {
                AgentKind::Expert => Box::new(Expert::new()),
                AgentKind::Random => Box::new(RandomWalk::new(7)),
                AgentKind::Navigator => navigator_agent(&params_file, &param)?,
            };
            let started = wall_now();
            let mut results = Vec::with_capacity(eps.len());
            let stdout = std::io::stdout();
            for ep in &eps {
                let r = match &record {
                    Some(dir) => {
                        let bag = dir.join(format!("{}.mcap", ep.id));
                        let mut sink = sim::record::BagSink::create(&bag)?;
                        let r = run_episode(&w, ep, agent.as_mut(), &cfg, &mut sink)
                            .with_context(|| format!("episode {}", ep.id))?;
                        sink.finish()
                            .with_context(|| format!("writing {}", bag.display()))?;
                        let v = w.variant(ep.seed);
                        let g = Grid::new(&v);
                        let (pw, ph, rgb) =
                            sim::record::top_down(&v, &g, &r.shortest_path, &r.path);
                        let png = dir.join(format!("{}.png", ep.id));
                        std::fs::write(&png, sim::png::encode_rgb(pw, ph, &rgb))
                            .with_context(|| format!("writing {}", png.display()))?;
                        r
                    }
                    None => run_episode(&w, ep, agent.as_mut(), &cfg, &mut NullSink)
                        .with_context(|| format!("episode {}", ep.id))?,
                };
                if json {
                    let mut o = stdout.lock();
                    writeln!(o, "{}", r.json())?;
                }
                results.push(r);
            }
            let s = Summary::of(&results);
            let wall = started.elapsed().as_secs_f64();
            if json {
                writeln!(stdout.lock(), "{}", s.json())?;
            } else {
                println!(
                    "episodes {}  SR {:.3}  OSR {:.3}  SPL {:.3}  NE {:.2} m  TL {:.2} m  collisions {}  gate stops {}",
                    s.episodes, s.sr, s.osr, s.spl, s.ne_m, s.tl_m, s.collisions, s.gate_stops
                );
            }
            eprintln!(
                "sim eval: {} episodes, {:.1} simulated s in {:.2} wall s ({:.0}× real time)",
                s.episodes,
                s.sim_time_s,
                wall,
                s.sim_time_s / wall.max(1e-9)
            );
            Ok(())
        }
        Cmd::Tour {
            world,
            out,
            camera_hz,
            rooms,
        } => {
            let w = World::load(&world)?;
            if !(camera_hz > 0.0 && camera_hz.is_finite()) {
                bail!("--camera-hz must be > 0");
            }
            let t = sim::tour::tour(&w, &out, camera_hz, &rooms)?;
            let rooms_path = out.with_file_name("ROOMS.yaml");
            std::fs::write(&rooms_path, sim::tour::rooms_yaml(&w))
                .with_context(|| format!("writing {}", rooms_path.display()))?;
            println!(
                "wrote {} ({} messages, {} images, {:.1} s, rooms visited: {}; objects: {}) and {}",
                out.display(),
                t.messages,
                t.images,
                t.sim_time_s,
                t.visited.join(", "),
                t.objects_visited.join(", "),
                rooms_path.display()
            );
            if t.collisions > 0 {
                bail!("the tour collided {} times", t.collisions);
            }
            Ok(())
        }
        Cmd::Bench { frames } => {
            let w = World::office();
            let r = sim::sensors::Renderer::new(&w);
            let cam = sim::sensors::CameraSpec::default();
            let spec = sim::sensors::LidarSpec::default();
            let mut rng = sim::rng::Rng::new(1);
            let n = frames.max(1);
            let pose = |k: usize| sim::robot::BaseState {
                x: 1.0 + 18.0 * k as f64 / n as f64,
                y: 6.0,
                yaw: k as f64 * 0.7,
                ..Default::default()
            };
            let t0 = wall_now();
            let mut sum = 0u64;
            for k in 0..n {
                let f = r.render(&w, &pose(k), &cam);
                sum += u64::from(f.depth_mm[k % f.depth_mm.len()]);
            }
            let render_ms = t0.elapsed().as_secs_f64() * 1e3 / n as f64;
            let t0 = wall_now();
            for k in 0..n {
                let m = sim::sensors::scan(&w, &pose(k), &spec, &mut rng, 0);
                sum += m.ranges.len() as u64;
            }
            let scan_ms = t0.elapsed().as_secs_f64() * 1e3 / n as f64;
            println!("| colour + depth 640×480 render | {render_ms:.2} ms/frame |");
            println!("| 425-beam scan | {scan_ms:.3} ms/scan |");
            eprintln!("(checksum {sum})");
            Ok(())
        }
        Cmd::Run {
            world,
            seed,
            start,
            rate,
            camera_hz,
            duration,
            summary_json,
            cmd_vel_timeout,
            ros_args,
        } => {
            let args = ste_node::RosArgs::parse(ros_args).context("parsing --ros-args")?;
            init_live_tracing(args.log_level);
            if let Some(unexpected) = args.program.first() {
                bail!("unexpected argument `{unexpected}` (ROS arguments follow `--ros-args`)");
            }
            let w = World::load(&world)?;
            let start = match start {
                Some(p) => p,
                None => {
                    let r = w.rooms.first().context("the world has no rooms")?;
                    let c = r.centroid();
                    [c[0], c[1], 0.0]
                }
            };
            let cfg = sim::live::LiveConfig {
                start,
                seed,
                rate,
                camera_hz,
                duration_s: duration,
                cmd_vel_timeout_s: cmd_vel_timeout,
                ..Default::default()
            };
            let summary = sim::live::run(&w, cfg, args)?;
            if let Some(p) = &summary_json {
                std::fs::write(p, format!("{summary}\n"))
                    .with_context(|| format!("writing {}", p.display()))?;
            }
            // the summary is also on stdout; a closed stdout (the caller gone) is not an error
            let _ = writeln!(std::io::stdout(), "{summary}");
            Ok(())
        }
        Cmd::Episodes {
            world,
            out,
            train,
            val,
            seed,
        } => {
            let w = World::load(&world)?;
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            for (split, n) in [(Split::Train, train), (Split::ValUnseen, val)] {
                let eps = episode::generate(&w, n, seed, split);
                let p = out.join(format!("{}.jsonl", split.as_str()));
                episode::write_jsonl(&p, &eps)
                    .with_context(|| format!("writing {}", p.display()))?;
                println!("wrote {} episodes to {}", eps.len(), p.display());
            }
            Ok(())
        }
    }
}

/// ste-node's logging (stderr and `/rosout`, `RUST_LOG` or `--log-level`), with RustDDS's
/// writer silenced on stderr: a reliable 640×480 image writer with a slow reader logs an ERROR
/// for every fragment a reader asks for after the frame left the writer's history (thousands a
/// minute, rustdds 0.15 `handle_repair_frags_send_worker`), and nothing of it is actionable.
fn init_live_tracing(level: Option<ste_node::args::LogLevel>) {
    use tracing_subscriber::Layer;
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    let quiet = match "rustdds::rtps::writer=off".parse() {
        Ok(d) => ste_node::logging::filter(level).add_directive(d),
        Err(_) => ste_node::logging::filter(level),
    };
    let _ = tracing_subscriber::registry()
        .with(
            tracing_subscriber::fmt::layer()
                .with_writer(std::io::stderr)
                .with_filter(quiet),
        )
        .with(ste_node::logging::RosoutLayer.with_filter(ste_node::logging::filter(level)))
        .try_init();
}

/// `X,Y,YAW` (m, m, rad).
fn parse_pose(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>().map_err(|e| format!("`{p}`: {e}")))
        .collect::<Result<_, _>>()?;
    match v[..] {
        [x, y, yaw] if v.iter().all(|c| c.is_finite()) => Ok([x, y, yaw]),
        _ => Err(format!(
            "expected X,Y,YAW (three finite numbers), got `{s}`"
        )),
    }
}

/// The navigator core with the parameters of `file` and the `name:=value` overrides.
#[cfg(feature = "navigator")]
fn navigator_agent(file: &std::path::Path, overrides: &[String]) -> Result<Box<dyn Agent>> {
    let mut args = ste_node::RosArgs::default();
    args.params_files.push(file.to_path_buf());
    for o in overrides {
        let Some((k, v)) = o.split_once(":=") else {
            bail!("-p {o}: expected NAME:=VALUE");
        };
        args.params.push((k.to_string(), v.to_string()));
    }
    let params = navigator::params::from_ros_args(&args)
        .with_context(|| format!("navigator parameters from {}", file.display()))?;
    let core = navigator::setup::navigator(&params).context("navigator start-up")?;
    Ok(Box::new(sim::navigator_agent::NavigatorAgent::new(
        core, &params, 5.0,
    )))
}

#[cfg(not(feature = "navigator"))]
fn navigator_agent(_: &std::path::Path, _: &[String]) -> Result<Box<dyn Agent>> {
    bail!(
        "this sim was built without the `navigator` feature (cargo build -p sim --features navigator)"
    )
}

/// The binary (not a core) times its own runs for the rates it reports.
#[allow(clippy::disallowed_methods)]
fn wall_now() -> std::time::Instant {
    std::time::Instant::now()
}
