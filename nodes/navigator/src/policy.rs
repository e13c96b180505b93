//! The policies of `ste-policy` behind the core's [`Policy`] seam: [`PolicyAdapter`] turns one
//! decision's [`PolicyInput`] (odom-frame headings, the fine retrieval of the step, the augmented
//! instruction) into a [`ste_policy::Step`] (headings relative to the robot, F̂ₙ, the goal's video
//! features, I′ₜ as MiniLM token embeddings) and the [`ste_policy::Scores`] back into the core's
//! `candidates + 1` scores (STOP last).
//!
//! - [`PolicyAdapter::baseline`]: [`ste_policy::KnowledgeBaseline`], the tail-node rule (no
//!   training): each candidate scores the cosine of the view it was seen in with the successors of
//!   the fine-retrieved events; STOP wins once the forward view's cosine with a goal feature reaches
//!   `baseline_stop_threshold`. The goal features are the coarse seeds in the goal room (the
//!   objects the instruction matched), else every goal-room event of the subgraph
//!   ([`crate::knowledge::KgRetriever`]). Two navigator additions: ties between candidates seen in
//!   the same view (forward mode) break toward open space ahead, by at most
//!   [`TIE_BREAK`]; and a panorama without view features (`view_encoder: none`, a KG with
//!   synthetic video features) explores by free space and never stops.
//! - [`PolicyAdapter::exported`]: [`ste_policy::ExportedPolicy`] (ONNX + manifest; ASTFF inside
//!   the graph); the augmented instruction is encoded each decision with the text encoder the
//!   retriever uses. A policy trained without some knowledge (manifest `weights.variant`, the
//!   ablation) gets the plain instruction or n = 0, as it was trained.

use std::sync::Arc;

use ste_policy::{
    BaselineParams, Candidate as PCandidate, ExportedPolicy, Knowledge, KnowledgeBaseline,
    Panorama, Policy as StePolicy, PolicyError, Step, TokenEmbeddings,
};

use crate::components::{Policy, PolicyInput};
use crate::core::wrap;

/// The largest amount the baseline's tie-break adds to a candidate's cosine.
pub const TIE_BREAK: f32 = 0.01;

/// A `ste-policy` policy as the core's [`Policy`].
pub struct PolicyAdapter {
    inner: Box<dyn StePolicy>,
    /// The text encoder for I′ₜ (policies that read the instruction).
    text: Option<Arc<ste_infer::TextEncoder>>,
    baseline: bool,
}

impl std::fmt::Debug for PolicyAdapter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PolicyAdapter")
            .field("policy", &self.inner.name())
            .field("view_encoder", &self.inner.view_encoder())
            .field("baseline", &self.baseline)
            .finish()
    }
}

/// Exploration by free space in [0, 1.1]: open (up to 3 m) and ahead of the robot.
fn explore(distance: f64, rel_heading: f64) -> f32 {
    let ahead = (1.0 + rel_heading.cos()) as f32 * 0.05;
    let open = (distance as f32 / 3.0).clamp(0.0, 1.0);
    open + ahead
}

fn rows(v: &[Vec<f32>], dim: usize) -> Vec<f32> {
    v.iter()
        .filter(|r| r.len() == dim)
        .flat_map(|r| r.iter().copied())
        .collect()
}

impl PolicyAdapter {
    /// The knowledge-guided baseline for features of `view_encoder` (`view_dim` values).
    pub fn baseline(
        view_encoder: &str,
        view_dim: usize,
        stop_threshold: f32,
        stop_any_view: bool,
        next_weight: f32,
    ) -> Result<PolicyAdapter, PolicyError> {
        let b = KnowledgeBaseline::new(BaselineParams {
            view_encoder: view_encoder.to_string(),
            view_dim,
            stop_threshold,
            stop_any_view,
            next_weight,
        })?;
        Ok(PolicyAdapter {
            inner: Box::new(b),
            text: None,
            baseline: true,
        })
    }

    /// An exported policy; `text` encodes the augmented instruction (the retriever's MiniLM).
    pub fn exported(p: ExportedPolicy, text: Arc<ste_infer::TextEncoder>) -> PolicyAdapter {
        PolicyAdapter {
            inner: Box::new(p),
            text: Some(text),
            baseline: false,
        }
    }

    /// The wrapped policy.
    pub fn inner(&self) -> &dyn StePolicy {
        self.inner.as_ref()
    }

    /// The `ste-policy` step of a decision: the views with features (headings relative to the
    /// robot), F̂ₙ / next / goal from the fine retrieval, the candidates relative to the robot.
    /// `None` when no view has a feature of the policy's dimension.
    pub fn scores(&self, input: &PolicyInput<'_>) -> Result<Option<Vec<f32>>, String> {
        let dim = self.inner.view_dim();
        let mut features = Vec::new();
        let mut headings = Vec::new();
        for v in input.views {
            if let Some(f) = v.feature.as_deref().filter(|f| f.len() == dim) {
                features.extend_from_slice(f);
                headings.push(wrap(v.heading - input.heading) as f32);
            }
        }
        if headings.is_empty() {
            return Ok(None);
        }
        let panorama = Panorama {
            features,
            headings,
            dim,
        };
        // feed the policy the knowledge it was trained with (manifest `weights.variant`)
        let uses = self.inner.knowledge_use();
        let knowledge = match input.fine.filter(|_| uses.retrieved_features) {
            Some(f) => Knowledge {
                dim,
                retrieved: rows(&f.hit_features, dim),
                next: rows(&f.next_features, dim),
                goal: rows(&f.goal_features, dim),
            },
            None => Knowledge::off(dim),
        };
        let candidates: Vec<PCandidate> = input
            .candidates
            .iter()
            .map(|c| PCandidate {
                heading: wrap(c.heading - input.heading) as f32,
                distance: c.distance as f32,
            })
            .collect();
        let instruction = match (&self.text, self.inner.uses_instruction()) {
            (Some(enc), true) => {
                let text = if uses.augmented_instruction {
                    input.augmented
                } else {
                    input.instruction
                };
                TokenEmbeddings::encode(enc, text).map_err(|e| e.to_string())?
            }
            (None, true) => {
                return Err(format!(
                    "policy {} reads the instruction but no text encoder was given",
                    self.inner.name()
                ));
            }
            (_, false) => TokenEmbeddings::none(),
        };
        let s = self
            .inner
            .step(&Step {
                instruction: &instruction,
                panorama: &panorama,
                knowledge: &knowledge,
                candidates: &candidates,
            })
            .map_err(|e| e.to_string())?;
        let mut out = s.candidates;
        out.push(s.stop);
        Ok(Some(out))
    }
}

impl Policy for PolicyAdapter {
    fn name(&self) -> String {
        self.inner.name().to_string()
    }
    fn is_baseline(&self) -> bool {
        self.baseline
    }
    fn decide(&mut self, input: &PolicyInput<'_>) -> Result<Vec<f32>, String> {
        let rel = |h: f64| wrap(h - input.heading);
        match self.scores(input)? {
            Some(mut s) => {
                if self.baseline {
                    for (x, c) in s.iter_mut().zip(input.candidates) {
                        *x += TIE_BREAK / 1.1 * explore(c.distance, rel(c.heading));
                    }
                }
                Ok(s)
            }
            None if self.baseline => {
                // no view features: nothing for the knowledge to compare, explore by free space
                let mut s: Vec<f32> = input
                    .candidates
                    .iter()
                    .map(|c| explore(c.distance, rel(c.heading)))
                    .collect();
                s.push(-1e3);
                Ok(s)
            }
            None => Err(format!(
                "policy {} needs {} view features of the panorama and none was encoded",
                self.inner.name(),
                self.inner.view_encoder()
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::components::{Candidate, FineOut, View};

    fn unit(dim: usize, i: usize) -> Vec<f32> {
        let mut v = vec![0.0; dim];
        v[i] = 1.0;
        v
    }

    fn cand(heading: f64, distance: f64, view: usize) -> Candidate {
        Candidate {
            heading,
            distance,
            x: distance * heading.cos(),
            y: distance * heading.sin(),
            view: Some(view),
        }
    }

    #[test]
    fn baseline_follows_the_next_events_and_stops_at_the_goal_seed() {
        let mut p = PolicyAdapter::baseline("test", 4, 0.9, false, 1.0).unwrap();
        // robot heading 1.0 rad in odom; views at odom 1.0 (forward) and 1.0 + pi/2
        let views = [
            View {
                heading: 1.0,
                feature: Some(unit(4, 0)),
                free_m: 2.0,
            },
            View {
                heading: 1.0 + std::f64::consts::FRAC_PI_2,
                feature: Some(unit(4, 1)),
                free_m: 2.0,
            },
        ];
        let cands = [
            cand(1.0, 2.0, 0),
            cand(1.0 + std::f64::consts::FRAC_PI_2, 2.0, 1),
        ];
        let mut fine = FineOut {
            next_features: vec![unit(4, 1)],
            goal_features: vec![unit(4, 2)],
            ..Default::default()
        };
        let mut input = |fine: &FineOut| -> Vec<f32> {
            let i = PolicyInput {
                instruction: "find the water",
                augmented: "find the water <EVENT> kitchen",
                views: &views,
                heading: 1.0,
                candidates: &cands,
                fine: Some(fine),
                step: 0,
            };
            p.decide(&i).unwrap()
        };
        let s = input(&fine);
        assert_eq!(s.len(), 3);
        // the next event is what the left view sees: the left candidate wins, no STOP
        assert!(s[1] > s[0] && s[1] > s[2], "{s:?}");
        // the forward view is the goal seed: STOP wins
        fine.goal_features = vec![unit(4, 0)];
        let s = input(&fine);
        assert!(s[2] > s[0] && s[2] > s[1], "{s:?}");
    }

    #[test]
    fn baseline_without_features_explores_and_never_stops() {
        let mut p = PolicyAdapter::baseline("test", 4, 0.5, false, 1.0).unwrap();
        let views = [View {
            heading: 0.0,
            feature: None,
            free_m: 1.0,
        }];
        let cands = [cand(0.0, 1.0, 0), cand(0.5, 2.5, 0)];
        let s = p
            .decide(&PolicyInput {
                instruction: "x",
                augmented: "x",
                views: &views,
                heading: 0.0,
                candidates: &cands,
                fine: None,
                step: 0,
            })
            .unwrap();
        assert!(s[1] > s[0] && s[0] > s[2], "{s:?}");
    }

    /// The committed random-init exported policy through the adapter: the same scores as
    /// ste-policy's own step on the contract inputs written out by hand (headings relative to
    /// the robot, F̂ₙ = the hits' features, I′ₜ by MiniLM).
    #[test]
    fn exported_policy_scores_through_the_adapter() {
        let text_dir = ste_infer::TextEncoder::default_dir();
        if !text_dir.join("model.onnx").exists() {
            assert!(
                std::env::var("STE_REQUIRE_ORACLES").as_deref() != Ok("1"),
                "MiniLM absent at {}",
                text_dir.display()
            );
            println!("SKIP: MiniLM absent at {}", text_dir.display());
            return;
        }
        let manifest = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../crates/policy/models/random_init.manifest.json");
        let load = || ExportedPolicy::load(&manifest, ste_policy::EngineKind::Tract).unwrap();
        let text = Arc::new(ste_infer::TextEncoder::load(&text_dir).unwrap());
        let mut p = PolicyAdapter::exported(load(), text.clone());
        assert!(!p.is_baseline());
        let dim = 1280;
        let mut seed = 12345u64;
        let mut feat = || -> Vec<f32> {
            let v: Vec<f32> = (0..dim)
                .map(|_| {
                    seed = seed
                        .wrapping_mul(6_364_136_223_846_793_005)
                        .wrapping_add(1_442_695_040_888_963_407);
                    ((seed >> 33) as f32 / (1u64 << 31) as f32).max(0.0)
                })
                .collect();
            let n = v.iter().map(|x| x * x).sum::<f32>().sqrt();
            v.into_iter().map(|x| x / n).collect()
        };
        let robot = 3.0; // rad in odom: relative headings wrap across pi
        let views: Vec<View> = [3.0, 3.0 + 0.9, 3.0 - 0.9]
            .iter()
            .map(|&h| View {
                heading: h,
                feature: Some(feat()),
                free_m: 2.0,
            })
            .collect();
        let fine = FineOut {
            hit_features: vec![feat(), feat()],
            next_features: vec![feat()],
            goal_features: vec![feat()],
            ..Default::default()
        };
        let cands = [cand(3.0, 1.5, 0), cand(3.9, 2.5, 1), cand(2.1, 0.8, 2)];
        let augmented = "find the water <EVENT> walk into the kitchen with the fridge";
        // the one input both policies below decide on
        let input = || PolicyInput {
            instruction: "find the water",
            augmented,
            views: &views,
            heading: robot,
            candidates: &cands,
            fine: Some(&fine),
            step: 0,
        };
        let s = p.decide(&input()).unwrap();
        assert_eq!(s.len(), 4);
        let rel = |h: f64| {
            let mut r = (h - robot) % std::f64::consts::TAU;
            if r > std::f64::consts::PI {
                r -= std::f64::consts::TAU;
            }
            if r <= -std::f64::consts::PI {
                r += std::f64::consts::TAU;
            }
            r as f32
        };
        let own = load();
        let pano = Panorama {
            features: views
                .iter()
                .flat_map(|v| v.feature.clone().unwrap())
                .collect(),
            headings: views.iter().map(|v| rel(v.heading)).collect(),
            dim,
        };
        let know = Knowledge {
            dim,
            retrieved: fine.hit_features.concat(),
            next: fine.next_features.concat(),
            goal: fine.goal_features.concat(),
        };
        let pc: Vec<PCandidate> = cands
            .iter()
            .map(|c| PCandidate {
                heading: rel(c.heading),
                distance: c.distance as f32,
            })
            .collect();
        let instr = TokenEmbeddings::encode(&text, augmented).unwrap();
        let want = own
            .step(&Step {
                instruction: &instr,
                panorama: &pano,
                knowledge: &know,
                candidates: &pc,
            })
            .unwrap();
        for (a, b) in s.iter().zip(want.candidates.iter().chain([&want.stop])) {
            assert!((a - b).abs() <= 1e-5, "{s:?} vs {want:?}");
        }
        // no view features: an exported policy cannot decide, and says why
        let blind: Vec<View> = views
            .iter()
            .map(|v| View {
                feature: None,
                ..v.clone()
            })
            .collect();
        let e = p
            .decide(&PolicyInput {
                instruction: "x",
                augmented: "x",
                views: &blind,
                heading: robot,
                candidates: &cands,
                fine: None,
                step: 1,
            })
            .unwrap_err();
        assert!(e.contains("efficientnet-lite0"), "{e}");

        // the same weights declared `knowledge_off` (manifest weights.variant): the adapter feeds
        // the plain instruction and n = 0, as such a policy was trained
        let dir = tempfile::tempdir().unwrap();
        let mut m: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&manifest).unwrap()).unwrap();
        m["weights"]["variant"] = "knowledge_off".into();
        let off_manifest = dir.path().join("off.manifest.json");
        std::fs::write(&off_manifest, serde_json::to_vec(&m).unwrap()).unwrap();
        std::fs::copy(
            manifest.with_file_name("random_init.onnx"),
            dir.path().join("random_init.onnx"),
        )
        .unwrap();
        let off = ExportedPolicy::load(&off_manifest, ste_policy::EngineKind::Tract).unwrap();
        let mut p = PolicyAdapter::exported(off, text.clone());
        let got = p.decide(&input()).unwrap();
        let plain = TokenEmbeddings::encode(&text, "find the water").unwrap();
        let want_off = own
            .step(&Step {
                instruction: &plain,
                panorama: &pano,
                knowledge: &Knowledge::off(dim),
                candidates: &pc,
            })
            .unwrap();
        for (a, b) in got
            .iter()
            .zip(want_off.candidates.iter().chain([&want_off.stop]))
        {
            assert!((a - b).abs() <= 1e-5, "{got:?} vs {want_off:?}");
        }
        // and it is not what the full knowledge gives (the test can tell them apart)
        assert!(
            got.iter().zip(&s).any(|(a, b)| (a - b).abs() > 1e-4),
            "{got:?} vs {s:?}"
        );
    }
}
