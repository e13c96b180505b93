//! The YE-KG file: writer ([`write_kg`]) and validating, zero-copy mmap loader ([`Kg`]).
//!
//! The layout is documented in `crates/kg/FORMAT.md` (and summarised in the crate doc).
//!
//! By job: `write` (validation of the in-memory graph, serialisation, atomic write), `load`
//! (the validating mmap loader, [`Kg`]) and `checksum` (the tensor checksum, the fused
//! hash + value scan the loader runs, [`reseal`]).

mod checksum;
mod load;
mod write;

pub use checksum::{
    TensorScan, checksum, checksum_xxhash_rust, reseal, scan_tensors, tensor_slices,
};
pub use load::{Features, Kg, Stats, view_to_f32};
pub use write::{serialize_kg, validate_data, write_kg};

use std::collections::BTreeMap;

/// Value of the `format` metadata field.
pub const FORMAT_NAME: &str = "ste-vln.ye-kg";
/// Value of the `version` metadata field written by this library (the only version it reads).
pub const FORMAT_VERSION: u32 = 1;

/// Tensor names (see FORMAT.md).
pub mod names {
    /// `U8 [N]`: 0 = Event, 1 = Scene.
    pub const LABEL: &str = "node.label";
    /// `U32 [N]`: index into the video-id strings.
    pub const VIDEO: &str = "node.video";
    /// `U32 [N]`: order of the node inside its video.
    pub const ORDER: &str = "node.order";
    /// `U32 [N]`: index into the room strings.
    pub const SOURCE_ROOM: &str = "node.source_room";
    /// `U32 [N]`: index into the room strings.
    pub const TARGET_ROOM: &str = "node.target_room";
    /// `F32 [N, 2]`: clip start and end in seconds (negative = unknown).
    pub const CLIP: &str = "node.clip_s";
    /// `U8 [bytes]` / `U64 [N+1]`: description texts.
    pub const TEXT_BYTES: &str = "node.text.bytes";
    /// Offsets of the description texts.
    pub const TEXT_OFFSETS: &str = "node.text.offsets";
    /// `U8 [bytes]` / `U64 [N+1]`: action phrases.
    pub const ACTION_BYTES: &str = "node.action.bytes";
    /// Offsets of the action phrases.
    pub const ACTION_OFFSETS: &str = "node.action.offsets";
    /// `U8 [bytes]` / `U64 [V+1]`: video ids.
    pub const VIDEOS_BYTES: &str = "videos.bytes";
    /// Offsets of the video ids.
    pub const VIDEOS_OFFSETS: &str = "videos.offsets";
    /// `U8 [bytes]` / `U64 [R+1]`: room names.
    pub const ROOMS_BYTES: &str = "rooms.bytes";
    /// Offsets of the room names.
    pub const ROOMS_OFFSETS: &str = "rooms.offsets";
    /// `F16|F32 [N, text_dim]`: text embeddings.
    pub const TEXT_EMB: &str = "text.embedding";
    /// `F16|F32 [N, video_dim]`: video features.
    pub const VIDEO_FEAT: &str = "video.feature";
    /// `U32 [E, 2]`: directed succession edges (from, to).
    pub const EDGES: &str = "edges";
    /// `F32 [C, text_dim]`: optional IVF centroids.
    pub const IVF_CENTROIDS: &str = "ivf.centroids";
    /// `U32 [C+1]`: optional IVF list offsets into `ivf.ids`.
    pub const IVF_OFFSETS: &str = "ivf.offsets";
    /// `U32 [N]`: optional IVF node ids grouped by list.
    pub const IVF_IDS: &str = "ivf.ids";
    /// `I8 [N, text_dim]`: optional int8 codes of the unit text embeddings, in `ivf.ids` order.
    pub const IVF_CODES: &str = "ivf.codes";
    /// `F32 [N]`: optional scales of `ivf.codes` (unit row r ~ `scales[r] * codes[r]`).
    pub const IVF_SCALES: &str = "ivf.scales";
}

/// Node label of the paper: a transition `Event-0` or a static `Scene-1`.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub enum Label {
    /// `[source room] -> [action] -> [target room]` transition.
    Event,
    /// Static scene description.
    Scene,
}

impl Label {
    /// The `U8` code in the file.
    pub fn code(self) -> u8 {
        match self {
            Label::Event => 0,
            Label::Scene => 1,
        }
    }
    /// Name as written in records and JSON (`Event` / `Scene`).
    pub fn as_str(self) -> &'static str {
        match self {
            Label::Event => "Event",
            Label::Scene => "Scene",
        }
    }
}

/// Storage type of the feature tensors.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FeatureDtype {
    /// IEEE half precision (default; halves the file).
    F16,
    /// IEEE single precision.
    F32,
}

/// One node as the builder holds it (owned strings).
#[derive(Debug, Clone, PartialEq)]
pub struct NodeRecord {
    /// Event or Scene.
    pub label: Label,
    /// Source video id.
    pub video: String,
    /// Order inside the video.
    pub order: u32,
    /// Source room (may equal the target room for scenes).
    pub source_room: String,
    /// High-level action phrase (may be empty for scenes).
    pub action: String,
    /// Target room.
    pub target_room: String,
    /// Description text.
    pub description: String,
    /// Clip start/end in seconds, if known.
    pub clip_s: Option<(f32, f32)>,
}

/// An owned KG ready to be written: nodes, row-major features and edges.
#[derive(Debug, Clone, Default)]
pub struct KgData {
    /// Nodes; the node id is the index.
    pub nodes: Vec<NodeRecord>,
    /// Text-embedding dimension.
    pub text_dim: usize,
    /// Video-feature dimension.
    pub video_dim: usize,
    /// `nodes.len() * text_dim` values, row-major.
    pub text: Vec<f32>,
    /// `nodes.len() * video_dim` values, row-major.
    pub video: Vec<f32>,
    /// Directed edges `(from, to)`.
    pub edges: Vec<(u32, u32)>,
    /// Extra metadata written into `__metadata__` (e.g. `synthetic`, `text_encoder`).
    pub meta: BTreeMap<String, String>,
}

/// Options of [`write_kg`].
#[derive(Debug, Clone)]
pub struct WriteOptions {
    /// Feature storage type.
    pub dtype: FeatureDtype,
    /// Number of IVF lists to build (None or 0 = no index; exact search only).
    pub ivf_lists: Option<usize>,
    /// Seed of the IVF k-means.
    pub ivf_seed: u64,
}

impl Default for WriteOptions {
    fn default() -> Self {
        WriteOptions {
            dtype: FeatureDtype::F16,
            ivf_lists: None,
            ivf_seed: 1,
        }
    }
}
