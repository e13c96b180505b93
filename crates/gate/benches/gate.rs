//! Collision gate benchmarks: per-scan grid update + decision and per-command decision for 720- and
//! 1080-beam scans, against a Nav2-style Euler approach model (0.1 s and 0.02 s steps) written here,
//! plus a table of missed collisions of each model against the 1 ms sampling oracle.
//!
//! Run: `cargo bench -p ste-gate --bench gate` (one core: `taskset -c 0 cargo bench ...`).
//! `STE_GATE_BENCH_SKIP_MISSES=1` skips the missed-collision table (for profiling one bench).
#![allow(missing_docs)] // criterion_group! generates an undocumented function

use std::f64::consts::PI;
use std::hint::black_box;

use criterion::{Criterion, criterion_group};
use ste_gate::geom::{first_contact_sampled, pose_on_arc};
use ste_gate::{
    CollisionGate, CommandSource, GateInput, GateParams, GridConfig, LocalGrid, Pose2, Scan, Shape,
    Time, Vec2, Velocity, brake_decision,
};

/// A disc obstacle (base frame).
#[derive(Clone, Copy)]
struct Disc(f64, f64, f64);

/// A 4 m × 3 m room (walls as big discs' tangents are awkward; use segments) plus discs, ray-cast
/// from the Leo's laser.
fn room_scan(n: usize, discs: &[Disc]) -> Scan {
    let laser = (0.285, -0.002);
    let (amin, amax) = (-106f64.to_radians(), 106f64.to_radians());
    let inc = (amax - amin) / (n as f64 - 1.0);
    let walls = [(-1.0, 3.0), (-1.5, 1.5)]; // x range, y range of the room, base frame
    let ranges = (0..n)
        .map(|i| {
            let a = amin + i as f64 * inc;
            let (dx, dy) = (a.cos(), a.sin());
            let mut best = f64::INFINITY;
            // Room walls: x = 3, y = ±1.5, x = -1.
            for (wall_x, dir) in [(walls[0].1, dx), (walls[0].0, dx)] {
                if dir.abs() > 1e-12 {
                    let t = (wall_x - laser.0) / dir;
                    if t > 0.0 {
                        best = best.min(t);
                    }
                }
            }
            for wall_y in [walls[1].0, walls[1].1] {
                if dy.abs() > 1e-12 {
                    let t = (wall_y - laser.1) / dy;
                    if t > 0.0 {
                        best = best.min(t);
                    }
                }
            }
            for d in discs {
                let (fx, fy) = (laser.0 - d.0, laser.1 - d.1);
                let b = fx * dx + fy * dy;
                let c = fx * fx + fy * fy - d.2 * d.2;
                let disc = b * b - c;
                if disc >= 0.0 {
                    let t = -b - disc.sqrt();
                    if t > 0.0 {
                        best = best.min(t);
                    }
                }
            }
            best as f32
        })
        .collect();
    Scan {
        stamp: Time(0),
        frame_id: "laser_frame".into(),
        angle_min: amin as f32,
        angle_max: amax as f32,
        angle_increment: inc as f32,
        range_min: 0.01,
        range_max: 64.0,
        ranges,
        intensities_len: 0,
    }
}

/// Nav2's approach model (`Polygon::getCollisionTime`): Euler-step the pose by `step` s up to
/// `horizon` and test every point against the footprint at each step.
fn euler_collision_time(
    fp: &Shape,
    pts: &[Vec2],
    v: f64,
    w: f64,
    step: f64,
    horizon: f64,
) -> Option<f64> {
    let (mut x, mut y, mut th) = (0.0f64, 0.0f64, 0.0f64);
    let mut t = 0.0;
    while t <= horizon {
        let (s, c) = th.sin_cos();
        for p in pts {
            let (dx, dy) = (p.x - x, p.y - y);
            if fp.contains_point(Vec2::new(c * dx + s * dy, -s * dx + c * dy)) {
                return Some(t);
            }
        }
        x += v * th.cos() * step;
        y += v * th.sin() * step;
        th += w * step;
        t += step;
    }
    None
}

fn gate_with_scan(scan: &Scan) -> CollisionGate {
    let mut g = CollisionGate::new(GateParams::default()).expect("valid params");
    g.handle(Time(0), GateInput::Scan(scan.clone()));
    g
}

fn scene_discs() -> Vec<Disc> {
    vec![
        Disc(1.2, 0.4, 0.15),
        Disc(0.9, -0.6, 0.1),
        Disc(2.0, 0.0, 0.3),
    ]
}

fn bench(c: &mut Criterion) {
    for n in [720usize, 1080] {
        let scan = room_scan(n, &scene_discs());
        let mut g = c.benchmark_group(format!("gate_{n}_beams"));
        let mut gate = gate_with_scan(&scan);
        let mut now = 0i64;
        // Scan in: grid update + decision for the active command (what one scan costs).
        gate.handle(
            Time(0),
            GateInput::Command {
                source: CommandSource::CmdVelIn,
                velocity: Velocity::new(0.2, 0.2),
            },
        );
        // Grid update alone (ray tracing + marking), same scan, same laser pose as the gate uses.
        let p = GateParams::default();
        let mut grid = LocalGrid::new(GridConfig {
            resolution: p.grid_resolution,
            size: p.grid_size,
            decay_time: p.grid_decay_time,
            block_below_range_min: p.block_below_range_min,
        });
        let laser = Pose2::new(p.laser_translation[0], p.laser_translation[1], p.laser_yaw);
        g.bench_function("grid_update", |b| {
            b.iter(|| {
                now += 1_000_000;
                black_box(grid.update(black_box(&scan), &laser, Vec2::default(), Time(now)))
            })
        });
        g.bench_function("scan_update_and_decision", |b| {
            b.iter(|| {
                now += 1_000_000;
                black_box(gate.handle(Time(now), GateInput::Scan(scan.clone())))
            })
        });
        g.bench_function("command_decision", |b| {
            b.iter(|| {
                now += 1_000_000;
                black_box(gate.handle(
                    Time(now),
                    GateInput::Command {
                        source: CommandSource::CmdVelIn,
                        velocity: Velocity::new(0.2, 0.2),
                    },
                ))
            })
        });
        let pts = gate.obstacles(Time(now)).to_vec();
        let fp = gate.footprint().clone();
        let model = *gate.brake_model();
        let vel = Velocity::new(0.2, 0.2);
        let horizon = model.reaction_time + model.stop_time(vel) / 2.0 + model.band;
        g.bench_function("exact_brake_check", |b| {
            b.iter(|| black_box(brake_decision(&fp, &model, vel, &pts)))
        });
        for step in [0.1, 0.02] {
            g.bench_function(format!("euler_{step}s"), |b| {
                b.iter(|| {
                    black_box(euler_collision_time(
                        &fp,
                        &pts,
                        vel.linear,
                        vel.angular,
                        step,
                        horizon,
                    ))
                })
            });
        }
        g.finish();
    }
}

/// Missed collisions of each model against the 1 ms oracle over seeded random scenes and commands.
fn misses_table() {
    let mut lcg: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut rnd = move || {
        lcg = lcg
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (lcg >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut collide, mut miss_exact, mut miss_e01, mut miss_e002) = (0, 0, 0, 0);
    let (mut false_exact, mut clear) = (0, 0);
    let cases = 600;
    for _ in 0..cases {
        let discs: Vec<Disc> = (0..3)
            .map(|_| {
                let d = 0.45 + rnd() * 1.2;
                let a = (rnd() - 0.5) * 2.0 * 1.85;
                Disc(d * a.cos(), d * a.sin(), 0.02 + rnd() * 0.08)
            })
            .collect();
        let mut gate = gate_with_scan(&room_scan(720, &discs));
        let pts = gate.obstacles(Time(0)).to_vec();
        let fp = gate.footprint().clone();
        let v = (rnd() - 0.2) * 0.26;
        let w = (rnd() - 0.5) * 0.8;
        let horizon = 2.0;
        let oracle = first_contact_sampled(&fp, &pts, horizon, 1e-3, |t| pose_on_arc(v, w, t));
        let q = fp.arc_query(v, w, horizon);
        let exact = pts
            .iter()
            .filter_map(|p| fp.time_to_collision_arc(&q, *p))
            .fold(None, |a: Option<f64>, t| Some(a.map_or(t, |a| a.min(t))));
        let e01 = euler_collision_time(&fp, &pts, v, w, 0.1, horizon);
        let e002 = euler_collision_time(&fp, &pts, v, w, 0.02, horizon);
        match oracle {
            Some(_) => {
                collide += 1;
                miss_exact += usize::from(exact.is_none());
                miss_e01 += usize::from(e01.is_none());
                miss_e002 += usize::from(e002.is_none());
            }
            None => {
                clear += 1;
                false_exact += usize::from(exact.is_some_and(|t| t < horizon - 1e-3));
            }
        }
    }
    println!(
        "\nmissed collisions vs 1 ms oracle ({cases} scenes, horizon 2 s, {collide} colliding, {clear} clear):"
    );
    println!("| model | missed | of colliding |");
    println!("|---|---|---|");
    println!("| exact arc TTC | {miss_exact} | {collide} |");
    println!("| Euler 0.1 s | {miss_e01} | {collide} |");
    println!("| Euler 0.02 s | {miss_e002} | {collide} |");
    println!("exact false alarms on oracle-clear scenes: {false_exact} of {clear}");
    let _ = PI;
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    if std::env::var_os("STE_GATE_BENCH_SKIP_MISSES").is_none_or(|v| v.is_empty()) {
        misses_table();
    }
}
