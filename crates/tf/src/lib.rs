//! ste-tf: a TF buffer for `/tf` and `/tf_static` on nalgebra isometries.
//!
//! Like tf2's `BufferCore`: every frame has at most one parent; a `/tf_static` edge holds one
//! time-independent transform, a `/tf` edge a time-bounded history of stamped samples (default
//! 10 s behind the newest). [`TfBuffer::lookup`] chains edges through the tree to the common
//! ancestor and interpolates each dynamic edge at the requested time (translation linearly,
//! rotation by slerp). It never extrapolates: a time outside an edge's history is an error that
//! says by how much.
//!
//! Convention (tf2's `lookupTransform(target, source, time)`): the result `T` maps a point
//! expressed in `source` into `target`, `p_target = T * p_source`. For a `TransformStamped`
//! with `header.frame_id = parent`, `child_frame_id = child`, the stored isometry is
//! `T_parent_child`.

use std::collections::{BTreeSet, HashMap, VecDeque};

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use ste_msgs::builtin_interfaces::Time as RosTime;
use ste_msgs::geometry_msgs::{Transform, TransformStamped};
use ste_msgs::tf2_msgs::TFMessage;

/// A stamp: integer nanoseconds on the clock of the data (ROS header stamps).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Stamp(pub i64);

impl Stamp {
    /// From nanoseconds.
    pub const fn from_nanos(ns: i64) -> Self {
        Stamp(ns)
    }
    /// From seconds (rounded to the nearest nanosecond).
    pub fn from_secs_f64(s: f64) -> Self {
        Stamp((s * 1e9).round() as i64)
    }
    /// Nanoseconds.
    pub const fn nanos(self) -> i64 {
        self.0
    }
    /// Seconds as f64.
    pub fn as_secs_f64(self) -> f64 {
        self.0 as f64 * 1e-9
    }
}

impl From<&RosTime> for Stamp {
    fn from(t: &RosTime) -> Self {
        Stamp(i64::from(t.sec) * 1_000_000_000 + i64::from(t.nanosec))
    }
}

impl From<RosTime> for Stamp {
    fn from(t: RosTime) -> Self {
        Stamp::from(&t)
    }
}

/// Which side of an edge's history a lookup fell on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// Earlier than the oldest sample kept (the data is too old, or was pruned).
    Past,
    /// Later than the newest sample (the data has not arrived yet).
    Future,
}

impl std::fmt::Display for Side {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Side::Past => "before the oldest",
            Side::Future => "after the newest",
        })
    }
}

/// Why a transform could not be inserted or looked up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TfError {
    /// A frame named in a lookup is not in the buffer.
    #[error("frame `{frame}` does not exist; known frames: [{}]", known.join(", "))]
    FrameMissing {
        /// The missing frame.
        frame: String,
        /// Every frame the buffer knows, sorted.
        known: Vec<String>,
    },
    /// Both frames exist but are in different trees.
    #[error(
        "frames `{target}` and `{source_frame}` are not connected (roots `{target_root}` and `{source_root}`)"
    )]
    Disconnected {
        /// Target frame of the lookup.
        target: String,
        /// Source frame of the lookup.
        source_frame: String,
        /// Root of the target's tree.
        target_root: String,
        /// Root of the source's tree.
        source_root: String,
    },
    /// The requested time lies outside an edge's history.
    #[error(
        "lookup of `{parent}` -> `{child}` at {requested:.9} s would extrapolate {by_secs:.9} s {side} sample (history {earliest:.9} .. {latest:.9} s)"
    )]
    Extrapolation {
        /// Parent frame of the edge.
        parent: String,
        /// Child frame of the edge.
        child: String,
        /// The requested time, seconds.
        requested: f64,
        /// Oldest sample kept, seconds.
        earliest: f64,
        /// Newest sample, seconds.
        latest: f64,
        /// How far outside the history the request is, seconds (> 0).
        by_secs: f64,
        /// Which side.
        side: Side,
    },
    /// A sample older than the kept history (tf2's TF_OLD_DATA): ignored.
    #[error(
        "transform `{parent}` -> `{child}` stamped {stamp:.9} s is {by_secs:.9} s older than the kept history (newest {latest:.9} s, cache {cache_secs} s)"
    )]
    OldData {
        /// Parent frame.
        parent: String,
        /// Child frame.
        child: String,
        /// The sample's stamp, seconds.
        stamp: f64,
        /// Newest sample of the edge, seconds.
        latest: f64,
        /// How much older than the cache window, seconds.
        by_secs: f64,
        /// The cache window, seconds.
        cache_secs: f64,
    },
    /// Following parents from `frame` came back to a frame already visited.
    #[error("the TF tree has a cycle: {}", chain.join(" -> "))]
    Cycle {
        /// The frames in the order visited; the last repeats an earlier one.
        chain: Vec<String>,
    },
    /// A transform with a NaN/inf component or a zero quaternion.
    #[error("transform `{parent}` -> `{child}` is not finite or has a zero-norm rotation: {field}")]
    NonFinite {
        /// Parent frame.
        parent: String,
        /// Child frame.
        child: String,
        /// The offending field (`transform.translation.x`, `transform.rotation`, ...).
        field: String,
    },
    /// An empty `header.frame_id` or `child_frame_id`, or a frame that is its own parent.
    #[error("invalid frame ids: parent `{parent}`, child `{child}` ({why})")]
    InvalidFrameId {
        /// Parent frame.
        parent: String,
        /// Child frame.
        child: String,
        /// What is wrong.
        why: &'static str,
    },
}

#[derive(Debug, Clone)]
enum Samples {
    Static(Isometry3<f64>),
    Dynamic(VecDeque<(Stamp, Isometry3<f64>)>),
}

#[derive(Debug, Clone)]
struct Edge {
    parent: String,
    samples: Samples,
}

/// Default history kept per dynamic edge (tf2's default cache time).
pub const DEFAULT_CACHE_SECS: f64 = 10.0;

/// A buffer of `/tf` and `/tf_static` transforms. See the crate docs.
#[derive(Debug, Clone)]
pub struct TfBuffer {
    cache_ns: i64,
    /// child frame -> edge to its parent.
    edges: HashMap<String, Edge>,
}

impl Default for TfBuffer {
    fn default() -> Self {
        Self::new(DEFAULT_CACHE_SECS)
    }
}

fn norm_frame(f: &str) -> &str {
    f.trim_start_matches('/')
}

/// Converts a ROS `Transform` to an isometry, checking every component.
pub fn isometry_from_msg(t: &Transform) -> Result<Isometry3<f64>, String> {
    let tr = &t.translation;
    let q = &t.rotation;
    for (name, v) in [
        ("transform.translation.x", tr.x),
        ("transform.translation.y", tr.y),
        ("transform.translation.z", tr.z),
        ("transform.rotation.x", q.x),
        ("transform.rotation.y", q.y),
        ("transform.rotation.z", q.z),
        ("transform.rotation.w", q.w),
    ] {
        if !v.is_finite() {
            return Err(format!("{name} = {v}"));
        }
    }
    let quat = Quaternion::new(q.w, q.x, q.y, q.z);
    let n = quat.norm();
    if !n.is_finite() || n <= 1e-9 {
        return Err(format!("transform.rotation has norm {n}"));
    }
    Ok(Isometry3::from_parts(
        Translation3::new(tr.x, tr.y, tr.z),
        UnitQuaternion::from_quaternion(quat),
    ))
}

/// An isometry as a ROS `Transform`.
pub fn isometry_to_msg(iso: &Isometry3<f64>) -> Transform {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    Transform {
        translation: ste_msgs::geometry_msgs::Vector3 {
            x: t.x,
            y: t.y,
            z: t.z,
        },
        rotation: ste_msgs::geometry_msgs::Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
    }
}

/// Yaw (rotation about z, rad) of an isometry's rotation, for planar users.
pub fn yaw(iso: &Isometry3<f64>) -> f64 {
    iso.rotation.euler_angles().2
}

/// Spherical linear interpolation on the short arc; never panics (nalgebra's `slerp` may).
pub fn slerp(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>, t: f64) -> UnitQuaternion<f64> {
    let qa = a.quaternion().coords;
    let mut qb = b.quaternion().coords;
    let mut dot = qa.dot(&qb);
    if dot < 0.0 {
        qb = -qb;
        dot = -dot;
    }
    let v = if dot > 0.9995 {
        // Nearly parallel: normalised lerp is exact to ~1e-7 rad and avoids 0/0.
        qa * (1.0 - t) + qb * t
    } else {
        let theta = dot.clamp(-1.0, 1.0).acos();
        let s = theta.sin();
        qa * (((1.0 - t) * theta).sin() / s) + qb * ((t * theta).sin() / s)
    };
    UnitQuaternion::from_quaternion(Quaternion::from(v))
}

/// Interpolates between two isometries: translation linearly, rotation by slerp.
pub fn interpolate(a: &Isometry3<f64>, b: &Isometry3<f64>, t: f64) -> Isometry3<f64> {
    let tr: Vector3<f64> = a.translation.vector * (1.0 - t) + b.translation.vector * t;
    Isometry3::from_parts(Translation3::from(tr), slerp(&a.rotation, &b.rotation, t))
}

impl TfBuffer {
    /// A buffer keeping `cache_secs` of history behind each dynamic edge's newest sample.
    pub fn new(cache_secs: f64) -> Self {
        let cache_ns = if cache_secs.is_finite() && cache_secs > 0.0 {
            (cache_secs * 1e9).round() as i64
        } else {
            (DEFAULT_CACHE_SECS * 1e9) as i64
        };
        TfBuffer {
            cache_ns,
            edges: HashMap::new(),
        }
    }

    /// The history window, seconds.
    pub fn cache_secs(&self) -> f64 {
        self.cache_ns as f64 * 1e-9
    }

    /// Inserts one transform from `/tf` (`is_static = false`) or `/tf_static` (`true`).
    ///
    /// A static edge replaces whatever the child had; a dynamic sample goes into the edge's
    /// history (a new parent restarts the history, as a re-parented frame does in tf2).
    pub fn insert(&mut self, t: &TransformStamped, is_static: bool) -> Result<(), TfError> {
        let parent = norm_frame(&t.header.frame_id);
        let child = norm_frame(&t.child_frame_id);
        let invalid = |why| TfError::InvalidFrameId {
            parent: parent.to_string(),
            child: child.to_string(),
            why,
        };
        if parent.is_empty() {
            return Err(invalid("empty header.frame_id"));
        }
        if child.is_empty() {
            return Err(invalid("empty child_frame_id"));
        }
        if parent == child {
            return Err(invalid("a frame cannot be its own parent"));
        }
        let iso = isometry_from_msg(&t.transform).map_err(|field| TfError::NonFinite {
            parent: parent.to_string(),
            child: child.to_string(),
            field,
        })?;
        let stamp = Stamp::from(&t.header.stamp);
        self.insert_isometry(parent, child, stamp, iso, is_static)
    }

    /// Inserts an already-converted transform `T_parent_child` at `stamp`.
    pub fn insert_isometry(
        &mut self,
        parent: &str,
        child: &str,
        stamp: Stamp,
        iso: Isometry3<f64>,
        is_static: bool,
    ) -> Result<(), TfError> {
        let parent = norm_frame(parent);
        let child = norm_frame(child);
        if parent.is_empty() || child.is_empty() || parent == child {
            return Err(TfError::InvalidFrameId {
                parent: parent.to_string(),
                child: child.to_string(),
                why: "empty frame id or a frame that is its own parent",
            });
        }
        let finite = iso.translation.vector.iter().all(|v| v.is_finite())
            && iso.rotation.coords.iter().all(|v| v.is_finite());
        if !finite {
            return Err(TfError::NonFinite {
                parent: parent.to_string(),
                child: child.to_string(),
                field: "isometry".to_string(),
            });
        }
        if is_static {
            self.edges.insert(
                child.to_string(),
                Edge {
                    parent: parent.to_string(),
                    samples: Samples::Static(iso),
                },
            );
            return Ok(());
        }
        let edge = self.edges.entry(child.to_string()).or_insert_with(|| Edge {
            parent: parent.to_string(),
            samples: Samples::Dynamic(VecDeque::new()),
        });
        if edge.parent != parent || matches!(edge.samples, Samples::Static(_)) {
            edge.parent = parent.to_string();
            edge.samples = Samples::Dynamic(VecDeque::new());
        }
        let Samples::Dynamic(h) = &mut edge.samples else {
            unreachable!("made dynamic just above")
        };
        if let Some(&(newest, _)) = h.back() {
            let oldest_allowed = newest.0.saturating_sub(self.cache_ns);
            if stamp.0 < oldest_allowed {
                return Err(TfError::OldData {
                    parent: parent.to_string(),
                    child: child.to_string(),
                    stamp: stamp.as_secs_f64(),
                    latest: newest.as_secs_f64(),
                    by_secs: (oldest_allowed - stamp.0) as f64 * 1e-9,
                    cache_secs: self.cache_ns as f64 * 1e-9,
                });
            }
        }
        // Keep the history sorted by stamp; the same stamp replaces.
        match h.binary_search_by_key(&stamp, |(s, _)| *s) {
            Ok(i) => h[i].1 = iso,
            Err(i) => h.insert(i, (stamp, iso)),
        }
        if let Some(&(newest, _)) = h.back() {
            let keep_from = newest.0.saturating_sub(self.cache_ns);
            while h.front().is_some_and(|(s, _)| s.0 < keep_from) {
                h.pop_front();
            }
        }
        Ok(())
    }

    /// Inserts every transform of a `TFMessage`; returns the ones rejected (the rest are kept).
    pub fn insert_message(&mut self, m: &TFMessage, is_static: bool) -> Vec<TfError> {
        m.transforms
            .iter()
            .filter_map(|t| self.insert(t, is_static).err())
            .collect()
    }

    /// Every frame the buffer knows (children and parents), sorted.
    pub fn frames(&self) -> Vec<String> {
        let mut s: BTreeSet<&str> = BTreeSet::new();
        for (c, e) in &self.edges {
            s.insert(c);
            s.insert(&e.parent);
        }
        s.into_iter().map(str::to_string).collect()
    }

    /// The parent of `frame`, if it has one.
    pub fn parent(&self, frame: &str) -> Option<&str> {
        self.edges.get(norm_frame(frame)).map(|e| e.parent.as_str())
    }

    /// True when `frame` is known (as a child or a parent).
    pub fn has_frame(&self, frame: &str) -> bool {
        let f = norm_frame(frame);
        self.edges.contains_key(f) || self.edges.values().any(|e| e.parent == f)
    }

    fn missing(&self, frame: &str) -> TfError {
        TfError::FrameMissing {
            frame: frame.to_string(),
            known: self.frames(),
        }
    }

    /// The chain of frames from `frame` up to its root, `frame` first.
    fn chain(&self, frame: &str) -> Result<Vec<String>, TfError> {
        let mut out = vec![frame.to_string()];
        let mut seen: BTreeSet<String> = BTreeSet::new();
        seen.insert(frame.to_string());
        let mut cur = frame;
        while let Some(e) = self.edges.get(cur) {
            out.push(e.parent.clone());
            if !seen.insert(e.parent.clone()) {
                return Err(TfError::Cycle { chain: out });
            }
            cur = &e.parent;
        }
        Ok(out)
    }

    fn edge_at(&self, child: &str, at: Option<Stamp>) -> Result<Isometry3<f64>, TfError> {
        let Some(e) = self.edges.get(child) else {
            return Err(self.missing(child));
        };
        match &e.samples {
            Samples::Static(iso) => Ok(*iso),
            Samples::Dynamic(h) => {
                let (Some(&(t0, first)), Some(&(t1, last))) = (h.front(), h.back()) else {
                    return Err(self.missing(child));
                };
                let Some(t) = at else { return Ok(last) };
                let ext = |side, by: i64| TfError::Extrapolation {
                    parent: e.parent.clone(),
                    child: child.to_string(),
                    requested: t.as_secs_f64(),
                    earliest: t0.as_secs_f64(),
                    latest: t1.as_secs_f64(),
                    by_secs: by as f64 * 1e-9,
                    side,
                };
                if t < t0 {
                    return Err(ext(Side::Past, t0.0 - t.0));
                }
                if t > t1 {
                    return Err(ext(Side::Future, t.0 - t1.0));
                }
                if t == t0 {
                    return Ok(first);
                }
                let i = match h.binary_search_by_key(&t, |(s, _)| *s) {
                    Ok(i) => return Ok(h[i].1),
                    Err(i) => i,
                };
                let (ta, a) = h[i - 1];
                let (tb, b) = h[i];
                let f = (t.0 - ta.0) as f64 / (tb.0 - ta.0) as f64;
                Ok(interpolate(&a, &b, f))
            }
        }
    }

    fn paths(&self, target: &str, source: &str) -> Result<(Vec<String>, Vec<String>), TfError> {
        for f in [target, source] {
            if !self.has_frame(f) {
                return Err(self.missing(f));
            }
        }
        let mut up_t = self.chain(target)?;
        let mut up_s = self.chain(source)?;
        let (rt, rs) = (
            up_t.last().cloned().unwrap_or_default(),
            up_s.last().cloned().unwrap_or_default(),
        );
        if rt != rs {
            return Err(TfError::Disconnected {
                target: target.to_string(),
                source_frame: source.to_string(),
                target_root: rt,
                source_root: rs,
            });
        }
        // Drop the common tail beyond the lowest common ancestor (keep it once, on both).
        while up_t.len() >= 2 && up_s.len() >= 2 && up_t[up_t.len() - 2] == up_s[up_s.len() - 2] {
            up_t.pop();
            up_s.pop();
        }
        Ok((up_t, up_s))
    }

    fn compose(
        &self,
        target: &str,
        source: &str,
        at: Option<Stamp>,
    ) -> Result<Isometry3<f64>, TfError> {
        let target = norm_frame(target);
        let source = norm_frame(source);
        if target == source {
            if self.has_frame(target) {
                return Ok(Isometry3::identity());
            }
            return Err(self.missing(target));
        }
        let (up_t, up_s) = self.paths(target, source)?;
        // T_ancestor_source, walking up from source.
        let mut a_s = Isometry3::identity();
        for child in &up_s[..up_s.len() - 1] {
            a_s = self.edge_at(child, at)? * a_s;
        }
        let mut a_t = Isometry3::identity();
        for child in &up_t[..up_t.len() - 1] {
            a_t = self.edge_at(child, at)? * a_t;
        }
        Ok(a_t.inverse() * a_s)
    }

    /// `T_target_source` at `time`: maps points in `source` to `target` (tf2's `lookupTransform`).
    pub fn lookup(
        &self,
        target: &str,
        source: &str,
        time: Stamp,
    ) -> Result<Isometry3<f64>, TfError> {
        self.compose(target, source, Some(time))
    }

    /// `T_target_source` from each edge's newest sample (static edges as they are).
    ///
    /// Like tf2's time-zero lookups for static chains; for a chain with dynamic edges prefer
    /// [`TfBuffer::latest_common_time`] + [`TfBuffer::lookup`], which uses one instant.
    pub fn lookup_latest(&self, target: &str, source: &str) -> Result<Isometry3<f64>, TfError> {
        self.compose(target, source, None)
    }

    /// The newest time at which every dynamic edge between `target` and `source` has data
    /// (tf2's `getLatestCommonTime`); `None` when the chain is static only.
    pub fn latest_common_time(&self, target: &str, source: &str) -> Result<Option<Stamp>, TfError> {
        let target = norm_frame(target);
        let source = norm_frame(source);
        if target == source {
            return if self.has_frame(target) {
                Ok(None)
            } else {
                Err(self.missing(target))
            };
        }
        let (up_t, up_s) = self.paths(target, source)?;
        let mut latest: Option<Stamp> = None;
        for child in up_t[..up_t.len() - 1].iter().chain(&up_s[..up_s.len() - 1]) {
            if let Some(Edge {
                samples: Samples::Dynamic(h),
                ..
            }) = self.edges.get(child.as_str())
                && let Some(&(t1, _)) = h.back()
            {
                latest = Some(latest.map_or(t1, |l| l.min(t1)));
            }
        }
        Ok(latest)
    }

    /// True when [`TfBuffer::lookup`] would succeed.
    pub fn can_transform(&self, target: &str, source: &str, time: Stamp) -> bool {
        self.lookup(target, source, time).is_ok()
    }
}

#[cfg(test)]
mod tests;
