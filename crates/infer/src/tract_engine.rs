//! The tract-onnx backend.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Arc;

use tract_onnx::prelude::*;

use crate::engine::{DType, Dim, ModelSpec, Tensor as StTensor, TensorData, check_names};
use crate::error::InferError;

pub(crate) struct TractModel {
    plan: Arc<TypedRunnableModel>,
    /// Number of inputs (in spec order, see `set_input_names`).
    n_inputs: usize,
}

pub(crate) fn panic_text(p: Box<dyn std::any::Any + Send>) -> String {
    p.downcast_ref::<String>()
        .cloned()
        .or_else(|| p.downcast_ref::<&str>().map(|s| (*s).to_owned()))
        .unwrap_or_else(|| "panic without a message".to_owned())
}

fn bad(origin: &str, e: impl std::fmt::Display) -> InferError {
    InferError::BadOnnx {
        origin: origin.to_owned(),
        reason: e.to_string(),
    }
}

impl TractModel {
    pub(crate) fn load(bytes: &[u8], spec: &ModelSpec, origin: &str) -> Result<Self, InferError> {
        // tract's ONNX importer indexes into the graph and may panic on malformed protobufs: contain it.
        let result = catch_unwind(AssertUnwindSafe(|| Self::load_inner(bytes, spec, origin)));
        match result {
            Ok(r) => r,
            Err(panic) => Err(bad(
                origin,
                format!("tract importer panicked: {}", panic_text(panic)),
            )),
        }
    }

    fn load_inner(bytes: &[u8], spec: &ModelSpec, origin: &str) -> Result<Self, InferError> {
        let onnx = tract_onnx::onnx()
            .with_ignore_value_info(true)
            .with_ignore_output_shapes(true);
        let mut model = onnx
            .model_for_read(&mut &*bytes)
            .map_err(|e| bad(origin, format!("{e:#}")))?;
        let graph_inputs: Vec<String> = model
            .input_outlets()
            .map_err(|e| bad(origin, format!("{e:#}")))?
            .iter()
            .map(|o| model.node(o.node).name.clone())
            .collect();
        let graph_outputs: Vec<String> = model
            .output_outlets()
            .map_err(|e| bad(origin, format!("{e:#}")))?
            .iter()
            .map(|o| {
                model
                    .outlet_label(*o)
                    .map(str::to_owned)
                    .unwrap_or_else(|| model.node(o.node).name.clone())
            })
            .collect();
        check_names(origin, spec, graph_inputs.clone(), graph_outputs.clone())?;

        // Select outputs in spec order, inputs in spec order, and pin their facts.
        model
            .select_outputs_by_name(spec.outputs.iter().map(String::as_str))
            .map_err(|e| bad(origin, format!("{e:#}")))?;
        model
            .set_input_names(spec.inputs.iter().map(|i| i.name.as_str()))
            .map_err(|e| bad(origin, format!("{e:#}")))?;
        for (ix, input) in spec.inputs.iter().enumerate() {
            let dims: TVec<TDim> = input
                .shape
                .iter()
                .map(|d| match d {
                    Dim::Fixed(n) => TDim::from(*n as i64),
                    Dim::Dynamic(name) => TDim::Sym(model.symbols.sym(name)),
                })
                .collect();
            let dt = match input.dtype {
                DType::F32 => f32::datum_type(),
                DType::I64 => i64::datum_type(),
            };
            model
                .set_input_fact(ix, InferenceFact::dt_shape(dt, dims))
                .map_err(|e| bad(origin, format!("input {}: {e:#}", input.name)))?;
        }
        let typed = model
            .into_optimized()
            .map_err(|e| bad(origin, format!("{e:#}")))?;
        let plan = typed
            .into_runnable()
            .map_err(|e| bad(origin, format!("{e:#}")))?;
        Ok(Self {
            plan,
            n_inputs: spec.inputs.len(),
        })
    }

    pub(crate) fn run(
        &self,
        inputs: &[StTensor],
        origin: &str,
    ) -> Result<Vec<StTensor>, InferError> {
        let run_err = |e: TractError| InferError::Run {
            origin: origin.to_owned(),
            reason: format!("{e:#}"),
        };
        let mut tv: TVec<TValue> = TVec::with_capacity(self.n_inputs);
        for t in inputs {
            let tensor = match &t.data {
                TensorData::F32(v) => tract_onnx::prelude::Tensor::from_shape(&t.shape, v),
                TensorData::I64(v) => tract_onnx::prelude::Tensor::from_shape(&t.shape, v),
            }
            .map_err(run_err)?;
            tv.push(tensor.into_tvalue());
        }
        // Contain engine panics (e.g. an index kernel fed an out-of-range id) as a typed error.
        let out = catch_unwind(AssertUnwindSafe(|| self.plan.run(tv)))
            .map_err(|p| InferError::Run {
                origin: origin.to_owned(),
                reason: format!("engine panicked: {}", panic_text(p)),
            })?
            .map_err(run_err)?;
        out.into_iter()
            .enumerate()
            .map(|(i, v)| {
                let shape = v.shape().to_vec();
                let view = v
                    .to_plain_array_view::<f32>()
                    .map_err(|e| InferError::Output {
                        origin: origin.to_owned(),
                        name: format!("#{i}"),
                        reason: format!("not f32: {e:#}"),
                    })?;
                Ok(StTensor::f32(shape, view.iter().copied().collect()))
            })
            .collect()
    }
}
