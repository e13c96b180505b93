//! Nav2 parity: the scenarios of `nav2_collision_monitor/test/collision_monitor_node_test.cpp`
//! (ros-navigation/navigation2) ported to the gate core, with Nav2's expectations where they are
//! right, and tests where Nav2 is wrong and the gate is right.
//!
//! Differences on purpose: the Leo is a differential drive, so Nav2's `linear.y = 0.2` is dropped
//! (our Velocity has no lateral part) and approach ratios use |v| alone; the grid stores cell centres,
//! so the parity tests use 4 mm cells to stay inside Nav2's tolerance (`v · simulation_time_step /
//! time_before_collision`). Our footprint braking check is made inert in parity tests (tiny
//! footprint, huge deceleration, no band) so that only the zones act, as in Nav2.

use super::gate_safety::t;
use ste_gate::{
    CollisionGate, CommandSource, GateAction, GateInput, GateParams, GateReason, PointsParam,
    Polygon, Scan, Shape, Time, Vec2, Velocity, ZoneAction, ZoneParams, ZoneType,
};

const SLOWDOWN_RATIO: f64 = 0.7;
const LINEAR_LIMIT: f64 = 0.4;
const ANGULAR_LIMIT: f64 = 0.09;
const TIME_BEFORE_COLLISION: f64 = 1.0;
const SIMULATION_TIME_STEP: f64 = 0.01;
const EPSILON: f64 = 1e-5;

fn square(size: f64, action: ZoneAction) -> ZoneParams {
    ZoneParams {
        zone_type: ZoneType::Polygon,
        points: PointsParam::Text(format!(
            "[[{size}, {size}], [{size}, {}], [{}, {}], [{}, {size}]]",
            -size, -size, -size, -size
        )),
        action_type: action,
        min_points: 2,
        slowdown_ratio: SLOWDOWN_RATIO,
        linear_limit: LINEAR_LIMIT,
        angular_limit: ANGULAR_LIMIT,
        time_before_collision: TIME_BEFORE_COLLISION,
        simulation_time_step: SIMULATION_TIME_STEP,
        ..ZoneParams::default()
    }
}

fn circle(radius: f64, action: ZoneAction) -> ZoneParams {
    ZoneParams {
        zone_type: ZoneType::Circle,
        radius,
        points: PointsParam::default(),
        ..square(1.0, action)
    }
}

/// Nav2's tester setup: source frame at the base origin, zones as given, gate's own check inert.
fn nav2_params(zones: Vec<(&str, ZoneParams)>, grid_size: f64, resolution: f64) -> GateParams {
    GateParams {
        laser_frame_id: "base_source".into(),
        laser_translation: [0.0, 0.0, 0.0],
        footprint: vec![0.05, 0.05, -0.05, 0.05, -0.05, -0.05, 0.05, -0.05],
        footprint_padding: 0.0,
        max_velocity: [10.0, 0.0, 10.0],
        min_velocity: [-10.0, 0.0, -10.0],
        max_accel: [1e6, 0.0, 1e6],
        max_decel: [-1e6, 0.0, -1e6],
        reaction_time: 0.0,
        time_before_collision: 0.0,
        absurd_linear_limit: 100.0,
        source_timeout: 5.0,
        grid_size,
        grid_resolution: resolution,
        polygons: zones.iter().map(|(n, _)| n.to_string()).collect(),
        zones: zones.into_iter().map(|(n, z)| (n.to_string(), z)).collect(),
        ..GateParams::default()
    }
}

/// Nav2's `publishScan(dist)`: 360 beams over [0, 2π], every range `dist`, range_max `dist + 1`.
fn ring(dist: f64) -> Scan {
    Scan {
        stamp: Time(0),
        frame_id: "base_source".into(),
        angle_min: 0.0,
        angle_max: std::f32::consts::TAU,
        angle_increment: std::f32::consts::PI / 180.0,
        range_min: 0.1,
        range_max: (dist + 1.0) as f32,
        ranges: vec![dist as f32; 360],
        intensities_len: 0,
    }
}

/// One obstacle straight ahead at `dist` (the Range / PointCloud sources of Nav2's tests).
fn ahead(dist: f64) -> Scan {
    let mut s = ring(dist);
    s.range_max = 10.0;
    for (i, r) in s.ranges.iter_mut().enumerate() {
        if i != 0 {
            *r = f32::INFINITY;
        }
    }
    s
}

fn step(
    gate: &mut CollisionGate,
    now: f64,
    scan: Scan,
    v: f64,
    w: f64,
) -> (Velocity, GateAction, String) {
    gate.handle(t(now), GateInput::Scan(scan));
    let out = gate.handle(
        t(now + 0.01),
        GateInput::Command {
            source: CommandSource::CmdVelIn,
            velocity: Velocity::new(v, w),
        },
    );
    let st = out.state.expect("state");
    (
        out.cmd_vel.expect("cmd"),
        st.action,
        if st.reason == GateReason::Zone {
            st.detail
        } else {
            String::new()
        },
    )
}

fn near(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

/// `testProcessStopSlowdownLimit`.
#[test]
fn gate_nav2_process_stop_slowdown_limit() {
    let zones = vec![
        ("Limit", square(3.0, ZoneAction::Limit)),
        ("SlowDown", square(2.0, ZoneAction::Slowdown)),
        ("Stop", square(1.0, ZoneAction::Stop)),
    ];
    let mut gate = CollisionGate::new(nav2_params(zones, 12.0, 0.05)).expect("valid");
    let (v, a, z) = step(&mut gate, 0.0, ring(4.5), 0.5, 0.1);
    assert!(
        near(v.linear, 0.5, EPSILON) && near(v.angular, 0.1, EPSILON),
        "{v:?}"
    );
    assert_eq!((a, z.as_str()), (GateAction::Pass, ""));
    let (v, a, z) = step(&mut gate, 0.1, ring(3.0), 0.5, 0.1);
    let ratio = f64::min(LINEAR_LIMIT / 0.5, ANGULAR_LIMIT / 0.1);
    assert!(
        near(v.linear, 0.5 * ratio, EPSILON) && near(v.angular, 0.1 * ratio, EPSILON),
        "{v:?}"
    );
    assert_eq!((a, z.as_str()), (GateAction::Limit, "Limit"));
    let (v, a, z) = step(&mut gate, 0.2, ring(1.5), 0.5, 0.1);
    assert!(
        near(v.linear, 0.5 * SLOWDOWN_RATIO, EPSILON)
            && near(v.angular, 0.1 * SLOWDOWN_RATIO, EPSILON)
    );
    assert_eq!((a, z.as_str()), (GateAction::Slowdown, "SlowDown"));
    let (v, a, z) = step(&mut gate, 0.3, ring(0.5), 0.5, 0.1);
    assert_eq!(v, Velocity::ZERO);
    assert_eq!((a, z.as_str()), (GateAction::Stop, "Stop"));
    let (v, a, z) = step(&mut gate, 0.4, ring(4.5), 0.5, 0.1);
    assert!(near(v.linear, 0.5, EPSILON) && near(v.angular, 0.1, EPSILON));
    assert_eq!((a, z.as_str()), (GateAction::Pass, ""));
}

/// `testProcessApproach` (circle approach zone of radius 1).
#[test]
fn gate_nav2_process_approach() {
    let zones = vec![("Approach", circle(1.0, ZoneAction::Approach))];
    let mut p = nav2_params(zones, 6.0, 0.004);
    p.zones[0].1.min_points = 1;
    let mut gate = CollisionGate::new(p).expect("valid");
    let (v, _, _) = step(&mut gate, 0.0, ring(3.0), 0.5, 0.0);
    assert!(near(v.linear, 0.5, EPSILON));
    let (v, a, z) = step(&mut gate, 0.1, ring(1.2), 0.5, 0.0);
    let change_ratio = (0.2 / 0.5) / TIME_BEFORE_COLLISION;
    assert!(
        near(
            v.linear,
            0.5 * change_ratio,
            0.5 * SIMULATION_TIME_STEP / TIME_BEFORE_COLLISION
        ),
        "{v:?}"
    );
    assert_eq!((a, z.as_str()), (GateAction::Approach, "Approach"));
    // Obstacle inside the footprint with an impossible command: zero.
    let (v, _, _) = step(&mut gate, 0.2, ring(0.5), 1_000_000_000.0, 0.0);
    assert_eq!(v, Velocity::ZERO);
    let (v, a, _) = step(&mut gate, 0.3, ring(3.0), 0.5, 0.0);
    assert!(near(v.linear, 0.5, EPSILON));
    assert_eq!(a, GateAction::Pass);
}

/// `testCrossOver`: slowdown square 2 and approach circle 1.
#[test]
fn gate_nav2_cross_over() {
    let zones = vec![
        ("SlowDown", square(2.0, ZoneAction::Slowdown)),
        ("Approach", circle(1.0, ZoneAction::Approach)),
    ];
    let mut p = nav2_params(zones, 6.0, 0.004);
    p.zones.iter_mut().for_each(|(_, z)| z.min_points = 1);
    let mut gate = CollisionGate::new(p).expect("valid");
    let (v, a, z) = step(&mut gate, 0.0, ahead(2.5), 3.0, 0.0);
    let ratio = (1.5 / 3.0) / TIME_BEFORE_COLLISION;
    assert!(
        near(
            v.linear,
            3.0 * ratio,
            3.0 * SIMULATION_TIME_STEP / TIME_BEFORE_COLLISION
        ),
        "{v:?}"
    );
    assert_eq!((a, z.as_str()), (GateAction::Approach, "Approach"));
    let (v, a, z) = step(&mut gate, 0.1, ahead(1.5), 0.1, 0.0);
    assert!(near(v.linear, 0.1 * SLOWDOWN_RATIO, EPSILON), "{v:?}");
    assert_eq!((a, z.as_str()), (GateAction::Slowdown, "SlowDown"));
    let (v, a, z) = step(&mut gate, 0.2, ahead(1.5), 1.0, 0.0);
    let ratio = (0.5 / 1.0) / TIME_BEFORE_COLLISION;
    assert!(
        near(
            v.linear,
            ratio,
            SIMULATION_TIME_STEP / TIME_BEFORE_COLLISION
        ),
        "{v:?}"
    );
    assert_eq!((a, z.as_str()), (GateAction::Approach, "Approach"));
}

/// `testSourceTimeout`: a configured source that never published stops the robot ("invalid source").
#[test]
fn gate_nav2_source_timeout_missing_source_stops() {
    let mut gate = CollisionGate::new(nav2_params(vec![], 6.0, 0.05)).expect("valid");
    let out = gate.handle(
        t(0.0),
        GateInput::Command {
            source: CommandSource::CmdVelIn,
            velocity: Velocity::new(3.0, 3.0),
        },
    );
    assert_eq!(out.cmd_vel, Some(Velocity::ZERO));
    let st = out.state.expect("state");
    assert_eq!(
        (st.action, st.reason),
        (GateAction::Stop, GateReason::ScanMissing)
    );
}

/// `testPolygonNotEnabled`: a disabled stop zone does nothing.
#[test]
fn gate_nav2_polygon_not_enabled() {
    let mut stop = square(1.0, ZoneAction::Stop);
    stop.enabled = false;
    let mut gate = CollisionGate::new(nav2_params(vec![("Stop", stop)], 6.0, 0.05)).expect("valid");
    let (v, a, _) = step(&mut gate, 0.0, ring(0.5), 0.5, 0.1);
    assert!(near(v.linear, 0.5, EPSILON) && near(v.angular, 0.1, EPSILON));
    assert_eq!(a, GateAction::Pass);
}

/// `testCeasePublishZeroVel`: Nav2 stops publishing zero after `stop_pub_timeout`. The Leo's base has
/// no command watchdog, so we keep publishing zero at the control rate while stopped.
#[test]
fn gate_nav2_differs_keeps_publishing_zero_while_stopped() {
    let mut gate = CollisionGate::new(nav2_params(
        vec![("Stop", square(1.0, ZoneAction::Stop))],
        6.0,
        0.05,
    ))
    .expect("valid");
    step(&mut gate, 0.0, ring(0.5), 0.5, 0.0);
    for k in 1..40 {
        let now = 0.01 + k as f64 * 0.05;
        if k % 2 == 0 {
            gate.handle(t(now), GateInput::Scan(ring(0.5)));
        }
        let out = gate.handle(t(now), GateInput::Tick);
        assert_eq!(out.cmd_vel, Some(Velocity::ZERO), "tick {k}");
    }
}

/// Nav2's approach model Euler-steps the motion (`simulation_time_step`) and tests the footprint only
/// at the steps: a corner sweeping over a point between two steps is missed. This Euler model is
/// written as Nav2's `Polygon::getCollisionTime` does it.
fn nav2_euler_collision_time(
    poly: &[(f64, f64)],
    p: Vec2,
    v: f64,
    w: f64,
    step: f64,
    horizon: f64,
) -> Option<f64> {
    let (mut x, mut y, mut th) = (0.0f64, 0.0f64, 0.0f64);
    let mut time = 0.0;
    while time <= horizon {
        let (s, c) = th.sin_cos();
        let (dx, dy) = (p.x - x, p.y - y);
        let (lx, ly) = (c * dx + s * dy, -s * dx + c * dy);
        if super::gate_safety::oracle_inside(poly, lx, ly) {
            return Some(time);
        }
        x += v * th.cos() * step;
        y += v * th.sin() * step;
        th += w * step;
        time += step;
    }
    None
}

#[test]
fn gate_nav2_wrong_arc_collision_missed_by_euler_steps() {
    // Leo rectangle turning in place at 0.4 rad/s; a point just inside the corner's circle, ahead
    // of the corner: the corner cap that reaches it is narrower than one 0.1 s Euler step.
    let (hx, hy) = (0.352f64, 0.27f64);
    let poly = [(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)];
    let rc = hx.hypot(hy) - 0.0005;
    let corner = hy.atan2(hx);
    let mut missed = None;
    for k in 1..200 {
        let a = corner + k as f64 * 0.0005;
        let p = Vec2::new(rc * a.cos(), rc * a.sin());
        let euler = nav2_euler_collision_time(&poly, p, 0.0, 0.4, 0.1, 2.0);
        let exact = super::gate_safety::oracle_brake_contact(
            &poly,
            &[p],
            Velocity::new(0.0, 0.4),
            2.0,
            (1e9, 1e9),
        );
        if euler.is_none() && exact.is_some() {
            missed = Some(p);
            break;
        }
    }
    let p = missed.expect("a scene Nav2's Euler approach misses");
    // The gate's exact arc time to collision (what its approach zones and braking check use) sees it.
    let shape = Shape::Polygon(Polygon::rectangle(2.0 * hx, 2.0 * hy).expect("valid"));
    let q = shape.arc_query(0.0, 0.4, 2.0);
    assert!(
        shape.time_to_collision_arc(&q, p).is_some(),
        "exact TTC must see {p:?}"
    );
}

#[test]
fn gate_nav2_wrong_points_below_range_min_block() {
    // Something 5 cm from the laser (below range_min 0.1): Nav2 drops the point and drives on.
    let mut s = ahead(1.0);
    s.ranges[0] = 0.05;
    let mut stop_zone = square(0.3, ZoneAction::Stop);
    stop_zone.min_points = 1;
    let stop = ("Stop", stop_zone);
    let mut gate = CollisionGate::new(nav2_params(vec![stop.clone()], 6.0, 0.05)).expect("valid");
    let (v, a, _) = step(&mut gate, 0.0, s.clone(), 0.5, 0.0);
    assert_eq!((v, a), (Velocity::ZERO, GateAction::Stop));
    // With Nav2's behaviour (block_below_range_min = false) the same scene passes: the bug.
    let mut p = nav2_params(vec![stop], 6.0, 0.05);
    p.block_below_range_min = false;
    let mut gate = CollisionGate::new(p).expect("valid");
    let (v, _, _) = step(&mut gate, 0.0, s, 0.5, 0.0);
    assert!(near(v.linear, 0.5, EPSILON));
}

#[test]
fn gate_nav2_wrong_stale_source_on_humble_stops() {
    // On Humble a source that goes stale does not stop Nav2's robot; the gate stops after
    // source_timeout.
    let mut p = nav2_params(vec![], 6.0, 0.05);
    p.source_timeout = 0.8;
    let mut gate = CollisionGate::new(p).expect("valid");
    let (v, _, _) = step(&mut gate, 0.0, ring(4.5), 0.5, 0.0);
    assert!(near(v.linear, 0.5, EPSILON));
    let out = gate.handle(
        t(0.9),
        GateInput::Command {
            source: CommandSource::CmdVelIn,
            velocity: Velocity::new(0.5, 0.0),
        },
    );
    assert_eq!(out.cmd_vel, Some(Velocity::ZERO));
    assert_eq!(out.state.expect("state").reason, GateReason::ScanStale);
}

#[test]
fn gate_nav2_wrong_min_points_hides_thin_pole() {
    // A thin pole gives one cell. Nav2's default min_points (4) ignores it; ours is 1.
    let s = ahead(0.5);
    let mut nav2_default = square(1.0, ZoneAction::Stop);
    nav2_default.min_points = 4;
    let mut gate =
        CollisionGate::new(nav2_params(vec![("Stop", nav2_default)], 6.0, 0.05)).expect("valid");
    let (v, _, _) = step(&mut gate, 0.0, s.clone(), 0.5, 0.0);
    assert!(near(v.linear, 0.5, EPSILON), "Nav2 default passes the pole");
    let mut ours = square(1.0, ZoneAction::Stop);
    ours.min_points = ZoneParams::default().min_points;
    let mut gate = CollisionGate::new(nav2_params(vec![("Stop", ours)], 6.0, 0.05)).expect("valid");
    let (v, _, _) = step(&mut gate, 0.0, s, 0.5, 0.0);
    assert_eq!(v, Velocity::ZERO);
    // And the gate's own footprint check, with no zone at all, stops short of the pole.
    let mut gate = CollisionGate::new(GateParams {
        laser_frame_id: "base_source".into(),
        laser_translation: [0.0; 3],
        max_accel: [100.0, 0.0, 100.0],
        ..GateParams::default()
    })
    .expect("valid");
    let (v, a, _) = step(&mut gate, 0.0, ahead(0.55), 0.26, 0.0);
    assert_eq!((v, a), (Velocity::ZERO, GateAction::Stop));
}
