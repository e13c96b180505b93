//! Collision gate benchmarks: per-scan grid update + decision and per-command decision for 720- and
//! 1080-beam scans, against a Nav2-style Euler approach model (0.1 s and 0.02 s steps) written here,
//! plus a table of missed collisions of each model against a 1 ms sampling oracle written here,
//! independent of the crate: the scene's true discs (not the gate's grid) against the Leo's
//! padded rectangle moved along the exact arc.
//!
//! Run: `cargo bench -p ste-gate --bench gate` (one core: `taskset -c 0 cargo bench ...`).
//! `STE_GATE_BENCH_SKIP_MISSES=1` skips the missed-collision table (for profiling one bench).
#![allow(missing_docs)] // criterion_group! generates an undocumented function

use std::f64::consts::PI;
use std::hint::black_box;

use criterion::{Criterion, criterion_group};
use ste_gate::{
    CollisionGate, CommandSource, GateInput, GateParams, GridConfig, LocalGrid, Pose2, Scan, Shape,
    Time, Vec2, Velocity, brake_decision,
};

/// A disc obstacle (base frame).
#[derive(Clone, Copy)]
struct Disc(f64, f64, f64);

/// A 4 m × 3 m room (walls x = -1, x = 3, y = ±1.5) plus discs, ray-cast from the Leo's laser.
fn room_scan(n: usize, discs: &[Disc]) -> Scan {
    scan_at(n, discs, Pose2::IDENTITY)
}

/// [`room_scan`] with the robot at `robot`: the room and the discs are fixed in the odometry
/// frame (given in the start pose's base frame), the laser moves with the robot.
fn scan_at(n: usize, discs: &[Disc], robot: Pose2) -> Scan {
    let laser = robot.compose(&Pose2::new(0.285, -0.002, 0.0));
    let (amin, amax) = (-106f64.to_radians(), 106f64.to_radians());
    let inc = (amax - amin) / (n as f64 - 1.0);
    let ranges = (0..n)
        .map(|i| {
            let a = laser.yaw + amin + i as f64 * inc;
            let (dx, dy) = (a.cos(), a.sin());
            let mut best = f64::INFINITY;
            for wall_x in [3.0, -1.0] {
                if dx.abs() > 1e-12 {
                    let t = (wall_x - laser.x) / dx;
                    if t > 0.0 {
                        best = best.min(t);
                    }
                }
            }
            for wall_y in [-1.5, 1.5] {
                if dy.abs() > 1e-12 {
                    let t = (wall_y - laser.y) / dy;
                    if t > 0.0 {
                        best = best.min(t);
                    }
                }
            }
            for d in discs {
                let (fx, fy) = (laser.x - d.0, laser.y - d.1);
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

/// Poses of the drive the timed rows replay: 40 odometry poses (2 s at 20 Hz) forward along the
/// room with a small sway and yaw, then again from the start.
const DRIVE: usize = 40;

fn drive_pose(k: usize) -> Pose2 {
    let k = k as f64;
    Pose2::new(0.01 * k, 0.03 * (0.3 * k).sin(), 0.15 * (0.2 * k).sin())
}

/// Commands for the timed rows: forward speeds and turns the Leo's limits allow, a fixed LCG.
fn commands() -> Vec<Velocity> {
    let mut lcg: u64 = 0x2545_f491_4f6c_dd1d;
    (0..64)
        .map(|_| {
            lcg = lcg
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let a = (lcg >> 11) as f64 / (1u64 << 53) as f64;
            let b = ((lcg >> 3) & 0xff) as f64 / 255.0;
            Velocity::new(0.03 + 0.23 * a, 0.8 * (b - 0.5))
        })
        .collect()
}

/// Decisions by action and reason, and how many were fault paths.
#[derive(Default)]
struct Tally {
    by: std::collections::BTreeMap<(String, &'static str), u64>,
    faults: u64,
}

impl Tally {
    fn add(&mut self, out: &ste_gate::GateOutputs) {
        let s = out.state.as_ref().expect("every input here is decided");
        if s.reason.is_fault() {
            self.faults += 1;
        }
        *self
            .by
            .entry((format!("{:?}", s.action), s.reason.as_str()))
            .or_default() += 1;
    }

    /// Panics when a timed decision was a fault (stale scan, stale or invalid command, ...):
    /// the row would time the short fail-safe path, not the decision.
    fn check(&self, row: &str) {
        let total: u64 = self.by.values().sum();
        println!("{row}: {total} timed decisions: {:?}", self.by);
        assert_eq!(
            self.faults, 0,
            "{row}: {} of {total} timed decisions were faults: {:?}",
            self.faults, self.by
        );
    }
}

/// The input stream of the timed rows, 20 Hz: odometry every step (the robot moves), a scan of
/// the scene from the new pose every other step (10 Hz), a fresh command every step.
struct Drive {
    scans: Vec<Scan>,
    cmds: Vec<Velocity>,
    step: usize,
    now: i64,
}

impl Drive {
    fn new(n: usize) -> Self {
        Drive {
            scans: (0..DRIVE)
                .map(|k| scan_at(n, &scene_discs(), drive_pose(k)))
                .collect(),
            cmds: commands(),
            step: 0,
            now: 0,
        }
    }

    /// Advance one step (50 ms): odometry at `now - 20 ms`, then (`with_scan`) the scan at
    /// `now - 10 ms`. Returns `now` and the step's command.
    fn advance(&mut self, gate: &mut CollisionGate, with_scan: bool) -> (Time, GateInput) {
        self.step += 1;
        self.now += 50_000_000;
        let k = self.step % DRIVE;
        gate.handle(
            Time(self.now - 20_000_000),
            GateInput::Odometry(drive_pose(k)),
        );
        if with_scan {
            let mut s = self.scans[k].clone();
            s.stamp = Time(self.now - 10_000_000);
            gate.handle(s.stamp, GateInput::Scan(s));
        }
        let cmd = GateInput::Command {
            source: CommandSource::CmdVelIn,
            velocity: self.cmds[self.step % self.cmds.len()],
        };
        (Time(self.now), cmd)
    }

    /// The next scan (from the pose of the current step), stamped `now`.
    fn scan(&self) -> GateInput {
        let mut s = self.scans[self.step % DRIVE].clone();
        s.stamp = Time(self.now);
        GateInput::Scan(s)
    }
}

// A benchmark times with the monotonic clock (the cores under test never read it).
#[allow(clippy::disallowed_methods)]
fn timed(f: impl FnOnce()) -> std::time::Duration {
    let t0 = std::time::Instant::now();
    f();
    t0.elapsed()
}

fn bench(c: &mut Criterion) {
    for n in [720usize, 1080] {
        let scan = room_scan(n, &scene_discs());
        let mut g = c.benchmark_group(format!("gate_{n}_beams"));
        // Grid update alone (ray tracing + marking), same scan, same laser pose as the gate uses.
        let p = GateParams::default();
        let mut grid = LocalGrid::new(GridConfig {
            resolution: p.grid_resolution,
            size: p.grid_size,
            decay_time: p.grid_decay_time,
            block_below_range_min: p.block_below_range_min,
        });
        let laser = Pose2::new(p.laser_translation[0], p.laser_translation[1], p.laser_yaw);
        let mut now = 0i64;
        g.bench_function("grid_update", |b| {
            b.iter(|| {
                now += 1_000_000;
                black_box(grid.update(black_box(&scan), &laser, Vec2::default(), Time(now)))
            })
        });
        // Scan in: grid update + decision for the active command (what one scan costs). Timed:
        // `handle(Scan)` only; untimed before it: odometry (the robot moved) and a fresh command.
        let mut gate = gate_with_scan(&scan);
        let mut drive = Drive::new(n);
        let mut tally = Tally::default();
        g.bench_function("scan_update_and_decision", |b| {
            b.iter_custom(|iters| {
                let mut total = std::time::Duration::ZERO;
                for _ in 0..iters {
                    let (at, cmd) = drive.advance(&mut gate, false);
                    gate.handle(Time(at.0 - 5_000_000), cmd);
                    let input = drive.scan();
                    let mut out = None;
                    total += timed(|| out = Some(gate.handle(at, input)));
                    tally.add(&out.expect("handled"));
                }
                total
            })
        });
        tally.check(&format!("gate_{n}_beams/scan_update_and_decision"));
        // Command in: the decision of a fresh command (limits, zones, acceleration, exact braking
        // check, nearest obstacle, state) after odometry moved the robot (the occupied cells are
        // moved into the new base frame first) and, every other command, a new scan. Timed:
        // `handle(Command)` only.
        let mut gate = gate_with_scan(&scan);
        let mut drive = Drive::new(n);
        let mut tally = Tally::default();
        g.bench_function("command_decision", |b| {
            b.iter_custom(|iters| {
                let mut total = std::time::Duration::ZERO;
                for i in 0..iters {
                    let (at, cmd) = drive.advance(&mut gate, i % 2 == 0);
                    let mut out = None;
                    total += timed(|| out = Some(gate.handle(at, cmd)));
                    tally.add(&out.expect("handled"));
                }
                total
            })
        });
        tally.check(&format!("gate_{n}_beams/command_decision"));
        let pts = gate.obstacles(Time(drive.now)).to_vec();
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

/// The Leo's footprint as the oracle sees it: half extents of the 0.704 × 0.540 m rectangle and
/// the 0.05 m padding (`params/leo.yaml`), a rounded rectangle.
const LEO_HALF: (f64, f64) = (0.352, 0.27);
const LEO_PAD: f64 = 0.05;

/// Ground truth, independent of ste-gate: the first time (sampled every `dt` s up to `horizon`)
/// at which the padded rectangle, moving from the origin along the arc (v, ω), touches a disc.
fn oracle_first_contact(discs: &[Disc], v: f64, w: f64, horizon: f64, dt: f64) -> Option<f64> {
    let steps = (horizon / dt).ceil() as usize;
    (0..=steps)
        .map(|k| (k as f64 * dt).min(horizon))
        .find(|&t| {
            let th = w * t;
            // the arc's closed form (a straight line when ω = 0)
            let (x, y) = if w.abs() < 1e-12 {
                (v * t, 0.0)
            } else {
                (v / w * th.sin(), v / w * (1.0 - th.cos()))
            };
            let (s, c) = th.sin_cos();
            discs.iter().any(|d| {
                let (dx, dy) = (d.0 - x, d.1 - y);
                let (bx, by) = (c * dx + s * dy, -s * dx + c * dy); // disc centre in the robot frame
                let ex = (bx.abs() - LEO_HALF.0).max(0.0);
                let ey = (by.abs() - LEO_HALF.1).max(0.0);
                ex.hypot(ey) <= d.2 + LEO_PAD
            })
        })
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
    let (mut collide_seen, mut miss_exact_seen) = (0, 0);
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
        let oracle = oracle_first_contact(&discs, v, w, horizon, 1e-3);
        // the discs the G6 can see at all: within its ±106° field of view from the laser mount
        let seen: Vec<Disc> = discs
            .iter()
            .copied()
            .filter(|d| d.1.atan2(d.0 - 0.285).abs() <= 1.85)
            .collect();
        let oracle_seen = oracle_first_contact(&seen, v, w, horizon, 1e-3);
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
                if oracle_seen.is_some() {
                    collide_seen += 1;
                    miss_exact_seen += usize::from(exact.is_none());
                }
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
        "\nmissed collisions vs the 1 ms oracle on the true discs ({cases} scenes, horizon 2 s, {collide} colliding, {clear} clear):"
    );
    println!("| model | missed | of colliding |");
    println!("|---|---|---|");
    println!("| exact arc TTC | {miss_exact} | {collide} |");
    println!("| Euler 0.1 s | {miss_e01} | {collide} |");
    println!("| Euler 0.02 s | {miss_e002} | {collide} |");
    println!("exact false alarms on oracle-clear scenes: {false_exact} of {clear}");
    println!(
        "exact arc TTC on the discs inside the laser's field of view: {miss_exact_seen} missed of {collide_seen} colliding"
    );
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
