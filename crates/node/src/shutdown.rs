//! SIGINT / SIGTERM: [`Shutdown::install`] starts a thread that turns the first signal into a
//! request that [`crate::driver::Driver::run`] sees, so the core's shutdown hook (the gate's
//! zero command) runs before the process exits. A second signal exits at once (status 130).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use signal_hook::consts::{SIGINT, SIGTERM};

/// A shutdown request, from a signal or from code.
#[derive(Clone)]
pub struct Shutdown {
    flag: Arc<AtomicBool>,
    tx: async_channel::Sender<()>,
    rx: async_channel::Receiver<()>,
}

impl Default for Shutdown {
    fn default() -> Self {
        Self::new()
    }
}

impl Shutdown {
    /// A request nobody has made yet (no signal handler).
    pub fn new() -> Self {
        let (tx, rx) = async_channel::bounded(1);
        Self {
            flag: Arc::new(AtomicBool::new(false)),
            tx,
            rx,
        }
    }

    /// Handle SIGINT and SIGTERM.
    pub fn install() -> std::io::Result<Self> {
        let me = Self::new();
        let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])?;
        let m = me.clone();
        std::thread::Builder::new()
            .name("ste-node-signals".into())
            .spawn(move || {
                for sig in signals.forever() {
                    if m.requested() {
                        std::process::exit(128 + sig);
                    }
                    tracing::info!(signal = sig, "shutdown requested");
                    m.request();
                }
            })?;
        Ok(me)
    }

    /// Ask for shutdown.
    pub fn request(&self) {
        self.flag.store(true, Ordering::SeqCst);
        let _ = self.tx.try_send(());
    }

    /// Was shutdown asked for?
    pub fn requested(&self) -> bool {
        self.flag.load(Ordering::SeqCst)
    }

    /// Wait until shutdown is asked for.
    pub async fn wait(&self) {
        if self.requested() {
            return;
        }
        let _ = self.rx.recv().await;
        let _ = self.tx.try_send(()); // let other waiters see it too
    }
}
