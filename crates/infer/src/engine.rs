//! The inference-engine abstraction: one [`Model`] type over tract-onnx (default) and ONNX Runtime (`ort` feature).
//!
//! A model is loaded from a path or from bytes together with a [`ModelSpec`] naming its inputs (element type and
//! shape, fixed or dynamic dimensions) and outputs. Loading checks the names against the ONNX graph and, when a
//! digest is given, the SHA-256 of the bytes. [`Model::run`] checks every input's type and shape against the spec
//! before the engine sees it, so a wrong input is a typed error, never an engine panic.

use std::fmt;
use std::path::Path;

use sha2::{Digest, Sha256};

use crate::error::InferError;

/// Which engine runs a model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum EngineKind {
    /// `tract-onnx`: pure Rust, always available.
    #[default]
    Tract,
    /// ONNX Runtime through `ort` with `load-dynamic`: needs the cargo feature `ort` and `libonnxruntime.so`
    /// at run time (found through the `ORT_DYLIB_PATH` environment variable, e.g. the file inside the PyPI
    /// `onnxruntime` wheel: `.venv/lib/python3.*/site-packages/onnxruntime/capi/libonnxruntime.so.*`).
    Ort,
}

impl fmt::Display for EngineKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            EngineKind::Tract => "tract",
            EngineKind::Ort => "ort",
        })
    }
}

impl std::str::FromStr for EngineKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "tract" => Ok(EngineKind::Tract),
            "ort" => Ok(EngineKind::Ort),
            other => Err(format!(
                "unknown inference engine {other:?} (allowed: tract, ort)"
            )),
        }
    }
}

/// Element type of a tensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DType {
    /// 32-bit float.
    F32,
    /// 64-bit signed integer (token ids, masks).
    I64,
}

/// One dimension of an input shape.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum Dim {
    /// Exactly this size (e.g. batch pinned to 1).
    Fixed(usize),
    /// Any size ≥ 1, named like the ONNX `dim_param` (e.g. `"sequence"`). Inputs sharing a name must agree.
    Dynamic(String),
}

impl fmt::Display for Dim {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Dim::Fixed(n) => write!(f, "{n}"),
            Dim::Dynamic(s) => f.write_str(s),
        }
    }
}

/// Expected name, element type and shape of one input.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InputSpec {
    /// Input name in the ONNX graph.
    pub name: String,
    /// Element type.
    pub dtype: DType,
    /// Shape; its length is the rank.
    pub shape: Vec<Dim>,
}

impl InputSpec {
    /// Shorthand constructor.
    pub fn new(name: impl Into<String>, dtype: DType, shape: Vec<Dim>) -> Self {
        Self {
            name: name.into(),
            dtype,
            shape,
        }
    }
}

/// What a model must look like: its inputs (in order) and the outputs to return (in order).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ModelSpec {
    /// Inputs, in the order [`Model::run`] takes them.
    pub inputs: Vec<InputSpec>,
    /// Output names, in the order [`Model::run`] returns them. All must be graph outputs.
    pub outputs: Vec<String>,
}

/// Tensor contents.
#[derive(Debug, Clone, PartialEq)]
pub enum TensorData {
    /// f32 elements, row-major.
    F32(Vec<f32>),
    /// i64 elements, row-major.
    I64(Vec<i64>),
}

/// A dense row-major tensor handed to or returned by a [`Model`].
#[derive(Debug, Clone, PartialEq)]
pub struct Tensor {
    /// Shape.
    pub shape: Vec<usize>,
    /// Elements; their count must be the product of `shape`.
    pub data: TensorData,
}

impl Tensor {
    /// An i64 tensor.
    pub fn i64(shape: Vec<usize>, data: Vec<i64>) -> Self {
        Self {
            shape,
            data: TensorData::I64(data),
        }
    }
    /// An f32 tensor.
    pub fn f32(shape: Vec<usize>, data: Vec<f32>) -> Self {
        Self {
            shape,
            data: TensorData::F32(data),
        }
    }
    /// Element type.
    pub fn dtype(&self) -> DType {
        match self.data {
            TensorData::F32(_) => DType::F32,
            TensorData::I64(_) => DType::I64,
        }
    }
    fn len(&self) -> usize {
        match &self.data {
            TensorData::F32(v) => v.len(),
            TensorData::I64(v) => v.len(),
        }
    }
    /// The f32 elements, or `None` for another type.
    pub fn as_f32(&self) -> Option<&[f32]> {
        match &self.data {
            TensorData::F32(v) => Some(v),
            TensorData::I64(_) => None,
        }
    }
}

/// SHA-256 of `bytes`, lowercase hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex::encode(Sha256::digest(bytes))
}

/// Check `bytes` against an expected lowercase or uppercase hex SHA-256.
pub fn verify_sha256(bytes: &[u8], expected: &str, origin: &str) -> Result<(), InferError> {
    let expected = expected.trim().to_ascii_lowercase();
    if expected.len() != 64 || !expected.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(InferError::BadChecksumList {
            origin: origin.to_owned(),
            reason: format!("expected digest {expected:?} is not 64 hex digits"),
        });
    }
    let found = sha256_hex(bytes);
    if found != expected {
        return Err(InferError::Sha256Mismatch {
            origin: origin.to_owned(),
            expected,
            found,
        });
    }
    Ok(())
}

/// Read a whole file, mapping "not found" to [`InferError::MissingFile`].
pub(crate) fn read_file(path: &Path) -> Result<Vec<u8>, InferError> {
    std::fs::read(path).map_err(|source| {
        if source.kind() == std::io::ErrorKind::NotFound {
            InferError::MissingFile {
                path: path.to_owned(),
            }
        } else {
            InferError::Io {
                path: path.to_owned(),
                source,
            }
        }
    })
}

/// A loaded, optimised model, ready to run; `Send + Sync`, [`Model::run`] takes `&self`.
pub struct Model {
    spec: ModelSpec,
    origin: String,
    kind: EngineKind,
    backend: Backend,
}

enum Backend {
    Tract(crate::tract_engine::TractModel),
    #[cfg(feature = "ort")]
    Ort(crate::ort_engine::OrtModel),
}

impl fmt::Debug for Model {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Model")
            .field("origin", &self.origin)
            .field("engine", &self.kind)
            .field("spec", &self.spec)
            .finish()
    }
}

impl Model {
    /// Load an ONNX file. `sha256` (hex), when given, must match the file's bytes.
    pub fn load(
        path: &Path,
        spec: ModelSpec,
        kind: EngineKind,
        sha256: Option<&str>,
    ) -> Result<Self, InferError> {
        let bytes = read_file(path)?;
        let origin = path.display().to_string();
        if let Some(expected) = sha256 {
            verify_sha256(&bytes, expected, &origin)?;
        }
        Self::from_bytes(&bytes, spec, kind, &origin)
    }

    /// Load an ONNX model from bytes; `origin` names it in errors.
    pub fn from_bytes(
        bytes: &[u8],
        spec: ModelSpec,
        kind: EngineKind,
        origin: &str,
    ) -> Result<Self, InferError> {
        let backend = match kind {
            EngineKind::Tract => {
                Backend::Tract(crate::tract_engine::TractModel::load(bytes, &spec, origin)?)
            }
            #[cfg(feature = "ort")]
            EngineKind::Ort => {
                Backend::Ort(crate::ort_engine::OrtModel::load(bytes, &spec, origin)?)
            }
            #[cfg(not(feature = "ort"))]
            EngineKind::Ort => return Err(InferError::EngineUnavailable(kind)),
        };
        tracing::debug!(origin, engine = %kind, "model loaded");
        Ok(Self {
            spec,
            origin: origin.to_owned(),
            kind,
            backend,
        })
    }

    /// The specification the model was loaded with.
    pub fn spec(&self) -> &ModelSpec {
        &self.spec
    }

    /// The engine running it.
    pub fn engine(&self) -> EngineKind {
        self.kind
    }

    /// Where the model came from (path or caller's description).
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// Run the model. `inputs` follow [`ModelSpec::inputs`]; the result follows [`ModelSpec::outputs`] (f32).
    pub fn run(&self, inputs: &[Tensor]) -> Result<Vec<Tensor>, InferError> {
        self.check_inputs(inputs)?;
        let outputs = match &self.backend {
            Backend::Tract(m) => m.run(inputs, &self.origin)?,
            #[cfg(feature = "ort")]
            Backend::Ort(m) => m.run(inputs, &self.spec, &self.origin)?,
        };
        if outputs.len() != self.spec.outputs.len() {
            return Err(InferError::Run {
                origin: self.origin.clone(),
                reason: format!(
                    "engine returned {} outputs, expected {}",
                    outputs.len(),
                    self.spec.outputs.len()
                ),
            });
        }
        Ok(outputs)
    }

    fn check_inputs(&self, inputs: &[Tensor]) -> Result<(), InferError> {
        let origin = || self.origin.clone();
        if inputs.len() != self.spec.inputs.len() {
            return Err(InferError::InputCount {
                origin: origin(),
                expected: self.spec.inputs.len(),
                found: inputs.len(),
            });
        }
        let mut bound: Vec<(&str, usize)> = Vec::new();
        for (spec, t) in self.spec.inputs.iter().zip(inputs) {
            let shape_err = |reason: String| InferError::InputShape {
                origin: origin(),
                name: spec.name.clone(),
                reason,
            };
            if t.dtype() != spec.dtype {
                return Err(InferError::InputType {
                    origin: origin(),
                    name: spec.name.clone(),
                    expected: spec.dtype,
                    found: t.dtype(),
                });
            }
            if t.shape.len() != spec.shape.len() {
                return Err(shape_err(format!(
                    "rank {} (shape {:?}), expected rank {} {}",
                    t.shape.len(),
                    t.shape,
                    spec.shape.len(),
                    fmt_shape(&spec.shape)
                )));
            }
            for (axis, (d, &n)) in spec.shape.iter().zip(&t.shape).enumerate() {
                match d {
                    Dim::Fixed(want) if *want != n => {
                        return Err(shape_err(format!(
                            "axis {axis} is {n}, expected {want} (shape {:?} vs {})",
                            t.shape,
                            fmt_shape(&spec.shape)
                        )));
                    }
                    Dim::Dynamic(name) => {
                        if n == 0 {
                            return Err(shape_err(format!(
                                "axis {axis} ({name}) is 0, expected at least 1"
                            )));
                        }
                        match bound.iter().find(|(b, _)| b == name) {
                            Some((_, prev)) if *prev != n => {
                                return Err(shape_err(format!(
                                    "axis {axis} ({name}) is {n}, but an earlier input has {name} = {prev}"
                                )));
                            }
                            Some(_) => {}
                            None => bound.push((name, n)),
                        }
                    }
                    Dim::Fixed(_) => {}
                }
            }
            let want: usize = t.shape.iter().product();
            if t.len() != want {
                return Err(shape_err(format!(
                    "{} elements for shape {:?} ({want} needed)",
                    t.len(),
                    t.shape
                )));
            }
        }
        Ok(())
    }
}

fn fmt_shape(shape: &[Dim]) -> String {
    let parts: Vec<String> = shape.iter().map(ToString::to_string).collect();
    format!("[{}]", parts.join(", "))
}

/// Compare declared names with expected ones.
pub(crate) fn check_names(
    origin: &str,
    spec: &ModelSpec,
    inputs: Vec<String>,
    outputs: Vec<String>,
) -> Result<(), InferError> {
    let expected_in: Vec<String> = spec.inputs.iter().map(|i| i.name.clone()).collect();
    let mut a = expected_in.clone();
    let mut b = inputs.clone();
    a.sort();
    b.sort();
    if a != b {
        return Err(InferError::InputNames {
            origin: origin.to_owned(),
            expected: expected_in,
            found: inputs,
        });
    }
    if let Some(missing) = spec.outputs.iter().find(|o| !outputs.contains(o)) {
        tracing::debug!(origin, missing, "output not declared by the model");
        return Err(InferError::OutputNames {
            origin: origin.to_owned(),
            expected: spec.outputs.clone(),
            found: outputs,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sha256_checks() {
        let d = sha256_hex(b"abc");
        assert_eq!(
            d,
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert!(verify_sha256(b"abc", &d.to_ascii_uppercase(), "x").is_ok());
        assert!(matches!(
            verify_sha256(b"abd", &d, "x"),
            Err(InferError::Sha256Mismatch { .. })
        ));
        assert!(matches!(
            verify_sha256(b"abc", "12", "x"),
            Err(InferError::BadChecksumList { .. })
        ));
    }

    #[test]
    fn garbage_bytes_are_bad_onnx() {
        let spec = ModelSpec {
            inputs: vec![InputSpec::new("x", DType::F32, vec![Dim::Fixed(1)])],
            outputs: vec!["y".into()],
        };
        for bytes in [&b""[..], b"\x00\x01\x02garbage", &[0xff; 64]] {
            match Model::from_bytes(bytes, spec.clone(), EngineKind::Tract, "garbage") {
                Err(InferError::BadOnnx { origin, .. }) => assert_eq!(origin, "garbage"),
                other => panic!("expected BadOnnx, got {other:?}"),
            }
        }
    }

    #[test]
    fn missing_file_is_named() {
        let spec = ModelSpec {
            inputs: vec![],
            outputs: vec![],
        };
        match Model::load(
            Path::new("/nonexistent/model.onnx"),
            spec,
            EngineKind::Tract,
            None,
        ) {
            Err(InferError::MissingFile { path }) => {
                assert_eq!(path, Path::new("/nonexistent/model.onnx"))
            }
            other => panic!("expected MissingFile, got {other:?}"),
        }
    }

    #[test]
    fn engine_kind_parses() {
        assert_eq!("tract".parse::<EngineKind>(), Ok(EngineKind::Tract));
        assert_eq!("ort".parse::<EngineKind>(), Ok(EngineKind::Ort));
        assert!("cuda".parse::<EngineKind>().is_err());
    }
}
