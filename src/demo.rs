//! The demo: a whole wind-tunnel campaign on one machine.
//!
//! For each run of the thesis's campaign — the sting alone, the validation
//! sphere, the Box Kite, TED I–III at α = β = 0, and the Box Kite with its
//! own tare at a non-zero attitude — a virtual rig ([`crate::sim`]) is
//! started on loopback and the real acquisition daemon
//! ([`crate::acquire`]) records it, exactly as it would record the tunnel:
//! the daemon cannot tell the rig from instruments. The campaign is then
//! reduced ([`crate::reduce`]) and reported ([`crate::report`]). Time is
//! compressed (`speed`), two runs record at once, and the whole thing takes
//! about a minute.

use std::path::PathBuf;
use std::time::Duration;

use crate::acquire::{AcquireConfig, AcquireError, AcquireSummary, acquire};
use crate::record::{RunIdError, RunKind, RunMeta};
use crate::reduce::{self, CampaignResult, ReduceError, ReduceOptions};
use crate::report::{self, ReferenceError, ReportError, ReportOptions};
use crate::sim::{ClockStart, Faults, LoadcellProtocol, Rig, RigConfig, RigError, SimSchedule, Transport};
use crate::units;

/// What stops the demo: the step that failed, and the run it was recording.
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    /// The runs folder cannot be cleared or created.
    #[error("{path}: cannot {step}: {source}")]
    Io {
        /// The runs folder.
        path: PathBuf,
        /// What was being done.
        step: &'static str,
        /// The cause.
        source: std::io::Error,
    },
    /// The runtime the recordings run on cannot be started.
    #[error("cannot start the demo's runtime: {0}")]
    Runtime(#[source] std::io::Error),
    /// A run's id is not valid.
    #[error(transparent)]
    RunId(#[from] RunIdError),
    /// A run's virtual rig cannot start.
    #[error("starting the virtual rig for {run_id}: {source}")]
    Rig {
        /// The run.
        run_id: String,
        /// Why.
        source: RigError,
    },
    /// A run cannot be recorded.
    #[error("recording {run_id}: {source}")]
    Record {
        /// The run.
        run_id: String,
        /// Why.
        source: Box<AcquireError>,
    },
    /// A recording task panicked or was cancelled.
    #[error("a recording task failed: {0}")]
    Task(#[source] tokio::task::JoinError),
    /// The campaign cannot be reduced.
    #[error(transparent)]
    Reduce(#[from] ReduceError),
    /// The report cannot be written.
    #[error(transparent)]
    Report(#[from] ReportError),
    /// A built-in reference data set is not valid.
    #[error(transparent)]
    Reference(#[from] ReferenceError),
}

/// What the demo does.
#[derive(Debug, Clone)]
pub struct DemoOptions {
    /// Campaign folder to record into (default `runs/demo`; its name is the campaign's).
    pub runs_dir: PathBuf,
    /// Report folder (default `reports/demo`).
    pub report_dir: PathBuf,
    /// Device seconds per host second.
    pub speed: f64,
    /// Hold of each set-point, device s.
    pub hold_s: f64,
    /// Number of set-points, log-spaced over the thesis's 1.2–13.42 psf.
    pub setpoints: usize,
    /// Runs recorded at once.
    pub parallel: usize,
    /// Where to tell the progress of the recordings, the reduction and the report.
    pub progress: crate::progress::Progress,
}

impl Default for DemoOptions {
    fn default() -> DemoOptions {
        DemoOptions {
            runs_dir: PathBuf::from("runs/demo"),
            report_dir: PathBuf::from("reports/demo"),
            speed: 20.0,
            hold_s: 12.0,
            setpoints: 6,
            parallel: 2,
            progress: crate::progress::Progress::none(),
        }
    }
}

/// One run of the campaign.
#[derive(Debug, Clone)]
pub struct DemoRun {
    /// Run folder name.
    pub run_id: &'static str,
    /// Model or tare.
    pub kind: RunKind,
    /// Catalogue name.
    pub model: &'static str,
    /// α, degrees.
    pub alpha_deg: f64,
    /// β, degrees.
    pub beta_deg: f64,
    /// The tare run of a model run.
    pub tare_run: Option<&'static str>,
    /// How the load cell talks.
    pub loadcell: LoadcellProtocol,
}

/// The thesis's campaign (§3.2, chapter 4) plus one attitude case.
pub fn campaign() -> Vec<DemoRun> {
    let r = |run_id, kind, model, a, b, tare_run, loadcell| DemoRun {
        run_id,
        kind,
        model,
        alpha_deg: a,
        beta_deg: b,
        tare_run,
        loadcell,
    };
    use LoadcellProtocol::*;
    use RunKind::*;
    vec![
        r("sting-a0", Tare, "sting", 0.0, 0.0, None, GaugeFrames),
        r("sphere-a0", Model, "sphere", 0.0, 0.0, Some("sting-a0"), GaugeFrames),
        // Gauge frames rather than Net F/T: a TCP stream lets the rig wait for
        // a busy recorder; a UDP datagram with no room to go to is lost.
        r("box-kite-a0", Model, "box-kite", 0.0, 0.0, Some("sting-a0"), GaugeFrames),
        r("ted1-a0", Model, "ted1", 0.0, 0.0, Some("sting-a0"), GaugeFrames),
        r("ted2-a0", Model, "ted2", 0.0, 0.0, Some("sting-a0"), GaugeFrames),
        r("ted3-a0", Model, "ted3", 0.0, 0.0, Some("sting-a0"), GaugeFrames),
        r("sting-a15b10", Tare, "sting", 15.0, 10.0, None, GaugeFrames),
        r("box-kite-a15b10", Model, "box-kite", 15.0, 10.0, Some("sting-a15b10"), GaugeFrames),
    ]
}

/// The demo's schedule: `n` set-points log-spaced over the thesis's analysed
/// range, 1.2 to 13.42 psf (§3.2), the lowest 2 % above the minimum q so that
/// turbulence does not take it under.
pub fn schedule(n: usize, hold_s: f64) -> SimSchedule {
    let (lo, hi) = (1.02 * units::psf_to_pa(1.2), units::psf_to_pa(13.42));
    let n = n.max(2);
    let setpoints = (0..n).map(|i| (lo * (hi / lo).powf(i as f64 / (n - 1) as f64), hold_s)).collect();
    SimSchedule { wind_off_s: 15.0, transition_s: 5.0, setpoints }
}

/// The demo campaign's folder name: `runs/demo`, or `DIR/demo` with `--out DIR`.
pub const CAMPAIGN: &str = "demo";

/// What the demo produced.
#[derive(Debug)]
pub struct DemoSummary {
    /// Each run's acquisition summary.
    pub runs: Vec<(String, AcquireSummary)>,
    /// The reduced campaign.
    pub result: CampaignResult,
    /// The report.
    pub report: report::Report,
    /// What was lost on the way, over every run.
    pub losses: DemoLosses,
    /// Planned set-points the reduction found no steady point for, as
    /// `(run_id, 1-based index, q_pa)`.
    pub missing: Vec<(String, usize, f64)>,
}

/// Samples lost over the whole demo, by how.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DemoLosses {
    /// Samples missing from the sequence numbers (both streams).
    pub lost: u64,
    /// `gap` events.
    pub gaps: u64,
    /// Samples dropped because the recorder's queue was full.
    pub overrun: u64,
    /// Samples with a bad line, CRC or record.
    pub bad: u64,
}

impl DemoLosses {
    /// Nothing lost.
    pub fn is_none(&self) -> bool {
        *self == DemoLosses::default()
    }
}

/// The losses of the runs recorded, with the `gap` events of their reductions.
fn losses_of(runs: &[(String, AcquireSummary)], result: &CampaignResult) -> DemoLosses {
    let mut l = DemoLosses::default();
    for (_, a) in runs {
        for s in [&a.recorder.loadcell, &a.recorder.tunnel] {
            l.lost += s.lost;
            l.overrun += s.overrun;
            l.bad += s.bad_lines + s.crc_errors + s.bad_records;
        }
    }
    l.gaps = result
        .runs
        .iter()
        .flat_map(|r| &r.events)
        .filter(|e| matches!(e.kind, crate::record::EventKind::Gap))
        .count() as u64;
    l
}

/// Every planned set-point of every run without a steady plateau at its q.
fn missing_points(plan: &SimSchedule, result: &CampaignResult) -> Vec<(String, usize, f64)> {
    let mut missing = Vec::new();
    for r in &result.runs {
        let q: Vec<f64> =
            r.plateaus.iter().filter(|p| p.kind == reduce::PlateauKind::Point).map(|p| p.q_pa).collect();
        for (i, &(sp, _)) in plan.setpoints.iter().enumerate() {
            if !q.iter().any(|&x| crate::plan::at_setpoint(&result.tunnel, sp, x)) {
                missing.push((r.meta.run_id.to_string(), i + 1, sp));
            }
        }
    }
    missing
}

async fn record_one(
    run: DemoRun,
    opts: DemoOptions,
    seed: u64,
    bar: std::sync::Arc<crate::progress::Task>,
) -> Result<AcquireSummary, DemoError> {
    let sched = schedule(opts.setpoints, opts.hold_s);
    let cfg = RigConfig {
        model: run.model.into(),
        alpha_deg: run.alpha_deg,
        beta_deg: run.beta_deg,
        schedule: sched,
        speed: opts.speed,
        loadcell: run.loadcell,
        tunnel: Transport::Tcp,
        loadcell_faults: Faults::none(),
        tunnel_faults: Faults::none(),
        seed,
        cal_path: Some(opts.runs_dir.join("sim-gamma-si-130-10.cal")),
        clock: ClockStart::FirstConnect,
        ..RigConfig::default()
    };
    let rig = Rig::start(cfg).map_err(|source| DemoError::Rig { run_id: run.run_id.to_owned(), source })?;
    let mut meta = RunMeta::new(run.run_id.parse()?, run.kind, run.model);
    meta.diameter_m = (run.kind == RunKind::Model).then_some(rig.diameter_m);
    meta.alpha_deg = run.alpha_deg;
    meta.beta_deg = run.beta_deg;
    meta.tare_run = run.tare_run.map(String::from);
    meta.notes =
        Some(format!("wtdaq demo: simulated {} at alpha {} beta {}", run.model, run.alpha_deg, run.beta_deg));
    let out = opts.runs_dir.join(run.run_id);
    let mut acfg = AcquireConfig::new(&rig.loadcell_uri, &rig.tunnel_uri, &out, meta);
    // Stop just before the rig's schedule ends (the closing wind-off is 15 s),
    // by the samples' own clock: a busy machine records the same run, later.
    // The rig waits for the recorder (TCP's flow control) instead of the
    // recorder dropping what it cannot take, and its two streams wait for
    // each other (the rig's device time follows the slower one).
    let host_s = (rig.duration_s - 2.0).max(1.0) / opts.speed;
    acfg.until = Some(((rig.duration_s - 2.0).max(1.0), "the rig's schedule ended".into()));
    acfg.lossless = true;
    let limit_s = 4.0 * host_s + 60.0;
    acfg.duration = Some(Duration::from_secs_f64(limit_s));
    acfg.duration_reason =
        Some(format!("the demo's limit of {limit_s:.0} s was reached before the rig's schedule ended"));
    acfg.signals = false;
    // A busy machine may be slow to serve the rig's first samples.
    acfg.connect_timeout = Duration::from_secs(15);
    let ticker = {
        let bar = bar.clone();
        let total = rig.duration_s;
        tokio::spawn(async move {
            let start = std::time::Instant::now();
            loop {
                tokio::time::sleep(Duration::from_millis(200)).await;
                let frac = (start.elapsed().as_secs_f64() / host_s).min(1.0);
                bar.set_position((frac * total) as u64);
            }
        })
    };
    let summary = acquire(acfg, None)
        .await
        .map_err(|e| DemoError::Record { run_id: run.run_id.to_owned(), source: Box::new(e) });
    ticker.abort();
    bar.finish();
    drop(rig);
    summary
}

/// Record, reduce and report the demo campaign.
pub fn run_demo(opts: &DemoOptions) -> Result<DemoSummary, DemoError> {
    let io = |step| move |source| DemoError::Io { path: opts.runs_dir.clone(), step, source };
    if opts.runs_dir.exists() {
        std::fs::remove_dir_all(&opts.runs_dir).map_err(io("clear the previous demo"))?;
    }
    std::fs::create_dir_all(&opts.runs_dir).map_err(io("create"))?;
    let runs = campaign();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(DemoError::Runtime)?;
    let total = schedule(opts.setpoints, opts.hold_s).duration_s();
    let mut results = Vec::new();
    for chunk in runs.chunks(opts.parallel.max(1)) {
        let handles: Vec<_> = chunk
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let bar = std::sync::Arc::new(opts.progress.task(
                    r.run_id,
                    total as u64,
                    crate::progress::Unit::Seconds,
                ));
                let seed = 1000 + results.len() as u64 + i as u64;
                rt.spawn(record_one(r.clone(), opts.clone(), seed, bar))
            })
            .collect();
        for (h, r) in handles.into_iter().zip(chunk) {
            let s = rt.block_on(h).map_err(DemoError::Task)??;
            results.push((r.run_id.to_owned(), s));
        }
    }
    drop(rt);
    let result = reduce::reduce_campaign(
        &opts.runs_dir,
        &ReduceOptions { progress: opts.progress.clone(), hash_inputs: true, ..Default::default() },
    )?;
    let report = report::write_report(
        &result,
        &opts.report_dir,
        &ReportOptions {
            progress: opts.progress.clone(),
            references: report::reference::builtin()?,
            ..Default::default()
        },
    )?;
    let losses = losses_of(&results, &result);
    let missing = missing_points(&schedule(opts.setpoints, opts.hold_s), &result);
    Ok(DemoSummary { runs: results, result, report, losses, missing })
}
