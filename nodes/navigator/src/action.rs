//! The ROS 2 actions of the live node, on ros2-client directly (the node runtime offers no
//! actions): the `navigate_instruction` server (`ste_vln_msgs/action/NavigateInstruction`,
//! text in `msgs/action/ste_vln_msgs/`) and, with `goal_output: nav2`, a Nav2
//! `nav2_msgs/action/NavigateToPose` client (Jazzy layout, `msgs/action/nav2_msgs/`).
//!
//! They run on a thread of their own with their own DDS participant and a node named
//! `<navigator>_actions` in the navigator's namespace; goals, cancels and Nav2 results go to the
//! core's input queue, the core's [`ActionEvent`]s and [`Nav2Request`]s come back on a channel.

use std::collections::BTreeMap;
use std::pin::Pin;

use futures::stream::FuturesUnordered;
use futures::{FutureExt, StreamExt};
use ros2_client::action::{
    ActionClientQosPolicies, ActionServerQosPolicies, AsyncActionServer, ExecutingGoalHandle,
    GoalEndStatus, GoalId, GoalStatusEnum,
};
use ros2_client::{
    ActionTypeName, Context, ContextOptions, Name, NodeName, NodeOptions, QosProfile,
    ServiceMapping,
};
use serde::{Deserialize, Serialize};
use ste_msgs::builtin_interfaces::Duration as RosDuration;
use ste_msgs::geometry_msgs::PoseStamped;

use crate::core::{ActionEvent, Input, Nav2Request};

/// `NavigateInstruction` goal.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct NavigateInstructionGoal {
    /// The instruction.
    pub instruction: String,
}
/// `NavigateInstruction` result.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct NavigateInstructionResult {
    /// Arrived.
    pub success: bool,
    /// Why it ended.
    pub reason: String,
}
/// `NavigateInstruction` feedback.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct NavigateInstructionFeedback {
    /// NavigatorStatus state code.
    pub state: u8,
    /// Decision step.
    pub step: u32,
    /// Distance to the waypoint [m].
    pub distance_to_goal: f64,
    /// Top retrieved event.
    pub top_event: String,
}
/// Nav2 `NavigateToPose` goal.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct NavigateToPoseGoal {
    /// Target.
    pub pose: PoseStamped,
    /// Behaviour tree XML path (empty: Nav2's default).
    pub behavior_tree: String,
}
/// Nav2 `NavigateToPose` result: `error_code`, `error_msg` from Iron on; Humble's (the Leo's
/// distribution) is `std_msgs/Empty result`. Both decode: the outcome is the GetResult status,
/// the fields only add Nav2's error text, so a Humble result reads as code 0 and no text.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct NavigateToPoseResult {
    /// 0 = none.
    pub error_code: u16,
    /// Error text.
    pub error_msg: String,
}

impl<'de> Deserialize<'de> for NavigateToPoseResult {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Fields;
        impl<'de> serde::de::Visitor<'de> for Fields {
            type Value = NavigateToPoseResult;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a NavigateToPose result (Jazzy: error_code, error_msg; Humble: empty)")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<Self::Value, A::Error> {
                // Humble's empty result ends the message (its one byte, and padding at most):
                // the fields that are not there are left at their defaults
                let Ok(Some(error_code)) = seq.next_element::<u16>() else {
                    return Ok(NavigateToPoseResult::default());
                };
                let error_msg = seq
                    .next_element::<String>()
                    .ok()
                    .flatten()
                    .unwrap_or_default();
                Ok(NavigateToPoseResult {
                    error_code,
                    error_msg,
                })
            }
        }
        d.deserialize_struct("NavigateToPoseResult", &["error_code", "error_msg"], Fields)
    }
}
/// Nav2 `NavigateToPose` feedback.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct NavigateToPoseFeedback {
    /// Robot pose.
    pub current_pose: PoseStamped,
    /// Elapsed.
    pub navigation_time: RosDuration,
    /// ETA.
    pub estimated_time_remaining: RosDuration,
    /// Recoveries run.
    pub number_of_recoveries: i16,
    /// Distance left [m].
    pub distance_remaining: f32,
}
impl ros2_client::Message for NavigateInstructionGoal {}
impl ros2_client::Message for NavigateInstructionResult {}
impl ros2_client::Message for NavigateInstructionFeedback {}
impl ros2_client::Message for NavigateToPoseGoal {}
impl ros2_client::Message for NavigateToPoseResult {}
impl ros2_client::Message for NavigateToPoseFeedback {}

/// What the core sends to the action thread.
#[derive(Debug, Clone, PartialEq)]
pub enum ToActions {
    /// Feedback or a result of `navigate_instruction`.
    Event(ActionEvent),
    /// A Nav2 goal or cancel.
    Nav2(Nav2Request),
}

/// Names for the action thread.
#[derive(Debug, Clone)]
pub struct ActionConfig {
    /// Navigator node name (the action node is `<name>_actions`).
    pub node_name: String,
    /// Namespace.
    pub namespace: String,
    /// `navigate_instruction` server name.
    pub action_name: String,
    /// Nav2 action name, when `goal_output: nav2`.
    pub nav2_action_name: Option<String>,
}

fn reliable() -> QosProfile {
    use ros2_client::qos::{Durability, History, Reliability, WhenFull};
    QosProfile {
        reliability: Reliability::Reliable {
            when_full: WhenFull::DEFAULT,
        },
        durability: Durability::Volatile,
        history: History::KeepLast { depth: 10 },
        ..QosProfile::subscription_default()
    }
}

fn status_qos() -> QosProfile {
    use ros2_client::qos::Durability;
    QosProfile {
        durability: Durability::TransientLocal,
        ..reliable()
    }
}

fn name(n: &str) -> anyhow::Result<Name> {
    let n = if n.starts_with('/') {
        n.to_string()
    } else {
        format!("/{n}")
    };
    let (ns, base) = n.rsplit_once('/').unwrap_or(("", &n));
    let ns = if ns.is_empty() { "/" } else { ns };
    Name::new(ns, base).map_err(|e| anyhow::anyhow!("action name `{n}`: {e:?}"))
}

fn key(g: &GoalId) -> [u8; 16] {
    *g.uuid.as_bytes()
}

type Pending<'a> = Pin<Box<dyn std::future::Future<Output = Done> + 'a>>;

enum Done {
    ResultSent,
    /// The goal id when accepted, else why not; the generation.
    Nav2Accepted(Result<GoalId, String>, u64),
    Nav2Finished(bool, String, u64),
}

/// How long a `NavigateToPose` goal waits for the Nav2 server to be matched. A request written
/// before the DDS match is lost (the service writers are reliable but volatile), and its
/// response would never come: the goal waits for the match instead, and fails after this.
const NAV2_SERVER_WAIT: std::time::Duration = std::time::Duration::from_secs(10);
/// How long a matched Nav2 server may take to accept or reject a goal.
const NAV2_ANSWER_WAIT: std::time::Duration = std::time::Duration::from_secs(10);

/// `fut`, or `None` after `after`.
async fn within<T>(
    after: std::time::Duration,
    fut: impl std::future::Future<Output = T>,
) -> Option<T> {
    smol::future::or(async { Some(fut.await) }, async {
        smol::Timer::after(after).await;
        None
    })
    .await
}

type Nav2Client = ros2_client::action::ActionClient<
    NavigateToPoseGoal,
    NavigateToPoseResult,
    NavigateToPoseFeedback,
>;

/// Cancels a Nav2 goal; a server that does not answer within [`NAV2_ANSWER_WAIT`] does not
/// hold up the action thread.
async fn cancel_nav2(client: &Nav2Client, goal: GoalId) {
    let cancel = client.async_cancel_goal(goal, ros2_client::builtin_interfaces::Time::ZERO);
    if within(NAV2_ANSWER_WAIT, cancel).await.is_none() {
        tracing::warn!(
            "NavigateToPose cancel not answered within {} s",
            NAV2_ANSWER_WAIT.as_secs()
        );
    }
}

/// Starts the action thread. Returns when the server exists (or failed to start).
pub fn spawn(
    cfg: ActionConfig,
    to_core: async_channel::Sender<Input>,
    from_core: async_channel::Receiver<ToActions>,
) -> anyhow::Result<std::thread::JoinHandle<()>> {
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<(), String>>();
    let h = std::thread::Builder::new()
        .name("navigator-actions".into())
        .spawn(move || {
            if let Err(e) = run(cfg, to_core, from_core, &ready_tx) {
                let _ = ready_tx.send(Err(format!("{e:#}")));
            }
        })?;
    match ready_rx.recv() {
        Ok(Ok(())) => Ok(h),
        Ok(Err(e)) => Err(anyhow::anyhow!("action server: {e}")),
        Err(_) => Err(anyhow::anyhow!("action thread ended at start")),
    }
}

fn run(
    cfg: ActionConfig,
    to_core: async_channel::Sender<Input>,
    from_core: async_channel::Receiver<ToActions>,
    ready: &std::sync::mpsc::Sender<Result<(), String>>,
) -> anyhow::Result<()> {
    let domain = ste_node::domain_id_from_env()?;
    let ctx = Context::with_options(ContextOptions::new().domain_id(domain))
        .map_err(|e| anyhow::anyhow!("DDS participant: {e:?}"))?;
    let node_name = NodeName::new(&cfg.namespace, &format!("{}_actions", cfg.node_name))
        .map_err(|e| anyhow::anyhow!("node name: {e:?}"))?;
    let mut node = ctx
        .new_node(
            node_name,
            NodeOptions::new()
                .enable_rosout(false)
                .start_parameter_services(false),
        )
        .map_err(|e| anyhow::anyhow!("action node: {e:?}"))?;
    let sqos = ActionServerQosPolicies {
        goal_service: reliable(),
        result_service: reliable(),
        cancel_service: reliable(),
        feedback_publisher: reliable(),
        status_publisher: status_qos(),
    };
    let server = node
        .create_action_server::<NavigateInstructionGoal, NavigateInstructionResult, NavigateInstructionFeedback>(
            ServiceMapping::Enhanced,
            &name(&cfg.action_name)?,
            &ActionTypeName::new("ste_vln_msgs", "NavigateInstruction"),
            sqos,
        )
        .map_err(|e| anyhow::anyhow!("creating action server `{}`: {e:?}", cfg.action_name))?;
    let server = AsyncActionServer::new(server);
    let nav2 = match &cfg.nav2_action_name {
        Some(n) => Some(
            node.create_action_client::<NavigateToPoseGoal, NavigateToPoseResult, NavigateToPoseFeedback>(
                ServiceMapping::Enhanced,
                &name(n)?,
                &ActionTypeName::new("nav2_msgs", "NavigateToPose"),
                ActionClientQosPolicies {
                    goal_service: reliable(),
                    result_service: reliable(),
                    cancel_service: reliable(),
                    feedback_subscription: reliable(),
                    status_subscription: status_qos(),
                },
            )
            .map_err(|e| anyhow::anyhow!("creating Nav2 action client `{n}`: {e:?}"))?,
        ),
        None => None,
    };
    let spinner = node
        .spinner()
        .map_err(|e| anyhow::anyhow!("spinner: {e:?}"))?;
    let _ = ready.send(Ok(()));
    tracing::info!(action = %cfg.action_name, nav2 = ?cfg.nav2_action_name, "action server ready");

    smol::block_on(async {
        let spin = smol::spawn(spinner.spin());
        let mut goals: BTreeMap<[u8; 16], ExecutingGoalHandle<NavigateInstructionGoal>> =
            BTreeMap::new();
        // the Nav2 server's goal and result services have been matched once
        let nav2_matched = std::cell::Cell::new(false);
        let node = &node;
        let mut pending: FuturesUnordered<Pending<'_>> = FuturesUnordered::new();
        // the Nav2 goal of the current waypoint, and a generation counter so that a late
        // answer for a replaced goal is ignored
        let mut nav2_goal: Option<GoalId> = None;
        let mut nav2_gen = 0u64;
        loop {
            futures::select! {
                g = server.receive_new_goal().fuse() => {
                    let Ok(handle) = g else { continue };
                    let Some(goal) = server.get_new_goal(handle.clone()) else { continue };
                    let id = key(&handle.goal_id());
                    let accepted = match server.accept_goal(handle).await {
                        Ok(a) => a,
                        Err(e) => { tracing::warn!(?e, "cannot accept goal"); continue; }
                    };
                    match server.start_executing_goal(accepted).await {
                        Ok(exec) => {
                            goals.insert(id, exec);
                            if to_core.send(Input::Goal { id, instruction: goal.instruction }).await.is_err() {
                                break;
                            }
                        }
                        Err(e) => tracing::warn!(?e, "cannot execute goal"),
                    }
                }
                c = server.receive_cancel_request().fuse() => {
                    let Ok(ch) = c else { continue };
                    let ids: Vec<GoalId> = ch.goals().filter(|g| goals.contains_key(&key(g))).collect();
                    let _ = server.respond_to_cancel_requests(&ch, ids.iter().copied()).await;
                    for g in ids {
                        let _ = to_core.send(Input::CancelGoal(key(&g))).await;
                    }
                }
                m = from_core.recv().fuse() => {
                    let Ok(m) = m else { break };
                    match m {
                        ToActions::Event(ActionEvent::Feedback { id, state, step, distance_to_goal, top_event }) => {
                            if let Some(h) = goals.get(&id) {
                                let _ = server.publish_feedback(h.clone(), NavigateInstructionFeedback {
                                    state, step, distance_to_goal, top_event,
                                }).await;
                            }
                        }
                        ToActions::Event(ActionEvent::Result { id, success, reason }) => {
                            if let Some(h) = goals.remove(&id) {
                                let status = if success {
                                    GoalEndStatus::Succeeded
                                } else if reason.contains("cancelled") {
                                    GoalEndStatus::Canceled
                                } else {
                                    GoalEndStatus::Aborted
                                };
                                let srv = &server;
                                pending.push(Box::pin(async move {
                                    let _ = srv.send_result_response(h, status, NavigateInstructionResult { success, reason }).await;
                                    Done::ResultSent
                                }));
                            }
                        }
                        ToActions::Nav2(req) => {
                            let Some(client) = nav2.as_ref() else { continue };
                            if let Some(old) = nav2_goal.take() {
                                cancel_nav2(client, old).await;
                            }
                            nav2_gen += 1;
                            if let Nav2Request::Send(pose) = req {
                                let gen_ = nav2_gen;
                                let matched = &nav2_matched;
                                pending.push(Box::pin(async move {
                                    if !matched.get() {
                                        let found = within(NAV2_SERVER_WAIT, async {
                                            futures::join!(
                                                client.goal_client().wait_for_service(node),
                                                client.result_client().wait_for_service(node)
                                            );
                                        })
                                        .await;
                                        if found.is_none() {
                                            return Done::Nav2Accepted(Err(format!(
                                                "no NavigateToPose server matched within {} s",
                                                NAV2_SERVER_WAIT.as_secs()
                                            )), gen_);
                                        }
                                        matched.set(true);
                                    }
                                    let goal = NavigateToPoseGoal { pose, behavior_tree: String::new() };
                                    let r = match within(NAV2_ANSWER_WAIT, client.async_send_goal(goal)).await {
                                        Some(Ok((gid, r))) if r.accepted => Ok(gid),
                                        Some(Ok(_)) => Err("NavigateToPose goal rejected".to_string()),
                                        Some(Err(e)) => Err(format!("NavigateToPose goal not sent: {e:?}")),
                                        None => Err(format!(
                                            "NavigateToPose goal not answered within {} s",
                                            NAV2_ANSWER_WAIT.as_secs()
                                        )),
                                    };
                                    Done::Nav2Accepted(r, gen_)
                                }));
                            }
                        }
                    }
                }
                d = pending.select_next_some() => {
                    match d {
                        Done::ResultSent => {}
                        Done::Nav2Accepted(Err(why), g) if g == nav2_gen => {
                            tracing::warn!("{why}");
                            let _ = to_core.send(Input::Nav2Result { success: false, reason: why }).await;
                        }
                        Done::Nav2Accepted(Ok(gid), g) if g == nav2_gen => {
                            nav2_goal = Some(gid);
                            if let Some(client) = nav2.as_ref() {
                                let tx = to_core.clone();
                                pending.push(Box::pin(async move {
                                    // follow the feedback until the result arrives
                                    let mut fb = Box::pin(client.feedback_stream(gid).fuse());
                                    let mut res = Box::pin(client.async_request_result(gid).fuse());
                                    loop {
                                        futures::select! {
                                            f = fb.next() => {
                                                if let Some(Ok(f)) = f {
                                                    let _ = tx.send(Input::Nav2Feedback { distance_remaining: f64::from(f.distance_remaining) }).await;
                                                }
                                            }
                                            r = res => {
                                                return match r {
                                                    Ok((GoalStatusEnum::Succeeded, _)) => Done::Nav2Finished(true, String::new(), g),
                                                    Ok((s, r)) => Done::Nav2Finished(false, format!("{s:?}: {} {}", r.error_code, r.error_msg), g),
                                                    Err(e) => Done::Nav2Finished(false, format!("{e:?}"), g),
                                                };
                                            }
                                        }
                                    }
                                }));
                            }
                        }
                        Done::Nav2Finished(ok, why, g) if g == nav2_gen => {
                            nav2_goal = None;
                            let _ = to_core.send(Input::Nav2Result { success: ok, reason: why }).await;
                        }
                        Done::Nav2Accepted(Ok(gid), _) => {
                            // replaced (a new waypoint, a preemption, a stop) before Nav2
                            // accepted it: it is outstanding all the same
                            if let Some(client) = nav2.as_ref() {
                                cancel_nav2(client, gid).await;
                            }
                        }
                        _ => {}
                    }
                }
            }
        }
        drop(spin);
    });
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::NavigateToPoseResult;
    use byteorder::LittleEndian;

    /// Decoded as ros2-client decodes a GetResult response (cdr-encoding): `int8 status`, then
    /// the result.
    fn decode(bytes: &[u8]) -> (i8, NavigateToPoseResult) {
        cdr_encoding::from_bytes::<(i8, NavigateToPoseResult), LittleEndian>(bytes)
            .expect("decodes")
            .0
    }

    #[test]
    fn jazzy_and_humble_navigate_to_pose_results_both_decode() {
        let jazzy = (
            4i8,
            NavigateToPoseResult {
                error_code: 102,
                error_msg: "no valid path".into(),
            },
        );
        let bytes = cdr_encoding::to_vec::<_, LittleEndian>(&jazzy).expect("encodes");
        assert_eq!(decode(&bytes), jazzy);
        // Humble: status, then std_msgs/Empty's one byte; with and without padding to 4 bytes
        assert_eq!(decode(&[4, 0]), (4, NavigateToPoseResult::default()));
        assert_eq!(decode(&[6, 0, 0, 0]), (6, NavigateToPoseResult::default()));
    }
}
