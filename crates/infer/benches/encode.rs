//! Text-encoding time of all-MiniLM-L6-v2 per instruction: p50 / p99 / mean over repeated single-text encodes,
//! for short spoken instructions and a 256-token text, with tokenization alone as the in-run baseline.
//! With the `ort` feature and `ORT_DYLIB_PATH` set, ONNX Runtime (1 intra-op thread) is measured in the same run.
//!
//! `taskset -c 0 cargo bench -p ste-infer --bench encode` (needs scripts/fetch_models.sh; one core).
#![allow(clippy::disallowed_methods)] // a benchmark reads the clock; no core logic here.

use std::time::{Duration, Instant};

use ste_infer::{EncoderOptions, EngineKind, TextEncoder};

const SHORT: &[&str] = &[
    "find the sink",
    "I am thirsty, find the water for me",
    "I want to take a nap",
    "where can I wash my clothes?",
    "Walk out of the bedroom, turn left, and wait by the stairs.",
    "um, could you, like, go find the TV remote?",
];

fn stats(mut v: Vec<Duration>) -> (f64, f64, f64) {
    v.sort();
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    let p = |q: f64| ms(v[((v.len() as f64 - 1.0) * q).round() as usize]);
    let mean = v.iter().map(|d| ms(*d)).sum::<f64>() / v.len() as f64;
    (p(0.5), p(0.99), mean)
}

fn time<F: FnMut(usize)>(n: usize, mut f: F) -> Vec<Duration> {
    for i in 0..5 {
        f(i); // warm-up
    }
    (0..n)
        .map(|i| {
            let t = Instant::now();
            f(i);
            t.elapsed()
        })
        .collect()
}

fn row(name: &str, d: Vec<Duration>, base: Option<f64>) -> f64 {
    let n = d.len();
    let (p50, p99, mean) = stats(d);
    let ratio = base
        .map(|b| format!("{:.2}x", p50 / b))
        .unwrap_or_else(|| "-".into());
    println!("| {name:<42} | {n:>5} | {p50:>9.3} | {p99:>9.3} | {mean:>9.3} | {ratio:>8} |");
    p50
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        return; // `cargo test --benches` / `--list` probes
    }
    let dir = TextEncoder::default_dir();
    let enc = match TextEncoder::load(&dir) {
        Ok(e) => e,
        Err(e) => {
            eprintln!("SKIP: {e}");
            return;
        }
    };
    let long = "walk down the hallway and turn left into the kitchen ".repeat(60);
    let n = 200;
    println!(
        "| case (release, 1 thread)                    |     n |  p50 (ms) |  p99 (ms) | mean (ms) | vs tract |"
    );
    println!(
        "|---------------------------------------------|-------|-----------|-----------|-----------|----------|"
    );
    row(
        "tokenize only, short instructions",
        time(n, |i| drop(enc.token_ids(SHORT[i % SHORT.len()]))),
        None,
    );
    let short = row(
        "tract encode, short instructions (5-17 tok)",
        time(n, |i| drop(enc.encode(SHORT[i % SHORT.len()]))),
        None,
    );
    let long_p50 = row(
        "tract encode, 256 tokens (truncated text)",
        time(n / 4, |_| drop(enc.encode(&long))),
        None,
    );
    if cfg!(feature = "ort") && std::env::var_os("ORT_DYLIB_PATH").is_some() {
        match TextEncoder::load_with(
            &dir,
            &EncoderOptions {
                engine: EngineKind::Ort,
                verify_sha256: true,
            },
        ) {
            Ok(o) => {
                row(
                    "ort encode, short instructions",
                    time(n, |i| drop(o.encode(SHORT[i % SHORT.len()]))),
                    Some(short),
                );
                row(
                    "ort encode, 256 tokens",
                    time(n / 4, |_| drop(o.encode(&long))),
                    Some(long_p50),
                );
            }
            Err(e) => println!("ort: {e}"),
        }
    }
}
