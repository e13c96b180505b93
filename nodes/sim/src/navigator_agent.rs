//! The navigator core as a simulator [`Agent`]: `sim eval --agent navigator` and the demo run the
//! very core the `navigator` executable runs live and in replay, in lockstep with the simulator and
//! the collision gate core.
//!
//! Each [`Agent::act`] feeds the core what would have arrived on the robot's topics since the last
//! call (odometry, `map → odom`, a new scan, a new colour frame), converted by the navigator's own
//! message codec (`navigator::convert`), then one `Tick`; the tick's velocity intent is the action.
//! Ground truth ([`crate::agent::Privileged`], `Observation::truth`) is never looked at. The episode
//! ends when the core reaches a final state: arrived (the policy chose STOP), stopped or failed.

use navigator::convert;
use navigator::core::{Input, Intent, Navigator, Outputs, State};
use navigator::params::NavigatorParams;
use ste_msgs::builtin_interfaces::Time;
use ste_msgs::ste_vln_msgs::{KnowledgeEvent, RetrievedKnowledge};

use crate::agent::{Action, Agent, Decision, Observation, Privileged};

/// What the navigator did, for a person watching (`sim eval` logs, the demo's printout).
#[derive(Debug, Clone, PartialEq)]
pub enum Journal {
    /// Coarse retrieval for the instruction.
    Retrieved {
        /// Sim time, s.
        t_s: f64,
        /// Seeds, best first: `(label, text, score)`.
        seeds: Vec<(String, String, f32)>,
        /// Subgraph size.
        subgraph: usize,
        /// The augmented instruction.
        augmented: String,
    },
    /// Fine retrieval at a decision.
    Fine {
        /// Sim time, s.
        t_s: f64,
        /// Predicted next events (texts).
        next: Vec<String>,
    },
    /// A decision's waypoint (odom frame).
    Waypoint {
        /// Sim time, s.
        t_s: f64,
        /// Decision step.
        step: u32,
        /// Waypoint.
        x: f64,
        /// Waypoint.
        y: f64,
    },
    /// A state change with its reason.
    State {
        /// Sim time, s.
        t_s: f64,
        /// State name.
        state: &'static str,
        /// Why.
        message: String,
    },
}

/// The navigator core driving the simulated Leo.
pub struct NavigatorAgent {
    nav: Navigator,
    control_period_ns: i64,
    camera_period_ns: i64,
    pending: Option<String>,
    started: bool,
    last_scan: Option<Time>,
    last_colour: Option<Time>,
    last_state: State,
    steps: u32,
    journal: Vec<Journal>,
    /// Messages the core rejected (bad input), for the episode's log.
    pub bad_inputs: u64,
}

fn same(a: Option<Time>, b: &Time) -> bool {
    a.is_some_and(|a| a.sec == b.sec && a.nanosec == b.nanosec)
}

fn label(e: &KnowledgeEvent) -> String {
    if e.label == KnowledgeEvent::EVENT {
        "Event".into()
    } else {
        "Scene".into()
    }
}

impl NavigatorAgent {
    /// The agent around a built core (`navigator::setup::navigator`), with its parameters.
    pub fn new(nav: Navigator, params: &NavigatorParams, camera_hz: f64) -> NavigatorAgent {
        let hz = if camera_hz.is_finite() && camera_hz > 0.0 {
            camera_hz
        } else {
            5.0
        };
        NavigatorAgent {
            nav,
            control_period_ns: ((params.control_period * 1e9) as i64).max(1_000_000),
            camera_period_ns: (1e9 / hz) as i64,
            pending: None,
            started: false,
            last_scan: None,
            last_colour: None,
            last_state: State::Idle,
            steps: 0,
            journal: Vec::new(),
            bad_inputs: 0,
        }
    }

    /// The core (for status and counters).
    pub fn core(&self) -> &Navigator {
        &self.nav
    }

    /// Takes what happened since the last call.
    pub fn drain_journal(&mut self) -> Vec<Journal> {
        std::mem::take(&mut self.journal)
    }

    fn note(&mut self, t_ns: i64, out: &Outputs) {
        let t_s = t_ns as f64 * 1e-9;
        if let Some(k) = &out.knowledge {
            self.note_knowledge(t_s, k);
        }
        if let Some(g) = &out.goal_pose {
            self.journal.push(Journal::Waypoint {
                t_s,
                step: self.nav.counters().decisions as u32,
                x: g.pose.position.x,
                y: g.pose.position.y,
            });
        }
        let s = self.nav.state();
        if s != self.last_state {
            self.last_state = s;
            self.journal.push(Journal::State {
                t_s,
                state: s.name(),
                message: self.nav.message().to_string(),
            });
        }
    }

    fn note_knowledge(&mut self, t_s: f64, k: &RetrievedKnowledge) {
        if k.predicted_events.is_empty() {
            self.journal.push(Journal::Retrieved {
                t_s,
                seeds: k
                    .seeds
                    .iter()
                    .map(|e| (label(e), e.text.clone(), e.score))
                    .collect(),
                subgraph: k.subgraph_node_ids.len(),
                augmented: k.augmented_instruction.clone(),
            });
        } else {
            self.journal.push(Journal::Fine {
                t_s,
                next: k.predicted_events.iter().map(|e| e.text.clone()).collect(),
            });
        }
    }

    fn feed(&mut self, t_ns: i64, input: Input) -> Outputs {
        if matches!(input, Input::BadInput { .. }) {
            self.bad_inputs += 1;
        }
        let out = self.nav.handle(t_ns, input);
        self.note(t_ns, &out);
        out
    }
}

impl Agent for NavigatorAgent {
    fn name(&self) -> &str {
        "navigator"
    }

    fn control_period_ns(&self) -> i64 {
        self.control_period_ns
    }

    fn camera_period_ns(&self) -> Option<i64> {
        Some(self.camera_period_ns)
    }

    fn reset(&mut self, instruction: &str, _privileged: &Privileged<'_>) {
        // The instruction is delivered at the first `act`, when the core has a time; a new
        // instruction preempts whatever the previous episode left.
        self.pending = Some(instruction.to_string());
        self.started = false;
        self.last_scan = None;
        self.last_colour = None;
        self.steps = 0;
    }

    fn act(&mut self, obs: &Observation<'_>) -> Action {
        let t = obs.t_ns;
        self.feed(t, convert::odometry(obs.odom));
        let params = self.nav.params().clone();
        for i in convert::map_to_odom(obs.tf, &params.map_frame_id, &params.odom_frame_id, false) {
            self.feed(t, i);
        }
        if let Some(s) = obs.scan
            && !same(self.last_scan, &s.header.stamp)
        {
            self.last_scan = Some(s.header.stamp);
            self.feed(t, convert::scan(s));
        }
        if let Some(c) = obs.color
            && !same(self.last_colour, &c.header.stamp)
        {
            self.last_colour = Some(c.header.stamp);
            if let Some(bad) = obs.depth.and_then(convert::depth_image) {
                self.feed(t, bad);
            }
            self.feed(t, convert::colour_image(c));
        }
        if let Some(text) = self.pending.take() {
            self.feed(t, Input::Instruction(text));
            self.started = true;
        }
        let out = self.feed(t, Input::Tick);
        let (linear, angular) = match out.intent {
            Some(Intent::Velocity { linear, angular }) => (linear, angular),
            _ => (0.0, 0.0),
        };
        let state = self.nav.state();
        let done = self.started
            && matches!(state, State::Arrived | State::Stopped | State::Failed)
            && linear == 0.0
            && angular == 0.0;
        let decision = out.goal_pose.as_ref().map(|g| {
            self.steps += 1;
            Decision {
                goal: Some([g.pose.position.x, g.pose.position.y]),
                note: self.nav.message().to_string(),
            }
        });
        Action {
            linear,
            angular,
            stop: done,
            decision,
        }
    }
}
