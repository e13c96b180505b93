//! The bundled demo KG (`data/demo_kg/demo.kg`, built by `kg build` from
//! `data/demo_kg/events.jsonl` with the real all-MiniLM-L6-v2 encoder) retrieves the expected
//! rooms for the coarse instructions of `data/demo_kg/instructions.jsonl`, which were written
//! independently of the KG's wording (meaning, not word overlap).
//!
//! Needs the fetched model (`scripts/fetch_models.sh`); without it: `SKIP`, unless
//! `STE_REQUIRE_ORACLES=1`.

use std::path::PathBuf;

use ste_infer::TextEncoder;
use ste_kg::{Kg, Label, Mix, Search};

use crate::support;

fn encoder() -> Option<TextEncoder> {
    let dir = TextEncoder::default_dir();
    if !dir.join("model.onnx").is_file() {
        assert!(
            !support::oracles_required(),
            "text encoder model absent at {} (STE_REQUIRE_ORACLES=1)",
            dir.display()
        );
        println!(
            "SKIP: text encoder model absent at {} (run scripts/fetch_models.sh)",
            dir.display()
        );
        return None;
    }
    Some(TextEncoder::load(&dir).expect("load encoder"))
}

fn demo() -> Kg {
    let p: PathBuf = support::repo_root().join("data/demo_kg/demo.kg");
    Kg::open(&p).expect("the committed demo KG loads")
}

/// A seed is "in" a room when it is an Event whose target is that room or a Scene of it.
fn room_of(kg: &Kg, id: u32) -> &str {
    kg.target_room(id)
}

#[test]
fn kg_demo_is_real_text_with_marked_synthetic_video() {
    let kg = demo();
    assert!(kg.num_nodes() >= 300, "several hundred descriptions");
    assert_eq!(kg.text_dim(), 384);
    let m = kg.metadata();
    assert!(
        m["text_encoder"].contains("all-MiniLM-L6-v2"),
        "{:?}",
        m.get("text_encoder")
    );
    assert!(
        m["video_encoder"].starts_with("SYNTHETIC"),
        "video features are marked synthetic"
    );
    let s = kg.stats();
    assert!(s.events > s.scenes && s.scenes > 0);
    // paper edges: each node to the next of its tour
    for (a, b) in kg.edges() {
        assert_eq!(kg.video(a), kg.video(b));
        assert_eq!(kg.order(a) + 1, kg.order(b));
    }
}

#[test]
fn kg_demo_retrieves_expected_rooms() {
    let Some(enc) = encoder() else { return };
    let kg = demo();
    let table =
        std::fs::read_to_string(support::repo_root().join("data/demo_kg/instructions.jsonl"))
            .unwrap();
    let mut rows = 0;
    let mut failures = Vec::new();
    for line in table.lines().filter(|l| !l.trim().is_empty()) {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        let ins = v["instruction"].as_str().unwrap();
        let rooms: Vec<&str> = v["expected_rooms"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r.as_str().unwrap())
            .collect();
        let q = enc.encode(ins).unwrap();
        let seeds = ste_kg::top_k(&kg, &q, 3, Search::Exact).unwrap();
        let got: Vec<&str> = seeds.iter().map(|h| room_of(&kg, h.id)).collect();
        if !got.iter().all(|r| rooms.contains(r)) {
            failures.push(format!(
                "{ins:?}: expected {rooms:?}, top-3 seeds in {got:?}"
            ));
        }
        rows += 1;
    }
    assert!(rows >= 10, "at least 10 instructions, got {rows}");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn kg_demo_find_the_sink_is_bathroom_and_augments() {
    let Some(enc) = encoder() else { return };
    let kg = demo();
    let ins = ste_kg::prepare_instruction("find the sink").unwrap();
    let q = enc.encode(&ins).unwrap();
    let sub = ste_kg::coarse(&kg, &q, &ste_kg::CoarseParams::default()).unwrap();
    assert_eq!(room_of(&kg, sub.seeds[0].id), "bathroom");
    assert!(sub.nodes.len() >= sub.seeds.len());
    let ranked = ste_kg::rank_subgraph(&kg, &sub, &q).unwrap();
    let ids: Vec<u32> = ranked.iter().map(|h| h.id).collect();
    let aug = ste_kg::augment(&ins, &kg, &ids, Mix::default());
    assert!(aug.starts_with("find the sink <EVENT> "), "{aug}");
    let events: Vec<u32> = ids
        .iter()
        .copied()
        .filter(|&i| kg.label(i) == Label::Event)
        .take(2)
        .collect();
    assert!(aug.contains(kg.text(events[0])));
}

#[test]
fn kg_demo_empty_and_huge_instructions() {
    assert!(
        ste_kg::prepare_instruction("  \n ")
            .unwrap_err()
            .to_string()
            .contains("empty")
    );
    let huge = "please find the bathroom sink ".repeat(400); // 12k characters
    let cut = ste_kg::prepare_instruction(&huge).unwrap();
    assert!(cut.chars().count() <= ste_kg::retrieval::MAX_INSTRUCTION_CHARS);
    let Some(enc) = encoder() else { return };
    let kg = demo();
    let q = enc.encode(&cut).unwrap();
    let seeds = ste_kg::top_k(&kg, &q, 3, Search::Exact).unwrap();
    assert_eq!(seeds.len(), 3);
}
