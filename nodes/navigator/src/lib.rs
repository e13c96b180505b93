//! ste-vln navigator: a language command in, YE-KG coarse-to-fine retrieval and the policy at
//! each step, goal poses and velocity intents out (DESIGN.md §2, paper Sec. IV).
//!
//! - [`core::Navigator`]: the clock-injected, I/O-free state machine
//!   (idle → retrieving → observing → deciding → moving → … → arrived / stopped / failed).
//! - [`components`]: the traits the core calls (retriever, view encoder, policy).
//! - [`knowledge::KgRetriever`]: retrieval on a YE-KG with MiniLM.
//! - [`baseline::KnowledgeGuidedBaseline`]: the policy used when no trained one is installed.
//! - [`params`]: the `navigator:` block of `params/leo.yaml`.
//! - [`instruction`]: stop words and odd instructions.
#![cfg_attr(not(test), deny(clippy::unwrap_used))]

pub mod action;
pub mod baseline;
pub mod components;
pub mod convert;
pub mod core;
pub mod instruction;
pub mod knowledge;
pub mod params;
pub mod replay;
pub mod setup;
