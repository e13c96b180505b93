//! The all-MiniLM-L6-v2 sentence encoder: tokenizer, BERT forward in ONNX, mean pooling, L2 normalisation.

use std::path::{Path, PathBuf};

use tokenizers::{PaddingParams, Tokenizer, TruncationParams};

use crate::engine::{
    DType, Dim, EngineKind, InputSpec, Model, ModelSpec, Tensor, read_file, verify_sha256,
};
use crate::error::InferError;

/// Embedding dimension of all-MiniLM-L6-v2.
pub const MINILM_DIM: usize = 384;
/// Maximum number of tokens per text, `[CLS]` and `[SEP]` included (sentence-transformers' `max_seq_length`).
pub const MAX_TOKENS: usize = 256;
/// Directory name of the model under `<repo>/.cache/models/`.
pub const MINILM_DIR_NAME: &str = "all-MiniLM-L6-v2";
/// SHA-256 of `model.onnx` as built by `scripts/fetch_models.sh` (keep in sync with the script).
pub const MINILM_ONNX_SHA256: &str =
    "e35e08a1c68759a272aa36c78747799c0e9b57a0dd103d8317f2e5f04de3b6f5";
/// SHA-256 of the bundled `tokenizer.json` (keep in sync with `scripts/fetch_models.sh`).
pub const MINILM_TOKENIZER_SHA256: &str =
    "be50c3628f2bf5bb5e3a7f17b1f74611b2561a3a27eeab05e5aa30f411572037";

/// Token ids, attention mask and token type ids of one text.
type Tokens = (Vec<u32>, Vec<u32>, Vec<u32>);

/// Options for [`TextEncoder::load_with`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EncoderOptions {
    /// Engine that runs the BERT graph.
    pub engine: EngineKind,
    /// Check `model.onnx` and `tokenizer.json` against [`MINILM_ONNX_SHA256`] and [`MINILM_TOKENIZER_SHA256`].
    /// Turn off only for another export of the same model (e.g. made with torch).
    pub verify_sha256: bool,
}

impl Default for EncoderOptions {
    fn default() -> Self {
        Self {
            engine: EngineKind::Tract,
            verify_sha256: true,
        }
    }
}

/// A sentence encoder: text → 384-d unit vector, equal to sentence-transformers' all-MiniLM-L6-v2.
///
/// `Send + Sync`; [`encode`](Self::encode) takes `&self`.
///
/// The model directory holds `model.onnx` (inputs `input_ids`, `attention_mask`, `token_type_ids`: int64
/// `[1, sequence]`; output `last_hidden_state`: f32 `[1, sequence, 384]`) and `tokenizer.json`, as made by
/// `scripts/fetch_models.sh`.
#[derive(Debug)]
pub struct TextEncoder {
    tokenizer: Tokenizer,
    model: Model,
    dir: PathBuf,
}

/// The spec of the MiniLM ONNX graph, batch pinned to 1.
pub fn minilm_spec() -> ModelSpec {
    let shape = || vec![Dim::Fixed(1), Dim::Dynamic("sequence".to_owned())];
    ModelSpec {
        inputs: ["input_ids", "attention_mask", "token_type_ids"]
            .into_iter()
            .map(|n| InputSpec::new(n, DType::I64, shape()))
            .collect(),
        outputs: vec!["last_hidden_state".to_owned()],
    }
}

impl TextEncoder {
    /// Load from `model_dir` with tract, checking the SHA-256 of `model.onnx` and `tokenizer.json`.
    pub fn load(model_dir: &Path) -> Result<Self, InferError> {
        Self::load_with(model_dir, &EncoderOptions::default())
    }

    /// Load from `model_dir` with explicit options.
    pub fn load_with(model_dir: &Path, opts: &EncoderOptions) -> Result<Self, InferError> {
        let tok_path = model_dir.join("tokenizer.json");
        let tok_bytes = read_file(&tok_path)?;
        if opts.verify_sha256 {
            verify_sha256(
                &tok_bytes,
                MINILM_TOKENIZER_SHA256,
                &tok_path.display().to_string(),
            )?;
        }
        let tokenizer = configure_tokenizer(&tok_bytes, &tok_path)?;
        let onnx_path = model_dir.join("model.onnx");
        let sha = opts.verify_sha256.then_some(MINILM_ONNX_SHA256);
        let model = Model::load(&onnx_path, minilm_spec(), opts.engine, sha)?;
        tracing::info!(dir = %model_dir.display(), engine = %opts.engine, "text encoder loaded");
        Ok(Self {
            tokenizer,
            model,
            dir: model_dir.to_owned(),
        })
    }

    /// Where the model is looked for by default:
    ///
    /// 1. `$STE_MODEL_DIR` if set (the directory holding `model.onnx` and `tokenizer.json`);
    /// 2. else `<repo>/.cache/models/all-MiniLM-L6-v2`, where `<repo>` is `$STE_REPO_ROOT` if set, else the
    ///    first ancestor of the current directory, then of the running executable, that contains
    ///    `scripts/fetch_models.sh`, else the workspace this crate was compiled in.
    pub fn default_dir() -> PathBuf {
        if let Some(d) = std::env::var_os("STE_MODEL_DIR") {
            return PathBuf::from(d);
        }
        repo_root().join(".cache/models").join(MINILM_DIR_NAME)
    }

    /// Embedding dimension (384).
    pub fn dim(&self) -> usize {
        MINILM_DIM
    }

    /// The directory the encoder was loaded from.
    pub fn model_dir(&self) -> &Path {
        &self.dir
    }

    /// The underlying model (engine, spec).
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Token ids of `text` as the encoder sees them: `[CLS] … [SEP]`, lowercased WordPiece, at most
    /// [`MAX_TOKENS`] (longer texts are truncated at the end, as sentence-transformers does).
    pub fn token_ids(&self, text: &str) -> Result<Vec<u32>, InferError> {
        Ok(self.tokenize(text)?.0)
    }

    fn tokenize(&self, text: &str) -> Result<Tokens, InferError> {
        let enc = self
            .tokenizer
            .encode(text, true)
            .map_err(|e| InferError::Tokenize {
                preview: text.chars().take(40).collect(),
                reason: e.to_string(),
            })?;
        Ok((
            enc.get_ids().to_vec(),
            enc.get_attention_mask().to_vec(),
            enc.get_type_ids().to_vec(),
        ))
    }

    /// Encode one text into a unit-length 384-d vector (mean of the last hidden states over the attention mask,
    /// then L2-normalised), equal to `SentenceTransformer("all-MiniLM-L6-v2").encode(text)`.
    ///
    /// Defined edge cases:
    /// - a text that yields no word token (empty, only whitespace or control characters) is
    ///   [`InferError::EmptyText`], not a vector of `[CLS] [SEP]`;
    /// - a text longer than [`MAX_TOKENS`] tokens (about 1000 characters of English) is truncated to its first
    ///   254 word pieces; the rest does not change the vector (10 000 characters encode in the same time as
    ///   1 000, plus tokenizing).
    pub fn encode(&self, text: &str) -> Result<Vec<f32>, InferError> {
        if text.trim().is_empty() {
            return Err(InferError::EmptyText);
        }
        let (ids, mask, types) = self.tokenize(text)?;
        if ids.len() <= 2 {
            return Err(InferError::EmptyText);
        }
        let n = ids.len();
        let to_i64 = |v: &[u32]| v.iter().map(|&x| i64::from(x)).collect::<Vec<_>>();
        let out = self.model.run(&[
            Tensor::i64(vec![1, n], to_i64(&ids)),
            Tensor::i64(vec![1, n], to_i64(&mask)),
            Tensor::i64(vec![1, n], to_i64(&types)),
        ])?;
        let bad_out = |reason: String| InferError::Output {
            origin: self.model.origin().to_owned(),
            name: "last_hidden_state".to_owned(),
            reason,
        };
        let hidden = out.first().ok_or_else(|| bad_out("missing".to_owned()))?;
        if hidden.shape != [1, n, MINILM_DIM] {
            return Err(bad_out(format!(
                "shape {:?}, expected [1, {n}, {MINILM_DIM}]",
                hidden.shape
            )));
        }
        let h = hidden
            .as_f32()
            .ok_or_else(|| bad_out("not f32".to_owned()))?;
        Ok(mean_pool_normalize(h, &mask, MINILM_DIM))
    }
}

impl TextEncoder {
    /// Token-level embeddings of `text` (for the policy's augmented instruction): the BERT
    /// `last_hidden_state` rows `[CLS] … [SEP]` (not pooled, not normalised), as `(values, tokens)` with
    /// `values.len() == tokens * 384`. Same tokenization and edge cases as [`encode`](Self::encode).
    pub fn encode_tokens(&self, text: &str) -> Result<(Vec<f32>, usize), InferError> {
        if text.trim().is_empty() {
            return Err(InferError::EmptyText);
        }
        let (ids, mask, types) = self.tokenize(text)?;
        if ids.len() <= 2 {
            return Err(InferError::EmptyText);
        }
        let n = ids.len();
        let to_i64 = |v: &[u32]| v.iter().map(|&x| i64::from(x)).collect::<Vec<_>>();
        let mut out = self.model.run(&[
            Tensor::i64(vec![1, n], to_i64(&ids)),
            Tensor::i64(vec![1, n], to_i64(&mask)),
            Tensor::i64(vec![1, n], to_i64(&types)),
        ])?;
        let bad_out = |reason: String| InferError::Output {
            origin: self.model.origin().to_owned(),
            name: "last_hidden_state".to_owned(),
            reason,
        };
        let hidden = out.pop().ok_or_else(|| bad_out("missing".to_owned()))?;
        if hidden.shape != [1, n, MINILM_DIM] {
            return Err(bad_out(format!(
                "shape {:?}, expected [1, {n}, {MINILM_DIM}]",
                hidden.shape
            )));
        }
        match hidden.data {
            crate::engine::TensorData::F32(v) => Ok((v, n)),
            crate::engine::TensorData::I64(_) => Err(bad_out("not f32".to_owned())),
        }
    }
}

/// Mean of the rows of `hidden` (`[tokens, dim]`, row-major) weighted by `mask`, then L2-normalised.
///
/// Matches sentence-transformers: the divisor is clamped at 1e-9 and the norm at 1e-12.
pub fn mean_pool_normalize(hidden: &[f32], mask: &[u32], dim: usize) -> Vec<f32> {
    let mut acc = vec![0f64; dim];
    let mut count = 0f64;
    for (row, &m) in hidden.chunks_exact(dim).zip(mask) {
        if m == 0 {
            continue;
        }
        count += f64::from(m);
        for (a, &x) in acc.iter_mut().zip(row) {
            *a += f64::from(m) * f64::from(x);
        }
    }
    let count = count.max(1e-9);
    acc.iter_mut().for_each(|a| *a /= count);
    let norm = acc.iter().map(|a| a * a).sum::<f64>().sqrt().max(1e-12);
    acc.iter().map(|a| (a / norm) as f32).collect()
}

fn configure_tokenizer(bytes: &[u8], path: &Path) -> Result<Tokenizer, InferError> {
    let err = |reason: String| InferError::Tokenizer {
        path: path.to_owned(),
        reason,
    };
    let mut tok = Tokenizer::from_bytes(bytes).map_err(|e| err(e.to_string()))?;
    // The bundled tokenizer.json pads and truncates at 128; sentence-transformers uses no padding and 256.
    tok.with_padding(None::<PaddingParams>);
    tok.with_truncation(Some(TruncationParams {
        max_length: MAX_TOKENS,
        ..TruncationParams::default()
    }))
    .map_err(|e| err(e.to_string()))?;
    Ok(tok)
}

/// The repository root used by [`TextEncoder::default_dir`].
pub fn repo_root() -> PathBuf {
    if let Some(r) = std::env::var_os("STE_REPO_ROOT") {
        return PathBuf::from(r);
    }
    let marker = |d: &Path| d.join("scripts/fetch_models.sh").is_file();
    let starts = [std::env::current_dir().ok(), std::env::current_exe().ok()];
    for start in starts.into_iter().flatten() {
        if let Some(found) = start.ancestors().find(|d| marker(d)) {
            return found.to_owned();
        }
    }
    // Compiled-in fallback: crates/infer/../..
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Brute-force reference: masked mean then divide by the norm, in f64.
    fn reference(hidden: &[f32], mask: &[u32], dim: usize) -> Vec<f64> {
        let rows: Vec<&[f32]> = hidden
            .chunks_exact(dim)
            .zip(mask)
            .filter(|(_, m)| **m != 0)
            .map(|(r, _)| r)
            .collect();
        let mean: Vec<f64> = (0..dim)
            .map(|j| rows.iter().map(|r| f64::from(r[j])).sum::<f64>() / rows.len().max(1) as f64)
            .collect();
        let norm = mean.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-12);
        mean.iter().map(|x| x / norm).collect()
    }

    proptest! {
        #[test]
        fn pooling_matches_brute_force(
            (dim, hidden, mask) in (1usize..8, 1usize..10).prop_flat_map(|(d, n)| (
                Just(d),
                proptest::collection::vec(-10f32..10.0, d * n),
                proptest::collection::vec(0u32..2, n),
            ))
        ) {
            let got = mean_pool_normalize(&hidden, &mask, dim);
            let want = reference(&hidden, &mask, dim);
            prop_assert_eq!(got.len(), dim);
            for (g, w) in got.iter().zip(&want) {
                prop_assert!((f64::from(*g) - w).abs() < 1e-5, "{} vs {}", g, w);
            }
        }
    }

    #[test]
    fn all_masked_gives_zero_vector_not_nan() {
        let v = mean_pool_normalize(&[1.0, 2.0, 3.0, 4.0], &[0, 0], 2);
        assert_eq!(v, vec![0.0, 0.0]);
    }

    #[test]
    fn default_dir_honours_env_and_finds_the_repo() {
        // STE_MODEL_DIR is not set by the test harness; the repo is found from the cwd (crates/infer).
        if std::env::var_os("STE_MODEL_DIR").is_none()
            && std::env::var_os("STE_REPO_ROOT").is_none()
        {
            let d = TextEncoder::default_dir();
            assert!(
                d.ends_with(".cache/models/all-MiniLM-L6-v2"),
                "{}",
                d.display()
            );
            assert!(
                d.parent()
                    .and_then(Path::parent)
                    .and_then(Path::parent)
                    .is_some_and(|r| r.join("scripts/fetch_models.sh").is_file())
            );
        }
    }
}
