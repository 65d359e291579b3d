//! Writing a reduced campaign: `results.csv` (docs/contracts.md §5),
//! `diagnostics.csv` (one row per plateau of every run: window, samples,
//! gaps, drift removed, tare flags, the uncertainty budget) and `runs.csv`
//! (the run inventory), plus the short table printed at the console.

use std::path::{Path, PathBuf};

use super::error::ReduceError;

use super::PointResult;
use super::campaign::{CampaignResult, RunReduction};
use super::plateau::{Plateau, PlateauKind};
use crate::units;

/// The columns of `results.csv`: the contract's first, then extras.
pub const RESULTS_COLUMNS: [&str; 38] = [
    "model",
    "run_id",
    "point",
    "q_pa",
    "rho_kgm3",
    "t_c",
    "v_ms",
    "mu_pas",
    "re_test",
    "re_eff",
    "cx",
    "cy",
    "cz",
    "cd",
    "u_cd",
    "u_cx",
    "u_cz",
    "u_re_eff",
    "q_psf",
    "alpha_deg",
    "beta_deg",
    "t_start_s",
    "t_end_s",
    "blockage_pct",
    "tare",
    "tare_run",
    "drift_corrected",
    "samples_loadcell",
    "lost_loadcell",
    "campaign",
    "cmx",
    "cmy",
    "cmz",
    "u_cmx",
    "u_cmy",
    "u_cmz",
    "moment_centre_m",
    "window",
];

fn g(x: f64) -> String {
    if x == 0.0 || (1e-4..1e7).contains(&x.abs()) {
        format!("{}", (x * 1e9).round() / 1e9)
    } else {
        format!("{x:.6e}")
    }
}

/// `x` with `digits` significant digits (at least to the units place).
pub(crate) fn sig(x: f64, digits: usize) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let mag = x.abs().log10().floor() as i32;
    let dec = (digits as i32 - 1 - mag).max(0) as usize;
    format!("{x:.dec$}")
}

/// One row of `results.csv`, as text, in [`RESULTS_COLUMNS`] order.
pub(crate) fn result_row(p: &super::PointResult) -> Vec<String> {
    vec![
        p.model.clone(),
        p.run_id.clone(),
        p.point.to_string(),
        sig(p.q_pa, 7),
        sig(p.rho_kgm3, 6),
        sig(p.t_c, 5),
        sig(p.v_ms, 6),
        format!("{:.5e}", p.mu_pas),
        sig(p.re_test, 6),
        sig(p.re_eff, 6),
        g(p.cx),
        g(p.cy),
        g(p.cz),
        g(p.cd),
        g(p.u_cd),
        g(p.u_cx),
        g(p.u_cz),
        sig(p.u_re_eff, 3),
        sig(units::pa_to_psf(p.q_pa), 6),
        p.alpha_deg.to_string(),
        p.beta_deg.to_string(),
        format!("{:.1}", p.t_start_s),
        format!("{:.1}", p.t_end_s),
        format!("{:.3}", p.blockage_pct),
        p.tare.as_str().to_owned(),
        p.tare_run.clone().unwrap_or_default(),
        p.drift_corrected.to_string(),
        p.samples_loadcell.to_string(),
        p.lost_loadcell.to_string(),
        p.campaign.clone(),
        g(p.cmx),
        g(p.cmy),
        g(p.cmz),
        g(p.u_cmx),
        g(p.u_cmy),
        g(p.u_cmz),
        p.moment_centre_m.to_string(),
        p.window.as_str().to_owned(),
    ]
}

/// The error of a table at `path` that cannot be created or written.
fn table<'a>(path: &'a Path, step: &'static str) -> impl Fn(csv::Error) -> ReduceError + 'a {
    move |source| ReduceError::Table { path: path.to_owned(), step, source }
}

/// Write `results.csv`.
pub(crate) fn write_results(res: &CampaignResult, path: &Path) -> Result<(), ReduceError> {
    let mut w = csv::Writer::from_path(path).map_err(table(path, "create"))?;
    w.write_record(RESULTS_COLUMNS).map_err(table(path, "write"))?;
    for p in &res.points {
        w.write_record(result_row(p)).map_err(table(path, "write"))?;
    }
    w.flush().map_err(|source| ReduceError::Write { path: path.to_owned(), step: "write", source })?;
    Ok(())
}

/// The columns that hold text, not numbers, in `results.json`.
const TEXT_COLUMNS: [&str; 6] = ["model", "run_id", "tare", "tare_run", "campaign", "window"];

/// `results.json`: an array with one object per point, the same keys and
/// values as `results.csv` (numbers as JSON numbers, `drift_corrected` as a
/// boolean, an empty `tare_run` as null).
pub(crate) fn results_json(res: &CampaignResult) -> serde_json::Value {
    let rows = res
        .points
        .iter()
        .map(|p| {
            let mut o = serde_json::Map::new();
            for (k, v) in RESULTS_COLUMNS.iter().zip(result_row(p)) {
                let val = if TEXT_COLUMNS.contains(k) {
                    if v.is_empty() { serde_json::Value::Null } else { serde_json::Value::String(v) }
                } else if *k == "drift_corrected" {
                    serde_json::Value::Bool(v == "true")
                } else {
                    v.parse::<f64>()
                        .ok()
                        .and_then(serde_json::Number::from_f64)
                        .map_or(serde_json::Value::Null, serde_json::Value::Number)
                };
                o.insert((*k).to_owned(), val);
            }
            serde_json::Value::Object(o)
        })
        .collect();
    serde_json::Value::Array(rows)
}

/// Write `results.json` (see [`results_json`]).
pub(crate) fn write_results_json(res: &CampaignResult, path: &Path) -> Result<(), ReduceError> {
    let text = serde_json::to_string_pretty(&results_json(res))
        .map_err(|source| ReduceError::Json { path: path.to_owned(), source })?;
    std::fs::write(path, text + "\n").map_err(|source| ReduceError::Write {
        path: path.to_owned(),
        step: "write",
        source,
    })
}

/// The columns of `diagnostics.csv`.
const DIAGNOSTICS_COLUMNS: [&str; 33] = [
    "run_id",
    "kind",
    "plateau",
    "point",
    "source",
    "t_start_s",
    "t_end_s",
    "q_pa",
    "samples_loadcell",
    "samples_tunnel",
    "lost_loadcell",
    "gaps_in_window",
    "batch_s",
    "n_batches",
    "n_eff",
    "dof_eff",
    "k95",
    "u_cd_stat",
    "u_cd_q",
    "u_cd_res",
    "u_cd_zero",
    "u_cd_tare",
    "u_cd_area",
    "zero_fx_n",
    "zero_fy_n",
    "zero_fz_n",
    "tare",
    "tare_fx_n",
    "tare_fy_n",
    "tare_fz_n",
    "tare_q_min_pa",
    "tare_q_max_pa",
    "drift_corrected",
];

/// Write `diagnostics.csv`: every plateau of every run, with what was done to it.
pub(crate) fn write_diagnostics(res: &CampaignResult, path: &Path) -> Result<(), ReduceError> {
    let mut w = csv::Writer::from_path(path).map_err(table(path, "create"))?;
    w.write_record(DIAGNOSTICS_COLUMNS).map_err(table(path, "write"))?;
    for run in &res.runs {
        for (i, p) in run.plateaus.iter().enumerate() {
            w.write_record(diagnostics_row(res, run, i, p)).map_err(table(path, "write"))?;
        }
    }
    w.flush().map_err(|source| ReduceError::Write { path: path.to_owned(), step: "write", source })?;
    Ok(())
}

/// The row of `diagnostics.csv` of plateau `i` (0-based) of a run.
fn diagnostics_row(res: &CampaignResult, run: &RunReduction, i: usize, p: &Plateau) -> Vec<String> {
    let kind = match p.kind {
        PlateauKind::WindOff => "wind-off",
        PlateauKind::Point => "point",
        PlateauKind::BelowMinQ => "below-min-q",
    };
    let gaps = run.loadcell.gaps.iter().filter(|g| g.t_s >= p.t_start_s && g.t_s < p.t_end_s).count();
    let pt = res.points.iter().find(|r| {
        r.campaign == run.campaign && r.run_id == run.meta.run_id && (r.t_start_s - p.t_start_s).abs() < 1e-9
    });
    let mut row = vec![
        run.meta.run_id.to_string(),
        kind.to_owned(),
        (i + 1).to_string(),
        pt.map(|r| r.point.to_string()).unwrap_or_default(),
        p.source.as_str().to_owned(),
        format!("{:.1}", p.t_start_s),
        format!("{:.1}", p.t_end_s),
        sig(p.q_pa, 6),
    ];
    match pt {
        Some(r) => row.extend(point_diagnostics(res, r, gaps)),
        None => {
            let (n_lc, _, _) = super::bins::sum_loadcell(&run.loadcell.bins, p.bin_start, p.bin_end);
            let tn = &run.tunnel.bins;
            let n_tn: u64 =
                tn[p.bin_start.min(tn.len())..p.bin_end.min(tn.len())].iter().map(|b| b.n as u64).sum();
            row.extend([n_lc.to_string(), n_tn.to_string(), String::new(), gaps.to_string()]);
            row.extend(std::iter::repeat_n(String::new(), 20));
            row.push(run.drift.corrected().to_string());
        }
    }
    row
}

/// The diagnostics of a plateau that made point `r`: samples, batches, the
/// budget of u_cd, the zero and the tare removed.
fn point_diagnostics(res: &CampaignResult, r: &PointResult, gaps: usize) -> [String; 25] {
    let range = r
        .tare_run
        .as_ref()
        .and_then(|id| res.runs.iter().find(|x| &x.meta.run_id == id))
        .and_then(|x| x.tare_curve.as_ref())
        .and_then(|c| c.q_range());
    [
        r.samples_loadcell.to_string(),
        r.samples_tunnel.to_string(),
        r.lost_loadcell.to_string(),
        gaps.to_string(),
        format!("{}", r.batch_s),
        r.n_batches.to_string(),
        sig(r.n_eff, 4),
        sig(r.dof_eff, 4),
        sig(r.k95, 4),
        g(r.u_cd_stat),
        g(r.u_cd_q),
        g(r.u_cd_res),
        g(r.u_cd_zero),
        g(r.u_cd_tare),
        g(r.u_cd_area),
        g(r.zero_removed_n[0]),
        g(r.zero_removed_n[1]),
        g(r.zero_removed_n[2]),
        r.tare.as_str().to_owned(),
        g(r.tare_removed_n[0]),
        g(r.tare_removed_n[1]),
        g(r.tare_removed_n[2]),
        range.map(|r| sig(r.0, 6)).unwrap_or_default(),
        range.map(|r| sig(r.1, 6)).unwrap_or_default(),
        r.drift_corrected.to_string(),
    ]
}

/// Write `runs.csv`: the inventory of every run.
pub(crate) fn write_inventory(res: &CampaignResult, path: &Path) -> Result<(), ReduceError> {
    let mut w = csv::Writer::from_path(path).map_err(table(path, "create"))?;
    w.write_record([
        "run_id",
        "kind",
        "model",
        "alpha_deg",
        "beta_deg",
        "tare_run",
        "duration_s",
        "loadcell_samples",
        "tunnel_samples",
        "loadcell_lost",
        "tunnel_lost",
        "loadcell_gaps",
        "tunnel_gaps",
        "points",
        "drift_corrected",
        "drift_fy_n",
        "saturated_bins",
        "partial_last_line",
        "bad_lines",
        "crc_errors",
        "duplicates",
        "overrun",
        "status_nonzero",
        "saturations",
        "events",
        "blockage_pct",
        "campaign",
    ])
    .map_err(table(path, "write"))?;
    for r in &res.runs {
        let inv = &r.inventory;
        let drift_fy = match (r.drift.start, r.drift.end) {
            (Some(a), Some(b)) => g(b.mean[1] - a.mean[1]),
            _ => String::new(),
        };
        let events = inv.event_counts.iter().map(|(k, n)| format!("{k}:{n}")).collect::<Vec<_>>().join(" ");
        w.write_record([
            r.meta.run_id.to_string(),
            r.meta.kind.as_str().to_owned(),
            r.meta.model.clone(),
            r.meta.alpha_deg.to_string(),
            r.meta.beta_deg.to_string(),
            r.meta.tare_run.clone().unwrap_or_default(),
            format!("{:.1}", inv.duration_s),
            inv.loadcell_samples.to_string(),
            inv.tunnel_samples.to_string(),
            inv.loadcell_lost.to_string(),
            inv.tunnel_lost.to_string(),
            inv.loadcell_gaps.to_string(),
            inv.tunnel_gaps.to_string(),
            res.points
                .iter()
                .filter(|p| p.campaign == r.campaign && p.run_id == r.meta.run_id)
                .count()
                .to_string(),
            r.drift.corrected().to_string(),
            drift_fy,
            inv.saturated_bins.to_string(),
            inv.partial_last_line.to_string(),
            inv.bad_lines.to_string(),
            inv.crc_errors.to_string(),
            inv.duplicates.to_string(),
            inv.overrun.to_string(),
            inv.status_nonzero.to_string(),
            inv.saturations.to_string(),
            events,
            r.blockage_pct.map(|b| format!("{b:.3}")).unwrap_or_default(),
            r.campaign.clone(),
        ])
        .map_err(table(path, "write"))?;
    }
    w.flush().map_err(|source| ReduceError::Write { path: path.to_owned(), step: "write", source })?;
    Ok(())
}

/// Write all three tables into `out`; returns their paths.
pub fn write_all(res: &CampaignResult, out: &Path) -> Result<Vec<PathBuf>, ReduceError> {
    std::fs::create_dir_all(out).map_err(|source| ReduceError::Write {
        path: out.to_owned(),
        step: "create",
        source,
    })?;
    let paths = [
        out.join("results.csv"),
        out.join("diagnostics.csv"),
        out.join("runs.csv"),
        out.join("results.json"),
    ];
    write_results(res, &paths[0])?;
    write_diagnostics(res, &paths[1])?;
    write_inventory(res, &paths[2])?;
    write_results_json(res, &paths[3])?;
    Ok(paths.to_vec())
}

/// The short console table.
pub fn summary_table(res: &CampaignResult) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<10} {:<14} {:>3} {:>8} {:>7} {:>9} {:>7} {:>7} {:>7} {:>7}  tare",
        "model", "run", "pt", "q_psf", "v_ms", "re_eff", "cd", "±u_cd", "cx", "cz"
    );
    for p in &res.points {
        let _ = writeln!(
            s,
            "{:<10} {:<14} {:>3} {:>8.3} {:>7.2} {:>9.0} {:>7.4} {:>7.4} {:>7.4} {:>7.4}  {}",
            p.model,
            p.run_id,
            p.point,
            units::pa_to_psf(p.q_pa),
            p.v_ms,
            p.re_eff,
            p.cd,
            p.u_cd,
            p.cx,
            p.cz,
            p.tare.as_str()
        );
    }
    s
}
