//! Building the core from its parameters: the KG, the text encoder, the view encoder, the policy.
//! A missing or invalid KG, view encoder or policy refuses to start with the path and the reason;
//! so does a KG whose video features come from another view encoder than `view_encoder`, and a
//! policy that expects another encoder (both names given). With no trained policy installed the
//! knowledge-guided baseline runs, and the start-up log and every status say so.
//!
//! A KG whose metadata marks its video features synthetic (`synthetic`, as the bundled demo KG:
//! seeded room prototypes, no vision encoder) has no features a camera view can match: the
//! navigator then runs without view features (fine retrieval off, the baseline explores by free
//! space) and says so at start; an exported policy is refused with it.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use ste_kg::{Kg, Mix};
use ste_policy::{EngineKind, ExportedPolicy, Policy as _};

use crate::components::ViewEncoder;
use crate::core::Navigator;
use crate::knowledge::{self, KgRetriever, KnowledgeError, RetrievalParams};
use crate::params::NavigatorParams;
use crate::policy::PolicyAdapter;
use crate::view::{InferViewEncoder, ViewEncoderError};

/// Why the navigator cannot start.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StartError {
    /// KG or text encoder.
    #[error(transparent)]
    Knowledge(#[from] KnowledgeError),
    /// The view encoder's model.
    #[error(transparent)]
    ViewEncoder(#[from] ViewEncoderError),
    /// The KG's video features and the view encoder disagree.
    #[error(
        "kg_file {path}: its video features come from `{kg}` ({kg_dim} dims), the navigator's view_encoder is `{encoder}` ({encoder_dim} dims): fine retrieval would compare features of two different models (use a KG built with {encoder}, set view_encoder to the KG's encoder, or view_encoder: none)"
    )]
    VideoEncoder {
        /// The KG file.
        path: PathBuf,
        /// The KG's `video_encoder` metadata (`(absent)` when missing).
        kg: String,
        /// Its video feature dimension.
        kg_dim: usize,
        /// The navigator's view encoder.
        encoder: String,
        /// Its feature dimension.
        encoder_dim: usize,
    },
    /// The policy directory.
    #[error("policy_dir {path}: {reason}")]
    Policy {
        /// Directory (or manifest).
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
        goal_seeds: p.goal_seeds as usize,
        mix: Mix {
            events: p.augment_events as usize,
            scenes: p.augment_scenes as usize,
        },
    }
}

/// A path as given, else relative to the source tree (so the defaults `data/demo_kg/demo.kg`
/// and e.g. `crates/policy/models` work from any directory of a checkout).
pub fn source_path(p: &str) -> PathBuf {
    let given = PathBuf::from(p);
    if given.is_absolute() || given.exists() {
        return given;
    }
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(p);
    if src.exists() { src } else { given }
}

/// The KG path ([`source_path`]).
pub fn kg_path(p: &str) -> PathBuf {
    source_path(p)
}

/// The KG's `video_encoder` metadata, empty when absent.
pub fn kg_video_encoder(kg: &Kg) -> &str {
    kg.metadata()
        .get("video_encoder")
        .map_or("", |s| s.as_str())
}

/// True when the KG's video features are marked synthetic (`synthetic` metadata naming video
/// features, or `true`): no camera view can match them.
pub fn kg_video_synthetic(kg: &Kg) -> bool {
    kg.metadata()
        .get("synthetic")
        .is_some_and(|v| v == "true" || v.contains("video"))
}

/// Refuses a KG whose video features were not made by the view encoder `name` (`dim` values).
/// (ste-kg is gaining the same name check as `Kg::check_video_encoder`; this one also compares the
/// dimension and says which parameter to change.)
pub fn check_kg_encoder(path: &Path, kg: &Kg, name: &str, dim: usize) -> Result<(), StartError> {
    let kg_enc = kg_video_encoder(kg);
    if kg_enc != name || kg.video_dim() != dim {
        return Err(StartError::VideoEncoder {
            path: path.into(),
            kg: if kg_enc.is_empty() {
                "(absent)".into()
            } else {
                kg_enc.into()
            },
            kg_dim: kg.video_dim(),
            encoder: name.into(),
            encoder_dim: dim,
        });
    }
    Ok(())
}

/// The manifest named by `policy_dir`: the one `*.manifest.json` in the directory, or the file
/// itself.
pub fn policy_manifest(dir: &str) -> Result<PathBuf, StartError> {
    let path = source_path(dir);
    let refuse = |reason: String| StartError::Policy {
        path: path.clone(),
        reason,
    };
    if !path.exists() {
        return Err(refuse("no such directory".into()));
    }
    if path.is_file() {
        return if path.to_string_lossy().ends_with(".manifest.json") {
            Ok(path.clone())
        } else {
            Err(refuse(
                "not a directory nor a `<stem>.manifest.json` file".into(),
            ))
        };
    }
    let mut found: Vec<PathBuf> = std::fs::read_dir(&path)
        .map_err(|e| refuse(format!("cannot list: {e}")))?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_file() && p.to_string_lossy().ends_with(".manifest.json"))
        .collect();
    found.sort();
    match found.len() {
        1 => Ok(found.remove(0)),
        0 => Err(refuse(
            "no `<stem>.manifest.json` in it (an exported policy is `<stem>.onnx` + `<stem>.manifest.json`, CONTRACT.md of ste-policy)".into(),
        )),
        _ => Err(refuse(format!(
            "several manifests ({}): name one as policy_dir",
            found
                .iter()
                .filter_map(|p| p.file_name().map(|f| f.to_string_lossy().into_owned()))
                .collect::<Vec<_>>()
                .join(", ")
        ))),
    }
}

/// The exported policy of `p.policy_dir`, checked against the view encoder (`None`: no view
/// features) and the KG; returns it with its manifest path.
pub fn exported_policy(
    p: &NavigatorParams,
    kg: &Kg,
    encoder: Option<(&str, usize)>,
) -> Result<(ExportedPolicy, PathBuf), StartError> {
    let manifest = policy_manifest(&p.policy_dir)?;
    let refuse = |reason: String| StartError::Policy {
        path: manifest.clone(),
        reason,
    };
    let policy =
        ExportedPolicy::load(&manifest, EngineKind::Tract).map_err(|e| refuse(e.to_string()))?;
    match encoder {
        None => {
            return Err(refuse(format!(
                "the policy takes `{}` view features, but the navigator has no view encoder (view_encoder: none{})",
                policy.view_encoder(),
                if kg_video_synthetic(kg) {
                    ", or the KG's video features are synthetic"
                } else {
                    ""
                }
            )));
        }
        Some((name, dim)) if name != policy.view_encoder() || dim != policy.view_dim() => {
            return Err(refuse(format!(
                "view encoder: the policy expects `{}` ({} dims), the navigator's view_encoder is `{name}` ({dim} dims)",
                policy.view_encoder(),
                policy.view_dim()
            )));
        }
        Some(_) => {}
    }
    policy.check_kg(kg).map_err(|e| refuse(e.to_string()))?;
    Ok((policy, manifest))
}

/// The core with the real components.
pub fn navigator(p: &NavigatorParams) -> Result<Navigator, StartError> {
    let path = kg_path(&p.kg_file);
    let kg = knowledge::open_kg(&path)?;
    tracing::info!(
        kg = %path.display(),
        nodes = kg.num_nodes(),
        edges = kg.num_edges(),
        video_encoder = %kg_video_encoder(&kg),
        "knowledge graph loaded"
    );
    // the view encoder: checked against the KG before its model is loaded
    let model = match p.view_encoder {
        Some(_) if kg_video_synthetic(&kg) => {
            tracing::warn!(
                kg = %path.display(),
                video_encoder = %kg_video_encoder(&kg),
                "the KG's video features are synthetic: no camera view can match them, so the navigator runs without view features (fine retrieval off)"
            );
            None
        }
        Some(m) => {
            check_kg_encoder(&path, &kg, m.name(), m.dim())?;
            Some(m)
        }
        None => {
            tracing::warn!(
                "view_encoder: none: the panorama has no view features, fine retrieval is off"
            );
            None
        }
    };
    // the exported policy before the models load, so that a bad one is refused at once
    let exported = if p.policy_dir.is_empty() {
        None
    } else {
        Some(exported_policy(p, &kg, model.map(|m| (m.name(), m.dim())))?)
    };
    let encoder = model
        .map(|m| InferViewEncoder::load(m, &p.view_encoder_dir))
        .transpose()?;
    let text = Arc::new(knowledge::open_encoder(&p.text_encoder_dir)?);
    let policy = match exported {
        None => {
            let (name, dim) = match &encoder {
                Some(e) => (e.name(), e.dim()),
                None => (kg_video_encoder(&kg).to_string(), kg.video_dim()),
            };
            let b = PolicyAdapter::baseline(
                &name,
                dim,
                p.baseline_stop_threshold as f32,
                p.baseline_stop_any_view,
                p.baseline_next_weight as f32,
            )
            .map_err(|e| StartError::Policy {
                path: PathBuf::new(),
                reason: format!("the knowledge-guided baseline: {e}"),
            })?;
            tracing::warn!(
                stop_threshold = p.baseline_stop_threshold,
                "no trained policy installed (policy_dir is empty): running the knowledge-guided baseline ({})",
                b.inner().name()
            );
            b
        }
        Some((policy, manifest)) => {
            let d_text = policy.manifest().dims.d_text;
            if d_text != text.dim() {
                return Err(StartError::Policy {
                    path: manifest,
                    reason: format!(
                        "text embeddings: the policy takes {d_text} dims, the text encoder ({}) gives {}",
                        text.model_dir().display(),
                        text.dim()
                    ),
                });
            }
            let pol = PolicyAdapter::exported(policy, text.clone());
            tracing::info!(policy = %pol.inner().name(), manifest = %manifest.display(), "exported policy loaded");
            pol
        }
    };
    let retriever = KgRetriever::new(&path, kg, Box::new(text), retrieval_params(p))?;
    match &encoder {
        Some(e) => tracing::info!(
            view_encoder = %e.name(),
            dim = e.dim(),
            "view encoder loaded: fine retrieval runs on the panorama's features each decision"
        ),
        None => tracing::info!(
            "no view encoder: fine retrieval is skipped and the policy sees no view features"
        ),
    }
    Ok(Navigator::new(
        p.clone(),
        Box::new(retriever),
        encoder.map(|e| Box::new(e) as Box<dyn ViewEncoder>),
        Box::new(policy),
    ))
}
