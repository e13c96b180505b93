//! Free space for the Leo's footprint and geodesic distances over it.
//!
//! The world is rasterised at [`RESOLUTION`]; an exact Euclidean distance transform gives each
//! cell's clearance (distance from its centre to the nearest obstacle cell's centre, minus half a
//! cell). A cell is *free* when the footprint's circumscribed circle fits ([`ROBOT_RADIUS`]): the
//! robot can stand there at any heading, turn in place, and leave along any free path. Geodesic
//! distances are Dijkstra over free cells with 16 neighbours (the 8 king moves and the 8 knight
//! moves, a knight move allowed only when the two cells it crosses are free): at most 2.7 % longer
//! than the true shortest path in open space (8 neighbours: 8.2 %).

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use crate::world::{P2, Unreachable, World};

/// Cell edge, m.
pub const RESOLUTION: f64 = 0.05;
/// Radius of the circle circumscribing the 0.704 × 0.540 m footprint, m (0.4437), rounded up.
pub const ROBOT_RADIUS: f64 = 0.45;

/// A geodesic distance field: metres from every cell to a target set (`f32::INFINITY` where
/// unreachable).
pub type Field = Vec<f32>;

/// The rasterised world.
#[derive(Debug, Clone)]
pub struct Grid {
    /// Lower-left corner of cell (0, 0), m.
    pub origin: P2,
    /// Cells along x.
    pub width: usize,
    /// Cells along y.
    pub height: usize,
    /// Clearance of each cell, m (0 inside obstacles).
    pub clearance: Vec<f32>,
    /// Room index of each cell centre (`u16::MAX`: none).
    pub room: Vec<u16>,
}

#[derive(Copy, Clone, PartialEq)]
struct Item(f32, u32);
impl Eq for Item {}
impl PartialOrd for Item {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Item {
    fn cmp(&self, o: &Self) -> Ordering {
        o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
    }
}

/// 1-D squared distance transform (Felzenszwalb & Huttenlocher).
fn edt_1d(f: &[f64], d: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    let mut k = 0usize;
    v[0] = 0;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in 1..n {
        loop {
            let p = v[k];
            let s =
                ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q as f64 - p as f64));
            // z[0] is -inf, so k never goes below 0
            if s <= z[k] {
                k -= 1;
                continue;
            }
            k += 1;
            v[k] = q;
            z[k] = s;
            z[k + 1] = f64::INFINITY;
            break;
        }
    }
    k = 0;
    for (q, dq) in d.iter_mut().enumerate().take(n) {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        let dx = q as f64 - p as f64;
        *dq = dx * dx + f[p];
    }
}

impl Grid {
    /// Rasterise a world (a 1 m margin around it is outside, i.e. blocked).
    pub fn new(world: &World) -> Grid {
        let origin = [world.min[0] - 0.5, world.min[1] - 0.5];
        let width = ((world.max[0] - origin[0] + 0.5) / RESOLUTION).ceil() as usize;
        let height = ((world.max[1] - origin[1] + 0.5) / RESOLUTION).ceil() as usize;
        let n = width * height;
        let mut occ = vec![false; n];
        for o in &world.obstacles {
            let cs = o.rect.corners();
            let lo = [0, 1].map(|a| cs.iter().map(|p| p[a]).fold(f64::INFINITY, f64::min));
            let hi = [0, 1].map(|a| cs.iter().map(|p| p[a]).fold(f64::NEG_INFINITY, f64::max));
            let i0 = (((lo[0] - origin[0]) / RESOLUTION).floor().max(0.0)) as usize;
            let j0 = (((lo[1] - origin[1]) / RESOLUTION).floor().max(0.0)) as usize;
            let i1 = (((hi[0] - origin[0]) / RESOLUTION).ceil() as usize).min(width);
            let j1 = (((hi[1] - origin[1]) / RESOLUTION).ceil() as usize).min(height);
            for j in j0..j1 {
                for i in i0..i1 {
                    let c = [
                        origin[0] + (i as f64 + 0.5) * RESOLUTION,
                        origin[1] + (j as f64 + 0.5) * RESOLUTION,
                    ];
                    // A cell whose square touches the box counts as occupied.
                    if o.rect.contains(c, RESOLUTION * 0.7072) {
                        occ[j * width + i] = true;
                    }
                }
            }
        }
        // The border is blocked.
        for i in 0..width {
            occ[i] = true;
            occ[(height - 1) * width + i] = true;
        }
        for j in 0..height {
            occ[j * width] = true;
            occ[j * width + width - 1] = true;
        }
        // Exact EDT, two passes.
        let big = 1e18;
        let mut g = vec![0.0f64; n];
        let m = width.max(height);
        let (mut f, mut d, mut v, mut z) = (
            vec![0.0; m],
            vec![0.0; m],
            vec![0usize; m],
            vec![0.0; m + 1],
        );
        for i in 0..width {
            for j in 0..height {
                f[j] = if occ[j * width + i] { 0.0 } else { big };
            }
            edt_1d(&f[..height], &mut d[..height], &mut v, &mut z);
            for j in 0..height {
                g[j * width + i] = d[j];
            }
        }
        let mut clearance = vec![0.0f32; n];
        for j in 0..height {
            f[..width].copy_from_slice(&g[j * width..(j + 1) * width]);
            edt_1d(&f[..width], &mut d[..width], &mut v, &mut z);
            for i in 0..width {
                let dist = d[i].sqrt() * RESOLUTION - RESOLUTION / 2.0;
                clearance[j * width + i] = dist.max(0.0) as f32;
            }
        }
        let mut room = vec![u16::MAX; n];
        for j in 0..height {
            for i in 0..width {
                let c = [
                    origin[0] + (i as f64 + 0.5) * RESOLUTION,
                    origin[1] + (j as f64 + 0.5) * RESOLUTION,
                ];
                if let Some(r) = world.room_at(c) {
                    room[j * width + i] = r as u16;
                }
            }
        }
        Grid {
            origin,
            width,
            height,
            clearance,
            room,
        }
    }

    /// The cell containing `p`, if on the grid.
    pub fn cell(&self, p: P2) -> Option<usize> {
        let i = ((p[0] - self.origin[0]) / RESOLUTION).floor();
        let j = ((p[1] - self.origin[1]) / RESOLUTION).floor();
        if i < 0.0 || j < 0.0 || i >= self.width as f64 || j >= self.height as f64 {
            return None;
        }
        Some(j as usize * self.width + i as usize)
    }

    /// Centre of cell `c`, m.
    pub fn center(&self, c: usize) -> P2 {
        let (i, j) = (c % self.width, c / self.width);
        [
            self.origin[0] + (i as f64 + 0.5) * RESOLUTION,
            self.origin[1] + (j as f64 + 0.5) * RESOLUTION,
        ]
    }

    /// True when the robot fits in cell `c` at any heading.
    pub fn free(&self, c: usize) -> bool {
        f64::from(self.clearance[c]) >= ROBOT_RADIUS
    }

    /// Dijkstra from `sources` (distance 0) over free cells; `cost(cell)` ≥ 1 multiplies each
    /// step's length by the cost of the cell entered.
    pub fn field_with(&self, sources: &[usize], cost: impl Fn(usize) -> f32) -> Field {
        let n = self.width * self.height;
        let mut dist = vec![f32::INFINITY; n];
        let mut heap = BinaryHeap::new();
        for &s in sources {
            if s < n && self.free(s) {
                dist[s] = 0.0;
                heap.push(Item(0.0, s as u32));
            }
        }
        let w = self.width as i64;
        let r = RESOLUTION as f32;
        const STEPS: [(i64, i64, f32); 16] = [
            (1, 0, 1.0),
            (-1, 0, 1.0),
            (0, 1, 1.0),
            (0, -1, 1.0),
            (1, 1, std::f32::consts::SQRT_2),
            (1, -1, std::f32::consts::SQRT_2),
            (-1, 1, std::f32::consts::SQRT_2),
            (-1, -1, std::f32::consts::SQRT_2),
            (2, 1, 2.236_068),
            (2, -1, 2.236_068),
            (-2, 1, 2.236_068),
            (-2, -1, 2.236_068),
            (1, 2, 2.236_068),
            (1, -2, 2.236_068),
            (-1, 2, 2.236_068),
            (-1, -2, 2.236_068),
        ];
        while let Some(Item(d, c)) = heap.pop() {
            let c = c as usize;
            if d > dist[c] {
                continue;
            }
            let (ci, cj) = ((c as i64) % w, (c as i64) / w);
            for &(di, dj, len) in &STEPS {
                let (ni, nj) = (ci + di, cj + dj);
                if ni < 0 || nj < 0 || ni >= w || nj >= self.height as i64 {
                    continue;
                }
                let nc = (nj * w + ni) as usize;
                if !self.free(nc) {
                    continue;
                }
                if di.abs() + dj.abs() == 3 {
                    // knight move: both cells it passes must be free
                    let (a, b) = if di.abs() == 2 {
                        (
                            (cj * w + ci + di / 2) as usize,
                            (nj * w + ci + di / 2) as usize,
                        )
                    } else {
                        (
                            ((cj + dj / 2) * w + ci) as usize,
                            ((cj + dj / 2) * w + ni) as usize,
                        )
                    };
                    if !self.free(a) || !self.free(b) {
                        continue;
                    }
                } else if di != 0 && dj != 0 {
                    let a = (cj * w + ni) as usize;
                    let b = (nj * w + ci) as usize;
                    if !self.free(a) || !self.free(b) {
                        continue;
                    }
                }
                let nd = d + len * r * cost(nc);
                if nd < dist[nc] {
                    dist[nc] = nd;
                    heap.push(Item(nd, nc as u32));
                }
            }
        }
        dist
    }

    /// Geodesic distance field to `sources`, m.
    pub fn field(&self, sources: &[usize]) -> Field {
        self.field_with(sources, |_| 1.0)
    }

    /// Geodesic distance from point `p` in a field: the field at the nearest free cell within
    /// 0.5 m (plus the straight distance to it), or infinity.
    pub fn lookup(&self, field: &Field, p: P2) -> f64 {
        let Some(c) = self.cell(p) else {
            return f64::INFINITY;
        };
        if self.free(c) {
            return f64::from(field[c]);
        }
        let (ci, cj) = ((c % self.width) as i64, (c / self.width) as i64);
        let k = (0.5 / RESOLUTION) as i64;
        let mut best = f64::INFINITY;
        for dj in -k..=k {
            for di in -k..=k {
                let (i, j) = (ci + di, cj + dj);
                if i < 0 || j < 0 || i >= self.width as i64 || j >= self.height as i64 {
                    continue;
                }
                let n = (j * self.width as i64 + i) as usize;
                if self.free(n) && field[n].is_finite() {
                    let q = self.center(n);
                    let d = f64::from(field[n]) + (q[0] - p[0]).hypot(q[1] - p[1]);
                    best = best.min(d);
                }
            }
        }
        best
    }

    /// Free cells where an object goal counts as reached: in the object's room and within
    /// `radius` of its centre.
    pub fn object_region(&self, world: &World, object: usize, radius: f64) -> Vec<usize> {
        let o = &world.objects[object];
        (0..self.width * self.height)
            .filter(|&c| {
                let p = self.center(c);
                self.free(c)
                    && self.room[c] == o.room as u16
                    && (p[0] - o.position[0]).hypot(p[1] - o.position[1]) <= radius
            })
            .collect()
    }

    /// Free cells inside room `room`.
    pub fn room_region(&self, room: usize) -> Vec<usize> {
        (0..self.width * self.height)
            .filter(|&c| self.free(c) && self.room[c] == room as u16)
            .collect()
    }

    /// The free cell nearest the first room's centroid (the reachability root).
    pub fn root(&self, world: &World) -> Option<usize> {
        let c = world.rooms.first()?.centroid();
        let mut best = None;
        let mut bd = f64::INFINITY;
        for cell in 0..self.width * self.height {
            if self.free(cell) && self.room[cell] == 0 {
                let p = self.center(cell);
                let d = (p[0] - c[0]).hypot(p[1] - c[1]);
                if d < bd {
                    bd = d;
                    best = Some(cell);
                }
            }
        }
        best
    }

    /// The first object or room that the robot cannot reach from [`Grid::root`] (None: all).
    pub fn unreachable(&self, world: &World) -> Option<Unreachable> {
        let Some(root) = self.root(world) else {
            return Some(Unreachable::Room(0));
        };
        let field = self.field(&[root]);
        for i in 0..world.objects.len() {
            if !self
                .object_region(world, i, crate::metrics::SUCCESS_RADIUS)
                .iter()
                .any(|&c| field[c].is_finite())
            {
                return Some(Unreachable::Object(i));
            }
        }
        for r in 0..world.rooms.len() {
            if !self.room_region(r).iter().any(|&c| field[c].is_finite()) {
                return Some(Unreachable::Room(r));
            }
        }
        None
    }

    /// Steepest descent from `p` along `field` to a cell with value 0: the cell centres passed.
    pub fn descend(&self, field: &Field, p: P2) -> Vec<P2> {
        let mut out = Vec::new();
        let Some(mut c) = self.cell(p) else {
            return out;
        };
        if !field[c].is_finite() {
            // start from the best free neighbour within 0.5 m
            let k = 10i64;
            let (ci, cj) = ((c % self.width) as i64, (c / self.width) as i64);
            let mut best = f32::INFINITY;
            for dj in -k..=k {
                for di in -k..=k {
                    let (i, j) = (ci + di, cj + dj);
                    if i >= 0 && j >= 0 && i < self.width as i64 && j < self.height as i64 {
                        let n = (j * self.width as i64 + i) as usize;
                        if field[n] < best {
                            best = field[n];
                            c = n;
                        }
                    }
                }
            }
            if !best.is_finite() {
                return out;
            }
        }
        out.push(self.center(c));
        let w = self.width as i64;
        for _ in 0..self.width * self.height {
            if field[c] <= 0.0 {
                break;
            }
            let (ci, cj) = ((c as i64) % w, (c as i64) / w);
            let mut best = (field[c], c);
            for dj in -2i64..=2 {
                for di in -2i64..=2 {
                    if di.abs() == 2 && dj.abs() == 2 || di.abs() + dj.abs() == 4 {
                        continue;
                    }
                    let (i, j) = (ci + di, cj + dj);
                    if i < 0 || j < 0 || i >= w || j >= self.height as i64 {
                        continue;
                    }
                    let n = (j * w + i) as usize;
                    if field[n] < best.0 {
                        best = (field[n], n);
                    }
                }
            }
            if best.1 == c {
                break;
            }
            c = best.1;
            out.push(self.center(c));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn open_room() -> World {
        World::parse(
            "name: t\nrooms:\n  - name: a\n    polygon: [[0,0],[10,0],[10,6],[0,6]]\nwalls:\n  - {from: [0,0], to: [10,0]}\n  - {from: [10,0], to: [10,6]}\n  - {from: [10,6], to: [0,6]}\n  - {from: [0,6], to: [0,0]}\n",
            "t.yaml",
        )
        .expect("world")
    }

    #[test]
    fn clearance_is_distance_to_the_wall() {
        let w = open_room();
        let g = Grid::new(&w);
        // (5, 3): 2.95 m to the wall faces at y = 0.05 and y = 5.95.
        let c = g.cell([5.0, 3.0]).expect("cell");
        let cl = f64::from(g.clearance[c]);
        assert!((cl - 2.95).abs() < 0.08, "{cl}");
        let c = g.cell([1.0, 3.0]).expect("cell");
        assert!((f64::from(g.clearance[c]) - 0.95).abs() < 0.08);
        assert!(!g.free(g.cell([0.3, 3.0]).expect("cell")));
    }

    #[test]
    fn geodesic_in_open_space_is_close_to_euclid() {
        let w = open_room();
        let g = Grid::new(&w);
        let src = g.cell([2.0, 2.0]).expect("cell");
        let f = g.field(&[src]);
        for (p, d) in [
            ([6.0, 2.0], 4.0),
            ([2.0, 4.5], 2.5),
            ([6.0, 4.0], 20f64.sqrt()),
            ([8.0, 5.0], 45f64.sqrt()),
        ] {
            let got = g.lookup(&f, p);
            assert!(
                got >= d - 0.08 && got <= d * 1.027 + 0.08,
                "{p:?}: {got} vs {d}"
            );
        }
    }

    #[test]
    fn geodesic_goes_round_a_wall() {
        // A wall from (5, 0) to (5, 4) with the gap above: from (3, 1) to (7, 1) the shortest path
        // goes over (5, 4 + clearance).
        let w = World::parse(
            "name: t\nrooms:\n  - name: a\n    polygon: [[0,0],[10,0],[10,6],[0,6]]\nwalls:\n  - {from: [0,0], to: [10,0]}\n  - {from: [10,0], to: [10,6]}\n  - {from: [10,6], to: [0,6]}\n  - {from: [0,6], to: [0,0]}\n  - {from: [5,0], to: [5,4]}\n",
            "t.yaml",
        )
        .expect("world");
        let g = Grid::new(&w);
        let f = g.field(&[g.cell([3.0, 1.0]).expect("cell")]);
        // Around the wall's end: corner point (5, 4.05 + 0.45 + ε) ~ (5, 4.5).
        let corner = [5.0, 4.05 + ROBOT_RADIUS];
        let d = 2.0 * (2f64.powi(2) + (corner[1] - 1.0).powi(2)).sqrt();
        let got = g.lookup(&f, [7.0, 1.0]);
        assert!(got >= d - 0.05 && got <= d * 1.03 + 0.1, "{got} vs {d}");
    }
}
