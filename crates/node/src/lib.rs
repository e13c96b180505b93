//! ste-node: the runtime every ste-vln executable uses to join a ROS 2 graph.
//!
//! Main parts:
//! - [`args::RosArgs`]: the ROS 2 command line (`--ros-args -r -p --params-file --log-level`).
//! - [`params`]: typed declarations ([`params::ParamDecl`]) and the ROS 2 parameter-file loader
//!   whose errors name file, line and key.
//! - [`qos`]: REP-2003 presets (sensor data, commands, latched) with per-topic `qos_overrides`.
//! - [`domain_id_from_env`]: `ROS_DOMAIN_ID`, validated.
//! - [`shm`]: iceoryx2 channel with sender liveness (dead / silent / gone).
//! - [`intent`]: the navigator's velocity intent ([`intent::NavigatorIntent`], iceoryx2) and its
//!   sender ([`intent::IntentSender`]), shared by the navigator and the collision gate.
//! - [`dds::RosNode`]: the ROS 2 node on ros2-client/RustDDS: typed [`Publisher`] and
//!   [`Subscription`] (malformed samples dropped and counted), parameter services with
//!   descriptions and ranges, `use_sim_time` + `/clock`, `/rosout` via [`init_tracing`],
//!   [`Diagnostics`].
//! - [`Core`] (`handle(now: Time, input) -> output`) and [`NodeCodec`] (a node's parameters,
//!   topics, message ↔ input/output mapping), run by the transports [`live::run`] (DDS,
//!   timers, iceoryx2 sources, `/clock`) and [`replay::replay`] (in-process over a bag);
//!   [`Driver`]: the live event loop;
//!   [`Shutdown`]: SIGINT/SIGTERM with a last-output hook.
//!
//! # ROS distributions
//! ros2-client's distribution is a cargo feature, forwarded by this crate: `jazzy` (default, the
//! PyPI rclpy/Fast DDS peers the tests run against) or `humble` (the Leo's Humble graph; build
//! with `cargo build -p collision_gate --no-default-features --features humble`). Features are
//! additive and `jazzy` implies `humble`, so a Humble build must turn default features off.
//! Only the GID format of the graph info (24 bytes before Iron, 16 after) differs; topics,
//! types, QoS and CDR are identical, so the interop tests run with `jazzy`, and
//! `cargo check -p ste-node --no-default-features --features humble` keeps the Humble build
//! compiling in CI.
//!
//! # Known quirks
//! - ros2-client's spinner subscribes `/clock` as `builtin_interfaces/Time` (CDR-identical to
//!   `rosgraph_msgs/Clock`); RustDDS then logs one "Inconsistent topic update" error. Our own
//!   `/clock` reader uses the right type.
//! - A Python peer must call `rclpy.init(args=[...])`, not the default `sys.argv`, when our
//!   `--ros-args` are on its command line, or rclpy renames itself after them.
//!
//! # Does not
//! - install a tracing subscriber on its own (binaries call [`init_tracing`]);
//! - define message types (that is `ste-msgs`);
//! - contain node logic (cores are I/O-free structs implementing [`Core`]);
//! - offer DDS security or actions (managed nodes: [`lifecycle`]).
#![deny(missing_docs)]
#![cfg_attr(not(test), deny(clippy::unwrap_used))]

pub mod args;
pub mod dds;
pub mod driver;
pub mod intent;
pub mod lifecycle;
pub mod live;
pub mod logging;
pub mod params;
pub mod qos;
pub mod replay;
pub mod runtime;
pub mod shm;
pub mod shutdown;
pub mod time;

pub use args::RosArgs;
pub use dds::{Diagnostics, NodeError, Publisher, RosNode, Subscription};
pub use driver::{Core, Driver};
pub use logging::init_tracing;
pub use params::{ParamDecl, ParamStore, ParamValue, Range};
pub use qos::QosPreset;
pub use runtime::{NodeCodec, Output, Sink, Source, Wiring};
pub use shutdown::Shutdown;
pub use time::Time;

/// Errors reading the environment.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum EnvError {
    /// `ROS_DOMAIN_ID` is not an integer in 0..=232.
    #[error("ROS_DOMAIN_ID=`{0}`: expected an integer in 0..=232")]
    DomainId(String),
}

/// Parse a `ROS_DOMAIN_ID` value (`None`/empty: domain 0). Valid: 0..=232 (RTPS port
/// arithmetic limit on Linux).
pub fn parse_domain_id(v: Option<&str>) -> Result<u16, EnvError> {
    match v.map(str::trim) {
        None | Some("") => Ok(0),
        Some(s) => s
            .parse::<u16>()
            .ok()
            .filter(|d| *d <= 232)
            .ok_or_else(|| EnvError::DomainId(s.to_string())),
    }
}

/// `ROS_DOMAIN_ID` from the environment, validated.
pub fn domain_id_from_env() -> Result<u16, EnvError> {
    parse_domain_id(std::env::var("ROS_DOMAIN_ID").ok().as_deref())
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn domain_ids() {
        assert_eq!(parse_domain_id(None), Ok(0));
        assert_eq!(parse_domain_id(Some("42")), Ok(42));
        assert_eq!(parse_domain_id(Some("232")), Ok(232));
        assert!(parse_domain_id(Some("233")).is_err());
        assert!(parse_domain_id(Some("-1")).is_err());
        assert!(parse_domain_id(Some("x")).is_err());
    }
}
