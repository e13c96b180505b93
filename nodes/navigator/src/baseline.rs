//! The knowledge-guided baseline policy (no training): the paper's tail-node rule made a
//! policy, as issue 13 states it. Each candidate scores the cosine between the view it was seen
//! in and the successors of the fine-retrieved events (what should come next); STOP wins once
//! the current view matches an event of the goal room above `stop_threshold`.
//!
//! Without view features (no view encoder, or fine retrieval skipped) no knowledge can guide
//! the choice: candidates score by their free distance (explore the most open direction,
//! straight ahead preferred on ties) and STOP is never chosen, so the step or time budget ends
//! the task; the status says that the baseline is running.
//!
//! This is the navigator's own copy until `ste-policy` ships its implementation of the
//! same rule; the [`Policy`] trait is the seam.

use crate::components::{Policy, PolicyInput};
use crate::core::wrap;

/// The baseline.
#[derive(Debug, Clone, Copy)]
pub struct KnowledgeGuidedBaseline {
    /// Cosine of the current view with a goal-room event above which STOP wins.
    pub stop_threshold: f32,
}

impl Default for KnowledgeGuidedBaseline {
    fn default() -> Self {
        KnowledgeGuidedBaseline {
            stop_threshold: 0.8,
        }
    }
}

fn cos(a: &[f32], b: &[f32]) -> f32 {
    if a.len() != b.len() {
        return 0.0;
    }
    let (mut d, mut na, mut nb) = (0f32, 0f32, 0f32);
    for (x, y) in a.iter().zip(b) {
        d += x * y;
        na += x * x;
        nb += y * y;
    }
    if na > 0.0 && nb > 0.0 {
        d / (na.sqrt() * nb.sqrt())
    } else {
        0.0
    }
}

fn best_cos(f: &[f32], set: &[Vec<f32>]) -> f32 {
    set.iter().map(|g| cos(f, g)).fold(f32::MIN, f32::max)
}

impl Policy for KnowledgeGuidedBaseline {
    fn name(&self) -> String {
        "knowledge-guided-baseline".into()
    }
    fn is_baseline(&self) -> bool {
        true
    }
    fn decide(&mut self, input: &PolicyInput<'_>) -> Result<Vec<f32>, String> {
        let fine = input
            .fine
            .filter(|f| !f.next_features.is_empty() || !f.hit_features.is_empty());
        let mut scores = Vec::with_capacity(input.candidates.len() + 1);
        for c in input.candidates {
            let feature = c
                .view
                .and_then(|i| input.views.get(i))
                .and_then(|v| v.feature.as_deref());
            let knowledge = match (fine, feature) {
                (Some(f), Some(v)) => {
                    let next = if f.next_features.is_empty() {
                        &f.hit_features
                    } else {
                        &f.next_features
                    };
                    Some(best_cos(v, next))
                }
                _ => None,
            };
            // exploration term in [0, 1]: open and ahead
            let ahead = (1.0 + wrap(c.heading - input.heading).cos()) as f32 * 0.05;
            let open = (c.distance as f32 / 3.0).min(1.0);
            scores.push(match knowledge {
                Some(k) => 10.0 * k + 0.1 * open,
                None => open + ahead,
            });
        }
        // STOP: the view closest to the robot's heading against the goal room's events
        let stop = match fine {
            Some(f) if !f.goal_features.is_empty() => {
                let current = input
                    .views
                    .iter()
                    .filter_map(|v| v.feature.as_deref().map(|x| (v.heading, x)))
                    .min_by(|a, b| {
                        wrap(a.0 - input.heading)
                            .abs()
                            .total_cmp(&wrap(b.0 - input.heading).abs())
                    });
                match current {
                    Some((_, v)) if best_cos(v, &f.goal_features) >= self.stop_threshold => 1e3,
                    _ => -1e3,
                }
            }
            _ => -1e3,
        };
        scores.push(stop);
        Ok(scores)
    }
}
