//! The live driver of a clock-injected core (DESIGN.md §2, STYLE.md §4).
//!
//! A [`Core`] is a plain struct: `handle(now, input) -> outputs`, no I/O, no clock. The same core
//! runs live (this driver: inputs from subscriptions, timers and other sources, `now` from the
//! node's clock, `/clock` under `use_sim_time`) and in replay (the bag driver: `now` is the log
//! time, ticks synthesised). Outputs go to a sink closure that publishes them.

use std::time::Duration;

use futures::FutureExt;

use crate::dds::Subscription;
use crate::shutdown::Shutdown;

/// A clock-injected node core.
pub trait Core {
    /// One input event (messages, timer ticks, liveness reports).
    type Input: Send + 'static;
    /// What one event produces.
    type Output;
    /// Handle one event at time `now_ns` (nanoseconds on the driving clock).
    fn handle(&mut self, now_ns: i64, input: Self::Input) -> Self::Output;
}

/// Collects the input sources of a core, then runs it.
pub struct Driver<I: Send + 'static> {
    tx: async_channel::Sender<I>,
    rx: async_channel::Receiver<I>,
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
                if let Some(i) = map(m)
                    && tx.send(i).await.is_err()
                {
                    return;
                }
            }
        }));
    }

    /// A periodic tick: `make()` is the core's tick input.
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

    /// A sender for other sources (e.g. a thread polling an iceoryx2 receiver).
    pub fn sender(&self) -> async_channel::Sender<I> {
        self.tx.clone()
    }

    /// Run `core` until `shutdown`: each input is handled at `clock()` and its output given to
    /// `sink`. On shutdown, `on_shutdown(core, now)` may return a last output (the gate's zero
    /// command), which also goes to `sink` before `run` returns.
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
        let Driver { tx, rx, tasks } = self;
        drop(tx);
        let ex = smol::Executor::new();
        let handles: Vec<_> = tasks.into_iter().map(|t| ex.spawn(t)).collect();
        smol::block_on(ex.run(async {
            loop {
                futures::select! {
                    () = shutdown.wait().fuse() => break,
                    i = rx.recv().fuse() => match i {
                        Ok(i) => { let out = core.handle(clock(), i); sink(out); }
                        Err(_) => break,
                    },
                }
            }
        }));
        drop(handles);
        if let Some(out) = on_shutdown(core, clock()) {
            sink(out);
        }
    }
}
