//! The policy manifest (`<stem>.manifest.json`, CONTRACT.md): parsing and self-consistency checks.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};
use ste_infer::{DType, Dim, InputSpec, ModelSpec};

use crate::error::PolicyError;

/// `format` of a policy manifest.
pub const FORMAT: &str = "ste-vln-policy";
/// The contract version this crate implements.
pub const CONTRACT_VERSION: u32 = 1;
/// The only text encoder the runtime has (ste-infer's MiniLM).
pub const TEXT_ENCODER: &str = "all-MiniLM-L6-v2";
/// The text encoder's output the policy consumes.
pub const TEXT_ENCODER_OUTPUT: &str = "last_hidden_state";
/// Separator before event texts in I'_t (as ste-kg writes it).
pub const EVENT_TOKEN: &str = ste_kg::retrieval::EVENT_TOKEN;
/// Separator before scene texts in I'_t.
pub const SCENE_TOKEN: &str = ste_kg::retrieval::SCENE_TOKEN;

/// The inputs of the contract, in the order the runtime feeds them.
pub const INPUT_NAMES: [&str; 9] = [
    "instr_emb",
    "instr_mask",
    "view_feats",
    "view_headings",
    "know_feats",
    "know_mask",
    "cand_headings",
    "cand_dist",
    "cand_mask",
];
/// The output of the contract: one score per candidate, then STOP.
pub const OUTPUT_NAME: &str = "scores";
/// The named (count) axes of the contract.
pub const AXES: [&str; 5] = ["batch", "tokens", "views", "retrieved", "candidates"];

/// One axis of a manifest shape: a fixed size or a named count axis.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum AxisSpec {
    /// A fixed size (feature dimensions, and counts the manifest fixes).
    Fixed(u64),
    /// A named axis (`batch`, `tokens`, `views`, `retrieved`, `candidates`, or an output expression).
    Named(String),
}

impl std::fmt::Display for AxisSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AxisSpec::Fixed(n) => write!(f, "{n}"),
            AxisSpec::Named(s) => f.write_str(s),
        }
    }
}

/// One input or output of the model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TensorEntry {
    /// Name in the ONNX graph.
    pub name: String,
    /// Element type (`float32` for every tensor of contract version 1).
    pub dtype: String,
    /// Shape, one entry per axis.
    pub shape: Vec<AxisSpec>,
    /// What the tensor means (free text).
    #[serde(default)]
    pub meaning: String,
}

/// The ONNX file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelFile {
    /// File name, relative to the manifest's directory.
    pub file: String,
    /// SHA-256 of the file (lowercase hex); checked at load when present.
    #[serde(default)]
    pub sha256: Option<String>,
    /// ONNX opset of the default domain.
    pub opset: i64,
    /// What produced the file (free text).
    #[serde(default)]
    pub exporter: Option<String>,
}

/// Dimensions of the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Dims {
    /// Text token embedding dimension (384 for MiniLM).
    pub d_text: usize,
    /// View / video feature dimension (the view encoder's).
    pub d_view: usize,
    /// Hidden size d.
    pub d_model: usize,
    /// Attention heads H.
    pub heads: usize,
    /// Feed-forward hidden size as a multiple of d (0: ASTFF without its feed-forward sublayer).
    #[serde(default)]
    pub ffn_mult: usize,
}

/// The two special tokens of I'_t.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SpecialTokens {
    /// Before event texts (`<EVENT>`).
    pub event: String,
    /// Before scene texts (`<SCENE>`).
    pub scene: String,
}

/// The text encoder the instruction tokens come from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TextEncoderEntry {
    /// Model name (`all-MiniLM-L6-v2`).
    pub name: String,
    /// Which output (`last_hidden_state`: token embeddings, not pooled).
    pub output: String,
    /// Embedding dimension.
    pub dim: usize,
    /// Longest token sequence, `[CLS]` and `[SEP]` included.
    pub max_tokens: usize,
    /// The separators of I'_t.
    pub special_tokens: SpecialTokens,
    /// How the separators are tokenized (free text).
    #[serde(default)]
    pub special_token_handling: Option<String>,
}

/// The view encoder the panorama and the KG's video features come from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ViewEncoderEntry {
    /// Name; equal to the KG's `video_encoder` metadata.
    pub name: String,
    /// Feature dimension.
    pub dim: usize,
}

/// A count axis: fixed, or dynamic within bounds.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct Count {
    /// The axis has exactly this size.
    #[serde(default)]
    pub fixed: Option<usize>,
    /// The axis is dynamic.
    #[serde(default)]
    pub dynamic: Option<bool>,
    /// Smallest size (dynamic axes).
    #[serde(default)]
    pub min: Option<usize>,
    /// Largest size (dynamic axes).
    #[serde(default)]
    pub max: Option<usize>,
    /// Free text.
    #[serde(default)]
    pub note: Option<String>,
}

impl Count {
    /// The allowed range `[lo, hi]`.
    pub fn range(&self) -> (usize, usize) {
        match self.fixed {
            Some(n) => (n, n),
            None => (self.min.unwrap_or(1), self.max.unwrap_or(usize::MAX)),
        }
    }
}

/// The knowledge a policy reads, as it was trained (the paper's ablation, Tables IV/V): the
/// augmented instruction I′ₜ (text knowledge, `<EVENT>`/`<SCENE>`) or the plain one, and the
/// retrieved video features F̂ₙ (visual knowledge, ASTFF) or n = 0. A runtime feeds a policy what
/// it was trained on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KnowledgeUse {
    /// I′ₜ augmented (else the plain instruction).
    pub augmented_instruction: bool,
    /// F̂ₙ (else knowledge off: n = 0).
    pub retrieved_features: bool,
}

impl KnowledgeUse {
    /// Both kinds of knowledge (`full`).
    pub const FULL: KnowledgeUse = KnowledgeUse {
        augmented_instruction: true,
        retrieved_features: true,
    };
    /// The variant names of `weights.variant`.
    pub const VARIANTS: [&'static str; 4] = ["full", "knowledge_off", "text_only", "visual_only"];

    /// The knowledge of a `weights.variant` name.
    pub fn from_variant(name: &str) -> Option<KnowledgeUse> {
        let (a, r) = match name {
            "full" => (true, true),
            "knowledge_off" => (false, false),
            "text_only" => (true, false),
            "visual_only" => (false, true),
            _ => return None,
        };
        Some(KnowledgeUse {
            augmented_instruction: a,
            retrieved_features: r,
        })
    }
}

/// The parsed manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Always [`FORMAT`].
    pub format: String,
    /// The contract version ([`CONTRACT_VERSION`]).
    pub contract_version: u32,
    /// The ONNX file.
    pub model: ModelFile,
    /// Dimensions.
    pub dims: Dims,
    /// Text encoder.
    pub text_encoder: TextEncoderEntry,
    /// View encoder.
    pub view_encoder: ViewEncoderEntry,
    /// Count axes by name (`batch`, `tokens`, `views`, `retrieved`, `candidates`).
    pub counts: BTreeMap<String, Count>,
    /// Inputs.
    pub inputs: Vec<TensorEntry>,
    /// Outputs.
    pub outputs: Vec<TensorEntry>,
    /// Where STOP is in `scores` (`last`).
    pub stop_index: String,
    /// Where the weights came from: `provenance` (`random-init` or `trained`), training command, seed,
    /// data hash, ...
    pub weights: serde_json::Map<String, serde_json::Value>,
}

impl Manifest {
    /// Parse and check a manifest file.
    pub fn load(path: &Path) -> Result<Self, PolicyError> {
        let bytes = std::fs::read(path).map_err(|source| PolicyError::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::from_json(&bytes, &path.display().to_string())
    }

    /// Parse and check manifest bytes; `origin` names them in errors.
    pub fn from_json(bytes: &[u8], origin: &str) -> Result<Self, PolicyError> {
        let m: Manifest = serde_json::from_slice(bytes).map_err(|e| {
            PolicyError::manifest(
                origin,
                format!("line {} column {}", e.line(), e.column()),
                e.to_string(),
            )
        })?;
        m.validate(origin)?;
        Ok(m)
    }

    /// The weights' provenance (`random-init`, `trained`, ...).
    pub fn provenance(&self) -> &str {
        self.weights
            .get("provenance")
            .and_then(|v| v.as_str())
            .unwrap_or("")
    }

    /// Which knowledge the weights were trained with: `weights.variant` (`full`, `knowledge_off`,
    /// `text_only`, `visual_only`; absent: `full`). Checked at load.
    pub fn knowledge_use(&self) -> KnowledgeUse {
        self.weights
            .get("variant")
            .and_then(|v| v.as_str())
            .and_then(KnowledgeUse::from_variant)
            .unwrap_or(KnowledgeUse::FULL)
    }

    /// The count axis `name` (present after validation).
    pub fn count(&self, name: &str) -> Count {
        self.counts.get(name).cloned().unwrap_or_default()
    }

    /// The contract's expected shape of `name` under these dimensions.
    fn expected_shape(&self, name: &str) -> Vec<AxisSpec> {
        let n = |s: &str| AxisSpec::Named(s.to_owned());
        let f = |k: usize| AxisSpec::Fixed(k as u64);
        let d = &self.dims;
        match name {
            "instr_emb" => vec![n("batch"), n("tokens"), f(d.d_text)],
            "instr_mask" => vec![n("batch"), n("tokens")],
            "view_feats" => vec![n("batch"), n("views"), f(d.d_view)],
            "view_headings" => vec![n("batch"), n("views"), f(2)],
            "know_feats" => vec![n("batch"), n("retrieved"), f(d.d_view)],
            "know_mask" => vec![n("batch"), n("retrieved")],
            "cand_headings" => vec![n("batch"), n("candidates"), f(2)],
            "cand_dist" | "cand_mask" => vec![n("batch"), n("candidates")],
            _ => vec![n("batch"), n("candidates + 1")],
        }
    }

    fn validate(&self, origin: &str) -> Result<(), PolicyError> {
        let err = |field: &str, reason: String| Err(PolicyError::manifest(origin, field, reason));
        if self.format != FORMAT {
            return err("format", format!("{:?}, expected {FORMAT:?}", self.format));
        }
        if self.contract_version != CONTRACT_VERSION {
            return err(
                "contract_version",
                format!(
                    "{} is not supported (this runtime implements {CONTRACT_VERSION})",
                    self.contract_version
                ),
            );
        }
        match self.weights.get("variant") {
            None => {}
            Some(v) if v.as_str().and_then(KnowledgeUse::from_variant).is_some() => {}
            Some(v) => {
                return err(
                    "weights.variant",
                    format!("{v}: expected one of {:?}", KnowledgeUse::VARIANTS),
                );
            }
        }
        if self.model.file.is_empty()
            || self.model.file.contains('/')
            || self.model.file.contains('\\')
        {
            return err(
                "model.file",
                format!(
                    "{:?} must be a file name beside the manifest",
                    self.model.file
                ),
            );
        }
        let d = &self.dims;
        if d.d_text == 0 || d.d_view == 0 || d.d_model == 0 || d.heads == 0 {
            return err("dims", format!("{d:?} has a zero dimension"));
        }
        if !d.d_model.is_multiple_of(d.heads) {
            return err(
                "dims.heads",
                format!(
                    "d_model {} is not a multiple of heads {}",
                    d.d_model, d.heads
                ),
            );
        }
        let te = &self.text_encoder;
        if te.name != TEXT_ENCODER {
            return err(
                "text_encoder.name",
                format!("{:?}: the runtime has only {TEXT_ENCODER:?}", te.name),
            );
        }
        if te.output != TEXT_ENCODER_OUTPUT {
            return err(
                "text_encoder.output",
                format!("{:?}, expected {TEXT_ENCODER_OUTPUT:?}", te.output),
            );
        }
        if te.dim != d.d_text {
            return err(
                "text_encoder.dim",
                format!("{} but dims.d_text is {}", te.dim, d.d_text),
            );
        }
        if te.dim != ste_infer::MINILM_DIM {
            return err(
                "text_encoder.dim",
                format!("{}, {TEXT_ENCODER} has {}", te.dim, ste_infer::MINILM_DIM),
            );
        }
        if te.max_tokens == 0 || te.max_tokens > ste_infer::MAX_TOKENS {
            return err(
                "text_encoder.max_tokens",
                format!("{} not in 1..={}", te.max_tokens, ste_infer::MAX_TOKENS),
            );
        }
        if te.special_tokens.event != EVENT_TOKEN || te.special_tokens.scene != SCENE_TOKEN {
            return err(
                "text_encoder.special_tokens",
                format!(
                    "{:?}, the KG's augmentation writes {EVENT_TOKEN:?} and {SCENE_TOKEN:?}",
                    te.special_tokens
                ),
            );
        }
        if self.view_encoder.name.trim().is_empty() {
            return err("view_encoder.name", "empty".into());
        }
        if self.view_encoder.dim != d.d_view {
            return err(
                "view_encoder.dim",
                format!("{} but dims.d_view is {}", self.view_encoder.dim, d.d_view),
            );
        }
        for axis in AXES {
            let Some(c) = self.counts.get(axis) else {
                return err("counts", format!("axis {axis:?} missing"));
            };
            let (lo, hi) = c.range();
            if lo == 0 || lo > hi {
                return err(
                    &format!("counts.{axis}"),
                    format!("range {lo}..={hi} is empty or starts at 0"),
                );
            }
        }
        if self.count("batch").fixed != Some(1) {
            return err(
                "counts.batch",
                "must be fixed at 1 (the runtime runs one decision at a time)".into(),
            );
        }
        if let Some(extra) = self.counts.keys().find(|k| !AXES.contains(&k.as_str())) {
            return err(
                "counts",
                format!("unknown axis {extra:?} (allowed: {AXES:?})"),
            );
        }
        let names: Vec<&str> = self.inputs.iter().map(|i| i.name.as_str()).collect();
        if names != INPUT_NAMES {
            return err(
                "inputs",
                format!("names {names:?}, the contract's are {INPUT_NAMES:?} (in that order)"),
            );
        }
        if self.outputs.len() != 1 || self.outputs[0].name != OUTPUT_NAME {
            let outs: Vec<&str> = self.outputs.iter().map(|o| o.name.as_str()).collect();
            return err(
                "outputs",
                format!("{outs:?}, the contract's is [{OUTPUT_NAME:?}]"),
            );
        }
        if self.stop_index != "last" {
            return err(
                "stop_index",
                format!("{:?}, expected \"last\"", self.stop_index),
            );
        }
        for (i, t) in self.inputs.iter().chain(&self.outputs).enumerate() {
            let field = if i < self.inputs.len() {
                format!("inputs[{i}] ({})", t.name)
            } else {
                format!("outputs[{}] ({})", i - self.inputs.len(), t.name)
            };
            if t.dtype != "float32" {
                return err(
                    &format!("{field}.dtype"),
                    format!("{:?}, the contract's is \"float32\"", t.dtype),
                );
            }
            let want = self.expected_shape(&t.name);
            if !shape_agrees(&t.shape, &want, self) {
                return err(
                    &format!("{field}.shape"),
                    format!(
                        "{}, the contract with these dims and counts gives {}",
                        fmt_shape(&t.shape),
                        fmt_shape(&want)
                    ),
                );
            }
        }
        match self.weights.get("provenance").and_then(|v| v.as_str()) {
            Some(p) if !p.trim().is_empty() => {}
            _ => return err("weights.provenance", "missing or empty".into()),
        }
        Ok(())
    }

    /// The engine-level spec: batch pinned to 1, named axes dynamic (or fixed where the manifest fixes
    /// them), feature axes fixed.
    pub fn model_spec(&self) -> ModelSpec {
        let inputs = self
            .inputs
            .iter()
            .map(|t| {
                let shape = t
                    .shape
                    .iter()
                    .map(|a| match a {
                        AxisSpec::Fixed(n) => Dim::Fixed(*n as usize),
                        AxisSpec::Named(s) => match self.count(s).fixed {
                            Some(n) => Dim::Fixed(n),
                            None => Dim::Dynamic(s.clone()),
                        },
                    })
                    .collect();
                InputSpec::new(t.name.clone(), DType::F32, shape)
            })
            .collect();
        ModelSpec {
            inputs,
            outputs: vec![OUTPUT_NAME.to_owned()],
        }
    }
}

/// A named axis may be written as its fixed count instead of its name.
fn shape_agrees(got: &[AxisSpec], want: &[AxisSpec], m: &Manifest) -> bool {
    got.len() == want.len()
        && got.iter().zip(want).all(|(g, w)| match (g, w) {
            (a, b) if a == b => true,
            (AxisSpec::Fixed(k), AxisSpec::Named(name)) => m.count(name).fixed == Some(*k as usize),
            _ => false,
        })
}

pub(crate) fn fmt_shape(shape: &[AxisSpec]) -> String {
    let parts: Vec<String> = shape.iter().map(ToString::to_string).collect();
    format!("[{}]", parts.join(", "))
}
