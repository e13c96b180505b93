//! all-MiniLM-L6-v2 in Rust (ste-infer, tract) against the independent numpy reference
//! (`tests/oracles/minilm_reference.py` → `tests/oracles/data/minilm_reference.jsonl`), plus the encoder's
//! defined edge cases and typed errors for bad models and inputs.
//!
//! Needs the fetched model (`scripts/fetch_models.sh`); without it the tests print `SKIP` and pass, unless
//! `STE_REQUIRE_ORACLES=1`.

use std::path::PathBuf;
use std::sync::OnceLock;

use ste_infer::{
    EncoderOptions, EngineKind, InferError, Model, ModelSpec, Tensor, TextEncoder, minilm_spec,
};

use crate::support;

fn model_dir() -> Option<PathBuf> {
    let dir = TextEncoder::default_dir();
    if dir.join("model.onnx").is_file() && dir.join("tokenizer.json").is_file() {
        return Some(dir);
    }
    let what = format!(
        "MiniLM model absent at {} (run scripts/fetch_models.sh)",
        dir.display()
    );
    assert!(
        !support::oracles_required(),
        "{what} (STE_REQUIRE_ORACLES=1, so this fails)"
    );
    println!("SKIP: {what}");
    None
}

/// One encoder shared by the tests of this module (loading optimises the graph, which takes a moment).
fn encoder() -> Option<&'static TextEncoder> {
    static ENC: OnceLock<TextEncoder> = OnceLock::new();
    let dir = model_dir()?;
    Some(ENC.get_or_init(|| match TextEncoder::load(&dir) {
        Ok(e) => e,
        Err(e) => panic!("loading {}: {e}", dir.display()),
    }))
}

struct Reference {
    text: String,
    ids: Vec<u32>,
    vector: Vec<f32>,
}

fn references() -> Vec<Reference> {
    let path = ste_infer::repo_root().join("tests/oracles/data/minilm_reference.jsonl");
    let body = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    body.lines()
        .enumerate()
        .map(|(i, line)| {
            let v: serde_json::Value = serde_json::from_str(line)
                .unwrap_or_else(|e| panic!("{}:{}: {e}", path.display(), i + 1));
            let nums = |k: &str| -> Vec<f64> {
                v[k].as_array()
                    .unwrap_or_else(|| panic!("line {}: no {k}", i + 1))
                    .iter()
                    .filter_map(|x| x.as_f64())
                    .collect()
            };
            Reference {
                text: v["text"]
                    .as_str()
                    .unwrap_or_else(|| panic!("line {}: no text", i + 1))
                    .to_owned(),
                ids: nums("ids").into_iter().map(|x| x as u32).collect(),
                vector: nums("vector").into_iter().map(|x| x as f32).collect(),
            }
        })
        .collect()
}

fn cosine(a: &[f32], b: &[f32]) -> f64 {
    let dot: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| f64::from(*x) * f64::from(*y))
        .sum();
    let na: f64 = a.iter().map(|x| f64::from(*x).powi(2)).sum::<f64>().sqrt();
    let nb: f64 = b.iter().map(|x| f64::from(*x).powi(2)).sum::<f64>().sqrt();
    dot / (na * nb)
}

#[test]
fn minilm_matches_numpy_reference() {
    let Some(enc) = encoder() else { return };
    let refs = references();
    assert!(refs.len() >= 25, "reference set too small: {}", refs.len());
    let mut worst = 1.0f64;
    for r in &refs {
        assert_eq!(
            enc.token_ids(&r.text).expect("tokenize"),
            r.ids,
            "token ids of {:?}",
            r.text
        );
        let v = enc
            .encode(&r.text)
            .unwrap_or_else(|e| panic!("{:?}: {e}", r.text));
        assert_eq!(v.len(), enc.dim());
        assert_eq!(r.vector.len(), 384);
        let norm: f64 = v.iter().map(|x| f64::from(*x).powi(2)).sum::<f64>().sqrt();
        assert!((norm - 1.0).abs() < 1e-5, "norm {norm} for {:?}", r.text);
        let c = cosine(&v, &r.vector);
        worst = worst.min(c);
        assert!(c >= 0.99999, "cosine {c} < 0.99999 for {:?}", r.text);
    }
    println!(
        "min cosine vs numpy reference over {} texts: {worst:.9}",
        refs.len()
    );
    // Different texts must give different vectors (the comparison above cannot pass with a constant output).
    let a = enc.encode("find the sink").expect("encode");
    let b = enc.encode("I want to take a nap").expect("encode");
    assert!(cosine(&a, &b) < 0.9);
}

#[test]
fn minilm_empty_text_is_a_typed_error() {
    let Some(enc) = encoder() else { return };
    for text in ["", "   ", "\t\n", "\u{0}\u{0}"] {
        assert!(
            matches!(enc.encode(text), Err(InferError::EmptyText)),
            "{text:?}"
        );
    }
}

#[test]
fn minilm_long_text_is_truncated_at_256_tokens() {
    let Some(enc) = encoder() else { return };
    let long: String = "walk down the hallway and turn left into the kitchen ".repeat(200);
    assert!(long.len() >= 10_000);
    let ids = enc.token_ids(&long).expect("tokenize");
    assert_eq!(ids.len(), ste_infer::MAX_TOKENS);
    assert_eq!((ids[0], ids[255]), (101, 102), "[CLS] ... [SEP]");
    // Whatever follows the first 254 word pieces does not change the embedding.
    let a = enc.encode(&long).expect("encode");
    let b = enc
        .encode(&format!(
            "{long} then find the bathroom sink and the towels"
        ))
        .expect("encode");
    assert_eq!(a, b);
}

#[test]
fn missing_model_dir_is_a_typed_error() {
    let tmp = tempfile::tempdir().expect("tempdir");
    match TextEncoder::load(&tmp.path().join("nope")) {
        Err(InferError::MissingFile { path }) => {
            assert!(path.ends_with("tokenizer.json"), "{}", path.display())
        }
        other => panic!("expected MissingFile, got {other:?}"),
    }
}

#[test]
fn corrupted_files_are_typed_errors() {
    let Some(dir) = model_dir() else { return };
    let tmp = tempfile::tempdir().expect("tempdir");
    std::fs::copy(
        dir.join("tokenizer.json"),
        tmp.path().join("tokenizer.json"),
    )
    .expect("copy");
    // A truncated model: the SHA-256 check catches it; without the check the ONNX parser does.
    let onnx = std::fs::read(dir.join("model.onnx")).expect("read model");
    std::fs::write(tmp.path().join("model.onnx"), &onnx[..onnx.len() / 3]).expect("write");
    match TextEncoder::load(tmp.path()) {
        Err(InferError::Sha256Mismatch { expected, .. }) => {
            assert_eq!(expected, ste_infer::MINILM_ONNX_SHA256)
        }
        other => panic!("expected Sha256Mismatch, got {other:?}"),
    }
    let unverified = EncoderOptions {
        verify_sha256: false,
        ..EncoderOptions::default()
    };
    std::fs::write(tmp.path().join("model.onnx"), b"this is not a protobuf").expect("write");
    assert!(matches!(
        TextEncoder::load_with(tmp.path(), &unverified),
        Err(InferError::BadOnnx { .. })
    ));
    std::fs::write(
        tmp.path().join("tokenizer.json"),
        b"{\"not\": \"a tokenizer\"}",
    )
    .expect("write");
    assert!(matches!(
        TextEncoder::load_with(tmp.path(), &unverified),
        Err(InferError::Tokenizer { .. })
    ));
    assert!(matches!(
        TextEncoder::load(tmp.path()),
        Err(InferError::Sha256Mismatch { .. })
    ));
}

#[test]
fn model_spec_and_inputs_are_checked() {
    let Some(dir) = model_dir() else { return };
    let path = dir.join("model.onnx");
    // Wrong input names.
    let mut spec = minilm_spec();
    spec.inputs[0].name = "ids".into();
    match Model::load(&path, spec, EngineKind::Tract, None) {
        Err(InferError::InputNames { found, .. }) => {
            assert!(found.contains(&"input_ids".to_owned()))
        }
        other => panic!("expected InputNames, got {other:?}"),
    }
    // Wrong output name.
    let spec = ModelSpec {
        outputs: vec!["pooler_output".into()],
        ..minilm_spec()
    };
    assert!(matches!(
        Model::load(&path, spec, EngineKind::Tract, None),
        Err(InferError::OutputNames { .. })
    ));
    // Wrong SHA-256.
    let bad_sha = "0".repeat(64);
    assert!(matches!(
        Model::load(&path, minilm_spec(), EngineKind::Tract, Some(&bad_sha)),
        Err(InferError::Sha256Mismatch { .. })
    ));
    assert!(matches!(
        Model::load(&path, minilm_spec(), EngineKind::Tract, Some("xyz")),
        Err(InferError::BadChecksumList { .. })
    ));
    // the root test binary builds ste-infer without the `ort` feature
    assert!(matches!(
        Model::load(&path, minilm_spec(), EngineKind::Ort, None),
        Err(InferError::EngineUnavailable(EngineKind::Ort)) | Err(InferError::MissingFile { .. })
    ));

    let Some(enc) = encoder() else { return };
    let model = enc.model();
    let ok = |n: usize| Tensor::i64(vec![1, n], vec![101; n]);
    assert!(
        model
            .run(&[ok(3), ok(3), Tensor::i64(vec![1, 3], vec![0; 3])])
            .is_ok()
    );
    let cases: Vec<(&str, Vec<Tensor>)> = vec![
        ("two inputs", vec![ok(3), ok(3)]),
        (
            "batch 2",
            vec![Tensor::i64(vec![2, 3], vec![101; 6]), ok(3), ok(3)],
        ),
        (
            "rank 1",
            vec![Tensor::i64(vec![3], vec![101; 3]), ok(3), ok(3)],
        ),
        (
            "f32 ids",
            vec![Tensor::f32(vec![1, 3], vec![1.0; 3]), ok(3), ok(3)],
        ),
        ("sequence mismatch", vec![ok(3), ok(4), ok(3)]),
        ("zero tokens", vec![ok(0), ok(0), ok(0)]),
        (
            "short data",
            vec![Tensor::i64(vec![1, 3], vec![101; 2]), ok(3), ok(3)],
        ),
    ];
    for (what, inputs) in cases {
        match model.run(&inputs) {
            Err(
                InferError::InputCount { .. }
                | InferError::InputShape { .. }
                | InferError::InputType { .. },
            ) => {}
            other => panic!("{what}: expected an input error, got {other:?}"),
        }
    }
    // Token ids outside the vocabulary are the engine's error, not a panic.
    let r = model.run(&[Tensor::i64(vec![1, 2], vec![101, 999_999]), ok(2), ok(2)]);
    assert!(r.is_err(), "out-of-vocabulary id accepted: {r:?}");
}
