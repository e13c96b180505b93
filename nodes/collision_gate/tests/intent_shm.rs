//! The navigator intent across two processes without DDS: `collision_gate_peer intents` sends
//! `NavigatorIntent`s over iceoryx2; this process receives them with the gate's receiver settings
//! and maps them with `IntentTracker` exactly as the live node does: intents → navigator commands
//! with the sent values, heartbeats → `NavigatorHeartbeat`, `kill -9` → one `NavigatorDead`.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use collision_gate::intent::{IntentTracker, NavigatorIntent};
use ste_gate::{CommandSource, GateInput, Velocity};
use ste_node::shm::ShmReceiver;

fn spawn(service: &str, kind: &str) -> Child {
    let mut c = Command::new(env!("CARGO_BIN_EXE_collision_gate_peer"))
        .args(["intents", service, kind, "0", "10", "0.125", "-0.25"])
        .stdout(Stdio::piped())
        .spawn()
        .expect("spawn sender");
    let mut line = String::new();
    BufReader::new(c.stdout.take().expect("stdout"))
        .read_line(&mut line)
        .expect("READY");
    assert_eq!(line.trim(), "READY");
    c
}

#[allow(clippy::disallowed_methods)] // the test is the driver: it owns the clock
fn poll_until(
    rx: &mut ShmReceiver<NavigatorIntent>,
    tracker: &mut IntentTracker,
    t0: Instant,
    mut f: impl FnMut(&[NavigatorIntent], &[GateInput]) -> bool,
) {
    let end = t0.elapsed() + Duration::from_secs(10);
    loop {
        let (samples, live) = rx.poll(t0.elapsed()).expect("poll");
        let inputs = tracker.inputs(&samples, live);
        if f(&samples, &inputs) {
            return;
        }
        assert!(t0.elapsed() < end, "timed out; last liveness {live:?}");
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
#[allow(clippy::disallowed_methods)]
fn intents_heartbeats_and_kill_9_become_gate_inputs() {
    let service = format!("ste_vln_test/intent_shm/{}", std::process::id());
    let t0 = Instant::now();
    let mut rx =
        ShmReceiver::<NavigatorIntent>::new(&service, Duration::from_secs(1)).expect("receiver");
    let mut tracker = IntentTracker::new();
    let mut c = spawn(&service, "velocity");
    let mut n = 0;
    let mut last_seq = None;
    poll_until(&mut rx, &mut tracker, t0, |samples, inputs| {
        for s in samples {
            assert_eq!(s.kind, NavigatorIntent::KIND_VELOCITY);
            assert!(last_seq.is_none_or(|q| s.seq > q), "in order");
            last_seq = Some(s.seq);
        }
        for i in inputs {
            assert_eq!(
                *i,
                GateInput::Command {
                    source: CommandSource::Navigator,
                    velocity: Velocity::new(0.125, -0.25)
                }
            );
            n += 1;
        }
        n >= 20
    });
    c.kill().expect("kill -9");
    c.wait().expect("reap");
    let mut dead = 0;
    poll_until(&mut rx, &mut tracker, t0, |_, inputs| {
        dead += inputs
            .iter()
            .filter(|i| **i == GateInput::NavigatorDead)
            .count();
        dead > 0
    });
    // reported once only
    for _ in 0..10 {
        let (s, live) = rx.poll(t0.elapsed()).expect("poll");
        assert!(tracker.inputs(&s, live).is_empty(), "{live:?}");
    }
    let mut h = spawn(&service, "heartbeat");
    poll_until(&mut rx, &mut tracker, t0, |_, inputs| {
        inputs.contains(&GateInput::NavigatorHeartbeat)
    });
    h.kill().expect("kill");
    h.wait().expect("reap");
    assert_eq!(tracker.unknown_kind(), 0);
}
