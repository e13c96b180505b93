//! A YE-KG from the robot's own tour (issue 11): camera frames with poses and view-encoder
//! features -> Scene / Event nodes with texts, features and succession edges.
//!
//! The paper (Sec. III-B) labels each frame of a tour video with CLIP's most probable room,
//! merges adjacent frames of one label into a segment, represents each segment by its frame of
//! minimum entropy, and cuts an event clip between successive representatives. A robot's tour
//! needs no room classifier: [`RoomsFile`] says where (polygons in the map/odom frame) or when
//! (time spans of the bag) each room is, so the frame's room label is known. What the paper
//! reads from CLIP's probabilities is read here from the view encoder's features:
//!
//! * **room probabilities**: `P(k|v) = softmax_k(cos(f_v, mu_k) / T)`, `mu_k` the normalised
//!   mean feature of the tour's frames in room `k` (the room's visual prototype standing in for
//!   CLIP's text prompt `l_k`), `T` = [`TourParams::temperature`];
//! * **representative frame**: the frame of minimum Shannon entropy of that `P` in its segment
//!   (the view most certainly of its room; ties: the earliest);
//! * **segment boundaries**: a room change (the paper's label change), and inside one room a
//!   feature change: a new Scene starts when the cosine distance of a frame to the first frame
//!   of the current Scene exceeds [`TourParams::scene_change`] (the view encoder's feature change
//!   standing in for CLIP's probability change), or the Scene has lasted
//!   [`TourParams::max_scene_s`];
//! * **labels**: each segment is a `Scene` node in its room; between the last Scene of one room
//!   and the first Scene of the next lies an `Event` node (source room -> target room), its clip
//!   from one representative to the next as in the paper;
//! * **features**: a Scene's video feature is its representative frame's feature; an Event's is
//!   the normalised mean of the features of its clip's frames (the paper's clip feature);
//! * **texts** (in place of LLaVA + GPT-4): what is known: the rooms, the heading change and the
//!   distance travelled over the node's frames, and the named objects ([`RoomsFile::objects`]) of
//!   the node's room within [`TourParams::object_range_m`] and the field of view in front of the
//!   camera in some frame of the Scene (each at its closest sighting, nearest first) or at the
//!   Event's last frame, e.g. `a scene in the pantry: the water dispenser ahead, 1.2 m`.
//!
//! Frames in no room are dropped (the paper's `E_frame` cleaning). Succession edges join the
//! nodes in time order. Text embedding is the caller's (a closure; `kg build --from-bag` uses
//! MiniLM), so this module needs no model and no bag reader.

use std::collections::BTreeMap;
use std::path::Path;

use crate::error::{KgError, Result};
use crate::format::{KgData, Label, NodeRecord};

/// One room of a [`RoomsFile`]: a polygon, time spans, or both (a frame is in the room when
/// it matches either).
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
pub struct RoomSpec {
    /// Name (`pantry`).
    pub name: String,
    /// Vertices `[x, y]` in [`RoomsFile::frame_id`] (m), at least 3, either winding.
    #[serde(default)]
    pub polygon: Option<Vec<[f64; 2]>>,
    /// `[start, end]` seconds from the bag's first message.
    #[serde(default)]
    pub spans: Option<Vec<[f64; 2]>>,
}

/// A named object of a [`RoomsFile`].
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
pub struct ObjectSpec {
    /// Name (`water dispenser`); several objects may share one.
    pub name: String,
    /// The room it stands in (a room of the file).
    pub room: String,
    /// Centre `[x, y]` in [`RoomsFile::frame_id`] (m).
    pub position: [f64; 2],
}

fn default_frame() -> String {
    "map".to_owned()
}

/// `ROOMS.yaml`: where the rooms and named objects of a tour are. Unknown keys are ignored, so
/// a simulator world file (`nodes/sim/worlds/*.yaml`, same `rooms`/`objects` keys) also reads.
///
/// ```yaml
/// frame_id: map            # frame of polygons and positions (default map)
/// rooms:
///   - {name: corridor, polygon: [[0, 5], [20, 5], [20, 7], [0, 7]]}
///   - {name: pantry, spans: [[40.0, 95.5]]}          # or time spans of the bag (s)
/// objects:                 # optional
///   - {name: water dispenser, room: pantry, position: [14.0, 0.35]}
/// ```
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
pub struct RoomsFile {
    /// TF frame of the polygons and object positions.
    #[serde(default = "default_frame")]
    pub frame_id: String,
    /// Rooms; a frame matching several gets the first.
    pub rooms: Vec<RoomSpec>,
    /// Named objects.
    #[serde(default)]
    pub objects: Vec<ObjectSpec>,
}

impl RoomsFile {
    /// Parses and validates YAML text (`path` names the source in errors).
    pub fn parse(text: &str, path: &Path) -> Result<RoomsFile> {
        let err = |reason: String| KgError::Rooms {
            path: path.to_path_buf(),
            reason,
        };
        let f: RoomsFile = serde_yaml_ng::from_str(text).map_err(|e| err(e.to_string()))?;
        if f.rooms.is_empty() {
            return Err(err("`rooms` is empty".into()));
        }
        for (i, r) in f.rooms.iter().enumerate() {
            let what = format!("rooms[{i}] `{}`", r.name);
            if r.name.trim().is_empty() {
                return Err(err(format!("rooms[{i}]: empty name")));
            }
            if f.rooms[..i].iter().any(|q| q.name == r.name) {
                return Err(err(format!("{what}: name repeats")));
            }
            if r.polygon.is_none() && r.spans.is_none() {
                return Err(err(format!("{what}: neither `polygon` nor `spans`")));
            }
            if let Some(p) = &r.polygon {
                if p.len() < 3 {
                    return Err(err(format!("{what}.polygon: {} vertices, need 3", p.len())));
                }
                if let Some(j) = p
                    .iter()
                    .position(|v| !(v[0].is_finite() && v[1].is_finite()))
                {
                    return Err(err(format!("{what}.polygon[{j}]: not finite")));
                }
            }
            if let Some(s) = &r.spans
                && let Some(j) = s
                    .iter()
                    .position(|v| !(v[0].is_finite() && v[1].is_finite() && v[1] >= v[0]))
            {
                return Err(err(format!(
                    "{what}.spans[{j}]: {:?} is not a finite [start, end] with end >= start",
                    s[j]
                )));
            }
        }
        for (i, o) in f.objects.iter().enumerate() {
            if o.name.trim().is_empty() {
                return Err(err(format!("objects[{i}]: empty name")));
            }
            if !f.rooms.iter().any(|r| r.name == o.room) {
                return Err(err(format!(
                    "objects[{i}] `{}`: room `{}` is not in `rooms`",
                    o.name, o.room
                )));
            }
            if !(o.position[0].is_finite() && o.position[1].is_finite()) {
                return Err(err(format!(
                    "objects[{i}] `{}`: position not finite",
                    o.name
                )));
            }
        }
        Ok(f)
    }

    /// Reads and validates a rooms file.
    pub fn read(path: &Path) -> Result<RoomsFile> {
        let text = std::fs::read_to_string(path).map_err(|source| KgError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        RoomsFile::parse(&text, path)
    }

    /// True when some room is a polygon (frames then need poses).
    pub fn needs_poses(&self) -> bool {
        self.rooms.iter().any(|r| r.polygon.is_some())
    }

    /// The room of a frame at `xy` (None: no pose) and `t_s` seconds from the bag start.
    pub fn room_at(&self, xy: Option<[f64; 2]>, t_s: f64) -> Option<usize> {
        self.rooms.iter().position(|r| {
            let in_poly = match (&r.polygon, xy) {
                (Some(p), Some(q)) => point_in_polygon(p, q),
                _ => false,
            };
            in_poly
                || r.spans
                    .as_ref()
                    .is_some_and(|s| s.iter().any(|v| t_s >= v[0] && t_s < v[1]))
        })
    }

    /// Index of the room named `name`.
    pub fn room_index(&self, name: &str) -> Option<usize> {
        self.rooms.iter().position(|r| r.name == name)
    }
}

/// Even-odd point-in-polygon test (points on an edge count for at most one of two rooms that
/// share it).
pub fn point_in_polygon(poly: &[[f64; 2]], p: [f64; 2]) -> bool {
    let mut inside = false;
    let n = poly.len();
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if p[0] < x {
                inside = !inside;
            }
        }
    }
    inside
}

/// A planar pose: position (m) and heading of the camera's optical axis (rad, CCW from +x), in
/// the rooms frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose2 {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// Heading, rad.
    pub yaw: f64,
}

/// One camera frame of a tour.
#[derive(Debug, Clone, PartialEq)]
pub struct TourFrame {
    /// Seconds from the bag's first message.
    pub t_s: f64,
    /// Camera pose in the rooms frame (None: unknown; only time-span rooms can then match).
    pub pose: Option<Pose2>,
    /// View-encoder feature (unit norm not required; it is normalised here).
    pub feature: Vec<f32>,
}

/// Parameters of [`segment_tour`] and [`build_tour_kg`].
#[derive(Debug, Clone, PartialEq)]
pub struct TourParams {
    /// Cosine distance to a Scene's first frame that starts a new Scene.
    pub scene_change: f32,
    /// A Scene is not cut by a feature change before it has this many frames.
    pub min_scene_frames: usize,
    /// Longest Scene, s (a new one starts after it).
    pub max_scene_s: f64,
    /// Softmax temperature of the room probabilities.
    pub temperature: f32,
    /// Objects at most this far from the camera are named, m.
    pub object_range_m: f64,
    /// Horizontal field of view of the camera, rad (objects outside it are not named).
    pub hfov_rad: f64,
    /// Video id of the tour's nodes.
    pub video_id: String,
}

impl Default for TourParams {
    fn default() -> Self {
        TourParams {
            scene_change: 0.35,
            min_scene_frames: 3,
            max_scene_s: 20.0,
            temperature: 0.05,
            object_range_m: 3.0,
            hfov_rad: 60f64.to_radians(),
            video_id: "tour".to_owned(),
        }
    }
}

/// A segment of frames: one Scene in one room.
#[derive(Debug, Clone, PartialEq)]
pub struct TourSegment {
    /// Room index (into [`RoomsFile::rooms`]).
    pub room: usize,
    /// Frame indices of the segment (in time order; frames in no room are skipped).
    pub frames: Vec<usize>,
    /// The minimum-entropy frame.
    pub representative: usize,
    /// Its entropy (nats).
    pub entropy: f32,
}

/// The segmentation of a tour.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TourSegmentation {
    /// Room of each frame (None: in no room, dropped).
    pub labels: Vec<Option<usize>>,
    /// Entropy of each frame's room probabilities (NaN for dropped frames).
    pub entropy: Vec<f32>,
    /// Scenes in time order.
    pub segments: Vec<TourSegment>,
}

fn normalized(v: &[f32]) -> Vec<f32> {
    let n = v.iter().map(|x| x * x).sum::<f32>().sqrt();
    if n > 0.0 {
        v.iter().map(|x| x / n).collect()
    } else {
        v.to_vec()
    }
}

fn dot(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Segments a tour (see the module documentation). Errors on features of unequal or zero
/// length, or non-finite values, naming the frame; on bad parameters.
pub fn segment_tour(
    frames: &[TourFrame],
    rooms: &RoomsFile,
    p: &TourParams,
) -> Result<TourSegmentation> {
    if !(p.temperature > 0.0 && p.temperature.is_finite()) {
        return Err(KgError::param("temperature", "must be > 0"));
    }
    if !(p.scene_change > 0.0 && p.scene_change.is_finite()) {
        return Err(KgError::param("scene_change", "must be > 0"));
    }
    if !(p.max_scene_s > 0.0 && p.max_scene_s.is_finite()) {
        return Err(KgError::param("max_scene_s", "must be > 0"));
    }
    let Some(first) = frames.first() else {
        return Ok(TourSegmentation::default());
    };
    let dim = first.feature.len();
    let mut feats = Vec::with_capacity(frames.len());
    for (i, f) in frames.iter().enumerate() {
        let bad = |reason: String| KgError::Segmentation { frame: i, reason };
        if f.feature.len() != dim || dim == 0 {
            return Err(bad(format!(
                "feature of {} values, frame 0 has {dim}",
                f.feature.len()
            )));
        }
        if f.feature.iter().any(|x| !x.is_finite()) || !f.t_s.is_finite() {
            return Err(bad("feature or time not finite".into()));
        }
        feats.push(normalized(&f.feature));
    }
    let labels: Vec<Option<usize>> = frames
        .iter()
        .map(|f| rooms.room_at(f.pose.map(|q| [q.x, q.y]), f.t_s))
        .collect();
    // room prototypes over the rooms that have frames
    let mut protos: BTreeMap<usize, Vec<f32>> = BTreeMap::new();
    for (i, l) in labels.iter().enumerate() {
        if let Some(l) = l {
            let e = protos.entry(*l).or_insert_with(|| vec![0.0; dim]);
            for (a, b) in e.iter_mut().zip(&feats[i]) {
                *a += b;
            }
        }
    }
    let protos: Vec<Vec<f32>> = protos.values().map(|v| normalized(v)).collect();
    let entropy: Vec<f32> = labels
        .iter()
        .enumerate()
        .map(|(i, l)| {
            if l.is_none() {
                return f32::NAN;
            }
            let logits: Vec<f32> = protos
                .iter()
                .map(|m| dot(&feats[i], m) / p.temperature)
                .collect();
            let mx = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            let e: Vec<f32> = logits.iter().map(|x| (x - mx).exp()).collect();
            let s: f32 = e.iter().sum();
            let probs: Vec<f32> = e.iter().map(|x| x / s).collect();
            crate::segment::entropy(&probs)
        })
        .collect();
    // runs of one room (frames in no room between two of the same room do not split it)
    let mut runs: Vec<(usize, Vec<usize>)> = Vec::new();
    for (i, l) in labels.iter().enumerate() {
        let Some(l) = *l else { continue };
        match runs.last_mut() {
            Some((r, v)) if *r == l => v.push(i),
            _ => runs.push((l, vec![i])),
        }
    }
    let mut segments = Vec::new();
    for (room, run) in runs {
        let mut scenes: Vec<Vec<usize>> = Vec::new();
        let mut cur: Vec<usize> = Vec::new();
        for &i in &run {
            if let Some(&a) = cur.first() {
                let changed = 1.0 - dot(&feats[i], &feats[a]) > p.scene_change
                    && cur.len() >= p.min_scene_frames;
                let long = frames[i].t_s - frames[a].t_s > p.max_scene_s;
                if changed || long {
                    scenes.push(std::mem::take(&mut cur));
                }
            }
            cur.push(i);
        }
        if !cur.is_empty() {
            // a short tail joins the Scene before it
            match scenes.last_mut() {
                Some(prev) if cur.len() < p.min_scene_frames => prev.extend(cur),
                _ => scenes.push(cur),
            }
        }
        for s in scenes {
            let mut rep = s[0];
            for &i in &s {
                if entropy[i] < entropy[rep] {
                    rep = i;
                }
            }
            segments.push(TourSegment {
                room,
                representative: rep,
                entropy: entropy[rep],
                frames: s,
            });
        }
    }
    Ok(TourSegmentation {
        labels,
        entropy,
        segments,
    })
}

fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let r = (a + std::f64::consts::PI).rem_euclid(t) - std::f64::consts::PI;
    if r <= -std::f64::consts::PI { r + t } else { r }
}

/// Heading change (rad, CCW positive, unwrapped) and distance travelled (m) over frames.
pub fn motion(frames: &[TourFrame], idx: &[usize]) -> (f64, f64) {
    let poses: Vec<Pose2> = idx.iter().filter_map(|&i| frames[i].pose).collect();
    let (mut turn, mut dist) = (0.0, 0.0);
    for w in poses.windows(2) {
        turn += wrap(w[1].yaw - w[0].yaw);
        dist += (w[1].x - w[0].x).hypot(w[1].y - w[0].y);
    }
    (turn, dist)
}

/// The motion in words: `go 3.4 m, turning right 90°`, `turn left 360°`, `stand` (turns under
/// 20° and moves under 0.3 m are not mentioned).
pub fn motion_phrase(turn_rad: f64, dist_m: f64) -> String {
    let deg = turn_rad.to_degrees();
    let turn = (deg.abs() >= 20.0).then(|| {
        let side = if deg > 0.0 { "left" } else { "right" };
        format!("{side} {:.0}°", (deg.abs() / 5.0).round() * 5.0)
    });
    match (dist_m >= 0.3, turn) {
        (true, Some(t)) => format!("go {dist_m:.1} m, turning {t}"),
        (true, None) => format!("go {dist_m:.1} m"),
        (false, Some(t)) => format!("turn {t}"),
        (false, None) => "stand".to_owned(),
    }
}

/// A named object seen from a pose.
#[derive(Debug, Clone, PartialEq)]
pub struct Seen {
    /// Index into [`RoomsFile::objects`].
    pub object: usize,
    /// Object name.
    pub name: String,
    /// Distance from the camera, m.
    pub distance_m: f64,
    /// Bearing from the optical axis, rad (CCW = left positive).
    pub bearing_rad: f64,
}

/// Objects of `room` within `p.object_range_m` and the field of view of a camera at `pose`,
/// nearest first.
pub fn objects_in_view(rooms: &RoomsFile, room: usize, pose: Pose2, p: &TourParams) -> Vec<Seen> {
    let name = &rooms.rooms[room].name;
    let mut out: Vec<Seen> = rooms
        .objects
        .iter()
        .enumerate()
        .filter(|(_, o)| &o.room == name)
        .filter_map(|(k, o)| {
            let (dx, dy) = (o.position[0] - pose.x, o.position[1] - pose.y);
            let d = dx.hypot(dy);
            let b = wrap(dy.atan2(dx) - pose.yaw);
            (d <= p.object_range_m && b.abs() <= p.hfov_rad / 2.0).then(|| Seen {
                object: k,
                name: o.name.clone(),
                distance_m: d,
                bearing_rad: b,
            })
        })
        .collect();
    out.sort_by(|a, b| a.distance_m.total_cmp(&b.distance_m));
    out
}

/// `the water dispenser ahead, 1.2 m; the sink ahead on the left, 2.4 m`.
pub fn objects_phrase(seen: &[Seen]) -> String {
    seen.iter()
        .map(|s| {
            let dir = if s.bearing_rad.abs() <= 10f64.to_radians() {
                "ahead"
            } else if s.bearing_rad > 0.0 {
                "ahead on the left"
            } else {
                "ahead on the right"
            };
            format!("the {} {dir}, {:.1} m", s.name, s.distance_m)
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// What [`build_tour_kg`] made, for the report.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TourReport {
    /// Frames given.
    pub frames: usize,
    /// Frames in no room (dropped).
    pub dropped: usize,
    /// Scene nodes.
    pub scenes: usize,
    /// Event nodes.
    pub events: usize,
    /// Rooms in order of first visit.
    pub rooms_visited: Vec<String>,
    /// Object names mentioned in some text.
    pub objects_named: Vec<String>,
}

/// Builds the graph of one tour: segmentation, texts (embedded by `embed_text`), video features,
/// succession edges. `meta` is copied into the graph's metadata (the caller records
/// `video_encoder`, `text_encoder`, sources). Errors when no frame lies in a room.
pub fn build_tour_kg(
    frames: &[TourFrame],
    rooms: &RoomsFile,
    p: &TourParams,
    embed_text: &mut dyn FnMut(&str) -> std::result::Result<Vec<f32>, String>,
    meta: BTreeMap<String, String>,
) -> Result<(KgData, TourReport)> {
    let seg = segment_tour(frames, rooms, p)?;
    if seg.segments.is_empty() {
        return Err(KgError::param(
            "frames",
            format!(
                "none of the {} frames lies in a room of the rooms file (wrong frame_id, poses or spans?)",
                frames.len()
            ),
        ));
    }
    let room_name = |r: usize| rooms.rooms[r].name.as_str();
    let feat = |i: usize| normalized(&frames[i].feature);
    let t = |i: usize| frames[i].t_s as f32;
    let mut nodes: Vec<NodeRecord> = Vec::new();
    let mut video: Vec<f32> = Vec::new();
    let mut report = TourReport {
        frames: frames.len(),
        dropped: seg.labels.iter().filter(|l| l.is_none()).count(),
        ..Default::default()
    };
    let mut named = std::collections::BTreeSet::new();
    // objects in view over `idx`, each at its closest sighting, nearest first
    let seen_at = |room: usize, idx: &[usize], named: &mut std::collections::BTreeSet<String>| {
        let mut best: BTreeMap<usize, Seen> = BTreeMap::new();
        for &i in idx {
            let Some(q) = frames[i].pose else { continue };
            for s in objects_in_view(rooms, room, q, p) {
                match best.get(&s.object) {
                    Some(b) if b.distance_m <= s.distance_m => {}
                    _ => {
                        best.insert(s.object, s);
                    }
                }
            }
        }
        let mut seen: Vec<Seen> = best.into_values().collect();
        seen.sort_by(|a, b| a.distance_m.total_cmp(&b.distance_m));
        for s in &seen {
            named.insert(s.name.clone());
        }
        objects_phrase(&seen)
    };
    for (k, s) in seg.segments.iter().enumerate() {
        if k > 0 && seg.segments[k - 1].room != s.room {
            // Event: from the previous representative to this one
            let prev = &seg.segments[k - 1];
            let (a, b) = (prev.representative, s.representative);
            let clip: Vec<usize> = (a..=b).filter(|&i| seg.labels[i].is_some()).collect();
            let (turn, dist) = motion(frames, &clip);
            let (src, dst) = (room_name(prev.room), room_name(s.room));
            let objs = seen_at(s.room, &[b], &mut named);
            let mut text = format!(
                "walk from the {src} into the {dst}: {}",
                motion_phrase(turn, dist)
            );
            if !objs.is_empty() {
                text.push_str(&format!(", then {objs}"));
            }
            let mut m = vec![0.0f32; feat(a).len()];
            for &i in &clip {
                for (x, y) in m.iter_mut().zip(feat(i)) {
                    *x += y;
                }
            }
            video.extend(normalized(&m));
            nodes.push(NodeRecord {
                label: Label::Event,
                video: p.video_id.clone(),
                order: nodes.len() as u32,
                source_room: src.to_owned(),
                action: format!("walk from the {src} into the {dst}"),
                target_room: dst.to_owned(),
                description: text,
                clip_s: Some((t(a), t(b))),
            });
            report.events += 1;
        }
        let room = room_name(s.room);
        if !report.rooms_visited.iter().any(|r| r == room) {
            report.rooms_visited.push(room.to_owned());
        }
        let (turn, dist) = motion(frames, &s.frames);
        let action = motion_phrase(turn, dist);
        let objs = seen_at(s.room, &s.frames, &mut named);
        let mut text = format!("a scene in the {room}");
        if action != "stand" {
            text.push_str(&format!(" ({action})"));
        }
        if !objs.is_empty() {
            text.push_str(&format!(": {objs}"));
        }
        video.extend(feat(s.representative));
        let (first, last) = (s.frames[0], s.frames[s.frames.len() - 1]);
        nodes.push(NodeRecord {
            label: Label::Scene,
            video: p.video_id.clone(),
            order: nodes.len() as u32,
            source_room: room.to_owned(),
            action,
            target_room: room.to_owned(),
            description: text,
            clip_s: Some((t(first), t(last))),
        });
        report.scenes += 1;
    }
    report.objects_named = named.into_iter().collect();
    let mut text = Vec::new();
    let mut text_dim = 0;
    for (i, n) in nodes.iter().enumerate() {
        let v = embed_text(&n.description).map_err(|reason| KgError::Features {
            path: format!("text embedding of node {i}").into(),
            reason,
        })?;
        if i == 0 {
            text_dim = v.len();
        } else if v.len() != text_dim {
            return Err(KgError::Features {
                path: format!("text embedding of node {i}").into(),
                reason: format!("{} values, node 0 has {text_dim}", v.len()),
            });
        }
        text.extend(v);
    }
    let edges = (1..nodes.len() as u32).map(|i| (i - 1, i)).collect();
    let d = KgData {
        video_dim: frames[0].feature.len(),
        text_dim,
        nodes,
        text,
        video,
        edges,
        meta,
    };
    crate::format::validate_data(&d)?;
    Ok((d, report))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rooms() -> RoomsFile {
        RoomsFile::parse(
            "rooms:\n  - {name: corridor, polygon: [[0, 0], [10, 0], [10, 2], [0, 2]]}\n  - {name: pantry, polygon: [[0, 2], [10, 2], [10, 6], [0, 6]]}\nobjects:\n  - {name: water dispenser, room: pantry, position: [5, 5]}\n",
            Path::new("R.yaml"),
        )
        .unwrap()
    }

    fn unit(d: usize, k: usize) -> Vec<f32> {
        let mut v = vec![0.05; d];
        v[k] = 1.0;
        v
    }

    #[test]
    fn rooms_file_validation_names_the_problem() {
        let p = Path::new("R.yaml");
        let e = RoomsFile::parse("rooms: []", p).unwrap_err().to_string();
        assert!(e.contains("R.yaml") && e.contains("empty"), "{e}");
        let e = RoomsFile::parse("rooms: [{name: a}]", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`a`") && e.contains("polygon"), "{e}");
        let e = RoomsFile::parse("rooms: [{name: a, polygon: [[0,0],[1,0]]}]", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("2 vertices"), "{e}");
        let e = RoomsFile::parse(
            "rooms: [{name: a, spans: [[0, 1]]}]\nobjects: [{name: x, room: b, position: [0, 0]}]",
            p,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("room `b`"), "{e}");
        let e = RoomsFile::parse("rooms: [{name: a, spans: [[3, 1]]}]", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("spans[0]"), "{e}");
        // a world file's extra keys are ignored
        let f = RoomsFile::parse(
            "name: office\nwalls: []\nrooms: [{name: a, polygon: [[0,0],[1,0],[1,1]], floor_color: [1, 2, 3]}]\nobjects: [{name: x, room: a, position: [0.5, 0.2], size: [1, 1]}]",
            p,
        )
        .unwrap();
        assert_eq!(f.frame_id, "map");
        assert_eq!(f.objects.len(), 1);
    }

    #[test]
    fn room_at_polygons_and_spans() {
        let r = rooms();
        assert_eq!(r.room_at(Some([5.0, 1.0]), 0.0), Some(0));
        assert_eq!(r.room_at(Some([5.0, 3.0]), 0.0), Some(1));
        assert_eq!(r.room_at(Some([50.0, 3.0]), 0.0), None);
        assert_eq!(r.room_at(None, 0.0), None);
        let s = RoomsFile::parse(
            "rooms: [{name: a, spans: [[0, 10]]}, {name: b, spans: [[10, 20], [30, 40]]}]",
            Path::new("S"),
        )
        .unwrap();
        assert!(!s.needs_poses());
        assert_eq!(s.room_at(None, 9.99), Some(0));
        assert_eq!(s.room_at(None, 10.0), Some(1));
        assert_eq!(s.room_at(None, 25.0), None);
        assert_eq!(s.room_at(None, 35.0), Some(1));
    }

    #[test]
    fn motion_and_object_phrases() {
        assert_eq!(motion_phrase(0.0, 0.0), "stand");
        assert_eq!(
            motion_phrase(-std::f64::consts::FRAC_PI_2, 3.42),
            "go 3.4 m, turning right 90°"
        );
        assert_eq!(motion_phrase(std::f64::consts::TAU, 0.1), "turn left 360°");
        let r = rooms();
        let p = TourParams::default();
        // at (5, 3.8) facing +y: dispenser 1.2 m ahead
        let pose = Pose2 {
            x: 5.0,
            y: 3.8,
            yaw: std::f64::consts::FRAC_PI_2,
        };
        let seen = objects_in_view(&r, 1, pose, &p);
        assert_eq!(objects_phrase(&seen), "the water dispenser ahead, 1.2 m");
        // facing away: nothing; from the corridor: nothing (other room)
        assert!(objects_in_view(&r, 1, Pose2 { yaw: -1.5, ..pose }, &p).is_empty());
        assert!(objects_in_view(&r, 0, pose, &p).is_empty());
    }

    #[test]
    fn tour_segments_rooms_and_view_changes() {
        let r = rooms();
        // corridor: 4 frames of view A; pantry: 4 of view B then 4 of view C facing the dispenser
        let mut frames = Vec::new();
        for i in 0..12 {
            let (y, f, yaw) = match i {
                0..4 => (1.0, unit(8, 0), 0.0),
                4..8 => (3.0, unit(8, 1), 0.0),
                _ => (3.8, unit(8, 2), std::f64::consts::FRAC_PI_2),
            };
            frames.push(TourFrame {
                t_s: i as f64 * 0.5,
                pose: Some(Pose2 { x: 5.0, y, yaw }),
                feature: f,
            });
        }
        // one frame outside every room is dropped
        frames.push(TourFrame {
            t_s: 6.0,
            pose: Some(Pose2 {
                x: 50.0,
                y: 0.0,
                yaw: 0.0,
            }),
            feature: unit(8, 3),
        });
        let p = TourParams {
            min_scene_frames: 2,
            ..Default::default()
        };
        let seg = segment_tour(&frames, &r, &p).unwrap();
        assert_eq!(seg.labels[12], None);
        let rooms_of: Vec<usize> = seg.segments.iter().map(|s| s.room).collect();
        assert_eq!(rooms_of, vec![0, 1, 1]);
        assert_eq!(seg.segments[2].frames, vec![8, 9, 10, 11]);
        let mut calls = 0;
        let (d, rep) = build_tour_kg(
            &frames,
            &r,
            &p,
            &mut |t: &str| {
                calls += 1;
                Ok(vec![t.len() as f32, 1.0])
            },
            BTreeMap::new(),
        )
        .unwrap();
        assert_eq!(calls, 4);
        let labels: Vec<Label> = d.nodes.iter().map(|n| n.label).collect();
        assert_eq!(
            labels,
            vec![Label::Scene, Label::Event, Label::Scene, Label::Scene]
        );
        assert_eq!(d.nodes[1].source_room, "corridor");
        assert_eq!(d.nodes[1].target_room, "pantry");
        assert_eq!(d.edges, vec![(0, 1), (1, 2), (2, 3)]);
        assert!(
            d.nodes[3]
                .description
                .starts_with("a scene in the pantry: the water dispenser ahead, 1.2 m"),
            "{}",
            d.nodes[3].description
        );
        assert_eq!(rep.dropped, 1);
        assert_eq!(rep.objects_named, vec!["water dispenser".to_string()]);
        assert_eq!(d.video_dim, 8);
        // Scene feature = its representative frame's feature
        let f = normalized(&unit(8, 2));
        assert_eq!(&d.video[3 * 8..4 * 8], &f[..]);
    }

    #[test]
    fn no_frame_in_a_room_is_an_error() {
        let frames = vec![TourFrame {
            t_s: 0.0,
            pose: None,
            feature: vec![1.0],
        }];
        let e = build_tour_kg(
            &frames,
            &rooms(),
            &TourParams::default(),
            &mut |_| Ok(vec![1.0]),
            BTreeMap::new(),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("none of the 1 frames"), "{e}");
    }
}
