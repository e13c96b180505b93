//! Waypoint candidates, as the continuous-environment VLN baselines use them: the free distance
//! per heading (120 bins by default) from depth points and a LiDAR occupancy grid, its local
//! maxima at least 30° apart, at most C of them, each with heading, distance (≤ 3 m) and the
//! index of the view that saw it.
//!
//! Free distance of heading θ: how far a disc of `robot_radius` can travel from the origin of
//! `base_footprint` along θ before it touches an obstacle point, capped at `max_distance`.
//! Obstacles are depth points between `min_obstacle_height` and `max_obstacle_height` above the
//! floor and the grid's occupied cells (cost ≥ `occupied_threshold`; unknown cells too when
//! `unknown_blocks`, since the gate treats unknown as free by default this is off).

use std::f64::consts::{PI, TAU};

use ste_msgs::nav_msgs::OccupancyGrid;

use crate::camera::DepthPoint;
use crate::panorama::{Panorama, wrap_angle};

/// Parameters of the candidate search.
#[derive(Debug, Clone, PartialEq)]
pub struct WaypointParams {
    /// Heading bins over 360° (bin i is at heading i·360°/bins, 0 = ahead).
    pub bins: usize,
    /// Least angle between two candidates (rad).
    pub min_separation: f64,
    /// Most candidates (C).
    pub max_candidates: usize,
    /// Free distance cap and largest candidate distance (m).
    pub max_distance: f64,
    /// Smallest candidate distance (m); nearer maxima are dropped.
    pub min_distance: f64,
    /// Radius of the disc swept along each heading (m).
    pub robot_radius: f64,
    /// Depth points lower than this (m, in base_footprint) are floor, not obstacles.
    pub min_obstacle_height: f64,
    /// Depth points higher than this (m) are above the robot.
    pub max_obstacle_height: f64,
    /// Grid cells with a cost at or above this (0–100) are obstacles.
    pub occupied_threshold: i8,
    /// Unknown grid cells (−1) block.
    pub unknown_blocks: bool,
    /// Only headings some view of the panorama saw become candidates.
    pub require_view: bool,
    /// A maximum must rise this much (m) above the lowest point between it and any higher
    /// heading (topographic prominence), so that sensor noise on a wall makes no candidates.
    pub min_prominence: f64,
}

impl Default for WaypointParams {
    fn default() -> Self {
        WaypointParams {
            bins: 120,
            min_separation: PI / 6.0,
            max_candidates: 5,
            max_distance: 3.0,
            min_distance: 0.25,
            robot_radius: 0.2,
            min_obstacle_height: 0.05,
            max_obstacle_height: 1.0,
            occupied_threshold: 65,
            unknown_blocks: false,
            require_view: true,
            min_prominence: 0.1,
        }
    }
}

/// A bad waypoint parameter.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("bad waypoint parameter {name} = {value}: {why}")]
pub struct WaypointParamError {
    /// The parameter.
    pub name: &'static str,
    /// Its value.
    pub value: f64,
    /// What is wrong.
    pub why: &'static str,
}

impl WaypointParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), WaypointParamError> {
        let e = |name, value, why| Err(WaypointParamError { name, value, why });
        if !(3..=3600).contains(&self.bins) {
            return e("bins", self.bins as f64, "must be in 3..=3600");
        }
        if !(self.min_separation.is_finite() && self.min_separation >= 0.0) {
            return e(
                "min_separation",
                self.min_separation,
                "must be finite and >= 0",
            );
        }
        if !(self.max_distance.is_finite() && self.max_distance > 0.0) {
            return e("max_distance", self.max_distance, "must be > 0");
        }
        if !(self.min_distance.is_finite()
            && self.min_distance >= 0.0
            && self.min_distance <= self.max_distance)
        {
            return e(
                "min_distance",
                self.min_distance,
                "must be in [0, max_distance]",
            );
        }
        if !(self.robot_radius.is_finite() && self.robot_radius >= 0.0) {
            return e("robot_radius", self.robot_radius, "must be finite and >= 0");
        }
        if !(self.min_obstacle_height.is_finite()
            && self.max_obstacle_height.is_finite()
            && self.min_obstacle_height < self.max_obstacle_height)
        {
            return e(
                "max_obstacle_height",
                self.max_obstacle_height,
                "must be finite and above min_obstacle_height",
            );
        }
        Ok(())
    }
    /// Heading of bin `i` (rad, (−π, π]).
    pub fn bin_heading(&self, i: usize) -> f64 {
        wrap_angle(i as f64 * TAU / self.bins as f64)
    }
}

/// An occupancy grid as nav_msgs/OccupancyGrid carries it (row-major from the origin cell).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridView<'a> {
    /// Cell size (m).
    pub resolution: f64,
    /// Origin of cell (0, 0)'s corner in the grid frame: x (m).
    pub origin_x: f64,
    /// Origin y (m).
    pub origin_y: f64,
    /// Origin yaw (rad).
    pub origin_yaw: f64,
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// Cells: −1 unknown, 0–100 cost.
    pub data: &'a [i8],
}

impl<'a> GridView<'a> {
    /// A view of a nav_msgs/OccupancyGrid (`None` when `data` does not hold width × height cells
    /// or the resolution is not positive).
    pub fn from_msg(g: &'a OccupancyGrid) -> Option<Self> {
        let o = &g.info.origin;
        let q = &o.orientation;
        let yaw = (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z));
        let v = GridView {
            resolution: f64::from(g.info.resolution),
            origin_x: o.position.x,
            origin_y: o.position.y,
            origin_yaw: yaw,
            width: g.info.width,
            height: g.info.height,
            data: &g.data,
        };
        v.is_valid().then_some(v)
    }
    /// Shape and resolution are usable.
    pub fn is_valid(&self) -> bool {
        self.resolution.is_finite()
            && self.resolution > 0.0
            && self.origin_x.is_finite()
            && self.origin_y.is_finite()
            && self.origin_yaw.is_finite()
            && (self.data.len() as u64) == u64::from(self.width) * u64::from(self.height)
    }
    /// Centres of the blocking cells, in base_footprint, given the robot's pose `(x, y, yaw)` in
    /// the grid's frame; only cells within `reach` m of the robot.
    pub fn obstacles(
        &self,
        robot: (f64, f64, f64),
        params: &WaypointParams,
        reach: f64,
    ) -> Vec<[f64; 2]> {
        let mut out = Vec::new();
        if !self.is_valid() {
            return out;
        }
        let (oc, os) = (self.origin_yaw.cos(), self.origin_yaw.sin());
        let (rc, rs) = (robot.2.cos(), robot.2.sin());
        let w = self.width as usize;
        for (i, &c) in self.data.iter().enumerate() {
            let blocks = c >= params.occupied_threshold || (c < 0 && params.unknown_blocks);
            if !blocks {
                continue;
            }
            let (cx, cy) = (
                ((i % w) as f64 + 0.5) * self.resolution,
                ((i / w) as f64 + 0.5) * self.resolution,
            );
            let gx = self.origin_x + oc * cx - os * cy - robot.0;
            let gy = self.origin_y + os * cx + oc * cy - robot.1;
            if gx * gx + gy * gy > reach * reach {
                continue;
            }
            out.push([rc * gx + rs * gy, -rs * gx + rc * gy]);
        }
        out
    }
}

/// Obstacle points (x, y in base_footprint) of depth points between the obstacle heights.
pub fn depth_obstacles(points: &[DepthPoint], params: &WaypointParams) -> Vec<[f64; 2]> {
    points
        .iter()
        .filter(|p| {
            let z = f64::from(p.p.z);
            z >= params.min_obstacle_height && z <= params.max_obstacle_height
        })
        .map(|p| [f64::from(p.p.x), f64::from(p.p.y)])
        .collect()
}

/// Rotates obstacle points by `yaw` (rad): points seen in the base_footprint of a view captured
/// `yaw` counter-clockwise of the panorama's start, into the start frame.
pub fn rotate_points(points: &mut [[f64; 2]], yaw: f64) {
    let (c, s) = (yaw.cos(), yaw.sin());
    for p in points {
        *p = [c * p[0] - s * p[1], s * p[0] + c * p[1]];
    }
}

/// Free distance per heading bin (m, capped at `max_distance`).
pub fn free_distances(obstacles: &[[f64; 2]], params: &WaypointParams) -> Vec<f64> {
    let n = params.bins.max(1);
    let r = params.robot_radius;
    let reach = params.max_distance + r;
    let near: Vec<[f64; 2]> = obstacles
        .iter()
        .copied()
        .filter(|p| {
            p[0].is_finite() && p[1].is_finite() && p[0] * p[0] + p[1] * p[1] <= reach * reach
        })
        .collect();
    (0..n)
        .map(|i| {
            let th = i as f64 * TAU / n as f64;
            let (dx, dy) = (th.cos(), th.sin());
            let mut free = params.max_distance;
            for p in &near {
                let along = p[0] * dx + p[1] * dy;
                if along <= 0.0 {
                    continue;
                }
                let perp = (p[0] * dy - p[1] * dx).abs();
                if perp >= r {
                    continue;
                }
                let hit = along - (r * r - perp * perp).sqrt();
                free = free.min(hit.max(0.0));
            }
            free
        })
        .collect()
}

/// Prominence of the plateau `free[first .. first + len]` (circular): its height above the
/// higher of the two lowest points met walking each way until a higher value (or all round).
fn prominence(free: &[f64], first: usize, len: usize) -> f64 {
    let n = free.len();
    let v = free[first];
    let walk = |dir: isize| {
        let mut lowest = v;
        let start = if dir > 0 { first + len - 1 } else { first };
        for k in 1..n {
            let i = (start as isize + dir * k as isize).rem_euclid(n as isize) as usize;
            if free[i] > v {
                return lowest;
            }
            lowest = lowest.min(free[i]);
        }
        // No higher heading: the global maximum, measured from the lowest of all.
        lowest
    };
    v - walk(-1).max(walk(1))
}

/// A place the agent could move to next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WaypointCandidate {
    /// Heading (rad, base_footprint, (−π, π]).
    pub heading: f64,
    /// Distance (m, ≤ `max_distance`).
    pub distance: f64,
    /// The heading bin.
    pub bin: usize,
    /// Index of the panorama view that saw this heading (`None` without a panorama).
    pub view: Option<usize>,
}

/// Local maxima of `free` (circular; a plateau counts once, at its centre), at least
/// `min_separation` apart (greedy by distance), at most `max_candidates`.
pub fn waypoint_candidates(
    free: &[f64],
    panorama: Option<&Panorama>,
    params: &WaypointParams,
) -> Vec<WaypointCandidate> {
    let n = free.len();
    if n == 0 {
        return Vec::new();
    }
    // Headings no view saw have no depth evidence: they count as blocked, so that a field of view
    // edge ends a plateau instead of the unseen rear looking open.
    let masked: Vec<f64>;
    let free = match panorama {
        Some(p) if params.require_view => {
            masked = (0..n)
                .map(|i| {
                    if p.view_seeing(wrap_angle(i as f64 * TAU / n as f64))
                        .is_some()
                    {
                        free[i]
                    } else {
                        0.0
                    }
                })
                .collect();
            &masked[..]
        }
        _ => free,
    };
    // Runs of equal values, circular.
    let start = (0..n).find(|&i| free[i] != free[(i + n - 1) % n]);
    let mut peaks: Vec<(f64, usize)> = Vec::new();
    match start {
        // Flat all round: one candidate ahead.
        None => peaks.push((free[0], 0)),
        Some(s) => {
            let mut runs: Vec<(usize, usize)> = Vec::new(); // (first index, length)
            let mut i = 0;
            while i < n {
                let first = (s + i) % n;
                let mut len = 1;
                while len < n && free[(first + len) % n] == free[first] {
                    len += 1;
                }
                runs.push((first, len));
                i += len;
            }
            let m = runs.len();
            for k in 0..m {
                let (first, len) = runs[k];
                let v = free[first];
                let prev = free[runs[(k + m - 1) % m].0];
                let next = free[runs[(k + 1) % m].0];
                if v > prev && v > next && prominence(free, first, len) >= params.min_prominence {
                    peaks.push((v, (first + len / 2) % n));
                }
            }
        }
    }
    peaks.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let mut out: Vec<WaypointCandidate> = Vec::new();
    for (v, bin) in peaks {
        if out.len() >= params.max_candidates {
            break;
        }
        let distance = v.min(params.max_distance);
        if distance < params.min_distance {
            continue;
        }
        let heading = wrap_angle(bin as f64 * TAU / n as f64);
        if out
            .iter()
            .any(|c| wrap_angle(c.heading - heading).abs() < params.min_separation - 1e-9)
        {
            continue;
        }
        let view = panorama.and_then(|p| p.view_seeing(heading));
        if params.require_view && panorama.is_some() && view.is_none() {
            continue;
        }
        out.push(WaypointCandidate {
            heading,
            distance,
            bin,
            view,
        });
    }
    out
}
