//! iceoryx2 channel between our own processes on one host: typed, fixed-size `#[repr(C)]`
//! payloads, and a receiver that tells whether its sender is alive, silent, gone or dead.
//!
//! The payload type derives `iceoryx2::prelude::ZeroCopySend` with the same
//! `#[type_name("...")]` in every binary. The sender's iceoryx2 node is named
//! `<service>/sender`; [`ShmReceiver::poll`] scans the service's nodes for dead ones
//! (a `kill -9`ed sender), removes their stale resources and reports [`Liveness::SenderDied`].
//! The scan reads every node's files, so it runs at most every [`NODE_SCAN_PERIOD`] (and at once
//! when the publisher count changes), not on every poll: polled every 10 ms it cost 3 % of a core.
//! Time is injected: `poll(now)` takes the caller's clock.

use std::fmt::Debug;
use std::time::Duration;

use iceoryx2::node::{NodeState, NodeView};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::PortFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

/// Errors of the iceoryx2 channel (iceoryx2's error types carried as text).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ShmError {
    /// Creating the node, service or port failed.
    #[error("iceoryx2 service `{service}`: cannot {what}: {cause}")]
    Setup {
        /// Service name.
        service: String,
        /// What failed.
        what: &'static str,
        /// iceoryx2's message.
        cause: String,
    },
    /// Sending or receiving failed.
    #[error("iceoryx2 service `{service}`: {what}: {cause}")]
    Io {
        /// Service name.
        service: String,
        /// What failed.
        what: &'static str,
        /// iceoryx2's message.
        cause: String,
    },
}

fn setup<'a>(service: &'a str, what: &'static str) -> impl Fn(&dyn Debug) -> ShmError + 'a {
    move |cause| ShmError::Setup {
        service: service.into(),
        what,
        cause: format!("{cause:?}"),
    }
}

/// What the receiver knows about its sender.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Liveness {
    /// No sender has been seen yet.
    NoSender,
    /// A sample arrived within the silence timeout.
    Alive,
    /// The sender exists but sent nothing for `for_s` seconds (>= the timeout).
    Silent {
        /// Seconds since the last sample (or since the sender was first seen).
        for_s: f64,
    },
    /// The sender's process died without cleaning up (e.g. `kill -9`).
    SenderDied,
    /// The sender closed its port normally.
    SenderLeft,
}

type Factory<T> = PubSubFactory<ipc::Service, T, ()>;

fn node_name(service: &str, role: &str) -> Result<NodeName, ShmError> {
    NodeName::new(&format!("{service}/{role}")).map_err(|e| setup(service, "name node")(&e))
}

fn open<T: ZeroCopySend + Debug + Copy + 'static>(
    service: &str,
    role: &str,
) -> Result<(Node<ipc::Service>, Factory<T>), ShmError> {
    let node = NodeBuilder::new()
        .name(&node_name(service, role)?)
        .create::<ipc::Service>()
        .map_err(|e| setup(service, "create node")(&e))?;
    let name: ServiceName = service
        .try_into()
        .map_err(|e| setup(service, "name service")(&e))?;
    let svc = node
        .service_builder(&name)
        .publish_subscribe::<T>()
        .max_publishers(2)
        .max_subscribers(8)
        .history_size(1)
        .subscriber_max_buffer_size(16)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| setup(service, "open or create service")(&e))?;
    Ok((node, svc))
}

/// Sending end.
pub struct ShmSender<T: ZeroCopySend + Debug + Copy + 'static> {
    service: String,
    publisher: Publisher<ipc::Service, T, ()>,
    _svc: PubSubFactory<ipc::Service, T, ()>,
    _node: Node<ipc::Service>,
}

impl<T: ZeroCopySend + Debug + Copy + 'static> ShmSender<T> {
    /// Open (or create) the service and a publisher on it.
    pub fn new(service: &str) -> Result<Self, ShmError> {
        let (node, svc) = open::<T>(service, "sender")?;
        // A dead earlier sender may still hold the publisher slot: clean it first.
        svc.nodes(|st| {
            if let NodeState::Dead(d) = st {
                let _ = d.blocking_remove_stale_resources(Duration::from_millis(100));
            }
            CallbackProgression::Continue
        })
        .map_err(|e| setup(service, "list nodes")(&e))?;
        let publisher = svc
            .publisher_builder()
            .create()
            .map_err(|e| setup(service, "create publisher")(&e))?;
        Ok(Self {
            service: service.into(),
            publisher,
            _svc: svc,
            _node: node,
        })
    }

    /// Send one value (copied into shared memory; the payload is fixed-size).
    pub fn send(&self, value: T) -> Result<(), ShmError> {
        self.publisher
            .send_copy(value)
            .map(|_| ())
            .map_err(|e| ShmError::Io {
                service: self.service.clone(),
                what: "send",
                cause: format!("{e:?}"),
            })
    }
}

/// Longest time between two scans of the service's nodes (the bound on noticing a dead sender
/// beyond the poll period).
pub const NODE_SCAN_PERIOD: Duration = Duration::from_millis(100);

/// Receiving end with sender liveness.
pub struct ShmReceiver<T: ZeroCopySend + Debug + Copy + 'static> {
    service: String,
    subscriber: Subscriber<ipc::Service, T, ()>,
    svc: PubSubFactory<ipc::Service, T, ()>,
    _node: Node<ipc::Service>,
    silence: Duration,
    last_rx: Option<Duration>,
    first_seen: Option<Duration>,
    died: bool,
    seen: bool,
    /// When the nodes were last scanned, and the publisher count then.
    last_scan: Option<(Duration, usize)>,
    alive_sender: bool,
}

impl<T: ZeroCopySend + Debug + Copy + 'static> ShmReceiver<T> {
    /// Open (or create) the service; `silence` is the timeout for [`Liveness::Silent`].
    pub fn new(service: &str, silence: Duration) -> Result<Self, ShmError> {
        let (node, svc) = open::<T>(service, "receiver")?;
        let subscriber = svc
            .subscriber_builder()
            .create()
            .map_err(|e| setup(service, "create subscriber")(&e))?;
        Ok(Self {
            service: service.into(),
            subscriber,
            svc,
            _node: node,
            silence,
            last_rx: None,
            first_seen: None,
            died: false,
            seen: false,
            last_scan: None,
            alive_sender: false,
        })
    }

    /// Take every pending sample and judge the sender at time `now` (any monotonic clock).
    pub fn poll(&mut self, now: Duration) -> Result<(Vec<T>, Liveness), ShmError> {
        let mut out = Vec::new();
        loop {
            match self.subscriber.receive() {
                Ok(Some(s)) => out.push(*s.payload()),
                Ok(None) => break,
                Err(e) => {
                    return Err(ShmError::Io {
                        service: self.service.clone(),
                        what: "receive",
                        cause: format!("{e:?}"),
                    });
                }
            }
        }
        if !out.is_empty() {
            self.last_rx = Some(now);
        }
        let publishers = self.svc.dynamic_config().number_of_publishers();
        let scan_due = match self.last_scan {
            None => true,
            Some((at, n)) => n != publishers || now.saturating_sub(at) >= NODE_SCAN_PERIOD,
        };
        if scan_due {
            self.last_scan = Some((now, publishers));
            if self.scan_nodes() {
                self.died = true;
            }
        }
        if self.alive_sender && publishers > 0 {
            if !self.seen || self.died {
                // a (new) sender appeared: start its silence clock now
                self.first_seen = Some(now);
                self.died = false;
            }
            self.seen = true;
        }
        let live = if self.died {
            Liveness::SenderDied
        } else if !self.seen {
            Liveness::NoSender
        } else if publishers == 0 {
            Liveness::SenderLeft
        } else {
            let since = self.last_rx.or(self.first_seen).unwrap_or(now);
            let age = now.saturating_sub(since);
            if out.is_empty() && age >= self.silence {
                Liveness::Silent {
                    for_s: age.as_secs_f64(),
                }
            } else {
                Liveness::Alive
            }
        };
        Ok((out, live))
    }

    /// Scan the service's nodes: remember whether the sender is alive, remove dead nodes'
    /// stale resources, and return whether one of them was the sender.
    fn scan_nodes(&mut self) -> bool {
        let sender_name = format!("{}/sender", self.service);
        let mut dead_sender = false;
        let mut alive_sender = false;
        let _ = self.svc.nodes(|st| {
            match st {
                NodeState::Dead(d) => {
                    let is_sender = d
                        .details()
                        .as_ref()
                        .is_some_and(|x| x.name().as_str() == sender_name);
                    dead_sender |= is_sender;
                    let _ = d.blocking_remove_stale_resources(Duration::from_millis(100));
                }
                NodeState::Alive(a) => {
                    alive_sender |= a
                        .details()
                        .as_ref()
                        .is_some_and(|x| x.name().as_str() == sender_name);
                }
                _ => {}
            }
            CallbackProgression::Continue
        });
        self.alive_sender = alive_sender;
        dead_sender
    }
}
