//! # ste-kg: the YE-KG event knowledge graph and its coarse-to-fine retrieval
//!
//! The event graph of STE-VLN (paper Sec. III and IV-A): nodes are `Event` transitions
//! (`[source room] -> [action] -> [target room]`) or `Scene` descriptions mined from indoor
//! tour videos, each with a text embedding (384-d, all-MiniLM-L6-v2) and a video feature
//! (768-d); directed `Succession` edges join consecutive nodes of one video.
//!
//! Main types and functions:
//! * [`Kg`]: a loaded graph. [`Kg::open`] memory-maps a `.kg` file (safetensors, see
//!   `FORMAT.md`) and validates metadata, shapes, ids, edges, strings, NaN/Inf features and
//!   the xxh3 checksum; features are zero-copy f16/f32 views into the map.
//! * [`KgData`] + [`write_kg`]: an owned graph and its writer (optionally with an IVF index).
//! * [`build`]: event records (JSONL) + `.npy`/safetensors features -> [`KgData`].
//! * [`segment`]: the paper's frame-labelling / entropy-representative clip segmentation.
//! * [`tour`]: a graph from the robot's own tour (frames with poses and view features +
//!   `ROOMS.yaml` -> Scene/Event nodes), the paper's III-B with the view encoder standing in
//!   for CLIP; [`Kg::check_video_encoder`] refuses a graph made by another view encoder.
//! * [`synth`]: a seeded synthetic graph at the paper's scale (86.4k nodes, 83.4k edges).
//! * [`retrieval`]: [`coarse`] (top-K by cosine + bounded BFS -> [`Subgraph`]), [`fine`]
//!   (view -> top-n -> successors -> tail), [`augment`] (`I <EVENT> T1 T2 <SCENE> T3`).
//!
//! ```
//! use ste_kg::{synth, write_kg, Kg, WriteOptions, coarse, CoarseParams};
//! let p = synth::SynthParams { nodes: 300, videos: 10, text_dim: 8, video_dim: 6, ..Default::default() };
//! let data = synth::generate(&p, &mut |_, _| {}).unwrap();
//! let dir = tempfile::tempdir().unwrap();
//! let path = dir.path().join("g.kg");
//! write_kg(&path, &data, &WriteOptions::default()).unwrap();
//! let kg = Kg::open(&path).unwrap();
//! let q = kg.text_embeddings().unwrap().row(7);
//! let sub = coarse(&kg, &q, &CoarseParams::default()).unwrap();
//! assert_eq!(sub.seeds[0].id, 7);
//! ```
//!
//! Design decision: exact search is the reference and is always available; the IVF index
//! ([`ivf`]) is an optional tensor group in the same file (centroids, lists, and int8 codes
//! of the rows in list order). The default [`Search`] probes it with
//! [`ivf::DEFAULT_NPROBE`] lists (recall@5 against exact measured by `kg bench`) and is
//! exact search when the file has no index; [`Search::Exact`] forces the reference.
//!
//! Does not: encode text (that is `ste-infer`'s `TextEncoder`; this crate takes embedding
//! vectors), run a vision encoder, describe clips (LLaVA / GPT-4 in the paper), write files
//! in place (writes go to a temp file and are renamed), or install a tracing subscriber.

#![deny(missing_docs)]
#![cfg_attr(not(test), deny(clippy::unwrap_used))]

pub mod build;
mod error;
pub mod format;
pub mod ivf;
pub mod kernels;
pub mod retrieval;
pub mod rng;
pub mod segment;
pub mod synth;
pub mod tour;

pub use error::{KgError, Result};
pub use format::{
    FeatureDtype, Features, Kg, KgData, Label, NodeRecord, Stats, WriteOptions, serialize_kg,
    write_kg,
};
pub use retrieval::{
    CoarseParams, FineResult, Hit, Mix, Search, Subgraph, augment, coarse, expand, fine, fine_into,
    prepare_instruction, rank_subgraph, top_k,
};

#[cfg(test)]
mod tests;
