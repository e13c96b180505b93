//! `ste-vln`: the closed-loop demo (the README's main job, `cargo run --release`).
//!
//! The simulated NXROBO Leo in the bundled office world gets a coarse instruction ("I am thirsty,
//! find the water for me"); the navigator core (coarse retrieval on the office's YE-KG, panorama,
//! view encoder, fine retrieval, augmentation, the policy) drives it through the collision gate
//! core, in lockstep. It prints the retrieved events, each decision, the gate's interventions and
//! the VLN metrics, and writes an MCAP bag of the episode and a top-down PNG of the path.
#![allow(clippy::print_stdout, clippy::print_stderr)]

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::Parser;

use sim::agent::{Action, Agent, Observation, Privileged};
use sim::episode::Episode;
use sim::grid::Grid;
use sim::metrics::Goal;
use sim::navigator_agent::{Journal, NavigatorAgent};
use sim::sim::{EvalConfig, Msg, Sink, run_episode, topics};
use sim::world::World;

#[derive(Parser)]
#[command(
    name = "ste-vln",
    about = "Closed-loop demo: the navigator and the collision gate drive the simulated Leo to the goal of a spoken-style instruction",
    after_help = "Example:\n  cargo run --release -- --instruction \"I need to print something\" --goal-object printer"
)]
struct Cli {
    /// World YAML.
    #[arg(long, default_value = "nodes/sim/worlds/office.yaml")]
    world: PathBuf,
    /// The instruction.
    #[arg(long, default_value = "I am thirsty, find the water for me")]
    instruction: String,
    /// The goal object the metrics score against (any object of that name).
    #[arg(long, default_value = "water dispenser", conflicts_with = "goal_room")]
    goal_object: String,
    /// Score against a room instead of an object.
    #[arg(long)]
    goal_room: Option<String>,
    /// Start pose `x,y,yaw` (map frame, m and rad).
    #[arg(long, default_value = "15.8,6.0,-1.5708", value_parser = parse_pose)]
    start: [f64; 3],
    /// World variant seed (0: the world as written).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// ROS 2 params file with the `navigator:` block.
    #[arg(long, default_value = "params/leo.yaml")]
    params_file: PathBuf,
    /// A navigator parameter override `name:=value` (repeatable).
    #[arg(short = 'p', long = "param", value_name = "NAME:=VALUE")]
    param: Vec<String>,
    /// The knowledge graph (default: the office world's own, built from its tour).
    #[arg(long, default_value = "data/office_kg/office.kg")]
    kg: PathBuf,
    /// Output directory for the bag and the picture.
    #[arg(long, default_value = "target/demo")]
    out: PathBuf,
    /// Simulated seconds before the episode times out.
    #[arg(long, default_value_t = 300.0)]
    max_time: f64,
}

fn parse_pose(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("`{s}`: {e} (expected x,y,yaw)"))?;
    match v.as_slice() {
        [x, y, yaw] if v.iter().all(|c| c.is_finite()) => Ok([*x, *y, *yaw]),
        _ => Err(format!("`{s}`: expected three finite numbers x,y,yaw")),
    }
}

/// A path as given, else relative to this source tree (so the defaults work from any directory
/// of a checkout).
fn resolve(p: &Path) -> PathBuf {
    if p.is_absolute() || p.exists() {
        return p.to_path_buf();
    }
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join(p);
    if src.exists() { src } else { p.to_path_buf() }
}

/// The navigator agent that prints what it does as it goes.
struct Narrated {
    inner: NavigatorAgent,
    last_progress: i64,
}

impl Narrated {
    fn print(&mut self) {
        for j in self.inner.drain_journal() {
            match j {
                Journal::Retrieved {
                    t_s,
                    seeds,
                    subgraph,
                    augmented,
                } => {
                    println!(
                        "[{t_s:6.1} s] coarse retrieval: {} seeds, subgraph of {subgraph} events",
                        seeds.len()
                    );
                    for (label, text, score) in seeds {
                        println!("           {label:5} {score:+.3}  {text}");
                    }
                    println!("           augmented: {augmented}");
                }
                Journal::Fine { t_s, next } => {
                    let shown: Vec<&str> = next.iter().take(3).map(String::as_str).collect();
                    println!(
                        "[{t_s:6.1} s] fine retrieval: next events {}",
                        shown.join(" | ")
                    );
                }
                Journal::Waypoint { t_s, step, x, y } => {
                    println!("[{t_s:6.1} s] decision {step}: waypoint ({x:.2}, {y:.2})");
                }
                Journal::State {
                    t_s,
                    state,
                    message,
                } => {
                    println!("[{t_s:6.1} s] {state}: {message}");
                }
            }
        }
    }
}

impl Agent for Narrated {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn control_period_ns(&self) -> i64 {
        self.inner.control_period_ns()
    }
    fn camera_period_ns(&self) -> Option<i64> {
        self.inner.camera_period_ns()
    }
    fn reset(&mut self, instruction: &str, privileged: &Privileged<'_>) {
        self.inner.reset(instruction, privileged);
    }
    fn act(&mut self, obs: &Observation<'_>) -> Action {
        let a = self.inner.act(obs);
        self.print();
        if obs.t_ns - self.last_progress >= 2_000_000_000 {
            self.last_progress = obs.t_ns;
            let mut e = std::io::stderr().lock();
            let _ = write!(
                e,
                "\r  sim {:6.1} s  {:<10}  decisions {:3}   ",
                obs.t_ns as f64 * 1e-9,
                self.inner.core().state().name(),
                self.inner.core().counters().decisions
            );
            let _ = e.flush();
        }
        a
    }
}

/// The episode's bag, noting every time the gate changed the navigator's command.
struct GateWatch<S> {
    inner: S,
    intent: (f64, f64),
    interventions: u32,
    intervening: bool,
}

impl<S: Sink> Sink for GateWatch<S> {
    fn emit(&mut self, topic: &str, t_ns: i64, msg: Msg<'_>) {
        if let Msg::Twist(tw) = msg {
            if topic == topics::CMD_VEL_NAV {
                self.intent = (tw.linear.x, tw.angular.z);
            } else if topic == topics::CMD_VEL {
                let (v, w) = self.intent;
                let cut = (v.abs() > 0.02 && tw.linear.x.abs() < 0.5 * v.abs())
                    || (w.abs() > 0.05 && tw.angular.z.abs() < 0.5 * w.abs());
                if cut && !self.intervening {
                    self.interventions += 1;
                    println!(
                        "[{:6.1} s] collision gate: intent ({v:.2} m/s, {w:.2} rad/s) → ({:.2}, {:.2})",
                        t_ns as f64 * 1e-9,
                        tw.linear.x,
                        tw.angular.z
                    );
                }
                self.intervening = cut;
            }
        }
        self.inner.emit(topic, t_ns, msg);
    }
}

fn run(cli: Cli) -> Result<()> {
    let world_path = resolve(&cli.world);
    let world = World::load(&world_path)?;
    let kg = resolve(&cli.kg);
    if !kg.exists() {
        bail!(
            "knowledge graph {} not found (data/office_kg/README.md says how to build it)",
            kg.display()
        );
    }
    let mut args = ste_node::RosArgs::default();
    args.params_files.push(resolve(&cli.params_file));
    args.params
        .push(("kg_file".into(), kg.to_string_lossy().into_owned()));
    for o in &cli.param {
        let Some((k, v)) = o.split_once(":=") else {
            bail!("-p {o}: expected NAME:=VALUE");
        };
        args.params.push((k.to_string(), v.to_string()));
    }
    let params = navigator::params::from_ros_args(&args).context("navigator parameters")?;
    ensure_models(&params)?;
    let core = navigator::setup::navigator(&params).context("navigator start-up")?;
    let (policy, baseline) = core.policy_name();
    println!(
        "ste-vln demo: \"{}\" in {} (start {:.1}, {:.1}, {:.2}); policy {policy}{}; KG {}",
        cli.instruction,
        world_path.display(),
        cli.start[0],
        cli.start[1],
        cli.start[2],
        if baseline {
            " (no trained policy installed: the knowledge-guided baseline)"
        } else {
            ""
        },
        kg.display()
    );
    let goal = match &cli.goal_room {
        Some(r) => Goal::Room(r.clone()),
        None => Goal::Object(cli.goal_object.clone()),
    };
    let ep = Episode {
        id: "demo".into(),
        world: world.name.clone(),
        seed: cli.seed,
        start: cli.start,
        instruction: cli.instruction.clone(),
        goal,
    };
    let mut agent = Narrated {
        inner: NavigatorAgent::new(core, &params, 5.0),
        last_progress: i64::MIN / 2,
    };
    std::fs::create_dir_all(&cli.out).with_context(|| format!("creating {}", cli.out.display()))?;
    let bag = cli.out.join("demo.mcap");
    let mut sink = GateWatch {
        inner: sim::record::BagSink::create(&bag)
            .map_err(|e| anyhow::anyhow!("{e}"))
            .with_context(|| format!("creating {}", bag.display()))?,
        intent: (0.0, 0.0),
        interventions: 0,
        intervening: false,
    };
    if !(cli.max_time.is_finite() && cli.max_time > 0.0) {
        bail!("--max-time must be > 0");
    }
    let cfg = EvalConfig {
        max_time_s: cli.max_time,
        ..Default::default()
    };
    let wall = wall_now();
    let r = run_episode(&world, &ep, &mut agent, &cfg, &mut sink).context("the episode")?;
    agent.print();
    eprintln!();
    let messages = sink
        .inner
        .finish()
        .map_err(|e| anyhow::anyhow!("{e}"))
        .with_context(|| format!("writing {}", bag.display()))?;
    let variant = world.variant(ep.seed);
    let grid = Grid::new(&variant);
    let (w, h, rgb) = sim::record::top_down(&variant, &grid, &r.shortest_path, &r.path);
    let png = cli.out.join("demo.png");
    std::fs::write(&png, sim::png::encode_rgb(w, h, &rgb))
        .with_context(|| format!("writing {}", png.display()))?;
    let m = &r.metrics;
    println!(
        "result: {} ({}); NE {:.2} m, TL {:.2} m, SPL {:.3}, OSR {}, collisions {}, gate interventions {} (gate stops {}), {} decisions, {:.1} simulated s in {:.1} wall s",
        if m.success { "SUCCESS" } else { "not reached" },
        r.stop_reason.as_str(),
        m.ne_m,
        m.tl_m,
        m.spl,
        m.oracle_success,
        r.collisions,
        sink.interventions,
        r.gate_stops,
        agent.inner.core().counters().decisions,
        r.sim_time_s,
        wall.elapsed().as_secs_f64()
    );
    println!("episode bag: {} ({messages} messages)", bag.display());
    println!("top-down path: {}", png.display());
    println!("{}", r.json());
    Ok(())
}

/// On a fresh clone the models are not there yet: fetch them once with `scripts/setup` (the
/// oracle venv and the three models, a few minutes), so that `cargo run --release` is the one
/// command. Only when the parameters name the default model cache; a user's own directories are
/// theirs to fill, and a missing model there is the navigator's start-up error.
fn ensure_models(p: &navigator::params::NavigatorParams) -> Result<()> {
    if !p.text_encoder_dir.is_empty() || !p.view_encoder_dir.is_empty() {
        return Ok(());
    }
    let text = ste_infer::TextEncoder::default_dir();
    let view = p.view_encoder.map(|m| m.default_dir());
    let missing = !text.join("model.onnx").exists()
        || view
            .as_ref()
            .is_some_and(|d| !d.join("model.onnx").exists());
    if !missing {
        return Ok(());
    }
    let setup = resolve(Path::new("scripts/setup"));
    if !setup.is_file() {
        return Ok(()); // not a checkout: the start-up error names the model directory
    }
    println!(
        "first run: the models are not in {} yet; fetching them with {} (a few minutes, once)",
        text.parent().unwrap_or(&text).display(),
        setup.display()
    );
    let st = std::process::Command::new(&setup)
        .status()
        .with_context(|| format!("running {}", setup.display()))?;
    if !st.success() {
        bail!(
            "{} failed ({st}); run it by hand to see why",
            setup.display()
        );
    }
    Ok(())
}

/// The binary (not a core) times its own run for the wall-time figure it prints.
#[allow(clippy::disallowed_methods)]
fn wall_now() -> std::time::Instant {
    std::time::Instant::now()
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .init();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ste-vln: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
