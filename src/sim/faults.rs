//! Faults the virtual instruments inject on request, and the tally of what
//! they injected, so tests can hold the daemon's counts against the truth.
//!
//! - lost samples: a frame, line or record is not sent; the next one's
//!   sequence number jumps by the samples lost.
//! - corrupted: a frame with a wrong CRC, a tunnel line whose `*HH` no longer
//!   matches, a gauge or ATI line that no longer parses, a truncated datagram.
//! - disconnect: at a device time the instrument drops the connection (TCP)
//!   or falls silent (UDP, serial) for a while; samples of that interval are
//!   lost and the sequence numbers jump when it comes back.

use std::sync::atomic::{AtomicU64, Ordering};

use super::rng::Rng;

/// Why a [`Faults`] setting is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FaultsError {
    /// A rate outside [0, 1].
    #[error("{name} {p} is not a probability in [0, 1]")]
    NotProbability {
        /// `drop rate` or `corrupt rate`.
        name: &'static str,
        /// The rate given.
        p: f64,
    },
    /// Drop and corrupt rates that add up to more than 1.
    #[error("drop rate + corrupt rate exceeds 1")]
    RatesOver1,
    /// A negative or non-finite disconnect time.
    #[error("disconnect time {0} s must be >= 0")]
    DisconnectAt(f64),
    /// A negative or non-finite disconnect duration.
    #[error("disconnect duration must be >= 0")]
    DisconnectFor,
}

/// What to inject into one stream.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Faults {
    /// Probability that a frame / line / record is lost.
    pub drop_rate: f64,
    /// Probability that a frame / line / record is corrupted.
    pub corrupt_rate: f64,
    /// Device time of a disconnect, s.
    pub disconnect_at_s: Option<f64>,
    /// How long the instrument stays away, device s (0 = reconnect at once).
    pub disconnect_for_s: f64,
}

impl Faults {
    /// No faults.
    pub fn none() -> Faults {
        Faults::default()
    }

    /// Check the rates are probabilities and the times finite.
    pub fn validate(&self) -> Result<(), FaultsError> {
        for (name, p) in [("drop rate", self.drop_rate), ("corrupt rate", self.corrupt_rate)] {
            if !(0.0..=1.0).contains(&p) {
                return Err(FaultsError::NotProbability { name, p });
            }
        }
        if self.drop_rate + self.corrupt_rate > 1.0 {
            return Err(FaultsError::RatesOver1);
        }
        if let Some(t) = self.disconnect_at_s
            && !(t.is_finite() && t >= 0.0)
        {
            return Err(FaultsError::DisconnectAt(t));
        }
        if !(self.disconnect_for_s.is_finite() && self.disconnect_for_s >= 0.0) {
            return Err(FaultsError::DisconnectFor);
        }
        Ok(())
    }
}

/// The tally of one stream (shared with the handle; atomics, no locks).
#[derive(Debug, Default)]
pub(super) struct FaultTally {
    pub samples_sent: AtomicU64,
    pub samples_dropped: AtomicU64,
    pub units_dropped: AtomicU64,
    pub units_corrupted: AtomicU64,
    pub samples_corrupted: AtomicU64,
    pub disconnects: AtomicU64,
    pub samples_lost_offline: AtomicU64,
    pub connections: AtomicU64,
}

/// A snapshot of the rig's tally of the faults it did to one stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FaultCounts {
    /// Samples delivered intact or corrupted (everything put on the wire).
    pub samples_sent: u64,
    /// Samples withheld by the drop fault.
    pub samples_dropped: u64,
    /// Frames / lines / records withheld.
    pub units_dropped: u64,
    /// Frames / lines / records corrupted.
    pub units_corrupted: u64,
    /// Samples inside the corrupted units.
    pub samples_corrupted: u64,
    /// Disconnects injected.
    pub disconnects: u64,
    /// Samples the device made while disconnected (never sent).
    pub samples_lost_offline: u64,
    /// Client connections (or stream starts) served.
    pub connections: u64,
}

impl FaultTally {
    pub(crate) fn add(c: &AtomicU64, n: u64) {
        c.fetch_add(n, Ordering::Relaxed);
    }

    /// A snapshot.
    pub(super) fn counts(&self) -> FaultCounts {
        let g = |a: &AtomicU64| a.load(Ordering::Relaxed);
        FaultCounts {
            samples_sent: g(&self.samples_sent),
            samples_dropped: g(&self.samples_dropped),
            units_dropped: g(&self.units_dropped),
            units_corrupted: g(&self.units_corrupted),
            samples_corrupted: g(&self.samples_corrupted),
            disconnects: g(&self.disconnects),
            samples_lost_offline: g(&self.samples_lost_offline),
            connections: g(&self.connections),
        }
    }
}

/// The fate of one frame / line / record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Fate {
    Send,
    Drop,
    Corrupt,
}

/// Decides fates with its own seeded generator and keeps the tally.
#[derive(Debug)]
pub(super) struct Injector {
    pub faults: Faults,
    rng: Rng,
}

impl Injector {
    pub(super) fn new(faults: Faults, seed: u64) -> Injector {
        Injector { faults, rng: Rng::derive(seed, 0x6661_756c) }
    }

    /// The fate of the next unit of `samples` samples, tallied.
    pub(super) fn fate(&mut self, samples: u64, tally: &FaultTally) -> Fate {
        let u = self.rng.uniform();
        if u < self.faults.drop_rate {
            FaultTally::add(&tally.units_dropped, 1);
            FaultTally::add(&tally.samples_dropped, samples);
            Fate::Drop
        } else if u < self.faults.drop_rate + self.faults.corrupt_rate {
            FaultTally::add(&tally.units_corrupted, 1);
            FaultTally::add(&tally.samples_corrupted, samples);
            FaultTally::add(&tally.samples_sent, samples);
            Fate::Corrupt
        } else {
            FaultTally::add(&tally.samples_sent, samples);
            Fate::Send
        }
    }
}
