//! The operator's live console: what `wtdaq acquire` shows while it records
//! (docs/contracts.md §7 and §8).
//!
//! The idea: the recorder hands every sample and event it writes to a
//! [`Console`] as well. The console keeps the same 0.1 s bins `wtdaq reduce`
//! builds from the files (sums, extremes, counts, with the reduction's own
//! [`LoadcellBin::add`] and [`TunnelBin::add`]), so everything it shows is
//! computed from the run as recorded so far:
//!
//! - the 0.1 s means of q, T, ρ, v and the six loads, and each load as a % of
//!   the load cell's rated range (warning at 80 %, alarm at saturation);
//! - whether each instrument is delivering: a stream with no sample for a
//!   second is shown *disconnected* and its numbers are withheld (`null`),
//!   never shown stale;
//! - whether q is steady within the tunnel's tolerance, and for how long;
//! - for a schedule-driven run (`--schedule`), the current and next
//!   set-point with the hold counted down;
//! - the points taken so far: once a second the bins go through
//!   [`reduce_binned`] and [`model_points`], the very functions `wtdaq
//!   reduce` runs on the files, with the tare curve of `--tare-run` when that
//!   run is in the campaign folder (points are flagged "no tare" otherwise).
//!   After the last sample the final points are the offline points, up to
//!   the rounding of the CSV files.
//!
//! The HTTP side ([`server`]) serves one embedded page (`page.html`, no
//! network loads) and `/api/status`, `/api/stream` (server-sent events) and
//! `POST /api/mark`. A mark is queued here and written by the recorder as a
//! `mark` event, the same as any other event, so the reduction honours it.

mod operator;
mod schedule;
mod server;

use std::collections::VecDeque;
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use serde_json::{Value, json};
use tokio::sync::broadcast;

use super::clock::RunClock;
use super::error::AcquireError;
use super::status::StreamStats;
use super::warning::{ConsoleWarning, ConsoleWarningKind};
use crate::config::{ModelCatalogue, TunnelConfig};
use crate::plan::Schedule;
use crate::record::{
    CALIBRATION_CAL, EventKind, EventRow, LoadcellSample, RunKind, RunMeta, SCHEDULE_COPY, TunnelSample,
};
use crate::reduce::live::{
    Binned, DEFAULT_BIN_S, LiveRun, LoadcellBin, MarkMode, PointResult, TareCurve, TunnelBin, bin_index,
    live_points,
};
use crate::units;

pub use schedule::planned_vs_taken;
pub(crate) use server::{Bound, LiveServer, bind, serve};

/// Check a `--live` address and `--live-token` as the console would take
/// them, without binding (for the checks made before anything starts).
pub fn check_live(addr: &str, token: Option<&str>) -> Result<(), AcquireError> {
    server::resolve(addr)?;
    token.map_or(Ok(()), server::check_token)
}

use crate::plan::setpoints_without;
use schedule::steady_of;

/// Default console address (docs/contracts.md §7).
pub const DEFAULT_ADDR: &str = "127.0.0.1:8750";

/// A stream that has delivered nothing for this long is shown disconnected.
pub(crate) const STALE_S: f64 = 1.0;

/// Events kept for the console's log tail.
pub(crate) const EVENT_TAIL: usize = 50;

/// q must be steady this long before it counts as steady, s.
pub(crate) const STEADY_MIN_S: f64 = 1.0;

/// Load as % of range that turns the bar amber.
pub(crate) const WARN_PCT: f64 = 80.0;

/// Copy the calibration and the schedule a run was recorded with into its
/// folder, so it can be reduced again without them (a `sim:` calibration
/// is a temporary file). Refuses to overwrite anything.
pub(crate) fn keep_inputs(
    run_dir: &Path,
    calibration: Option<&Path>,
    schedule: Option<&Path>,
) -> Result<(), AcquireError> {
    let keep = |path: &Path, step| {
        let path = path.to_owned();
        move |source| AcquireError::KeepInput { path, step, source }
    };
    for (src, name) in [(calibration, CALIBRATION_CAL), (schedule, SCHEDULE_COPY)] {
        let Some(src) = src else { continue };
        let dst = run_dir.join(name);
        let bytes = std::fs::read(src).map_err(keep(src, "read it to keep a copy in the run"))?;
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&dst)
            .map_err(keep(&dst, "create it (nothing is overwritten)"))?;
        std::io::Write::write_all(&mut f, &bytes)
            .and_then(|_| f.sync_all())
            .map_err(keep(&dst, "write it"))?;
    }
    Ok(())
}

/// How the console is set up before recording starts.
#[derive(Debug, Clone)]
pub struct ConsoleSetup {
    /// The run's description.
    pub meta: RunMeta,
    /// The tunnel (steadiness tolerance, minimum q, load-cell range).
    pub tunnel: TunnelConfig,
    /// The model catalogue (diameter and its uncertainty).
    pub models: ModelCatalogue,
    /// The tare curve of `--tare-run`, when that run is in the campaign folder.
    pub tare: Option<TareCurve>,
    /// The schedule of a `--schedule` run.
    pub schedule: Option<Schedule>,
}

impl ConsoleSetup {
    /// The setup for a run about to be recorded into `run_dir`: the campaign
    /// folder's tunnel and catalogue (or the built-in ones), and the tare
    /// run's curve if it is already there. Returns the setup and what the
    /// operator should be told (a missing tare run).
    pub fn for_run(
        meta: &RunMeta,
        run_dir: &Path,
        schedule: Option<Schedule>,
    ) -> Result<(ConsoleSetup, Vec<ConsoleWarning>), AcquireError> {
        let campaign = run_dir.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let mut notes = Vec::new();
        // Nothing the preview reads may stop a recording that could go on: a
        // campaign file or a tare run that cannot be read is a warning.
        let (tunnel, models) = match crate::reduce::live::campaign_config(campaign) {
            Ok(c) => c,
            Err(e) => {
                notes.push(ConsoleWarning {
                    kind: ConsoleWarningKind::CampaignUnreadable,
                    message: format!(
                        "the campaign's tunnel or model file in {} cannot be read ({e}): the live \
                         console uses the built-in ones (wtdaq reduce will need it fixed)",
                        campaign.display()
                    ),
                });
                (TunnelConfig::ncsu(), ModelCatalogue::builtin())
            }
        };
        let mut tare = None;
        if meta.kind == RunKind::Model {
            match &meta.tare_run {
                Some(id) => {
                    let dir = campaign.join(id);
                    if dir.join(crate::record::RUN_TOML).is_file() {
                        match crate::reduce::live::tare_curve_of(&dir, &tunnel, &models) {
                            Ok(Some(t)) => tare = Some(t),
                            Ok(None) => notes.push(ConsoleWarning {
                                kind: ConsoleWarningKind::NotATareRun,
                                message: format!(
                                    "tare run `{id}` in {} is not a tare run: live points are shown flagged \"no tare\"",
                                    campaign.display()
                                ),
                            }),
                            Err(e) => notes.push(ConsoleWarning {
                                kind: ConsoleWarningKind::TareRunUnreadable,
                                message: format!(
                                    "tare run `{id}` in {} cannot be read ({e}): the run is recorded; live \
                                     points are shown untared, flagged \"no tare\" (wtdaq reduce will need the tare run fixed)",
                                    campaign.display()
                                ),
                            }),
                        }
                    } else {
                        notes.push(ConsoleWarning {
                            kind: ConsoleWarningKind::TareRunMissing,
                            message: format!(
                                "tare run `{id}` is not yet in {}: live points are shown flagged \"no tare\" (wtdaq reduce will need it)",
                                campaign.display()
                            ),
                        });
                    }
                }
                None => notes.push(ConsoleWarning {
                    kind: ConsoleWarningKind::NoTareRun,
                    message: "no --tare-run: live points are shown flagged \"no tare\"".into(),
                }),
            }
        }
        Ok((ConsoleSetup { meta: meta.clone(), tunnel, models, tare, schedule }, notes))
    }
}

/// What a set-point has come to.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SetpointState {
    /// 1-based index in the schedule.
    pub index: usize,
    /// Held for its whole `hold_s`.
    pub held: bool,
    /// Longest time it was held steady, s.
    pub held_s: f64,
}

/// What the console ends with, for the summary.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct ConsoleSummary {
    /// The console's address, when it was served.
    pub url: Option<String>,
    /// The final points, from the reduction of everything recorded.
    pub points: Vec<PointResult>,
    /// Each planned set-point (schedule-driven runs).
    pub setpoints: Vec<SetpointState>,
    /// Planned set-points without a point (1-based indices).
    pub setpoints_without_point: Vec<usize>,
}

struct StreamView {
    last_wall: Option<Instant>,
}

struct Inner {
    lc: Binned<LoadcellBin>,
    tn: Binned<TunnelBin>,
    events: Vec<EventRow>,
    tail: VecDeque<EventRow>,
    views: [StreamView; 2],
    points: Vec<PointResult>,
    /// q of each point so far (model points, or a tare run's tare curve).
    point_q_pa: Vec<f64>,
    zero: Option<[f64; 6]>,
    tare_flag: &'static str,
    setpoints: Vec<SetpointState>,
    current: usize,
    /// Tunnel bins the schedule tracker has been fed.
    tracked: usize,
    pending: Vec<(f64, EventKind, String)>,
    mark_open: bool,
    /// The wind-off windows, moved on by the tunnel bins.
    wind: operator::WindTrack,
}

/// The console's state: fed by the recorder, read by the HTTP side.
pub(crate) struct Console {
    setup: ConsoleSetup,
    run: Arc<RunClock>,
    stats: [Arc<StreamStats>; 2],
    inner: Mutex<Inner>,
    frames: broadcast::Sender<Arc<str>>,
    range: [f64; 6],
    diameter_m: Option<f64>,
    u_d_m: f64,
    area_m2: Option<f64>,
}

/// The pre-flight summary printed before recording: what will be recorded,
/// from where, against what, and what the operator should know (`notes`,
/// e.g. a tare run not yet in the campaign folder).
pub fn preflight(
    meta: &RunMeta,
    loadcell: &str,
    tunnel: &str,
    schedule: Option<&Schedule>,
    live: bool,
    notes: &[ConsoleWarning],
) -> String {
    let mut out = String::from("pre-flight: will record\n");
    let what = match meta.kind {
        RunKind::Model => format!(
            "  run {}: model {} (d = {} m), alpha {} deg, beta {} deg, tare run {}\n",
            meta.run_id,
            meta.model,
            meta.diameter_m.map_or("unknown".into(), |d| format!("{d}")),
            meta.alpha_deg,
            meta.beta_deg,
            meta.tare_run.as_deref().unwrap_or("none")
        ),
        RunKind::Tare => format!(
            "  run {}: tare (sting alone, {}), alpha {} deg, beta {} deg\n",
            meta.run_id, meta.model, meta.alpha_deg, meta.beta_deg
        ),
    };
    out.push_str(&what);
    out.push_str(&format!("  load cell {loadcell}\n  tunnel    {tunnel}\n"));
    match schedule {
        Some(s) => {
            let hold: f64 = s.setpoints.iter().map(|p| p.hold_s).sum();
            let qs: Vec<String> =
                s.setpoints.iter().map(|p| format!("{:.2}", units::pa_to_psf(p.q_pa))).collect();
            out.push_str(&format!(
                "  schedule: {} set-points ({} psf), {hold:.0} s of holds, kept as {SCHEDULE_COPY}\n",
                s.setpoints.len(),
                qs.join(", ")
            ));
        }
        None => out.push_str("  no schedule: q as the tunnel is run\n"),
    }
    if !live {
        out.push_str("  live console off\n");
    }
    if MarkMode::of_meta(meta) == MarkMode::Replace {
        out.push_str("  marks: marked windows REPLACE the detected points (--marks replace)\n");
    }
    for n in notes {
        out.push_str(&crate::warning::line(n));
        out.push('\n');
    }
    out
}

/// The NI DAQ device behind stream `i` (0 load cell, 1 tunnel), from the
/// run's `loadcell_daqmx` / `tunnel_daqmx` keys; `null` for other sources.
fn device_text(meta: &RunMeta, i: usize) -> Value {
    let key = if i == 0 { "loadcell_daqmx" } else { "tunnel_daqmx" };
    let Some(t) = meta.extra.get(key).and_then(|v| v.as_table()) else { return Value::Null };
    let s = |k: &str| t.get(k).and_then(|v| v.as_str()).unwrap_or("?").to_owned();
    let chans: Vec<&str> = t
        .get("channels")
        .and_then(|v| v.as_array())
        .map_or(Vec::new(), |a| a.iter().filter_map(|c| c.as_str()).collect());
    let clock = t.get("clock_hz").and_then(|v| v.as_float()).map_or("?".into(), |hz| format!("{hz}"));
    let range = t.get("range_v").and_then(|v| v.as_float()).unwrap_or(f64::NAN);
    let shared = if t.get("shared_clock").and_then(|v| v.as_bool()) == Some(true) {
        ", one clock for both"
    } else {
        ""
    };
    json!(format!(
        "NI-DAQmx {} ({}), {}, ±{range} V, clock {clock} Hz{shared}",
        s("device"),
        chans.join(" "),
        s("terminal")
    ))
}

/// `x` as the run's files hold it: printed with `decimals` and read back.
fn as_written(x: f64, decimals: usize) -> f64 {
    format!("{x:.decimals$}").parse().unwrap_or(x)
}

fn num(x: f64) -> Value {
    if x.is_finite() { json!(x) } else { Value::Null }
}

impl Console {
    /// A console for a run on `run`'s clock with these stream counters
    /// (load cell, tunnel).
    pub(crate) fn new(setup: ConsoleSetup, run: Arc<RunClock>, stats: [Arc<StreamStats>; 2]) -> Arc<Console> {
        let spec = setup.models.get(&setup.meta.model);
        let diameter_m = setup.meta.diameter_m.or(spec.map(|s| s.diameter_m));
        let area_m2 = setup
            .meta
            .reference_area_m2
            .or(spec.and_then(|s| s.reference_area_m2))
            .or(diameter_m.map(crate::air::disc_area));
        let n_sp = setup.schedule.as_ref().map_or(0, |s| s.setpoints.len());
        let tare_flag = if setup.tare.is_some() { "tare" } else { "no tare" };
        let (frames, _) = broadcast::channel(256);
        Arc::new(Console {
            range: setup.tunnel.range6(),
            u_d_m: spec.map_or(0.0, |s| s.diameter_u_m),
            diameter_m,
            area_m2,
            setup,
            run,
            stats,
            inner: Mutex::new(Inner {
                lc: Binned { bin_s: DEFAULT_BIN_S, ..Default::default() },
                tn: Binned { bin_s: DEFAULT_BIN_S, ..Default::default() },
                events: Vec::new(),
                tail: VecDeque::new(),
                views: [StreamView { last_wall: None }, StreamView { last_wall: None }],
                points: Vec::new(),
                point_q_pa: Vec::new(),
                zero: None,
                tare_flag,
                setpoints: (1..=n_sp)
                    .map(|index| SetpointState { index, held: false, held_s: 0.0 })
                    .collect(),
                current: 0,
                tracked: 0,
                pending: Vec::new(),
                mark_open: false,
                wind: operator::WindTrack::default(),
            }),
            frames,
        })
    }

    /// The run time now: that of the latest sample recorded (the run's one
    /// clock, docs/contracts.md §1), or the host clock before any sample.
    fn now_s(&self, g: &Inner) -> f64 {
        if g.lc.samples + g.tn.samples > 0 { g.lc.t_last_s.max(g.tn.t_last_s) } else { self.run.now_s() }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Load-cell samples as recorded.
    pub(crate) fn loadcell(&self, batch: &[LoadcellSample]) {
        let mut g = self.lock();
        for s in batch {
            // Binned at the time as written, so a sample falls in the bin the
            // reduction of the file puts it in.
            let t_s = as_written(s.t_s, 6);
            let k = bin_index(t_s, g.lc.bin_s);
            if k >= g.lc.bins.len() {
                g.lc.bins.resize(k + 1, LoadcellBin::default());
            }
            g.lc.bins[k].add(t_s, &s.ft);
            g.lc.t_last_s = t_s;
        }
        g.lc.samples += batch.len() as u64;
        if !batch.is_empty() {
            g.views[0].last_wall = Some(Instant::now());
        }
    }

    /// Tunnel samples as recorded.
    pub(crate) fn tunnel(&self, batch: &[TunnelSample]) {
        let mut g = self.lock();
        for s in batch {
            // The values as `tunnel.csv` holds them (crate::record::PRECISION).
            let p = &crate::record::PRECISION;
            let s = TunnelSample {
                t_s: as_written(s.t_s, 6),
                seq: s.seq,
                q_pa: as_written(s.q_pa, p.q_pa),
                t_k: units::degc_to_k(as_written(units::k_to_degc(s.t_k), p.temp)),
                rho_kgm3: as_written(s.rho_kgm3, p.rho_kgm3),
                v_ms: as_written(s.v_ms, p.v_ms),
            };
            let k = bin_index(s.t_s, g.tn.bin_s);
            if k >= g.tn.bins.len() {
                g.tn.bins.resize(k + 1, TunnelBin::default());
            }
            g.tn.bins[k].add(&s);
            g.tn.t_last_s = s.t_s;
        }
        g.tn.samples += batch.len() as u64;
        if !batch.is_empty() {
            g.views[1].last_wall = Some(Instant::now());
        }
        let Inner { wind, tn, .. } = &mut *g;
        wind.advance(&tn.bins, tn.bin_s, self.setup.tunnel.wind_off_q_pa);
        self.track_schedule(&mut g);
    }

    /// An event as recorded.
    pub(crate) fn event(&self, t_s: f64, kind: &EventKind, detail: &str) {
        let t_s = as_written(t_s, 6);
        let row = EventRow { t_s, kind: kind.clone(), detail: detail.to_owned() };
        let frame: Arc<str> = format!("event: event\ndata: {}\n\n", json!(row)).into();
        let mut g = self.lock();
        g.tail.push_back(row.clone());
        if g.tail.len() > EVENT_TAIL {
            g.tail.pop_front();
        }
        g.events.push(row);
        drop(g);
        let _ = self.frames.send(frame);
    }

    /// Events the console wants written (marks, set-points), for the recorder.
    pub(crate) fn take_pending(&self) -> Vec<(f64, EventKind, String)> {
        std::mem::take(&mut self.lock().pending)
    }

    /// An operator's mark (`start`, `end`, or empty to toggle) at the current
    /// run time; returns the event as it will be written.
    pub(crate) fn mark(&self, kind: &str) -> Result<EventRow, UnknownMark> {
        let mut g = self.lock();
        let t_s = self.now_s(&g);
        let detail = match kind.trim() {
            "start" => "start",
            "end" => "end",
            "" | "toggle" => {
                if g.mark_open {
                    "end"
                } else {
                    "start"
                }
            }
            other => {
                // Said back in part only: the answer never echoes a long body.
                let shown: String = other.chars().take(40).collect();
                let more = if shown.len() < other.len() { "…" } else { "" };
                return Err(UnknownMark(format!("{shown}{more}")));
            }
        };
        g.mark_open = detail == "start";
        let detail = format!("{detail} (console)");
        g.pending.push((t_s, EventKind::Mark, detail.clone()));
        Ok(EventRow { t_s, kind: EventKind::Mark, detail })
    }

    /// The frames the SSE clients get (status objects and events, already framed).
    pub(crate) fn subscribe(&self) -> broadcast::Receiver<Arc<str>> {
        self.frames.subscribe()
    }

    /// Run the reduction on the bins so far and keep its points (about once a second).
    pub(crate) fn recompute(&self) {
        let (lc, tn, events) = {
            let g = self.lock();
            (g.lc.clone(), g.tn.clone(), g.events.clone())
        };
        let (points, point_q_pa, zero) = self.points_of(lc, tn, events);
        let mut g = self.lock();
        g.points = points;
        g.point_q_pa = point_q_pa;
        g.zero = zero;
    }

    fn points_of(
        &self,
        lc: Binned<LoadcellBin>,
        tn: Binned<TunnelBin>,
        events: Vec<EventRow>,
    ) -> (Vec<PointResult>, Vec<f64>, Option<[f64; 6]>) {
        let s = &self.setup;
        let run = LiveRun {
            meta: &s.meta,
            tunnel: &s.tunnel,
            models: &s.models,
            range: self.range,
            tare: s.tare.as_ref(),
            diameter_m: self.diameter_m,
            u_d_m: self.u_d_m,
            area_m2: self.area_m2,
        };
        live_points(&run, lc, tn, events)
    }

    /// The final points, after the last sample, and what became of the schedule.
    pub(crate) fn finish(&self, url: Option<String>) -> ConsoleSummary {
        self.recompute();
        let g = self.lock();
        let without = self
            .setup
            .schedule
            .as_ref()
            .map(|s| setpoints_without(s, &g.point_q_pa, &self.setup.tunnel))
            .unwrap_or_default();
        ConsoleSummary {
            url,
            points: g.points.clone(),
            setpoints: g.setpoints.clone(),
            setpoints_without_point: without,
        }
    }

    /// The status object of docs/contracts.md §7. Reads only: the schedule
    /// tracker moves with the samples recorded, never with a read.
    pub(crate) fn status(&self) -> Value {
        self.status_at(Instant::now())
    }

    /// The status as it stands at the host time `now` (which decides whether
    /// a stream is connected or stalled).
    fn status_at(&self, now: Instant) -> Value {
        let g = self.lock();
        let bin_s = g.tn.bin_s;
        let silent_s: [Option<f64>; 2] = std::array::from_fn(|i| {
            g.views[i].last_wall.map(|t| now.saturating_duration_since(t).as_secs_f64())
        });
        let connected: [bool; 2] = std::array::from_fn(|i| silent_s[i].is_some_and(|s| s < STALE_S));
        let stats = [self.stats[0].snapshot(), self.stats[1].snapshot()];
        // The last complete bin is the one before the last (still filling).
        let last_tn = g.tn.bins.len().checked_sub(2).map(|k| g.tn.bins[k]).filter(|b| b.n > 0);
        let last_lc = g.lc.bins.len().checked_sub(2).map(|k| g.lc.bins[k]).filter(|b| b.n > 0);
        let rate = |n: &[u32]| n.iter().map(|&x| x as f64).sum::<f64>() / (n.len().max(1) as f64 * bin_s);
        let recent = |len: usize| len.saturating_sub(11)..len.saturating_sub(1);
        let lc_rate = rate(&g.lc.bins[recent(g.lc.bins.len())].iter().map(|b| b.n).collect::<Vec<_>>());
        let tn_rate = rate(&g.tn.bins[recent(g.tn.bins.len())].iter().map(|b| b.n).collect::<Vec<_>>());
        let stream = |i: usize, rate_hz: f64| {
            let s = &stats[i];
            let (source, source_kind) = operator::source_of(&self.setup.meta, i);
            let (state, silent) = operator::stream_state(silent_s[i], STALE_S);
            json!({
                "connected": connected[i],
                "state": state,
                "silent_s": silent,
                "source": source,
                "source_kind": source_kind,
                "device_rate_hz": operator::device_rate_hz(&self.setup.meta, i),
                "rate_hz": if connected[i] { num(rate_hz) } else { json!(0.0) },
                "samples": s.samples,
                "lost": s.lost,
                "reconnects": s.reconnects,
                "overrun": s.overrun,
                "bad": s.bad_lines + s.crc_errors + s.bad_records,
                "saturations": s.saturations,
                "device": device_text(&self.setup.meta, i),
            })
        };
        let tun = last_tn.filter(|_| connected[1]);
        let mean = |f: fn(&TunnelBin) -> f64| tun.map_or(Value::Null, |b| num(f(&b) / b.n as f64));
        let q_pa = tun.map(|b| b.q_pa());
        let lcb = last_lc.filter(|_| connected[0]);
        let zero = g.zero.unwrap_or([0.0; 6]);
        let loads = lcb.map(|b| {
            let m = b.mean();
            std::array::from_fn::<f64, 6, _>(|i| m[i] - zero[i])
        });
        let pct: [Option<f64>; 6] = std::array::from_fn(|i| match lcb {
            Some(b) if self.range[i] > 0.0 => {
                Some(100.0 * b.max[i].abs().max(b.min[i].abs()) / self.range[i])
            }
            _ => None,
        });
        let load_pct: Vec<Value> = pct.iter().map(|p| p.map_or(Value::Null, num)).collect();
        // Steadiness: how long the 0.1 s means of q have stayed within the
        // tunnel's tolerance of the mean of the last second.
        let (steady, steady_s) =
            if connected[1] { steady_of(&g.tn.bins, bin_s, &self.setup.tunnel) } else { (false, 0.0) };
        let setpoint = self.schedule_view(&g, steady, steady_s, q_pa);
        // The wind-off windows and the one instruction to follow now.
        let wind_off = g.wind.is_off().filter(|_| connected[1]);
        let step = operator::Step::of(&setpoint);
        let sched_done = matches!(step, operator::Step::None | operator::Step::Done);
        let wind_s = self.setup.schedule.as_ref().map(|s| s.wind_off_s);
        let window = operator::WindOffWindow::of(&g.wind, wind_s, sched_done);
        let tunnel_state = operator::stream_state(silent_s[1], STALE_S).0;
        let instruction = operator::instruction(tunnel_state, window, wind_off == Some(true), step);
        let points: Vec<Value> = g
            .points
            .iter()
            .map(|p| {
                json!({
                    "point": p.point, "q_pa": num(p.q_pa), "q_psf": num(units::pa_to_psf(p.q_pa)),
                    "re_eff": num(p.re_eff), "cd": num(p.cd), "u_cd": num(p.u_cd),
                    "t_start_s": num(p.t_start_s), "t_end_s": num(p.t_end_s),
                    "tare": g.tare_flag, "drift_corrected": p.drift_corrected,
                    "window": p.window, "marked": p.window.is_marked(),
                })
            })
            .collect();
        let t_s = self.now_s(&g);
        json!({
            "run_id": self.setup.meta.run_id,
            "model": self.setup.meta.model,
            "kind": self.setup.meta.kind.as_str(),
            "t_s": num(t_s),
            "loadcell": stream(0, lc_rate),
            "tunnel": stream(1, tn_rate),
            "q_pa": q_pa.map_or(Value::Null, num),
            "q_psf": q_pa.map_or(Value::Null, |q| num(units::pa_to_psf(q))),
            "t_c": tun.map_or(Value::Null, |b| num(units::k_to_degc(b.sum_t_k / b.n as f64))),
            "rho_kgm3": mean(|b| b.sum_rho_kgm3),
            "v_ms": mean(|b| b.sum_v_ms),
            "forces_n": loads.map_or(Value::Null, |l| json!([num(l[0]), num(l[1]), num(l[2])])),
            "torques_nm": loads.map_or(Value::Null, |l| json!([num(l[3]), num(l[4]), num(l[5])])),
            "zero_known": g.zero.is_some(),
            "load_pct": load_pct,
            "load_warn_pct": WARN_PCT,
            "load_range": self.range.iter().map(|&r| num(r)).collect::<Vec<_>>(),
            "load_max": operator::load_max(&pct, &self.range),
            "steady": steady,
            "steady_s": num(steady_s),
            "wind_off": wind_off,
            "wind_off_q_pa": num(self.setup.tunnel.wind_off_q_pa),
            "wind_off_window": window.map_or(Value::Null, |w| w.to_json(&g.wind)),
            "instruction": instruction,
            "setpoint": setpoint,
            "points": points,
            "tare": g.tare_flag,
            "events": g.tail.iter().rev().take(20).collect::<Vec<_>>(),
            "mark_open": g.mark_open,
            "marks": MarkMode::of_meta(&self.setup.meta).as_str(),
        })
    }

    /// Decimated history for the whole-run charts: every `every`-th 0.1 s
    /// bin as `[t_s, q_pa, fx, fy, fz, tx, ty, tz]` (zero removed when known).
    pub(crate) fn history(&self, every: usize) -> Value {
        let g = self.lock();
        let zero = g.zero.unwrap_or([0.0; 6]);
        let n = g.tn.bins.len().min(g.lc.bins.len()).saturating_sub(1);
        let rows: Vec<Value> = (0..n)
            .step_by(every.max(1))
            .filter(|&k| g.tn.bins[k].n > 0 && g.lc.bins[k].n > 0)
            .map(|k| {
                let m = g.lc.bins[k].mean();
                let mut row = vec![num(g.tn.bins[k].t_mean()), num(g.tn.bins[k].q_pa())];
                row.extend((0..6).map(|i| num(m[i] - zero[i])));
                Value::Array(row)
            })
            .collect();
        json!({ "rows": rows })
    }

    /// Publish the status to the SSE clients.
    pub(crate) fn publish(&self) {
        if self.frames.receiver_count() == 0 {
            return;
        }
        let frame: Arc<str> = format!("event: status\ndata: {}\n\n", self.status()).into();
        let _ = self.frames.send(frame);
    }
}

/// A mark request that is neither `start`, `end` nor a toggle.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("a mark is `start` or `end`, not `{0}`")]
pub(crate) struct UnknownMark(String);
