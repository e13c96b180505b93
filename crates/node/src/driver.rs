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

/// Collects the input sources of a core, then runs it.
pub struct Driver<I: Send + 'static> {
    tx: async_channel::Sender<I>,
    rx: async_channel::Receiver<I>,
    /// `/clock` of the sim-time timers (`None`: no sim-time timer).
    sim: Option<Arc<AtomicI64>>,
    /// Sim-time timers, run by the driver loop itself (not as tasks) so that every tick due by
    /// the time an input is handled is handled first, as replay orders them.
    sim_timers: Vec<SimTimer<I>>,
    /// Applies `/clock` samples already received (see [`Driver::sim_clock_sync`]).
    sim_sync: Option<Box<dyn Fn() + Send>>,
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
        Self {
            tx,
            rx,
            sim: None,
            sim_timers: Vec::new(),
            sim_sync: None,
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
        let tx = self.tx.clone();
        self.tasks.push(Box::pin(async move {
            loop {
                let m = sub.next().await;
                if let Some(input) = map(m)
                    && tx.send(input).await.is_err()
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
    /// and the ticks due by `now` are handled before the input. On shutdown,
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
            sim,
            mut sim_timers,
            sim_sync,
            tasks,
        } = self;
        let sync = || {
            if let Some(f) = &sim_sync {
                f();
            }
        };
        drop(tx);
        let ex = smol::Executor::new();
        let handles: Vec<_> = tasks.into_iter().map(|t| ex.spawn(t)).collect();
        let mut fire = |core: &mut C, sink: &mut S, now: i64| {
            while let Some((due, input)) = next_due(&mut sim_timers, now) {
                let out = core.handle(due, input);
                sink(core, due, out);
            }
        };
        smol::block_on(ex.run(async {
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
                        // Ticks due before the clock of the previous poll (at least 1 ms ago):
                        // a message published before that clock sample has been forwarded by
                        // then, and comes first, as in replay.
                        fire(core, &mut sink, polled);
                        sync();
                        polled = clock();
                    }
                    e = rx.recv().fuse() => match e {
                        Ok(input) => {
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
                        Err(_) => break,
                    },
                }
            }
        }));
        drop(handles);
        let now = Time(clock());
        if let Some(out) = on_shutdown(core, now) {
            sink(core, now, out);
        }
    }
}
