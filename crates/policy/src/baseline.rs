//! The knowledge-guided baseline that needs no training: the paper's tail-node rule made a policy.
//!
//! Each candidate is scored by the cosine similarity of the view it was seen in (the panorama view whose
//! heading is nearest the candidate's) to the successors of the fine-retrieved events, i.e. to what should
//! come next (the best match counts; with no successor the fine-retrieved events themselves are used).
//! STOP is chosen when the current (forward) view matches an event of the goal room with a cosine at or
//! above a threshold. The instruction enters only through retrieval (which events, which goal room), so
//! [`Policy::uses_instruction`] is false and [`crate::TokenEmbeddings::none`] may be passed.

use crate::error::PolicyError;
use crate::step::{Policy, Scores, Step, angle_gap, check_step};

/// STOP's score is `STOP_BONUS + similarity` when the goal is matched (above every candidate, whose scores
/// are cosines in [-1, 1]) and `similarity - STOP_BONUS` otherwise (below every candidate).
pub const STOP_BONUS: f32 = 2.0;

/// Parameters of [`KnowledgeBaseline`].
#[derive(Debug, Clone, PartialEq)]
pub struct BaselineParams {
    /// The view encoder of the panorama and the KG (the KG's `video_encoder`).
    pub view_encoder: String,
    /// Its feature dimension.
    pub view_dim: usize,
    /// Cosine at or above which the forward view matches a goal-room event and STOP wins.
    pub stop_threshold: f32,
}

/// The tail-node rule as a [`Policy`].
#[derive(Debug, Clone)]
pub struct KnowledgeBaseline {
    params: BaselineParams,
}

impl KnowledgeBaseline {
    /// A baseline with these parameters (the threshold must be finite).
    pub fn new(params: BaselineParams) -> Result<Self, PolicyError> {
        if !params.stop_threshold.is_finite() {
            return Err(PolicyError::input(
                "stop_threshold",
                format!("{} is not finite", params.stop_threshold),
            ));
        }
        if params.view_dim == 0 {
            return Err(PolicyError::input("view_dim", "0"));
        }
        Ok(Self { params })
    }

    /// The parameters.
    pub fn params(&self) -> &BaselineParams {
        &self.params
    }
}

/// Cosine similarity; 0 when either vector has zero norm.
pub fn cosine(a: &[f32], b: &[f32]) -> f32 {
    let (mut ab, mut aa, mut bb) = (0f32, 0f32, 0f32);
    for (&x, &y) in a.iter().zip(b) {
        ab += x * y;
        aa += x * x;
        bb += y * y;
    }
    if aa <= 0.0 || bb <= 0.0 {
        return 0.0;
    }
    ab / (aa.sqrt() * bb.sqrt())
}

fn best_match(q: &[f32], rows: &[f32], dim: usize) -> Option<f32> {
    rows.chunks_exact(dim)
        .map(|r| cosine(q, r))
        .max_by(f32::total_cmp)
}

impl Policy for KnowledgeBaseline {
    fn name(&self) -> &str {
        "knowledge-baseline"
    }
    fn view_encoder(&self) -> &str {
        &self.params.view_encoder
    }
    fn view_dim(&self) -> usize {
        self.params.view_dim
    }
    fn uses_instruction(&self) -> bool {
        false
    }
    fn step(&self, step: &Step<'_>) -> Result<Scores, PolicyError> {
        let d = self.params.view_dim;
        check_step(step, d, false)?;
        let p = step.panorama;
        let k = step.knowledge;
        let targets = if k.next.is_empty() {
            &k.retrieved
        } else {
            &k.next
        };
        let candidates = step
            .candidates
            .iter()
            .map(|c| {
                let seen_in = (0..p.views())
                    .min_by(|&a, &b| {
                        angle_gap(p.headings[a], c.heading)
                            .total_cmp(&angle_gap(p.headings[b], c.heading))
                    })
                    .unwrap_or(0);
                best_match(p.view(seen_in), targets, d).unwrap_or(0.0)
            })
            .collect();
        let stop = match p.forward().and_then(|f| best_match(p.view(f), &k.goal, d)) {
            Some(s) if s >= self.params.stop_threshold => STOP_BONUS + s,
            Some(s) => s - STOP_BONUS,
            None => -1.0 - STOP_BONUS,
        };
        Ok(Scores { candidates, stop })
    }
}
