//! The schedule clock: device time, shared by every server of the rig, and
//! the pacer that walks one stream through it (which samples are due, the
//! disconnect fault, the end of the schedule).
//!
//! Device time follows the host's clock (times `speed`) but never runs more
//! than a small slack ahead of the slowest stream that is serving a client:
//! each stream publishes, in its [`Lane`], the device time up to which its
//! samples are written. A stream whose client reads slowly (TCP's flow
//! control holds its writes) or whose samples take long to make (a debug
//! build on a busy machine) holds the clock back, so the other streams wait
//! for it rather than run ahead, and once it is through, every stream
//! catches up with the host's clock as fast as its client takes the samples.
//! No sample is ever skipped for being late: the samples are the same, only
//! sent later.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::Instant;

use tokio::sync::watch;

use super::TICK;
use crate::sim::faults::Faults;

/// The rig's streams, one lane each in the [`Clock`].
pub(super) const LANES: usize = 2;
/// The tunnel's lane.
pub(super) const TUNNEL_LANE: usize = 0;
/// The load cell's lane.
pub(super) const LOADCELL_LANE: usize = 1;

/// Host time by which device time may run ahead of the slowest serving
/// stream (times `speed`; at least [`MIN_SLACK_S`] of device time).
const SLACK_HOST_S: f64 = 0.1;
/// The least slack, device s: room for a few gauge frames (10 ms each).
const MIN_SLACK_S: f64 = 0.05;

/// The device clock shared by the servers.
#[derive(Debug)]
pub(super) struct Clock {
    pub(super) anchor: OnceLock<Instant>,
    pub(super) speed: f64,
    /// Per stream: the device time its samples are written up to, as `f64`
    /// bits (the order of non-negative `f64` is that of their bits);
    /// infinity while it serves nobody.
    lanes: [AtomicU64; LANES],
    /// How far device time may run ahead of the slowest lane, s.
    slack_s: f64,
}

impl Clock {
    /// A clock not yet anchored, no stream serving.
    pub(super) fn new(speed: f64) -> Clock {
        Clock {
            anchor: OnceLock::new(),
            speed,
            lanes: std::array::from_fn(|_| AtomicU64::new(f64::INFINITY.to_bits())),
            slack_s: (SLACK_HOST_S * speed).max(MIN_SLACK_S),
        }
    }
    pub(super) fn anchor_now(&self) {
        let _ = self.anchor.set(Instant::now());
    }
    /// Device seconds since the anchor by the host's clock (0 before it).
    pub(super) fn host_device_s(&self) -> f64 {
        self.anchor.get().map_or(0.0, |a| a.elapsed().as_secs_f64() * self.speed)
    }
    /// Device seconds: the host's, but at most the slack ahead of the slowest
    /// serving stream.
    pub(super) fn device_s(&self) -> f64 {
        let slowest = self
            .lanes
            .iter()
            .map(|l| f64::from_bits(l.load(Ordering::Acquire)))
            .fold(f64::INFINITY, f64::min);
        self.host_device_s().min(slowest + self.slack_s)
    }
    /// Stream `lane` has written its samples up to device time `t_s`
    /// (infinity: it serves nobody).
    fn set_lane(&self, lane: usize, t_s: f64) {
        self.lanes[lane].store(t_s.max(0.0).to_bits(), Ordering::Release);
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
    /// The stream's lane in the clock.
    pub(super) lane: usize,
}

impl Pacer {
    pub(super) fn new(
        lane: usize,
        rate: f64,
        unit: u64,
        duration_s: f64,
        faults: &Faults,
        speed: f64,
    ) -> Pacer {
        Pacer {
            next: 0,
            end: (duration_s * rate).ceil() as u64,
            rate,
            unit,
            // 20 ms of wall time a write, bounded so a huge speed cannot make huge buffers.
            max_chunk: ((rate * speed * 0.02) as u64).clamp(unit * 4, 50_000),
            disconnect_seq: faults.disconnect_at_s.map(|t| (t * rate) as u64),
            offline_s: faults.disconnect_for_s,
            lane,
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

/// One stream's place in the [`Clock`]: where it has written up to while
/// it serves a client; nowhere (it holds nobody back) while it waits for
/// one, is offline, or is done (also when dropped).
pub(super) struct Lane {
    shared: Arc<super::Shared>,
    i: usize,
}

impl Lane {
    /// Lane `i` of the rig's clock, idle.
    pub(super) fn new(shared: Arc<super::Shared>, i: usize) -> Lane {
        let lane = Lane { shared, i };
        lane.idle();
        lane
    }
    /// Written up to sample `next` at `rate` (the samples before it are sent).
    pub(super) fn at(&self, next: u64, rate: f64) {
        self.set(next as f64 / rate);
    }
    /// Serving nobody: holds nobody back.
    pub(super) fn idle(&self) {
        self.set(f64::INFINITY);
    }
    fn set(&self, t_s: f64) {
        self.shared.clock.set_lane(self.i, t_s);
    }
}

impl Drop for Lane {
    fn drop(&mut self) {
        self.idle();
    }
}

/// Sleep one tick; false if the rig is shutting down.
pub(super) async fn tick(shutdown: &mut watch::Receiver<bool>) -> bool {
    tokio::select! {
        _ = tokio::time::sleep(TICK) => !*shutdown.borrow(),
        _ = shutdown.changed() => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn device_time_waits_for_the_slowest_serving_stream() {
        let c = Clock::new(20.0);
        assert_eq!(c.device_s(), 0.0, "not anchored yet");
        // Anchored 10 host seconds ago: 200 device seconds by the host's clock.
        let ago = Instant::now().checked_sub(Duration::from_secs(10)).unwrap();
        c.anchor.set(ago).unwrap();
        let slack = c.slack_s;
        assert_eq!(slack, 2.0, "0.1 host s at speed 20");
        assert!(c.device_s() >= 200.0, "nobody serving: the host's clock");
        c.set_lane(TUNNEL_LANE, 50.0);
        assert_eq!(c.device_s(), 50.0 + slack);
        c.set_lane(LOADCELL_LANE, 30.0);
        assert_eq!(c.device_s(), 30.0 + slack, "the slowest holds it back");
        // Ahead of the host's clock, a lane holds nothing back.
        c.set_lane(LOADCELL_LANE, 1e6);
        c.set_lane(TUNNEL_LANE, f64::INFINITY);
        let t = c.device_s();
        assert!((200.0..201.0).contains(&t), "{t}");
        // Its samples due are those of the capped clock: 30 s + slack of 1 kHz.
        c.set_lane(LOADCELL_LANE, 30.0);
        assert_eq!(c.seq_due(1000.0), 32_000);
        c.set_lane(LOADCELL_LANE, f64::INFINITY);
        assert!(c.device_s() >= 200.0, "everyone idle: the host's clock");
        // At speed 1 the slack is at least a few gauge frames.
        assert_eq!(Clock::new(0.1).slack_s, MIN_SLACK_S);
    }
}
