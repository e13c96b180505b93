//! `rosgraph_msgs`: [`Clock`] (from ros2/rcl_interfaces).

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;

/// `rosgraph_msgs/msg/Clock`: the simulated time on `/clock`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct Clock {
    /// The current time.
    pub clock: Time,
}

crate::ros_message!(Clock, "rosgraph_msgs");
