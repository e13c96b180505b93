//! The knowledge-guided baseline that needs no training: the paper's tail-node rule made a policy.
//!
//! Each candidate is scored by the view it was seen in (the panorama view whose heading is nearest the
//! candidate's): its cosine similarity to the goal events, where the causal chain ends (its tail), plus
//! [`BaselineParams::next_weight`] times its cosine to the successors of the fine-retrieved events, i.e.
//! to what should come next (with no successor the fine-retrieved events themselves are used). The
//! recorded tour's order alone leads wherever the tour went next, not necessarily toward the goal, so the
//! goal weighs most. STOP is chosen when the current view matches a goal event with a cosine at or above
//! a threshold and at least as well as every other retrieved or predicted event; the current view is the
//! forward one, or with [`BaselineParams::stop_any_view`] any view of the panorama (the paper's panoramic
//! observation: the caller then turns to the matching view). The instruction enters only through
//! retrieval (which events, which goal room), so [`Policy::uses_instruction`] is false and
//! [`crate::TokenEmbeddings::none`] may be passed.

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
    /// STOP when any panorama view (not only the forward one) matches the goal.
    pub stop_any_view: bool,
    /// Weight of the predicted next events against the goal events in a candidate's score
    /// (`goal + next_weight * next`): the recorded tour's order leads wherever the tour went next,
    /// the goal events say where the instruction wants to go.
    pub next_weight: f32,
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
        if !(params.next_weight.is_finite() && params.next_weight >= 0.0) {
            return Err(PolicyError::input(
                "next_weight",
                format!("{} is not a finite weight >= 0", params.next_weight),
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
                let v = p.view(seen_in);
                let next = best_match(v, targets, d).unwrap_or(0.0);
                let goal = best_match(v, &k.goal, d).unwrap_or(0.0);
                goal + self.params.next_weight * next
            })
            .collect();
        // A view shows the goal when it matches a goal event at or above the threshold and at least
        // as well as every other retrieved or predicted event: a doorway into the goal room looks
        // like the goal room, but more like the tour's doorway scenes.
        let goal_view = |v: usize| -> Option<(f32, bool)> {
            let g = best_match(p.view(v), &k.goal, d)?;
            let other = best_match(p.view(v), &k.retrieved, d)
                .into_iter()
                .chain(best_match(p.view(v), &k.next, d))
                .fold(f32::NEG_INFINITY, f32::max);
            Some((g, g >= self.params.stop_threshold && g >= other))
        };
        let views: Vec<(f32, bool)> = if self.params.stop_any_view {
            (0..p.views()).filter_map(goal_view).collect()
        } else {
            p.forward().and_then(goal_view).into_iter().collect()
        };
        let shown = views
            .iter()
            .filter(|v| v.1)
            .map(|v| v.0)
            .max_by(f32::total_cmp);
        let best = views.iter().map(|v| v.0).max_by(f32::total_cmp);
        let stop = match (shown, best) {
            (Some(s), _) => STOP_BONUS + s,
            (None, Some(s)) => s - STOP_BONUS,
            (None, None) => -1.0 - STOP_BONUS,
        };
        Ok(Scores { candidates, stop })
    }
}
