//! The exported STE-VLN policy: an ONNX file + its manifest, run by a ste-infer engine.

use std::path::Path;

use ste_infer::{EngineKind, Model, Tensor};

use crate::error::PolicyError;
use crate::manifest::Manifest;
use crate::onnx_check::{self, OnnxSignature};
use crate::step::{Policy, Scores, Step, check_step};

/// The exported policy (ASTFF inside the graph). `Send + Sync`; [`Policy::step`] takes `&self`.
#[derive(Debug)]
pub struct ExportedPolicy {
    manifest: Manifest,
    model: Model,
    name: String,
}

impl ExportedPolicy {
    /// Load `<manifest>` and the ONNX file it names (beside it), check one against the other, and build the
    /// engine. Every mismatch is refused with an error that names both sides.
    pub fn load(manifest_path: &Path, engine: EngineKind) -> Result<Self, PolicyError> {
        let manifest = Manifest::load(manifest_path)?;
        let dir = manifest_path.parent().unwrap_or(Path::new("."));
        let onnx_path = dir.join(&manifest.model.file);
        let bytes = std::fs::read(&onnx_path).map_err(|source| PolicyError::Io {
            path: onnx_path.clone(),
            source,
        })?;
        Self::from_parts(manifest, &bytes, &onnx_path.display().to_string(), engine)
    }

    /// Check an already parsed manifest against model bytes and load them; `origin` names the model.
    pub fn from_parts(
        manifest: Manifest,
        bytes: &[u8],
        origin: &str,
        engine: EngineKind,
    ) -> Result<Self, PolicyError> {
        if let Some(want) = &manifest.model.sha256 {
            let found = ste_infer::sha256_hex(bytes);
            if !found.eq_ignore_ascii_case(want.trim()) {
                return Err(PolicyError::mismatch(origin, "model sha256", want, found));
            }
        }
        let sig = OnnxSignature::read(bytes, origin)?;
        onnx_check::check(&manifest, &sig, origin)?;
        let model = Model::from_bytes(bytes, manifest.model_spec(), engine, origin)?;
        if manifest.provenance() == "random-init" {
            tracing::warn!(
                origin,
                "policy weights are a random initialisation (parity test model)"
            );
        }
        tracing::info!(origin, engine = %engine, view_encoder = %manifest.view_encoder.name, "policy loaded");
        let name = format!(
            "exported:{}",
            Path::new(origin)
                .file_name()
                .map_or_else(|| origin.to_owned(), |f| f.to_string_lossy().into_owned())
        );
        Ok(Self {
            manifest,
            model,
            name,
        })
    }

    /// The manifest.
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    /// The engine running it.
    pub fn engine(&self) -> EngineKind {
        self.model.engine()
    }

    /// Run the graph on raw contract tensors (batch 1, in [`crate::INPUT_NAMES`] order); returns `scores`.
    pub fn run_raw(&self, inputs: &[Tensor]) -> Result<Tensor, PolicyError> {
        let mut out = self.model.run(inputs)?;
        out.pop().ok_or_else(|| PolicyError::BadModel {
            origin: self.model.origin().to_owned(),
            reason: "no output".into(),
        })
    }

    /// The contract tensors of a step (batch 1). n = 0 becomes one zero row with mask 0; no candidate
    /// becomes one masked candidate (the model's axes are at least 1 long).
    pub fn tensors(&self, step: &Step<'_>) -> Result<Vec<Tensor>, PolicyError> {
        let m = &self.manifest;
        let d_view = m.dims.d_view;
        check_step(step, d_view, true)?;
        let t = step.instruction;
        if t.dim != m.dims.d_text {
            return Err(PolicyError::input(
                "instruction",
                format!(
                    "token embeddings have {} dims, the policy takes {}",
                    t.dim, m.dims.d_text
                ),
            ));
        }
        let within = |axis: &str, field: &'static str, n: usize| -> Result<(), PolicyError> {
            let (lo, hi) = m.count(axis).range();
            if n < lo || n > hi {
                return Err(PolicyError::input(
                    field,
                    format!("{n} {axis}, the manifest allows {lo}..={hi}"),
                ));
            }
            Ok(())
        };
        within("tokens", "instruction", t.len)?;
        let p = step.panorama;
        let v = p.views();
        within("views", "panorama", v)?;
        let k = step.knowledge;
        let n = k.n();
        let n_rows = n.max(1);
        within("retrieved", "knowledge", n_rows)?;
        let c = step.candidates.len();
        let c_rows = c.max(1);
        within("candidates", "candidates", c_rows)?;

        let mut know = k.retrieved.clone();
        know.resize(n_rows * d_view, 0.0);
        let mut know_mask = vec![1.0f32; n];
        know_mask.resize(n_rows, 0.0);
        let sincos = |a: f32| [a.sin(), a.cos()];
        let mut cand_h = Vec::with_capacity(2 * c_rows);
        let mut cand_d = Vec::with_capacity(c_rows);
        for cand in step.candidates {
            cand_h.extend(sincos(cand.heading));
            cand_d.push(cand.distance);
        }
        let mut cand_mask = vec![1.0f32; c];
        if c == 0 {
            cand_h.extend([0.0, 1.0]);
            cand_d.push(0.0);
            cand_mask.push(0.0);
        }
        Ok(vec![
            Tensor::f32(vec![1, t.len, t.dim], t.data.clone()),
            Tensor::f32(vec![1, t.len], vec![1.0; t.len]),
            Tensor::f32(vec![1, v, d_view], p.features.clone()),
            Tensor::f32(
                vec![1, v, 2],
                p.headings.iter().flat_map(|&a| sincos(a)).collect(),
            ),
            Tensor::f32(vec![1, n_rows, d_view], know),
            Tensor::f32(vec![1, n_rows], know_mask),
            Tensor::f32(vec![1, c_rows, 2], cand_h),
            Tensor::f32(vec![1, c_rows], cand_d),
            Tensor::f32(vec![1, c_rows], cand_mask),
        ])
    }
}

impl Policy for ExportedPolicy {
    fn name(&self) -> &str {
        &self.name
    }
    fn view_encoder(&self) -> &str {
        &self.manifest.view_encoder.name
    }
    fn view_dim(&self) -> usize {
        self.manifest.dims.d_view
    }
    fn knowledge_use(&self) -> crate::manifest::KnowledgeUse {
        self.manifest.knowledge_use()
    }
    fn step(&self, step: &Step<'_>) -> Result<Scores, PolicyError> {
        let inputs = self.tensors(step)?;
        let c_rows = inputs[8].shape[1];
        let out = self.run_raw(&inputs)?;
        let origin = self.model.origin();
        let data = out.as_f32().ok_or_else(|| PolicyError::BadModel {
            origin: origin.to_owned(),
            reason: "scores are not f32".into(),
        })?;
        if out.shape != [1, c_rows + 1] || data.len() != c_rows + 1 {
            return Err(PolicyError::mismatch(
                origin,
                "output scores shape",
                format!("[1, {}]", c_rows + 1),
                format!("{:?}", out.shape),
            ));
        }
        if let Some(i) = data.iter().position(|x| x.is_nan()) {
            return Err(PolicyError::BadModel {
                origin: origin.to_owned(),
                reason: format!("score {i} is NaN"),
            });
        }
        let c = step.candidates.len();
        Ok(Scores {
            candidates: data[..c].to_vec(),
            stop: data[c_rows],
        })
    }
}
