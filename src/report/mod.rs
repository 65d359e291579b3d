//! Reports: the figures and the self-contained HTML page of a reduced campaign.
//!
//! A wind-tunnel campaign ends in a test report or a thesis chapter: C_D
//! against Reynolds number for each model with its uncertainty, the models
//! compared, the validation sphere against published curves, the side and
//! lift coefficients, and the evidence that the reduction did the right
//! thing on every run (the plateaus it found, the drift it removed, the tare
//! it subtracted). [`write_report`] makes all of that from a
//! [`CampaignResult`] in one call, reproducibly: the same runs give the same
//! bytes (no timestamps; provenance is the inputs' SHA-256).
//!
//! - `figures`: each figure drawn once for any plotters backend, written
//!   as PNG and SVG (`svgtext` puts the glyphs into the SVG as outlines).
//! - `style`: the embedded font, the palette, print sizes.
//! - `analysis`: the Mars-equivalent wind speed and the sphere deviations.
//! - `typeset`: the markup of figure text (`C_{D}`: a real subscript).
//! - `html`: the page, a maud template that escapes every string it prints.
//! - `manifest`: the list of files a report wrote, so that the next report
//!   into the same folder removes exactly those and nothing else.

mod analysis;
mod error;
mod figures;
mod full_scale;
mod html;
mod manifest;
pub(crate) mod reference;
mod style;
mod svgtext;
mod typeset;
mod warning;

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::correlations::SPHERE_CORRELATIONS;
use crate::record::RunKind;
use crate::reduce::{CampaignResult, PointResult};

pub use analysis::{Deviation, FullScale, FullScaleError, deviation, mars_speed_ms};
pub use error::ReportError;
pub use figures::{BarLog, Drawn, Figure, FigureFile, RefSeries};
pub use full_scale::{FullScaleChoice, FullScaleSource, choose as choose_full_scale};
pub use manifest::NAME as MANIFEST;
pub use reference::{RefPoint, Reference, ReferenceError, load as load_reference};
pub use typeset::{DrawLog, DrawnLine, DrawnText};
pub use warning::{ReportWarning, ReportWarningKind};

/// How to write a report.
#[derive(Debug, Clone, Default)]
pub struct ReportOptions {
    /// Where to tell the progress of drawing the figures.
    pub progress: crate::progress::Progress,
    /// The model catalogue given on the command line, if any (for provenance).
    pub models_override: Option<PathBuf>,
    /// Published data to overlay (`--reference`).
    pub references: Vec<reference::Reference>,
    /// The full-scale top axis of the C_D figures (`--full-scale`); `None`:
    /// the body the runs' schedules name, else the default ([`full_scale::choose`]).
    pub full_scale: Option<analysis::FullScale>,
}

/// What [`write_report`] wrote.
#[derive(Debug, Clone)]
pub struct Report {
    /// `report.html`.
    pub html: PathBuf,
    /// `results.csv`, `diagnostics.csv`, `runs.csv`.
    pub tables: Vec<PathBuf>,
    /// Every figure, in report order.
    pub figures: Vec<FigureFile>,
    /// The top axis drawn, and where it came from.
    pub full_scale: full_scale::FullScaleChoice,
    /// What the report itself warns about (besides the reduction's warnings).
    pub warnings: Vec<ReportWarning>,
}

/// Models in the order a report shows them: the sphere first, then the Box
/// Kite and the TEDs, then anything else by name.
pub fn model_order(points: &[PointResult]) -> Vec<String> {
    let rank = |m: &str| match m {
        "sphere" => 0,
        "box-kite" => 1,
        "ted1" => 2,
        "ted2" => 3,
        "ted3" => 4,
        _ => 5,
    };
    let mut models: Vec<String> = points.iter().map(|p| p.model.clone()).collect();
    models.sort_by(|a, b| (rank(a), a).cmp(&(rank(b), b)));
    models.dedup();
    models
}

fn points_of<'a>(res: &'a CampaignResult, model: &str) -> Vec<&'a PointResult> {
    res.points.iter().filter(|p| p.model == model).collect()
}

/// The sphere's points (model `sphere`).
pub fn sphere_points(res: &CampaignResult) -> Vec<&PointResult> {
    points_of(res, "sphere")
}

/// Every figure of a campaign's report, in report order (no reference
/// data, the default full-scale axis).
pub fn figure_list(res: &CampaignResult) -> Vec<Figure<'_>> {
    figure_list_with(res, &[], analysis::FullScale::default())
}

/// The reference series that belong on `model`'s figures.
fn ref_series<'a>(refs: &'a [reference::Reference], model: &str) -> Vec<figures::RefSeries<'a>> {
    let mut out = Vec::new();
    for r in refs {
        let pts = r.for_model(model);
        for label in r.labels() {
            let sel: Vec<&reference::RefPoint> = pts.iter().copied().filter(|p| p.label == label).collect();
            if !sel.is_empty() {
                out.push(figures::RefSeries { label, pts: sel });
            }
        }
    }
    out
}

/// Every figure of a report, with published data and a full-scale axis.
pub fn figure_list_with<'a>(
    res: &'a CampaignResult,
    refs: &'a [reference::Reference],
    full_scale: analysis::FullScale,
) -> Vec<Figure<'a>> {
    let models = model_order(&res.points);
    let mut figs = Vec::new();
    for m in &models {
        figs.push(Figure::CdRe {
            model: m.clone(),
            points: points_of(res, m),
            refs: ref_series(refs, m),
            full_scale,
        });
    }
    let compared: Vec<(String, Vec<&PointResult>)> =
        models.iter().filter(|m| *m != "sphere").map(|m| (m.clone(), points_of(res, m))).collect();
    if !compared.is_empty() {
        figs.push(Figure::Comparison { series: compared, full_scale });
    }
    let sphere = sphere_points(res);
    if !sphere.is_empty() {
        let deviations = SPHERE_CORRELATIONS.iter().map(|c| analysis::deviation(&sphere, c)).collect();
        figs.push(Figure::Sphere {
            points: sphere,
            deviations,
            refs: ref_series(refs, "sphere"),
            full_scale,
        });
    }
    for m in &models {
        let pts = points_of(res, m);
        let mut atts: Vec<(f64, f64)> = pts.iter().map(|p| (p.alpha_deg, p.beta_deg)).collect();
        atts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        atts.dedup();
        if atts.len() > 1 {
            figs.push(Figure::CdAttitude { model: m.clone(), points: pts });
        }
    }
    for m in &models {
        figs.push(Figure::CxCz { model: m.clone(), points: points_of(res, m) });
    }
    let range6 = res.tunnel.range6();
    for r in res.runs.iter().filter(|r| r.meta.kind == RunKind::Tare) {
        if let Some(curve) = &r.tare_curve {
            let used = res
                .points
                .iter()
                .filter(|p| p.campaign == r.campaign && p.tare_run.as_deref() == Some(r.meta.run_id.as_str()))
                .collect();
            let first = res.campaigns.first().is_none_or(|c| c.name == r.campaign);
            let other_campaign = (!first).then_some(r.campaign.as_str());
            figs.push(Figure::Tare { run: r, curve, used, other_campaign });
        }
    }
    for r in &res.runs {
        figs.push(Figure::Run { run: r, range6 });
    }
    figs
}

/// The longest reference label drawn or printed, characters.
pub const MAX_LABEL_CHARS: usize = 80;
/// The longest citation printed, characters.
pub const MAX_CITATION_CHARS: usize = 1000;

/// The published data with labels and citations cut to their caps, and a
/// warning for each one cut (a megabyte-long label would otherwise be drawn
/// on every figure and printed in every caption).
fn capped_references(refs: &[reference::Reference]) -> (Vec<reference::Reference>, Vec<ReportWarning>) {
    let mut warnings = Vec::new();
    let out = refs
        .iter()
        .map(|r| {
            let mut r = r.clone();
            let shown = r.path.display().to_string();
            let mut cut: Vec<usize> = Vec::new();
            for p in &mut r.points {
                let n = p.label.chars().count();
                if n > MAX_LABEL_CHARS {
                    p.label = typeset::cap(&p.label, MAX_LABEL_CHARS).into_owned();
                    if !cut.contains(&n) {
                        cut.push(n);
                        warnings.push(ReportWarning {
                            kind: ReportWarningKind::LabelCut,
                            message: format!(
                                "{shown}: a label of {n} characters is cut to its first {} on the figures and the page",
                                MAX_LABEL_CHARS - 1
                            ),
                        });
                    }
                }
            }
            let n = r.citation.chars().count();
            if n > MAX_CITATION_CHARS {
                r.citation = typeset::cap(&r.citation, MAX_CITATION_CHARS).into_owned();
                warnings.push(ReportWarning {
                    kind: ReportWarningKind::CitationCut,
                    message: format!(
                        "{shown}: the citation of {n} characters is cut to its first {} on the page",
                        MAX_CITATION_CHARS - 1
                    ),
                });
            }
            r
        })
        .collect();
    (out, warnings)
}

/// Unique file stems for the figures: a run's or tare's figure carries its
/// campaign's name when runs of several campaigns share an id (or a stem),
/// and anything still alike gets `_2`, `_3`….
fn unique_stems(figs: &[Figure<'_>]) -> Vec<String> {
    let plain: Vec<String> = figs.iter().map(Figure::stem).collect();
    let count = |s: &str| plain.iter().filter(|x| *x == s).count();
    let mut seen = std::collections::BTreeMap::<String, usize>::new();
    figs.iter()
        .zip(&plain)
        .map(|(f, s)| {
            let s = if count(s) > 1 { f.stem_with_campaign() } else { s.clone() };
            let n = seen.entry(s.clone()).or_insert(0);
            *n += 1;
            if *n == 1 { s } else { format!("{s}_{n}") }
        })
        .collect()
}

/// Write the whole report of a reduced campaign into `out`: the three
/// tables, `figures/*.png|svg` and `report.html`.
///
/// `out` then holds only this report: the files an earlier report listed in
/// its manifest ([`MANIFEST`]) are removed first, and a folder that
/// holds a file of the report's names (or anything in `figures/`) that no
/// earlier report wrote is refused, before anything is written.
pub fn write_report(res: &CampaignResult, out: &Path, opts: &ReportOptions) -> Result<Report, ReportError> {
    let choice = full_scale::choose(opts.full_scale, &res.runs);
    let (references, ref_warnings) = capped_references(&opts.references);
    let figs = figure_list_with(res, &references, choice.full_scale);
    let stems = unique_stems(&figs);
    let mut planned: Vec<String> = manifest::TABLES.iter().map(|s| s.to_string()).collect();
    planned.push("report.html".into());
    for s in &stems {
        planned.push(format!("figures/{s}.png"));
        planned.push(format!("figures/{s}.svg"));
    }
    manifest::prepare(out, &planned)?;
    let tables = crate::reduce::output::write_all(res, out)?;
    let fig_dir = out.join("figures");
    std::fs::create_dir_all(&fig_dir).map_err(|source| ReportError::Io {
        path: fig_dir.clone(),
        step: "create",
        source,
    })?;
    let bar = opts.progress.task("drawing", figs.len() as u64, crate::progress::Unit::Figures);
    style::register_fonts();
    let files = figs
        .par_iter()
        .zip(stems.par_iter())
        .map(|(f, stem)| {
            let r = f.write_as(&fig_dir, stem);
            bar.inc(1);
            r
        })
        .collect::<Result<Vec<_>, ReportError>>()?;
    bar.finish();
    let models = opts.models_override.as_ref().map(|p| p.display().to_string());
    let mut warnings: Vec<ReportWarning> = choice.warning.iter().cloned().collect();
    warnings.extend(ref_warnings);
    let page = html::render_full(res, &files, models.as_deref(), &references, choice.full_scale, &warnings);
    let html_path = out.join("report.html");
    std::fs::write(&html_path, page).map_err(|source| ReportError::Io {
        path: html_path.clone(),
        step: "write",
        source,
    })?;
    let mut written: Vec<String> = tables
        .iter()
        .filter_map(|t| t.strip_prefix(out).ok().map(|p| p.to_string_lossy().into_owned()))
        .collect();
    written.extend(planned.into_iter().skip(manifest::TABLES.len()));
    manifest::finish(out, &written)?;
    Ok(Report { html: html_path, tables, figures: files, full_scale: choice, warnings })
}

#[cfg(test)]
pub(crate) mod tests_support {
    use crate::reduce::{PointResult, TareStatus};

    /// A point with every field zero, for unit tests that set a few.
    pub(crate) fn blank_point() -> PointResult {
        PointResult {
            campaign: String::new(),
            model: String::new(),
            run_id: String::new(),
            point: 0,
            alpha_deg: 0.0,
            beta_deg: 0.0,
            t_start_s: 0.0,
            t_end_s: 0.0,
            q_pa: 0.0,
            rho_kgm3: 0.0,
            t_c: 0.0,
            v_ms: 0.0,
            mu_pas: 0.0,
            re_test: 0.0,
            re_eff: 0.0,
            u_re_eff: 0.0,
            cx: 0.0,
            cy: 0.0,
            cz: 0.0,
            cd: 0.0,
            u_cx: 0.0,
            u_cd: 0.0,
            u_cz: 0.0,
            cmx: 0.0,
            cmy: 0.0,
            cmz: 0.0,
            u_cmx: 0.0,
            u_cmy: 0.0,
            u_cmz: 0.0,
            moment_centre_m: 0.0,
            m_body_nm: [0.0; 3],
            k95: 0.0,
            dof_eff: 0.0,
            u_cd_stat: 0.0,
            u_cd_q: 0.0,
            u_cd_res: 0.0,
            u_cd_zero: 0.0,
            u_cd_tare: 0.0,
            u_cd_area: 0.0,
            f_body_n: [0.0; 3],
            f_tunnel_n: [0.0; 3],
            zero_removed_n: [0.0; 3],
            tare_removed_n: [0.0; 3],
            tare: TareStatus::Missing,
            tare_run: None,
            drift_corrected: false,
            window: crate::reduce::PlateauSource::Detected,
            samples_loadcell: 0,
            samples_tunnel: 0,
            lost_loadcell: 0,
            batch_s: 0.0,
            n_batches: 0,
            n_eff: 0.0,
            blockage_pct: 0.0,
            diameter_m: 0.0,
            area_m2: 0.0,
        }
    }
}
