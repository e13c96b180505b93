//! One decision's inputs and outputs, and the [`Policy`] trait both policies implement.

use ste_kg::{FineResult, Kg, Subgraph};

use crate::error::PolicyError;

/// The augmented instruction I'_t as token embeddings: `len` rows of `dim` values (the text encoder's
/// `last_hidden_state`, `[CLS]` … `[SEP]`).
#[derive(Debug, Clone, PartialEq)]
pub struct TokenEmbeddings {
    /// `len * dim` values, row-major.
    pub data: Vec<f32>,
    /// Token count.
    pub len: usize,
    /// Embedding dimension.
    pub dim: usize,
}

impl TokenEmbeddings {
    /// From the text encoder's output.
    pub fn new(data: Vec<f32>, len: usize, dim: usize) -> Result<Self, PolicyError> {
        if len == 0 || dim == 0 || data.len() != len * dim {
            return Err(PolicyError::input(
                "instruction",
                format!("{} values for {len} tokens of {dim} dims", data.len()),
            ));
        }
        Ok(Self { data, len, dim })
    }

    /// No instruction: for a policy whose [`Policy::uses_instruction`] is false (the knowledge-guided
    /// baseline reads the instruction only through retrieval), so that no text is encoded for it.
    pub fn none() -> Self {
        Self {
            data: Vec::new(),
            len: 0,
            dim: 0,
        }
    }

    /// Encode `text` (the augmented instruction) with ste-infer's MiniLM.
    pub fn encode(enc: &ste_infer::TextEncoder, text: &str) -> Result<Self, PolicyError> {
        let (data, len) = enc.encode_tokens(text)?;
        Self::new(data, len, enc.dim())
    }
}

/// The panorama: one feature per view (from the view encoder) and each view's heading.
#[derive(Debug, Clone, PartialEq)]
pub struct Panorama {
    /// `headings.len() * dim` values, row-major.
    pub features: Vec<f32>,
    /// Heading of each view relative to the robot's heading, radians, counter-clockwise positive.
    pub headings: Vec<f32>,
    /// Feature dimension.
    pub dim: usize,
}

impl Panorama {
    /// Number of views.
    pub fn views(&self) -> usize {
        self.headings.len()
    }
    /// Feature of view `i`.
    pub fn view(&self, i: usize) -> &[f32] {
        &self.features[i * self.dim..(i + 1) * self.dim]
    }
    /// The forward view: the one whose heading is closest to 0 (the current view); `None` without views.
    pub fn forward(&self) -> Option<usize> {
        (0..self.views()).min_by(|&a, &b| {
            angle_gap(self.headings[a], 0.0).total_cmp(&angle_gap(self.headings[b], 0.0))
        })
    }
}

/// The knowledge of one step, from fine retrieval: F̂_n and, for the knowledge-guided baseline, what
/// should come next and what the goal looks like. All rows have the view encoder's dimension.
#[derive(Debug, Clone, PartialEq)]
pub struct Knowledge {
    /// Feature dimension.
    pub dim: usize,
    /// F̂_n: video features of the fine-retrieved events, best first (`n * dim` values; n = 0: off).
    pub retrieved: Vec<f32>,
    /// Video features of the successors of the fine-retrieved events (the predicted next events).
    pub next: Vec<f32>,
    /// Video features of the coarse subgraph's events in the goal room.
    pub goal: Vec<f32>,
}

impl Knowledge {
    /// Knowledge off: n = 0, nothing next, no goal.
    pub fn off(dim: usize) -> Self {
        Self {
            dim,
            retrieved: Vec::new(),
            next: Vec::new(),
            goal: Vec::new(),
        }
    }

    /// Number of retrieved features n.
    pub fn n(&self) -> usize {
        self.retrieved.len().checked_div(self.dim).unwrap_or(0)
    }

    /// From ste-kg's fine retrieval: F̂_n = the hits' video features, `next` = their successors' features,
    /// `goal` = the features of `goal_nodes` (see [`goal_nodes`]).
    pub fn from_fine(kg: &Kg, fine: &FineResult, goal: &[u32]) -> Result<Self, PolicyError> {
        let vf = kg.video_features()?;
        let dim = kg.video_dim();
        let rows = |ids: &mut dyn Iterator<Item = u32>| -> Result<Vec<f32>, PolicyError> {
            let mut out = Vec::new();
            for id in ids {
                if id as usize >= kg.num_nodes() {
                    return Err(PolicyError::input(
                        "knowledge",
                        format!("node {id} >= the KG's {} nodes", kg.num_nodes()),
                    ));
                }
                out.extend(vf.row(id as usize));
            }
            Ok(out)
        };
        Ok(Self {
            dim,
            retrieved: rows(&mut fine.hits.iter().map(|h| h.id))?,
            next: rows(&mut fine.next.iter().copied())?,
            goal: rows(&mut goal.iter().copied())?,
        })
    }
}

/// The goal room of an instruction: the target room of its best coarse seed (`None` for an empty
/// subgraph). A Scene node's target room is its own room.
pub fn goal_room<'k>(kg: &'k Kg, sub: &Subgraph) -> Option<&'k str> {
    sub.seeds.first().map(|h| kg.target_room(h.id))
}

/// The coarse seeds whose target room is `room` (the events the instruction matched that lie there), best
/// first: what the goal itself looks like, as opposed to anywhere in the goal room ([`goal_nodes`]).
pub fn goal_seeds(kg: &Kg, sub: &Subgraph, room: &str) -> Vec<u32> {
    sub.seeds
        .iter()
        .map(|h| h.id)
        .filter(|&id| kg.target_room(id) == room)
        .collect()
}

/// The subgraph's nodes whose target room is `room` (events arriving there, scenes of it), in subgraph order.
pub fn goal_nodes(kg: &Kg, sub: &Subgraph, room: &str) -> Vec<u32> {
    sub.nodes
        .iter()
        .copied()
        .filter(|&id| kg.target_room(id) == room)
        .collect()
}

/// A candidate waypoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// Heading relative to the robot's heading, radians, counter-clockwise positive.
    pub heading: f32,
    /// Distance from the robot, metres.
    pub distance: f32,
}

/// Everything one decision takes.
#[derive(Debug, Clone, Copy)]
pub struct Step<'a> {
    /// I'_t as token embeddings.
    pub instruction: &'a TokenEmbeddings,
    /// The panorama.
    pub panorama: &'a Panorama,
    /// The fine-retrieved knowledge.
    pub knowledge: &'a Knowledge,
    /// The candidate waypoints (may be empty: then only STOP is possible).
    pub candidates: &'a [Candidate],
}

/// One score per candidate (same order as [`Step::candidates`]) and STOP's score; higher is better.
#[derive(Debug, Clone, PartialEq)]
pub struct Scores {
    /// Candidate scores.
    pub candidates: Vec<f32>,
    /// STOP's score.
    pub stop: f32,
}

/// The chosen action.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Go to this candidate (index into [`Step::candidates`]).
    Candidate(usize),
    /// Stop: the goal is reached.
    Stop,
}

impl Scores {
    /// The argmax; STOP wins ties (and when there is no candidate).
    pub fn action(&self) -> Action {
        let mut best = Action::Stop;
        let mut best_s = self.stop;
        for (i, &s) in self.candidates.iter().enumerate() {
            if s > best_s {
                best = Action::Candidate(i);
                best_s = s;
            }
        }
        best
    }
}

/// A navigation policy: one step from (I'_t, panorama, F̂_n, candidates) to scores.
pub trait Policy: Send + Sync {
    /// A short name for logs (`exported:<file>`, `knowledge-baseline`).
    fn name(&self) -> &str;
    /// The view encoder whose features the panorama and knowledge must carry (the KG's `video_encoder`).
    fn view_encoder(&self) -> &str;
    /// Their dimension.
    fn view_dim(&self) -> usize;
    /// Score the candidates and STOP.
    fn step(&self, step: &Step<'_>) -> Result<Scores, PolicyError>;
    /// Whether [`Step::instruction`] is read (false: [`TokenEmbeddings::none`] may be passed and the
    /// caller need not encode I'_t).
    fn uses_instruction(&self) -> bool {
        true
    }
    /// The knowledge it was trained with: feed I′ₜ or the plain instruction, F̂ₙ or n = 0.
    fn knowledge_use(&self) -> crate::manifest::KnowledgeUse {
        crate::manifest::KnowledgeUse::FULL
    }

    /// Refuse a KG whose video features come from another encoder or have another dimension.
    fn check_kg(&self, kg: &Kg) -> Result<(), PolicyError> {
        let enc = kg.metadata().get("video_encoder").map(String::as_str);
        if enc != Some(self.view_encoder()) {
            return Err(PolicyError::Incompatible {
                what: "view encoder".into(),
                policy: self.view_encoder().to_owned(),
                other_side: "the KG's video_encoder metadata".into(),
                other: enc.unwrap_or("(absent)").to_owned(),
            });
        }
        if kg.video_dim() != self.view_dim() {
            return Err(PolicyError::Incompatible {
                what: "view feature dimension".into(),
                policy: self.view_dim().to_string(),
                other_side: "the KG's video features".into(),
                other: kg.video_dim().to_string(),
            });
        }
        Ok(())
    }
}

/// Smallest absolute difference of two angles, in [0, π].
pub fn angle_gap(a: f32, b: f32) -> f32 {
    let d = (a - b).rem_euclid(std::f32::consts::TAU);
    d.min(std::f32::consts::TAU - d)
}

/// Check the common shape of a step against a view dimension (and the instruction when `instruction`).
pub(crate) fn check_step(
    step: &Step<'_>,
    view_dim: usize,
    instruction: bool,
) -> Result<(), PolicyError> {
    let p = step.panorama;
    if p.dim != view_dim {
        return Err(PolicyError::input(
            "panorama",
            format!(
                "features have {} dims, the policy's view encoder has {view_dim}",
                p.dim
            ),
        ));
    }
    if p.views() == 0 {
        return Err(PolicyError::input("panorama", "no views"));
    }
    if p.features.len() != p.views() * p.dim {
        return Err(PolicyError::input(
            "panorama",
            format!(
                "{} values for {} views of {} dims",
                p.features.len(),
                p.views(),
                p.dim
            ),
        ));
    }
    finite("panorama", &p.features)?;
    finite("panorama", &p.headings)?;
    let k = step.knowledge;
    if k.dim != view_dim {
        return Err(PolicyError::input(
            "knowledge",
            format!(
                "features have {} dims, the policy's view encoder has {view_dim}",
                k.dim
            ),
        ));
    }
    for (rows, what) in [
        (&k.retrieved, "retrieved"),
        (&k.next, "next"),
        (&k.goal, "goal"),
    ] {
        if rows.len() % view_dim != 0 {
            return Err(PolicyError::input(
                "knowledge",
                format!(
                    "{what}: {} values is not a multiple of {view_dim}",
                    rows.len()
                ),
            ));
        }
        finite("knowledge", rows)?;
    }
    for (i, c) in step.candidates.iter().enumerate() {
        if !c.heading.is_finite() || !c.distance.is_finite() || c.distance < 0.0 {
            return Err(PolicyError::input(
                "candidates",
                format!(
                    "candidate {i}: heading {} distance {} (finite, distance >= 0)",
                    c.heading, c.distance
                ),
            ));
        }
    }
    if !instruction {
        return Ok(());
    }
    let t = step.instruction;
    if t.len == 0 || t.data.len() != t.len * t.dim {
        return Err(PolicyError::input(
            "instruction",
            format!(
                "{} values for {} tokens of {} dims",
                t.data.len(),
                t.len,
                t.dim
            ),
        ));
    }
    finite("instruction", &t.data)?;
    Ok(())
}

fn finite(field: &'static str, v: &[f32]) -> Result<(), PolicyError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(PolicyError::input(
            field,
            format!("non-finite value at index {i}"),
        )),
        None => Ok(()),
    }
}
