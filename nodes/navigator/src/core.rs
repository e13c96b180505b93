//! The navigator core: a clock-injected, I/O-free state machine (DESIGN.md §2).
//!
//! ```text
//! idle ─instruction─▶ retrieving ─coarse─▶ observing ─panorama─▶ deciding ─waypoint─▶ moving
//!                                             ▲                     │ STOP               │ reached / timeout
//!                                             └─────────────────────┼────────────────────┘
//!                                                                    ▼
//!                                            arrived · stopped · failed (each with its reason)
//! ```
//!
//! - `retrieving`: coarse retrieval (top-K seeds, the causal subgraph) for the instruction.
//! - `observing`: panorama capture: rotate in place through `panorama_views` views
//!   `panorama_view_spacing` apart (`panorama_mode: rotate`), or one forward view (`forward`);
//!   each view keeps its heading, the view encoder's feature and the free distance ahead.
//! - `deciding`: fine retrieval with the panorama's mean feature, instruction augmentation,
//!   waypoint candidates (free corridor per view heading), the policy (scores + STOP).
//! - `moving`: the local controller drives to the waypoint within the Leo's limits (speed and
//!   acceleration), or in `goal_output: nav2` mode Nav2 does (a `NavigateToPose` goal).
//!
//! A new instruction preempts the current one; "stop", "cancel", "halt" (any case, any
//! punctuation) and an empty string stop at once. Step and time budgets end a task as failed.
//! Stale camera, odometry or TF (only a dynamic `map → odom` is watched) pauses with zero
//! velocity and names the input; the task resumes when it returns. Every `Tick`
//! (`control_period`, ≥ 10 Hz) yields one [`Intent`] for the collision gate.

use std::f64::consts::PI;

use ste_msgs::builtin_interfaces::Time as RosTime;
use ste_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use ste_msgs::geometry_msgs::{Point, Pose, PoseStamped, Quaternion, Vector3};
use ste_msgs::std_msgs::{ColorRGBA, Header};
use ste_msgs::ste_vln_msgs::{NavigatorStatus, RetrievedKnowledge};
use ste_msgs::visualization_msgs::{Marker, MarkerArray};

use crate::components::{
    Candidate, CoarseOut, FineOut, Policy, PolicyInput, Retriever, RgbImage, View, ViewEncoder,
};
use crate::instruction::{self, Command};
use crate::params::{GoalOutput, NavigatorParams, PanoramaMode};

/// A 2-D pose in a plane frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose2 {
    /// x [m].
    pub x: f64,
    /// y [m].
    pub y: f64,
    /// yaw [rad].
    pub yaw: f64,
}

impl Pose2 {
    /// `self ∘ p`: `p` (in the frame `self` describes) expressed in `self`'s parent frame.
    pub fn compose(&self, p: &Pose2) -> Pose2 {
        let (s, c) = self.yaw.sin_cos();
        Pose2 {
            x: self.x + c * p.x - s * p.y,
            y: self.y + s * p.x + c * p.y,
            yaw: wrap(self.yaw + p.yaw),
        }
    }
    fn finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.yaw.is_finite()
    }
}

/// Angle wrapped into (-π, π].
pub fn wrap(a: f64) -> f64 {
    let mut r = a.rem_euclid(2.0 * PI);
    if r > PI {
        r -= 2.0 * PI;
    }
    r
}

/// A goal of the `navigate_instruction` action (UUID).
pub type GoalId = [u8; 16];

/// One odometry sample (odom → base).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Odom {
    /// Pose in the odom frame.
    pub pose: Pose2,
    /// Forward speed [m/s].
    pub v: f64,
    /// Yaw rate [rad/s].
    pub w: f64,
}

/// One laser scan in the scan frame (angles from its +x axis).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ScanData {
    /// Angle of the first beam [rad].
    pub angle_min: f64,
    /// Angle step [rad].
    pub angle_increment: f64,
    /// Shortest valid range [m].
    pub range_min: f64,
    /// Longest valid range [m].
    pub range_max: f64,
    /// Ranges [m] (NaN/inf/out-of-range beams are no return).
    pub ranges: Vec<f32>,
}

/// A camera frame as the core needs it: the colour image when decoded (for the view encoder).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CameraFrame {
    /// Decoded colour image (None: a frame arrived but is not decoded here, e.g. compressed).
    pub colour: Option<RgbImage>,
}

/// Which input a stale or rejected message belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputKind {
    /// The colour/depth camera.
    Camera,
    /// Odometry.
    Odometry,
    /// `/tf` (`map → odom`).
    Tf,
    /// The laser scan.
    Scan,
    /// An instruction.
    Instruction,
}

impl InputKind {
    /// Name in status and diagnostics.
    pub fn name(self) -> &'static str {
        match self {
            InputKind::Camera => "camera",
            InputKind::Odometry => "odometry",
            InputKind::Tf => "tf",
            InputKind::Scan => "scan",
            InputKind::Instruction => "instruction",
        }
    }
}

/// One event for the core.
#[derive(Debug, Clone, PartialEq)]
pub enum Input {
    /// A `std_msgs/String` on the instruction topic.
    Instruction(String),
    /// A new `navigate_instruction` goal (already accepted by the action server).
    Goal {
        /// Goal UUID.
        id: GoalId,
        /// The instruction.
        instruction: String,
    },
    /// Cancel request for an action goal.
    CancelGoal(GoalId),
    /// Odometry.
    Odometry(Odom),
    /// A laser scan.
    Scan(ScanData),
    /// A camera frame.
    Camera(CameraFrame),
    /// `map → odom` from `/tf` (`is_static`: from `/tf_static`, never stale).
    MapToOdom {
        /// The transform.
        pose: Pose2,
        /// Received on `/tf_static`.
        is_static: bool,
    },
    /// A message that could not be used: counted, reported, the input treated as missing.
    BadInput {
        /// Which input.
        kind: InputKind,
        /// Why (names the field).
        reason: String,
    },
    /// Nav2's `NavigateToPose` accepted, rejected or finished the current waypoint.
    Nav2Result {
        /// Reached.
        success: bool,
        /// Why not.
        reason: String,
    },
    /// Nav2's feedback for the current waypoint.
    Nav2Feedback {
        /// `distance_remaining` [m].
        distance_remaining: f64,
    },
    /// Periodic tick (`control_period`).
    Tick,
    /// The node's lifecycle state (managed node): not active stops the task and refuses
    /// instructions.
    Lifecycle {
        /// The state is `active`.
        active: bool,
        /// Its label (`unconfigured`, `inactive`, `active`, `finalized`).
        label: &'static str,
    },
}

/// What the navigator sends the collision gate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Intent {
    /// Drive at `(linear, angular)` (zero = hold still).
    Velocity {
        /// m/s.
        linear: f64,
        /// rad/s.
        angular: f64,
    },
    /// Alive, no motion of its own (idle, or Nav2 drives in `goal_output: nav2`).
    Heartbeat,
}

/// Action server traffic for one goal.
#[derive(Debug, Clone, PartialEq)]
pub enum ActionEvent {
    /// `navigate_instruction` feedback.
    Feedback {
        /// Goal.
        id: GoalId,
        /// [`NavigatorStatus`] state code.
        state: u8,
        /// Decision step.
        step: u32,
        /// Distance to the current waypoint [m] (NaN when none).
        distance_to_goal: f64,
        /// The top retrieved event (empty when none yet).
        top_event: String,
    },
    /// The goal ended.
    Result {
        /// Goal.
        id: GoalId,
        /// Arrived (the policy chose STOP).
        success: bool,
        /// Why it ended.
        reason: String,
    },
}

/// What the core asks of Nav2 in `goal_output: nav2`.
#[derive(Debug, Clone, PartialEq)]
pub enum Nav2Request {
    /// Send this `NavigateToPose` goal (replaces any active one).
    Send(PoseStamped),
    /// Cancel the active goal.
    Cancel,
}

/// Everything one event produced.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Outputs {
    /// Velocity intent or heartbeat for the gate (every tick; at once on a stop).
    pub intent: Option<Intent>,
    /// The waypoint of a decision, in odom or map.
    pub goal_pose: Option<PoseStamped>,
    /// Status messages (one per transition, and every `status_period`).
    pub status: Vec<NavigatorStatus>,
    /// Retrieval results.
    pub knowledge: Option<RetrievedKnowledge>,
    /// Candidates, chosen waypoint, goal.
    pub markers: Option<MarkerArray>,
    /// Diagnostics arrays (one with each status, one per newly rejected input).
    pub diagnostics: Vec<DiagnosticArray>,
    /// Action feedback and results.
    pub action: Vec<ActionEvent>,
    /// Requests to Nav2.
    pub nav2: Vec<Nav2Request>,
}

/// The navigator's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    /// No instruction.
    Idle,
    /// Coarse retrieval.
    Retrieving,
    /// Panorama capture.
    Observing,
    /// Fine retrieval, augmentation, policy.
    Deciding,
    /// Driving to the waypoint.
    Moving,
    /// The policy chose STOP.
    Arrived,
    /// Halted on request.
    Stopped,
    /// Gave up.
    Failed,
}

impl State {
    /// The [`NavigatorStatus`] state code.
    pub fn code(self) -> u8 {
        match self {
            State::Idle => NavigatorStatus::IDLE,
            State::Retrieving => NavigatorStatus::RETRIEVING,
            State::Observing => NavigatorStatus::OBSERVING,
            State::Deciding => NavigatorStatus::DECIDING,
            State::Moving => NavigatorStatus::MOVING,
            State::Arrived => NavigatorStatus::ARRIVED,
            State::Stopped => NavigatorStatus::STOPPED,
            State::Failed => NavigatorStatus::FAILED,
        }
    }
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            State::Idle => "idle",
            State::Retrieving => "retrieving",
            State::Observing => "observing",
            State::Deciding => "deciding",
            State::Moving => "moving",
            State::Arrived => "arrived",
            State::Stopped => "stopped",
            State::Failed => "failed",
        }
    }
    fn active(self) -> bool {
        matches!(
            self,
            State::Retrieving | State::Observing | State::Deciding | State::Moving
        )
    }
}

/// Where a task came from.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Origin {
    Topic,
    Action(GoalId),
}

/// Counters (diagnostics, replay summary).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Counters {
    /// Instructions received (topic and action).
    pub instructions: u64,
    /// Decisions made.
    pub decisions: u64,
    /// Rejected messages per input (camera, odometry, tf, scan, instruction).
    pub bad_inputs: [u64; 5],
    /// TF jumps seen.
    pub tf_jumps: u64,
}

/// Cost of the last decision step [s] (BENCHMARKS.md).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepCost {
    /// Fine retrieval + augmentation.
    pub fine_s: f64,
    /// Candidate generation.
    pub candidates_s: f64,
    /// Policy forward.
    pub policy_s: f64,
}

struct Task {
    origin: Origin,
    instruction: String,
    started_ns: i64,
    step: u32,
    coarse: Option<CoarseOut>,
    fine: Option<FineOut>,
    views: Vec<View>,
    /// rotation accumulated since the panorama began [rad]
    turned: f64,
    last_yaw: f64,
    waypoint: Option<Pose2>,
    waypoint_since_ns: i64,
    candidates: Vec<Candidate>,
    empty_decisions: u32,
    nav2_distance: f64,
    /// when the current panorama began (its `panorama_timeout`)
    observing_since_ns: i64,
    /// the policy chose STOP and the current waypoint is the final approach to the goal view:
    /// the STOP message
    approach: Option<String>,
    /// the scan returns seen during the current panorama, odom frame: a 360° picture of the
    /// surroundings (one scan covers the G6's 212°)
    points: Vec<(f64, f64)>,
    /// final approaches made for this instruction (each ends with a fresh look, see
    /// [`MAX_APPROACHES`])
    approaches: u32,
}

/// Final approaches per instruction: after the first, the robot looks again from closer (the
/// panorama from afar aims within a view's 30 degrees) and STOP, if still chosen, approaches once
/// more; after the last it arrives.
const MAX_APPROACHES: u32 = 2;

/// Measures elapsed time for [`StepCost`]; the core itself never reads a clock, the caller
/// injects one ([`Navigator::set_stopwatch`]); without one all costs are zero.
pub type Stopwatch = Box<dyn Fn() -> f64>;

/// The navigator core.
pub struct Navigator {
    p: NavigatorParams,
    retriever: Box<dyn Retriever>,
    encoder: Option<Box<dyn ViewEncoder>>,
    policy: Box<dyn Policy>,
    state: State,
    message: String,
    task: Option<Task>,
    odom: Option<(i64, Odom)>,
    scan: Option<(i64, ScanData)>,
    camera_ns: Option<i64>,
    map_to_odom: Option<Pose2>,
    map_to_odom_ns: Option<i64>,
    map_to_odom_static: bool,
    /// last commanded velocity (acceleration limits)
    cmd: (f64, f64),
    last_tick_ns: Option<i64>,
    last_status_ns: i64,
    paused: Option<String>,
    counters: Counters,
    last_bad: String,
    /// The lifecycle state's label when not active (`None`: active, as unmanaged).
    inactive: Option<&'static str>,
    cost: StepCost,
    stopwatch: Option<Stopwatch>,
}

fn stamp(ns: i64) -> RosTime {
    RosTime::from_nanos(ns)
}

fn secs(ns: i64) -> f64 {
    ns as f64 * 1e-9
}

impl Navigator {
    /// A core with its components. `params` must be valid ([`NavigatorParams::validate`]).
    pub fn new(
        params: NavigatorParams,
        retriever: Box<dyn Retriever>,
        encoder: Option<Box<dyn ViewEncoder>>,
        policy: Box<dyn Policy>,
    ) -> Navigator {
        let view = encoder.as_ref().map_or_else(
            || "none (no view features: fine retrieval off)".to_string(),
            |e| e.name(),
        );
        let message = if policy.is_baseline() {
            format!(
                "waiting for an instruction; no trained policy installed: running the knowledge-guided baseline ({}); view encoder {view}",
                policy.name()
            )
        } else {
            format!(
                "waiting for an instruction; policy {}; view encoder {view}",
                policy.name()
            )
        };
        Navigator {
            p: params,
            retriever,
            encoder,
            policy,
            state: State::Idle,
            message,
            task: None,
            odom: None,
            scan: None,
            camera_ns: None,
            map_to_odom: None,
            map_to_odom_ns: None,
            map_to_odom_static: false,
            cmd: (0.0, 0.0),
            last_tick_ns: None,
            last_status_ns: i64::MIN,
            paused: None,
            counters: Counters::default(),
            last_bad: String::new(),
            inactive: None,
            cost: StepCost::default(),
            stopwatch: None,
        }
    }

    /// Injects a clock for [`StepCost`] (seconds, monotonic); benches and the live node use it.
    pub fn set_stopwatch(&mut self, f: Stopwatch) {
        self.stopwatch = Some(f);
    }

    /// Current state.
    pub fn state(&self) -> State {
        self.state
    }
    /// Current status message.
    pub fn message(&self) -> &str {
        &self.message
    }
    /// The stale input pausing the task, if any.
    pub fn paused(&self) -> Option<&str> {
        self.paused.as_deref()
    }
    /// Counters.
    pub fn counters(&self) -> Counters {
        self.counters
    }
    /// Cost of the last decision.
    pub fn last_step_cost(&self) -> StepCost {
        self.cost
    }
    /// Parameters.
    pub fn params(&self) -> &NavigatorParams {
        &self.p
    }
    /// The policy's name and whether it is the baseline.
    pub fn policy_name(&self) -> (String, bool) {
        (self.policy.name(), self.policy.is_baseline())
    }

    /// Handles one event at `now_ns`.
    pub fn handle(&mut self, now_ns: i64, input: Input) -> Outputs {
        let mut out = Outputs::default();
        match input {
            Input::Instruction(text) => self.on_instruction(now_ns, &text, Origin::Topic, &mut out),
            Input::Goal { id, instruction } => {
                self.on_instruction(now_ns, &instruction, Origin::Action(id), &mut out)
            }
            Input::CancelGoal(id) => {
                if self
                    .task
                    .as_ref()
                    .is_some_and(|t| t.origin == Origin::Action(id))
                {
                    self.stop(
                        now_ns,
                        "goal cancelled by the action client".into(),
                        &mut out,
                    );
                }
            }
            Input::Odometry(o) => {
                if o.pose.finite() && o.v.is_finite() && o.w.is_finite() {
                    if let Some(t) = self.task.as_mut() {
                        if self.state == State::Observing {
                            t.turned += wrap(o.pose.yaw - t.last_yaw).abs();
                        }
                        t.last_yaw = o.pose.yaw;
                    }
                    self.odom = Some((now_ns, o));
                } else {
                    self.bad(
                        now_ns,
                        InputKind::Odometry,
                        "non-finite pose or twist in odometry".into(),
                        &mut out,
                    );
                }
            }
            Input::Scan(s) => {
                if s.angle_increment.is_finite()
                    && s.angle_min.is_finite()
                    && s.angle_increment != 0.0
                {
                    self.scan = Some((now_ns, s));
                } else {
                    self.bad(
                        now_ns,
                        InputKind::Scan,
                        "scan with a non-finite or zero angle_increment".into(),
                        &mut out,
                    );
                }
            }
            Input::Camera(f) => {
                self.camera_ns = Some(now_ns);
                if self.state == State::Observing && self.paused.is_none() {
                    self.capture(now_ns, f, &mut out);
                }
            }
            Input::MapToOdom { pose, is_static } => {
                if !pose.finite() {
                    self.bad(
                        now_ns,
                        InputKind::Tf,
                        "non-finite map -> odom transform".into(),
                        &mut out,
                    );
                } else {
                    if let Some(old) = self.map_to_odom {
                        let jump = (pose.x - old.x).hypot(pose.y - old.y);
                        let turn = wrap(pose.yaw - old.yaw).abs();
                        if jump > self.p.tf_jump_threshold || turn > self.p.tf_jump_threshold {
                            self.counters.tf_jumps += 1;
                            let msg = format!(
                                "map -> odom jumped by {jump:.2} m and {turn:.2} rad; the waypoint is kept in odom, /goal_pose re-expressed in map"
                            );
                            tracing::warn!("{msg}");
                            self.last_bad = msg;
                            self.map_to_odom = Some(pose);
                            if let Some(g) = self.task.as_ref().and_then(|t| t.waypoint) {
                                out.goal_pose = Some(self.goal_msg(now_ns, g));
                            }
                            self.emit_status(now_ns, &mut out);
                        }
                    }
                    self.map_to_odom = Some(pose);
                    self.map_to_odom_ns = Some(now_ns);
                    self.map_to_odom_static |= is_static;
                }
            }
            Input::BadInput { kind, reason } => self.bad(now_ns, kind, reason, &mut out),
            Input::Nav2Result { success, reason } => {
                self.on_nav2_result(now_ns, success, &reason, &mut out)
            }
            Input::Nav2Feedback { distance_remaining } => {
                if let Some(t) = self.task.as_mut() {
                    t.nav2_distance = distance_remaining;
                }
            }
            Input::Tick => self.tick(now_ns, &mut out),
            Input::Lifecycle { active, label } => {
                self.inactive = (!active).then_some(label);
                if !active && self.task.is_some() {
                    self.stop(now_ns, format!("lifecycle state `{label}`"), &mut out);
                }
                tracing::info!(state = label, "lifecycle");
            }
        }
        out
    }

    fn bad(&mut self, now_ns: i64, kind: InputKind, reason: String, out: &mut Outputs) {
        let i = match kind {
            InputKind::Camera => 0,
            InputKind::Odometry => 1,
            InputKind::Tf => 2,
            InputKind::Scan => 3,
            InputKind::Instruction => 4,
        };
        self.counters.bad_inputs[i] += 1;
        // one warning per new reason: a broken driver at 30 Hz must not flood /rosout
        let msg = format!("{} message rejected: {reason}", kind.name());
        if msg != self.last_bad {
            tracing::warn!("{msg}");
            self.last_bad = msg;
            out.diagnostics.push(self.diag(now_ns));
        }
    }

    fn on_instruction(&mut self, now_ns: i64, raw: &str, origin: Origin, out: &mut Outputs) {
        self.counters.instructions += 1;
        if let Some(label) = self.inactive {
            let why =
                format!("instruction refused: lifecycle state `{label}` (activate the node first)");
            tracing::warn!("{why}");
            if let Origin::Action(id) = origin {
                out.action.push(ActionEvent::Result {
                    id,
                    success: false,
                    reason: why.clone(),
                });
            }
            self.set_state(now_ns, State::Stopped, why, out);
            return;
        }
        match instruction::classify(raw) {
            Command::Stop(why) => {
                tracing::info!(%why, "stop");
                if let Origin::Action(id) = origin {
                    // a stop word sent as a goal: it ends at once, successfully stopped
                    self.stop(now_ns, why.clone(), out);
                    out.action.push(ActionEvent::Result {
                        id,
                        success: false,
                        reason: format!("stopped: {why}"),
                    });
                } else {
                    self.stop(now_ns, why, out);
                }
            }
            Command::Go { text, notes } => {
                for n in &notes {
                    tracing::warn!(instruction = %instruction::truncate(&text, 80), "{n}");
                }
                if self.state.active() {
                    self.end_task(
                        now_ns,
                        State::Stopped,
                        format!("preempted by \"{}\"", instruction::truncate(&text, 60)),
                        false,
                        out,
                    );
                }
                tracing::info!(instruction = %instruction::truncate(&text, 120), "new instruction");
                let yaw = self.odom.map_or(0.0, |(_, o)| o.pose.yaw);
                self.task = Some(Task {
                    origin,
                    instruction: text,
                    started_ns: now_ns,
                    step: 0,
                    coarse: None,
                    fine: None,
                    views: Vec::new(),
                    turned: 0.0,
                    last_yaw: yaw,
                    waypoint: None,
                    waypoint_since_ns: now_ns,
                    candidates: Vec::new(),
                    empty_decisions: 0,
                    nav2_distance: f64::NAN,
                    observing_since_ns: now_ns,
                    approach: None,
                    approaches: 0,
                    points: Vec::new(),
                });
                let note = if notes.is_empty() {
                    String::new()
                } else {
                    format!(" ({})", notes.join("; "))
                };
                self.set_state(
                    now_ns,
                    State::Retrieving,
                    format!("coarse retrieval{note}"),
                    out,
                );
                self.retrieve(now_ns, out);
            }
        }
    }

    fn retrieve(&mut self, now_ns: i64, out: &mut Outputs) {
        let Some(task) = self.task.as_mut() else {
            return;
        };
        match self.retriever.coarse(&task.instruction) {
            Ok(c) => {
                let rooms = c.goal_rooms.join(", ");
                let top = c
                    .seeds
                    .first()
                    .map(|s| instruction::truncate(&s.text, 80))
                    .unwrap_or_default();
                tracing::info!(seeds = c.seeds.len(), subgraph = c.subgraph.len(), %rooms, %top, "coarse retrieval");
                out.knowledge = Some(knowledge_msg(now_ns, &task.instruction, &c, None));
                task.coarse = Some(c);
                let msg = format!("knowledge points to: {rooms}");
                self.begin_observing(now_ns, msg, out);
            }
            Err(e) => self.end_task(
                now_ns,
                State::Failed,
                format!("retrieval failed: {e}"),
                false,
                out,
            ),
        }
    }

    fn begin_observing(&mut self, now_ns: i64, why: String, out: &mut Outputs) {
        if let Some(t) = self.task.as_mut() {
            t.views.clear();
            t.turned = 0.0;
            t.observing_since_ns = now_ns;
            t.approach = None;
            t.points.clear();
            t.last_yaw = self.odom.map_or(t.last_yaw, |(_, o)| o.pose.yaw);
        }
        let n = self.views_wanted();
        let how = match self.p.panorama_mode {
            PanoramaMode::Rotate => format!("panorama: {n} views rotating in place"),
            PanoramaMode::Forward => "one forward view".to_string(),
        };
        self.set_state(now_ns, State::Observing, format!("{how}; {why}"), out);
    }

    fn views_wanted(&self) -> usize {
        match self.p.panorama_mode {
            PanoramaMode::Rotate => self.p.panorama_views as usize,
            PanoramaMode::Forward => 1,
        }
    }

    fn capture(&mut self, now_ns: i64, frame: CameraFrame, out: &mut Outputs) {
        let Some((_, odom)) = self.odom else { return };
        let n = self.views_wanted();
        let spacing = self.p.panorama_view_spacing;
        let free = self.free_ahead(0.0);
        let seen = self.scan_points_odom(&odom);
        let Some(task) = self.task.as_mut() else {
            return;
        };
        let k = task.views.len();
        if k >= n {
            return;
        }
        // view k is due once the robot has turned k spacings (minus a capture tolerance)
        let due = k as f64 * spacing - self.p.panorama_capture_tolerance;
        if task.turned < due {
            return;
        }
        // the last view is taken at rest, so that the decision starts from standstill
        let at_rest = odom.w.abs() < 0.02 && self.cmd.1 == 0.0;
        if k + 1 == n && n > 1 && !at_rest {
            return;
        }
        let feature = match (&mut self.encoder, &frame.colour) {
            (Some(enc), Some(img)) => match enc.encode(img) {
                Ok(f) => Some(f),
                Err(e) => {
                    tracing::warn!(error = %e, "view not encoded");
                    None
                }
            },
            _ => None,
        };
        task.points.extend(seen);
        task.views.push(View {
            heading: odom.pose.yaw,
            feature,
            free_m: free,
        });
        if task.views.len() >= n {
            self.decide(now_ns, out);
        }
    }

    /// Free distance along `rel` (robot frame heading) for the footprint's corridor, from the
    /// newest scan: the nearest return whose lateral offset from the heading line is within the
    /// half width plus clearance, measured from the robot's front.
    fn free_ahead(&self, rel: f64) -> f64 {
        let Some((_, s)) = &self.scan else {
            return 0.0;
        };
        let half = self.p.robot_half_width + self.p.obstacle_clearance;
        let (sh, ch) = rel.sin_cos();
        let mut best = self.p.max_waypoint_distance + self.p.robot_front;
        for (i, &r) in s.ranges.iter().enumerate() {
            let r = f64::from(r);
            if !r.is_finite() || r < s.range_min || r > s.range_max {
                continue;
            }
            let a = s.angle_min + i as f64 * s.angle_increment + self.p.laser_yaw;
            let px = self.p.laser_x + r * a.cos();
            let py = self.p.laser_y + r * a.sin();
            // along and across the heading line
            let along = ch * px + sh * py;
            let across = -sh * px + ch * py;
            if along > 0.0 && across.abs() <= half {
                best = best.min(along);
            }
        }
        (best - self.p.robot_front - self.p.obstacle_clearance).max(0.0)
    }

    /// The newest scan's returns in the odom frame, seen from `odom`.
    fn scan_points_odom(&self, odom: &Odom) -> Vec<(f64, f64)> {
        let Some((_, s)) = &self.scan else {
            return Vec::new();
        };
        let (sy, cy) = odom.pose.yaw.sin_cos();
        s.ranges
            .iter()
            .enumerate()
            .filter_map(|(i, &range)| {
                let range = f64::from(range);
                if !range.is_finite() || range < s.range_min || range > s.range_max {
                    return None;
                }
                let a = s.angle_min + i as f64 * s.angle_increment + self.p.laser_yaw;
                let x = self.p.laser_x + range * a.cos();
                let y = self.p.laser_y + range * a.sin();
                Some((odom.pose.x + cy * x - sy * y, odom.pose.y + sy * x + cy * y))
            })
            .collect()
    }

    /// The longest distance along `heading` (odom frame), at most `d`, whose end leaves room to
    /// turn in place (the next panorama rotates there): no return of this panorama's scans or
    /// the newest one within the footprint's circumradius plus `obstacle_clearance` of it. A
    /// waypoint in a door frame or against a wall would leave the gate blocking every turn.
    /// Steps back 0.1 m at a time; `d` itself when no shorter end is free either.
    fn turnable_distance(&self, odom: &Odom, heading: f64, d: f64) -> f64 {
        let r = self.p.robot_front.hypot(self.p.robot_half_width) + self.p.obstacle_clearance;
        let mut points = self.scan_points_odom(odom);
        if let Some(t) = &self.task {
            points.extend_from_slice(&t.points);
        }
        if points.is_empty() {
            return d;
        }
        let (sh, ch) = heading.sin_cos();
        let clear = |t: f64| {
            let (x, y) = (odom.pose.x + t * ch, odom.pose.y + t * sh);
            points.iter().all(|&(px, py)| (px - x).hypot(py - y) > r)
        };
        let mut t = d;
        while t >= self.p.min_waypoint_distance {
            if clear(t) {
                return t;
            }
            t -= 0.1;
        }
        d
    }

    fn decide(&mut self, now_ns: i64, out: &mut Outputs) {
        self.set_state(
            now_ns,
            State::Deciding,
            "fine retrieval and policy".into(),
            out,
        );
        let watch = |sw: &Option<Stopwatch>| sw.as_ref().map_or(0.0, |f| f());
        let Some((_, odom)) = self.odom else { return };
        let t0 = watch(&self.stopwatch);
        let Some(task) = self.task.as_mut() else {
            return;
        };
        // fine retrieval with the panorama's mean feature
        let feats: Vec<&Vec<f32>> = task
            .views
            .iter()
            .filter_map(|v| v.feature.as_ref())
            .collect();
        let dim = self.retriever.video_dim();
        task.fine = None;
        let mut fine_note = String::new();
        if feats.is_empty() {
            fine_note =
                "no view features (no view encoder or no decoded colour): fine retrieval skipped"
                    .into();
        } else if feats[0].len() != dim {
            fine_note = format!(
                "view features have {} dims, the KG's video features {dim}: fine retrieval skipped",
                feats[0].len()
            );
        } else {
            let mut mean = vec![0f32; dim];
            for f in &feats {
                for (m, x) in mean.iter_mut().zip(f.iter()) {
                    *m += x;
                }
            }
            match self.retriever.fine(&mean) {
                Ok(f) => {
                    out.knowledge = task
                        .coarse
                        .as_ref()
                        .map(|c| knowledge_msg(now_ns, &task.instruction, c, Some(&f)));
                    task.fine = Some(f);
                }
                Err(e) => fine_note = format!("fine retrieval failed: {e}"),
            }
        }
        if !fine_note.is_empty() {
            tracing::debug!("{fine_note}");
        }
        let t1 = watch(&self.stopwatch);
        // candidates: one per view heading (or the scan's forward fan in forward mode)
        let mut cands = Vec::new();
        let headings: Vec<(f64, Option<usize>, f64)> = match self.p.panorama_mode {
            PanoramaMode::Rotate => task
                .views
                .iter()
                .enumerate()
                .map(|(i, v)| (v.heading, Some(i), v.free_m))
                .collect(),
            PanoramaMode::Forward => Vec::new(),
        };
        let headings = if headings.is_empty() {
            let n = self.p.forward_candidates.max(1) as i64;
            let fan = self.p.forward_candidate_spread;
            let mut h = Vec::new();
            for j in 0..n {
                let rel = if n == 1 {
                    0.0
                } else {
                    -fan / 2.0 + fan * j as f64 / (n - 1) as f64
                };
                let view = (rel.abs() < self.p.camera_half_fov).then_some(0);
                h.push((wrap(odom.pose.yaw + rel), view, self.free_ahead(rel)));
            }
            h
        } else {
            headings
        };
        for (heading, view, free) in headings {
            let d = self.turnable_distance(&odom, heading, free.min(self.p.max_waypoint_distance));
            if d >= self.p.min_waypoint_distance {
                cands.push(Candidate {
                    heading,
                    distance: d,
                    x: odom.pose.x + d * heading.cos(),
                    y: odom.pose.y + d * heading.sin(),
                    view,
                });
            }
        }
        let t2 = watch(&self.stopwatch);
        let Some(task) = self.task.as_mut() else {
            return;
        };
        let augmented = task
            .fine
            .as_ref()
            .map(|f| f.augmented.clone())
            .or_else(|| task.coarse.as_ref().map(|c| c.augmented.clone()))
            .unwrap_or_else(|| task.instruction.clone());
        let input = PolicyInput {
            instruction: &task.instruction,
            augmented: &augmented,
            views: &task.views,
            heading: odom.pose.yaw,
            candidates: &cands,
            fine: task.fine.as_ref(),
            step: task.step,
        };
        let scores = self.policy.decide(&input);
        let t3 = watch(&self.stopwatch);
        self.cost = StepCost {
            fine_s: t1 - t0,
            candidates_s: t2 - t1,
            policy_s: t3 - t2,
        };
        self.counters.decisions += 1;
        let scores = match scores {
            Ok(s) if s.len() == cands.len() + 1 && s.iter().all(|x| x.is_finite()) => s,
            Ok(s) => {
                let msg = format!(
                    "policy {} returned {} scores for {} candidates + STOP (or a non-finite score)",
                    self.policy.name(),
                    s.len(),
                    cands.len()
                );
                self.end_task(now_ns, State::Failed, msg, false, out);
                return;
            }
            Err(e) => {
                self.end_task(
                    now_ns,
                    State::Failed,
                    format!("policy failed: {e}"),
                    false,
                    out,
                );
                return;
            }
        };
        let best = scores
            .iter()
            .enumerate()
            .fold(0usize, |b, (i, s)| if *s > scores[b] { i } else { b });
        tracing::debug!(stop = scores.get(cands.len()).copied().unwrap_or(f32::NAN), candidates = ?&scores[..cands.len().min(scores.len())], "policy scores");
        task.candidates = cands.clone();
        // with no candidate, STOP needs a positive score (an argmax over STOP alone is no choice)
        if cands.is_empty() && scores[0] <= 0.0 {
            if !self.no_candidates(now_ns, out) {
                self.begin_observing(
                    now_ns,
                    "no free waypoint candidate; looking again".into(),
                    out,
                );
            }
            return;
        }
        let mut best = best;
        if best == cands.len() && !cands.is_empty() && self.goal_view_blocked() {
            // the view that matched the goal looks at an obstacle within the approach standoff:
            // a close wall matches anything; take the best waypoint instead and look again there
            tracing::info!(
                "STOP not taken: the view matching the goal is blocked within goal_approach_standoff"
            );
            best = (0..cands.len())
                .max_by(|&a, &b| scores[a].total_cmp(&scores[b]))
                .unwrap_or(0);
        }
        let approached = self.task.as_ref().map_or(0, |t| t.approaches);
        if best != cands.len() && approached > 0 {
            // the closer look after a final approach only refines where to stop: the STOP stands,
            // and the robot closes in on the view that matches the goal best from here
            out.markers = Some(self.markers(now_ns, &cands, None));
            let msg = "policy chose STOP earlier; the closer look".to_string();
            if approached < MAX_APPROACHES
                && let Some((wp, view_deg)) = self.approach_waypoint(odom)
            {
                self.begin_approach(now_ns, wp, view_deg, msg, out);
            } else {
                let msg = format!("{msg} leaves nothing to gain; arrived");
                self.end_task(now_ns, State::Arrived, msg, true, out);
            }
            return;
        }
        if best == cands.len() {
            out.markers = Some(self.markers(now_ns, &cands, None));
            let msg = format!(
                "policy chose STOP at step {}",
                self.task.as_ref().map_or(0, |t| t.step)
            );
            if let Some((wp, view_deg)) = self.approach_waypoint(odom) {
                self.begin_approach(now_ns, wp, view_deg, msg, out);
            } else {
                self.end_task(now_ns, State::Arrived, msg, true, out);
            }
            return;
        }
        let c = cands[best];
        let Some(task) = self.task.as_mut() else {
            return;
        };
        task.empty_decisions = 0;
        let wp = Pose2 {
            x: c.x,
            y: c.y,
            yaw: c.heading,
        };
        task.waypoint = Some(wp);
        task.waypoint_since_ns = now_ns;
        task.nav2_distance = f64::NAN;
        let step = task.step;
        tracing::info!(
            step,
            candidates = cands.len(),
            x = c.x,
            y = c.y,
            heading = c.heading,
            distance = c.distance,
            "waypoint chosen"
        );
        let goal = self.goal_msg(now_ns, wp);
        out.goal_pose = Some(goal.clone());
        out.markers = Some(self.markers(now_ns, &cands, Some(best)));
        if self.p.goal_output == GoalOutput::Nav2 {
            out.nav2.push(Nav2Request::Send(goal));
        }
        self.set_state(
            now_ns,
            State::Moving,
            format!(
                "step {step}: waypoint {:.2} m at {:.0} deg of {} candidates",
                c.distance,
                c.heading.to_degrees(),
                cands.len()
            ),
            out,
        );
    }

    /// The best goal-matching view of the panorama and its cosine to the goal features; with
    /// `free_only`, among the views not blocked within `goal_approach_standoff`.
    fn goal_view(&self, free_only: bool) -> Option<(&View, f32)> {
        let task = self.task.as_ref()?;
        let goal: &[Vec<f32>] = task.fine.as_ref().map_or(&[], |f| &f.goal_features);
        let standoff = self.p.goal_approach_standoff;
        task.views
            .iter()
            .filter(|v| !free_only || v.free_m >= standoff)
            .filter_map(|v| {
                let f = v.feature.as_deref()?;
                let c = goal
                    .iter()
                    .map(|g| cosine(f, g))
                    .fold(f32::NEG_INFINITY, f32::max);
                c.is_finite().then_some((v, c))
            })
            .max_by(|a, b| a.1.total_cmp(&b.1))
    }

    /// Whether only views blocked within `goal_approach_standoff` match the goal (only with the
    /// final approach on): the best goal-matching view is blocked and no free view reaches
    /// `baseline_stop_threshold`.
    fn goal_view_blocked(&self) -> bool {
        let standoff = self.p.goal_approach_standoff;
        standoff > 0.0
            && self.p.goal_output != GoalOutput::Nav2
            && self
                .goal_view(false)
                .is_some_and(|(v, _)| v.free_m < standoff)
            && !self
                .goal_view(true)
                .is_some_and(|(_, c)| f64::from(c) >= self.p.baseline_stop_threshold)
    }

    /// The final approach after STOP: toward the panorama view that best matches the goal's
    /// video features (the forward view when nothing matches or no view has a feature), as far
    /// as that view's free distance allows while leaving `goal_approach_standoff` ahead of the
    /// footprint, at most `goal_approach_max_distance`. `None`: stop where the robot stands
    /// (approach off, or nothing to gain). The angle is the chosen view's, for the message.
    fn approach_waypoint(&self, odom: Odom) -> Option<(Pose2, f64)> {
        let standoff = self.p.goal_approach_standoff;
        if standoff <= 0.0 || self.p.goal_output == GoalOutput::Nav2 {
            return None;
        }
        // a free view that matches the goal well, else the best match (blocked: nothing to gain)
        let best = self
            .goal_view(true)
            .filter(|&(_, c)| f64::from(c) >= self.p.baseline_stop_threshold)
            .or_else(|| self.goal_view(false))
            .map(|(v, _)| v);
        let (heading, free) = match best {
            Some(v) => (v.heading, v.free_m),
            None => (odom.pose.yaw, self.free_ahead(0.0)),
        };
        let d = (free + self.p.obstacle_clearance - standoff)
            .clamp(0.0, self.p.goal_approach_max_distance);
        tracing::debug!(heading, free, d, matched = best.is_some(), "final approach");
        if d <= self.p.xy_goal_tolerance {
            return None;
        }
        let wp = Pose2 {
            x: odom.pose.x + d * heading.cos(),
            y: odom.pose.y + d * heading.sin(),
            yaw: heading,
        };
        Some((wp, wrap(heading - odom.pose.yaw).to_degrees()))
    }

    fn begin_approach(
        &mut self,
        now_ns: i64,
        wp: Pose2,
        rel_deg: f64,
        stop: String,
        out: &mut Outputs,
    ) {
        let Some(task) = self.task.as_mut() else {
            return;
        };
        let Some((_, odom)) = self.odom else { return };
        let d = (wp.x - odom.pose.x).hypot(wp.y - odom.pose.y);
        task.waypoint = Some(wp);
        task.waypoint_since_ns = now_ns;
        task.nav2_distance = f64::NAN;
        task.approach = Some(stop.clone());
        task.approaches += 1;
        let goal = self.goal_msg(now_ns, wp);
        out.goal_pose = Some(goal);
        self.set_state(
            now_ns,
            State::Moving,
            format!("{stop}: approaching the goal, {d:.2} m at {rel_deg:.0} deg"),
            out,
        );
    }

    fn no_candidates(&mut self, now_ns: i64, out: &mut Outputs) -> bool {
        let Some(task) = self.task.as_mut() else {
            return true;
        };
        task.empty_decisions += 1;
        task.empty_decisions >= 3 && {
            self.end_task(
                now_ns,
                State::Failed,
                "no free waypoint candidates in 3 panoramas".into(),
                false,
                out,
            );
            true
        }
    }

    /// `/goal_pose`: the odom waypoint, in map when a map → odom transform is known.
    fn goal_msg(&self, now_ns: i64, wp: Pose2) -> PoseStamped {
        let (frame, p) = match self.map_to_odom {
            Some(m) => (self.p.map_frame_id.clone(), m.compose(&wp)),
            None => (self.p.odom_frame_id.clone(), wp),
        };
        PoseStamped {
            header: Header {
                stamp: stamp(now_ns),
                frame_id: frame,
            },
            pose: pose_msg(p),
        }
    }

    fn on_nav2_result(&mut self, now_ns: i64, success: bool, reason: &str, out: &mut Outputs) {
        if self.p.goal_output != GoalOutput::Nav2 || self.state != State::Moving {
            return;
        }
        let why = if success {
            "Nav2 reached the waypoint".to_string()
        } else {
            format!("Nav2 did not reach the waypoint ({reason})")
        };
        self.waypoint_done(now_ns, why, out);
    }

    fn waypoint_done(&mut self, now_ns: i64, why: String, out: &mut Outputs) {
        let Some(task) = self.task.as_mut() else {
            return;
        };
        task.waypoint = None;
        if let Some(stop) = task.approach.take() {
            if task.approaches < MAX_APPROACHES {
                let why = format!("{stop}; approached the goal ({why}); looking again from here");
                self.begin_observing(now_ns, why, out);
            } else {
                let msg = format!("{stop}; approached the goal ({why})");
                self.end_task(now_ns, State::Arrived, msg, true, out);
            }
            return;
        }
        task.step += 1;
        if self.p.max_steps > 0 && task.step >= self.p.max_steps {
            let msg = format!("step budget ({}) used up without STOP", self.p.max_steps);
            self.end_task(now_ns, State::Failed, msg, false, out);
            return;
        }
        self.begin_observing(now_ns, why, out);
    }

    fn tick(&mut self, now_ns: i64, out: &mut Outputs) {
        let dt = self
            .last_tick_ns
            .map_or(self.p.control_period, |t| secs(now_ns - t).clamp(0.0, 0.5));
        self.last_tick_ns = Some(now_ns);
        if self.state.active() {
            if let Some(task) = &self.task
                && self.p.time_budget > 0.0
                && secs(now_ns - task.started_ns) > self.p.time_budget
            {
                let msg = format!("time budget ({} s) exceeded", self.p.time_budget);
                self.end_task(now_ns, State::Failed, msg, false, out);
            } else {
                self.check_stale(now_ns, out);
                if self.state == State::Observing
                    && self.paused.is_none()
                    && let Some(task) = &self.task
                    && !task.views.is_empty()
                    && secs(now_ns - task.observing_since_ns) > self.p.panorama_timeout
                {
                    tracing::warn!(
                        views = task.views.len(),
                        "panorama not completed in {} s (turning blocked?): deciding with the views captured",
                        self.p.panorama_timeout
                    );
                    self.decide(now_ns, out);
                }
            }
        }
        if out.intent.is_some() {
            // this tick ended the task: its zero stands
        } else if self.paused.is_some() && self.state.active() {
            // a stale input: zero at once, not ramped (the motion is no longer known)
            self.cmd = (0.0, 0.0);
            out.intent = Some(Intent::Velocity {
                linear: 0.0,
                angular: 0.0,
            });
        } else {
            let (v, w) = if self.state.active() {
                self.control(now_ns, dt, out)
            } else {
                (0.0, 0.0)
            };
            let (v, w) = self.limit(v, w, dt);
            out.intent = Some(self.intent_for(v, w));
        }
        if self.p.status_period > 0.0
            && secs(now_ns.saturating_sub(self.last_status_ns)) >= self.p.status_period
        {
            self.emit_status(now_ns, out);
        }
    }

    fn intent_for(&mut self, v: f64, w: f64) -> Intent {
        if !self.state.active()
            || (self.state == State::Moving && self.p.goal_output == GoalOutput::Nav2)
        {
            self.cmd = (0.0, 0.0);
            Intent::Heartbeat
        } else {
            Intent::Velocity {
                linear: v,
                angular: w,
            }
        }
    }

    fn check_stale(&mut self, now_ns: i64, out: &mut Outputs) {
        let age = |t: Option<i64>| t.map_or(f64::INFINITY, |t| secs(now_ns - t));
        let mut stale = Vec::new();
        let cam = age(self.camera_ns);
        if cam > self.p.camera_timeout {
            stale.push(format!("camera ({})", age_text(cam)));
        }
        let od = age(self.odom.map(|(t, _)| t));
        if od > self.p.odom_timeout {
            stale.push(format!("odometry ({})", age_text(od)));
        }
        if self.map_to_odom.is_some() && !self.map_to_odom_static {
            let tf = age(self.map_to_odom_ns);
            if tf > self.p.tf_timeout {
                stale.push(format!("tf map -> odom ({})", age_text(tf)));
            }
        }
        let now = (!stale.is_empty()).then(|| format!("paused: stale {}", stale.join(", ")));
        if now != self.paused {
            match &now {
                Some(m) => tracing::warn!("{m}"),
                None => tracing::info!("inputs fresh again: resumed"),
            }
            let resumed = self.paused.is_some() && now.is_none();
            self.paused = now;
            if resumed {
                self.message = format!("resumed {}", self.state.name());
            }
            self.emit_status(now_ns, out);
        }
    }

    /// The local controller: rotate for the panorama, or drive to the waypoint.
    fn control(&mut self, now_ns: i64, _dt: f64, out: &mut Outputs) -> (f64, f64) {
        let Some((_, odom)) = self.odom else {
            return (0.0, 0.0);
        };
        match self.state {
            State::Observing => {
                if self.p.panorama_mode == PanoramaMode::Forward {
                    return (0.0, 0.0);
                }
                let Some(task) = &self.task else {
                    return (0.0, 0.0);
                };
                let total =
                    (self.views_wanted().saturating_sub(1)) as f64 * self.p.panorama_view_spacing;
                let left = total - task.turned;
                if left <= 0.0 {
                    return (0.0, 0.0);
                }
                // slow down so the last view is reached at rest: w² = 2·a·θ
                let w = (2.0 * self.p.acc_lim_theta * left)
                    .sqrt()
                    .min(self.p.max_vel_theta)
                    .max(self.p.min_vel_theta.min(self.p.max_vel_theta));
                (0.0, w)
            }
            State::Moving => {
                if self.p.goal_output == GoalOutput::Nav2 {
                    return (0.0, 0.0);
                }
                let Some(task) = &self.task else {
                    return (0.0, 0.0);
                };
                let Some(wp) = task.waypoint else {
                    return (0.0, 0.0);
                };
                let dx = wp.x - odom.pose.x;
                let dy = wp.y - odom.pose.y;
                let dist = dx.hypot(dy);
                let timed_out = secs(now_ns - task.waypoint_since_ns) > self.p.waypoint_timeout;
                if dist <= self.p.xy_goal_tolerance || timed_out {
                    // stop first: the next panorama starts at rest
                    let still = odom.v.abs() < 0.02 && self.cmd.0.abs() < 0.02;
                    if still || timed_out {
                        let why = if timed_out && dist > self.p.xy_goal_tolerance {
                            format!(
                                "waypoint not reached in {} s ({dist:.2} m left)",
                                self.p.waypoint_timeout
                            )
                        } else {
                            format!("waypoint reached ({dist:.2} m)")
                        };
                        self.waypoint_done(now_ns, why, out);
                    }
                    return (0.0, 0.0);
                }
                let err = wrap(dy.atan2(dx) - odom.pose.yaw);
                let w =
                    (self.p.heading_gain * err).clamp(-self.p.max_vel_theta, self.p.max_vel_theta);
                if err.abs() > self.p.rotate_in_place_angle {
                    return (0.0, w);
                }
                // v² = 2·a·d: arrive at rest
                let v = (2.0 * self.p.acc_lim_x * (dist - self.p.xy_goal_tolerance * 0.5).max(0.0))
                    .sqrt()
                    .min(self.p.max_vel_x)
                    * err.cos().max(0.0);
                (v, w)
            }
            _ => (0.0, 0.0),
        }
    }

    /// Acceleration limits against the last command (braking to zero is also limited, as the
    /// Leo's base would do; a stop request is the exception: it zeroes at once).
    fn limit(&mut self, v: f64, w: f64, dt: f64) -> (f64, f64) {
        let (lv, lw) = self.cmd;
        let dv = self.p.acc_lim_x * dt;
        let dw = self.p.acc_lim_theta * dt;
        let v = v
            .clamp(lv - dv, lv + dv)
            .clamp(-self.p.max_vel_x, self.p.max_vel_x);
        let w = w
            .clamp(lw - dw, lw + dw)
            .clamp(-self.p.max_vel_theta, self.p.max_vel_theta);
        self.cmd = (v, w);
        (v, w)
    }

    fn stop(&mut self, now_ns: i64, why: String, out: &mut Outputs) {
        self.cmd = (0.0, 0.0);
        out.intent = Some(Intent::Velocity {
            linear: 0.0,
            angular: 0.0,
        });
        if self.state.active() {
            self.end_task(now_ns, State::Stopped, why, false, out);
        } else {
            self.task = None;
            self.set_state(now_ns, State::Stopped, why, out);
        }
    }

    fn end_task(
        &mut self,
        now_ns: i64,
        state: State,
        why: String,
        success: bool,
        out: &mut Outputs,
    ) {
        self.cmd = (0.0, 0.0);
        out.intent = Some(Intent::Velocity {
            linear: 0.0,
            angular: 0.0,
        });
        if self.p.goal_output == GoalOutput::Nav2 && self.state == State::Moving {
            out.nav2.push(Nav2Request::Cancel);
        }
        self.paused = None;
        match state {
            State::Failed => tracing::warn!(reason = %why, "failed"),
            _ => tracing::info!(reason = %why, "{}", state.name()),
        }
        let origin = self.task.as_ref().map(|t| t.origin);
        self.set_state(now_ns, state, why.clone(), out);
        if let Some(Origin::Action(id)) = origin {
            out.action.push(ActionEvent::Result {
                id,
                success,
                reason: format!("{}: {why}", state.name()),
            });
        }
        self.task = None;
    }

    fn set_state(&mut self, now_ns: i64, s: State, message: String, out: &mut Outputs) {
        self.state = s;
        self.message = message;
        self.emit_status(now_ns, out);
    }

    fn status_msg(&self, now_ns: i64) -> NavigatorStatus {
        let (instruction, step, goal, distance) = match &self.task {
            Some(t) => {
                let goal = t
                    .waypoint
                    .map(|w| self.goal_msg(now_ns, w))
                    .unwrap_or_default();
                let d = match (t.waypoint, self.odom) {
                    (Some(w), Some((_, o))) => (w.x - o.pose.x).hypot(w.y - o.pose.y),
                    _ if t.nav2_distance.is_finite() => t.nav2_distance,
                    _ => f64::NAN,
                };
                (t.instruction.clone(), t.step, goal, d)
            }
            None => (String::new(), 0, PoseStamped::default(), f64::NAN),
        };
        let (name, baseline) = self.policy_name();
        let mut message = match &self.paused {
            Some(p) => format!("{p} ({})", self.message),
            None => self.message.clone(),
        };
        if baseline && self.state != State::Idle {
            message.push_str(&format!(" [policy: knowledge-guided baseline {name}]"));
        }
        NavigatorStatus {
            header: Header {
                stamp: stamp(now_ns),
                frame_id: String::new(),
            },
            state: self.state.code(),
            instruction,
            step,
            max_steps: self.p.max_steps,
            goal,
            distance_to_goal: distance,
            message,
        }
    }

    fn emit_status(&mut self, now_ns: i64, out: &mut Outputs) {
        self.last_status_ns = now_ns;
        let s = self.status_msg(now_ns);
        if let Some(Origin::Action(id)) = self.task.as_ref().map(|t| t.origin) {
            let top_event = self
                .task
                .as_ref()
                .and_then(|t| {
                    t.fine
                        .as_ref()
                        .and_then(|f| f.hits.first())
                        .or_else(|| t.coarse.as_ref().and_then(|c| c.seeds.first()))
                })
                .map(|e| e.text.clone())
                .unwrap_or_default();
            out.action.push(ActionEvent::Feedback {
                id,
                state: s.state,
                step: s.step,
                distance_to_goal: s.distance_to_goal,
                top_event,
            });
        }
        out.status.push(s);
        out.diagnostics.push(self.diag(now_ns));
    }

    fn diag(&self, now_ns: i64) -> DiagnosticArray {
        let (name, baseline) = self.policy_name();
        let level = match (self.state, &self.paused) {
            (State::Failed, _) => DiagnosticStatus::ERROR,
            (_, Some(_)) => DiagnosticStatus::WARN,
            _ if !self.last_bad.is_empty() && self.counters.bad_inputs.iter().sum::<u64>() > 0 => {
                DiagnosticStatus::WARN
            }
            _ => DiagnosticStatus::OK,
        };
        let message = match &self.paused {
            Some(p) => p.clone(),
            None => self.message.clone(),
        };
        let b = self.counters.bad_inputs;
        let kv = |k: &str, v: String| KeyValue {
            key: k.into(),
            value: v,
        };
        DiagnosticArray {
            header: Header {
                stamp: stamp(now_ns),
                frame_id: String::new(),
            },
            status: vec![DiagnosticStatus {
                level,
                name: "navigator".into(),
                message,
                hardware_id: "navigator".into(),
                values: vec![
                    kv("state", self.state.name().into()),
                    kv("policy", name),
                    kv("knowledge_guided_baseline", baseline.to_string()),
                    kv(
                        "view_encoder",
                        self.encoder
                            .as_ref()
                            .map_or_else(|| "none".to_string(), |e| e.name()),
                    ),
                    kv("decisions", self.counters.decisions.to_string()),
                    kv("rejected_camera", b[0].to_string()),
                    kv("rejected_odometry", b[1].to_string()),
                    kv("rejected_tf", b[2].to_string()),
                    kv("rejected_scan", b[3].to_string()),
                    kv("tf_jumps", self.counters.tf_jumps.to_string()),
                    kv("last_input_problem", self.last_bad.clone()),
                ],
            }],
        }
    }

    fn markers(&self, now_ns: i64, cands: &[Candidate], chosen: Option<usize>) -> MarkerArray {
        let header = Header {
            stamp: stamp(now_ns),
            frame_id: self.p.odom_frame_id.clone(),
        };
        let color = |r, g, b, a| ColorRGBA { r, g, b, a };
        let mut markers = vec![Marker {
            header: header.clone(),
            action: Marker::DELETEALL,
            ..Default::default()
        }];
        for (i, c) in cands.iter().enumerate() {
            let origin = self.odom.map_or(Pose2::default(), |(_, o)| o.pose);
            markers.push(Marker {
                header: header.clone(),
                ns: "candidates".into(),
                id: i as i32,
                r#type: Marker::ARROW,
                action: Marker::ADD,
                pose: pose_msg(Pose2 {
                    x: origin.x,
                    y: origin.y,
                    yaw: c.heading,
                }),
                scale: Vector3 {
                    x: c.distance,
                    y: 0.05,
                    z: 0.05,
                },
                color: if chosen == Some(i) {
                    color(0.1, 0.9, 0.1, 1.0)
                } else {
                    color(0.6, 0.6, 0.6, 0.6)
                },
                ..Default::default()
            });
        }
        if let Some(i) = chosen {
            let c = cands[i];
            markers.push(Marker {
                header: header.clone(),
                ns: "waypoint".into(),
                id: 0,
                r#type: Marker::SPHERE,
                action: Marker::ADD,
                pose: pose_msg(Pose2 {
                    x: c.x,
                    y: c.y,
                    yaw: c.heading,
                }),
                scale: Vector3 {
                    x: 0.25,
                    y: 0.25,
                    z: 0.25,
                },
                color: color(0.1, 0.9, 0.1, 0.9),
                ..Default::default()
            });
        }
        if let Some(task) = &self.task {
            let rooms = task
                .coarse
                .as_ref()
                .map(|c| c.goal_rooms.join(", "))
                .unwrap_or_default();
            let at = self.odom.map_or(Pose2::default(), |(_, o)| o.pose);
            let mut p = pose_msg(at);
            p.position.z = 1.0;
            markers.push(Marker {
                header,
                ns: "goal".into(),
                id: 0,
                r#type: Marker::TEXT_VIEW_FACING,
                action: Marker::ADD,
                pose: p,
                scale: Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: 0.2,
                },
                color: color(1.0, 1.0, 1.0, 1.0),
                text: format!("goal: {rooms}"),
                ..Default::default()
            });
        }
        MarkerArray { markers }
    }
}

fn age_text(s: f64) -> String {
    if s.is_finite() {
        format!("{s:.1} s old")
    } else {
        "never received".into()
    }
}

/// A plane pose as a `geometry_msgs/Pose`.
pub fn pose_msg(p: Pose2) -> Pose {
    Pose {
        position: Point {
            x: p.x,
            y: p.y,
            z: 0.0,
        },
        orientation: Quaternion::from_yaw(p.yaw),
    }
}

fn knowledge_msg(
    now_ns: i64,
    instruction: &str,
    c: &CoarseOut,
    f: Option<&FineOut>,
) -> RetrievedKnowledge {
    RetrievedKnowledge {
        header: Header {
            stamp: stamp(now_ns),
            frame_id: String::new(),
        },
        instruction: instruction.to_string(),
        augmented_instruction: f.map_or_else(|| c.augmented.clone(), |f| f.augmented.clone()),
        seeds: c.seeds.clone(),
        subgraph_node_ids: c.subgraph.clone(),
        predicted_events: f.map(|f| f.next.clone()).unwrap_or_default(),
        has_tail_event: f.is_some_and(|f| f.tail.is_some()),
        tail_event: f.and_then(|f| f.tail.clone()).unwrap_or_default(),
    }
}

/// Cosine similarity (ste-policy's, the baseline's own measure); 0 when the lengths differ.
fn cosine(a: &[f32], b: &[f32]) -> f32 {
    if a.len() == b.len() {
        ste_policy::baseline::cosine(a, b)
    } else {
        0.0
    }
}

#[cfg(test)]
#[path = "core_tests.rs"]
mod tests;
