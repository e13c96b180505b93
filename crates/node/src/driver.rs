//! The live driver of a clock-injected core (DESIGN.md §2, STYLE.md §4).
//!
//! A [`Core`] is a plain struct: `handle(now, input) -> outputs`, no I/O, no clock. The same core
//! runs live (this driver: inputs from subscriptions, timers and other sources, `now` from the
//! node's clock, `/clock` under `use_sim_time`) and in replay ([`crate::replay`]: `now` is the
//! log time, ticks synthesised). Most nodes do not use the driver directly but
//! [`crate::runtime::NodeCodec`] with [`crate::live::run`] and [`crate::replay::replay`].

use std::sync::Arc;
use std::sync::atomic::{AtomicI64, Ordering};
use std::time::Duration;

use futures::FutureExt;

use crate::dds::Subscription;
use crate::shutdown::Shutdown;
use crate::time::Time;

/// A clock-injected node core.
pub trait Core {
    /// One input event (messages, timer ticks, liveness reports, parameter changes).
    type Input: Send + 'static;
    /// What one event produces.
    type Output;
    /// Handle one event at time `now` (on the driving clock).
    fn handle(&mut self, now: Time, input: Self::Input) -> Self::Output;
}

/// A periodic tick on sim time: due every `period` ns from the first clock value seen.
struct SimTimer<I> {
    period: i64,
    next: Option<i64>,
    make: Box<dyn Fn() -> I + Send>,
}

/// The next sim-time tick due before `now` (the earliest; ties: declaration order), with its due
/// time; the timer's schedule moves on. A tick due at `now` itself waits for the clock to move
/// on, so that a message handled at `now` comes first, as replay orders a tick due at a message's
/// log time. Nothing before the first `/clock` (`now <= 0`); a clock that went back by more than a
/// period (a bag restarted) restarts the schedules.
fn next_due<I>(timers: &mut [SimTimer<I>], now: i64) -> Option<(Time, I)> {
    if now <= 0 {
        return None;
    }
    for t in timers.iter_mut() {
        let due = t.next.get_or_insert(now + t.period);
        if now < *due - 2 * t.period {
            *due = now + t.period;
        }
    }
    let (due, i) = timers
        .iter()
        .enumerate()
        .filter_map(|(i, t)| t.next.map(|d| (d, i)))
        .filter(|(d, _)| *d < now)
        .min()?;
    let t = &mut timers[i];
    t.next = Some(due + t.period);
    Some((Time(due), (t.make)()))
}

/// Under sim time with [`Driver::sim_clock_at`]: how long (system clock, ns) an input is held
/// after its publication before it is handled, so that inputs published earlier on other topics
/// (DDS keeps no order across topics) are handled first. Sim time drives bag replays and
/// simulators, not the robot, so 20 ms of latency costs nothing there and makes a live run
/// under `/clock` decide as `replay` of the same bag does.
pub const SIM_REORDER_WINDOW_NS: i64 = 20_000_000;

/// Inputs held for [`SIM_REORDER_WINDOW_NS`], ordered by publication.
struct Reorder<I> {
    /// (key: source timestamp, or the arrival time when later or absent; arrival order) → input.
    held: std::collections::BTreeMap<(i64, u64), I>,
    seq: u64,
    /// Sim time of the last input or tick handled (inputs never go back in time).
    last: i64,
}

impl<I> Default for Reorder<I> {
    fn default() -> Self {
        Self {
            held: std::collections::BTreeMap::new(),
            seq: 0,
            last: i64::MIN,
        }
    }
}

impl<I> Reorder<I> {
    fn hold(&mut self, input: I, source_ns: Option<i64>) {
        let arrived = crate::time::wall_ns();
        // a publisher whose clock runs ahead must not hold its messages longer than the window
        let key = source_ns.map_or(arrived, |s| s.min(arrived));
        self.held.insert((key, self.seq), input);
        self.seq += 1;
    }
    /// The oldest input published at or before `horizon`, with its key.
    fn next_before(&mut self, horizon: i64) -> Option<(i64, I)> {
        let e = self.held.first_entry()?;
        (e.key().0 <= horizon).then(|| {
            let ((key, _), input) = e.remove_entry();
            (key, input)
        })
    }
    /// The time to handle an input published at sim time `t`: not before the last one handled
    /// (it arrived later than the window), unless the clock went back by more than a second (a
    /// bag restarted: the timers restart too).
    fn time(&self, t: i64) -> i64 {
        if t < self.last && self.last - t <= 1_000_000_000 {
            self.last
        } else {
            t
        }
    }
    fn handled(&mut self, t: i64) {
        self.last = t;
    }
}

/// Collects the input sources of a core, then runs it.
pub struct Driver<I: Send + 'static> {
    tx: async_channel::Sender<I>,
    rx: async_channel::Receiver<I>,
    /// Subscriptions' inputs with their DDS source timestamps (ns, publisher's system clock).
    stamped_tx: async_channel::Sender<(I, Option<i64>)>,
    stamped_rx: async_channel::Receiver<(I, Option<i64>)>,
    /// `/clock` of the sim-time timers (`None`: no sim-time timer).
    sim: Option<Arc<AtomicI64>>,
    /// Sim-time timers, run by the driver loop itself (not as tasks) so that every tick due by
    /// the time an input is handled is handled first, as replay orders them.
    sim_timers: Vec<SimTimer<I>>,
    /// Applies `/clock` samples already received (see [`Driver::sim_clock_sync`]).
    sim_sync: Option<Box<dyn Fn() + Send>>,
    /// The `/clock` value current at a source timestamp (see [`Driver::sim_clock_at`]).
    sim_at: Option<Box<dyn Fn(i64) -> Option<i64> + Send>>,
    tasks: Vec<std::pin::Pin<Box<dyn std::future::Future<Output = ()> + Send>>>,
}

impl<I: Send + 'static> Default for Driver<I> {
    fn default() -> Self {
        Self::new()
    }
}

impl<I: Send + 'static> Driver<I> {
    /// No sources yet.
    pub fn new() -> Self {
        let (tx, rx) = async_channel::bounded(1024);
        let (stamped_tx, stamped_rx) = async_channel::bounded(1024);
        Self {
            tx,
            rx,
            stamped_tx,
            stamped_rx,
            sim: None,
            sim_timers: Vec::new(),
            sim_sync: None,
            sim_at: None,
            tasks: Vec::new(),
        }
    }

    /// Feed every well-formed message of `sub` through `map` (None: ignore it).
    pub fn subscribe<M>(
        &mut self,
        sub: Subscription<M>,
        mut map: impl FnMut(M) -> Option<I> + Send + 'static,
    ) where
        M: ste_msgs::RosMessage,
    {
        let tx = self.stamped_tx.clone();
        self.tasks.push(Box::pin(async move {
            loop {
                let (m, src) = sub.next_stamped().await;
                if let Some(input) = map(m)
                    && tx.send((input, src)).await.is_err()
                {
                    return;
                }
            }
        }));
    }

    /// A periodic tick on the system clock: `make()` is the core's tick input.
    pub fn timer(&mut self, period: Duration, make: impl Fn() -> I + Send + 'static) {
        let tx = self.tx.clone();
        self.tasks.push(Box::pin(async move {
            let mut t = smol::Timer::interval(period);
            loop {
                futures::StreamExt::next(&mut t).await;
                if tx.send(make()).await.is_err() {
                    return;
                }
            }
        }));
    }

    /// A periodic tick on sim time (`/clock`, read from `sim_ns`): ticks are due every `period`
    /// from the first clock value the driver sees, each handled at its due time (`now` = the due
    /// time), as replay synthesises them. The driver checks the clock every millisecond and
    /// before each input: an input handled at sim time `now` comes after every tick due before
    /// `now`, and before a tick due at `now`. Without inputs, a tick fires once the clock has
    /// been past its due time for one check (1 ms), so that a message published just before a
    /// later clock sample still comes first. A clock that jumps back restarts the schedule.
    pub fn sim_timer(
        &mut self,
        period: Duration,
        sim_ns: Arc<AtomicI64>,
        make: impl Fn() -> I + Send + 'static,
    ) {
        self.sim = Some(sim_ns);
        self.sim_timers.push(SimTimer {
            period: i64::try_from(period.as_nanos()).unwrap_or(i64::MAX).max(1),
            next: None,
            make: Box::new(make),
        });
    }

    /// Under sim time: `sync()` applies the `/clock` samples already received; the driver calls
    /// it before it reads the clock for an input, so that an input that arrived after a `/clock`
    /// sample is handled at that sample's time or later (`RosNode::sim_clock_sync`).
    pub fn sim_clock_sync(&mut self, sync: impl Fn() + Send + 'static) {
        self.sim_sync = Some(Box::new(sync));
    }

    /// Under sim time: `at(source_ns)` is the `/clock` value that was current when a message
    /// with that DDS source timestamp was published (`RosNode::sim_clock_at`). With it, each
    /// subscribed input is handled at the sim time of its publication, and inputs and ticks
    /// are handled in that order after [`SIM_REORDER_WINDOW`], whatever order DDS delivered
    /// them in (it keeps none across topics).
    pub fn sim_clock_at(&mut self, at: impl Fn(i64) -> Option<i64> + Send + 'static) {
        self.sim_at = Some(Box::new(at));
    }

    /// A sender for other sources (e.g. a thread polling an iceoryx2 receiver).
    pub fn sender(&self) -> async_channel::Sender<I> {
        self.tx.clone()
    }

    /// Run `core` until `shutdown`: each input is handled at `clock()` and its output given to
    /// `sink`. On shutdown, `on_shutdown(core, now_ns)` may return a last output, which also goes
    /// to `sink`. (See [`Driver::run_core`] for a sink that also sees the core and the time.)
    pub fn run<C, S>(
        self,
        core: &mut C,
        clock: impl Fn() -> i64,
        mut sink: S,
        shutdown: &Shutdown,
        on_shutdown: impl FnOnce(&mut C, i64) -> Option<C::Output>,
    ) where
        C: Core<Input = I>,
        S: FnMut(C::Output),
    {
        self.run_core(
            core,
            clock,
            |_, _, out| sink(out),
            shutdown,
            |c, now| on_shutdown(c, now.nanos()),
        );
    }

    /// Run `core` until `shutdown`: each input is handled at `clock()` (a sim-time tick at its
    /// due time) and `sink(core, now, output)` gets its output. With sim-time timers, an input
    /// that arrives before the first `/clock` waits for it (a core cannot judge ages at time 0),
    /// and the ticks due by `now` are handled before the input; with [`Driver::sim_clock_at`]
    /// too, inputs are timed and ordered by their publication (see there). On shutdown,
    /// `on_shutdown(core, now)` may return a last output (the gate's zero command), which also
    /// goes to `sink`.
    pub fn run_core<C, S>(
        self,
        core: &mut C,
        clock: impl Fn() -> i64,
        mut sink: S,
        shutdown: &Shutdown,
        on_shutdown: impl FnOnce(&mut C, Time) -> Option<C::Output>,
    ) where
        C: Core<Input = I>,
        S: FnMut(&mut C, Time, C::Output),
    {
        let Driver {
            tx,
            rx,
            stamped_tx,
            stamped_rx,
            sim,
            mut sim_timers,
            sim_sync,
            sim_at,
            tasks,
        } = self;
        let sync = || {
            if let Some(f) = &sim_sync {
                f();
            }
        };
        drop(tx);
        drop(stamped_tx);
        // one stream of (input, source timestamp); it ends when every sender is gone
        let mut inputs = Box::pin(futures::stream::select(
            futures::StreamExt::map(rx, |i| (i, None)),
            stamped_rx,
        ));
        let ex = smol::Executor::new();
        let handles: Vec<_> = tasks.into_iter().map(|t| ex.spawn(t)).collect();
        // ticks due before `now`; returns the due time of the last one handled
        let mut fire = |core: &mut C, sink: &mut S, now: i64| {
            let mut last = None;
            while let Some((due, input)) = next_due(&mut sim_timers, now) {
                let out = core.handle(due, input);
                sink(core, due, out);
                last = Some(due.0);
            }
            last
        };
        match (&sim, sim_at) {
            (Some(sim), Some(at)) => smol::block_on(ex.run(async {
                let mut held = Reorder::default();
                loop {
                    futures::select_biased! {
                        () = shutdown.wait().fuse() => break,
                        e = futures::StreamExt::next(&mut inputs).fuse() => match e {
                            Some((input, src)) => held.hold(input, src),
                            None => break,
                        },
                        _ = smol::Timer::after(Duration::from_millis(1)).fuse() => {}
                    }
                    // whatever else is queued already
                    while let Some(Some((input, src))) =
                        futures::StreamExt::next(&mut inputs).now_or_never()
                    {
                        held.hold(input, src);
                    }
                    sync();
                    if sim.load(Ordering::Relaxed) <= 0 {
                        continue; // nothing before the first /clock
                    }
                    let horizon = crate::time::wall_ns() - SIM_REORDER_WINDOW_NS;
                    while let Some((key, input)) = held.next_before(horizon) {
                        let now = held.time(at(key).unwrap_or_else(&clock));
                        if let Some(d) = fire(core, &mut sink, now) {
                            held.handled(d);
                        }
                        let out = core.handle(Time(now), input);
                        sink(core, Time(now), out);
                        held.handled(now);
                    }
                    // every input published before the horizon is in: ticks due before the
                    // clock of that moment come next
                    if let Some(h) = at(horizon)
                        && let Some(d) = fire(core, &mut sink, h)
                    {
                        held.handled(d);
                    }
                }
            })),
            _ => smol::block_on(ex.run(async {
                let mut stopping = false;
                let mut polled = 0i64;
                while !stopping {
                    let poll = async {
                        if sim.is_some() {
                            smol::Timer::after(Duration::from_millis(1)).await;
                        } else {
                            futures::future::pending::<()>().await;
                        }
                    };
                    futures::select_biased! {
                        () = shutdown.wait().fuse() => break,
                        () = poll.fuse() => {
                            // Ticks due before the clock of the previous poll (at least 1 ms
                            // ago): a message published before that clock sample has been
                            // forwarded by then, and comes first, as in replay.
                            fire(core, &mut sink, polled);
                            sync();
                            polled = clock();
                        }
                        e = futures::StreamExt::next(&mut inputs).fuse() => match e {
                            Some((input, _)) => {
                                if let Some(s) = &sim {
                                    sync();
                                    while s.load(Ordering::Relaxed) <= 0 {
                                        futures::select_biased! {
                                            () = shutdown.wait().fuse() => { stopping = true; break; }
                                            _ = smol::Timer::after(Duration::from_millis(1)).fuse() => sync(),
                                        }
                                    }
                                    if stopping {
                                        break;
                                    }
                                }
                                sync();
                                let now = clock();
                                fire(core, &mut sink, now);
                                let out = core.handle(Time(now), input);
                                sink(core, Time(now), out);
                            }
                            None => break,
                        },
                    }
                }
            })),
        }
        drop(handles);
        let now = Time(clock());
        if let Some(out) = on_shutdown(core, now) {
            sink(core, now, out);
        }
    }
}
