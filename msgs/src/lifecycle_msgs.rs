//! `lifecycle_msgs` (from ros2/rcl_interfaces): the managed-node state machine's [`State`],
//! [`Transition`], [`TransitionDescription`] and [`TransitionEvent`]. The service bodies (texts in
//! `srv/lifecycle_msgs/`) are in `ste_node::lifecycle`, beside the servers.

use serde::{Deserialize, Serialize};

/// `lifecycle_msgs/msg/State`: a primary or transition state.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct State {
    /// State id (the constants below).
    pub id: u8,
    /// Human-readable label, e.g. `active`.
    pub label: String,
}

impl State {
    /// Not set yet.
    pub const PRIMARY_STATE_UNKNOWN: u8 = 0;
    /// Created, not configured.
    pub const PRIMARY_STATE_UNCONFIGURED: u8 = 1;
    /// Configured, not running.
    pub const PRIMARY_STATE_INACTIVE: u8 = 2;
    /// Running.
    pub const PRIMARY_STATE_ACTIVE: u8 = 3;
    /// Shut down; only destruction follows.
    pub const PRIMARY_STATE_FINALIZED: u8 = 4;
    /// Transition state: configuring.
    pub const TRANSITION_STATE_CONFIGURING: u8 = 10;
    /// Transition state: cleaning up.
    pub const TRANSITION_STATE_CLEANINGUP: u8 = 11;
    /// Transition state: shutting down.
    pub const TRANSITION_STATE_SHUTTINGDOWN: u8 = 12;
    /// Transition state: activating.
    pub const TRANSITION_STATE_ACTIVATING: u8 = 13;
    /// Transition state: deactivating.
    pub const TRANSITION_STATE_DEACTIVATING: u8 = 14;
    /// Transition state: processing an error.
    pub const TRANSITION_STATE_ERRORPROCESSING: u8 = 15;
}

/// `lifecycle_msgs/msg/Transition`: a transition id and label.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct Transition {
    /// Transition id (the constants below).
    pub id: u8,
    /// Label, e.g. `activate`.
    pub label: String,
}

impl Transition {
    /// Create (internal).
    pub const TRANSITION_CREATE: u8 = 0;
    /// unconfigured → inactive.
    pub const TRANSITION_CONFIGURE: u8 = 1;
    /// inactive → unconfigured.
    pub const TRANSITION_CLEANUP: u8 = 2;
    /// inactive → active.
    pub const TRANSITION_ACTIVATE: u8 = 3;
    /// active → inactive.
    pub const TRANSITION_DEACTIVATE: u8 = 4;
    /// unconfigured → finalized.
    pub const TRANSITION_UNCONFIGURED_SHUTDOWN: u8 = 5;
    /// inactive → finalized.
    pub const TRANSITION_INACTIVE_SHUTDOWN: u8 = 6;
    /// active → finalized.
    pub const TRANSITION_ACTIVE_SHUTDOWN: u8 = 7;
    /// Destroy (internal).
    pub const TRANSITION_DESTROY: u8 = 8;
    /// configuring → inactive.
    pub const TRANSITION_ON_CONFIGURE_SUCCESS: u8 = 10;
    /// configuring → unconfigured.
    pub const TRANSITION_ON_CONFIGURE_FAILURE: u8 = 11;
    /// configuring → errorprocessing.
    pub const TRANSITION_ON_CONFIGURE_ERROR: u8 = 12;
    /// cleaningup → unconfigured.
    pub const TRANSITION_ON_CLEANUP_SUCCESS: u8 = 20;
    /// cleaningup → inactive.
    pub const TRANSITION_ON_CLEANUP_FAILURE: u8 = 21;
    /// cleaningup → errorprocessing.
    pub const TRANSITION_ON_CLEANUP_ERROR: u8 = 22;
    /// activating → active.
    pub const TRANSITION_ON_ACTIVATE_SUCCESS: u8 = 30;
    /// activating → inactive.
    pub const TRANSITION_ON_ACTIVATE_FAILURE: u8 = 31;
    /// activating → errorprocessing.
    pub const TRANSITION_ON_ACTIVATE_ERROR: u8 = 32;
    /// deactivating → inactive.
    pub const TRANSITION_ON_DEACTIVATE_SUCCESS: u8 = 40;
    /// deactivating → active.
    pub const TRANSITION_ON_DEACTIVATE_FAILURE: u8 = 41;
    /// deactivating → errorprocessing.
    pub const TRANSITION_ON_DEACTIVATE_ERROR: u8 = 42;
    /// shuttingdown → finalized.
    pub const TRANSITION_ON_SHUTDOWN_SUCCESS: u8 = 50;
    /// shuttingdown → finalized.
    pub const TRANSITION_ON_SHUTDOWN_FAILURE: u8 = 51;
    /// shuttingdown → errorprocessing.
    pub const TRANSITION_ON_SHUTDOWN_ERROR: u8 = 52;
    /// errorprocessing → unconfigured.
    pub const TRANSITION_ON_ERROR_SUCCESS: u8 = 60;
    /// errorprocessing → finalized.
    pub const TRANSITION_ON_ERROR_FAILURE: u8 = 61;
    /// errorprocessing → finalized.
    pub const TRANSITION_ON_ERROR_ERROR: u8 = 62;
    /// Callback result: success.
    pub const TRANSITION_CALLBACK_SUCCESS: u8 = 97;
    /// Callback result: failure.
    pub const TRANSITION_CALLBACK_FAILURE: u8 = 98;
    /// Callback result: error.
    pub const TRANSITION_CALLBACK_ERROR: u8 = 99;
}

/// `lifecycle_msgs/msg/TransitionDescription`: a transition from a state to a state.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct TransitionDescription {
    /// The transition.
    pub transition: Transition,
    /// Where it starts.
    pub start_state: State,
    /// Where it goes.
    pub goal_state: State,
}

/// `lifecycle_msgs/msg/TransitionEvent`: published on `~/transition_event` at each step.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct TransitionEvent {
    /// When it happened (ns on the node's clock).
    pub timestamp: u64,
    /// The transition.
    pub transition: Transition,
    /// The state it left.
    pub start_state: State,
    /// The state it reached.
    pub goal_state: State,
}

crate::ros_message!(State, "lifecycle_msgs");
crate::ros_message!(Transition, "lifecycle_msgs");
crate::ros_message!(TransitionDescription, "lifecycle_msgs");
crate::ros_message!(TransitionEvent, "lifecycle_msgs");
