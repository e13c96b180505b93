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

/// Sender and receiver of sim-time ticks, each with its due time.
type TickChannel<I> = (
    async_channel::Sender<(Time, I)>,
    async_channel::Receiver<(Time, I)>,
);

/// Collects the input sources of a core, then runs it.
pub struct Driver<I: Send + 'static> {
    tx: async_channel::Sender<I>,
    rx: async_channel::Receiver<I>,
    /// Sim-time ticks with their due times (handled before other inputs when both are ready).
    ticks: TickChannel<I>,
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
            ticks: async_channel::bounded(1024),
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

    /// A periodic tick on sim time (`/clock`, read from `sim_ns`, checked every millisecond):
    /// ticks are due every `period` from the first clock value, each handled at its due time,
    /// as replay synthesises them. A clock that jumps back restarts the schedule.
    pub fn sim_timer(
        &mut self,
        period: Duration,
        sim_ns: Arc<AtomicI64>,
        make: impl Fn() -> I + Send + 'static,
    ) {
        let tx = self.ticks.0.clone();
        let p = i64::try_from(period.as_nanos()).unwrap_or(i64::MAX).max(1);
        self.tasks.push(Box::pin(async move {
            let mut next: Option<i64> = None;
            let mut poll = smol::Timer::interval(Duration::from_millis(1));
            loop {
                futures::StreamExt::next(&mut poll).await;
                let now = sim_ns.load(Ordering::Relaxed);
                if now <= 0 {
                    continue; // no /clock yet
                }
                let due = next.get_or_insert(now + p);
                if now < *due - p {
                    *due = now + p; // the clock went back (a bag restarted)
                }
                while *due <= now {
                    if tx.send((Time(*due), make())).await.is_err() {
                        return;
                    }
                    *due += p;
                }
            }
        }));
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
    /// due time) and `sink(core, now, output)` gets its output. On shutdown,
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
            ticks: (ttx, trx),
            tasks,
        } = self;
        drop(tx);
        drop(ttx);
        let ex = smol::Executor::new();
        let handles: Vec<_> = tasks.into_iter().map(|t| ex.spawn(t)).collect();
        smol::block_on(ex.run(async {
            let mut ticks_open = true;
            loop {
                let tick = async {
                    if ticks_open {
                        trx.recv().await.ok()
                    } else {
                        futures::future::pending().await
                    }
                };
                futures::select_biased! {
                    () = shutdown.wait().fuse() => break,
                    t = tick.fuse() => match t {
                        Some((now, input)) => {
                            let out = core.handle(now, input);
                            sink(core, now, out);
                        }
                        None => ticks_open = false,
                    },
                    e = rx.recv().fuse() => match e {
                        Ok(input) => {
                            let now = Time(clock());
                            let out = core.handle(now, input);
                            sink(core, now, out);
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
