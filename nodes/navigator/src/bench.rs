//! `navigator bench [--runs N] [--params-file P]`: the cost of the real core (demo KG, MiniLM,
//! the policy the parameters name) on synthetic inputs, one thread, as BENCHMARKS.md reports it.
//!
//! Measured with the wall clock around `Navigator::handle` (nothing else runs in between):
//! - instruction → first `/goal_pose`: the instruction event (classification, MiniLM encoding,
//!   coarse retrieval, augmentation, knowledge message) plus the forward panorama's capture and
//!   the decision (candidates from the scan, fine retrieval when view features exist, policy);
//! - one decision step and its breakdown (`StepCost`: fine retrieval + augmentation, candidates,
//!   policy forward);
//! - an idle tick (20 Hz) and a busy tick (driving to a waypoint), as CPU share at 20 Hz;
//! - resident memory after start-up (VmRSS).

// A benchmark measures wall time around the core; the core itself never reads a clock.
#![allow(clippy::disallowed_methods)]

use std::time::Instant;

use navigator::core::{CameraFrame, Input, Navigator, Odom, ScanData};
use navigator::params::{NavigatorParams, PanoramaMode};

fn scan() -> Input {
    let n = 425;
    Input::Scan(ScanData {
        angle_min: -1.85,
        angle_increment: 3.7 / (n - 1) as f64,
        range_min: 0.05,
        range_max: 12.0,
        ranges: (0..n).map(|i| 2.0 + (i % 7) as f32 * 0.5).collect(),
    })
}

fn rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines().find(|l| l.starts_with("VmRSS:")).and_then(|l| {
                l.split_whitespace()
                    .nth(1)
                    .and_then(|k| k.parse::<f64>().ok())
            })
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// Runs the benchmark and prints the table.
pub fn run(p: &NavigatorParams, runs: usize) -> anyhow::Result<()> {
    let p = NavigatorParams {
        panorama_mode: PanoramaMode::Forward,
        ..p.clone()
    };
    let t = Instant::now();
    let mut nav: Navigator = navigator::setup::navigator(&p)?;
    let load_s = t.elapsed().as_secs_f64();
    let sw = Instant::now();
    nav.set_stopwatch(Box::new(move || sw.elapsed().as_secs_f64()));
    let rss = rss_mib();
    let ms = 1_000_000i64;
    let mut now = 1_000 * ms;
    let instructions = [
        "I am thirsty, find the water for me",
        "find the sink",
        "I want to take a nap",
        "where can I wash my clothes?",
    ];
    let (mut first_goal, mut instr_only, mut fine, mut cands, mut policy, mut idle, mut busy) =
        (vec![], vec![], vec![], vec![], vec![], vec![], vec![]);
    for r in 0..runs {
        nav.handle(now, Input::Odometry(Odom::default()));
        nav.handle(now, scan());
        nav.handle(now, Input::Instruction("stop".into()));
        for _ in 0..20 {
            now += 50 * ms;
            nav.handle(now, Input::Odometry(Odom::default()));
            let t = Instant::now();
            nav.handle(now, Input::Tick);
            idle.push(t.elapsed().as_secs_f64());
        }
        let text = instructions[r % instructions.len()];
        let t = Instant::now();
        nav.handle(now, Input::Instruction(text.into()));
        instr_only.push(t.elapsed().as_secs_f64());
        let o = nav.handle(now, Input::Camera(CameraFrame::default()));
        first_goal.push(t.elapsed().as_secs_f64());
        anyhow::ensure!(o.goal_pose.is_some(), "no goal pose: {}", nav.message());
        let c = nav.last_step_cost();
        fine.push(c.fine_s);
        cands.push(c.candidates_s);
        policy.push(c.policy_s);
        for _ in 0..20 {
            now += 50 * ms;
            nav.handle(now, Input::Odometry(Odom::default()));
            let t = Instant::now();
            nav.handle(now, Input::Tick);
            busy.push(t.elapsed().as_secs_f64());
        }
    }
    let (pol, baseline) = nav.policy_name();
    let us = |x: f64| x * 1e6;
    println!("navigator bench: {runs} runs, policy {pol} (baseline: {baseline}), one thread");
    println!("| what | median |");
    println!("|---|---|");
    println!(
        "| start-up (KG + MiniLM + policy) | {:.0} ms |",
        load_s * 1e3
    );
    println!("| resident memory after start-up | {rss:.0} MiB |");
    println!(
        "| instruction event (encode + coarse + augment) | {:.2} ms |",
        median(&mut instr_only) * 1e3
    );
    println!(
        "| instruction → first /goal_pose (forward view) | {:.2} ms |",
        median(&mut first_goal) * 1e3
    );
    println!(
        "| decision: fine retrieval + augmentation | {:.1} µs |",
        us(median(&mut fine))
    );
    println!(
        "| decision: candidates | {:.1} µs |",
        us(median(&mut cands))
    );
    println!("| decision: policy | {:.1} µs |", us(median(&mut policy)));
    let (i, b) = (median(&mut idle), median(&mut busy));
    println!(
        "| idle tick | {:.1} µs ({:.3} % of a core at 20 Hz) |",
        us(i),
        i * 20.0 * 100.0
    );
    println!(
        "| busy tick (driving) | {:.1} µs ({:.3} % of a core at 20 Hz) |",
        us(b),
        b * 20.0 * 100.0
    );
    Ok(())
}
