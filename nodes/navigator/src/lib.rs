//! ste-vln navigator: a language command in, YE-KG coarse-to-fine retrieval and the policy at
//! each step, goal poses and velocity intents out (DESIGN.md §2, paper Sec. IV).
//!
//! - [`core::Navigator`]: the clock-injected, I/O-free state machine
//!   (idle → retrieving → observing → deciding → moving → … → arrived / stopped / failed).
//! - [`components`]: the traits the core calls (retriever, view encoder, policy).
//! - [`knowledge::KgRetriever`]: retrieval on a YE-KG with MiniLM.
//! - [`view::InferViewEncoder`]: the panorama's view features (ste-infer's EfficientNet-Lite0 or
//!   DINOv2-small); [`convert`] decodes camera frames with ste-vision.
//! - [`policy::PolicyAdapter`]: ste-policy's exported policy or knowledge-guided baseline behind
//!   the core's policy trait.
//! - [`setup::navigator`]: the core with the real components, from [`params::NavigatorParams`].
//! - [`params`]: the `navigator:` block of `params/leo.yaml`.
//! - [`instruction`]: stop words and odd instructions.
#![cfg_attr(not(test), deny(clippy::unwrap_used))]

pub mod action;
pub mod components;
pub mod convert;
pub mod core;
pub mod instruction;
pub mod knowledge;
pub mod params;
pub mod policy;
pub mod replay;
pub mod setup;
pub mod view;
