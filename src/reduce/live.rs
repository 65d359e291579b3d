//! The live console's one way into the reduction (docs/contracts.md §7).
//!
//! The console in `acquire::live` bins the samples as they are recorded and
//! shows the points the finished run will give. It reduces those bins the
//! way `wtdaq reduce` does, through this facade only: the bin types it fills,
//! the campaign's tunnel and catalogue, a tare run's curve, and
//! [`live_points`]. The layer above names nothing else of `reduce`, so the
//! reduction's insides can change without touching the console.

use std::path::Path;

use crate::config::{ModelCatalogue, TunnelConfig};
use crate::record::{EventRow, RunKind, RunMeta};

pub(crate) use super::bins::{Binned, DEFAULT_BIN_S, LoadcellBin, TunnelBin, bin_index};
pub(crate) use super::coefficients::PointResult;
pub(crate) use super::error::ReduceError;
pub(crate) use super::plateau::MarkMode;
pub(crate) use super::tare::TareCurve;

use super::campaign::{PointGeometry, ReadRun, RunContext, model_points, moment_centre_of, reduce_binned};

/// The tunnel and model catalogue of the campaign folder `campaign`, found
/// as `wtdaq reduce` finds them with its default options.
pub(crate) fn campaign_config(campaign: &Path) -> Result<(TunnelConfig, ModelCatalogue), ReduceError> {
    let opts = super::ReduceOptions::default();
    let (tunnel, _, models) = super::campaign::campaign_config(campaign, &opts)?;
    Ok((tunnel, models))
}

/// The tare curve of the run in `dir`, reduced whole (`None`: it is not a
/// tare run).
pub(crate) fn tare_curve_of(
    dir: &Path,
    tunnel: &TunnelConfig,
    models: &ModelCatalogue,
) -> Result<Option<TareCurve>, ReduceError> {
    Ok(super::reduce_run(dir, tunnel, models, DEFAULT_BIN_S, &|_| {})?.tare_curve)
}

/// What the console knows of the run it reduces live.
pub(crate) struct LiveRun<'a> {
    /// The run's description.
    pub meta: &'a RunMeta,
    /// The tunnel.
    pub tunnel: &'a TunnelConfig,
    /// The model catalogue.
    pub models: &'a ModelCatalogue,
    /// The load cell's rated range (N, N·m).
    pub range: [f64; 6],
    /// The tare curve of the run's tare run, when there is one.
    pub tare: Option<&'a TareCurve>,
    /// The model's diameter, m, when the catalogue or the run gives it.
    pub diameter_m: Option<f64>,
    /// The diameter's standard uncertainty, m.
    pub u_d_m: f64,
    /// The reference area, m², when known.
    pub area_m2: Option<f64>,
}

/// The points of the bins recorded so far, the q of each (a tare run's are
/// those of its tare curve, with no points), and the wind-off zero when
/// one was found: what the reduction of the finished run would give.
pub(crate) fn live_points(
    run: &LiveRun,
    lc: Binned<LoadcellBin>,
    tn: Binned<TunnelBin>,
    events: Vec<EventRow>,
) -> (Vec<PointResult>, Vec<f64>, Option<[f64; 6]>) {
    let ctx = RunContext {
        run_dir: Path::new("."),
        tunnel: run.tunnel,
        models: run.models,
        bin_s: DEFAULT_BIN_S,
        range: run.range,
    };
    let read = ReadRun { meta: run.meta.clone(), loadcell: lc, tunnel: tn, events };
    let Ok(reduced) = reduce_binned(read, &ctx) else {
        return (Vec::new(), Vec::new(), None);
    };
    let zero = reduced.drift.start.map(|z| z.mean);
    if run.meta.kind != RunKind::Model {
        // A tare run's points are its tare curve.
        let q = reduced.tare_curve.iter().flat_map(|c| c.points.iter().map(|p| p.q_pa)).collect();
        return (Vec::new(), q, zero);
    }
    let (Some(d), Some(a)) = (run.diameter_m, run.area_m2) else {
        return (Vec::new(), Vec::new(), zero);
    };
    let g = PointGeometry {
        d_m: d,
        u_d_m: run.u_d_m,
        area_m2: a,
        moment_centre_m: moment_centre_of(&reduced).unwrap_or(0.0),
    };
    let (points, _) = model_points(&reduced, run.tare, &g, run.tunnel, DEFAULT_BIN_S);
    let q = points.iter().map(|p| p.q_pa).collect();
    (points, q, zero)
}
