//! A campaign folder (or several) reduced: runs found, read in parallel,
//! tares matched, points computed.
//!
//! Each campaign has its own tunnel, model catalogue and tares
//! ([`super::runs`]); each run is binned in one pass per file (both files
//! at once, all runs in parallel via rayon) and reduced ([`super::run`]);
//! each model run takes its tare ([`super::tare_match`]) and gives its
//! points ([`super::points`]); the input files are listed for provenance
//! ([`super::inputs`]). Several campaigns are joined into one result,
//! every point, run and warning tagged with its campaign.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use rayon::prelude::*;

use crate::config::TunnelConfig;

use super::bins;
use super::coefficients::PointResult;
use super::error::ReduceError;
use super::tare_match::{self, Override};
use super::warning::Warning;

pub(crate) use super::campaign_setup::{campaign_config, find_runs_explained};
pub(crate) use super::inputs::InputFile;
pub(crate) use super::points::{PointGeometry, model_points, moment_centre_of};
pub(crate) use super::run_reduction::{ReadRun, RunContext, RunReduction, reduce_binned, reduce_run};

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
    pub warnings: Vec<Warning>,
    /// Every input file with its hash.
    pub inputs: Vec<InputFile>,
}

/// Reduce a whole campaign folder.
pub fn reduce_campaign(dir: &Path, opts: &ReduceOptions) -> Result<CampaignResult, ReduceError> {
    reduce_campaigns(&[dir.to_owned()], opts)
}

/// A campaign's runs read, before tares are matched.
pub(super) struct Loaded {
    /// The campaign.
    pub(super) source: CampaignSource,
    /// Its tunnel.
    pub(super) tunnel: TunnelConfig,
    /// Its runs, in folder order.
    pub(super) runs: Vec<RunReduction>,
}

/// Reduce several campaign folders together: each is reduced as by
/// [`reduce_campaign`] (its own tunnel, catalogue and tares), and the
/// results are joined, every point and run tagged with its campaign.
pub fn reduce_campaigns(dirs: &[PathBuf], opts: &ReduceOptions) -> Result<CampaignResult, ReduceError> {
    // One folder is one campaign, however it is spelled.
    let (dirs, same) = crate::record::distinct_campaigns(dirs)?;
    let Some((first_dir, more_dirs)) = dirs.split_first() else {
        return Err(ReduceError::NoCampaign);
    };
    let bin_s = opts.bin_s.unwrap_or(bins::DEFAULT_BIN_S);
    if !(bin_s.is_finite() && (0.001..=10.0).contains(&bin_s)) {
        return Err(ReduceError::BinWidth { bin_s });
    }
    let (first, more, mut read_warnings) = load(first_dir, more_dirs, opts, bin_s)?;
    let mut warnings: Vec<Warning> = same.into_iter().map(Warning::SameCampaign).collect();
    warnings.append(&mut read_warnings);
    let (tunnel, tunnel_source) = (first.tunnel.clone(), first.source.tunnel_source.clone());
    let loaded: Vec<Loaded> = std::iter::once(first).chain(more).collect();
    let overrides = tare_match::overrides(&loaded, &opts.tares)?;
    let mut points = Vec::new();
    for ci in 0..loaded.len() {
        points.extend(campaign_points(&loaded, ci, &overrides, bin_s, &mut warnings)?);
    }
    let inputs = super::inputs::input_files(opts.tunnel.as_deref(), &loaded, opts.hash_inputs)?;
    let campaigns: Vec<CampaignSource> = loaded.iter().map(|l| l.source.clone()).collect();
    Ok(CampaignResult {
        campaign: campaigns.iter().map(|c| c.name.as_str()).collect::<Vec<_>>().join(" + "),
        dir: first_dir.to_owned(),
        tunnel,
        tunnel_source,
        points,
        runs: loaded.into_iter().flat_map(|l| l.runs).collect(),
        warnings,
        inputs,
        campaigns,
    })
}

/// Find and read every campaign's runs (all runs in parallel, one progress
/// task for the bytes of all), named uniquely: the first campaign, the
/// others, and the warnings about sub-folders that are not runs.
fn load(
    first_dir: &Path,
    more_dirs: &[PathBuf],
    opts: &ReduceOptions,
    bin_s: f64,
) -> Result<(Loaded, Vec<Loaded>, Vec<Warning>), ReduceError> {
    let (first_runs, mut skipped) = find_runs_explained(first_dir)?;
    let mut more_runs: Vec<Vec<PathBuf>> = Vec::new();
    for d in more_dirs {
        let (runs, why) = find_runs_explained(d)?;
        more_runs.push(runs);
        skipped.extend(why);
    }
    let run_dirs = std::iter::once(&first_runs).chain(&more_runs);
    let total: u64 = run_dirs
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
    let mut read = |dir: &Path, rdirs: &[PathBuf]| -> Result<Loaded, ReduceError> {
        let (tunnel, tunnel_source, models) = campaign_config(dir, opts)?;
        let name = unique_name(dir, &mut names);
        let mut runs: Vec<RunReduction> = rdirs
            .par_iter()
            .map(|r| reduce_run(r, &tunnel, &models, bin_s, &progress))
            .collect::<Result<_, ReduceError>>()?;
        for r in &mut runs {
            r.campaign = name.clone();
        }
        let source = CampaignSource {
            name,
            dir: dir.to_owned(),
            tunnel_source,
            turbulence_factor: tunnel.turbulence_factor,
        };
        Ok(Loaded { source, tunnel, runs })
    };
    let first = read(first_dir, &first_runs)?;
    let mut more = Vec::new();
    for (d, r) in more_dirs.iter().zip(&more_runs) {
        more.push(read(d, r)?);
    }
    bar.finish();
    Ok((first, more, skipped))
}

/// A campaign's name: its folder's name, made unique among `names` (which it joins).
fn unique_name(dir: &Path, names: &mut Vec<String>) -> String {
    let base = dir.file_name().map_or_else(|| "campaign".into(), |s| s.to_string_lossy().into_owned());
    let mut name = base.clone();
    let mut k = 1;
    while names.contains(&name) {
        k += 1;
        name = format!("{base}_{k}");
    }
    names.push(name.clone());
    name
}

/// The points of campaign `ci`'s model runs, each with its tare, and the
/// warnings about them and about every run of the campaign.
fn campaign_points(
    loaded: &[Loaded],
    ci: usize,
    overrides: &[Override],
    bin_s: f64,
    out: &mut Vec<Warning>,
) -> Result<Vec<PointResult>, ReduceError> {
    let l = &loaded[ci];
    let tunnel = &l.tunnel;
    let mut warnings = Vec::new();
    let mut points: Vec<PointResult> = Vec::new();
    for (run, geometry) in l.runs.iter().filter_map(|r| Some((r, r.geometry?))) {
        let m = &run.meta;
        let curve = tare_match::tare_of(loaded, ci, run, overrides, &mut warnings)
            .and_then(|t| t.tare_curve.as_ref());
        let g = geometry.about(moment_centre_of(run)?);
        let (mut run_points, notes) = model_points(run, curve, &g, tunnel, bin_s);
        for r in &mut run_points {
            r.campaign = l.source.name.clone();
        }
        warnings.extend(notes);
        warnings.extend(super::points::schedule_warnings(run, &run_points, tunnel));
        let at = || super::warning::RunRef::new(&m.run_id);
        if run_points.is_empty() {
            let issues = super::clock::tunnel_clock_issues(&run.warnings);
            warnings.push(if issues.is_empty() {
                Warning::NoPoint { run: at(), min_q_psf: tunnel.min_q_psf }
            } else {
                Warning::NoPointBadClock {
                    run: at(),
                    min_q_psf: tunnel.min_q_psf,
                    file: crate::record::TUNNEL_CSV.to_owned(),
                    issues,
                }
            });
        }
        let extrapolated = points
            .iter()
            .chain(&run_points)
            .filter(|p| p.run_id == m.run_id && p.tare == super::TareStatus::Extrapolated)
            .count();
        if extrapolated > 0 {
            warnings.push(Warning::ExtrapolatedTare { run: at(), points: extrapolated });
        }
        points.extend(run_points);
    }
    warnings.extend(l.runs.iter().flat_map(|r| r.warnings.iter().cloned()));
    let multi = loaded.len() > 1;
    out.extend(warnings.into_iter().map(|w| if multi { w.in_campaign(&l.source.name) } else { w }));
    Ok(points)
}
