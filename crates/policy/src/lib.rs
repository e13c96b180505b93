//! ste-policy: the STE-VLN navigation policy at run time.
//!
//! Two policies behind one [`Policy`] trait, one decision per call: (augmented instruction I'_t as token
//! embeddings, panorama view features + headings, fine-retrieved knowledge F̂_n, candidate waypoints) →
//! one score per candidate plus STOP ([`Scores`], [`Action`]).
//!
//! - [`ExportedPolicy`]: the trained (or, for the parity test, randomly initialised) STE-VLN policy as an
//!   ONNX file + manifest (`CONTRACT.md` beside this crate), made by `training/` (PyTorch, ASTFF inside the
//!   graph). Loading checks the manifest against itself, against the ONNX file's declared inputs, outputs,
//!   opset and `ste.*` metadata, and the SHA-256, then builds a ste-infer engine (tract by default, ONNX
//!   Runtime with the `ort` feature). A mismatch is a [`PolicyError::Mismatch`] naming both sides.
//! - [`KnowledgeBaseline`]: the paper's tail-node rule as a policy, needing no training.
//!
//! The inputs come from ste-infer ([`TokenEmbeddings::encode`] runs MiniLM on the augmented instruction
//! written by [`ste_kg::augment`]) and ste-kg ([`Knowledge::from_fine`] takes a [`ste_kg::FineResult`]).
//!
//! ```no_run
//! use ste_policy::{ExportedPolicy, Policy};
//! let p = ExportedPolicy::load(std::path::Path::new("policy.manifest.json"), Default::default())?;
//! println!("{} expects {}", p.name(), p.view_encoder());
//! # Ok::<(), ste_policy::PolicyError>(())
//! ```
//!
//! # Does not
//! - run a vision encoder (the panorama's features come from ste-infer's view encoder, cached per capture);
//! - do retrieval (ste-kg) or keep navigation state (the navigator does);
//! - batch decisions (batch is pinned to 1).
#![deny(missing_docs)]
#![cfg_attr(not(test), deny(clippy::unwrap_used))]

pub mod baseline;
mod error;
mod exported;
pub mod manifest;
pub mod onnx_check;
mod step;

pub use baseline::{BaselineParams, KnowledgeBaseline};
pub use error::PolicyError;
pub use exported::ExportedPolicy;
pub use manifest::{CONTRACT_VERSION, INPUT_NAMES, KnowledgeUse, Manifest, OUTPUT_NAME};
pub use ste_infer::EngineKind;
pub use step::{
    Action, Candidate, Knowledge, Panorama, Policy, Scores, Step, TokenEmbeddings, angle_gap,
    goal_nodes, goal_room, goal_seeds,
};
