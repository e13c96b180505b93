//! sim: a closed-loop office simulator that speaks the NXROBO Leo's topics, with VLN episodes and
//! metrics (issue 12). See `nodes/sim/README.md`.
//!
//! Main parts:
//! - [`world`]: YAML worlds (rooms, walls with doors, furniture, objects), validated with line
//!   numbers; seeded variants.
//! - [`grid`]: free space for the footprint, geodesic distances.
//! - [`robot`]: differential-drive base with the Leo's limits; parry3d contact checks.
//! - [`metrics`], [`episode`]: goals, SR / OSR / SPL / NE / TL, episode files and generator.
//! - [`live`]: `sim run`, the simulator live over DDS (ste-node) with `/clock`.
#![deny(missing_docs)]
#![cfg_attr(not(test), deny(clippy::unwrap_used))]

pub mod agent;
pub mod episode;
pub mod grid;
pub mod live;
pub mod metrics;
#[cfg(feature = "navigator")]
pub mod navigator_agent;
pub mod png;
pub mod record;
pub mod rng;
pub mod robot;
pub mod sensors;
pub mod sim;
pub mod texture;
pub mod tour;
pub mod world;
