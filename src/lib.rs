//! ste-vln: STE-VLN language-commanded navigation for ROS 2 on an NXROBO Leo.
//!
//! This crate is the facade a user adds to their `Cargo.toml` to use the stack as a library; each
//! part is its own crate, re-exported here under a short name. The executables (`navigator`,
//! `collision_gate`, `sim`, `bag`, `kg`) are thin programs over these libraries, and this
//! package's own binary (`cargo run --release`) is the closed-loop demo.
//!
//! # The paper's concepts and where they live
//!
//! | STE-VLN (paper) | module |
//! |---|---|
//! | YE-KG event knowledge graph: `Event` / `Scene` nodes, causal succession edges (Sec. III) | [`kg`] (file format, builder) |
//! | event segmentation and representative frames (Sec. III-B) | [`kg`]`::segment` |
//! | coarse retrieval: top-K text matches expanded along causal edges into a subgraph (Sec. IV-A) | [`kg`]`::retrieval` |
//! | fine retrieval: top-n visual matches of the current view and their successors (Sec. IV-A) | [`kg`]`::retrieval` |
//! | instruction augmentation `[I; <EVENT>; …; <SCENE>; …]` (Sec. IV-A) | [`kg`] (augment) |
//! | text encoder (all-MiniLM-L6-v2) and view encoder (EfficientNet-Lite0 / DINOv2-small) | [`infer`] |
//! | ASTFF and the exported policy; the knowledge-guided baseline (tail-node rule) (Sec. IV-B) | [`policy`] |
//! | panoramic observation, waypoint candidates, RGB-D decoding | [`vision`], [`tf`] |
//! | the navigator: instruction → retrieval → panorama → decision → waypoint → velocity | [`navigator`] |
//! | safety: the collision gate between every velocity command and `/cmd_vel` | [`gate`] |
//! | closed-loop evaluation: SR, OSR, SPL, NE, TL in a simulated office | [`sim`] |
//! | ROS 2 messages, bags (MCAP, sqlite3), the node runtime (live DDS and replay) | [`msgs`], [`rosbag`], [`node`] |
#![deny(missing_docs)]

pub use navigator;
pub use sim;
pub use ste_gate as gate;
pub use ste_infer as infer;
pub use ste_kg as kg;
pub use ste_msgs as msgs;
pub use ste_node as node;
pub use ste_policy as policy;
pub use ste_rosbag as rosbag;
pub use ste_tf as tf;
pub use ste_vision as vision;
