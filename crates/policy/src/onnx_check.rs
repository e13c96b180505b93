//! What the ONNX file itself declares (inputs, outputs, opset, `ste.*` metadata), compared with the manifest
//! before any engine sees the bytes.

use prost::Message;
use tract_onnx::pb;

use crate::error::PolicyError;
use crate::manifest::{AxisSpec, Manifest};

/// One declared axis of an ONNX value.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum OnnxAxis {
    /// `dim_value`.
    Fixed(i64),
    /// `dim_param`.
    Param(String),
    /// Neither (unknown).
    Unknown,
}

impl std::fmt::Display for OnnxAxis {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            OnnxAxis::Fixed(n) => write!(f, "{n}"),
            OnnxAxis::Param(s) => f.write_str(s),
            OnnxAxis::Unknown => f.write_str("?"),
        }
    }
}

/// A declared graph input or output.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OnnxValue {
    /// Name.
    pub name: String,
    /// ONNX `TensorProto.DataType` (1 = float32, 7 = int64, ...); 0 when absent.
    pub elem_type: i32,
    /// Declared shape; `None` when the graph declares none.
    pub shape: Option<Vec<OnnxAxis>>,
}

/// What an ONNX file declares.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OnnxSignature {
    /// Graph inputs that are not initializers, in graph order.
    pub inputs: Vec<OnnxValue>,
    /// Graph outputs, in graph order.
    pub outputs: Vec<OnnxValue>,
    /// Opset of the default domain, if imported.
    pub opset: Option<i64>,
    /// `metadata_props`.
    pub metadata: Vec<(String, String)>,
}

impl OnnxSignature {
    /// Decode the protobuf (no engine involved). Truncated or garbage bytes are [`PolicyError::BadModel`].
    pub fn read(bytes: &[u8], origin: &str) -> Result<Self, PolicyError> {
        let bad = |reason: String| PolicyError::BadModel {
            origin: origin.to_owned(),
            reason,
        };
        if bytes.is_empty() {
            return Err(bad("empty file".into()));
        }
        let model = pb::ModelProto::decode(bytes).map_err(|e| bad(format!("protobuf: {e}")))?;
        let graph = model.graph.ok_or_else(|| bad("no graph".into()))?;
        let inits: std::collections::HashSet<&str> =
            graph.initializer.iter().map(|t| t.name.as_str()).collect();
        let value = |v: &pb::ValueInfoProto| {
            let tensor = v.r#type.as_ref().and_then(|t| match &t.value {
                Some(pb::type_proto::Value::TensorType(t)) => Some(t),
                _ => None,
            });
            OnnxValue {
                name: v.name.clone(),
                elem_type: tensor.map_or(0, |t| t.elem_type),
                shape: tensor.and_then(|t| t.shape.as_ref()).map(|s| {
                    s.dim
                        .iter()
                        .map(|d| match &d.value {
                            Some(pb::tensor_shape_proto::dimension::Value::DimValue(n)) => {
                                OnnxAxis::Fixed(*n)
                            }
                            Some(pb::tensor_shape_proto::dimension::Value::DimParam(p)) => {
                                OnnxAxis::Param(p.clone())
                            }
                            None => OnnxAxis::Unknown,
                        })
                        .collect()
                }),
            }
        };
        let inputs = graph
            .input
            .iter()
            .filter(|v| !inits.contains(v.name.as_str()))
            .map(value)
            .collect();
        let outputs = graph.output.iter().map(value).collect();
        let opset = model
            .opset_import
            .iter()
            .find(|o| o.domain.is_empty() || o.domain == "ai.onnx")
            .map(|o| o.version);
        let metadata = model
            .metadata_props
            .iter()
            .map(|p| (p.key.clone(), p.value.clone()))
            .collect();
        Ok(Self {
            inputs,
            outputs,
            opset,
            metadata,
        })
    }

    /// A metadata value.
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.metadata
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }
}

fn dtype_name(elem_type: i32) -> String {
    match elem_type {
        0 => "undeclared".into(),
        1 => "float32".into(),
        6 => "int32".into(),
        7 => "int64".into(),
        10 => "float16".into(),
        11 => "float64".into(),
        other => format!("ONNX type {other}"),
    }
}

fn fmt_onnx_shape(s: &Option<Vec<OnnxAxis>>) -> String {
    match s {
        None => "no declared shape".into(),
        Some(v) => {
            let parts: Vec<String> = v.iter().map(ToString::to_string).collect();
            format!("[{}]", parts.join(", "))
        }
    }
}

/// Refuse a model whose declared signature or metadata differ from the manifest (errors name both sides).
pub fn check(man: &Manifest, sig: &OnnxSignature, origin: &str) -> Result<(), PolicyError> {
    let names = |v: &[OnnxValue]| -> Vec<String> { v.iter().map(|x| x.name.clone()).collect() };
    let man_in: Vec<String> = man.inputs.iter().map(|t| t.name.clone()).collect();
    let mut a = man_in.clone();
    let mut b = names(&sig.inputs);
    a.sort();
    b.sort();
    if a != b {
        return Err(PolicyError::mismatch(
            origin,
            "input names",
            format!("{man_in:?}"),
            format!("{:?}", names(&sig.inputs)),
        ));
    }
    let man_out: Vec<String> = man.outputs.iter().map(|t| t.name.clone()).collect();
    if let Some(missing) = man_out
        .iter()
        .find(|n| !sig.outputs.iter().any(|o| &o.name == *n))
    {
        return Err(PolicyError::mismatch(
            origin,
            format!("output {missing:?}"),
            format!("{man_out:?}"),
            format!("{:?}", names(&sig.outputs)),
        ));
    }
    for (entry, is_input) in man
        .inputs
        .iter()
        .map(|e| (e, true))
        .chain(man.outputs.iter().map(|e| (e, false)))
    {
        let list = if is_input { &sig.inputs } else { &sig.outputs };
        let Some(v) = list.iter().find(|v| v.name == entry.name) else {
            continue; // checked above
        };
        let kind = if is_input { "input" } else { "output" };
        if dtype_name(v.elem_type) != entry.dtype {
            return Err(PolicyError::mismatch(
                origin,
                format!("{kind} {} dtype", entry.name),
                &entry.dtype,
                dtype_name(v.elem_type),
            ));
        }
        let Some(shape) = &v.shape else {
            continue; // an undeclared shape is checked by the engine when it loads
        };
        let man_shape = crate::manifest::fmt_shape(&entry.shape);
        if shape.len() != entry.shape.len() {
            return Err(PolicyError::mismatch(
                origin,
                format!("{kind} {} rank", entry.name),
                &man_shape,
                fmt_onnx_shape(&v.shape),
            ));
        }
        for (axis, (m, o)) in entry.shape.iter().zip(shape).enumerate() {
            let agree = match (m, o) {
                (_, OnnxAxis::Unknown | OnnxAxis::Param(_)) => {
                    // A symbolic model axis accepts any size; a fixed manifest size narrows it.
                    true
                }
                (AxisSpec::Fixed(k), OnnxAxis::Fixed(n)) => *k as i64 == *n,
                (AxisSpec::Named(name), OnnxAxis::Fixed(n)) => {
                    // The model fixes a count axis: only right if the manifest fixes it to the same size.
                    man.count(name).fixed.is_some_and(|k| k as i64 == *n)
                        || (!is_input && *n >= 1 && name.contains('+'))
                }
            };
            if !agree {
                return Err(PolicyError::mismatch(
                    origin,
                    format!("{kind} {} axis {axis}", entry.name),
                    &man_shape,
                    fmt_onnx_shape(&v.shape),
                ));
            }
        }
    }
    if let Some(op) = sig.opset
        && op != man.model.opset
    {
        return Err(PolicyError::mismatch(origin, "opset", man.model.opset, op));
    }
    let d = &man.dims;
    let wanted: [(&str, String); 8] = [
        ("ste.format", man.format.clone()),
        ("ste.contract_version", man.contract_version.to_string()),
        ("ste.text_encoder", man.text_encoder.name.clone()),
        ("ste.view_encoder", man.view_encoder.name.clone()),
        ("ste.d_text", d.d_text.to_string()),
        ("ste.d_view", d.d_view.to_string()),
        ("ste.d_model", d.d_model.to_string()),
        ("ste.heads", d.heads.to_string()),
    ];
    for (key, want) in wanted {
        match sig.meta(key) {
            Some(v) if v == want => {}
            Some(v) => {
                return Err(PolicyError::mismatch(
                    origin,
                    format!("metadata {key}"),
                    want,
                    v,
                ));
            }
            None => {
                return Err(PolicyError::mismatch(
                    origin,
                    format!("metadata {key}"),
                    want,
                    "no such metadata_props entry",
                ));
            }
        }
    }
    Ok(())
}
