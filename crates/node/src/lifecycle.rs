//! Managed (lifecycle) nodes, as Nav2's are: the ROS 2 node state machine (unconfigured →
//! inactive → active → finalized) with the `lifecycle_msgs` services (`~/change_state`,
//! `~/get_state`, `~/get_available_states`, `~/get_available_transitions`,
//! `~/get_transition_graph`) and `~/transition_event`, so that Nav2's lifecycle manager or
//! `ros2 lifecycle set` can configure, activate, deactivate and shut a node down.
//!
//! [`Machine`] is the state machine alone (no I/O); [`serve`] puts it on a node. Each state
//! change reaches the core as an input ([`crate::runtime::NodeCodec::lifecycle_input`]), so
//! what a node does when it is not active (the gate: command zero) is the core's, and replay
//! (always active) is unchanged. The nodes' transitions cannot fail: parameters are loaded and
//! validated at start (a node with bad ones refuses to start), so `configure` only moves the
//! state; the transition graph has no failure or error edges.

use std::sync::{Arc, Mutex};

use futures::StreamExt;
use serde::{Deserialize, Serialize};
use ste_msgs::lifecycle_msgs::{State, Transition, TransitionDescription, TransitionEvent};

use crate::dds::{NodeError, RosNode};
use crate::qos::QosPreset;

/// `lifecycle_msgs/srv/ChangeState` request.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ChangeStateRequest {
    /// The transition asked for (by id, or by label when the id is 0).
    pub transition: Transition,
}

/// `lifecycle_msgs/srv/ChangeState` response.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ChangeStateResponse {
    /// The transition was possible and done.
    pub success: bool,
}

/// `lifecycle_msgs/srv/GetState` request (empty: rosidl's dummy member on the wire).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct GetStateRequest {
    /// The member rosidl adds to an empty structure.
    pub structure_needs_at_least_one_member: u8,
}

/// `lifecycle_msgs/srv/GetState` response.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct GetStateResponse {
    /// The node's current state.
    pub current_state: State,
}

/// `lifecycle_msgs/srv/GetAvailableStates` request (empty).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct GetAvailableStatesRequest {
    /// The member rosidl adds to an empty structure.
    pub structure_needs_at_least_one_member: u8,
}

/// `lifecycle_msgs/srv/GetAvailableStates` response.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct GetAvailableStatesResponse {
    /// Every state of the machine.
    pub available_states: Vec<State>,
}

/// `lifecycle_msgs/srv/GetAvailableTransitions` request (empty); also `~/get_transition_graph`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct GetAvailableTransitionsRequest {
    /// The member rosidl adds to an empty structure.
    pub structure_needs_at_least_one_member: u8,
}

/// `lifecycle_msgs/srv/GetAvailableTransitions` response.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct GetAvailableTransitionsResponse {
    /// The transitions (from the current state, or all of them for the graph).
    pub available_transitions: Vec<TransitionDescription>,
}

impl ros2_client::Message for ChangeStateRequest {}
impl ros2_client::Message for ChangeStateResponse {}
impl ros2_client::Message for GetStateRequest {}
impl ros2_client::Message for GetStateResponse {}
impl ros2_client::Message for GetAvailableStatesRequest {}
impl ros2_client::Message for GetAvailableStatesResponse {}
impl ros2_client::Message for GetAvailableTransitionsRequest {}
impl ros2_client::Message for GetAvailableTransitionsResponse {}

/// A primary state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Primary {
    /// Created, not configured: outputs held (the gate commands zero).
    Unconfigured,
    /// Configured, not running: outputs held.
    Inactive,
    /// Running.
    Active,
    /// Shut down: outputs held until the process ends.
    Finalized,
}

impl Primary {
    /// `lifecycle_msgs/State` id.
    pub fn id(self) -> u8 {
        match self {
            Primary::Unconfigured => State::PRIMARY_STATE_UNCONFIGURED,
            Primary::Inactive => State::PRIMARY_STATE_INACTIVE,
            Primary::Active => State::PRIMARY_STATE_ACTIVE,
            Primary::Finalized => State::PRIMARY_STATE_FINALIZED,
        }
    }
    /// Label, as rcl_lifecycle names it.
    pub fn label(self) -> &'static str {
        match self {
            Primary::Unconfigured => "unconfigured",
            Primary::Inactive => "inactive",
            Primary::Active => "active",
            Primary::Finalized => "finalized",
        }
    }
    fn msg(self) -> State {
        state(self.id(), self.label())
    }
}

fn state(id: u8, label: &str) -> State {
    State {
        id,
        label: label.into(),
    }
}

fn transition(id: u8, label: &str) -> Transition {
    Transition {
        id,
        label: label.into(),
    }
}

/// One edge of the default state machine: (id, label, from, transition state (id, label),
/// success id, to).
type Edge = (u8, &'static str, Primary, (u8, &'static str), u8, Primary);

const EDGES: [Edge; 7] = [
    (
        Transition::TRANSITION_CONFIGURE,
        "configure",
        Primary::Unconfigured,
        (State::TRANSITION_STATE_CONFIGURING, "configuring"),
        Transition::TRANSITION_ON_CONFIGURE_SUCCESS,
        Primary::Inactive,
    ),
    (
        Transition::TRANSITION_CLEANUP,
        "cleanup",
        Primary::Inactive,
        (State::TRANSITION_STATE_CLEANINGUP, "cleaningup"),
        Transition::TRANSITION_ON_CLEANUP_SUCCESS,
        Primary::Unconfigured,
    ),
    (
        Transition::TRANSITION_ACTIVATE,
        "activate",
        Primary::Inactive,
        (State::TRANSITION_STATE_ACTIVATING, "activating"),
        Transition::TRANSITION_ON_ACTIVATE_SUCCESS,
        Primary::Active,
    ),
    (
        Transition::TRANSITION_DEACTIVATE,
        "deactivate",
        Primary::Active,
        (State::TRANSITION_STATE_DEACTIVATING, "deactivating"),
        Transition::TRANSITION_ON_DEACTIVATE_SUCCESS,
        Primary::Inactive,
    ),
    (
        Transition::TRANSITION_UNCONFIGURED_SHUTDOWN,
        "shutdown",
        Primary::Unconfigured,
        (State::TRANSITION_STATE_SHUTTINGDOWN, "shuttingdown"),
        Transition::TRANSITION_ON_SHUTDOWN_SUCCESS,
        Primary::Finalized,
    ),
    (
        Transition::TRANSITION_INACTIVE_SHUTDOWN,
        "shutdown",
        Primary::Inactive,
        (State::TRANSITION_STATE_SHUTTINGDOWN, "shuttingdown"),
        Transition::TRANSITION_ON_SHUTDOWN_SUCCESS,
        Primary::Finalized,
    ),
    (
        Transition::TRANSITION_ACTIVE_SHUTDOWN,
        "shutdown",
        Primary::Active,
        (State::TRANSITION_STATE_SHUTTINGDOWN, "shuttingdown"),
        Transition::TRANSITION_ON_SHUTDOWN_SUCCESS,
        Primary::Finalized,
    ),
];

/// rcl_lifecycle's label of the success edge out of a transition state.
const SUCCESS_LABEL: &str = "transition_success";

/// The state machine of one node.
#[derive(Debug, Clone)]
pub struct Machine {
    state: Primary,
}

impl Machine {
    /// `autostart`: configured and activated at start (the node runs without a lifecycle
    /// manager, as before); else it waits unconfigured.
    pub fn new(autostart: bool) -> Self {
        Self {
            state: if autostart {
                Primary::Active
            } else {
                Primary::Unconfigured
            },
        }
    }

    /// The current primary state.
    pub fn state(&self) -> Primary {
        self.state
    }

    /// Apply a transition asked for by id (or, with id 0, by label, as `ros2 lifecycle set`
    /// names them). Returns the two steps as `~/transition_event` reports them (into the
    /// transition state, then out of it), or why it is not possible from the current state.
    pub fn change(&mut self, asked: &Transition) -> Result<[TransitionEvent; 2], String> {
        let by_label = asked.id == Transition::TRANSITION_CREATE && !asked.label.is_empty();
        let edge = EDGES
            .iter()
            .find(|e| {
                e.2 == self.state
                    && if by_label {
                        e.1 == asked.label
                    } else {
                        e.0 == asked.id
                    }
            })
            .ok_or_else(|| {
                let valid: Vec<String> = EDGES
                    .iter()
                    .filter(|e| e.2 == self.state)
                    .map(|e| format!("{} [{}]", e.1, e.0))
                    .collect();
                format!(
                    "transition {} `{}` is not possible from `{}`; possible: {}",
                    asked.id,
                    asked.label,
                    self.state.label(),
                    if valid.is_empty() {
                        "none".to_string()
                    } else {
                        valid.join(", ")
                    }
                )
            })?;
        let via = state(edge.3.0, edge.3.1);
        let steps = [
            TransitionEvent {
                timestamp: 0,
                transition: transition(edge.0, edge.1),
                start_state: self.state.msg(),
                goal_state: via.clone(),
            },
            TransitionEvent {
                timestamp: 0,
                transition: transition(edge.4, SUCCESS_LABEL),
                start_state: via,
                goal_state: edge.5.msg(),
            },
        ];
        self.state = edge.5;
        Ok(steps)
    }

    /// The transitions possible from the current state (start: this state, goal: the
    /// transition state it passes through), as `~/get_available_transitions` serves them.
    pub fn available(&self) -> Vec<TransitionDescription> {
        EDGES
            .iter()
            .filter(|e| e.2 == self.state)
            .map(|e| TransitionDescription {
                transition: transition(e.0, e.1),
                start_state: e.2.msg(),
                goal_state: state(e.3.0, e.3.1),
            })
            .collect()
    }

    /// Every edge of the machine (`~/get_transition_graph`): the requested transitions and
    /// the success edges out of each transition state.
    pub fn graph() -> Vec<TransitionDescription> {
        let mut out: Vec<TransitionDescription> = EDGES
            .iter()
            .map(|e| TransitionDescription {
                transition: transition(e.0, e.1),
                start_state: e.2.msg(),
                goal_state: state(e.3.0, e.3.1),
            })
            .collect();
        for e in &EDGES {
            let d = TransitionDescription {
                transition: transition(e.4, SUCCESS_LABEL),
                start_state: state(e.3.0, e.3.1),
                goal_state: e.5.msg(),
            };
            if !out.contains(&d) {
                out.push(d);
            }
        }
        out
    }

    /// Every state (`~/get_available_states`): the primary and the transition states.
    pub fn all_states() -> Vec<State> {
        let mut out = vec![state(State::PRIMARY_STATE_UNKNOWN, "unknown")];
        out.extend(
            [
                Primary::Unconfigured,
                Primary::Inactive,
                Primary::Active,
                Primary::Finalized,
            ]
            .map(Primary::msg),
        );
        for e in &EDGES {
            let s = state(e.3.0, e.3.1);
            if !out.contains(&s) {
                out.push(s);
            }
        }
        out.push(state(
            State::TRANSITION_STATE_ERRORPROCESSING,
            "errorprocessing",
        ));
        out
    }
}

/// The lifecycle services of a running node (their thread ends with the process).
pub struct LifecycleServer {
    machine: Arc<Mutex<Machine>>,
}

impl LifecycleServer {
    /// The current primary state.
    pub fn state(&self) -> Primary {
        self.machine
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .state()
    }
}

/// Offer the lifecycle services and `~/transition_event` on `node` (call before
/// [`RosNode::start`]). `on_change(state)` runs after each successful transition, before the
/// service answers, e.g. to hand the core its new state.
pub fn serve(
    node: &mut RosNode,
    autostart: bool,
    on_change: impl Fn(Primary) + Send + 'static,
) -> Result<LifecycleServer, NodeError> {
    let change = node.service_server::<ChangeStateRequest, ChangeStateResponse>(
        "change_state",
        "lifecycle_msgs",
        "ChangeState",
    )?;
    let get = node.service_server::<GetStateRequest, GetStateResponse>(
        "get_state",
        "lifecycle_msgs",
        "GetState",
    )?;
    let states = node.service_server::<GetAvailableStatesRequest, GetAvailableStatesResponse>(
        "get_available_states",
        "lifecycle_msgs",
        "GetAvailableStates",
    )?;
    let transitions = node
        .service_server::<GetAvailableTransitionsRequest, GetAvailableTransitionsResponse>(
            "get_available_transitions",
            "lifecycle_msgs",
            "GetAvailableTransitions",
        )?;
    let graph = node
        .service_server::<GetAvailableTransitionsRequest, GetAvailableTransitionsResponse>(
            "get_transition_graph",
            "lifecycle_msgs",
            "GetAvailableTransitions",
        )?;
    let events = node.publisher::<TransitionEvent>("~/transition_event", QosPreset::Commands)?;
    let clock = node.clock();
    let name = node.fully_qualified_name();
    let machine = Arc::new(Mutex::new(Machine::new(autostart)));
    let m = machine.clone();
    tracing::info!(node = %name, state = Machine::new(autostart).state().label(), "lifecycle");
    std::thread::Builder::new()
        .name("lifecycle".into())
        .spawn(move || {
            let lock = || m.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
            smol::block_on(async {
                let c = change.receive_request_stream();
                let g = get.receive_request_stream();
                let s = states.receive_request_stream();
                let t = transitions.receive_request_stream();
                let gr = graph.receive_request_stream();
                futures::pin_mut!(c, g, s, t, gr);
                loop {
                    futures::select! {
                        r = c.select_next_some() => if let Ok((id, req)) = r {
                            let result = lock().change(&req.transition);
                            let success = match result {
                                Ok(steps) => {
                                    let stamp = u64::try_from(clock()).unwrap_or(0);
                                    let to = lock().state();
                                    on_change(to);
                                    for mut e in steps {
                                        e.timestamp = stamp;
                                        if let Err(e) = events.publish(e) {
                                            tracing::warn!(error = %e, "cannot publish the transition event");
                                        }
                                    }
                                    tracing::info!(node = %name, state = to.label(), "lifecycle transition");
                                    true
                                }
                                Err(why) => {
                                    tracing::warn!(node = %name, "{why}");
                                    false
                                }
                            };
                            let _ = change.async_send_response(id, ChangeStateResponse { success }).await;
                        },
                        r = g.select_next_some() => if let Ok((id, _)) = r {
                            let current_state = lock().state().msg();
                            let _ = get.async_send_response(id, GetStateResponse { current_state }).await;
                        },
                        r = s.select_next_some() => if let Ok((id, _)) = r {
                            let available_states = Machine::all_states();
                            let _ = states.async_send_response(id, GetAvailableStatesResponse { available_states }).await;
                        },
                        r = t.select_next_some() => if let Ok((id, _)) = r {
                            let available_transitions = lock().available();
                            let _ = transitions.async_send_response(id, GetAvailableTransitionsResponse { available_transitions }).await;
                        },
                        r = gr.select_next_some() => if let Ok((id, _)) = r {
                            let available_transitions = Machine::graph();
                            let _ = graph.async_send_response(id, GetAvailableTransitionsResponse { available_transitions }).await;
                        },
                        complete => break,
                    }
                }
            });
        })
        .map_err(|e| NodeError::Create {
            what: "lifecycle thread".into(),
            cause: e.to_string(),
        })?;
    Ok(LifecycleServer { machine })
}

/// [`serve`] for a node driven by a [`crate::Driver`]: each state becomes the input
/// `to_input(state)` on `tx` (the driver's sender). With `autostart: false` the unconfigured
/// state is queued first, so the core never runs as active before a lifecycle manager says so.
pub fn serve_into<I: Send + 'static>(
    node: &mut RosNode,
    autostart: bool,
    tx: async_channel::Sender<I>,
    to_input: impl Fn(Primary) -> Option<I> + Send + 'static,
) -> Result<LifecycleServer, NodeError> {
    if !autostart && let Some(i) = to_input(Primary::Unconfigured) {
        tx.try_send(i).map_err(|e| NodeError::Create {
            what: "the initial lifecycle state".into(),
            cause: e.to_string(),
        })?;
    }
    serve(node, autostart, move |state| {
        if let Some(i) = to_input(state)
            && tx.send_blocking(i).is_err()
        {
            tracing::warn!("lifecycle change after the core stopped");
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn by_label(l: &str) -> Transition {
        transition(0, l)
    }

    #[test]
    fn the_default_machine_walks_configure_activate_deactivate_cleanup_shutdown() {
        let mut m = Machine::new(false);
        assert_eq!(m.state(), Primary::Unconfigured);
        let labels: Vec<String> = m
            .available()
            .into_iter()
            .map(|d| d.transition.label)
            .collect();
        assert_eq!(labels, ["configure", "shutdown"]);
        assert!(
            m.change(&transition(3, "")).is_err(),
            "activate from unconfigured"
        );
        let [a, b] = m.change(&transition(1, "")).expect("configure");
        assert_eq!((a.start_state.id, a.goal_state.id), (1, 10));
        assert_eq!(
            (b.transition.id, b.start_state.id, b.goal_state.id),
            (10, 10, 2)
        );
        assert_eq!(m.state(), Primary::Inactive);
        m.change(&by_label("activate")).expect("activate by label");
        assert_eq!(m.state(), Primary::Active);
        let err = m.change(&by_label("activate")).expect_err("again");
        assert!(
            err.contains("possible: deactivate [4], shutdown [7]"),
            "{err}"
        );
        m.change(&transition(4, "deactivate")).expect("deactivate");
        m.change(&transition(2, "cleanup")).expect("cleanup");
        assert_eq!(m.state(), Primary::Unconfigured);
        m.change(&by_label("shutdown")).expect("shutdown");
        assert_eq!(m.state(), Primary::Finalized);
        assert!(m.available().is_empty());
        assert!(m.change(&by_label("configure")).is_err());
    }

    #[test]
    fn autostart_is_active_and_the_graph_lists_every_edge_once() {
        assert_eq!(Machine::new(true).state(), Primary::Active);
        let g = Machine::graph();
        assert_eq!(g.len(), 7 + 5, "7 requested + 5 distinct success edges");
        let s = Machine::all_states();
        assert_eq!(s.len(), 11);
        assert!(s.iter().any(|s| s.id == 15 && s.label == "errorprocessing"));
    }
}
