//! The tables of the report page: one function per section.
//!
//! Each returns a maud fragment. Every string printed with `( … )` is escaped
//! by maud, so text from a run's files (run ids, model names, notes, event
//! kinds and details, warnings, paths, reference labels and citations) is
//! text on the page, never markup.

use maud::{Markup, html};

use super::super::analysis::{self, Deviation, FullScale};
use super::super::reference::Reference;
use super::super::typeset;
use super::{fixed, sig};
use crate::correlations::SPHERE_CORRELATIONS;
use crate::record::RunKind;
use crate::reduce::{CampaignResult, PlateauKind, PointResult, RunReduction};

/// The campaigns compared, when there are several.
pub(super) fn campaigns(res: &CampaignResult) -> Markup {
    html! {
        @if res.campaigns.len() > 1 {
            p { "Campaigns compared (each a series family in the figures):" }
            table {
                tr { th.l { "Campaign" } th.l { "Folder" } th { "Runs" } th { "Points" } th.l { "Tunnel" } th { "TF" } }
                @for c in &res.campaigns {
                    tr {
                        td.l { (c.name) }
                        td.l.mono { (c.dir.display()) }
                        td { (res.runs.iter().filter(|r| r.campaign == c.name).count()) }
                        td { (res.points.iter().filter(|p| p.campaign == c.name).count()) }
                        td.l.mono { (c.tunnel_source) }
                        td { (c.turbulence_factor) }
                    }
                }
            }
        }
    }
}

/// The header cell of the full-scale speed column, absent without one.
fn full_scale_th(fs: FullScale) -> Markup {
    html! { @if fs != FullScale::None { th { (fs.column()) } } }
}

/// One row of the summary table: a campaign's model at one attitude.
fn summary_row(res: &CampaignResult, fs: FullScale, camp: &str, m: &str, a: f64, b: f64) -> Markup {
    let p: Vec<_> = res
        .points
        .iter()
        .filter(|p| p.campaign == camp && p.model == m && p.alpha_deg == a && p.beta_deg == b)
        .collect();
    let re_lo = p.iter().map(|p| p.re_eff).fold(f64::INFINITY, f64::min);
    let re_hi = p.iter().map(|p| p.re_eff).fold(f64::NEG_INFINITY, f64::max);
    let cd_lo = p.iter().map(|p| p.cd).fold(f64::INFINITY, f64::min);
    let cd_hi = p.iter().map(|p| p.cd).fold(f64::NEG_INFINITY, f64::max);
    let mean = p.iter().map(|p| p.cd).sum::<f64>() / p.len() as f64;
    let u = p.iter().map(|p| p.u_cd).fold(0.0, f64::max);
    html! {
        tr {
            td.l { (camp) }
            td.l { (analysis::display_name(m)) " " span.mono { "(" (m) ")" } }
            td { (a) } td { (b) }
            td { (p.len()) }
            td { (sig(re_lo, 4)) " – " (sig(re_hi, 4)) }
            @if let (Some(lo), Some(hi)) = (fs.speed_ms(re_lo), fs.speed_ms(re_hi)) {
                td { (fixed(lo, 1)) " – " (fixed(hi, 1)) }
            }
            td { (fixed(cd_lo, 3)) " – " (fixed(cd_hi, 3)) }
            td { (fixed(mean, 3)) }
            td { (fixed(u, 3)) }
        }
    }
}

/// The summary: counts, one row per model and attitude, the sphere's deviations.
pub(super) fn summary(
    res: &CampaignResult,
    fs: FullScale,
    models: &[String],
    devs: &[Option<Deviation>],
    n_warnings: usize,
) -> Markup {
    let n_model = res.runs.iter().filter(|r| r.meta.kind == RunKind::Model).count();
    let n_tare = res.runs.len() - n_model;
    let mut groups: Vec<(&str, &str, f64, f64)> = Vec::new();
    for c in &res.campaigns {
        for m in models {
            for p in res.points.iter().filter(|p| p.campaign == c.name && &p.model == m) {
                let g = (c.name.as_str(), m.as_str(), p.alpha_deg, p.beta_deg);
                if !groups.contains(&g) {
                    groups.push(g);
                }
            }
        }
    }
    let stated: Vec<String> = devs
        .iter()
        .flatten()
        .map(|d| {
            format!("{} mean {} %, max {:.2} %", d.label, analysis::signed(d.mean_pct, 2), d.max_abs_pct)
        })
        .collect();
    html! {
        h2 id="summary" { "Summary" }
        p {
            (format!(
                "{} runs ({n_model} model, {n_tare} tare), {} steady points at or above the minimum q of {} psf \
                 ({:.1} Pa), {} warnings. Tunnel: {}, turbulence factor TF = {}.",
                res.runs.len(),
                res.points.len(),
                res.tunnel.min_q_psf,
                res.tunnel.min_q_pa(),
                n_warnings,
                res.tunnel.name,
                res.tunnel.turbulence_factor
            ))
        }
        div.scroll { table {
            tr {
                th.l { "Campaign" } th.l { "Model" } th { "α (°)" } th { "β (°)" } th { "Points" } th { (typeset::html("Re_{eff} range")) }
                (full_scale_th(fs))
                th { (typeset::html("C_{D} range")) } th { (typeset::html("Mean C_{D}")) } th { (typeset::html("Largest U(C_{D}), 95 %")) }
            }
            @for (camp, m, a, b) in &groups { (summary_row(res, fs, camp, m, *a, *b)) }
        } }
        @if !stated.is_empty() {
            p {
                "Sphere validation, deviation of the measured C_D from the published correlations: "
                (stated.join("; ")) "."
            }
        }
    }
}

/// The sphere's deviation from each published correlation.
pub(super) fn sphere(sphere: &[&PointResult], devs: &[Option<Deviation>]) -> Markup {
    let mut atts: Vec<String> = Vec::new();
    for p in sphere {
        let a = format!("{}, {}", p.alpha_deg, p.beta_deg);
        if !atts.contains(&a) {
            atts.push(a);
        }
    }
    let atts = atts.join("; ");
    html! {
        h2 id="sphere" { "Sphere validation" }
        @if sphere.is_empty() {
            p { "No sphere run in this campaign." }
        } @else {
            table {
                tr {
                    th.l { "Correlation" } th { "Points compared" } th { (typeset::html("Re_{eff} range")) }
                    th { "α, β of the points (°)" } th { "Mean deviation (%)" } th { "Max |deviation| (%)" } th.l { "Source" }
                }
                @for (c, d) in SPHERE_CORRELATIONS.iter().zip(devs) {
                    tr {
                        td.l { (c.label) }
                        @if let Some(d) = d {
                            td { (d.n) }
                            td { (sig(d.re_range.0, 4)) " – " (sig(d.re_range.1, 4)) }
                            td { (atts) }
                            td { (analysis::signed(d.mean_pct, 2)) }
                            td { (format!("{:.2}", d.max_abs_pct)) }
                        } @else {
                            td { "0" } td { "–" } td { (atts) } td { "–" } td { "–" }
                        }
                        td.l { (c.citation) }
                    }
                }
            }
            p {
                (typeset::html("Deviation = (C_{D} measured − C_{D} correlation) / C_{D} correlation at each point's \
                 Re_{eff}; points above a correlation's range of validity are not compared."))
            }
        }
    }
}

/// The published data overlaid, with their files' hashes.
pub(super) fn references(refs: &[Reference]) -> Markup {
    html! {
        h2 id="references" { "Reference data" }
        @if refs.is_empty() {
            p { "No published data overlaid (" span.mono { "--reference FILE.csv" } " adds it)." }
        } @else {
            table {
                tr {
                    th.l { "Series" } th.l { "On the figures of" } th { "Points" } th { "Re range" }
                    th.l { "Citation" } th.l { "File" } th.l { "SHA-256" }
                }
                @for r in refs { (reference_row(r)) }
            }
        }
    }
}

fn reference_row(r: &Reference) -> Markup {
    let mut on: Vec<String> = Vec::new();
    for p in &r.points {
        let m = p.model.clone().unwrap_or_else(|| "every model".into());
        if !on.contains(&m) {
            on.push(m);
        }
    }
    let lo = r.points.iter().map(|p| p.re).fold(f64::INFINITY, f64::min);
    let hi = r.points.iter().map(|p| p.re).fold(f64::NEG_INFINITY, f64::max);
    html! {
        tr {
            td.l { (r.labels().join("; ")) }
            td.l { (on.join(", ")) }
            td { (r.points.len()) }
            td { (sig(lo, 4)) " – " (sig(hi, 4)) }
            td.l { (if r.citation.is_empty() { "(no citation in the file)" } else { &r.citation }) }
            td.l.mono { (r.path.display()) }
            td.l.mono { (r.sha256) }
        }
    }
}

/// One row per steady point.
pub(super) fn points(res: &CampaignResult, fs: FullScale) -> Markup {
    html! {
        h2 id="points" { "Points" }
        p {
            (typeset::html("One row per steady point (results.csv and results.json have every column). U: \
             expanded uncertainty at 95 % coverage. Moment coefficients C_{m} = M / (q S d) about the moment centre, \
             tunnel frame."))
        }
        div.scroll { table {
            tr {
                th.l { "Campaign" } th.l { "Model" } th.l { "Run" } th { "Pt" } th { "α (°)" } th { "β (°)" }
                th { "q (Pa)" } th { "v (m/s)" } th { "T (°C)" } th { (typeset::html("Re_{eff}")) } th { (typeset::html("U(Re_{eff})")) }
                (full_scale_th(fs))
                th { (typeset::html("C_{D}")) } th { (typeset::html("U(C_{D})")) } th { (typeset::html("C_{x}")) } th { (typeset::html("U(C_{x})")) } th { (typeset::html("C_{z}")) } th { (typeset::html("U(C_{z})")) }
                th { (typeset::html("C_{mx}")) } th { (typeset::html("U(C_{mx})")) } th { (typeset::html("C_{my}")) } th { (typeset::html("U(C_{my})")) } th { (typeset::html("C_{mz}")) } th { (typeset::html("U(C_{mz})")) }
                th.l { "Tare" } th.l { "Drift corrected" }
            }
            @for p in &res.points { (point_row(p, fs)) }
        } }
    }
}

fn point_row(p: &PointResult, fs: FullScale) -> Markup {
    let coefficients = [
        (p.cd, p.u_cd),
        (p.cx, p.u_cx),
        (p.cz, p.u_cz),
        (p.cmx, p.u_cmx),
        (p.cmy, p.u_cmy),
        (p.cmz, p.u_cmz),
    ];
    html! {
        tr {
            td.l { (p.campaign) } td.l { (p.model) } td.l { (p.run_id) }
            td { (p.point) } td { (p.alpha_deg) } td { (p.beta_deg) }
            td { (fixed(p.q_pa, 1)) } td { (fixed(p.v_ms, 2)) } td { (fixed(p.t_c, 1)) }
            td { (sig(p.re_eff, 5)) } td { (sig(p.u_re_eff, 2)) }
            @if let Some(v) = fs.speed_ms(p.re_eff) { td { (fixed(v, 2)) } }
            @for (c, u) in coefficients { td { (fixed(c, 4)) } td { (fixed(u, 4)) } }
            td.l { (p.tare.as_str()) }
            td.l { (if p.drift_corrected { "yes" } else { "no" }) }
        }
    }
}

/// The drift removed between a run's two wind-off zeros.
fn drift_text(r: &RunReduction) -> String {
    match (r.drift.start, r.drift.end) {
        (Some(a), Some(b)) => format!(
            "{}, {}, {}",
            sig(b.mean[0] - a.mean[0], 3),
            sig(b.mean[1] - a.mean[1], 3),
            sig(b.mean[2] - a.mean[2], 3)
        ),
        (Some(_), None) | (None, Some(_)) => "one zero only: not corrected".into(),
        (None, None) => "no zero".into(),
    }
}

/// The malformed lines of a run, as the recorder counted them.
fn bad_lines_text(r: &RunReduction) -> String {
    let inv = &r.inventory;
    match (inv.recorder_counts, inv.partial_last_line) {
        (true, false) => format!("{} ({} CRC)", inv.bad_lines, inv.crc_errors),
        (true, true) => format!("{} ({} CRC), partial last line", inv.bad_lines, inv.crc_errors),
        (false, true) => "partial last line".into(),
        (false, false) => "0".into(),
    }
}

fn run_row(r: &RunReduction) -> Markup {
    let inv = &r.inventory;
    let events = inv.event_counts.iter().map(|(k, n)| format!("{k}: {n}")).collect::<Vec<_>>().join(", ");
    let n_pts = r.plateaus.iter().filter(|p| p.kind == PlateauKind::Point).count();
    let n_low = r.plateaus.iter().filter(|p| p.kind == PlateauKind::BelowMinQ).count();
    let status = if inv.recorder_counts { inv.status_nonzero as usize } else { inv.status_events };
    html! {
        tr {
            td.l { (r.campaign) } td.l { (r.meta.run_id) } td.l { (r.meta.kind.as_str()) } td.l { (r.meta.model) }
            td { (r.meta.alpha_deg) ", " (r.meta.beta_deg) }
            td { (format!("{:.1}", inv.duration_s)) }
            td { (inv.loadcell_samples) } td { (inv.tunnel_samples) }
            td { (inv.loadcell_lost) " (" (inv.loadcell_gaps) ")" }
            td { (inv.tunnel_lost) " (" (inv.tunnel_gaps) ")" }
            td { (bad_lines_text(r)) }
            td { (drift_text(r)) }
            td { (inv.saturated_bins) }
            td { (status) }
            td { (n_pts) " / " (n_low) }
            td.l { (events) }
            td.l { (r.meta.notes.as_deref().unwrap_or("")) }
        }
    }
}

/// The events of one run, folded, the first 500 listed.
fn run_events(res: &CampaignResult, r: &RunReduction) -> Markup {
    html! {
        details {
            summary {
                "Events of run "
                @if res.campaigns.len() > 1 { (r.campaign) " / " }
                (r.meta.run_id) " (" (r.events.len()) ")"
            }
            table {
                tr { th { "t (s)" } th.l { "Kind" } th.l { "Detail" } }
                @for e in r.events.iter().take(500) {
                    tr { td { (format!("{:.3}", e.t_s)) } td.l { (e.kind) } td.l { (e.detail) } }
                }
                @if r.events.len() > 500 {
                    tr { td colspan="3" class="l" { "… " (r.events.len() - 500) " more in events.csv" } }
                }
            }
        }
    }
}

/// The run inventory: what each run holds, lost and carries.
pub(super) fn runs(res: &CampaignResult) -> Markup {
    html! {
        h2 id="runs" { "Run inventory" }
        div.scroll { table {
            tr {
                th.l { "Campaign" } th.l { "Run" } th.l { "Kind" } th.l { "Model" } th { "α, β (°)" } th { "Length (s)" }
                th { "Load-cell samples" } th { "Tunnel samples" } th { "Load-cell lost (gaps)" } th { "Tunnel lost (gaps)" }
                th { "Bad lines" } th { "Drift removed ΔFx, ΔFy, ΔFz (N)" } th { "Saturated bins" }
                th { "Status words ≠ 0" } th { "Points / below min q" } th.l { "Events" } th.l { "Notes" }
            }
            @for r in &res.runs { (run_row(r)) }
        } }
        @for r in res.runs.iter().filter(|r| !r.events.is_empty()) { (run_events(res, r)) }
    }
}

/// The blockage ratio of each model run.
pub(super) fn blockage(res: &CampaignResult) -> Markup {
    html! {
        h2 id="blockage" { "Blockage" }
        p {
            (format!(
                "Blockage ratio = model frontal area / test-section area (thesis eq. 3.6); test section {} in × {} in \
                 = {:.4} m². Above 1 % a blockage correction is needed.",
                res.tunnel.section_width_in,
                res.tunnel.section_height_in,
                res.tunnel.section_area_m2()
            ))
        }
        table {
            tr {
                th.l { "Campaign" } th.l { "Run" } th.l { "Model" } th { "α (°)" } th { "β (°)" }
                th { "d (m)" } th { "S (m²)" } th { "Blockage (%)" }
            }
            @for r in res.runs.iter().filter(|r| r.meta.kind == RunKind::Model) {
                tr {
                    td.l { (r.campaign) } td.l { (r.meta.run_id) } td.l { (r.meta.model) }
                    td { (r.meta.alpha_deg) } td { (r.meta.beta_deg) }
                    td { (r.diameter_m.map_or("–".into(), |d| sig(d, 4))) }
                    td { (r.area_m2.map_or("–".into(), |a| sig(a, 4))) }
                    td { (r.blockage_pct.map_or("–".into(), |b| format!("{b:.3}"))) }
                }
            }
        }
    }
}

/// The reduction's warnings, then the report's own (e.g. runs whose
/// schedules name different full-scale bodies).
pub(super) fn warnings(res: &CampaignResult, report_warnings: &[crate::report::ReportWarning]) -> Markup {
    use crate::warning::Warn;
    html! {
        h2 id="warnings" { "Warnings" }
        @if res.warnings.is_empty() && report_warnings.is_empty() {
            p { "None." }
        } @else {
            ul.warn {
                @for w in &res.warnings { li data-kind=(w.kind()) { (w) } }
                @for w in report_warnings { li data-kind=(w.kind()) { (w) } }
            }
        }
    }
}
