//! The KG builder: event records (JSONL) + feature arrays -> [`KgData`] with the paper's edges.
//!
//! Records, one JSON object per line (blank lines skipped):
//! `{"video_id": "tour_007", "order": 3, "label": "Event", "description": "...",
//!   "source_room": "hallway", "action": "walk through the door", "target_room": "kitchen",
//!   "start_s": 12.0, "end_s": 23.5}` (`video` is accepted for `video_id`, `text` for
//! `description`; `action`, `start_s`, `end_s` are optional). Node `i` is record `i` (0-based)
//! and row `i` of each feature array. Edges join each record to the next one of its video by
//! `order` (paper Sec. III-D); two records of one video with the same order are an error.
//!
//! Feature arrays: `.npy` (little-endian `<f4`, `<f2` or `<f8`, C order, 2-D) or tensors of a
//! safetensors file (F16/F32/F64, 2-D).

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use crate::error::{KgError, Result};
use crate::format::{KgData, Label, NodeRecord};

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRecord {
    #[serde(alias = "video")]
    video_id: String,
    order: u32,
    label: String,
    #[serde(alias = "text")]
    description: String,
    source_room: String,
    #[serde(default)]
    action: String,
    target_room: String,
    #[serde(default)]
    start_s: Option<f32>,
    #[serde(default)]
    end_s: Option<f32>,
    #[serde(default)]
    id: Option<serde_json::Value>,
    #[serde(default)]
    tour: Option<serde_json::Value>,
}

/// Parses event records from JSONL text (`path` only names the source in errors).
pub fn parse_records(text: &str, path: &Path) -> Result<Vec<NodeRecord>> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let err = |reason: String| KgError::Record {
            path: path.to_path_buf(),
            record: i + 1,
            reason,
        };
        let r: RawRecord = serde_json::from_str(line).map_err(|e| err(e.to_string()))?;
        let _ = (&r.id, &r.tour);
        let label = match r.label.as_str() {
            "Event" | "Event-0" | "event" => Label::Event,
            "Scene" | "Scene-1" | "scene" => Label::Scene,
            other => return Err(err(format!("label `{other}` is neither Event nor Scene"))),
        };
        if r.description.trim().is_empty() {
            return Err(err("empty description".into()));
        }
        let clip_s = match (r.start_s, r.end_s) {
            (Some(a), Some(b)) if a.is_finite() && b.is_finite() && a >= 0.0 && b >= a => {
                Some((a, b))
            }
            (None, None) => None,
            (a, b) => return Err(err(format!("bad clip times start_s={a:?} end_s={b:?}"))),
        };
        out.push(NodeRecord {
            label,
            video: r.video_id,
            order: r.order,
            source_room: r.source_room,
            action: r.action,
            target_room: r.target_room,
            description: r.description,
            clip_s,
        });
    }
    Ok(out)
}

/// Reads records from a JSONL file.
pub fn read_records(path: &Path) -> Result<Vec<NodeRecord>> {
    let text = std::fs::read_to_string(path).map_err(|source| KgError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_records(&text, path)
}

/// Paper edges: each node to the next node (by order) of the same video. Deterministic:
/// videos in first-appearance order, edges in order inside each video.
pub fn succession_edges(nodes: &[NodeRecord], path: &Path) -> Result<Vec<(u32, u32)>> {
    let mut by_video: BTreeMap<usize, Vec<(u32, u32)>> = BTreeMap::new();
    let mut first: HashMap<&str, usize> = HashMap::new();
    for (i, n) in nodes.iter().enumerate() {
        let k = first.len();
        let key = *first.entry(n.video.as_str()).or_insert(k);
        by_video.entry(key).or_default().push((n.order, i as u32));
    }
    let mut edges = Vec::new();
    for (_, mut v) in by_video {
        v.sort_unstable();
        for w in v.windows(2) {
            if w[0].0 == w[1].0 {
                return Err(KgError::Record {
                    path: path.to_path_buf(),
                    record: w[1].1 as usize + 1,
                    reason: format!(
                        "order {} repeats record {} of video `{}`",
                        w[0].0,
                        w[0].1 + 1,
                        nodes[w[1].1 as usize].video
                    ),
                });
            }
            edges.push((w[0].1, w[1].1));
        }
    }
    Ok(edges)
}

/// A 2-D f32 array read from a file.
#[derive(Debug, Clone, PartialEq)]
pub struct Array2 {
    /// Rows.
    pub rows: usize,
    /// Columns.
    pub cols: usize,
    /// Row-major values.
    pub data: Vec<f32>,
}

/// Parses a `.npy` file (format 1.0/2.0/3.0, little-endian f2/f4/f8, C order, 2-D).
pub fn parse_npy(bytes: &[u8], path: &Path) -> Result<Array2> {
    let err = |reason: String| KgError::Features {
        path: path.to_path_buf(),
        reason,
    };
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(err("not a .npy file (bad magic)".into()));
    }
    let major = bytes[6];
    let (hlen, hstart) = match major {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err(err("truncated header".into()));
            }
            (
                u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
                12,
            )
        }
        v => return Err(err(format!("unsupported .npy version {v}"))),
    };
    let header = bytes
        .get(hstart..hstart + hlen)
        .ok_or_else(|| err("truncated header".into()))?;
    let header = std::str::from_utf8(header).map_err(|_| err("header is not text".into()))?;
    let field = |key: &str| -> Option<&str> {
        let p = header.find(&format!("'{key}'"))? + key.len() + 2;
        let rest = header[p..].trim_start().strip_prefix(':')?.trim_start();
        Some(rest)
    };
    let descr = field("descr").ok_or_else(|| err("no descr".into()))?;
    let elem = if descr.starts_with("'<f4'") {
        4
    } else if descr.starts_with("'<f2'") {
        2
    } else if descr.starts_with("'<f8'") {
        8
    } else {
        return Err(err(format!(
            "unsupported dtype {}",
            descr.split(',').next().unwrap_or("")
        )));
    };
    if !field("fortran_order").is_some_and(|s| s.starts_with("False")) {
        return Err(err("fortran_order arrays are not supported".into()));
    }
    let shape = field("shape").ok_or_else(|| err("no shape".into()))?;
    let inner = shape
        .strip_prefix('(')
        .and_then(|s| s.split(')').next())
        .ok_or_else(|| err("bad shape".into()))?;
    let dims: Vec<usize> = inner
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse::<usize>()
                .map_err(|_| err(format!("bad shape `{inner}`")))
        })
        .collect::<Result<_>>()?;
    if dims.len() != 2 {
        return Err(err(format!("expected a 2-D array, shape is ({inner})")));
    }
    let count = dims[0]
        .checked_mul(dims[1])
        .ok_or_else(|| err("shape overflows".into()))?;
    let body = &bytes[hstart + hlen..];
    if body.len() != count * elem {
        return Err(err(format!(
            "{} data bytes, shape ({inner}) needs {}",
            body.len(),
            count * elem
        )));
    }
    let data = match elem {
        4 => body
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect(),
        2 => body
            .chunks_exact(2)
            .map(|c| half::f16::from_le_bytes([c[0], c[1]]).to_f32())
            .collect(),
        _ => body
            .chunks_exact(8)
            .map(|c| {
                let mut a = [0u8; 8];
                a.copy_from_slice(c);
                f64::from_le_bytes(a) as f32
            })
            .collect(),
    };
    Ok(Array2 {
        rows: dims[0],
        cols: dims[1],
        data,
    })
}

/// Reads a `.npy` file.
pub fn read_npy(path: &Path) -> Result<Array2> {
    let b = std::fs::read(path).map_err(|source| KgError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_npy(&b, path)
}

/// Reads a 2-D tensor `name` from a safetensors file.
pub fn read_safetensors_array(path: &Path, name: &str) -> Result<Array2> {
    let b = std::fs::read(path).map_err(|source| KgError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let err = |reason: String| KgError::Features {
        path: path.to_path_buf(),
        reason,
    };
    let st = safetensors::SafeTensors::deserialize(&b).map_err(|e| err(format!("{e:?}")))?;
    let t = st
        .tensor(name)
        .map_err(|_| err(format!("no tensor `{name}` (has: {:?})", st.names())))?;
    if t.shape().len() != 2 {
        return Err(err(format!(
            "tensor `{name}` has shape {:?}, expected 2-D",
            t.shape()
        )));
    }
    let data = crate::format::view_to_f32(&t).ok_or_else(|| {
        err(format!(
            "tensor `{name}` has dtype {:?}, expected F16/F32/F64",
            t.dtype()
        ))
    })?;
    Ok(Array2 {
        rows: t.shape()[0],
        cols: t.shape()[1],
        data,
    })
}

/// Assembles a [`KgData`] from records and feature arrays (rows must match records).
pub fn build_kg(
    nodes: Vec<NodeRecord>,
    records_path: &Path,
    text: Array2,
    video: Array2,
    meta: BTreeMap<String, String>,
) -> Result<KgData> {
    for (what, a) in [("text embeddings", &text), ("video features", &video)] {
        if a.rows != nodes.len() {
            return Err(KgError::Features {
                path: what.into(),
                reason: format!("{} rows for {} records", a.rows, nodes.len()),
            });
        }
        if a.cols == 0 {
            return Err(KgError::Features {
                path: what.into(),
                reason: "0 columns".into(),
            });
        }
    }
    let edges = succession_edges(&nodes, records_path)?;
    let d = KgData {
        nodes,
        text_dim: text.cols,
        video_dim: video.cols,
        text: text.data,
        video: video.data,
        edges,
        meta,
    };
    crate::format::validate_data(&d)?;
    Ok(d)
}

/// Seeded synthetic video features with room structure for nodes that have real texts but no
/// video (the demo KG): `normalize(proto(source) + proto(target) + 0.5 * noise)` with one
/// random unit prototype per room name (rooms in first-appearance order).
pub fn synthetic_video_features(nodes: &[NodeRecord], dim: usize, seed: u64) -> Array2 {
    let mut rng = crate::rng::Rng::new(seed);
    let mut protos: HashMap<&str, Vec<f32>> = HashMap::new();
    for n in nodes {
        for r in [&n.source_room, &n.target_room] {
            if !protos.contains_key(r.as_str()) {
                protos.insert(r.as_str(), rng.unit(dim));
            }
        }
    }
    let mut data = Vec::with_capacity(nodes.len() * dim);
    for n in nodes {
        let (a, b) = (
            &protos[n.source_room.as_str()],
            &protos[n.target_room.as_str()],
        );
        let mut v: Vec<f32> = (0..dim)
            .map(|j| a[j] + b[j] + 0.5 * rng.normal() / (dim as f32).sqrt() * 4.0)
            .collect();
        crate::rng::normalize(&mut v);
        data.extend_from_slice(&v);
    }
    Array2 {
        rows: nodes.len(),
        cols: dim,
        data,
    }
}
