//! Writing a YE-KG file: validation of the in-memory graph, serialisation, atomic write.

use std::collections::HashMap;
use std::path::Path;

use half::f16;
use safetensors::tensor::Dtype;

use super::*;
use crate::error::{KgError, Result};

pub(super) struct OwnedTensor {
    dtype: Dtype,
    shape: Vec<usize>,
    data: Vec<u8>,
}

impl safetensors::View for &OwnedTensor {
    fn dtype(&self) -> Dtype {
        self.dtype
    }
    fn shape(&self) -> &[usize] {
        &self.shape
    }
    fn data(&self) -> std::borrow::Cow<'_, [u8]> {
        std::borrow::Cow::Borrowed(&self.data)
    }
    fn data_len(&self) -> usize {
        self.data.len()
    }
}

pub(super) fn t_u8(data: Vec<u8>) -> OwnedTensor {
    OwnedTensor {
        dtype: Dtype::U8,
        shape: vec![data.len()],
        data,
    }
}
pub(super) fn t_u32(v: &[u32], shape: Vec<usize>) -> OwnedTensor {
    OwnedTensor {
        dtype: Dtype::U32,
        shape,
        data: v.iter().flat_map(|x| x.to_le_bytes()).collect(),
    }
}
pub(super) fn t_u64(v: &[u64]) -> OwnedTensor {
    OwnedTensor {
        dtype: Dtype::U64,
        shape: vec![v.len()],
        data: v.iter().flat_map(|x| x.to_le_bytes()).collect(),
    }
}
pub(super) fn t_f32(v: &[f32], shape: Vec<usize>) -> OwnedTensor {
    OwnedTensor {
        dtype: Dtype::F32,
        shape,
        data: v.iter().flat_map(|x| x.to_le_bytes()).collect(),
    }
}
pub(super) fn t_feat(v: &[f32], shape: Vec<usize>, dtype: FeatureDtype) -> OwnedTensor {
    match dtype {
        FeatureDtype::F32 => t_f32(v, shape),
        FeatureDtype::F16 => OwnedTensor {
            dtype: Dtype::F16,
            shape,
            data: v
                .iter()
                .flat_map(|x| f16::from_f32(*x).to_le_bytes())
                .collect(),
        },
    }
}

pub(super) fn pack_strings<'a>(it: impl Iterator<Item = &'a str>) -> (Vec<u8>, Vec<u64>) {
    let mut bytes = Vec::new();
    let mut offsets = vec![0u64];
    for s in it {
        bytes.extend_from_slice(s.as_bytes());
        offsets.push(bytes.len() as u64);
    }
    (bytes, offsets)
}

/// Validates the in-memory graph before writing (dimensions, ids, finite features).
pub fn validate_data(d: &KgData) -> Result<()> {
    let n = d.nodes.len();
    if d.text_dim == 0 || d.video_dim == 0 {
        return Err(KgError::param("dims", "text_dim and video_dim must be > 0"));
    }
    if d.text.len() != n * d.text_dim {
        return Err(KgError::Features {
            path: "text".into(),
            reason: format!(
                "{} values for {n} nodes x {} dims",
                d.text.len(),
                d.text_dim
            ),
        });
    }
    if d.video.len() != n * d.video_dim {
        return Err(KgError::Features {
            path: "video".into(),
            reason: format!(
                "{} values for {n} nodes x {} dims",
                d.video.len(),
                d.video_dim
            ),
        });
    }
    if n > u32::MAX as usize {
        return Err(KgError::param("nodes", "more than 2^32-1 nodes"));
    }
    for (name, feats, dim) in [
        ("text", &d.text, d.text_dim),
        ("video", &d.video, d.video_dim),
    ] {
        if let Some(i) = feats
            .iter()
            .position(|x| !x.is_finite() || x.abs() > 65504.0)
        {
            return Err(KgError::Features {
                path: name.into(),
                reason: format!(
                    "row {} column {}: non-finite or out of f16 range value {}",
                    i / dim,
                    i % dim,
                    feats[i]
                ),
            });
        }
    }
    for (i, &(a, b)) in d.edges.iter().enumerate() {
        if a as usize >= n || b as usize >= n {
            return Err(KgError::invalid(
                names::EDGES,
                i,
                format!("edge ({a}, {b}) names a node >= {n}"),
            ));
        }
        if a == b {
            return Err(KgError::invalid(
                names::EDGES,
                i,
                format!("self loop on node {a}"),
            ));
        }
    }
    Ok(())
}

/// Writes `data` to `path` as a YE-KG safetensors file (atomically: temp file + rename).
pub fn write_kg(path: &Path, data: &KgData, opts: &WriteOptions) -> Result<()> {
    let bytes = serialize_kg(data, opts)?;
    let tmp = path.with_extension("kg.tmp");
    std::fs::write(&tmp, &bytes).map_err(|source| KgError::Io {
        path: tmp.clone(),
        source,
    })?;
    std::fs::rename(&tmp, path).map_err(|source| KgError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Serializes `data` into the bytes of a YE-KG file.
pub fn serialize_kg(data: &KgData, opts: &WriteOptions) -> Result<Vec<u8>> {
    validate_data(data)?;
    let n = data.nodes.len();
    // string tables
    let mut videos: Vec<&str> = Vec::new();
    let mut video_idx: HashMap<&str, u32> = HashMap::new();
    let mut rooms: Vec<&str> = Vec::new();
    let mut room_idx: HashMap<&str, u32> = HashMap::new();
    let mut vcol = Vec::with_capacity(n);
    let mut src = Vec::with_capacity(n);
    let mut tgt = Vec::with_capacity(n);
    for node in &data.nodes {
        let v = *video_idx.entry(node.video.as_str()).or_insert_with(|| {
            videos.push(node.video.as_str());
            (videos.len() - 1) as u32
        });
        vcol.push(v);
        for (room, col) in [(&node.source_room, &mut src), (&node.target_room, &mut tgt)] {
            let r = *room_idx.entry(room.as_str()).or_insert_with(|| {
                rooms.push(room.as_str());
                (rooms.len() - 1) as u32
            });
            col.push(r);
        }
    }
    let mut tensors: Vec<(String, OwnedTensor)> = Vec::new();
    let mut push = |name: &str, t: OwnedTensor| tensors.push((name.to_string(), t));
    push(
        names::LABEL,
        t_u8(data.nodes.iter().map(|x| x.label.code()).collect()),
    );
    push(names::VIDEO, t_u32(&vcol, vec![n]));
    let order: Vec<u32> = data.nodes.iter().map(|x| x.order).collect();
    push(names::ORDER, t_u32(&order, vec![n]));
    push(names::SOURCE_ROOM, t_u32(&src, vec![n]));
    push(names::TARGET_ROOM, t_u32(&tgt, vec![n]));
    let clip: Vec<f32> = data
        .nodes
        .iter()
        .flat_map(|x| {
            let (a, b) = x.clip_s.unwrap_or((-1.0, -1.0));
            [a, b]
        })
        .collect();
    push(names::CLIP, t_f32(&clip, vec![n, 2]));
    for (bname, oname, strings) in [
        (
            names::TEXT_BYTES,
            names::TEXT_OFFSETS,
            data.nodes
                .iter()
                .map(|x| x.description.as_str())
                .collect::<Vec<_>>(),
        ),
        (
            names::ACTION_BYTES,
            names::ACTION_OFFSETS,
            data.nodes.iter().map(|x| x.action.as_str()).collect(),
        ),
        (names::VIDEOS_BYTES, names::VIDEOS_OFFSETS, videos.clone()),
        (names::ROOMS_BYTES, names::ROOMS_OFFSETS, rooms.clone()),
    ] {
        let (b, o) = pack_strings(strings.into_iter());
        push(bname, t_u8(b));
        push(oname, t_u64(&o));
    }
    push(
        names::TEXT_EMB,
        t_feat(&data.text, vec![n, data.text_dim], opts.dtype),
    );
    push(
        names::VIDEO_FEAT,
        t_feat(&data.video, vec![n, data.video_dim], opts.dtype),
    );
    let edges: Vec<u32> = data.edges.iter().flat_map(|&(a, b)| [a, b]).collect();
    push(names::EDGES, t_u32(&edges, vec![data.edges.len(), 2]));
    if let Some(c) = opts.ivf_lists.filter(|&c| c > 0 && n > 0) {
        // cluster the stored (rounded) values so the index matches what the loader sees
        let rounded: Vec<f32> = match opts.dtype {
            FeatureDtype::F32 => data.text.clone(),
            FeatureDtype::F16 => data
                .text
                .iter()
                .map(|x| f16::from_f32(*x).to_f32())
                .collect(),
        };
        let ivf = crate::ivf::build_ivf(&rounded, data.text_dim, c, opts.ivf_seed);
        push(
            names::IVF_CENTROIDS,
            t_f32(&ivf.centroids, vec![ivf.lists(), data.text_dim]),
        );
        push(
            names::IVF_OFFSETS,
            t_u32(&ivf.offsets, vec![ivf.offsets.len()]),
        );
        push(names::IVF_IDS, t_u32(&ivf.ids, vec![n]));
        push(
            names::IVF_CODES,
            OwnedTensor {
                dtype: Dtype::I8,
                shape: vec![n, data.text_dim],
                data: bytemuck::cast_slice::<i8, u8>(&ivf.codes).to_vec(),
            },
        );
        push(names::IVF_SCALES, t_f32(&ivf.scales, vec![n]));
    }
    let sum = checksum(tensors.iter().map(|(k, t)| (k.as_str(), t.data.as_slice())));
    let mut meta: HashMap<String, String> = data
        .meta
        .iter()
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    let dtype = match opts.dtype {
        FeatureDtype::F16 => "F16",
        FeatureDtype::F32 => "F32",
    };
    for (k, v) in [
        ("format", FORMAT_NAME.to_string()),
        ("version", FORMAT_VERSION.to_string()),
        ("num_nodes", n.to_string()),
        ("num_edges", data.edges.len().to_string()),
        ("num_videos", videos.len().to_string()),
        ("num_rooms", rooms.len().to_string()),
        ("text_dim", data.text_dim.to_string()),
        ("video_dim", data.video_dim.to_string()),
        ("feature_dtype", dtype.to_string()),
        ("checksum", sum),
    ] {
        meta.insert(k.to_string(), v);
    }
    meta.entry("synthetic".into())
        .or_insert_with(|| "false".into());
    let views: Vec<(String, &OwnedTensor)> = tensors.iter().map(|(k, t)| (k.clone(), t)).collect();
    safetensors::serialize(views, Some(meta)).map_err(|e| KgError::Container(e.to_string()))
}
