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

/// A colour `sensor_msgs/Image` → a camera frame with its RGB pixels (ste-vision: `rgb8`, `bgr8`,
/// `rgba8`, `bgra8`, `mono8`, `mono16`, `yuv422`, `yuv422_yuy2`; `step` padding and
/// `is_bigendian` honoured), or a bad input naming the field that is wrong.
pub fn colour_image(m: &Image) -> Input {
    match ste_vision::decode_color(m) {
        Ok(img) => frame(img),
        Err(e) => bad(InputKind::Camera, format!("colour image: {e}")),
    }
}

fn frame(img: ste_vision::Rgb8Image) -> Input {
    Input::Camera(CameraFrame {
        colour: Some(RgbImage {
            width: img.width,
            height: img.height,
            data: img.data,
        }),
    })
}

/// A depth image: checked by decoding it (ste-vision: `16UC1`/`mono16` millimetres, `32FC1`
/// metres), `None` when fine (the core takes free space from the scan), a bad input naming the
/// field otherwise.
pub fn depth_image(m: &Image) -> Option<Input> {
    match ste_vision::decode_depth(m) {
        Ok(_) => None,
        Err(e) => Some(bad(InputKind::Camera, format!("depth image: {e}"))),
    }
}

/// A compressed colour frame (`sensor_msgs/CompressedImage`, `jpeg` or `png`, image_transport's
/// `"rgb8; jpeg compressed bgr8"` formats included) → a camera frame with its RGB pixels, or a
/// bad input naming the field (`format`, or `data` for a corrupt payload).
pub fn compressed(m: &CompressedImage) -> Input {
    match ste_vision::decode_compressed_color(m) {
        Ok(img) => frame(img),
        Err(e) => bad(InputKind::Camera, format!("compressed colour image: {e}")),
    }
}

/// A compressed depth frame (`compressedDepth`, or a 16UC1 PNG): checked like [`depth_image`].
pub fn compressed_depth(m: &CompressedImage) -> Option<Input> {
    match ste_vision::decode_compressed_depth(m) {
        Ok(_) => None,
        Err(e) => Some(bad(
            InputKind::Camera,
            format!("compressed depth image: {e}"),
        )),
    }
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

    fn colour(i: Input) -> RgbImage {
        match i {
            Input::Camera(CameraFrame { colour: Some(c) }) => c,
            o => panic!("not a decoded frame: {o:?}"),
        }
    }

    fn reason(i: Input) -> String {
        match i {
            Input::BadInput { kind, reason } => {
                assert_eq!(kind, InputKind::Camera);
                reason
            }
            o => panic!("not a bad input: {o:?}"),
        }
    }

    #[test]
    fn colour_images_decode_with_padding_and_order() {
        // 2x2 bgr8 with 2 bytes of row padding
        let c = colour(colour_image(&image("bgr8", 2, 2, 8, 16)));
        assert_eq!((c.width, c.height), (2, 2));
        assert_eq!(c.data, vec![2, 1, 0, 5, 4, 3, 10, 9, 8, 13, 12, 11]);
        // rgba8 drops alpha; mono8 repeats the grey
        let c = colour(colour_image(&image("rgba8", 2, 1, 8, 8)));
        assert_eq!(c.data, vec![0, 1, 2, 4, 5, 6]);
        let c = colour(colour_image(&image("mono8", 2, 1, 2, 2)));
        assert_eq!(c.data, vec![0, 0, 0, 1, 1, 1]);
        // UYVY (yuv422): the vision crate's BT.601 conversion; grey in, grey out
        let mut m = image("yuv422", 2, 1, 4, 4);
        m.data = vec![128, 100, 128, 100];
        let c = colour(colour_image(&m));
        assert_eq!(c.data.len(), 6);
        assert!(c.data.iter().all(|&v| v.abs_diff(c.data[0]) <= 1), "{c:?}");
        // mono16: rounded to 8 bits as grey (big-endian honoured): 0x12ab -> 0x13
        let mut m = image("mono16", 1, 1, 2, 2);
        m.data = vec![0x12, 0xab];
        m.is_bigendian = 1;
        let c = colour(colour_image(&m));
        assert_eq!(c.data, vec![0x13; 3]);
    }

    #[test]
    fn compressed_images_decode_png_and_jpeg() {
        // a 3x2 PNG and JPEG written by the image crate (an encoder independent of the decoder path)
        let rgb: Vec<u8> = (0..18).map(|i| (i * 13) as u8).collect();
        let png = png_bytes(3, 2, &rgb);
        let m = CompressedImage {
            format: "png".into(),
            data: png,
            ..Default::default()
        };
        let c = colour(compressed(&m));
        assert_eq!((c.width, c.height, c.data.clone()), (3, 2, rgb));
        let m = CompressedImage {
            format: "rgb8; jpeg compressed bgr8".into(),
            data: jpeg_bytes(16, 8),
            ..Default::default()
        };
        let c = colour(compressed(&m));
        assert_eq!((c.width, c.height), (16, 8));
        // grey 128 survives JPEG within a few levels
        assert!(c.data.iter().all(|&v| v.abs_diff(128) <= 3));
    }

    // Minimal encoders for the test only: a stored (uncompressed) zlib PNG and a baseline grey
    // JPEG, written by hand so the test does not depend on the decoder's own crate.
    fn crc32(data: &[u8]) -> u32 {
        let mut c = 0xffff_ffffu32;
        for &b in data {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xedb8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }

    fn png_bytes(w: u32, h: u32, rgb: &[u8]) -> Vec<u8> {
        let mut raw = Vec::new();
        for y in 0..h as usize {
            raw.push(0u8);
            raw.extend_from_slice(&rgb[y * w as usize * 3..(y + 1) * w as usize * 3]);
        }
        let (mut a, mut b) = (1u32, 0u32);
        for &x in &raw {
            a = (a + u32::from(x)) % 65521;
            b = (b + a) % 65521;
        }
        let mut z = vec![0x78, 0x01, 0x01];
        let n = raw.len() as u16;
        z.extend_from_slice(&n.to_le_bytes());
        z.extend_from_slice(&(!n).to_le_bytes());
        z.extend_from_slice(&raw);
        z.extend_from_slice(&((b << 16) | a).to_be_bytes());
        let mut out = vec![0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];
        let mut chunk = |t: &[u8], d: &[u8]| {
            out.extend_from_slice(&(d.len() as u32).to_be_bytes());
            let mut td = t.to_vec();
            td.extend_from_slice(d);
            out.extend_from_slice(&td);
            out.extend_from_slice(&crc32(&td).to_be_bytes());
        };
        let mut ihdr = Vec::new();
        ihdr.extend_from_slice(&w.to_be_bytes());
        ihdr.extend_from_slice(&h.to_be_bytes());
        ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
        chunk(b"IHDR", &ihdr);
        chunk(b"IDAT", &z);
        chunk(b"IEND", &[]);
        out
    }

    /// A baseline JPEG of one grey level (128) whose every block is DC 0 with no AC: one
    /// Huffman code per block.
    fn jpeg_bytes(w: u16, h: u16) -> Vec<u8> {
        let mut o = vec![0xff, 0xd8];
        // DQT: all ones
        o.extend_from_slice(&[0xff, 0xdb, 0, 67, 0]);
        o.extend_from_slice(&[1u8; 64]);
        // SOF0: 8-bit, h x w, one component, 1x1 sampling, table 0
        o.extend_from_slice(&[0xff, 0xc0, 0, 11, 8]);
        o.extend_from_slice(&h.to_be_bytes());
        o.extend_from_slice(&w.to_be_bytes());
        o.extend_from_slice(&[1, 1, 0x11, 0]);
        // DHT DC 0: one code of length 1 for category 0; AC 0: one code of length 1 for EOB
        o.extend_from_slice(&[0xff, 0xc4, 0, 20, 0x00, 1]);
        o.extend_from_slice(&[0u8; 15]);
        o.push(0);
        o.extend_from_slice(&[0xff, 0xc4, 0, 20, 0x10, 1]);
        o.extend_from_slice(&[0u8; 15]);
        o.push(0);
        // SOS
        o.extend_from_slice(&[0xff, 0xda, 0, 8, 1, 1, 0x00, 0, 63, 0]);
        // each block: DC code '0' + EOB code '0' = 2 bits
        let blocks = usize::from(w.div_ceil(8)) * usize::from(h.div_ceil(8));
        let bits = blocks * 2;
        let mut data = vec![0u8; bits.div_ceil(8)];
        // pad the last byte with ones
        let pad = data.len() * 8 - bits;
        if let Some(l) = data.last_mut() {
            *l |= (1u8 << pad) - 1;
        }
        o.extend_from_slice(&data);
        o.extend_from_slice(&[0xff, 0xd9]);
        o
    }

    #[test]
    fn malformed_images_name_the_field() {
        let cases = [
            (image("rgb8", 4, 4, 12, 47), "data too short"),
            (image("rgb8", 4, 4, 11, 100), "step = 11"),
            (image("yuv9", 4, 4, 12, 48), "encoding `yuv9`"),
            (image("rgb8", 0, 4, 12, 48), "width = 0"),
            (image("16UC1", 4, 4, 8, 32), "encoding `16UC1`"),
        ];
        for (m, want) in cases {
            let r = reason(colour_image(&m));
            assert!(r.contains(want), "{r}");
        }
        assert!(depth_image(&image("16UC1", 4, 4, 8, 32)).is_none());
        assert!(depth_image(&image("32FC1", 2, 2, 8, 16)).is_none());
        let r = reason(depth_image(&image("16UC1", 4, 4, 8, 31)).unwrap());
        assert!(
            r.contains("depth image") && r.contains("data too short"),
            "{r}"
        );
        let r = reason(depth_image(&image("rgb8", 4, 4, 12, 48)).unwrap());
        assert!(r.contains("encoding `rgb8`"), "{r}");
        // compressed: empty, unknown format, corrupt payload, depth format on the colour topic
        let c = |format: &str, data: Vec<u8>| {
            reason(compressed(&CompressedImage {
                format: format.into(),
                data,
                ..Default::default()
            }))
        };
        let r = c("jpeg", vec![]);
        assert!(r.contains("compressed colour image"), "{r}");
        let r = c("tiff", vec![1, 2, 3]);
        assert!(r.contains("format") && r.contains("tiff"), "{r}");
        let r = c("png", vec![0x89, b'P', b'N', b'G', 1, 2, 3]);
        assert!(r.contains("corrupt png"), "{r}");
        let mut j = jpeg_bytes(16, 8);
        j.truncate(30);
        let r = c("jpeg", j);
        assert!(r.contains("jpeg"), "{r}");
        let r = c("16UC1; compressedDepth", vec![0; 20]);
        assert!(r.contains("compressed colour image"), "{r}");
        assert!(
            compressed_depth(&CompressedImage {
                format: "16UC1; compressedDepth".into(),
                data: vec![0; 5],
                ..Default::default()
            })
            .is_some()
        );
    }
}
