//! The iceoryx2 channel across two processes: the `ste_node_peer shm-send` process sends
//! heartbeats, this test process receives them and judges the sender (alive, silent, dead
//! after `kill -9`). No DDS, so no network namespace.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use iceoryx2::prelude::ZeroCopySend;
use ste_node::shm::{Liveness, ShmReceiver};

/// Same layout and type name as the peer's payload.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("ste_node_test_Heartbeat")]
struct Heartbeat {
    seq: u64,
    value: f64,
}

fn spawn_sender(
    service: &str,
    n: u64,
    period_ms: u64,
) -> (Child, BufReader<std::process::ChildStdout>) {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ste_node_peer"))
        .args(["shm-send", service, &n.to_string(), &period_ms.to_string()])
        .stdout(Stdio::piped())
        .spawn()
        .expect("spawn sender");
    let mut out = BufReader::new(c.stdout.take().expect("stdout"));
    let mut line = String::new();
    out.read_line(&mut line).expect("read READY");
    assert_eq!(line.trim(), "READY");
    (c, out)
}

#[allow(clippy::disallowed_methods)] // the test is the driver: it owns the clock
fn now(t0: Instant) -> Duration {
    t0.elapsed()
}

fn poll_until(
    rx: &mut ShmReceiver<Heartbeat>,
    t0: Instant,
    limit: Duration,
    mut f: impl FnMut(&[Heartbeat], Liveness) -> bool,
) -> Liveness {
    let end = now(t0) + limit;
    loop {
        let (got, live) = rx.poll(now(t0)).expect("poll");
        if f(&got, live) {
            return live;
        }
        assert!(now(t0) < end, "timed out; last liveness {live:?}");
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
#[allow(clippy::disallowed_methods)]
fn receiver_sees_samples_then_detects_kill_9() {
    let service = format!("ste_node_test/kill9/{}", std::process::id());
    let t0 = Instant::now();
    let mut rx =
        ShmReceiver::<Heartbeat>::new(&service, Duration::from_millis(500)).expect("receiver");
    assert_eq!(rx.poll(now(t0)).expect("poll").1, Liveness::NoSender);
    let (mut child, _out) = spawn_sender(&service, 1_000_000, 5);
    let mut seen = Vec::new();
    poll_until(&mut rx, t0, Duration::from_secs(10), |got, live| {
        seen.extend_from_slice(got);
        live == Liveness::Alive && seen.len() >= 20
    });
    for w in seen.windows(2) {
        assert!(w[1].seq > w[0].seq, "in order");
    }
    for h in &seen {
        assert_eq!(h.value, h.seq as f64 * 0.5, "payload intact");
    }
    child.kill().expect("kill -9"); // SIGKILL: no cleanup in the sender
    child.wait().expect("reap");
    let live = poll_until(&mut rx, t0, Duration::from_secs(10), |_, l| {
        l == Liveness::SenderDied
    });
    assert_eq!(live, Liveness::SenderDied);
    // a new sender on the same service is picked up again
    let (mut child2, _o) = spawn_sender(&service, 1_000_000, 5);
    poll_until(&mut rx, t0, Duration::from_secs(10), |got, live| {
        live == Liveness::Alive && !got.is_empty()
    });
    child2.kill().expect("kill");
    child2.wait().expect("reap");
}

#[test]
#[allow(clippy::disallowed_methods)]
fn receiver_detects_a_silent_sender() {
    let service = format!("ste_node_test/silent/{}", std::process::id());
    let t0 = Instant::now();
    let mut rx =
        ShmReceiver::<Heartbeat>::new(&service, Duration::from_millis(300)).expect("receiver");
    let (mut child, mut out) = spawn_sender(&service, 5, 10);
    let mut line = String::new();
    out.read_line(&mut line).expect("DONE");
    assert_eq!(line.trim(), "DONE");
    let mut n = 0;
    let live = poll_until(&mut rx, t0, Duration::from_secs(10), |got, live| {
        n += got.len();
        matches!(live, Liveness::Silent { .. })
    });
    let Liveness::Silent { for_s } = live else {
        unreachable!()
    };
    assert!(for_s >= 0.3, "{for_s}");
    assert!(n <= 5);
    child.kill().expect("kill");
    child.wait().expect("reap");
}

#[test]
fn a_dead_sender_is_found_within_one_node_scan_period_of_the_injected_clock() {
    use ste_node::shm::NODE_SCAN_PERIOD;
    let service = format!("ste_node_test/scan/{}", std::process::id());
    let mut rx =
        ShmReceiver::<Heartbeat>::new(&service, Duration::from_secs(60)).expect("receiver");
    let (mut child, _out) = spawn_sender(&service, 1_000_000, 5);
    // The clock is ours: it stands still at t while the sender runs, so only a scan that is due
    // at t can notice anything.
    let t = Duration::from_secs(1);
    let mut live = Liveness::NoSender;
    for _ in 0..2000 {
        live = rx.poll(t).expect("poll").1;
        if live == Liveness::Alive {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(live, Liveness::Alive, "sender never seen");
    child.kill().expect("kill -9");
    child.wait().expect("reap");
    // Polling on at the same instant does not rescan the nodes (that is what keeps an idle poller
    // cheap): the dead sender is not yet noticed.
    for _ in 0..20 {
        assert_eq!(rx.poll(t).expect("poll").1, Liveness::Alive);
    }
    // One scan period later the scan runs and finds it.
    let later = t + NODE_SCAN_PERIOD;
    assert_eq!(rx.poll(later).expect("poll").1, Liveness::SenderDied);
}
