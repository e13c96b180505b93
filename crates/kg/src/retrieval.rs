//! Coarse-to-fine retrieval (paper Sec. IV-A) and instruction augmentation.
//!
//! * [`top_k`]: instruction embedding -> top-K nodes by cosine (exact scan, or the IVF index).
//! * [`expand`]: breadth-first expansion along directed succession edges, bounded by depth and size.
//! * [`coarse`]: both, returning a [`Subgraph`] with its (normalised, f32) video features.
//! * [`fine`]: view feature -> top-n subgraph nodes by cosine -> their successors -> tail event.
//! * [`augment`]: `I <EVENT> T1 T2 <SCENE> T3` with a configurable event/scene mix.
//!
//! Everything is deterministic: scores are computed in a fixed order, and ties are broken by
//! the lower node id.

use std::cmp::Ordering;

use crate::error::{KgError, Result};
use crate::format::{Kg, Label};
use crate::kernels::dot_f32;

/// A scored node.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Hit {
    /// Node id.
    pub id: u32,
    /// Cosine similarity.
    pub score: f32,
}

/// Ranking order: higher score first, then lower id.
pub fn hit_order(a: &Hit, b: &Hit) -> Ordering {
    b.score.total_cmp(&a.score).then(a.id.cmp(&b.id))
}

/// How the coarse stage searches. The default is the IVF index with
/// [`crate::ivf::DEFAULT_NPROBE`] probes (recall@5 1.000 against exact on the full-scale
/// benchmark), which is exact search when the file has no index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Search {
    /// Scan every node (the reference).
    Exact,
    /// Probe the `nprobe` nearest IVF lists (falls back to exact when the file has no index).
    /// With int8 codes in the index, the probed lists are scanned in int8 and the best
    /// [`crate::ivf::rerank_count`] candidates re-scored exactly.
    Ivf {
        /// Lists probed.
        nprobe: usize,
    },
}

/// Parameters of [`coarse`].
#[derive(Debug, Clone, Copy)]
pub struct CoarseParams {
    /// Seeds (top-K).
    pub k: usize,
    /// Maximum BFS depth from a seed (0 = seeds only).
    pub max_depth: usize,
    /// Maximum subgraph size (seeds included).
    pub max_nodes: usize,
    /// Search method.
    pub search: Search,
}

impl Default for Search {
    fn default() -> Self {
        Search::Ivf {
            nprobe: crate::ivf::DEFAULT_NPROBE,
        }
    }
}

impl Default for CoarseParams {
    fn default() -> Self {
        CoarseParams {
            k: 5,
            max_depth: 8,
            max_nodes: 64,
            search: Search::default(),
        }
    }
}

/// Keeps the best `k` hits seen so far (sorted by [`hit_order`]).
#[derive(Debug)]
pub struct TopK {
    k: usize,
    v: Vec<Hit>,
}

impl TopK {
    /// An empty selection of capacity `k`.
    pub fn new(k: usize) -> TopK {
        TopK {
            k,
            v: Vec::with_capacity(k + 1),
        }
    }
    /// Offers a hit.
    #[inline]
    pub fn push(&mut self, h: Hit) {
        push_top(&mut self.v, self.k, h);
    }
    /// The selection, best first.
    pub fn into_vec(self) -> Vec<Hit> {
        self.v
    }
}

/// Checks a query vector (dimension, finite, non-zero) and returns it L2-normalised.
pub fn normalized_query(q: &[f32], dim: usize, what: &str) -> Result<Vec<f32>> {
    if q.len() != dim {
        return Err(KgError::Query(format!(
            "{what} has {} dims, the KG has {dim}",
            q.len()
        )));
    }
    if let Some(i) = q.iter().position(|x| !x.is_finite()) {
        return Err(KgError::Query(format!(
            "{what} has a non-finite value at column {i}"
        )));
    }
    let n = dot_f32(q, q).sqrt();
    if n <= 0.0 || !n.is_finite() {
        return Err(KgError::Query(format!("{what} has zero norm")));
    }
    Ok(q.iter().map(|x| x / n).collect())
}

/// Top-`k` nodes by cosine between `query` (text dim) and the text embeddings.
pub fn top_k(kg: &Kg, query: &[f32], k: usize, search: Search) -> Result<Vec<Hit>> {
    let q = normalized_query(query, kg.text_dim(), "instruction embedding")?;
    let text = kg.text_embeddings()?;
    let inv = kg.text_inv_norms();
    let mut top = TopK::new(k);
    match (search, kg.ivf()) {
        (Search::Ivf { nprobe }, Some(ivf)) => {
            let lists = ivf.probe(&q, nprobe);
            if let Some((codes, scales)) = ivf.codes {
                // int8 scan of the probed lists (contiguous blocks), then exact re-scoring
                let d = ivf.dim;
                let mut qc = vec![0i8; d];
                crate::ivf::quantize(&q, &mut qc);
                let mut cand = TopK::new(crate::ivf::rerank_count(k));
                for c in lists {
                    let rows = ivf.list_rows(c);
                    let block = &codes[rows.start * d..rows.end * d];
                    for ((row, &id), &sc) in block
                        .chunks_exact(d)
                        .zip(&ivf.ids[rows.clone()])
                        .zip(&scales[rows])
                    {
                        let s = crate::kernels::dot_i8(row, &qc) as f32 * sc;
                        cand.push(Hit { id, score: s });
                    }
                }
                for h in cand.into_vec() {
                    let i = h.id as usize;
                    top.push(Hit {
                        id: h.id,
                        score: text.dot_row(i, &q) * inv[i],
                    });
                }
            } else {
                for c in lists {
                    for &id in ivf.list(c) {
                        let s = text.dot_row(id as usize, &q) * inv[id as usize];
                        top.push(Hit { id, score: s });
                    }
                }
            }
        }
        _ => {
            for (i, &w) in inv.iter().enumerate() {
                let s = text.dot_row(i, &q) * w;
                top.push(Hit {
                    id: i as u32,
                    score: s,
                });
            }
        }
    }
    Ok(top.into_vec())
}

/// Breadth-first expansion from `seeds` (in the given order) along directed edges.
///
/// A queue starts with the seeds at depth 0 (duplicates dropped); each popped node pushes its
/// unvisited successors in ascending id order at depth + 1 when that depth is
/// `<= max_depth`. Stops when `max_nodes` nodes are collected. Returns nodes in visit order.
pub fn expand(kg: &Kg, seeds: &[u32], max_depth: usize, max_nodes: usize) -> Vec<u32> {
    let mut out: Vec<u32> = Vec::new();
    let mut depth: Vec<usize> = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for &s in seeds {
        if out.len() >= max_nodes {
            break;
        }
        if (s as usize) < kg.num_nodes() && seen.insert(s) {
            out.push(s);
            depth.push(0);
        }
    }
    let mut head = 0;
    while head < out.len() && out.len() < max_nodes {
        let (u, d) = (out[head], depth[head]);
        head += 1;
        if d >= max_depth {
            continue;
        }
        for &v in kg.successors(u) {
            if out.len() >= max_nodes {
                break;
            }
            if seen.insert(v) {
                out.push(v);
                depth.push(d + 1);
            }
        }
    }
    out
}

/// Video features of a subgraph: its rows copied contiguously, in the file's precision.
#[derive(Debug, Clone)]
enum SubRows {
    F16(Vec<half::f16>),
    F32(Vec<f32>),
}

/// The coarse subgraph of an instruction.
///
/// Built once per instruction; it holds everything a fine step reads: the subgraph's video
/// features copied into one contiguous row-major matrix (f16 or f32, as stored in the file)
/// with their inverse norms, so that a step is one small dense matrix-vector product.
#[derive(Debug, Clone)]
pub struct Subgraph {
    /// Top-K seeds, best first.
    pub seeds: Vec<Hit>,
    /// Subgraph nodes in BFS visit order (seeds first).
    pub nodes: Vec<u32>,
    video_dim: usize,
    /// `nodes.len() * video_dim` values, row j = video feature of `nodes[j]`.
    video: SubRows,
    /// `1 / ||row j||` (0 for a zero row).
    inv: Vec<f32>,
    /// `nodes`, sorted (membership by binary search).
    sorted: Vec<u32>,
}

impl Subgraph {
    /// Builds a subgraph over given nodes (copies their video features and computes norms).
    pub fn new(kg: &Kg, seeds: Vec<Hit>, nodes: Vec<u32>) -> Result<Subgraph> {
        let vf = kg.video_features()?;
        let d = kg.video_dim();
        if let Some(&bad) = nodes.iter().find(|&&id| id as usize >= kg.num_nodes()) {
            return Err(KgError::Query(format!(
                "subgraph node {bad} >= num_nodes {}",
                kg.num_nodes()
            )));
        }
        let mut inv = Vec::with_capacity(nodes.len());
        let video = match vf {
            crate::format::Features::F16(v, _) => {
                let mut m = Vec::with_capacity(nodes.len() * d);
                for &id in &nodes {
                    let row = &v[id as usize * d..(id as usize + 1) * d];
                    m.extend_from_slice(row);
                    inv.push(inv_norm_of(crate::kernels::sumsq_f16(row), || 0.0));
                }
                SubRows::F16(m)
            }
            crate::format::Features::F32(v, _) => {
                let mut m = Vec::with_capacity(nodes.len() * d);
                for &id in &nodes {
                    let row = &v[id as usize * d..(id as usize + 1) * d];
                    m.extend_from_slice(row);
                    inv.push(inv_norm_of(dot_f32(row, row), || {
                        row.iter().map(|&x| f64::from(x) * f64::from(x)).sum()
                    }));
                }
                SubRows::F32(m)
            }
        };
        let mut sorted = nodes.clone();
        sorted.sort_unstable();
        Ok(Subgraph {
            seeds,
            nodes,
            video_dim: d,
            video,
            inv,
            sorted,
        })
    }
    /// True when `id` is in the subgraph.
    pub fn contains(&self, id: u32) -> bool {
        self.sorted.binary_search(&id).is_ok()
    }
    /// Cosine numerator of row `j` with `q` (unnormalised).
    #[inline]
    fn dot_row(&self, j: usize, q: &[f32]) -> f32 {
        let d = self.video_dim;
        match &self.video {
            SubRows::F16(m) => crate::kernels::dot_f16_f32(&m[j * d..(j + 1) * d], q),
            SubRows::F32(m) => dot_f32(&m[j * d..(j + 1) * d], q),
        }
    }
}

/// `1 / sqrt(ss)`, 0 for a zero row (values are finite, checked at load; an f32 row whose
/// sum of squares overflows is recomputed in f64).
fn inv_norm_of(ss: f32, row: impl Fn() -> f64) -> f32 {
    if ss.is_finite() {
        if ss > 0.0 { 1.0 / ss.sqrt() } else { 0.0 }
    } else {
        let s = row();
        if s > 0.0 {
            (1.0 / s.sqrt()) as f32
        } else {
            0.0
        }
    }
}

/// Stage 1: top-K seeds, then bounded expansion along succession edges.
pub fn coarse(kg: &Kg, query: &[f32], p: &CoarseParams) -> Result<Subgraph> {
    if p.k == 0 {
        return Err(KgError::param("k", "must be >= 1"));
    }
    let seeds = top_k(kg, query, p.k, p.search)?;
    let ids: Vec<u32> = seeds.iter().map(|h| h.id).collect();
    let nodes = expand(kg, &ids, p.max_depth, p.max_nodes.max(1));
    Subgraph::new(kg, seeds, nodes)
}

/// Scores every subgraph node against the instruction embedding (best first), e.g. to pick
/// the texts for [`augment`] before any view is available.
pub fn rank_subgraph(kg: &Kg, sub: &Subgraph, query: &[f32]) -> Result<Vec<Hit>> {
    let q = normalized_query(query, kg.text_dim(), "instruction embedding")?;
    let text = kg.text_embeddings()?;
    let inv = kg.text_inv_norms();
    let mut v: Vec<Hit> = sub
        .nodes
        .iter()
        .map(|&id| Hit {
            id,
            score: text.dot_row(id as usize, &q) * inv[id as usize],
        })
        .collect();
    v.sort_by(hit_order);
    Ok(v)
}

/// Result of one fine-retrieval step.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FineResult {
    /// Top-n subgraph nodes by video cosine, best first.
    pub hits: Vec<Hit>,
    /// Successors of the hits along edges (hit rank order, then ascending id; deduplicated,
    /// hits themselves excluded): the predicted next events.
    pub next: Vec<u32>,
    /// Tail event: from the best hit, follow the lowest-id successor that is among the hits or
    /// `next`, until none is left (or a node repeats). `None` when there are no hits.
    pub tail: Option<u32>,
}

/// Stage 2: one step of fine retrieval over the coarse subgraph.
pub fn fine(kg: &Kg, sub: &Subgraph, view: &[f32], n: usize) -> Result<FineResult> {
    let mut out = FineResult {
        hits: Vec::with_capacity(n),
        next: Vec::new(),
        tail: None,
    };
    fine_into(kg, sub, view, n, &mut out)?;
    Ok(out)
}

/// [`fine`] into a reused result: no allocation once `out`'s vectors have grown to size.
/// A step is one dense product of the subgraph's contiguous video matrix with the view
/// (scores = `row . view / (|row| |view|)`, without normalising a copy of the view), an
/// in-place top-`n`, and CSR successor lookups.
pub fn fine_into(
    kg: &Kg,
    sub: &Subgraph,
    view: &[f32],
    n: usize,
    out: &mut FineResult,
) -> Result<()> {
    let d = sub.video_dim;
    if view.len() != d {
        return Err(KgError::Query(format!(
            "view feature has {} dims, the KG has {d}",
            view.len()
        )));
    }
    let qq = dot_f32(view, view);
    if !qq.is_finite() || qq <= 0.0 {
        // names a non-finite value or a zero norm
        normalized_query(view, d, "view feature")?;
        return Err(KgError::Query("view feature norm overflows f32".into()));
    }
    let iq = 1.0 / qq.sqrt();
    out.hits.clear();
    out.next.clear();
    out.tail = None;
    for (j, &id) in sub.nodes.iter().enumerate() {
        let score = sub.dot_row(j, view) * sub.inv[j] * iq;
        push_top(&mut out.hits, n, Hit { id, score });
    }
    let hits = &out.hits;
    let next = &mut out.next;
    for h in hits {
        for &s in kg.successors(h.id) {
            if !next.contains(&s) && !hits.iter().any(|x| x.id == s) {
                next.push(s);
            }
        }
    }
    out.tail = hits.first().map(|first| {
        // the walk visits each node of hits ++ next at most once (bitmask of positions)
        let total = hits.len() + next.len();
        let pos = |x: u32| {
            hits.iter()
                .position(|h| h.id == x)
                .or_else(|| next.iter().position(|&y| y == x).map(|p| p + hits.len()))
        };
        let mut small = 1u128; // position 0 = the first hit
        let mut big = if total > 128 {
            vec![false; total]
        } else {
            Vec::new()
        };
        if let Some(b) = big.first_mut() {
            *b = true;
        }
        let mut cur = first.id;
        loop {
            let step = kg.successors(cur).iter().find_map(|&s| {
                let p = pos(s)?;
                let seen = if big.is_empty() {
                    small & (1u128 << p) != 0
                } else {
                    big[p]
                };
                (!seen).then_some((s, p))
            });
            let Some((s, p)) = step else { break };
            if big.is_empty() {
                small |= 1u128 << p;
            } else {
                big[p] = true;
            }
            cur = s;
        }
        cur
    });
    Ok(())
}

/// Inserts `h` into `v` (sorted by [`hit_order`], at most `k` long).
#[inline]
fn push_top(v: &mut Vec<Hit>, k: usize, h: Hit) {
    if k == 0 {
        return;
    }
    if v.len() == k {
        if hit_order(&h, &v[k - 1]) != Ordering::Less {
            return;
        }
        v.pop();
    }
    let pos = v.partition_point(|x| hit_order(x, &h) == Ordering::Less);
    v.insert(pos, h);
}

/// Event/scene mix of the augmented instruction (paper's best: 2 events + 1 scene).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mix {
    /// Event texts appended after `<EVENT>`.
    pub events: usize,
    /// Scene texts appended after `<SCENE>`.
    pub scenes: usize,
}

impl Default for Mix {
    fn default() -> Self {
        Mix {
            events: 2,
            scenes: 1,
        }
    }
}

/// Separator token before event texts.
pub const EVENT_TOKEN: &str = "<EVENT>";
/// Separator token before scene texts.
pub const SCENE_TOKEN: &str = "<SCENE>";

/// `[I; <EVENT>; T1; ...; <SCENE>; Tk]`, joined by single spaces: the first `mix.events` Event
/// nodes and the first `mix.scenes` Scene nodes of `ranked` (in its order). A separator is
/// written only when at least one text follows it.
pub fn augment(instruction: &str, kg: &Kg, ranked: &[u32], mix: Mix) -> String {
    let pick = |label: Label, k: usize| -> Vec<&str> {
        ranked
            .iter()
            .filter(|&&id| (id as usize) < kg.num_nodes() && kg.label(id) == label)
            .take(k)
            .map(|&id| kg.text(id))
            .collect()
    };
    let mut out = instruction.to_string();
    for (tok, texts) in [
        (EVENT_TOKEN, pick(Label::Event, mix.events)),
        (SCENE_TOKEN, pick(Label::Scene, mix.scenes)),
    ] {
        if !texts.is_empty() {
            out.push(' ');
            out.push_str(tok);
            for t in texts {
                out.push(' ');
                out.push_str(t);
            }
        }
    }
    out
}

/// Longest instruction kept, in characters. Longer ones are cut at the last whitespace
/// before this limit (or at the limit) with a warning; the text encoder further truncates
/// at its token limit.
pub const MAX_INSTRUCTION_CHARS: usize = 1000;

/// Trims an instruction, rejects an empty one, and truncates one longer than
/// [`MAX_INSTRUCTION_CHARS`] characters (documented truncation, logged with `tracing::warn!`).
pub fn prepare_instruction(s: &str) -> Result<String> {
    let t = s.trim();
    if t.is_empty() {
        return Err(KgError::Query("instruction is empty".into()));
    }
    let chars = t.chars().count();
    if chars <= MAX_INSTRUCTION_CHARS {
        return Ok(t.to_string());
    }
    let cut: String = t.chars().take(MAX_INSTRUCTION_CHARS).collect();
    let cut = match cut.rfind(char::is_whitespace) {
        Some(p) if p > 0 => cut[..p].trim_end().to_string(),
        _ => cut,
    };
    tracing::warn!(chars, kept = cut.chars().count(), "instruction truncated");
    Ok(cut)
}
