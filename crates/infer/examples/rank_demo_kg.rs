//! Check the demo KG texts with the real encoder: for each instruction of `data/demo_kg/instructions.jsonl`,
//! rank every description of `data/demo_kg/events.jsonl` by cosine and print the top K with their rooms
//! (an Event counts for its target room, a Scene for its room). Exit status 1 if a top-K seed lands outside
//! the instruction's expected rooms.
//!
//! `cargo run --release -p ste-infer --example rank_demo_kg -- [K]` (default K = 3), from the repository root.

use std::process::ExitCode;

use ste_infer::{TextEncoder, repo_root};

fn main() -> ExitCode {
    match run() {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

fn read_jsonl(
    path: &std::path::Path,
) -> Result<Vec<serde_json::Value>, Box<dyn std::error::Error>> {
    let body = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    body.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l).map_err(|e| format!("{}:{}: {e}", path.display(), i + 1).into())
        })
        .collect()
}

fn run() -> Result<bool, Box<dyn std::error::Error>> {
    let k: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(3);
    let root = repo_root();
    let events = read_jsonl(&root.join("data/demo_kg/events.jsonl"))?;
    let instructions = read_jsonl(&root.join("data/demo_kg/instructions.jsonl"))?;
    let enc = TextEncoder::load(&TextEncoder::default_dir())?;
    let mut vecs = Vec::with_capacity(events.len());
    for e in &events {
        vecs.push(
            enc.encode(
                e["description"]
                    .as_str()
                    .ok_or("event without description")?,
            )?,
        );
    }
    let mut all_ok = true;
    for ins in &instructions {
        let text = ins["instruction"]
            .as_str()
            .ok_or("instruction without text")?;
        let expected: Vec<&str> = ins["expected_rooms"]
            .as_array()
            .ok_or("instruction without expected_rooms")?
            .iter()
            .filter_map(|v| v.as_str())
            .collect();
        let q = enc.encode(text)?;
        let mut scored: Vec<(f32, usize)> = vecs
            .iter()
            .enumerate()
            .map(|(i, v)| (v.iter().zip(&q).map(|(a, b)| a * b).sum(), i))
            .collect();
        scored.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        let mut ok = true;
        let mut lines = Vec::new();
        for &(score, i) in scored.iter().take(k) {
            let e = &events[i];
            let room = e["target_room"].as_str().unwrap_or("?");
            let hit = expected.contains(&room);
            ok &= hit;
            lines.push(format!(
                "    {} {score:.3} {:5} {:12} {}",
                if hit { "+" } else { "-" },
                e["label"].as_str().unwrap_or("?"),
                room,
                e["description"].as_str().unwrap_or("")
            ));
        }
        println!(
            "{} {text:?} -> {expected:?}",
            if ok { "PASS" } else { "FAIL" }
        );
        for l in lines {
            println!("{l}");
        }
        all_ok &= ok;
    }
    Ok(all_ok)
}
