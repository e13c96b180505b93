//! `diagnostic_msgs`: [`DiagnosticArray`], [`DiagnosticStatus`], [`KeyValue`].

use serde::{Deserialize, Serialize};

use crate::std_msgs::Header;

/// `diagnostic_msgs/msg/KeyValue`.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct KeyValue {
    /// Key.
    pub key: String,
    /// Value.
    pub value: String,
}

/// `diagnostic_msgs/msg/DiagnosticStatus`: the state of one component.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    /// One of [`DiagnosticStatus::OK`] .. [`DiagnosticStatus::STALE`] (ROS `byte`).
    pub level: u8,
    /// Component name.
    pub name: String,
    /// Description of the status.
    pub message: String,
    /// Hardware id.
    pub hardware_id: String,
    /// Key/value details.
    pub values: Vec<KeyValue>,
}

impl DiagnosticStatus {
    /// Level: fine.
    pub const OK: u8 = 0;
    /// Level: degraded.
    pub const WARN: u8 = 1;
    /// Level: failing.
    pub const ERROR: u8 = 2;
    /// Level: no recent data.
    pub const STALE: u8 = 3;
}

/// `diagnostic_msgs/msg/DiagnosticArray`: what `/diagnostics` carries.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct DiagnosticArray {
    /// Stamp.
    pub header: Header,
    /// One status per component.
    pub status: Vec<DiagnosticStatus>,
}

crate::ros_message!(KeyValue, "diagnostic_msgs");
crate::ros_message!(DiagnosticStatus, "diagnostic_msgs");
crate::ros_message!(DiagnosticArray, "diagnostic_msgs");
