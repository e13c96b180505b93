//! The live transport: runs any [`NodeCodec`] on DDS (`ros2-client`), with timers (on `/clock`
//! under `use_sim_time`), live-only sources (iceoryx2) and run-time parameter changes fed to the
//! core as inputs.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use ste_msgs::RosMessage;

use crate::dds::{DiagLevel, Diagnostics, Publisher, RosNode};
use crate::driver::{Core, Driver};
use crate::lifecycle::Primary;
use crate::runtime::{MalformedReport, NodeCodec, OpenSource, Output, Sink};
use crate::shutdown::Shutdown;
use crate::time::Time;
use crate::{NodeError, RosArgs};

/// A live-only source's polling thread.
pub struct SourceThread {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
    name: String,
}

impl SourceThread {
    /// Stop polling and join (the source is dropped on its own thread).
    pub fn stop(mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take()
            && t.join().is_err()
        {
            tracing::error!(source = %self.name, "source thread panicked");
        }
    }
}

/// Open a source on a thread of its own, poll it every `period` at the node clock, publish each
/// message (for recording) and hand it to `feed`. Returns once the source is open.
pub(crate) fn spawn_source<M: RosMessage>(
    name: &str,
    period: Duration,
    clock: impl Fn() -> i64 + Send + 'static,
    open: OpenSource<M>,
    publisher: Publisher<M>,
    mut feed: impl FnMut(M) -> Result<(), ()> + Send + 'static,
) -> Result<SourceThread, NodeError> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<(), String>>();
    let thread = std::thread::Builder::new()
        .name(format!("source {name}"))
        .spawn(move || {
            let mut src = match open() {
                Ok(s) => {
                    let _ = ready_tx.send(Ok(()));
                    s
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                    return;
                }
            };
            while !flag.load(Ordering::Relaxed) {
                for m in src.poll(Time(clock())) {
                    if let Err(e) = publisher.publish(m.clone()) {
                        tracing::warn!(error = %e, "cannot record a source message");
                    }
                    if feed(m).is_err() {
                        return; // the driver has stopped
                    }
                }
                std::thread::sleep(period);
            }
        })
        .map_err(|e| NodeError::Create {
            what: format!("thread of source {name}"),
            cause: e.to_string(),
        })?;
    let fail = |cause: String| NodeError::Create {
        what: format!("source {name}"),
        cause,
    };
    match ready_rx.recv() {
        Ok(Ok(())) => Ok(SourceThread {
            stop,
            thread: Some(thread),
            name: name.into(),
        }),
        Ok(Err(e)) => Err(fail(e)),
        Err(_) => Err(fail("its thread ended before opening it".into())),
    }
}

struct LiveSink<'a> {
    pubs: &'a [Box<dyn std::any::Any + Send>],
    topics: &'a [String],
    diag: &'a Diagnostics,
}

impl Sink for LiveSink<'_> {
    fn put<M: RosMessage>(&mut self, topic: &Output<M>, _now: Time, msg: &M) {
        match self
            .pubs
            .get(topic.id)
            .and_then(|p| p.downcast_ref::<Publisher<M>>())
        {
            Some(p) => {
                if let Err(e) = p.publish(msg.clone()) {
                    tracing::error!(error = %e, "cannot publish");
                }
            }
            None => tracing::error!(
                topic = self.topics.get(topic.id).map_or("?", |t| t.as_str()),
                "output handle of another wiring"
            ),
        }
    }
    fn diagnostic(
        &mut self,
        now: Time,
        name: &str,
        level: DiagLevel,
        message: &str,
        values: &[(&str, String)],
    ) {
        if let Err(e) = self.diag.publish(now.0, name, level, message, values) {
            tracing::warn!(error = %e, "cannot publish /diagnostics");
        }
    }
}

/// Run node `N` live until SIGINT/SIGTERM: parameters from `args` (the loader replay uses too),
/// its inputs subscribed, its timers, sources and parameter changes fed to the core, its
/// outputs published. On shutdown, [`NodeCodec::shutdown_input`]'s output is published last.
pub fn run<N: NodeCodec>(args: RosArgs) -> anyhow::Result<()> {
    use anyhow::Context;
    let shutdown = Shutdown::install().context("installing SIGINT/SIGTERM handlers")?;
    let mut node = RosNode::new_open(N::NAME, "/", N::declare(), args)
        .with_context(|| format!("starting the {} node", N::NAME))?;
    node.edit_params(N::finish_params);
    let mut wiring = crate::runtime::Wiring::default();
    let (mut codec, mut core) =
        N::build(&node.params(), &mut wiring).map_err(anyhow::Error::msg)?;
    node.set_validator(|s| N::reconfigure(s).map(|_| ()));
    tracing::info!(node = %node.fully_qualified_name(), "parameters loaded");

    let mut driver: Driver<crate::runtime::CoreInput<N>> = Driver::new();
    let mut topics = Vec::new();
    let mut counters: Vec<Arc<AtomicU64>> = Vec::new();
    for spec in wiring.inputs {
        let abs = node.resolve(&spec.topic);
        if let Some(sub) = spec.subscribe {
            counters.push(sub(&mut node, &mut driver, &abs)?);
            topics.push(abs);
        }
    }
    let sim = node.sim_clock();
    if let Some(sync) = node.sim_clock_sync() {
        driver.sim_clock_sync(sync);
    }
    if let Some(at) = node.sim_clock_at() {
        driver.sim_clock_at(at);
    }
    for t in wiring.timers {
        match &sim {
            Some(s) => driver.sim_timer(t.period, s.clone(), t.make),
            None => driver.timer(t.period, t.make),
        }
    }
    // parameter changes: the whole store after the change, as one input
    {
        let tx = driver.sender();
        let rx = node.param_changes();
        let snapshot = node.params_handle();
        std::thread::Builder::new()
            .name("param changes".into())
            .spawn(move || {
                while rx.recv_blocking().is_ok() {
                    while rx.try_recv().is_ok() {} // one input for a burst
                    match N::reconfigure(&snapshot()) {
                        Ok(Some(i)) => {
                            if tx.send_blocking(i).is_err() {
                                return;
                            }
                        }
                        Ok(None) => {}
                        // cannot happen: the same function validated the set
                        Err(e) => tracing::error!(reason = %e, "accepted parameters refused"),
                    }
                }
            })
            .context("spawning the parameter thread")?;
    }
    let mut sources = Vec::new();
    for s in wiring.sources {
        let name = s.name.clone();
        sources
            .push((s.spawn)(&mut node, driver.sender()).with_context(|| format!("source {name}"))?);
    }
    let mut pubs = Vec::new();
    let mut out_topics = Vec::new();
    for o in &wiring.outputs {
        let abs = node.resolve(&o.topic);
        pubs.push((o.make_pub)(&mut node, &abs, o.qos)?);
        out_topics.push(abs);
    }
    let name = node.name().to_owned();
    let diag = node.diagnostics_on(&wiring.diagnostics_topic, &name)?;
    // a managed node: lifecycle services, its state handed to the core as an input
    let _lifecycle = N::lifecycle_input(Primary::Active)
        .is_some()
        .then(|| {
            let autostart = node.params().bool("autostart").unwrap_or(true);
            crate::lifecycle::serve_into(&mut node, autostart, driver.sender(), N::lifecycle_input)
        })
        .transpose()
        .context("lifecycle services")?;
    node.start()?;

    let node_name = node.name().to_string();
    let clock = node.clock();
    let mut report = MalformedReport::default();
    let last = codec.shutdown_input();
    driver.run_core(
        &mut core,
        clock,
        |core, now, out| {
            let mut sink = LiveSink {
                pubs: &pubs,
                topics: &out_topics,
                diag: &diag,
            };
            codec.encode(core, now, out, &mut sink);
            let counts: Vec<u64> = counters.iter().map(|c| c.load(Ordering::Relaxed)).collect();
            report.check(&node_name, &topics, &counts, now, &mut sink);
        },
        &shutdown,
        move |c: &mut N::Core, now| last.map(|i| c.handle(now, i)),
    );
    for s in sources {
        s.stop();
    }
    // let reliable last outputs reach their subscribers before the participant goes away
    std::thread::sleep(Duration::from_millis(300));
    tracing::info!(node = %node_name, "stopped");
    Ok(())
}
