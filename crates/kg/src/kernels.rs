//! Dot-product kernels written so that the compiler vectorises them (no `unsafe`).

use half::f16;
use half::slice::HalfFloatSliceExt;

use crate::format::Features;

const LANES: usize = 16;

/// `sum(a[i] * b[i])` in f32 with 16 independent accumulators (vectorises on SSE2/AVX).
#[inline]
pub fn dot_f32(a: &[f32], b: &[f32]) -> f32 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0f32; LANES];
    let ca = a.chunks_exact(LANES);
    let cb = b.chunks_exact(LANES);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..LANES {
            acc[k] += x[k] * y[k];
        }
    }
    let mut tail = 0f32;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    // fixed-order pairwise reduction: deterministic
    let mut w = LANES;
    while w > 1 {
        w /= 2;
        for k in 0..w {
            acc[k] += acc[k + w];
        }
    }
    acc[0] + tail
}

/// Dot product of an f16 row with an f32 query: the row is widened in blocks of 64 with the
/// hardware conversion `half` selects at run time (F16C where present), then [`dot_f32`].
/// Blocks are summed in order, so the result is deterministic.
#[inline]
pub fn dot_f16_f32(a: &[f16], q: &[f32]) -> f32 {
    const B: usize = 64;
    let n = a.len().min(q.len());
    let mut buf = [0f32; B];
    let mut s = 0f32;
    let mut i = 0;
    while i < n {
        let m = (n - i).min(B);
        a[i..i + m].convert_to_f32_slice(&mut buf[..m]);
        s += dot_f32(&buf[..m], &q[i..i + m]);
        i += m;
    }
    s
}

/// Index of the first NaN or infinite value, if any.
pub fn first_non_finite(f: Features<'_>) -> Option<usize> {
    match f {
        Features::F16(v, _) => {
            let bits: &[u16] = bytemuck::cast_slice(v);
            // exponent all ones = inf or NaN; check in blocks (vectorises), locate on hit
            for (bi, blk) in bits.chunks(4096).enumerate() {
                let bad = blk
                    .iter()
                    .fold(false, |acc, &b| acc | (b & 0x7c00 == 0x7c00));
                if bad {
                    let j = blk.iter().position(|&b| b & 0x7c00 == 0x7c00).unwrap_or(0);
                    return Some(bi * 4096 + j);
                }
            }
            None
        }
        Features::F32(v, _) => v.iter().position(|x| !x.is_finite()),
    }
}
