//! Rolling local occupancy grid built from LaserScans.
//!
//! Entry points: [`LocalGrid::new`], [`LocalGrid::update`], [`LocalGrid::occupied_points`],
//! [`LocalGrid::occupancy_data`].
//!
//! The window is a square of `size` m with cells of `resolution` m, axis-aligned in the odometry frame
//! and re-centred on the robot before every update (like a Nav2 rolling-window costmap), so cells never
//! rotate and motion between scans is compensated by the odometry pose alone. Each scan is applied in
//! two passes: first every cell that the segment of a beam with a return (laser to hit, the part
//! inside the window) passes through becomes free, then every hit marks its cell occupied with the
//! scan time (so the hit cell itself ends occupied). With `decay_time` > 0 an occupied cell not re-hit
//! for that long no longer counts (moving obstacles). Cells that a ray never crossed stay unknown;
//! unknown counts as free for the gate (the blind-sector rule covers the rear).
//!
//! # How the free cells are found (same set, less work)
//! Segments are clipped to the window (Liang–Barsky) and walked with an exact integer
//! Amanatides–Woo traversal in fixed point (2⁻²⁰ cell), with no per-step float or bounds
//! arithmetic. Near the laser neighbouring beams cross the same cells many times over (a 1080-beam
//! scan of a room crosses ~2,700 distinct cells ~48,000 times), so where the beams are dense the
//! middle of each beam is not walked. Instead the cells whose centres lie inside a fan polygon are
//! filled by scanline: fan triangle j is (laser, beam j at `m_j`, beam j+1 at `m_j`), `m_j` the
//! shorter of the two ranges, capped so that the chord is under one cell, so every point of it is
//! within half a cell of beam j or j+1 before that beam's end and every cell whose centre it holds
//! is crossed by that beam. Beam k then skips only the parts of its segment whose cells provably
//! have their centres in the fan: from distance a (levels 1 and 8 cells) a crossed cell's centre is
//! within asin(0.71/a) of the beam, so if every triangle in that angle reaches M the cells crossed
//! before M − 0.71 are in the fan (`plan_fan` has the bound). The union is therefore exactly the
//! set of cells the beams cross; `tests::fast_free_set_matches_dense_sampling` checks it against
//! sampling every beam at 1/100 cell on random scans, poses and resolutions.
//!
//! Beam directions in the laser frame are computed once per scan geometry (an exact `sin_cos` per
//! beam) and rotated by the laser's yaw for each scan (error ~1e-16, so a hit cell can differ from
//! a per-beam `sin_cos` of the summed angle only for an end within ~1e-14 cell of a cell edge); the
//! fixed point likewise only matters within 1e-6 cell of a cell corner. A laser outside the window
//! (only with an absurd laser offset) clears the in-window part of its beams.
//!
//! # Where the time goes (1080 beams, see BENCHMARKS.md)
//! Per beam there is a fixed cost (its direction, the skip decision, one or two traversal set-ups
//! with their mispredicted loop exits) and a small cost per cell walked. So the traversal is
//! inlined, the first level's piece (under one cell) is marked without a loop, the skip windows
//! come from one sparse table of minima, and hit cells fall out of the walk that ends at them.

use crate::geom::{Pose2, Vec2};
use crate::scan::Scan;
use crate::time::Time;

const UNKNOWN: u8 = 0;
const FREE: u8 = 1;
const OCCUPIED: u8 = 2;

/// Fixed-point fraction bits of the traversal (cell units).
const FRAC_BITS: u32 = 20;
const ONE: i64 = 1 << FRAC_BITS;
/// Largest window (cells per side) for the fixed-point traversal (|error terms| ≤ 2⁵⁶); larger
/// windows (never from validated parameters, which allow 2000) use the f64 traversal.
const MAX_FIXED_N: i64 = 1 << 16;
/// Safety margin, cells, on every inequality of the fan fill.
const FAN_EPS: f64 = 1e-6;
/// Half a cell diagonal plus margin: a cell crossed at a point lies within this of its centre.
const HALF_DIAG: f64 = std::f64::consts::FRAC_1_SQRT_2 + FAN_EPS;
/// Distances (cells) from the laser before which every beam is walked; one level is picked per beam.
const FAN_LEVELS: [f64; 2] = [1.0, 8.0];
/// The fan polygon has a vertex every this many beams (fewer scanline edges).
const FAN_STRIDE: usize = 4;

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

/// Reused buffers of [`LocalGrid::update`]; not part of the grid's value (equal whatever they hold).
#[derive(Debug, Clone, Default)]
struct Scratch {
    /// Cell index of each hit inside the window.
    hits: Vec<usize>,
    /// Unit direction of each beam in the laser frame, exact `sin_cos` per beam, for the scan
    /// geometry `dirs_key` (angle_min, angle_increment bits, beams): computed once per geometry.
    dirs_laser: Vec<(f64, f64)>,
    dirs_key: (u32, u32, usize),
    /// Unit direction of each beam (odometry frame).
    dirs: Vec<(f64, f64)>,
    /// Range in cells of each beam that clears (a hit in [range_min, range_max]), else -1.
    reach: Vec<f64>,
    /// Fan triangle radius (cells) between beams j and j+1, 0 when not both clear.
    tri: Vec<f64>,
    /// Sparse table of `tri` minima over power-of-two windows (rows of `tri.len()`).
    table: Vec<f64>,
    /// Per beam and level ℓ (`FAN_LEVELS`): the fan covers every cell the beam crosses between
    /// `FAN_LEVELS[ℓ]` and this distance (cells); ≤ the level when it covers nothing.
    skip: Vec<[f64; FAN_LEVELS.len()]>,
    /// Scanline parity toggles (n × n) and per-row first toggle column / last toggle column.
    toggles: Vec<u8>,
    row_lo: Vec<i64>,
    row_hi: Vec<i64>,
}

impl PartialEq for Scratch {
    fn eq(&self, _: &Self) -> bool {
        true
    }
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
    scratch: Scratch,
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
            scratch: Scratch::default(),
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

    /// Moves the window so that `center` (odometry frame) is in its middle, keeping overlapping cells
    /// (shifted in place, no allocation).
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
            self.hit_ns.fill(0);
        } else {
            // New (x, y) = old (x + dx, y + dy). Rows are visited so that a source row is read
            // before it is overwritten; within a row `copy_within` is a memmove.
            let w = (n - dx.abs()) as usize;
            let (src_x, dst_x) = if dx >= 0 {
                (dx as usize, 0usize)
            } else {
                (0usize, (-dx) as usize)
            };
            let nu = n as usize;
            let mut shift_row = |y: i64| {
                let row = y as usize * nu;
                let oy = y + dy;
                if oy < 0 || oy >= n {
                    self.cells[row..row + nu].fill(UNKNOWN);
                    self.hit_ns[row..row + nu].fill(0);
                    return;
                }
                let orow = oy as usize * nu;
                self.cells
                    .copy_within(orow + src_x..orow + src_x + w, row + dst_x);
                self.hit_ns
                    .copy_within(orow + src_x..orow + src_x + w, row + dst_x);
                // The columns with no source.
                let (lo, hi) = if dx >= 0 { (w, nu) } else { (0, dst_x) };
                self.cells[row + lo..row + hi].fill(UNKNOWN);
                self.hit_ns[row + lo..row + hi].fill(0);
            };
            if dy >= 0 {
                (0..n).for_each(&mut shift_row);
            } else {
                (0..n).rev().for_each(&mut shift_row);
            }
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
        let mut sc = std::mem::take(&mut self.scratch);
        sc.hits.clear();
        sc.dirs.clear();
        sc.reach.clear();
        let inc = f64::from(scan.angle_increment);
        let key = (
            scan.angle_min.to_bits(),
            scan.angle_increment.to_bits(),
            scan.ranges.len(),
        );
        if sc.dirs_key != key {
            let a0 = f64::from(scan.angle_min);
            sc.dirs_laser.clear();
            sc.dirs_laser.extend((0..scan.ranges.len()).map(|i| {
                let (s, c) = (a0 + i as f64 * inc).sin_cos();
                (c, s)
            }));
            sc.dirs_key = key;
        }
        // Rotating the laser-frame directions by the laser yaw: no per-beam trigonometry and no
        // loop-carried recurrence.
        let (ys, yc) = laser_in_odom.yaw.sin_cos();
        // Two passes over the beams, each simple enough to vectorise: directions, and the reach
        // (cells) of each clearing beam.
        sc.dirs.extend(
            sc.dirs_laser
                .iter()
                .map(|&(c0, s0)| (c0 * yc - s0 * ys, s0 * yc + c0 * ys)),
        );
        // A return is a finite range in (0, range_max]; it clears when ≥ range_min. NaN fails
        // every comparison, so it is "no return" like ±inf.
        sc.reach.extend(scan.ranges.iter().map(|&r| {
            let r = f64::from(r);
            if r > 0.0 && r >= range_min && r <= range_max {
                r / res
            } else {
                -1.0
            }
        }));
        // Hits of clearing beams are collected by the walks below (their end is the hit point).
        stats.hits = sc.reach.iter().filter(|&&r| r >= 0.0).count();
        if self.cfg.block_below_range_min {
            for (&r, &(c, s)) in scan.ranges.iter().zip(&sc.dirs) {
                let r = f64::from(r);
                if r > 0.0 && r < range_min {
                    let rc = r / res;
                    let end = Vec2::new(start.x + rc * c, start.y + rc * s);
                    if let Some(k) = self.index(floor_i64(end.x), floor_i64(end.y)) {
                        sc.hits.push(k);
                    }
                    stats.below_range_min += 1;
                }
            }
        }
        stats.no_return = scan.ranges.len() - stats.hits - stats.below_range_min;
        if self.n <= MAX_FIXED_N {
            let fan = plan_fan(&mut sc, inc);
            // Pieces that start at the laser and end within the largest level stay inside the
            // window when this disc does: no clipping needed for them.
            let near = FAN_LEVELS[FAN_LEVELS.len() - 1] + 1.0;
            let nf = self.n as f64;
            let near_inside = start.x - near > 0.0
                && start.y - near > 0.0
                && start.x + near < nf
                && start.y + near < nf;
            let start_fixed = to_fixed(start);

            let inside = |v: Vec2| v.x >= 0.0 && v.y >= 0.0 && v.x < nf && v.y < nf;
            let start_inside = inside(start);
            let no_skip = [0.0; FAN_LEVELS.len()];
            for (k, (&reach, &(c, s))) in sc.reach.iter().zip(&sc.dirs).enumerate() {
                if reach < 0.0 {
                    continue;
                }
                let at = |t: f64| Vec2::new(start.x + t * c, start.y + t * s);
                // Walk [0, reach] except the parts (a_ℓ, b_ℓ) the fan covers (each worth > 1 cell).
                let mut done = 0.0f64;
                if fan {
                    let skip = sc.skip.get(k).unwrap_or(&no_skip);
                    for (&a, &b) in FAN_LEVELS.iter().zip(skip) {
                        if fmin(b, reach) - fmax(a, done) <= 1.0 {
                            continue;
                        }
                        if a > done {
                            if !near_inside {
                                trace_fixed(&mut self.cells, self.n, at(done), at(a));
                            } else if done > 0.0 {
                                let from = to_fixed(at(done));
                                dda_fixed(&mut self.cells, self.n, from, to_fixed(at(a)));
                            } else if a <= 1.0 {
                                // The first level's piece is at most a cell long: no loop.
                                dda_short(&mut self.cells, self.n, start_fixed, to_fixed(at(a)));
                            } else {
                                dda_fixed(&mut self.cells, self.n, start_fixed, to_fixed(at(a)));
                            }
                        }
                        done = b;
                    }
                }
                // The tail always exists (every skip ends before the hit) and ends at the hit.
                let (p, q) = (at(done), at(reach));
                // p lies between the laser and q: inside when both of them are.
                if inside(q) && (start_inside || inside(p)) {
                    let qf = to_fixed(q);
                    // floor(q) from the fixed point (exact for q ≥ 0): the hit cell.
                    sc.hits
                        .push(((qf.1 >> FRAC_BITS) * self.n + (qf.0 >> FRAC_BITS)) as usize);
                    dda_fixed(&mut self.cells, self.n, to_fixed(p), qf);
                } else {
                    if let Some(k) = self.index(floor_i64(q.x), floor_i64(q.y)) {
                        sc.hits.push(k);
                    }
                    trace_fixed(&mut self.cells, self.n, p, q);
                }
            }
            if fan {
                fill_fan(&mut self.cells, self.n, start, &mut sc);
            }
        } else {
            for k in 0..sc.dirs.len() {
                let reach = sc.reach[k];
                if reach >= 0.0 {
                    let (c, s) = sc.dirs[k];
                    let end = Vec2::new(start.x + reach * c, start.y + reach * s);
                    if let Some(k) = self.index(floor_i64(end.x), floor_i64(end.y)) {
                        sc.hits.push(k);
                    }
                    self.trace_free_f64(start, end);
                }
            }
        }
        let stamp = now.nanos();
        for &k in &sc.hits {
            if let (Some(c), Some(t)) = (self.cells.get_mut(k), self.hit_ns.get_mut(k)) {
                *c = OCCUPIED;
                *t = stamp;
            }
        }
        self.scratch = sc;
        stats
    }

    /// Amanatides–Woo traversal in f64 from `a` to `b` (local cell units), clearing every cell in the
    /// window on the way; for windows too large for the fixed-point traversal.
    fn trace_free_f64(&mut self, a: Vec2, b: Vec2) {
        let (mut ix, mut iy) = (a.x.floor() as i64, a.y.floor() as i64);
        let end_cell = (b.x.floor() as i64, b.y.floor() as i64);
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
        let max_steps = (end_cell.0 - ix).abs() + (end_cell.1 - iy).abs();
        for _ in 0..=max_steps {
            if let Some(k) = self.index(ix, iy) {
                self.cells[k] = FREE;
            }
            if (ix, iy) == end_cell {
                break;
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
        let n = self.n as usize;
        let mut push = |k: usize| {
            if self.is_occupied(k, now) {
                let (ix, iy) = ((k % n) as i64, (k / n) as i64);
                out.push(Vec2::new(
                    (self.origin.0 + ix) as f64 * res + res / 2.0,
                    (self.origin.1 + iy) as f64 * res + res / 2.0,
                ));
            }
        };
        // OCCUPIED is the only state with bit 1 set: test eight cells per word.
        const MASK: u64 = u64::from_ne_bytes([OCCUPIED; 8]);
        let mut chunks = self.cells.chunks_exact(8);
        for (w, chunk) in chunks.by_ref().enumerate() {
            let mut bytes = [0u8; 8];
            bytes.copy_from_slice(chunk);
            let mut m = u64::from_le_bytes(bytes) & MASK;
            while m != 0 {
                push(w * 8 + (m.trailing_zeros() / 8) as usize);
                m &= m - 1;
            }
        }
        let tail = self.cells.len() - chunks.remainder().len();
        for k in tail..self.cells.len() {
            push(k);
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

/// Minimum of two non-NaN values (one instruction; `f64::min` also handles NaN).
fn fmin(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

/// Maximum of two non-NaN values.
fn fmax(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

/// `v.floor() as i64` without a libm call (the baseline x86-64 target has no SSE4.1 `roundsd`);
/// saturating like `as` for values beyond i64.
fn floor_i64(v: f64) -> i64 {
    let i = v as i64;
    i.saturating_sub(i64::from(v < i as f64))
}

/// `v.ceil() as i64`, likewise.
fn ceil_i64(v: f64) -> i64 {
    -floor_i64(-v)
}

/// Liang–Barsky: the part of segment `p`–`q` inside the square [0, n]², if any.
fn clip_to_window(p: Vec2, q: Vec2, n: f64) -> Option<(Vec2, Vec2)> {
    let (dx, dy) = (q.x - p.x, q.y - p.y);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (pp, qq) in [(-dx, p.x), (dx, n - p.x), (-dy, p.y), (dy, n - p.y)] {
        if pp == 0.0 {
            if qq < 0.0 {
                return None;
            }
        } else {
            let r = qq / pp;
            if pp < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    (t0 <= t1).then(|| {
        (
            Vec2::new(p.x + t0 * dx, p.y + t0 * dy),
            Vec2::new(p.x + t1 * dx, p.y + t1 * dy),
        )
    })
}

/// Frees every cell that segment `p`–`q` (local cell units) passes through inside the window, both end
/// cells included: exact integer Amanatides–Woo on the fixed-point (2⁻²⁰ cell) clipped segment.
#[inline(always)]
fn trace_fixed(cells: &mut [u8], n: i64, p: Vec2, q: Vec2) {
    let nf = n as f64;
    let inside = |v: Vec2| v.x >= 0.0 && v.y >= 0.0 && v.x < nf && v.y < nf;
    let (p, q) = if inside(p) && inside(q) {
        (p, q)
    } else {
        match clip_to_window(p, q, nf) {
            Some(pq) => pq,
            None => return,
        }
    };
    let max = n * ONE - 1;
    let fix = |v: f64| ((v * ONE as f64) as i64).clamp(0, max);
    dda_fixed(cells, n, (fix(p.x), fix(p.y)), (fix(q.x), fix(q.y)));
}

/// Fixed-point point of a position known to be inside the window.
fn to_fixed(v: Vec2) -> (i64, i64) {
    ((v.x * ONE as f64) as i64, (v.y * ONE as f64) as i64)
}

/// An end exactly on a cell boundary while moving down: the boundary belongs to the cell above, so
/// the segment never crosses it; the end is nudged inside so that no crossing ties at t = 1.
#[inline(always)]
fn nudge_end((ax, ay): (i64, i64), (mut bx, mut by): (i64, i64)) -> (i64, i64) {
    if bx < ax && bx & (ONE - 1) == 0 {
        bx += 1;
    }
    if by < ay && by & (ONE - 1) == 0 {
        by += 1;
    }
    (bx, by)
}

/// [`dda_fixed`] for a piece at most one cell long (at most three cells, one decision), with
/// no loop: the same cells, without the mispredicted loop exit of a short walk.
fn dda_short(cells: &mut [u8], n: i64, (ax, ay): (i64, i64), b: (i64, i64)) {
    let (bx, by) = nudge_end((ax, ay), b);
    let (ix, iy) = (ax >> FRAC_BITS, ay >> FRAC_BITS);
    let (ex, ey) = (bx >> FRAC_BITS, by >> FRAC_BITS);
    let steps = (ex - ix).abs() + (ey - iy).abs();
    if steps > 2 {
        // Only from rounding at a cell corner.
        dda_fixed(cells, n, (ax, ay), (bx, by));
        return;
    }
    let (dx, dy) = (bx - ax, by - ay);
    let (bxd, adx) = if dx >= 0 {
        ((ix + 1) * ONE - ax, dx)
    } else {
        (ax - ix * ONE, -dx)
    };
    let (byd, ady) = if dy >= 0 {
        ((iy + 1) * ONE - ay, dy)
    } else {
        (ay - iy * ONE, -dy)
    };
    // As in `dda_fixed`: an axis that does not move never takes the first step.
    let take_x = if dx == 0 {
        false
    } else if dy == 0 {
        true
    } else {
        bxd * ady - byd * adx <= 0
    };
    let first = iy * n + ix;
    let second = if steps == 0 {
        first
    } else if take_x {
        first + dx.signum()
    } else {
        first + dy.signum() * n
    };
    for k in [first, second, ey * n + ex] {
        if let Some(c) = cells.get_mut(k as usize) {
            *c = FREE;
        }
    }
}

/// The traversal proper, from fixed-point `a` to `b`, both in [0, n·ONE)².
#[inline(always)]
fn dda_fixed(cells: &mut [u8], n: i64, (ax, ay): (i64, i64), b: (i64, i64)) {
    let (bx, by) = nudge_end((ax, ay), b);
    let (ix, iy) = (ax >> FRAC_BITS, ay >> FRAC_BITS);
    let (ex, ey) = (bx >> FRAC_BITS, by >> FRAC_BITS);
    let (dx, dy) = (bx - ax, by - ay);
    // Distance to the first boundary crossed on each axis (fixed point); ONE when not moving.
    let (kx, adx, bxd) = if dx > 0 {
        (1isize, dx, (ix + 1) * ONE - ax)
    } else if dx < 0 {
        (-1, -dx, ax - ix * ONE)
    } else {
        (0, 0, ONE)
    };
    let (ky, ady, byd) = if dy > 0 {
        (n as isize, dy, (iy + 1) * ONE - ay)
    } else if dy < 0 {
        (-(n as isize), -dy, ay - iy * ONE)
    } else {
        (0, 0, ONE)
    };
    // Next x crossing first ⇔ bxd / adx ≤ byd / ady ⇔ e ≤ 0 (ties step x).
    let mut e = bxd * ady - byd * adx;
    let (e_x, e_y) = (ONE * ady, ONE * adx);
    let steps = (ex - ix).abs() + (ey - iy).abs();
    let mut k = (iy * n + ix) as isize;
    for _ in 0..steps {
        if let Some(c) = cells.get_mut(k as usize) {
            *c = FREE;
        }
        let take_x = e <= 0;
        k += if take_x { kx } else { ky };
        e += if take_x { e_x } else { -e_y };
    }
    debug_assert_eq!(
        k,
        (ey * n + ex) as isize,
        "traversal must end in the end cell"
    );
    if let Some(c) = cells.get_mut(k as usize) {
        *c = FREE;
    }
}

/// Decides, per beam and level, how far beyond the level the fan fill covers the beam's cells
/// (`sc.skip`). Returns false when the fan is not used for this scan (sparse or overlapping beams),
/// in which case every beam is walked in full.
///
/// Beam k at level a: a cell crossed at distance t ≥ a has its centre within `HALF_DIAG` of the
/// crossing point, so at angle at most α = asin(HALF_DIAG / a) from beam k and at distance at most
/// t + `HALF_DIAG`. With W = ⌊α / inc⌋ + 1 the centre lies in a wedge i ∈ [k − W, k + W − 1], in
/// block β = ⌊i / G⌋ (G = `FAN_STRIDE`), whose polygon triangle (laser, V_β, V_β+1) contains every
/// point of the block's wedge nearer than min(ρ_β, ρ_β+1) · cos(G · inc / 2) (see [`fill_fan`]);
/// ρ_β and ρ_β+1 are minima of `tri` over blocks β − 1 ..= β + 1, all inside
/// [k − W − 2G, k + W + 2G − 1], whose minimum is M. So every cell crossed before
/// b = M · cos(G · inc / 2) − `HALF_DIAG` is in the fan.
fn plan_fan(sc: &mut Scratch, inc: f64) -> bool {
    let nb = sc.reach.len();
    if nb < 3 || !(inc > 0.0 && inc < 0.1) || (nb - 1) as f64 * inc >= std::f64::consts::TAU - 1e-9
    {
        return false;
    }
    let nt = nb - 1;
    let half = inc / 2.0;
    // Chord under one cell: every point of the triangle is within half a cell of one of its beams.
    let cap = (0.5 - FAN_EPS) / half.sin();
    sc.tri.clear();
    // A beam that does not clear has reach −1, which makes the radius 0 with no branch.
    sc.tri.extend(
        sc.reach
            .windows(2)
            .map(|w| fmax(fmin(fmin(w[0], w[1]), cap) - FAN_EPS, 0.0)),
    );
    // Not cleared: each level below writes its entry of every beam.
    sc.skip.resize(nb, [0.0; FAN_LEVELS.len()]);
    let g = FAN_STRIDE;
    let cos_block = (g as f64 * half).cos();
    // Window of each level: beam k = lo + w + 2g takes tri[lo .. lo + len].
    let windows = FAN_LEVELS.map(|a| {
        let alpha = (HALF_DIAG / a).asin();
        let w = (alpha / inc).floor() as usize + 1;
        (w + 2 * g, 2 * w + 4 * g)
    });
    let longest = windows.iter().map(|w| w.1).filter(|&l| l <= nt).max();
    // Beams whose window does not fit in the scan skip nothing at that level.
    for (l, &(first, len)) in windows.iter().enumerate() {
        let (lo, hi) = if len > nt {
            (nb, nb)
        } else {
            (first, first + nt + 1 - len)
        };
        let (head, rest) = sc.skip.split_at_mut(lo);
        for skip in head.iter_mut().chain(&mut rest[hi - lo..]) {
            skip[l] = 0.0;
        }
    }
    let Some(longest) = longest else {
        return true;
    };
    // Sparse table: row p holds the minimum of tri over [i, i + 2^p) (rows built vectorised, one
    // pass each); any window is then the minimum of two overlapping power-of-two windows.
    let rows = (usize::BITS - longest.leading_zeros()) as usize; // floor(log2(longest)) + 1
    // Not cleared: every entry read below is written first in this scan.
    sc.table.resize(rows * nt, 0.0);
    sc.table[..nt].copy_from_slice(&sc.tri);
    for p in 1..rows {
        let h = 1usize << (p - 1);
        let (done, rest) = sc.table.split_at_mut(p * nt);
        let prev = &done[(p - 1) * nt..];
        let valid = nt + 1 - 2 * h;
        for ((out, &x), &y) in rest[..valid].iter_mut().zip(&prev[..valid]).zip(&prev[h..]) {
            *out = fmin(x, y);
        }
    }
    for (l, &(first, len)) in windows.iter().enumerate() {
        if len > nt {
            continue;
        }
        let p = (usize::BITS - 1 - len.leading_zeros()) as usize;
        let row = &sc.table[p * nt..(p + 1) * nt];
        let count = nt + 1 - len;
        let off = len - (1 << p);
        for ((skip, &x), &y) in sc.skip[first..first + count]
            .iter_mut()
            .zip(&row[..count])
            .zip(&row[off..off + count])
        {
            skip[l] = fmin(x, y) * cos_block - HALF_DIAG - FAN_EPS;
        }
    }
    true
}

/// Frees the cells whose centres lie inside the star polygon laser → V_0 → V_1 → … → laser (one
/// vertex every `FAN_STRIDE` beams, below), by even–odd scanline on cell centres, clipped to the
/// window. Every such cell is crossed by a beam (see the module docs).
fn fill_fan(cells: &mut [u8], n: i64, l: Vec2, sc: &mut Scratch) {
    let nu = n as usize;
    if sc.toggles.len() != nu * nu {
        sc.toggles = vec![0; nu * nu];
    }
    sc.row_lo.clear();
    sc.row_lo.resize(nu, i64::MAX);
    sc.row_hi.clear();
    sc.row_hi.resize(nu, -1);
    let (toggles, row_lo, row_hi) = (&mut sc.toggles, &mut sc.row_lo, &mut sc.row_hi);
    let (mut y_lo, mut y_hi) = (i64::MAX, -1i64);
    let mut edge = |p: Vec2, q: Vec2| {
        // Rows whose centre line y = r + ½ lies in [min y, max y).
        let (lo, hi) = if p.y < q.y { (p.y, q.y) } else { (q.y, p.y) };
        let r0 = ceil_i64(lo - 0.5).max(0);
        let r1 = ceil_i64(hi - 0.5).min(n);
        if r0 >= r1 {
            return;
        }
        let slope = (q.x - p.x) / (q.y - p.y);
        for r in r0..r1 {
            let x = p.x + (r as f64 + 0.5 - p.y) * slope;
            // First cell whose centre is at or right of the crossing.
            let col = ceil_i64(x - 0.5).max(0);
            if col < n {
                toggles[r as usize * nu + col as usize] ^= 1;
                row_lo[r as usize] = row_lo[r as usize].min(col);
                row_hi[r as usize] = row_hi[r as usize].max(col);
            }
        }
        y_lo = y_lo.min(r0);
        y_hi = y_hi.max(r1 - 1);
    };
    // Vertex V_β on beam β·G at ρ_β = min(B_β−1, B_β), B_β the minimum of `tri` over block β
    // (triangles β·G .. (β+1)·G; B = 0 beyond the ends). The triangle (laser, V_β, V_β+1) lies in
    // the union of fan triangles of block β at radius B_β, which is convex (its vertices are the
    // laser and points on one circle arc under π), so inside the fan.
    let g = FAN_STRIDE;
    let mut prev = l;
    let mut left = 0.0f64;
    for (beta, block) in sc.tri.chunks(g).enumerate() {
        let right = block.iter().copied().fold(f64::INFINITY, fmin);
        let rho = fmin(left, right);
        left = right;
        let (c, s) = sc.dirs[beta * g];
        let v = Vec2::new(l.x + rho * c, l.y + rho * s);
        edge(prev, v);
        prev = v;
    }
    edge(prev, l);
    for r in y_lo.max(0)..=y_hi.min(n - 1) {
        let (lo, hi) = (sc.row_lo[r as usize], sc.row_hi[r as usize]);
        if hi < 0 {
            continue;
        }
        let row = r as usize * nu;
        let (lo, hi) = (lo as usize, hi as usize);
        // Cells lo..=hi, eight at a time: the parity of the toggles up to each cell is a prefix
        // XOR of bytes (0 or 1), `inside` carries it between words.
        let cells_row = &mut cells[row + lo..=row + hi];
        let toggles_row = &mut sc.toggles[row + lo..=row + hi];
        let mut inside = 0u64;
        let mut cell_words = cells_row.chunks_exact_mut(8);
        let mut toggle_words = toggles_row.chunks_exact_mut(8);
        for (c8, t8) in cell_words.by_ref().zip(toggle_words.by_ref()) {
            let t = u64::from_le_bytes(word(t8));
            let mut p = t ^ (t << 8);
            p ^= p << 16;
            p ^= p << 32;
            p ^= inside * BYTES_01;
            inside = p >> 56;
            // Bytes are 0 or 1: × 0xFF makes a byte mask without carries.
            let mask = p * 0xFF;
            let c = u64::from_le_bytes(word(c8));
            c8.copy_from_slice(&((c & !mask) | (FREE_WORD & mask)).to_le_bytes());
            t8.fill(0);
        }
        let mut inside = inside as u8;
        for (cell, t) in cell_words
            .into_remainder()
            .iter_mut()
            .zip(toggle_words.into_remainder())
        {
            inside ^= *t;
            *t = 0;
            if inside != 0 {
                *cell = FREE;
            }
        }
        // An odd count of toggles: a crossing right of the window was dropped; the rest of the
        // row is inside.
        if inside != 0 {
            cells[row + hi + 1..row + nu].fill(FREE);
        }
    }
}

/// Every byte 1.
const BYTES_01: u64 = u64::from_ne_bytes([1; 8]);
/// Every byte `FREE`.
const FREE_WORD: u64 = u64::from_ne_bytes([FREE; 8]);

/// An 8-byte chunk as an array (chunks from `chunks_exact(8)` always are).
fn word(chunk: &[u8]) -> [u8; 8] {
    let mut w = [0u8; 8];
    w.copy_from_slice(chunk);
    w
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

    /// A scan over `span` rad from `angle_min` with piecewise-smooth ranges (walls, poles, gaps).
    fn wavy_scan(
        n: usize,
        angle_min: f32,
        span: f32,
        rmax: f32,
        seed: u64,
        range_min: f32,
    ) -> Scan {
        let mut lcg = seed | 1;
        let mut rnd = move || {
            lcg = lcg
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (lcg >> 11) as f64 / (1u64 << 53) as f64
        };
        let inc = span / (n as f32 - 1.0).max(1.0);
        let (f1, f2, ph) = (1.0 + rnd() * 5.0, 3.0 + rnd() * 20.0, rnd() * 6.0);
        let level = 0.3 + rnd() * f64::from(rmax);
        let mut ranges = Vec::with_capacity(n);
        let mut i = 0;
        while i < n {
            let run = 1 + (rnd() * 60.0) as usize;
            let kind = rnd();
            for j in i..(i + run).min(n) {
                let t = j as f64 / n as f64;
                let smooth = level * (1.0 + 0.4 * (f1 * t * std::f64::consts::TAU + ph).sin())
                    + 0.2 * (f2 * t * std::f64::consts::TAU).sin();
                ranges.push(if kind < 0.08 {
                    f32::NAN
                } else if kind < 0.12 {
                    f32::INFINITY
                } else if kind < 0.16 {
                    (0.05 + rnd() * 0.5) as f32 // a pole close by
                } else if kind < 0.18 {
                    range_min * 0.5 // below range_min
                } else {
                    smooth.max(0.02) as f32
                });
            }
            i += run;
        }
        Scan {
            frame_id: "laser".into(),
            angle_min,
            angle_max: angle_min + (n as f32 - 1.0) * inc,
            angle_increment: inc,
            range_min,
            range_max: rmax,
            ranges,
            intensities_len: 0,
            stamp: Time(0),
        }
    }

    /// Reference sets for one scan by sampling every clearing beam at 1/100 cell: `(sampled, near)`,
    /// the cells a sample falls in and the cells within `tol` cells (per axis) of a sample.
    fn sampled_cells(
        g: &LocalGrid,
        scan: &Scan,
        laser: &Pose2,
        tol: f64,
    ) -> (Vec<bool>, Vec<bool>, Vec<usize>) {
        let n = g.n;
        let res = g.cfg.resolution;
        let (ox, oy) = (g.origin.0 as f64, g.origin.1 as f64);
        let (sx, sy) = (laser.x / res - ox, laser.y / res - oy);
        let mut sampled = vec![false; (n * n) as usize];
        let mut near = vec![false; (n * n) as usize];
        let mut hits = Vec::new();
        let mark = |v: &mut Vec<bool>, x: f64, y: f64| {
            let (ix, iy) = (x.floor() as i64, y.floor() as i64);
            if ix >= 0 && iy >= 0 && ix < n && iy < n {
                v[(iy * n + ix) as usize] = true;
            }
        };
        for (i, &r) in scan.ranges.iter().enumerate() {
            let r = f64::from(r);
            let a =
                f64::from(scan.angle_min) + laser.yaw + i as f64 * f64::from(scan.angle_increment);
            let (s, c) = a.sin_cos();
            let valid = r.is_finite() && r > 0.0 && r <= f64::from(scan.range_max);
            if !valid {
                continue;
            }
            let (ex, ey) = (sx + r * c / res, sy + r * s / res);
            let (hx, hy) = (ex.floor() as i64, ey.floor() as i64);
            if hx >= 0 && hy >= 0 && hx < n && hy < n {
                hits.push((hy * n + hx) as usize);
            }
            if r < f64::from(scan.range_min) {
                continue;
            }
            let len = r / res;
            let steps = (len * 100.0).ceil() as usize;
            for k in 0..=steps {
                let t = len * k as f64 / steps as f64;
                let (x, y) = (sx + t * c, sy + t * s);
                mark(&mut sampled, x, y);
                for (dx, dy) in [(-tol, -tol), (-tol, tol), (tol, -tol), (tol, tol)] {
                    mark(&mut near, x + dx, y + dy);
                }
            }
        }
        (sampled, near, hits)
    }

    fn check_against_dense_sampling(g: &mut LocalGrid, scan: &Scan, laser: &Pose2) {
        // Everything occupied first, so that "cleared" is visible as FREE.
        g.cells.fill(OCCUPIED);
        g.update(scan, laser, Vec2::new(laser.x, laser.y), Time(7));
        let (sampled, near, hits) = sampled_cells(g, scan, laser, 0.02);
        let mut is_hit = vec![false; g.cells.len()];
        for &h in &hits {
            is_hit[h] = true;
        }
        for k in 0..g.cells.len() {
            let cell = (k as i64 % g.n, k as i64 / g.n);
            if is_hit[k] {
                assert_eq!(g.cells[k], OCCUPIED, "hit cell {cell:?} not occupied");
                continue;
            }
            if sampled[k] {
                assert_eq!(
                    g.cells[k], FREE,
                    "cell {cell:?} crossed by a beam not cleared"
                );
            }
            if g.cells[k] == FREE {
                assert!(
                    near[k],
                    "cell {cell:?} cleared but no beam within 0.02 cell"
                );
            }
        }
    }

    #[test]
    fn fan_skips_most_of_a_dense_scan() {
        // A 720-beam ±106° scan of a wall 2.5 m ahead: the fan covers the middle of most beams.
        let n = 720;
        let mut s = wavy_scan(n, -1.85, 3.7, 10.0, 1, 0.01);
        s.ranges = (0..n)
            .map(|i| {
                let a = -1.85 + 3.7 * i as f64 / (n - 1) as f64;
                (2.5 / a.cos().abs().max(0.3)) as f32
            })
            .collect();
        let mut g = LocalGrid::new(cfg());
        g.update(&s, &Pose2::IDENTITY, Vec2::default(), Time(0));
        let skipped = g
            .scratch
            .skip
            .iter()
            .filter(|b| b.iter().zip(FAN_LEVELS).any(|(b, a)| *b > a + 1.0))
            .count();
        assert!(skipped > n / 2, "only {skipped} of {n} beams use the fan");
        check_against_dense_sampling(&mut g, &s, &Pose2::IDENTITY);
    }

    #[test]
    fn fan_never_clears_between_a_short_beam_and_far_neighbours() {
        // Beams alternate 0.3 m and 5.9 m, 0.8° apart: the far beams are ~1.6 cells apart at 3 m,
        // so cells on the short beams' lines beyond 0.3 m are crossed by no beam and must stay.
        let n = 450;
        let mut s = wavy_scan(n, -3.1, 0.9 * std::f32::consts::TAU, 10.0, 3, 0.01);
        s.ranges = (0..n).map(|i| if i % 2 == 0 { 0.3 } else { 5.9 }).collect();
        let mut g = LocalGrid::new(GridConfig {
            size: 12.0,
            ..cfg()
        });
        check_against_dense_sampling(&mut g, &s, &Pose2::new(0.013, -0.021, 0.2));
        // Long beams 1.6° apart: beyond ~1.8 m the chord exceeds a cell and the fan must stop there.
        let n = 200;
        let mut s = wavy_scan(n, -3.1, 0.9 * std::f32::consts::TAU, 10.0, 4, 0.01);
        s.ranges = vec![5.9; n];
        check_against_dense_sampling(&mut g, &s, &Pose2::new(-0.004, 0.017, -0.3));
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]
        /// The fast free-space pass (clipped fixed-point traversal + fan fill) frees exactly the cells
        /// the beams cross: every cell a 1/100-cell sample of a beam falls in, and no cell farther than
        /// 0.02 cell from every beam; hits end occupied.
        #[test]
        fn fast_free_set_matches_dense_sampling(
            n in 3usize..900,
            span_frac in 0.05f32..1.0,
            angle_min in -3.2f32..3.2,
            seed in proptest::prelude::any::<u64>(),
            lx in -1.4f64..1.4,
            ly in -1.4f64..1.4,
            yaw in -3.2f64..3.2,
            res in proptest::sample::select(vec![0.05f64, 0.1, 0.037]),
        ) {
            let mut g = LocalGrid::new(GridConfig { resolution: res, size: 2.4, ..cfg() });
            let span = span_frac * std::f32::consts::TAU;
            let scan = wavy_scan(n, angle_min, span, 3.0, seed, 0.04);
            let laser = Pose2::new(lx, ly, yaw);
            check_against_dense_sampling(&mut g, &scan, &laser);
        }
    }

    #[test]
    fn short_piece_marks_what_the_traversal_marks() {
        // Every piece under one cell from random fixed-point starts, including starts and ends
        // on cell edges and corners (the tie rules): the same cells as the looping traversal.
        let n = 6i64;
        let mut lcg = 0x2545_f491_4f6c_dd1du64;
        let mut rnd = move |m: i64| {
            lcg = lcg
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((lcg >> 17) % m as u64) as i64
        };
        let snap = |v: i64, r: i64| match r % 4 {
            0 => v & !(ONE - 1), // on a cell edge
            1 => (v & !(ONE - 1)) + ONE - 1,
            _ => v,
        };
        for case in 0..200_000 {
            let a = (
                snap(2 * ONE + rnd(2 * ONE), case),
                snap(2 * ONE + rnd(2 * ONE), case / 4),
            );
            let b = (
                snap(a.0 + rnd(2 * ONE + 1) - ONE, case / 16),
                snap(a.1 + rnd(2 * ONE + 1) - ONE, case / 64),
            );
            let mut want = vec![UNKNOWN; (n * n) as usize];
            let mut got = want.clone();
            dda_fixed(&mut want, n, a, b);
            dda_short(&mut got, n, a, b);
            assert_eq!(got, want, "piece {a:?} -> {b:?}");
        }
    }

    #[test]
    fn skip_windows_match_brute_force_minima() {
        // plan_fan's sparse-table window minima against a direct minimum over each window.
        for (nb, inc) in [
            (1080usize, 0.0034f64),
            (720, 0.0051),
            (97, 0.02),
            (40, 0.09),
        ] {
            let mut sc = Scratch::default();
            // Distinct random radii (every window has one minimum, often at its edge) and some
            // beams that do not clear.
            let mut lcg = nb as u64 | 1;
            sc.reach = (0..nb)
                .map(|_| {
                    lcg = lcg
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    let u = (lcg >> 11) as f64 / (1u64 << 53) as f64;
                    if u < 0.03 { -1.0 } else { 1.0 + 200.0 * u }
                })
                .collect();
            assert!(plan_fan(&mut sc, inc));
            let nt = nb - 1;
            let g = FAN_STRIDE;
            let cos_block = (g as f64 * inc / 2.0).cos();
            for (l, a) in FAN_LEVELS.into_iter().enumerate() {
                let w = ((HALF_DIAG / a).asin() / inc).floor() as usize + 1;
                let (first, len) = (w + 2 * g, 2 * w + 4 * g);
                for k in 0..nb {
                    let want = if len <= nt && k >= first && k - first + len <= nt {
                        let lo = k - first;
                        let m = sc.tri[lo..lo + len]
                            .iter()
                            .copied()
                            .fold(f64::INFINITY, f64::min);
                        m * cos_block - HALF_DIAG - FAN_EPS
                    } else {
                        0.0
                    };
                    assert_eq!(sc.skip[k][l], want, "{nb} beams, level {a}, beam {k}");
                }
            }
        }
    }

    #[test]
    fn recenter_in_place_matches_a_copy() {
        let mut g = LocalGrid::new(cfg());
        let s = wavy_scan(720, -3.1, 6.2, 5.0, 9, 0.05);
        g.update(&s, &Pose2::IDENTITY, Vec2::default(), Time(3));
        for (dx, dy) in [(3i64, 0i64), (0, -5), (-7, 11), (13, 2), (-1, -1), (119, 0)] {
            let before = g.clone();
            let c = Vec2::new(
                (before.origin.0 + dx + g.n / 2) as f64 * 0.05 + 0.01,
                (before.origin.1 + dy + g.n / 2) as f64 * 0.05 + 0.01,
            );
            g.recenter(c);
            assert_eq!(g.origin, (before.origin.0 + dx, before.origin.1 + dy));
            for y in 0..g.n {
                for x in 0..g.n {
                    let k = (y * g.n + x) as usize;
                    let expect = before
                        .index(x + dx, y + dy)
                        .map_or((UNKNOWN, 0), |o| (before.cells[o], before.hit_ns[o]));
                    assert_eq!(
                        (g.cells[k], g.hit_ns[k]),
                        expect,
                        "cell ({x}, {y}) after ({dx}, {dy})"
                    );
                }
            }
        }
    }

    #[test]
    fn occupied_points_word_scan_matches_cell_scan() {
        let mut g = LocalGrid::new(GridConfig {
            size: 0.65,
            ..cfg()
        }); // 13 × 13: a ragged tail
        for k in 0..g.cells.len() {
            g.cells[k] = [UNKNOWN, FREE, OCCUPIED][(k * 7 + k / 5) % 3];
        }
        let got = occupied(&g, Time(0));
        let want: Vec<Vec2> = (0..g.cells.len())
            .filter(|&k| g.cells[k] == OCCUPIED)
            .map(|k| {
                let (ix, iy) = (k as i64 % g.n, k as i64 / g.n);
                Vec2::new(
                    (g.origin.0 + ix) as f64 * 0.05 + 0.025,
                    (g.origin.1 + iy) as f64 * 0.05 + 0.025,
                )
            })
            .collect();
        assert_eq!(got, want);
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
