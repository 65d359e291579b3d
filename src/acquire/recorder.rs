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
use crate::record::{RecordError, RunMeta, RunWriter};

/// The recorder hands rows to the OS once this has passed (checked at each message).
pub const FLUSH_EVERY: Duration = Duration::from_millis(500);

/// Live-view frames, decimated to [`LIVE_HZ`].
pub const LIVE_HZ: f64 = 20.0;

/// One decimated frame for a live view: the mean over 1/[`LIVE_HZ`] s.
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
pub struct RecorderCtx {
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
}

/// Consume the queue until every sender is gone; write, flush, sync.
pub fn run_recorder(
    mut w: RunWriter,
    mut rx: mpsc::Receiver<Msg>,
    mut ctx: RecorderCtx,
) -> Result<RecorderSummary, RecordError> {
    let mut sum = RecorderSummary::default();
    let mut last_flush = Instant::now();
    let mut last_status = Instant::now();
    let mut last_counts = (0u64, 0u64);
    let mut latest = Latest::default();
    let mut last_data = [Instant::now(); 2];
    let mut started = false;
    let mut lc_bin: Bin<6> = Bin::default();
    let mut tun_bin: Bin<4> = Bin::default();
    let live = ctx.live.clone();
    let send_live = |f: Live| {
        if let Some(tx) = &live {
            let _ = tx.send(f);
        }
    };
    let mut stop_reason = String::from("the streams ended");
    while let Some(msg) = rx.blocking_recv() {
        match msg {
            Msg::Loadcell(batch) => {
                for s in &batch {
                    w.loadcell(s)?;
                    if let Some((t, m, n)) = lc_bin.add(s.t_s, s.ft) {
                        send_live(Live::Loadcell { t_s: t, ft: m, n });
                    }
                }
                if let Some(s) = batch.last() {
                    latest.ft = s.ft;
                    last_data[0] = Instant::now();
                    sum.last_t_s = sum.last_t_s.max(s.t_s);
                }
                sum.loadcell_rows += batch.len() as u64;
                if let Some(c) = &ctx.console {
                    c.loadcell(&batch);
                }
            }
            Msg::Tunnel(batch) => {
                for s in &batch {
                    w.tunnel(s)?;
                    if let Some((t, m, n)) = tun_bin.add(s.t_s, [s.q_pa, s.t_k, s.rho_kgm3, s.v_ms]) {
                        send_live(Live::Tunnel {
                            t_s: t,
                            q_pa: m[0],
                            t_k: m[1],
                            rho_kgm3: m[2],
                            v_ms: m[3],
                            n,
                        });
                    }
                }
                if let Some(s) = batch.last() {
                    latest.q_pa = s.q_pa;
                    latest.v_ms = s.v_ms;
                    latest.t_k = s.t_k;
                    last_data[1] = Instant::now();
                    sum.last_t_s = sum.last_t_s.max(s.t_s);
                }
                sum.tunnel_rows += batch.len() as u64;
                if let Some(c) = &ctx.console {
                    c.tunnel(&batch);
                }
            }
            Msg::Event(e) => {
                w.event(e.t_s, &e.kind, &e.detail)?;
                sum.events += 1;
                if let Some(c) = &ctx.console {
                    c.event(e.t_s, &e.kind, &e.detail);
                }
            }
            Msg::Bias { gauges_v, thermistor_v, samples } => {
                let arr = toml::Value::Array(gauges_v.iter().map(|v| toml::Value::Float(*v)).collect());
                ctx.meta.extra.insert("bias_gauges_v".into(), arr);
                if let Some(t) = thermistor_v {
                    ctx.meta.extra.insert("bias_thermistor_v".into(), toml::Value::Float(t));
                }
                ctx.meta.extra.insert("bias_samples".into(), toml::Value::Integer(samples as i64));
                w.update_meta(&ctx.meta)?;
            }
            Msg::Tick => {}
            Msg::Stop(reason) => stop_reason = reason,
        }
        // Marks and set-point notes from the console, written like any event.
        for (t, kind, detail) in ctx.console.as_ref().map(|c| c.take_pending()).unwrap_or_default() {
            w.event(t, &kind, &detail)?;
            sum.events += 1;
            if let Some(c) = &ctx.console {
                c.event(t, &kind, &detail);
            }
        }
        if !started && let Some(at) = ctx.run.started_at() {
            started = true;
            ctx.meta.started_at = humantime::format_rfc3339_millis(at).to_string();
            w.update_meta(&ctx.meta)?;
        }
        if last_flush.elapsed() >= FLUSH_EVERY {
            w.flush()?;
            last_flush = Instant::now();
        }
        let dt = last_status.elapsed();
        if dt >= Duration::from_secs(1) {
            let s = dt.as_secs_f64();
            let rates = [
                (sum.loadcell_rows - last_counts.0) as f64 / s,
                (sum.tunnel_rows - last_counts.1) as f64 / s,
            ];
            last_counts = (sum.loadcell_rows, sum.tunnel_rows);
            last_status = Instant::now();
            latest.stale = last_data.map(|t| t.elapsed() >= Duration::from_secs(1));
            if ctx.status_line {
                let line = status_line(
                    ctx.run.now_s(),
                    rates,
                    &ctx.stats[0].snapshot(),
                    &ctx.stats[1].snapshot(),
                    &latest,
                    (rx.len(), rx.max_capacity()),
                );
                // A terminal that went away (a closed pipe, a hung-up ssh
                // session) loses the line, never the run.
                let mut err = std::io::stderr().lock();
                let _ = writeln!(err, "{line}");
            }
        }
    }
    if let Some((t, m, n)) = lc_bin.take() {
        send_live(Live::Loadcell { t_s: t, ft: m, n });
    }
    if let Some((t, m, n)) = tun_bin.take() {
        send_live(Live::Tunnel { t_s: t, q_pa: m[0], t_k: m[1], rho_kgm3: m[2], v_ms: m[3], n });
    }
    sum.loadcell = ctx.stats[0].snapshot();
    sum.tunnel = ctx.stats[1].snapshot();
    let (a, b) = (sum.loadcell, sum.tunnel);
    w.event(
        sum.last_t_s,
        &EventKind::Stop,
        &format!(
            "{stop_reason}; loadcell {} rows (lost {}, duplicates {}, overrun {}), tunnel {} rows (lost {}, bad lines {})",
            sum.loadcell_rows, a.lost, a.duplicates, a.overrun, sum.tunnel_rows, b.lost, b.bad_lines
        ),
    )?;
    sum.events += 1;
    // The final counters go into run.toml too ([recorded.loadcell] and
    // [recorded.tunnel]), so the reduction's inventory can report them.
    let mut recorded = toml::Table::new();
    for (name, snap) in [("loadcell", &sum.loadcell), ("tunnel", &sum.tunnel)] {
        if let Ok(v) = toml::Value::try_from(snap) {
            recorded.insert(name.into(), v);
        }
    }
    recorded.insert("stop_reason".into(), toml::Value::String(stop_reason.clone()));
    // A stream that delivered nothing is said so in words, not only by a 0.
    let empty: Vec<toml::Value> = [("loadcell", sum.loadcell_rows), ("tunnel", sum.tunnel_rows)]
        .into_iter()
        .filter(|(_, n)| *n == 0)
        .map(|(s, _)| toml::Value::String(s.into()))
        .collect();
    if !empty.is_empty() {
        recorded.insert("no_data".into(), toml::Value::Array(empty));
    }
    ctx.meta.extra.insert("recorded".into(), toml::Value::Table(recorded));
    w.update_meta(&ctx.meta)?;
    sum.stop_reason = stop_reason;
    w.finish()?;
    Ok(sum)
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
