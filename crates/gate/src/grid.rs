//! Rolling local occupancy grid built from LaserScans.
//!
//! Entry points: [`LocalGrid::new`], [`LocalGrid::update`], [`LocalGrid::occupied_points`],
//! [`LocalGrid::occupancy_data`].
//!
//! The window is a square of `size` m with cells of `resolution` m, axis-aligned in the odometry frame
//! and re-centred on the robot before every update (like a Nav2 rolling-window costmap), so cells never
//! rotate and motion between scans is compensated by the odometry pose alone. Each scan is applied in
//! two passes: first every beam with a return clears the cells it passes through (ray tracing, exclusive
//! of the hit cell), then every hit marks its cell occupied with the scan time. With `decay_time` > 0 an
//! occupied cell not re-hit for that long no longer counts (moving obstacles). Cells that a ray never
//! crossed stay unknown; unknown counts as free for the gate (the blind-sector rule covers the rear).

use crate::geom::{Pose2, Vec2};
use crate::scan::Scan;
use crate::time::Time;

const UNKNOWN: u8 = 0;
const FREE: u8 = 1;
const OCCUPIED: u8 = 2;

/// Grid settings (a view of the gate parameters).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridConfig {
    /// Cell edge, m (> 0).
    pub resolution: f64,
    /// Window edge, m (≥ resolution).
    pub size: f64,
    /// s; 0 disables decay.
    pub decay_time: f64,
    /// Mark hits below `range_min` as blocked (else drop them like Nav2).
    pub block_below_range_min: bool,
}

/// Counts of what one scan contributed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ScanStats {
    /// Beams with a hit in [range_min, range_max].
    pub hits: usize,
    /// Beams below range_min marked blocked.
    pub below_range_min: usize,
    /// Beams with no return (NaN, inf, 0, > range_max, or dropped below range_min).
    pub no_return: usize,
}

/// The rolling grid. Plain data: `Clone + Debug + PartialEq`.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalGrid {
    cfg: GridConfig,
    n: i64,
    /// Global cell index (floor(x / res)) of local cell (0, 0).
    origin: (i64, i64),
    cells: Vec<u8>,
    hit_ns: Vec<i64>,
    scratch_hits: Vec<(i64, i64)>,
}

impl LocalGrid {
    /// An empty (all unknown) grid. `cfg` must be validated (resolution > 0, size ≥ resolution).
    pub fn new(cfg: GridConfig) -> Self {
        let n = ((cfg.size / cfg.resolution).round() as i64).max(1);
        let len = (n * n) as usize;
        Self {
            cfg,
            n,
            origin: (-n / 2, -n / 2),
            cells: vec![UNKNOWN; len],
            hit_ns: vec![0; len],
            scratch_hits: Vec::new(),
        }
    }

    /// Cells per side.
    pub fn width(&self) -> usize {
        self.n as usize
    }

    /// Cell edge, m.
    pub fn resolution(&self) -> f64 {
        self.cfg.resolution
    }

    /// Position (odometry frame, m) of the outer corner of cell (0, 0).
    pub fn origin(&self) -> Vec2 {
        Vec2::new(
            self.origin.0 as f64 * self.cfg.resolution,
            self.origin.1 as f64 * self.cfg.resolution,
        )
    }

    /// Forgets everything.
    pub fn clear(&mut self) {
        self.cells.fill(UNKNOWN);
    }

    fn global_cell(&self, p: Vec2) -> (f64, f64) {
        (p.x / self.cfg.resolution, p.y / self.cfg.resolution)
    }

    /// Moves the window so that `center` (odometry frame) is in its middle, keeping overlapping cells.
    pub fn recenter(&mut self, center: Vec2) {
        let (gx, gy) = self.global_cell(center);
        let new_origin = (
            gx.floor() as i64 - self.n / 2,
            gy.floor() as i64 - self.n / 2,
        );
        if new_origin == self.origin {
            return;
        }
        let (dx, dy) = (new_origin.0 - self.origin.0, new_origin.1 - self.origin.1);
        let n = self.n;
        if dx.abs() >= n || dy.abs() >= n {
            self.cells.fill(UNKNOWN);
        } else {
            let mut cells = vec![UNKNOWN; self.cells.len()];
            let mut hits = vec![0; self.cells.len()];
            for y in 0..n {
                let oy = y + dy;
                if oy < 0 || oy >= n {
                    continue;
                }
                for x in 0..n {
                    let ox = x + dx;
                    if ox < 0 || ox >= n {
                        continue;
                    }
                    let (to, from) = ((y * n + x) as usize, (oy * n + ox) as usize);
                    cells[to] = self.cells[from];
                    hits[to] = self.hit_ns[from];
                }
            }
            self.cells = cells;
            self.hit_ns = hits;
        }
        self.origin = new_origin;
    }

    fn index(&self, ix: i64, iy: i64) -> Option<usize> {
        (ix >= 0 && iy >= 0 && ix < self.n && iy < self.n).then(|| (iy * self.n + ix) as usize)
    }

    /// Applies a validated scan taken from `laser_in_odom` (the laser pose in the odometry frame),
    /// after re-centring the window on `robot_in_odom`. `now` is the time stamped on hits (decay).
    pub fn update(
        &mut self,
        scan: &Scan,
        laser_in_odom: &Pose2,
        robot_in_odom: Vec2,
        now: Time,
    ) -> ScanStats {
        self.recenter(robot_in_odom);
        let mut stats = ScanStats::default();
        let res = self.cfg.resolution;
        let (ox, oy) = (self.origin.0 as f64, self.origin.1 as f64);
        let start = Vec2::new(laser_in_odom.x / res - ox, laser_in_odom.y / res - oy);
        let range_min = f64::from(scan.range_min);
        let range_max = f64::from(scan.range_max);
        let mut hits = std::mem::take(&mut self.scratch_hits);
        hits.clear();
        let base = f64::from(scan.angle_min) + laser_in_odom.yaw;
        let inc = f64::from(scan.angle_increment);
        for (i, &r) in scan.ranges.iter().enumerate() {
            let r = f64::from(r);
            if !r.is_finite() || r <= 0.0 || r > range_max {
                stats.no_return += 1;
                continue;
            }
            let below = r < range_min;
            if below && !self.cfg.block_below_range_min {
                stats.no_return += 1;
                continue;
            }
            let (s, c) = (base + i as f64 * inc).sin_cos();
            let end = Vec2::new(start.x + r * c / res, start.y + r * s / res);
            let cell = (end.x.floor() as i64, end.y.floor() as i64);
            if below {
                stats.below_range_min += 1;
            } else {
                stats.hits += 1;
                self.trace_free(start, end, cell);
            }
            hits.push(cell);
        }
        for &(ix, iy) in &hits {
            if let Some(k) = self.index(ix, iy) {
                self.cells[k] = OCCUPIED;
                self.hit_ns[k] = now.nanos();
            }
        }
        self.scratch_hits = hits;
        stats
    }

    /// Amanatides–Woo traversal in local cell units from `a` to `b`, clearing cells before `end_cell`.
    fn trace_free(&mut self, a: Vec2, b: Vec2, end_cell: (i64, i64)) {
        let (mut ix, mut iy) = (a.x.floor() as i64, a.y.floor() as i64);
        let (dx, dy) = (b.x - a.x, b.y - a.y);
        let step_x = if dx > 0.0 { 1 } else { -1 };
        let step_y = if dy > 0.0 { 1 } else { -1 };
        let t_dx = if dx != 0.0 {
            1.0 / dx.abs()
        } else {
            f64::INFINITY
        };
        let t_dy = if dy != 0.0 {
            1.0 / dy.abs()
        } else {
            f64::INFINITY
        };
        let mut t_x = if dx > 0.0 {
            (ix as f64 + 1.0 - a.x) * t_dx
        } else if dx < 0.0 {
            (a.x - ix as f64) * t_dx
        } else {
            f64::INFINITY
        };
        let mut t_y = if dy > 0.0 {
            (iy as f64 + 1.0 - a.y) * t_dy
        } else if dy < 0.0 {
            (a.y - iy as f64) * t_dy
        } else {
            f64::INFINITY
        };
        let max_steps = (end_cell.0 - ix).abs() + (end_cell.1 - iy).abs() + 2;
        for _ in 0..max_steps {
            if (ix, iy) == end_cell {
                break;
            }
            match self.index(ix, iy) {
                Some(k) => self.cells[k] = FREE,
                None => break,
            }
            if t_x < t_y {
                t_x += t_dx;
                ix += step_x;
            } else {
                t_y += t_dy;
                iy += step_y;
            }
        }
    }

    fn is_occupied(&self, k: usize, now: Time) -> bool {
        self.cells[k] == OCCUPIED
            && (self.cfg.decay_time <= 0.0
                || now.secs_since(Time(self.hit_ns[k])) <= self.cfg.decay_time)
    }

    /// Centres (odometry frame, m) of the cells occupied at `now`, appended to `out` in row-major order.
    pub fn occupied_points(&self, now: Time, out: &mut Vec<Vec2>) {
        let res = self.cfg.resolution;
        for (k, &c) in self.cells.iter().enumerate() {
            if c == OCCUPIED && self.is_occupied(k, now) {
                let (ix, iy) = (k as i64 % self.n, k as i64 / self.n);
                out.push(Vec2::new(
                    (self.origin.0 + ix) as f64 * res + res / 2.0,
                    (self.origin.1 + iy) as f64 * res + res / 2.0,
                ));
            }
        }
    }

    /// `nav_msgs/OccupancyGrid` data, row-major from the origin: -1 unknown, 0 free, 100 occupied.
    pub fn occupancy_data(&self, now: Time) -> Vec<i8> {
        (0..self.cells.len())
            .map(|k| match self.cells[k] {
                UNKNOWN => -1,
                OCCUPIED if self.is_occupied(k, now) => 100,
                _ => 0,
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> GridConfig {
        GridConfig {
            resolution: 0.05,
            size: 6.0,
            decay_time: 0.0,
            block_below_range_min: true,
        }
    }

    fn scan(ranges: Vec<f32>) -> Scan {
        let n = ranges.len();
        Scan {
            frame_id: "laser".into(),
            angle_min: -std::f32::consts::PI,
            angle_max: -std::f32::consts::PI + (n as f32 - 1.0) * std::f32::consts::TAU / n as f32,
            angle_increment: std::f32::consts::TAU / n as f32,
            range_min: 0.1,
            range_max: 10.0,
            ranges,
            intensities_len: 0,
            stamp: Time(0),
        }
    }

    fn occupied(g: &LocalGrid, now: Time) -> Vec<Vec2> {
        let mut v = Vec::new();
        g.occupied_points(now, &mut v);
        v
    }

    #[test]
    fn hits_marked_and_free_cleared() {
        let mut g = LocalGrid::new(cfg());
        let mut r = vec![f32::INFINITY; 360];
        r[180] = 1.01; // angle 0
        g.update(&scan(r.clone()), &Pose2::IDENTITY, Vec2::default(), Time(0));
        let pts = occupied(&g, Time(0));
        assert_eq!(pts.len(), 1);
        assert!(
            (pts[0].x - 1.025).abs() < 1e-9 && pts[0].y.abs() < 0.05,
            "{pts:?}"
        );
        // Obstacle moves away: the ray to 2 m clears the old cell.
        r[180] = 2.01;
        g.update(&scan(r), &Pose2::IDENTITY, Vec2::default(), Time(1));
        let pts = occupied(&g, Time(1));
        assert_eq!(pts.len(), 1);
        assert!((pts[0].x - 2.025).abs() < 1e-9);
    }

    #[test]
    fn no_return_values_and_below_range_min() {
        let mut g = LocalGrid::new(cfg());
        let mut r = vec![f32::NAN; 360];
        r[0] = f32::INFINITY;
        r[1] = 0.0;
        r[2] = 20.0; // beyond range_max
        r[180] = 0.05; // below range_min: blocked
        let stats = g.update(&scan(r.clone()), &Pose2::IDENTITY, Vec2::default(), Time(0));
        assert_eq!(
            stats,
            ScanStats {
                hits: 0,
                below_range_min: 1,
                no_return: 359
            }
        );
        assert_eq!(occupied(&g, Time(0)).len(), 1);
        let mut g = LocalGrid::new(GridConfig {
            block_below_range_min: false,
            ..cfg()
        });
        g.update(&scan(r), &Pose2::IDENTITY, Vec2::default(), Time(0));
        assert!(occupied(&g, Time(0)).is_empty());
    }

    #[test]
    fn decay_forgets_unseen_hits() {
        let mut g = LocalGrid::new(GridConfig {
            decay_time: 0.5,
            ..cfg()
        });
        let mut r = vec![f32::NAN; 360];
        r[180] = 1.01;
        g.update(&scan(r), &Pose2::IDENTITY, Vec2::default(), Time(0));
        assert_eq!(occupied(&g, Time::from_secs_f64(0.4)).len(), 1);
        assert!(occupied(&g, Time::from_secs_f64(0.6)).is_empty());
    }

    #[test]
    fn recenter_keeps_world_positions() {
        let mut g = LocalGrid::new(cfg());
        let mut r = vec![f32::NAN; 360];
        r[180] = 1.01;
        g.update(&scan(r), &Pose2::IDENTITY, Vec2::default(), Time(0));
        g.recenter(Vec2::new(1.3, -0.7));
        let pts = occupied(&g, Time(0));
        assert_eq!(pts.len(), 1);
        assert!((pts[0].x - 1.025).abs() < 1e-9);
        g.recenter(Vec2::new(10.0, 0.0));
        assert!(occupied(&g, Time(0)).is_empty());
    }
}
