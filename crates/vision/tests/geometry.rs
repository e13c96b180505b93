//! Back-projection, panoramas and waypoint candidates on synthetic scenes with a known answer.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};
use proptest::prelude::*;
use ste_msgs::sensor_msgs::CameraInfo;
use ste_msgs::std_msgs::Header;
use ste_tf::{Stamp, TfBuffer};
use ste_vision::*;

fn pinhole(frame: &str, w: u32, h: u32, f: f64, cx: f64, cy: f64) -> CameraInfo {
    let mut c = CameraInfo {
        header: Header {
            frame_id: frame.into(),
            ..Default::default()
        },
        width: w,
        height: h,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        ..Default::default()
    };
    c.k = [f, 0.0, cx, 0.0, f, cy, 0.0, 0.0, 1.0];
    c.p = [f, 0.0, cx, 0.0, 0.0, f, cy, 0.0, 0.0, 0.0, 1.0, 0.0];
    c
}

/// Optical frame axes in a body frame: z forward (x), x right (−y), y down (−z).
fn optical(t: [f64; 3], yaw: f64) -> Isometry3<f64> {
    let opt = UnitQuaternion::from_matrix(&nalgebra::Matrix3::new(
        0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0,
    ));
    Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_euler_angles(0.0, 0.0, yaw) * opt,
    )
}

/// Renders the depth (optical z) of the plane x = `wall` (base frame) seen by a pinhole, by
/// intersecting each pixel's ray with the plane: written out by hand, not with the crate.
fn render_wall(ci: &CameraInfo, pose: &Isometry3<f64>, wall: f64) -> DepthImage {
    let m = pose.to_homogeneous();
    let mut mm = Vec::new();
    for v in 0..ci.height {
        for u in 0..ci.width {
            let r = [
                (f64::from(u) - ci.k[2]) / ci.k[0],
                (f64::from(v) - ci.k[5]) / ci.k[4],
                1.0,
            ];
            // base x of the point at optical depth z: m[0][3] + z * (m[0][0..3] · r)
            let dx = m[(0, 0)] * r[0] + m[(0, 1)] * r[1] + m[(0, 2)] * r[2];
            let z = (wall - m[(0, 3)]) / dx;
            mm.push(if z > 0.0 && z < 60.0 {
                (z * 1000.0).round() as u16
            } else {
                0
            });
        }
    }
    DepthImage::from_millimetres(ci.width, ci.height, &mm)
}

#[test]
fn aligned_and_unaligned_depth_land_on_the_same_wall_in_base_footprint() {
    let mut tf = TfBuffer::default();
    tf.insert_isometry(
        "base_footprint",
        "camera_link",
        Stamp(0),
        Isometry3::translation(0.12, 0.0, 0.25),
        true,
    )
    .unwrap();
    let depth_opt = optical([0.0, 0.0, 0.0], 0.0);
    let color_opt = optical([0.0, 0.015, 0.0], 0.0);
    tf.insert_isometry(
        "camera_link",
        "camera_depth_optical_frame",
        Stamp(0),
        depth_opt,
        true,
    )
    .unwrap();
    tf.insert_isometry(
        "camera_link",
        "camera_color_optical_frame",
        Stamp(0),
        color_opt,
        true,
    )
    .unwrap();
    let mount = Isometry3::translation(0.12, 0.0, 0.25);
    // Unaligned depth: its own intrinsics (848×480-like), its own frame.
    let di = pinhole("camera_depth_optical_frame", 96, 60, 60.0, 47.5, 29.5);
    // Aligned depth: registered to the colour camera, colour intrinsics and frame.
    let ci = pinhole("camera_color_optical_frame", 64, 48, 55.0, 31.0, 24.5);
    for (info, pose) in [(&di, mount * depth_opt), (&ci, mount * color_opt)] {
        let depth = render_wall(info, &pose, 2.0);
        let model = CameraModel::from_camera_info(info, Rectification::Rectified).unwrap();
        let rays = RayTable::new(&model);
        let pts = depth_to_frame(&depth, &rays, &tf, "base_footprint", Stamp(0), 1, 10.0).unwrap();
        assert_eq!(pts.len(), (info.width * info.height) as usize);
        for p in &pts {
            // mm quantisation of z: ≤ 0.5 mm along the ray
            assert!(
                (p.p.x - 2.0).abs() < 1e-3,
                "{}: {:?}",
                info.header.frame_id,
                p
            );
        }
        // The centre pixel looks straight ahead at the camera's height.
        let c = pts
            .iter()
            .find(|p| p.u == info.width / 2 && p.v == info.height / 2)
            .unwrap();
        assert!((c.p.z - 0.25).abs() < 0.05, "{c:?}");
    }
}

fn arb_model() -> impl Strategy<Value = CameraInfo> {
    (0usize..3, prop::collection::vec(-0.05f64..0.05, 8)).prop_map(|(m, d)| {
        let mut c = pinhole("cam", 640, 480, 600.0, 320.0, 240.0);
        let (name, n) = [
            ("plumb_bob", 5),
            ("rational_polynomial", 8),
            ("equidistant", 4),
        ][m];
        c.distortion_model = name.into();
        c.d = d[..n].to_vec();
        c
    })
}

proptest! {
    /// undistort ∘ distort = identity over the image (random mild lenses of every model).
    #[test]
    fn undistort_inverts_distort(ci in arb_model(), x in -0.5f64..0.5, y in -0.4f64..0.4) {
        let m = CameraModel::from_camera_info(&ci, Rectification::Raw).unwrap();
        let (xd, yd) = m.distort(x, y).unwrap();
        let (xu, yu) = m.undistort(xd, yd).unwrap();
        prop_assert!((xu - x).abs() < 1e-9 && (yu - y).abs() < 1e-9, "{} {} -> {} {}", x, y, xu, yu);
    }
}

#[test]
fn capture_plans() {
    let plan = CaptureMode::rotate_in_place().plan();
    assert_eq!(plan.headings.len(), 12);
    for (i, h) in plan.headings.iter().enumerate() {
        assert!((wrap_angle(h - i as f64 * PI / 6.0)).abs() < 1e-12);
    }
    assert!((plan.total_turn - 11.0 * PI / 6.0).abs() < 1e-12);
    assert!((plan.min_turn_time(0.5) - 11.0 * PI / 3.0).abs() < 1e-9);
    let f = CaptureMode::forward_only().plan();
    assert_eq!(f.headings, vec![0.0]);
    assert!((f.fov.to_degrees() - 87.0).abs() < 1e-9);
    assert!(CaptureMode::from_params("rotate_in_place", 0, 30.0, 87.0).is_err());
    assert!(CaptureMode::from_params("rotate_in_place", 13, 30.0, 87.0).is_err());
    assert!(CaptureMode::from_params("spin", 12, 30.0, 87.0).is_err());
    assert!(CaptureMode::from_params("forward_only", 1, 0.0, 0.0).is_err());
    assert_eq!(
        CaptureMode::from_params("rotate_in_place", 12, 30.0, 87.0).unwrap(),
        CaptureMode::rotate_in_place()
    );
}

#[test]
fn panorama_headings_come_from_odometry() {
    // Start at odometry yaw 3.0 rad; views every 30° (the robot overshoots a little).
    let mut p = Panorama::new(CaptureMode::rotate_in_place(), 3.0, 0.0);
    for i in 0..12 {
        let yaw = wrap_angle(3.0 + i as f64 * PI / 6.0 + 0.01);
        let k = p.add_view(vec![i as f32], yaw, Stamp(i));
        assert_eq!(k, i as usize);
        assert!((wrap_angle(p.views[k].heading - (i as f64 * PI / 6.0 + 0.01))).abs() < 1e-12);
    }
    assert_eq!(p.view_seeing(FRAC_PI_2), Some(3));
    assert_eq!(p.view_seeing(-FRAC_PI_2), Some(9));
    let mut f = Panorama::new(CaptureMode::forward_only(), 0.0, 0.0);
    f.add_view(vec![], 0.0, Stamp(0));
    assert_eq!(f.view_seeing(0.7), Some(0));
    assert_eq!(f.view_seeing(0.8), None); // 87° / 2 = 0.759 rad
}

/// A wall ring of radius `r` (points every 1 cm) with gaps of width `gap` at the given headings.
fn ring(r: f64, gaps: &[f64], gap: f64) -> Vec<[f64; 2]> {
    let n = (TAU * r / 0.01) as usize;
    (0..n)
        .map(|i| i as f64 * TAU / n as f64)
        .filter(|a| {
            gaps.iter()
                .all(|g| (r * wrap_angle(a - g)).abs() > gap / 2.0)
        })
        .map(|a| [r * a.cos(), r * a.sin()])
        .collect()
}

#[test]
fn ring_with_three_gaps_gives_three_candidates() {
    let params = WaypointParams::default();
    let gaps = [0.0, FRAC_PI_2, -120f64.to_radians()];
    let obstacles = ring(2.0, &gaps, 1.2);
    let free = free_distances(&obstacles, &params);
    // Known answer on the wall: 2 − radius (±1 mm between points).
    assert!((free[60] - 1.8).abs() < 2e-3, "{}", free[60]);
    let mut pano = Panorama::new(CaptureMode::rotate_in_place(), 0.0, 0.0);
    for i in 0..12 {
        pano.add_view(vec![], i as f64 * PI / 6.0, Stamp(i));
    }
    let c = waypoint_candidates(&free, Some(&pano), &params);
    assert_eq!(c.len(), 3, "{c:?}");
    let mut got: Vec<(i64, usize, Option<usize>)> = c
        .iter()
        .map(|c| ((c.heading.to_degrees()).round() as i64, c.bin, c.view))
        .collect();
    got.sort();
    assert_eq!(
        got,
        vec![(-120, 80, Some(8)), (0, 0, Some(0)), (90, 30, Some(3))]
    );
    assert!(c.iter().all(|c| c.distance == 3.0));
    // C = 2 keeps two; a forward-only panorama keeps only the one it saw.
    let p2 = WaypointParams {
        max_candidates: 2,
        ..params.clone()
    };
    assert_eq!(waypoint_candidates(&free, Some(&pano), &p2).len(), 2);
    let mut fwd = Panorama::new(CaptureMode::forward_only(), 0.0, 0.0);
    fwd.add_view(vec![], 0.0, Stamp(0));
    let c = waypoint_candidates(&free, Some(&fwd), &params);
    assert_eq!(c.len(), 1);
    assert_eq!((c[0].bin, c[0].view), (0, Some(0)));
}

#[test]
fn separation_is_respected() {
    // Two gaps 20° apart: one candidate (the larger free distance wins; equal: lower bin).
    let params = WaypointParams::default();
    let obstacles = ring(2.0, &[0.0, 20f64.to_radians()], 0.6);
    let free = free_distances(&obstacles, &params);
    let c = waypoint_candidates(&free, None, &params);
    assert_eq!(c.len(), 1, "{c:?}");
    let p10 = WaypointParams {
        min_separation: 10f64.to_radians(),
        ..params
    };
    assert_eq!(waypoint_candidates(&free, None, &p10).len(), 2);
}

#[test]
fn corridor_from_an_occupancy_grid() {
    // A 10 m × 4 m grid at 5 cm, walls along y = ±0.8 m of the corridor, in a grid frame whose
    // origin is rotated; the robot stands mid-corridor facing along it.
    let res = 0.05;
    let (w, h) = (200u32, 80u32);
    let mut data = vec![0i8; (w * h) as usize];
    for x in 0..w {
        for y in [4u32, 75] {
            data[(y * w + x) as usize] = 100;
        }
    }
    // cell rows 4 and 75: centres at 0.225 and 3.775 from the origin; corridor centre 2.0
    let yaw0 = 0.7;
    let grid = GridView {
        resolution: res,
        origin_x: 1.0,
        origin_y: -2.0,
        origin_yaw: yaw0,
        width: w,
        height: h,
        data: &data,
    };
    // Robot at grid-local (5.0, 2.0), facing grid-local +x.
    let (c, s) = (yaw0.cos(), yaw0.sin());
    let robot = (1.0 + c * 5.0 - s * 2.0, -2.0 + s * 5.0 + c * 2.0, yaw0);
    let params = WaypointParams::default();
    let obstacles = grid.obstacles(robot, &params, 4.0);
    let free = free_distances(&obstacles, &params);
    // Sideways: wall cell centres at 1.775 m, the nearest 2.5 cm off the ray: the disc touches
    // it at 1.775 − √(0.2² − 0.025²).
    let want = 1.775 - (0.2f64 * 0.2 - 0.025 * 0.025).sqrt();
    assert!((free[30] - want).abs() < 1e-9, "{} vs {want}", free[30]);
    let cands = waypoint_candidates(&free, None, &params);
    let mut bins: Vec<usize> = cands.iter().map(|c| c.bin).collect();
    bins.sort();
    assert_eq!(bins, vec![0, 60], "{cands:?}");
    assert!(cands.iter().all(|c| c.distance == 3.0 && c.view.is_none()));
    // Unknown cells block only when asked.
    let unknown = vec![-1i8; (w * h) as usize];
    let g2 = GridView {
        data: &unknown,
        ..grid
    };
    assert!(g2.obstacles(robot, &params, 4.0).is_empty());
    let pb = WaypointParams {
        unknown_blocks: true,
        ..params.clone()
    };
    assert!(
        free_distances(&g2.obstacles(robot, &pb, 4.0), &pb)
            .iter()
            .all(|&f| f == 0.0)
    );
}

#[test]
fn empty_world_gives_one_candidate_ahead_and_params_validate() {
    let params = WaypointParams::default();
    params.validate().unwrap();
    let free = free_distances(&[], &params);
    assert!(free.iter().all(|&f| f == 3.0));
    let c = waypoint_candidates(&free, None, &params);
    assert_eq!(c.len(), 1);
    assert_eq!((c[0].bin, c[0].distance), (0, 3.0));
    assert!(
        WaypointParams {
            bins: 0,
            ..params.clone()
        }
        .validate()
        .is_err()
    );
    assert!(
        WaypointParams {
            max_distance: f64::NAN,
            ..params.clone()
        }
        .validate()
        .is_err()
    );
    // Near obstacles everywhere: no candidate beyond min_distance.
    let tight = ring(0.35, &[], 0.0);
    assert!(waypoint_candidates(&free_distances(&tight, &params), None, &params).is_empty());
    // Depth points: floor and ceiling are not obstacles.
    let pts = [0.0f32, 0.5, 1.5].map(|z| DepthPoint {
        u: 0,
        v: 0,
        p: Point3::new(1.0, 0.0, z),
    });
    assert_eq!(depth_obstacles(&pts, &params), vec![[1.0, 0.0]]);
    let mut o = vec![[1.0, 0.0]];
    rotate_points(&mut o, FRAC_PI_2);
    assert!((o[0][0]).abs() < 1e-12 && (o[0][1] - 1.0).abs() < 1e-12);
}
