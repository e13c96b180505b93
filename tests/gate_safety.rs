//! Collision gate safety properties against an independent brute-force oracle.
//!
//! The oracle (`oracle_brake_contact`) simulates what the robot does after the gate's output: it keeps
//! the output for `reaction_time`, then brakes at `max_decel` on both axes with the curvature kept,
//! and samples the pose every 1 ms (closed-form unicycle pose, written here independently of
//! `ste_gate::geom`), testing every occupied cell centre with its own point-in-polygon.
//! Checked: `ste_gate::CollisionGate::handle` (and through it `brake_decision`,
//! `Shape::time_to_collision_arc`, `LocalGrid::update`).

use proptest::prelude::*;
use std::f64::consts::{PI, TAU};
use ste_gate::{
    CollisionGate, CommandSource, GateAction, GateInput, GateParams, GateReason, Scan, Time, Vec2,
    Velocity,
};

/// Seconds to core time.
pub fn t(s: f64) -> Time {
    Time::from_secs_f64(s)
}

/// Point-in-polygon by the winding number (independent of the crate's crossing-number test).
pub fn oracle_inside(poly: &[(f64, f64)], x: f64, y: f64) -> bool {
    let mut wn = 0i32;
    let n = poly.len();
    for i in 0..n {
        let (x1, y1) = poly[i];
        let (x2, y2) = poly[(i + 1) % n];
        let is_left = (x2 - x1) * (y - y1) - (x - x1) * (y2 - y1);
        if y1 <= y {
            if y2 > y && is_left > 0.0 {
                wn += 1;
            }
        } else if y2 <= y && is_left < 0.0 {
            wn -= 1;
        }
    }
    wn != 0
}

/// First sampled contact (1 ms) of `poly` moving with `out` then braking; `None` when it stops clear.
pub fn oracle_brake_contact(
    poly: &[(f64, f64)],
    points: &[Vec2],
    out: Velocity,
    reaction: f64,
    decel: (f64, f64),
) -> Option<f64> {
    let (v, w) = (out.linear, out.angular);
    let ts = (v.abs() / decel.0).max(w.abs() / decel.1);
    if ts == 0.0 {
        return None; // standing still touches nothing new
    }
    let dt = 1e-3;
    let total = reaction + ts;
    let steps = (total / dt).ceil() as usize + 1;
    for k in 0..=steps {
        let time = (k as f64 * dt).min(total);
        // Constant-speed-equivalent time travelled along the arc.
        let tau = if time <= reaction {
            time
        } else {
            let s = (time - reaction).min(ts);
            reaction + s - s * s / (2.0 * ts)
        };
        let th = w * tau;
        let (px, py) = if w.abs() < 1e-12 {
            (v * tau, 0.0)
        } else {
            ((v / w) * th.sin(), (v / w) * (1.0 - th.cos()))
        };
        let (s, c) = th.sin_cos();
        for p in points {
            let (dx, dy) = (p.x - px, p.y - py);
            let (lx, ly) = (c * dx + s * dy, -s * dx + c * dy);
            if oracle_inside(poly, lx, ly) {
                return Some(time);
            }
        }
    }
    None
}

/// Padded footprint vertices as plain pairs.
pub fn footprint_pairs(gate: &CollisionGate) -> Vec<(f64, f64)> {
    gate.footprint_polygon()
        .expect("polygon footprint")
        .vertices()
        .iter()
        .map(|v| (v.x, v.y))
        .collect()
}

/// A disc obstacle in the base frame.
#[derive(Debug, Clone, Copy)]
pub struct Disc {
    /// Centre x, m.
    pub x: f64,
    /// Centre y, m.
    pub y: f64,
    /// Radius, m.
    pub r: f64,
}

/// Ray-casts discs from a laser at `(lx, ly)` (yaw 0) into a scan of `n` beams over `[amin, amax]`.
pub fn scan_of_discs(discs: &[Disc], laser: (f64, f64), n: usize, amin: f64, amax: f64) -> Scan {
    let inc = (amax - amin) / (n as f64 - 1.0);
    let ranges = (0..n)
        .map(|i| {
            let a = amin + i as f64 * inc;
            let (dx, dy) = (a.cos(), a.sin());
            let mut best = f64::INFINITY;
            for d in discs {
                let (fx, fy) = (laser.0 - d.x, laser.1 - d.y);
                let b = fx * dx + fy * dy;
                let c = fx * fx + fy * fy - d.r * d.r;
                let disc = b * b - c;
                if disc >= 0.0 {
                    let tt = -b - disc.sqrt();
                    if tt > 0.0 {
                        best = best.min(tt);
                    }
                }
            }
            if best.is_finite() {
                best as f32
            } else {
                f32::INFINITY
            }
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

/// Leo parameters with the acceleration limit out of the way (to exercise the braking check).
pub fn leo_fast_accel() -> GateParams {
    GateParams {
        max_accel: [100.0, 0.0, 100.0],
        ..GateParams::default()
    }
}

fn cmd(v: f64, w: f64) -> GateInput {
    GateInput::Command {
        source: CommandSource::CmdVelIn,
        velocity: Velocity::new(v, w),
    }
}

fn disc_strategy() -> impl Strategy<Value = Disc> {
    (0.45f64..2.5, -3.2f64..3.2, 0.02f64..0.4).prop_map(|(d, bearing, r)| Disc {
        x: d * bearing.cos(),
        y: d * bearing.sin(),
        r,
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]
    /// No command gets through whose arc, at the output speed, reaches an occupied cell before the
    /// robot could stop.
    #[test]
    fn gate_output_can_always_brake_before_contact(
        discs in proptest::collection::vec(disc_strategy(), 1..5),
        v in -0.3f64..0.3, w in -0.5f64..0.5, full_circle in any::<bool>(),
    ) {
        let params = leo_fast_accel();
        let mut gate = CollisionGate::new(params.clone()).expect("valid params");
        let (amin, amax) = if full_circle {
            (-std::f64::consts::PI, std::f64::consts::PI - std::f64::consts::TAU / 720.0)
        } else {
            (-106f64.to_radians(), 106f64.to_radians())
        };
        let scan = scan_of_discs(&discs, (0.285, -0.002), 720, amin, amax);
        gate.handle(t(0.0), GateInput::Scan(scan));
        let out = gate.handle(t(0.05), cmd(v, w));
        let vel = out.cmd_vel.expect("always publishes");
        prop_assert!(vel.linear.is_finite() && vel.angular.is_finite());
        prop_assert!(vel.linear.abs() <= v.abs() + 1e-12 && vel.angular.abs() <= w.abs() + 1e-12);
        let poly = footprint_pairs(&gate);
        let points = gate.obstacles(t(0.05)).to_vec();
        let contact = oracle_brake_contact(
            &poly, &points, vel, params.reaction_time, (-params.max_decel[0], -params.max_decel[2]),
        );
        prop_assert!(contact.is_none(), "output {vel:?} collides at {contact:?}; state {:?}", out.state);
    }
}

/// The false-stop rate: of the commands the oracle says can brake clear, how many the gate stopped.
#[test]
fn gate_false_stop_rate_reported() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::TestRunner;
    let params = leo_fast_accel();
    let mut runner = TestRunner::deterministic();
    let strat = (
        proptest::collection::vec(disc_strategy(), 1..5),
        -0.3f64..0.3,
        -0.5f64..0.5,
    );
    let (mut clear, mut false_stops, mut slowed, mut collide, mut stopped_collide) =
        (0, 0, 0, 0, 0);
    for _ in 0..1000 {
        let (discs, v, w) = strat.new_tree(&mut runner).expect("tree").current();
        let mut gate = CollisionGate::new(params.clone()).expect("valid");
        let scan = scan_of_discs(&discs, (0.285, -0.002), 720, -PI, PI - TAU / 720.0);
        gate.handle(t(0.0), GateInput::Scan(scan));
        let out = gate.handle(t(0.05), cmd(v, w));
        let vel = out.cmd_vel.expect("publishes");
        let poly = footprint_pairs(&gate);
        let points = gate.obstacles(t(0.05)).to_vec();
        let commanded = Velocity::new(v.clamp(-0.26, 0.26), w.clamp(-0.4, 0.4));
        let oracle =
            oracle_brake_contact(&poly, &points, commanded, params.reaction_time, (0.2, 0.2));
        if oracle.is_none() {
            clear += 1;
            if vel == Velocity::ZERO && commanded != Velocity::ZERO {
                false_stops += 1;
            } else if vel != commanded {
                slowed += 1;
            }
        } else {
            collide += 1;
            if vel == Velocity::ZERO {
                stopped_collide += 1;
            }
        }
    }
    let rate = false_stops as f64 / clear.max(1) as f64;
    println!(
        "gate false-stop rate: {false_stops}/{clear} = {rate:.4} (oracle clear); slowed in band: {slowed}; \
         oracle-colliding commands {collide}, of which stopped {stopped_collide} (the rest slowed to a brakeable speed)"
    );
    // A stop is only issued when the spare time is <= 0 at the commanded speed, so false stops can only
    // come from the oracle's 1 ms sampling: allow 1 %.
    assert!(rate <= 0.01, "false-stop rate {rate}");
    assert!(
        clear > 100 && collide > 50,
        "scene mix too one-sided: {clear} clear, {collide} colliding"
    );
}

#[test]
fn gate_stops_forward_into_wall_and_allows_backing_off_with_full_view() {
    let mut gate = CollisionGate::new(leo_fast_accel()).expect("valid");
    let wall = [Disc {
        x: 0.55,
        y: 0.0,
        r: 0.1,
    }];
    let scan = scan_of_discs(&wall, (0.285, -0.002), 720, -PI, PI - TAU / 720.0);
    gate.handle(t(0.0), GateInput::Scan(scan));
    let out = gate.handle(t(0.05), cmd(0.26, 0.0));
    let st = out.state.expect("state");
    assert_eq!(out.cmd_vel, Some(Velocity::ZERO), "{st:?}");
    assert_eq!(
        (st.action, st.reason),
        (GateAction::Stop, GateReason::Collision)
    );
    let out = gate.handle(t(0.1), cmd(-0.2, 0.0));
    assert_eq!(
        out.cmd_vel,
        Some(Velocity::new(-0.2, 0.0)),
        "{:?}",
        out.state
    );
}

#[test]
fn gate_refuses_reverse_into_blind_rear_sector() {
    let mut gate = CollisionGate::new(leo_fast_accel()).expect("valid");
    let scan = scan_of_discs(
        &[],
        (0.285, -0.002),
        720,
        -106f64.to_radians(),
        106f64.to_radians(),
    );
    gate.handle(t(0.0), GateInput::Scan(scan.clone()));
    let out = gate.handle(t(0.05), cmd(-0.2, 0.1));
    assert_eq!(out.cmd_vel, Some(Velocity::new(0.0, 0.1)));
    assert_eq!(
        out.state.expect("state").reason,
        GateReason::BlindSectorReverse
    );
    let params = GateParams {
        allow_reverse_in_blind_sector: true,
        ..leo_fast_accel()
    };
    let mut gate = CollisionGate::new(params).expect("valid");
    gate.handle(t(0.0), GateInput::Scan(scan));
    let out = gate.handle(t(0.05), cmd(-0.2, 0.1));
    assert_eq!(out.cmd_vel, Some(Velocity::new(-0.2, 0.1)));
}

#[test]
fn gate_slowdown_band_is_continuous_and_monotone() {
    // Approach a wall: the output speed falls monotonically with the distance, without jumps.
    let mut prev: Option<f64> = None;
    for i in 0..120 {
        let d = 1.6 - i as f64 * 0.01;
        // 1 cm cells so that the grid's quantisation does not dominate the continuity check.
        let params = GateParams {
            grid_resolution: 0.01,
            footprint_padding: 0.01,
            ..leo_fast_accel()
        };
        let mut gate = CollisionGate::new(params).expect("valid");
        let wall = [Disc {
            x: d + 100.0,
            y: 0.0,
            r: 100.0,
        }];
        gate.handle(
            t(0.0),
            GateInput::Scan(scan_of_discs(&wall, (0.285, -0.002), 1080, -1.8, 1.8)),
        );
        let v = gate
            .handle(t(0.05), cmd(0.26, 0.0))
            .cmd_vel
            .expect("out")
            .linear;
        if let Some(p) = prev {
            assert!(v <= p + 1e-12, "speed rose from {p} to {v} at wall {d}");
            assert!(p - v < 0.05, "jump from {p} to {v} at wall {d}");
        }
        prev = Some(v);
    }
    assert_eq!(prev, Some(0.0));
}

#[test]
fn gate_acceleration_is_limited() {
    let mut gate = CollisionGate::new(GateParams::default()).expect("valid");
    gate.handle(
        t(0.0),
        GateInput::Scan(scan_of_discs(&[], (0.285, -0.002), 720, -3.1, 3.1)),
    );
    let mut last = 0.0;
    for k in 1..=40 {
        let now = k as f64 * 0.05;
        if k % 10 == 0 {
            gate.handle(
                t(now),
                GateInput::Scan(scan_of_discs(&[], (0.285, -0.002), 720, -3.1, 3.1)),
            );
        }
        let v = gate
            .handle(t(now), cmd(0.26, 0.0))
            .cmd_vel
            .expect("out")
            .linear;
        assert!(v - last <= 0.2 * 0.05 + 1e-12, "accelerated {last} -> {v}");
        last = v;
    }
    assert!((last - 0.26).abs() < 1e-12, "reached {last}");
}
