//! `kg bench`: load (cold, warm, and each load pass alone), coarse (exact / IVF per probe
//! count / plain f32 scan), fine and text-encoding timings at full scale, printed as a
//! Markdown table. Run it in release, pinned to one core:
//! `taskset -c 0 target/release/kg bench --kg /tmp/synth.kg --encoder-dir .cache/models/all-MiniLM-L6-v2`.
#![allow(clippy::disallowed_methods)] // a benchmark reads the clock

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::Args;
use ste_kg::{CoarseParams, FeatureDtype, Features, FineResult, Kg, Search, synth};

/// Benchmark options.
#[derive(Args)]
pub struct BenchArgs {
    /// The (synthetic, full-scale) KG to benchmark.
    #[arg(long)]
    kg: PathBuf,
    /// Coarse queries.
    #[arg(long, default_value_t = 300)]
    queries: usize,
    /// Fine steps.
    #[arg(long, default_value_t = 20_000)]
    steps: usize,
    /// Consecutive fine steps per subgraph in the episode measurement (one instruction, one
    /// subgraph, many views).
    #[arg(long, default_value_t = 50)]
    episode: usize,
    /// Top-K.
    #[arg(long, default_value_t = 5)]
    k: usize,
    /// IVF probe counts to measure (recall@K vs exact and latency).
    #[arg(long, value_delimiter = ',', default_value = "4,8,12,16,24,32,64")]
    nprobe: Vec<usize>,
    /// Text encoder dir (skip encoding timing when absent).
    #[arg(long)]
    encoder_dir: Option<PathBuf>,
    /// Instructions (JSONL with an `instruction` field) for the encoding rows.
    #[arg(long)]
    instructions: Option<PathBuf>,
    /// Load repetitions (warm load and each pass: median).
    #[arg(long, default_value_t = 5)]
    load_reps: usize,
    /// Realistic-recall mode (`scripts/bench-kg-realistic`): held-out query embeddings
    /// `.npy` [Q, D]; the first `--tune` rows choose `nprobe`, the rest are timed.
    #[arg(long, requires = "truth_npy")]
    queries_npy: Option<PathBuf>,
    /// Exact top-K node ids of every query, `.npy` [Q, K] (float32), from an independent exact
    /// search (FAISS `IndexFlatIP` over the f32 embeddings).
    #[arg(long)]
    truth_npy: Option<PathBuf>,
    /// Queries of the tuning split (realistic mode).
    #[arg(long, default_value_t = 500)]
    tune: usize,
    /// Recall@K the tuning split must reach to pick `nprobe` (realistic mode).
    #[arg(long, default_value_t = 0.99)]
    target_recall: f64,
    /// Also write the realistic-mode results as one JSON object here.
    #[arg(long)]
    json_out: Option<PathBuf>,
}

/// Probe counts tried on the tuning split (realistic mode).
const REAL_NPROBE: &[usize] = &[1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64, 96, 128, 192, 256];

fn recall_of(kg: &Kg, qs: &[Vec<f32>], truth: &[Vec<u32>], k: usize, s: Search) -> Result<f64> {
    let mut hit = 0usize;
    for (q, t) in qs.iter().zip(truth) {
        let h = ste_kg::top_k(kg, q, k, s)?;
        hit += h.iter().filter(|x| t.contains(&x.id)).count();
    }
    Ok(hit as f64 / (k * qs.len()).max(1) as f64)
}

/// Held-out queries on a KG of real sentences: `nprobe` chosen on the tuning split (smallest
/// reaching `--target-recall`), then recall and per-query latency on the test split, one
/// query at a time (the thread count is the caller's: pin with `taskset -c 0`).
fn realistic(a: &BenchArgs, qpath: &Path) -> Result<()> {
    let kg = Kg::open(&a.kg)?;
    let tp = a.truth_npy.as_ref().context("--truth-npy is required")?;
    let q = ste_kg::build::read_npy(qpath)?;
    let t = ste_kg::build::read_npy(tp)?;
    anyhow::ensure!(
        q.cols == kg.text_dim(),
        "queries have {} columns, the KG's text dim is {}",
        q.cols,
        kg.text_dim()
    );
    anyhow::ensure!(
        t.rows == q.rows && t.cols >= a.k,
        "truth is [{}, {}], need [{}, >= {}]",
        t.rows,
        t.cols,
        q.rows,
        a.k
    );
    anyhow::ensure!(a.tune < q.rows, "--tune {} leaves no test queries", a.tune);
    let qs: Vec<Vec<f32>> = q.data.chunks(q.cols).map(<[f32]>::to_vec).collect();
    let truth: Vec<Vec<u32>> = t
        .data
        .chunks(t.cols)
        .map(|r| r[..a.k].iter().map(|&x| x as u32).collect())
        .collect();
    let (tq, xq) = qs.split_at(a.tune);
    let (tt, xt) = truth.split_at(a.tune);
    let lists = kg.ivf().map_or(0, |v| v.lists);
    let mut tuning = Vec::new();
    let mut chosen = None;
    if lists > 0 {
        for &np in REAL_NPROBE.iter().filter(|&&n| n <= lists) {
            let r = recall_of(&kg, tq, tt, a.k, Search::Ivf { nprobe: np })?;
            tuning.push((np, r));
            if r >= a.target_recall {
                chosen = Some(np);
                break;
            }
        }
    }
    let time = |s: Search| -> Result<(f64, f64, f64, f64)> {
        for q in xq.iter().take(50) {
            std::hint::black_box(ste_kg::top_k(&kg, q, a.k, s)?); // warm-up
        }
        let mut tt = Vec::with_capacity(xq.len());
        let mut hit = 0usize;
        for (q, t) in xq.iter().zip(xt) {
            let t0 = Instant::now();
            let h = ste_kg::top_k(&kg, q, a.k, s)?;
            tt.push(t0.elapsed());
            hit += h.iter().filter(|x| t.contains(&x.id)).count();
        }
        let mean = tt.iter().map(Duration::as_secs_f64).sum::<f64>() / tt.len() as f64 * 1e3;
        let recall = hit as f64 / (a.k * xq.len()) as f64;
        Ok((recall, pct(&mut tt, 0.5), pct(&mut tt, 0.99), mean))
    };
    let exact = time(Search::Exact)?;
    let ivf = match chosen {
        Some(np) => Some((np, time(Search::Ivf { nprobe: np })?)),
        None => None,
    };
    println!(
        "ours: {} nodes, {} lists, {} tuning / {} test queries, K = {}, load average {}",
        kg.num_nodes(),
        lists,
        tq.len(),
        xq.len(),
        a.k,
        load_avg()
    );
    println!(
        "tuning (recall@{} per nprobe): {}",
        a.k,
        tuning
            .iter()
            .map(|(n, r)| format!("{n}: {r:.4}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!(
        "| ours (ste-kg), exact f16 scan | test recall@{} {:.4} | {:.3} ms | {:.3} ms | {:.3} ms |",
        a.k, exact.0, exact.1, exact.2, exact.3
    );
    if let Some((np, r)) = ivf {
        println!(
            "| ours (ste-kg), IVF {lists} lists int8 + re-rank, nprobe {np} (tuned) | test recall@{} {:.4} | {:.3} ms | {:.3} ms | {:.3} ms |",
            a.k, r.0, r.1, r.2, r.3
        );
    }
    if let Some(out) = &a.json_out {
        let j = serde_json::json!({
            "nodes": kg.num_nodes(), "lists": lists, "k": a.k,
            "tune": tq.len(), "test": xq.len(), "target_recall": a.target_recall,
            "tuning": tuning,
            "exact": {"recall": exact.0, "p50_ms": exact.1, "p99_ms": exact.2, "mean_ms": exact.3},
            "ivf": ivf.map(|(np, r)| serde_json::json!({"nprobe": np, "recall": r.0, "p50_ms": r.1, "p99_ms": r.2, "mean_ms": r.3})),
        });
        std::fs::write(out, serde_json::to_string_pretty(&j)?)?;
    }
    Ok(())
}

fn pct(v: &mut [Duration], p: f64) -> f64 {
    v.sort();
    let i = ((v.len() as f64 - 1.0) * p).round() as usize;
    v[i].as_secs_f64() * 1e3
}

fn median_ms<F: FnMut()>(reps: usize, mut f: F) -> f64 {
    let mut v: Vec<Duration> = (0..reps.max(1))
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed()
        })
        .collect();
    pct(&mut v, 0.5)
}

fn rss_kb() -> (u64, u64, u64) {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let get = |k: &str| {
        s.lines()
            .find(|l| l.starts_with(k))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|x| x.parse().ok())
            .unwrap_or(0)
    };
    (get("VmRSS:"), get("RssAnon:"), get("RssFile:"))
}

fn drop_cache(path: &Path) -> Result<()> {
    let f = std::fs::File::open(path)?;
    rustix::fs::fadvise(&f, 0, None, rustix::fs::Advice::DontNeed)?;
    Ok(())
}

fn load_avg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().map(str::to_string))
        .unwrap_or_else(|| "?".into())
}

fn default_instructions() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/demo_kg/instructions.jsonl")
}

struct Row(String);
impl Row {
    fn print(rows: &[Row]) {
        println!("| measurement | p50 | p99 | paper (RTX 4090) | goal |");
        println!("|---|---|---|---|---|");
        for r in rows {
            println!("{}", r.0);
        }
    }
}

/// Runs the benchmark.
pub fn run(a: &BenchArgs) -> Result<()> {
    if let Some(q) = &a.queries_npy {
        return realistic(a, q);
    }
    let la0 = load_avg();
    let file_mb = std::fs::metadata(&a.kg)?.len() as f64 / 1e6;
    let mut rows: Vec<Row> = Vec::new();
    let mut row = |s: String| rows.push(Row(s));

    // ---------------- load
    let (rss0, anon0, _) = rss_kb();
    drop_cache(&a.kg).context("fadvise(DONTNEED)")?;
    let t = Instant::now();
    let kg = Kg::open(&a.kg)?;
    let cold = t.elapsed();
    let (rss1, anon1, file1) = rss_kb();
    drop(kg);
    // baseline for the cold load: the same file read sequentially from a dropped page cache
    // (what the disk allows), then a cold load again right after, so both see the same disk
    drop_cache(&a.kg).context("fadvise(DONTNEED)")?;
    let t = Instant::now();
    let plain_cold_bytes = {
        use std::io::Read as _;
        let mut f = std::fs::File::open(&a.kg)?;
        let mut buf = vec![0u8; 1 << 20];
        let mut n = 0usize;
        loop {
            let k = f.read(&mut buf)?;
            if k == 0 {
                break n;
            }
            n += k;
        }
    };
    let plain_cold = t.elapsed();
    drop_cache(&a.kg).context("fadvise(DONTNEED)")?;
    let t = Instant::now();
    drop(Kg::open(&a.kg)?);
    let cold2 = t.elapsed();
    // warm: time the open only (the unmap of the previous map happens outside the timing)
    let mut t_warm = Vec::new();
    for _ in 0..a.load_reps.max(1) {
        let t = Instant::now();
        let kg = Kg::open(&a.kg)?;
        t_warm.push(t.elapsed());
        drop(std::hint::black_box(kg));
    }
    let warm = pct(&mut t_warm, 0.5);
    let kg = Kg::open(&a.kg)?;
    let n = kg.num_nodes();
    let bytes = kg.file_bytes();
    let tensors = ste_kg::format::tensor_slices(bytes)?;
    let tensor_mb = tensors.iter().map(|t| t.1.len()).sum::<usize>() as f64 / 1e6;
    // each load pass alone, on pages already mapped and cached
    let page_in = median_ms(a.load_reps, || {
        let f = std::fs::File::open(&a.kg).ok();
        if let Some(m) = f.as_ref().and_then(map_plain) {
            let mut s = 0u8;
            for p in m.iter().step_by(4096) {
                s = s.wrapping_add(*p);
            }
            std::hint::black_box(s);
        }
    });
    let t_xxh3 = median_ms(a.load_reps, || {
        std::hint::black_box(ste_kg::format::checksum(
            tensors.iter().map(|(k, b)| (k.as_str(), *b)),
        ));
    });
    let t_xxh3_sse2 = median_ms(a.load_reps, || {
        std::hint::black_box(ste_kg::format::checksum_xxhash_rust(
            tensors.iter().map(|(k, b)| (k.as_str(), *b)),
        ));
    });
    let text = kg.text_embeddings()?;
    let video = kg.video_features()?;
    let t_nan = median_ms(a.load_reps, || {
        std::hint::black_box(ste_kg::kernels::first_non_finite(text));
        std::hint::black_box(ste_kg::kernels::first_non_finite(video));
    });
    let t_nan_old = median_ms(a.load_reps, || {
        std::hint::black_box(old_nan_scan(text).or(old_nan_scan(video)));
    });
    let t_norm = median_ms(a.load_reps, || {
        std::hint::black_box(text_norms(text));
    });
    let t_fused = median_ms(a.load_reps, || {
        std::hint::black_box(ste_kg::format::scan_tensors(
            tensors.iter().map(|(k, b)| (k.as_str(), *b)),
            kg.feature_dtype(),
            kg.text_dim(),
            kg.video_dim(),
        ));
    });
    let feat_mb = (text.rows() * text.dim() + video.rows() * video.dim()) as f64
        * if kg.feature_dtype() == FeatureDtype::F16 {
            2.0
        } else {
            4.0
        }
        / 1e6;
    row(format!(
        "| load, cold (page cache dropped with fadvise) | {:.1} ms | - | - | <= 200 ms |",
        cold.as_secs_f64() * 1e3
    ));
    row(format!(
        "| - baseline: plain sequential read of the same file, cold ({:.1} MB, {:.2} GB/s: the disk) | {:.1} ms | | | |",
        plain_cold_bytes as f64 / 1e6,
        plain_cold_bytes as f64 / plain_cold.as_secs_f64() / 1e9,
        plain_cold.as_secs_f64() * 1e3
    ));
    row(format!(
        "| - load, cold, again right after the baseline ({:.2}x the plain read) | {:.1} ms | | | |",
        cold2.as_secs_f64() / plain_cold.as_secs_f64(),
        cold2.as_secs_f64() * 1e3
    ));
    row(format!(
        "| load, warm (median of {}) | {warm:.1} ms | - | - | <= 200 ms |",
        a.load_reps
    ));
    row(format!(
        "| - pass alone: map + first touch of every 4 KiB page (warm cache) | {page_in:.1} ms | | | |"
    ));
    row(format!(
        "| - pass alone: xxh3-64 over all tensors, twox-hash (AVX2 chosen at run time) ({tensor_mb:.0} MB, {:.1} GB/s) | {t_xxh3:.1} ms | | | |",
        tensor_mb / t_xxh3
    ));
    row(format!(
        "| - pass alone: same, xxhash-rust (SSE2, previous loader) ({:.1} GB/s) | {t_xxh3_sse2:.1} ms | | | |",
        tensor_mb / t_xxh3_sse2
    ));
    row(format!(
        "| - pass alone: NaN/Inf scan of text + video ({feat_mb:.0} MB, exponent bitmask, AVX2, {:.1} GB/s) | {t_nan:.1} ms | | | |",
        feat_mb / t_nan
    ));
    row(format!(
        "| - pass alone: same scan, per-value compare (previous loader) | {t_nan_old:.1} ms | | | |"
    ));
    row(format!(
        "| - pass alone: text row norms ({} rows, F16C) | {t_norm:.1} ms | | | |",
        text.rows()
    ));
    row(format!(
        "| - fused pass used by the loader: xxh3 + NaN/Inf + norms, 64 KiB chunks (vs {:.1} ms for the three alone) | {t_fused:.1} ms | | | |",
        t_xxh3 + t_nan + t_norm
    ));
    row(format!(
        "| memory after load: RSS / anon / file-backed | {:.1} / {:.1} / {:.1} MB (anon before load {:.1} MB, RSS before {:.1} MB) | | | |",
        rss1 as f64 / 1e3,
        anon1 as f64 / 1e3,
        file1 as f64 / 1e3,
        anon0 as f64 / 1e3,
        rss0 as f64 / 1e3
    ));

    // ---------------- coarse
    let p = synth::SynthParams::default();
    // queries: half room prototypes + noise, half node embeddings + noise
    let mut rng = ste_kg::rng::Rng::new(99);
    let queries: Vec<Vec<f32>> = (0..a.queries)
        .map(|i| {
            if i % 2 == 0 {
                synth::room_query(&p, i / 2, 0.8, i as u64)
            } else {
                let mut v = text.row(rng.below(n));
                let s = 0.5 / (v.len() as f32).sqrt();
                v.iter_mut().for_each(|x| *x += s * rng.normal());
                v
            }
        })
        .collect();
    // plain f32 brute force: owned normalised f32 matrix, naive loop + full sort
    let d = kg.text_dim();
    let mut plain = vec![0f32; n * d];
    for i in 0..n {
        text.row_into(i, &mut plain[i * d..(i + 1) * d]);
        ste_kg::rng::normalize(&mut plain[i * d..(i + 1) * d]);
    }
    let mut t_plain = Vec::new();
    let mut plain_res = Vec::new();
    for q in &queries {
        let t = Instant::now();
        let qn = ste_kg::retrieval::normalized_query(q, d, "q")?;
        let mut s: Vec<(f32, u32)> = plain
            .chunks_exact(d)
            .enumerate()
            .map(|(i, r)| (r.iter().zip(&qn).map(|(a, b)| a * b).sum::<f32>(), i as u32))
            .collect();
        s.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        s.truncate(a.k);
        t_plain.push(t.elapsed());
        plain_res.push(s);
    }
    drop(plain);
    let mut t_exact = Vec::new();
    let mut exact_ids = Vec::new();
    for q in &queries {
        let t = Instant::now();
        let h = ste_kg::top_k(&kg, q, a.k, Search::Exact)?;
        t_exact.push(t.elapsed());
        exact_ids.push(h.iter().map(|x| x.id).collect::<Vec<_>>());
    }
    let agree = plain_res
        .iter()
        .zip(&exact_ids)
        .map(|(p, e)| p.iter().filter(|x| e.contains(&x.1)).count())
        .sum::<usize>() as f64
        / (a.k * queries.len()) as f64;
    let cp_exact = CoarseParams {
        k: a.k,
        search: Search::Exact,
        ..Default::default()
    };
    let mut t_coarse = Vec::new();
    for q in &queries {
        let t = Instant::now();
        std::hint::black_box(ste_kg::coarse(&kg, q, &cp_exact)?);
        t_coarse.push(t.elapsed());
    }
    let plain50 = pct(&mut t_plain, 0.5);
    let exact50 = pct(&mut t_exact, 0.5);
    row(format!(
        "| coarse top-{} plain f32 scan (baseline: naive loop + sort) | {:.3} ms | {:.3} ms | | |",
        a.k,
        plain50,
        pct(&mut t_plain, 0.99)
    ));
    row(format!(
        "| coarse top-{} exact (f16 rows, AVX2/F16C) | {:.3} ms | {:.3} ms | 3.92 ms (contents unstated) | <= 1 ms |",
        a.k,
        exact50,
        pct(&mut t_exact, 0.99)
    ));
    row(format!(
        "| coarse full, exact (top-{} + BFS + subgraph; no text encoding) | {:.3} ms | {:.3} ms | 3.92 ms (contents unstated) | <= 1 ms |",
        a.k,
        pct(&mut t_coarse, 0.5),
        pct(&mut t_coarse, 0.99)
    ));
    let codes = kg.ivf().is_some_and(|v| v.codes.is_some());
    let mut ivf50 = Vec::new();
    if let Some(ivf) = kg.ivf() {
        for &np in &a.nprobe {
            let mut tt = Vec::new();
            let mut hit = 0usize;
            for (q, e) in queries.iter().zip(&exact_ids) {
                let t = Instant::now();
                let h = ste_kg::top_k(&kg, q, a.k, Search::Ivf { nprobe: np })?;
                tt.push(t.elapsed());
                hit += h.iter().filter(|x| e.contains(&x.id)).count();
            }
            let recall = hit as f64 / (a.k * queries.len()) as f64;
            let rows_scanned = queries
                .iter()
                .map(|q| {
                    let qn = ste_kg::retrieval::normalized_query(q, d, "q").unwrap_or_default();
                    ivf.probe(&qn, np)
                        .iter()
                        .map(|&c| ivf.list(c).len())
                        .sum::<usize>()
                })
                .sum::<usize>() as f64
                / queries.len() as f64;
            let a50 = pct(&mut tt, 0.5);
            ivf50.push((np, recall, a50));
            row(format!(
                "| coarse top-{} IVF {} lists, nprobe={np} ({}; mean {rows_scanned:.0} rows scanned), recall@{} = {recall:.4} | {a50:.3} ms | {:.3} ms | | <= 1 ms, recall >= 0.99 |",
                a.k,
                ivf.lists,
                if codes {
                    "int8 codes + exact re-rank"
                } else {
                    "f16 rows"
                },
                a.k,
                pct(&mut tt, 0.99)
            ));
        }
    }
    let cp = CoarseParams {
        k: a.k,
        ..Default::default()
    };
    let mut tc = Vec::new();
    let mut subs = Vec::new();
    let mut hit = 0usize;
    for (q, e) in queries.iter().zip(&exact_ids) {
        let t = Instant::now();
        let s = ste_kg::coarse(&kg, q, &cp)?;
        tc.push(t.elapsed());
        hit += s.seeds.iter().filter(|x| e.contains(&x.id)).count();
        subs.push(s);
    }
    let def_recall = hit as f64 / (a.k * queries.len()) as f64;
    let mean_sub = subs.iter().map(|s| s.nodes.len()).sum::<usize>() as f64 / subs.len() as f64;
    let def_p50 = pct(&mut tc, 0.5);
    row(format!(
        "| coarse full, library default {:?} (top-{} + BFS + subgraph, mean {mean_sub:.1} nodes; no text encoding), recall@{} = {def_recall:.4} | {def_p50:.3} ms | {:.3} ms | 3.92 ms (contents unstated) | <= 1 ms |",
        cp.search,
        a.k,
        a.k,
        pct(&mut tc, 0.99)
    ));

    // ---------------- fine: views = a subgraph node's video feature + noise (made up front)
    let vf = kg.video_features()?;
    let views: Vec<Vec<f32>> = (0..a.steps)
        .map(|i| {
            let s = &subs[(i / a.episode.max(1)) % subs.len()];
            let id = s.nodes[rng.below(s.nodes.len())];
            let mut v = vf.row(id as usize);
            let sc = 0.5 / (v.len() as f32).sqrt();
            v.iter_mut().for_each(|x| *x += sc * rng.normal());
            v
        })
        .collect();
    let mut out = FineResult {
        hits: Vec::new(),
        next: Vec::new(),
        tail: None,
    };
    // episode: `episode` consecutive steps over one subgraph (as the robot does), then the next
    let mut t_ep = Vec::with_capacity(a.steps);
    for (i, v) in views.iter().enumerate() {
        let s = &subs[(i / a.episode.max(1)) % subs.len()];
        let t = Instant::now();
        ste_kg::fine_into(&kg, s, v, 3, &mut out)?;
        t_ep.push(t.elapsed());
        std::hint::black_box(&out);
    }
    // rotating: every step on the next subgraph (300 subgraphs: their matrices are not cached)
    let mut t_rot = Vec::with_capacity(a.steps);
    for (i, v) in views.iter().enumerate() {
        let s = &subs[i % subs.len()];
        let t = Instant::now();
        ste_kg::fine_into(&kg, s, v, 3, &mut out)?;
        t_rot.push(t.elapsed());
        std::hint::black_box(&out);
    }
    // the allocating API, episode order
    let mut t_alloc = Vec::with_capacity(a.steps);
    for (i, v) in views.iter().enumerate() {
        let s = &subs[(i / a.episode.max(1)) % subs.len()];
        let t = Instant::now();
        let r = ste_kg::fine(&kg, s, v, 3)?;
        t_alloc.push(t.elapsed());
        std::hint::black_box(r);
    }
    let mut t_sub = Vec::new();
    for s in &subs {
        let t = Instant::now();
        std::hint::black_box(ste_kg::Subgraph::new(
            &kg,
            s.seeds.clone(),
            s.nodes.clone(),
        )?);
        t_sub.push(t.elapsed());
    }
    row(format!(
        "| fine step, episode ({} steps per subgraph; top-3 over mean {mean_sub:.1} x {} {:?} rows + successors + tail, `fine_into`) | {:.2} us | {:.2} us | 0.02 ms = 20 us | <= 5 us |",
        a.episode,
        kg.video_dim(),
        kg.feature_dtype(),
        pct(&mut t_ep, 0.5) * 1e3,
        pct(&mut t_ep, 0.99) * 1e3
    ));
    row(format!(
        "| fine step, rotating over {} subgraphs (cache-cold matrix every step) | {:.2} us | {:.2} us | 0.02 ms | <= 5 us |",
        subs.len(),
        pct(&mut t_rot, 0.5) * 1e3,
        pct(&mut t_rot, 0.99) * 1e3
    ));
    row(format!(
        "| fine step, episode, allocating `fine` | {:.2} us | {:.2} us | 0.02 ms | |",
        pct(&mut t_alloc, 0.5) * 1e3,
        pct(&mut t_alloc, 0.99) * 1e3
    ));
    row(format!(
        "| subgraph build (once per instruction; copy of the video rows, included in coarse full) | {:.2} us | {:.2} us | | |",
        pct(&mut t_sub, 0.5) * 1e3,
        pct(&mut t_sub, 0.99) * 1e3
    ));

    // ---------------- text encoding
    if let Some(dir) = &a.encoder_dir {
        let enc = crate::encoder(&Some(dir.clone())).context("loading the text encoder")?;
        let path = a.instructions.clone().unwrap_or_else(default_instructions);
        let ins: Vec<String> = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?
            .lines()
            .filter(|l| !l.trim().is_empty())
            .map(|l| {
                let v: serde_json::Value = serde_json::from_str(l)?;
                Ok(v["instruction"].as_str().unwrap_or_default().to_string())
            })
            .collect::<Result<_>>()?;
        if !ins.is_empty() && enc.dim() == kg.text_dim() {
            let _ = enc.encode(&ins[0])?;
            let rounds = 5;
            let mut t_enc = Vec::new();
            let mut t_all = Vec::new();
            for r in 0..rounds {
                for s in &ins {
                    let t = Instant::now();
                    let q = enc.encode(s)?;
                    let e = t.elapsed();
                    let sub = ste_kg::coarse(&kg, &q, &cp)?;
                    let all = t.elapsed();
                    std::hint::black_box(sub);
                    if r > 0 || rounds == 1 {
                        t_enc.push(e);
                        t_all.push(all);
                    }
                }
            }
            row(format!(
                "| text encoding, all-MiniLM-L6-v2 (tract, 1 thread), {} demo instructions x {} | {:.2} ms | {:.2} ms | not reported separately | |",
                ins.len(),
                rounds - 1,
                pct(&mut t_enc, 0.5),
                pct(&mut t_enc, 0.99)
            ));
            row(format!(
                "| coarse full incl. encoding (encode + default search + BFS + subgraph) | {:.2} ms | {:.2} ms | 3.92 ms (contents unstated) | |",
                pct(&mut t_all, 0.5),
                pct(&mut t_all, 0.99)
            ));
        }
    }

    println!(
        "KG: {} ({} nodes, {} edges, {:?} features, {:.1} MB on disk, synthetic={}, IVF int8 codes={codes})",
        a.kg.display(),
        n,
        kg.num_edges(),
        kg.feature_dtype(),
        file_mb,
        kg.is_synthetic()
    );
    println!(
        "load average (1 min) at start / end: {la0} / {}",
        load_avg()
    );
    println!();
    Row::print(&rows);
    println!();
    println!(
        "exact vs plain-f32 top-{} agreement: {agree:.4}; exact/plain p50 speed-up: {:.2}x",
        a.k,
        plain50 / exact50
    );
    for (np, recall, a50) in ivf50 {
        println!(
            "IVF nprobe={np}: recall@{} {recall:.4}, {:.1}x faster than exact, {:.1}x faster than plain f32 (p50)",
            a.k,
            exact50 / a50,
            plain50 / a50
        );
    }
    println!(
        "fine vs paper: {:.0}x faster (episode p50); coarse full default without text encoding: {:.1}x under the paper's 3.92 ms, whose contents (encoding or not) the paper does not state",
        0.02 / (pct(&mut t_ep, 0.5)),
        3.92 / def_p50
    );
    Ok(())
}

/// The previous loader's NaN/Inf scan (per-value compare) as the in-run baseline.
fn old_nan_scan(f: Features<'_>) -> Option<usize> {
    match f {
        Features::F16(v, _) => {
            let bits: &[u16] = bytemuck::cast_slice(v);
            for (bi, blk) in bits.chunks(4096).enumerate() {
                let bad = blk
                    .iter()
                    .fold(false, |acc, &b| acc | (b & 0x7c00 == 0x7c00));
                if bad {
                    return Some(bi * 4096);
                }
            }
            None
        }
        Features::F32(v, _) => v.iter().position(|x| !x.is_finite()),
    }
}

fn text_norms(f: Features<'_>) -> Vec<f32> {
    let mut out = Vec::with_capacity(f.rows());
    match f {
        Features::F16(v, d) => {
            for r in v.chunks_exact(d) {
                let ss = ste_kg::kernels::sumsq_f16(r);
                out.push(if ss > 0.0 { 1.0 / ss.sqrt() } else { 0.0 });
            }
        }
        Features::F32(v, d) => {
            for r in v.chunks_exact(d) {
                let ss = ste_kg::kernels::dot_f32(r, r);
                out.push(if ss > 0.0 { 1.0 / ss.sqrt() } else { 0.0 });
            }
        }
    }
    out
}

#[allow(unsafe_code)]
fn map_plain(f: &std::fs::File) -> Option<memmap2::Mmap> {
    // SAFETY: read-only private map of a file this benchmark does not modify.
    unsafe { memmap2::Mmap::map(f) }.ok()
}
