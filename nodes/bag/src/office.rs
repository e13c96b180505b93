//! A synthetic office run of a Leo-like robot: the 2D world, the robot's motion, and a ray-cast LiDAR.
//!
//! Everything here is plain data and pure functions of time (ns since the start of the run), so that
//! the generated bag (`bags/office/office.mcap`, written by [`crate::office_bag`]) is the same byte for
//! byte on every run and every machine: all trigonometry goes through the pure-Rust `libm` crate, and
//! the range noise comes from a fixed-seed SplitMix64 generator and the Irwin–Hall sum of 12 uniforms
//! (no transcendental functions).
//!
//! World frame = `odom` frame: its origin is the robot's start pose, x forward along the corridor.
//!
//! # Timeline (t in s since the start; see `bags/README.md`)
//! - 0–3: commanded 0.20 m/s forward along a clear corridor (nothing within 3 m ahead of the bumper).
//! - 3–8: a 0.40 × 0.40 m box stands in the path, its near face 0.60 m ahead of `base_footprint`
//!   (0.248 m ahead of the footprint's front edge) when it appears; `/cmd_vel_nav` keeps commanding
//!   0.20 m/s forward, but the recorded robot is held (a safety stop in the loop): it brakes at
//!   1.0 m/s² and stands still from 3.2 s, 0.58 m from the box.
//! - 8: the box is gone; 8–[`TURN_START_S`]: 0.26 m/s forward to the doorway.
//! - [`TURN_START_S`]–+π: turn left in place at 0.5 rad/s (90°).
//! - [`ENTER_START_S`]–[`STOP_S`]: 0.26 m/s forward through the 1.0 m doorway into the office.
//! - [`STOP_S`]–[`DURATION_S`]: zero commands, the robot stands.
//!
//! # Does not
//! - model wheel slip, the camera, or anything above or below the LiDAR's scan plane (desks show their
//!   legs only, as a 0.23 m high LiDAR sees them).

/// Nanoseconds per second.
pub const NS: u64 = 1_000_000_000;
/// Duration of the run in s.
pub const DURATION_S: f64 = 30.0;
/// Duration of the run in ns.
pub const DURATION_NS: u64 = 30 * NS;
/// Wall-clock time of the run's start: 2026-01-01T00:00:00Z, in ns since the Unix epoch.
pub const START_EPOCH_NS: u64 = 1_767_225_600 * NS;
/// Simulation step of the robot's motion, ns (1 kHz).
pub const STEP_NS: u64 = 1_000_000;

/// The box appears at this time, s.
pub const BOX_APPEAR_S: f64 = 3.0;
/// The box is gone from this time, s.
pub const BOX_GONE_S: f64 = 8.0;
/// Distance from `base_footprint` to the box's near face when it appears, m.
pub const BOX_AHEAD_M: f64 = 0.60;
/// Box side, m.
pub const BOX_SIZE_M: f64 = 0.40;
/// Start of the left turn at the doorway, s.
pub const TURN_START_S: f64 = 17.0;
/// Start of the drive through the doorway, s.
pub const ENTER_START_S: f64 = TURN_START_S + std::f64::consts::PI + 0.8;
/// From this time on, the commands are zero, s.
pub const STOP_S: f64 = 28.5;

/// Half length of the footprint (0.704 m, centred on `base_footprint`), m.
pub const FOOTPRINT_HALF_LENGTH_M: f64 = 0.352;
/// Half width of the footprint (0.540 m), m.
pub const FOOTPRINT_HALF_WIDTH_M: f64 = 0.270;
/// `base_link` above `base_footprint`, m.
pub const BASE_LINK_Z_M: f64 = 0.0354;
/// `laser_frame` origin in `base_link`, m (no rotation).
pub const LASER_XYZ_M: [f64; 3] = [0.285, -0.002, 0.195];

/// Limits of the simulated base's response to a command.
const ACCEL_LINEAR: f64 = 0.5; // m/s², speeding up
const DECEL_LINEAR: f64 = 1.0; // m/s², slowing down
const ACCEL_ANGULAR: f64 = 1.0; // rad/s², both ways

/// The LiDAR (a YDLIDAR G6 as configured on the Leo): what goes into every `LaserScan`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scanner {
    /// First beam, rad.
    pub angle_min: f64,
    /// Last beam, rad.
    pub angle_max: f64,
    /// Number of beams.
    pub beams: usize,
    /// Time between beams, s (720 samples per 0.1 s turn).
    pub time_increment: f64,
    /// Time between scans, s.
    pub scan_time: f64,
    /// Shortest reported range, m.
    pub range_min: f64,
    /// Longest reported range, m.
    pub range_max: f64,
    /// Standard deviation of the range noise, m.
    pub noise_sigma: f64,
    /// Ranges are rounded to this, m.
    pub resolution: f64,
}

impl Scanner {
    /// Angle between beams, rad.
    pub fn angle_increment(&self) -> f64 {
        (self.angle_max - self.angle_min) / (self.beams as f64 - 1.0)
    }
}

/// The office LiDAR: ±106° (−1.85..1.85 rad), 425 beams (0.49999° apart), 10 Hz, 0.01–64 m,
/// σ = 1 cm noise, 1 mm resolution.
pub const SCANNER: Scanner = Scanner {
    angle_min: -1.85,
    angle_max: 1.85,
    beams: 425,
    time_increment: 0.1 / 720.0,
    scan_time: 0.1,
    range_min: 0.01,
    range_max: 64.0,
    noise_sigma: 0.01,
    resolution: 0.001,
};

/// What an obstacle is made of; sets the returned intensity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Material {
    /// Painted walls.
    Wall,
    /// Desk legs, cabinets, the plant pot.
    Furniture,
    /// The cardboard box.
    Cardboard,
}

impl Material {
    /// Intensity reported for a hit.
    pub fn intensity(self) -> f32 {
        match self {
            Material::Wall => 1000.0,
            Material::Furniture => 600.0,
            Material::Cardboard => 800.0,
        }
    }
}

/// An axis-aligned rectangle in the world (odom) frame, m, present during `[from_ns, until_ns)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Block {
    /// Name, for the README and test messages.
    pub name: &'static str,
    /// Minimum corner (x, y), m.
    pub min: [f64; 2],
    /// Maximum corner (x, y), m.
    pub max: [f64; 2],
    /// Surface.
    pub material: Material,
    /// Present from this time, ns since the start.
    pub from_ns: u64,
    /// Gone from this time, ns since the start.
    pub until_ns: u64,
}

impl Block {
    const fn fixed(name: &'static str, min: [f64; 2], max: [f64; 2], material: Material) -> Self {
        Block {
            name,
            min,
            max,
            material,
            from_ns: 0,
            until_ns: u64::MAX,
        }
    }

    /// True when the block exists at `t_ns`.
    pub fn present(&self, t_ns: u64) -> bool {
        self.from_ns <= t_ns && t_ns < self.until_ns
    }

    /// Distance along the ray `origin + s·dir` (`dir` a unit vector) to this rectangle's boundary, if hit.
    fn ray_hit(&self, origin: [f64; 2], dir: [f64; 2]) -> Option<f64> {
        // Slab method; works from outside and from inside (then it returns the exit distance).
        let mut t_near = f64::NEG_INFINITY;
        let mut t_far = f64::INFINITY;
        for axis in 0..2 {
            if dir[axis].abs() < 1e-12 {
                if origin[axis] < self.min[axis] || origin[axis] > self.max[axis] {
                    return None;
                }
            } else {
                let a = (self.min[axis] - origin[axis]) / dir[axis];
                let b = (self.max[axis] - origin[axis]) / dir[axis];
                let (lo, hi) = if a < b { (a, b) } else { (b, a) };
                t_near = t_near.max(lo);
                t_far = t_far.min(hi);
            }
        }
        if t_near > t_far || t_far < 0.0 {
            None
        } else if t_near >= 0.0 {
            Some(t_near)
        } else {
            Some(t_far)
        }
    }
}

/// Room size (x, y), m: the outer walls' inner faces are at x = -2, x = 10, y = -1.5, y = 5.5.
pub const ROOM_MIN: [f64; 2] = [-2.0, -1.5];
/// See [`ROOM_MIN`].
pub const ROOM_MAX: [f64; 2] = [10.0, 5.5];
/// The wall between the corridor (y < 1.1) and the office (y > 1.2), with a doorway in it.
pub const DOORWAY_X: [f64; 2] = [2.4, 3.4];

/// The office's fixed obstacles (the outer room is handled separately, as the hull of everything).
pub fn fixed_blocks() -> Vec<Block> {
    let mut blocks = vec![
        Block::fixed(
            "corridor wall west of the doorway",
            [ROOM_MIN[0], 1.1],
            [DOORWAY_X[0], 1.2],
            Material::Wall,
        ),
        Block::fixed(
            "corridor wall east of the doorway",
            [DOORWAY_X[1], 1.1],
            [ROOM_MAX[0], 1.2],
            Material::Wall,
        ),
        Block::fixed(
            "plant pot in the corridor",
            [7.0, -1.5],
            [7.4, -1.1],
            Material::Furniture,
        ),
        Block::fixed("cabinet", [8.8, 4.9], [9.8, 5.5], Material::Furniture),
    ];
    // Desks: only their legs (5 cm square, 3 cm inset) are at the LiDAR's height.
    for (name, min, max) in [
        ("desk A", [-1.0, 4.3], [0.6, 5.1]),
        ("desk B", [1.4, 4.3], [3.0, 5.1]),
        ("desk C", [6.5, 2.6], [8.1, 3.4]),
    ] {
        for (fx, fy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            let x = if fx == 0 {
                min[0] + 0.03
            } else {
                max[0] - 0.08
            };
            let y = if fy == 0 {
                min[1] + 0.03
            } else {
                max[1] - 0.08
            };
            blocks.push(Block::fixed(
                name,
                [x, y],
                [x + 0.05, y + 0.05],
                Material::Furniture,
            ));
        }
    }
    blocks
}

/// The box of the 3–8 s phase, placed from the robot's pose when it appears.
pub fn box_block(trajectory: &Trajectory) -> Block {
    let appear_ns = (BOX_APPEAR_S * NS as f64) as u64;
    let at = trajectory.at(appear_ns);
    let near = at.x + BOX_AHEAD_M;
    let half = BOX_SIZE_M / 2.0;
    Block {
        name: "box",
        min: [near, at.y - half],
        max: [near + BOX_SIZE_M, at.y + half],
        material: Material::Cardboard,
        from_ns: appear_ns,
        until_ns: (BOX_GONE_S * NS as f64) as u64,
    }
}

/// The robot's state at one instant: `base_footprint` in `odom` and its velocity in `base_footprint`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct State {
    /// Position x, m.
    pub x: f64,
    /// Position y, m.
    pub y: f64,
    /// Heading, rad.
    pub yaw: f64,
    /// Forward speed, m/s.
    pub v: f64,
    /// Turn rate, rad/s.
    pub w: f64,
}

/// A velocity command (`geometry_msgs/Twist` linear.x and angular.z).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    /// Forward speed, m/s.
    pub v: f64,
    /// Turn rate, rad/s.
    pub w: f64,
}

/// What the navigator commands on `/cmd_vel_nav` at `t_ns` (ns since the start).
pub fn command_at(t_ns: u64) -> Command {
    let t = t_ns as f64 / NS as f64;
    if t < BOX_GONE_S {
        Command { v: 0.20, w: 0.0 }
    } else if t < TURN_START_S {
        Command { v: 0.26, w: 0.0 }
    } else if t < TURN_START_S + std::f64::consts::PI {
        Command { v: 0.0, w: 0.5 }
    } else if t < ENTER_START_S {
        Command { v: 0.0, w: 0.0 }
    } else if t < STOP_S {
        Command { v: 0.26, w: 0.0 }
    } else {
        Command::default()
    }
}

/// True while the recorded robot is held still by the safety stop (the box phase).
pub fn held_at(t_ns: u64) -> bool {
    let t = t_ns as f64 / NS as f64;
    (BOX_APPEAR_S..BOX_GONE_S).contains(&t)
}

/// The robot's motion, sampled every [`STEP_NS`] from 0 to [`DURATION_NS`] inclusive.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    states: Vec<State>,
}

fn approach(current: f64, target: f64, up: f64, down: f64, dt: f64) -> f64 {
    let speeding_up = target.abs() > current.abs() && target * current >= 0.0;
    let step = if speeding_up { up } else { down } * dt;
    if (target - current).abs() <= step {
        target
    } else if target > current {
        current + step
    } else {
        current - step
    }
}

impl Trajectory {
    /// Integrates the base's response to [`command_at`] (zero while [`held_at`]) with its
    /// acceleration limits, with explicit Euler steps of [`STEP_NS`].
    pub fn simulate() -> Self {
        let steps = (DURATION_NS / STEP_NS) as usize;
        let dt = STEP_NS as f64 / NS as f64;
        let mut states = Vec::with_capacity(steps + 1);
        let mut s = State::default();
        states.push(s);
        for k in 0..steps {
            let t_ns = k as u64 * STEP_NS;
            let cmd = if held_at(t_ns) {
                Command::default()
            } else {
                command_at(t_ns)
            };
            s.v = approach(s.v, cmd.v, ACCEL_LINEAR, DECEL_LINEAR, dt);
            s.w = approach(s.w, cmd.w, ACCEL_ANGULAR, ACCEL_ANGULAR, dt);
            s.x += s.v * libm::cos(s.yaw) * dt;
            s.y += s.v * libm::sin(s.yaw) * dt;
            s.yaw += s.w * dt;
            states.push(s);
        }
        Trajectory { states }
    }

    /// The state at `t_ns` (the last step at or before it; clamped to the run).
    pub fn at(&self, t_ns: u64) -> State {
        let k = ((t_ns / STEP_NS) as usize).min(self.states.len() - 1);
        self.states[k]
    }
}

/// SplitMix64: a tiny, fixed, portable pseudo-random generator.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Approximately standard normal (Irwin–Hall: the sum of 12 uniforms minus 6).
    pub fn normal(&mut self) -> f64 {
        (0..12).map(|_| self.uniform()).sum::<f64>() - 6.0
    }
}

/// One simulated scan: ranges and intensities, beam `i` at `angle_min + i·angle_increment`.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanSample {
    /// Time of the first beam, ns since the start.
    pub stamp_ns: u64,
    /// Ranges, m (`inf` where nothing is within `range_max`).
    pub ranges: Vec<f32>,
    /// Intensities (by material).
    pub intensities: Vec<f32>,
}

/// The world: fixed blocks, the box, the robot's trajectory.
#[derive(Debug, Clone)]
pub struct Office {
    /// Robot motion.
    pub trajectory: Trajectory,
    /// Every obstacle, the box included.
    pub blocks: Vec<Block>,
}

impl Office {
    /// Builds the world and runs the robot.
    pub fn new() -> Self {
        let trajectory = Trajectory::simulate();
        let mut blocks = fixed_blocks();
        blocks.push(box_block(&trajectory));
        Office { trajectory, blocks }
    }

    /// The `laser_frame` origin and heading in the world at `t_ns`.
    pub fn laser_pose(&self, t_ns: u64) -> (f64, f64, f64) {
        let s = self.trajectory.at(t_ns);
        let (sin, cos) = (libm::sin(s.yaw), libm::cos(s.yaw));
        let x = s.x + cos * LASER_XYZ_M[0] - sin * LASER_XYZ_M[1];
        let y = s.y + sin * LASER_XYZ_M[0] + cos * LASER_XYZ_M[1];
        (x, y, s.yaw)
    }

    /// The exact distance along a ray from `origin` at world angle `angle` at `t_ns`, and what it hits.
    pub fn cast(&self, origin: [f64; 2], angle: f64, t_ns: u64) -> (f64, Material) {
        let dir = [libm::cos(angle), libm::sin(angle)];
        // The outer room: the ray leaves it through its boundary.
        let room = Block::fixed("room", ROOM_MIN, ROOM_MAX, Material::Wall);
        let mut best = (
            room.ray_hit(origin, dir).unwrap_or(f64::INFINITY),
            Material::Wall,
        );
        for b in self.blocks.iter().filter(|b| b.present(t_ns)) {
            if let Some(d) = b.ray_hit(origin, dir)
                && d < best.0
            {
                best = (d, b.material);
            }
        }
        best
    }

    /// Scan number `index` (stamp `index · scan_time`), with each beam cast at its own time.
    pub fn scan(&self, index: u64) -> ScanSample {
        let sc = SCANNER;
        let stamp_ns = index * (sc.scan_time * NS as f64) as u64;
        let mut rng = SplitMix64::new(0x5EED_0FF1_CE00_0000 ^ index);
        let mut ranges = Vec::with_capacity(sc.beams);
        let mut intensities = Vec::with_capacity(sc.beams);
        for i in 0..sc.beams {
            let t_ns = stamp_ns + (i as f64 * sc.time_increment * NS as f64) as u64;
            let (x, y, yaw) = self.laser_pose(t_ns);
            let angle = yaw + sc.angle_min + i as f64 * sc.angle_increment();
            let (d, material) = self.cast([x, y], angle, t_ns);
            let noisy = d + sc.noise_sigma * rng.normal();
            let r = (noisy / sc.resolution).round() * sc.resolution;
            if r > sc.range_max {
                ranges.push(f32::INFINITY);
                intensities.push(0.0);
            } else {
                ranges.push(r.max(sc.range_min) as f32);
                intensities.push(material.intensity());
            }
        }
        ScanSample {
            stamp_ns,
            ranges,
            intensities,
        }
    }
}

impl Default for Office {
    fn default() -> Self {
        Office::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn secs(t: f64) -> u64 {
        (t * NS as f64) as u64
    }

    /// Smallest distance from the footprint rectangle to any corner of a block (and block corners to
    /// the footprint): a cheap separation check good enough for axis-aligned obstacles.
    fn footprint_intersects(s: &State, b: &Block) -> bool {
        // Sample the footprint's boundary and test containment in the (slightly inflated) block.
        let (sin, cos) = (libm::sin(s.yaw), libm::cos(s.yaw));
        let n = 40;
        for k in 0..=n {
            let u = -1.0 + 2.0 * k as f64 / n as f64;
            for (lx, ly) in [
                (u * FOOTPRINT_HALF_LENGTH_M, FOOTPRINT_HALF_WIDTH_M),
                (u * FOOTPRINT_HALF_LENGTH_M, -FOOTPRINT_HALF_WIDTH_M),
                (FOOTPRINT_HALF_LENGTH_M, u * FOOTPRINT_HALF_WIDTH_M),
                (-FOOTPRINT_HALF_LENGTH_M, u * FOOTPRINT_HALF_WIDTH_M),
            ] {
                let x = s.x + cos * lx - sin * ly;
                let y = s.y + sin * lx + cos * ly;
                let m = 0.05;
                if x > b.min[0] - m && x < b.max[0] + m && y > b.min[1] - m && y < b.max[1] + m {
                    return true;
                }
            }
        }
        false
    }

    #[test]
    fn robot_never_touches_anything() {
        let office = Office::new();
        for k in (0..=DURATION_NS).step_by(10_000_000) {
            let s = office.trajectory.at(k);
            for b in office.blocks.iter().filter(|b| b.present(k)) {
                assert!(
                    !footprint_intersects(&s, b),
                    "t={k} ns: footprint within 5 cm of {} at {s:?}",
                    b.name
                );
            }
            let (sin, cos) = (libm::sin(s.yaw).abs(), libm::cos(s.yaw).abs());
            let ex = cos * FOOTPRINT_HALF_LENGTH_M + sin * FOOTPRINT_HALF_WIDTH_M;
            let ey = sin * FOOTPRINT_HALF_LENGTH_M + cos * FOOTPRINT_HALF_WIDTH_M;
            assert!(
                s.x - ex > ROOM_MIN[0]
                    && s.x + ex < ROOM_MAX[0]
                    && s.y - ey > ROOM_MIN[1]
                    && s.y + ey < ROOM_MAX[1]
            );
        }
    }

    #[test]
    fn timeline_holds() {
        let office = Office::new();
        let tr = &office.trajectory;
        // Held still during the box phase after braking.
        let a = tr.at(secs(3.25));
        let b = tr.at(secs(7.99));
        assert_eq!(a.x, b.x);
        assert_eq!(a.v, 0.0);
        // Box ahead ~0.58 m of base_footprint while held.
        let bx = office
            .blocks
            .iter()
            .find(|b| b.name == "box")
            .expect("box exists");
        assert!(
            (bx.min[0] - a.x - 0.58).abs() < 0.005,
            "box gap {}",
            bx.min[0] - a.x
        );
        // The turn ends facing +y (within 1°) and the robot is inside the doorway's x range.
        let t = tr.at(secs(ENTER_START_S));
        assert!(
            (t.yaw - std::f64::consts::FRAC_PI_2).abs() < 0.0175,
            "yaw {}",
            t.yaw
        );
        assert!(
            t.x - FOOTPRINT_HALF_WIDTH_M > DOORWAY_X[0] + 0.1
                && t.x + FOOTPRINT_HALF_WIDTH_M < DOORWAY_X[1] - 0.1,
            "x {}",
            t.x
        );
        // It ends in the office, standing.
        let e = tr.at(DURATION_NS);
        assert!(
            e.y - FOOTPRINT_HALF_LENGTH_M > 1.2 && e.v == 0.0 && e.w == 0.0,
            "{e:?}"
        );
    }

    #[test]
    fn scans_see_the_box_only_while_it_is_there() {
        let office = Office::new();
        let sc = SCANNER;
        let ahead = |scan: &ScanSample| {
            // Beams within ±10° of straight ahead.
            (0..sc.beams)
                .filter(|&i| {
                    (sc.angle_min + i as f64 * sc.angle_increment()).abs() <= 10f64.to_radians()
                })
                .map(|i| scan.ranges[i])
                .fold(f32::INFINITY, f32::min)
        };
        for k in 0..30 {
            assert!(
                ahead(&office.scan(k)) > 3.0 + 0.352 - 0.285,
                "scan {k} not clear"
            );
        }
        for k in 32..80 {
            let r = ahead(&office.scan(k));
            assert!(
                (r - (0.58 - 0.285) as f32).abs() < 0.04,
                "scan {k}: box at {r}"
            );
        }
        assert!(ahead(&office.scan(80)) > 1.0);
    }

    #[test]
    fn scans_are_deterministic() {
        let a = Office::new().scan(42);
        let b = Office::new().scan(42);
        assert_eq!(a, b);
        assert_eq!(a.ranges.len(), SCANNER.beams);
        assert!((SCANNER.angle_increment().to_degrees() - 0.5).abs() < 1e-4);
    }
}
