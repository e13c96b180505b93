//! Inverted-file (IVF) index over the text embeddings: spherical k-means lists, probed
//! nearest-centroid first. Approximate; its recall@K against exact search is measured by
//! the benchmark (`kg bench`) and the default probe count ([`DEFAULT_NPROBE`]) is chosen
//! from it.
//!
//! Optionally the index carries int8 codes of every unit-normalised embedding, stored in
//! list order (`ivf.codes`, `ivf.scales`): a probed list is then one contiguous int8 block,
//! scanned with an exact integer dot product against the int8-quantised query; the best
//! [`rerank_count`] candidates are re-scored exactly from the f16/f32 rows, so the returned
//! scores are exact cosines and only the candidate set is approximate.

use crate::kernels::dot_f32;
use crate::rng::{Rng, normalize};

/// An owned IVF index as written into the file.
#[derive(Debug, Clone)]
pub struct Ivf {
    /// `[lists, dim]` unit centroids.
    pub centroids: Vec<f32>,
    /// `lists + 1` offsets into `ids`.
    pub offsets: Vec<u32>,
    /// Node ids grouped by list, ascending inside a list.
    pub ids: Vec<u32>,
    /// `[N, dim]` int8 codes of the unit rows, in `ids` order (row r is node `ids[r]`).
    pub codes: Vec<i8>,
    /// `[N]` scales: the unit row r is approximately `scales[r] * codes[r]`.
    pub scales: Vec<f32>,
    dim: usize,
}

/// Probe count used by [`crate::Search::default`]: the smallest setting whose recall@5
/// against exact search was 1.000 on the full-scale benchmark, doubled for margin (see
/// BENCHMARKS.md, ste-kg).
pub const DEFAULT_NPROBE: usize = 32;

/// Candidates re-scored exactly after the int8 scan, for a top-`k` query.
pub fn rerank_count(k: usize) -> usize {
    (8 * k).max(64)
}

/// Quantises a unit vector to int8 codes in `[-127, 127]` with one scale (max-abs / 127);
/// returns the scale (0 for a zero vector).
pub fn quantize(x: &[f32], out: &mut [i8]) -> f32 {
    let m = x.iter().fold(0f32, |m, v| m.max(v.abs()));
    if m.is_nan() || m <= 0.0 || !m.is_finite() {
        out.iter_mut().for_each(|o| *o = 0);
        return 0.0;
    }
    let s = m / 127.0;
    for (o, v) in out.iter_mut().zip(x) {
        *o = (v / s).round().clamp(-127.0, 127.0) as i8;
    }
    s
}

impl Ivf {
    /// Number of lists.
    pub fn lists(&self) -> usize {
        self.centroids.len().checked_div(self.dim).unwrap_or(0)
    }
}

/// A borrowed IVF index (from a loaded file).
#[derive(Debug, Clone, Copy)]
pub struct IvfView<'a> {
    /// `[lists, dim]` centroids.
    pub centroids: &'a [f32],
    /// `lists + 1` offsets.
    pub offsets: &'a [u32],
    /// Grouped node ids.
    pub ids: &'a [u32],
    /// Number of lists.
    pub lists: usize,
    /// Dimension.
    pub dim: usize,
    /// Optional int8 codes `[N, dim]` and scales `[N]` in `ids` order.
    pub codes: Option<(&'a [i8], &'a [f32])>,
}

impl IvfView<'_> {
    /// The `nprobe` lists whose centroids score highest against `q` (ties: lower list).
    pub fn probe(&self, q: &[f32], nprobe: usize) -> Vec<usize> {
        let mut s: Vec<(f32, usize)> = (0..self.lists)
            .map(|c| {
                (
                    dot_f32(&self.centroids[c * self.dim..(c + 1) * self.dim], q),
                    c,
                )
            })
            .collect();
        let k = nprobe.clamp(1, self.lists);
        let cmp = |a: &(f32, usize), b: &(f32, usize)| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1));
        if k < s.len() {
            s.select_nth_unstable_by(k - 1, cmp);
            s.truncate(k);
        }
        s.sort_by(cmp);
        s.into_iter().map(|x| x.1).collect()
    }
    /// Node ids of list `c`.
    pub fn list(&self, c: usize) -> &[u32] {
        &self.ids[self.offsets[c] as usize..self.offsets[c + 1] as usize]
    }
    /// Row range of list `c` in `ids` (and in the codes).
    pub fn list_rows(&self, c: usize) -> std::ops::Range<usize> {
        self.offsets[c] as usize..self.offsets[c + 1] as usize
    }
}

fn assign(x: &[f32], centroids: &[f32], dim: usize) -> usize {
    let mut best = (f32::NEG_INFINITY, 0);
    for (c, cen) in centroids.chunks_exact(dim).enumerate() {
        let s = dot_f32(x, cen);
        if s > best.0 {
            best = (s, c);
        }
    }
    best.1
}

/// Builds an IVF index with `lists` lists by spherical k-means (8 iterations on a sample of
/// at most 64 points per list, then one assignment pass over all rows). Deterministic in `seed`.
pub fn build_ivf(rows: &[f32], dim: usize, lists: usize, seed: u64) -> Ivf {
    let n = rows.len() / dim.max(1);
    let lists = lists.clamp(1, n.max(1));
    let mut rng = Rng::new(seed);
    let unit_row = |i: usize| {
        let mut v = rows[i * dim..(i + 1) * dim].to_vec();
        normalize(&mut v);
        v
    };
    let sample_n = n.min(64 * lists);
    // deterministic sample: partial Fisher-Yates
    let mut perm: Vec<usize> = (0..n).collect();
    for i in 0..sample_n {
        let j = i + rng.below(n - i);
        perm.swap(i, j);
    }
    let sample: Vec<Vec<f32>> = perm[..sample_n].iter().map(|&i| unit_row(i)).collect();
    let mut centroids: Vec<f32> = Vec::with_capacity(lists * dim);
    for s in sample.iter().take(lists) {
        centroids.extend_from_slice(s);
    }
    for _ in 0..8 {
        let mut sums = vec![0f32; lists * dim];
        let mut counts = vec![0usize; lists];
        for x in &sample {
            let c = assign(x, &centroids, dim);
            counts[c] += 1;
            for (s, v) in sums[c * dim..(c + 1) * dim].iter_mut().zip(x) {
                *s += v;
            }
        }
        for c in 0..lists {
            let cen = &mut sums[c * dim..(c + 1) * dim];
            if counts[c] == 0 {
                cen.copy_from_slice(&sample[rng.below(sample_n)]);
            }
            normalize(cen);
        }
        centroids = sums;
    }
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); lists];
    for i in 0..n {
        members[assign(&unit_row(i), &centroids, dim)].push(i as u32);
    }
    let mut offsets = vec![0u32];
    let mut ids = Vec::with_capacity(n);
    for m in members {
        ids.extend_from_slice(&m);
        offsets.push(ids.len() as u32);
    }
    let mut codes = vec![0i8; n * dim];
    let mut scales = Vec::with_capacity(n);
    for (r, &id) in ids.iter().enumerate() {
        scales.push(quantize(
            &unit_row(id as usize),
            &mut codes[r * dim..(r + 1) * dim],
        ));
    }
    Ivf {
        centroids,
        offsets,
        ids,
        codes,
        scales,
        dim,
    }
}
