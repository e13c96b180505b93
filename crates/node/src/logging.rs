//! `tracing` for binaries: [`init_tracing`] installs a fmt subscriber (RUST_LOG or
//! `--log-level`) plus [`RosoutLayer`], which forwards our own events to `/rosout` as
//! `rcl_interfaces/msg/Log` once a [`crate::dds::RosNode`] is started.
//!
//! RustDDS's per-datagram `rustdds::network::udp_sender` warnings are filtered out, and events
//! of the DDS stack itself never go to `/rosout` (that would feed back).

use std::fmt::Write as _;
use std::sync::Mutex;

use ste_msgs::rcl_interfaces::Log;
use tracing::field::{Field, Visit};
use tracing_subscriber::layer::{Context, SubscriberExt};
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::{EnvFilter, Layer};

use crate::args::LogLevel;

type Clock = Box<dyn Fn() -> i64 + Send + Sync>;

struct Sink {
    tx: async_channel::Sender<Log>,
    name: String,
    clock: Clock,
}

static SINK: Mutex<Option<Sink>> = Mutex::new(None);

pub(crate) fn attach(
    tx: async_channel::Sender<Log>,
    name: String,
    clock: impl Fn() -> i64 + Send + Sync + 'static,
) {
    if let Ok(mut s) = SINK.lock() {
        *s = Some(Sink {
            tx,
            name,
            clock: Box::new(clock),
        });
    }
}

pub(crate) fn detach() {
    if let Ok(mut s) = SINK.lock() {
        *s = None;
    }
}

/// Targets never forwarded to `/rosout`.
const QUIET: &[&str] = &[
    "rustdds",
    "ros2_client",
    "iceoryx2",
    "mio",
    "polling",
    "async_io",
];

/// The filter every binary gets: `RUST_LOG` if set, else `level` (default info), with
/// `rustdds::network::udp_sender` silenced and the DDS stack at warn.
pub fn filter(level: Option<LogLevel>) -> EnvFilter {
    let base = std::env::var("RUST_LOG")
        .ok()
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| level.map_or("info", LogLevel::as_filter).to_string());
    let spec = format!("{base},rustdds=warn,ros2_client=warn,rustdds::network::udp_sender=off");
    EnvFilter::try_new(&spec)
        .unwrap_or_else(|_| EnvFilter::new("info,rustdds::network::udp_sender=off"))
}

/// Install the fmt subscriber and the `/rosout` bridge (call once, from `main`).
pub fn init_tracing(level: Option<LogLevel>) {
    let _ = tracing_subscriber::registry()
        .with(
            tracing_subscriber::fmt::layer()
                .with_writer(std::io::stderr)
                .with_filter(filter(level)),
        )
        .with(RosoutLayer.with_filter(filter(level)))
        .try_init();
}

/// A `tracing` layer that publishes events on `/rosout` through the started node.
pub struct RosoutLayer;

struct MsgVisitor(String, String);

impl Visit for MsgVisitor {
    fn record_str(&mut self, f: &Field, v: &str) {
        if f.name() == "message" {
            self.0.push_str(v);
        } else {
            let _ = write!(self.1, " {}={v}", f.name());
        }
    }
    fn record_debug(&mut self, f: &Field, v: &dyn std::fmt::Debug) {
        if f.name() == "message" {
            let _ = write!(self.0, "{v:?}");
        } else {
            let _ = write!(self.1, " {}={v:?}", f.name());
        }
    }
}

impl<S: tracing::Subscriber> Layer<S> for RosoutLayer {
    fn on_event(&self, ev: &tracing::Event<'_>, _ctx: Context<'_, S>) {
        let meta = ev.metadata();
        if QUIET.iter().any(|q| meta.target().starts_with(q)) {
            return;
        }
        let Ok(guard) = SINK.lock() else { return };
        let Some(sink) = guard.as_ref() else { return };
        let mut v = MsgVisitor(String::new(), String::new());
        ev.record(&mut v);
        let level = match *meta.level() {
            tracing::Level::ERROR => Log::ERROR,
            tracing::Level::WARN => Log::WARN,
            tracing::Level::INFO => Log::INFO,
            _ => Log::DEBUG,
        };
        let _ = sink.tx.try_send(Log {
            stamp: crate::dds::ros_time((sink.clock)()),
            level,
            name: sink.name.clone(),
            msg: format!("{}{}", v.0, v.1),
            file: meta.file().unwrap_or_default().into(),
            function: meta.target().into(),
            line: meta.line().unwrap_or(0),
        });
    }
}
