//! Fuzz the YE-KG loader: arbitrary bytes must give a typed error or a graph whose every
//! accessor and retrieval call works without panicking.
#![no_main]

use libfuzzer_sys::fuzz_target;
use ste_kg::{CoarseParams, Kg, Mix, Search};

fuzz_target!(|data: &[u8]| {
    // raw bytes (checksum usually fails), then the same tensors with a recomputed checksum so
    // that mutations reach the shape / id / edge / string / feature validation behind it
    exercise(data);
    if let Ok(resealed) = ste_kg::format::reseal(data) {
        exercise(&resealed);
    }
});

fn exercise(data: &[u8]) {
    let Ok(kg) = Kg::from_bytes(data) else { return };
    let _ = kg.stats();
    let n = kg.num_nodes() as u32;
    for id in (0..n).take(64) {
        let _ = (
            kg.text(id),
            kg.action(id),
            kg.source_room(id),
            kg.target_room(id),
            kg.video(id),
        );
        let _ = (kg.label(id), kg.order(id), kg.clip_s(id), kg.successors(id));
    }
    let q: Vec<f32> = (0..kg.text_dim())
        .map(|i| (i as f32 * 0.37).sin() + 0.1)
        .collect();
    for search in [Search::Exact, Search::Ivf { nprobe: 2 }] {
        let p = CoarseParams {
            k: 3,
            max_depth: 4,
            max_nodes: 16,
            search,
        };
        if let Ok(sub) = ste_kg::coarse(&kg, &q, &p) {
            let view: Vec<f32> = (0..kg.video_dim())
                .map(|i| (i as f32 * 0.11).cos())
                .collect();
            let _ = ste_kg::fine(&kg, &sub, &view, 3);
            if let Ok(r) = ste_kg::rank_subgraph(&kg, &sub, &q) {
                let ids: Vec<u32> = r.iter().map(|h| h.id).collect();
                let _ = ste_kg::augment("find the sink", &kg, &ids, Mix::default());
            }
        }
    }
}
