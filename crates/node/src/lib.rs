//! ste-node: the runtime every ste-vln executable uses to join a ROS 2 graph.
//!
//! Main parts:
//! - [`args::RosArgs`]: the ROS 2 command line (`--ros-args -r -p --params-file --log-level`).
//! - [`params`]: typed declarations ([`params::ParamDecl`]) and the ROS 2 parameter-file loader
//!   whose errors name file, line and key.
//! - [`qos`]: REP-2003 presets (sensor data, commands, latched) with per-topic `qos_overrides`.
//! - [`domain_id_from_env`]: `ROS_DOMAIN_ID`, validated.
//! - [`shm`]: iceoryx2 channel with sender liveness (dead / silent / gone).
//! - [`dds::RosNode`]: the ROS 2 node on ros2-client/RustDDS: typed [`Publisher`] and
//!   [`Subscription`] (malformed samples dropped and counted), parameter services with
//!   descriptions and ranges, `use_sim_time` + `/clock`, `/rosout` via [`init_tracing`],
//!   [`Diagnostics`].
//! - [`Core`] and [`Driver`]: a clock-injected core fed by subscriptions and timers;
//!   [`Shutdown`]: SIGINT/SIGTERM with a last-output hook.
//!
//! ROS distribution: cargo feature `jazzy` (default; PyPI rclpy peers) or `humble`
//! (`--no-default-features --features humble`, the Leo); only the GID format differs.
//!
//! Does not: install a tracing subscriber (binaries call [`init_tracing`]), define message
//! types (that is `ste-msgs`), or contain node logic (cores are I/O-free structs).
#![deny(missing_docs)]
#![cfg_attr(not(test), deny(clippy::unwrap_used))]

pub mod args;
pub mod dds;
pub mod driver;
pub mod logging;
pub mod params;
pub mod qos;
pub mod shm;
pub mod shutdown;

pub use args::RosArgs;
pub use dds::{Diagnostics, NodeError, Publisher, RosNode, Subscription};
pub use driver::{Core, Driver};
pub use logging::init_tracing;
pub use params::{ParamDecl, ParamStore, ParamValue, Range};
pub use qos::QosPreset;
pub use shutdown::Shutdown;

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
