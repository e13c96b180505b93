//! `policy-data`: imitation data for the STE-VLN policy from the simulator's office world (`sim`).
//!
//! Each episode is driven as a sequence of decisions on the simulator's free-space grid: at each stop the
//! robot renders a panorama of `--views` camera views (ste-infer's view encoder), proposes `--candidates`
//! waypoints in evenly spaced directions, each as far as the free space reaches up to `--step` metres (as
//! the navigator proposes them; masked when shorter than 0.3 m), and the shortest-path expert labels the decision: STOP inside the goal region, else the
//! candidate whose end is geodesically nearest the goal. Knowledge on: coarse retrieval from the office
//! world's own YE-KG (built here from expert tours of other training episodes: an Event at each room change,
//! a Scene on arriving in a room, their view features and MiniLM texts), fine retrieval at every decision
//! with the panorama's mean view feature (as the navigator), augmentation `I <EVENT> … <SCENE> …`, MiniLM token embeddings.
//!
//! Teacher forcing (no `--policy`): the expert's choice is followed. Relabelled rollouts (`--policy
//! <manifest>`): the given exported policy's choice is followed and the expert's choice at each visited state
//! is the label. `--eval` also prints the success rate of the followed agent.
//!
//! Output: `<out>/meta.json` and one `.npy` per array (the format `training/ste_policy/train.py` reads).
#![allow(clippy::print_stdout)]

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Parser;
use sim::episode::{Episode, Split, generate};
use sim::grid::Grid;
use sim::metrics::GoalSpace;
use sim::robot::BaseState;
use sim::sensors::{CameraSpec, Renderer};
use sim::world::World;
use ste_infer::{TextEncoder, ViewEncoder, ViewModel};
use ste_kg::{
    CoarseParams, Kg, KgData, Label, Mix, NodeRecord, Search, WriteOptions, augment, coarse, fine,
    write_kg,
};
use ste_policy::{
    Candidate, EngineKind, ExportedPolicy, Knowledge, Panorama, Policy, Step, TokenEmbeddings,
};

#[derive(Parser, Debug)]
#[command(about = "imitation data for the STE-VLN policy from the office simulator")]
struct Args {
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// Episodes to drive.
    #[arg(long, default_value_t = 40)]
    episodes: usize,
    /// Episodes of expert tours the office YE-KG is built from (train split, another seed).
    #[arg(long, default_value_t = 12)]
    tour_episodes: usize,
    /// Seed of the episodes.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// train or val_unseen.
    #[arg(long, default_value = "train")]
    split: String,
    /// Views per panorama (the navigator's `panorama_views`).
    #[arg(long, default_value_t = 12)]
    views: usize,
    /// Candidate directions per decision (the navigator proposes one per view).
    #[arg(long, default_value_t = 12)]
    candidates: usize,
    /// Farthest candidate, m (the navigator's `max_waypoint_distance`).
    #[arg(long, default_value_t = 3.0)]
    step: f64,
    /// Retrieved features n.
    #[arg(long, default_value_t = 3)]
    n: usize,
    /// Most decisions per episode.
    #[arg(long, default_value_t = 30)]
    max_decisions: usize,
    /// Follow this exported policy (relabelled rollouts) instead of the expert.
    #[arg(long)]
    policy: Option<PathBuf>,
    /// View encoder (efficientnet-lite0, dinov2-small).
    #[arg(long, default_value = "efficientnet-lite0")]
    view_encoder: String,
    /// Use this KG instead of building the office tours' KG.
    #[arg(long)]
    kg: Option<PathBuf>,
    /// Rendered width (the view encoder resizes to 224).
    #[arg(long, default_value_t = 320)]
    width: usize,
}

struct Env {
    world: World,
    grid: Grid,
    goal: GoalSpace,
    renderer: Renderer,
}

impl Env {
    fn new(base: &World, ep: &Episode) -> Result<Self> {
        let world = base.variant(ep.seed);
        let grid = Grid::new(&world);
        let goal = GoalSpace::new(&world, &grid, &ep.goal)
            .map_err(|e| anyhow::anyhow!("{}: {e}", ep.id))?;
        let renderer = Renderer::new(&world);
        Ok(Self {
            world,
            grid,
            goal,
            renderer,
        })
    }
    /// How far from `p` along `heading` the robot can go (0.05 m steps, up to `max`), its end
    /// `END_CLEARANCE` from the nearest obstacle.
    fn free_distance(&self, p: [f64; 2], heading: f64, max: f64) -> f64 {
        let (c, s) = (heading.cos(), heading.sin());
        let mut best = 0.0;
        let k = (max / 0.05).floor() as usize;
        for i in 1..=k {
            let d = i as f64 * 0.05;
            let Some(cell) = self.grid.cell([p[0] + d * c, p[1] + d * s]) else {
                break;
            };
            if !self.grid.free(cell) {
                break;
            }
            if f64::from(self.grid.clearance[cell]) >= END_CLEARANCE {
                best = d;
            }
        }
        best
    }
    fn geodesic(&self, p: [f64; 2]) -> f64 {
        self.goal.distance(&self.world, &self.grid, p)
    }
}

/// The navigator's `min_waypoint_distance`.
const MIN_DISTANCE: f64 = 0.3;
/// Clearance at a candidate's end: the Leo's footprint circumradius plus some room to turn.
const END_CLEARANCE: f64 = 0.55;

fn camera(width: usize) -> CameraSpec {
    let d = CameraSpec::default();
    let s = width as f64 / d.width as f64;
    CameraSpec {
        width,
        height: (d.height as f64 * s).round() as usize,
        fx: d.fx * s,
        fy: d.fy * s,
        cx: (width as f64 - 1.0) / 2.0,
        cy: (d.height as f64 * s - 1.0) / 2.0,
        ..d
    }
}

fn panorama(
    env: &Env,
    enc: &ViewEncoder,
    cam: &CameraSpec,
    x: f64,
    y: f64,
    yaw: f64,
    views: usize,
) -> Result<Panorama> {
    let headings: Vec<f32> = (0..views)
        .map(|i| wrap(i as f64 * std::f64::consts::TAU / views as f64) as f32)
        .collect();
    let mut frames = Vec::with_capacity(views);
    for &h in &headings {
        let s = BaseState {
            x,
            y,
            yaw: yaw + f64::from(h),
            v: 0.0,
            w: 0.0,
        };
        frames.push(env.renderer.render(&env.world, &s, cam).rgb);
    }
    let rgb: Vec<ste_infer::RgbView<'_>> = frames
        .iter()
        .map(|f| ste_infer::RgbView {
            width: cam.width,
            height: cam.height,
            data: f,
        })
        .collect();
    let feats = enc.encode_batch(&rgb)?;
    Ok(Panorama {
        features: feats.concat(),
        headings,
        dim: enc.dim(),
    })
}

fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let r = a.rem_euclid(t);
    if r > std::f64::consts::PI { r - t } else { r }
}

/// The candidates at (x, y, yaw) and the expert's label (C = STOP). Like the navigator's: one per
/// direction, as far as the free space reaches up to `max_distance` (ends kept `END_CLEARANCE` from
/// obstacles so the robot can turn there), valid from `MIN_DISTANCE` on; the label is the valid
/// candidate whose end is geodesically nearest the goal.
fn decide(
    env: &Env,
    x: f64,
    y: f64,
    yaw: f64,
    c: usize,
    max_distance: f64,
) -> (Vec<Candidate>, Vec<bool>, usize) {
    let mut cands = Vec::with_capacity(c);
    let mut valid = Vec::with_capacity(c);
    let mut best = (f64::INFINITY, c);
    for j in 0..c {
        let h = wrap(j as f64 * std::f64::consts::TAU / c as f64);
        let a = yaw + h;
        let d = env.free_distance([x, y], a, max_distance);
        let ok = d >= MIN_DISTANCE;
        cands.push(Candidate {
            heading: h as f32,
            distance: d.max(MIN_DISTANCE) as f32,
        });
        valid.push(ok);
        if ok {
            let g = env.geodesic([x + d * a.cos(), y + d * a.sin()]);
            if g < best.0 {
                best = (g, j);
            }
        }
    }
    let label = if env.goal.reached(&env.world, [x, y]) {
        c
    } else {
        best.1
    };
    (cands, valid, label)
}

/// The office world's own YE-KG from expert tours: Event at a room change, Scene on arrival.
fn build_kg(
    base: &World,
    tours: &[Episode],
    enc: &ViewEncoder,
    text: &TextEncoder,
    cam: &CameraSpec,
    args: &Args,
    path: &Path,
) -> Result<()> {
    let mut nodes: Vec<NodeRecord> = Vec::new();
    let mut video: Vec<f32> = Vec::new();
    let mut edges = Vec::new();
    for ep in tours {
        let env = Env::new(base, ep)?;
        let (mut x, mut y, mut yaw) = (ep.start[0], ep.start[1], ep.start[2]);
        let room_of = |x: f64, y: f64| {
            env.world
                .room_at([x, y])
                .map(|r| env.world.rooms[r].name.clone())
        };
        let mut room = room_of(x, y);
        let mut prev: Option<u32> = None;
        let mut order = 0u32;
        for _ in 0..args.max_decisions {
            let (cands, _valid, label) = decide(&env, x, y, yaw, args.candidates, args.step);
            if label >= cands.len() {
                break;
            }
            let h = f64::from(cands[label].heading);
            yaw = wrap(yaw + h);
            let d = f64::from(cands[label].distance);
            x += d * yaw.cos();
            y += d * yaw.sin();
            let now = room_of(x, y);
            if now.is_some() && now != room {
                let src = room.clone().unwrap_or_else(|| "corridor".into());
                let dst = now.clone().unwrap_or_default();
                let feat = panorama(&env, enc, cam, x, y, yaw, 1)?.features;
                let objects: Vec<String> = env
                    .world
                    .objects
                    .iter()
                    .filter(|o| env.world.rooms.get(o.room).is_some_and(|r| r.name == dst))
                    .map(|o| o.name.clone())
                    .collect();
                for (label, action, description) in [
                    (
                        Label::Event,
                        "walk through the door".to_owned(),
                        format!("walk from the {src} through the door into the {dst}"),
                    ),
                    (
                        Label::Scene,
                        "look around".to_owned(),
                        if objects.is_empty() {
                            format!("the {dst}")
                        } else {
                            format!("the {dst} with the {}", objects.join(", the "))
                        },
                    ),
                ] {
                    let id = nodes.len() as u32;
                    nodes.push(NodeRecord {
                        label,
                        video: ep.id.clone(),
                        order,
                        source_room: if label == Label::Event {
                            src.clone()
                        } else {
                            dst.clone()
                        },
                        action,
                        target_room: dst.clone(),
                        description,
                        clip_s: None,
                    });
                    video.extend_from_slice(&feat);
                    if let Some(p) = prev {
                        edges.push((p, id));
                    }
                    prev = Some(id);
                    order += 1;
                }
                room = now;
            }
        }
    }
    if nodes.is_empty() {
        bail!("the tours crossed no room boundary: no KG");
    }
    let mut text_rows = Vec::with_capacity(nodes.len() * text.dim());
    for n in &nodes {
        text_rows.extend(text.encode(&n.description)?);
    }
    let mut data = KgData {
        text_dim: text.dim(),
        video_dim: enc.dim(),
        nodes,
        text: text_rows,
        video,
        edges,
        ..Default::default()
    };
    data.meta.insert("video_encoder".into(), enc.name().into());
    data.meta
        .insert("text_encoder".into(), "all-MiniLM-L6-v2".into());
    data.meta.insert(
        "generator".into(),
        format!(
            "policy-data office tours: {} episodes, seed {}",
            tours.len(),
            args.seed + 7919
        ),
    );
    write_kg(path, &data, &WriteOptions::default())?;
    Ok(())
}

#[derive(Default)]
struct Samples {
    view_feats: Vec<f32>,
    view_headings: Vec<f32>,
    know_feats: Vec<f32>,
    know_mask: Vec<f32>,
    cand_headings: Vec<f32>,
    cand_dist: Vec<f32>,
    cand_mask: Vec<f32>,
    label: Vec<i64>,
    text_aug: Vec<i64>,
    text_plain: Vec<i64>,
    episode: Vec<i64>,
}

fn write_npy(path: &Path, shape: &[usize], descr: &str, bytes: &[u8]) -> Result<()> {
    let dims: Vec<String> = shape.iter().map(ToString::to_string).collect();
    let shape_s = if dims.len() == 1 {
        format!("({},)", dims[0])
    } else {
        format!("({})", dims.join(", "))
    };
    let mut header =
        format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_s}, }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut f = std::fs::File::create(path).with_context(|| path.display().to_string())?;
    f.write_all(b"\x93NUMPY\x01\x00")?;
    f.write_all(&(header.len() as u16).to_le_bytes())?;
    f.write_all(header.as_bytes())?;
    f.write_all(bytes)?;
    Ok(())
}

fn f32s(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}
fn i64s(v: &[i64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .init();
    let args = Args::parse();
    let split = match args.split.as_str() {
        "train" => Split::Train,
        "val_unseen" => Split::ValUnseen,
        other => bail!("--split {other:?}: train or val_unseen"),
    };
    let vm: ViewModel = args.view_encoder.parse().map_err(anyhow::Error::msg)?;
    let enc = ViewEncoder::load(vm)?;
    let text = TextEncoder::load(&TextEncoder::default_dir())?;
    let base = World::office();
    let cam = camera(args.width);
    std::fs::create_dir_all(&args.out)?;

    let kg_path = match &args.kg {
        Some(p) => p.clone(),
        None => {
            let p = args.out.join("office_tours.kg");
            let tours = generate(&base, args.tour_episodes, args.seed + 7919, Split::Train);
            build_kg(&base, &tours, &enc, &text, &cam, &args, &p)?;
            p
        }
    };
    let kg = Kg::open(&kg_path)?;
    let kg_sha = ste_infer::sha256_hex(kg.file_bytes());
    let policy = match &args.policy {
        Some(m) => {
            let p = ExportedPolicy::load(m, EngineKind::Tract)?;
            p.check_kg(&kg)?;
            Some(p)
        }
        None => None,
    };

    let episodes = generate(&base, args.episodes, args.seed, split);
    let mut s = Samples::default();
    let mut texts: Vec<TokenEmbeddings> = Vec::new();
    let mut text_ids: HashMap<String, i64> = HashMap::new();
    let mut text_id = |t: &str, texts: &mut Vec<TokenEmbeddings>| -> Result<i64> {
        if let Some(&i) = text_ids.get(t) {
            return Ok(i);
        }
        texts.push(TokenEmbeddings::encode(&text, t)?);
        let i = texts.len() as i64 - 1;
        text_ids.insert(t.to_owned(), i);
        Ok(i)
    };
    let (mut successes, mut expert_agree, mut decisions) = (0usize, 0usize, 0usize);
    for (e, ep) in episodes.iter().enumerate() {
        let env = Env::new(&base, ep)?;
        let q = text.encode(&ep.instruction)?;
        let sub = coarse(
            &kg,
            &q,
            &CoarseParams {
                search: Search::Exact,
                ..Default::default()
            },
        )?;
        let room = ste_policy::goal_room(&kg, &sub).unwrap_or("").to_owned();
        let goal = ste_policy::goal_nodes(&kg, &sub, &room);
        let plain = text_id(&ep.instruction, &mut texts)?;
        let (mut x, mut y, mut yaw) = (ep.start[0], ep.start[1], ep.start[2]);
        let mut stopped = false;
        for _ in 0..args.max_decisions {
            let pano = panorama(&env, &enc, &cam, x, y, yaw, args.views)?;
            // fine retrieval with the panorama's mean feature, as the navigator queries it
            let mut mean = vec![0f32; pano.dim];
            for i in 0..pano.views() {
                for (m, x) in mean.iter_mut().zip(pano.view(i)) {
                    *m += x / pano.views() as f32;
                }
            }
            let res = fine(&kg, &sub, &mean, args.n)?;
            let know = Knowledge::from_fine(&kg, &res, &goal)?;
            let ranked: Vec<u32> = res
                .hits
                .iter()
                .map(|h| h.id)
                .chain(res.next.iter().copied())
                .collect();
            let aug_text = augment(&ep.instruction, &kg, &ranked, Mix::default());
            let aug = text_id(&aug_text, &mut texts)?;
            let (cands, valid, label) = decide(&env, x, y, yaw, args.candidates, args.step);
            let c = cands.len();
            s.view_feats.extend_from_slice(&pano.features);
            s.view_headings
                .extend(pano.headings.iter().flat_map(|&h| [h.sin(), h.cos()]));
            let mut kf = know.retrieved.clone();
            kf.resize(args.n * enc.dim(), 0.0);
            s.know_feats.extend(kf);
            s.know_mask
                .extend((0..args.n).map(|i| if i < know.n() { 1.0 } else { 0.0 }));
            s.cand_headings.extend(
                cands
                    .iter()
                    .flat_map(|c| [c.heading.sin(), c.heading.cos()]),
            );
            s.cand_dist.extend(cands.iter().map(|c| c.distance));
            s.cand_mask
                .extend(valid.iter().map(|&v| if v { 1.0 } else { 0.0 }));
            s.label.push(label as i64);
            s.text_aug.push(aug);
            s.text_plain.push(plain);
            s.episode.push(e as i64);
            decisions += 1;
            let chosen = match &policy {
                None => label,
                Some(p) => {
                    // Feed what the policy was trained on (its manifest's weights.variant).
                    let uses = p.knowledge_use();
                    let (aug_on, know_on) = (uses.augmented_instruction, uses.retrieved_features);
                    let instr = &texts[if aug_on { aug } else { plain } as usize];
                    let off = Knowledge::off(know.dim);
                    let k = if know_on { &know } else { &off };
                    let mut sc = p.step(&Step {
                        instruction: instr,
                        panorama: &pano,
                        knowledge: k,
                        candidates: &cands,
                    })?;
                    for (i, v) in valid.iter().enumerate() {
                        if !v {
                            sc.candidates[i] = f32::NEG_INFINITY;
                        }
                    }
                    match sc.action() {
                        ste_policy::Action::Stop => c,
                        ste_policy::Action::Candidate(i) => i,
                    }
                }
            };
            expert_agree += usize::from(chosen == label);
            if chosen >= c {
                stopped = true;
                break;
            }
            let h = f64::from(cands[chosen].heading);
            yaw = wrap(yaw + h);
            let d = f64::from(cands[chosen].distance);
            x += d * yaw.cos();
            y += d * yaw.sin();
        }
        let ok = stopped && env.goal.reached(&env.world, [x, y]);
        successes += usize::from(ok);
        println!(
            "{} {:?}: {}",
            ep.id,
            ep.instruction,
            if ok { "success" } else { "fail" }
        );
    }
    let n = s.label.len();
    if n == 0 {
        bail!("no samples");
    }
    let (v, d, c, k) = (args.views, enc.dim(), args.candidates, args.n);
    let l = texts.iter().map(|t| t.len).max().unwrap_or(1);
    let mut tx = vec![0f32; texts.len() * l * 384];
    for (i, t) in texts.iter().enumerate() {
        tx[i * l * 384..i * l * 384 + t.data.len()].copy_from_slice(&t.data);
    }
    let o = &args.out;
    write_npy(
        &o.join("texts.npy"),
        &[texts.len(), l, 384],
        "<f4",
        &f32s(&tx),
    )?;
    write_npy(
        &o.join("text_len.npy"),
        &[texts.len()],
        "<i8",
        &i64s(&texts.iter().map(|t| t.len as i64).collect::<Vec<_>>()),
    )?;
    write_npy(
        &o.join("view_feats.npy"),
        &[n, v, d],
        "<f4",
        &f32s(&s.view_feats),
    )?;
    write_npy(
        &o.join("view_headings.npy"),
        &[n, v, 2],
        "<f4",
        &f32s(&s.view_headings),
    )?;
    write_npy(
        &o.join("know_feats.npy"),
        &[n, k, d],
        "<f4",
        &f32s(&s.know_feats),
    )?;
    write_npy(
        &o.join("know_mask.npy"),
        &[n, k],
        "<f4",
        &f32s(&s.know_mask),
    )?;
    write_npy(
        &o.join("cand_headings.npy"),
        &[n, c, 2],
        "<f4",
        &f32s(&s.cand_headings),
    )?;
    write_npy(
        &o.join("cand_dist.npy"),
        &[n, c],
        "<f4",
        &f32s(&s.cand_dist),
    )?;
    write_npy(
        &o.join("cand_mask.npy"),
        &[n, c],
        "<f4",
        &f32s(&s.cand_mask),
    )?;
    write_npy(&o.join("label.npy"), &[n], "<i8", &i64s(&s.label))?;
    write_npy(&o.join("text_aug.npy"), &[n], "<i8", &i64s(&s.text_aug))?;
    write_npy(&o.join("text_plain.npy"), &[n], "<i8", &i64s(&s.text_plain))?;
    write_npy(&o.join("episode.npy"), &[n], "<i8", &i64s(&s.episode))?;
    let meta = serde_json::json!({
        "world": "office", "split": args.split, "seed": args.seed, "episodes": episodes.len(),
        "samples": n, "texts": texts.len(), "views": v, "candidates": c, "retrieved": k,
        "d_view": d, "d_text": 384, "view_encoder": enc.name(), "step_m": args.step,
        "kg": {"file": kg_path.display().to_string(), "sha256": kg_sha, "nodes": kg.num_nodes()},
        "follower": args.policy.as_ref().map_or("expert".to_owned(), |p| p.display().to_string()),
        "success_rate": successes as f64 / episodes.len().max(1) as f64,
        "agreement_with_expert": expert_agree as f64 / decisions.max(1) as f64,
    });
    std::fs::write(o.join("meta.json"), serde_json::to_string_pretty(&meta)?)?;
    println!("{}", serde_json::to_string(&meta)?);
    Ok(())
}
