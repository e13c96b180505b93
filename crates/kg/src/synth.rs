//! Synthetic YE-KG at the paper's scale, for benchmarks and tests. Clearly marked synthetic
//! (`synthetic = "true"` plus the generator parameters in the file's metadata).
//!
//! Each video is a house tour: a random walk over a fixed room-adjacency graph (entrance,
//! hallway, living room, kitchen, ...). Inside a video, nodes follow the pattern
//! Event, Event, Scene (exactly 2:1); an Event moves from the current room to an adjacent
//! one, a Scene describes the current room. Text embeddings (default 384-d) and video
//! features (default 768-d) are `normalize(w_src * P[src] + w_tgt * P[tgt] + w_a * A[action] +
//! noise)` with random unit room prototypes `P`, so they carry room structure. Edges join
//! consecutive nodes of a video, so edges = nodes - videos.

use std::collections::BTreeMap;

use crate::error::{KgError, Result};
use crate::format::{KgData, Label, NodeRecord};
use crate::rng::{Rng, normalize};

/// Room names and their adjacency in the synthetic houses.
pub const ROOMS: &[(&str, &[usize])] = &[
    ("entrance", &[1, 2]),
    ("hallway", &[0, 2, 4, 5, 6, 7, 9]),
    ("living room", &[0, 1, 3, 8, 10]),
    ("kitchen", &[2, 8, 11]),
    ("bedroom", &[1, 5, 7]),
    ("bathroom", &[1, 4]),
    ("office", &[1]),
    ("closet", &[1, 4]),
    ("dining room", &[2, 3]),
    ("stairs", &[1]),
    ("balcony", &[2]),
    ("laundry room", &[3]),
];

const ACTIONS: &[&str] = &[
    "walks through the doorway",
    "turns left down the corridor",
    "turns right past the wall",
    "walks straight ahead",
    "goes around the corner",
    "steps through the open door",
    "walks past the table",
    "moves along the hallway",
];

const DETAILS: &[&str] = &[
    "wooden floors",
    "white walls",
    "a large window",
    "a ceiling light",
    "red curtains",
    "a grey rug",
    "a potted plant",
    "built-in shelves",
    "a framed picture",
    "tiled floors",
];

/// Generator parameters.
#[derive(Debug, Clone)]
pub struct SynthParams {
    /// Total nodes (>= videos).
    pub nodes: usize,
    /// Videos (tours); edges = nodes - videos.
    pub videos: usize,
    /// Text-embedding dimension.
    pub text_dim: usize,
    /// Video-feature dimension.
    pub video_dim: usize,
    /// Noise norm relative to the unit prototypes.
    pub noise: f32,
    /// Seed.
    pub seed: u64,
}

impl Default for SynthParams {
    /// Paper scale: 86,400 nodes, 3,000 videos (83,400 edges), 384-d text, 768-d video.
    fn default() -> Self {
        SynthParams {
            nodes: 86_400,
            videos: 3_000,
            text_dim: 384,
            video_dim: 768,
            noise: 0.8,
            seed: 20_260_101,
        }
    }
}

fn mix(rng: &mut Rng, dim: usize, parts: &[(&[f32], f32)], noise: f32, out: &mut Vec<f32>) {
    let s = noise / (dim as f32).sqrt();
    let mut v: Vec<f32> = (0..dim).map(|_| s * rng.normal()).collect();
    for (p, w) in parts {
        for (x, y) in v.iter_mut().zip(p.iter()) {
            *x += w * y;
        }
    }
    normalize(&mut v);
    out.extend_from_slice(&v);
}

/// Generates a synthetic KG. `progress(done, total)` is called every 1024 nodes and at the end.
pub fn generate(p: &SynthParams, progress: &mut dyn FnMut(usize, usize)) -> Result<KgData> {
    if p.videos == 0 || p.nodes < p.videos {
        return Err(KgError::param(
            "videos",
            format!(
                "need 1 <= videos <= nodes, got videos={} nodes={}",
                p.videos, p.nodes
            ),
        ));
    }
    if p.text_dim == 0 || p.video_dim == 0 {
        return Err(KgError::param("dims", "must be > 0"));
    }
    let mut rng = Rng::new(p.seed);
    let tp: Vec<Vec<f32>> = ROOMS.iter().map(|_| rng.unit(p.text_dim)).collect();
    let vp: Vec<Vec<f32>> = ROOMS.iter().map(|_| rng.unit(p.video_dim)).collect();
    let ta: Vec<Vec<f32>> = ACTIONS.iter().map(|_| rng.unit(p.text_dim)).collect();
    let va: Vec<Vec<f32>> = ACTIONS.iter().map(|_| rng.unit(p.video_dim)).collect();
    let mut d = KgData {
        text_dim: p.text_dim,
        video_dim: p.video_dim,
        ..Default::default()
    };
    d.nodes.reserve(p.nodes);
    d.text.reserve(p.nodes * p.text_dim);
    d.video.reserve(p.nodes * p.video_dim);
    let per = p.nodes / p.videos;
    let extra = p.nodes % p.videos;
    let mut done = 0usize;
    for v in 0..p.videos {
        let len = per + usize::from(v < extra);
        let video = format!("synthetic_tour_{v:05}");
        let mut room = rng.below(3); // start at entrance, hallway or living room
        let mut t = 0f32;
        for order in 0..len {
            let label = if order % 3 == 2 {
                Label::Scene
            } else {
                Label::Event
            };
            let dur = (11.6 + 1.5 * rng.normal()).clamp(6.0, 13.0);
            let clip = Some((t, t + dur));
            t += dur;
            let (src, tgt, act) = match label {
                Label::Event => {
                    let adj = ROOMS[room].1;
                    let next = adj[rng.below(adj.len())];
                    (room, next, rng.below(ACTIONS.len()))
                }
                Label::Scene => (room, room, 0),
            };
            let (sname, tname) = (ROOMS[src].0, ROOMS[tgt].0);
            let (action, description) = match label {
                Label::Event => (
                    ACTIONS[act].to_string(),
                    format!(
                        "The camera leaves the {sname}, {}, and enters the {tname}.",
                        ACTIONS[act]
                    ),
                ),
                Label::Scene => {
                    let a = DETAILS[rng.below(DETAILS.len())];
                    let b = DETAILS[rng.below(DETAILS.len())];
                    (String::new(), format!("The {sname} has {a} and {b}."))
                }
            };
            match label {
                Label::Event => {
                    mix(
                        &mut rng,
                        p.text_dim,
                        &[(&tp[src], 0.6), (&tp[tgt], 1.0), (&ta[act], 0.3)],
                        p.noise,
                        &mut d.text,
                    );
                    mix(
                        &mut rng,
                        p.video_dim,
                        &[(&vp[src], 0.6), (&vp[tgt], 1.0), (&va[act], 0.3)],
                        p.noise,
                        &mut d.video,
                    );
                }
                Label::Scene => {
                    mix(
                        &mut rng,
                        p.text_dim,
                        &[(&tp[src], 1.0)],
                        p.noise,
                        &mut d.text,
                    );
                    mix(
                        &mut rng,
                        p.video_dim,
                        &[(&vp[src], 1.0)],
                        p.noise,
                        &mut d.video,
                    );
                }
            }
            let id = d.nodes.len() as u32;
            if order > 0 {
                d.edges.push((id - 1, id));
            }
            d.nodes.push(NodeRecord {
                label,
                video: video.clone(),
                order: order as u32,
                source_room: sname.to_string(),
                action,
                target_room: tname.to_string(),
                description,
                clip_s: clip,
            });
            room = tgt;
            done += 1;
            if done.is_multiple_of(1024) {
                progress(done, p.nodes);
            }
        }
    }
    progress(done, p.nodes);
    let mut meta = BTreeMap::new();
    meta.insert("synthetic".into(), "true".into());
    meta.insert(
        "generator".into(),
        format!(
            "ste-kg synth nodes={} videos={} text_dim={} video_dim={} noise={} seed={}",
            p.nodes, p.videos, p.text_dim, p.video_dim, p.noise, p.seed
        ),
    );
    meta.insert(
        "text_encoder".into(),
        "synthetic (room prototypes + noise)".into(),
    );
    meta.insert(
        "video_encoder".into(),
        "synthetic (room prototypes + noise)".into(),
    );
    d.meta = meta;
    Ok(d)
}

/// A synthetic query embedding "towards" a room (the room's text prototype plus noise),
/// used by the benchmark. Deterministic in `seed`.
pub fn room_query(p: &SynthParams, room: usize, noise: f32, seed: u64) -> Vec<f32> {
    let mut rng = Rng::new(p.seed);
    let tp: Vec<Vec<f32>> = ROOMS.iter().map(|_| rng.unit(p.text_dim)).collect();
    let mut r2 = Rng::new(seed);
    let mut out = Vec::new();
    mix(
        &mut r2,
        p.text_dim,
        &[(&tp[room % ROOMS.len()], 1.0)],
        noise,
        &mut out,
    );
    out
}
