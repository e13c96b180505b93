//! Building the core from its parameters: the KG, the text encoder, the policy. A missing or
//! invalid KG or policy refuses to start with the path and the reason; with no trained policy
//! installed the knowledge-guided baseline runs, and the start-up log and every status say so.

use std::path::{Path, PathBuf};

use ste_kg::Mix;

use crate::baseline::KnowledgeGuidedBaseline;
use crate::components::Policy;
use crate::core::Navigator;
use crate::knowledge::{self, KgRetriever, KnowledgeError, RetrievalParams};
use crate::params::NavigatorParams;

/// Why the navigator cannot start.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StartError {
    /// KG or text encoder.
    #[error(transparent)]
    Knowledge(#[from] KnowledgeError),
    /// The policy directory.
    #[error("policy_dir {path}: {reason}")]
    Policy {
        /// Directory.
        path: PathBuf,
        /// Why.
        reason: String,
    },
}

/// Retrieval settings from the parameters.
pub fn retrieval_params(p: &NavigatorParams) -> RetrievalParams {
    RetrievalParams {
        k: p.coarse_top_k as usize,
        max_depth: p.coarse_max_depth as usize,
        max_nodes: p.coarse_max_nodes as usize,
        n: p.fine_top_n as usize,
        mix: Mix {
            events: p.augment_events as usize,
            scenes: p.augment_scenes as usize,
        },
    }
}

/// The policy named by `policy_dir` (empty: the baseline). An exported policy directory must
/// hold its manifest and model; loading one is `ste-policy`'s job, which is not available in
/// this build yet, so a non-empty `policy_dir` is refused with that reason rather than silently
/// replaced by the baseline.
pub fn policy(dir: &str) -> Result<Box<dyn Policy>, StartError> {
    if dir.is_empty() {
        let b = KnowledgeGuidedBaseline::default();
        tracing::warn!(
            "no trained policy installed (policy_dir is empty): running the knowledge-guided baseline ({})",
            b.name()
        );
        return Ok(Box::new(b));
    }
    let path = PathBuf::from(dir);
    let reason = if !path.exists() {
        "no such directory".to_string()
    } else if !path.is_dir() {
        "not a directory".to_string()
    } else {
        let has = |ext: &str| {
            std::fs::read_dir(&path)
                .map(|d| {
                    d.flatten()
                        .any(|e| e.path().extension().is_some_and(|x| x == ext))
                })
                .unwrap_or(false)
        };
        if !has("onnx") {
            "no .onnx model in it".to_string()
        } else if !(has("json") || has("yaml")) {
            "no manifest (.json or .yaml) in it".to_string()
        } else {
            "exported policies are loaded by ste-policy, which this build does not include yet"
                .to_string()
        }
    };
    Err(StartError::Policy { path, reason })
}

/// The KG path: as given, else relative to the source tree (so the default
/// `data/demo_kg/demo.kg` works from any directory of a checkout).
pub fn kg_path(p: &str) -> PathBuf {
    let given = PathBuf::from(p);
    if given.is_absolute() || given.exists() {
        return given;
    }
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(p);
    if src.exists() { src } else { given }
}

/// The core with the real components.
pub fn navigator(p: &NavigatorParams) -> Result<Navigator, StartError> {
    let path = kg_path(&p.kg_file);
    let kg = knowledge::open_kg(&path)?;
    let policy = policy(&p.policy_dir)?;
    let enc = knowledge::open_encoder(&p.text_encoder_dir)?;
    tracing::info!(
        kg = %path.display(),
        nodes = kg.num_nodes(),
        edges = kg.num_edges(),
        video_encoder = %kg.metadata().get("video_encoder").map_or("unknown", |s| s.as_str()),
        "knowledge graph loaded"
    );
    let retriever = KgRetriever::new(&path, kg, Box::new(enc), retrieval_params(p))?;
    tracing::info!(
        "no view encoder in this build: fine retrieval is skipped and the policy sees no view features"
    );
    Ok(Navigator::new(p.clone(), Box::new(retriever), None, policy))
}
