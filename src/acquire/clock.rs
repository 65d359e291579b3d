//! The run's one clock (docs/contracts.md §2.5).
//!
//! A sample's time is *not* when the host happened to read it (that jitters
//! with buffering, scheduling and buffered Net F/T datagrams) but follows from
//! its sequence number and the stream's nominal rate, anchored to the host's
//! monotonic clock when the stream's first sample arrived:
//!
//! `t_s = (arrival of the stream's first sample − run start) + (seq − first_seq) / rate`
//!
//! The run starts when the first sample of *either* stream arrives, so both
//! streams share one time axis and the earliest sample is at t = 0. Lost
//! samples leave a gap in `seq` and never shift the samples after them. When
//! an instrument reconnects the stream starts a new segment. If the device
//! kept counting (its first number after the outage is ahead of the last one
//! by about as many samples as the wall clock says have passed), its numbers
//! are kept: the outage is a gap in `seq` of exactly the samples missed. If it
//! counts afresh (a restarted sensor, a serial line we number ourselves), the
//! segment is re-anchored to its arrival and its recorded `seq` continues from
//! where the time axis says it is: the outage still shows as a gap of the
//! right length, and `seq` keeps increasing.
//!
//! "How much time has passed" during an outage is measured on the stream's
//! own time axis: the host seconds of the outage times the data seconds the
//! stream delivered per host second before it (1 for a real instrument, 5
//! for a rig simulated 5 times faster than real time). Events are stamped on
//! that axis too ([`StreamClock::data_time_at`]), never in host seconds.
//!
//! Two streams read by one task of one device (a `daqmx:` load cell and
//! tunnel on the same NI device) share a [`SharedAnchor`]: the run time of
//! the device's scan 0, set by whichever stream stamps first. Each stream's
//! times then follow from the one hardware scan counter and that anchor,
//! `t_s = t0 + seq / rate + offset_s` (the tunnel's `offset_s` puts a
//! block-mean sample at the centre of its scans), and a device that keeps
//! counting through a restart keeps its numbers, so the two streams never
//! drift apart, not even by their arrival jitter.

use std::sync::{Arc, OnceLock};
use std::time::{Instant, SystemTime};

/// The start of a run, shared by its streams.
#[derive(Debug, Default)]
pub struct RunClock {
    start: OnceLock<(Instant, SystemTime)>,
}

impl RunClock {
    /// A clock not yet started.
    pub fn new() -> Arc<RunClock> {
        Arc::new(RunClock::default())
    }

    /// Seconds from the run start to `at`, starting the run at `at` if it has not started.
    pub fn since_start(&self, at: Instant) -> f64 {
        let (s, _) = *self.start.get_or_init(|| (at, SystemTime::now()));
        // A stream whose first sample raced the other's by microseconds is put at 0.
        at.saturating_duration_since(s).as_secs_f64()
    }

    /// Seconds since the run start now (0 before it started).
    pub fn now_s(&self) -> f64 {
        match self.start.get() {
            Some((s, _)) => s.elapsed().as_secs_f64(),
            None => 0.0,
        }
    }

    /// The wall-clock time of the run start, once started.
    pub fn started_at(&self) -> Option<SystemTime> {
        self.start.get().map(|(_, w)| *w)
    }
}

/// The run time of scan 0 of a device whose one task feeds two streams.
#[derive(Debug, Default)]
pub(super) struct SharedAnchor {
    t0: OnceLock<f64>,
}

impl SharedAnchor {
    /// An anchor not yet set (the first stream to stamp sets it).
    pub(super) fn new() -> Arc<SharedAnchor> {
        Arc::new(SharedAnchor::default())
    }

    /// The run time of the device's scan 0, once a stream has stamped.
    #[cfg(test)]
    pub(super) fn get(&self) -> Option<f64> {
        self.t0.get().copied()
    }
}

/// Maps one stream's device sequence numbers to recorded `seq` and `t_s`.
#[derive(Debug)]
pub(super) struct StreamClock {
    rate_hz: f64,
    run: Arc<RunClock>,
    /// (anchor t of the stream's first sample, its recorded seq).
    base: Option<(f64, u64)>,
    /// (first device seq of this segment, its recorded seq).
    segment: Option<(u64, u64)>,
    /// The mapping of the segment before a reconnect.
    previous: Option<(u64, u64)>,
    last_out: Option<u64>,
    /// A recorded time for the first sample instead of its arrival (replays).
    fixed_anchor: Option<f64>,
    /// Host arrival of the stream's first sample.
    first_arrival: Option<Instant>,
    /// (time, host arrival) of the first and the last sample of this segment.
    seg_span: Option<((f64, Instant), (f64, Instant))>,
    /// Data seconds and host seconds of the finished segments (outages excluded).
    paced: (f64, f64),
    /// One device clock with another stream: its anchor and this stream's offset, s.
    shared: Option<(Arc<SharedAnchor>, f64)>,
}

/// Host seconds of data needed before the stream's pace (data s per host s) is trusted.
const PACE_MIN_HOST_S: f64 = 0.5;

/// A continuing count may disagree with the wall clock by this much (s) …
const CONTINUE_SLACK_S: f64 = 0.5;
/// … plus this fraction of the outage.
const CONTINUE_SLACK_FRACTION: f64 = 0.1;

impl StreamClock {
    /// A clock for a stream of nominal `rate_hz` on the run clock.
    pub(super) fn new(rate_hz: f64, run: Arc<RunClock>) -> StreamClock {
        StreamClock {
            rate_hz,
            run,
            base: None,
            segment: None,
            previous: None,
            last_out: None,
            fixed_anchor: None,
            first_arrival: None,
            seg_span: None,
            paced: (0.0, 0.0),
            shared: None,
        }
    }

    /// Share a device's clock with another stream: `t_s = t0 + seq / rate +
    /// offset_s` with `t0` the anchor's (set at the arrival of the first
    /// sample of either stream), and the device's numbers kept through a
    /// reconnect (its source counts on across a restart).
    pub(super) fn share_anchor(&mut self, anchor: Arc<SharedAnchor>, offset_s: f64) {
        self.shared = Some((anchor, offset_s));
    }

    /// Put the stream's first sample at `t_s` rather than at its arrival: a
    /// replay keeps the recorded time axis, so the offset between its two
    /// streams is the original's and not how fast each file was opened.
    pub(super) fn anchor_at(&mut self, t_s: f64) {
        self.fixed_anchor = Some(t_s);
    }

    /// Data seconds per host second while data flowed (1 until enough has been seen).
    pub(super) fn pace(&self) -> f64 {
        let (mut data, mut host) = self.paced;
        if let Some(((t0, h0), (t1, h1))) = self.seg_span {
            data += t1 - t0;
            host += h1.saturating_duration_since(h0).as_secs_f64();
        }
        if host < PACE_MIN_HOST_S || data.is_nan() || data <= 0.0 {
            1.0
        } else {
            (data / host).clamp(1e-3, 1e4)
        }
    }

    /// The time on this stream's axis at host instant `at`: its first
    /// sample's time plus the host time since it arrived, at the stream's
    /// pace. `None` before the first sample.
    pub(super) fn data_time_at(&self, at: Instant) -> Option<f64> {
        let ((a0, _), f) = (self.base?, self.first_arrival?);
        Some(a0 + at.saturating_duration_since(f).as_secs_f64() * self.pace())
    }

    /// Recorded `seq` and `t_s` of the sample with device number `dev`;
    /// `arrived` anchors the first sample of a segment. `dev` must not
    /// decrease within a segment.
    pub(super) fn stamp(&mut self, dev: u64, arrived: Instant) -> (u64, f64) {
        let (d0, o0) = match self.segment {
            Some(s) => s,
            None => {
                // The arrival on the stream's time axis: host time since the run
                // start for the first segment, the stream's own pace after that.
                let a = match (&self.shared, self.base) {
                    (Some((anchor, offset_s)), None) => {
                        let own = dev as f64 / self.rate_hz;
                        *anchor.t0.get_or_init(|| self.run.since_start(arrived) - own) + own + offset_s
                    }
                    (None, None) => self.fixed_anchor.unwrap_or_else(|| self.run.since_start(arrived)),
                    (_, Some(_)) => {
                        self.data_time_at(arrived).unwrap_or_else(|| self.run.since_start(arrived))
                    }
                };
                let last = self.last_out.map_or(0, |l| l + 1);
                let out_first = match self.base {
                    // One device clock: its numbers are the recorded ones, always.
                    Some(_) if self.shared.is_some() && dev >= last => dev,
                    None => {
                        self.base = Some((a, dev));
                        dev
                    }
                    Some((a0, b0)) => {
                        // Did the device keep counting through the outage?
                        let kept = self.previous.and_then(|(pd, po)| {
                            let out = po + dev.checked_sub(pd)?;
                            let t = a0 + (out as f64 - b0 as f64) / self.rate_hz;
                            let t_last = a0 + (last as f64 - 1.0 - b0 as f64) / self.rate_hz;
                            let slack = CONTINUE_SLACK_S + CONTINUE_SLACK_FRACTION * (a - t_last).max(0.0);
                            (out >= last && (t - a).abs() <= slack).then_some(out)
                        });
                        match kept {
                            Some(out) => out,
                            None => {
                                let est = b0 as f64 + ((a - a0) * self.rate_hz).round().max(0.0);
                                (est as u64).max(last)
                            }
                        }
                    }
                };
                self.segment = Some((dev, out_first));
                (dev, out_first)
            }
        };
        let out = o0 + (dev - d0);
        let (a0, b0) = self.base.expect("set with the first segment");
        self.last_out = Some(out);
        let t = a0 + (out - b0) as f64 / self.rate_hz;
        self.first_arrival.get_or_insert(arrived);
        let first = self.seg_span.map_or((t, arrived), |(f, _)| f);
        self.seg_span = Some((first, (t, arrived)));
        (out, t)
    }

    /// The recorded seq a device number maps to in the current segment, if any.
    pub(super) fn out_seq(&self, dev: u64) -> Option<u64> {
        self.segment.map(|(d0, o0)| o0 + dev.saturating_sub(d0))
    }

    /// The time of a recorded seq on this stream's axis, once anchored.
    pub(super) fn time_of(&self, out: u64) -> Option<f64> {
        self.base.map(|(a0, b0)| a0 + (out as f64 - b0 as f64) / self.rate_hz)
    }

    /// Start a new segment (after a reconnect): the next sample re-anchors.
    pub(super) fn new_segment(&mut self) {
        if self.segment.is_some() {
            self.previous = self.segment;
        }
        self.segment = None;
        if let Some(((t0, h0), (t1, h1))) = self.seg_span.take() {
            self.paced.0 += t1 - t0;
            self.paced.1 += h1.saturating_duration_since(h0).as_secs_f64();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn time_follows_sequence_not_arrival() {
        let run = RunClock::new();
        let t0 = Instant::now();
        let mut c = StreamClock::new(1000.0, run.clone());
        assert_eq!(c.stamp(500, t0), (500, 0.0));
        // Arrival jitter does not matter; a gap leaves the later samples in place.
        let (s, t) = c.stamp(501, t0 + Duration::from_millis(40));
        assert_eq!(s, 501);
        assert!((t - 0.001).abs() < 1e-12);
        let (s, t) = c.stamp(600, t0);
        assert_eq!(s, 600);
        assert!((t - 0.1).abs() < 1e-12);
    }

    #[test]
    fn streams_share_the_run_start() {
        let run = RunClock::new();
        let t0 = Instant::now();
        let mut lc = StreamClock::new(10_000.0, run.clone());
        let mut tun = StreamClock::new(1000.0, run.clone());
        assert_eq!(lc.stamp(7, t0).1, 0.0);
        let (_, t) = tun.stamp(0, t0 + Duration::from_millis(250));
        assert!((t - 0.25).abs() < 1e-9);
        let (_, t) = tun.stamp(10, t0);
        assert!((t - 0.26).abs() < 1e-9);
    }

    #[test]
    fn a_replayed_stream_keeps_its_recorded_time() {
        // Both files open at once; the tunnel's first sample was recorded 4.2 ms in.
        let run = RunClock::new();
        let t0 = Instant::now();
        let mut lc = StreamClock::new(10_000.0, run.clone());
        let mut tun = StreamClock::new(1000.0, run.clone());
        lc.anchor_at(0.0);
        tun.anchor_at(0.0042);
        assert_eq!(lc.stamp(0, t0 + Duration::from_millis(3)), (0, 0.0));
        let (s, t) = tun.stamp(17, t0);
        assert_eq!(s, 17);
        assert!((t - 0.0042).abs() < 1e-12);
        let (_, t) = tun.stamp(27, t0 + Duration::from_millis(1));
        assert!((t - 0.0142).abs() < 1e-12);
    }

    #[test]
    fn a_device_that_kept_counting_keeps_its_numbers() {
        let run = RunClock::new();
        let t0 = Instant::now();
        let mut c = StreamClock::new(1000.0, run);
        assert_eq!(c.stamp(5000, t0).0, 5000);
        c.stamp(5199, t0);
        c.new_segment();
        // Back 1 s later, the sensor's counter 1000 further on: numbers kept,
        // the 800 missed samples are the gap.
        let (s, t) = c.stamp(6200, t0 + Duration::from_millis(1000));
        assert_eq!(s, 6200);
        assert!((t - 1.2).abs() < 1e-9);
        // A counter that restarted is re-anchored instead.
        c.new_segment();
        let (s, _) = c.stamp(3, t0 + Duration::from_millis(3000));
        assert_eq!(s, 8000);
    }

    #[test]
    fn a_device_faster_than_real_time_keeps_its_numbers_across_an_outage() {
        // A rig simulated 5x faster than real time: 1000 Hz of device time
        // arrive as 5000 samples per host second.
        let run = RunClock::new();
        let t0 = Instant::now();
        let mut c = StreamClock::new(1000.0, run);
        for k in 0..=40 {
            // 4 host s, 20 device s, in batches every 0.1 host s.
            c.stamp(k * 500, t0 + Duration::from_millis(k * 100));
        }
        assert!((c.pace() - 5.0).abs() < 1e-9, "{}", c.pace());
        let at = t0 + Duration::from_millis(4200);
        assert!((c.data_time_at(at).unwrap() - 21.0).abs() < 1e-9);
        c.new_segment();
        // Back 0.2 host s (1 device s) later, the counter 1000 further on:
        // the device kept counting, the 999 missed samples are the gap.
        let (s, t) = c.stamp(21_000, at);
        assert_eq!(s, 21_000);
        assert!((t - 21.0).abs() < 1e-9, "{t}");
    }

    #[test]
    fn a_reconnect_continues_seq_with_the_outage_as_a_gap() {
        let run = RunClock::new();
        let t0 = Instant::now();
        let mut c = StreamClock::new(100.0, run);
        c.stamp(0, t0);
        c.stamp(99, t0);
        c.new_segment();
        // The device restarts at 0, two seconds after the run began.
        let (s, t) = c.stamp(0, t0 + Duration::from_secs(2));
        assert_eq!(s, 200);
        assert!((t - 2.0).abs() < 1e-9);
        assert_eq!(c.stamp(5, t0).0, 205);
        // A segment that would overlap the last one is pushed after it.
        c.new_segment();
        assert_eq!(c.stamp(9, t0 + Duration::from_millis(10)).0, 206);
    }

    #[test]
    fn streams_on_one_device_clock_share_its_anchor() {
        // 10 kHz scans; the tunnel the means of 10 scans, arriving 30 ms after the load cell.
        let run = RunClock::new();
        let t0 = Instant::now();
        let anchor = SharedAnchor::new();
        let mut lc = StreamClock::new(10_000.0, run.clone());
        let mut tun = StreamClock::new(1000.0, run.clone());
        lc.share_anchor(anchor.clone(), 0.0);
        tun.share_anchor(anchor.clone(), 4.5 / 10_000.0);
        assert_eq!(lc.stamp(0, t0 + Duration::from_millis(20)), (0, 0.0));
        assert_eq!(anchor.get(), Some(0.0));
        let block_mean =
            |lc: &mut StreamClock, k: u64| (0..10).map(|i| lc.stamp(10 * k + i, t0).1).sum::<f64>() / 10.0;
        let (s, t) = tun.stamp(0, t0 + Duration::from_millis(50));
        assert_eq!(s, 0);
        assert!((t - block_mean(&mut lc, 0)).abs() < 1e-12, "{t}");
        // Through a restart whose device count went on (the source counts on): numbers kept on both.
        lc.new_segment();
        tun.new_segment();
        let (s, t) = tun.stamp(500, t0 + Duration::from_millis(900));
        assert_eq!(s, 500);
        let (sl, _) = lc.stamp(5000, t0 + Duration::from_millis(700));
        assert_eq!(sl, 5000);
        assert!((t - block_mean(&mut lc, 500)).abs() < 1e-12, "{t}");
        // Without the shared anchor the tunnel would sit at its own arrival, 30 ms off.
        let mut own = StreamClock::new(1000.0, run);
        assert!((own.stamp(0, t0 + Duration::from_millis(50)).1 - 0.03).abs() < 1e-9);
    }
}
