//! The exact arc time to collision (`Shape::time_to_collision_arc`) against parry3d's nonlinear
//! shape cast, an independent implementation (conservative advancement on support maps).
//!
//! In the robot's frame at t = 0 the footprint, a box in parry, stands still and the obstacle
//! moves by the inverse of the unicycle motion of constant (v, ω): a rotation by −ω about the
//! instantaneous centre (0, v/ω) (`local_center`, zero `linvel`), or a translation at −v when
//! ω = 0. Parry casts shapes, not points, so the obstacle point is a ball of radius δ, and the
//! exact point time is bracketed: the footprint shrunk by δ plus the ball lies inside the
//! footprint (contact no earlier), the footprint plus the ball contains it (contact no later).
//! Parry is cast over 0.1 s steps: one cast over the whole 3 s horizon misses contacts that come
//! round a curve (`one_long_cast_misses_a_curved_contact`).

use parry3d::math::{Pose, Vector};
use parry3d::query::{NonlinearRigidMotion, cast_shapes_nonlinear};
use parry3d::shape::{Ball, Cuboid};
use ste_gate::geom::pose_on_arc;
use ste_gate::{Polygon, Shape, Vec2};

const DELTA: f32 = 1e-3;
const HORIZON: f64 = 3.0;
/// s, one cast of the oracle (at most 0.1 rad of turn at |ω| ≤ 1 rad/s).
const STEP: f64 = 0.1;
/// s; parry's advancement stops within a small distance of contact, slow near the turn centre.
const TOL: f64 = 5e-3;

/// The obstacle at `p` as seen from the robot moving at (v, ω).
fn obstacle_motion(v: f64, w: f64, p: Vec2) -> NonlinearRigidMotion {
    let start = Pose::translation(p.x as f32, p.y as f32, 0.0);
    if w == 0.0 {
        NonlinearRigidMotion::new(
            start,
            Vector::ZERO,
            Vector::new(-v as f32, 0.0, 0.0),
            Vector::ZERO,
        )
    } else {
        // local_center is in the ball's frame: the turn centre relative to p.
        NonlinearRigidMotion::new(
            start,
            Vector::new(-p.x as f32, (v / w - p.y) as f32, 0.0),
            Vector::ZERO,
            Vector::new(0.0, 0.0, -w as f32),
        )
    }
}

/// Parry's first contact of the box (half extents hx, hy) with the ball at p, within the horizon.
/// Cast over steps of `STEP` s in turn, as a physics engine's CCD does: parry's nonlinear cast
/// bisects along the separating direction of the interval's start, and over a long curved interval
/// it can conclude "no contact" when the obstacle comes round from another side.
fn parry_toi(hx: f64, hy: f64, v: f64, w: f64, p: Vec2) -> Option<f64> {
    let body = Cuboid::new(Vector::new(hx as f32, hy as f32, 0.5));
    let (still, moving) = (
        NonlinearRigidMotion::constant_position(Pose::IDENTITY),
        obstacle_motion(v, w, p),
    );
    let steps = (HORIZON / STEP).round() as usize;
    (0..steps).find_map(|k| {
        let (t0, t1) = (k as f64 * STEP, (k + 1) as f64 * STEP);
        cast_shapes_nonlinear(
            &still,
            &body,
            &moving,
            &Ball::new(DELTA),
            t0 as f32,
            t1 as f32,
            true,
        )
        .expect("box and ball are supported")
        .map(|hit| f64::from(hit.time_of_impact))
    })
}

/// 5,000 seeded random (box, v, ω, point) cases; reports how many touch within the horizon.
#[test]
fn arc_ttc_is_bracketed_by_parry() {
    let mut lcg = 0x853c_49e6_748f_ea9bu64;
    let mut rnd = move |lo: f64, hi: f64| {
        lcg = lcg
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((lcg >> 11) as f64 / (1u64 << 53) as f64)
    };
    let d = f64::from(DELTA);
    let (mut contacts, mut clear) = (0, 0);
    for case in 0..5000 {
        let (length, width) = (rnd(0.3, 1.0), rnd(0.3, 0.8));
        let (hx, hy) = (length / 2.0, width / 2.0);
        let v = rnd(-0.5, 0.5);
        let w = match case % 4 {
            0 => 0.0,
            1 => rnd(-0.05, 0.05), // nearly straight: a far turn centre
            _ => rnd(-1.0, 1.0),
        };
        let v = if case % 7 == 0 { 0.0 } else { v }; // turns in place
        let p = if case % 2 == 0 {
            Vec2::new(rnd(-1.5, 1.5), rnd(-1.2, 1.2))
        } else {
            // Near where the footprint's boundary is at a random time: contacts and near misses.
            let (side, along, off) = (rnd(0.0, 4.0), rnd(-1.0, 1.0), rnd(-0.05, 0.1));
            let q = match side as u32 {
                0 => Vec2::new(hx + off, along * hy),
                1 => Vec2::new(-hx - off, along * hy),
                2 => Vec2::new(along * hx, hy + off),
                _ => Vec2::new(along * hx, -hy - off),
            };
            pose_on_arc(v, w, rnd(0.0, HORIZON)).transform_point(q)
        };
        // Points clear of the footprint (a point inside is a contact at t = 0 either way).
        if p.x.abs() <= hx + 3.0 * d && p.y.abs() <= hy + 3.0 * d {
            continue;
        }
        let shape = Shape::Polygon(Polygon::rectangle(length, width).expect("valid"));
        let ours = shape.time_to_collision_arc(&shape.arc_query(v, w, HORIZON), p);
        let outer = parry_toi(hx, hy, v, w, p);
        let inner = parry_toi(hx - d, hy - d, v, w, p);
        let what = format!("case {case}: box {length}x{width}, v {v}, ω {w}, {p:?}");
        match ours {
            Some(t) => {
                contacts += 1;
                let to = outer.unwrap_or(f64::INFINITY);
                assert!(to <= t + TOL, "{what}: ours {t}, parry (grown) {outer:?}");
                if let Some(ti) = inner {
                    assert!(t <= ti + TOL, "{what}: ours {t}, parry (shrunk) {ti}");
                }
            }
            None => {
                clear += 1;
                assert!(
                    inner.is_none_or(|ti| ti > HORIZON - TOL),
                    "{what}: ours none, parry (shrunk) {inner:?}"
                );
            }
        }
    }
    println!("{contacts} contacts, {clear} clear, all bracketed by parry");
    assert!(
        contacts > 1000 && clear > 1000,
        "{contacts} contacts, {clear} clear"
    );
}

/// The bracket is not vacuous: on a straight approach parry and ours agree to the tolerance.
#[test]
fn straight_and_turning_contacts_agree_with_parry() {
    let shape = Shape::Polygon(Polygon::rectangle(0.704, 0.54).expect("valid"));
    for (v, w, p) in [
        (0.3, 0.0, Vec2::new(1.0, 0.1)),
        (0.2, 0.4, Vec2::new(0.7, 0.5)),
        (0.0, 0.8, Vec2::new(0.4, 0.1)),
        (-0.2, -0.3, Vec2::new(-0.9, 0.3)),
    ] {
        let ours = shape
            .time_to_collision_arc(&shape.arc_query(v, w, HORIZON), p)
            .expect("ours: contact");
        let parry = parry_toi(0.352, 0.27, v, w, p).expect("parry: contact");
        assert!(
            (ours - parry).abs() < 0.02,
            "(v {v}, ω {w}, {p:?}): ours {ours}, parry {parry}"
        );
    }
}

/// Why the oracle casts in steps: parry 0.31's nonlinear cast bisects along the separating
/// direction at the start of the interval, so one cast over the whole horizon reports no contact
/// for an obstacle that comes down onto the footprint on a turn; the stepped cast finds it. If a parry upgrade changes
/// that, this test says so.
#[test]
fn one_long_cast_misses_a_curved_contact() {
    // Forward on a left turn (centre 1.06 m to the left); the point, 5 cm above the box's left
    // side, comes down onto it after 0.56 s.
    let (v, w, p) = (0.4333, 0.4095, Vec2::new(0.3107, 0.3492));
    let (hx, hy) = (0.4611, 0.2971);
    let once = cast_shapes_nonlinear(
        &NonlinearRigidMotion::constant_position(Pose::IDENTITY),
        &Cuboid::new(Vector::new(hx as f32, hy as f32, 0.5)),
        &obstacle_motion(v, w, p),
        &Ball::new(DELTA),
        0.0,
        HORIZON as f32,
        true,
    )
    .expect("supported");
    assert!(once.is_none(), "one cast now finds the contact: {once:?}");
    let stepped = parry_toi(hx, hy, v, w, p).expect("stepped: contact");
    let shape = Shape::Polygon(Polygon::rectangle(2.0 * hx, 2.0 * hy).expect("valid"));
    let ours = shape
        .time_to_collision_arc(&shape.arc_query(v, w, HORIZON), p)
        .expect("ours: contact");
    assert!(
        (stepped - ours).abs() < 0.02,
        "parry {stepped}, ours {ours}"
    );
}
