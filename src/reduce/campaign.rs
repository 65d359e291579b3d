//! A campaign folder reduced: runs found, read in parallel, tares matched,
//! points computed.
//!
//! Runs are the sub-folders holding a `run.toml`. The tunnel configuration
//! comes from (first found) the command line, the campaign's
//! `campaign.toml` key `tunnel`, or the built-in NCSU tunnel; the model
//! catalogue from `campaign.toml`'s `models` or the built-in one. Each run is
//! binned in one pass per file (both files at once, all runs in parallel via
//! rayon); tare runs are reduced to tare curves; model runs take their
//! `tare_run` (or the campaign's one tare run at the same α, β).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use anyhow::{Context, bail};
use rayon::prelude::*;
use sha2::{Digest, Sha256};

use crate::air;
use crate::config::{ModelCatalogue, TunnelConfig};
use crate::record::{self, EventRow, RunKind, RunMeta};

use super::bins::{self, Binned, LoadcellBin, TunnelBin};
use super::coefficients::{self, PointInputs, PointResult};
use super::drift::{self, DriftLine};
use super::plateau::{self, Plateau, PlateauKind};
use super::tare::TareCurve;

/// How to reduce.
#[derive(Debug, Clone, Default)]
pub struct ReduceOptions {
    /// Tunnel file overriding the campaign's.
    pub tunnel: Option<PathBuf>,
    /// Model catalogue overriding the campaign's.
    pub models: Option<PathBuf>,
    /// Bin width, s (default 0.1).
    pub bin_s: Option<f64>,
    /// Show a progress bar on stderr.
    pub progress: bool,
    /// Hash every input file (SHA-256) for the report's provenance. Off for a
    /// bare `wtdaq reduce`, where it would cost a sixth of the time.
    pub hash_inputs: bool,
}

/// A file the results depend on, with its hash (provenance).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct InputFile {
    /// Path.
    pub path: PathBuf,
    /// Size, bytes.
    pub bytes: u64,
    /// SHA-256, hex (empty unless [`ReduceOptions::hash_inputs`]).
    pub sha256: String,
}

/// What a run contained, for the inventory.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct RunInventory {
    /// Load-cell samples read.
    pub loadcell_samples: u64,
    /// Tunnel samples read.
    pub tunnel_samples: u64,
    /// Load-cell samples lost (gaps in seq).
    pub loadcell_lost: u64,
    /// Tunnel samples lost.
    pub tunnel_lost: u64,
    /// Load-cell gaps.
    pub loadcell_gaps: usize,
    /// Tunnel gaps.
    pub tunnel_gaps: usize,
    /// A stream ended in a partial line (the recorder was killed).
    pub partial_last_line: bool,
    /// Run length, s.
    pub duration_s: f64,
    /// Events by kind.
    pub event_counts: BTreeMap<String, usize>,
    /// Load-cell samples with a non-zero status word (from events).
    pub status_events: usize,
    /// Bins whose extreme reached the load cell's range.
    pub saturated_bins: usize,
    /// Bytes of the two stream files.
    pub bytes: u64,
    /// The recorder's own final counters were found in run.toml (`[recorded]`).
    pub recorder_counts: bool,
    /// Bad text lines, CRC failures and malformed records the recorder dropped.
    pub bad_lines: u64,
    /// Of those, CRC failures.
    pub crc_errors: u64,
    /// Duplicates the recorder dropped.
    pub duplicates: u64,
    /// Samples dropped because the recorder queue was full.
    pub overrun: u64,
    /// Samples with a non-zero device status word.
    pub status_nonzero: u64,
    /// Saturation episodes.
    pub saturations: u64,
}

/// The recorder's counters from `run.toml`'s `[recorded.loadcell]` and
/// `[recorded.tunnel]` tables, summed over both streams.
fn recorder_counts(meta: &RunMeta, inv: &mut RunInventory) {
    let Some(rec) = meta.extra.get("recorded").and_then(|v| v.as_table()) else { return };
    let get = |k: &str| -> u64 {
        ["loadcell", "tunnel"]
            .iter()
            .filter_map(|s| rec.get(*s)?.as_table()?.get(k)?.as_integer())
            .map(|n| n.max(0) as u64)
            .sum()
    };
    inv.recorder_counts = true;
    inv.crc_errors = get("crc_errors");
    inv.bad_lines = get("bad_lines") + inv.crc_errors + get("bad_records");
    inv.duplicates = get("duplicates");
    inv.overrun = get("overrun");
    inv.status_nonzero = get("status_nonzero");
    inv.saturations = get("saturations");
}

/// One run, reduced.
#[derive(Debug, Clone, PartialEq)]
pub struct RunReduction {
    /// Its `run.toml` (with campaign defaults).
    pub meta: RunMeta,
    /// Its folder.
    pub dir: PathBuf,
    /// Load-cell bins.
    pub loadcell: Binned<LoadcellBin>,
    /// Tunnel bins.
    pub tunnel: Binned<TunnelBin>,
    /// Events.
    pub events: Vec<EventRow>,
    /// Every plateau found (zeros, points, points below the minimum q).
    pub plateaus: Vec<Plateau>,
    /// The zero line.
    pub drift: DriftLine,
    /// The run's reduced tare points (tare runs only).
    pub tare_curve: Option<TareCurve>,
    /// Reference diameter, m (model runs).
    pub diameter_m: Option<f64>,
    /// Reference area, m².
    pub area_m2: Option<f64>,
    /// Blockage ratio, %.
    pub blockage_pct: Option<f64>,
    /// What the run contained.
    pub inventory: RunInventory,
    /// Things worth saying about this run.
    pub warnings: Vec<String>,
}

/// A campaign, reduced.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignResult {
    /// Campaign name (its folder's name).
    pub campaign: String,
    /// Its folder.
    pub dir: PathBuf,
    /// The tunnel used.
    pub tunnel: TunnelConfig,
    /// Where the tunnel configuration came from.
    pub tunnel_source: String,
    /// Every model point at or above the minimum q, by run then point.
    pub points: Vec<PointResult>,
    /// Every run.
    pub runs: Vec<RunReduction>,
    /// Campaign-level warnings (run warnings included, prefixed with the run).
    pub warnings: Vec<String>,
    /// Every input file with its hash.
    pub inputs: Vec<InputFile>,
}

/// Hash a file.
pub fn sha256_file(path: &Path) -> anyhow::Result<InputFile> {
    let mut f = std::fs::File::open(path).with_context(|| format!("{}: cannot open", path.display()))?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    let mut bytes = 0u64;
    loop {
        let n = std::io::Read::read(&mut f, &mut buf)
            .with_context(|| format!("{}: cannot read", path.display()))?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
        bytes += n as u64;
    }
    let sha256 = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    Ok(InputFile { path: path.to_owned(), bytes, sha256 })
}

/// The run folders of a campaign, sorted by name.
pub fn find_runs(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    if !dir.is_dir() {
        bail!("{}: not a campaign folder (expected a folder of runs, each with a run.toml)", dir.display());
    }
    let mut runs: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("{}: cannot list", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join(record::RUN_TOML).is_file())
        .collect();
    runs.sort();
    if runs.is_empty() {
        bail!("{}: no runs found (expected sub-folders with a run.toml)", dir.display());
    }
    Ok(runs)
}

/// Campaign-level configuration: tunnel and model catalogue.
pub fn campaign_config(
    dir: &Path,
    opts: &ReduceOptions,
) -> anyhow::Result<(TunnelConfig, String, ModelCatalogue)> {
    let ctoml = dir.join(record::CAMPAIGN_TOML);
    let table = if ctoml.is_file() { Some(record::read_table(&ctoml)?) } else { None };
    let key = |k: &str| table.as_ref().and_then(|t| t.get(k)).and_then(|v| v.as_str()).map(|s| dir.join(s));
    let tunnel_path = opts.tunnel.clone().or_else(|| key("tunnel"));
    let (tunnel, source) = match tunnel_path {
        Some(p) => (TunnelConfig::load(&p)?, p.display().to_string()),
        None => (TunnelConfig::ncsu(), "built-in calibration/ncsu-subsonic.toml".to_owned()),
    };
    let models = match opts.models.clone().or_else(|| key("models")) {
        Some(p) => ModelCatalogue::load(&p)?,
        None => ModelCatalogue::builtin(),
    };
    Ok((tunnel, source, models))
}

/// Read and bin one run and find its plateaus and zeros (no tare, no points yet).
pub fn reduce_run(
    run_dir: &Path,
    tunnel: &TunnelConfig,
    models: &ModelCatalogue,
    bin_s: f64,
    progress: &(dyn Fn(u64) + Sync),
) -> anyhow::Result<RunReduction> {
    let meta = RunMeta::load(run_dir)?;
    let lpath = run_dir.join(record::LOADCELL_CSV);
    let tpath = run_dir.join(record::TUNNEL_CSV);
    let (lc, tn) =
        rayon::join(|| bins::bin_loadcell(&lpath, bin_s, progress), || bins::bin_tunnel(&tpath, bin_s));
    let (lc, tn) = (lc?, tn?);
    progress(tn.bytes);
    let (events, _) = record::read_events(&run_dir.join(record::EVENTS_CSV))?;
    reduce_binned(meta, run_dir, lc, tn, events, tunnel, models, bin_s)
}

/// A run already binned, reduced: plateaus, zeros, tare curve, inventory and
/// warnings. [`reduce_run`] calls it after reading the files; the live
/// console (docs/contracts.md §7) calls it on the bins recorded so far.
#[allow(clippy::too_many_arguments)]
pub fn reduce_binned(
    meta: RunMeta,
    run_dir: &Path,
    lc: Binned<LoadcellBin>,
    tn: Binned<TunnelBin>,
    events: Vec<EventRow>,
    tunnel: &TunnelConfig,
    models: &ModelCatalogue,
    bin_s: f64,
) -> anyhow::Result<RunReduction> {
    let mut warnings = Vec::new();
    let plateaus = plateau::find_plateaus(&tn.bins, bin_s, tunnel, &events);
    let (z0, z1) = plateau::zero_windows(&plateaus, tn.bins.len());
    let drift = DriftLine {
        start: z0.and_then(|w| drift::zero_of(&lc.bins, &w)),
        end: z1.and_then(|w| drift::zero_of(&lc.bins, &w)),
    };
    match (drift.start.is_some(), drift.end.is_some()) {
        (true, true) => {}
        (true, false) => warnings.push(
            "no closing wind-off window: zero taken from the opening one alone, not drift-corrected".into(),
        ),
        (false, true) => warnings.push("no opening wind-off window: zero from the closing one alone".into()),
        (false, false) => warnings
            .push("no wind-off window at either end: no zero removed beyond the recorder's bias".into()),
    }
    if lc.partial_last_line || tn.partial_last_line {
        warnings.push(
            "a stream ends in a partial line (recorder stopped mid-write); read up to the last whole line"
                .into(),
        );
    }
    if lc.lost > 0 {
        warnings.push(format!("{} load-cell samples lost in {} gaps", lc.lost, lc.gaps.len()));
    }
    if tn.lost > 0 {
        warnings.push(format!("{} tunnel samples lost in {} gaps", tn.lost, tn.gaps.len()));
    }
    let spec = models.get(&meta.model);
    let diameter_m = meta.diameter_m.or(spec.map(|s| s.diameter_m));
    let area_m2 =
        meta.reference_area_m2.or(spec.and_then(|s| s.reference_area_m2)).or(diameter_m.map(air::disc_area));
    if meta.kind == RunKind::Model && diameter_m.is_none() {
        bail!(
            "{}: key `diameter_m` is missing and model `{}` is not in the catalogue (expected the reference diameter in metres)",
            run_dir.join(record::RUN_TOML).display(),
            meta.model
        );
    }
    let range = tunnel.range6();
    let saturated_bins = lc
        .bins
        .iter()
        .filter(|b| b.n > 0 && (0..6).any(|i| b.max[i].abs() >= range[i] || b.min[i].abs() >= range[i]))
        .count();
    if saturated_bins > 0 {
        warnings.push(format!("{saturated_bins} bins reach the load cell's range (saturation)"));
    }
    let mut event_counts = BTreeMap::new();
    for e in &events {
        *event_counts.entry(e.kind.clone()).or_insert(0) += 1;
    }
    let mut inventory = RunInventory {
        loadcell_samples: lc.samples,
        tunnel_samples: tn.samples,
        loadcell_lost: lc.lost,
        tunnel_lost: tn.lost,
        loadcell_gaps: lc.gaps.len(),
        tunnel_gaps: tn.gaps.len(),
        partial_last_line: lc.partial_last_line || tn.partial_last_line,
        duration_s: lc.t_last_s.max(tn.t_last_s),
        status_events: events.iter().filter(|e| e.kind == "status").count(),
        event_counts,
        saturated_bins,
        bytes: lc.bytes + tn.bytes,
        ..Default::default()
    };
    recorder_counts(&meta, &mut inventory);
    let tare_curve = (meta.kind == RunKind::Tare).then(|| {
        let pts = plateaus
            .iter()
            .filter(|p| p.kind != PlateauKind::WindOff)
            .filter_map(|p| coefficients::tare_point(&lc.bins, &tn.bins, p, &drift, tunnel))
            .collect();
        TareCurve::new(&meta.run_id, pts)
    });
    let blockage_pct = area_m2.map(|a| 100.0 * air::blockage_ratio(a, tunnel.section_area_m2()));
    if let Some(b) = blockage_pct
        && meta.kind == RunKind::Model
        && b > 1.0
    {
        warnings.push(format!("blockage ratio {b:.2} % is above 1 %: a blockage correction is needed"));
    }
    Ok(RunReduction {
        meta,
        dir: run_dir.to_owned(),
        loadcell: lc,
        tunnel: tn,
        events,
        plateaus,
        drift,
        tare_curve,
        diameter_m,
        area_m2,
        blockage_pct,
        inventory,
        warnings,
    })
}

/// The points of one model run: every `Point` plateau reduced (zero, tare,
/// coefficients), numbered from 1. `wtdaq reduce` and the live console
/// (docs/contracts.md §7) both call this.
pub fn model_points(
    run: &RunReduction,
    tare: Option<&TareCurve>,
    d_m: f64,
    u_d_m: f64,
    area_m2: f64,
    tunnel: &TunnelConfig,
    bin_s: f64,
) -> Vec<PointResult> {
    let m = &run.meta;
    let mut points = Vec::new();
    for p in run.plateaus.iter().filter(|p| p.kind == PlateauKind::Point) {
        let inp = PointInputs {
            loadcell: &run.loadcell.bins,
            tunnel: &run.tunnel.bins,
            bin_s,
            plateau: p,
            drift: &run.drift,
            tare,
            alpha_deg: m.alpha_deg,
            beta_deg: m.beta_deg,
            d_m,
            u_d_m,
            area_m2,
            cfg: tunnel,
        };
        if let Some(mut r) = coefficients::reduce_point(&inp) {
            r.model = m.model.clone();
            r.run_id = m.run_id.clone();
            r.point = points.len() + 1;
            points.push(r);
        }
    }
    points
}

/// Reduce a whole campaign folder.
pub fn reduce_campaign(dir: &Path, opts: &ReduceOptions) -> anyhow::Result<CampaignResult> {
    let (tunnel, tunnel_source, models) = campaign_config(dir, opts)?;
    let bin_s = opts.bin_s.unwrap_or(bins::DEFAULT_BIN_S);
    let run_dirs = find_runs(dir)?;
    let total: u64 = run_dirs
        .iter()
        .flat_map(|r| [r.join(record::LOADCELL_CSV), r.join(record::TUNNEL_CSV)])
        .filter_map(|p| std::fs::metadata(p).ok().map(|m| m.len()))
        .sum();
    let bar = if opts.progress {
        let b = indicatif::ProgressBar::new(total);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{msg} [{bar:40}] {bytes}/{total_bytes} {bytes_per_sec} eta {eta}",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        b.set_message("reducing");
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let done = AtomicU64::new(0);
    let progress = |n: u64| {
        let d = done.fetch_add(n, Ordering::Relaxed) + n;
        bar.set_position(d.min(total));
    };
    let runs: Vec<RunReduction> = run_dirs
        .par_iter()
        .map(|r| reduce_run(r, &tunnel, &models, bin_s, &progress))
        .collect::<anyhow::Result<_>>()?;
    bar.finish_and_clear();

    let mut warnings = Vec::new();
    let tares: BTreeMap<&str, &RunReduction> =
        runs.iter().filter(|r| r.meta.kind == RunKind::Tare).map(|r| (r.meta.run_id.as_str(), r)).collect();
    let mut points = Vec::new();
    for run in runs.iter().filter(|r| r.meta.kind == RunKind::Model) {
        let m = &run.meta;
        let tare = match &m.tare_run {
            Some(id) => match tares.get(id.as_str()) {
                Some(t) => Some(*t),
                None => bail!(
                    "{}: key `tare_run` names `{id}`, which is not a tare run of this campaign (tare runs: {})",
                    run.dir.join(record::RUN_TOML).display(),
                    if tares.is_empty() {
                        "none".to_owned()
                    } else {
                        tares.keys().cloned().collect::<Vec<_>>().join(", ")
                    }
                ),
            },
            None => {
                let same: Vec<_> = tares
                    .values()
                    .filter(|t| t.meta.alpha_deg == m.alpha_deg && t.meta.beta_deg == m.beta_deg)
                    .collect();
                if same.len() == 1 {
                    Some(*same[0])
                } else {
                    warnings.push(format!(
                        "{}: no `tare_run` and {} tare runs at alpha {} beta {}: sting load not subtracted",
                        m.run_id,
                        same.len(),
                        m.alpha_deg,
                        m.beta_deg
                    ));
                    None
                }
            }
        };
        if let Some(t) = tare
            && (t.meta.alpha_deg != m.alpha_deg || t.meta.beta_deg != m.beta_deg)
        {
            warnings.push(format!(
                "{}: tare run {} is at alpha {} beta {}, the model at alpha {} beta {}",
                m.run_id, t.meta.run_id, t.meta.alpha_deg, t.meta.beta_deg, m.alpha_deg, m.beta_deg
            ));
        }
        let curve = tare.and_then(|t| t.tare_curve.as_ref());
        let spec = models.get(&m.model);
        let d_m = run.diameter_m.expect("checked in reduce_run");
        let area_m2 = run.area_m2.expect("area follows from diameter");
        let u_d_m = spec.map_or(0.0, |s| s.diameter_u_m);
        let run_points = model_points(run, curve, d_m, u_d_m, area_m2, &tunnel, bin_s);
        let index = run_points.len();
        points.extend(run_points);
        warnings.extend(crate::acquire::live::schedule_warnings(run, &points, &tunnel));
        if index == 0 {
            warnings.push(format!("{}: no steady point at or above {} psf", m.run_id, tunnel.min_q_psf));
        }
        let extrap = points
            .iter()
            .filter(|p| p.run_id == m.run_id && p.tare == super::TareStatus::Extrapolated)
            .count();
        if extrap > 0 {
            warnings.push(format!(
                "{}: {extrap} points outside the tare's q range (tare extrapolated, flagged)",
                m.run_id
            ));
        }
    }
    for r in &runs {
        for w in &r.warnings {
            warnings.push(format!("{}: {w}", r.meta.run_id));
        }
    }
    let mut files = Vec::new();
    let ctoml = dir.join(record::CAMPAIGN_TOML);
    if ctoml.is_file() {
        files.push(ctoml);
    }
    if let Some(t) = opts.tunnel.clone() {
        files.push(t);
    }
    for r in &runs {
        for f in [record::RUN_TOML, record::LOADCELL_CSV, record::TUNNEL_CSV, record::EVENTS_CSV] {
            let p = r.dir.join(f);
            if p.is_file() {
                files.push(p);
            }
        }
    }
    let inputs = if opts.hash_inputs {
        files.par_iter().map(|p| sha256_file(p)).collect::<anyhow::Result<Vec<_>>>()?
    } else {
        files
            .into_iter()
            .map(|path| {
                let bytes = std::fs::metadata(&path).map_or(0, |m| m.len());
                InputFile { path, bytes, sha256: String::new() }
            })
            .collect()
    };
    Ok(CampaignResult {
        campaign: dir.file_name().map_or_else(|| "campaign".into(), |s| s.to_string_lossy().into_owned()),
        dir: dir.to_owned(),
        tunnel,
        tunnel_source,
        points,
        runs,
        warnings,
        inputs,
    })
}
