//! The Leo's sensors as ste-msgs messages: YDLIDAR G6 scan, RealSense D435-like colour and
//! aligned depth with `camera_info`, wheel odometry with configurable drift, `/tf` and
//! `/tf_static`.
//!
//! Colour comes from a ray caster over the 2-D world: one ray per image column finds every box
//! face it crosses (sorted by distance); each pixel of the column takes the first face whose height
//! range contains the pixel ray's height there, else the floor or the ceiling. Faces are textured
//! with real photographs (`textures/`) tinted per surface; brightness falls with distance and
//! scales with the variant's lighting. Depth is the optical-axis distance of the same hit, in mm.
//!
//! # Does not
//! - render the tops of boxes lower than the camera (none in the office world), shadows or
//!   reflections; the scan is taken from one pose per sweep (no motion skew).

use ste_msgs::builtin_interfaces::Time;
use ste_msgs::geometry_msgs::{
    Point, Pose, PoseWithCovariance, Quaternion, Transform, TransformStamped, Twist,
    TwistWithCovariance, Vector3,
};
use ste_msgs::nav_msgs::Odometry;
use ste_msgs::sensor_msgs::{CameraInfo, Image, LaserScan, RegionOfInterest};
use ste_msgs::std_msgs::Header;
use ste_msgs::tf2_msgs::TFMessage;

use crate::rng::Rng;
use crate::robot::{BASE_LINK_Z, BaseState, CAMERA_XYZ, LASER_XYZ};
use crate::texture::Texture;
use crate::world::{Kind, P2, World};

/// Wall-clock time of every run's t = 0: 2026-01-01T00:00:00Z in ns since the Unix epoch (as the
/// bundled office bag).
pub const EPOCH_NS: i64 = 1_767_225_600_000_000_000;

/// Frame names.
pub mod frames {
    /// Map (world) frame.
    pub const MAP: &str = "map";
    /// Odometry frame.
    pub const ODOM: &str = "odom";
    /// Robot footprint.
    pub const BASE_FOOTPRINT: &str = "base_footprint";
    /// Robot body.
    pub const BASE_LINK: &str = "base_link";
    /// LiDAR.
    pub const LASER: &str = "laser_frame";
    /// Camera body (RealSense `camera_link`).
    pub const CAMERA_LINK: &str = "camera_link";
    /// Colour sensor.
    pub const COLOR: &str = "camera_color_frame";
    /// Colour optical frame (z forward, x right, y down); aligned depth uses it too.
    pub const COLOR_OPTICAL: &str = "camera_color_optical_frame";
}

/// A ROS time from sim time (ns since the run's start).
pub fn stamp(t_ns: i64) -> Time {
    Time::from_nanos(EPOCH_NS + t_ns)
}

fn header(t_ns: i64, frame: &str) -> Header {
    Header {
        stamp: stamp(t_ns),
        frame_id: frame.into(),
    }
}

/// The LiDAR.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LidarSpec {
    /// First beam, rad.
    pub angle_min: f64,
    /// Last beam, rad.
    pub angle_max: f64,
    /// Beams.
    pub beams: usize,
    /// Period, s.
    pub scan_time: f64,
    /// Shortest range, m.
    pub range_min: f64,
    /// Longest range, m.
    pub range_max: f64,
    /// Range noise σ, m.
    pub noise_sigma: f64,
}

impl Default for LidarSpec {
    /// YDLIDAR G6 as on the Leo: ±106° (±1.85 rad), 425 beams 0.5° apart, 10 Hz, 0.01–64 m,
    /// σ = 1 cm.
    fn default() -> Self {
        LidarSpec {
            angle_min: -1.85,
            angle_max: 1.85,
            beams: 425,
            scan_time: 0.1,
            range_min: 0.01,
            range_max: 64.0,
            noise_sigma: 0.01,
        }
    }
}

/// The nearest obstacle along a ray from `origin` (unit `dir`): distance and intensity.
pub fn cast(world: &World, origin: P2, dir: P2) -> Option<(f64, f32)> {
    let mut best: Option<(f64, f32)> = None;
    for o in &world.obstacles {
        if let Some((t, _)) = o.rect.ray_hit(origin, dir)
            && best.is_none_or(|b| t < b.0)
        {
            best = Some((t, o.intensity));
        }
    }
    best
}

/// Pose of a point mounted at (x, y) on the base at `s`, in the map frame.
pub fn mount(s: &BaseState, xy: [f64; 2]) -> P2 {
    let (sn, c) = s.yaw.sin_cos();
    [s.x + c * xy[0] - sn * xy[1], s.y + sn * xy[0] + c * xy[1]]
}

/// One scan at the base state `s`.
pub fn scan(world: &World, s: &BaseState, spec: &LidarSpec, rng: &mut Rng, t_ns: i64) -> LaserScan {
    let o = mount(s, [LASER_XYZ[0], LASER_XYZ[1]]);
    let inc = (spec.angle_max - spec.angle_min) / (spec.beams as f64 - 1.0);
    let mut ranges = Vec::with_capacity(spec.beams);
    let mut intensities = Vec::with_capacity(spec.beams);
    for i in 0..spec.beams {
        let a = s.yaw + spec.angle_min + i as f64 * inc;
        let hit = cast(world, o, [a.cos(), a.sin()]);
        match hit {
            Some((d, int)) => {
                let r = ((d + spec.noise_sigma * rng.normal()) * 1000.0).round() / 1000.0;
                if r > spec.range_max {
                    ranges.push(f32::INFINITY);
                    intensities.push(0.0);
                } else {
                    ranges.push(r.max(spec.range_min) as f32);
                    intensities.push(int);
                }
            }
            None => {
                ranges.push(f32::INFINITY);
                intensities.push(0.0);
            }
        }
    }
    LaserScan {
        header: header(t_ns, frames::LASER),
        angle_min: spec.angle_min as f32,
        angle_max: spec.angle_max as f32,
        angle_increment: inc as f32,
        time_increment: (spec.scan_time / 720.0) as f32,
        scan_time: spec.scan_time as f32,
        range_min: spec.range_min as f32,
        range_max: spec.range_max as f32,
        ranges,
        intensities,
    }
}

/// The colour camera (and the depth aligned to it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraSpec {
    /// Width, px.
    pub width: usize,
    /// Height, px.
    pub height: usize,
    /// Focal length x, px.
    pub fx: f64,
    /// Focal length y, px.
    pub fy: f64,
    /// Principal point x, px.
    pub cx: f64,
    /// Principal point y, px.
    pub cy: f64,
    /// Depth beyond this is 0 (no data), m.
    pub depth_max: f64,
    /// Depth nearer than this is 0, m.
    pub depth_min: f64,
}

impl Default for CameraSpec {
    /// D435 colour at 640×480: fx = fy = 615 px (≈ 55° × 43° field of view), centred; depth
    /// 0.28–10 m.
    fn default() -> Self {
        CameraSpec {
            width: 640,
            height: 480,
            fx: 615.0,
            fy: 615.0,
            cx: 319.5,
            cy: 239.5,
            depth_max: 10.0,
            depth_min: 0.28,
        }
    }
}

impl CameraSpec {
    /// `camera_info` for both colour and aligned depth (plumb_bob, no distortion).
    pub fn info(&self, t_ns: i64) -> CameraInfo {
        CameraInfo {
            header: header(t_ns, frames::COLOR_OPTICAL),
            height: self.height as u32,
            width: self.width as u32,
            distortion_model: "plumb_bob".into(),
            d: vec![0.0; 5],
            k: [self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: [
                self.fx, 0.0, self.cx, 0.0, 0.0, self.fy, self.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
            ],
            binning_x: 0,
            binning_y: 0,
            roi: RegionOfInterest::default(),
        }
    }
}

/// Camera height above the floor, m.
pub const CAMERA_Z: f64 = BASE_LINK_Z + CAMERA_XYZ[2];

/// The ray caster.
#[derive(Debug, Clone)]
pub struct Renderer {
    textures: Vec<Texture>,
    floor_tex: usize,
    /// Room index per 0.1 m floor cell (for the floor tint).
    rooms: Vec<u16>,
    rooms_w: usize,
    rooms_h: usize,
    origin: P2,
}

/// One rendered frame: RGB8 and 16UC1 millimetres, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// `width × height × 3` bytes.
    pub rgb: Vec<u8>,
    /// `width × height` depths, mm (0 = no data).
    pub depth_mm: Vec<u16>,
}

const ROOM_CELL: f64 = 0.1;

impl Renderer {
    /// A renderer for `world`.
    pub fn new(world: &World) -> Renderer {
        let origin = world.min;
        let rooms_w = ((world.max[0] - world.min[0]) / ROOM_CELL).ceil() as usize + 1;
        let rooms_h = ((world.max[1] - world.min[1]) / ROOM_CELL).ceil() as usize + 1;
        let mut rooms = vec![u16::MAX; rooms_w * rooms_h];
        for j in 0..rooms_h {
            for i in 0..rooms_w {
                let p = [
                    origin[0] + (i as f64 + 0.5) * ROOM_CELL,
                    origin[1] + (j as f64 + 0.5) * ROOM_CELL,
                ];
                if let Some(r) = world.room_at(p) {
                    rooms[j * rooms_w + i] = r as u16;
                }
            }
        }
        Renderer {
            textures: crate::texture::all(),
            floor_tex: crate::texture::index_of("floor"),
            rooms,
            rooms_w,
            rooms_h,
            origin,
        }
    }

    fn floor_tint(&self, world: &World, p: P2) -> [f32; 3] {
        let i = ((p[0] - self.origin[0]) / ROOM_CELL).floor();
        let j = ((p[1] - self.origin[1]) / ROOM_CELL).floor();
        if i >= 0.0 && j >= 0.0 && (i as usize) < self.rooms_w && (j as usize) < self.rooms_h {
            let r = self.rooms[j as usize * self.rooms_w + i as usize];
            if let Some(room) = world.rooms.get(r as usize) {
                return room.floor;
            }
        }
        [0.5, 0.5, 0.5]
    }

    /// Render the camera at base state `s`.
    pub fn render(&self, world: &World, s: &BaseState, cam: &CameraSpec) -> Frame {
        let (w, h) = (cam.width, cam.height);
        let mut rgb = vec![0u8; w * h * 3];
        let mut depth_mm = vec![0u16; w * h];
        let o = mount(s, [CAMERA_XYZ[0], CAMERA_XYZ[1]]);
        let (sn, cs) = s.yaw.sin_cos();
        let light = world.lighting as f32;
        let ceiling = world.wall_height;
        let mut hits: Vec<(f64, usize, f64)> = Vec::with_capacity(32);
        for u in 0..w {
            let xn = (u as f64 + 0.5 - cam.cx) / cam.fx;
            // optical x is to the right: world direction = forward - xn · left
            let (dx, dy) = (cs + xn * sn, sn - xn * cs);
            let len = dx.hypot(dy);
            let dir = [dx / len, dy / len];
            let k = 1.0 / (1.0 + xn * xn).sqrt();
            hits.clear();
            for (i, ob) in world.obstacles.iter().enumerate() {
                if let Some((t, tu)) = ob.rect.ray_hit(o, dir) {
                    hits.push((t, i, tu));
                }
            }
            hits.sort_by(|a, b| a.0.total_cmp(&b.0));
            if let Some(first_full) = hits
                .iter()
                .position(|&(_, i, _)| world.obstacles[i].height >= ceiling)
            {
                hits.truncate(first_full + 1);
            }
            for v in 0..h {
                let yn = (v as f64 + 0.5 - cam.cy) / cam.fy;
                let slope = -yn * k; // height change per metre of horizontal travel
                let t_floor = if slope < 0.0 {
                    CAMERA_Z / -slope
                } else {
                    f64::INFINITY
                };
                let t_ceil = if slope > 0.0 {
                    (ceiling - CAMERA_Z) / slope
                } else {
                    f64::INFINITY
                };
                let t_plane = t_floor.min(t_ceil);
                let mut color = None;
                let mut t_hit = t_plane;
                for &(t, i, tu) in &hits {
                    if t > t_plane {
                        break;
                    }
                    let z = CAMERA_Z + slope * t;
                    let ob = &world.obstacles[i];
                    if z >= 0.0 && z <= ob.height {
                        let tex = &self.textures[ob.look.texture];
                        let (su, sv) = match ob.kind {
                            Kind::Wall => (100.0, 100.0),
                            _ => {
                                let span = ob.rect.half[0].max(ob.rect.half[1]) * 2.0;
                                let s = tex.width as f64 / span.max(0.2);
                                (s, tex.height as f64 / ob.height.max(0.2))
                            }
                        };
                        let texel = tex.sample(tu * su, (ob.height - z) * sv);
                        let tint = ob.look.color;
                        color = Some([
                            texel[0] * (0.35 + 0.9 * tint[0]),
                            texel[1] * (0.35 + 0.9 * tint[1]),
                            texel[2] * (0.35 + 0.9 * tint[2]),
                        ]);
                        t_hit = t;
                        break;
                    }
                }
                let c = match color {
                    Some(c) => c,
                    None if t_plane.is_finite() && t_floor <= t_ceil => {
                        let p = [o[0] + dir[0] * t_floor, o[1] + dir[1] * t_floor];
                        let tint = self.floor_tint(world, p);
                        let tex = &self.textures[self.floor_tex];
                        let texel = tex.sample(p[0] * 128.0, p[1] * 96.0);
                        [
                            texel[0] * 1.3 * tint[0],
                            texel[1] * 1.3 * tint[1],
                            texel[2] * 1.3 * tint[2],
                        ]
                    }
                    None => [0.92, 0.92, 0.9],
                };
                let shade = light / (1.0 + 0.06 * t_hit.min(50.0) as f32);
                let px = (v * w + u) * 3;
                for ch in 0..3 {
                    rgb[px + ch] = (c[ch] * shade * 255.0).clamp(0.0, 255.0) as u8;
                }
                let z = t_hit * k;
                if z.is_finite() && z >= cam.depth_min && z <= cam.depth_max {
                    depth_mm[v * w + u] = (z * 1000.0).round() as u16;
                }
            }
        }
        Frame { rgb, depth_mm }
    }
}

/// The frame as `sensor_msgs/Image` messages: (colour rgb8, aligned depth 16UC1).
pub fn images(frame: &Frame, cam: &CameraSpec, t_ns: i64) -> (Image, Image) {
    let color = Image {
        header: header(t_ns, frames::COLOR_OPTICAL),
        height: cam.height as u32,
        width: cam.width as u32,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: (cam.width * 3) as u32,
        data: frame.rgb.clone(),
    };
    let mut d = Vec::with_capacity(frame.depth_mm.len() * 2);
    for v in &frame.depth_mm {
        d.extend_from_slice(&v.to_le_bytes());
    }
    let depth = Image {
        header: header(t_ns, frames::COLOR_OPTICAL),
        height: cam.height as u32,
        width: cam.width as u32,
        encoding: "16UC1".into(),
        is_bigendian: 0,
        step: (cam.width * 2) as u32,
        data: d,
    };
    (color, depth)
}

/// Odometry error model: the measured speeds are scaled and the yaw rate biased.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Drift {
    /// Relative error of the measured forward speed (0.01 = 1 % long).
    pub linear_scale: f64,
    /// Relative error of the measured turn rate.
    pub angular_scale: f64,
    /// Yaw-rate bias, rad/s.
    pub yaw_rate_bias: f64,
    /// σ of white noise on the measured forward speed, m/s.
    pub linear_noise: f64,
    /// σ of white noise on the measured turn rate, rad/s.
    pub angular_noise: f64,
}

/// Wheel odometry: integrates the measured speeds from the true start pose (so `map` → `odom` is
/// the identity until drift sets in).
#[derive(Debug, Clone)]
pub struct OdomModel {
    /// Pose in the odom frame: x, y, yaw.
    pub pose: [f64; 3],
    /// Measured speeds.
    pub twist: (f64, f64),
    /// Error model.
    pub drift: Drift,
    rng: Rng,
}

impl OdomModel {
    /// Odometry starting at `start`.
    pub fn new(start: [f64; 3], drift: Drift, seed: u64) -> OdomModel {
        OdomModel {
            pose: start,
            twist: (0.0, 0.0),
            drift,
            rng: Rng::stream(seed, "odometry"),
        }
    }

    /// Integrate one step of the true speeds.
    pub fn step(&mut self, s: &BaseState, dt: f64) {
        let d = self.drift;
        let mut v = s.v * (1.0 + d.linear_scale);
        let mut w = s.w * (1.0 + d.angular_scale);
        if s.v != 0.0 || s.w != 0.0 {
            w += d.yaw_rate_bias;
            if d.linear_noise > 0.0 {
                v += d.linear_noise * self.rng.normal();
            }
            if d.angular_noise > 0.0 {
                w += d.angular_noise * self.rng.normal();
            }
        }
        let yaw = self.pose[2] + w * dt / 2.0;
        self.pose[0] += v * dt * yaw.cos();
        self.pose[1] += v * dt * yaw.sin();
        self.pose[2] = crate::robot::wrap(self.pose[2] + w * dt);
        self.twist = (v, w);
    }

    /// `/odom` (`odom` → `base_footprint`).
    pub fn message(&self, t_ns: i64) -> Odometry {
        let mut pc = [0.0; 36];
        let mut tc = [0.0; 36];
        for (i, v) in [1e-3, 1e-3, 1e6, 1e6, 1e6, 1e-2].into_iter().enumerate() {
            pc[i * 7] = v;
            tc[i * 7] = v;
        }
        Odometry {
            header: header(t_ns, frames::ODOM),
            child_frame_id: frames::BASE_FOOTPRINT.into(),
            pose: PoseWithCovariance {
                pose: Pose {
                    position: Point {
                        x: self.pose[0],
                        y: self.pose[1],
                        z: 0.0,
                    },
                    orientation: Quaternion::from_yaw(self.pose[2]),
                },
                covariance: pc,
            },
            twist: TwistWithCovariance {
                twist: Twist {
                    linear: Vector3 {
                        x: self.twist.0,
                        y: 0.0,
                        z: 0.0,
                    },
                    angular: Vector3 {
                        x: 0.0,
                        y: 0.0,
                        z: self.twist.1,
                    },
                },
                covariance: tc,
            },
        }
    }

    /// `/tf`: `odom` → `base_footprint` and the localisation correction `map` → `odom` (from the
    /// true pose `s`, as a perfect localiser would publish it).
    pub fn tf(&self, s: &BaseState, t_ns: i64) -> TFMessage {
        // map->odom = map->base * inv(odom->base)
        let [ox, oy, oyaw] = self.pose;
        let dyaw = crate::robot::wrap(s.yaw - oyaw);
        let (sn, c) = dyaw.sin_cos();
        let tx = s.x - (c * ox - sn * oy);
        let ty = s.y - (sn * ox + c * oy);
        TFMessage {
            transforms: vec![
                transform(
                    t_ns,
                    frames::MAP,
                    frames::ODOM,
                    [tx, ty, 0.0],
                    Quaternion::from_yaw(dyaw),
                ),
                transform(
                    t_ns,
                    frames::ODOM,
                    frames::BASE_FOOTPRINT,
                    [ox, oy, 0.0],
                    Quaternion::from_yaw(oyaw),
                ),
            ],
        }
    }
}

fn transform(
    t_ns: i64,
    parent: &str,
    child: &str,
    xyz: [f64; 3],
    q: Quaternion,
) -> TransformStamped {
    TransformStamped {
        header: header(t_ns, parent),
        child_frame_id: child.into(),
        transform: Transform {
            translation: Vector3 {
                x: xyz[0],
                y: xyz[1],
                z: xyz[2],
            },
            rotation: q,
        },
    }
}

/// `/tf_static`: `base_footprint` → `base_link` → `laser_frame`, `camera_link` →
/// `camera_color_frame` → `camera_color_optical_frame` (the RealSense driver's names).
pub fn tf_static(t_ns: i64) -> TFMessage {
    let id = Quaternion::default();
    // optical: z forward, x right, y down = rotate (-90° about z) then (-90° about x)
    let optical = Quaternion {
        x: -0.5,
        y: 0.5,
        z: -0.5,
        w: 0.5,
    };
    TFMessage {
        transforms: vec![
            transform(
                t_ns,
                frames::BASE_FOOTPRINT,
                frames::BASE_LINK,
                [0.0, 0.0, BASE_LINK_Z],
                id,
            ),
            transform(t_ns, frames::BASE_LINK, frames::LASER, LASER_XYZ, id),
            transform(t_ns, frames::BASE_LINK, frames::CAMERA_LINK, CAMERA_XYZ, id),
            transform(t_ns, frames::CAMERA_LINK, frames::COLOR, [0.0; 3], id),
            transform(
                t_ns,
                frames::COLOR,
                frames::COLOR_OPTICAL,
                [0.0; 3],
                optical,
            ),
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scan_sees_the_wall_ahead() {
        let w = World::office();
        // In the corridor at (12, 6) facing +x: the east wall face is at x = 19.95.
        let s = BaseState {
            x: 12.0,
            y: 6.0,
            ..Default::default()
        };
        let mut rng = Rng::new(1);
        let m = scan(&w, &s, &LidarSpec::default(), &mut rng, 0);
        assert_eq!(m.ranges.len(), 425);
        let mid = m.ranges[212];
        let want = 19.95 - 12.0 - LASER_XYZ[0];
        assert!((f64::from(mid) - want).abs() < 0.05, "{mid} vs {want}");
        // Straight left (+90°): the corridor's north wall face at y = 6.95.
        let left = ((std::f64::consts::FRAC_PI_2 + 1.85) / (3.7 / 424.0)).round() as usize;
        let want = 6.95 - 6.0 + LASER_XYZ[1];
        assert!(
            (f64::from(m.ranges[left]) - want).abs() < 0.05,
            "{}",
            m.ranges[left]
        );
    }

    #[test]
    fn depth_is_optical_distance() {
        let w = World::office();
        let s = BaseState {
            x: 10.0,
            y: 6.0,
            ..Default::default()
        };
        let cam = CameraSpec::default();
        let f = Renderer::new(&w).render(&w, &s, &cam);
        // The centre pixel looks along +x at the camera's height: the east wall, 19.95 - (10 + 0.332).
        let want = (19.95 - 10.0 - CAMERA_XYZ[0]) * 1000.0;
        let c = f.depth_mm[240 * 640 + 320];
        assert!((f64::from(c) - want).abs() < 10.0, "{c} vs {want}");
        // A lower row sees the floor: depth z = CAMERA_Z · fy / (v + 0.5 - cy).
        let v = 440usize;
        let want = CAMERA_Z * cam.fy / (v as f64 + 0.5 - cam.cy) * 1000.0;
        let got = f.depth_mm[v * 640 + 320];
        assert!((f64::from(got) - want).abs() < 2.0, "{got} vs {want}");
        // Not a flat image.
        let mean = f.rgb.iter().map(|&b| f64::from(b)).sum::<f64>() / f.rgb.len() as f64;
        let var = f
            .rgb
            .iter()
            .map(|&b| (f64::from(b) - mean).powi(2))
            .sum::<f64>()
            / f.rgb.len() as f64;
        assert!(var > 100.0, "{var}");
    }

    #[test]
    fn drift_moves_odom_away_from_truth() {
        let s = BaseState {
            v: 0.2,
            ..Default::default()
        };
        let mut exact = OdomModel::new([0.0; 3], Drift::default(), 1);
        let mut drifting = OdomModel::new(
            [0.0; 3],
            Drift {
                linear_scale: 0.05,
                ..Default::default()
            },
            1,
        );
        for _ in 0..1000 {
            exact.step(&s, 0.01);
            drifting.step(&s, 0.01);
        }
        assert!((exact.pose[0] - 2.0).abs() < 1e-9);
        assert!((drifting.pose[0] - 2.1).abs() < 1e-9);
        // map->odom corrects it back to the truth (x = 2.0)
        let truth = BaseState { x: 2.0, ..s };
        let tf = drifting.tf(&truth, 0);
        assert!((tf.transforms[0].transform.translation.x + 0.1).abs() < 1e-9);
    }
}
