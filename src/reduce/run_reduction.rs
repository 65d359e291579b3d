//! One run reduced: read and binned, plateaus and zeros found, its tare
//! curve (tare runs), its reference geometry (model runs), its inventory
//! and what is worth saying about it.
//!
//! [`reduce_run`] reads a run's files (both at once, one pass each);
//! [`reduce_binned`] does the rest from the bins, so the live console
//! (docs/contracts.md §7) reduces the bins recorded so far the same way.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::air;
use crate::config::{ModelCatalogue, TunnelConfig};
use crate::record::{self, EventRow, RunKind, RunMeta};

use super::bins::{self, Binned, LoadcellBin, SampleLimits, TunnelBin};
use super::campaign_setup::loadcell_range;
use super::coefficients;
use super::drift::{self, DriftLine};
use super::error::ReduceError;
use super::plateau::{self, Plateau, PlateauKind};
use super::tare::TareCurve;
use super::warning::{MissingZero, RunRef, Stream, Warning};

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

/// A model run's reference geometry, known (from run.toml or the catalogue).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelGeometry {
    /// Reference diameter d, m.
    pub d_m: f64,
    /// Standard uncertainty of d, m (0 for a model not in the catalogue).
    pub u_d_m: f64,
    /// Reference area S, m².
    pub area_m2: f64,
}

/// One run, reduced.
#[derive(Debug, Clone, PartialEq)]
pub struct RunReduction {
    /// The campaign it belongs to (see [`CampaignSource::name`](super::CampaignSource::name)).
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
    /// Reference diameter, m (model runs, and tare runs whose model is known).
    pub diameter_m: Option<f64>,
    /// Reference area, m².
    pub area_m2: Option<f64>,
    /// Blockage ratio, %.
    pub blockage_pct: Option<f64>,
    /// The model's reference geometry: present exactly for model runs (a
    /// model run whose diameter is unknown is an error).
    pub geometry: Option<ModelGeometry>,
    /// What the run contained.
    pub inventory: RunInventory,
    /// Things worth saying about this run.
    pub warnings: Vec<Warning>,
}

/// A run's recorded data, read and binned.
#[derive(Debug, Clone)]
pub(crate) struct ReadRun {
    /// Its `run.toml`.
    pub meta: RunMeta,
    /// Load-cell bins.
    pub loadcell: Binned<LoadcellBin>,
    /// Tunnel bins.
    pub tunnel: Binned<TunnelBin>,
    /// Events.
    pub events: Vec<EventRow>,
}

/// What a run is reduced against.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RunContext<'a> {
    /// The run's folder.
    pub run_dir: &'a Path,
    /// The tunnel.
    pub tunnel: &'a TunnelConfig,
    /// The model catalogue.
    pub models: &'a ModelCatalogue,
    /// Bin width, s.
    pub bin_s: f64,
    /// The load cell's rated range (N, N·m) that saturation is judged against.
    pub range: [f64; 6],
}

/// Whether a load-cell bin reached the load cell's rated range `range6` on
/// any axis (N, N·m): saturation, counted in the inventory and marked on
/// the report's run charts. A strain-gauge amplifier clips at about its
/// rated load, so a bin whose extreme |value| reaches it may be clipped.
pub(crate) fn bin_saturated(b: &LoadcellBin, range6: &[f64; 6]) -> bool {
    b.n > 0 && (0..6).any(|i| b.max[i].abs() >= range6[i] || b.min[i].abs() >= range6[i])
}

/// A warning naming the first few non-physical samples a file held.
fn rejected_warning<B>(run: &RunRef, file: &str, b: &Binned<B>) -> Option<Warning> {
    (b.rejected > 0).then(|| Warning::NonPhysicalSamples {
        run: run.clone(),
        file: file.to_owned(),
        count: b.rejected,
        first: b.rejected_first.clone(),
    })
}

/// Read and bin one run and find its plateaus and zeros (no tare, no points yet).
pub fn reduce_run(
    run_dir: &Path,
    tunnel: &TunnelConfig,
    models: &ModelCatalogue,
    bin_s: f64,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<RunReduction, ReduceError> {
    // A run folder of CSV files, or a run of a Parquet archive (docs/archive.md).
    super::clock::check_run_files(run_dir)?;
    let (mut range, mut range_from) = (tunnel.range6(), None);
    let (meta, lc, tn, events) = bins::read_run(
        run_dir,
        &bins::ReadOptions::binned(bin_s),
        |meta| {
            (range, range_from) = loadcell_range(meta, run_dir, tunnel);
            SampleLimits::for_run(range, tunnel)
        },
        progress,
    )?;
    // The tunnel clock, checked as the file was binned (a CSV run; an
    // archive run's parts are not checked here).
    if let Some(c) = &tn.clock {
        super::clock::refuse_unbinnable(c)?;
    }
    let at = RunRef::new(&meta.run_id);
    let mut read_notes = Vec::new();
    if let Some(c) = &tn.clock {
        read_notes.extend(super::clock::clock_warnings(&at, record::TUNNEL_CSV, c));
    }
    if lc.beyond_span > 0
        && let Some(c) = super::clock::loadcell_clock(run_dir)
    {
        read_notes.extend(super::clock::clock_warnings(&at, record::LOADCELL_CSV, &c));
    }
    read_notes.extend(rejected_warning(&at, record::LOADCELL_CSV, &lc));
    read_notes.extend(rejected_warning(&at, record::TUNNEL_CSV, &tn));
    if lc.rejected > 0 && range_from.is_none() {
        read_notes.push(Warning::LimitsFromTunnelFile { run: at });
    }
    let ctx = RunContext { run_dir, tunnel, models, bin_s, range };
    let mut run = reduce_binned(ReadRun { meta, loadcell: lc, tunnel: tn, events }, &ctx)?;
    run.warnings.splice(0..0, read_notes);
    Ok(run)
}

/// A run already binned, reduced: plateaus, zeros, tare curve, geometry,
/// inventory and warnings. [`reduce_run`] calls it after reading the files;
/// the live console (docs/contracts.md §7) calls it on the bins recorded so far.
pub(crate) fn reduce_binned(read: ReadRun, ctx: &RunContext) -> Result<RunReduction, ReduceError> {
    let ReadRun { meta, loadcell: lc, tunnel: tn, events } = read;
    let at = RunRef::new(&meta.run_id);
    let mut warnings = Vec::new();
    let marks = plateau::MarkMode::of_meta(&meta);
    let (plateaus, notes) = plateau::find_plateaus_explained(&tn.bins, ctx.bin_s, ctx.tunnel, &events, marks);
    warnings.extend(notes.into_iter().map(|note| Warning::Plateau { run: at.clone(), note }));
    let drift = drift_line(&plateaus, &lc, &tn);
    let missing = match (drift.start.is_some(), drift.end.is_some()) {
        (true, true) => None,
        (true, false) => Some(MissingZero::Closing),
        (false, true) => Some(MissingZero::Opening),
        (false, false) => Some(MissingZero::Both),
    };
    warnings.extend(missing.map(|missing| Warning::MissingZero { run: at.clone(), missing }));
    warnings.extend(stream_warnings(&at, &lc, &tn));
    let (geometry, geometry_notes) = geometry(&meta, ctx)?;
    warnings.extend(geometry_notes);
    let inventory = inventory(&meta, &lc, &tn, &events, &ctx.range);
    if inventory.saturated_bins > 0 {
        warnings.push(Warning::Saturation { run: at.clone(), bins: inventory.saturated_bins });
    }
    let tare_curve = (meta.kind == RunKind::Tare).then(|| {
        let pts = plateaus
            .iter()
            .filter(|p| p.kind != PlateauKind::WindOff)
            .filter_map(|p| coefficients::tare_point(&lc.bins, &tn.bins, p, &drift, ctx.tunnel))
            .collect();
        TareCurve::new(&meta.run_id, pts)
    });
    if tare_curve.as_ref().is_some_and(|c| c.points.is_empty()) {
        warnings.push(Warning::TareWithoutPlateaus { run: at.clone() });
    }
    let blockage_pct = geometry.area_m2.map(|a| 100.0 * air::blockage_ratio(a, ctx.tunnel.section_area_m2()));
    if let Some(b) = blockage_pct
        && meta.kind == RunKind::Model
        && b > 1.0
    {
        warnings.push(Warning::Blockage { run: at, blockage_pct: b });
    }
    Ok(RunReduction {
        campaign: String::new(),
        meta,
        dir: ctx.run_dir.to_owned(),
        loadcell: lc,
        tunnel: tn,
        events,
        plateaus,
        drift,
        tare_curve,
        diameter_m: geometry.diameter_m,
        area_m2: geometry.area_m2,
        blockage_pct,
        geometry: geometry.model,
        inventory,
        warnings,
    })
}

/// The zero line from the opening and closing wind-off windows.
fn drift_line(plateaus: &[Plateau], lc: &Binned<LoadcellBin>, tn: &Binned<TunnelBin>) -> DriftLine {
    let (z0, z1) = plateau::zero_windows(plateaus, tn.bins.len());
    DriftLine {
        start: z0.and_then(|w| drift::zero_of(&lc.bins, &w)),
        end: z1.and_then(|w| drift::zero_of(&lc.bins, &w)),
    }
}

/// What the streams' reading says: a partial last line, samples lost in gaps.
fn stream_warnings(at: &RunRef, lc: &Binned<LoadcellBin>, tn: &Binned<TunnelBin>) -> Vec<Warning> {
    let mut w = Vec::new();
    if lc.partial_last_line || tn.partial_last_line {
        w.push(Warning::PartialLastLine { run: at.clone() });
    }
    for (stream, lost, gaps) in
        [(Stream::Loadcell, lc.lost, lc.gaps.len()), (Stream::Tunnel, tn.lost, tn.gaps.len())]
    {
        if lost > 0 {
            w.push(Warning::SamplesLost { run: at.clone(), stream, lost, gaps });
        }
    }
    w
}

/// A run's reference geometry as far as it is known.
struct Geometry {
    diameter_m: Option<f64>,
    area_m2: Option<f64>,
    /// Both known, for a model run.
    model: Option<ModelGeometry>,
}

/// The run's diameter and area from run.toml, else the catalogue: an error
/// for a model run without a diameter or too big for the tunnel, a warning
/// for a model the catalogue does not know.
fn geometry(meta: &RunMeta, ctx: &RunContext) -> Result<(Geometry, Option<Warning>), ReduceError> {
    let spec = ctx.models.get(&meta.model);
    let unknown = spec.is_none().then(|| Warning::UnknownModel {
        run: RunRef::new(&meta.run_id),
        model: meta.model.clone(),
        known: ctx.models.models.keys().cloned().collect(),
        run_toml_diameter_m: if meta.kind == RunKind::Model { meta.diameter_m } else { None },
    });
    let diameter_m = meta.diameter_m.or(spec.map(|s| s.diameter_m));
    let area_m2 =
        meta.reference_area_m2.or(spec.and_then(|s| s.reference_area_m2)).or(diameter_m.map(air::disc_area));
    let toml = || ctx.run_dir.join(record::RUN_TOML);
    let model = match (meta.kind, diameter_m, area_m2) {
        (RunKind::Tare, ..) => None,
        (RunKind::Model, Some(d_m), Some(area_m2)) => {
            if area_m2 >= ctx.tunnel.section_area_m2() {
                return Err(ReduceError::ModelTooBig {
                    path: toml(),
                    area_m2,
                    key: if meta.reference_area_m2.is_some() { "reference_area_m2" } else { "diameter_m" },
                    section_m2: ctx.tunnel.section_area_m2(),
                });
            }
            Some(ModelGeometry { d_m, u_d_m: spec.map_or(0.0, |s| s.diameter_u_m), area_m2 })
        }
        (RunKind::Model, ..) => {
            return Err(ReduceError::NoDiameter { path: toml(), model: meta.model.clone() });
        }
    };
    Ok((Geometry { diameter_m, area_m2, model }, unknown))
}

/// What a run contained.
fn inventory(
    meta: &RunMeta,
    lc: &Binned<LoadcellBin>,
    tn: &Binned<TunnelBin>,
    events: &[EventRow],
    range: &[f64; 6],
) -> RunInventory {
    let mut event_counts = BTreeMap::new();
    for e in events {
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
        saturated_bins: lc.bins.iter().filter(|b| bin_saturated(b, range)).count(),
        bytes: lc.bytes + tn.bytes,
        ..Default::default()
    };
    recorder_counts(meta, &mut inventory);
    inventory
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bin_saturates_when_an_extreme_reaches_the_range() {
        let range = [100.0, 100.0, 200.0, 5.0, 5.0, 5.0];
        let mut b = LoadcellBin::default();
        assert!(!bin_saturated(&b, &range), "an empty bin never saturates");
        b.add(0.0, &[99.0, -99.0, 150.0, 4.0, 0.0, 0.0]);
        assert!(!bin_saturated(&b, &range));
        b.add(0.1, &[0.0, 0.0, -200.0, 0.0, 0.0, 0.0]);
        assert!(bin_saturated(&b, &range), "|min| of Fz reaches 200");
        let mut t = LoadcellBin::default();
        t.add(0.0, &[0.0, 0.0, 0.0, 0.0, 0.0, 5.0]);
        assert!(bin_saturated(&t, &range), "Tz at its range");
    }
}
