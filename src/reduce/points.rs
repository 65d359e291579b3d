//! A model run's points: every point plateau reduced to coefficients, and
//! what is worth saying about the holds that made none and about the
//! planned set-points left without one.
//!
//! `wtdaq reduce` and the live console (docs/contracts.md §7) both call
//! [`model_points`], so the console shows the very numbers the reduction
//! will give.

use crate::config::TunnelConfig;
use crate::record;

use super::coefficients::{self, PointInputs, PointResult};
use super::error::ReduceError;
use super::plateau::PlateauKind;
use super::run_reduction::{ModelGeometry, RunReduction};
use super::tare::TareCurve;
use super::warning::{RunRef, Warning};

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

impl ModelGeometry {
    /// The geometry of the points, moments taken about `moment_centre_m`.
    pub fn about(&self, moment_centre_m: f64) -> PointGeometry {
        PointGeometry { d_m: self.d_m, u_d_m: self.u_d_m, area_m2: self.area_m2, moment_centre_m }
    }
}

/// The moment centre of a run (`moment_centre_m` in run.toml, default 0).
pub(crate) fn moment_centre_of(run: &RunReduction) -> Result<f64, ReduceError> {
    match run.meta.extra.get("moment_centre_m") {
        None => Ok(0.0),
        Some(v) => match v.as_float().or(v.as_integer().map(|i| i as f64)) {
            Some(h) if h.is_finite() && h.abs() < 100.0 => Ok(h),
            _ => {
                Err(ReduceError::MomentCentre { path: run.dir.join(record::RUN_TOML), value: v.to_string() })
            }
        },
    }
}

/// The points of one model run: every `Point` plateau reduced (zero, tare,
/// coefficients), numbered from 1, and a warning for every steady stretch
/// that makes no point and why.
pub(crate) fn model_points(
    run: &RunReduction,
    tare: Option<&TareCurve>,
    g: &PointGeometry,
    tunnel: &TunnelConfig,
    bin_s: f64,
) -> (Vec<PointResult>, Vec<Warning>) {
    let m = &run.meta;
    let at = RunRef::new(&m.run_id);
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
            None => notes.push(Warning::TooFewSamples {
                run: at.clone(),
                q_pa: p.q_pa,
                t_start_s: p.t_start_s,
                t_end_s: p.t_end_s,
            }),
        }
    }
    for p in run.plateaus.iter().filter(|p| p.kind == PlateauKind::BelowMinQ) {
        notes.push(Warning::BelowMinQ {
            run: at.clone(),
            q_pa: p.q_pa,
            t_start_s: p.t_start_s,
            t_end_s: p.t_end_s,
            min_q_psf: tunnel.min_q_psf,
        });
    }
    (points, notes)
}

/// The warnings of a schedule-driven run (docs/contracts.md §8): one per
/// planned set-point without a reduced point, naming the run and the
/// set-point. `points` may hold other runs' points too.
pub(crate) fn schedule_warnings(
    run: &RunReduction,
    points: &[PointResult],
    tunnel: &TunnelConfig,
) -> Vec<Warning> {
    let Some(file) = run.meta.extra.get("schedule").and_then(|v| v.as_str()) else { return Vec::new() };
    let id = &run.meta.run_id;
    let schedule = match crate::plan::load_schedule(&run.dir.join(file)) {
        Ok(s) => s,
        Err(e) => return vec![Warning::ScheduleUnreadable { run: RunRef::new(id), error: e.to_string() }],
    };
    let mine: Vec<f64> = points.iter().filter(|p| &p.run_id == id).map(|p| p.q_pa).collect();
    crate::plan::setpoints_without(&schedule, &mine, tunnel)
        .into_iter()
        .map(|k| {
            let sp = &schedule.setpoints[k - 1];
            Warning::SetpointWithoutPoint {
                run: RunRef::new(id),
                setpoint: k,
                q_pa: sp.q_pa,
                hold_s: sp.hold_s,
            }
        })
        .collect()
}
