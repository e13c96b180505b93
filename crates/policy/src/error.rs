//! The one error type of the crate.

use std::path::PathBuf;

/// Everything that can go wrong loading a policy or running a step. Each variant names the file or field
/// and, for a mismatch, both sides (what the manifest says and what the model or input has).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PolicyError {
    /// A file cannot be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The manifest is not valid JSON of the contract's shape, or contradicts itself.
    #[error("manifest {origin}: {field}: {reason}")]
    Manifest {
        /// Manifest path or description.
        origin: String,
        /// The field (JSON path) at fault.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// The ONNX model does not match its manifest.
    #[error("{origin}: {what}: manifest says {manifest}, model has {model}")]
    Mismatch {
        /// Model path or description.
        origin: String,
        /// What differs (an input's dtype, a dimension, the view encoder, ...).
        what: String,
        /// The manifest's side.
        manifest: String,
        /// The model's side.
        model: String,
    },
    /// The policy and the knowledge graph (or the encoders feeding it) disagree.
    #[error("{what}: policy expects {policy}, {other_side} has {other}")]
    Incompatible {
        /// What differs.
        what: String,
        /// The policy's side.
        policy: String,
        /// Who the other side is (e.g. the KG file).
        other_side: String,
        /// Its value.
        other: String,
    },
    /// The ONNX bytes cannot be decoded or loaded (truncated, garbage, unsupported operator).
    #[error("{origin}: not a loadable ONNX model: {reason}")]
    BadModel {
        /// Model path or description.
        origin: String,
        /// The decoder's or engine's explanation.
        reason: String,
    },
    /// A step's input is malformed (wrong length, non-finite value, too many rows).
    #[error("step input {field}: {reason}")]
    Input {
        /// The field of the step at fault.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The engine or text encoder failed.
    #[error(transparent)]
    Infer(#[from] ste_infer::InferError),
    /// Reading the knowledge graph failed.
    #[error(transparent)]
    Kg(#[from] ste_kg::KgError),
}

impl PolicyError {
    pub(crate) fn manifest(
        origin: &str,
        field: impl Into<String>,
        reason: impl Into<String>,
    ) -> Self {
        PolicyError::Manifest {
            origin: origin.to_owned(),
            field: field.into(),
            reason: reason.into(),
        }
    }
    pub(crate) fn mismatch(
        origin: &str,
        what: impl Into<String>,
        manifest: impl ToString,
        model: impl ToString,
    ) -> Self {
        PolicyError::Mismatch {
            origin: origin.to_owned(),
            what: what.into(),
            manifest: manifest.to_string(),
            model: model.to_string(),
        }
    }
    pub(crate) fn input(field: &'static str, reason: impl Into<String>) -> Self {
        PolicyError::Input {
            field,
            reason: reason.into(),
        }
    }
}
