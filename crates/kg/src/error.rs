//! Typed errors of the KG library.

use std::path::PathBuf;

/// Everything that can go wrong while reading, validating, building or querying a KG.
///
/// Every variant names what is wrong: the file, the tensor or metadata field, the row or
/// record, and the offending value.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum KgError {
    /// An I/O error on a named file.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The safetensors container itself is malformed (header, offsets, truncation).
    #[error("not a valid safetensors container: {0}")]
    Container(String),
    /// A `__metadata__` field is missing or has a bad value.
    #[error("metadata field `{field}`: {reason}")]
    Metadata {
        /// The metadata key.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A required tensor is absent.
    #[error("tensor `{0}` is missing")]
    MissingTensor(String),
    /// A tensor has the wrong dtype.
    #[error("tensor `{tensor}` has dtype {found}, expected {expected}")]
    Dtype {
        /// The tensor.
        tensor: String,
        /// Its dtype.
        found: String,
        /// The allowed dtype(s).
        expected: String,
    },
    /// A tensor has the wrong shape.
    #[error("tensor `{tensor}` has shape {found:?}, expected {expected}")]
    Shape {
        /// The tensor.
        tensor: String,
        /// Its shape.
        found: Vec<usize>,
        /// The expected shape, in words.
        expected: String,
    },
    /// A tensor's bytes are not aligned for zero-copy viewing.
    #[error(
        "tensor `{0}` is not aligned to its element size (file not written by a safetensors writer?)"
    )]
    Misaligned(String),
    /// The checksum in the metadata does not match the tensor bytes.
    #[error("checksum mismatch: metadata says {expected}, tensor bytes hash to {found}")]
    Checksum {
        /// Value in the metadata.
        expected: String,
        /// Value computed from the file.
        found: String,
    },
    /// A value inside a tensor is invalid (dangling id, NaN feature, bad offset, bad UTF-8 ...).
    #[error("tensor `{tensor}` row {row}: {reason}")]
    Invalid {
        /// The tensor.
        tensor: String,
        /// The row (node, edge, string or list index).
        row: usize,
        /// What is wrong.
        reason: String,
    },
    /// A builder input record is invalid.
    #[error("{path}: record {record}: {reason}")]
    Record {
        /// The input file.
        path: PathBuf,
        /// 1-based line / record number.
        record: usize,
        /// What is wrong.
        reason: String,
    },
    /// A feature array given to the builder is invalid.
    #[error("{path}: {reason}")]
    Features {
        /// The input file (or a name for in-memory arrays).
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A query argument is invalid (wrong dimension, empty instruction, NaN ...).
    #[error("invalid query: {0}")]
    Query(String),
    /// Segmentation input is invalid.
    #[error("segmentation input frame {frame}: {reason}")]
    Segmentation {
        /// The frame index.
        frame: usize,
        /// What is wrong.
        reason: String,
    },
    /// A tour's rooms file (`ROOMS.yaml`) is invalid.
    #[error("{path}: {reason}")]
    Rooms {
        /// The rooms file.
        path: PathBuf,
        /// What is wrong (names the room, object or field).
        reason: String,
    },
    /// The graph's video features come from another view encoder than the one running.
    #[error(
        "the KG's video features were made by view encoder `{graph}` (metadata `video_encoder`), but the running view encoder is `{running}`: fine retrieval would compare features of two different models; rebuild the graph with `kg build --from-bag ... --encoder {running}` or run the `{graph}` encoder"
    )]
    VideoEncoderMismatch {
        /// The graph's `video_encoder` metadata (`(none recorded)` when absent).
        graph: String,
        /// The running encoder's name.
        running: String,
    },
    /// Bad parameters (builder, generator, retrieval).
    #[error("invalid parameter `{name}`: {reason}")]
    Param {
        /// The parameter.
        name: String,
        /// What is wrong.
        reason: String,
    },
}

impl KgError {
    pub(crate) fn invalid(tensor: &str, row: usize, reason: impl Into<String>) -> Self {
        KgError::Invalid {
            tensor: tensor.to_string(),
            row,
            reason: reason.into(),
        }
    }
    pub(crate) fn meta(field: &str, reason: impl Into<String>) -> Self {
        KgError::Metadata {
            field: field.to_string(),
            reason: reason.into(),
        }
    }
    pub(crate) fn param(name: &str, reason: impl Into<String>) -> Self {
        KgError::Param {
            name: name.to_string(),
            reason: reason.into(),
        }
    }
}

/// Result alias of this crate.
pub type Result<T, E = KgError> = std::result::Result<T, E>;
