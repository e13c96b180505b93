//! `kg bench`: load, coarse (exact / IVF / plain f32 scan), fine and text-encoding timings at
//! full scale, printed as a Markdown table. Run it in release, pinned to one core:
//! `taskset -c 0 target/release/kg bench --kg /tmp/synth.kg`.
#![allow(clippy::disallowed_methods)] // a benchmark reads the clock

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::Args;
use ste_kg::{CoarseParams, Kg, Search, synth};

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
    /// Top-K.
    #[arg(long, default_value_t = 5)]
    k: usize,
    /// IVF probe counts to measure (recall@K vs exact and latency).
    #[arg(long, value_delimiter = ',', default_value = "4,8,16,32,64")]
    nprobe: Vec<usize>,
    /// Text encoder dir (skip encoding timing when absent).
    #[arg(long)]
    encoder_dir: Option<PathBuf>,
}

fn pct(v: &mut [Duration], p: f64) -> f64 {
    v.sort();
    let i = ((v.len() as f64 - 1.0) * p).round() as usize;
    v[i].as_secs_f64() * 1e3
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

fn drop_cache(path: &PathBuf) -> Result<()> {
    let f = std::fs::File::open(path)?;
    rustix::fs::fadvise(&f, 0, None, rustix::fs::Advice::DontNeed)?;
    Ok(())
}

/// Runs the benchmark.
pub fn run(a: &BenchArgs) -> Result<()> {
    let file_mb = std::fs::metadata(&a.kg)?.len() as f64 / 1e6;
    let (rss0, anon0, _) = rss_kb();
    drop_cache(&a.kg).context("fadvise(DONTNEED)")?;
    let t = Instant::now();
    let kg = Kg::open(&a.kg)?;
    let cold = t.elapsed();
    let (rss1, anon1, file1) = rss_kb();
    drop(kg);
    let mut warm = Vec::new();
    for _ in 0..5 {
        let t = Instant::now();
        let kg = Kg::open(&a.kg)?;
        warm.push(t.elapsed());
        drop(kg);
    }
    let kg = Kg::open(&a.kg)?;
    let n = kg.num_nodes();
    let p = synth::SynthParams::default();
    // queries: half room prototypes + noise, half node embeddings + noise
    let text = kg.text_embeddings()?;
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
    // exact top-K and full coarse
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
    let cp = CoarseParams {
        k: a.k,
        ..Default::default()
    };
    let mut t_coarse = Vec::new();
    let mut subs = Vec::new();
    for q in &queries {
        let t = Instant::now();
        let s = ste_kg::coarse(&kg, q, &cp)?;
        t_coarse.push(t.elapsed());
        subs.push(s);
    }
    let mean_sub = subs.iter().map(|s| s.nodes.len()).sum::<usize>() as f64 / subs.len() as f64;
    // IVF
    let mut ivf_rows = Vec::new();
    if kg.ivf().is_some() {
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
            let mut tc = Vec::new();
            for q in &queries {
                let t = Instant::now();
                let _ = ste_kg::coarse(
                    &kg,
                    q,
                    &CoarseParams {
                        search: Search::Ivf { nprobe: np },
                        ..cp
                    },
                )?;
                tc.push(t.elapsed());
            }
            ivf_rows.push((
                np,
                recall,
                pct(&mut tt, 0.5),
                pct(&mut tt, 0.99),
                pct(&mut tc, 0.5),
                pct(&mut tc, 0.99),
            ));
        }
    }
    // fine: views = a subgraph node's video feature + noise
    let vf = kg.video_features()?;
    let mut t_fine = Vec::with_capacity(a.steps);
    for i in 0..a.steps {
        let s = &subs[i % subs.len()];
        let id = s.nodes[rng.below(s.nodes.len())];
        let mut v = vf.row(id as usize);
        let sc = 0.5 / (v.len() as f32).sqrt();
        v.iter_mut().for_each(|x| *x += sc * rng.normal());
        let t = Instant::now();
        let r = ste_kg::fine(&kg, s, &v, 3)?;
        t_fine.push(t.elapsed());
        std::hint::black_box(r);
    }
    // text encoding
    let mut t_enc = Vec::new();
    if let Some(dir) = &a.encoder_dir {
        let enc = crate::encoder(&Some(dir.clone())).context("loading the text encoder")?;
        let ins = [
            "find the sink",
            "I am thirsty, find the water",
            "go to the bedroom and stop next to the bed",
            "where can I wash my hands",
            "take me to the place where we cook dinner",
        ];
        let _ = enc.encode(ins[0])?;
        for i in 0..50 {
            let t = Instant::now();
            std::hint::black_box(enc.encode(ins[i % ins.len()])?);
            t_enc.push(t.elapsed());
        }
    }
    let plain50 = pct(&mut t_plain, 0.5);
    let exact50 = pct(&mut t_exact, 0.5);
    println!(
        "KG: {} ({} nodes, {} edges, {:?} features, {:.1} MB on disk, synthetic={})",
        a.kg.display(),
        n,
        kg.num_edges(),
        kg.feature_dtype(),
        file_mb,
        kg.is_synthetic()
    );
    println!();
    println!("| measurement | p50 | p99 | paper (RTX 4090) | goal |");
    println!("|---|---|---|---|---|");
    println!(
        "| load, cold (page cache dropped with fadvise) | {:.1} ms | - | - | <= 200 ms |",
        cold.as_secs_f64() * 1e3
    );
    println!(
        "| load, warm (median of 5) | {:.1} ms | - | - | <= 200 ms |",
        pct(&mut warm, 0.5)
    );
    println!(
        "| memory after load: RSS / anon / file-backed | {:.1} / {:.1} / {:.1} MB (anon before load {:.1} MB, RSS before {:.1} MB) | | | |",
        rss1 as f64 / 1e3,
        anon1 as f64 / 1e3,
        file1 as f64 / 1e3,
        anon0 as f64 / 1e3,
        rss0 as f64 / 1e3
    );
    println!(
        "| coarse top-{} plain f32 scan (baseline: naive loop + sort) | {:.3} ms | {:.3} ms | | |",
        a.k,
        plain50,
        pct(&mut t_plain, 0.99)
    );
    println!(
        "| coarse top-{} exact (f16 scan) | {:.3} ms | {:.3} ms | 3.92 ms (incl. encoding) | <= 1 ms |",
        a.k,
        exact50,
        pct(&mut t_exact, 0.99)
    );
    println!(
        "| coarse full (exact top-{} + BFS + subgraph, mean {:.1} nodes) | {:.3} ms | {:.3} ms | 3.92 ms | <= 1 ms |",
        a.k,
        mean_sub,
        pct(&mut t_coarse, 0.5),
        pct(&mut t_coarse, 0.99)
    );
    for (np, recall, a50, a99, c50, c99) in &ivf_rows {
        println!(
            "| coarse top-{} IVF nprobe={np} (recall@{} {recall:.4}) | {a50:.3} ms | {a99:.3} ms | | <= 1 ms, recall >= 0.99 |",
            a.k, a.k
        );
        println!("| coarse full IVF nprobe={np} | {c50:.3} ms | {c99:.3} ms | 3.92 ms | <= 1 ms |");
    }
    println!(
        "| fine step (top-3 over subgraph + successors + tail) | {:.2} us | {:.2} us | 0.02 ms = 20 us | <= 5 us |",
        pct(&mut t_fine, 0.5) * 1e3,
        pct(&mut t_fine, 0.99) * 1e3
    );
    if !t_enc.is_empty() {
        println!(
            "| text encoding (all-MiniLM-L6-v2, tract) | {:.2} ms | {:.2} ms | (in 3.92 ms) | |",
            pct(&mut t_enc, 0.5),
            pct(&mut t_enc, 0.99)
        );
    }
    println!();
    println!(
        "exact vs plain-f32 top-{} agreement: {agree:.4}; exact/plain p50 speed-up: {:.2}x",
        a.k,
        plain50 / exact50
    );
    Ok(())
}
