//! How the navigator's iceoryx2 intent samples and its liveness become gate inputs.
//!
//! The payload and its sender live in [`ste_node::intent`] (shared with the navigator). The
//! navigator sends [`NavigatorIntent`]s on the iceoryx2 service named by the node parameter
//! `navigator_intent_service` (default [`DEFAULT_SERVICE`]; empty disables it) with
//! [`ste_node::intent::IntentSender`]. The live gate polls a
//! [`ste_node::shm::ShmReceiver`], records each sample (and a loss) as a
//! `ste_vln_msgs/NavigatorIntent` on `/collision_gate/navigator_intent` and feeds it to the core
//! (`crate::node`); [`IntentTracker::inputs`] is the same mapping straight from samples:
//!
//! | received / judged | gate input |
//! |---|---|
//! | a [`NavigatorIntent::KIND_VELOCITY`] sample | `Command { source: Navigator, velocity }` (also refreshes the navigator) |
//! | a [`NavigatorIntent::KIND_HEARTBEAT`] sample | `NavigatorHeartbeat` (alive, no motion of its own: `/cmd_vel_nav` may pass) |
//! | `Liveness::SenderDied` / `SenderLeft` after the sender was seen | `NavigatorDead` (once per loss) |
//! | `Liveness::Silent` | nothing: the core's `navigator_timeout` fires from the last sample |
//! | `Liveness::Alive` without a sample, `NoSender` | nothing |
//!
//! An `Alive` poll without a sample only says that a sample arrived within the receiver's silence
//! window; feeding it as a heartbeat at the poll time would postpone the core's silence judgement
//! past the last sample, so only samples refresh the navigator.
//!
//! # Does not
//! - judge staleness by `stamp_ns` (the sender's clock may differ under sim time; the core times
//!   intents by arrival);
//! - poll or own the receiver (the live driver does, on its own thread).

use ste_gate::{CommandSource, GateInput, Velocity};
use ste_node::shm::Liveness;

pub use ste_node::intent::{DEFAULT_SERVICE, NavigatorIntent};

/// Turns polled samples and liveness into gate inputs (see the module table).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct IntentTracker {
    seen: bool,
    lost: bool,
    unknown_kind: u64,
}

impl IntentTracker {
    /// A tracker that has seen no sender yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Samples with an unknown `kind`, dropped so far.
    pub fn unknown_kind(&self) -> u64 {
        self.unknown_kind
    }

    /// The inputs for one poll: its samples in order, then a loss report if the sender is gone.
    /// A dead sender left over from before this gate saw any sender is not reported (its stale
    /// resources are only cleaned up).
    pub fn inputs(&mut self, samples: &[NavigatorIntent], live: Liveness) -> Vec<GateInput> {
        let mut out = Vec::with_capacity(samples.len() + 1);
        let mut beat = false;
        for s in samples {
            match s.kind {
                NavigatorIntent::KIND_VELOCITY => out.push(GateInput::Command {
                    source: CommandSource::Navigator,
                    velocity: Velocity::new(s.linear_x, s.angular_z),
                }),
                NavigatorIntent::KIND_HEARTBEAT => beat = true,
                k => {
                    self.unknown_kind += 1;
                    tracing::warn!(
                        kind = k,
                        seq = s.seq,
                        "navigator sample of unknown kind dropped"
                    );
                }
            }
        }
        if beat {
            out.push(GateInput::NavigatorHeartbeat);
        }
        match live {
            Liveness::SenderDied | Liveness::SenderLeft => {
                if self.seen && !self.lost {
                    tracing::warn!(?live, "navigator lost");
                    self.lost = true;
                    out.push(GateInput::NavigatorDead);
                }
            }
            Liveness::Alive | Liveness::Silent { .. } => {
                self.seen = true;
                self.lost = false;
            }
            Liveness::NoSender => {}
        }
        if !samples.is_empty() && !matches!(live, Liveness::SenderDied | Liveness::SenderLeft) {
            self.seen = true;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_and_liveness_map_to_inputs() {
        let mut t = IntentTracker::new();
        // a stale dead sender before any was seen: not reported
        assert!(t.inputs(&[], Liveness::SenderDied).is_empty());
        assert!(t.inputs(&[], Liveness::NoSender).is_empty());
        let v = NavigatorIntent::velocity(1, 0, 0.2, -0.1);
        assert_eq!(
            t.inputs(&[v], Liveness::Alive),
            vec![GateInput::Command {
                source: CommandSource::Navigator,
                velocity: Velocity::new(0.2, -0.1)
            }]
        );
        // Alive without samples and Silent feed nothing
        assert!(t.inputs(&[], Liveness::Alive).is_empty());
        assert!(t.inputs(&[], Liveness::Silent { for_s: 2.0 }).is_empty());
        // heartbeats: one per poll
        let h = NavigatorIntent::heartbeat(2, 1);
        assert_eq!(
            t.inputs(&[h, h], Liveness::Alive),
            vec![GateInput::NavigatorHeartbeat]
        );
        // death: reported once, after the samples of the same poll
        assert_eq!(
            t.inputs(&[v], Liveness::SenderDied),
            vec![
                GateInput::Command {
                    source: CommandSource::Navigator,
                    velocity: Velocity::new(0.2, -0.1)
                },
                GateInput::NavigatorDead
            ]
        );
        assert!(t.inputs(&[], Liveness::SenderDied).is_empty());
        // a new sender, then it leaves normally
        assert!(t.inputs(&[], Liveness::Alive).is_empty());
        assert_eq!(
            t.inputs(&[], Liveness::SenderLeft),
            vec![GateInput::NavigatorDead]
        );
        // unknown kinds are dropped and counted
        let mut bad = v;
        bad.kind = 7;
        assert!(t.inputs(&[bad], Liveness::Alive).is_empty());
        assert_eq!(t.unknown_kind(), 1);
    }
}
