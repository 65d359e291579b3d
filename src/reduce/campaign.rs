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

use crate::air;
use crate::config::{ModelCatalogue, TunnelConfig};
use crate::record::{self, EventRow, RunKind, RunMeta};

use super::bins::{self, Binned, LoadcellBin, SampleLimits, TunnelBin};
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
    /// Where to tell the reduction's progress (bytes read).
    pub progress: crate::progress::Progress,
    /// Hash every input file (SHA-256) for the report's provenance. Off for a
    /// bare `wtdaq reduce`, where it would cost a sixth of the time.
    pub hash_inputs: bool,
    /// Re-taring: (model run, tare run) pairs overriding run.toml's `tare_run`
    /// (`--tare MODEL_RUN=TARE_RUN`). Either may be written `CAMPAIGN/RUN`.
    pub tares: Vec<(String, String)>,
}

/// One campaign folder of a (possibly multi-campaign) reduction.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignSource {
    /// Its name as shown (the folder's name, made unique among the campaigns).
    pub name: String,
    /// Its folder.
    pub dir: PathBuf,
    /// Where its tunnel configuration came from.
    pub tunnel_source: String,
    /// Its tunnel's turbulence factor.
    pub turbulence_factor: f64,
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
    /// The campaign it belongs to (see [`CampaignSource::name`]).
    pub campaign: String,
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
    /// Campaign name (its folder's name; several joined with " + ").
    pub campaign: String,
    /// Its folder (the first campaign's).
    pub dir: PathBuf,
    /// Every campaign reduced, in the order given.
    pub campaigns: Vec<CampaignSource>,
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
    let (sha256, bytes) = crate::digest::sha256_file(path)?;
    Ok(InputFile { path: path.to_owned(), bytes, sha256 })
}

/// The run folders of a campaign, sorted by name.
pub fn find_runs(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    Ok(find_runs_explained(dir)?.0)
}

/// The run folders of a campaign, sorted by name, and a warning for each
/// other sub-folder (one without a `run.toml`, or whose `run.toml` is not a
/// regular file), naming it: a run that is not reduced is never silent.
pub fn find_runs_explained(dir: &Path) -> anyhow::Result<(Vec<PathBuf>, Vec<String>)> {
    if let Some(runs) = crate::archive::run_dirs(dir)? {
        return Ok((runs, Vec::new())); // a Parquet archive: `<archive>/<run_id>` per run
    }
    if !dir.is_dir() {
        bail!("{}: not a campaign folder (expected a folder of runs, each with a run.toml)", dir.display());
    }
    let mut runs = Vec::new();
    let mut skipped = Vec::new();
    for e in std::fs::read_dir(dir).with_context(|| format!("{}: cannot list", dir.display()))? {
        let p = e.with_context(|| format!("{}: cannot list", dir.display()))?.path();
        if !p.is_dir() {
            continue;
        }
        let toml = p.join(record::RUN_TOML);
        if toml.is_file() {
            runs.push(p);
        } else {
            let why = match record::special_file_kind(&toml) {
                Some(what) => format!("its run.toml is {what}, not a regular file"),
                None => "it has no run.toml".to_owned(),
            };
            skipped.push((p, why));
        }
    }
    runs.sort();
    skipped.sort();
    if runs.is_empty() {
        bail!("{}: no runs found (expected sub-folders with a run.toml)", dir.display());
    }
    let warnings =
        skipped.into_iter().map(|(p, why)| format!("folder {} is not reduced: {why}", p.display())).collect();
    Ok((runs, warnings))
}

/// The load cell's rated range of a run, N and N·m: the `max` of its
/// calibration file (run.toml `calibration`, looked up as written, then
/// beside the run and in the campaign folder) when it can be read, else the
/// tunnel file's `loadcell_range_*`. The second value says which.
fn loadcell_range(meta: &RunMeta, run_dir: &Path, tunnel: &TunnelConfig) -> ([f64; 6], Option<PathBuf>) {
    if let Some(cal) = &meta.calibration {
        let p = Path::new(cal);
        let mut candidates = vec![p.to_path_buf(), run_dir.join(p)];
        if let Some(parent) = run_dir.parent() {
            candidates.push(parent.join(p));
        }
        for c in candidates {
            if c.is_file()
                && let Ok(cal) = crate::calibration::Calibration::load(&c)
            {
                let r = cal.max_si();
                if r.iter().all(|x| x.is_finite() && *x > 0.0) {
                    return (r, Some(c));
                }
            }
        }
    }
    (tunnel.range6(), None)
}

/// A warning naming the first few non-physical samples a file held.
fn rejected_warning<B>(file: &str, b: &Binned<B>) -> Option<String> {
    if b.rejected == 0 {
        return None;
    }
    let shown: Vec<String> = b
        .rejected_first
        .iter()
        .take(3)
        .map(|r| format!("line {} (t = {:.4} s): {}", r.line, r.t_s, r.reason))
        .collect();
    let more = b.rejected - shown.len() as u64;
    Some(format!(
        "{file}: {} non-physical sample{} left out of the reduction: {}{}",
        b.rejected,
        if b.rejected == 1 { "" } else { "s" },
        shown.join("; "),
        if more > 0 { format!("; and {more} more") } else { String::new() }
    ))
}

/// Campaign-level configuration: tunnel and model catalogue.
pub fn campaign_config(
    dir: &Path,
    opts: &ReduceOptions,
) -> anyhow::Result<(TunnelConfig, String, ModelCatalogue)> {
    let ctoml = dir.join(record::CAMPAIGN_TOML);
    let table = if ctoml.exists() { Some(record::read_table(&ctoml)?) } else { None };
    for k in ["tunnel", "models"] {
        if let Some(v) = table.as_ref().and_then(|t| t.get(k))
            && !v.is_str()
        {
            bail!(
                "{}: key `{k}` is a {} (`{v}`), expected a string: the path of the {} file, relative to the campaign folder",
                ctoml.display(),
                v.type_str(),
                if k == "tunnel" { "tunnel" } else { "model catalogue" }
            );
        }
    }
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
    // A run folder of CSV files, or a run of a Parquet archive (docs/archive.md).
    let (mut range, mut range_from) = (tunnel.range6(), None);
    let (meta, lc, tn, events) = bins::read_run(
        run_dir,
        bin_s,
        |meta| {
            (range, range_from) = loadcell_range(meta, run_dir, tunnel);
            SampleLimits::for_run(range, tunnel)
        },
        progress,
    )?;
    let mut read_notes = Vec::new();
    read_notes.extend(rejected_warning(record::LOADCELL_CSV, &lc));
    read_notes.extend(rejected_warning(record::TUNNEL_CSV, &tn));
    if lc.rejected > 0 && range_from.is_none() {
        read_notes.push(
            "load-cell limits are twice the tunnel file's `loadcell_range_n`/`loadcell_range_nm` (run.toml names no readable calibration file)"
                .into(),
        );
    }
    let mut run = reduce_binned(meta, run_dir, lc, tn, events, tunnel, models, bin_s, range)?;
    run.warnings.splice(0..0, read_notes);
    Ok(run)
}

/// A run already binned, reduced: plateaus, zeros, tare curve, inventory and
/// warnings. [`reduce_run`] calls it after reading the files; the live
/// console (docs/contracts.md §7) calls it on the bins recorded so far.
/// `range` is the load cell's rated range (N, N·m) that saturation is judged against.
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
    range: [f64; 6],
) -> anyhow::Result<RunReduction> {
    let mut warnings = Vec::new();
    let (plateaus, notes) = plateau::find_plateaus_explained(&tn.bins, bin_s, tunnel, &events);
    warnings.extend(notes);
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
    if spec.is_none() {
        let known: Vec<&str> = models.models.keys().map(String::as_str).collect();
        warnings.push(format!(
            "model `{}` is not in the model catalogue (known: {}){}",
            meta.model,
            known.join(", "),
            match (meta.kind, meta.diameter_m) {
                (RunKind::Model, Some(d)) =>
                    format!("; its diameter {d} m comes from run.toml alone, with no uncertainty"),
                _ => String::new(),
            }
        ));
    }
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
    if let Some(a) = area_m2
        && meta.kind == RunKind::Model
        && a >= tunnel.section_area_m2()
    {
        bail!(
            "{}: the model's reference area {a} m² (key `{}`) is not smaller than the test section's {:.4} m²; expected a model that fits in the tunnel",
            run_dir.join(record::RUN_TOML).display(),
            if meta.reference_area_m2.is_some() { "reference_area_m2" } else { "diameter_m" },
            tunnel.section_area_m2()
        );
    }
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
        *event_counts.entry(e.kind.to_string()).or_insert(0) += 1;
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
        status_events: events.iter().filter(|e| e.kind == crate::record::EventKind::Status).count(),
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
    if let Some(c) = &tare_curve
        && c.points.is_empty()
    {
        warnings.push(
            "tare run without a steady point: it gives no tare curve, and the model runs it serves are not tared"
                .into(),
        );
    }
    let blockage_pct = area_m2.map(|a| 100.0 * air::blockage_ratio(a, tunnel.section_area_m2()));
    if let Some(b) = blockage_pct
        && meta.kind == RunKind::Model
        && b > 1.0
    {
        warnings.push(format!("blockage ratio {b:.2} % is above 1 %: a blockage correction is needed"));
    }
    Ok(RunReduction {
        campaign: String::new(),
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

/// The model's reference geometry for its points.
#[derive(Debug, Clone, Copy)]
pub struct PointGeometry {
    /// Reference diameter d, m.
    pub d_m: f64,
    /// Standard uncertainty of d, m.
    pub u_d_m: f64,
    /// Reference area S, m².
    pub area_m2: f64,
    /// Moment centre along the load cell's z axis, m (run.toml `moment_centre_m`).
    pub moment_centre_m: f64,
}

/// The points of one model run: every `Point` plateau reduced (zero, tare,
/// coefficients), numbered from 1, and a note (prefixed with the run id) for
/// every steady stretch that makes no point and why. `wtdaq reduce` and the
/// live console (docs/contracts.md §7) both call this.
pub fn model_points(
    run: &RunReduction,
    tare: Option<&TareCurve>,
    g: &PointGeometry,
    tunnel: &TunnelConfig,
    bin_s: f64,
) -> (Vec<PointResult>, Vec<String>) {
    let m = &run.meta;
    let mut points = Vec::new();
    let mut notes = Vec::new();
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
            d_m: g.d_m,
            u_d_m: g.u_d_m,
            area_m2: g.area_m2,
            moment_centre_m: g.moment_centre_m,
            cfg: tunnel,
        };
        match coefficients::reduce_point(&inp) {
            Some(mut r) => {
                r.campaign = run.campaign.clone();
                r.model = m.model.clone();
                r.run_id = m.run_id.to_string();
                r.point = points.len() + 1;
                points.push(r);
            }
            None => notes.push(format!(
                "{}: the hold at q = {:.1} Pa from {:.1} s to {:.1} s makes no point: too few load-cell samples in it",
                m.run_id, p.q_pa, p.t_start_s, p.t_end_s
            )),
        }
    }
    for p in run.plateaus.iter().filter(|p| p.kind == PlateauKind::BelowMinQ) {
        notes.push(format!(
            "{}: the hold at q = {:.1} Pa ({:.3} psf) from {:.1} s to {:.1} s makes no point: below the tunnel's minimum q of {} psf",
            m.run_id,
            p.q_pa,
            crate::units::pa_to_psf(p.q_pa),
            p.t_start_s,
            p.t_end_s,
            tunnel.min_q_psf
        ));
    }
    (points, notes)
}

/// Reduce a whole campaign folder.
pub fn reduce_campaign(dir: &Path, opts: &ReduceOptions) -> anyhow::Result<CampaignResult> {
    reduce_campaigns(&[dir.to_owned()], opts)
}

/// A campaign's runs read, before tares are matched.
struct Loaded {
    source: CampaignSource,
    tunnel: TunnelConfig,
    models: ModelCatalogue,
    runs: Vec<RunReduction>,
}

fn tares_of(l: &Loaded) -> Vec<&RunReduction> {
    l.runs.iter().filter(|r| r.meta.kind == RunKind::Tare).collect()
}

/// A run named on the command line or in run.toml: `RUN` or `CAMPAIGN/RUN`.
fn split_ref(s: &str) -> (Option<&str>, &str) {
    match s.rsplit_once('/') {
        Some((c, r)) if !c.is_empty() => (Some(c), r),
        _ => (None, s),
    }
}

/// The moment centre of a run (`moment_centre_m` in run.toml, default 0).
pub fn moment_centre_of(run: &RunReduction) -> anyhow::Result<f64> {
    match run.meta.extra.get("moment_centre_m") {
        None => Ok(0.0),
        Some(v) => match v.as_float().or(v.as_integer().map(|i| i as f64)) {
            Some(h) if h.is_finite() && h.abs() < 100.0 => Ok(h),
            _ => bail!(
                "{}: key `moment_centre_m` is {v}, expected a distance in metres along the load cell's z axis",
                run.dir.join(record::RUN_TOML).display()
            ),
        },
    }
}

/// Reduce several campaign folders together: each is reduced as by
/// [`reduce_campaign`] (its own tunnel, catalogue and tares), and the
/// results are joined, every point and run tagged with its campaign.
pub fn reduce_campaigns(dirs: &[PathBuf], opts: &ReduceOptions) -> anyhow::Result<CampaignResult> {
    if dirs.is_empty() {
        bail!("no campaign folder given (expected at least one folder of runs)");
    }
    let bin_s = opts.bin_s.unwrap_or(bins::DEFAULT_BIN_S);
    if !(bin_s.is_finite() && (0.001..=10.0).contains(&bin_s)) {
        bail!("the bin width must be a number of seconds from 0.001 to 10, found {bin_s}");
    }
    let mut skipped = Vec::new();
    let mut run_dirs: Vec<Vec<PathBuf>> = Vec::new();
    for d in dirs {
        let (runs, why) = find_runs_explained(d)?;
        run_dirs.push(runs);
        skipped.extend(why);
    }
    let total: u64 = run_dirs
        .iter()
        .flatten()
        .flat_map(|r| bins::stream_files(r))
        .filter_map(|p| std::fs::metadata(p).ok().map(|m| m.len()))
        .sum();
    let bar = opts.progress.task("reducing", total, crate::progress::Unit::Bytes);
    let done = AtomicU64::new(0);
    let progress = |n: u64| {
        let d = done.fetch_add(n, Ordering::Relaxed) + n;
        bar.set_position(d.min(total));
    };
    let mut names: Vec<String> = Vec::new();
    let mut loaded = Vec::new();
    for (dir, rdirs) in dirs.iter().zip(&run_dirs) {
        let (tunnel, tunnel_source, models) = campaign_config(dir, opts)?;
        let base = dir.file_name().map_or_else(|| "campaign".into(), |s| s.to_string_lossy().into_owned());
        let mut name = base.clone();
        let mut k = 1;
        while names.contains(&name) {
            k += 1;
            name = format!("{base}_{k}");
        }
        names.push(name.clone());
        let mut runs: Vec<RunReduction> = rdirs
            .par_iter()
            .map(|r| reduce_run(r, &tunnel, &models, bin_s, &progress))
            .collect::<anyhow::Result<_>>()?;
        for r in &mut runs {
            r.campaign = name.clone();
        }
        let source = CampaignSource {
            name,
            dir: dir.to_owned(),
            tunnel_source,
            turbulence_factor: tunnel.turbulence_factor,
        };
        loaded.push(Loaded { source, tunnel, models, runs });
    }
    bar.finish();
    let multi = loaded.len() > 1;

    // Re-taring from the command line: every MODEL_RUN must be a model run.
    let mut overrides: Vec<(usize, String, String)> = Vec::new();
    for (model_ref, tare_ref) in &opts.tares {
        let (camp, id) = split_ref(model_ref);
        let hits: Vec<usize> = loaded
            .iter()
            .enumerate()
            .filter(|(_, l)| camp.is_none_or(|c| c == l.source.name))
            .filter(|(_, l)| l.runs.iter().any(|r| r.meta.kind == RunKind::Model && r.meta.run_id == id))
            .map(|(i, _)| i)
            .collect();
        if hits.is_empty() {
            let known: Vec<String> = loaded
                .iter()
                .flat_map(|l| {
                    l.runs.iter().filter(|r| r.meta.kind == RunKind::Model).map(|r| {
                        if multi {
                            format!("{}/{}", l.source.name, r.meta.run_id)
                        } else {
                            r.meta.run_id.to_string()
                        }
                    })
                })
                .collect();
            bail!(
                "--tare {model_ref}={tare_ref}: `{model_ref}` is not a model run of the campaigns given (model runs: {})",
                if known.is_empty() { "none".to_owned() } else { known.join(", ") }
            );
        }
        for i in hits {
            overrides.push((i, id.to_owned(), tare_ref.clone()));
        }
    }

    let mut warnings = skipped;
    let mut points = Vec::new();
    for (ci, l) in loaded.iter().enumerate() {
        let cname = &l.source.name;
        let pre = |s: &str| if multi { format!("{cname}: {s}") } else { s.to_owned() };
        let own_tares = tares_of(l);
        let tunnel = &l.tunnel;
        for run in l.runs.iter().filter(|r| r.meta.kind == RunKind::Model) {
            let m = &run.meta;
            let ov =
                overrides.iter().rev().find(|(i, id, _)| *i == ci && *id == m.run_id).map(|o| o.2.clone());
            let named = ov.clone().or_else(|| m.tare_run.clone());
            let source = if ov.is_some() {
                "--tare".to_owned()
            } else {
                format!("key `tare_run` in {}", run.dir.join(record::RUN_TOML).display())
            };
            let tare: Option<&RunReduction> = match &named {
                Some(r) => {
                    let (camp, id) = split_ref(r);
                    let found: Vec<&RunReduction> = match camp {
                        Some(c) => loaded
                            .iter()
                            .filter(|x| x.source.name == c)
                            .flat_map(|x| tares_of(x))
                            .filter(|t| t.meta.run_id == id)
                            .collect(),
                        None => {
                            let own: Vec<&RunReduction> =
                                own_tares.iter().copied().filter(|t| t.meta.run_id == id).collect();
                            if own.is_empty() {
                                loaded
                                    .iter()
                                    .flat_map(|x| tares_of(x))
                                    .filter(|t| t.meta.run_id == id)
                                    .collect()
                            } else {
                                own
                            }
                        }
                    };
                    if found.len() == 1 {
                        Some(found[0])
                    } else {
                        let list: Vec<String> = own_tares.iter().map(|t| t.meta.run_id.to_string()).collect();
                        warnings.push(pre(&format!(
                            "{}: {source} names `{r}`, which is {} (tare runs of this campaign: {}); reduced without a tare, every point flagged `missing`",
                            m.run_id,
                            if found.is_empty() { "not a tare run of the campaigns given" } else { "a tare run in several campaigns: write CAMPAIGN/RUN" },
                            if list.is_empty() { "none".to_owned() } else { list.join(", ") }
                        )));
                        None
                    }
                }
                None => {
                    let same: Vec<_> = own_tares
                        .iter()
                        .filter(|t| t.meta.alpha_deg == m.alpha_deg && t.meta.beta_deg == m.beta_deg)
                        .collect();
                    if same.len() == 1 {
                        Some(*same[0])
                    } else {
                        warnings.push(pre(&format!(
                            "{}: no `tare_run` and {} tare runs at alpha {} beta {}: sting load not subtracted",
                            m.run_id,
                            same.len(),
                            m.alpha_deg,
                            m.beta_deg
                        )));
                        None
                    }
                }
            };
            let tare = match tare {
                Some(t) if t.tare_curve.as_ref().is_none_or(|c| c.points.is_empty()) => {
                    warnings.push(pre(&format!(
                        "{}: tare run {} has no steady point to subtract; reduced without a tare, every point flagged `missing`",
                        m.run_id, t.meta.run_id
                    )));
                    None
                }
                t => t,
            };
            if let Some(t) = tare
                && (t.meta.alpha_deg != m.alpha_deg || t.meta.beta_deg != m.beta_deg)
            {
                warnings.push(pre(&format!(
                    "{}: tare run {} is at alpha {} beta {}, the model at alpha {} beta {}",
                    m.run_id, t.meta.run_id, t.meta.alpha_deg, t.meta.beta_deg, m.alpha_deg, m.beta_deg
                )));
            }
            let curve = tare.and_then(|t| t.tare_curve.as_ref());
            let spec = l.models.get(&m.model);
            let d_m = run.diameter_m.expect("checked in reduce_run");
            let moment_centre_m = moment_centre_of(run)?;
            let geometry = PointGeometry {
                d_m,
                u_d_m: spec.map_or(0.0, |s| s.diameter_u_m),
                area_m2: run.area_m2.expect("area follows from diameter"),
                moment_centre_m,
            };
            let (mut run_points, notes) = model_points(run, curve, &geometry, tunnel, bin_s);
            let index = run_points.len();
            for r in &mut run_points {
                r.campaign = cname.clone();
            }
            warnings.extend(notes.iter().map(|n| pre(n)));
            warnings.extend(
                crate::acquire::live::schedule_warnings(run, &run_points, tunnel).iter().map(|w| pre(w)),
            );
            points.extend(run_points);
            if index == 0 {
                warnings.push(pre(&format!(
                    "{}: no steady point at or above {} psf",
                    m.run_id, tunnel.min_q_psf
                )));
            }
            let extrap = points
                .iter()
                .filter(|p| {
                    p.campaign == *cname && p.run_id == m.run_id && p.tare == super::TareStatus::Extrapolated
                })
                .count();
            if extrap > 0 {
                warnings.push(pre(&format!(
                    "{}: {extrap} points outside the tare's q range (tare extrapolated, flagged)",
                    m.run_id
                )));
            }
        }
        for r in &l.runs {
            for w in &r.warnings {
                warnings.push(pre(&format!("{}: {w}", r.meta.run_id)));
            }
        }
    }
    let mut files = Vec::new();
    if let Some(t) = opts.tunnel.clone() {
        files.push(t);
    }
    for l in &loaded {
        let ctoml = l.source.dir.join(record::CAMPAIGN_TOML);
        if ctoml.is_file() {
            files.push(ctoml);
        }
        if crate::archive::is_archive(&l.source.dir) {
            let ids: Vec<_> = l.runs.iter().map(|r| &r.meta.run_id).collect();
            files.extend(crate::archive::input_files(&l.source.dir, &ids));
        }
        for r in &l.runs {
            for f in [record::RUN_TOML, record::LOADCELL_CSV, record::TUNNEL_CSV, record::EVENTS_CSV] {
                let p = r.dir.join(f);
                if p.is_file() {
                    files.push(p);
                }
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
    let campaigns: Vec<CampaignSource> = loaded.iter().map(|l| l.source.clone()).collect();
    let mut it = loaded.into_iter();
    let first = it.next().expect("at least one campaign");
    let (dir, tunnel, tunnel_source) = (first.source.dir.clone(), first.tunnel, first.source.tunnel_source);
    let mut runs = first.runs;
    for l in it {
        runs.extend(l.runs);
    }
    Ok(CampaignResult {
        campaign: campaigns.iter().map(|c| c.name.as_str()).collect::<Vec<_>>().join(" + "),
        dir,
        tunnel,
        tunnel_source,
        points,
        runs,
        warnings,
        inputs,
        campaigns,
    })
}
