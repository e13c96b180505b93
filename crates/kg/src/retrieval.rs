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

/// How the coarse stage searches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Search {
    /// Scan every node (the reference).
    Exact,
    /// Probe the `nprobe` nearest IVF lists (falls back to exact when the file has no index).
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

impl Default for CoarseParams {
    fn default() -> Self {
        CoarseParams {
            k: 5,
            max_depth: 8,
            max_nodes: 64,
            search: Search::Exact,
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
        if self.k == 0 {
            return;
        }
        if self.v.len() == self.k {
            let worst = self.v[self.k - 1];
            if hit_order(&h, &worst) != Ordering::Less {
                return;
            }
            self.v.pop();
        }
        let pos = self
            .v
            .partition_point(|x| hit_order(x, &h) == Ordering::Less);
        self.v.insert(pos, h);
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
            for c in ivf.probe(&q, nprobe) {
                for &id in ivf.list(c) {
                    let s = text.dot_row(id as usize, &q) * inv[id as usize];
                    top.push(Hit { id, score: s });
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

/// The coarse subgraph of an instruction.
#[derive(Debug, Clone)]
pub struct Subgraph {
    /// Top-K seeds, best first.
    pub seeds: Vec<Hit>,
    /// Subgraph nodes in BFS visit order (seeds first).
    pub nodes: Vec<u32>,
    video_dim: usize,
    /// `nodes.len() * video_dim` unit-normalised f32 video features (zero rows stay zero).
    video: Vec<f32>,
    member: std::collections::HashSet<u32>,
}

impl Subgraph {
    /// Builds a subgraph over given nodes (copies and normalises their video features).
    pub fn new(kg: &Kg, seeds: Vec<Hit>, nodes: Vec<u32>) -> Result<Subgraph> {
        let vf = kg.video_features()?;
        let d = kg.video_dim();
        let mut video = vec![0f32; nodes.len() * d];
        for (j, &id) in nodes.iter().enumerate() {
            let row = &mut video[j * d..(j + 1) * d];
            vf.row_into(id as usize, row);
            crate::rng::normalize(row);
        }
        let member = nodes.iter().copied().collect();
        Ok(Subgraph {
            seeds,
            nodes,
            video_dim: d,
            video,
            member,
        })
    }
    /// True when `id` is in the subgraph.
    pub fn contains(&self, id: u32) -> bool {
        self.member.contains(&id)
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
    let q = normalized_query(view, sub.video_dim, "view feature")?;
    let d = sub.video_dim;
    let mut top = TopK::new(n);
    for (j, &id) in sub.nodes.iter().enumerate() {
        top.push(Hit {
            id,
            score: dot_f32(&sub.video[j * d..(j + 1) * d], &q),
        });
    }
    let hits = top.into_vec();
    let mut next: Vec<u32> = Vec::new();
    for h in &hits {
        for &s in kg.successors(h.id) {
            if !next.contains(&s) && !hits.iter().any(|x| x.id == s) {
                next.push(s);
            }
        }
    }
    let tail = hits.first().map(|first| {
        let in_set = |x: u32| hits.iter().any(|h| h.id == x) || next.contains(&x);
        let mut cur = first.id;
        let mut visited = vec![cur];
        while let Some(&s) = kg
            .successors(cur)
            .iter()
            .find(|&&s| in_set(s) && !visited.contains(&s))
        {
            visited.push(s);
            cur = s;
        }
        cur
    });
    Ok(FineResult { hits, next, tail })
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
