//! The one error type of the crate.

use std::path::PathBuf;

use crate::engine::{DType, EngineKind};

/// Everything that can go wrong loading or running a model or the text encoder.
///
/// Every variant names what is wrong: the file or model origin, the input, the expected and found values.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum InferError {
    /// A model, tokenizer or config file does not exist.
    #[error("model file {path} not found (run scripts/fetch_models.sh, or set STE_MODEL_DIR)")]
    MissingFile {
        /// The path looked for.
        path: PathBuf,
    },
    /// A file exists but cannot be read.
    #[error("cannot read {path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The bytes of a model do not have the expected SHA-256.
    #[error("{origin}: SHA-256 mismatch: expected {expected}, found {found}")]
    Sha256Mismatch {
        /// File path or other description of where the bytes came from.
        origin: String,
        /// Expected digest, lowercase hex.
        expected: String,
        /// Digest of the bytes, lowercase hex.
        found: String,
    },
    /// A `SHA256SUMS` line or an expected digest is not 64 hex digits.
    #[error("{origin}: bad SHA-256 listing: {reason}")]
    BadChecksumList {
        /// Where the listing came from.
        origin: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The bytes are not an ONNX model the engine can load (parse, type or shape inference, optimisation).
    #[error("{origin}: not a loadable ONNX model: {reason}")]
    BadOnnx {
        /// File path or other description.
        origin: String,
        /// The engine's explanation.
        reason: String,
    },
    /// The model's input names differ from the expected specification.
    #[error("{origin}: model inputs are {found:?}, expected {expected:?}")]
    InputNames {
        /// File path or other description.
        origin: String,
        /// Names the caller's [`ModelSpec`](crate::ModelSpec) expects, in order.
        expected: Vec<String>,
        /// Names the model declares, in order.
        found: Vec<String>,
    },
    /// The model's output names differ from the expected specification.
    #[error("{origin}: model outputs are {found:?}, expected {expected:?}")]
    OutputNames {
        /// File path or other description.
        origin: String,
        /// Names the caller expects, in order.
        expected: Vec<String>,
        /// Names the model declares, in order.
        found: Vec<String>,
    },
    /// `run` got a different number of inputs than the specification lists.
    #[error("{origin}: got {found} inputs, the model takes {expected}")]
    InputCount {
        /// Model origin.
        origin: String,
        /// Number of inputs in the specification.
        expected: usize,
        /// Number given.
        found: usize,
    },
    /// An input tensor's shape does not fit the specification, or its data length does not fit its shape.
    #[error("{origin}: input {name:?}: {reason}")]
    InputShape {
        /// Model origin.
        origin: String,
        /// Input name.
        name: String,
        /// What does not fit (expected vs. found).
        reason: String,
    },
    /// An input tensor has the wrong element type.
    #[error("{origin}: input {name:?} must be {expected:?}, got {found:?}")]
    InputType {
        /// Model origin.
        origin: String,
        /// Input name.
        name: String,
        /// Element type the specification wants.
        expected: DType,
        /// Element type given.
        found: DType,
    },
    /// An output has an unexpected shape or element type.
    #[error("{origin}: output {name:?}: {reason}")]
    Output {
        /// Model origin.
        origin: String,
        /// Output name.
        name: String,
        /// What is wrong.
        reason: String,
    },
    /// The engine failed while running the model.
    #[error("{origin}: inference failed: {reason}")]
    Run {
        /// Model origin.
        origin: String,
        /// The engine's explanation.
        reason: String,
    },
    /// The requested engine is not compiled in.
    #[error(
        "inference engine {0} is not compiled in (build ste-infer with the cargo feature `ort`)"
    )]
    EngineUnavailable(EngineKind),
    /// ONNX Runtime could not be loaded or initialised.
    #[error("ONNX Runtime: {reason}")]
    Runtime {
        /// The cause (e.g. libonnxruntime.so not found: set ORT_DYLIB_PATH).
        reason: String,
    },
    /// The tokenizer file cannot be parsed or configured.
    #[error("tokenizer {path}: {reason}")]
    Tokenizer {
        /// The tokenizer.json path.
        path: PathBuf,
        /// The cause.
        reason: String,
    },
    /// Tokenizing one text failed.
    #[error("cannot tokenize {preview:?}: {reason}")]
    Tokenize {
        /// The first characters of the text.
        preview: String,
        /// The cause.
        reason: String,
    },
    /// A view given to the view encoder has a zero side or a buffer of the wrong length.
    #[error("bad image: {reason}")]
    BadImage {
        /// What is wrong (sizes expected and found).
        reason: String,
    },
    /// The text to encode is empty or only whitespace (see [`TextEncoder::encode`](crate::TextEncoder::encode)).
    #[error("empty text: an instruction needs at least one non-whitespace character")]
    EmptyText,
}
