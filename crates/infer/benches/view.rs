//! View-encoder latency (issue 11): one 640×480 colour view (the D435's), and a panorama of 12,
//! as single calls and as one batch, for each model (EfficientNet-Lite0, DINOv2-small) on tract
//! and, with `--features ort` and `ORT_DYLIB_PATH`, ONNX Runtime, in one run. Each figure
//! includes the model's own preprocessing (crop, resize, normalisation) and the L2 norm.
//!
//! `taskset -c 0 cargo bench -p ste-infer --bench view [--features ort]` (one core); needs the
//! models of `scripts/fetch_models.sh`; the view is a real TUM frame when
//! `../shared/data/real-rgbd` is there, else a fixed pattern (the cost does not depend on it).
//! `STE_BENCH_ITERS` sets the single-view iterations (default 10; the 12-view rows use a third).
#![allow(missing_docs)]
#![allow(clippy::disallowed_methods)] // a benchmark owns its wall clock

use std::time::{Duration, Instant};

use ste_infer::{EngineKind, RgbView, ViewEncoder, ViewEncoderOptions, ViewModel};

const VIEWS: usize = 12;

fn median_ms(mut v: Vec<Duration>) -> (f64, f64) {
    v.sort();
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    (ms(v[v.len() / 2]), ms(v[v.len() - 1]))
}

fn time(n: usize, mut f: impl FnMut()) -> Vec<Duration> {
    f(); // warm-up
    (0..n)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed()
        })
        .collect()
}

/// A 640×480 RGB view: the first TUM fr1/rpy frame, else a pattern.
fn view() -> (Vec<u8>, &'static str) {
    let tum = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/real-rgbd/tum-fr1-rpy/rgb");
    let first = std::fs::read_dir(&tum).ok().and_then(|d| {
        let mut v: Vec<_> = d.filter_map(|e| e.ok().map(|e| e.path())).collect();
        v.sort();
        v.into_iter().next()
    });
    if let Some(img) = first.and_then(|p| image::open(p).ok()) {
        let rgb = img.to_rgb8();
        if rgb.width() == 640 && rgb.height() == 480 {
            return (rgb.into_raw(), "TUM fr1/rpy frame");
        }
    }
    (
        (0..640 * 480 * 3).map(|i| (i * 7 % 251) as u8).collect(),
        "pattern",
    )
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    let iters: usize = std::env::var("STE_BENCH_ITERS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10)
        .max(3);
    let (rgb, what) = view();
    let one = RgbView {
        width: 640,
        height: 480,
        data: &rgb,
    };
    let panorama = vec![one; VIEWS];
    let mut engines = vec![EngineKind::Tract];
    if cfg!(feature = "ort") && std::env::var_os("ORT_DYLIB_PATH").is_some() {
        engines.push(EngineKind::Ort);
    }
    println!(
        "view: 640x480 ({what}); median and max of {iters} runs (12-view rows: {})",
        iters / 3 + 1
    );
    println!("| engine | model | what | runs | median ms | max ms |");
    println!("|---|---|---|---|---|---|");
    for engine in engines {
        for model in [ViewModel::EfficientNetLite0, ViewModel::Dinov2Small] {
            let opts = ViewEncoderOptions {
                model,
                engine,
                ..Default::default()
            };
            let enc = match ViewEncoder::load_with(&model.default_dir(), &opts) {
                Ok(e) => e,
                Err(e) => {
                    println!("| {engine} | {} | SKIP: {e} | | | |", model.name());
                    continue;
                }
            };
            // the timed path is the real one: a unit vector of the model's dimension
            let f = enc.encode(640, 480, &rgb).expect("encode one view");
            let norm: f32 = f.iter().map(|x| x * x).sum::<f32>().sqrt();
            assert!(
                f.len() == model.dim() && (norm - 1.0).abs() < 1e-3,
                "not a feature"
            );
            let b = enc.encode_batch(&panorama).expect("encode a batch");
            assert_eq!(b.len(), VIEWS);
            let rows = [
                (
                    "1 view",
                    iters,
                    time(iters, || {
                        std::hint::black_box(enc.encode(640, 480, &rgb).expect("view"));
                    }),
                ),
                (
                    "12 views, one call each",
                    iters / 3 + 1,
                    time(iters / 3 + 1, || {
                        for v in &panorama {
                            std::hint::black_box(
                                enc.encode(v.width, v.height, v.data).expect("view"),
                            );
                        }
                    }),
                ),
                (
                    "12 views, one batch",
                    iters / 3 + 1,
                    time(iters / 3 + 1, || {
                        std::hint::black_box(enc.encode_batch(&panorama).expect("batch"));
                    }),
                ),
            ];
            for (label, n, t) in rows {
                let (med, max) = median_ms(t);
                println!(
                    "| {engine} | {} | {label} | {n} | {med:.1} | {max:.1} |",
                    model.name()
                );
            }
        }
    }
}
