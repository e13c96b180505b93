//! The `collision_gate` node: glue between the [`ste_gate`] core and its transports.
//!
//! Main parts: [`convert`] (ROS messages ↔ the core's plain types, at the edge), [`params_file`]
//! (the `collision_gate: ros__parameters:` YAML into [`ste_gate::GateParams`]), and [`replay`] (the
//! core over a bag in bag time, writing the gated `/cmd_vel` and `/collision_gate/state`),
//! [`live`] (the core live on DDS via `ste-node`, plus the navigator's iceoryx2 intent) and
//! [`intent`] (the navigator's iceoryx2 payload [`intent::NavigatorIntent`], type name
//! `ste_vln::NavigatorIntent`, and how its samples and liveness become gate inputs).
//!
//! Binaries: `collision_gate` (the node) and `collision_gate_peer` (test and benchmark peer: an
//! intent sender, and the DDS latency benchmark `collision_gate_peer bench`).
//!
//! # Does not
//! - decide anything itself: every decision is `CollisionGate::handle`;
//! - read clocks: replay time is the bag's log time, ticks are synthesised at `control_period`.
#![deny(missing_docs)]
#![cfg_attr(not(test), deny(clippy::unwrap_used))]

pub mod convert;
pub mod intent;
pub mod live;
pub mod params_file;
pub mod replay;
