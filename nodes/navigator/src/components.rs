//! The parts the navigator core calls at each stage, behind traits so that the core stays
//! I/O-free and the same core runs live, in replay and in the simulator:
//!
//! | stage | trait | shipped implementation |
//! |---|---|---|
//! | retrieving (coarse) and deciding (fine, augmentation) | [`Retriever`] | [`crate::knowledge::KgRetriever`]: YE-KG + MiniLM |
//! | observing (one feature per view) | [`ViewEncoder`] | [`crate::view::InferViewEncoder`]: ste-infer's EfficientNet-Lite0 / DINOv2-small (`view_encoder`); without one, fine retrieval is skipped and said so |
//! | deciding (scores per candidate + STOP) | [`Policy`] | [`crate::policy::PolicyAdapter`]: ste-policy's exported policy (`policy_dir`), else its knowledge-guided baseline |
//!
//! Errors are plain strings: the core puts them into the status `message` and the diagnostics.

use ste_msgs::ste_vln_msgs::KnowledgeEvent;

/// A colour image as the view encoder takes it: 8-bit RGB, row-major, no padding.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RgbImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height * 3` bytes.
    pub data: Vec<u8>,
}

/// What the coarse stage produced for one instruction (paper Sec. IV-A, stage 1).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CoarseOut {
    /// Top-K seeds by text similarity, best first.
    pub seeds: Vec<KnowledgeEvent>,
    /// Node ids of the expanded subgraph, ascending.
    pub subgraph: Vec<u32>,
    /// The instruction augmented from the instruction-ranked subgraph (before any view).
    pub augmented: String,
    /// Rooms the seeds lead to (Event target rooms, Scene rooms), most frequent first: where
    /// the knowledge says the goal is.
    pub goal_rooms: Vec<String>,
}

/// What the fine stage produced for one panorama (paper Sec. IV-A, stage 2, and IV-B).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FineOut {
    /// Top-n subgraph events by visual similarity to the view, best first.
    pub hits: Vec<KnowledgeEvent>,
    /// Their successors along the causal edges: what typically comes next.
    pub next: Vec<KnowledgeEvent>,
    /// The tail event along the causal links of the retrieved events.
    pub tail: Option<KnowledgeEvent>,
    /// `[I; <EVENT>; T1..; <SCENE>; Tk]` from the retrieved events.
    pub augmented: String,
    /// Video features of `hits` (the ASTFF keys and values F̂ₙ), same order.
    pub hit_features: Vec<Vec<f32>>,
    /// Video features of `next`, same order.
    pub next_features: Vec<Vec<f32>>,
    /// What the goal looks like (the baseline's STOP): video features of the coarse seeds that
    /// lie in the goal room (the target room of the best seed), else of every goal-room event
    /// of the subgraph.
    pub goal_features: Vec<Vec<f32>>,
}

/// Coarse-to-fine retrieval over a knowledge graph.
pub trait Retriever {
    /// Stage 1 for a new instruction (replaces any previous subgraph).
    fn coarse(&mut self, instruction: &str) -> Result<CoarseOut, String>;
    /// Stage 2 on the current subgraph with the panorama's feature (`view.len()` must be
    /// [`Retriever::video_dim`]).
    fn fine(&mut self, view: &[f32]) -> Result<FineOut, String>;
    /// Dimension of the graph's video features.
    fn video_dim(&self) -> usize;
    /// The graph's `video_encoder` metadata (empty when unknown).
    fn video_encoder(&self) -> String;
}

/// A view encoder: one feature per colour image.
pub trait ViewEncoder {
    /// Encoder name (compared with the graph's `video_encoder`).
    fn name(&self) -> String;
    /// Feature dimension.
    fn dim(&self) -> usize;
    /// One unit-norm feature.
    fn encode(&mut self, image: &RgbImage) -> Result<Vec<f32>, String>;
}

/// One captured view of the panorama.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct View {
    /// Heading of the camera in the odom frame at capture [rad].
    pub heading: f64,
    /// The view encoder's feature (None without an encoder or a colour image).
    pub feature: Option<Vec<f32>>,
    /// Free distance straight ahead at capture, from the scan [m].
    pub free_m: f64,
}

/// A waypoint candidate: where the robot can go next.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Candidate {
    /// Heading in the odom frame [rad].
    pub heading: f64,
    /// Distance from the robot [m].
    pub distance: f64,
    /// Waypoint x in the odom frame [m].
    pub x: f64,
    /// Waypoint y in the odom frame [m].
    pub y: f64,
    /// Index of the view that saw it, when one did.
    pub view: Option<usize>,
}

/// Everything a policy sees at one decision step.
#[derive(Debug, Clone, Copy)]
pub struct PolicyInput<'a> {
    /// The original instruction I.
    pub instruction: &'a str,
    /// The augmented instruction I′ₜ.
    pub augmented: &'a str,
    /// The panorama.
    pub views: &'a [View],
    /// The robot's heading in the odom frame [rad].
    pub heading: f64,
    /// Waypoint candidates.
    pub candidates: &'a [Candidate],
    /// Fine retrieval of this step (None when it did not run).
    pub fine: Option<&'a FineOut>,
    /// Decision step, 0-based.
    pub step: u32,
}

/// A navigation policy: scores per candidate, then STOP.
pub trait Policy {
    /// Name for status and logs.
    fn name(&self) -> String;
    /// True for the knowledge-guided baseline (no trained policy installed).
    fn is_baseline(&self) -> bool;
    /// `candidates.len() + 1` finite scores; the last is STOP. The highest wins.
    fn decide(&mut self, input: &PolicyInput<'_>) -> Result<Vec<f32>, String>;
}
