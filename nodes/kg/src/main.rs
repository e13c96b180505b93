//! `kg`: build, inspect, verify, query and benchmark YE-KG files (see `ste-kg`).
//!
//! `kg build --from-bag TOUR.mcap --rooms ROOMS.yaml --out office.kg` builds a graph from the
//! robot's own recorded tour (`from_bag`, `ste_kg::tour`; crates/kg/FORMAT.md "Graphs from the
//! robot's own tour"); `kg embed-image IMAGE... --json` prints view-encoder features.
//!
//! `kg query "find the sink"` runs on the bundled demo KG (`data/demo_kg/demo.kg`) unless
//! `--kg FILE` (or env `STE_KG`) names another; it encodes the instruction with
//! all-MiniLM-L6-v2 (`ste-infer`, model fetched by `scripts/fetch_models.sh`) and searches with
//! the library default (`ste_kg::Search::default()`: the IVF index when the KG has one, else the
//! exact scan; `--exact` forces the exact scan, `--nprobe N` sets the probes).

mod bench;
#[cfg(feature = "encoder")]
mod from_bag;

/// `println!` that returns the write error instead of panicking, so `kg info | head` ends
/// quietly when the reader closes the pipe (see `main`).
macro_rules! println {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($t)*)?
    }};
}

use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use ste_kg::build::{self, Array2};
use ste_kg::{CoarseParams, FeatureDtype, Kg, Mix, Search, WriteOptions, synth};

#[derive(Parser)]
#[command(name = "kg", version, about = "YE-KG event knowledge graph tool")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Build a KG from event records + features, from a recorded tour with --from-bag, or a
    /// synthetic one with --synthetic.
    Build(BuildArgs),
    /// Generate the synthetic full-scale KG (same as `build --synthetic`).
    Synth(SynthArgs),
    /// Counts, label mix, degree statistics, clip-length histogram.
    Info(InfoArgs),
    /// Validate a KG file (checksum, shapes, ids, edges, features); exit non-zero on error.
    Verify(KgArg),
    /// Coarse retrieval for an instruction: seeds, subgraph, augmented instruction.
    Query(QueryArgs),
    /// Benchmark loading and retrieval (release build, pin to one core with taskset).
    Bench(bench::BenchArgs),
    /// Encode PNG/JPEG images with the view encoder (the KG's video features).
    EmbedImage(EmbedImageArgs),
}

#[derive(Args)]
struct EmbedImageArgs {
    /// PNG or JPEG files.
    #[arg(required = true)]
    images: Vec<PathBuf>,
    /// One JSON line per image: {"path", "encoder", "dim", "embedding"} (unit-normalised).
    #[arg(long)]
    json: bool,
    /// View encoder: efficientnet-lite0 (default) or dinov2-small.
    #[arg(long, default_value = "efficientnet-lite0")]
    encoder: String,
    /// Directory holding the encoder's model.onnx (default: <repo>/.cache/models/<encoder>).
    #[arg(long)]
    view_model_dir: Option<PathBuf>,
}

#[derive(Args, Clone)]
struct KgArg {
    /// KG file (default: env STE_KG, else the bundled demo KG).
    #[arg(long)]
    kg: Option<PathBuf>,
}

#[derive(Args)]
struct SynthArgs {
    /// Output file.
    #[arg(long, short)]
    out: PathBuf,
    /// Nodes.
    #[arg(long, default_value_t = 86_400)]
    nodes: usize,
    /// Videos (edges = nodes - videos).
    #[arg(long, default_value_t = 3_000)]
    videos: usize,
    /// Text-embedding dimension.
    #[arg(long, default_value_t = 384)]
    text_dim: usize,
    /// Video-feature dimension.
    #[arg(long, default_value_t = 768)]
    video_dim: usize,
    /// Seed.
    #[arg(long, default_value_t = 20_260_101)]
    seed: u64,
    /// IVF lists to build (0 = none).
    #[arg(long, default_value_t = 256)]
    ivf_lists: usize,
    /// Store features as f32 instead of f16.
    #[arg(long)]
    f32: bool,
}

#[derive(Args)]
struct BuildArgs {
    /// Generate the synthetic full-scale KG instead (see `kg synth --help` for its options).
    #[arg(long)]
    synthetic: bool,
    /// Event records (JSONL).
    #[arg(long, required_unless_present_any = ["synthetic", "from_bag"])]
    records: Option<PathBuf>,
    /// A recorded tour (MCAP, .db3 or a rosbag2 directory): colour images + TF/odometry.
    #[arg(long, conflicts_with_all = ["records", "synthetic"], requires = "rooms")]
    from_bag: Option<PathBuf>,
    /// With --from-bag: ROOMS.yaml (room polygons or time spans, optional named objects;
    /// a sim world file also works).
    #[arg(long)]
    rooms: Option<PathBuf>,
    /// With --from-bag: view encoder, efficientnet-lite0 (default) or dinov2-small.
    #[arg(long, default_value = "efficientnet-lite0")]
    encoder: String,
    /// With --from-bag: directory holding the view encoder's model.onnx.
    #[arg(long)]
    view_model_dir: Option<PathBuf>,
    /// With --from-bag: colour image topic (default: the Image/CompressedImage topic without
    /// `depth` in its name, preferring `color`).
    #[arg(long)]
    camera_topic: Option<String>,
    /// With --from-bag: frames per second taken from the camera (0 = every frame).
    #[arg(long, default_value_t = 2.0)]
    sample_hz: f64,
    /// With --from-bag: horizontal field of view, degrees (default: from camera_info).
    #[arg(long)]
    hfov_deg: Option<f64>,
    /// With --from-bag: cosine distance to a Scene's first frame that starts a new Scene.
    #[arg(long, default_value_t = ste_kg::tour::TourParams::default().scene_change)]
    scene_change: f32,
    /// With --from-bag: longest Scene, seconds.
    #[arg(long, default_value_t = ste_kg::tour::TourParams::default().max_scene_s)]
    max_scene_s: f64,
    /// With --from-bag: frames per view-encoder forward pass (tract runs single views fastest).
    #[arg(long, default_value_t = 1)]
    batch: usize,
    /// With --from-bag: objects at most this far (m) in front of the camera are named.
    #[arg(long, default_value_t = ste_kg::tour::TourParams::default().object_range_m)]
    object_range: f64,
    /// Output file.
    #[arg(long, short)]
    out: PathBuf,
    /// Text embeddings `.npy` [N, D] (default: encode descriptions with the text encoder).
    #[arg(long)]
    text_npy: Option<PathBuf>,
    /// Name of the encoder that made --text-npy / --features text (recorded in the metadata).
    #[arg(long)]
    text_encoder: Option<String>,
    /// Video features `.npy` [N, Dv].
    #[arg(long)]
    video_npy: Option<PathBuf>,
    /// A safetensors file with tensors `text` and/or `video` ([N, D]).
    #[arg(long)]
    features: Option<PathBuf>,
    /// No real video features: generate seeded synthetic ones with room structure (marked
    /// synthetic in the metadata).
    #[arg(long)]
    synthetic_video_seed: Option<u64>,
    /// Dimension of synthetic video features.
    #[arg(long, default_value_t = 768)]
    synthetic_video_dim: usize,
    /// Text encoder model directory (default: ste-infer's cache dir).
    #[arg(long)]
    encoder_dir: Option<PathBuf>,
    /// IVF lists to build (0 = none).
    #[arg(long, default_value_t = 0)]
    ivf_lists: usize,
    /// Store features as f32 instead of f16.
    #[arg(long)]
    f32: bool,
    /// Nodes (with --synthetic).
    #[arg(long, default_value_t = 86_400)]
    nodes: usize,
    /// Videos (with --synthetic).
    #[arg(long, default_value_t = 3_000)]
    videos: usize,
    /// Seed (with --synthetic).
    #[arg(long, default_value_t = 20_260_101)]
    seed: u64,
}

#[derive(Args)]
struct InfoArgs {
    #[command(flatten)]
    kg: KgArg,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct QueryArgs {
    /// The instruction (at most 1000 characters are used; longer ones are cut at a word boundary).
    instruction: String,
    #[command(flatten)]
    kg: KgArg,
    /// Print JSON: {"seeds": [...], "subgraph": [ids], "augmented": "..."}.
    #[arg(long)]
    json: bool,
    /// Seeds (top-K).
    #[arg(long, short, default_value_t = 5)]
    k: usize,
    /// BFS depth bound.
    #[arg(long, default_value_t = 8)]
    depth: usize,
    /// Subgraph size bound.
    #[arg(long, default_value_t = 64)]
    max_nodes: usize,
    /// Events in the augmented instruction.
    #[arg(long, default_value_t = 2)]
    events: usize,
    /// Scenes in the augmented instruction.
    #[arg(long, default_value_t = 1)]
    scenes: usize,
    /// IVF lists to probe (default: the library default, ste_kg::ivf::DEFAULT_NPROBE;
    /// exact search when the KG has no index).
    #[arg(long, conflicts_with = "exact")]
    nprobe: Option<usize>,
    /// Exact search (scan every node) even when the KG has an IVF index.
    #[arg(long)]
    exact: bool,
    /// Text encoder model directory.
    #[arg(long)]
    encoder_dir: Option<PathBuf>,
}

/// Default KG: env `STE_KG`, else the demo KG of this source tree, else `data/demo_kg/demo.kg`.
fn kg_path(arg: &KgArg) -> PathBuf {
    if let Some(p) = &arg.kg {
        return p.clone();
    }
    if let Some(p) = std::env::var_os("STE_KG") {
        return PathBuf::from(p);
    }
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/demo_kg/demo.kg");
    if src.exists() {
        return src;
    }
    PathBuf::from("data/demo_kg/demo.kg")
}

fn open(arg: &KgArg) -> Result<Kg> {
    let p = kg_path(arg);
    Kg::open(&p).with_context(|| format!("loading KG {}", p.display()))
}

/// The sentence encoder used for instructions and descriptions.
pub(crate) struct Encoder {
    #[cfg(feature = "encoder")]
    inner: ste_infer::TextEncoder,
}

impl Encoder {
    pub(crate) fn dim(&self) -> usize {
        #[cfg(feature = "encoder")]
        return self.inner.dim();
        #[cfg(not(feature = "encoder"))]
        unreachable!("no encoder in this build")
    }
    pub(crate) fn encode(&self, text: &str) -> Result<Vec<f32>> {
        #[cfg(feature = "encoder")]
        return Ok(self.inner.encode(text)?);
        #[cfg(not(feature = "encoder"))]
        {
            let _ = text;
            unreachable!("no encoder in this build")
        }
    }
}

/// Loads the text encoder from `dir` (default: ste-infer's model cache).
pub(crate) fn encoder(dir: &Option<PathBuf>) -> Result<Encoder> {
    #[cfg(feature = "encoder")]
    {
        let d = dir
            .clone()
            .unwrap_or_else(ste_infer::TextEncoder::default_dir);
        let inner = ste_infer::TextEncoder::load(&d).with_context(|| {
            format!(
                "loading the text encoder from {} (run scripts/fetch_models.sh)",
                d.display()
            )
        })?;
        Ok(Encoder { inner })
    }
    #[cfg(not(feature = "encoder"))]
    {
        let _ = dir;
        bail!("this kg was built without the `encoder` feature: no text encoder")
    }
}

fn progress(len: u64, msg: &'static str) -> indicatif::ProgressBar {
    let pb = if std::io::stderr().is_terminal() {
        indicatif::ProgressBar::new(len)
    } else {
        indicatif::ProgressBar::hidden()
    };
    pb.set_style(
        indicatif::ProgressStyle::with_template("{msg:12} [{bar:40}] {pos}/{len} ({eta})")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    pb.set_message(msg);
    pb
}

fn write(out: &Path, data: &ste_kg::KgData, f32: bool, ivf_lists: usize) -> Result<()> {
    let opts = WriteOptions {
        dtype: if f32 {
            FeatureDtype::F32
        } else {
            FeatureDtype::F16
        },
        ivf_lists: (ivf_lists > 0).then_some(ivf_lists),
        ivf_seed: 1,
    };
    if ivf_lists > 0 {
        eprintln!(
            "building IVF index ({ivf_lists} lists) and writing {}",
            out.display()
        );
    }
    ste_kg::write_kg(out, data, &opts).with_context(|| format!("writing {}", out.display()))?;
    let kg = Kg::open(out).with_context(|| format!("re-reading {}", out.display()))?;
    eprintln!(
        "wrote {}: {} nodes, {} edges, {:.1} MB",
        out.display(),
        kg.num_nodes(),
        kg.num_edges(),
        kg.file_len() as f64 / 1e6
    );
    Ok(())
}

fn synth(a: &SynthArgs) -> Result<()> {
    let p = synth::SynthParams {
        nodes: a.nodes,
        videos: a.videos,
        text_dim: a.text_dim,
        video_dim: a.video_dim,
        seed: a.seed,
        ..Default::default()
    };
    let pb = progress(a.nodes as u64, "generating");
    let data = synth::generate(&p, &mut |d, _| pb.set_position(d as u64))?;
    pb.finish_and_clear();
    write(&a.out, &data, a.f32, a.ivf_lists)
}

fn build_cmd(a: &BuildArgs) -> Result<()> {
    if let Some(bag) = &a.from_bag {
        #[cfg(feature = "encoder")]
        {
            let Some(rooms) = &a.rooms else {
                bail!("--from-bag needs --rooms ROOMS.yaml")
            };
            let encoder: ste_infer::ViewModel = a.encoder.parse().map_err(anyhow::Error::msg)?;
            if !(a.sample_hz >= 0.0 && a.sample_hz.is_finite()) {
                bail!("--sample-hz must be >= 0");
            }
            let d = ste_kg::tour::TourParams::default();
            return from_bag::build_from_bag(&from_bag::FromBag {
                bag: bag.clone(),
                rooms: rooms.clone(),
                out: a.out.clone(),
                encoder,
                view_model_dir: a.view_model_dir.clone(),
                text_encoder_dir: a.encoder_dir.clone(),
                camera_topic: a.camera_topic.clone(),
                sample_hz: a.sample_hz,
                hfov_deg: a.hfov_deg,
                params: ste_kg::tour::TourParams {
                    scene_change: a.scene_change,
                    max_scene_s: a.max_scene_s,
                    object_range_m: a.object_range,
                    ..d
                },
                f32: a.f32,
                batch: a.batch,
            });
        }
        #[cfg(not(feature = "encoder"))]
        {
            let _ = bag;
            bail!("this kg was built without the `encoder` feature: no view encoder for --from-bag")
        }
    }
    if a.synthetic {
        return synth(&SynthArgs {
            out: a.out.clone(),
            nodes: a.nodes,
            videos: a.videos,
            text_dim: 384,
            video_dim: 768,
            seed: a.seed,
            ivf_lists: if a.ivf_lists > 0 { a.ivf_lists } else { 256 },
            f32: a.f32,
        });
    }
    let Some(rec) = &a.records else {
        bail!("--records is required")
    };
    let nodes = build::read_records(rec)?;
    if nodes.is_empty() {
        bail!("{}: no records", rec.display());
    }
    let mut meta = BTreeMap::new();
    meta.insert("synthetic".to_string(), "false".to_string());
    meta.insert(
        "records".to_string(),
        rec.file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
    );
    let from_st = |name: &str| -> Result<Option<Array2>> {
        match &a.features {
            Some(f) => {
                let st = build::read_safetensors_array(f, name);
                match st {
                    Ok(x) => Ok(Some(x)),
                    Err(ste_kg::KgError::Features { reason, .. })
                        if reason.starts_with("no tensor") =>
                    {
                        Ok(None)
                    }
                    Err(e) => Err(e.into()),
                }
            }
            None => Ok(None),
        }
    };
    let text = match (&a.text_npy, from_st("text")?) {
        (Some(p), _) => {
            meta.insert(
                "text_encoder".into(),
                a.text_encoder
                    .clone()
                    .unwrap_or_else(|| format!("precomputed ({})", p.display())),
            );
            build::read_npy(p)?
        }
        (None, Some(x)) => {
            meta.insert("text_encoder".into(), "precomputed (features file)".into());
            x
        }
        (None, None) => {
            let enc = encoder(&a.encoder_dir)?;
            let pb = progress(nodes.len() as u64, "encoding");
            let mut data = Vec::with_capacity(nodes.len() * enc.dim());
            for (i, n) in nodes.iter().enumerate() {
                let v = enc
                    .encode(&n.description)
                    .with_context(|| format!("encoding record {}", i + 1))?;
                data.extend_from_slice(&v);
                pb.inc(1);
            }
            pb.finish_and_clear();
            meta.insert(
                "text_encoder".into(),
                "sentence-transformers/all-MiniLM-L6-v2 (ste-infer, tract)".into(),
            );
            Array2 {
                rows: nodes.len(),
                cols: enc.dim(),
                data,
            }
        }
    };
    let video = match (&a.video_npy, from_st("video")?, a.synthetic_video_seed) {
        (Some(p), _, _) => {
            meta.insert(
                "video_encoder".into(),
                format!("precomputed ({})", p.display()),
            );
            build::read_npy(p)?
        }
        (None, Some(x), _) => {
            meta.insert("video_encoder".into(), "precomputed (features file)".into());
            x
        }
        (None, None, Some(seed)) => {
            meta.insert("synthetic".into(), "video_features".into());
            meta.insert(
                "video_encoder".into(),
                format!("SYNTHETIC: seeded room-prototype features (seed={seed}, dim={}), not from a vision encoder", a.synthetic_video_dim),
            );
            build::synthetic_video_features(&nodes, a.synthetic_video_dim, seed)
        }
        (None, None, None) => bail!(
            "no video features: give --video-npy, --features with a `video` tensor, or --synthetic-video-seed"
        ),
    };
    let data = build::build_kg(nodes, rec, text, video, meta)?;
    write(&a.out, &data, a.f32, a.ivf_lists)
}

fn info(a: &InfoArgs) -> Result<()> {
    let kg = open(&a.kg)?;
    let s = kg.stats();
    let mut meta: Vec<(&String, &String)> = kg.metadata().iter().collect();
    meta.sort();
    if a.json {
        let m: BTreeMap<&String, &String> = meta.into_iter().collect();
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({"stats": s, "metadata": m}))?
        );
        return Ok(());
    }
    println!(
        "file        {} ({:.1} MB)",
        kg_path(&a.kg).display(),
        kg.file_len() as f64 / 1e6
    );
    for (k, v) in meta {
        println!("meta        {k} = {v}");
    }
    println!(
        "nodes       {}  (Event {}, Scene {}; event:scene = {:.2}:1)",
        s.nodes,
        s.events,
        s.scenes,
        s.events as f64 / s.scenes.max(1) as f64
    );
    println!("edges       {}", s.edges);
    println!("videos      {}", s.videos);
    println!(
        "dims        text {}, video {} ({:?})",
        kg.text_dim(),
        kg.video_dim(),
        kg.feature_dtype()
    );
    println!(
        "out-degree  mean {:.3}, max {}; in-degree max {}; sources {}, sinks {}",
        s.mean_out_degree, s.max_out_degree, s.max_in_degree, s.sources, s.sinks
    );
    println!(
        "out-degree histogram (0,1,2,3,>=4): {:?}",
        s.out_degree_hist
    );
    println!(
        "clip length: mean {:.2} s, unknown {}",
        s.clip_mean_s, s.clip_unknown
    );
    let max = s.clip_len_hist.iter().copied().max().unwrap_or(0).max(1);
    for (i, c) in s.clip_len_hist.iter().enumerate() {
        if *c > 0 {
            let label = if i == 30 {
                ">=30".to_string()
            } else {
                format!("{i:2}-{:<2}", i + 1)
            };
            println!("  {label:>6} s {c:7} {}", "#".repeat(c * 40 / max));
        }
    }
    println!(
        "ivf index   {}",
        kg.ivf()
            .map_or("none".to_string(), |v| format!("{} lists", v.lists))
    );
    Ok(())
}

fn query(a: &QueryArgs) -> Result<()> {
    let instruction = ste_kg::prepare_instruction(&a.instruction)?;
    let kg = open(&a.kg)?;
    let enc = encoder(&a.encoder_dir)?;
    let q = enc
        .encode(&instruction)
        .context("encoding the instruction")?;
    let p = CoarseParams {
        k: a.k,
        max_depth: a.depth,
        max_nodes: a.max_nodes,
        search: match (a.exact, a.nprobe) {
            (true, _) => Search::Exact,
            (false, Some(nprobe)) => Search::Ivf { nprobe },
            (false, None) => Search::default(),
        },
    };
    let sub = ste_kg::coarse(&kg, &q, &p)?;
    let ranked = ste_kg::rank_subgraph(&kg, &sub, &q)?;
    let ids: Vec<u32> = ranked.iter().map(|h| h.id).collect();
    let augmented = ste_kg::augment(
        &instruction,
        &kg,
        &ids,
        Mix {
            events: a.events,
            scenes: a.scenes,
        },
    );
    if a.json {
        let seeds: Vec<serde_json::Value> = sub
            .seeds
            .iter()
            .map(|h| {
                serde_json::json!({
                    "id": h.id, "score": h.score, "label": kg.label(h.id).as_str(),
                    "source_room": kg.source_room(h.id), "target_room": kg.target_room(h.id),
                    "text": kg.text(h.id),
                })
            })
            .collect();
        let out =
            serde_json::json!({"seeds": seeds, "subgraph": sub.nodes, "augmented": augmented});
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!("instruction: {instruction}");
    println!("seeds:");
    for h in &sub.seeds {
        println!(
            "  {:>6}  {:.4}  {:5}  {} -> {}  {}",
            h.id,
            h.score,
            kg.label(h.id).as_str(),
            kg.source_room(h.id),
            kg.target_room(h.id),
            kg.text(h.id)
        );
    }
    println!("subgraph ({} nodes): {:?}", sub.nodes.len(), sub.nodes);
    println!("augmented: {augmented}");
    Ok(())
}

#[cfg(feature = "encoder")]
fn embed_image(a: &EmbedImageArgs) -> Result<()> {
    let model: ste_infer::ViewModel = a.encoder.parse().map_err(anyhow::Error::msg)?;
    let dir = a
        .view_model_dir
        .clone()
        .unwrap_or_else(|| model.default_dir());
    let enc = ste_infer::ViewEncoder::load_with(
        &dir,
        &ste_infer::ViewEncoderOptions {
            model,
            ..Default::default()
        },
    )
    .with_context(|| {
        format!(
            "loading view encoder {model} from {} (run scripts/fetch_models.sh)",
            dir.display()
        )
    })?;
    for p in &a.images {
        let bytes = std::fs::read(p).with_context(|| format!("reading {}", p.display()))?;
        let img = ste_vision::decode_encoded_rgb8(&bytes)
            .with_context(|| format!("{}: not a decodable PNG or JPEG image", p.display()))?;
        let v = enc
            .encode(img.width as usize, img.height as usize, &img.data)
            .with_context(|| format!("encoding {}", p.display()))?;
        if a.json {
            let line = serde_json::json!({
                "path": p.display().to_string(),
                "encoder": enc.name(),
                "dim": v.len(),
                "embedding": v,
            });
            println!("{line}");
        } else {
            let norm = v.iter().map(|x| x * x).sum::<f32>().sqrt();
            let head: Vec<String> = v.iter().take(4).map(|x| format!("{x:.4}")).collect();
            println!(
                "{}  {}x{}  {} {}-d  norm {norm:.4}  [{}, ...]",
                p.display(),
                img.width,
                img.height,
                enc.name(),
                v.len(),
                head.join(", ")
            );
        }
    }
    Ok(())
}

#[cfg(not(feature = "encoder"))]
fn embed_image(_: &EmbedImageArgs) -> Result<()> {
    bail!("this kg was built without the `encoder` feature: no view encoder")
}

fn run() -> Result<()> {
    let cli = Cli::parse();
    match &cli.cmd {
        Cmd::Build(a) => build_cmd(a),
        Cmd::Synth(a) => synth(a),
        Cmd::Info(a) => info(a),
        Cmd::Verify(a) => {
            let kg = open(a)?;
            println!(
                "OK {}: {} nodes, {} edges, checksum {}",
                kg_path(a).display(),
                kg.num_nodes(),
                kg.num_edges(),
                kg.metadata().get("checksum").map_or("", String::as_str)
            );
            Ok(())
        }
        Cmd::Query(a) => query(a),
        Cmd::Bench(a) => bench::run(a),
        Cmd::EmbedImage(a) => embed_image(a),
    }
}

fn main() -> std::process::ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .init();
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        // the reader of our stdout went away (`kg info | head`): not a failure
        Err(e)
            if e.chain().any(|c| {
                c.downcast_ref::<std::io::Error>()
                    .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            }) =>
        {
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("kg: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
