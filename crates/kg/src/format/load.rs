//! The validating, zero-copy mmap loader ([`Kg`]).

use std::collections::HashMap;
use std::fs::File;
use std::path::Path;

use half::f16;
use safetensors::tensor::{Dtype, TensorView};

use super::*;
use crate::error::{KgError, Result};

pub(super) enum Buffer {
    Mmap(memmap2::Mmap),
    Owned(Vec<u64>, usize),
}

impl Buffer {
    fn bytes(&self) -> &[u8] {
        match self {
            Buffer::Mmap(m) => m,
            Buffer::Owned(v, len) => &bytemuck::cast_slice::<u64, u8>(v)[..*len],
        }
    }
}

#[derive(Debug, Clone, Copy)]
pub(super) struct Range {
    start: usize,
    end: usize,
}

/// Row-major feature matrix view, f16 or f32, borrowed from the file.
#[derive(Debug, Clone, Copy)]
pub enum Features<'a> {
    /// Half precision rows.
    F16(&'a [f16], usize),
    /// Single precision rows.
    F32(&'a [f32], usize),
}

impl<'a> Features<'a> {
    /// Row dimension.
    pub fn dim(&self) -> usize {
        match self {
            Features::F16(_, d) | Features::F32(_, d) => *d,
        }
    }
    /// Number of rows.
    pub fn rows(&self) -> usize {
        match self {
            Features::F16(v, d) => v.len().checked_div(*d).unwrap_or(0),
            Features::F32(v, d) => v.len().checked_div(*d).unwrap_or(0),
        }
    }
    /// Copies row `i` into `out` as f32 (`out.len() == dim`).
    pub fn row_into(&self, i: usize, out: &mut [f32]) {
        use half::slice::HalfFloatSliceExt;
        match self {
            Features::F16(v, d) => v[i * d..(i + 1) * d].convert_to_f32_slice(out),
            Features::F32(v, d) => out.copy_from_slice(&v[i * d..(i + 1) * d]),
        }
    }
    /// Row `i` as a new f32 vector.
    pub fn row(&self, i: usize) -> Vec<f32> {
        let mut out = vec![0.0; self.dim()];
        self.row_into(i, &mut out);
        out
    }
    /// Dot product of row `i` with `q` (`q.len() == dim`), accumulated in f32.
    #[inline]
    pub fn dot_row(&self, i: usize, q: &[f32]) -> f32 {
        match self {
            Features::F16(v, d) => crate::kernels::dot_f16_f32(&v[i * d..(i + 1) * d], q),
            Features::F32(v, d) => crate::kernels::dot_f32(&v[i * d..(i + 1) * d], q),
        }
    }
}

/// Degree and label statistics of a loaded graph (for `kg info`).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Stats {
    /// Nodes.
    pub nodes: usize,
    /// Edges.
    pub edges: usize,
    /// Videos.
    pub videos: usize,
    /// Event nodes.
    pub events: usize,
    /// Scene nodes.
    pub scenes: usize,
    /// Max out-degree.
    pub max_out_degree: usize,
    /// Max in-degree.
    pub max_in_degree: usize,
    /// Mean out-degree.
    pub mean_out_degree: f64,
    /// Nodes without successors.
    pub sinks: usize,
    /// Nodes without predecessors.
    pub sources: usize,
    /// Out-degree histogram: index = degree (last bucket = that degree or more).
    pub out_degree_hist: Vec<usize>,
    /// Clip-length histogram in 1 s buckets from 0 s (last bucket = 30 s or more).
    pub clip_len_hist: Vec<usize>,
    /// Nodes with unknown clip times.
    pub clip_unknown: usize,
    /// Mean clip length over nodes with known times (s).
    pub clip_mean_s: f64,
}

/// A loaded, validated YE-KG (memory-mapped; features are zero-copy views into the file).
pub struct Kg {
    buf: Buffer,
    meta: HashMap<String, String>,
    n: usize,
    e: usize,
    text_dim: usize,
    video_dim: usize,
    dtype: FeatureDtype,
    r_label: Range,
    r_video: Range,
    r_order: Range,
    r_src: Range,
    r_tgt: Range,
    r_clip: Range,
    r_text_b: Range,
    r_text_o: Range,
    r_act_b: Range,
    r_act_o: Range,
    r_vid_b: Range,
    r_vid_o: Range,
    r_room_b: Range,
    r_room_o: Range,
    r_temb: Range,
    r_vfeat: Range,
    r_edges: Range,
    ivf: Option<(Range, Range, Range, usize)>,
    /// Optional int8 codes and scales of the IVF index.
    ivf_codes: Option<(Range, Range)>,
    /// CSR successors: succ_off[i]..succ_off[i+1] into succ (sorted ascending).
    succ_off: Vec<u32>,
    succ: Vec<u32>,
    in_deg: Vec<u32>,
    text_inv_norm: Vec<f32>,
}

impl std::fmt::Debug for Kg {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Kg")
            .field("nodes", &self.n)
            .field("edges", &self.e)
            .field("text_dim", &self.text_dim)
            .field("video_dim", &self.video_dim)
            .field("dtype", &self.dtype)
            .field("ivf", &self.ivf.map(|x| x.3))
            .finish()
    }
}

pub(super) fn dtype_name(d: Dtype) -> String {
    format!("{d:?}")
}

pub(super) fn meta_usize(meta: &HashMap<String, String>, k: &str) -> Result<usize> {
    let v = meta.get(k).ok_or_else(|| KgError::meta(k, "missing"))?;
    v.parse::<usize>()
        .map_err(|_| KgError::meta(k, format!("`{v}` is not a non-negative integer")))
}

pub(super) fn le_u32(b: &[u8], i: usize) -> u32 {
    u32::from_le_bytes([b[4 * i], b[4 * i + 1], b[4 * i + 2], b[4 * i + 3]])
}
pub(super) fn le_u64(b: &[u8], i: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[8 * i..8 * i + 8]);
    u64::from_le_bytes(a)
}
pub(super) fn le_f32(b: &[u8], i: usize) -> f32 {
    f32::from_bits(le_u32(b, i))
}

impl Kg {
    /// Memory-maps and validates the file at `path`.
    pub fn open(path: &Path) -> Result<Kg> {
        let file = File::open(path).map_err(|source| KgError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let len = file
            .metadata()
            .map_err(|source| KgError::Io {
                path: path.to_path_buf(),
                source,
            })?
            .len();
        if len == 0 {
            return Err(KgError::Container("file is empty".into()));
        }
        let mmap = map_file(&file).map_err(|source| KgError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Kg::from_buffer(Buffer::Mmap(mmap))
    }

    /// Validates a KG held in memory (copied into an 8-byte-aligned buffer).
    pub fn from_bytes(bytes: &[u8]) -> Result<Kg> {
        let mut v = vec![0u64; bytes.len().div_ceil(8)];
        bytemuck::cast_slice_mut::<u64, u8>(&mut v)[..bytes.len()].copy_from_slice(bytes);
        Kg::from_buffer(Buffer::Owned(v, bytes.len()))
    }

    fn from_buffer(buf: Buffer) -> Result<Kg> {
        let bytes = buf.bytes();
        let (hn, md) = safetensors::SafeTensors::read_metadata(bytes)
            .map_err(|e| KgError::Container(format!("{e:?}")))?;
        let data_start = 8 + hn;
        let meta: HashMap<String, String> = md.metadata().clone().unwrap_or_default();
        match meta.get("format") {
            Some(f) if f == FORMAT_NAME => {}
            Some(f) => {
                return Err(KgError::meta(
                    "format",
                    format!("`{f}`, expected `{FORMAT_NAME}`"),
                ));
            }
            None => return Err(KgError::meta("format", "missing (not a YE-KG file)")),
        }
        let version = meta_usize(&meta, "version")?;
        if version != FORMAT_VERSION as usize {
            return Err(KgError::meta(
                "version",
                format!("{version} is not supported (this reader reads {FORMAT_VERSION})"),
            ));
        }
        let n = meta_usize(&meta, "num_nodes")?;
        let e = meta_usize(&meta, "num_edges")?;
        let nv = meta_usize(&meta, "num_videos")?;
        let nr = meta_usize(&meta, "num_rooms")?;
        let text_dim = meta_usize(&meta, "text_dim")?;
        let video_dim = meta_usize(&meta, "video_dim")?;
        if text_dim == 0 || video_dim == 0 {
            return Err(KgError::meta("text_dim", "dimensions must be > 0"));
        }
        if n > u32::MAX as usize || e > u32::MAX as usize {
            return Err(KgError::meta("num_nodes", "count exceeds u32 range"));
        }
        let dtype = match meta.get("feature_dtype").map(String::as_str) {
            Some("F16") => FeatureDtype::F16,
            Some("F32") => FeatureDtype::F32,
            Some(x) => {
                return Err(KgError::meta(
                    "feature_dtype",
                    format!("`{x}`, expected F16 or F32"),
                ));
            }
            None => return Err(KgError::meta("feature_dtype", "missing")),
        };
        let expected_sum = meta
            .get("checksum")
            .ok_or_else(|| KgError::meta("checksum", "missing"))?
            .clone();

        let infos = md.tensors();
        let get = |name: &str, dt: Dtype, shape: &[usize]| -> Result<Range> {
            let info = infos
                .get(name)
                .ok_or_else(|| KgError::MissingTensor(name.to_string()))?;
            if info.dtype != dt {
                return Err(KgError::Dtype {
                    tensor: name.into(),
                    found: dtype_name(info.dtype),
                    expected: dtype_name(dt),
                });
            }
            if info.shape != shape {
                return Err(KgError::Shape {
                    tensor: name.into(),
                    found: info.shape.clone(),
                    expected: format!("{shape:?}"),
                });
            }
            let (s, t) = info.data_offsets;
            let r = Range {
                start: data_start + s,
                end: data_start + t,
            };
            let align = match dt {
                Dtype::U64 => 8,
                Dtype::U32 | Dtype::F32 => 4,
                Dtype::F16 => 2,
                _ => 1,
            };
            if r.end > r.start && !(bytes[r.start..].as_ptr() as usize).is_multiple_of(align) {
                return Err(KgError::Misaligned(name.into()));
            }
            Ok(r)
        };
        let blob = |name: &str| -> Result<Range> {
            let info = infos
                .get(name)
                .ok_or_else(|| KgError::MissingTensor(name.to_string()))?;
            let len = info.shape.first().copied().unwrap_or(0);
            if info.shape.len() != 1 {
                return Err(KgError::Shape {
                    tensor: name.into(),
                    found: info.shape.clone(),
                    expected: "[bytes]".into(),
                });
            }
            get(name, Dtype::U8, &[len])
        };
        let fdt = match dtype {
            FeatureDtype::F16 => Dtype::F16,
            FeatureDtype::F32 => Dtype::F32,
        };
        let mut kg = Kg {
            meta: HashMap::new(),
            n,
            e,
            text_dim,
            video_dim,
            dtype,
            r_label: get(names::LABEL, Dtype::U8, &[n])?,
            r_video: get(names::VIDEO, Dtype::U32, &[n])?,
            r_order: get(names::ORDER, Dtype::U32, &[n])?,
            r_src: get(names::SOURCE_ROOM, Dtype::U32, &[n])?,
            r_tgt: get(names::TARGET_ROOM, Dtype::U32, &[n])?,
            r_clip: get(names::CLIP, Dtype::F32, &[n, 2])?,
            r_text_b: blob(names::TEXT_BYTES)?,
            r_text_o: get(names::TEXT_OFFSETS, Dtype::U64, &[n + 1])?,
            r_act_b: blob(names::ACTION_BYTES)?,
            r_act_o: get(names::ACTION_OFFSETS, Dtype::U64, &[n + 1])?,
            r_vid_b: blob(names::VIDEOS_BYTES)?,
            r_vid_o: get(names::VIDEOS_OFFSETS, Dtype::U64, &[nv + 1])?,
            r_room_b: blob(names::ROOMS_BYTES)?,
            r_room_o: get(names::ROOMS_OFFSETS, Dtype::U64, &[nr + 1])?,
            r_temb: get(names::TEXT_EMB, fdt, &[n, text_dim])?,
            r_vfeat: get(names::VIDEO_FEAT, fdt, &[n, video_dim])?,
            r_edges: get(names::EDGES, Dtype::U32, &[e, 2])?,
            ivf: None,
            ivf_codes: None,
            succ_off: Vec::new(),
            succ: Vec::new(),
            in_deg: Vec::new(),
            text_inv_norm: Vec::new(),
            buf: Buffer::Owned(Vec::new(), 0),
        };
        if infos.contains_key(names::IVF_CENTROIDS) {
            let c = infos[names::IVF_CENTROIDS]
                .shape
                .first()
                .copied()
                .unwrap_or(0);
            if c == 0 {
                return Err(KgError::Shape {
                    tensor: names::IVF_CENTROIDS.into(),
                    found: infos[names::IVF_CENTROIDS].shape.clone(),
                    expected: "[lists >= 1, text_dim]".into(),
                });
            }
            kg.ivf = Some((
                get(names::IVF_CENTROIDS, Dtype::F32, &[c, text_dim])?,
                get(names::IVF_OFFSETS, Dtype::U32, &[c + 1])?,
                get(names::IVF_IDS, Dtype::U32, &[n])?,
                c,
            ));
            match (
                infos.contains_key(names::IVF_CODES),
                infos.contains_key(names::IVF_SCALES),
            ) {
                (true, true) => {
                    kg.ivf_codes = Some((
                        get(names::IVF_CODES, Dtype::I8, &[n, text_dim])?,
                        get(names::IVF_SCALES, Dtype::F32, &[n])?,
                    ));
                }
                (false, false) => {}
                (true, false) => return Err(KgError::MissingTensor(names::IVF_SCALES.into())),
                (false, true) => return Err(KgError::MissingTensor(names::IVF_CODES.into())),
            }
        }
        // one fused pass: checksum over all tensors (also unknown extra ones) + feature checks
        let scan = scan_tensors(
            infos.iter().map(|(k, info)| {
                let (s, t) = info.data_offsets;
                (k.as_str(), &bytes[data_start + s..data_start + t])
            }),
            dtype,
            text_dim,
            video_dim,
        );
        if scan.checksum != expected_sum {
            return Err(KgError::Checksum {
                expected: expected_sum,
                found: scan.checksum,
            });
        }
        kg.meta = meta;
        kg.buf = buf;
        kg.validate_values(nv, nr, scan)?;
        Ok(kg)
    }

    fn raw(&self, r: Range) -> &[u8] {
        &self.buf.bytes()[r.start..r.end]
    }

    fn validate_strings(
        &self,
        bname: &str,
        b: Range,
        oname: &str,
        o: Range,
        count: usize,
    ) -> Result<()> {
        let blob = self.raw(b);
        let s = std::str::from_utf8(blob).map_err(|err| {
            KgError::invalid(
                bname,
                err.valid_up_to(),
                "invalid UTF-8 at this byte offset",
            )
        })?;
        let off = self.raw(o);
        if le_u64(off, 0) != 0 {
            return Err(KgError::invalid(oname, 0, "first offset must be 0"));
        }
        let mut prev = 0u64;
        for i in 1..=count {
            let x = le_u64(off, i);
            if x < prev || x > blob.len() as u64 {
                return Err(KgError::invalid(
                    oname,
                    i,
                    format!("offset {x} not in [{prev}, {}]", blob.len()),
                ));
            }
            if !s.is_char_boundary(x as usize) {
                return Err(KgError::invalid(
                    oname,
                    i,
                    format!("offset {x} splits a UTF-8 character"),
                ));
            }
            prev = x;
        }
        if prev != blob.len() as u64 {
            return Err(KgError::invalid(
                oname,
                count,
                format!("last offset {prev} != blob length {}", blob.len()),
            ));
        }
        Ok(())
    }

    fn validate_values(&mut self, nv: usize, nr: usize, scan: TensorScan) -> Result<()> {
        let n = self.n;
        for (i, &l) in self.raw(self.r_label).iter().enumerate() {
            if l > 1 {
                return Err(KgError::invalid(
                    names::LABEL,
                    i,
                    format!("label code {l} (0 = Event, 1 = Scene)"),
                ));
            }
        }
        for (name, r, lim) in [
            (names::VIDEO, self.r_video, nv),
            (names::SOURCE_ROOM, self.r_src, nr),
            (names::TARGET_ROOM, self.r_tgt, nr),
        ] {
            let b = self.raw(r);
            for i in 0..n {
                let x = le_u32(b, i) as usize;
                if x >= lim {
                    return Err(KgError::invalid(
                        name,
                        i,
                        format!("index {x} >= table size {lim}"),
                    ));
                }
            }
        }
        let clip = self.raw(self.r_clip);
        for i in 0..2 * n {
            if !le_f32(clip, i).is_finite() {
                return Err(KgError::invalid(names::CLIP, i / 2, "non-finite clip time"));
            }
        }
        self.validate_strings(
            names::TEXT_BYTES,
            self.r_text_b,
            names::TEXT_OFFSETS,
            self.r_text_o,
            n,
        )?;
        self.validate_strings(
            names::ACTION_BYTES,
            self.r_act_b,
            names::ACTION_OFFSETS,
            self.r_act_o,
            n,
        )?;
        self.validate_strings(
            names::VIDEOS_BYTES,
            self.r_vid_b,
            names::VIDEOS_OFFSETS,
            self.r_vid_o,
            nv,
        )?;
        self.validate_strings(
            names::ROOMS_BYTES,
            self.r_room_b,
            names::ROOMS_OFFSETS,
            self.r_room_o,
            nr,
        )?;
        // edges -> CSR
        let eb = self.raw(self.r_edges);
        let mut out_deg = vec![0u32; n + 1];
        let mut in_deg = vec![0u32; n];
        for i in 0..self.e {
            let (a, b) = (le_u32(eb, 2 * i) as usize, le_u32(eb, 2 * i + 1) as usize);
            if a >= n || b >= n {
                return Err(KgError::invalid(
                    names::EDGES,
                    i,
                    format!("dangling edge ({a}, {b}): only {n} nodes"),
                ));
            }
            if a == b {
                return Err(KgError::invalid(
                    names::EDGES,
                    i,
                    format!("self loop on node {a}"),
                ));
            }
            out_deg[a + 1] += 1;
            in_deg[b] += 1;
        }
        for i in 0..n {
            out_deg[i + 1] += out_deg[i];
        }
        let mut fill = out_deg.clone();
        let mut succ = vec![0u32; self.e];
        for i in 0..self.e {
            let (a, b) = (le_u32(eb, 2 * i) as usize, le_u32(eb, 2 * i + 1));
            succ[fill[a] as usize] = b;
            fill[a] += 1;
        }
        for i in 0..n {
            succ[out_deg[i] as usize..out_deg[i + 1] as usize].sort_unstable();
        }
        self.succ_off = out_deg;
        self.succ = succ;
        self.in_deg = in_deg;
        // features: finite check and text inverse norms, found by the fused scan
        if let Some((row, col)) = scan.text_bad {
            return Err(KgError::invalid(
                names::TEXT_EMB,
                row,
                format!("non-finite value at column {col}"),
            ));
        }
        if let Some((row, col)) = scan.video_bad {
            return Err(KgError::invalid(
                names::VIDEO_FEAT,
                row,
                format!("non-finite value at column {col}"),
            ));
        }
        if scan.text_inv_norm.len() != n {
            return Err(KgError::invalid(names::TEXT_EMB, 0, "row count mismatch"));
        }
        self.text_inv_norm = scan.text_inv_norm;
        if let Some((rc, ro, ri, c)) = self.ivf {
            let cb = self.raw(rc);
            if let Some(i) = (0..c * self.text_dim).find(|&i| !le_f32(cb, i).is_finite()) {
                return Err(KgError::invalid(
                    names::IVF_CENTROIDS,
                    i / self.text_dim,
                    "non-finite centroid",
                ));
            }
            let ob = self.raw(ro);
            if le_u32(ob, 0) != 0 {
                return Err(KgError::invalid(
                    names::IVF_OFFSETS,
                    0,
                    "first offset must be 0",
                ));
            }
            for i in 1..=c {
                let (p, x) = (le_u32(ob, i - 1), le_u32(ob, i));
                if x < p || x as usize > n {
                    return Err(KgError::invalid(
                        names::IVF_OFFSETS,
                        i,
                        format!("offset {x} not in [{p}, {n}]"),
                    ));
                }
            }
            if le_u32(ob, c) as usize != n {
                return Err(KgError::invalid(
                    names::IVF_OFFSETS,
                    c,
                    "last offset must equal num_nodes",
                ));
            }
            let ib = self.raw(ri);
            let mut seen = vec![false; n];
            for i in 0..n {
                let x = le_u32(ib, i) as usize;
                if x >= n || seen[x] {
                    return Err(KgError::invalid(
                        names::IVF_IDS,
                        i,
                        format!("id {x} dangling or repeated (must be a permutation of 0..{n})"),
                    ));
                }
                seen[x] = true;
            }
            if let Some((_, rs)) = self.ivf_codes {
                let sb = self.raw(rs);
                if let Some(i) = (0..n).find(|&i| {
                    let x = le_f32(sb, i);
                    !x.is_finite() || x < 0.0
                }) {
                    return Err(KgError::invalid(
                        names::IVF_SCALES,
                        i,
                        "scale must be finite and >= 0",
                    ));
                }
            }
        }
        Ok(())
    }

    /// Number of nodes.
    pub fn num_nodes(&self) -> usize {
        self.n
    }
    /// Number of edges.
    pub fn num_edges(&self) -> usize {
        self.e
    }
    /// Text-embedding dimension.
    pub fn text_dim(&self) -> usize {
        self.text_dim
    }
    /// Video-feature dimension.
    pub fn video_dim(&self) -> usize {
        self.video_dim
    }
    /// Feature storage type.
    pub fn feature_dtype(&self) -> FeatureDtype {
        self.dtype
    }
    /// All `__metadata__` fields.
    pub fn metadata(&self) -> &HashMap<String, String> {
        &self.meta
    }
    /// True when the metadata marks the graph (or its features) as synthetic.
    pub fn is_synthetic(&self) -> bool {
        self.meta.get("synthetic").is_some_and(|v| v != "false")
    }
    /// The `video_encoder` metadata: the view encoder that made the video features.
    pub fn video_encoder(&self) -> Option<&str> {
        self.meta.get("video_encoder").map(String::as_str)
    }
    /// Refuses the graph unless its video features were made by the view encoder named `running`
    /// (the running encoder's name, e.g. `efficientnet-lite0`): fine retrieval compares the
    /// current view's feature with the graph's, which is meaningless across models. The error
    /// ([`KgError::VideoEncoderMismatch`]) names both; a graph without `video_encoder` metadata
    /// is refused as `(none recorded)`.
    pub fn check_video_encoder(&self, running: &str) -> Result<()> {
        match self.video_encoder() {
            Some(g) if g == running => Ok(()),
            other => Err(KgError::VideoEncoderMismatch {
                graph: other.unwrap_or("(none recorded)").to_owned(),
                running: running.to_owned(),
            }),
        }
    }
    /// Size of the mapped file in bytes.
    pub fn file_len(&self) -> usize {
        self.buf.bytes().len()
    }
    /// The whole file as mapped (for tools and benchmarks that re-run a load pass).
    pub fn file_bytes(&self) -> &[u8] {
        self.buf.bytes()
    }

    fn feats(&self, r: Range, dim: usize, name: &str) -> Result<Features<'_>> {
        let b = self.raw(r);
        Ok(match self.dtype {
            FeatureDtype::F16 => Features::F16(
                bytemuck::try_cast_slice(b).map_err(|_| KgError::Misaligned(name.into()))?,
                dim,
            ),
            FeatureDtype::F32 => Features::F32(
                bytemuck::try_cast_slice(b).map_err(|_| KgError::Misaligned(name.into()))?,
                dim,
            ),
        })
    }
    /// Text embeddings, `[N, text_dim]`.
    pub fn text_embeddings(&self) -> Result<Features<'_>> {
        self.feats(self.r_temb, self.text_dim, names::TEXT_EMB)
    }
    /// Video features, `[N, video_dim]`.
    pub fn video_features(&self) -> Result<Features<'_>> {
        self.feats(self.r_vfeat, self.video_dim, names::VIDEO_FEAT)
    }
    /// `1 / ||text_i||` (0 for a zero row), computed at load.
    pub fn text_inv_norms(&self) -> &[f32] {
        &self.text_inv_norm
    }
    /// Successors of `id` along directed edges, ascending.
    pub fn successors(&self, id: u32) -> &[u32] {
        let i = id as usize;
        if i >= self.n {
            return &[];
        }
        &self.succ[self.succ_off[i] as usize..self.succ_off[i + 1] as usize]
    }
    /// In-degree of `id`.
    pub fn in_degree(&self, id: u32) -> usize {
        self.in_deg.get(id as usize).map_or(0, |&x| x as usize)
    }
    /// All edges in file order.
    pub fn edges(&self) -> Vec<(u32, u32)> {
        let b = self.raw(self.r_edges);
        (0..self.e)
            .map(|i| (le_u32(b, 2 * i), le_u32(b, 2 * i + 1)))
            .collect()
    }
    fn string(&self, b: Range, o: Range, i: usize) -> &str {
        let off = self.raw(o);
        let (s, t) = (le_u64(off, i) as usize, le_u64(off, i + 1) as usize);
        // validated at load: in range and on char boundaries
        std::str::from_utf8(&self.raw(b)[s..t]).unwrap_or("")
    }
    /// Label of node `id` (`id < num_nodes`).
    pub fn label(&self, id: u32) -> Label {
        if self.raw(self.r_label)[id as usize] == 0 {
            Label::Event
        } else {
            Label::Scene
        }
    }
    /// Description text of node `id`.
    pub fn text(&self, id: u32) -> &str {
        self.string(self.r_text_b, self.r_text_o, id as usize)
    }
    /// Action phrase of node `id`.
    pub fn action(&self, id: u32) -> &str {
        self.string(self.r_act_b, self.r_act_o, id as usize)
    }
    /// Source room of node `id`.
    pub fn source_room(&self, id: u32) -> &str {
        let r = le_u32(self.raw(self.r_src), id as usize) as usize;
        self.string(self.r_room_b, self.r_room_o, r)
    }
    /// Target room of node `id`.
    pub fn target_room(&self, id: u32) -> &str {
        let r = le_u32(self.raw(self.r_tgt), id as usize) as usize;
        self.string(self.r_room_b, self.r_room_o, r)
    }
    /// Video id of node `id`.
    pub fn video(&self, id: u32) -> &str {
        let r = le_u32(self.raw(self.r_video), id as usize) as usize;
        self.string(self.r_vid_b, self.r_vid_o, r)
    }
    /// Order of node `id` in its video.
    pub fn order(&self, id: u32) -> u32 {
        le_u32(self.raw(self.r_order), id as usize)
    }
    /// Clip start/end seconds of node `id`, if known.
    pub fn clip_s(&self, id: u32) -> Option<(f32, f32)> {
        let b = self.raw(self.r_clip);
        let (s, t) = (le_f32(b, 2 * id as usize), le_f32(b, 2 * id as usize + 1));
        (s >= 0.0 && t >= s).then_some((s, t))
    }
    /// The IVF index stored in the file, if any.
    pub fn ivf(&self) -> Option<crate::ivf::IvfView<'_>> {
        let (rc, ro, ri, c) = self.ivf?;
        Some(crate::ivf::IvfView {
            centroids: bytemuck::try_cast_slice(self.raw(rc)).ok()?,
            offsets: bytemuck::try_cast_slice(self.raw(ro)).ok()?,
            ids: bytemuck::try_cast_slice(self.raw(ri)).ok()?,
            lists: c,
            dim: self.text_dim,
            codes: self.ivf_codes.and_then(|(rc, rs)| {
                Some((
                    bytemuck::try_cast_slice(self.raw(rc)).ok()?,
                    bytemuck::try_cast_slice(self.raw(rs)).ok()?,
                ))
            }),
        })
    }
    /// Counts, label mix, degree statistics and clip-length histogram.
    pub fn stats(&self) -> Stats {
        let n = self.n;
        let events = (0..n as u32)
            .filter(|&i| self.label(i) == Label::Event)
            .count();
        let mut max_out = 0;
        let mut hist = vec![0usize; 5];
        let mut sinks = 0;
        for i in 0..n as u32 {
            let d = self.successors(i).len();
            max_out = max_out.max(d);
            hist[d.min(4)] += 1;
            if d == 0 {
                sinks += 1;
            }
        }
        let mut clip_hist = vec![0usize; 31];
        let (mut unknown, mut sum, mut known) = (0, 0.0f64, 0usize);
        for i in 0..n as u32 {
            match self.clip_s(i) {
                Some((s, t)) => {
                    let l = (t - s) as f64;
                    clip_hist[(l.floor() as usize).min(30)] += 1;
                    sum += l;
                    known += 1;
                }
                None => unknown += 1,
            }
        }
        Stats {
            nodes: n,
            edges: self.e,
            videos: meta_usize(&self.meta, "num_videos").unwrap_or(0),
            events,
            scenes: n - events,
            max_out_degree: max_out,
            max_in_degree: self.in_deg.iter().copied().max().unwrap_or(0) as usize,
            mean_out_degree: if n > 0 { self.e as f64 / n as f64 } else { 0.0 },
            sinks,
            sources: self.in_deg.iter().filter(|&&d| d == 0).count(),
            out_degree_hist: hist,
            clip_len_hist: clip_hist,
            clip_unknown: unknown,
            clip_mean_s: if known > 0 { sum / known as f64 } else { 0.0 },
        }
    }
}

/// Memory-maps a file read-only.
#[allow(unsafe_code)]
pub(super) fn map_file(file: &File) -> std::io::Result<memmap2::Mmap> {
    // SAFETY: the map is read-only and private to this process. Like every mmap reader we
    // rely on the file not being truncated or rewritten while mapped; `write_kg` never
    // rewrites in place (it writes a temp file and renames it over), so a KG being rebuilt
    // does not change an open map. All contents are validated before use.
    let m = unsafe { memmap2::MmapOptions::new().map(file) }?;
    // Loading reads every page once, front to back (the fused checksum pass): ask for the
    // whole file up front so a cold load streams it with large asynchronous reads instead
    // of one 128 KiB readahead window per fault. Advisory only; errors are ignored.
    let _ = m.advise(memmap2::Advice::WillNeed);
    Ok(m)
}

/// Converts a safetensors tensor view to f32 values (F16, F32 or F64 accepted).
pub fn view_to_f32(view: &TensorView<'_>) -> Option<Vec<f32>> {
    let d = view.data();
    match view.dtype() {
        Dtype::F32 => Some(
            d.chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
        ),
        Dtype::F16 => Some(
            d.chunks_exact(2)
                .map(|c| f16::from_le_bytes([c[0], c[1]]).to_f32())
                .collect(),
        ),
        Dtype::F64 => Some(
            d.chunks_exact(8)
                .map(|c| {
                    let mut a = [0u8; 8];
                    a.copy_from_slice(c);
                    f64::from_le_bytes(a) as f32
                })
                .collect(),
        ),
        _ => None,
    }
}
