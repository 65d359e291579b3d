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
//! [`run_stream`] drives a [`Source`] through the pipeline: it reads, hands
//! batches to the recorder through a bounded queue ([`Sink`]: a full queue
//! drops the batch *and counts and logs it* as an overrun; replays wait
//! instead), reconnects with backoff when the instrument goes away, and
//! stops cleanly on the shutdown signal.

use std::collections::VecDeque;
use std::sync::Arc;
use std::time::{Duration, Instant};

use tokio::sync::mpsc;
use tokio::sync::mpsc::error::TrySendError;

use super::clock::{RunClock, StreamClock};
use super::seq::{SeqNote, Sequencer};
use super::shutdown::{Shutdown, Trigger};
use super::source::{Note, Reading, Source, SourceError};
use super::status::StreamStats;
use crate::calibration::{AXES, Bias, Calibration};
use crate::protocol::gauge::GaugeReading;
use crate::record::EventKind;
use crate::record::{LoadcellSample, TunnelSample};

/// At most this many events of one kind per second are logged one by one.
pub const EVENTS_PER_SECOND: u32 = 20;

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

/// How gauge streams are biased.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BiasMode {
    /// The mean of the first 0.5 s (wind off).
    Start,
    /// No bias.
    None,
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
    /// Calibration for gauge sources.
    pub cal: Option<Arc<Calibration>>,
    /// Bias of gauge sources.
    pub bias: BiasMode,
    /// Give up on the first connection after this long.
    pub connect_timeout: Duration,
    /// No data for this long means the instrument is gone.
    pub stall_timeout: Duration,
}

/// Seconds of wind-off data averaged for `bias=start`.
pub const BIAS_SECONDS: f64 = 0.5;

enum BiasState {
    Collecting { need: usize, held: Vec<(u64, f64, GaugeReading)> },
    Ready(Bias),
}

struct Limiter {
    window_start: Option<Instant>,
    counts: Vec<(EventKind, u32, u64)>,
}

impl Limiter {
    /// Whether an event of `kind` may be logged now; counts those that may not.
    fn allow(&mut self, kind: &EventKind, now: Instant, summary: &mut Vec<(EventKind, u64)>) -> bool {
        let start = *self.window_start.get_or_insert(now);
        if now.duration_since(start) >= Duration::from_secs(1) {
            self.window_start = Some(now);
            for (k, n, sup) in self.counts.iter_mut() {
                if *sup > 0 {
                    summary.push((k.clone(), *sup));
                }
                *n = 0;
                *sup = 0;
            }
        }
        let entry = match self.counts.iter_mut().position(|(k, _, _)| k == kind) {
            Some(i) => &mut self.counts[i],
            None => {
                self.counts.push((kind.clone(), 0, 0));
                self.counts.last_mut().unwrap()
            }
        };
        entry.1 += 1;
        if entry.1 > EVENTS_PER_SECOND {
            entry.2 += 1;
            false
        } else {
            true
        }
    }

    fn drain(&mut self, summary: &mut Vec<(EventKind, u64)>) {
        for (k, n, sup) in self.counts.iter_mut() {
            if *sup > 0 {
                summary.push((k.clone(), *sup));
            }
            *n = 0;
            *sup = 0;
        }
    }
}

/// The first field of a reading that is NaN or infinite, if any.
pub fn non_finite_field(r: &Reading) -> Option<&'static str> {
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
    bias: Option<BiasState>,
    max_si: [f64; 6],
    saturation: [Option<(f64, u64)>; 6],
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
        let bias = cfg.cal.as_ref().map(|_| match cfg.bias {
            BiasMode::Start => BiasState::Collecting {
                need: ((BIAS_SECONDS * cfg.rate_hz).round() as usize).max(1),
                held: Vec::new(),
            },
            BiasMode::None => BiasState::Ready(Bias::zero()),
        });
        let max_si = cfg.cal.as_ref().map_or([f64::INFINITY; 6], |c| c.max_si());
        Pipeline {
            seq: Sequencer::new(cfg.window),
            clock: StreamClock::new(cfg.rate_hz, run.clone()),
            run,
            stats,
            bias,
            max_si,
            saturation: [None; 6],
            released: Vec::with_capacity(4096),
            seq_notes: Vec::new(),
            limiter: Limiter { window_start: None, counts: Vec::new() },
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

    fn name(&self) -> &'static str {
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

    fn gauge(&mut self, out: u64, t_s: f64, g: GaugeReading) {
        let cal = self.cfg.cal.clone().expect("gauge streams have a calibration");
        match self.bias.as_mut().expect("gauge streams have a bias state") {
            BiasState::Collecting { need, held } => {
                held.push((out, t_s, g));
                if held.len() >= *need {
                    self.finish_bias();
                }
            }
            BiasState::Ready(b) => {
                let b = *b;
                self.calibrated(&cal, &b, out, t_s, &g);
            }
        }
    }

    fn finish_bias(&mut self) {
        let Some(BiasState::Collecting { held, .. }) = self.bias.take() else { return };
        let cal = self.cfg.cal.clone().expect("gauge streams have a calibration");
        let n = held.len().max(1) as f64;
        let mut mean = [0.0; 6];
        for (_, _, g) in &held {
            for i in 0..6 {
                mean[i] += g.gauges_v[i] / n;
            }
        }
        let therm = if !held.is_empty() && held.iter().all(|(_, _, g)| g.thermistor_v.is_some()) {
            Some(held.iter().map(|(_, _, g)| g.thermistor_v.unwrap()).sum::<f64>() / n)
        } else {
            None
        };
        let b = cal.bias_from(mean, therm);
        let t0 = held.first().map_or(self.last_t, |h| h.1);
        let short = if held.len() < ((BIAS_SECONDS * self.cfg.rate_hz).round() as usize).max(1) {
            " (the run ended before 0.5 s of data)"
        } else {
            ""
        };
        self.event(
            t0,
            EventKind::Bias,
            format!(
                "gauge bias, mean of {} samples at wind-off{short}: [{}] V{}",
                held.len(),
                mean.iter().map(|v| format!("{v:.6}")).collect::<Vec<_>>().join(", "),
                therm.map_or(String::new(), |t| format!(", thermistor {t:.6} V"))
            ),
        );
        self.bias_msg = Some(Msg::Bias { gauges_v: mean, thermistor_v: therm, samples: held.len() });
        self.bias = Some(BiasState::Ready(b));
        for (out, t_s, g) in held {
            self.calibrated(&cal, &b, out, t_s, &g);
        }
    }

    fn calibrated(&mut self, cal: &Calibration, b: &Bias, out: u64, t_s: f64, g: &GaugeReading) {
        let ft = cal.convert(&g.gauges_v, g.thermistor_v, b);
        if let Some(i) = ft.iter().position(|v| !v.is_finite()) {
            // Finite volts can still overflow through the calibration (a
            // thermistor far out of range): drop and count, as at ingest.
            StreamStats::add(&self.stats.bad_records, 1);
            let name = self.name();
            self.event(
                t_s,
                EventKind::BadRecord,
                format!("{name}: seq {out} dropped: calibrated {} is not a finite number", AXES[i]),
            );
            return;
        }
        for i in 0..6 {
            let sat = ft[i].abs() >= self.max_si[i];
            match (&mut self.saturation[i], sat) {
                (Some((_, n)), true) => *n += 1,
                (s @ None, true) => *s = Some((t_s, 1)),
                (Some(_), false) => self.end_saturation(i),
                (None, false) => {}
            }
        }
        self.loadcell.push(LoadcellSample { t_s, seq: out, ft, status: None, gauges_v: Some(g.gauges_v) });
    }

    fn end_saturation(&mut self, i: usize) {
        if let Some((t0, n)) = self.saturation[i].take() {
            StreamStats::add(&self.stats.saturations, 1);
            let unit = if i < 3 { "N" } else { "N·m" };
            self.events.push(Event {
                t_s: t0,
                kind: EventKind::Saturation,
                detail: format!(
                    "{}: {} at or beyond its rated load ({} {unit}) for {n} samples",
                    self.name(),
                    AXES[i],
                    self.max_si[i]
                ),
            });
        }
    }

    /// Put the stream's first sample at a recorded time (see [`StreamClock::anchor_at`]).
    pub fn anchor_at(&mut self, t_s: f64) {
        self.clock.anchor_at(t_s);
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
        match &self.bias {
            Some(BiasState::Collecting { held, .. }) if held.is_empty() => {
                // Nothing to average: no bias is claimed, none is written.
                self.bias = None;
                let t = self.last_t;
                self.events.push(Event {
                    t_s: t,
                    kind: EventKind::Bias,
                    detail: format!("{}: no gauge samples arrived, so no bias was taken", self.name()),
                });
            }
            Some(BiasState::Collecting { .. }) => self.finish_bias(),
            _ => {}
        }
        for i in 0..6 {
            self.end_saturation(i);
        }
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

/// The sending end of the recorder queue, with overrun accounting.
pub struct Sink {
    tx: mpsc::Sender<Msg>,
    stats: Arc<StreamStats>,
    kind: StreamKind,
    lossless: bool,
    backlog: VecDeque<Msg>,
    dropped: u64,
    dropped_from_t: f64,
    events_lost: u64,
}

/// Events held back while the queue is full, at most.
const BACKLOG: usize = 10_000;

impl Sink {
    /// A sink for one stream; `lossless` waits for room instead of dropping (replays).
    pub fn new(tx: mpsc::Sender<Msg>, stats: Arc<StreamStats>, kind: StreamKind, lossless: bool) -> Sink {
        Sink {
            tx,
            stats,
            kind,
            lossless,
            backlog: VecDeque::new(),
            dropped: 0,
            dropped_from_t: 0.0,
            events_lost: 0,
        }
    }

    fn retry_backlog(&mut self) {
        while let Some(m) = self.backlog.pop_front() {
            match self.tx.try_send(m) {
                Ok(()) => {}
                Err(TrySendError::Full(m)) => {
                    self.backlog.push_front(m);
                    return;
                }
                Err(TrySendError::Closed(_)) => return,
            }
        }
        if self.dropped > 0 {
            let e = Event {
                t_s: self.dropped_from_t,
                kind: EventKind::Overrun,
                detail: format!(
                    "{}: {} samples dropped from t = {:.3} s: the recorder queue was full{}",
                    self.kind.name(),
                    self.dropped,
                    self.dropped_from_t,
                    if self.events_lost > 0 {
                        format!(" ({} events lost too)", self.events_lost)
                    } else {
                        String::new()
                    }
                ),
            };
            if self.tx.try_send(Msg::Event(e)).is_ok() {
                self.dropped = 0;
                self.events_lost = 0;
            }
        }
    }

    /// Send what the pipeline has ready.
    pub async fn send(&mut self, p: &mut Pipeline) {
        for e in p.events.drain(..) {
            if self.backlog.len() >= BACKLOG {
                self.events_lost += 1;
            } else {
                self.backlog.push_back(Msg::Event(e));
            }
        }
        if let Some(b) = p.bias_msg.take() {
            self.backlog.push_back(b);
        }
        let batch = match self.kind {
            StreamKind::Loadcell if !p.loadcell.is_empty() => {
                let n = p.loadcell.len();
                let t = p.loadcell[0].t_s;
                Some((Msg::Loadcell(std::mem::replace(&mut p.loadcell, Vec::with_capacity(n))), n, t))
            }
            StreamKind::Tunnel if !p.tunnel.is_empty() => {
                let n = p.tunnel.len();
                let t = p.tunnel[0].t_s;
                Some((Msg::Tunnel(std::mem::replace(&mut p.tunnel, Vec::with_capacity(n))), n, t))
            }
            _ => None,
        };
        if self.lossless {
            while let Some(m) = self.backlog.pop_front() {
                let _ = self.tx.send(m).await;
            }
            if let Some((m, n, _)) = batch {
                let _ = self.tx.send(m).await;
                StreamStats::add(&self.stats.samples, n as u64);
            }
            return;
        }
        self.retry_backlog();
        if let Some((m, n, t)) = batch {
            if !self.backlog.is_empty() {
                self.drop_batch(n, t);
            } else {
                match self.tx.try_send(m) {
                    Ok(()) => StreamStats::add(&self.stats.samples, n as u64),
                    Err(TrySendError::Full(_)) => self.drop_batch(n, t),
                    Err(TrySendError::Closed(_)) => {}
                }
            }
        }
    }

    fn drop_batch(&mut self, n: usize, t: f64) {
        if self.dropped == 0 {
            self.dropped_from_t = t;
        }
        self.dropped += n as u64;
        StreamStats::add(&self.stats.overrun, n as u64);
    }

    /// At the end: wait until everything held back is in the queue.
    pub async fn close(mut self) {
        while let Some(m) = self.backlog.pop_front() {
            if self.tx.send(m).await.is_err() {
                return;
            }
        }
        if self.dropped > 0 {
            self.retry_backlog();
            if self.dropped > 0 {
                let e = Event {
                    t_s: self.dropped_from_t,
                    kind: EventKind::Overrun,
                    detail: format!(
                        "{}: {} samples dropped from t = {:.3} s: the recorder queue was full",
                        self.kind.name(),
                        self.dropped,
                        self.dropped_from_t
                    ),
                };
                let _ = self.tx.send(Msg::Event(e)).await;
            }
        }
    }
}

/// Connect, retrying with backoff until `timeout`; the error says who did not answer and why.
pub async fn connect_with_retry<S: Source>(
    src: &mut S,
    timeout: Duration,
    shutdown: &mut Shutdown,
) -> anyhow::Result<Vec<Note>> {
    let start = Instant::now();
    let mut backoff = Duration::from_millis(50);
    loop {
        let mut notes = Vec::new();
        let r = tokio::select! {
            _ = shutdown.recv() => anyhow::bail!("{}: stopped before it answered", src.describe()),
            r = src.connect(&mut notes) => r,
        };
        match r {
            Ok(()) => return Ok(notes),
            Err(SourceError::Fatal(e)) => anyhow::bail!("{}: {e}", src.describe()),
            Err(e) => {
                if start.elapsed() + backoff >= timeout || src.is_replay() {
                    anyhow::bail!(
                        "{}: no answer after {:.1} s (last error: {e}); is the instrument on and the address right?",
                        src.describe(),
                        start.elapsed().as_secs_f64()
                    );
                }
                tokio::select! {
                    _ = shutdown.recv() => anyhow::bail!("{}: stopped before it answered", src.describe()),
                    _ = tokio::time::sleep(backoff) => {}
                }
                backoff = (backoff * 2).min(Duration::from_secs(1));
            }
        }
    }
}

/// Drive a connected source until shutdown or its end.
pub async fn run_stream<S: Source>(
    mut src: S,
    mut pipe: Pipeline,
    mut sink: Sink,
    mut shutdown: Shutdown,
    trigger: Trigger,
    stall: Duration,
    stats: Arc<StreamStats>,
) -> anyhow::Result<()> {
    let mut readings: Vec<Reading> = Vec::with_capacity(8192);
    let mut notes: Vec<Note> = Vec::new();
    let name = pipe.name();
    let mut result = Ok(());
    // An instrument that accepts the connection and never sends is an error
    // once the connect and stall timeouts have both passed.
    let connected_at = Instant::now();
    let no_data_after = pipe.cfg.connect_timeout + pipe.cfg.stall_timeout;
    let watch_data = !src.is_replay();
    let silent = |pipe: &Pipeline| watch_data && !pipe.has_data() && connected_at.elapsed() >= no_data_after;
    let no_data = |pipe: &mut Pipeline, src: &S| {
        let msg = format!(
            "{} accepted the connection but sent no data in {:.1} s (the connect and stall timeouts); \
             the run holds no {name} data",
            src.describe(),
            connected_at.elapsed().as_secs_f64()
        );
        let t = pipe.now_t();
        pipe.event(t, EventKind::Error, format!("{name}: {msg}"));
        msg
    };
    'run: loop {
        if silent(&pipe) {
            let msg = no_data(&mut pipe, &src);
            result = Err(anyhow::anyhow!("{name}: {msg}"));
            trigger.stop(&format!("{name} sent no data"));
            break 'run;
        }
        let r = tokio::select! {
            _ = shutdown.recv() => break 'run,
            r = tokio::time::timeout(stall, src.read(&mut readings, &mut notes)) => r,
        };
        let arrived = Instant::now();
        pipe.ingest(&mut readings, arrived);
        for n in notes.drain(..) {
            pipe.note(n);
        }
        sink.send(&mut pipe).await;
        let why = match r {
            Ok(Ok(true)) => continue,
            Ok(Ok(false)) => {
                // A replay at its end: this stream is done; the run ends when
                // both are (or on the other stop conditions).
                // Stamped at its last sample: the end of its data, not the host's clock.
                let t = if pipe.has_data() { pipe.last_t } else { pipe.now_t() };
                pipe.event(t, EventKind::Info, format!("{name}: {} ended", src.describe()));
                break 'run;
            }
            Ok(Err(SourceError::Fatal(e))) => {
                let t = pipe.now_t();
                pipe.event(t, EventKind::Error, format!("{name}: {e}"));
                result = Err(anyhow::anyhow!("{name} {}: {e}", src.describe()));
                trigger.stop(&format!("{name} failed: {e}"));
                break 'run;
            }
            Ok(Err(e)) => e.to_string(),
            Err(_) => format!("no data for {:.1} s", stall.as_secs_f64()),
        };
        // The instrument went away: keep what we have, then reconnect with backoff.
        pipe.flush_window(Instant::now());
        let t = pipe.now_t();
        pipe.event(t, EventKind::Disconnect, format!("{name}: {why}; reconnecting"));
        sink.send(&mut pipe).await;
        let lost_at = Instant::now();
        let mut backoff = Duration::from_millis(50);
        loop {
            if silent(&pipe) {
                let msg = no_data(&mut pipe, &src);
                result = Err(anyhow::anyhow!("{name}: {msg}"));
                trigger.stop(&format!("{name} sent no data"));
                break 'run;
            }
            tokio::select! {
                _ = shutdown.recv() => break 'run,
                _ = tokio::time::sleep(backoff) => {}
            }
            let c = tokio::select! {
                _ = shutdown.recv() => break 'run,
                c = src.connect(&mut notes) => c,
            };
            match c {
                Ok(()) => {
                    pipe.reconnected();
                    StreamStats::add(&stats.reconnects, 1);
                    let t = pipe.now_t();
                    pipe.event(
                        t,
                        EventKind::Reconnect,
                        format!(
                            "{name}: {} back after {:.2} s",
                            src.describe(),
                            lost_at.elapsed().as_secs_f64()
                        ),
                    );
                    for n in notes.drain(..) {
                        pipe.note(n);
                    }
                    sink.send(&mut pipe).await;
                    break;
                }
                Err(SourceError::Fatal(e)) => {
                    result = Err(anyhow::anyhow!("{name} {}: {e}", src.describe()));
                    trigger.stop(&format!("{name} failed: {e}"));
                    break 'run;
                }
                Err(_) => backoff = (backoff * 2).min(Duration::from_secs(2)),
            }
        }
    }
    pipe.finish();
    sink.send(&mut pipe).await;
    sink.close().await;
    src.stop().await;
    result
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::acquire::source::Reading;

    fn pipe(kind: StreamKind) -> (Pipeline, Arc<StreamStats>) {
        let stats = Arc::new(StreamStats::default());
        let cfg = StreamCfg {
            kind,
            rate_hz: 1000.0,
            window: 64,
            cal: None,
            bias: BiasMode::None,
            connect_timeout: Duration::from_secs(1),
            stall_timeout: Duration::from_secs(1),
        };
        (Pipeline::new(cfg, RunClock::new(), stats.clone()), stats)
    }

    fn ft(seq: u64) -> Reading {
        Reading::Ft { seq, ft_si: [seq as f64; 6], status: Some(0), gauges_v: None }
    }

    #[tokio::test]
    async fn a_full_queue_drops_counts_and_reports() {
        let (tx, mut rx) = mpsc::channel::<Msg>(1);
        let (mut p, stats) = pipe(StreamKind::Loadcell);
        let mut sink = Sink::new(tx, stats.clone(), StreamKind::Loadcell, false);
        let now = Instant::now();
        for b in 0..3u64 {
            let mut r: Vec<Reading> = (b * 10..b * 10 + 10).map(ft).collect();
            p.ingest(&mut r, now);
            sink.send(&mut p).await;
        }
        // One batch fitted; two were dropped and counted.
        assert_eq!(stats.snapshot().samples, 10);
        assert_eq!(stats.snapshot().overrun, 20);
        assert!(matches!(rx.recv().await, Some(Msg::Loadcell(v)) if v.len() == 10));
        // Once there is room, the overrun is logged.
        let mut r: Vec<Reading> = (30..40).map(ft).collect();
        p.ingest(&mut r, now);
        sink.send(&mut p).await;
        match rx.recv().await {
            Some(Msg::Event(e)) => {
                assert_eq!(e.kind, EventKind::Overrun);
                assert!(e.detail.contains("20 samples dropped"), "{}", e.detail);
            }
            other => panic!("{other:?}"),
        }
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
mod temperature_tests {
    use super::*;

    const TC: &str = r#"<FTSensor Serial="T" BodyStyle="B" NumGages="6" CalFileVersion="1.1">
<Calibration ForceUnits="N" TorqueUnits="N-m" DistUnits="m">
<UserAxis Name="Fx" values="10 1 0 0 0 0" max="100"/><UserAxis Name="Fy" values="0 10 0 0 0 0" max="100"/>
<UserAxis Name="Fz" values="0 0 20 0 0 0" max="100"/><UserAxis Name="Tx" values="0 0 0 1 0 0" max="10"/>
<UserAxis Name="Ty" values="0 0 0 0 1 0" max="10"/><UserAxis Name="Tz" values="0 0 0 0 0 1" max="10"/>
<BiasSlope values="0.01 -0.02 0.005 0 0.015 -0.01"/><GainSlope values="0.002 0.001 -0.003 0.004 0 0.002"/>
<Thermistor value="1.25"/></Calibration></FTSensor>"#;

    #[test]
    fn gauge_streams_are_biased_at_start_and_temperature_compensated() {
        let cal = Arc::new(Calibration::parse(TC, "tc.cal").unwrap());
        let tc = cal.temp_comp.unwrap();
        // ATI's drift model: a bridge at thermistor volts T reads
        // G = g·(1 − GS·ΔT) − BS·ΔT for a true gauge g.
        let raw = |g: [f64; 6], t: f64| -> [f64; 6] {
            let dt = t - tc.thermistor_v;
            std::array::from_fn(|i| g[i] * (1.0 - tc.gain_slope[i] * dt) - tc.bias_slope[i] * dt)
        };
        let zero = [0.02, -0.01, 0.03, 0.0, 0.01, 0.02];
        let load = [0.5, 0.2, 1.0, 0.3, -0.2, 0.1];
        let stats = Arc::new(StreamStats::default());
        let cfg = StreamCfg {
            kind: StreamKind::Loadcell,
            rate_hz: 100.0,
            window: 64,
            cal: Some(cal.clone()),
            bias: BiasMode::Start,
            connect_timeout: Duration::from_secs(1),
            stall_timeout: Duration::from_secs(1),
        };
        let mut p = Pipeline::new(cfg, RunClock::new(), stats);
        // 0.5 s of wind-off at 1.30 V, then the load on a bridge warmed to 1.60 V.
        let mut r: Vec<Reading> = (0..50)
            .map(|k| {
                Reading::Gauge(GaugeReading { seq: k, gauges_v: raw(zero, 1.30), thermistor_v: Some(1.30) })
            })
            .chain((50..60).map(|k| {
                Reading::Gauge(GaugeReading { seq: k, gauges_v: raw(load, 1.60), thermistor_v: Some(1.60) })
            }))
            .collect();
        p.ingest(&mut r, Instant::now());
        assert_eq!(p.loadcell.len(), 60);
        let m = cal.matrix_si();
        for s in &p.loadcell[..50] {
            assert!(s.ft.iter().all(|v| v.abs() < 1e-12), "wind-off reads zero: {:?}", s.ft);
        }
        for s in &p.loadcell[50..] {
            for i in 0..6 {
                let want: f64 = (0..6).map(|j| m[(i, j)] * (load[j] - zero[j])).sum();
                assert!((s.ft[i] - want).abs() < 1e-12, "axis {i}: {} vs {want}", s.ft[i]);
            }
            assert_eq!(s.gauges_v, Some(raw(load, 1.60)));
        }
        match p.bias_msg.take() {
            Some(Msg::Bias { thermistor_v: Some(t), samples: 50, .. }) => assert!((t - 1.30).abs() < 1e-12),
            other => panic!("{other:?}"),
        }
    }
}

#[cfg(test)]
mod non_finite_tests {
    use super::*;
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
            cal: Some(cal()),
            bias: BiasMode::Start,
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
            cal: None,
            bias: BiasMode::None,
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
