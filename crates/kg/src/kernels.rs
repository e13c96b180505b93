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

/// `sum(a[i]^2)` of an f16 row, accumulated in f32 (AVX2/FMA/F16C when available). The
/// result is finite exactly when every value is finite (an f16 square is at most 4.3e9).
#[inline]
pub fn sumsq_f16(a: &[f16]) -> f32 {
    #[cfg(target_arch = "x86_64")]
    if x86::has_avx2_fma_f16c() {
        return x86::sumsq_f16(bytemuck::cast_slice(a));
    }
    const B: usize = 64;
    let mut buf = [0f32; B];
    let mut s = 0f32;
    for c in a.chunks(B) {
        c.convert_to_f32_slice(&mut buf[..c.len()]);
        s += dot_f32_portable(&buf[..c.len()], &buf[..c.len()]);
    }
    s
}

/// True when some f16 value (given as raw bits) is NaN or infinite (exponent bits all ones).
///
/// AVX2: `(v & 0x7c00) == 0x7c00` on 16 halves per instruction, OR-accumulated, one test at
/// the end. Portable: a word-parallel bit test over `u64` words (4 halves each):
/// `((w & 0x7c00..) + 0x0400..) & 0x8000..` sets a lane's top bit exactly when its exponent
/// field is all ones (no carry can cross lanes).
#[inline]
pub fn any_non_finite_f16(bits: &[u16]) -> bool {
    #[cfg(target_arch = "x86_64")]
    if x86::has_avx2() {
        return x86::any_non_finite_f16(bits);
    }
    any_non_finite_f16_portable(bits)
}

/// Portable [`any_non_finite_f16`] (the u64-word bit test).
#[inline]
pub fn any_non_finite_f16_portable(bits: &[u16]) -> bool {
    const EXP: u64 = 0x7c00_7c00_7c00_7c00;
    const ONE: u64 = 0x0400_0400_0400_0400;
    const TOP: u64 = 0x8000_8000_8000_8000;
    let (pre, words, post) = bytemuck::pod_align_to::<u16, u64>(bits);
    let edge = pre.iter().chain(post).any(|&b| b & 0x7c00 == 0x7c00);
    let mut acc = 0u64;
    for &w in words {
        acc |= ((w & EXP) + ONE) & TOP;
    }
    edge || acc != 0
}

/// True when some f32 value is NaN or infinite (exponent bits all ones).
#[inline]
pub fn any_non_finite_f32(v: &[f32]) -> bool {
    let bits: &[u32] = bytemuck::cast_slice(v);
    bits.iter().fold(0u32, |acc, &b| {
        acc | (((b & 0x7f80_0000) + 0x0080_0000) & 0x8000_0000)
    }) != 0
}

/// Index of the first NaN or infinite value, if any.
pub fn first_non_finite(f: Features<'_>) -> Option<usize> {
    const BLOCK: usize = 4096;
    match f {
        Features::F16(v, _) => {
            let bits: &[u16] = bytemuck::cast_slice(v);
            for (bi, blk) in bits.chunks(BLOCK).enumerate() {
                if any_non_finite_f16(blk) {
                    let j = blk.iter().position(|&b| b & 0x7c00 == 0x7c00).unwrap_or(0);
                    return Some(bi * BLOCK + j);
                }
            }
            None
        }
        Features::F32(v, _) => {
            for (bi, blk) in v.chunks(BLOCK).enumerate() {
                if any_non_finite_f32(blk) {
                    let j = blk.iter().position(|x| !x.is_finite()).unwrap_or(0);
                    return Some(bi * BLOCK + j);
                }
            }
            None
        }
    }
}

/// `sum(a[i] * b[i])` of two int8 vectors in exact i32 arithmetic (AVX2 when available).
/// `b` must lie in `[-127, 127]` (the AVX2 path negates it); `a` may use the full range.
#[inline]
pub fn dot_i8(a: &[i8], b: &[i8]) -> i32 {
    #[cfg(target_arch = "x86_64")]
    if x86::has_avx2() {
        return x86::dot_i8(a, b);
    }
    dot_i8_portable(a, b)
}

/// Portable `dot_i8`.
#[inline]
pub fn dot_i8_portable(a: &[i8], b: &[i8]) -> i32 {
    a.iter()
        .zip(b)
        .fold(0i32, |s, (&x, &y)| s + i32::from(x) * i32::from(y))
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod x86 {
    use std::arch::x86_64::*;

    pub fn has_avx2() -> bool {
        is_x86_feature_detected!("avx2")
    }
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

    #[target_feature(enable = "avx2,fma,f16c")]
    fn sumsq_f16_impl(a: &[u16]) -> f32 {
        let mut acc = [_mm256_setzero_ps(); 4];
        let ca = a.chunks_exact(32);
        let ra = ca.remainder();
        for x in ca {
            for (k, acc) in acc.iter_mut().enumerate() {
                // SAFETY: x has 32 u16; the load reads x[k*8..k*8+8] (16 bytes).
                let h = unsafe { _mm_loadu_si128(x.as_ptr().add(k * 8) as *const __m128i) };
                let v = _mm256_cvtph_ps(h);
                *acc = _mm256_fmadd_ps(v, v, *acc);
            }
        }
        let v = _mm256_add_ps(_mm256_add_ps(acc[0], acc[1]), _mm256_add_ps(acc[2], acc[3]));
        let mut s = hsum(v);
        for x in ra {
            let f = half::f16::from_bits(*x).to_f32();
            s += f * f;
        }
        s
    }

    #[target_feature(enable = "avx2")]
    fn dot_i8_impl(a: &[i8], b: &[i8]) -> i32 {
        let n = a.len().min(b.len());
        let (a, b) = (&a[..n], &b[..n]);
        let ones = _mm256_set1_epi16(1);
        let mut acc = _mm256_setzero_si256();
        let ca = a.chunks_exact(32);
        let cb = b.chunks_exact(32);
        let (ra, rb) = (ca.remainder(), cb.remainder());
        for (x, y) in ca.zip(cb) {
            // SAFETY: x and y have exactly 32 bytes each.
            let (va, vb) = unsafe {
                (
                    _mm256_loadu_si256(x.as_ptr() as *const __m256i),
                    _mm256_loadu_si256(y.as_ptr() as *const __m256i),
                )
            };
            // |a| as u8 times sign(a)*b as i8: pairs sum to at most 2*128*127 < 2^15
            let ua = _mm256_sign_epi8(va, va);
            let sb = _mm256_sign_epi8(vb, va);
            let p = _mm256_maddubs_epi16(ua, sb);
            acc = _mm256_add_epi32(acc, _mm256_madd_epi16(p, ones));
        }
        let lo = _mm256_castsi256_si128(acc);
        let hi = _mm256_extracti128_si256(acc, 1);
        let s = _mm_add_epi32(lo, hi);
        let s = _mm_add_epi32(s, _mm_shuffle_epi32(s, 0b01_00_11_10));
        let s = _mm_add_epi32(s, _mm_shuffle_epi32(s, 0b10_11_00_01));
        let mut t = _mm_cvtsi128_si32(s);
        for (x, y) in ra.iter().zip(rb) {
            t += i32::from(*x) * i32::from(*y);
        }
        t
    }

    #[target_feature(enable = "avx2")]
    fn any_non_finite_f16_impl(bits: &[u16]) -> bool {
        let mask = _mm256_set1_epi16(0x7c00);
        let mut acc = _mm256_setzero_si256();
        let c = bits.chunks_exact(64);
        let r = c.remainder();
        for x in c {
            for k in 0..4 {
                // SAFETY: x has 64 u16; the load reads x[k*16..k*16+16] (32 bytes).
                let v = unsafe { _mm256_loadu_si256(x.as_ptr().add(k * 16) as *const __m256i) };
                acc = _mm256_or_si256(acc, _mm256_cmpeq_epi16(_mm256_and_si256(v, mask), mask));
            }
        }
        _mm256_testz_si256(acc, acc) == 0 || r.iter().any(|&b| b & 0x7c00 == 0x7c00)
    }

    #[inline]
    pub fn any_non_finite_f16(bits: &[u16]) -> bool {
        // SAFETY: callers checked `has_avx2()`.
        unsafe { any_non_finite_f16_impl(bits) }
    }

    #[inline]
    pub fn sumsq_f16(a: &[u16]) -> f32 {
        // SAFETY: callers checked `has_avx2_fma_f16c()`.
        unsafe { sumsq_f16_impl(a) }
    }

    #[inline]
    pub fn dot_i8(a: &[i8], b: &[i8]) -> i32 {
        // SAFETY: callers checked `has_avx2()`.
        unsafe { dot_i8_impl(a, b) }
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
    fn int8_dot_and_non_finite_checks() {
        let mut r = crate::rng::Rng::new(5);
        for n in [0usize, 1, 31, 32, 33, 64, 384, 385] {
            let a: Vec<i8> = (0..n).map(|_| (r.below(256) as i32 - 128) as i8).collect();
            let b: Vec<i8> = (0..n).map(|_| (r.below(255) as i32 - 127) as i8).collect();
            let exact: i64 = a.iter().zip(&b).map(|(x, y)| *x as i64 * *y as i64).sum();
            assert_eq!(dot_i8(&a, &b) as i64, exact, "n={n}");
            assert_eq!(dot_i8_portable(&a, &b) as i64, exact, "n={n}");
            let h: Vec<f16> = (0..n).map(|_| f16::from_f32(r.normal() * 100.0)).collect();
            let ss: f64 = h.iter().map(|x| x.to_f64() * x.to_f64()).sum();
            assert!(
                (sumsq_f16(&h) as f64 - ss).abs() <= 1e-4 * ss.max(1.0),
                "n={n}"
            );
        }
        // every position and every non-finite f16 / f32 pattern, at odd alignments
        let mut v = vec![0x3c00u16; 203];
        assert!(!any_non_finite_f16(&v));
        for bad in [0x7c00u16, 0xfc00, 0x7e00, 0x7c01, 0xffff] {
            for i in 0..v.len() {
                v[i] = bad;
                for s in 0..4 {
                    assert_eq!(
                        any_non_finite_f16(&v[s..]),
                        i >= s,
                        "{bad:x} at {i} from {s}"
                    );
                    assert_eq!(
                        any_non_finite_f16_portable(&v[s..]),
                        i >= s,
                        "{bad:x} at {i} from {s}"
                    );
                }
                v[i] = 0x7bff; // largest finite
            }
        }
        assert!(!any_non_finite_f16(&v));
        let mut f = vec![1.0f32; 13];
        assert!(!any_non_finite_f32(&f));
        f[12] = f32::MAX;
        assert!(!any_non_finite_f32(&f));
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            f[5] = bad;
            assert!(any_non_finite_f32(&f));
            assert_eq!(first_non_finite(Features::F32(&f, 13)), Some(5));
        }
    }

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
