//! Per-step cost of one STE-VLN decision, tract vs ONNX Runtime in one run: encode the augmented
//! instruction (MiniLM token embeddings), encode the views (ste-infer's view encoder; cached from capture on
//! the robot, so outside the decision), fine retrieval + augmentation, the policy forward, and the
//! knowledge-guided baseline.
//!
//! `taskset -c 0 cargo bench -p ste-policy --bench step [--features ort]` (ORT_DYLIB_PATH for ort; the
//! models from scripts/fetch_models.sh; STE_POLICY_BENCH_MANIFEST=<manifest> adds another policy, e.g. the
//! paper's d = 768 configuration exported by training/).
#![allow(clippy::disallowed_methods)] // a benchmark reads the clock; no core logic here.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use ste_infer::{
    EncoderOptions, EngineKind, TextEncoder, ViewEncoder, ViewEncoderOptions, ViewModel,
};
use ste_kg::{CoarseParams, Kg, Mix, Search, WriteOptions, augment, coarse, fine, synth, write_kg};
use ste_policy::{
    BaselineParams, Candidate, ExportedPolicy, Knowledge, KnowledgeBaseline, Panorama, Policy,
    Step, TokenEmbeddings,
};

const VIEWS: usize = 12;
const CANDIDATES: usize = 8;
const N: usize = 3;

fn time<F: FnMut()>(n: usize, mut f: F) -> Vec<Duration> {
    for _ in 0..3 {
        f();
    }
    (0..n)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed()
        })
        .collect()
}

fn row(name: &str, mut v: Vec<Duration>) -> f64 {
    v.sort();
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    let p = |q: f64| ms(v[((v.len() as f64 - 1.0) * q).round() as usize]);
    let mean = v.iter().map(|d| ms(*d)).sum::<f64>() / v.len() as f64;
    println!(
        "| {name:<46} | {:>5} | {:>9.3} | {:>9.3} | {:>9.3} |",
        v.len(),
        p(0.5),
        p(0.99),
        mean
    );
    p(0.5)
}

fn engines() -> Vec<EngineKind> {
    let mut v = vec![EngineKind::Tract];
    if cfg!(feature = "ort") && std::env::var_os("ORT_DYLIB_PATH").is_some() {
        v.push(EngineKind::Ort);
    }
    v
}

fn main() -> anyhow::Result<()> {
    if std::env::args().any(|a| a == "--list") {
        return Ok(());
    }
    let iters: usize = std::env::var("STE_BENCH_ITERS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(50);
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("models");
    let mut manifests: Vec<PathBuf> = vec![models.join("random_init.manifest.json")];
    if let Some(extra) = std::env::var_os("STE_POLICY_BENCH_MANIFEST") {
        manifests.push(PathBuf::from(extra));
    }

    // A KG with the view encoder's dimension; the coarse subgraph as ste-kg's defaults make it.
    let view_encoder = "efficientnet-lite0";
    let d_view = 1280;
    let sp = synth::SynthParams {
        nodes: 5000,
        videos: 200,
        text_dim: 384,
        video_dim: d_view,
        ..Default::default()
    };
    let data = synth::generate(&sp, &mut |_, _| {})?;
    let dir = tempfile::tempdir()?;
    let kg_path = dir.path().join("bench.kg");
    write_kg(&kg_path, &data, &WriteOptions::default())?;
    let kg = Kg::open(&kg_path)?;
    let q = kg.text_embeddings()?.row(11);
    let sub = coarse(
        &kg,
        &q,
        &CoarseParams {
            search: Search::Exact,
            ..Default::default()
        },
    )?;
    let vf = kg.video_features()?;
    let view_rows: Vec<Vec<f32>> = (0..VIEWS)
        .map(|i| vf.row(sub.nodes[i % sub.nodes.len()] as usize))
        .collect();
    let pano = Panorama {
        features: view_rows.concat(),
        headings: (0..VIEWS)
            .map(|i| i as f32 * std::f32::consts::TAU / VIEWS as f32)
            .collect(),
        dim: d_view,
    };
    let cands: Vec<Candidate> = (0..CANDIDATES)
        .map(|i| Candidate {
            heading: i as f32 * 0.7 - 2.4,
            distance: 1.0 + 0.2 * i as f32,
        })
        .collect();
    let fwd = &view_rows[0];
    let res = fine(&kg, &sub, fwd, N)?;
    let goal = ste_policy::goal_nodes(&kg, &sub, ste_policy::goal_room(&kg, &sub).unwrap_or(""));
    let know = Knowledge::from_fine(&kg, &res, &goal)?;
    let ranked: Vec<u32> = res
        .hits
        .iter()
        .map(|h| h.id)
        .chain(res.next.iter().copied())
        .collect();
    let instruction = "I am thirsty, find the water for me";
    let augmented = augment(instruction, &kg, &ranked, Mix::default());

    println!(
        "one decision: {VIEWS} views (d_view {d_view}), n = {N}, {CANDIDATES} candidates, subgraph {} nodes",
        sub.nodes.len()
    );
    println!(
        "| {:<46} | {:>5} | {:>9} | {:>9} | {:>9} |",
        "stage", "n", "p50 ms", "p99 ms", "mean ms"
    );
    println!(
        "|{:-<48}|{:->7}|{:->11}|{:->11}|{:->11}|",
        "", "", "", "", ""
    );
    let fine_ms = row(
        "fine retrieval + augment (ste-kg)",
        time(iters * 20, || {
            let r = fine(&kg, &sub, fwd, N).expect("fine");
            let ranked: Vec<u32> = r
                .hits
                .iter()
                .map(|h| h.id)
                .chain(r.next.iter().copied())
                .collect();
            std::hint::black_box(augment(instruction, &kg, &ranked, Mix::default()));
        }),
    );
    let know_ms = row(
        "knowledge rows from the fine result",
        time(iters * 20, || {
            std::hint::black_box(Knowledge::from_fine(&kg, &res, &goal).expect("know"));
        }),
    );
    let base = KnowledgeBaseline::new(BaselineParams {
        view_encoder: view_encoder.into(),
        view_dim: d_view,
        stop_threshold: 0.9,
        stop_any_view: false,
        next_weight: 1.0,
    })?;

    for engine in engines() {
        let enc = TextEncoder::load_with(
            &TextEncoder::default_dir(),
            &EncoderOptions {
                engine,
                ..Default::default()
            },
        );
        let (instr, text_ms) = match enc {
            Ok(enc) => {
                let t = TokenEmbeddings::encode(&enc, &augmented)?;
                let label = format!("[{engine}] encode I'_t ({} tokens, MiniLM)", t.len);
                let ms = row(
                    &label,
                    time(iters, || {
                        std::hint::black_box(enc.encode_tokens(&augmented).expect("encode"));
                    }),
                );
                (t, Some(ms))
            }
            Err(e) => {
                println!("| [{engine}] encode I'_t: SKIP ({e}) |");
                (TokenEmbeddings::new(vec![0.01; 60 * 384], 60, 384)?, None)
            }
        };
        // The views: one 640×480 colour image (the D435's) through the view encoder, resize and
        // normalisation included; on the robot they are encoded at capture, before the decision.
        let view_opts = ViewEncoderOptions {
            model: ViewModel::EfficientNetLite0,
            engine,
            ..Default::default()
        };
        match ViewEncoder::load_with(&ViewModel::EfficientNetLite0.default_dir(), &view_opts) {
            Ok(venc) => {
                let (w, h) = (640, 480);
                let rgb: Vec<u8> = (0..w * h * 3).map(|i| (i * 7 % 251) as u8).collect();
                let f = venc.encode(w, h, &rgb)?;
                assert_eq!(
                    f.len(),
                    d_view,
                    "the view encoder gives the policy's d_view"
                );
                let ms = row(
                    &format!("[{engine}] encode 1 view (640x480, EfficientNet-Lite0)"),
                    time(iters / 5 + 1, || {
                        std::hint::black_box(venc.encode(w, h, &rgb).expect("view"));
                    }),
                );
                println!(
                    "| [{engine}] encode the panorama ({VIEWS} views, at capture) | {:>5} | {:>9.3} |           |           |",
                    "-",
                    ms * VIEWS as f64
                );
            }
            Err(e) => println!("| [{engine}] encode views: SKIP ({e}) |"),
        }
        let step = Step {
            instruction: &instr,
            panorama: &pano,
            knowledge: &know,
            candidates: &cands,
        };
        for m in &manifests {
            let p = ExportedPolicy::load(m, engine)?;
            let d = p.manifest().dims;
            let stem = m
                .file_name()
                .and_then(|n| n.to_str())
                .map_or("?", |n| n.trim_end_matches(".manifest.json"));
            let label = format!(
                "[{engine}] policy forward {stem} (d={}, H={})",
                d.d_model, d.heads
            );
            let pol_ms = row(
                &label,
                time(iters, || {
                    std::hint::black_box(p.step(&step).expect("step"));
                }),
            );
            if let Some(t) = text_ms {
                println!(
                    "| [{engine}] DECISION = I'_t + fine + knowledge + forward {stem} | {:>5} | {:>9.3} |           |           |",
                    "-",
                    t + fine_ms + know_ms + pol_ms
                );
            }
        }
    }
    let step_b = Step {
        instruction: &TokenEmbeddings::new(vec![0.0; 384], 1, 384)?,
        panorama: &pano,
        knowledge: &know,
        candidates: &cands,
    };
    row(
        "knowledge-guided baseline step",
        time(iters * 20, || {
            std::hint::black_box(base.step(&step_b).expect("baseline"));
        }),
    );
    Ok(())
}
