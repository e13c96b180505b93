//! `sensor_msgs/CameraInfo` camera models (`plumb_bob`, `rational_polynomial`, `equidistant`),
//! undistortion by iterative inverse, and depth back-projection into the optical frame and, via
//! ste-tf, into `base_footprint`.
//!
//! Conventions as ROS/OpenCV: pixel `(u, v)` is column/row with pixel centres at integers;
//! normalised coordinates `x = (u − cx) / fx`; a depth pixel's value is the optical-axis `z`
//! (what RealSense and depth_image_proc publish), so the point is `(x·z, y·z, z)` in the image's
//! optical frame (`header.frame_id`: z forward, x right, y down).

use nalgebra::{Isometry3, Point3};
use ste_msgs::sensor_msgs::CameraInfo;
use ste_tf::{Stamp, TfBuffer};

use crate::error::DecodeError;
use crate::image::DepthImage;

/// Lens distortion of a camera model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Distortion {
    /// A pinhole without distortion (rectified images, or an all-zero `d`).
    None,
    /// `plumb_bob`: OpenCV's 5-coefficient Brown–Conrady, `[k1, k2, p1, p2, k3]`.
    PlumbBob([f64; 5]),
    /// `rational_polynomial`: `[k1, k2, p1, p2, k3, k4, k5, k6]`.
    RationalPolynomial([f64; 8]),
    /// `equidistant`: OpenCV's fisheye model, `[k1, k2, k3, k4]`.
    Equidistant([f64; 4]),
}

/// Which intrinsics of a CameraInfo the image uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rectification {
    /// A raw image (`image_raw`): intrinsics `k` and distortion `d`.
    Raw,
    /// A rectified image (`image_rect*`, or aligned depth): the projection `p`, no distortion
    /// (image_geometry's convention for rectified images).
    Rectified,
}

/// A camera model from a CameraInfo.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraModel {
    /// Image width the model is for.
    pub width: u32,
    /// Image height the model is for.
    pub height: u32,
    /// Focal length x (px).
    pub fx: f64,
    /// Focal length y (px).
    pub fy: f64,
    /// Principal point x (px).
    pub cx: f64,
    /// Principal point y (px).
    pub cy: f64,
    /// Lens distortion.
    pub distortion: Distortion,
    /// The optical frame (`header.frame_id`).
    pub frame_id: String,
}

fn bad(field: &'static str, why: impl Into<String>) -> DecodeError {
    DecodeError::BadCameraInfo {
        field,
        why: why.into(),
    }
}

fn padded<const N: usize>(d: &[f64], model: &str) -> Result<[f64; N], DecodeError> {
    if d.len() > N {
        return Err(bad(
            "d",
            format!("{model} takes at most {N} coefficients, got {}", d.len()),
        ));
    }
    let mut out = [0.0; N];
    out[..d.len()].copy_from_slice(d);
    Ok(out)
}

impl CameraModel {
    /// The model of `info` for an image of the given kind. Errors name the CameraInfo field.
    pub fn from_camera_info(info: &CameraInfo, rect: Rectification) -> Result<Self, DecodeError> {
        if info.width == 0 {
            return Err(bad("width", "is 0"));
        }
        if info.height == 0 {
            return Err(bad("height", "is 0"));
        }
        let (fx, fy, cx, cy, names) = match rect {
            Rectification::Raw => (
                info.k[0],
                info.k[4],
                info.k[2],
                info.k[5],
                ["k[0]", "k[4]", "k[2]", "k[5]"],
            ),
            Rectification::Rectified => (
                info.p[0],
                info.p[5],
                info.p[2],
                info.p[6],
                ["p[0]", "p[5]", "p[2]", "p[6]"],
            ),
        };
        for (v, name, focal) in [
            (fx, names[0], true),
            (fy, names[1], true),
            (cx, names[2], false),
            (cy, names[3], false),
        ] {
            if !v.is_finite() {
                return Err(bad(name, format!("is {v}")));
            }
            if focal && v.abs() < 1e-9 {
                return Err(bad(name, "focal length is zero"));
            }
        }
        if let Some(v) = info.d.iter().find(|v| !v.is_finite()) {
            return Err(bad("d", format!("has a non-finite coefficient {v}")));
        }
        let distortion = if rect == Rectification::Rectified || info.d.iter().all(|&v| v == 0.0) {
            Distortion::None
        } else {
            match info.distortion_model.as_str() {
                "plumb_bob" => Distortion::PlumbBob(padded(&info.d, "plumb_bob")?),
                "rational_polynomial" => {
                    Distortion::RationalPolynomial(padded(&info.d, "rational_polynomial")?)
                }
                "equidistant" | "fisheye" => {
                    Distortion::Equidistant(padded(&info.d, "equidistant")?)
                }
                other => {
                    return Err(bad(
                        "distortion_model",
                        format!("`{other}` is not plumb_bob, rational_polynomial or equidistant"),
                    ));
                }
            }
        };
        Ok(CameraModel {
            width: info.width,
            height: info.height,
            fx,
            fy,
            cx,
            cy,
            distortion,
            frame_id: info.header.frame_id.trim_start_matches('/').to_string(),
        })
    }

    /// Applies the lens distortion to normalised coordinates. `None` behind an equidistant lens.
    pub fn distort(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        match self.distortion {
            Distortion::None => Some((x, y)),
            Distortion::PlumbBob([k1, k2, p1, p2, k3]) => {
                Some(brown(x, y, [k1, k2, k3, 0.0, 0.0, 0.0], p1, p2))
            }
            Distortion::RationalPolynomial([k1, k2, p1, p2, k3, k4, k5, k6]) => {
                Some(brown(x, y, [k1, k2, k3, k4, k5, k6], p1, p2))
            }
            Distortion::Equidistant(k) => {
                let r = (x * x + y * y).sqrt();
                if r < 1e-15 {
                    return Some((x, y));
                }
                let th = r.atan();
                let s = th * fisheye_poly(th, &k) / r;
                Some((x * s, y * s))
            }
        }
    }

    /// Inverse of [`CameraModel::distort`]: the normalised coordinates that distort to `(xd, yd)`.
    /// `None` where the iteration does not converge (far outside the calibrated field).
    pub fn undistort(&self, xd: f64, yd: f64) -> Option<(f64, f64)> {
        match self.distortion {
            Distortion::None => Some((xd, yd)),
            Distortion::Equidistant(k) => {
                let rd = (xd * xd + yd * yd).sqrt();
                if rd < 1e-15 {
                    return Some((xd, yd));
                }
                // Solve θ·poly(θ) = rd by Newton (as cv::fisheye::undistortPoints).
                let mut th = rd.min(std::f64::consts::FRAC_PI_2 - 1e-6);
                for _ in 0..50 {
                    let (th2, th4, th6, th8) = (th * th, th.powi(4), th.powi(6), th.powi(8));
                    let f = th * (1.0 + k[0] * th2 + k[1] * th4 + k[2] * th6 + k[3] * th8) - rd;
                    let df = 1.0
                        + 3.0 * k[0] * th2
                        + 5.0 * k[1] * th4
                        + 7.0 * k[2] * th6
                        + 9.0 * k[3] * th8;
                    if df.is_nan() || df.abs() <= 1e-12 {
                        return None;
                    }
                    let step = f / df;
                    th -= step;
                    if step.abs() < 1e-14 {
                        break;
                    }
                }
                if !th.is_finite() || th <= 0.0 || th >= std::f64::consts::FRAC_PI_2 {
                    return None;
                }
                let r = th.tan();
                let check = th * fisheye_poly(th, &k);
                if (check - rd).abs() > 1e-9 {
                    return None;
                }
                Some((xd * r / rd, yd * r / rd))
            }
            _ => {
                // Newton on distort(p) − pd with a central-difference Jacobian; starts at pd.
                let (mut x, mut y) = (xd, yd);
                for _ in 0..50 {
                    let (fx, fy) = self.distort(x, y)?;
                    let (ex, ey) = (fx - xd, fy - yd);
                    if ex.abs() < 1e-13 && ey.abs() < 1e-13 {
                        return Some((x, y));
                    }
                    let h = 1e-7;
                    let (ax, ay) = self.distort(x + h, y)?;
                    let (bx, by) = self.distort(x - h, y)?;
                    let (cx_, cy_) = self.distort(x, y + h)?;
                    let (dx, dy) = self.distort(x, y - h)?;
                    let (j11, j21) = ((ax - bx) / (2.0 * h), (ay - by) / (2.0 * h));
                    let (j12, j22) = ((cx_ - dx) / (2.0 * h), (cy_ - dy) / (2.0 * h));
                    let det = j11 * j22 - j12 * j21;
                    if !det.is_finite() || det.abs() <= 1e-12 {
                        return None;
                    }
                    x -= (j22 * ex - j12 * ey) / det;
                    y -= (-j21 * ex + j11 * ey) / det;
                    if !x.is_finite() || !y.is_finite() {
                        return None;
                    }
                }
                let (fx, fy) = self.distort(x, y)?;
                ((fx - xd).abs() < 1e-9 && (fy - yd).abs() < 1e-9).then_some((x, y))
            }
        }
    }

    /// Pixel → undistorted normalised coordinates (the ray `(x, y, 1)`).
    pub fn pixel_to_ray(&self, u: f64, v: f64) -> Option<(f64, f64)> {
        self.undistort((u - self.cx) / self.fx, (v - self.cy) / self.fy)
    }

    /// A point in the optical frame → pixel (with distortion). `None` behind the camera.
    pub fn project(&self, p: &Point3<f64>) -> Option<(f64, f64)> {
        if p.z.is_nan() || p.z <= 0.0 {
            return None;
        }
        let (xd, yd) = self.distort(p.x / p.z, p.y / p.z)?;
        Some((self.fx * xd + self.cx, self.fy * yd + self.cy))
    }

    /// Horizontal field of view (rad), from the undistorted rays of the image's side edges.
    pub fn horizontal_fov(&self) -> Option<f64> {
        let v = (f64::from(self.height) - 1.0) / 2.0;
        let (xl, _) = self.pixel_to_ray(-0.5, v)?;
        let (xr, _) = self.pixel_to_ray(f64::from(self.width) - 0.5, v)?;
        Some(xr.atan() - xl.atan())
    }
}

fn brown(x: f64, y: f64, k: [f64; 6], p1: f64, p2: f64) -> (f64, f64) {
    let r2 = x * x + y * y;
    let r4 = r2 * r2;
    let r6 = r4 * r2;
    let radial =
        (1.0 + k[0] * r2 + k[1] * r4 + k[2] * r6) / (1.0 + k[3] * r2 + k[4] * r4 + k[5] * r6);
    (
        x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
        y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
    )
}

fn fisheye_poly(th: f64, k: &[f64; 4]) -> f64 {
    let t2 = th * th;
    1.0 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3])))
}

/// The undistorted ray of every pixel of a camera model, computed once per CameraInfo.
#[derive(Debug, Clone, PartialEq)]
pub struct RayTable {
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// `(x, y)` normalised per pixel, row-major; NaN where undistortion failed.
    pub rays: Vec<[f32; 2]>,
    /// The optical frame.
    pub frame_id: String,
}

impl RayTable {
    /// Undistorts every pixel centre of `model`.
    pub fn new(model: &CameraModel) -> Self {
        let mut rays = Vec::with_capacity(model.width as usize * model.height as usize);
        for v in 0..model.height {
            for u in 0..model.width {
                rays.push(match model.pixel_to_ray(f64::from(u), f64::from(v)) {
                    Some((x, y)) => [x as f32, y as f32],
                    None => [f32::NAN, f32::NAN],
                });
            }
        }
        RayTable {
            width: model.width,
            height: model.height,
            rays,
            frame_id: model.frame_id.clone(),
        }
    }
}

/// A depth pixel back-projected: its pixel and its point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthPoint {
    /// Column.
    pub u: u32,
    /// Row.
    pub v: u32,
    /// The point (m), in the frame the call names.
    pub p: Point3<f32>,
}

/// Back-projects every `stride`-th valid depth pixel into the optical frame. Invalid depth
/// (NaN) and pixels whose ray failed are skipped, as are depths beyond `max_range` (m).
pub fn backproject(
    depth: &DepthImage,
    rays: &RayTable,
    stride: u32,
    max_range: f32,
) -> Result<Vec<DepthPoint>, DecodeError> {
    if depth.width != rays.width {
        return Err(DecodeError::CameraMismatch {
            field: "width",
            image: u64::from(depth.width),
            camera_info: u64::from(rays.width),
        });
    }
    if depth.height != rays.height {
        return Err(DecodeError::CameraMismatch {
            field: "height",
            image: u64::from(depth.height),
            camera_info: u64::from(rays.height),
        });
    }
    let stride = stride.max(1) as usize;
    let w = depth.width as usize;
    let mut out = Vec::new();
    for v in (0..depth.height as usize).step_by(stride) {
        for u in (0..w).step_by(stride) {
            let i = v * w + u;
            let z = depth.data[i];
            let [x, y] = rays.rays[i];
            if !(z.is_finite() && z > 0.0 && z <= max_range && x.is_finite() && y.is_finite()) {
                continue;
            }
            let p = Point3::new(x * z, y * z, z);
            // A ray far outside the image (a wild lens model) can overflow f32.
            if !(p.x.is_finite() && p.y.is_finite()) {
                continue;
            }
            out.push(DepthPoint {
                u: u as u32,
                v: v as u32,
                p,
            });
        }
    }
    Ok(out)
}

/// `T_target_optical` from the TF buffer at `stamp` (the camera mount is usually static).
pub fn camera_pose(
    tf: &TfBuffer,
    target: &str,
    optical_frame: &str,
    stamp: Stamp,
) -> Result<Isometry3<f64>, DecodeError> {
    tf.lookup(target, optical_frame, stamp)
        .map_err(|e| DecodeError::Transform {
            target: target.to_string(),
            source_frame: optical_frame.to_string(),
            detail: e.to_string(),
        })
}

/// Moves points (in place) by `T_target_optical`.
pub fn transform_points(points: &mut [DepthPoint], t: &Isometry3<f64>) {
    let t32: Isometry3<f32> = t.cast::<f32>();
    for p in points {
        p.p = t32 * p.p;
    }
}

/// The whole pipeline for one depth frame: back-project with `rays` (built from the depth
/// image's own CameraInfo, aligned or not) and move into `target` (e.g. `base_footprint`).
pub fn depth_to_frame(
    depth: &DepthImage,
    rays: &RayTable,
    tf: &TfBuffer,
    target: &str,
    stamp: Stamp,
    stride: u32,
    max_range: f32,
) -> Result<Vec<DepthPoint>, DecodeError> {
    let t = camera_pose(tf, target, &rays.frame_id, stamp)?;
    let mut pts = backproject(depth, rays, stride, max_range)?;
    transform_points(&mut pts, &t);
    Ok(pts)
}
