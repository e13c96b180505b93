//! Unit tests of the file format, loader validation and retrieval.

use std::collections::HashMap;

use crate::format::{names, serialize_kg};
use crate::*;

fn small(nodes: usize, videos: usize) -> KgData {
    let p = synth::SynthParams {
        nodes,
        videos,
        text_dim: 16,
        video_dim: 12,
        ..Default::default()
    };
    synth::generate(&p, &mut |_, _| {}).unwrap()
}

/// Re-serialises a KG file after `edit` changed tensors / metadata, with a fresh checksum.
fn rewrite(
    bytes: &[u8],
    edit: impl FnOnce(
        &mut HashMap<String, (safetensors::Dtype, Vec<usize>, Vec<u8>)>,
        &mut HashMap<String, String>,
    ),
) -> Vec<u8> {
    let st = safetensors::SafeTensors::deserialize(bytes).unwrap();
    let (_, md) = safetensors::SafeTensors::read_metadata(bytes).unwrap();
    let mut meta = md.metadata().clone().unwrap();
    let mut t: HashMap<String, (safetensors::Dtype, Vec<usize>, Vec<u8>)> = st
        .tensors()
        .into_iter()
        .map(|(k, v)| (k, (v.dtype(), v.shape().to_vec(), v.data().to_vec())))
        .collect();
    edit(&mut t, &mut meta);
    let sum = format::checksum(t.iter().map(|(k, v)| (k.as_str(), v.2.as_slice())));
    meta.insert("checksum".into(), sum);
    let views: Vec<(String, safetensors::tensor::TensorView<'_>)> = t
        .iter()
        .map(|(k, (d, s, b))| {
            (
                k.clone(),
                safetensors::tensor::TensorView::new(*d, s.clone(), b).unwrap(),
            )
        })
        .collect();
    safetensors::serialize(views, Some(meta)).unwrap()
}

fn err_of(bytes: &[u8]) -> String {
    Kg::from_bytes(bytes).unwrap_err().to_string()
}

#[test]
fn round_trip_f16_and_f32() {
    let d = small(300, 10);
    for dtype in [FeatureDtype::F16, FeatureDtype::F32] {
        let b = serialize_kg(
            &d,
            &WriteOptions {
                dtype,
                ..Default::default()
            },
        )
        .unwrap();
        let kg = Kg::from_bytes(&b).unwrap();
        assert_eq!(kg.num_nodes(), 300);
        assert_eq!(kg.num_edges(), 290);
        assert!(kg.is_synthetic());
        for id in [0u32, 17, 299] {
            let n = &d.nodes[id as usize];
            assert_eq!(kg.text(id), n.description);
            assert_eq!(kg.action(id), n.action);
            assert_eq!(kg.source_room(id), n.source_room);
            assert_eq!(kg.target_room(id), n.target_room);
            assert_eq!(kg.video(id), n.video);
            assert_eq!(kg.order(id), n.order);
            assert_eq!(kg.label(id), n.label);
            assert_eq!(kg.clip_s(id), n.clip_s);
            let row = kg.video_features().unwrap().row(id as usize);
            let tol = if dtype == FeatureDtype::F16 {
                1e-3
            } else {
                0.0
            };
            for (a, b) in row
                .iter()
                .zip(&d.video[id as usize * 12..(id as usize + 1) * 12])
            {
                assert!((a - b).abs() <= tol, "{a} vs {b}");
            }
        }
        assert_eq!(kg.edges(), d.edges);
        assert_eq!(kg.successors(0), &[1]);
        assert!(kg.successors(29).is_empty(), "last node of video 0");
        let s = kg.stats();
        assert_eq!((s.events, s.scenes), (200, 100));
        assert_eq!(s.sinks, 10);
    }
}

#[test]
fn file_round_trip_via_mmap() {
    let d = small(120, 4);
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("x.kg");
    write_kg(&p, &d, &WriteOptions::default()).unwrap();
    let kg = Kg::open(&p).unwrap();
    assert_eq!(kg.num_nodes(), 120);
    assert!(matches!(
        Kg::open(&dir.path().join("missing.kg")),
        Err(KgError::Io { .. })
    ));
    std::fs::write(dir.path().join("empty.kg"), b"").unwrap();
    assert!(
        Kg::open(&dir.path().join("empty.kg"))
            .unwrap_err()
            .to_string()
            .contains("empty")
    );
}

#[test]
fn corrupted_and_truncated_files_are_rejected() {
    let b = serialize_kg(&small(90, 3), &WriteOptions::default()).unwrap();
    // flip one byte near the end (inside the tensor data)
    let mut c = b.clone();
    let i = c.len() - 100;
    c[i] ^= 0x55;
    assert!(err_of(&c).contains("checksum mismatch"), "{}", err_of(&c));
    // truncated
    for cut in [0, 5, 8, 100, b.len() / 2, b.len() - 1] {
        let e = err_of(&b[..cut]);
        assert!(e.contains("safetensors container"), "cut {cut}: {e}");
    }
    // garbage
    assert!(err_of(b"hello world, not a kg").contains("container"));
}

#[test]
fn metadata_problems_are_named() {
    let b = serialize_kg(&small(90, 3), &WriteOptions::default()).unwrap();
    let c = rewrite(&b, |_, m| {
        m.insert("version".into(), "7".into());
    });
    assert!(err_of(&c).contains("`version`"));
    let c = rewrite(&b, |_, m| {
        m.remove("format");
    });
    assert!(err_of(&c).contains("`format`"));
    let c = rewrite(&b, |_, m| {
        m.insert("text_dim".into(), "15".into());
    });
    let e = err_of(&c);
    assert!(e.contains("text.embedding") && e.contains("shape"), "{e}");
    let c = rewrite(&b, |t, _| {
        t.remove(names::EDGES);
    });
    assert!(err_of(&c).contains("`edges` is missing"));
}

#[test]
fn dangling_edges_self_loops_and_bad_ids() {
    let b = serialize_kg(&small(90, 3), &WriteOptions::default()).unwrap();
    let c = rewrite(&b, |t, _| {
        let e = t.get_mut(names::EDGES).unwrap();
        e.2[12..16].copy_from_slice(&90u32.to_le_bytes()); // edge 1, target
    });
    let e = err_of(&c);
    assert!(e.contains("`edges` row 1") && e.contains("dangling"), "{e}");
    let c = rewrite(&b, |t, _| {
        let e = t.get_mut(names::EDGES).unwrap();
        e.2[4..8].copy_from_slice(&0u32.to_le_bytes());
    });
    assert!(err_of(&c).contains("self loop"));
    let c = rewrite(&b, |t, _| {
        t.get_mut(names::LABEL).unwrap().2[5] = 9;
    });
    assert!(err_of(&c).contains("`node.label` row 5"));
    let c = rewrite(&b, |t, _| {
        t.get_mut(names::SOURCE_ROOM).unwrap().2[0..4].copy_from_slice(&999u32.to_le_bytes());
    });
    assert!(err_of(&c).contains("`node.source_room` row 0"));
    let c = rewrite(&b, |t, _| {
        let o = t.get_mut(names::TEXT_OFFSETS).unwrap();
        o.2[8..16].copy_from_slice(&u64::MAX.to_le_bytes());
    });
    assert!(err_of(&c).contains("`node.text.offsets` row 1"));
    let c = rewrite(&b, |t, _| {
        let o = t.get_mut(names::TEXT_BYTES).unwrap();
        o.2[3] = 0xff;
    });
    assert!(err_of(&c).contains("UTF-8"));
}

#[test]
fn nan_features_are_rejected_with_row() {
    let b = serialize_kg(&small(90, 3), &WriteOptions::default()).unwrap();
    let c = rewrite(&b, |t, _| {
        let v = t.get_mut(names::VIDEO_FEAT).unwrap();
        let at = (7 * 12 + 3) * 2;
        v.2[at..at + 2].copy_from_slice(&half::f16::NAN.to_le_bytes());
    });
    let e = err_of(&c);
    assert!(
        e.contains("`video.feature` row 7") && e.contains("column 3"),
        "{e}"
    );
    let c = rewrite(&b, |t, _| {
        let v = t.get_mut(names::TEXT_EMB).unwrap();
        v.2[0..2].copy_from_slice(&half::f16::INFINITY.to_le_bytes());
    });
    assert!(err_of(&c).contains("`text.embedding` row 0"));
    // and the writer refuses NaN too
    let mut d = small(30, 1);
    d.text[5] = f32::NAN;
    assert!(serialize_kg(&d, &WriteOptions::default()).is_err());
}

#[test]
fn wrong_query_dimensions_and_values() {
    let b = serialize_kg(&small(90, 3), &WriteOptions::default()).unwrap();
    let kg = Kg::from_bytes(&b).unwrap();
    let e = top_k(&kg, &[0.0; 15], 3, Search::Exact)
        .unwrap_err()
        .to_string();
    assert!(e.contains("15 dims") && e.contains("16"), "{e}");
    assert!(
        top_k(&kg, &[0.0; 16], 3, Search::Exact)
            .unwrap_err()
            .to_string()
            .contains("zero norm")
    );
    let mut q = vec![1.0; 16];
    q[2] = f32::NAN;
    assert!(top_k(&kg, &q, 3, Search::Exact).is_err());
    let sub = coarse(&kg, &[1.0; 16], &CoarseParams::default()).unwrap();
    assert!(fine(&kg, &sub, &[1.0; 11], 3).is_err());
}

fn brute(kg: &Kg, q: &[f32], k: usize) -> Vec<u32> {
    let t = kg.text_embeddings().unwrap();
    let qn: f64 = q.iter().map(|x| (*x as f64).powi(2)).sum::<f64>().sqrt();
    let mut s: Vec<(f64, u32)> = (0..kg.num_nodes())
        .map(|i| {
            let r = t.row(i);
            let n: f64 = r.iter().map(|x| (*x as f64).powi(2)).sum::<f64>().sqrt();
            let d: f64 = r.iter().zip(q).map(|(a, b)| *a as f64 * *b as f64).sum();
            (d / n / qn, i as u32)
        })
        .collect();
    s.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    s.into_iter().take(k).map(|x| x.1).collect()
}

#[test]
fn top_k_matches_brute_force_and_ties_break_by_id() {
    let d = small(600, 20);
    let b = serialize_kg(&d, &WriteOptions::default()).unwrap();
    let kg = Kg::from_bytes(&b).unwrap();
    let mut rng = rng::Rng::new(5);
    for _ in 0..20 {
        let q = rng.unit(16);
        let got: Vec<u32> = top_k(&kg, &q, 7, Search::Exact)
            .unwrap()
            .iter()
            .map(|h| h.id)
            .collect();
        assert_eq!(got, brute(&kg, &q, 7));
    }
    // exact duplicates: all rows identical -> ids 0..k
    let mut d2 = small(50, 2);
    let row: Vec<f32> = d2.text[..16].to_vec();
    for i in 0..50 {
        d2.text[i * 16..(i + 1) * 16].copy_from_slice(&row);
    }
    let kg2 = Kg::from_bytes(&serialize_kg(&d2, &WriteOptions::default()).unwrap()).unwrap();
    let got: Vec<u32> = top_k(&kg2, &row, 4, Search::Exact)
        .unwrap()
        .iter()
        .map(|h| h.id)
        .collect();
    assert_eq!(got, vec![0, 1, 2, 3]);
}

#[test]
fn ivf_index_is_valid_and_has_high_recall_with_enough_probes() {
    let d = small(2000, 40);
    let b = serialize_kg(
        &d,
        &WriteOptions {
            ivf_lists: Some(16),
            ..Default::default()
        },
    )
    .unwrap();
    let kg = Kg::from_bytes(&b).unwrap();
    let ivf = kg.ivf().unwrap();
    assert_eq!(ivf.lists, 16);
    let mut rng = rng::Rng::new(9);
    let mut hit = 0;
    for _ in 0..20 {
        let q = rng.unit(16);
        let e: Vec<u32> = top_k(&kg, &q, 5, Search::Exact)
            .unwrap()
            .iter()
            .map(|h| h.id)
            .collect();
        // all lists probed = exact
        let all: Vec<u32> = top_k(&kg, &q, 5, Search::Ivf { nprobe: 16 })
            .unwrap()
            .iter()
            .map(|h| h.id)
            .collect();
        assert_eq!(all, e);
        let some = top_k(&kg, &q, 5, Search::Ivf { nprobe: 8 }).unwrap();
        hit += some.iter().filter(|h| e.contains(&h.id)).count();
    }
    assert!(hit as f64 / 100.0 >= 0.9, "recall {hit}/100");
    // a non-permutation is rejected
    let c = rewrite(&b, |t, _| {
        let ids = t.get_mut(names::IVF_IDS).unwrap();
        ids.2[0..4].copy_from_slice(&1u32.to_le_bytes());
        ids.2[4..8].copy_from_slice(&1u32.to_le_bytes());
    });
    assert!(err_of(&c).contains("ivf.ids"));
}

#[test]
fn expansion_is_bounded_and_ordered() {
    let d = small(90, 3); // 3 chains of 30
    let kg = Kg::from_bytes(&serialize_kg(&d, &WriteOptions::default()).unwrap()).unwrap();
    assert_eq!(expand(&kg, &[5, 40], 2, 100), vec![5, 40, 6, 41, 7, 42]);
    assert_eq!(expand(&kg, &[5, 40], 10, 4), vec![5, 40, 6, 41]);
    assert_eq!(
        expand(&kg, &[28], 10, 100),
        vec![28, 29],
        "chain ends at the video end"
    );
    assert_eq!(
        expand(&kg, &[5, 6, 5], 1, 100),
        vec![5, 6, 7],
        "duplicates dropped"
    );
    assert_eq!(expand(&kg, &[3], 0, 100), vec![3]);
}

#[test]
fn fine_finds_the_view_and_its_successor() {
    let d = small(90, 3);
    let kg = Kg::from_bytes(
        &serialize_kg(
            &d,
            &WriteOptions {
                dtype: FeatureDtype::F32,
                ..Default::default()
            },
        )
        .unwrap(),
    )
    .unwrap();
    let sub = Subgraph::new(&kg, vec![], (10..20).collect()).unwrap();
    let view = kg.video_features().unwrap().row(13);
    let r = fine(&kg, &sub, &view, 1).unwrap();
    assert_eq!(r.hits[0].id, 13);
    assert!((r.hits[0].score - 1.0).abs() < 1e-5);
    assert_eq!(r.next, vec![14]);
    assert_eq!(r.tail, Some(14));
    let empty = Subgraph::new(&kg, vec![], vec![]).unwrap();
    let r = fine(&kg, &empty, &view, 3).unwrap();
    assert!(r.hits.is_empty() && r.tail.is_none());
}

#[test]
fn augmentation_mix() {
    let d = small(90, 3);
    let kg = Kg::from_bytes(&serialize_kg(&d, &WriteOptions::default()).unwrap()).unwrap();
    // nodes 0,1 events, 2 scene, 3,4 events, 5 scene
    let s = augment("find the sink", &kg, &[2, 0, 5, 1, 3], Mix::default());
    let want = format!(
        "find the sink <EVENT> {} {} <SCENE> {}",
        kg.text(0),
        kg.text(1),
        kg.text(2)
    );
    assert_eq!(s, want);
    let s = augment(
        "go",
        &kg,
        &[0, 1],
        Mix {
            events: 1,
            scenes: 2,
        },
    );
    assert_eq!(s, format!("go <EVENT> {}", kg.text(0)));
    assert_eq!(augment("go", &kg, &[], Mix::default()), "go");
}

#[test]
fn instruction_limits() {
    assert!(prepare_instruction("   ").is_err());
    assert!(prepare_instruction("").is_err());
    assert_eq!(
        prepare_instruction("  find the sink ").unwrap(),
        "find the sink"
    );
    let long = "go to the kitchen ".repeat(600); // 10.8k chars
    let p = prepare_instruction(&long).unwrap();
    assert!(p.chars().count() <= retrieval::MAX_INSTRUCTION_CHARS);
    assert!(p.ends_with("kitchen") || p.ends_with("the") || p.ends_with("to") || p.ends_with("go"));
    let no_space = "é".repeat(10_000);
    assert_eq!(
        prepare_instruction(&no_space).unwrap().chars().count(),
        1000
    );
}

#[test]
fn builder_edges_records_and_npy() {
    let text = r#"{"video_id":"a","order":2,"label":"Event","description":"x2","source_room":"hall","action":"walk","target_room":"kitchen"}
{"video_id":"a","order":1,"label":"Scene","description":"x1","source_room":"hall","target_room":"hall"}

{"video":"b","order":0,"label":"Event","text":"y0","source_room":"kitchen","action":"turn","target_room":"bathroom","start_s":1.0,"end_s":3.5}
{"video_id":"a","order":5,"label":"Event","description":"x5","source_room":"kitchen","action":"go","target_room":"bedroom"}"#;
    let p = std::path::Path::new("r.jsonl");
    let nodes = build::parse_records(text, p).unwrap();
    assert_eq!(nodes.len(), 4);
    assert_eq!(nodes[2].clip_s, Some((1.0, 3.5)));
    assert_eq!(
        build::succession_edges(&nodes, p).unwrap(),
        vec![(1, 0), (0, 3)]
    );
    let bad = text.replace("\"order\":5", "\"order\":2");
    let e = build::succession_edges(&build::parse_records(&bad, p).unwrap(), p)
        .unwrap_err()
        .to_string();
    assert!(e.contains("order 2 repeats"), "{e}");
    let e = build::parse_records(&text.replace("Scene", "Room"), p)
        .unwrap_err()
        .to_string();
    assert!(e.contains("record 2") && e.contains("Room"), "{e}");
    let e = build::parse_records("{\"video_id\": 1}", p)
        .unwrap_err()
        .to_string();
    assert!(e.contains("record 1"), "{e}");
    // npy f4 (2, 3)
    let hdr = "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }";
    let mut h = hdr.to_string();
    while !(10 + h.len() + 1).is_multiple_of(64) {
        h.push(' ');
    }
    h.push('\n');
    let mut b = b"\x93NUMPY\x01\x00".to_vec();
    b.extend((h.len() as u16).to_le_bytes());
    b.extend(h.as_bytes());
    for x in [1f32, 2., 3., 4., 5., 6.] {
        b.extend(x.to_le_bytes());
    }
    let a = build::parse_npy(&b, p).unwrap();
    assert_eq!((a.rows, a.cols, a.data[5]), (2, 3, 6.0));
    assert!(build::parse_npy(&b[..b.len() - 1], p).is_err());
    assert!(build::parse_npy(b"junk", p).is_err());
    // wrong row count
    let t = build::Array2 {
        rows: 3,
        cols: 3,
        data: vec![0.1; 9],
    };
    let v = build::Array2 {
        rows: 4,
        cols: 2,
        data: vec![0.1; 8],
    };
    let e = build::build_kg(nodes.clone(), p, t, v.clone(), Default::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("3 rows for 4 records"), "{e}");
    let t = build::Array2 {
        rows: 4,
        cols: 3,
        data: vec![0.1; 12],
    };
    let d = build::build_kg(nodes, p, t, v, Default::default()).unwrap();
    let kg = Kg::from_bytes(&serialize_kg(&d, &WriteOptions::default()).unwrap()).unwrap();
    assert_eq!(kg.successors(1), &[0]);
    assert!(!kg.is_synthetic());
}

#[test]
fn synthetic_generator_is_deterministic_and_shaped() {
    let a = small(300, 10);
    let b = small(300, 10);
    assert_eq!(a.text, b.text);
    assert_eq!(a.edges.len(), 290);
    let scenes = a.nodes.iter().filter(|n| n.label == Label::Scene).count();
    assert_eq!(scenes, 100);
    // event target room = next node's source room (a tour)
    for &(x, y) in &a.edges {
        assert_eq!(
            a.nodes[x as usize].target_room,
            a.nodes[y as usize].source_room
        );
    }
    let ba = serialize_kg(&a, &WriteOptions::default()).unwrap();
    let bb = serialize_kg(&b, &WriteOptions::default()).unwrap();
    // the header's JSON key order follows a HashMap, so compare the tensor checksum
    let (ka, kb) = (Kg::from_bytes(&ba).unwrap(), Kg::from_bytes(&bb).unwrap());
    assert_eq!(ka.metadata()["checksum"], kb.metadata()["checksum"]);
    assert_eq!(ba.len(), bb.len());
}

mod props {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, .. ProptestConfig::default() })]
        /// Random byte damage never panics the loader.
        #[test]
        fn loader_never_panics(pos in 0usize..4000, val in any::<u8>(), cut in 0usize..4000) {
            let b = serialize_kg(&small(40, 2), &WriteOptions::default()).unwrap();
            let mut c = b.clone();
            let p = pos % c.len();
            c[p] = val;
            let _ = Kg::from_bytes(&c);
            let _ = Kg::from_bytes(&b[..cut.min(b.len())]);
        }

        /// Top-K equals the brute-force ranking on random small graphs.
        #[test]
        fn top_k_is_brute_force(seed in any::<u64>(), k in 1usize..10) {
            let p = synth::SynthParams { nodes: 80, videos: 4, text_dim: 8, video_dim: 4, seed, ..Default::default() };
            let d = synth::generate(&p, &mut |_, _| {}).unwrap();
            let kg = Kg::from_bytes(&serialize_kg(&d, &WriteOptions { dtype: FeatureDtype::F32, ..Default::default() }).unwrap()).unwrap();
            let q = rng::Rng::new(seed ^ 1).unit(8);
            let got: Vec<u32> = top_k(&kg, &q, k, Search::Exact).unwrap().iter().map(|h| h.id).collect();
            prop_assert_eq!(got, brute(&kg, &q, k));
        }
    }
}

#[test]
fn checksum_hashers_agree_across_chunkings() {
    let mut r = crate::rng::Rng::new(8);
    let data: Vec<u8> = (0..300_000).map(|_| r.below(256) as u8).collect();
    for cut in [0usize, 1, 17, 240, 241, 1024, 65_536, 100_003, 299_999] {
        let (a, b) = data.split_at(cut);
        let t = [("a", a), ("b", b)];
        assert_eq!(
            crate::format::checksum(t),
            crate::format::checksum_xxhash_rust(t),
            "cut {cut}"
        );
    }
    for len in [0usize, 1, 16, 128, 129, 240, 241, 1000, 5000] {
        let t = [("x", &data[..len])];
        assert_eq!(
            crate::format::checksum(t),
            crate::format::checksum_xxhash_rust(t),
            "len {len}"
        );
    }
}

#[test]
fn ivf_int8_codes_are_the_quantised_unit_rows_and_are_validated() {
    let d = small(1500, 30);
    let b = serialize_kg(
        &d,
        &WriteOptions {
            ivf_lists: Some(12),
            ..Default::default()
        },
    )
    .unwrap();
    let kg = Kg::from_bytes(&b).unwrap();
    let ivf = kg.ivf().unwrap();
    let (codes, scales) = ivf.codes.expect("writer stores int8 codes");
    let text = kg.text_embeddings().unwrap();
    let dim = kg.text_dim();
    for (r, &id) in ivf.ids.iter().enumerate() {
        let mut u = text.row(id as usize);
        rng::normalize(&mut u);
        let s = scales[r];
        assert!(s > 0.0);
        for (c, x) in codes[r * dim..(r + 1) * dim].iter().zip(&u) {
            assert!((*c as f32 * s - x).abs() <= 0.5 * s + 1e-6, "row {r}");
            assert!(*c >= -127);
        }
    }
    // the int8 scan + exact re-rank returns exact scores; with every list probed it finds
    // the exact top-k here, and the same as the f16-row scan of a file without codes
    let plain = rewrite(&b, |t, _| {
        t.remove(names::IVF_CODES);
        t.remove(names::IVF_SCALES);
    });
    let kg2 = Kg::from_bytes(&plain).unwrap();
    assert!(kg2.ivf().unwrap().codes.is_none());
    let mut r = rng::Rng::new(4);
    let (mut hit, mut hit_rows) = (0, 0);
    for _ in 0..30 {
        let q = r.unit(dim);
        let e = top_k(&kg, &q, 5, Search::Exact).unwrap();
        assert_eq!(top_k(&kg, &q, 5, Search::Ivf { nprobe: 12 }).unwrap(), e);
        assert_eq!(top_k(&kg2, &q, 5, Search::Ivf { nprobe: 12 }).unwrap(), e);
        let ids: Vec<u32> = e.iter().map(|h| h.id).collect();
        for h in top_k(&kg, &q, 5, Search::Ivf { nprobe: 4 }).unwrap() {
            hit += ids.contains(&h.id) as usize;
            let qn = retrieval::normalized_query(&q, dim, "q").unwrap();
            let exact = text.dot_row(h.id as usize, &qn) * kg.text_inv_norms()[h.id as usize];
            assert_eq!(h.score, exact, "re-ranked scores are exact");
        }
        for h in top_k(&kg2, &q, 5, Search::Ivf { nprobe: 4 }).unwrap() {
            hit_rows += ids.contains(&h.id) as usize;
        }
    }
    assert!(
        hit + 3 >= hit_rows,
        "int8 pass lost recall: {hit} vs {hit_rows}"
    );
    // validation
    let neg = rewrite(&b, |t, _| {
        let s = t.get_mut(names::IVF_SCALES).unwrap();
        s.2[8..12].copy_from_slice(&(-1.0f32).to_le_bytes());
    });
    let e = err_of(&neg);
    assert!(e.contains("ivf.scales") && e.contains("row 2"), "{e}");
    let nan = rewrite(&b, |t, _| {
        let s = t.get_mut(names::IVF_SCALES).unwrap();
        s.2[0..4].copy_from_slice(&f32::NAN.to_le_bytes());
    });
    assert!(err_of(&nan).contains("ivf.scales"));
    let half = rewrite(&b, |t, _| {
        t.remove(names::IVF_SCALES);
    });
    assert!(
        err_of(&half).contains("`ivf.scales` is missing"),
        "{}",
        err_of(&half)
    );
    let shape = rewrite(&b, |t, _| {
        let c = t.get_mut(names::IVF_CODES).unwrap();
        c.1 = vec![1500 * 16];
    });
    assert!(err_of(&shape).contains("ivf.codes"), "{}", err_of(&shape));
}

#[test]
fn default_search_is_ivf_and_exact_without_an_index() {
    assert_eq!(
        Search::default(),
        Search::Ivf {
            nprobe: ivf::DEFAULT_NPROBE
        }
    );
    assert_eq!(CoarseParams::default().search, Search::default());
    let d = small(600, 12);
    let kg = Kg::from_bytes(&serialize_kg(&d, &WriteOptions::default()).unwrap()).unwrap();
    assert!(kg.ivf().is_none());
    let mut r = rng::Rng::new(2);
    for _ in 0..10 {
        let q = r.unit(16);
        let a = coarse(&kg, &q, &CoarseParams::default()).unwrap();
        let b = coarse(
            &kg,
            &q,
            &CoarseParams {
                search: Search::Exact,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(a.seeds, b.seeds);
        assert_eq!(a.nodes, b.nodes);
    }
}

/// f64 brute force of one fine step (the definition in `FineResult`'s docs).
fn fine_brute(kg: &Kg, nodes: &[u32], view: &[f32], n: usize) -> (Vec<u32>, Vec<f64>) {
    let vf = kg.video_features().unwrap();
    let qn: f64 = view.iter().map(|x| (*x as f64).powi(2)).sum::<f64>().sqrt();
    let mut s: Vec<(f64, u32)> = nodes
        .iter()
        .map(|&id| {
            let r = vf.row(id as usize);
            let rn: f64 = r.iter().map(|x| (*x as f64).powi(2)).sum::<f64>().sqrt();
            let dot: f64 = r.iter().zip(view).map(|(a, b)| *a as f64 * *b as f64).sum();
            (if rn > 0.0 { dot / rn / qn } else { 0.0 }, id)
        })
        .collect();
    s.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    s.truncate(n);
    (
        s.iter().map(|x| x.1).collect(),
        s.iter().map(|x| x.0).collect(),
    )
}

#[test]
fn fine_into_reuses_its_buffers_and_matches_brute_force() {
    for dtype in [FeatureDtype::F16, FeatureDtype::F32] {
        let d = small(400, 8);
        let kg = Kg::from_bytes(
            &serialize_kg(
                &d,
                &WriteOptions {
                    dtype,
                    ..Default::default()
                },
            )
            .unwrap(),
        )
        .unwrap();
        let mut r = rng::Rng::new(7);
        let nodes: Vec<u32> = (0..40).map(|_| r.below(400) as u32).collect();
        let mut nodes_dedup = nodes.clone();
        nodes_dedup.sort_unstable();
        nodes_dedup.dedup();
        let sub = Subgraph::new(&kg, vec![], nodes_dedup.clone()).unwrap();
        assert!(sub.contains(nodes_dedup[3]) && !sub.contains(10_000));
        let mut out = FineResult {
            hits: Vec::new(),
            next: Vec::new(),
            tail: None,
        };
        for step in 0..50 {
            let mut v = kg
                .video_features()
                .unwrap()
                .row(nodes_dedup[step % nodes_dedup.len()] as usize);
            v.iter_mut().for_each(|x| *x += 0.05 * r.normal());
            fine_into(&kg, &sub, &v, 3, &mut out).unwrap();
            assert_eq!(out, fine(&kg, &sub, &v, 3).unwrap());
            let (ids, scores) = fine_brute(&kg, &nodes_dedup, &v, 3);
            assert_eq!(out.hits.iter().map(|h| h.id).collect::<Vec<_>>(), ids);
            for (h, s) in out.hits.iter().zip(scores) {
                assert!((h.score as f64 - s).abs() < 1e-5, "{} vs {s}", h.score);
            }
        }
        // bad views: named errors, buffers left usable
        assert!(fine_into(&kg, &sub, &[1.0; 3], 3, &mut out).is_err());
        let mut bad = vec![0.5f32; kg.video_dim()];
        bad[4] = f32::NAN;
        let e = fine_into(&kg, &sub, &bad, 3, &mut out)
            .unwrap_err()
            .to_string();
        assert!(e.contains("column 4"), "{e}");
        let e = fine_into(&kg, &sub, &vec![0.0; kg.video_dim()], 3, &mut out)
            .unwrap_err()
            .to_string();
        assert!(e.contains("zero norm"), "{e}");
        // out-of-range subgraph node
        assert!(Subgraph::new(&kg, vec![], vec![400]).is_err());
    }
}

#[test]
fn check_video_encoder_refuses_another_encoder_naming_both() {
    let mut d = small(20, 2);
    d.meta
        .insert("video_encoder".into(), "efficientnet-lite0".into());
    let kg = Kg::from_bytes(&serialize_kg(&d, &WriteOptions::default()).unwrap()).unwrap();
    assert_eq!(kg.video_encoder(), Some("efficientnet-lite0"));
    kg.check_video_encoder("efficientnet-lite0").unwrap();
    let e = kg.check_video_encoder("dinov2-small").unwrap_err();
    assert!(matches!(e, KgError::VideoEncoderMismatch { .. }));
    let m = e.to_string();
    assert!(
        m.contains("`efficientnet-lite0`") && m.contains("`dinov2-small`"),
        "{m}"
    );
    d.meta.remove("video_encoder");
    let kg = Kg::from_bytes(&serialize_kg(&d, &WriteOptions::default()).unwrap()).unwrap();
    let m = kg
        .check_video_encoder("dinov2-small")
        .unwrap_err()
        .to_string();
    assert!(
        m.contains("(none recorded)") && m.contains("dinov2-small"),
        "{m}"
    );
}
