//! Helpers of the navigator's integration tests: skips, the oracle venv, the models, a bag
//! writer for synthetic runs, the private network namespace.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

use ste_msgs::geometry_msgs::{Pose, PoseWithCovariance, Quaternion, TwistWithCovariance};
use ste_msgs::nav_msgs::Odometry;
use ste_msgs::sensor_msgs::{Image, LaserScan};
use ste_msgs::std_msgs::{Header, String as StringMsg};
use ste_rosbag::{BagWriter, TopicSpec, WriterOptions};

/// Repository root.
pub fn repo_root() -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    p.canonicalize().unwrap_or(p)
}

/// True when a missing oracle must fail the test (CI sets `STE_REQUIRE_ORACLES=1`).
pub fn required() -> bool {
    std::env::var("STE_REQUIRE_ORACLES").is_ok_and(|v| v == "1")
}

/// Print `SKIP: why` (or fail under `STE_REQUIRE_ORACLES=1`).
pub fn skip(why: &str) {
    assert!(!required(), "{why} (STE_REQUIRE_ORACLES=1, so this fails)");
    println!("SKIP: {why}");
}

/// The oracle venv's Python, else None (after `skip`).
pub fn python(imports: &str) -> Option<PathBuf> {
    let p = std::env::var_os("STE_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join(".venv/bin/python"));
    if !p.exists() {
        skip(&format!("python oracle venv absent at {}", p.display()));
        return None;
    }
    let o = Command::new(&p)
        .args(["-c", &format!("import {imports}")])
        .output();
    match o {
        Ok(o) if o.status.success() => {}
        Ok(o) => {
            let err = String::from_utf8_lossy(&o.stderr);
            let last = err.lines().last().unwrap_or_default().to_string();
            skip(&format!("python cannot import {imports}: {last}"));
            return None;
        }
        Err(e) => {
            skip(&format!("python {}: {e}", p.display()));
            return None;
        }
    }
    Some(p)
}

/// The MiniLM model directory, else None (after `skip`).
pub fn minilm() -> Option<PathBuf> {
    let d = ste_infer::TextEncoder::default_dir();
    if d.join("model.onnx").exists() || d.join("model.safetensors").exists() {
        Some(d)
    } else {
        skip(&format!(
            "MiniLM absent at {} (run scripts/fetch_models.sh)",
            d.display()
        ));
        None
    }
}

/// The demo KG.
pub fn demo_kg() -> PathBuf {
    repo_root().join("data/demo_kg/demo.kg")
}

/// Whether `unshare -n` works here, else None (after `skip`).
pub fn netns_ok() -> Option<()> {
    let ok = Command::new("unshare")
        .args(["-n", "sh", "-c", "ip link set lo up"])
        .output()
        .is_ok_and(|o| o.status.success());
    if ok {
        Some(())
    } else {
        skip("cannot create a network namespace (unshare -n)");
        None
    }
}

fn header(ns: i64, frame: &str) -> Header {
    Header {
        stamp: ste_msgs::builtin_interfaces::Time::from_nanos(ns),
        frame_id: frame.into(),
    }
}

/// A synthetic run: a robot standing still in an open room for `secs`, with odometry (50 Hz),
/// scans (10 Hz, a wall `wall` m ahead), colour + depth images (15 Hz, 8x6) and the
/// instruction at 1 s (and `extra` more `(time_s, text)`).
pub fn write_run_bag(path: &Path, secs: f64, wall: f32, instruction: &str, extra: &[(f64, &str)]) {
    let mut w = BagWriter::create(path, WriterOptions::default()).unwrap();
    w.add_topic(&TopicSpec::of::<StringMsg>("/instruction"))
        .unwrap();
    w.add_topic(&TopicSpec::of::<Odometry>("/odom")).unwrap();
    w.add_topic(&TopicSpec::of::<LaserScan>("/scan")).unwrap();
    w.add_topic(&TopicSpec::of::<Image>("/camera/camera/color/image_raw"))
        .unwrap();
    w.add_topic(&TopicSpec::of::<Image>(
        "/camera/camera/aligned_depth_to_color/image_raw",
    ))
    .unwrap();
    let t0: i64 = 1_700_000_000_000_000_000;
    let ms = 1_000_000i64;
    let mut msgs: Vec<(i64, u8, String)> = vec![(t0 + 1000 * ms, 0, instruction.into())];
    for (t, s) in extra {
        msgs.push((t0 + (t * 1000.0) as i64 * ms, 0, (*s).into()));
    }
    let end = (secs * 1000.0) as i64;
    for k in (0..end).step_by(20) {
        msgs.push((t0 + k * ms, 1, String::new()));
        if k % 100 == 0 {
            msgs.push((t0 + k * ms, 2, String::new()));
        }
        if k % 60 == 0 {
            msgs.push((t0 + k * ms, 3, String::new()));
        }
    }
    msgs.sort_by_key(|m| (m.0, m.1));
    for (t, kind, text) in msgs {
        let log = t as u64;
        match kind {
            0 => w
                .write("/instruction", log, &StringMsg { data: text })
                .unwrap(),
            1 => w
                .write(
                    "/odom",
                    log,
                    &Odometry {
                        header: header(t, "odom"),
                        child_frame_id: "base_footprint".into(),
                        pose: PoseWithCovariance {
                            pose: Pose {
                                orientation: Quaternion::from_yaw(0.0),
                                ..Default::default()
                            },
                            covariance: [0.0; 36],
                        },
                        twist: TwistWithCovariance::default(),
                    },
                )
                .unwrap(),
            2 => {
                let n = 425;
                w.write(
                    "/scan",
                    log,
                    &LaserScan {
                        header: header(t, "laser_frame"),
                        angle_min: -1.85,
                        angle_max: 1.85,
                        angle_increment: 3.7 / (n - 1) as f32,
                        range_min: 0.05,
                        range_max: 12.0,
                        ranges: (0..n)
                            .map(|i| {
                                let a = -1.85 + 3.7 * i as f32 / (n - 1) as f32;
                                if a.cos() > 0.05 {
                                    (wall / a.cos()).min(12.0)
                                } else {
                                    12.0
                                }
                            })
                            .collect(),
                        ..Default::default()
                    },
                )
                .unwrap();
            }
            _ => {
                let img = Image {
                    header: header(t, "camera_color_optical_frame"),
                    height: 6,
                    width: 8,
                    encoding: "rgb8".into(),
                    is_bigendian: 0,
                    step: 24,
                    data: (0..144).map(|i| (i * 7 % 251) as u8).collect(),
                };
                w.write("/camera/camera/color/image_raw", log, &img)
                    .unwrap();
                let depth = Image {
                    encoding: "16UC1".into(),
                    step: 16,
                    data: vec![0x10; 96],
                    ..img
                };
                w.write(
                    "/camera/camera/aligned_depth_to_color/image_raw",
                    log,
                    &depth,
                )
                .unwrap();
            }
        }
    }
    w.finish().unwrap();
}

/// The built `navigator` binary.
pub fn navigator_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_navigator"))
}
