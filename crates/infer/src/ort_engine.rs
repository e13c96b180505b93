//! The ONNX Runtime backend (cargo feature `ort`, `load-dynamic`).
//!
//! `libonnxruntime.so` is loaded on first use from `ORT_DYLIB_PATH` (else the system search path). ort panics
//! when the library is missing or incompatible; the panic is contained and reported as [`InferError::Runtime`].

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Mutex;

use ort::session::Session;
use ort::value::{DynValue, Tensor as OrtTensor};

use crate::engine::{ModelSpec, Tensor, TensorData, check_names};
use crate::error::InferError;
use crate::tract_engine::panic_text;

pub(crate) struct OrtModel {
    session: Mutex<Session>,
}

impl OrtModel {
    pub(crate) fn load(bytes: &[u8], spec: &ModelSpec, origin: &str) -> Result<Self, InferError> {
        if let Some(p) = std::env::var_os("ORT_DYLIB_PATH")
            && !std::path::Path::new(&p).exists()
        {
            return Err(InferError::Runtime {
                reason: format!("ORT_DYLIB_PATH={} does not exist", p.to_string_lossy()),
            });
        }
        let built = catch_unwind(AssertUnwindSafe(|| -> Result<Session, ort::Error> {
            Session::builder()?
                .with_intra_threads(1)?
                .commit_from_memory(bytes)
        }))
        .map_err(|p| InferError::Runtime {
            reason: format!(
                "cannot load libonnxruntime (set ORT_DYLIB_PATH): {}",
                panic_text(p)
            ),
        })?;
        let session = built.map_err(|e| InferError::BadOnnx {
            origin: origin.to_owned(),
            reason: e.to_string(),
        })?;
        let inputs = session.inputs.iter().map(|i| i.name.clone()).collect();
        let outputs = session.outputs.iter().map(|o| o.name.clone()).collect();
        check_names(origin, spec, inputs, outputs)?;
        Ok(Self {
            session: Mutex::new(session),
        })
    }

    pub(crate) fn run(
        &self,
        inputs: &[Tensor],
        spec: &ModelSpec,
        origin: &str,
    ) -> Result<Vec<Tensor>, InferError> {
        let run_err = |e: ort::Error| InferError::Run {
            origin: origin.to_owned(),
            reason: e.to_string(),
        };
        let mut feeds: Vec<(String, DynValue)> = Vec::with_capacity(inputs.len());
        for (s, t) in spec.inputs.iter().zip(inputs) {
            let shape: Vec<i64> = t.shape.iter().map(|&d| d as i64).collect();
            let v = match &t.data {
                TensorData::F32(v) => OrtTensor::from_array((shape, v.clone()))
                    .map_err(run_err)?
                    .into_dyn(),
                TensorData::I64(v) => OrtTensor::from_array((shape, v.clone()))
                    .map_err(run_err)?
                    .into_dyn(),
            };
            feeds.push((s.name.clone(), v));
        }
        let mut session = self.session.lock().map_err(|_| InferError::Run {
            origin: origin.to_owned(),
            reason: "session lock poisoned by an earlier panic".to_owned(),
        })?;
        let outputs = session.run(feeds).map_err(run_err)?;
        spec.outputs
            .iter()
            .map(|name| {
                let v = outputs.get(name).ok_or_else(|| InferError::Output {
                    origin: origin.to_owned(),
                    name: name.clone(),
                    reason: "missing from the engine's outputs".to_owned(),
                })?;
                let (shape, data) =
                    v.try_extract_tensor::<f32>()
                        .map_err(|e| InferError::Output {
                            origin: origin.to_owned(),
                            name: name.clone(),
                            reason: e.to_string(),
                        })?;
                let shape = shape
                    .iter()
                    .map(|&d| usize::try_from(d).unwrap_or(0))
                    .collect();
                Ok(Tensor::f32(shape, data.to_vec()))
            })
            .collect()
    }
}
