//! Collision gate fault injection: each fault of issue 4 item 4 gives zero velocity within its timeout
//! plus one control period, and motion resumes when the input recovers. Bad inputs give typed errors
//! or a named fault, never a panic. Checked: `ste_gate::CollisionGate::handle`, `GateParams::validate`.

use super::gate_safety::{Disc, scan_of_discs, t};
use ste_gate::{CollisionGate, CommandSource, GateInput, GateParams, GateReason, Scan, Velocity};

const PERIOD: f64 = 0.05;

fn clear_scan() -> Scan {
    scan_of_discs(
        &[Disc {
            x: 5.0,
            y: 5.0,
            r: 0.1,
        }],
        (0.285, -0.002),
        720,
        -1.85,
        1.85,
    )
}

fn params() -> GateParams {
    GateParams {
        max_accel: [100.0, 0.0, 100.0],
        ..GateParams::default()
    }
}

fn command(source: CommandSource, v: f64) -> GateInput {
    GateInput::Command {
        source,
        velocity: Velocity::new(v, 0.0),
    }
}

/// Drives the gate 0..end s: ticks every PERIOD, scans every 0.1 s while `scan_on(now)`, commands
/// every 0.1 s from `source` while `cmd_on(now)`, heartbeats every 0.1 s while `hb_on(now)`.
/// Returns (now, output, reason) for every output.
fn drive(
    gate: &mut CollisionGate,
    end: f64,
    source: CommandSource,
    scan_on: impl Fn(f64) -> Option<Scan>,
    cmd_on: impl Fn(f64) -> Option<f64>,
    hb_on: impl Fn(f64) -> bool,
) -> Vec<(f64, Velocity, GateReason)> {
    let mut log = Vec::new();
    let steps = (end / PERIOD).round() as i64;
    for k in 0..=steps {
        let now = k as f64 * PERIOD;
        let mut inputs = Vec::new();
        if k % 2 == 0 {
            if let Some(s) = scan_on(now) {
                inputs.push(GateInput::Scan(s));
            }
            if let Some(v) = cmd_on(now) {
                inputs.push(command(source, v));
            }
            if hb_on(now) {
                inputs.push(GateInput::NavigatorHeartbeat);
            }
        }
        inputs.push(GateInput::Tick);
        for i in inputs {
            let out = gate.handle(t(now), i);
            if let (Some(v), Some(s)) = (out.cmd_vel, out.state) {
                log.push((now, v, s.reason));
            }
        }
    }
    log
}

/// First time at or after `from` that the output is zero, and whether it stays zero until `until`.
fn zero_from(log: &[(f64, Velocity, GateReason)], from: f64, until: f64) -> (f64, GateReason) {
    let first = log
        .iter()
        .find(|(now, v, _)| *now >= from - 1e-9 && *v == Velocity::ZERO)
        .expect("a zero output after the fault");
    for (now, v, r) in log {
        if *now >= first.0 && *now < until {
            assert_eq!(
                *v,
                Velocity::ZERO,
                "moved at {now} during the fault ({r:?})"
            );
        }
    }
    (first.0, first.2)
}

fn moving_at(log: &[(f64, Velocity, GateReason)], at: f64) -> bool {
    log.iter()
        .rev()
        .find(|(now, _, _)| *now <= at + 1e-9)
        .is_some_and(|(_, v, _)| v.linear > 0.0)
}

#[test]
fn gate_fault_stale_scan_then_recovery() {
    let mut gate = CollisionGate::new(params()).expect("valid");
    let p = gate.params().clone();
    let log = drive(
        &mut gate,
        5.0,
        CommandSource::CmdVelIn,
        |now| (!(1.0..3.0).contains(&now)).then(clear_scan),
        |_| Some(0.2),
        |_| false,
    );
    assert!(moving_at(&log, 0.95));
    let last_scan = 0.9;
    let (at, reason) = zero_from(&log, last_scan, 3.0);
    assert_eq!(reason, GateReason::ScanStale);
    assert!(
        at <= last_scan + p.source_timeout + p.control_period + 1e-9,
        "zero at {at}"
    );
    assert!(moving_at(&log, 3.2), "no recovery");
}

#[test]
fn gate_fault_missing_scan() {
    let mut gate = CollisionGate::new(params()).expect("valid");
    let log = drive(
        &mut gate,
        1.0,
        CommandSource::CmdVelIn,
        |_| None,
        |_| Some(0.2),
        |_| false,
    );
    assert!(
        log.iter()
            .all(|(_, v, r)| *v == Velocity::ZERO && *r == GateReason::ScanMissing)
    );
    assert!(
        log.len() >= 20,
        "zero must be republished at the control rate"
    );
}

#[test]
fn gate_fault_stale_command_then_recovery() {
    let mut gate = CollisionGate::new(params()).expect("valid");
    let p = gate.params().clone();
    let log = drive(
        &mut gate,
        4.0,
        CommandSource::CmdVelIn,
        |_| Some(clear_scan()),
        |now| (!(1.0..2.5).contains(&now)).then_some(0.2),
        |_| false,
    );
    let (at, reason) = zero_from(&log, 0.9, 2.5);
    assert_eq!(reason, GateReason::CommandStale);
    assert!(
        at <= 0.9 + p.cmd_vel_timeout + p.control_period + 1e-9,
        "zero at {at}"
    );
    assert!(moving_at(&log, 2.6));
}

#[test]
fn gate_fault_silent_navigator_hands_nothing_over_to_cmd_vel_nav() {
    // The navigator drives (0.2 m/s intents) while Nav2 also publishes /cmd_vel_nav (0.1 m/s). The
    // navigator stops everything at 1.0 s. With the default timeouts (navigator_timeout ≤
    // cmd_vel_timeout) its last intent and its silence expire together: /cmd_vel_nav never
    // passes in between, and zero follows within the timeout plus one control period.
    let mut gate = CollisionGate::new(params()).expect("valid");
    let p = gate.params().clone();
    assert!(p.navigator_timeout <= p.cmd_vel_timeout);
    let mut log = Vec::new();
    for k in 0..=60 {
        let now = k as f64 * PERIOD;
        let mut inputs = vec![];
        if k % 2 == 0 {
            inputs.push(GateInput::Scan(clear_scan()));
            inputs.push(command(CommandSource::CmdVelIn, 0.1));
            if now < 1.0 - 1e-9 {
                inputs.push(command(CommandSource::Navigator, 0.2));
            }
        }
        inputs.push(GateInput::Tick);
        for i in inputs {
            let out = gate.handle(t(now), i);
            if let (Some(v), Some(s)) = (out.cmd_vel, out.state) {
                log.push((now, v, s.reason));
            }
        }
    }
    let last_intent = 0.9;
    assert!(
        log.iter()
            .filter(|(now, ..)| *now > 0.2)
            .all(|(_, v, _)| v.linear != 0.1),
        "/cmd_vel_nav passed while the navigator was driving or silent"
    );
    let (at, reason) = zero_from(&log, last_intent + p.navigator_timeout, 3.0);
    assert_eq!(reason, GateReason::NavigatorSilent);
    assert!(
        at <= last_intent + p.navigator_timeout + p.control_period + 1e-9,
        "zero at {at}"
    );
}

#[test]
fn gate_fault_silent_and_dead_navigator() {
    // Nav2 commands keep arriving; the navigator's heartbeat stops at 1.0 s and resumes at 2.5 s.
    let mut gate = CollisionGate::new(params()).expect("valid");
    let p = gate.params().clone();
    let log = drive(
        &mut gate,
        4.0,
        CommandSource::CmdVelIn,
        |_| Some(clear_scan()),
        |_| Some(0.2),
        |now| !(1.0..2.5).contains(&now),
    );
    assert!(moving_at(&log, 0.95));
    let (at, reason) = zero_from(&log, 0.9 + p.navigator_timeout, 2.5);
    assert_eq!(reason, GateReason::NavigatorSilent);
    assert!(
        at <= 0.9 + p.navigator_timeout + p.control_period + 1e-9,
        "zero at {at}"
    );
    assert!(moving_at(&log, 2.6));

    // Dead: zero at once, even with fresh intent; teleop still works (gated).
    let mut gate = CollisionGate::new(params()).expect("valid");
    gate.handle(t(0.0), GateInput::Scan(clear_scan()));
    let out = gate.handle(t(0.05), command(CommandSource::Navigator, 0.2));
    assert_eq!(out.cmd_vel, Some(Velocity::new(0.2, 0.0)));
    let out = gate.handle(t(0.06), GateInput::NavigatorDead);
    assert_eq!(out.cmd_vel, Some(Velocity::ZERO));
    assert_eq!(out.state.expect("state").reason, GateReason::NavigatorDead);
    let out = gate.handle(t(0.08), command(CommandSource::Navigator, 0.2));
    // The intent itself proves the navigator alive again (a restarted navigator).
    assert_eq!(out.cmd_vel, Some(Velocity::new(0.2, 0.0)));
    gate.handle(t(0.09), GateInput::NavigatorDead);
    let out = gate.handle(t(0.095), GateInput::Tick);
    assert_eq!(out.cmd_vel, Some(Velocity::ZERO));
    assert_eq!(out.state.expect("state").reason, GateReason::NavigatorDead);
    let out = gate.handle(t(0.1), command(CommandSource::Teleop, 0.1));
    assert_eq!(out.cmd_vel, Some(Velocity::new(0.1, 0.0)));
}

#[test]
fn gate_fault_required_navigator_never_seen() {
    let mut gate = CollisionGate::new(GateParams {
        require_navigator: true,
        ..params()
    })
    .expect("valid");
    gate.handle(t(0.0), GateInput::Scan(clear_scan()));
    let out = gate.handle(t(0.05), command(CommandSource::CmdVelIn, 0.2));
    assert_eq!(out.cmd_vel, Some(Velocity::ZERO));
    assert_eq!(
        out.state.expect("state").reason,
        GateReason::NavigatorMissing
    );
    gate.handle(t(0.06), GateInput::NavigatorHeartbeat);
    let out = gate.handle(t(0.1), command(CommandSource::CmdVelIn, 0.2));
    assert_eq!(out.cmd_vel, Some(Velocity::new(0.2, 0.0)));
}

#[test]
fn gate_fault_nan_inf_absurd_commands() {
    for bad in [
        Velocity::new(f64::NAN, 0.0),
        Velocity::new(0.1, f64::INFINITY),
        Velocity::new(f64::NEG_INFINITY, 0.0),
        Velocity::new(1e9, 0.0),
        Velocity::new(0.1, -1e6),
    ] {
        let mut gate = CollisionGate::new(params()).expect("valid");
        gate.handle(t(0.0), GateInput::Scan(clear_scan()));
        assert_eq!(
            gate.handle(t(0.05), command(CommandSource::CmdVelIn, 0.2))
                .cmd_vel,
            Some(Velocity::new(0.2, 0.0))
        );
        let out = gate.handle(
            t(0.1),
            GateInput::Command {
                source: CommandSource::CmdVelIn,
                velocity: bad,
            },
        );
        assert_eq!(out.cmd_vel, Some(Velocity::ZERO), "{bad:?}");
        let st = out.state.expect("state");
        assert_eq!(st.reason, GateReason::CommandInvalid);
        assert!(!st.detail.is_empty());
        assert_eq!(
            gate.handle(t(0.15), GateInput::Tick).cmd_vel,
            Some(Velocity::ZERO)
        );
        // Recovery with the next valid command.
        assert_eq!(
            gate.handle(t(0.2), command(CommandSource::CmdVelIn, 0.2))
                .cmd_vel,
            Some(Velocity::new(0.2, 0.0))
        );
    }
}

#[test]
fn gate_fault_scan_geometry_or_frame_change_then_recovery() {
    let mut gate = CollisionGate::new(params()).expect("valid");
    gate.handle(t(0.0), GateInput::Scan(clear_scan()));
    assert_eq!(
        gate.handle(t(0.05), command(CommandSource::CmdVelIn, 0.2))
            .cmd_vel,
        Some(Velocity::new(0.2, 0.0))
    );
    let mut changed = clear_scan();
    changed.ranges.pop();
    changed.angle_max -= changed.angle_increment;
    let out = gate.handle(t(0.1), GateInput::Scan(changed));
    assert_eq!(out.cmd_vel, Some(Velocity::ZERO));
    assert_eq!(
        out.state.expect("state").reason,
        GateReason::ScanGeometryChanged
    );
    let mut other_frame = clear_scan();
    other_frame.frame_id = "camera_depth_frame".into();
    let out = gate.handle(t(0.2), GateInput::Scan(other_frame));
    assert_eq!(out.cmd_vel, Some(Velocity::ZERO));
    assert_eq!(
        out.state.expect("state").reason,
        GateReason::ScanFrameUnknown
    );
    let out = gate.handle(t(0.3), GateInput::Scan(clear_scan()));
    assert_eq!(out.cmd_vel, Some(Velocity::new(0.2, 0.0)));
}

#[test]
fn gate_bad_scans_give_named_fault_and_zero() {
    type Mutation = Box<dyn Fn(&mut Scan)>;
    let cases: Vec<(&str, Mutation)> = vec![
        ("zero beams", Box::new(|s: &mut Scan| s.ranges.clear())),
        (
            "mismatched lengths",
            Box::new(|s: &mut Scan| s.intensities_len = 3),
        ),
        (
            "ranges vs angles",
            Box::new(|s: &mut Scan| s.ranges.truncate(100)),
        ),
        (
            "negative increment",
            Box::new(|s: &mut Scan| s.angle_increment = -s.angle_increment),
        ),
        ("nan angle", Box::new(|s: &mut Scan| s.angle_min = f32::NAN)),
        (
            "inf angle",
            Box::new(|s: &mut Scan| s.angle_max = f32::INFINITY),
        ),
        (
            "nan range limits",
            Box::new(|s: &mut Scan| s.range_max = f32::NAN),
        ),
    ];
    for (what, break_it) in cases {
        let mut gate = CollisionGate::new(params()).expect("valid");
        gate.handle(t(0.0), GateInput::Scan(clear_scan()));
        gate.handle(t(0.05), command(CommandSource::CmdVelIn, 0.2));
        let mut bad = clear_scan();
        break_it(&mut bad);
        let out = gate.handle(t(0.1), GateInput::Scan(bad));
        assert_eq!(out.cmd_vel, Some(Velocity::ZERO), "{what}");
        let st = out.state.expect("state");
        assert_eq!(st.reason, GateReason::ScanInvalid, "{what}");
        assert!(st.detail.contains("scan"), "{what}: {}", st.detail);
    }
    // NaN ranges are "no return", not a fault.
    let mut gate = CollisionGate::new(params()).expect("valid");
    let mut s = clear_scan();
    s.ranges.iter_mut().for_each(|r| *r = f32::NAN);
    gate.handle(t(0.0), GateInput::Scan(s));
    let out = gate.handle(t(0.05), command(CommandSource::CmdVelIn, 0.2));
    assert_eq!(out.cmd_vel, Some(Velocity::new(0.2, 0.0)));
}

#[test]
fn gate_impossible_params_are_errors() {
    let bad = [
        GateParams {
            footprint: vec![0.0, 0.0, 1.0, 0.0, 2.0, 0.0],
            ..GateParams::default()
        },
        GateParams {
            footprint: vec![0.3, 0.3],
            ..GateParams::default()
        },
        GateParams {
            footprint_padding: -0.1,
            ..GateParams::default()
        },
        GateParams {
            grid_resolution: 0.0,
            ..GateParams::default()
        },
        GateParams {
            source_timeout: -1.0,
            ..GateParams::default()
        },
    ];
    for p in bad {
        let e = CollisionGate::new(p).expect_err("must fail");
        assert!(e.to_string().starts_with("collision_gate."), "{e}");
    }
    let p = GateParams {
        footprint: vec![0.3, 0.3, 0.3, -0.3, 0.3, 0.0],
        ..GateParams::default()
    };
    let e = CollisionGate::new(p).expect_err("collinear footprint");
    assert_eq!(e.key, "footprint");
}

#[test]
fn gate_shutdown_publishes_zero() {
    let mut gate = CollisionGate::new(params()).expect("valid");
    gate.handle(t(0.0), GateInput::Scan(clear_scan()));
    gate.handle(t(0.05), command(CommandSource::CmdVelIn, 0.2));
    let out = gate.handle(t(0.06), GateInput::Shutdown);
    assert_eq!(out.cmd_vel, Some(Velocity::ZERO));
    assert_eq!(out.state.expect("state").reason, GateReason::Shutdown);
    let out = gate.handle(t(0.07), command(CommandSource::Teleop, 0.2));
    assert_eq!(out.cmd_vel, Some(Velocity::ZERO));
}

/// The laser pose from `/tf_static` (`GateInput::LaserTransform`): a non-finite transform is
/// ignored (the parameters' pose stays), `use_tf_static: false` ignores every transform, and a
/// good one moves where the same scan puts an obstacle. Scene: a disc whose surface is 0.048 m in
/// front of the padded footprint with the Leo's laser at x = 0.285 (inside the 0.12 m braking
/// distance at 0.2 m/s: stop); with the laser 0.2 m further forward the gap is 0.248 m (moves).
#[test]
fn gate_laser_transform_bad_ignored_good_applied() {
    use ste_gate::Pose2;
    let scan = scan_of_discs(
        &[Disc {
            x: 0.5,
            y: 0.0,
            r: 0.05,
        }],
        (0.285, -0.002),
        720,
        -1.85,
        1.85,
    );
    // Output after 1 s of 10 Hz scans and 0.2 m/s commands, with `tf` fed first.
    let run = |use_tf_static: bool, tf: Option<Pose2>| {
        let mut gate = CollisionGate::new(GateParams {
            use_tf_static,
            ..params()
        })
        .expect("params");
        if let Some(p) = tf {
            assert!(
                gate.handle(t(0.0), GateInput::LaserTransform(p))
                    .cmd_vel
                    .is_none()
            );
        }
        let mut last = None;
        for k in 0..10 {
            let now = t(0.01 + k as f64 * 0.1);
            gate.handle(now, GateInput::Scan(scan.clone()));
            last = gate
                .handle(now, command(CommandSource::CmdVelIn, 0.2))
                .cmd_vel;
        }
        last.expect("an output")
    };
    let forward = Pose2::new(0.485, -0.002, 0.0);
    assert_eq!(
        run(true, None),
        Velocity::ZERO,
        "the scene must stop with the params' pose"
    );
    for bad in [
        Pose2::new(f64::NAN, 0.0, 0.0),
        Pose2::new(0.485, f64::INFINITY, 0.0),
        Pose2::new(0.485, 0.0, f64::NAN),
    ] {
        assert_eq!(run(true, Some(bad)), Velocity::ZERO, "{bad:?} was applied");
    }
    assert_eq!(
        run(false, Some(forward)),
        Velocity::ZERO,
        "use_tf_static: false applied /tf_static"
    );
    assert!(
        run(true, Some(forward)).linear > 0.0,
        "a good /tf_static pose was not applied"
    );
}
