//! The `collision_gate` node: the [`ste_gate`] core on the shared node runtime (`ste_node`).
//!
//! Main parts: [`node`] (the codec: parameters, topics, ROS messages ↔ gate inputs and outputs,
//! `/diagnostics`; run live by `ste_node::live::run` and in replay by `ste_node::replay`),
//! [`replay`] (`collision_gate replay` and its summary), [`convert`] (ROS messages ↔ the core's
//! plain types) and [`intent`] (how the navigator's iceoryx2 samples, `ste_node::intent`,
//! become gate inputs).
//!
//! Binary: `collision_gate` (the node; `collision_gate replay ...` over a bag).
//!
//! # Does not
//! - decide anything itself: every decision is `CollisionGate::handle`;
//! - read clocks: time comes from the runtime (node clock live, log time in replay).
#![deny(missing_docs)]
#![cfg_attr(not(test), deny(clippy::unwrap_used))]

pub mod convert;
pub mod intent;
pub mod node;
pub mod replay;
