//! 2D geometry: points, rigid transforms, the footprint shapes and the exact time to collision of a
//! unicycle arc.
//!
//! Entry points: [`Pose2::compose`], [`Pose2::inverse`], [`Pose2::transform_point`],
//! [`Polygon::contains_point`], [`Polygon::inflate`], [`Shape::contains_point`],
//! [`Shape::time_to_collision_arc`], [`Shape::distance_point`], [`pose_on_arc`].
//!
//! # Arc model
//! A robot moving with constant `(v, ω)` (m/s, rad/s) from the origin of its own frame rotates about its
//! instantaneous centre of rotation `c = (0, v/ω)`, fixed in the robot frame. Seen from the robot, a
//! static obstacle point therefore turns about `c` by `-ω t`: it stays on the circle of radius
//! `|q - c|`. The first contact with the footprint is the first intersection of that circle (traversed in
//! that direction) with an edge of the footprint, which is solved in closed form per edge. For `ω = 0`
//! the point moves on the line `q - (v t, 0)`. Both are exact up to floating-point rounding.

/// Below this |ω| (rad/s) an arc is treated as a straight line. Over 10 m the lateral error is
/// `d² ω / (2 v) ≤ 5e-9 m` for `v ≥ 0.01 m/s`.
pub const STRAIGHT_OMEGA_EPS: f64 = 1e-12;

/// A point or vector in the plane, in metres, in the frame its owner names.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Vec2 {
    /// x in m.
    pub x: f64,
    /// y in m.
    pub y: f64,
}

#[allow(clippy::should_implement_trait)] // small by-value helpers, no operator overloading
impl Vec2 {
    /// A point from its coordinates.
    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }
    /// `self - o`.
    pub fn sub(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x - o.x, self.y - o.y)
    }
    /// `self + o`.
    pub fn add(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x + o.x, self.y + o.y)
    }
    /// `self * s`.
    pub fn scale(self, s: f64) -> Vec2 {
        Vec2::new(self.x * s, self.y * s)
    }
    /// Dot product.
    pub fn dot(self, o: Vec2) -> f64 {
        self.x * o.x + self.y * o.y
    }
    /// z of the cross product.
    pub fn cross(self, o: Vec2) -> f64 {
        self.x * o.y - self.y * o.x
    }
    /// Euclidean norm.
    pub fn norm(self) -> f64 {
        self.x.hypot(self.y)
    }
    /// True when both coordinates are finite.
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
}

/// A rigid transform of the plane (SE(2)): rotate by `yaw`, then translate by `(x, y)`.
/// `a_T_b` maps points of frame `b` into frame `a`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose2 {
    /// Translation x in m.
    pub x: f64,
    /// Translation y in m.
    pub y: f64,
    /// Rotation in rad.
    pub yaw: f64,
}

impl Pose2 {
    /// The identity transform.
    pub const IDENTITY: Pose2 = Pose2 {
        x: 0.0,
        y: 0.0,
        yaw: 0.0,
    };
    /// A transform from translation and yaw.
    pub const fn new(x: f64, y: f64, yaw: f64) -> Self {
        Self { x, y, yaw }
    }
    /// Maps a point of the child frame into the parent frame.
    pub fn transform_point(&self, p: Vec2) -> Vec2 {
        let (s, c) = self.yaw.sin_cos();
        Vec2::new(self.x + c * p.x - s * p.y, self.y + s * p.x + c * p.y)
    }
    /// `self ∘ other` (apply `other` first).
    pub fn compose(&self, other: &Pose2) -> Pose2 {
        let t = self.transform_point(Vec2::new(other.x, other.y));
        Pose2::new(t.x, t.y, normalize_angle(self.yaw + other.yaw))
    }
    /// The inverse transform.
    pub fn inverse(&self) -> Pose2 {
        let (s, c) = self.yaw.sin_cos();
        Pose2::new(
            -(c * self.x + s * self.y),
            s * self.x - c * self.y,
            -self.yaw,
        )
    }
    /// True when all fields are finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.yaw.is_finite()
    }
}

/// Wraps an angle into (-π, π].
pub fn normalize_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut r = a % two_pi;
    if r <= -std::f64::consts::PI {
        r += two_pi;
    } else if r > std::f64::consts::PI {
        r -= two_pi;
    }
    r
}

/// Pose reached after moving `t` seconds at constant `(v, ω)` from the origin (exact unicycle arc).
pub fn pose_on_arc(v: f64, w: f64, t: f64) -> Pose2 {
    let th = w * t;
    if w.abs() < STRAIGHT_OMEGA_EPS {
        return Pose2::new(v * t, 0.0, th);
    }
    let r = v / w;
    Pose2::new(r * th.sin(), r * (1.0 - th.cos()), th)
}

/// Error building a footprint polygon.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GeomError {
    /// Fewer than three vertices.
    #[error("polygon needs at least 3 vertices (got {0})")]
    TooFewVertices(usize),
    /// A non-finite coordinate.
    #[error("polygon vertex {index} is not finite ({x}, {y})")]
    NonFinite {
        /// Vertex index.
        index: usize,
        /// x.
        x: f64,
        /// y.
        y: f64,
    },
    /// Zero or tiny area (collinear or repeated vertices).
    #[error("polygon has no area (|area| = {0:e} m²)")]
    Degenerate(f64),
    /// Two non-adjacent edges cross.
    #[error("polygon edges {0} and {1} cross (not a simple polygon)")]
    SelfIntersecting(usize, usize),
}

/// A simple polygon (counter-clockwise after construction) in the robot frame, metres.
/// Invariants: ≥ 3 finite vertices, non-zero area, no crossing edges.
#[derive(Debug, Clone, PartialEq)]
pub struct Polygon {
    vertices: Vec<Vec2>,
}

impl Polygon {
    /// Builds a polygon, checking the invariants; clockwise input is reversed.
    pub fn new(mut vertices: Vec<Vec2>) -> Result<Self, GeomError> {
        if vertices.len() < 3 {
            return Err(GeomError::TooFewVertices(vertices.len()));
        }
        for (index, v) in vertices.iter().enumerate() {
            if !v.is_finite() {
                return Err(GeomError::NonFinite {
                    index,
                    x: v.x,
                    y: v.y,
                });
            }
        }
        let n = vertices.len();
        for i in 0..n {
            for j in (i + 1)..n {
                if j == i + 1 || (i == 0 && j == n - 1) {
                    continue;
                }
                let (a, b) = (vertices[i], vertices[(i + 1) % n]);
                let (c, d) = (vertices[j], vertices[(j + 1) % n]);
                if segments_intersect(a, b, c, d) {
                    return Err(GeomError::SelfIntersecting(i, j));
                }
            }
        }
        let area = signed_area(&vertices);
        if area.is_nan() || area.abs() <= 1e-9 {
            return Err(GeomError::Degenerate(area.abs()));
        }
        if area < 0.0 {
            vertices.reverse();
        }
        Ok(Self { vertices })
    }

    /// An axis-aligned rectangle centred at the origin, `length` along x and `width` along y (m).
    pub fn rectangle(length: f64, width: f64) -> Result<Self, GeomError> {
        let (hx, hy) = (length / 2.0, width / 2.0);
        Self::new(vec![
            Vec2::new(hx, hy),
            Vec2::new(-hx, hy),
            Vec2::new(-hx, -hy),
            Vec2::new(hx, -hy),
        ])
    }

    /// Vertices, counter-clockwise.
    pub fn vertices(&self) -> &[Vec2] {
        &self.vertices
    }

    /// Edges as `(start, end)` pairs.
    pub fn edges(&self) -> impl Iterator<Item = (Vec2, Vec2)> + '_ {
        let n = self.vertices.len();
        (0..n).map(move |i| (self.vertices[i], self.vertices[(i + 1) % n]))
    }

    /// Point-in-polygon (crossing number); points on the boundary count as inside (within rounding).
    pub fn contains_point(&self, p: Vec2) -> bool {
        let mut inside = false;
        for (a, b) in self.edges() {
            if distance_point_segment(p, a, b) <= 1e-12 {
                return true;
            }
            if (a.y > p.y) != (b.y > p.y) {
                let x = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
                if p.x < x {
                    inside = !inside;
                }
            }
        }
        inside
    }

    /// The polygon grown outward by `margin` m: each edge is moved out by `margin` and adjacent edges
    /// are intersected (mitred corners). Exact for convex polygons; for reflex corners the mitre is
    /// still a superset of the margin. `margin` = 0 returns a copy.
    pub fn inflate(&self, margin: f64) -> Result<Polygon, GeomError> {
        if margin == 0.0 {
            return Ok(self.clone());
        }
        let n = self.vertices.len();
        let mut out = Vec::with_capacity(n);
        for i in 0..n {
            let prev = self.vertices[(i + n - 1) % n];
            let cur = self.vertices[i];
            let next = self.vertices[(i + 1) % n];
            let n1 = outward_normal(prev, cur);
            let n2 = outward_normal(cur, next);
            let bis = n1.add(n2);
            let denom = 1.0 + n1.dot(n2);
            let offset = if denom.abs() < 1e-12 {
                n1.scale(margin)
            } else {
                bis.scale(margin / denom)
            };
            out.push(cur.add(offset));
        }
        Polygon::new(out)
    }

    /// Largest distance of a vertex from the origin, m.
    pub fn max_radius(&self) -> f64 {
        self.vertices.iter().map(|v| v.norm()).fold(0.0, f64::max)
    }

    /// Distance from `p` to the polygon: 0 inside, else the distance to the nearest edge (m).
    pub fn distance_point(&self, p: Vec2) -> f64 {
        if self.contains_point(p) {
            return 0.0;
        }
        // One square root for the nearest edge (not a `hypot` per edge: this runs for every
        // occupied cell near the footprint on every scan).
        self.edges()
            .map(|(a, b)| distance_sq_point_segment(p, a, b))
            .fold(f64::INFINITY, f64::min)
            .sqrt()
    }
}

fn outward_normal(a: Vec2, b: Vec2) -> Vec2 {
    // CCW polygon: outward normal of edge a->b is (dy, -dx) normalised.
    let d = b.sub(a);
    let l = d.norm();
    Vec2::new(d.y / l, -d.x / l)
}

fn signed_area(v: &[Vec2]) -> f64 {
    let n = v.len();
    (0..n).map(|i| v[i].cross(v[(i + 1) % n])).sum::<f64>() / 2.0
}

fn segments_intersect(a: Vec2, b: Vec2, c: Vec2, d: Vec2) -> bool {
    let d1 = b.sub(a).cross(c.sub(a));
    let d2 = b.sub(a).cross(d.sub(a));
    let d3 = d.sub(c).cross(a.sub(c));
    let d4 = d.sub(c).cross(b.sub(c));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    let on = |p: Vec2, q: Vec2, r: Vec2| distance_point_segment(r, p, q) < 1e-12;
    on(a, b, c) || on(a, b, d) || on(c, d, a) || on(c, d, b)
}

/// Distance from `p` to the segment `a`–`b`, m.
pub fn distance_point_segment(p: Vec2, a: Vec2, b: Vec2) -> f64 {
    distance_sq_point_segment(p, a, b).sqrt()
}

/// Squared distance from `p` to segment `a`–`b`.
fn distance_sq_point_segment(p: Vec2, a: Vec2, b: Vec2) -> f64 {
    let ab = b.sub(a);
    let l2 = ab.dot(ab);
    let t = if l2 > 0.0 {
        (p.sub(a).dot(ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let d = p.sub(a.add(ab.scale(t)));
    d.dot(d)
}

/// A footprint or zone shape in the robot frame.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// A simple polygon.
    Polygon(Polygon),
    /// A disc centred on the frame origin; radius in m, > 0.
    Circle(f64),
}

/// Precomputed per-(shape, v, ω) quantities for [`Shape::time_to_collision_arc`] over many points.
#[derive(Debug, Clone, Copy)]
pub struct ArcQuery {
    v: f64,
    w: f64,
    horizon: f64,
    /// Centre of rotation (arcs) in the robot frame.
    c: Vec2,
    straight: bool,
    /// Squared radius of a disc around the origin outside which no point can be reached in `horizon`.
    reach2: f64,
    /// Annulus about `c` that the footprint sweeps (arcs), squared bounds.
    rmin2: f64,
    rmax2: f64,
    /// y-extent of the shape (straight motion).
    ymin: f64,
    ymax: f64,
}

impl Shape {
    /// Point containment (boundary counts as inside).
    pub fn contains_point(&self, p: Vec2) -> bool {
        match self {
            Shape::Polygon(poly) => poly.contains_point(p),
            Shape::Circle(r) => p.norm() <= *r,
        }
    }

    /// Distance from `p` to the shape (0 inside), m.
    pub fn distance_point(&self, p: Vec2) -> f64 {
        match self {
            Shape::Polygon(poly) => poly.distance_point(p),
            Shape::Circle(r) => (p.norm() - r).max(0.0),
        }
    }

    /// Largest distance of a shape point from the origin, m.
    pub fn max_radius(&self) -> f64 {
        match self {
            Shape::Polygon(p) => p.max_radius(),
            Shape::Circle(r) => *r,
        }
    }

    /// Prepares a query for motion `(v, ω)` looking `horizon` s ahead.
    pub fn arc_query(&self, v: f64, w: f64, horizon: f64) -> ArcQuery {
        let rho = self.max_radius();
        let reach = rho + (v.abs() + w.abs() * rho) * horizon;
        let straight = w.abs() < STRAIGHT_OMEGA_EPS;
        let c = if straight {
            Vec2::default()
        } else {
            Vec2::new(0.0, v / w)
        };
        let (mut ymin, mut ymax, rmin, mut rmax);
        ymin = f64::INFINITY;
        ymax = f64::NEG_INFINITY;
        rmax = 0.0;
        match self {
            Shape::Polygon(p) => {
                for v in p.vertices() {
                    ymin = ymin.min(v.y);
                    ymax = ymax.max(v.y);
                    rmax = f64::max(rmax, v.sub(c).norm());
                }
                rmin = p.distance_point(c);
            }
            Shape::Circle(r) => {
                ymin = -r;
                ymax = *r;
                let d = c.norm();
                rmax = d + r;
                rmin = (d - r).max(0.0);
            }
        }
        ArcQuery {
            v,
            w,
            horizon,
            c,
            straight,
            reach2: reach * reach,
            rmin2: (rmin - 1e-9).max(0.0).powi(2),
            rmax2: (rmax + 1e-9).powi(2),
            ymin: ymin - 1e-9,
            ymax: ymax + 1e-9,
        }
    }

    /// Exact first time `t ∈ [0, horizon]` at which the static point `q` (robot frame at t = 0) touches
    /// the shape while the robot moves at constant `(v, ω)`; `None` if it does not within the horizon.
    pub fn time_to_collision_arc(&self, q: &ArcQuery, p: Vec2) -> Option<f64> {
        if p.dot(p) > q.reach2 {
            return None;
        }
        if q.straight {
            if p.y < q.ymin || p.y > q.ymax {
                return None;
            }
        } else {
            let d2 = p.sub(q.c).dot(p.sub(q.c));
            if d2 < q.rmin2 || d2 > q.rmax2 {
                return None;
            }
        }
        if self.contains_point(p) {
            return Some(0.0);
        }
        let t = if q.straight {
            if q.v == 0.0 {
                return None;
            }
            self.ttc_straight(q.v, p)
        } else {
            self.ttc_rotating(q.c, q.w, p)
        }?;
        (t <= q.horizon).then_some(t)
    }

    /// Straight motion: the point moves along `p - (v t, 0)`.
    fn ttc_straight(&self, v: f64, p: Vec2) -> Option<f64> {
        let mut best = f64::INFINITY;
        match self {
            Shape::Polygon(poly) => {
                for (a, b) in poly.edges() {
                    let dy = b.y - a.y;
                    if dy == 0.0 {
                        continue; // entry through a horizontal edge also crosses an endpoint's other edge
                    }
                    let s = (p.y - a.y) / dy;
                    if !(0.0..=1.0).contains(&s) {
                        continue;
                    }
                    let xe = a.x + s * (b.x - a.x);
                    let t = (p.x - xe) / v;
                    if t >= 0.0 && t < best {
                        best = t;
                    }
                }
            }
            Shape::Circle(r) => {
                let h2 = r * r - p.y * p.y;
                if h2 >= 0.0 {
                    let h = h2.sqrt();
                    for xe in [h, -h] {
                        let t = (p.x - xe) / v;
                        if t >= 0.0 && t < best {
                            best = t;
                        }
                    }
                }
            }
        }
        best.is_finite().then_some(best)
    }

    /// Arc motion: the point turns about `c` by `-ω t` (robot frame).
    fn ttc_rotating(&self, c: Vec2, w: f64, p: Vec2) -> Option<f64> {
        let rel = p.sub(c);
        let r2 = rel.dot(rel);
        if r2 == 0.0 {
            return None; // the point is the centre of rotation and never moves
        }
        let phi0 = rel.y.atan2(rel.x);
        let mut best = f64::INFINITY;
        let mut consider = |hit: Vec2| {
            let h = hit.sub(c);
            let phi = h.y.atan2(h.x);
            // Point angle decreases for w > 0.
            let raw = if w > 0.0 { phi0 - phi } else { phi - phi0 };
            let delta = raw.rem_euclid(std::f64::consts::TAU);
            let t = delta / w.abs();
            if t < best {
                best = t;
            }
        };
        match self {
            Shape::Polygon(poly) => {
                for (a, b) in poly.edges() {
                    // |a + s d - c|² = r²
                    let d = b.sub(a);
                    let f = a.sub(c);
                    let qa = d.dot(d);
                    let qb = 2.0 * f.dot(d);
                    let qc = f.dot(f) - r2;
                    let disc = qb * qb - 4.0 * qa * qc;
                    if disc < 0.0 {
                        continue;
                    }
                    let sq = disc.sqrt();
                    for s in [(-qb - sq) / (2.0 * qa), (-qb + sq) / (2.0 * qa)] {
                        if (0.0..=1.0).contains(&s) {
                            consider(a.add(d.scale(s)));
                        }
                    }
                }
            }
            Shape::Circle(rad) => {
                // Intersect circle (c, |rel|) with circle (0, rad).
                let dist = c.norm();
                let r = r2.sqrt();
                if dist == 0.0 || dist > r + rad || dist < (r - rad).abs() {
                    return None;
                }
                let a = (r * r - rad * rad + dist * dist) / (2.0 * dist);
                let h = (r * r - a * a).max(0.0).sqrt();
                let u = Vec2::new(-c.x / dist, -c.y / dist); // from c toward origin
                let base = c.add(u.scale(a));
                let perp = Vec2::new(-u.y, u.x);
                consider(base.add(perp.scale(h)));
                consider(base.sub(perp.scale(h)));
            }
        }
        best.is_finite().then_some(best)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Brute-force reference of the tests: the first sampled time (step `dt` s) at which any
    /// point lies inside `shape` moved along the pose function `pose_at(t)` (robot pose in the frame of the
    /// points), up to `horizon` s. Returns `None` when no sample collides.
    fn first_contact_sampled(
        shape: &Shape,
        points: &[Vec2],
        horizon: f64,
        dt: f64,
        pose_at: impl Fn(f64) -> Pose2,
    ) -> Option<f64> {
        let steps = (horizon / dt).ceil() as usize;
        for k in 0..=steps {
            let t = (k as f64 * dt).min(horizon);
            let inv = pose_at(t).inverse();
            if points
                .iter()
                .any(|p| shape.contains_point(inv.transform_point(*p)))
            {
                return Some(t);
            }
        }
        None
    }

    fn leo() -> Shape {
        Shape::Polygon(Polygon::rectangle(0.704, 0.540).expect("valid"))
    }

    #[test]
    fn pose_compose_inverse_roundtrip() {
        let a = Pose2::new(1.0, -2.0, 0.7);
        let id = a.compose(&a.inverse());
        assert!(id.x.abs() < 1e-12 && id.y.abs() < 1e-12 && id.yaw.abs() < 1e-12);
    }

    #[test]
    fn polygon_errors() {
        assert_eq!(Polygon::new(vec![]), Err(GeomError::TooFewVertices(0)));
        let col = vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(2.0, 0.0),
        ];
        assert!(matches!(Polygon::new(col), Err(GeomError::Degenerate(_))));
        let bow = vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(0.0, 1.0),
        ];
        assert!(matches!(
            Polygon::new(bow),
            Err(GeomError::SelfIntersecting(..))
        ));
        let nan = vec![
            Vec2::new(f64::NAN, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(0.0, 1.0),
        ];
        assert!(matches!(
            Polygon::new(nan),
            Err(GeomError::NonFinite { index: 0, .. })
        ));
    }

    #[test]
    fn inflate_rectangle() {
        let p = Polygon::rectangle(1.0, 0.5)
            .expect("valid")
            .inflate(0.1)
            .expect("valid");
        assert!(p.contains_point(Vec2::new(0.599, 0.349)));
        assert!(!p.contains_point(Vec2::new(0.601, 0.0)));
    }

    #[test]
    fn straight_ttc_simple() {
        let s = leo();
        let q = s.arc_query(0.5, 0.0, 10.0);
        let t = s
            .time_to_collision_arc(&q, Vec2::new(1.352, 0.1))
            .expect("hit");
        assert!((t - 2.0).abs() < 1e-12, "{t}");
        assert_eq!(s.time_to_collision_arc(&q, Vec2::new(1.352, 0.3)), None);
        assert_eq!(s.time_to_collision_arc(&q, Vec2::new(-1.0, 0.0)), None);
    }

    #[test]
    fn rotation_in_place_hits_corner_point() {
        // Point at distance slightly less than the corner radius, on the +x axis.
        let s = leo();
        let rc = (0.352f64.hypot(0.27)) - 0.01;
        let q = s.arc_query(0.0, 0.4, 20.0);
        let t = s
            .time_to_collision_arc(&q, Vec2::new(rc, 0.0))
            .expect("hit");
        let oracle = first_contact_sampled(&s, &[Vec2::new(rc, 0.0)], 20.0, 1e-4, |t| {
            pose_on_arc(0.0, 0.4, t)
        })
        .expect("oracle hit");
        assert!((t - oracle).abs() < 2e-4, "{t} vs {oracle}");
    }

    fn shape_strategy() -> impl Strategy<Value = Shape> {
        prop_oneof![
            (0.2f64..1.0, 0.2f64..0.8)
                .prop_map(|(l, w)| Shape::Polygon(Polygon::rectangle(l, w).expect("valid"))),
            (0.1f64..0.6).prop_map(Shape::Circle),
            // A convex pentagon-ish shape, shifted forward.
            (0.2f64..0.5, 0.0f64..0.3).prop_map(|(r, dx)| {
                let v = (0..5)
                    .map(|i| {
                        let a = i as f64 * std::f64::consts::TAU / 5.0;
                        Vec2::new(dx + r * a.cos(), r * a.sin())
                    })
                    .collect();
                Shape::Polygon(Polygon::new(v).expect("valid"))
            }),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(400))]
        /// Exact arc TTC against 1 ms sampling with point-in-polygon.
        #[test]
        fn arc_ttc_matches_sampling_oracle(
            shape in shape_strategy(),
            v in -1.0f64..1.0,
            w in prop_oneof![Just(0.0), -1.5f64..1.5],
            px in -2.5f64..2.5, py in -2.5f64..2.5,
        ) {
            let horizon = 3.0;
            let p = Vec2::new(px, py);
            let q = shape.arc_query(v, w, horizon);
            let exact = shape.time_to_collision_arc(&q, p);
            let sampled = first_contact_sampled(&shape, &[p], horizon, 1e-3, |t| pose_on_arc(v, w, t));
            match (exact, sampled) {
                (Some(a), Some(b)) => prop_assert!(a <= b + 1e-9 && b - a <= 1e-3 + 1e-9, "exact {a} sampled {b}"),
                (None, None) => {}
                // Grazing contacts shorter than one sample are invisible to the oracle; allow them
                // only when the exact hit is within one sample of the horizon or a grazing touch.
                (Some(a), None) => {
                    let later = first_contact_sampled(&shape, &[p], horizon, 1e-5, |t| pose_on_arc(v, w, t));
                    prop_assert!(later.is_some() || horizon - a < 1e-3, "exact {a}, oracle none");
                }
                (None, Some(b)) => prop_assert!(false, "missed contact at {b}"),
            }
        }

        #[test]
        fn moving_polygon_and_point_together_keeps_containment(
            shape in shape_strategy(), x in -3.0f64..3.0, y in -3.0f64..3.0, yaw in -3.2f64..3.2,
            px in -1.0f64..1.0, py in -1.0f64..1.0,
        ) {
            let pose = Pose2::new(x, y, yaw);
            let p = Vec2::new(px, py);
            let moved = pose.inverse().transform_point(pose.transform_point(p));
            prop_assert!((moved.x - p.x).abs() < 1e-9 && (moved.y - p.y).abs() < 1e-9);
            prop_assert_eq!(shape.contains_point(p), shape.contains_point(moved) || shape.distance_point(p) < 1e-9);
        }
    }
}
