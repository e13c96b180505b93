//! Profiling harness for the read + decode path (what `bag`'s throughput bench times, without
//! its Python baseline): `cargo run --release -p ste-rosbag --example decode_profile -- REPS
//! FILE...` prints the best time per file of `Bag::open` + `for_each_raw` + `decode_raw`.
//! Run it under `perf record -g` to see where the time goes.
#![allow(clippy::disallowed_methods)] // a benchmark reads the clock

use std::ops::ControlFlow;
use std::time::Instant;

use ste_rosbag::{Bag, Filter};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let reps: usize = args.next().ok_or("usage: REPS FILE...")?.parse()?;
    for f in args {
        let mut best = f64::MAX;
        let mut n = 0u64;
        for _ in 0..reps.max(1) {
            let t = Instant::now();
            let bag = Bag::open(&f)?;
            n = 0;
            let mut err = None;
            bag.for_each_raw(&Filter::all(), |m| match bag.decode_raw(&m) {
                Ok(v) => {
                    std::hint::black_box(&v);
                    n += 1;
                    ControlFlow::Continue(())
                }
                Err(e) => {
                    err = Some(e);
                    ControlFlow::Break(())
                }
            })?;
            if let Some(e) = err {
                return Err(e.into());
            }
            best = best.min(t.elapsed().as_secs_f64());
        }
        println!("{f}: {n} messages, best {:.3} ms", best * 1e3);
    }
    Ok(())
}
