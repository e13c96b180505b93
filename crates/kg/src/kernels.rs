//! Dot-product kernels. Portable versions are written so that the compiler vectorises them;
//! on x86-64 an AVX2 + FMA (+ F16C for half rows) version is selected at run time
//! (`is_x86_feature_detected!`, cached by std). The only `unsafe` of the crate besides the
//! mmap lives in [`x86`]: unaligned vector loads from slices whose bounds are checked by
//! `chunks_exact`, and calls into `#[target_feature]` functions after the feature check.

use half::f16;
use half::slice::HalfFloatSliceExt;

use crate::format::Features;

const LANES: usize = 16;

/// `sum(a[i] * b[i])` in f32 (AVX2/FMA when available, else the portable version).
#[inline]
pub fn dot_f32(a: &[f32], b: &[f32]) -> f32 {
    #[cfg(target_arch = "x86_64")]
    if x86::has_avx2_fma() {
        return x86::dot_f32(a, b);
    }
    dot_f32_portable(a, b)
}

/// Portable `dot_f32` with 16 independent accumulators (vectorises on SSE2) and a
/// fixed-order reduction.
#[inline]
pub fn dot_f32_portable(a: &[f32], b: &[f32]) -> f32 {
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
    #[cfg(target_arch = "x86_64")]
    if x86::has_avx2_fma_f16c() {
        return x86::dot_f16_f32(bytemuck::cast_slice(a), q);
    }
    dot_f16_f32_portable(a, q)
}

/// Portable `dot_f16_f32`.
#[inline]
pub fn dot_f16_f32_portable(a: &[f16], q: &[f32]) -> f32 {
    const B: usize = 64;
    let n = a.len().min(q.len());
    let mut buf = [0f32; B];
    let mut s = 0f32;
    let mut i = 0;
    while i < n {
        let m = (n - i).min(B);
        a[i..i + m].convert_to_f32_slice(&mut buf[..m]);
        s += dot_f32_portable(&buf[..m], &q[i..i + m]);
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

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod x86 {
    use std::arch::x86_64::*;

    pub fn has_avx2_fma() -> bool {
        is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")
    }
    pub fn has_avx2_fma_f16c() -> bool {
        has_avx2_fma() && is_x86_feature_detected!("f16c")
    }

    #[target_feature(enable = "avx2,fma")]
    fn hsum(v: __m256) -> f32 {
        let lo = _mm256_castps256_ps128(v);
        let hi = _mm256_extractf128_ps(v, 1);
        let s = _mm_add_ps(lo, hi);
        let s = _mm_add_ps(s, _mm_movehl_ps(s, s));
        let s = _mm_add_ss(s, _mm_shuffle_ps(s, s, 1));
        _mm_cvtss_f32(s)
    }

    #[target_feature(enable = "avx2,fma")]
    fn dot_f32_impl(a: &[f32], b: &[f32]) -> f32 {
        let n = a.len().min(b.len());
        let (a, b) = (&a[..n], &b[..n]);
        let mut acc = [_mm256_setzero_ps(); 4];
        let ca = a.chunks_exact(32);
        let cb = b.chunks_exact(32);
        let (ra, rb) = (ca.remainder(), cb.remainder());
        for (x, y) in ca.zip(cb) {
            for (k, acc) in acc.iter_mut().enumerate() {
                // SAFETY: x and y have exactly 32 elements; k * 8 + 8 <= 32.
                let (vx, vy) = unsafe {
                    (
                        _mm256_loadu_ps(x.as_ptr().add(k * 8)),
                        _mm256_loadu_ps(y.as_ptr().add(k * 8)),
                    )
                };
                *acc = _mm256_fmadd_ps(vx, vy, *acc);
            }
        }
        let v = _mm256_add_ps(_mm256_add_ps(acc[0], acc[1]), _mm256_add_ps(acc[2], acc[3]));
        let mut s = hsum(v);
        for (x, y) in ra.iter().zip(rb) {
            s += x * y;
        }
        s
    }

    #[target_feature(enable = "avx2,fma,f16c")]
    fn dot_f16_impl(a: &[u16], b: &[f32]) -> f32 {
        let n = a.len().min(b.len());
        let (a, b) = (&a[..n], &b[..n]);
        let mut acc = [_mm256_setzero_ps(); 4];
        let ca = a.chunks_exact(32);
        let cb = b.chunks_exact(32);
        let (ra, rb) = (ca.remainder(), cb.remainder());
        for (x, y) in ca.zip(cb) {
            for (k, acc) in acc.iter_mut().enumerate() {
                // SAFETY: x has 32 u16 and y 32 f32; the loads read x[k*8..k*8+8] (16 bytes)
                // and y[k*8..k*8+8].
                let (h, vy) = unsafe {
                    (
                        _mm_loadu_si128(x.as_ptr().add(k * 8) as *const __m128i),
                        _mm256_loadu_ps(y.as_ptr().add(k * 8)),
                    )
                };
                *acc = _mm256_fmadd_ps(_mm256_cvtph_ps(h), vy, *acc);
            }
        }
        let v = _mm256_add_ps(_mm256_add_ps(acc[0], acc[1]), _mm256_add_ps(acc[2], acc[3]));
        let mut s = hsum(v);
        for (x, y) in ra.iter().zip(rb) {
            s += half::f16::from_bits(*x).to_f32() * y;
        }
        s
    }

    #[inline]
    pub fn dot_f32(a: &[f32], b: &[f32]) -> f32 {
        // SAFETY: callers checked `has_avx2_fma()`.
        unsafe { dot_f32_impl(a, b) }
    }

    #[inline]
    pub fn dot_f16_f32(a: &[u16], b: &[f32]) -> f32 {
        // SAFETY: callers checked `has_avx2_fma_f16c()`.
        unsafe { dot_f16_impl(a, b) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simd_and_portable_kernels_agree() {
        let mut r = crate::rng::Rng::new(3);
        for n in [0usize, 1, 7, 31, 32, 33, 64, 384, 385, 768] {
            let a: Vec<f32> = (0..n).map(|_| r.normal()).collect();
            let b: Vec<f32> = (0..n).map(|_| r.normal()).collect();
            let h: Vec<f16> = a.iter().map(|x| f16::from_f32(*x)).collect();
            let exact: f64 = a.iter().zip(&b).map(|(x, y)| *x as f64 * *y as f64).sum();
            let exact_h: f64 = h.iter().zip(&b).map(|(x, y)| x.to_f64() * *y as f64).sum();
            assert!((dot_f32(&a, &b) as f64 - exact).abs() < 1e-3, "n={n}");
            assert!(
                (dot_f32_portable(&a, &b) as f64 - exact).abs() < 1e-3,
                "n={n}"
            );
            assert!((dot_f16_f32(&h, &b) as f64 - exact_h).abs() < 1e-3, "n={n}");
            assert!(
                (dot_f16_f32_portable(&h, &b) as f64 - exact_h).abs() < 1e-3,
                "n={n}"
            );
        }
    }
}
