//! The simulated NXROBO Leo base: differential drive with the Leo's limits and accelerations
//! (DESIGN.md §1), its footprint, and contact checks against the world with parry3d.
//!
//! A step whose end pose would make the footprint touch an obstacle is not taken: the robot stays
//! where it was, its wheels stop, and a collision is counted when the contact starts (so a robot
//! pushing against a wall counts one collision, not one per step). Nothing is ever passed through:
//! a step moves at most 1.5 m/s × 10 ms = 15 mm, less than the thinnest obstacle.

use parry3d::math::{Pose, Vector};
use parry3d::query;
use parry3d::shape::Cuboid;

use crate::world::{P2, World};

/// Half length of the 0.704 m footprint, m.
pub const HALF_LENGTH: f64 = 0.352;
/// Half width of the 0.540 m footprint, m.
pub const HALF_WIDTH: f64 = 0.270;
/// `base_link` above `base_footprint`, m.
pub const BASE_LINK_Z: f64 = 0.0354;
/// `laser_frame` in `base_link`, m.
pub const LASER_XYZ: [f64; 3] = [0.285, -0.002, 0.195];
/// `camera_link` (D435) in `base_link`, m.
pub const CAMERA_XYZ: [f64; 3] = [0.332, 0.0, 0.198];
/// Wheel track, m.
pub const TRACK: f64 = 0.389;
/// Firmware wheel speed clamp, m/s.
pub const WHEEL_MAX: f64 = 1.5;
/// Contact tolerance, m: closer than this is touching.
pub const CONTACT_EPS: f64 = 1e-4;

/// Limits of the base's response to `/cmd_vel`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaseLimits {
    /// Largest |linear| speed, m/s.
    pub max_linear: f64,
    /// Largest |angular| speed, rad/s.
    pub max_angular: f64,
    /// Linear acceleration and deceleration, m/s².
    pub accel_linear: f64,
    /// Angular acceleration and deceleration, rad/s².
    pub accel_angular: f64,
}

impl Default for BaseLimits {
    /// The Leo's tuned limits: 0.26 m/s, 0.6 rad/s, 0.2 m/s², 0.2 rad/s² (the vendor's Nav2
    /// configuration; the gate assumes the same braking).
    fn default() -> Self {
        BaseLimits {
            max_linear: 0.26,
            max_angular: 0.6,
            accel_linear: 0.2,
            accel_angular: 0.2,
        }
    }
}

/// The base's true state in the map frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BaseState {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// Heading, rad.
    pub yaw: f64,
    /// Forward speed, m/s.
    pub v: f64,
    /// Turn rate, rad/s.
    pub w: f64,
}

fn approach(cur: f64, target: f64, rate: f64, dt: f64) -> f64 {
    let step = rate * dt;
    if (target - cur).abs() <= step {
        target
    } else if target > cur {
        cur + step
    } else {
        cur - step
    }
}

/// Footprint contact checker: the world's boxes as parry3d cuboids.
#[derive(Debug, Clone)]
pub struct Contact {
    boxes: Vec<(Pose, Cuboid, P2, f64)>,
    footprint: Cuboid,
}

fn pose(x: f64, y: f64, yaw: f64) -> Pose {
    Pose::new(
        Vector::new(x as f32, y as f32, 0.0),
        Vector::new(0.0, 0.0, yaw as f32),
    )
}

impl Contact {
    /// The checker of a world.
    pub fn new(world: &World) -> Contact {
        let boxes = world
            .obstacles
            .iter()
            .map(|o| {
                let r = o.rect;
                (
                    pose(r.center[0], r.center[1], r.yaw),
                    Cuboid::new(Vector::new(r.half[0] as f32, r.half[1] as f32, 1.0)),
                    r.center,
                    r.radius(),
                )
            })
            .collect();
        Contact {
            boxes,
            footprint: Cuboid::new(Vector::new(HALF_LENGTH as f32, HALF_WIDTH as f32, 1.0)),
        }
    }

    /// Smallest distance from the footprint at (x, y, yaw) to any obstacle, m (0 when touching
    /// or overlapping; capped at 1 m).
    pub fn distance(&self, x: f64, y: f64, yaw: f64) -> f64 {
        let fp = pose(x, y, yaw);
        let reach = HALF_LENGTH.hypot(HALF_WIDTH) + 1.0;
        let mut best: f64 = 1.0;
        for (p, c, center, radius) in &self.boxes {
            if (center[0] - x).hypot(center[1] - y) > reach + radius {
                continue;
            }
            let d =
                query::distance(&fp, &self.footprint, p, c).map_or(0.0, |s| f64::from(s.distance));
            best = best.min(d);
        }
        best.max(0.0)
    }

    /// True when the footprint at (x, y, yaw) touches an obstacle.
    pub fn touches(&self, x: f64, y: f64, yaw: f64) -> bool {
        self.distance(x, y, yaw) <= CONTACT_EPS
    }
}

/// The simulated base.
#[derive(Debug, Clone)]
pub struct Base {
    /// True state.
    pub state: BaseState,
    /// Limits.
    pub limits: BaseLimits,
    /// Commanded (linear, angular) from `/cmd_vel`.
    pub command: (f64, f64),
    /// Collisions counted (contact starts).
    pub collisions: u32,
    /// True while the footprint is held against an obstacle.
    pub in_contact: bool,
    contact: Contact,
}

impl Base {
    /// A base at rest at `pose` (x, y, yaw) in `world`.
    pub fn new(world: &World, pose: [f64; 3], limits: BaseLimits) -> Base {
        Base {
            state: BaseState {
                x: pose[0],
                y: pose[1],
                yaw: pose[2],
                v: 0.0,
                w: 0.0,
            },
            limits,
            command: (0.0, 0.0),
            collisions: 0,
            in_contact: false,
            contact: Contact::new(world),
        }
    }

    /// The contact checker.
    pub fn contact(&self) -> &Contact {
        &self.contact
    }

    /// Set the `/cmd_vel` command (non-finite values stop the base, as a driver would reject them).
    pub fn set_command(&mut self, linear: f64, angular: f64) {
        self.command = if linear.is_finite() && angular.is_finite() {
            (linear, angular)
        } else {
            (0.0, 0.0)
        };
    }

    /// Advance by `dt` s; returns the distance driven, m.
    pub fn step(&mut self, dt: f64) -> f64 {
        let l = self.limits;
        let mut tv = self.command.0.clamp(-l.max_linear, l.max_linear);
        let mut tw = self.command.1.clamp(-l.max_angular, l.max_angular);
        // The firmware clamps each wheel; scale both to keep the arc.
        let wheel = tv.abs() + tw.abs() * TRACK / 2.0;
        if wheel > WHEEL_MAX {
            tv *= WHEEL_MAX / wheel;
            tw *= WHEEL_MAX / wheel;
        }
        let s = &mut self.state;
        s.v = approach(s.v, tv, l.accel_linear, dt);
        s.w = approach(s.w, tw, l.accel_angular, dt);
        // Exact arc integration over the step.
        let (nx, ny, nyaw) = if s.w.abs() < 1e-9 {
            (
                s.x + s.v * dt * s.yaw.cos(),
                s.y + s.v * dt * s.yaw.sin(),
                s.yaw,
            )
        } else {
            let ny = s.yaw + s.w * dt;
            let r = s.v / s.w;
            (
                s.x + r * (ny.sin() - s.yaw.sin()),
                s.y - r * (ny.cos() - s.yaw.cos()),
                ny,
            )
        };
        if s.v == 0.0 && s.w == 0.0 {
            return 0.0;
        }
        if self.contact.touches(nx, ny, nyaw) {
            if !self.in_contact {
                self.collisions += 1;
                tracing::debug!(x = nx, y = ny, "collision");
            }
            self.in_contact = true;
            let s = &mut self.state;
            s.v = 0.0;
            s.w = 0.0;
            return 0.0;
        }
        // Contact ends once the footprint is 1 cm clear (creeping back onto the obstacle is the
        // same collision, not a new one).
        if self.in_contact && self.contact.distance(nx, ny, nyaw) > 0.01 {
            self.in_contact = false;
        }
        let d = (nx - s.x).hypot(ny - s.y);
        s.x = nx;
        s.y = ny;
        s.yaw = wrap(nyaw);
        d
    }
}

/// Angle wrapped to (-π, π].
pub fn wrap(a: f64) -> f64 {
    let mut a = a.rem_euclid(std::f64::consts::TAU);
    if a > std::f64::consts::PI {
        a -= std::f64::consts::TAU;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    fn world() -> World {
        World::parse(
            "name: t\nrooms:\n  - name: a\n    polygon: [[0,0],[10,0],[10,6],[0,6]]\nwalls:\n  - {from: [0,0], to: [10,0]}\n  - {from: [10,0], to: [10,6]}\n  - {from: [10,6], to: [0,6]}\n  - {from: [0,6], to: [0,0]}\n",
            "t.yaml",
        )
        .expect("world")
    }

    #[test]
    fn accelerates_to_the_limit() {
        let w = world();
        let mut b = Base::new(&w, [2.0, 3.0, 0.0], BaseLimits::default());
        b.set_command(1.0, 0.0);
        let mut d = 0.0;
        for _ in 0..100 {
            d += b.step(0.01);
        }
        // 1 s at 0.2 m/s²: v = 0.2, d = 0.1
        assert!((b.state.v - 0.2).abs() < 1e-9);
        assert!((d - 0.1).abs() < 2e-3, "{d}");
        for _ in 0..200 {
            b.step(0.01);
        }
        assert!((b.state.v - 0.26).abs() < 1e-9);
    }

    #[test]
    fn wall_stops_and_counts_once() {
        let w = world();
        // Facing the east wall (face at x = 9.95): the front edge reaches it at x = 9.598.
        let mut b = Base::new(&w, [9.0, 3.0, 0.0], BaseLimits::default());
        b.set_command(0.26, 0.0);
        for _ in 0..2000 {
            b.step(0.01);
        }
        assert_eq!(b.collisions, 1);
        assert!(b.in_contact);
        assert!(b.state.x + HALF_LENGTH <= 9.95 + 1e-3, "{}", b.state.x);
        assert!(b.state.x + HALF_LENGTH > 9.95 - 0.01, "{}", b.state.x);
        // Backing off and driving in again is a second collision.
        b.set_command(-0.2, 0.0);
        for _ in 0..300 {
            b.step(0.01);
        }
        assert!(!b.in_contact);
        b.set_command(0.2, 0.0);
        for _ in 0..1000 {
            b.step(0.01);
        }
        assert_eq!(b.collisions, 2);
    }

    #[test]
    fn contact_distance_matches_geometry() {
        let w = world();
        let c = Contact::new(&w);
        // footprint centre 1 m from the west wall face (x = 0.05), facing +x: gap = 1 - 0.352
        let d = c.distance(1.05, 3.0, 0.0);
        assert!((d - (1.0 - HALF_LENGTH)).abs() < 1e-3, "{d}");
        // turned 90°: gap = 1 - 0.27
        let d = c.distance(1.05, 3.0, std::f64::consts::FRAC_PI_2);
        assert!((d - (1.0 - HALF_WIDTH)).abs() < 1e-3, "{d}");
        assert!(c.touches(0.05 + HALF_LENGTH, 3.0, 0.0));
    }
}
