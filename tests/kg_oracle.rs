//! ste-kg against the independent numpy reference `tests/oracles/kg_oracle.py`: the script
//! writes a random YE-KG with numpy + safetensors (so this also checks that a Python-written
//! file loads), and computes brute-force top-K by cosine, the bounded BFS expansion and the
//! fine step (top-n over the subgraph's video features, successors, tail) in float64.

use std::path::Path;
use std::process::Command;

use serde_json::Value;
use ste_kg::{CoarseParams, Kg, Label, Search, Subgraph};

use crate::support;

fn oracle(out: &Path, seed: u64, dtype: &str) -> Option<Value> {
    let py = support::python()?;
    let o = Command::new(py)
        .arg(support::oracle("kg_oracle.py"))
        .arg(out)
        .arg(seed.to_string())
        .arg(dtype)
        .output()
        .expect("run kg_oracle.py");
    assert!(
        o.status.success(),
        "kg_oracle.py failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    Some(serde_json::from_slice(&o.stdout).expect("oracle JSON"))
}

fn ids(v: &Value) -> Vec<u32> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap() as u32)
        .collect()
}

fn floats(v: &Value) -> Vec<f32> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap() as f32)
        .collect()
}

fn check(seed: u64, dtype: &str) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("py.kg");
    let Some(exp) = oracle(&path, seed, dtype) else {
        return;
    };
    let kg = Kg::open(&path).expect("Python-written KG loads");
    assert_eq!(kg.num_nodes() as u64, exp["num_nodes"].as_u64().unwrap());
    assert_eq!(kg.num_edges() as u64, exp["num_edges"].as_u64().unwrap());
    let edges: Vec<(u32, u32)> = exp["edges"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| (e[0].as_u64().unwrap() as u32, e[1].as_u64().unwrap() as u32))
        .collect();
    assert_eq!(kg.edges(), edges);
    for (i, t) in exp["texts"].as_array().unwrap().iter().enumerate() {
        let id = i as u32;
        assert_eq!(kg.text(id), t.as_str().unwrap());
        let l = exp["labels"][i].as_u64().unwrap();
        assert_eq!(
            kg.label(id),
            if l == 0 { Label::Event } else { Label::Scene }
        );
        assert_eq!(kg.source_room(id), exp["rooms"][i][0].as_str().unwrap());
        assert_eq!(kg.target_room(id), exp["rooms"][i][1].as_str().unwrap());
    }
    for (c, case) in exp["cases"].as_array().unwrap().iter().enumerate() {
        let q = floats(&case["query"]);
        let k = case["k"].as_u64().unwrap() as usize;
        let hits = ste_kg::top_k(&kg, &q, k, Search::Exact).unwrap();
        let want = ids(&case["seeds"]);
        assert_eq!(
            hits.iter().map(|h| h.id).collect::<Vec<_>>(),
            want,
            "case {c}: seeds"
        );
        for (h, s) in hits.iter().zip(floats(&case["seed_scores"])) {
            assert!(
                (h.score - s).abs() < 1e-4,
                "case {c}: score {} vs {s}",
                h.score
            );
        }
        let p = CoarseParams {
            k,
            max_depth: case["max_depth"].as_u64().unwrap() as usize,
            max_nodes: case["max_nodes"].as_u64().unwrap() as usize,
            search: Search::Exact,
        };
        let sub = ste_kg::coarse(&kg, &q, &p).unwrap();
        let want_sub = ids(&case["subgraph"]);
        assert_eq!(sub.nodes, want_sub, "case {c}: subgraph");
        let sub2 = Subgraph::new(&kg, vec![], want_sub).unwrap();
        let n = case["n"].as_u64().unwrap() as usize;
        let f = ste_kg::fine(&kg, &sub2, &floats(&case["view"]), n).unwrap();
        assert_eq!(
            f.hits.iter().map(|h| h.id).collect::<Vec<_>>(),
            ids(&case["hits"]),
            "case {c}: fine hits"
        );
        for (h, s) in f.hits.iter().zip(floats(&case["hit_scores"])) {
            assert!(
                (h.score - s).abs() < 1e-4,
                "case {c}: fine score {} vs {s}",
                h.score
            );
        }
        assert_eq!(f.next, ids(&case["next"]), "case {c}: next events");
        assert_eq!(
            f.tail,
            case["tail"].as_u64().map(|x| x as u32),
            "case {c}: tail"
        );
    }
}

#[test]
fn kg_matches_numpy_reference_f32() {
    for seed in [1, 2, 3] {
        check(seed, "f32");
    }
}

#[test]
fn kg_matches_numpy_reference_f16() {
    for seed in [11, 12] {
        check(seed, "f16");
    }
}

#[test]
fn kg_python_ivf_with_int8_codes_matches_reference() {
    for (seed, dtype) in [(21, "f16+ivf"), (22, "f32+ivf")] {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("py_ivf.kg");
        let Some(exp) = oracle(&path, seed, dtype) else {
            return;
        };
        let kg = Kg::open(&path).expect("Python-written KG with an IVF index loads");
        let ivf = kg.ivf().expect("IVF tensors read");
        let lists = exp["ivf_lists"].as_u64().unwrap() as usize;
        assert_eq!(ivf.lists, lists);
        assert!(ivf.codes.is_some(), "int8 codes read");
        for (c, case) in exp["cases"].as_array().unwrap().iter().enumerate() {
            let q = floats(&case["query"]);
            let k = case["k"].as_u64().unwrap() as usize;
            // every list probed: the int8 pass + exact re-rank finds the brute-force top-K
            for search in [Search::Ivf { nprobe: lists }, Search::default()] {
                let hits = ste_kg::top_k(&kg, &q, k, search).unwrap();
                assert_eq!(
                    hits.iter().map(|h| h.id).collect::<Vec<_>>(),
                    ids(&case["seeds"]),
                    "{dtype} case {c}: {search:?}"
                );
                for (h, s) in hits.iter().zip(floats(&case["seed_scores"])) {
                    assert!((h.score - s).abs() < 1e-4, "case {c}: {} vs {s}", h.score);
                }
            }
        }
    }
}

#[test]
fn kg_python_file_with_bad_checksum_is_rejected() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("py.kg");
    if oracle(&path, 5, "f16").is_none() {
        return;
    }
    let mut b = std::fs::read(&path).unwrap();
    let n = b.len();
    b[n - 7] ^= 1;
    std::fs::write(&path, &b).unwrap();
    let e = Kg::open(&path).unwrap_err().to_string();
    assert!(e.contains("checksum mismatch"), "{e}");
    std::fs::write(&path, &b[..n / 3]).unwrap();
    let e = Kg::open(&path).unwrap_err().to_string();
    assert!(e.contains("safetensors container"), "{e}");
}
