//! The exported policy: parity with the PyTorch reference's vectors, the step → tensors mapping, and every
//! refusal (manifest vs. model, malformed bytes, bad step inputs).

use std::path::{Path, PathBuf};

use prost::Message;
use serde_json::Value;
use ste_infer::{EngineKind, Tensor};
use ste_policy::{
    Candidate, ExportedPolicy, INPUT_NAMES, Knowledge, Manifest, Panorama, Policy, PolicyError,
    Step, TokenEmbeddings,
};
use tract_onnx::pb;

fn models() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("models")
}
const STEM: &str = "random_init";

fn manifest_path() -> PathBuf {
    models().join(format!("{STEM}.manifest.json"))
}
fn onnx_bytes() -> Vec<u8> {
    std::fs::read(models().join(format!("{STEM}.onnx"))).unwrap()
}
fn manifest_json() -> Value {
    serde_json::from_slice(&std::fs::read(manifest_path()).unwrap()).unwrap()
}

struct Case {
    name: String,
    inputs: Vec<Tensor>,
    scores: Tensor,
    tol: f32,
}

fn tensor(v: &Value) -> Tensor {
    let shape = v["shape"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap() as usize)
        .collect();
    let data = v["data"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap() as f32)
        .collect();
    Tensor::f32(shape, data)
}

/// The trained office policy (training/run.sh), committed under data/office_policy/.
fn trained_manifest() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/office_policy/policy_full.manifest.json")
}

/// The parity vectors next to a manifest (`STEM.manifest.json` → `STEM.parity.json`).
fn cases(manifest: &Path) -> Vec<Case> {
    let name = manifest.file_name().unwrap().to_str().unwrap();
    let p = manifest.with_file_name(name.replace(".manifest.json", ".parity.json"));
    let j: Value = serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap();
    let tol = j["tolerance"].as_f64().unwrap() as f32;
    j["cases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| Case {
            name: c["name"].as_str().unwrap().to_owned(),
            inputs: INPUT_NAMES
                .iter()
                .map(|n| tensor(&c["inputs"][n]))
                .collect(),
            scores: tensor(&c["outputs"]["scores"]),
            tol,
        })
        .collect()
}

fn max_err(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

fn parity(manifest: &Path, engine: EngineKind) {
    let p = ExportedPolicy::load(manifest, engine).unwrap();
    let cases = cases(manifest);
    assert!(cases.len() >= 4);
    for c in &cases {
        let got = p.run_raw(&c.inputs).unwrap();
        assert_eq!(got.shape, c.scores.shape, "{}", c.name);
        let err = max_err(got.as_f32().unwrap(), c.scores.as_f32().unwrap());
        println!("{engine} {}: max |rust - torch| = {err:.3e}", c.name);
        assert!(err <= c.tol, "{}: {err} > {}", c.name, c.tol);
    }
}

#[test]
fn parity_tract_matches_the_reference_vectors() {
    parity(&manifest_path(), EngineKind::Tract);
}

#[test]
fn the_trained_office_policy_matches_its_reference_vectors_and_says_it_is_trained() {
    parity(&trained_manifest(), EngineKind::Tract);
    let m = Manifest::load(&trained_manifest()).unwrap();
    assert_eq!(m.weights["provenance"], "trained");
    assert_eq!(m.weights["variant"], "full");
    assert!(m.weights["data_sha256"].as_str().unwrap().len() == 64);
    assert!(
        m.weights["command"]
            .as_str()
            .unwrap()
            .contains("ste_policy.train")
    );
}

#[cfg(feature = "ort")]
#[test]
fn parity_ort_matches_the_reference_vectors() {
    if std::env::var_os("ORT_DYLIB_PATH").is_none() {
        assert!(
            std::env::var("STE_REQUIRE_ORACLES").as_deref() != Ok("1"),
            "ORT_DYLIB_PATH unset (STE_REQUIRE_ORACLES=1, so this fails)"
        );
        println!("SKIP: ORT_DYLIB_PATH unset (libonnxruntime.so from the onnxruntime wheel)");
        return;
    }
    parity(&manifest_path(), EngineKind::Ort);
    parity(&trained_manifest(), EngineKind::Ort);
}

/// Rebuild a Step from a batch-1 parity case (headings back to radians, masks to counts).
fn step_parts(c: &Case) -> (TokenEmbeddings, Panorama, Knowledge, Vec<Candidate>) {
    let t = |i: usize| &c.inputs[i];
    let f = |i: usize| t(i).as_f32().unwrap().to_vec();
    let (l, dt) = (t(0).shape[1], t(0).shape[2]);
    let l_valid = f(1).iter().filter(|&&m| m > 0.5).count();
    let instr = TokenEmbeddings::new(f(0)[..l_valid * dt].to_vec(), l_valid, dt).unwrap();
    assert!(l_valid <= l);
    let dv = t(2).shape[2];
    let ang = |sc: &[f32]| sc.chunks(2).map(|p| p[0].atan2(p[1])).collect::<Vec<f32>>();
    let pano = Panorama {
        features: f(2),
        headings: ang(&f(3)),
        dim: dv,
    };
    let n_valid = f(5).iter().filter(|&&m| m > 0.5).count();
    let mut k = Knowledge::off(dv);
    k.retrieved = f(4)[..n_valid * dv].to_vec();
    let c_valid = f(8).iter().filter(|&&m| m > 0.5).count();
    let heads = ang(&f(6));
    let dist = f(7);
    let cands = (0..c_valid)
        .map(|i| Candidate {
            heading: heads[i],
            distance: dist[i],
        })
        .collect();
    (instr, pano, k, cands)
}

#[test]
fn step_through_the_trait_matches_the_reference() {
    let p = ExportedPolicy::load(&manifest_path(), EngineKind::Tract).unwrap();
    let policy: &dyn Policy = &p;
    assert_eq!(policy.view_encoder(), "efficientnet-lite0");
    assert_eq!(policy.view_dim(), 1280);
    for c in cases(&manifest_path()) {
        let (instr, pano, k, cands) = step_parts(&c);
        let s = policy
            .step(&Step {
                instruction: &instr,
                panorama: &pano,
                knowledge: &k,
                candidates: &cands,
            })
            .unwrap();
        let want = c.scores.as_f32().unwrap();
        let c_rows = c.inputs[8].shape[1];
        assert_eq!(s.candidates.len(), cands.len(), "{}", c.name);
        // Padding is dropped by the runtime: the valid candidates and STOP keep their reference scores
        // within the parity tolerance (headings went through atan2 and back, and padded tokens are gone).
        let err = max_err(&s.candidates, &want[..cands.len()]).max((s.stop - want[c_rows]).abs());
        assert!(err <= 1e-4, "{}: {err}", c.name);
        if c.name == "knowledge_off_n0" {
            assert_eq!(k.n(), 0, "n = 0 reaches the model as one masked row");
        }
    }
}

#[test]
fn no_candidate_leaves_only_stop() {
    let p = ExportedPolicy::load(&manifest_path(), EngineKind::Tract).unwrap();
    let c = &cases(&manifest_path())[0];
    let (instr, pano, k, _) = step_parts(c);
    let s = p
        .step(&Step {
            instruction: &instr,
            panorama: &pano,
            knowledge: &k,
            candidates: &[],
        })
        .unwrap();
    assert!(s.candidates.is_empty());
    assert!(s.stop.is_finite());
    assert_eq!(s.action(), ste_policy::Action::Stop);
}

fn load_with(man: &Value, bytes: &[u8]) -> Result<ExportedPolicy, PolicyError> {
    let m = Manifest::from_json(&serde_json::to_vec(man).unwrap(), "test manifest")?;
    ExportedPolicy::from_parts(m, bytes, "test.onnx", EngineKind::Tract)
}

fn expect_mismatch(
    r: Result<ExportedPolicy, PolicyError>,
    what: &str,
    manifest: &str,
    model: &str,
) {
    match r {
        Err(e @ PolicyError::Mismatch { .. }) => {
            let msg = e.to_string();
            assert!(msg.contains(what), "{msg}");
            assert!(
                msg.contains(manifest),
                "manifest side {manifest:?} missing: {msg}"
            );
            assert!(msg.contains(model), "model side {model:?} missing: {msg}");
        }
        other => panic!("expected a Mismatch about {what}, got {other:?}"),
    }
}

#[test]
fn refuses_another_view_encoder_naming_both() {
    let mut m = manifest_json();
    m["view_encoder"]["name"] = "dinov2-small".into();
    expect_mismatch(
        load_with(&m, &onnx_bytes()),
        "ste.view_encoder",
        "dinov2-small",
        "efficientnet-lite0",
    );
}

#[test]
fn refuses_another_view_dimension_naming_both() {
    let mut m = manifest_json();
    m["dims"]["d_view"] = 384.into();
    m["view_encoder"]["dim"] = 384.into();
    for i in [2, 4] {
        m["inputs"][i]["shape"][2] = 384.into();
    }
    // The ONNX declares 1280 on view_feats' last axis.
    expect_mismatch(
        load_with(&m, &onnx_bytes()),
        "view_feats axis 2",
        "384",
        "1280",
    );
}

#[test]
fn refuses_a_lying_d_model_through_the_metadata() {
    let mut m = manifest_json();
    m["dims"]["d_model"] = 256.into();
    expect_mismatch(load_with(&m, &onnx_bytes()), "ste.d_model", "256", "128");
}

/// Rewrite the ONNX protobuf (a model that is not what its manifest says).
fn edit_onnx(f: impl FnOnce(&mut pb::ModelProto)) -> Vec<u8> {
    let mut m = pb::ModelProto::decode(onnx_bytes().as_slice()).unwrap();
    f(&mut m);
    m.encode_to_vec()
}

fn without_sha(mut m: Value) -> Value {
    m["model"].as_object_mut().unwrap().remove("sha256");
    m
}

#[test]
fn refuses_other_input_names_naming_both() {
    let bytes = edit_onnx(|m| {
        let g = m.graph.as_mut().unwrap();
        let old = g.input[2].name.clone();
        g.input[2].name = "views".into();
        for n in &mut g.node {
            for i in &mut n.input {
                if *i == old {
                    *i = "views".into();
                }
            }
        }
    });
    expect_mismatch(
        load_with(&without_sha(manifest_json()), &bytes),
        "input names",
        "view_feats",
        "\"views\"",
    );
}

#[test]
fn refuses_another_dtype_naming_both() {
    let bytes = edit_onnx(|m| {
        let g = m.graph.as_mut().unwrap();
        if let Some(pb::type_proto::Value::TensorType(t)) =
            g.input[5].r#type.as_mut().unwrap().value.as_mut()
        {
            t.elem_type = 7; // int64
        }
    });
    expect_mismatch(
        load_with(&without_sha(manifest_json()), &bytes),
        "know_mask dtype",
        "float32",
        "int64",
    );
}

#[test]
fn refuses_a_model_without_the_contract_metadata() {
    let bytes = edit_onnx(|m| m.metadata_props.clear());
    expect_mismatch(
        load_with(&without_sha(manifest_json()), &bytes),
        "ste.format",
        "ste-vln-policy",
        "no such metadata_props entry",
    );
}

#[test]
fn refuses_another_file_by_sha256() {
    let mut bytes = onnx_bytes();
    bytes.push(0);
    let found = ste_infer::sha256_hex(&bytes);
    let want = manifest_json()["model"]["sha256"]
        .as_str()
        .unwrap()
        .to_owned();
    expect_mismatch(load_with(&manifest_json(), &bytes), "sha256", &want, &found);
}

#[test]
fn truncated_or_garbage_models_are_errors_not_panics() {
    let full = onnx_bytes();
    let m = without_sha(manifest_json());
    for cut in [
        0,
        1,
        17,
        1000,
        full.len() / 3,
        full.len() / 2,
        full.len() - 7,
    ] {
        match load_with(&m, &full[..cut]) {
            Err(
                PolicyError::BadModel { .. } | PolicyError::Infer(_) | PolicyError::Mismatch { .. },
            ) => {}
            other => panic!("cut at {cut}: expected a load error, got {other:?}"),
        }
    }
    for garbage in [vec![0xffu8; 4096], b"not an onnx model at all".to_vec()] {
        assert!(load_with(&m, &garbage).is_err());
    }
}

/// One manifest edit and the field its error must name.
type ManifestCase = (&'static str, Box<dyn Fn(&mut Value)>);

#[test]
fn malformed_or_lying_manifests_are_refused_naming_the_field() {
    let base = manifest_json();
    let cases: Vec<ManifestCase> = vec![
        ("format", Box::new(|m| m["format"] = "onnx".into())),
        (
            "contract_version",
            Box::new(|m| m["contract_version"] = 9.into()),
        ),
        (
            "text_encoder.name",
            Box::new(|m| m["text_encoder"]["name"] = "bert-base".into()),
        ),
        (
            "text_encoder.dim",
            Box::new(|m| m["text_encoder"]["dim"] = 512.into()),
        ),
        (
            "view_encoder.dim",
            Box::new(|m| m["view_encoder"]["dim"] = 384.into()),
        ),
        (
            "special_tokens",
            Box::new(|m| m["text_encoder"]["special_tokens"]["event"] = "[EVT]".into()),
        ),
        ("dims.heads", Box::new(|m| m["dims"]["heads"] = 7.into())),
        (
            "counts.batch",
            Box::new(|m| m["counts"]["batch"] = serde_json::json!({"dynamic": true})),
        ),
        (
            "counts",
            Box::new(|m| {
                m["counts"].as_object_mut().unwrap().remove("views");
            }),
        ),
        (
            "inputs",
            Box::new(|m| m["inputs"][3]["name"] = "view_angles".into()),
        ),
        (
            "dtype",
            Box::new(|m| m["inputs"][1]["dtype"] = "int64".into()),
        ),
        (
            "inputs[2] (view_feats).shape",
            Box::new(|m| m["inputs"][2]["shape"][2] = 768.into()),
        ),
        (
            "outputs",
            Box::new(|m| m["outputs"][0]["name"] = "logits".into()),
        ),
        ("stop_index", Box::new(|m| m["stop_index"] = "first".into())),
        (
            "weights.provenance",
            Box::new(|m| {
                m["weights"].as_object_mut().unwrap().remove("provenance");
            }),
        ),
        (
            "model.file",
            Box::new(|m| m["model"]["file"] = "../elsewhere.onnx".into()),
        ),
        (
            "dims",
            Box::new(|m| {
                m.as_object_mut().unwrap().remove("dims");
            }),
        ),
    ];
    for (field, edit) in cases {
        let mut m = base.clone();
        edit(&mut m);
        match Manifest::from_json(&serde_json::to_vec(&m).unwrap(), "test manifest") {
            Err(e @ PolicyError::Manifest { .. }) => {
                let msg = e.to_string();
                assert!(msg.contains(field), "{field}: {msg}");
            }
            other => panic!("{field}: expected a Manifest error, got {other:?}"),
        }
    }
    for junk in [&b""[..], b"{", b"[1,2]", b"\xff\xfe"] {
        assert!(matches!(
            Manifest::from_json(junk, "junk"),
            Err(PolicyError::Manifest { .. })
        ));
    }
    match ExportedPolicy::load(Path::new("/nonexistent/p.manifest.json"), EngineKind::Tract) {
        Err(PolicyError::Io { path, .. }) => assert!(path.ends_with("p.manifest.json")),
        other => panic!("expected Io, got {other:?}"),
    }
}

#[test]
fn bad_step_inputs_are_typed_errors() {
    let p = ExportedPolicy::load(&manifest_path(), EngineKind::Tract).unwrap();
    let c = &cases(&manifest_path())[0];
    let (instr, pano, k, cands) = step_parts(c);
    let run = |instr: &TokenEmbeddings, pano: &Panorama, k: &Knowledge, cands: &[Candidate]| {
        p.step(&Step {
            instruction: instr,
            panorama: pano,
            knowledge: k,
            candidates: cands,
        })
    };
    let field = |r: Result<_, PolicyError>| match r {
        Err(PolicyError::Input { field, .. }) => field,
        other => panic!("expected an Input error, got {other:?}"),
    };
    let mut small = pano.clone();
    small.dim = 384;
    small.features.truncate(small.views() * 384);
    assert_eq!(field(run(&instr, &small, &k, &cands)), "panorama");
    let mut nan = pano.clone();
    nan.features[5] = f32::NAN;
    assert_eq!(field(run(&instr, &nan, &k, &cands)), "panorama");
    let mut short = k.clone();
    short.retrieved.pop();
    assert_eq!(field(run(&instr, &pano, &short, &cands)), "knowledge");
    let many: Vec<Candidate> = (0..65)
        .map(|i| Candidate {
            heading: i as f32 * 0.1,
            distance: 1.0,
        })
        .collect();
    assert_eq!(field(run(&instr, &pano, &k, &many)), "candidates");
    let neg = [Candidate {
        heading: 0.0,
        distance: -1.0,
    }];
    assert_eq!(field(run(&instr, &pano, &k, &neg)), "candidates");
    let narrow = TokenEmbeddings::new(vec![0.0; 3 * 8], 3, 8).unwrap();
    assert_eq!(field(run(&narrow, &pano, &k, &cands)), "instruction");
    assert!(TokenEmbeddings::new(vec![0.0; 5], 2, 3).is_err());
}

#[test]
fn check_kg_refuses_another_video_encoder() {
    use ste_kg::{Kg, WriteOptions, synth, write_kg};
    let p = ExportedPolicy::load(&manifest_path(), EngineKind::Tract).unwrap();
    let sp = synth::SynthParams {
        nodes: 40,
        videos: 4,
        text_dim: 384,
        video_dim: 1280,
        ..Default::default()
    };
    let data = synth::generate(&sp, &mut |_, _| {}).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("g.kg");
    write_kg(&path, &data, &WriteOptions::default()).unwrap();
    let kg = Kg::open(&path).unwrap();
    match p.check_kg(&kg) {
        Err(e @ PolicyError::Incompatible { .. }) => {
            let msg = e.to_string();
            assert!(msg.contains("efficientnet-lite0"), "{msg}");
            assert!(
                msg.contains(
                    kg.metadata()
                        .get("video_encoder")
                        .map_or("(absent)", |s| s.as_str())
                ),
                "{msg}"
            );
        }
        other => panic!("expected Incompatible, got {other:?}"),
    }
}

/// The independent engine: onnxruntime (Python) runs the committed ONNX on the same vectors.
#[test]
fn onnxruntime_oracle_matches_the_reference_vectors() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let py = std::env::var_os("STE_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join(".venv/bin/python"));
    if !py.exists() {
        assert!(
            std::env::var("STE_REQUIRE_ORACLES").as_deref() != Ok("1"),
            "python oracle venv absent at {} (STE_REQUIRE_ORACLES=1, so this fails)",
            py.display()
        );
        println!("SKIP: python oracle venv absent at {}", py.display());
        return;
    }
    for manifest in [manifest_path(), trained_manifest()] {
        let out = std::process::Command::new(&py)
            .arg(root.join("tests/oracles/policy_parity_ort.py"))
            .arg(&manifest)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{}: {text}{}",
            manifest.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(
            text.contains("ok: 4 cases"),
            "{}: {text}",
            manifest.display()
        );
    }
}

#[test]
fn weights_variant_says_what_knowledge_to_feed_and_a_lie_is_refused() {
    use ste_policy::KnowledgeUse;
    // the committed random-init model has no variant: both kinds of knowledge
    let p = ExportedPolicy::load(&manifest_path(), EngineKind::Tract).unwrap();
    assert_eq!(p.knowledge_use(), KnowledgeUse::FULL);
    for (variant, aug, retrieved) in [
        ("full", true, true),
        ("knowledge_off", false, false),
        ("text_only", true, false),
        ("visual_only", false, true),
    ] {
        let mut m = manifest_json();
        m["weights"]["variant"] = variant.into();
        let p = load_with(&m, &onnx_bytes()).unwrap();
        let u = p.knowledge_use();
        assert_eq!(
            (u.augmented_instruction, u.retrieved_features),
            (aug, retrieved),
            "{variant}"
        );
    }
    let mut m = manifest_json();
    m["weights"]["variant"] = "vision_only".into();
    let e = load_with(&m, &onnx_bytes()).unwrap_err().to_string();
    assert!(
        e.contains("weights.variant") && e.contains("vision_only"),
        "{e}"
    );
}
