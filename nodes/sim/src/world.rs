//! Worlds: the YAML file format, its validation (errors name the line), the compiled world the
//! simulator uses (every obstacle an oriented box), and seeded randomised variants.
//!
//! # File format (`nodes/sim/worlds/office.yaml` is the reference)
//! ```yaml
//! name: office
//! wall_thickness: 0.1        # m (default 0.1)
//! wall_height: 2.6           # m, also the ceiling (default 2.6)
//! rooms:                     # named polygons, [x, y] in m, the map frame
//!   - {name: corridor, polygon: [[0, 5], [20, 5], [20, 7], [0, 7]], floor_color: [150, 150, 160]}
//! walls:                     # straight walls, door gaps by centre offset from `from` and width
//!   - {from: [0, 5], to: [20, 5], doors: [{at: 4.5, width: 1.2}]}
//! furniture:                 # obstacles that are not goals
//!   - {name: meeting table, center: [3.5, 9.5], size: [2.4, 1.2], height: 0.75}
//! objects:                   # named goals (an obstacle too), in a room
//!   - {name: water dispenser, room: pantry, position: [14, 0.3], size: [0.35, 0.35], height: 1.2,
//!      color: [60, 140, 230]}
//! randomize:                 # what a seeded variant may change
//!   {object_jitter: 0.3, furniture_jitter: 0.25, furniture_yaw_jitter: 0.2, lighting: [0.7, 1.3]}
//! ```
//! Every object and furniture item may also name a `texture` (one of [`crate::texture::NAMES`]).
//!
//! # Does not
//! - model anything above or below the floor plan (every obstacle is a box from the floor up);
//! - check that walls meet (rooms are closed by the walls you list; the grid's border is a wall).

use std::path::Path;

use serde::Deserialize;

use crate::grid::Grid;
use crate::rng::Rng;

/// A 2-D point or vector, m.
pub type P2 = [f64; 2];

/// Errors loading a world.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// File.
        path: String,
        /// Cause.
        #[source]
        source: std::io::Error,
    },
    /// YAML syntax or a field of the wrong type / unknown field.
    #[error("{path}:{line}:{column}: {message}")]
    Yaml {
        /// File.
        path: String,
        /// 1-based line (0 when unknown).
        line: usize,
        /// 1-based column.
        column: usize,
        /// Parser message.
        message: String,
    },
    /// A value that parses but makes no world.
    #[error("{path}:{line}: {what}: {reason}")]
    Invalid {
        /// File.
        path: String,
        /// 1-based line of the item (0 when unknown).
        line: usize,
        /// The item (`objects[2] (fridge).position`).
        what: String,
        /// Why.
        reason: String,
    },
}

fn default_wall_thickness() -> f64 {
    0.1
}
fn default_wall_height() -> f64 {
    2.6
}
fn default_object_size() -> P2 {
    [0.4, 0.4]
}
fn default_object_height() -> f64 {
    1.0
}
fn default_furniture_height() -> f64 {
    0.75
}

/// The file as written.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldFile {
    /// World name.
    pub name: String,
    /// Wall thickness, m.
    #[serde(default = "default_wall_thickness")]
    pub wall_thickness: f64,
    /// Wall (and ceiling) height, m.
    #[serde(default = "default_wall_height")]
    pub wall_height: f64,
    /// Rooms.
    pub rooms: Vec<RoomSpec>,
    /// Walls.
    #[serde(default)]
    pub walls: Vec<WallSpec>,
    /// Furniture.
    #[serde(default)]
    pub furniture: Vec<FurnitureSpec>,
    /// Goal objects.
    #[serde(default)]
    pub objects: Vec<ObjectSpec>,
    /// Randomisation ranges.
    #[serde(default)]
    pub randomize: RandomizeSpec,
}

/// A room.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoomSpec {
    /// Unique name (`pantry`).
    pub name: String,
    /// Polygon vertices, m (≥ 3, either winding).
    pub polygon: Vec<P2>,
    /// Floor tint, RGB.
    #[serde(default)]
    pub floor_color: Option<[u8; 3]>,
}

/// A door gap in a wall.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DoorSpec {
    /// Distance from the wall's `from` end to the door's centre, m.
    pub at: f64,
    /// Gap width, m.
    pub width: f64,
}

/// A straight wall.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSpec {
    /// One end (centre line), m.
    pub from: P2,
    /// Other end, m.
    pub to: P2,
    /// Door gaps.
    #[serde(default)]
    pub doors: Vec<DoorSpec>,
    /// Tint, RGB.
    #[serde(default)]
    pub color: Option<[u8; 3]>,
    /// Texture name.
    #[serde(default)]
    pub texture: Option<String>,
}

/// A furniture item (an obstacle, never a goal).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FurnitureSpec {
    /// Name.
    pub name: String,
    /// Centre, m.
    pub center: P2,
    /// Extent along its own x and y, m.
    pub size: P2,
    /// Heading, rad.
    #[serde(default)]
    pub yaw: f64,
    /// Height, m.
    #[serde(default = "default_furniture_height")]
    pub height: f64,
    /// Tint, RGB.
    #[serde(default)]
    pub color: Option<[u8; 3]>,
    /// Texture name.
    #[serde(default)]
    pub texture: Option<String>,
}

/// A named goal object.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    /// Name (`water dispenser`); several objects may share one (`sink`).
    pub name: String,
    /// The room it stands in.
    pub room: String,
    /// Centre, m.
    pub position: P2,
    /// Extent, m.
    #[serde(default = "default_object_size")]
    pub size: P2,
    /// Heading, rad.
    #[serde(default)]
    pub yaw: f64,
    /// Height, m.
    #[serde(default = "default_object_height")]
    pub height: f64,
    /// Tint, RGB (distinct per object, so a view encoder can tell them apart).
    #[serde(default)]
    pub color: Option<[u8; 3]>,
    /// Texture name.
    #[serde(default)]
    pub texture: Option<String>,
}

/// What a seeded variant may change.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomizeSpec {
    /// Objects move by up to this, m (inside their room, clear of everything).
    #[serde(default = "jit_obj")]
    pub object_jitter: f64,
    /// Furniture moves by up to this, m.
    #[serde(default = "jit_furn")]
    pub furniture_jitter: f64,
    /// Furniture turns by up to this, rad.
    #[serde(default = "jit_yaw")]
    pub furniture_yaw_jitter: f64,
    /// Brightness factor range.
    #[serde(default = "light")]
    pub lighting: [f64; 2],
}
fn jit_obj() -> f64 {
    0.3
}
fn jit_furn() -> f64 {
    0.25
}
fn jit_yaw() -> f64 {
    0.2
}
fn light() -> [f64; 2] {
    [0.7, 1.3]
}
impl Default for RandomizeSpec {
    fn default() -> Self {
        RandomizeSpec {
            object_jitter: jit_obj(),
            furniture_jitter: jit_furn(),
            furniture_yaw_jitter: jit_yaw(),
            lighting: light(),
        }
    }
}

/// An oriented box in the plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    /// Centre, m.
    pub center: P2,
    /// Half extents along its own axes, m.
    pub half: P2,
    /// Heading, rad.
    pub yaw: f64,
}

impl Rect {
    /// The four corners, counter-clockwise.
    pub fn corners(&self) -> [P2; 4] {
        let (s, c) = self.yaw.sin_cos();
        let [hx, hy] = self.half;
        [[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]].map(|[x, y]| {
            [
                self.center[0] + c * x - s * y,
                self.center[1] + s * x + c * y,
            ]
        })
    }

    /// A point in the box's own frame.
    pub fn local(&self, p: P2) -> P2 {
        let (s, c) = self.yaw.sin_cos();
        let (dx, dy) = (p[0] - self.center[0], p[1] - self.center[1]);
        [c * dx + s * dy, -s * dx + c * dy]
    }

    /// True when `p` is inside or on the boundary, grown by `margin`.
    pub fn contains(&self, p: P2, margin: f64) -> bool {
        let l = self.local(p);
        l[0].abs() <= self.half[0] + margin && l[1].abs() <= self.half[1] + margin
    }

    /// Radius of the circumscribed circle.
    pub fn radius(&self) -> f64 {
        self.half[0].hypot(self.half[1])
    }

    /// Entry distance along the ray `origin + t·dir` (`dir` unit) and where on the boundary
    /// (distance along the perimeter, m, for texturing); None when missed or when `origin` is inside.
    pub fn ray_hit(&self, origin: P2, dir: P2) -> Option<(f64, f64)> {
        let o = self.local(origin);
        let (s, c) = self.yaw.sin_cos();
        let d = [c * dir[0] + s * dir[1], -s * dir[0] + c * dir[1]];
        let mut t_near = f64::NEG_INFINITY;
        let mut t_far = f64::INFINITY;
        let mut axis_near = 0;
        for a in 0..2 {
            if d[a].abs() < 1e-12 {
                if o[a].abs() > self.half[a] {
                    return None;
                }
            } else {
                let t1 = (-self.half[a] - o[a]) / d[a];
                let t2 = (self.half[a] - o[a]) / d[a];
                let (lo, hi) = if t1 < t2 { (t1, t2) } else { (t2, t1) };
                if lo > t_near {
                    t_near = lo;
                    axis_near = a;
                }
                t_far = t_far.min(hi);
            }
        }
        if t_near > t_far || t_near < 0.0 {
            return None;
        }
        let hit = [o[0] + t_near * d[0], o[1] + t_near * d[1]];
        // Perimeter coordinate: along the face that was hit.
        let u = if axis_near == 0 {
            hit[1]
                + self.half[1]
                + if hit[0] > 0.0 {
                    0.0
                } else {
                    2.0 * self.half[1]
                }
        } else {
            hit[0]
                + self.half[0]
                + if hit[1] > 0.0 {
                    0.0
                } else {
                    2.0 * self.half[0]
                }
        };
        Some((t_near, u))
    }

    /// True when the two boxes overlap (separating axis test), each grown by `margin`.
    pub fn overlaps(&self, other: &Rect, margin: f64) -> bool {
        let a = Rect {
            half: [self.half[0] + margin, self.half[1] + margin],
            ..*self
        };
        let b = Rect {
            half: [other.half[0] + margin, other.half[1] + margin],
            ..*other
        };
        for r in [&a, &b] {
            let (s, c) = r.yaw.sin_cos();
            for axis in [[c, s], [-s, c]] {
                let proj = |q: &Rect| {
                    let cs = q.corners();
                    let v: Vec<f64> = cs.iter().map(|p| p[0] * axis[0] + p[1] * axis[1]).collect();
                    (
                        v.iter().copied().fold(f64::INFINITY, f64::min),
                        v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                    )
                };
                let (a0, a1) = proj(&a);
                let (b0, b1) = proj(&b);
                if a1 < b0 || b1 < a0 {
                    return false;
                }
            }
        }
        true
    }
}

/// What an obstacle is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A wall piece.
    Wall,
    /// Furniture item `i`.
    Furniture(usize),
    /// Goal object `i`.
    Object(usize),
}

/// How a surface looks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Appearance {
    /// Tint, linear 0..1 per channel.
    pub color: [f32; 3],
    /// Texture index into [`crate::texture::NAMES`].
    pub texture: usize,
}

/// An obstacle of the compiled world.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    /// What it is.
    pub kind: Kind,
    /// Its box.
    pub rect: Rect,
    /// Height, m.
    pub height: f64,
    /// Look.
    pub look: Appearance,
    /// LiDAR intensity.
    pub intensity: f32,
}

/// A room of the compiled world.
#[derive(Debug, Clone, PartialEq)]
pub struct Room {
    /// Name.
    pub name: String,
    /// Polygon, m.
    pub polygon: Vec<P2>,
    /// Floor tint.
    pub floor: [f32; 3],
}

impl Room {
    /// Point in polygon (even-odd rule).
    pub fn contains(&self, p: P2) -> bool {
        point_in_polygon(&self.polygon, p)
    }

    /// Area-weighted centroid.
    pub fn centroid(&self) -> P2 {
        let n = self.polygon.len();
        let (mut a, mut cx, mut cy) = (0.0, 0.0, 0.0);
        for i in 0..n {
            let [x0, y0] = self.polygon[i];
            let [x1, y1] = self.polygon[(i + 1) % n];
            let cr = x0 * y1 - x1 * y0;
            a += cr;
            cx += (x0 + x1) * cr;
            cy += (y0 + y1) * cr;
        }
        if a.abs() < 1e-12 {
            return self.polygon[0];
        }
        [cx / (3.0 * a), cy / (3.0 * a)]
    }
}

/// Even-odd point in polygon.
pub fn point_in_polygon(poly: &[P2], p: P2) -> bool {
    let mut inside = false;
    let n = poly.len();
    let mut j = n.wrapping_sub(1);
    for i in 0..n {
        let (a, b) = (poly[i], poly[j]);
        if (a[1] > p[1]) != (b[1] > p[1])
            && p[0] < (b[0] - a[0]) * (p[1] - a[1]) / (b[1] - a[1]) + a[0]
        {
            inside = !inside;
        }
        j = i;
    }
    inside
}

/// A goal object of the compiled world.
#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    /// Name.
    pub name: String,
    /// Index into [`World::rooms`].
    pub room: usize,
    /// Centre, m.
    pub position: P2,
    /// Index into [`World::obstacles`].
    pub obstacle: usize,
}

/// A compiled world (one variant).
#[derive(Debug, Clone, PartialEq)]
pub struct World {
    /// Name.
    pub name: String,
    /// Rooms.
    pub rooms: Vec<Room>,
    /// Every obstacle (walls, furniture, objects).
    pub obstacles: Vec<Obstacle>,
    /// Goal objects.
    pub objects: Vec<Object>,
    /// Wall / ceiling height, m.
    pub wall_height: f64,
    /// Brightness factor of this variant.
    pub lighting: f64,
    /// Lower-left corner of everything, m.
    pub min: P2,
    /// Upper-right corner, m.
    pub max: P2,
    /// The file it came from (for variants).
    pub spec: WorldFile,
}

fn rgb(c: Option<[u8; 3]>, default: [u8; 3]) -> [f32; 3] {
    c.unwrap_or(default).map(|v| f32::from(v) / 255.0)
}

/// A colour for a name, from a hash (used when an object gives none).
fn name_color(name: &str) -> [u8; 3] {
    let mut r = Rng::stream(7, name);
    [
        40 + (r.uniform() * 200.0) as u8,
        40 + (r.uniform() * 200.0) as u8,
        40 + (r.uniform() * 200.0) as u8,
    ]
}

/// The line of item `index` of a top-level list: its `- ` entry.
fn item_line(text: &str, section: &str, index: usize) -> usize {
    let mut in_section = false;
    let mut seen = 0;
    let mut indent = None;
    for (i, l) in text.lines().enumerate() {
        let t = l.trim_start();
        if t.starts_with('#') || t.is_empty() {
            continue;
        }
        let ind = l.len() - t.len();
        if ind == 0 && !t.starts_with('-') {
            in_section = t.starts_with(section) && t[section.len()..].trim_start().starts_with(':');
            if in_section && t.contains('[') {
                return i + 1;
            }
            continue;
        }
        if in_section && (t.starts_with("- ") || t == "-") {
            let ii = *indent.get_or_insert(ind);
            if ind == ii {
                if seen == index {
                    return i + 1;
                }
                seen += 1;
            }
        }
    }
    0
}

impl World {
    /// Load and validate a world file.
    pub fn load(path: &Path) -> Result<World, WorldError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| WorldError::Io {
            path: p.clone(),
            source,
        })?;
        World::parse(&text, &p)
    }

    /// Parse and validate world text; `path` names it in errors.
    pub fn parse(text: &str, path: &str) -> Result<World, WorldError> {
        let spec: WorldFile = serde_yaml_ng::from_str(text).map_err(|e| {
            let (line, column) = e.location().map_or((0, 0), |l| (l.line(), l.column()));
            WorldError::Yaml {
                path: path.into(),
                line,
                column,
                message: e.to_string(),
            }
        })?;
        let invalid = |section: &str, index: usize, what: String, reason: String| {
            let line = item_line(text, section, index);
            WorldError::Invalid {
                path: path.into(),
                line,
                what,
                reason,
            }
        };
        validate(&spec, &invalid)?;
        let world = World::compile(spec.clone(), 1.0);
        // Every object and room must be reachable for the Leo's footprint.
        let grid = Grid::new(&world);
        if let Some(bad) = grid.unreachable(&world) {
            let (section, index, what) = match bad {
                Unreachable::Object(i) => (
                    "objects",
                    i,
                    format!("objects[{i}] ({})", world.objects[i].name),
                ),
                Unreachable::Room(i) => {
                    ("rooms", i, format!("rooms[{i}] ({})", world.rooms[i].name))
                }
            };
            return Err(invalid(
                section,
                index,
                what,
                "not reachable by the robot's footprint from the first room (blocked or too tight)"
                    .into(),
            ));
        }
        Ok(world)
    }

    /// The bundled office world (`nodes/sim/worlds/office.yaml`).
    pub fn office() -> World {
        match World::parse(OFFICE_YAML, "worlds/office.yaml") {
            Ok(w) => w,
            // The bundled file is checked by a unit test; a broken build is the only way here.
            Err(e) => panic!("bundled office world: {e}"),
        }
    }

    fn compile(spec: WorldFile, lighting: f64) -> World {
        let mut obstacles = Vec::new();
        let t = spec.wall_thickness;
        let wall_tex = crate::texture::index_of("wall_corridor");
        for w in &spec.walls {
            let d = [w.to[0] - w.from[0], w.to[1] - w.from[1]];
            let len = d[0].hypot(d[1]);
            let u = [d[0] / len, d[1] / len];
            let yaw = u[1].atan2(u[0]);
            let mut gaps: Vec<(f64, f64)> = w
                .doors
                .iter()
                .map(|g| (g.at - g.width / 2.0, g.at + g.width / 2.0))
                .collect();
            gaps.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut s = -t / 2.0; // walls overlap at corners by half a thickness
            let mut pieces = Vec::new();
            for (a, b) in gaps {
                pieces.push((s, a));
                s = b;
            }
            pieces.push((s, len + t / 2.0));
            let look = Appearance {
                color: rgb(w.color, [225, 220, 205]),
                texture: w
                    .texture
                    .as_deref()
                    .and_then(crate::texture::try_index_of)
                    .unwrap_or(wall_tex),
            };
            for (a, b) in pieces {
                if b - a < 1e-6 {
                    continue;
                }
                let m = (a + b) / 2.0;
                obstacles.push(Obstacle {
                    kind: Kind::Wall,
                    rect: Rect {
                        center: [w.from[0] + u[0] * m, w.from[1] + u[1] * m],
                        half: [(b - a) / 2.0, t / 2.0],
                        yaw,
                    },
                    height: spec.wall_height,
                    look,
                    intensity: 1000.0,
                });
            }
        }
        for (i, f) in spec.furniture.iter().enumerate() {
            obstacles.push(Obstacle {
                kind: Kind::Furniture(i),
                rect: Rect {
                    center: f.center,
                    half: [f.size[0] / 2.0, f.size[1] / 2.0],
                    yaw: f.yaw,
                },
                height: f.height,
                look: Appearance {
                    color: rgb(f.color, [150, 110, 80]),
                    texture: f
                        .texture
                        .as_deref()
                        .and_then(crate::texture::try_index_of)
                        .unwrap_or_else(|| crate::texture::index_of("desk2")),
                },
                intensity: 600.0,
            });
        }
        let rooms: Vec<Room> = spec
            .rooms
            .iter()
            .map(|r| Room {
                name: r.name.clone(),
                polygon: r.polygon.clone(),
                floor: rgb(r.floor_color, [170, 165, 160]),
            })
            .collect();
        let mut objects = Vec::new();
        for (i, o) in spec.objects.iter().enumerate() {
            let room = rooms.iter().position(|r| r.name == o.room).unwrap_or(0);
            objects.push(Object {
                name: o.name.clone(),
                room,
                position: o.position,
                obstacle: obstacles.len(),
            });
            obstacles.push(Obstacle {
                kind: Kind::Object(i),
                rect: Rect {
                    center: o.position,
                    half: [o.size[0] / 2.0, o.size[1] / 2.0],
                    yaw: o.yaw,
                },
                height: o.height,
                look: Appearance {
                    color: rgb(o.color, name_color(&o.name)),
                    texture: o
                        .texture
                        .as_deref()
                        .and_then(crate::texture::try_index_of)
                        .unwrap_or_else(|| crate::texture::for_name(&o.name)),
                },
                intensity: 800.0,
            });
        }
        let mut min = [f64::INFINITY; 2];
        let mut max = [f64::NEG_INFINITY; 2];
        let mut grow = |p: P2| {
            for a in 0..2 {
                min[a] = min[a].min(p[a]);
                max[a] = max[a].max(p[a]);
            }
        };
        for r in &rooms {
            r.polygon.iter().for_each(|&p| grow(p));
        }
        for o in &obstacles {
            o.rect.corners().iter().for_each(|&p| grow(p));
        }
        World {
            name: spec.name.clone(),
            rooms,
            obstacles,
            objects,
            wall_height: spec.wall_height,
            lighting,
            min,
            max,
            spec,
        }
    }

    /// A seeded variant: objects and furniture moved and turned within the file's `randomize`
    /// ranges (each stays in its room, clear of the others, and every goal stays reachable), and a
    /// lighting factor. Seed 0 is the world as written.
    pub fn variant(&self, seed: u64) -> World {
        if seed == 0 {
            return World::compile(self.spec.clone(), 1.0);
        }
        let r = self.spec.randomize;
        let mut rng = Rng::stream(seed, "world variant");
        let lighting = rng.range(r.lighting[0], r.lighting[1]);
        for attempt in 0..8 {
            let mut spec = self.spec.clone();
            let base = World::compile(spec.clone(), lighting);
            let mut placed: Vec<Rect> = base
                .obstacles
                .iter()
                .filter(|o| o.kind == Kind::Wall)
                .map(|o| o.rect)
                .collect();
            for (i, f) in spec.furniture.iter_mut().enumerate() {
                let orig = base.obstacles.iter().find(|o| o.kind == Kind::Furniture(i));
                let Some(orig) = orig else { continue };
                let room = base.rooms.iter().find(|rm| rm.contains(f.center)).cloned();
                for _ in 0..10 {
                    let c = [
                        f.center[0] + rng.range(-r.furniture_jitter, r.furniture_jitter),
                        f.center[1] + rng.range(-r.furniture_jitter, r.furniture_jitter),
                    ];
                    let rect = Rect {
                        center: c,
                        yaw: f.yaw + rng.range(-r.furniture_yaw_jitter, r.furniture_yaw_jitter),
                        ..orig.rect
                    };
                    let in_room = room
                        .as_ref()
                        .is_none_or(|rm| rect.corners().iter().all(|&p| rm.contains(p)));
                    if in_room && !placed.iter().any(|p| p.overlaps(&rect, 0.02)) {
                        f.center = rect.center;
                        f.yaw = rect.yaw;
                        break;
                    }
                }
                placed.push(Rect {
                    center: f.center,
                    yaw: f.yaw,
                    ..orig.rect
                });
            }
            for (i, o) in spec.objects.iter_mut().enumerate() {
                let orig = base.obstacles[base.objects[i].obstacle].rect;
                let room = &base.rooms[base.objects[i].room];
                for _ in 0..10 {
                    let rect = Rect {
                        center: [
                            o.position[0] + rng.range(-r.object_jitter, r.object_jitter),
                            o.position[1] + rng.range(-r.object_jitter, r.object_jitter),
                        ],
                        ..orig
                    };
                    if rect.corners().iter().all(|&p| room.contains(p))
                        && !placed.iter().any(|p| p.overlaps(&rect, 0.02))
                    {
                        o.position = rect.center;
                        break;
                    }
                }
                placed.push(Rect {
                    center: o.position,
                    ..orig
                });
            }
            let w = World::compile(spec, lighting);
            if Grid::new(&w).unreachable(&w).is_none() {
                return w;
            }
            tracing::debug!(seed, attempt, "variant blocks a goal; drawing again");
        }
        World::compile(self.spec.clone(), lighting)
    }

    /// Index of the room containing `p`.
    pub fn room_at(&self, p: P2) -> Option<usize> {
        self.rooms.iter().position(|r| r.contains(p))
    }

    /// Indices of the objects called `name`.
    pub fn objects_named(&self, name: &str) -> Vec<usize> {
        (0..self.objects.len())
            .filter(|&i| self.objects[i].name == name)
            .collect()
    }

    /// Index of the room called `name`.
    pub fn room_named(&self, name: &str) -> Option<usize> {
        self.rooms.iter().position(|r| r.name == name)
    }

    /// The rooms as `ROOMS.yaml` text (`rooms: [{name, polygon}]`, map frame, m).
    pub fn rooms_yaml(&self) -> String {
        let mut s = format!(
            "# Room polygons of world `{}` in the map frame (m), written by `sim tour`.\nframe_id: map\nrooms:\n",
            self.name
        );
        for r in &self.rooms {
            let pts: Vec<String> = r
                .polygon
                .iter()
                .map(|p| format!("[{}, {}]", p[0], p[1]))
                .collect();
            s.push_str(&format!(
                "  - name: {}\n    polygon: [{}]\n",
                serde_json::to_string(&r.name).unwrap_or_default(),
                pts.join(", ")
            ));
        }
        s
    }
}

/// What the reachability check found blocked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unreachable {
    /// Object `i`.
    Object(usize),
    /// Room `i`.
    Room(usize),
}

/// The bundled office world's text.
pub const OFFICE_YAML: &str = include_str!("../worlds/office.yaml");

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

type Invalid<'a> = &'a dyn Fn(&str, usize, String, String) -> WorldError;

fn validate(spec: &WorldFile, invalid: Invalid<'_>) -> Result<(), WorldError> {
    if !(spec.wall_thickness.is_finite() && spec.wall_thickness > 0.0) {
        return Err(invalid(
            "wall_thickness",
            0,
            "wall_thickness".into(),
            "must be > 0".into(),
        ));
    }
    if !(spec.wall_height.is_finite() && spec.wall_height > 0.3) {
        return Err(invalid(
            "wall_height",
            0,
            "wall_height".into(),
            "must be > 0.3 m".into(),
        ));
    }
    if spec.rooms.is_empty() {
        return Err(invalid(
            "rooms",
            0,
            "rooms".into(),
            "at least one room".into(),
        ));
    }
    for (i, r) in spec.rooms.iter().enumerate() {
        let what = format!("rooms[{i}] ({})", r.name);
        if r.name.trim().is_empty() {
            return Err(invalid("rooms", i, what, "empty name".into()));
        }
        if spec.rooms[..i].iter().any(|o| o.name == r.name) {
            return Err(invalid("rooms", i, what, "duplicate room name".into()));
        }
        if r.polygon.len() < 3 || !r.polygon.iter().all(|p| finite(p)) {
            return Err(invalid(
                "rooms",
                i,
                what + ".polygon",
                "needs at least 3 finite [x, y] points".into(),
            ));
        }
        let n = r.polygon.len();
        let area: f64 = (0..n)
            .map(|k| {
                let (a, b) = (r.polygon[k], r.polygon[(k + 1) % n]);
                a[0] * b[1] - b[0] * a[1]
            })
            .sum::<f64>()
            / 2.0;
        if area.abs() < 0.5 {
            return Err(invalid(
                "rooms",
                i,
                what + ".polygon",
                format!("area {:.2} m² is too small for the robot", area.abs()),
            ));
        }
    }
    for (i, w) in spec.walls.iter().enumerate() {
        let what = format!("walls[{i}]");
        if !finite(&w.from) || !finite(&w.to) {
            return Err(invalid("walls", i, what, "non-finite end".into()));
        }
        let len = (w.to[0] - w.from[0]).hypot(w.to[1] - w.from[1]);
        if len < 1e-3 {
            return Err(invalid(
                "walls",
                i,
                what,
                "`from` and `to` are the same point".into(),
            ));
        }
        let mut doors = w.doors.clone();
        doors.sort_by(|a, b| a.at.total_cmp(&b.at));
        let mut end = 0.0;
        for (k, d) in doors.iter().enumerate() {
            if !(d.width.is_finite() && d.width > 0.0 && d.at.is_finite()) {
                return Err(invalid(
                    "walls",
                    i,
                    format!("{what}.doors[{k}]"),
                    "width must be > 0".into(),
                ));
            }
            if d.at - d.width / 2.0 < end - 1e-9 || d.at + d.width / 2.0 > len + 1e-9 {
                return Err(invalid(
                    "walls",
                    i,
                    format!("{what}.doors[{k}]"),
                    format!(
                        "door {}..{} m leaves the wall (0..{len:.2} m) or overlaps another door",
                        d.at - d.width / 2.0,
                        d.at + d.width / 2.0
                    ),
                ));
            }
            end = d.at + d.width / 2.0;
        }
        if let Some(t) = &w.texture
            && crate::texture::try_index_of(t).is_none()
        {
            return Err(invalid("walls", i, what + ".texture", unknown_texture(t)));
        }
    }
    for (i, f) in spec.furniture.iter().enumerate() {
        let what = format!("furniture[{i}] ({})", f.name);
        if !finite(&f.center) || !finite(&f.size) || !f.yaw.is_finite() {
            return Err(invalid("furniture", i, what, "non-finite value".into()));
        }
        if f.size[0] <= 0.0 || f.size[1] <= 0.0 || f.height.is_nan() || f.height <= 0.0 {
            return Err(invalid(
                "furniture",
                i,
                what,
                "size and height must be > 0".into(),
            ));
        }
        if let Some(t) = &f.texture
            && crate::texture::try_index_of(t).is_none()
        {
            return Err(invalid(
                "furniture",
                i,
                what + ".texture",
                unknown_texture(t),
            ));
        }
    }
    for (i, o) in spec.objects.iter().enumerate() {
        let what = format!("objects[{i}] ({})", o.name);
        if o.name.trim().is_empty() {
            return Err(invalid("objects", i, what, "empty name".into()));
        }
        if !finite(&o.position) || !finite(&o.size) || !o.yaw.is_finite() {
            return Err(invalid("objects", i, what, "non-finite value".into()));
        }
        if o.size[0] <= 0.0 || o.size[1] <= 0.0 || o.height.is_nan() || o.height <= 0.0 {
            return Err(invalid(
                "objects",
                i,
                what,
                "size and height must be > 0".into(),
            ));
        }
        let Some(room) = spec.rooms.iter().find(|r| r.name == o.room) else {
            return Err(invalid(
                "objects",
                i,
                what + ".room",
                format!("no room named `{}`", o.room),
            ));
        };
        if !point_in_polygon(&room.polygon, o.position) {
            return Err(invalid(
                "objects",
                i,
                what + ".position",
                format!("{:?} is not inside room `{}`", o.position, o.room),
            ));
        }
        if let Some(t) = &o.texture
            && crate::texture::try_index_of(t).is_none()
        {
            return Err(invalid("objects", i, what + ".texture", unknown_texture(t)));
        }
    }
    let r = spec.randomize;
    if !(r.object_jitter >= 0.0
        && r.furniture_jitter >= 0.0
        && r.furniture_yaw_jitter >= 0.0
        && r.lighting[0] > 0.0
        && r.lighting[1] >= r.lighting[0]
        && finite(&r.lighting))
    {
        return Err(invalid(
            "randomize",
            0,
            "randomize".into(),
            "jitters must be ≥ 0 and lighting [lo, hi] with 0 < lo ≤ hi".into(),
        ));
    }
    Ok(())
}

fn unknown_texture(t: &str) -> String {
    format!(
        "unknown texture `{t}` (known: {})",
        crate::texture::NAMES.join(", ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn office_has_the_named_rooms_and_objects() {
        let w = World::office();
        for r in [
            "corridor",
            "pantry",
            "meeting room",
            "open office",
            "reception",
            "restroom",
        ] {
            assert!(w.room_named(r).is_some(), "room {r}");
        }
        for (room, objs) in [
            (
                "pantry",
                &[
                    "water dispenser",
                    "coffee machine",
                    "fridge",
                    "microwave",
                    "sink",
                ][..],
            ),
            ("meeting room", &["whiteboard", "projector screen"][..]),
            ("open office", &["desk", "printer"][..]),
            ("reception", &["sofa", "plant"][..]),
            ("restroom", &["sink", "hand dryer"][..]),
        ] {
            let ri = w.room_named(room).expect("room");
            for o in objs {
                assert!(
                    w.objects.iter().any(|x| x.name == *o && x.room == ri),
                    "{o} in {room}"
                );
                let oi = w
                    .objects
                    .iter()
                    .find(|x| x.name == *o && x.room == ri)
                    .expect("o");
                assert!(w.rooms[ri].contains(oi.position), "{o} inside {room}");
            }
        }
    }

    #[test]
    fn errors_name_the_line() {
        let bad = OFFICE_YAML.replacen("room: pantry", "room: kitchen", 1);
        let e = World::parse(&bad, "x.yaml").expect_err("unknown room");
        let line = bad
            .lines()
            .position(|l| l.contains("room: kitchen"))
            .expect("line")
            + 1;
        let msg = e.to_string();
        assert!(msg.contains("no room named `kitchen`"), "{msg}");
        // the item's `- ` line is at or just before the offending key
        if let WorldError::Invalid { line: l, .. } = e {
            assert!(l > 0 && l <= line && line - l <= 8, "{l} vs {line}");
        } else {
            panic!("{e}");
        }
        let e = World::parse("name: x\nrooms:\n  - name: a\n    polygon: 3\n", "y.yaml")
            .expect_err("type error");
        assert!(matches!(e, WorldError::Yaml { line: 4, .. }), "{e}");
        let e = World::parse("name: x\nrooms: []\nbogus: 1\n", "y.yaml").expect_err("unknown");
        assert!(matches!(e, WorldError::Yaml { line: 3, .. }), "{e}");
    }

    #[test]
    fn blocked_object_is_reported() {
        // A wall with no door around the fridge's corner: move the fridge into a sealed pocket.
        let text = "name: t\nrooms:\n  - name: a\n    polygon: [[0,0],[6,0],[6,4],[0,4]]\nwalls:\n  - {from: [0,0], to: [6,0]}\n  - {from: [6,0], to: [6,4]}\n  - {from: [6,4], to: [0,4]}\n  - {from: [0,4], to: [0,0]}\n  - {from: [4,0], to: [4,4]}\nobjects:\n  - {name: box, room: a, position: [5, 2]}\n  - {name: ball, room: a, position: [2, 2]}\n";
        // Object 0 is reachable from room a's centroid side? The wall at x=4 seals x>4; the first
        // reachable cell is nearest the first room's centroid (3, 2): the left part.
        let e = World::parse(text, "t.yaml").expect_err("sealed");
        assert!(e.to_string().contains("objects[0] (box)"), "{e}");
        assert!(matches!(e, WorldError::Invalid { line: 12, .. }), "{e}");
    }

    #[test]
    fn variants_differ_and_repeat() {
        let w = World::office();
        let a = w.variant(5);
        let b = w.variant(5);
        let c = w.variant(6);
        assert_eq!(a, b);
        assert_ne!(a.obstacles, c.obstacles);
        assert_eq!(w.variant(0).obstacles, w.obstacles);
        for v in [&a, &c] {
            for o in &v.objects {
                assert!(v.rooms[o.room].contains(o.position));
            }
        }
    }

    #[test]
    fn ray_hits_box() {
        let r = Rect {
            center: [2.0, 0.0],
            half: [0.5, 0.5],
            yaw: 0.0,
        };
        let (t, _) = r.ray_hit([0.0, 0.0], [1.0, 0.0]).expect("hit");
        assert!((t - 1.5).abs() < 1e-12);
        assert!(r.ray_hit([0.0, 0.0], [0.0, 1.0]).is_none());
        let r2 = Rect {
            yaw: std::f64::consts::FRAC_PI_4,
            ..r
        };
        let (t, _) = r2.ray_hit([0.0, 0.0], [1.0, 0.0]).expect("hit");
        assert!((t - (2.0 - 0.5 * 2f64.sqrt())).abs() < 1e-9, "{t}");
        assert!(r.overlaps(&r2, 0.0));
        assert!(!r.overlaps(
            &Rect {
                center: [3.6, 0.0],
                ..r2
            },
            0.0
        ));
    }
}
