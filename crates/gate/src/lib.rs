//! Collision gate core: turns the latest LaserScan, odometry and the commanded velocity into a gated
//! velocity that the robot can always brake from before it touches anything the LiDAR has seen.
//!
//! Main types: [`CollisionGate`] (the core: `handle(now, input) -> outputs`), [`GateParams`]
//! (typed parameters, Nav2 names, `validate()`), [`GateInput`], [`GateOutputs`], [`GateState`]
//! ([`GateAction`] + [`GateReason`]), [`LocalGrid`] (rolling occupancy grid), [`Scan`], [`Velocity`],
//! and the geometry in [`geom`] (footprint polygon, exact arc time to collision).
//!
//! Design decision: time to collision is solved in closed form for a unicycle arc (the obstacle
//! point turns on a circle about the instantaneous centre of rotation in the robot frame; each
//! footprint edge is intersected with that circle), instead of Nav2's Euler simulation, which misses
//! contacts between steps. It is checked against 1 ms sampling with point-in-polygon in the tests.
//!
//! ```
//! use ste_gate::{CollisionGate, CommandSource, GateInput, GateParams, Scan, Time, Velocity};
//! let mut gate = CollisionGate::new(GateParams::default()).unwrap();
//! let n = 360;
//! let scan = Scan {
//!     frame_id: "laser_frame".into(),
//!     angle_min: -std::f32::consts::PI,
//!     angle_max: std::f32::consts::PI - std::f32::consts::TAU / n as f32,
//!     angle_increment: std::f32::consts::TAU / n as f32,
//!     range_min: 0.05,
//!     range_max: 12.0,
//!     ranges: vec![0.4; n], // a wall 0.4 m around the laser: too close to move forward
//!     ..Default::default()
//! };
//! gate.handle(Time::from_secs_f64(0.0), GateInput::Scan(scan));
//! let out = gate.handle(
//!     Time::from_secs_f64(0.05),
//!     GateInput::Command { source: CommandSource::CmdVelIn, velocity: Velocity::new(0.2, 0.0) },
//! );
//! assert_eq!(out.cmd_vel, Some(Velocity::ZERO));
//! ```
//!
//! # Does not
//! - read clocks, sockets, files or environment variables (time arrives as `now`, timers as `Tick`);
//! - depend on DDS, shared-memory or bag crates (transports convert messages at the edge);
//! - look up TF: the laser pose comes from parameters or a `LaserTransform` input, odometry as a pose;
//! - model holonomic motion: the lateral part of a Twist is dropped by the transport.
#![deny(missing_docs)]
#![cfg_attr(not(test), deny(clippy::unwrap_used))]

pub mod gate;
pub mod geom;
pub mod grid;
pub mod params;
pub mod scan;
pub mod time;

pub use gate::{
    BrakeDecision, BrakeModel, CollisionGate, CommandSource, FIXED_AT_START, GateAction, GateInput,
    GateOutputs, GateReason, GateState, Velocity, brake_decision, covers_bearing,
};
pub use geom::{Polygon, Pose2, Shape, Vec2};
pub use grid::{GridConfig, LocalGrid, ScanStats};
pub use params::{GateParams, ParamError, PointsParam, ZoneAction, ZoneParams, ZoneType};
pub use scan::{Scan, ScanError, ScanGeometry};
pub use time::Time;
