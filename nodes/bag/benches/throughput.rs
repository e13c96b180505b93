//! Bag throughput benchmark: prints a Markdown table (copied into `BENCHMARKS.md`).
//!
//! ```text
//! cargo bench -p bag --bench throughput            # BENCH_REPS=5 by default
//! BENCH_ONLY=raw cargo bench -p bag --bench throughput   # only some tables: decode,raw,write
//! ```
//!
//! Measured in one run, best of `BENCH_REPS` repetitions each, on the Mumble LaserScan bags
//! (`../shared/bags/real/mumble/*/{db3,mcap}`, `/scan` LaserScan + `/imu_data` Imu):
//! 1. read + decode: `Bag::open`, every message visited borrowed (`Bag::for_each_raw`), decoded
//!    by the schema-driven decoder (`Bag::decode_raw`, a `MessageValue` tree) and, separately,
//!    into ste-msgs structs (`Bag::decode_typed_raw`); against `rosbags` (`AnyReader` +
//!    `deserialize`, the Python script `tests/oracles/bag_tool_bench_rosbags.py`, run on the
//!    same files in the same run). Goal ≥ 20×.
//! 2. raw MCAP read: `Bag::open` + every message's bytes, no decoding, as file bytes per second,
//!    borrowed (`Bag::for_each_raw`) and owning (`Bag::messages`), against a plain sequential
//!    `read` of the same (page-cached) file into a reused 1 MiB buffer. Goal ≥ 50 %.
//! 3. writer: `BagWriter::write_raw` of the LaserScan payloads (zstd chunks, indexes, summary) to
//!    a file, messages per second.
//!
//! Needs the shared bags and the Python venv (`STE_SHARED_DIR`, `STE_PYTHON`, as the tests);
//! without them it says what is missing and exits 0.
#![allow(clippy::unwrap_used)]

use std::io::Read;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use ste_msgs::sensor_msgs::{Imu, LaserScan};
use ste_rosbag::{Bag, BagWriter, Filter, TopicSpec, WriterOptions};

/// The benchmark's one clock read (cores never read clocks; a benchmark must).
#[allow(clippy::disallowed_methods)]
fn now() -> Instant {
    Instant::now()
}

fn best<T>(reps: usize, mut f: impl FnMut() -> T) -> (Duration, T) {
    let mut best = Duration::MAX;
    let mut out = None;
    for _ in 0..reps {
        let t0 = now();
        let v = f();
        best = best.min(t0.elapsed());
        out = Some(v);
    }
    (best, out.expect("reps >= 1"))
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn read_decode_dynamic(path: &Path) -> u64 {
    let bag = Bag::open(path).unwrap();
    let mut n = 0;
    bag.for_each_raw(&Filter::all(), |m| {
        let v = bag.decode_raw(&m).unwrap();
        std::hint::black_box(&v);
        n += 1;
        ControlFlow::Continue(())
    })
    .unwrap();
    n
}

fn read_decode_typed(path: &Path) -> u64 {
    let bag = Bag::open(path).unwrap();
    let mut n = 0;
    bag.for_each_raw(&Filter::all(), |m| {
        if m.topic == "/scan" {
            std::hint::black_box(bag.decode_typed_raw::<LaserScan>(&m).unwrap());
        } else {
            std::hint::black_box(bag.decode_typed_raw::<Imu>(&m).unwrap());
        }
        n += 1;
        ControlFlow::Continue(())
    })
    .unwrap();
    n
}

/// Zero-copy: `Bag::open` + `Bag::for_each_raw` (borrowed payloads).
fn read_raw(path: &Path) -> u64 {
    let bag = Bag::open(path).unwrap();
    let mut bytes = 0;
    bag.for_each_raw(&Filter::all(), |m| {
        bytes += std::hint::black_box(m.data).len() as u64;
        ControlFlow::Continue(())
    })
    .unwrap();
    bytes
}

/// Owning: `Bag::open` + `Bag::messages` (one `Vec` per payload).
fn read_raw_owned(path: &Path) -> u64 {
    let bag = Bag::open(path).unwrap();
    let mut bytes = 0;
    for m in bag.messages(&Filter::all()).unwrap() {
        bytes += std::hint::black_box(m.unwrap().data.len()) as u64;
    }
    bytes
}

fn read_plain(path: &Path) -> u64 {
    let mut f = std::fs::File::open(path).unwrap();
    let mut buf = vec![0u8; 1 << 20];
    let mut total = 0;
    loop {
        let n = f.read(&mut buf).unwrap();
        if n == 0 {
            break total;
        }
        total += n as u64;
        std::hint::black_box(&buf[..n]);
    }
}

struct Row {
    name: String,
    messages: u64,
    dynamic: Duration,
    typed: Duration,
    rosbags: f64,
}

fn main() {
    let reps: usize = std::env::var("BENCH_REPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(5)
        .max(1);
    let shared = std::env::var_os("STE_SHARED_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("../shared"));
    let python = std::env::var_os("STE_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join(".venv/bin/python"));
    let mumble = shared.join("bags/real/mumble");
    if !mumble.is_dir() || !python.exists() {
        println!("SKIP: needs {} and {}", mumble.display(), python.display());
        return;
    }
    let mut files = Vec::new();
    let mut runs: Vec<_> = std::fs::read_dir(&mumble)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    runs.sort();
    for run in &runs {
        for kind in ["db3", "mcap"] {
            let mut found: Vec<_> = std::fs::read_dir(run.join(kind))
                .unwrap()
                .map(|e| e.unwrap().path())
                .filter(|p| p.extension().is_some_and(|e| e == kind))
                .collect();
            found.sort();
            files.extend(found);
        }
    }

    let only = std::env::var("BENCH_ONLY").unwrap_or_default();
    let want = |part: &str| only.is_empty() || only.split(',').any(|p| p == part);
    if want("decode") {
        decode_table(reps, &python, &mumble, &files);
    }
    if want("raw") {
        raw_table(reps, &mumble, &files);
    }
    if want("write") {
        write_table(reps, &mumble, &files);
    }
}

fn decode_table(reps: usize, python: &Path, mumble: &Path, files: &[PathBuf]) {
    // rosbags, same files, same run.
    let out = Command::new(python)
        .arg(root().join("tests/oracles/bag_tool_bench_rosbags.py"))
        .arg(reps.to_string())
        .args(files)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "rosbags baseline failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let baseline: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();

    let mut rows = Vec::new();
    for (path, base) in files.iter().zip(&baseline) {
        let (dynamic, n) = best(reps, || read_decode_dynamic(path));
        let (typed, n2) = best(reps, || read_decode_typed(path));
        assert_eq!(n, n2);
        assert_eq!(
            Some(n),
            base["messages"].as_u64(),
            "{}: same message count as rosbags",
            path.display()
        );
        let rosbags = base["times_s"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t.as_f64().unwrap())
            .fold(f64::MAX, f64::min);
        let rel = path.strip_prefix(mumble).unwrap_or(path);
        rows.push(Row {
            name: rel.display().to_string(),
            messages: n,
            dynamic,
            typed,
            rosbags,
        });
    }

    println!(
        "### Read + decode, Mumble bags (best of {reps}; messages/s; ratio = ours / rosbags)\n"
    );
    println!("| bag | messages | rosbags | ours, dynamic | ratio | ours, typed | ratio |");
    println!("|---|---:|---:|---:|---:|---:|---:|");
    let (mut tm, mut tr, mut td, mut tt) = (0u64, 0.0, 0.0, 0.0);
    for r in &rows {
        let rate = |s: f64| r.messages as f64 / s;
        println!(
            "| {} | {} | {:.0} | {:.0} | {:.1}× | {:.0} | {:.1}× |",
            r.name,
            r.messages,
            rate(r.rosbags),
            rate(r.dynamic.as_secs_f64()),
            r.rosbags / r.dynamic.as_secs_f64(),
            rate(r.typed.as_secs_f64()),
            r.rosbags / r.typed.as_secs_f64()
        );
        tm += r.messages;
        tr += r.rosbags;
        td += r.dynamic.as_secs_f64();
        tt += r.typed.as_secs_f64();
    }
    println!(
        "| **all** | {tm} | {:.0} | {:.0} | **{:.1}×** | {:.0} | **{:.1}×** |\n",
        tm as f64 / tr,
        tm as f64 / td,
        tr / td,
        tm as f64 / tt,
        tr / tt
    );
}

fn raw_table(reps: usize, mumble: &Path, files: &[PathBuf]) {
    println!(
        "### Raw MCAP read vs plain sequential read (best of {reps}; file MB/s, page-cached)\n"
    );
    println!(
        "| file | size | plain read | ours, borrowed (`for_each_raw`) | ratio | ours, owning (`messages`) | ratio |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|");
    let (mut tb, mut tp, mut to, mut tw) = (0u64, 0.0, 0.0, 0.0);
    for path in files
        .iter()
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
    {
        let size = std::fs::metadata(path).unwrap().len();
        read_plain(path);
        let (plain, got) = best(reps * 4, || read_plain(path));
        assert_eq!(got, size);
        let (raw, b1) = best(reps * 4, || read_raw(path));
        let (owned, b2) = best(reps, || read_raw_owned(path));
        assert_eq!(b1, b2, "same payload bytes");
        let mbs = |d: Duration| size as f64 / 1e6 / d.as_secs_f64();
        println!(
            "| {} | {:.2} MB | {:.0} | {:.0} | {:.0} % | {:.0} | {:.0} % |",
            path.strip_prefix(mumble).unwrap_or(path).display(),
            size as f64 / 1e6,
            mbs(plain),
            mbs(raw),
            100.0 * plain.as_secs_f64() / raw.as_secs_f64(),
            mbs(owned),
            100.0 * plain.as_secs_f64() / owned.as_secs_f64()
        );
        tb += size;
        tp += plain.as_secs_f64();
        to += raw.as_secs_f64();
        tw += owned.as_secs_f64();
    }
    println!(
        "| **all** | {:.2} MB | {:.0} | {:.0} | **{:.0} %** | {:.0} | {:.0} % |\n",
        tb as f64 / 1e6,
        tb as f64 / 1e6 / tp,
        tb as f64 / 1e6 / to,
        100.0 * tp / to,
        tb as f64 / 1e6 / tw,
        100.0 * tp / tw
    );
}

fn write_table(reps: usize, mumble: &Path, files: &[PathBuf]) {
    // Writer: the LaserScan payloads of the largest Mumble MCAP, written 4 times over.
    let src = files
        .iter()
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .max_by_key(|p| std::fs::metadata(p).unwrap().len())
        .unwrap();
    let bag = Bag::open(src).unwrap();
    let payloads: Vec<(u64, Vec<u8>)> = bag
        .messages(&Filter::topics(["/scan"]))
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (m.log_time_ns, m.data)
        })
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bench.mcap");
    let rounds = 4u64;
    let (write, n) = best(reps, || {
        let mut w = BagWriter::create(&out, WriterOptions::default()).unwrap();
        w.add_topic(&TopicSpec::of::<LaserScan>("/scan")).unwrap();
        let span = payloads.last().unwrap().0 - payloads[0].0 + 1;
        let mut n = 0u64;
        for r in 0..rounds {
            for (t, data) in &payloads {
                w.write_raw("/scan", t + r * span, None, data).unwrap();
                n += 1;
            }
        }
        w.finish().unwrap();
        n
    });
    let bytes: u64 = payloads.iter().map(|p| p.1.len() as u64).sum::<u64>() * rounds;
    println!("### Writer (best of {reps}; zstd chunks + indexes + summary, to a file)\n");
    println!("| input | messages | messages/s | payload MB/s | output |");
    println!("|---|---:|---:|---:|---:|");
    println!(
        "| {} `/scan` ×{rounds} | {n} | {:.0} | {:.0} | {:.2} MB |",
        src.strip_prefix(mumble).unwrap_or(src).display(),
        n as f64 / write.as_secs_f64(),
        bytes as f64 / 1e6 / write.as_secs_f64(),
        std::fs::metadata(&out).unwrap().len() as f64 / 1e6
    );
}
