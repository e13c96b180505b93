//! The navigator's velocity intent: the iceoryx2 payload both the navigator (sender) and the
//! collision gate (receiver) import, and the sender-side API.
//!
//! The navigator sends a [`NavigatorIntent`] at 10 Hz or more on the iceoryx2 service
//! [`DEFAULT_SERVICE`] (`ste_vln/navigator/intent`; the gate's parameter
//! `navigator_intent_service` names another): a velocity it wants, or a bare heartbeat when it is
//! alive but idle. Silence longer than the gate's `navigator_timeout` (0.5 s) or the sender's death
//! stops every non-teleop command.
//!
//! ```no_run
//! use ste_node::intent::{IntentSender, DEFAULT_SERVICE};
//! let mut tx = IntentSender::new(DEFAULT_SERVICE)?;
//! tx.velocity(0, 0.2, 0.1)?; // stamp_ns (informational), m/s, rad/s
//! tx.heartbeat(100_000_000)?; // alive, no motion of its own
//! # Ok::<(), ste_node::shm::ShmError>(())
//! ```
//!
//! # Does not
//! - judge liveness on the sender side (the receiver, [`crate::shm::ShmReceiver`], does);
//! - carry anything but a planar velocity (`linear.x`, `angular.z`) and a heartbeat.

use iceoryx2::prelude::ZeroCopySend;

use crate::shm::{ShmError, ShmSender};

/// Default iceoryx2 service of the navigator's intent.
pub const DEFAULT_SERVICE: &str = "ste_vln/navigator/intent";

/// One navigator sample: a velocity intent or a bare heartbeat. Fixed-size, `#[repr(C)]`, the same
/// layout and type name (`ste_vln::NavigatorIntent`) in every binary that uses the service.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("ste_vln::NavigatorIntent")]
pub struct NavigatorIntent {
    /// Sender's time of the sample, ns (informational: the gate times intents by arrival).
    pub stamp_ns: i64,
    /// m/s, forward positive.
    pub linear_x: f64,
    /// rad/s, counter-clockwise positive.
    pub angular_z: f64,
    /// Sender's sequence number.
    pub seq: u64,
    /// [`NavigatorIntent::KIND_VELOCITY`] or [`NavigatorIntent::KIND_HEARTBEAT`].
    pub kind: u32,
    /// Zero (keeps the layout explicit; room for flags).
    pub reserved: u32,
}

impl NavigatorIntent {
    /// A velocity intent: the navigator wants `(linear_x, angular_z)`.
    pub const KIND_VELOCITY: u32 = 0;
    /// Alive, no velocity of its own (the navigator is idle; other sources may drive).
    pub const KIND_HEARTBEAT: u32 = 1;

    /// A velocity intent.
    pub fn velocity(stamp_ns: i64, seq: u64, linear_x: f64, angular_z: f64) -> Self {
        Self {
            stamp_ns,
            linear_x,
            angular_z,
            seq,
            kind: Self::KIND_VELOCITY,
            reserved: 0,
        }
    }

    /// A bare heartbeat.
    pub fn heartbeat(stamp_ns: i64, seq: u64) -> Self {
        Self {
            stamp_ns,
            linear_x: 0.0,
            angular_z: 0.0,
            seq,
            kind: Self::KIND_HEARTBEAT,
            reserved: 0,
        }
    }
}

/// The navigator's end of the intent service: numbers the samples and sends them.
///
/// Its iceoryx2 node is `<service>/sender`; dropping it (or a clean exit) makes the gate see
/// `SenderLeft`, a crash `SenderDied`: both stop the robot. Keep it on the thread that made it.
pub struct IntentSender {
    tx: ShmSender<NavigatorIntent>,
    seq: u64,
}

impl IntentSender {
    /// Open (or create) `service` (normally [`DEFAULT_SERVICE`]) as its sender.
    pub fn new(service: &str) -> Result<Self, ShmError> {
        Ok(Self {
            tx: ShmSender::new(service)?,
            seq: 0,
        })
    }

    /// Send a velocity intent (`linear_x` m/s, `angular_z` rad/s) stamped `stamp_ns` on the
    /// sender's clock.
    pub fn velocity(
        &mut self,
        stamp_ns: i64,
        linear_x: f64,
        angular_z: f64,
    ) -> Result<(), ShmError> {
        let m = NavigatorIntent::velocity(stamp_ns, self.seq, linear_x, angular_z);
        self.send(m)
    }

    /// Send a heartbeat: alive, no motion of its own.
    pub fn heartbeat(&mut self, stamp_ns: i64) -> Result<(), ShmError> {
        let m = NavigatorIntent::heartbeat(stamp_ns, self.seq);
        self.send(m)
    }

    /// Send a sample as it is (its `seq` is kept; the counter moves past it).
    pub fn send(&mut self, m: NavigatorIntent) -> Result<(), ShmError> {
        self.tx.send(m)?;
        self.seq = self.seq.max(m.seq).wrapping_add(1);
        Ok(())
    }

    /// Sequence number of the next sample.
    pub fn next_seq(&self) -> u64 {
        self.seq
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_is_fixed() {
        // the same bytes in every binary: 5 x 8 bytes, 8-aligned
        assert_eq!(std::mem::size_of::<NavigatorIntent>(), 40);
        assert_eq!(std::mem::align_of::<NavigatorIntent>(), 8);
        let v = NavigatorIntent::velocity(5, 2, 0.1, -0.2);
        assert_eq!(
            (v.kind, v.seq, v.linear_x),
            (NavigatorIntent::KIND_VELOCITY, 2, 0.1)
        );
        assert_eq!(
            NavigatorIntent::heartbeat(5, 3).kind,
            NavigatorIntent::KIND_HEARTBEAT
        );
    }

    #[test]
    fn sender_numbers_samples_a_receiver_sees() {
        let service = format!("ste_vln_test/intent_unit/{}", std::process::id());
        let mut rx = crate::shm::ShmReceiver::<NavigatorIntent>::new(
            &service,
            std::time::Duration::from_secs(1),
        )
        .expect("receiver");
        let mut tx = IntentSender::new(&service).expect("sender");
        tx.velocity(1, 0.2, 0.1).expect("send");
        tx.heartbeat(2).expect("send");
        assert_eq!(tx.next_seq(), 2);
        let (got, _) = rx.poll(std::time::Duration::from_millis(1)).expect("poll");
        assert_eq!(
            got,
            vec![
                NavigatorIntent::velocity(1, 0, 0.2, 0.1),
                NavigatorIntent::heartbeat(2, 1)
            ]
        );
    }
}
