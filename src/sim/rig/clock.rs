//! The schedule clock: device time, shared by every server of the rig, and
//! the pacer that walks one stream through it (which samples are due, the
//! disconnect fault, the end of the schedule).

use std::sync::OnceLock;
use std::time::Instant;

use tokio::sync::watch;

use super::TICK;
use crate::sim::faults::Faults;

/// The device clock shared by the servers.
#[derive(Debug)]
pub(super) struct Clock {
    pub(super) anchor: OnceLock<Instant>,
    pub(super) speed: f64,
}

impl Clock {
    pub(super) fn anchor_now(&self) {
        let _ = self.anchor.set(Instant::now());
    }
    /// Device seconds since the anchor (0 before it).
    pub(super) fn device_s(&self) -> f64 {
        self.anchor.get().map_or(0.0, |a| a.elapsed().as_secs_f64() * self.speed)
    }
    /// The first sequence number not yet due at `rate`.
    pub(super) fn seq_due(&self, rate: f64) -> u64 {
        (self.device_s() * rate).floor() as u64
    }
}

/// Walks a stream through device time: which samples are due, the
/// disconnect fault, the end of the schedule.
pub(super) struct Pacer {
    pub(super) next: u64,
    pub(super) end: u64,
    pub(super) rate: f64,
    pub(super) unit: u64,
    pub(super) max_chunk: u64,
    pub(super) disconnect_seq: Option<u64>,
    pub(super) offline_s: f64,
}

impl Pacer {
    pub(super) fn new(rate: f64, unit: u64, duration_s: f64, faults: &Faults, speed: f64) -> Pacer {
        Pacer {
            next: 0,
            end: (duration_s * rate).ceil() as u64,
            rate,
            unit,
            // 20 ms of wall time a write, bounded so a huge speed cannot make huge buffers.
            max_chunk: ((rate * speed * 0.02) as u64).clamp(unit * 4, 50_000),
            disconnect_seq: faults.disconnect_at_s.map(|t| (t * rate) as u64),
            offline_s: faults.disconnect_for_s,
        }
    }

    /// Samples due now, cut at the disconnect and whole units (the last unit of
    /// the schedule may be short).
    pub(super) fn due(&self, clock: &Clock) -> std::ops::Range<u64> {
        let mut to = clock.seq_due(self.rate).min(self.end).min(self.next + self.max_chunk);
        if let Some(d) = self.disconnect_seq
            && self.next < d
        {
            to = to.min(d);
        }
        if to < self.end && self.disconnect_seq != Some(to) {
            let whole = (to - self.next) / self.unit * self.unit;
            to = self.next + whole;
        }
        self.next..to.max(self.next)
    }

    /// True when the disconnect is due (all samples before it sent).
    pub(super) fn disconnect_now(&self) -> bool {
        self.disconnect_seq == Some(self.next)
    }

    pub(super) fn done(&self) -> bool {
        self.next >= self.end
    }
}

/// Sleep one tick; false if the rig is shutting down.
pub(super) async fn tick(shutdown: &mut watch::Receiver<bool>) -> bool {
    tokio::select! {
        _ = tokio::time::sleep(TICK) => !*shutdown.borrow(),
        _ = shutdown.changed() => false,
    }
}
