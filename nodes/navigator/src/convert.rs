//! The navigator's codec: ROS messages → core [`Input`]s, core outputs → ROS messages. Shared
//! by the live node and replay, so both treat a malformed message the same way: it becomes an
//! [`Input::BadInput`] naming the field (counted, reported in `/diagnostics`) and the input
//! counts as missing, so a broken camera goes stale and pauses the task.

use ste_msgs::geometry_msgs::{Twist, TwistStamped, Vector3};
use ste_msgs::nav_msgs::Odometry;
use ste_msgs::sensor_msgs::{CompressedImage, Image, LaserScan};
use ste_msgs::std_msgs::Header;
use ste_msgs::tf2_msgs::TFMessage;

use crate::components::RgbImage;
use crate::core::{CameraFrame, Input, InputKind, Intent, Odom, Pose2, ScanData};

/// Odometry → pose and twist (the core rejects non-finite values).
pub fn odometry(m: &Odometry) -> Input {
    let p = &m.pose.pose;
    Input::Odometry(Odom {
        pose: Pose2 {
            x: p.position.x,
            y: p.position.y,
            yaw: p.orientation.yaw(),
        },
        v: m.twist.twist.linear.x,
        w: m.twist.twist.angular.z,
    })
}

/// LaserScan → scan data.
pub fn scan(m: &LaserScan) -> Input {
    Input::Scan(ScanData {
        angle_min: f64::from(m.angle_min),
        angle_increment: f64::from(m.angle_increment),
        range_min: f64::from(m.range_min),
        range_max: f64::from(m.range_max),
        ranges: m.ranges.clone(),
    })
}

fn bad(kind: InputKind, reason: String) -> Input {
    Input::BadInput { kind, reason }
}

/// A colour `sensor_msgs/Image` → a camera frame with its RGB pixels, or a bad input naming
/// the field that is wrong.
pub fn colour_image(m: &Image) -> Input {
    match rgb(m) {
        Ok(img) => Input::Camera(CameraFrame { colour: Some(img) }),
        Err(e) => bad(InputKind::Camera, e),
    }
}

fn rgb(m: &Image) -> Result<RgbImage, String> {
    let (ch, order): (usize, [usize; 3]) = match m.encoding.as_str() {
        "rgb8" => (3, [0, 1, 2]),
        "bgr8" => (3, [2, 1, 0]),
        "rgba8" => (4, [0, 1, 2]),
        "bgra8" => (4, [2, 1, 0]),
        "mono8" => (1, [0, 0, 0]),
        e => {
            return Err(format!(
                "encoding `{e}`: expected rgb8, bgr8, rgba8, bgra8 or mono8"
            ));
        }
    };
    let (w, h) = (m.width as usize, m.height as usize);
    if w == 0 || h == 0 {
        return Err(format!("width {w} x height {h}: empty image"));
    }
    let row = w
        .checked_mul(ch)
        .ok_or_else(|| format!("width {w}: too large"))?;
    let step = m.step as usize;
    if step < row {
        return Err(format!("step {step} < width {w} x {ch} bytes"));
    }
    let need = step
        .checked_mul(h - 1)
        .and_then(|x| x.checked_add(row))
        .ok_or_else(|| format!("height {h} x step {step}: too large"))?;
    if m.data.len() < need {
        return Err(format!(
            "data has {} bytes, height {h} x step {step} needs {need}",
            m.data.len()
        ));
    }
    let mut data = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        let r = &m.data[y * step..y * step + row];
        for px in r.chunks_exact(ch) {
            data.extend_from_slice(&[px[order[0]], px[order[1]], px[order[2]]]);
        }
    }
    Ok(RgbImage {
        width: m.width,
        height: m.height,
        data,
    })
}

/// A depth image: checked (16UC1 millimetres or 32FC1 metres), `None` when fine (the core
/// takes free space from the scan), a bad input naming the field otherwise.
pub fn depth_image(m: &Image) -> Option<Input> {
    let bpp = match m.encoding.as_str() {
        "16UC1" | "mono16" => 2,
        "32FC1" => 4,
        e => {
            return Some(bad(
                InputKind::Camera,
                format!("depth encoding `{e}`: expected 16UC1 or 32FC1"),
            ));
        }
    };
    let (w, h, step) = (m.width as usize, m.height as usize, m.step as usize);
    if w == 0 || h == 0 || step < w * bpp || m.data.len() < step * h {
        return Some(bad(
            InputKind::Camera,
            format!(
                "depth image {w}x{h}, step {step}, {} bytes of data: inconsistent",
                m.data.len()
            ),
        ));
    }
    None
}

/// A compressed colour frame: counted as a fresh camera frame (decoding is the vision
/// library's); an empty one is a bad input.
pub fn compressed(m: &CompressedImage) -> Input {
    if m.data.is_empty() {
        return bad(InputKind::Camera, "compressed image with empty data".into());
    }
    let f = m.format.to_ascii_lowercase();
    if !(f.contains("jpeg") || f.contains("jpg") || f.contains("png")) {
        return bad(
            InputKind::Camera,
            format!("compressed format `{}`: expected jpeg or png", m.format),
        );
    }
    Input::Camera(CameraFrame { colour: None })
}

fn bare(f: &str) -> &str {
    f.trim_start_matches('/')
}

/// The `map → odom` transforms of a TF message.
pub fn map_to_odom(m: &TFMessage, map: &str, odom: &str, is_static: bool) -> Vec<Input> {
    m.transforms
        .iter()
        .filter(|t| bare(&t.header.frame_id) == bare(map) && bare(&t.child_frame_id) == bare(odom))
        .map(|t| {
            let tr = &t.transform;
            Input::MapToOdom {
                pose: Pose2 {
                    x: tr.translation.x,
                    y: tr.translation.y,
                    yaw: tr.rotation.yaw(),
                },
                is_static,
            }
        })
        .collect()
}

/// An intent as a Twist (heartbeat: zero).
pub fn intent_twist(i: Intent) -> Twist {
    let (v, w) = match i {
        Intent::Velocity { linear, angular } => (linear, angular),
        Intent::Heartbeat => (0.0, 0.0),
    };
    Twist {
        linear: Vector3 {
            x: v,
            y: 0.0,
            z: 0.0,
        },
        angular: Vector3 {
            x: 0.0,
            y: 0.0,
            z: w,
        },
    }
}

/// An intent as recorded in replay: a TwistStamped whose frame is the base frame for a
/// velocity and `heartbeat` for a heartbeat.
pub fn intent_stamped(i: Intent, now_ns: i64, base_frame: &str) -> TwistStamped {
    TwistStamped {
        header: Header {
            stamp: ste_msgs::builtin_interfaces::Time::from_nanos(now_ns),
            frame_id: match i {
                Intent::Velocity { .. } => base_frame.to_string(),
                Intent::Heartbeat => "heartbeat".into(),
            },
        },
        twist: intent_twist(i),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(enc: &str, w: u32, h: u32, step: u32, len: usize) -> Image {
        Image {
            encoding: enc.into(),
            width: w,
            height: h,
            step,
            data: (0..len).map(|i| i as u8).collect(),
            ..Default::default()
        }
    }

    #[test]
    fn colour_images_decode_with_padding_and_order() {
        // 2x2 bgr8 with 2 bytes of row padding
        let m = image("bgr8", 2, 2, 8, 16);
        let Input::Camera(CameraFrame { colour: Some(c) }) = colour_image(&m) else {
            panic!("decoded")
        };
        assert_eq!(c.data, vec![2, 1, 0, 5, 4, 3, 10, 9, 8, 13, 12, 11]);
    }

    #[test]
    fn malformed_images_name_the_field() {
        let cases = [
            (image("rgb8", 4, 4, 12, 47), "data has 47 bytes"),
            (image("rgb8", 4, 4, 11, 100), "step 11"),
            (image("yuv9", 4, 4, 12, 48), "encoding `yuv9`"),
            (image("rgb8", 0, 4, 12, 48), "empty image"),
        ];
        for (m, want) in cases {
            match colour_image(&m) {
                Input::BadInput { kind, reason } => {
                    assert_eq!(kind, InputKind::Camera);
                    assert!(reason.contains(want), "{reason}");
                }
                o => panic!("{o:?}"),
            }
        }
        assert!(depth_image(&image("16UC1", 4, 4, 8, 32)).is_none());
        assert!(depth_image(&image("16UC1", 4, 4, 8, 31)).is_some());
        assert!(matches!(
            compressed(&CompressedImage::default()),
            Input::BadInput { .. }
        ));
    }
}
