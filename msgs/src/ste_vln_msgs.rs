//! `ste_vln_msgs`: the project's own messages. Definitions in `msgs/msg/ste_vln_msgs/*.msg`.
//!
//! - [`NavigatorStatus`] on `/ste_vln/status`: the navigator's state machine.
//! - [`RetrievedKnowledge`] on `/ste_vln/knowledge`: what the KG retrieval produced, made of
//!   [`KnowledgeEvent`]s.
//! - [`GateState`] on `/collision_gate/state`: what the collision gate did and why.
//! - [`NavigatorIntent`] on `/collision_gate/navigator_intent`: the navigator's iceoryx2 intent as
//!   the gate received it, recorded for replay.

use serde::{Deserialize, Serialize};

use crate::geometry_msgs::{Point, PoseStamped, Twist};
use crate::std_msgs::Header;

/// `ste_vln_msgs/msg/NavigatorStatus`: the navigator's state, instruction and current goal.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct NavigatorStatus {
    /// stamp: when this status was produced.
    pub header: Header,
    /// One of [`NavigatorStatus::IDLE`] .. [`NavigatorStatus::MOVING`].
    pub state: u8,
    /// The instruction being executed (empty when idle).
    pub instruction: String,
    /// Policy decision step, 0-based, since the instruction was received.
    pub step: u32,
    /// Step budget; 0 means no limit.
    pub max_steps: u32,
    /// The waypoint being driven to (all zero with an empty frame when none).
    pub goal: PoseStamped,
    /// Straight-line distance to `goal` [m]; NaN when unknown.
    pub distance_to_goal: f64,
    /// Human-readable detail: why the state changed or failed.
    pub message: String,
}

impl NavigatorStatus {
    /// No instruction; waiting on `/instruction`.
    pub const IDLE: u8 = 0;
    /// Retrieving event knowledge for the instruction.
    pub const RETRIEVING: u8 = 1;
    /// Running the policy and driving toward `goal`.
    pub const NAVIGATING: u8 = 2;
    /// The policy chose STOP: the instruction is done.
    pub const ARRIVED: u8 = 3;
    /// Halted before arriving (cancelled, or blocked by the collision gate).
    pub const STOPPED: u8 = 4;
    /// Gave up; `message` says why.
    pub const FAILED: u8 = 5;
    /// Capturing the panorama (rotating in place, or one forward view).
    pub const OBSERVING: u8 = 6;
    /// Fine retrieval, instruction augmentation and the policy step.
    pub const DECIDING: u8 = 7;
    /// Driving to `goal`, the waypoint of the last decision.
    pub const MOVING: u8 = 8;
}

/// `ste_vln_msgs/msg/KnowledgeEvent`: one YE-KG node as retrieved.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct KnowledgeEvent {
    /// Node id in the KG.
    pub id: u32,
    /// [`KnowledgeEvent::EVENT`] or [`KnowledgeEvent::SCENE`].
    pub label: u8,
    /// Room the event starts in (empty for most scenes).
    pub source_room: String,
    /// Action taken (empty for scenes).
    pub action: String,
    /// Room the event ends in.
    pub target_room: String,
    /// Full description.
    pub text: String,
    /// Cosine similarity to the query in [-1, 1]; NaN when reached by expansion, not scored.
    pub score: f32,
}

impl KnowledgeEvent {
    /// Label: a room-to-room transition (paper: `Event-0`).
    pub const EVENT: u8 = 0;
    /// Label: a static scene description (paper: `Scene-1`).
    pub const SCENE: u8 = 1;
}

/// `ste_vln_msgs/msg/RetrievedKnowledge`: coarse and fine retrieval results for an instruction.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RetrievedKnowledge {
    /// stamp: when the retrieval was done.
    pub header: Header,
    /// The original instruction I.
    pub instruction: String,
    /// The augmented instruction `[I; <EVENT>; T1; ...; <SCENE>; Tk]`.
    pub augmented_instruction: String,
    /// Coarse stage: top-K nodes by cosine similarity to the instruction, best first.
    pub seeds: Vec<KnowledgeEvent>,
    /// Coarse stage: ids of the expanded subgraph, ascending.
    pub subgraph_node_ids: Vec<u32>,
    /// Fine stage: predicted next events, best first (empty before the first fine retrieval).
    pub predicted_events: Vec<KnowledgeEvent>,
    /// Whether `tail_event` holds a value.
    pub has_tail_event: bool,
    /// Fine stage: the tail event along the succession links of the retrieved events.
    pub tail_event: KnowledgeEvent,
}

/// `ste_vln_msgs/msg/GateState`: what the collision gate did with the last command and why.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct GateState {
    /// stamp: time of the gated command; frame_id: the base frame of zones, point and velocities.
    pub header: Header,
    /// One of [`GateState::NONE`] .. [`GateState::FAULT`].
    pub action: u8,
    /// Why (empty for NONE).
    pub reason: String,
    /// Predicted time to contact [s]; `f64::INFINITY` when none is predicted.
    pub time_to_collision: f64,
    /// Footprint-to-nearest-obstacle distance [m]; `f64::INFINITY` when no point is seen.
    pub nearest_obstacle_distance: f64,
    /// Nearest obstacle point in `header.frame_id` [m]; zero when none.
    pub nearest_obstacle: Point,
    /// The command received.
    pub cmd_vel_in: Twist,
    /// The command sent to `/cmd_vel`.
    pub cmd_vel_out: Twist,
    /// Name of the zone that decided `action` (empty for NONE).
    pub polygon: String,
    /// Input source names, parallel to `source_ages`.
    pub source_names: Vec<String>,
    /// Age of each source's newest data at `header.stamp` [s]; inf when never received.
    pub source_ages: Vec<f64>,
}

impl GateState {
    /// Command passed through unchanged.
    pub const NONE: u8 = 0;
    /// Zero velocity: obstacle in the stop zone or contact cannot be avoided.
    pub const STOP: u8 = 1;
    /// Command scaled down inside a slowdown zone.
    pub const SLOWDOWN: u8 = 2;
    /// Command clamped to a speed or acceleration limit.
    pub const LIMIT: u8 = 3;
    /// Command scaled to stop `time_before_collision` ahead of contact.
    pub const APPROACH: u8 = 4;
    /// Fail-safe zero: stale or missing input, invalid command, dead navigator.
    pub const FAULT: u8 = 5;
}

/// `ste_vln_msgs/msg/NavigatorIntent`: a navigator intent sample (or its sender's loss) as the
/// collision gate received it.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct NavigatorIntent {
    /// The sender's stamp.
    pub stamp: crate::builtin_interfaces::Time,
    /// [`NavigatorIntent::VELOCITY`], [`NavigatorIntent::HEARTBEAT`] or [`NavigatorIntent::LOST`].
    pub kind: u8,
    /// m/s.
    pub linear_x: f64,
    /// rad/s.
    pub angular_z: f64,
    /// The sender's sequence number.
    pub seq: u64,
}

impl NavigatorIntent {
    /// A wanted velocity.
    pub const VELOCITY: u8 = 0;
    /// Alive, no motion of its own.
    pub const HEARTBEAT: u8 = 1;
    /// The sender died or left.
    pub const LOST: u8 = 2;
}

crate::ros_message!(NavigatorStatus, "ste_vln_msgs");
crate::ros_message!(NavigatorIntent, "ste_vln_msgs");
crate::ros_message!(KnowledgeEvent, "ste_vln_msgs");
crate::ros_message!(RetrievedKnowledge, "ste_vln_msgs");
crate::ros_message!(GateState, "ste_vln_msgs");
