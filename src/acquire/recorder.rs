//! The recorder: the one consumer of the queue, the one writer of the run.
//!
//! It runs on its own thread (file I/O never stalls the network side) and
//! writes through [`RunWriter`] only: `run.toml` first (done by the daemon
//! when it creates the writer), then rows of `loadcell.csv`, `tunnel.csv`
//! and `events.csv` as batches arrive. It flushes once [`FLUSH_EVERY`] has
//! passed, checked at every message (the daemon's ticks come every 250 ms),
//! so at least once a second (a SIGKILL loses under a second and leaves whole lines
//! the readers take, plus at most one partial line they skip and report),
//! rewrites `run.toml` when the bias or the start time become known, and
//! syncs on close. Each second it prints the status line; it publishes 20 Hz
//! means of both streams on a broadcast channel for a live view.

use std::io::Write;
use std::sync::Arc;
use std::time::{Duration, Instant};

use tokio::sync::{broadcast, mpsc};

use super::clock::RunClock;
use super::status::{Latest, StatsSnapshot, StreamStats, status_line};
use super::stream::Msg;
use crate::record::EventKind;
use crate::record::{LoadcellSample, RecordError, RunMeta, RunWriter, TunnelSample};

/// The recorder hands rows to the OS once this has passed (checked at each message).
pub(super) const FLUSH_EVERY: Duration = Duration::from_millis(500);

/// Live-view frames, decimated to [`LIVE_HZ`].
pub(super) const LIVE_HZ: f64 = 20.0;

/// One decimated frame for a live view: the mean over 1/20 s (`LIVE_HZ`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum Live {
    /// Mean load-cell F/T (N, N·m) of the bin centred at `t_s`.
    Loadcell {
        /// Bin centre, s.
        t_s: f64,
        /// Mean Fx..Tz.
        ft: [f64; 6],
        /// Samples in the bin.
        n: u32,
    },
    /// Mean tunnel state of the bin centred at `t_s`.
    Tunnel {
        /// Bin centre, s.
        t_s: f64,
        /// q, Pa.
        q_pa: f64,
        /// T, K.
        t_k: f64,
        /// ρ, kg/m³.
        rho_kgm3: f64,
        /// v, m/s.
        v_ms: f64,
        /// Samples in the bin.
        n: u32,
    },
}

struct Bin<const N: usize> {
    index: Option<i64>,
    sum: [f64; N],
    n: u32,
}

impl<const N: usize> Default for Bin<N> {
    fn default() -> Self {
        Bin { index: None, sum: [0.0; N], n: 0 }
    }
}

impl<const N: usize> Bin<N> {
    /// Add a sample; returns the finished previous bin (centre, mean, n) when a new one starts.
    fn add(&mut self, t_s: f64, v: [f64; N]) -> Option<(f64, [f64; N], u32)> {
        let idx = (t_s * LIVE_HZ).floor() as i64;
        let done = match self.index {
            Some(i) if i != idx => self.take(),
            _ => None,
        };
        self.index = Some(idx);
        for k in 0..N {
            self.sum[k] += v[k];
        }
        self.n += 1;
        done
    }
    fn take(&mut self) -> Option<(f64, [f64; N], u32)> {
        let i = self.index?;
        if self.n == 0 {
            return None;
        }
        let n = self.n as f64;
        let out = ((i as f64 + 0.5) / LIVE_HZ, std::array::from_fn(|k| self.sum[k] / n), self.n);
        self.sum = [0.0; N];
        self.n = 0;
        Some(out)
    }
}

/// What the recorder needs besides the queue.
pub(super) struct RecorderCtx {
    /// The run's meta, as written; updated with the bias and start time.
    pub meta: RunMeta,
    /// The run clock.
    pub run: Arc<RunClock>,
    /// Counters of the load-cell and tunnel streams.
    pub stats: [Arc<StreamStats>; 2],
    /// Print the status line to stderr each second.
    pub status_line: bool,
    /// Where live frames go (a send with no listener is fine).
    pub live: Option<broadcast::Sender<Live>>,
    /// The live console, fed everything written (docs/contracts.md §7).
    pub console: Option<Arc<super::live::Console>>,
}

/// What was recorded.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct RecorderSummary {
    /// Load-cell rows written.
    pub loadcell_rows: u64,
    /// Tunnel rows written.
    pub tunnel_rows: u64,
    /// Events written.
    pub events: u64,
    /// Why the run stopped.
    pub stop_reason: String,
    /// Run time of the last sample, s.
    pub last_t_s: f64,
    /// Counters of the two streams at the end.
    pub loadcell: StatsSnapshot,
    /// Tunnel counters at the end.
    pub tunnel: StatsSnapshot,
    /// The streams that delivered no sample (`loadcell`, `tunnel`), as
    /// `run.toml [recorded] no_data` says: such a run is an error however it ended.
    pub no_data: Vec<String>,
}

/// Consume the queue until every sender is gone; write, flush, sync.
pub(super) fn run_recorder(
    w: RunWriter,
    mut rx: mpsc::Receiver<Msg>,
    ctx: RecorderCtx,
) -> Result<RecorderSummary, RecordError> {
    let mut r = Recorder::new(w, ctx);
    while let Some(msg) = rx.blocking_recv() {
        r.take(msg)?;
        r.housekeeping((rx.len(), rx.max_capacity()))?;
    }
    r.finish().inspect_err(|e| tracing::error!(error = %e, "finishing the run failed"))
}

/// The recorder's state between messages.
struct Recorder {
    w: RunWriter,
    ctx: RecorderCtx,
    sum: RecorderSummary,
    last_flush: Instant,
    last_status: Instant,
    last_counts: (u64, u64),
    latest: Latest,
    last_data: [Instant; 2],
    started: bool,
    lc_bin: Bin<6>,
    tun_bin: Bin<4>,
    stop_reason: String,
}

impl Recorder {
    fn new(w: RunWriter, ctx: RecorderCtx) -> Recorder {
        Recorder {
            w,
            ctx,
            sum: RecorderSummary::default(),
            last_flush: Instant::now(),
            last_status: Instant::now(),
            last_counts: (0, 0),
            latest: Latest::default(),
            last_data: [Instant::now(); 2],
            started: false,
            lc_bin: Bin::default(),
            tun_bin: Bin::default(),
            stop_reason: String::from("the streams ended"),
        }
    }

    fn send_live(&self, f: Live) {
        if let Some(tx) = &self.ctx.live {
            let _ = tx.send(f);
        }
    }

    /// Write one message.
    fn take(&mut self, msg: Msg) -> Result<(), RecordError> {
        match msg {
            Msg::Loadcell(batch) => self.loadcell(&batch)?,
            Msg::Tunnel(batch) => self.tunnel(&batch)?,
            Msg::Event(e) => self.event(e.t_s, &e.kind, &e.detail)?,
            Msg::Bias { gauges_v, thermistor_v, samples } => {
                let arr = toml::Value::Array(gauges_v.iter().map(|v| toml::Value::Float(*v)).collect());
                self.ctx.meta.extra.insert("bias_gauges_v".into(), arr);
                if let Some(t) = thermistor_v {
                    self.ctx.meta.extra.insert("bias_thermistor_v".into(), toml::Value::Float(t));
                }
                self.ctx.meta.extra.insert("bias_samples".into(), toml::Value::Integer(samples as i64));
                self.w.update_meta(&self.ctx.meta)?;
                tracing::debug!(samples, "gauge bias written to run.toml");
            }
            Msg::Tick => {}
            Msg::Stop(reason) => self.stop_reason = reason,
        }
        Ok(())
    }

    fn loadcell(&mut self, batch: &[LoadcellSample]) -> Result<(), RecordError> {
        for s in batch {
            self.w.loadcell(s)?;
            if let Some((t, m, n)) = self.lc_bin.add(s.t_s, s.ft) {
                self.send_live(Live::Loadcell { t_s: t, ft: m, n });
            }
        }
        if let Some(s) = batch.last() {
            self.latest.ft = s.ft;
            self.last_data[0] = Instant::now();
            self.sum.last_t_s = self.sum.last_t_s.max(s.t_s);
        }
        self.sum.loadcell_rows += batch.len() as u64;
        if let Some(c) = &self.ctx.console {
            c.loadcell(batch);
        }
        Ok(())
    }

    fn tunnel(&mut self, batch: &[TunnelSample]) -> Result<(), RecordError> {
        for s in batch {
            self.w.tunnel(s)?;
            if let Some((t, m, n)) = self.tun_bin.add(s.t_s, [s.q_pa, s.t_k, s.rho_kgm3, s.v_ms]) {
                self.send_live(Live::Tunnel { t_s: t, q_pa: m[0], t_k: m[1], rho_kgm3: m[2], v_ms: m[3], n });
            }
        }
        if let Some(s) = batch.last() {
            self.latest.q_pa = s.q_pa;
            self.latest.v_ms = s.v_ms;
            self.latest.t_k = s.t_k;
            self.last_data[1] = Instant::now();
            self.sum.last_t_s = self.sum.last_t_s.max(s.t_s);
        }
        self.sum.tunnel_rows += batch.len() as u64;
        if let Some(c) = &self.ctx.console {
            c.tunnel(batch);
        }
        Ok(())
    }

    fn event(&mut self, t_s: f64, kind: &EventKind, detail: &str) -> Result<(), RecordError> {
        self.w.event(t_s, kind, detail)?;
        self.sum.events += 1;
        if let Some(c) = &self.ctx.console {
            c.event(t_s, kind, detail);
        }
        Ok(())
    }

    /// After each message: the console's marks, the start time, the flush and the status line.
    fn housekeeping(&mut self, queue: (usize, usize)) -> Result<(), RecordError> {
        // Marks and set-point notes from the console, written like any event.
        for (t, kind, detail) in self.ctx.console.as_ref().map(|c| c.take_pending()).unwrap_or_default() {
            self.event(t, &kind, &detail)?;
        }
        if !self.started
            && let Some(at) = self.ctx.run.started_at()
        {
            self.started = true;
            self.ctx.meta.started_at = humantime::format_rfc3339_millis(at).to_string();
            self.w.update_meta(&self.ctx.meta)?;
            tracing::debug!(started_at = %self.ctx.meta.started_at, "the run's start time written to run.toml");
        }
        if self.last_flush.elapsed() >= FLUSH_EVERY {
            self.w.flush().inspect_err(|e| tracing::error!(error = %e, "flushing the run failed"))?;
            tracing::trace!(
                loadcell_rows = self.sum.loadcell_rows,
                tunnel_rows = self.sum.tunnel_rows,
                "flushed"
            );
            self.last_flush = Instant::now();
        }
        let dt = self.last_status.elapsed();
        if dt >= Duration::from_secs(1) {
            self.status(dt, queue);
        }
        Ok(())
    }

    /// Once a second: the rates, staleness and, if asked, the status line.
    fn status(&mut self, dt: Duration, queue: (usize, usize)) {
        let s = dt.as_secs_f64();
        let rates = [
            (self.sum.loadcell_rows - self.last_counts.0) as f64 / s,
            (self.sum.tunnel_rows - self.last_counts.1) as f64 / s,
        ];
        self.last_counts = (self.sum.loadcell_rows, self.sum.tunnel_rows);
        self.last_status = Instant::now();
        self.latest.stale = self.last_data.map(|t| t.elapsed() >= Duration::from_secs(1));
        if self.ctx.status_line {
            let line = status_line(
                self.ctx.run.now_s(),
                rates,
                &self.ctx.stats[0].snapshot(),
                &self.ctx.stats[1].snapshot(),
                &self.latest,
                queue,
            );
            // A terminal that went away (a closed pipe, a hung-up ssh
            // session) loses the line, never the run.
            let mut err = std::io::stderr().lock();
            let _ = writeln!(err, "{line}");
        }
    }

    /// The last live frames, the `stop` event, the final counters in `run.toml`, the sync.
    fn finish(mut self) -> Result<RecorderSummary, RecordError> {
        if let Some((t, m, n)) = self.lc_bin.take() {
            self.send_live(Live::Loadcell { t_s: t, ft: m, n });
        }
        if let Some((t, m, n)) = self.tun_bin.take() {
            self.send_live(Live::Tunnel { t_s: t, q_pa: m[0], t_k: m[1], rho_kgm3: m[2], v_ms: m[3], n });
        }
        // Marks and set-point notes queued since the last message are written before `stop`.
        for (t, kind, detail) in self.ctx.console.as_ref().map(|c| c.take_pending()).unwrap_or_default() {
            self.event(t, &kind, &detail)?;
        }
        let mut sum = self.sum;
        sum.loadcell = self.ctx.stats[0].snapshot();
        sum.tunnel = self.ctx.stats[1].snapshot();
        let (a, b) = (sum.loadcell, sum.tunnel);
        let stop_reason = self.stop_reason;
        self.w.event(
            sum.last_t_s,
            &EventKind::Stop,
            &format!(
                "{stop_reason}; loadcell {} rows (lost {}, duplicates {}, overrun {}), tunnel {} rows (lost {}, bad lines {})",
                sum.loadcell_rows, a.lost, a.duplicates, a.overrun, sum.tunnel_rows, b.lost, b.bad_lines
            ),
        )?;
        sum.events += 1;
        let recorded = recorded_table(&sum, &stop_reason);
        self.ctx.meta.extra.insert("recorded".into(), toml::Value::Table(recorded));
        self.w.update_meta(&self.ctx.meta)?;
        sum.stop_reason = stop_reason;
        sum.no_data = [("loadcell", sum.loadcell_rows), ("tunnel", sum.tunnel_rows)]
            .into_iter()
            .filter(|(_, n)| *n == 0)
            .map(|(s, _)| s.to_owned())
            .collect();
        tracing::debug!("syncing the run's files");
        self.w.finish()?;
        Ok(sum)
    }
}

/// The final counters for `run.toml` (`[recorded.loadcell]` and
/// `[recorded.tunnel]`), so the reduction's inventory can report them.
fn recorded_table(sum: &RecorderSummary, stop_reason: &str) -> toml::Table {
    let mut recorded = toml::Table::new();
    for (name, snap) in [("loadcell", &sum.loadcell), ("tunnel", &sum.tunnel)] {
        if let Ok(v) = toml::Value::try_from(snap) {
            recorded.insert(name.into(), v);
        }
    }
    recorded.insert("stop_reason".into(), toml::Value::String(stop_reason.to_owned()));
    // A stream that delivered nothing is said so in words, not only by a 0.
    let empty: Vec<toml::Value> = [("loadcell", sum.loadcell_rows), ("tunnel", sum.tunnel_rows)]
        .into_iter()
        .filter(|(_, n)| *n == 0)
        .map(|(s, _)| toml::Value::String(s.into()))
        .collect();
    if !empty.is_empty() {
        recorded.insert("no_data".into(), toml::Value::Array(empty));
    }
    recorded
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_average_twentieths_of_a_second() {
        let mut b: Bin<1> = Bin::default();
        let mut out = Vec::new();
        for k in 0..200 {
            // 1 kHz for 0.2 s: value = bin number.
            let t = k as f64 * 0.001;
            if let Some(f) = b.add(t, [(t * 20.0).floor()]) {
                out.push(f);
            }
        }
        out.extend(b.take());
        assert_eq!(out.len(), 4);
        for (i, (t, m, n)) in out.iter().enumerate() {
            assert!((t - (i as f64 + 0.5) / 20.0).abs() < 1e-12);
            assert_eq!(m[0], i as f64);
            assert_eq!(*n, 50);
        }
    }
}
