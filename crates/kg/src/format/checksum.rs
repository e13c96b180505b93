//! The tensor checksum (xxh3-64), the loader's fused hash + value scan, and resealing.

use half::f16;

use super::*;
use crate::error::{KgError, Result};

/// xxh3-64 over the tensors' data bytes, tensors taken in ascending (byte-wise) name order.
/// Formatted `xxh3_64:<16 lowercase hex digits>`.
pub fn checksum<'a>(tensors: impl IntoIterator<Item = (&'a str, &'a [u8])>) -> String {
    let mut v: Vec<(&str, &[u8])> = tensors.into_iter().collect();
    v.sort_by(|a, b| a.0.as_bytes().cmp(b.0.as_bytes()));
    let mut h = Xxh3Stream::new();
    for (_, bytes) in v {
        h.update(bytes);
    }
    format!("xxh3_64:{:016x}", h.digest())
}

/// Streaming XXH3-64 (seed 0): `twox-hash`, which selects its AVX2 kernel at run time
/// (`xxhash-rust` picks SSE2 at compile time unless built with `-C target-feature=+avx2`;
/// both give the same digest, checked by a unit test).
pub(super) struct Xxh3Stream(twox_hash::XxHash3_64);

impl Xxh3Stream {
    fn new() -> Self {
        Xxh3Stream(twox_hash::XxHash3_64::with_seed(0))
    }
    #[inline]
    fn update(&mut self, b: &[u8]) {
        std::hash::Hasher::write(&mut self.0, b);
    }
    fn digest(&self) -> u64 {
        std::hash::Hasher::finish(&self.0)
    }
}

/// XXH3-64 with `xxhash-rust` (compile-time SSE2), as [`checksum`] formats it: the
/// cross-check of the run-time-dispatched hasher and the benchmark's baseline.
pub fn checksum_xxhash_rust<'a>(tensors: impl IntoIterator<Item = (&'a str, &'a [u8])>) -> String {
    let mut v: Vec<(&str, &[u8])> = tensors.into_iter().collect();
    v.sort_by(|a, b| a.0.as_bytes().cmp(b.0.as_bytes()));
    let mut h = xxhash_rust::xxh3::Xxh3::new();
    for (_, bytes) in v {
        h.update(bytes);
    }
    format!("xxh3_64:{:016x}", h.digest())
}

/// What one pass over a file's tensors found ([`scan_tensors`]).
#[derive(Debug, Clone)]
pub struct TensorScan {
    /// The checksum, formatted as in the metadata (`xxh3_64:<hex>`).
    pub checksum: String,
    /// `1 / ||text_i||` per node (0 for a zero row); empty when `text.embedding` is absent.
    pub text_inv_norm: Vec<f32>,
    /// First non-finite text-embedding value: (row, column).
    pub text_bad: Option<(usize, usize)>,
    /// First non-finite video-feature value: (row, column).
    pub video_bad: Option<(usize, usize)>,
}

/// Bytes hashed per step of the fused pass: small enough that a chunk is still in L2 when
/// its rows are checked right after hashing, large enough that the loop overhead is nil.
pub(super) const SCAN_CHUNK: usize = 64 * 1024;

/// The load-time pass over the tensors, fused so that every page is read once: tensors in
/// ascending name order are hashed (xxh3-64) in chunks of 64 KiB, and each chunk of
/// `text.embedding` / `video.feature` is checked while it is in cache (the f16 NaN/Inf test
/// is a bitmask over u64 words; text rows also get their squared norms, whose finiteness is
/// the NaN/Inf test for f16 rows). `tensors` are (name, bytes); `dtype`, `text_dim` and
/// `video_dim` describe the two feature tensors (rows must already have the right length).
pub fn scan_tensors<'a>(
    tensors: impl IntoIterator<Item = (&'a str, &'a [u8])>,
    dtype: FeatureDtype,
    text_dim: usize,
    video_dim: usize,
) -> TensorScan {
    let mut v: Vec<(&str, &[u8])> = tensors.into_iter().collect();
    v.sort_by(|a, b| a.0.as_bytes().cmp(b.0.as_bytes()));
    let esize = match dtype {
        FeatureDtype::F16 => 2,
        FeatureDtype::F32 => 4,
    };
    let mut h = Xxh3Stream::new();
    let mut out = TensorScan {
        checksum: String::new(),
        text_inv_norm: Vec::new(),
        text_bad: None,
        video_bad: None,
    };
    for (name, bytes) in v {
        let dim = match name {
            names::TEXT_EMB => text_dim,
            names::VIDEO_FEAT => video_dim,
            _ => 0,
        };
        let row_bytes = dim * esize;
        if dim == 0 || !bytes.len().is_multiple_of(row_bytes) {
            h.update(bytes);
            continue;
        }
        let text = name == names::TEXT_EMB;
        if text {
            out.text_inv_norm = Vec::with_capacity(bytes.len() / row_bytes);
        }
        let rows_per_chunk = (SCAN_CHUNK / row_bytes).max(1);
        for (ci, chunk) in bytes.chunks(rows_per_chunk * row_bytes).enumerate() {
            h.update(chunk);
            let row0 = ci * rows_per_chunk;
            if text {
                for (j, row) in chunk.chunks_exact(row_bytes).enumerate() {
                    let (inv, bad) = inv_norm_row(row, dtype);
                    if let Some(col) = bad
                        && out.text_bad.is_none()
                    {
                        out.text_bad = Some((row0 + j, col));
                    }
                    out.text_inv_norm.push(inv);
                }
            } else if out.video_bad.is_none()
                && let Some(i) = first_bad_value(chunk, dtype)
            {
                out.video_bad = Some((row0 + i / dim, i % dim));
            }
        }
    }
    out.checksum = format!("xxh3_64:{:016x}", h.digest());
    out
}

/// Index of the first non-finite value of a little-endian f16/f32 byte slice.
pub(super) fn first_bad_value(b: &[u8], dtype: FeatureDtype) -> Option<usize> {
    match dtype {
        FeatureDtype::F16 => match bytemuck::try_cast_slice::<u8, u16>(b) {
            Ok(bits) => (crate::kernels::any_non_finite_f16(bits))
                .then(|| bits.iter().position(|&x| x & 0x7c00 == 0x7c00).unwrap_or(0)),
            Err(_) => b
                .chunks_exact(2)
                .position(|c| u16::from_le_bytes([c[0], c[1]]) & 0x7c00 == 0x7c00),
        },
        FeatureDtype::F32 => b
            .chunks_exact(4)
            .position(|c| !f32::from_le_bytes([c[0], c[1], c[2], c[3]]).is_finite()),
    }
}

/// `1 / ||row||` (0 for a zero row) and the column of the first non-finite value.
pub(super) fn inv_norm_row(row: &[u8], dtype: FeatureDtype) -> (f32, Option<usize>) {
    let ss = match (dtype, bytemuck::try_cast_slice::<u8, u16>(row)) {
        (FeatureDtype::F16, Ok(bits)) => {
            crate::kernels::sumsq_f16(bytemuck::cast_slice::<u16, f16>(bits))
        }
        (FeatureDtype::F32, _) if bytemuck::try_cast_slice::<u8, f32>(row).is_ok() => {
            let v: &[f32] = bytemuck::cast_slice(row);
            crate::kernels::dot_f32(v, v)
        }
        _ => f32::NAN, // misaligned (rejected before the scan); take the slow path below
    };
    if ss.is_finite() {
        return (if ss > 0.0 { 1.0 / ss.sqrt() } else { 0.0 }, None);
    }
    // slow path: locate a non-finite value, or (f32 rows only) recompute an overflowing
    // sum of squares in f64
    let vals: Vec<f32> = match dtype {
        FeatureDtype::F16 => row
            .chunks_exact(2)
            .map(|c| f16::from_le_bytes([c[0], c[1]]).to_f32())
            .collect(),
        FeatureDtype::F32 => row
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect(),
    };
    if let Some(col) = vals.iter().position(|x| !x.is_finite()) {
        return (0.0, Some(col));
    }
    let ss: f64 = vals.iter().map(|&x| f64::from(x) * f64::from(x)).sum();
    (
        if ss > 0.0 {
            (1.0 / ss.sqrt()) as f32
        } else {
            0.0
        },
        None,
    )
}

/// The (name, data bytes) of every tensor of a safetensors file, in header order.
pub fn tensor_slices(bytes: &[u8]) -> Result<Vec<(String, &[u8])>> {
    let (hn, md) = safetensors::SafeTensors::read_metadata(bytes)
        .map_err(|e| KgError::Container(format!("{e:?}")))?;
    let start = 8 + hn;
    md.tensors()
        .into_iter()
        .map(|(k, info)| {
            let (s, t) = info.data_offsets;
            bytes
                .get(start + s..start + t)
                .map(|b| (k, b))
                .ok_or_else(|| KgError::Container("tensor past the end of the file".into()))
        })
        .collect()
}

/// Recomputes the checksum of a safetensors file and rewrites its `__metadata__.checksum`
/// (tensors unchanged). For tools that edit a KG's tensors, and for fuzzing the validation
/// behind the checksum. Errors only when the container itself cannot be parsed.
pub fn reseal(bytes: &[u8]) -> Result<Vec<u8>> {
    let st = safetensors::SafeTensors::deserialize(bytes)
        .map_err(|e| KgError::Container(format!("{e:?}")))?;
    let (_, md) = safetensors::SafeTensors::read_metadata(bytes)
        .map_err(|e| KgError::Container(format!("{e:?}")))?;
    let mut meta = md.metadata().clone().unwrap_or_default();
    let tensors = st.tensors();
    let sum = checksum(tensors.iter().map(|(k, v)| (k.as_str(), v.data())));
    meta.insert("checksum".into(), sum);
    safetensors::serialize(tensors, Some(meta)).map_err(|e| KgError::Container(e.to_string()))
}
