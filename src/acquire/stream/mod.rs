//! One instrument stream from readings to recorded samples.
//!
//! Every source goes through the same [`Pipeline`]:
//!
//! 1. the [`Sequencer`] puts records back in order, drops duplicates and
//!    declares gaps;
//! 2. the [`StreamClock`] gives each sample its recorded `seq` and `t_s`;
//! 3. gauge volts are biased (the mean of the first 0.5 s, `bias=start`, or
//!    nothing, `bias=none`) and calibrated, and each axis is watched for
//!    saturation (one event per episode, with its sample count);
//! 4. everything noteworthy becomes an [`Event`] (gap, duplicate, bad line,
//!    CRC error, malformed record, status word, saturation, bias,
//!    disconnect, reconnect, overrun), at most [`EVENTS_PER_SECOND`] of a kind
//!    per second with the rest counted in a summary.
//!
//! | file | concern |
//! |---|---|
//! | `mod.rs` | the [`Pipeline`]: order, time, events |
//! | `gauge.rs` | the gauge stage: bias state machine, calibration, saturation |
//! | `limiter.rs` | events of a kind per second |
//! | `sink.rs` | the recorder queue's sending end, overrun accounting |
//! | `run.rs` | connecting, reading, reconnecting: [`run_stream`] |
//!
//! [`run_stream`] drives a [`Source`](super::source::Source) through the pipeline: it reads, hands
//! batches to the recorder through a bounded queue ([`Sink`]: a full queue
//! drops the batch *and counts and logs it* as an overrun; replays wait
//! instead), reconnects with backoff when the instrument goes away, and
//! stops cleanly on the shutdown signal.

use std::sync::Arc;
use std::time::{Duration, Instant};

use super::clock::{RunClock, StreamClock};
use super::seq::{SeqNote, Sequencer};
use super::source::{Note, Reading};
use super::status::StreamStats;
use crate::record::EventKind;
use crate::record::{LoadcellSample, TunnelSample};

mod gauge;
mod limiter;
mod run;
mod sink;

pub(super) use super::uri::BiasMode;
pub use gauge::GaugeCal;
pub(super) use run::{StreamTask, connect_with_retry, run_stream};
pub(super) use sink::Sink;

use gauge::GaugeStage;
use limiter::Limiter;

/// At most this many events of one kind per second are logged one by one.
pub(super) const EVENTS_PER_SECOND: u32 = 20;

/// Which of the run's two streams.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StreamKind {
    /// The load cell.
    Loadcell,
    /// The tunnel.
    Tunnel,
}

impl StreamKind {
    /// `loadcell` or `tunnel`.
    pub fn name(self) -> &'static str {
        match self {
            StreamKind::Loadcell => "loadcell",
            StreamKind::Tunnel => "tunnel",
        }
    }
}

/// A row of `events.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// Run time, s.
    pub t_s: f64,
    /// Kind (`gap`, `bias`, …).
    pub kind: EventKind,
    /// Free text.
    pub detail: String,
}

/// What goes to the recorder.
#[derive(Debug)]
pub enum Msg {
    /// Load-cell samples in order.
    Loadcell(Vec<LoadcellSample>),
    /// Tunnel samples in order.
    Tunnel(Vec<TunnelSample>),
    /// An event.
    Event(Event),
    /// The gauge bias in use (for `run.toml`).
    Bias {
        /// Gauge volts.
        gauges_v: [f64; 6],
        /// Thermistor volts, if any.
        thermistor_v: Option<f64>,
        /// Samples averaged.
        samples: usize,
    },
    /// Time to flush / print the status line.
    Tick,
    /// The run is over, for this reason.
    Stop(String),
}

/// The configuration of one stream.
#[derive(Debug, Clone)]
pub struct StreamCfg {
    /// Load cell or tunnel.
    pub kind: StreamKind,
    /// Nominal rate, Hz.
    pub rate_hz: f64,
    /// Reorder window, samples (at least 64).
    pub window: usize,
    /// The calibration and bias of a gauge stream; `None` for streams that
    /// arrive in engineering units.
    pub gauge: Option<GaugeCal>,
    /// Give up on the first connection after this long.
    pub connect_timeout: Duration,
    /// No data for this long means the instrument is gone.
    pub stall_timeout: Duration,
}

/// The first field of a reading that is NaN or infinite, if any.
pub(super) fn non_finite_field(r: &Reading) -> Option<&'static str> {
    const FT: [&str; 6] = ["fx", "fy", "fz", "tx", "ty", "tz"];
    const G: [&str; 6] = ["g0", "g1", "g2", "g3", "g4", "g5"];
    let bad = |v: &[f64], names: &[&'static str; 6]| v.iter().position(|x| !x.is_finite()).map(|i| names[i]);
    match r {
        Reading::Ft { ft_si, gauges_v, .. } => bad(ft_si, &FT).or_else(|| gauges_v.and_then(|g| bad(&g, &G))),
        Reading::Gauge(g) => {
            bad(&g.gauges_v, &G).or_else(|| g.thermistor_v.filter(|t| !t.is_finite()).map(|_| "thermistor"))
        }
        Reading::Tunnel(t) => [("q_pa", t.q_pa), ("t_k", t.t_k), ("rho_kgm3", t.rho_kgm3), ("v_ms", t.v_ms)]
            .into_iter()
            .find(|(_, v)| !v.is_finite())
            .map(|(n, _)| n),
    }
}

/// Readings in, ordered and stamped samples and events out (no I/O).
pub struct Pipeline {
    cfg: StreamCfg,
    seq: Sequencer<Reading>,
    clock: StreamClock,
    run: Arc<RunClock>,
    stats: Arc<StreamStats>,
    gauge: Option<GaugeStage>,
    released: Vec<(u64, Reading)>,
    seq_notes: Vec<SeqNote>,
    limiter: Limiter,
    /// Load-cell samples ready to send.
    pub loadcell: Vec<LoadcellSample>,
    /// Tunnel samples ready to send.
    pub tunnel: Vec<TunnelSample>,
    /// Events ready to send.
    pub events: Vec<Event>,
    /// The bias, once known, to send once.
    pub bias_msg: Option<Msg>,
    last_t: f64,
    last_out: Option<u64>,
    segment_start: bool,
}

impl Pipeline {
    /// A pipeline for one stream on the run clock.
    pub fn new(cfg: StreamCfg, run: Arc<RunClock>, stats: Arc<StreamStats>) -> Pipeline {
        let gauge = cfg.gauge.clone().map(|g| GaugeStage::new(g, cfg.rate_hz));
        Pipeline {
            seq: Sequencer::new(cfg.window),
            clock: StreamClock::new(cfg.rate_hz, run.clone()),
            run,
            stats,
            gauge,
            released: Vec::with_capacity(4096),
            seq_notes: Vec::new(),
            limiter: Limiter::default(),
            loadcell: Vec::with_capacity(4096),
            tunnel: Vec::new(),
            events: Vec::new(),
            bias_msg: None,
            last_t: 0.0,
            last_out: None,
            segment_start: false,
            cfg,
        }
    }

    pub(crate) fn name(&self) -> &'static str {
        self.cfg.kind.name()
    }

    /// Log an event (rate-limited per kind, except the important ones).
    pub fn event(&mut self, t_s: f64, kind: EventKind, detail: String) {
        use EventKind as K;
        let limited = matches!(kind, K::Gap | K::Duplicate | K::BadLine | K::Crc | K::BadRecord | K::Status);
        let mut summary = Vec::new();
        let ok = !limited || self.limiter.allow(&kind, Instant::now(), &mut summary);
        self.summarise(t_s, summary);
        if ok {
            self.events.push(Event { t_s, kind, detail });
        }
    }

    fn summarise(&mut self, t_s: f64, summary: Vec<(EventKind, u64)>) {
        for (k, n) in summary {
            let detail = format!(
                "{}: {n} more `{k}` events in the last second not listed one by one (see the counters)",
                self.name()
            );
            self.events.push(Event { t_s, kind: k, detail });
        }
    }

    /// Take readings in arrival order (drains `readings`).
    ///
    /// A reading with a non-finite value (NaN or ±inf in a gauge frame whose
    /// CRC is good, in a replayed row, …) is never recorded and never
    /// averaged into the bias: it is dropped here, before the reorder
    /// window, counted in `bad_records` and logged as a `bad_record` event;
    /// its sequence number then shows as a gap.
    pub fn ingest(&mut self, readings: &mut Vec<Reading>, arrived: Instant) {
        let (seq, released, notes) = (&mut self.seq, &mut self.released, &mut self.seq_notes);
        let mut non_finite: Vec<(u64, &'static str)> = Vec::new();
        for r in readings.drain(..) {
            if let Some(field) = non_finite_field(&r) {
                non_finite.push((r.seq(), field));
                continue;
            }
            seq.push(r.seq(), r, &mut |k, v| released.push((k, v)), &mut |n| notes.push(n));
        }
        for (dev, field) in non_finite {
            StreamStats::add(&self.stats.bad_records, 1);
            let t = self.clock.out_seq(dev).and_then(|o| self.clock.time_of(o)).unwrap_or(self.last_t);
            let name = self.name();
            self.event(
                t,
                EventKind::BadRecord,
                format!("{name}: device seq {dev} dropped: `{field}` is not a finite number"),
            );
        }
        self.process(arrived);
    }

    fn process(&mut self, arrived: Instant) {
        let released = std::mem::take(&mut self.released);
        for &(dev, r) in &released {
            let (out, t_s) = self.clock.stamp(dev, arrived);
            if std::mem::take(&mut self.segment_start)
                && let Some(prev) = self.last_out
                && out > prev + 1
            {
                let lost = out - prev - 1;
                StreamStats::add(&self.stats.lost, lost);
                let t = self.time_of(prev + 1);
                self.event(
                    t,
                    EventKind::Gap,
                    format!(
                        "{}: {lost} samples lost (seq {}..={}) while disconnected",
                        self.name(),
                        prev + 1,
                        out - 1
                    ),
                );
            }
            self.last_out = Some(out);
            self.last_t = t_s;
            match r {
                Reading::Ft { ft_si, status, gauges_v, .. } => {
                    if status.is_some_and(|s| s != 0) {
                        StreamStats::add(&self.stats.status_nonzero, 1);
                    }
                    self.loadcell.push(LoadcellSample { t_s, seq: out, ft: ft_si, status, gauges_v })
                }
                Reading::Gauge(g) => self.gauge(out, t_s, g),
                Reading::Tunnel(tl) => self.tunnel.push(TunnelSample {
                    t_s,
                    seq: Some(out),
                    q_pa: tl.q_pa,
                    t_k: tl.t_k,
                    rho_kgm3: tl.rho_kgm3,
                    v_ms: tl.v_ms,
                }),
            }
        }
        let mut released = released;
        released.clear();
        self.released = released;
        let notes = std::mem::take(&mut self.seq_notes);
        for n in &notes {
            match *n {
                SeqNote::Gap { from, lost } => {
                    StreamStats::add(&self.stats.lost, lost);
                    let o = self.clock.out_seq(from).unwrap_or(from);
                    let t = self.time_of(o);
                    self.event(
                        t,
                        EventKind::Gap,
                        format!("{}: {lost} samples lost (seq {o}..={})", self.name(), o + lost - 1),
                    );
                }
                SeqNote::Duplicate(d) => {
                    StreamStats::add(&self.stats.duplicates, 1);
                    let t = self.last_t;
                    self.event(
                        t,
                        EventKind::Duplicate,
                        format!(
                            "{}: device seq {d} dropped (a duplicate, or too late to put back in order)",
                            self.name()
                        ),
                    );
                }
            }
        }
        let mut notes = notes;
        notes.clear();
        self.seq_notes = notes;
    }

    /// Now on this stream's time axis (the samples' clock, not host
    /// seconds); host seconds since the run start before its first sample.
    pub fn now_t(&self) -> f64 {
        self.clock.data_time_at(Instant::now()).unwrap_or_else(|| self.run.now_s())
    }

    /// Whether any sample has come through.
    pub fn has_data(&self) -> bool {
        self.last_out.is_some()
    }

    fn time_of(&self, out: u64) -> f64 {
        self.clock.time_of(out).unwrap_or(self.last_t)
    }

    /// Put the stream's first sample at a recorded time (see [`StreamClock::anchor_at`]).
    pub fn anchor_at(&mut self, t_s: f64) {
        self.clock.anchor_at(t_s);
    }

    /// Share one device's clock with the other stream (see [`StreamClock::share_anchor`]).
    pub(in crate::acquire) fn share_anchor(
        &mut self,
        anchor: Arc<super::clock::SharedAnchor>,
        offset_s: f64,
    ) {
        self.clock.share_anchor(anchor, offset_s);
    }

    /// Turn a source's note into counters and an event.
    pub fn note(&mut self, n: Note) {
        let t = self.now_t();
        let name = self.name();
        match n {
            Note::BadLine(s) => {
                StreamStats::add(&self.stats.bad_lines, 1);
                self.event(t, EventKind::BadLine, format!("{name}: line dropped: {s}"));
            }
            Note::Crc(s) => {
                StreamStats::add(&self.stats.crc_errors, 1);
                self.event(t, EventKind::Crc, format!("{name}: {s}"));
            }
            Note::BadRecord(s) => {
                StreamStats::add(&self.stats.bad_records, 1);
                self.event(t, EventKind::BadRecord, format!("{name}: dropped: {s}"));
            }
            Note::Status(w) => {
                let what = if w == 0 { "healthy again" } else { "not healthy" };
                self.event(t, EventKind::Status, format!("{name}: status word {w:#010x} ({what})"));
            }
            Note::Info(s) => self.event(t, EventKind::Info, format!("{name}: {s}")),
            Note::Error(s) => self.event(t, EventKind::Error, format!("{name}: {s}")),
        }
    }

    /// Release what the reorder window holds (a stall, a disconnect, the end).
    pub fn flush_window(&mut self, arrived: Instant) {
        let (seq, released, notes) = (&mut self.seq, &mut self.released, &mut self.seq_notes);
        seq.flush(&mut |k, v| released.push((k, v)), &mut |n| notes.push(n));
        self.process(arrived);
    }

    /// After a reconnect: the device may count afresh.
    pub fn reconnected(&mut self) {
        self.seq.reset();
        self.clock.new_segment();
        self.segment_start = true;
    }

    /// The end of the stream: release everything, finish a short bias,
    /// report open saturation episodes and suppressed events.
    pub fn finish(&mut self) {
        self.flush_window(Instant::now());
        self.finish_gauge();
        let mut summary = Vec::new();
        self.limiter.drain(&mut summary);
        let t = self.last_t;
        self.summarise(t, summary);
    }

    /// Samples waiting in the reorder window.
    pub fn waiting(&self) -> usize {
        self.seq.waiting()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::acquire::source::Reading;

    /// A pipeline of `kind` at 1 kHz with a 64-sample window (also used by
    /// the sink's tests).
    pub(super) fn pipe(kind: StreamKind) -> (Pipeline, Arc<StreamStats>) {
        let stats = Arc::new(StreamStats::default());
        let cfg = StreamCfg {
            kind,
            rate_hz: 1000.0,
            window: 64,
            gauge: None,
            connect_timeout: Duration::from_secs(1),
            stall_timeout: Duration::from_secs(1),
        };
        (Pipeline::new(cfg, RunClock::new(), stats.clone()), stats)
    }

    /// A load-cell reading numbered `seq` whose six loads are `seq`.
    pub(super) fn ft(seq: u64) -> Reading {
        Reading::Ft { seq, ft_si: [seq as f64; 6], status: Some(0), gauges_v: None }
    }

    #[test]
    fn gaps_and_duplicates_become_counted_events() {
        let (mut p, stats) = pipe(StreamKind::Loadcell);
        let now = Instant::now();
        let mut r: Vec<Reading> = [0u64, 1, 2, 2, 5, 6, 1].into_iter().map(ft).collect();
        p.ingest(&mut r, now);
        p.finish();
        assert_eq!(p.loadcell.iter().map(|s| s.seq).collect::<Vec<_>>(), vec![0, 1, 2, 5, 6]);
        let s = stats.snapshot();
        assert_eq!((s.lost, s.duplicates), (2, 2));
        let kinds: Vec<_> = p.events.iter().map(|e| e.kind.clone()).collect();
        assert_eq!(kinds.iter().filter(|k| **k == EventKind::Duplicate).count(), 2);
        let gap = p.events.iter().find(|e| e.kind == EventKind::Gap).unwrap();
        assert!(gap.detail.contains("2 samples lost (seq 3..=4)"), "{}", gap.detail);
        assert!((gap.t_s - 0.003).abs() < 1e-12, "the gap is placed at the first missing sample's time");
    }

    #[test]
    fn events_of_a_kind_are_rate_limited_with_a_summary() {
        let (mut p, stats) = pipe(StreamKind::Tunnel);
        for i in 0..100 {
            p.note(Note::BadLine(format!("line {i}")));
        }
        p.finish();
        assert_eq!(stats.snapshot().bad_lines, 100);
        let bad: Vec<_> = p.events.iter().filter(|e| e.kind == EventKind::BadLine).collect();
        assert_eq!(bad.len(), EVENTS_PER_SECOND as usize + 1);
        assert!(bad.last().unwrap().detail.contains("80 more"), "{}", bad.last().unwrap().detail);
    }
}

#[cfg(test)]
mod non_finite_tests {
    use super::*;
    use crate::calibration::Calibration;
    use crate::protocol::gauge::GaugeReading;
    use crate::protocol::tunnel_text::TunnelLine;

    fn cal() -> Arc<Calibration> {
        let text = r#"<FTSensor Serial="T" BodyStyle="B" NumGages="6" CalFileVersion="1.1">
<Calibration ForceUnits="N" TorqueUnits="N-m" DistUnits="m">
<UserAxis Name="Fx" values="10 0 0 0 0 0" max="100"/><UserAxis Name="Fy" values="0 10 0 0 0 0" max="100"/>
<UserAxis Name="Fz" values="0 0 10 0 0 0" max="100"/><UserAxis Name="Tx" values="0 0 0 1 0 0" max="10"/>
<UserAxis Name="Ty" values="0 0 0 0 1 0" max="10"/><UserAxis Name="Tz" values="0 0 0 0 0 1" max="10"/>
</Calibration></FTSensor>"#;
        Arc::new(Calibration::parse(text, "diag.cal").unwrap())
    }

    fn gauge_pipe() -> (Pipeline, Arc<StreamStats>) {
        let stats = Arc::new(StreamStats::default());
        let cfg = StreamCfg {
            kind: StreamKind::Loadcell,
            rate_hz: 100.0,
            window: 64,
            gauge: Some(GaugeCal { cal: cal(), bias: BiasMode::Start }),
            connect_timeout: Duration::from_secs(1),
            stall_timeout: Duration::from_secs(1),
        };
        (Pipeline::new(cfg, RunClock::new(), stats.clone()), stats)
    }

    #[test]
    fn non_finite_gauge_volts_are_dropped_counted_and_kept_out_of_the_bias() {
        let (mut p, stats) = gauge_pipe();
        let zero = [0.1, -0.2, 0.3, 0.05, -0.05, 0.01];
        let bad = [(3u64, f64::NAN), (20, f64::INFINITY), (70, f64::NEG_INFINITY)];
        let mut r: Vec<Reading> = (0..100u64)
            .map(|k| {
                let mut g = zero;
                if k >= 50 {
                    g[2] += 0.5; // 5 N of Fz after the bias window
                }
                if let Some((_, v)) = bad.iter().find(|(s, _)| *s == k) {
                    g[k as usize % 6] = *v;
                }
                Reading::Gauge(GaugeReading { seq: k, gauges_v: g, thermistor_v: None })
            })
            .collect();
        p.ingest(&mut r, Instant::now());
        p.finish();
        assert_eq!(p.loadcell.len(), 97);
        assert!(p.loadcell.iter().all(|s| s.ft.iter().all(|v| v.is_finite())), "no NaN reaches the run");
        let seqs: Vec<u64> = p.loadcell.iter().map(|s| s.seq).collect();
        assert!(!seqs.contains(&3) && !seqs.contains(&20) && !seqs.contains(&70));
        // The bias is the mean of the 48 finite wind-off samples (50 needed: 2 taken from the load).
        for s in &p.loadcell {
            let want = if s.seq >= 50 { 5.0 } else { 0.0 };
            assert!((s.ft[2] - want).abs() < 0.25, "seq {}: Fz {}", s.seq, s.ft[2]);
        }
        let snap = stats.snapshot();
        assert_eq!(snap.bad_records, 3);
        assert_eq!(snap.lost, 3, "each dropped sample shows as a one-sample gap");
        let ev: Vec<_> = p.events.iter().filter(|e| e.kind == EventKind::BadRecord).collect();
        assert_eq!(ev.len(), 3, "{:#?}", p.events);
        assert!(ev[0].detail.contains("device seq 3") && ev[0].detail.contains("`g3`"), "{}", ev[0].detail);
        assert!(ev.iter().all(|e| e.t_s.is_finite()));
    }

    #[test]
    fn non_finite_forces_and_tunnel_values_are_dropped_too() {
        let stats = Arc::new(StreamStats::default());
        let cfg = StreamCfg {
            kind: StreamKind::Tunnel,
            rate_hz: 1000.0,
            window: 64,
            gauge: None,
            connect_timeout: Duration::from_secs(1),
            stall_timeout: Duration::from_secs(1),
        };
        let mut p = Pipeline::new(cfg, RunClock::new(), stats.clone());
        let t = |seq: u64, q_pa: f64| {
            Reading::Tunnel(TunnelLine { seq, q_pa, t_k: 295.0, rho_kgm3: 1.2, v_ms: 10.0 })
        };
        let mut r = vec![t(0, 50.0), t(1, f64::NAN), t(2, 50.0), t(3, f64::INFINITY), t(4, 50.0)];
        p.ingest(&mut r, Instant::now());
        p.finish();
        assert_eq!(p.tunnel.iter().map(|s| s.seq.unwrap()).collect::<Vec<_>>(), vec![0, 2, 4]);
        assert_eq!(stats.snapshot().bad_records, 2);
        assert!(p.events.iter().any(|e| e.kind == EventKind::BadRecord && e.detail.contains("`q_pa`")));
        let ft =
            Reading::Ft { seq: 0, ft_si: [0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0], status: None, gauges_v: None };
        assert_eq!(non_finite_field(&ft), Some("fy"));
        let g = Reading::Gauge(GaugeReading { seq: 0, gauges_v: [0.0; 6], thermistor_v: Some(f64::NAN) });
        assert_eq!(non_finite_field(&g), Some("thermistor"));
    }
}
