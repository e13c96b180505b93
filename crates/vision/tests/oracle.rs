//! ste-vision against independent decoders (numpy / OpenCV / Pillow in `tests/oracles/vision_oracle.py`)
//! on real camera frames (TUM fr1, rtabmap robot-height RGB-D), every encoding.

mod support;

use std::path::Path;

use serde_json::Value;
use ste_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image};
use ste_msgs::std_msgs::Header;
use ste_vision::*;

fn read(dir: &Path, name: &Value) -> Vec<u8> {
    std::fs::read(dir.join(name.as_str().expect("file name"))).expect("oracle file")
}

fn check_case(dir: &Path, c: &Value) -> Result<(), String> {
    let name = c["name"].as_str().unwrap_or("?");
    let data = read(dir, &c["data"]);
    let expected = read(dir, &c["expected"]);
    let tol = c["tol"].as_f64().unwrap_or(0.0);
    let decoded = match c["kind"].as_str() {
        Some("image") => decode_image(&Image {
            header: Header::default(),
            height: c["height"].as_u64().unwrap_or(0) as u32,
            width: c["width"].as_u64().unwrap_or(0) as u32,
            encoding: c["encoding"].as_str().unwrap_or("").into(),
            is_bigendian: c["is_bigendian"].as_u64().unwrap_or(0) as u8,
            step: c["step"].as_u64().unwrap_or(0) as u32,
            data,
        }),
        _ => decode_compressed(&CompressedImage {
            header: Header::default(),
            format: c["format"].as_str().unwrap_or("").into(),
            data,
        }),
    }
    .map_err(|e| format!("{name}: {e}"))?;
    let (w, h) = decoded.size();
    if (u64::from(w), u64::from(h))
        != (
            c["width"].as_u64().unwrap_or(0),
            c["height"].as_u64().unwrap_or(0),
        )
    {
        return Err(format!("{name}: size {w}x{h}"));
    }
    match (c["expected_kind"].as_str(), decoded) {
        (Some("rgb8"), DecodedImage::Rgb8(img)) => {
            if img.data.len() != expected.len() {
                return Err(format!(
                    "{name}: {} bytes vs {}",
                    img.data.len(),
                    expected.len()
                ));
            }
            let diffs: Vec<u32> = img
                .data
                .iter()
                .zip(&expected)
                .map(|(a, b)| u32::from(a.abs_diff(*b)))
                .collect();
            let max = diffs.iter().copied().max().unwrap_or(0);
            let mean = diffs.iter().map(|&d| f64::from(d)).sum::<f64>() / diffs.len() as f64;
            // tol: largest per-channel difference allowed; mean_tol: the mean's bound (JPEG
            // decoders differ in IDCT rounding and chroma upsampling).
            let mean_allowed = c["mean_tol"].as_f64().unwrap_or(tol);
            if f64::from(max) > tol || mean > mean_allowed {
                return Err(format!(
                    "{name}: max diff {max}, mean {mean:.3} (allowed {tol}, {mean_allowed})"
                ));
            }
            println!("{name}: max diff {max}, mean {mean:.4}");
        }
        (Some("mono16"), DecodedImage::Mono16(img)) => {
            let exp: Vec<u16> = expected
                .chunks_exact(2)
                .map(|b| u16::from_le_bytes([b[0], b[1]]))
                .collect();
            if img.data != exp {
                return Err(format!("{name}: mono16 differs"));
            }
            // The 8-bit view is value/256 rounded (cv_bridge's mono16 -> rgb8), within one level.
            let rgb = img.to_rgb8();
            for (i, &v) in exp.iter().enumerate() {
                let want = (f64::from(v) / 256.0).round().min(255.0) as i32;
                if (i32::from(rgb.data[i * 3]) - want).abs() > 1 {
                    return Err(format!("{name}: rgb8 view of {v} is {}", rgb.data[i * 3]));
                }
            }
        }
        (Some("depth"), DecodedImage::Depth(img)) => {
            let exp: Vec<f32> = expected
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect();
            if img.data.len() != exp.len() {
                return Err(format!("{name}: {} px vs {}", img.data.len(), exp.len()));
            }
            let mut worst = 0.0f64;
            for (i, (&a, &b)) in img.data.iter().zip(&exp).enumerate() {
                if a.is_nan() != b.is_nan() {
                    return Err(format!("{name}: pixel {i} validity differs: {a} vs {b}"));
                }
                if !a.is_nan() {
                    let rel = f64::from((a - b).abs()) / f64::from(b.abs().max(1e-3));
                    worst = worst.max(rel);
                }
            }
            if worst > tol.max(1e-7) {
                return Err(format!("{name}: depth rel error {worst:e}"));
            }
            assert!(
                img.valid_count() > img.data.len() / 2,
                "{name}: mostly invalid?"
            );
        }
        (k, d) => {
            return Err(format!(
                "{name}: expected {k:?}, decoded {:?}",
                std::mem::discriminant(&d)
            ));
        }
    }
    Ok(())
}

#[test]
fn every_encoding_matches_the_python_decoder_on_real_frames() {
    let Some((_guard, dir)) = support::run_oracle("images") else {
        return;
    };
    let manifest: Value =
        serde_json::from_slice(&std::fs::read(dir.join("manifest.json")).unwrap()).unwrap();
    let cases = manifest.as_array().expect("list");
    let mut seen = std::collections::BTreeSet::new();
    let mut failures = Vec::new();
    for c in cases {
        seen.insert(
            c["encoding"]
                .as_str()
                .or(c["format"].as_str())
                .unwrap_or("")
                .to_string(),
        );
        if let Err(e) = check_case(&dir, c) {
            failures.push(e);
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
    for enc in [
        "rgb8",
        "bgr8",
        "rgba8",
        "bgra8",
        "mono8",
        "mono16",
        "yuv422",
        "yuv422_yuy2",
        "16UC1",
        "32FC1",
        "jpeg",
        "rgb8; jpeg compressed bgr8",
        "bgr8; png compressed bgr8",
        "png",
        "16UC1; compressedDepth",
        "32FC1; compressedDepth png",
    ] {
        assert!(seen.contains(enc), "no case for {enc}");
    }
    println!("{} cases", cases.len());
}

fn info(model: &str, k: &[f64], d: &[f64], w: u32, h: u32, frame: &str) -> CameraInfo {
    let mut ci = CameraInfo {
        header: Header {
            frame_id: frame.into(),
            ..Default::default()
        },
        width: w,
        height: h,
        distortion_model: model.into(),
        d: d.to_vec(),
        ..Default::default()
    };
    ci.k.copy_from_slice(k);
    ci.p = [
        k[0], 0.0, k[2], 0.0, 0.0, k[4], k[5], 0.0, 0.0, 0.0, 1.0, 0.0,
    ];
    ci.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    ci
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn pairs(v: &Value) -> Vec<[f64; 2]> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|p| {
            let f = floats(p);
            [f[0], f[1]]
        })
        .collect()
}

#[test]
fn distortion_models_match_opencv() {
    let Some((_guard, dir)) = support::run_oracle("camera") else {
        return;
    };
    let j: Value =
        serde_json::from_slice(&std::fs::read(dir.join("camera.json")).unwrap()).unwrap();
    for m in j["models"].as_array().unwrap() {
        let name = m["model"].as_str().unwrap();
        let ci = info(name, &floats(&m["k"]), &floats(&m["d"]), 640, 480, "cam");
        let model = CameraModel::from_camera_info(&ci, Rectification::Raw).unwrap();
        let norm = pairs(&m["normalised"]);
        let px = pairs(&m["pixels"]);
        let und = pairs(&m["undistorted"]);
        let (mut fwd, mut inv, mut vs_cv) = (0.0f64, 0.0f64, 0.0f64);
        for ((n, p), u) in norm.iter().zip(&px).zip(&und) {
            // Forward: projectPoints / fisheye.projectPoints.
            let (pu, pv) = model
                .project(&nalgebra::Point3::new(n[0], n[1], 1.0))
                .unwrap();
            fwd = fwd.max((pu - p[0]).abs().max((pv - p[1]).abs()));
            // Inverse: our iterative undistortion recovers the normalised point ...
            let (x, y) = model
                .pixel_to_ray(p[0], p[1])
                .unwrap_or_else(|| panic!("{name}: no ray at {p:?}"));
            inv = inv.max((x - n[0]).abs().max((y - n[1]).abs()));
            // ... as cv2.undistortPoints does.
            vs_cv = vs_cv.max((x - u[0]).abs().max((y - u[1]).abs()));
        }
        println!("{name}: forward {fwd:e} px, inverse {inv:e}, vs OpenCV {vs_cv:e}");
        assert!(fwd < 1e-9, "{name}: forward {fwd}");
        assert!(inv < 1e-9, "{name}: inverse {inv}");
        assert!(vs_cv < 1e-9, "{name}: vs OpenCV {vs_cv}");
    }
}

fn rtab_tf(t: &[f64]) -> ste_tf::TfBuffer {
    // local_transform: base -> camera optical, [R | t] row-major.
    let r = nalgebra::Matrix3::new(t[0], t[1], t[2], t[4], t[5], t[6], t[8], t[9], t[10]);
    let rot = nalgebra::UnitQuaternion::from_matrix(&r);
    let iso = nalgebra::Isometry3::from_parts(nalgebra::Translation3::new(t[3], t[7], t[11]), rot);
    let mut tf = ste_tf::TfBuffer::default();
    tf.insert_isometry(
        "base_footprint",
        "camera_depth_optical_frame",
        ste_tf::Stamp(0),
        iso,
        true,
    )
    .unwrap();
    tf
}

#[test]
fn real_depth_back_projects_into_base_footprint_like_numpy() {
    let Some((_guard, dir)) = support::run_oracle("camera") else {
        return;
    };
    let Some(shared) = support::shared_dir() else {
        return;
    };
    let j: Value =
        serde_json::from_slice(&std::fs::read(dir.join("camera.json")).unwrap()).unwrap();
    for frame in ["17", "154"] {
        let f = &j[format!("frame{frame}")];
        let (w, h) = (
            f["width"].as_u64().unwrap() as u32,
            f["height"].as_u64().unwrap() as u32,
        );
        let ci = info(
            "plumb_bob",
            &floats(&f["k"]),
            &[0.0; 5],
            w,
            h,
            "camera_depth_optical_frame",
        );
        let model = CameraModel::from_camera_info(&ci, Rectification::Rectified).unwrap();
        let rays = RayTable::new(&model);
        let png =
            std::fs::read(shared.join(format!("data/real-rgbd/rtabmap/rgbd/depth/{frame}.png")))
                .unwrap();
        // The depth PNG as a 16UC1 CompressedImage (image_transport's png for 16UC1).
        let depth = decode_compressed_depth(&CompressedImage {
            header: Header::default(),
            format: "16UC1; png compressed 16UC1".into(),
            data: png,
        })
        .unwrap();
        assert_eq!(depth.valid_count() as u64, f["valid"].as_u64().unwrap());
        let tf = rtab_tf(&floats(&f["local_transform"]));
        let pts = depth_to_frame(
            &depth,
            &rays,
            &tf,
            "base_footprint",
            ste_tf::Stamp(0),
            1,
            100.0,
        )
        .unwrap();
        assert_eq!(pts.len() as u64, f["valid"].as_u64().unwrap());
        let index: std::collections::HashMap<(u32, u32), nalgebra::Point3<f32>> =
            pts.iter().map(|p| ((p.u, p.v), p.p)).collect();
        let mut worst = 0.0f32;
        for (px, want) in pairs(&f["pixels"])
            .iter()
            .zip(f["base_points"].as_array().unwrap())
        {
            let want = floats(want);
            let got = index[&(px[0] as u32, px[1] as u32)];
            for k in 0..3 {
                worst = worst.max((got[k] - want[k] as f32).abs());
            }
        }
        assert!(worst < 1e-5, "frame {frame}: worst {worst} m");
        // The floor comes out at z = 0 in base_footprint, as numpy says.
        let floor = pts.iter().filter(|p| p.p.z.abs() < 0.03).count() as f64 / pts.len() as f64;
        let want = f["floor_share"].as_f64().unwrap();
        assert!(
            (floor - want).abs() < 1e-3 && floor > 0.2,
            "frame {frame}: floor share {floor} vs {want}"
        );

        // Waypoint candidates on the real frame: free distances equal a brute-force disc sweep.
        let params = WaypointParams::default();
        let sparse: Vec<DepthPoint> = pts
            .iter()
            .copied()
            .filter(|p| p.u % 8 == 0 && p.v % 8 == 0)
            .collect();
        let obstacles = depth_obstacles(&sparse, &params);
        let free = free_distances(&obstacles, &params);
        let reference = brute_force_free(&obstacles, &params);
        for (i, (a, b)) in free.iter().zip(&reference).enumerate() {
            assert!(
                (a - b).abs() <= 0.006,
                "frame {frame} bin {i}: {a} vs brute force {b}"
            );
        }
        let mut pano = Panorama::new(CaptureMode::forward_only(), 0.0, 0.0);
        pano.add_view(vec![0.0; 4], 0.0, ste_tf::Stamp(0));
        let cands = waypoint_candidates(&free, Some(&pano), &params);
        println!(
            "frame {frame}: {} obstacle points, candidates {cands:?}",
            obstacles.len()
        );
        assert!(!cands.is_empty(), "frame {frame}: no candidate");
        for c in &cands {
            assert!(c.heading.abs() <= CaptureMode::forward_only().fov() / 2.0 + 1e-9);
            assert_eq!(c.view, Some(0));
            assert!(c.distance <= 3.0 && c.distance >= 0.25);
            assert!((c.distance - reference[c.bin].min(3.0)).abs() <= 0.006);
        }
    }
}

/// Free distance by sweeping a disc in 5 mm steps and testing every obstacle point.
pub fn brute_force_free(obstacles: &[[f64; 2]], p: &WaypointParams) -> Vec<f64> {
    (0..p.bins)
        .map(|i| {
            let th = i as f64 * std::f64::consts::TAU / p.bins as f64;
            let mut s = 0.0;
            while s < p.max_distance {
                let (cx, cy) = (s * th.cos(), s * th.sin());
                let hit = obstacles.iter().any(|o| {
                    // Only points ahead of the start count (a point behind the robot is not in the way).
                    let ahead = o[0] * th.cos() + o[1] * th.sin() > 0.0;
                    ahead
                        && (o[0] - cx).powi(2) + (o[1] - cy).powi(2)
                            < p.robot_radius * p.robot_radius
                });
                if hit {
                    return (s - 0.005).max(0.0);
                }
                s += 0.005;
            }
            p.max_distance
        })
        .collect()
}
