//! Stopping a run cleanly (mini-redis style).
//!
//! One broadcast channel carries "stop now" to every task of the daemon.
//! It is sent when `--duration` has passed, on SIGINT, SIGTERM, SIGHUP or
//! SIGQUIT, when a replay reaches its end, or when a stream fails for good
//! (an instrument that never sends included). Each stream
//! task then releases what its reorder window holds, reports open
//! saturation episodes, sends its last batch and ends; the recorder drains
//! its queue, writes the `stop` event and syncs the files.

use std::sync::{Arc, Mutex};

use tokio::sync::broadcast;

/// Listens for the stop signal.
#[derive(Debug)]
pub(super) struct Shutdown {
    is_shutdown: bool,
    notify: broadcast::Receiver<()>,
}

impl Shutdown {
    /// A listener on a stop channel.
    pub(super) fn new(notify: broadcast::Receiver<()>) -> Shutdown {
        Shutdown { is_shutdown: false, notify }
    }

    /// Wait for the stop signal (returns at once if already received).
    pub(super) async fn recv(&mut self) {
        if self.is_shutdown {
            return;
        }
        let _ = self.notify.recv().await;
        self.is_shutdown = true;
    }
}

/// Sends the stop signal and remembers the first reason given.
#[derive(Debug, Clone)]
pub(super) struct Trigger {
    tx: broadcast::Sender<()>,
    reason: Arc<Mutex<Option<String>>>,
}

impl Default for Trigger {
    fn default() -> Self {
        Trigger::new()
    }
}

impl Trigger {
    /// A new stop channel.
    pub(super) fn new() -> Trigger {
        let (tx, _) = broadcast::channel(4);
        Trigger { tx, reason: Arc::new(Mutex::new(None)) }
    }

    /// A listener.
    pub(super) fn subscribe(&self) -> Shutdown {
        Shutdown::new(self.tx.subscribe())
    }

    /// Ask every task to stop; the first reason is kept.
    pub(super) fn stop(&self, reason: &str) {
        let mut r = self.reason.lock().unwrap_or_else(|e| e.into_inner());
        if r.is_none() {
            *r = Some(reason.to_owned());
        }
        let _ = self.tx.send(());
    }

    /// Why the run stopped, once it has.
    pub(super) fn reason(&self) -> Option<String> {
        self.reason.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }
}
