//! State-machine tests with scripted components (test-only; never in shipped APIs).

use super::*;
use crate::components::{CoarseOut, FineOut};
use crate::params::NavigatorParams;
use ste_msgs::ste_vln_msgs::KnowledgeEvent;

/// Coarse retrieval that answers one kitchen seed; fine retrieval echoes a feature.
struct ScriptRetriever {
    fail: bool,
}

impl Retriever for ScriptRetriever {
    fn coarse(&mut self, instruction: &str) -> Result<CoarseOut, String> {
        if self.fail {
            return Err("scripted failure".into());
        }
        Ok(CoarseOut {
            seeds: vec![KnowledgeEvent {
                id: 7,
                label: KnowledgeEvent::EVENT,
                source_room: "hallway".into(),
                action: "walk".into(),
                target_room: "kitchen".into(),
                text: "into the kitchen with the water".into(),
                score: 0.6,
            }],
            subgraph: vec![7, 8],
            augmented: format!("{instruction} <EVENT> into the kitchen with the water"),
            goal_rooms: vec!["kitchen".into()],
        })
    }
    fn fine(&mut self, view: &[f32]) -> Result<FineOut, String> {
        Ok(FineOut {
            augmented: "fine".into(),
            hit_features: vec![view.to_vec()],
            ..Default::default()
        })
    }
    fn video_dim(&self) -> usize {
        2
    }
    fn video_encoder(&self) -> String {
        String::new()
    }
}

/// Scores from a script: each decision pops the next choice (index, or None = STOP).
struct ScriptPolicy {
    choices: Vec<Option<usize>>,
    seen_candidates: std::rc::Rc<std::cell::RefCell<Vec<usize>>>,
}

impl Policy for ScriptPolicy {
    fn name(&self) -> String {
        "script".into()
    }
    fn is_baseline(&self) -> bool {
        false
    }
    fn decide(&mut self, input: &PolicyInput<'_>) -> Result<Vec<f32>, String> {
        self.seen_candidates
            .borrow_mut()
            .push(input.candidates.len());
        let n = input.candidates.len();
        let choice = if self.choices.is_empty() {
            Some(0)
        } else {
            self.choices.remove(0)
        };
        let mut s = vec![0.0; n + 1];
        match choice {
            Some(i) if i < n => s[i] = 1.0,
            _ => s[n] = 1.0,
        }
        Ok(s)
    }
}

struct Sim {
    nav: Navigator,
    now: i64,
    odom: Odom,
    /// every output, in order
    log: Vec<Outputs>,
    /// a wall 2 m ahead in +x of the odom frame when set
    wall_x: Option<f64>,
}

const MS: i64 = 1_000_000;

/// The state machine without the final approach (STOP arrives where it is chosen); the
/// approach has its own test.
fn params() -> NavigatorParams {
    NavigatorParams {
        panorama_views: 4,
        panorama_view_spacing: std::f64::consts::FRAC_PI_2,
        goal_approach_standoff: 0.0,
        ..NavigatorParams::default()
    }
}

impl Sim {
    fn new(p: NavigatorParams, choices: Vec<Option<usize>>) -> Sim {
        Self::with(p, choices, false).0
    }
    fn with(
        p: NavigatorParams,
        choices: Vec<Option<usize>>,
        fail: bool,
    ) -> (Sim, std::rc::Rc<std::cell::RefCell<Vec<usize>>>) {
        let seen = std::rc::Rc::new(std::cell::RefCell::new(Vec::new()));
        let nav = Navigator::new(
            p,
            Box::new(ScriptRetriever { fail }),
            None,
            Box::new(ScriptPolicy {
                choices,
                seen_candidates: seen.clone(),
            }),
        );
        (
            Sim {
                nav,
                now: 1_000 * MS,
                odom: Odom::default(),
                log: Vec::new(),
                wall_x: None,
            },
            seen,
        )
    }
    fn feed(&mut self, i: Input) -> Outputs {
        let o = self.nav.handle(self.now, i);
        self.log.push(o.clone());
        o
    }
    /// A scan with every beam at `r` (or at the wall when set), in the laser frame.
    fn scan(&self) -> ScanData {
        let n = 425;
        let amin = -1.85;
        let inc = 3.7 / (n - 1) as f64;
        let ranges = (0..n)
            .map(|i| {
                let a = amin + i as f64 * inc + self.odom.pose.yaw;
                let lx = self.odom.pose.x + 0.285 * self.odom.pose.yaw.cos();
                let r = match self.wall_x {
                    Some(wx) if a.cos() > 1e-3 => ((wx - lx) / a.cos()).min(10.0),
                    _ => 10.0,
                };
                r as f32
            })
            .collect();
        ScanData {
            angle_min: amin,
            angle_increment: inc,
            range_min: 0.05,
            range_max: 12.0,
            ranges,
        }
    }
    /// Runs `secs` of a perfect unicycle following the intents, with 20 Hz ticks, 10 Hz scans,
    /// 15 Hz camera and 50 Hz odometry.
    fn run(&mut self, secs: f64) {
        let steps = (secs * 100.0) as i64;
        let (mut v, mut w) = (0.0, 0.0);
        for k in 0..steps {
            self.now += 10 * MS;
            let dt = 0.01;
            self.odom.pose.x += v * self.odom.pose.yaw.cos() * dt;
            self.odom.pose.y += v * self.odom.pose.yaw.sin() * dt;
            self.odom.pose.yaw = wrap(self.odom.pose.yaw + w * dt);
            self.odom.v = v;
            self.odom.w = w;
            if k % 2 == 0 {
                let o = self.odom;
                self.feed(Input::Odometry(o));
            }
            if k % 10 == 0 {
                let s = self.scan();
                self.feed(Input::Scan(s));
            }
            if k % 7 == 0 {
                self.feed(Input::Camera(CameraFrame::default()));
            }
            if k % 5 == 0 {
                let o = self.feed(Input::Tick);
                match o.intent {
                    Some(Intent::Velocity { linear, angular }) => {
                        v = linear;
                        w = angular;
                    }
                    _ => {
                        v = 0.0;
                        w = 0.0;
                    }
                }
            }
        }
    }
    fn states(&self) -> Vec<u8> {
        let mut v: Vec<u8> = Vec::new();
        for o in &self.log {
            for s in &o.status {
                if v.last() != Some(&s.state) {
                    v.push(s.state);
                }
            }
        }
        v
    }
    fn intents(&self) -> Vec<(f64, f64)> {
        self.log
            .iter()
            .filter_map(|o| match o.intent {
                Some(Intent::Velocity { linear, angular }) => Some((linear, angular)),
                _ => None,
            })
            .collect()
    }
}

#[test]
fn full_cycle_rotates_decides_moves_and_arrives() {
    let mut s = Sim::new(params(), vec![Some(0), None]);
    s.run(0.5);
    assert_eq!(s.nav.state(), State::Idle);
    s.feed(Input::Instruction(
        "I am thirsty, find the water for me".into(),
    ));
    let k = s
        .log
        .last()
        .and_then(|o| o.knowledge.clone())
        .expect("knowledge published");
    assert_eq!(k.seeds[0].target_room, "kitchen");
    assert_eq!(s.nav.state(), State::Observing);
    s.run(60.0);
    assert_eq!(s.nav.state(), State::Arrived, "{}", s.nav.message());
    use NavigatorStatus as N;
    assert_eq!(
        s.states(),
        vec![
            N::IDLE,
            N::RETRIEVING,
            N::OBSERVING,
            N::DECIDING,
            N::MOVING,
            N::OBSERVING,
            N::DECIDING,
            N::ARRIVED
        ]
    );
    // a goal pose was published in odom for the one waypoint
    let goals: Vec<_> = s.log.iter().filter_map(|o| o.goal_pose.clone()).collect();
    assert_eq!(goals.len(), 1);
    assert_eq!(goals[0].header.frame_id, "odom");
    // the robot got to it (2.65 m of free corridor ahead of the first view at most 3 m)
    let g = &goals[0].pose.position;
    let d = (g.x - s.odom.pose.x).hypot(g.y - s.odom.pose.y);
    assert!(d < 0.2, "{d}");
    // every intent within the Leo's limits, accelerations too
    let mut last = (0.0, 0.0);
    for (v, w) in s.intents() {
        assert!(v.abs() <= 0.26 + 1e-9 && w.abs() <= 0.4 + 1e-9, "{v} {w}");
        assert!(
            (v - last.0).abs() <= 0.2 * 0.05 + 1e-9,
            "linear accel {v} after {}",
            last.0
        );
        assert!(
            (w - last.1).abs() <= 0.2 * 0.05 + 1e-9,
            "angular accel {w} after {}",
            last.1
        );
        last = (v, w);
    }
    // ends at rest
    assert_eq!(last, (0.0, 0.0));
}

#[test]
fn panorama_covers_the_views_spacing_apart() {
    let (mut s, seen) = Sim::with(params(), vec![None], false);
    s.run(0.2);
    let yaw0 = s.odom.pose.yaw;
    s.feed(Input::Instruction("find the sink".into()));
    s.run(40.0);
    assert_eq!(s.nav.state(), State::Arrived, "{}", s.nav.message());
    // 4 views → 4 candidates (free all round), having turned 3 × 90°
    assert_eq!(seen.borrow().as_slice(), &[4]);
    let turned = wrap(s.odom.pose.yaw - yaw0);
    assert!(
        (turned.abs() - std::f64::consts::FRAC_PI_2).abs() < 0.2,
        "{turned}"
    );
}

#[test]
fn forward_mode_does_not_rotate() {
    let p = NavigatorParams {
        panorama_mode: PanoramaMode::Forward,
        ..params()
    };
    let (mut s, seen) = Sim::with(p, vec![None], false);
    s.run(0.2);
    s.feed(Input::Instruction("find the sink".into()));
    s.run(2.0);
    assert_eq!(s.nav.state(), State::Arrived);
    assert_eq!(seen.borrow().as_slice(), &[7]);
    assert!(s.intents().iter().all(|&(v, w)| v == 0.0 && w == 0.0));
}

#[test]
fn stop_words_stop_at_once_with_zero_intent() {
    for word in ["stop", "CANCEL!", "Halt.", ""] {
        let mut s = Sim::new(params(), vec![Some(0), Some(0), Some(0)]);
        s.run(0.2);
        s.feed(Input::Instruction("find the water".into()));
        s.run(3.0); // rotating
        assert!(
            s.intents().iter().any(|&(_, w)| w > 0.1),
            "rotating before the stop"
        );
        let o = s.feed(Input::Instruction(word.into()));
        assert_eq!(
            o.intent,
            Some(Intent::Velocity {
                linear: 0.0,
                angular: 0.0
            }),
            "{word:?}"
        );
        assert_eq!(s.nav.state(), State::Stopped);
        assert_eq!(
            o.status.last().map(|x| x.state),
            Some(NavigatorStatus::STOPPED)
        );
        s.run(1.0);
        // stopped: heartbeats only, no motion
        assert!(s.log.iter().rev().take(20).all(|o| !matches!(o.intent, Some(Intent::Velocity { linear, angular }) if linear != 0.0 || angular != 0.0)));
    }
}

#[test]
fn new_instruction_preempts() {
    let mut s = Sim::new(params(), vec![Some(0), Some(0)]);
    s.run(0.2);
    s.feed(Input::Instruction("find the water".into()));
    s.run(2.0);
    let o = s.feed(Input::Instruction("find the sink".into()));
    let msgs: Vec<_> = o
        .status
        .iter()
        .map(|x| (x.state, x.message.clone()))
        .collect();
    assert_eq!(msgs[0].0, NavigatorStatus::STOPPED);
    assert!(
        msgs[0].1.contains("preempted by \"find the sink\""),
        "{msgs:?}"
    );
    assert_eq!(s.nav.state(), State::Observing);
    assert_eq!(
        o.status.last().map(|x| x.instruction.as_str()),
        Some("find the sink")
    );
}

#[test]
fn action_goal_gets_feedback_and_result_and_preemption_aborts_it() {
    let mut s = Sim::new(params(), vec![None]);
    s.run(0.2);
    let id = [7u8; 16];
    s.feed(Input::Goal {
        id,
        instruction: "find the water".into(),
    });
    s.run(30.0);
    let events: Vec<ActionEvent> = s.log.iter().flat_map(|o| o.action.clone()).collect();
    assert!(events.iter().any(
        |e| matches!(e, ActionEvent::Feedback { top_event, .. } if top_event.contains("kitchen"))
    ));
    assert!(
        matches!(
            events.last(),
            Some(ActionEvent::Result { success: true, .. })
        ),
        "{events:?}"
    );
    // a second goal preempted by a topic instruction
    let mut s = Sim::new(params(), vec![]);
    s.run(0.2);
    s.feed(Input::Goal {
        id,
        instruction: "find the water".into(),
    });
    s.run(1.0);
    let o = s.feed(Input::Instruction("find the sink".into()));
    assert!(o.action.iter().any(|e| matches!(e, ActionEvent::Result { success: false, reason, .. } if reason.contains("preempted"))));
    // cancel of an unknown goal changes nothing; of the active one stops
    s.feed(Input::Goal {
        id: [9; 16],
        instruction: "find the bed".into(),
    });
    s.feed(Input::CancelGoal([1; 16]));
    assert_eq!(s.nav.state(), State::Observing);
    let o = s.feed(Input::CancelGoal([9; 16]));
    assert_eq!(s.nav.state(), State::Stopped);
    assert!(
        o.action
            .iter()
            .any(|e| matches!(e, ActionEvent::Result { success: false, .. }))
    );
}

#[test]
fn stale_inputs_pause_with_zero_and_resume() {
    let mut s = Sim::new(params(), vec![Some(0), None]);
    s.run(0.2);
    s.feed(Input::Instruction("find the water".into()));
    s.run(2.0);
    // odometry stops arriving: feed ticks only
    let mut paused_msg = String::new();
    for _ in 0..20 {
        s.now += 50 * MS;
        let o = s.feed(Input::Tick);
        assert!(matches!(o.intent, Some(Intent::Velocity { .. })));
        if let Some(st) = o.status.last() {
            paused_msg = st.message.clone();
        }
    }
    assert!(
        s.nav.paused().is_some_and(|p| p.contains("odometry")),
        "{:?}",
        s.nav.paused()
    );
    assert!(
        paused_msg.contains("stale") && paused_msg.contains("odometry"),
        "{paused_msg}"
    );
    assert!(
        paused_msg.contains("camera"),
        "camera is stale too: {paused_msg}"
    );
    let last = s.intents().last().copied();
    assert_eq!(last, Some((0.0, 0.0)));
    // inputs return: resumes and finishes
    s.run(60.0);
    assert!(s.nav.paused().is_none());
    assert_eq!(s.nav.state(), State::Arrived, "{}", s.nav.message());
}

#[test]
fn bad_odometry_is_rejected_and_reported() {
    let mut s = Sim::new(params(), vec![]);
    s.run(0.2);
    let o = s.feed(Input::Odometry(Odom {
        pose: Pose2 {
            x: f64::NAN,
            y: 0.0,
            yaw: 0.0,
        },
        v: 0.0,
        w: 0.0,
    }));
    let d = o.diagnostics.last().cloned().expect("diagnostics say why");
    assert!(
        d.status[0]
            .values
            .iter()
            .any(|kv| kv.key == "rejected_odometry" && kv.value == "1")
    );
    assert!(
        d.status[0]
            .values
            .iter()
            .any(|kv| kv.value.contains("non-finite"))
    );
    assert_eq!(s.nav.counters().bad_inputs[1], 1);
}

#[test]
fn tf_jump_is_reported_and_goal_reexpressed_in_map() {
    let mut s = Sim::new(params(), vec![Some(0), None]);
    s.run(0.2);
    s.feed(Input::MapToOdom {
        pose: Pose2 {
            x: 1.0,
            y: 0.0,
            yaw: 0.0,
        },
        is_static: false,
    });
    s.feed(Input::Instruction("find the water".into()));
    // keep map -> odom fresh while running
    for _ in 0..400 {
        s.run(0.05);
        let now = s.now;
        let o = s.nav.handle(
            now,
            Input::MapToOdom {
                pose: Pose2 {
                    x: 1.0,
                    y: 0.0,
                    yaw: 0.0,
                },
                is_static: false,
            },
        );
        s.log.push(o);
        if s.nav.state() == State::Moving {
            break;
        }
    }
    assert_eq!(s.nav.state(), State::Moving);
    let g = s
        .log
        .iter()
        .rev()
        .find_map(|o| o.goal_pose.clone())
        .expect("goal");
    assert_eq!(g.header.frame_id, "map");
    let o = s.feed(Input::MapToOdom {
        pose: Pose2 {
            x: 5.0,
            y: 0.0,
            yaw: 0.0,
        },
        is_static: false,
    });
    let g2 = o.goal_pose.expect("goal re-published after the jump");
    assert!((g2.pose.position.x - g.pose.position.x - 4.0).abs() < 1e-9);
    assert_eq!(s.nav.counters().tf_jumps, 1);
    assert!(!o.diagnostics.is_empty());
}

#[test]
fn budgets_end_the_task_as_failed() {
    let p = NavigatorParams {
        max_steps: 2,
        ..params()
    };
    let mut s = Sim::new(p, vec![Some(0), Some(0), Some(0)]);
    s.run(0.2);
    s.feed(Input::Instruction("find the water".into()));
    s.run(120.0);
    assert_eq!(s.nav.state(), State::Failed);
    assert!(
        s.nav.message().contains("step budget (2)"),
        "{}",
        s.nav.message()
    );

    let p = NavigatorParams {
        time_budget: 5.0,
        ..params()
    };
    let mut s = Sim::new(p, vec![Some(0)]);
    s.run(0.2);
    s.feed(Input::Instruction("find the water".into()));
    s.run(6.0);
    assert_eq!(s.nav.state(), State::Failed);
    assert!(
        s.nav.message().contains("time budget"),
        "{}",
        s.nav.message()
    );
    assert_eq!(s.intents().last().copied(), Some((0.0, 0.0)));
}

#[test]
fn retrieval_failure_fails_with_reason() {
    let (mut s, _) = Sim::with(params(), vec![], true);
    s.run(0.2);
    s.feed(Input::Instruction("find the water".into()));
    assert_eq!(s.nav.state(), State::Failed);
    assert!(s.nav.message().contains("scripted failure"));
}

#[test]
fn wall_ahead_limits_the_waypoint() {
    let p = NavigatorParams {
        panorama_mode: PanoramaMode::Forward,
        forward_candidates: 1,
        ..params()
    };
    let mut s = Sim::new(p, vec![Some(0), None]);
    s.wall_x = Some(1.5);
    s.run(0.2);
    s.feed(Input::Instruction("find the water".into()));
    s.run(0.3);
    let g = s
        .log
        .iter()
        .find_map(|o| o.goal_pose.clone())
        .expect("goal");
    // 1.5 m wall, 0.352 m front, 0.1 m clearance → ≤ 1.05 m
    assert!(
        g.pose.position.x > 0.9 && g.pose.position.x < 1.06,
        "{}",
        g.pose.position.x
    );
    s.run(30.0);
    assert_eq!(s.nav.state(), State::Arrived);
    assert!(s.odom.pose.x + 0.352 < 1.5, "front stays clear of the wall");
}

#[test]
fn nav2_mode_sends_goals_and_follows_results() {
    let p = NavigatorParams {
        goal_output: GoalOutput::Nav2,
        panorama_mode: PanoramaMode::Forward,
        ..params()
    };
    let mut s = Sim::new(p, vec![Some(0), Some(0)]);
    s.run(0.2);
    s.feed(Input::Instruction("find the water".into()));
    s.run(0.3);
    let sent: Vec<_> = s.log.iter().flat_map(|o| o.nav2.clone()).collect();
    assert!(
        matches!(sent.as_slice(), [Nav2Request::Send(_)]),
        "{sent:?}"
    );
    // while Nav2 drives, only heartbeats go to the gate
    let o = s.feed(Input::Tick);
    assert_eq!(o.intent, Some(Intent::Heartbeat));
    s.feed(Input::Nav2Result {
        success: true,
        reason: String::new(),
    });
    assert_eq!(s.nav.state(), State::Observing);
    s.run(0.3);
    assert_eq!(s.nav.state(), State::Moving);
    // preemption cancels the Nav2 goal
    let o = s.feed(Input::Instruction("stop".into()));
    assert!(o.nav2.contains(&Nav2Request::Cancel));
}

#[test]
fn idle_sends_heartbeats_at_the_control_rate() {
    let mut s = Sim::new(params(), vec![]);
    s.run(1.0);
    let beats = s
        .log
        .iter()
        .filter(|o| o.intent == Some(Intent::Heartbeat))
        .count();
    assert_eq!(beats, 20);
    let st: Vec<_> = s.log.iter().flat_map(|o| o.status.clone()).collect();
    assert!(!st.is_empty());
}

#[test]
fn stop_approaches_the_goal_looks_again_and_arrives() {
    let p = NavigatorParams {
        goal_approach_standoff: 0.15,
        ..params()
    };
    // STOP at the first decision; the closer look's choice (a waypoint) does not cancel it
    let mut s = Sim::new(p, vec![None, Some(0)]);
    s.run(0.5);
    s.feed(Input::Instruction("find the water".into()));
    s.run(120.0);
    assert_eq!(s.nav.state(), State::Arrived, "{}", s.nav.message());
    use NavigatorStatus as N;
    let states = s.states();
    assert_eq!(
        states,
        vec![
            N::IDLE,
            N::RETRIEVING,
            N::OBSERVING,
            N::DECIDING,
            N::MOVING,
            N::OBSERVING,
            N::DECIDING,
            N::MOVING,
            N::ARRIVED
        ],
        "{}",
        s.nav.message()
    );
    let msgs: Vec<String> = s
        .log
        .iter()
        .flat_map(|o| o.status.iter().map(|st| st.message.clone()))
        .collect();
    assert!(
        msgs.iter()
            .any(|m| m.contains("policy chose STOP at step 0: approaching the goal")),
        "{msgs:?}"
    );
    assert!(
        msgs.iter().any(|m| m.contains("looking again from here")),
        "{msgs:?}"
    );
    assert!(
        s.nav.message().contains("approached the goal"),
        "{}",
        s.nav.message()
    );
}

#[test]
fn waypoints_end_where_the_robot_can_turn() {
    let mut s = Sim::new(params(), vec![]);
    s.run(0.2);
    // one return 2.0 m ahead of base_footprint and 0.3 m to the left (a door jamb): an end
    // within the footprint's circumradius (0.444 m) + clearance (0.1 m) of it is no waypoint
    let (lx, ly): (f64, f64) = (2.0 - 0.285, 0.3);
    let n = 425;
    let inc = 3.7 / (n - 1) as f64;
    let want = ly.atan2(lx);
    let ranges: Vec<f32> = (0..n)
        .map(|i| {
            let a = -1.85 + i as f64 * inc;
            if (a - want).abs() < inc / 2.0 {
                lx.hypot(ly) as f32
            } else {
                f32::INFINITY
            }
        })
        .collect();
    s.feed(Input::Scan(ScanData {
        angle_min: -1.85,
        angle_increment: inc,
        range_min: 0.05,
        range_max: 12.0,
        ranges,
    }));
    let odom = s.odom;
    let r = 0.352f64.hypot(0.27) + 0.1;
    let d = s.nav.turnable_distance(&odom, 0.0, 2.2);
    // brute force: the first end (2.2, 2.1, ...) farther than r from the jamb
    let mut t: f64 = 2.2;
    while (2.0 - t).hypot(0.3) <= r {
        t -= 0.1;
    }
    assert!((d - t).abs() < 1e-9, "{d} != {t}");
    assert!(d < 2.0 - (r * r - 0.09f64).sqrt() && d > 1.0, "{d}");
    // past the jamb by more than r: the end is free
    assert_eq!(s.nav.turnable_distance(&odom, 0.0, 2.6), 2.6);
    // nothing near the line: the whole distance
    assert_eq!(
        s.nav.turnable_distance(&odom, std::f64::consts::PI, 2.5),
        2.5
    );
}
