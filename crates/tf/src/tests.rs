//! Unit tests; the reference composes 4×4 matrices by hand (no nalgebra) and interpolates
//! rotations by the matrix exponential of the relative rotation (Rodrigues), not by slerp.

use super::*;
use proptest::prelude::*;
use ste_msgs::geometry_msgs::{Quaternion as QMsg, Vector3 as VMsg};
use ste_msgs::std_msgs::Header;

type M4 = [[f64; 4]; 4];

fn tf_msg(parent: &str, child: &str, ns: i64, t: [f64; 3], q: [f64; 4]) -> TransformStamped {
    TransformStamped {
        header: Header {
            stamp: RosTime {
                sec: (ns.div_euclid(1_000_000_000)) as i32,
                nanosec: ns.rem_euclid(1_000_000_000) as u32,
            },
            frame_id: parent.into(),
        },
        child_frame_id: child.into(),
        transform: Transform {
            translation: VMsg {
                x: t[0],
                y: t[1],
                z: t[2],
            },
            rotation: QMsg {
                x: q[0],
                y: q[1],
                z: q[2],
                w: q[3],
            },
        },
    }
}

/// Rotation matrix of (x, y, z, w), normalised, by the textbook formula.
fn quat_mat(q: [f64; 4]) -> [[f64; 3]; 3] {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let (x, y, z, w) = (q[0] / n, q[1] / n, q[2] / n, q[3] / n);
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - z * w),
            2.0 * (x * z + y * w),
        ],
        [
            2.0 * (x * y + z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - x * w),
        ],
        [
            2.0 * (x * z - y * w),
            2.0 * (y * z + x * w),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

fn m4(r: [[f64; 3]; 3], t: [f64; 3]) -> M4 {
    let mut m = [[0.0; 4]; 4];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = r[i][j];
        }
        m[i][3] = t[i];
    }
    m[3][3] = 1.0;
    m
}

fn mul(a: &M4, b: &M4) -> M4 {
    let mut m = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            m[i][j] = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

/// Rigid inverse: [Rᵀ, −Rᵀt].
fn inv(a: &M4) -> M4 {
    let mut m = [[0.0; 4]; 4];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = a[j][i];
        }
        m[i][3] = -(0..3).map(|k| a[k][i] * a[k][3]).sum::<f64>();
    }
    m[3][3] = 1.0;
    m
}

fn r3mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

fn transpose(a: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = a[j][i];
        }
    }
    m
}

/// Ra · exp(t · log(Raᵀ Rb)) by axis-angle (valid for angles < π).
fn rot_interp(ra: &[[f64; 3]; 3], rb: &[[f64; 3]; 3], t: f64) -> [[f64; 3]; 3] {
    let d = r3mul(&transpose(ra), rb);
    let tr = d[0][0] + d[1][1] + d[2][2];
    let ang = ((tr - 1.0) / 2.0).clamp(-1.0, 1.0).acos();
    if ang < 1e-12 {
        return *ra;
    }
    let s = 2.0 * ang.sin();
    let axis = [
        (d[2][1] - d[1][2]) / s,
        (d[0][2] - d[2][0]) / s,
        (d[1][0] - d[0][1]) / s,
    ];
    let a = ang * t;
    let (c, sn) = (a.cos(), a.sin());
    let (x, y, z) = (axis[0], axis[1], axis[2]);
    let e = [
        [
            c + x * x * (1.0 - c),
            x * y * (1.0 - c) - z * sn,
            x * z * (1.0 - c) + y * sn,
        ],
        [
            y * x * (1.0 - c) + z * sn,
            c + y * y * (1.0 - c),
            y * z * (1.0 - c) - x * sn,
        ],
        [
            z * x * (1.0 - c) - y * sn,
            z * y * (1.0 - c) + x * sn,
            c + z * z * (1.0 - c),
        ],
    ];
    r3mul(ra, &e)
}

fn assert_close(iso: &Isometry3<f64>, m: &M4, tol: f64) {
    let h = iso.to_homogeneous();
    for i in 0..4 {
        for j in 0..4 {
            assert!(
                (h[(i, j)] - m[i][j]).abs() < tol,
                "({i},{j}): {} vs {}\n{h}\n{m:?}",
                h[(i, j)],
                m[i][j]
            );
        }
    }
}

const S: i64 = 1_000_000_000;

fn robot() -> TfBuffer {
    let mut b = TfBuffer::default();
    // odom -> base_footprint (dynamic), base_footprint -> base_link -> camera_link -> optical.
    b.insert(
        &tf_msg(
            "odom",
            "base_footprint",
            10 * S,
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ),
        false,
    )
    .unwrap();
    let h = std::f64::consts::FRAC_1_SQRT_2;
    b.insert(
        &tf_msg(
            "odom",
            "base_footprint",
            12 * S,
            [2.0, 0.0, 0.0],
            [0.0, 0.0, h, h],
        ),
        false,
    )
    .unwrap();
    b.insert(
        &tf_msg(
            "base_footprint",
            "base_link",
            0,
            [0.0, 0.0, 0.05],
            [0.0, 0.0, 0.0, 1.0],
        ),
        true,
    )
    .unwrap();
    b.insert(
        &tf_msg(
            "/base_link",
            "camera_link",
            0,
            [0.1, 0.0, 0.2],
            [0.0, 0.0, 0.0, 1.0],
        ),
        true,
    )
    .unwrap();
    b.insert(
        &tf_msg(
            "camera_link",
            "camera_color_optical_frame",
            0,
            [0.0, 0.015, 0.0],
            [-0.5, 0.5, -0.5, 0.5],
        ),
        true,
    )
    .unwrap();
    b
}

#[test]
fn static_chain_matches_hand_composed_matrices() {
    let b = robot();
    let got = b
        .lookup("base_footprint", "camera_color_optical_frame", Stamp(0))
        .unwrap();
    let m = mul(
        &mul(
            &m4(quat_mat([0.0, 0.0, 0.0, 1.0]), [0.0, 0.0, 0.05]),
            &m4(quat_mat([0.0, 0.0, 0.0, 1.0]), [0.1, 0.0, 0.2]),
        ),
        &m4(quat_mat([-0.5, 0.5, -0.5, 0.5]), [0.0, 0.015, 0.0]),
    );
    assert_close(&got, &m, 1e-12);
    // The optical frame's z (forward) is base_footprint's x.
    let p = got * nalgebra::Point3::new(0.0, 0.0, 1.0);
    assert!(
        (p.x - 1.1).abs() < 1e-12 && (p.y - 0.015).abs() < 1e-12 && (p.z - 0.25).abs() < 1e-12,
        "{p}"
    );
    // Inverse direction.
    let back = b
        .lookup("camera_color_optical_frame", "base_footprint", Stamp(0))
        .unwrap();
    assert_close(&back, &inv(&m), 1e-12);
}

#[test]
fn interpolates_between_samples() {
    let b = robot();
    let got = b.lookup("odom", "base_footprint", Stamp(11 * S)).unwrap();
    // Halfway: x = 1, yaw = 45°.
    assert!((got.translation.vector.x - 1.0).abs() < 1e-12);
    assert!((yaw(&got) - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
    let got = b
        .lookup("odom", "camera_color_optical_frame", Stamp(11 * S + S / 2))
        .unwrap();
    let f = 0.75;
    let r = rot_interp(
        &quat_mat([0.0, 0.0, 0.0, 1.0]),
        &quat_mat([
            0.0,
            0.0,
            std::f64::consts::FRAC_1_SQRT_2,
            std::f64::consts::FRAC_1_SQRT_2,
        ]),
        f,
    );
    let m = mul(
        &m4(r, [2.0 * f, 0.0, 0.0]),
        &mul(
            &m4(quat_mat([0.0, 0.0, 0.0, 1.0]), [0.1, 0.0, 0.25]),
            &m4(quat_mat([-0.5, 0.5, -0.5, 0.5]), [0.0, 0.015, 0.0]),
        ),
    );
    assert_close(&got, &m, 1e-12);
    // At a sample exactly.
    let at = b.lookup("odom", "base_footprint", Stamp(12 * S)).unwrap();
    assert!((at.translation.vector.x - 2.0).abs() < 1e-15);
}

#[test]
fn extrapolation_says_by_how_much() {
    let b = robot();
    match b.lookup("odom", "camera_link", Stamp(12 * S + 250_000_000)) {
        Err(TfError::Extrapolation {
            parent,
            child,
            by_secs,
            side,
            ..
        }) => {
            assert_eq!(
                (parent.as_str(), child.as_str()),
                ("odom", "base_footprint")
            );
            assert!((by_secs - 0.25).abs() < 1e-9);
            assert_eq!(side, Side::Future);
        }
        other => panic!("{other:?}"),
    }
    let e = b.lookup("odom", "camera_link", Stamp(9 * S)).unwrap_err();
    assert!(
        matches!(
            e,
            TfError::Extrapolation {
                side: Side::Past,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(
        e.to_string().contains("1.000000000 s before the oldest"),
        "{e}"
    );
}

#[test]
fn missing_frame_is_named_with_known_frames() {
    let b = robot();
    let e = b.lookup("base_footprint", "laser", Stamp(0)).unwrap_err();
    match &e {
        TfError::FrameMissing { frame, known } => {
            assert_eq!(frame, "laser");
            assert_eq!(
                known,
                &[
                    "base_footprint",
                    "base_link",
                    "camera_color_optical_frame",
                    "camera_link",
                    "odom"
                ]
            );
        }
        other => panic!("{other:?}"),
    }
    assert!(e.to_string().contains("`laser`") && e.to_string().contains("camera_link"));
}

#[test]
fn disconnected_trees_are_an_error() {
    let mut b = robot();
    b.insert(
        &tf_msg("map2", "other", 0, [0.0; 3], [0.0, 0.0, 0.0, 1.0]),
        true,
    )
    .unwrap();
    let e = b.lookup("other", "base_link", Stamp(11 * S)).unwrap_err();
    assert!(
        matches!(e, TfError::Disconnected { ref target_root, ref source_root, .. } if target_root == "map2" && source_root == "odom"),
        "{e:?}"
    );
}

#[test]
fn cycle_is_detected() {
    let mut b = TfBuffer::default();
    let q = [0.0, 0.0, 0.0, 1.0];
    b.insert(&tf_msg("a", "b", 0, [1.0, 0.0, 0.0], q), true)
        .unwrap();
    b.insert(&tf_msg("b", "c", 0, [1.0, 0.0, 0.0], q), true)
        .unwrap();
    b.insert(&tf_msg("c", "a", 0, [1.0, 0.0, 0.0], q), true)
        .unwrap();
    let e = b.lookup("a", "c", Stamp(0)).unwrap_err();
    match e {
        TfError::Cycle { chain } => assert_eq!(chain.first(), chain.last()),
        other => panic!("{other:?}"),
    }
}

#[test]
fn bad_transforms_are_rejected_with_field() {
    let mut b = TfBuffer::default();
    let e = b
        .insert(
            &tf_msg("a", "b", 0, [f64::NAN, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]),
            false,
        )
        .unwrap_err();
    assert!(
        matches!(&e, TfError::NonFinite { field, .. } if field.starts_with("transform.translation.x")),
        "{e:?}"
    );
    let e = b
        .insert(&tf_msg("a", "b", 0, [0.0; 3], [0.0, 0.0, 0.0, 0.0]), false)
        .unwrap_err();
    assert!(
        matches!(&e, TfError::NonFinite { field, .. } if field.contains("norm")),
        "{e:?}"
    );
    let e = b
        .insert(
            &tf_msg("a", "b", 0, [0.0; 3], [0.0, f64::INFINITY, 0.0, 1.0]),
            true,
        )
        .unwrap_err();
    assert!(
        matches!(&e, TfError::NonFinite { field, .. } if field.starts_with("transform.rotation.y")),
        "{e:?}"
    );
    let e = b
        .insert(&tf_msg("", "b", 0, [0.0; 3], [0.0, 0.0, 0.0, 1.0]), true)
        .unwrap_err();
    assert!(matches!(
        e,
        TfError::InvalidFrameId {
            why: "empty header.frame_id",
            ..
        }
    ));
    let e = b
        .insert(&tf_msg("a", "/a", 0, [0.0; 3], [0.0, 0.0, 0.0, 1.0]), true)
        .unwrap_err();
    assert!(matches!(e, TfError::InvalidFrameId { .. }));
    assert!(b.frames().is_empty(), "nothing bad was kept");
    // A TFMessage keeps the good ones and reports the bad.
    let m = TFMessage {
        transforms: vec![
            tf_msg("a", "b", 0, [1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]),
            tf_msg("a", "c", 0, [f64::NAN, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]),
        ],
    };
    let errs = b.insert_message(&m, true);
    assert_eq!(errs.len(), 1);
    assert_eq!(b.frames(), ["a", "b"]);
}

#[test]
fn history_is_time_bounded_and_old_data_refused() {
    let mut b = TfBuffer::new(2.0);
    let q = [0.0, 0.0, 0.0, 1.0];
    for i in 0..=10 {
        b.insert(
            &tf_msg("odom", "base", i * S, [i as f64, 0.0, 0.0], q),
            false,
        )
        .unwrap();
    }
    // Kept: 8, 9, 10 s.
    assert!(b.lookup("odom", "base", Stamp(8 * S)).is_ok());
    let e = b.lookup("odom", "base", Stamp(7 * S)).unwrap_err();
    assert!(
        matches!(e, TfError::Extrapolation { side: Side::Past, by_secs, .. } if (by_secs - 1.0).abs() < 1e-9),
        "{e:?}"
    );
    let e = b
        .insert(&tf_msg("odom", "base", 5 * S, [0.0; 3], q), false)
        .unwrap_err();
    assert!(
        matches!(e, TfError::OldData { by_secs, .. } if (by_secs - 3.0).abs() < 1e-9),
        "{e:?}"
    );
    // Out of order but within the window is fine and sorted in.
    b.insert(
        &tf_msg("odom", "base", 9 * S + S / 2, [100.0, 0.0, 0.0], q),
        false,
    )
    .unwrap();
    let p = b.lookup("odom", "base", Stamp(9 * S + S / 4)).unwrap();
    assert!((p.translation.vector.x - 54.5).abs() < 1e-9, "{p}");
    assert_eq!(
        b.latest_common_time("odom", "base").unwrap(),
        Some(Stamp(10 * S))
    );
    assert!(
        (b.lookup_latest("odom", "base")
            .unwrap()
            .translation
            .vector
            .x
            - 10.0)
            .abs()
            < 1e-12
    );
}

#[test]
fn same_frame_and_static_over_dynamic() {
    let mut b = robot();
    assert_eq!(
        b.lookup("odom", "odom", Stamp(0)).unwrap(),
        Isometry3::identity()
    );
    assert!(matches!(
        b.lookup("x", "x", Stamp(0)),
        Err(TfError::FrameMissing { .. })
    ));
    // A static message replaces a dynamic edge.
    b.insert(
        &tf_msg(
            "odom",
            "base_footprint",
            0,
            [5.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ),
        true,
    )
    .unwrap();
    let p = b.lookup("odom", "base_footprint", Stamp(123 * S)).unwrap();
    assert_eq!(p.translation.vector.x, 5.0);
    assert_eq!(b.latest_common_time("odom", "camera_link").unwrap(), None);
}

#[test]
fn slerp_handles_opposite_signs_and_half_turns() {
    let a = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.0);
    let b = UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::PI);
    let m = slerp(&a, &b, 0.5);
    assert!((m.angle() - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    // -q is the same rotation: interpolation stays on the short arc.
    let c = UnitQuaternion::new_unchecked(
        -UnitQuaternion::from_euler_angles(0.0, 0.0, 0.2).into_inner(),
    );
    let m = slerp(&a, &c, 0.5);
    assert!((m.angle() - 0.1).abs() < 1e-12, "{}", m.angle());
}

fn arb_q() -> impl Strategy<Value = [f64; 4]> {
    prop::array::uniform4(-1.0f64..1.0).prop_filter("non-degenerate", |q| {
        q.iter().map(|v| v * v).sum::<f64>() > 0.05
    })
}

proptest! {
    /// A random tree of 6 frames: every lookup equals the hand-composed matrix product
    /// through the root, at a random interpolated time.
    #[test]
    fn random_trees_match_brute_force(
        parents in prop::collection::vec(0usize..6, 6),
        qs in prop::collection::vec((arb_q(), arb_q()), 6),
        ts in prop::collection::vec((prop::array::uniform3(-3.0f64..3.0), prop::array::uniform3(-3.0f64..3.0)), 6),
        dynamic in prop::collection::vec(any::<bool>(), 6),
        f in 0.0f64..1.0,
        pair in (0usize..7, 0usize..7),
    ) {
        // frame 0 is the root "f0"; frame i (1..=6) has parent p < i.
        let mut b = TfBuffer::default();
        let name = |i: usize| format!("f{i}");
        let mut world: Vec<M4> = vec![m4(quat_mat([0.0, 0.0, 0.0, 1.0]), [0.0; 3])];
        for i in 1..=6 {
            let p = parents[i - 1] % i;
            let (qa, qb) = qs[i - 1];
            let (ta, tb) = ts[i - 1];
            let local = if dynamic[i - 1] {
                b.insert(&tf_msg(&name(p), &name(i), 100 * S, ta, qa), false).unwrap();
                b.insert(&tf_msg(&name(p), &name(i), 101 * S, tb, qb), false).unwrap();
                let r = rot_interp(&quat_mat(qa), &quat_mat(qb), f);
                let t = [0, 1, 2].map(|k| ta[k] * (1.0 - f) + tb[k] * f);
                // Reference is only valid on the short arc; skip near half turns.
                let dot: f64 = {
                    let na = qa.iter().map(|v| v * v).sum::<f64>().sqrt();
                    let nb = qb.iter().map(|v| v * v).sum::<f64>().sqrt();
                    (0..4).map(|k| qa[k] * qb[k]).sum::<f64>() / (na * nb)
                };
                prop_assume!(dot.abs() > 0.05);
                m4(r, t)
            } else {
                b.insert(&tf_msg(&name(p), &name(i), 0, ta, qa), true).unwrap();
                m4(quat_mat(qa), ta)
            };
            let w = mul(&world[p], &local);
            world.push(w);
        }
        let (target, source) = pair;
        let t = Stamp(100 * S + (f * 1e9) as i64);
        let got = b.lookup(&name(target), &name(source), t).unwrap();
        let want = mul(&inv(&world[target]), &world[source]);
        assert_close(&got, &want, 1e-6);
    }
}
