//! The HTML report: one self-contained file.
//!
//! Everything is inside the page: the figures as inline SVG (their text as
//! glyph outlines, so no font is fetched), one inline style sheet, no
//! script. Nothing is loaded from anywhere; the only URLs are the plain-text
//! citations. Every string that comes from a run's files (run ids, model
//! names, notes, event details, warnings, paths) is escaped with
//! quick-xml's escaper before it reaches the page: a note is text, never
//! markup.

use std::borrow::Cow;
use std::fmt::Write as _;

use sha2::{Digest, Sha256};

use super::analysis::FullScale;
use super::analysis::{self, Deviation};
use super::figures::FigureFile;
use super::reference::Reference;
use crate::correlations::SPHERE_CORRELATIONS;
use crate::record::RunKind;
use crate::reduce::{CampaignResult, PlateauKind};
use crate::units;

/// Escape text for HTML element content and attribute values.
pub fn escape(s: &str) -> Cow<'_, str> {
    quick_xml::escape::escape(s)
}

const CSS: &str = "
body { font-family: 'DejaVu Sans', 'Helvetica Neue', Arial, sans-serif; margin: 2em auto; max-width: 1250px;
  color: #111; line-height: 1.45; padding: 0 1em; }
h1 { font-size: 1.8em; margin-bottom: 0.2em; }
h2 { border-bottom: 2px solid #0072b2; padding-bottom: 0.15em; margin-top: 2em; }
table { border-collapse: collapse; font-size: 0.86em; margin: 0.8em 0; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.5em; text-align: right; vertical-align: top; }
th { background: #eef3f8; }
td.l, th.l { text-align: left; }
tr:nth-child(even) td { background: #fafafa; }
figure { margin: 1.5em 0; page-break-inside: avoid; }
figure svg { width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { font-size: 0.92em; margin-top: 0.4em; }
.warn { color: #8a3a00; }
.mono, code { font-family: 'DejaVu Sans Mono', monospace; font-size: 0.9em; }
.scroll { overflow-x: auto; }
nav ul { columns: 2; }
@media print { nav { display: none; } h2 { page-break-before: auto; } }
";

use crate::reduce::output::sig;

fn fixed(x: f64, dec: usize) -> String {
    if x.is_finite() { format!("{x:.dec$}") } else { "–".into() }
}

fn sha_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

fn caption(
    f: &FigureFile,
    res: &CampaignResult,
    devs: &[Option<Deviation>],
    refs: &[Reference],
    fs: FullScale,
) -> String {
    let mars = match fs {
        FullScale::None => String::new(),
        FullScale::Body { planet, atm, diameter_m } => format!(
            "Top axis: the wind speed at which a {diameter_m} m body on {} (ρ = {} kg/m³, μ = {:.3e} Pa·s, thesis \
             Table 3.1) meets the same Reynolds number, v = Re_eff μ / (ρ d).",
            if planet == "mars" { "Mars" } else { "Earth" },
            atm.rho_kgm3,
            atm.mu_pas
        ),
    };
    let bars = "Error bars: expanded uncertainty at 95 % coverage in both C_D and Re_eff (GUM, \
                Welch–Satterthwaite degrees of freedom), drawn over markers smaller than their caps.";
    let tfs = if res.campaigns.len() > 1 {
        res.campaigns
            .iter()
            .map(|c| format!("{} TF = {}", escape(&c.name), c.turbulence_factor))
            .collect::<Vec<_>>()
            .join(", ")
    } else {
        format!("TF = {} ({})", res.tunnel.turbulence_factor, escape(&res.tunnel.name))
    };
    let families = if res.campaigns.len() > 1 {
        format!(
            " Campaigns: {}; each is a family with its own marker and line style (solid, dashed, dotted), series \
             moved apart along Re by 0.6 % of the axis where several share a point.",
            res.campaigns.iter().map(|c| escape(&c.name).into_owned()).collect::<Vec<_>>().join(", ")
        )
    } else {
        String::new()
    };
    let model = f.stem.strip_prefix("cd_re_").map(str::to_owned);
    let cited: Vec<String> = refs
        .iter()
        .filter(|r| match f.kind {
            "cd-re" => model.as_deref().is_some_and(|m| {
                r.points.iter().any(|p| p.model.as_deref().is_none_or(|x| analysis::file_stem(x) == m))
            }),
            "sphere" => !r.for_model("sphere").is_empty(),
            _ => false,
        })
        .map(|r| {
            format!(
                " Open markers: {} ({} points; those within the plotted Re range are drawn). Source: {}",
                escape(&r.labels().join("; ")),
                r.points.len(),
                escape(if r.citation.is_empty() { "no citation given in the file" } else { &r.citation })
            )
        })
        .collect();
    let cited = cited.join("");
    match f.kind {
        "cd-re" => format!(
            "One series per mounting attitude. {bars} Re_eff = TF · Re_test with {tfs}. {mars}{families}{cited}"
        ),
        "comparison" => format!("The models on one chart (thesis Fig. 4.7), each attitude labelled. {bars} {mars}{families}"),
        "cd-attitude" => format!(
            "C_D of every steady point against the mounting angles α (left) and β (right): the spread at one angle \
             is the Reynolds-number dependence. 95 % error bars.{families}"
        ),
        "sphere" => {
            let mut s = String::from(
                "The 80 mm validation sphere (thesis Fig. 3.6) against published smooth-sphere drag \
                 correlations. Deviation of the measured C_D from each, at each point's Re_eff: ",
            );
            let parts: Vec<String> = SPHERE_CORRELATIONS
                .iter()
                .zip(devs)
                .map(|(c, d)| match d {
                    Some(d) => format!(
                        "{}: mean {} %, max |dev| {:.2} % over {} points",
                        c.label,
                        analysis::signed(d.mean_pct, 2),
                        d.max_abs_pct,
                        d.n
                    ),
                    None => format!("{}: no point within its Re range (≤ {:.0})", c.label, c.re_max),
                })
                .collect();
            s.push_str(&parts.join("; "));
            s.push_str(". Sources are listed under Sphere validation.");
            s.push_str(&cited);
            s
        }
        "cx-cz" => format!(
            "Side (Cx, across the flow) and lift (Cz, up) coefficients in the tunnel frame, 95 % error \
             bars, one series per mounting attitude. A non-zero Cz of a symmetric model is the sting's wake acting \
             on it (the thesis saw the same).{families}"
        ),
        "run" => "Top: dynamic pressure, 0.1 s means. Bottom: the load cell's Fx, Fy, Fz in its own frame as \
                  recorded (biased before the run), with the zero line interpolated between the wind-off \
                  means (dashed: the drift removed). Shaded: green, steady holds reduced to points; blue, \
                  wind-off zero windows; grey, steady holds below the tunnel's minimum q. Red lines: gaps \
                  (lost samples); grey lines: recorded events, labelled with their kind at the top (the start \
                  and stop events are the frame's edges and are not drawn); red triangles: saturation."
            .into(),
        "tare" => "The sting alone, body frame, against q: the reduced tare points with ± 2 standard \
                   uncertainties, and the piecewise-linear interpolation in q the reduction subtracts (eq. \
                   3.10; dashed where extrapolated). Open circles: the tare taken at each model point."
            .into(),
        _ => String::new(),
    }
}

/// Inline SVG body of a figure (the document without any XML prolog).
fn inline_svg(f: &FigureFile) -> &str {
    let s = &f.svg_text;
    s.find("<svg").map_or(s.as_str(), |i| &s[i..])
}

/// The report page.
pub fn render(res: &CampaignResult, figs: &[FigureFile]) -> String {
    render_with(res, figs, None)
}

/// The report page, naming a model catalogue given on the command line.
pub fn render_with(res: &CampaignResult, figs: &[FigureFile], models_override: Option<&str>) -> String {
    render_full(res, figs, models_override, &[], FullScale::default())
}

/// Shown path of an input file: relative to its campaign's folder, and
/// prefixed with the campaign's name when there are several.
fn shown_input(res: &CampaignResult, path: &std::path::Path) -> String {
    for c in &res.campaigns {
        if let Ok(rel) = path.strip_prefix(&c.dir) {
            return if res.campaigns.len() > 1 {
                format!("{}/{}", c.name, rel.display())
            } else {
                rel.display().to_string()
            };
        }
    }
    path.display().to_string()
}

/// The report page with published data and a full-scale axis.
pub fn render_full(
    res: &CampaignResult,
    figs: &[FigureFile],
    models_override: Option<&str>,
    refs: &[Reference],
    fs: FullScale,
) -> String {
    let mut h = String::with_capacity(1 << 20);
    let name = escape(&res.campaign);
    let sphere = super::sphere_points(res);
    let devs: Vec<Option<Deviation>> =
        SPHERE_CORRELATIONS.iter().map(|c| analysis::deviation(&sphere, c)).collect();
    let models = super::model_order(&res.points);
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>wtdaq report: {name}</title>\n<style>{CSS}</style>\n</head>\n<body>\n\
         <h1>Wind-tunnel campaign {name}</h1>\n\
         <p>Reduced and reported by wtdaq {} from the raw runs in <span class=\"mono\">{}</span>.</p>\n",
        env!("CARGO_PKG_VERSION"),
        escape(&res.campaigns.iter().map(|c| c.dir.display().to_string()).collect::<Vec<_>>().join(", "))
    );
    if res.campaigns.len() > 1 {
        h.push_str("<p>Campaigns compared (each a series family in the figures):</p>\n<table>\n<tr><th class=\"l\">Campaign</th>\
                    <th class=\"l\">Folder</th><th>Runs</th><th>Points</th><th class=\"l\">Tunnel</th><th>TF</th></tr>\n");
        for c in &res.campaigns {
            let _ = writeln!(
                h,
                "<tr><td class=\"l\">{}</td><td class=\"l mono\">{}</td><td>{}</td><td>{}</td><td class=\"l mono\">{}</td><td>{}</td></tr>",
                escape(&c.name),
                escape(&c.dir.display().to_string()),
                res.runs.iter().filter(|r| r.campaign == c.name).count(),
                res.points.iter().filter(|p| p.campaign == c.name).count(),
                escape(&c.tunnel_source),
                c.turbulence_factor
            );
        }
        h.push_str("</table>\n");
    }

    // Contents.
    h.push_str("<nav><h2>Contents</h2><ul>\n");
    for (id, t) in [
        ("summary", "Summary"),
        ("figures", "Figures"),
        ("sphere", "Sphere validation"),
        ("references", "Reference data"),
        ("points", "Points"),
        ("runs", "Run inventory"),
        ("blockage", "Blockage"),
        ("warnings", "Warnings"),
        ("provenance", "Provenance"),
    ] {
        let _ = writeln!(h, "<li><a href=\"#{id}\">{t}</a></li>");
    }
    h.push_str("</ul></nav>\n");

    // Summary.
    let n_model = res.runs.iter().filter(|r| r.meta.kind == RunKind::Model).count();
    let n_tare = res.runs.len() - n_model;
    let _ = write!(
        h,
        "<h2 id=\"summary\">Summary</h2>\n<p>{} runs ({n_model} model, {n_tare} tare), {} steady points at or \
         above the minimum q of {} psf ({:.1} Pa), {} warnings. Tunnel: {}, turbulence factor TF = {}.</p>\n",
        res.runs.len(),
        res.points.len(),
        res.tunnel.min_q_psf,
        res.tunnel.min_q_pa(),
        res.warnings.len(),
        escape(&res.tunnel.name),
        res.tunnel.turbulence_factor
    );
    let _ = writeln!(
        h,
        "<div class=\"scroll\"><table>\n<tr><th class=\"l\">Campaign</th><th class=\"l\">Model</th><th>α (°)</th>\
         <th>β (°)</th><th>Points</th><th>Re_eff range</th>{}<th>C_D range</th><th>Mean C_D</th><th>Largest U(C_D), 95 %</th></tr>",
        if fs == FullScale::None { String::new() } else { format!("<th>{}</th>", escape(&fs.column())) }
    );
    let mut groups: Vec<(String, String, f64, f64)> = Vec::new();
    for c in &res.campaigns {
        for m in &models {
            for p in res.points.iter().filter(|p| p.campaign == c.name && &p.model == m) {
                let g = (c.name.clone(), m.clone(), p.alpha_deg, p.beta_deg);
                if !groups.contains(&g) {
                    groups.push(g);
                }
            }
        }
    }
    for (camp, m, a, b) in &groups {
        let p: Vec<_> = res
            .points
            .iter()
            .filter(|p| &p.campaign == camp && &p.model == m && p.alpha_deg == *a && p.beta_deg == *b)
            .collect();
        let re_lo = p.iter().map(|p| p.re_eff).fold(f64::INFINITY, f64::min);
        let re_hi = p.iter().map(|p| p.re_eff).fold(f64::NEG_INFINITY, f64::max);
        let cd_lo = p.iter().map(|p| p.cd).fold(f64::INFINITY, f64::min);
        let cd_hi = p.iter().map(|p| p.cd).fold(f64::NEG_INFINITY, f64::max);
        let mean = p.iter().map(|p| p.cd).sum::<f64>() / p.len() as f64;
        let u = p.iter().map(|p| p.u_cd).fold(0.0, f64::max);
        let fs_cell = match (fs.speed_ms(re_lo), fs.speed_ms(re_hi)) {
            (Some(lo), Some(hi)) => format!("<td>{} – {}</td>", fixed(lo, 1), fixed(hi, 1)),
            _ => String::new(),
        };
        let _ = writeln!(
            h,
            "<tr><td class=\"l\">{}</td><td class=\"l\">{} <span class=\"mono\">({})</span></td><td>{a}</td><td>{b}</td>\
             <td>{}</td><td>{} – {}</td>{fs_cell}<td>{} – {}</td><td>{}</td><td>{}</td></tr>",
            escape(camp),
            escape(&analysis::display_name(m)),
            escape(m),
            p.len(),
            sig(re_lo, 4),
            sig(re_hi, 4),
            fixed(cd_lo, 3),
            fixed(cd_hi, 3),
            fixed(mean, 3),
            fixed(u, 3)
        );
    }
    h.push_str("</table></div>\n");
    let stated: Vec<String> = devs
        .iter()
        .flatten()
        .map(|d| {
            format!(
                "{} mean {} %, max {:.2} %",
                escape(d.label),
                analysis::signed(d.mean_pct, 2),
                d.max_abs_pct
            )
        })
        .collect();
    if !stated.is_empty() {
        let _ = writeln!(
            h,
            "<p>Sphere validation, deviation of the measured C_D from the published correlations: {}.</p>",
            stated.join("; ")
        );
    }

    // Figures.
    h.push_str("<h2 id=\"figures\">Figures</h2>\n");
    for (i, f) in figs.iter().enumerate() {
        let stem = escape(&f.stem);
        let _ = write!(
            h,
            "<figure id=\"fig-{stem}\">\n{}\n<figcaption><b>Figure {}.</b> {}. {} \
             <span class=\"mono\">figures/{stem}.png</span>, <span class=\"mono\">figures/{stem}.svg</span></figcaption>\n</figure>\n",
            inline_svg(f),
            i + 1,
            escape(&f.title),
            caption(f, res, &devs, refs, fs)
        );
    }

    // Sphere validation.
    h.push_str("<h2 id=\"sphere\">Sphere validation</h2>\n");
    if sphere.is_empty() {
        h.push_str("<p>No sphere run in this campaign.</p>\n");
    } else {
        h.push_str(
            "<table>\n<tr><th class=\"l\">Correlation</th><th>Points compared</th><th>Re_eff range</th>\
             <th>α, β of the points (°)</th><th>Mean deviation (%)</th><th>Max |deviation| (%)</th><th class=\"l\">Source</th></tr>\n",
        );
        let mut atts: Vec<String> = Vec::new();
        for p in &sphere {
            let a = format!("{}, {}", p.alpha_deg, p.beta_deg);
            if !atts.contains(&a) {
                atts.push(a);
            }
        }
        let atts = atts.join("; ");
        for (c, d) in SPHERE_CORRELATIONS.iter().zip(&devs) {
            match d {
                Some(d) => {
                    let _ = writeln!(
                        h,
                        "<tr><td class=\"l\">{}</td><td>{}</td><td>{} – {}</td><td>{atts}</td><td>{}</td><td>{:.2}</td>\
                         <td class=\"l\">{}</td></tr>",
                        escape(c.label),
                        d.n,
                        sig(d.re_range.0, 4),
                        sig(d.re_range.1, 4),
                        analysis::signed(d.mean_pct, 2),
                        d.max_abs_pct,
                        escape(c.citation)
                    );
                }
                None => {
                    let _ = writeln!(
                        h,
                        "<tr><td class=\"l\">{}</td><td>0</td><td>–</td><td>{atts}</td><td>–</td><td>–</td><td class=\"l\">{}</td></tr>",
                        escape(c.label),
                        escape(c.citation)
                    );
                }
            }
        }
        h.push_str(
            "</table>\n<p>Deviation = (C_D measured − C_D correlation) / C_D correlation at each point's \
             Re_eff; points above a correlation's range of validity are not compared.</p>\n",
        );
    }

    // Reference data.
    h.push_str("<h2 id=\"references\">Reference data</h2>\n");
    if refs.is_empty() {
        h.push_str(
            "<p>No published data overlaid (<span class=\"mono\">--reference FILE.csv</span> adds it).</p>\n",
        );
    } else {
        h.push_str(
            "<table>\n<tr><th class=\"l\">Series</th><th class=\"l\">On the figures of</th><th>Points</th><th>Re range</th>\
             <th class=\"l\">Citation</th><th class=\"l\">File</th><th class=\"l\">SHA-256</th></tr>\n",
        );
        for r in refs {
            let mut on: Vec<String> = Vec::new();
            for p in &r.points {
                let m = p.model.clone().unwrap_or_else(|| "every model".into());
                if !on.contains(&m) {
                    on.push(m);
                }
            }
            let lo = r.points.iter().map(|p| p.re).fold(f64::INFINITY, f64::min);
            let hi = r.points.iter().map(|p| p.re).fold(f64::NEG_INFINITY, f64::max);
            let _ = writeln!(
                h,
                "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{}</td><td>{} – {}</td><td class=\"l\">{}</td>\
                 <td class=\"l mono\">{}</td><td class=\"l mono\">{}</td></tr>",
                escape(&r.labels().join("; ")),
                escape(&on.join(", ")),
                r.points.len(),
                sig(lo, 4),
                sig(hi, 4),
                escape(if r.citation.is_empty() { "(no citation in the file)" } else { &r.citation }),
                escape(&r.path.display().to_string()),
                escape(&r.sha256)
            );
        }
        h.push_str("</table>\n");
    }

    // Points.
    h.push_str(
        "<h2 id=\"points\">Points</h2>\n<p>One row per steady point (results.csv and results.json have every column). U: \
         expanded uncertainty at 95 % coverage. Moment coefficients C_m = M / (q S d) about the moment centre, tunnel \
         frame.</p>\n",
    );
    let _ = writeln!(
        h,
        "<div class=\"scroll\"><table>\n<tr><th class=\"l\">Campaign</th><th class=\"l\">Model</th><th class=\"l\">Run</th>\
         <th>Pt</th><th>α (°)</th><th>β (°)</th><th>q (Pa)</th><th>v (m/s)</th><th>T (°C)</th><th>Re_eff</th><th>U(Re_eff)</th>\
         {}<th>C_D</th><th>U(C_D)</th><th>Cx</th><th>U(Cx)</th><th>Cz</th><th>U(Cz)</th><th>Cmx</th><th>U(Cmx)</th>\
         <th>Cmy</th><th>U(Cmy)</th><th>Cmz</th><th>U(Cmz)</th><th class=\"l\">Tare</th><th class=\"l\">Drift corrected</th></tr>",
        if fs == FullScale::None { String::new() } else { format!("<th>{}</th>", escape(&fs.column())) }
    );
    for p in &res.points {
        let fs_cell = fs.speed_ms(p.re_eff).map_or(String::new(), |v| format!("<td>{}</td>", fixed(v, 2)));
        let _ = writeln!(
            h,
            "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{}</td>\
             <td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>{fs_cell}<td>{}</td><td>{}</td><td>{}</td><td>{}</td>\
             <td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>\
             <td class=\"l\">{}</td><td class=\"l\">{}</td></tr>",
            escape(&p.campaign),
            escape(&p.model),
            escape(&p.run_id),
            p.point,
            p.alpha_deg,
            p.beta_deg,
            fixed(p.q_pa, 1),
            fixed(p.v_ms, 2),
            fixed(p.t_c, 1),
            sig(p.re_eff, 5),
            sig(p.u_re_eff, 2),
            fixed(p.cd, 4),
            fixed(p.u_cd, 4),
            fixed(p.cx, 4),
            fixed(p.u_cx, 4),
            fixed(p.cz, 4),
            fixed(p.u_cz, 4),
            fixed(p.cmx, 4),
            fixed(p.u_cmx, 4),
            fixed(p.cmy, 4),
            fixed(p.u_cmy, 4),
            fixed(p.cmz, 4),
            fixed(p.u_cmz, 4),
            p.tare.as_str(),
            if p.drift_corrected { "yes" } else { "no" }
        );
    }
    h.push_str("</table></div>\n");

    // Runs.
    h.push_str(
        "<h2 id=\"runs\">Run inventory</h2>\n<div class=\"scroll\"><table>\n<tr><th class=\"l\">Campaign</th><th class=\"l\">Run</th>\
         <th class=\"l\">Kind</th><th class=\"l\">Model</th><th>α, β (°)</th><th>Length (s)</th>\
         <th>Load-cell samples</th><th>Tunnel samples</th><th>Load-cell lost (gaps)</th><th>Tunnel lost (gaps)</th>\
         <th>Bad lines</th><th>Drift removed ΔFx, ΔFy, ΔFz (N)</th><th>Saturated bins</th>\
         <th>Status words ≠ 0</th><th>Points / below min q</th><th class=\"l\">Events</th><th class=\"l\">Notes</th></tr>\n",
    );
    for r in &res.runs {
        let inv = &r.inventory;
        let drift = match (r.drift.start, r.drift.end) {
            (Some(a), Some(b)) => {
                format!(
                    "{}, {}, {}",
                    sig(b.mean[0] - a.mean[0], 3),
                    sig(b.mean[1] - a.mean[1], 3),
                    sig(b.mean[2] - a.mean[2], 3)
                )
            }
            (Some(_), None) | (None, Some(_)) => "one zero only: not corrected".into(),
            (None, None) => "no zero".into(),
        };
        let events = inv
            .event_counts
            .iter()
            .map(|(k, n)| format!("{}: {n}", escape(k)))
            .collect::<Vec<_>>()
            .join(", ");
        let n_pts = r.plateaus.iter().filter(|p| p.kind == PlateauKind::Point).count();
        let n_low = r.plateaus.iter().filter(|p| p.kind == PlateauKind::BelowMinQ).count();
        let _ = writeln!(
            h,
            "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{}, {}</td><td>{:.1}</td>\
             <td>{}</td><td>{}</td><td>{} ({})</td><td>{} ({})</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>\
             <td>{n_pts} / {n_low}</td><td class=\"l\">{}</td><td class=\"l\">{}</td></tr>",
            escape(&r.campaign),
            escape(&r.meta.run_id),
            r.meta.kind.as_str(),
            escape(&r.meta.model),
            r.meta.alpha_deg,
            r.meta.beta_deg,
            inv.duration_s,
            inv.loadcell_samples,
            inv.tunnel_samples,
            inv.loadcell_lost,
            inv.loadcell_gaps,
            inv.tunnel_lost,
            inv.tunnel_gaps,
            match (inv.recorder_counts, inv.partial_last_line) {
                (true, false) => format!("{} ({} CRC)", inv.bad_lines, inv.crc_errors),
                (true, true) => format!("{} ({} CRC), partial last line", inv.bad_lines, inv.crc_errors),
                (false, true) => "partial last line".into(),
                (false, false) => "0".into(),
            },
            drift,
            inv.saturated_bins,
            if inv.recorder_counts { inv.status_nonzero as usize } else { inv.status_events },
            events,
            escape(r.meta.notes.as_deref().unwrap_or(""))
        );
    }
    h.push_str("</table></div>\n");
    for r in res.runs.iter().filter(|r| !r.events.is_empty()) {
        let _ = write!(
            h,
            "<details><summary>Events of run {}{} ({})</summary>\n<table>\n<tr><th>t (s)</th><th class=\"l\">Kind</th>\
             <th class=\"l\">Detail</th></tr>\n",
            if res.campaigns.len() > 1 { format!("{} / ", escape(&r.campaign)) } else { String::new() },
            escape(&r.meta.run_id),
            r.events.len()
        );
        for e in r.events.iter().take(500) {
            let _ = writeln!(
                h,
                "<tr><td>{:.3}</td><td class=\"l\">{}</td><td class=\"l\">{}</td></tr>",
                e.t_s,
                escape(&e.kind),
                escape(&e.detail)
            );
        }
        if r.events.len() > 500 {
            let _ = writeln!(
                h,
                "<tr><td colspan=\"3\" class=\"l\">… {} more in events.csv</td></tr>",
                r.events.len() - 500
            );
        }
        h.push_str("</table></details>\n");
    }

    // Blockage.
    let _ = write!(
        h,
        "<h2 id=\"blockage\">Blockage</h2>\n<p>Blockage ratio = model frontal area / test-section area \
         (thesis eq. 3.6); test section {} in × {} in = {:.4} m². Above 1 % a blockage correction is needed.</p>\n\
         <table>\n<tr><th class=\"l\">Campaign</th><th class=\"l\">Run</th><th class=\"l\">Model</th><th>α (°)</th><th>β (°)</th>\
         <th>d (m)</th><th>S (m²)</th><th>Blockage (%)</th></tr>\n",
        res.tunnel.section_width_in,
        res.tunnel.section_height_in,
        res.tunnel.section_area_m2()
    );
    for r in res.runs.iter().filter(|r| r.meta.kind == RunKind::Model) {
        let _ = writeln!(
            h,
            "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            escape(&r.campaign),
            escape(&r.meta.run_id),
            escape(&r.meta.model),
            r.meta.alpha_deg,
            r.meta.beta_deg,
            r.diameter_m.map_or("–".into(), |d| sig(d, 4)),
            r.area_m2.map_or("–".into(), |a| sig(a, 4)),
            r.blockage_pct.map_or("–".into(), |b| format!("{b:.3}"))
        );
    }
    h.push_str("</table>\n");

    // Warnings.
    h.push_str("<h2 id=\"warnings\">Warnings</h2>\n");
    if res.warnings.is_empty() {
        h.push_str("<p>None.</p>\n");
    } else {
        h.push_str("<ul class=\"warn\">\n");
        for w in &res.warnings {
            let _ = writeln!(h, "<li>{}</li>", escape(w));
        }
        h.push_str("</ul>\n");
    }

    // Provenance.
    let _ = write!(
        h,
        "<h2 id=\"provenance\">Provenance</h2>\n<p>wtdaq {} (reduction and report). The same input files give \
         the same report, byte for byte.</p>\n<table>\n<tr><th class=\"l\">Configuration</th><th class=\"l\">Source</th>\
         <th class=\"l\">SHA-256</th></tr>\n",
        env!("CARGO_PKG_VERSION")
    );
    for (what, source, sha) in configuration(res, models_override) {
        let _ = writeln!(
            h,
            "<tr><td class=\"l\">{what}</td><td class=\"l mono\">{}</td><td class=\"l mono\">{}</td></tr>",
            escape(&source),
            sha
        );
    }
    for r in refs {
        let _ = writeln!(
            h,
            "<tr><td class=\"l\">reference data</td><td class=\"l mono\">{}</td><td class=\"l mono\">{}</td></tr>",
            escape(&r.path.display().to_string()),
            escape(&r.sha256)
        );
    }
    h.push_str(
        "</table>\n<div class=\"scroll\"><table>\n<tr><th class=\"l\">Input file</th><th>Bytes</th>\
         <th class=\"l\">SHA-256</th></tr>\n",
    );
    for f in &res.inputs {
        let shown = shown_input(res, &f.path);
        let _ = writeln!(
            h,
            "<tr><td class=\"l mono\">{}</td><td>{}</td><td class=\"l mono\">{}</td></tr>",
            escape(&shown),
            f.bytes,
            escape(&f.sha256)
        );
    }
    h.push_str("</table></div>\n");
    let _ = writeln!(
        h,
        "<p>Units: SI throughout; q in Pa ({} Pa per psf).</p>\n</body>\n</html>",
        sig(units::PA_PER_PSF, 6)
    );
    h
}

/// The tunnel and model configuration with their hashes.
fn configuration(res: &CampaignResult, models_override: Option<&str>) -> Vec<(&'static str, String, String)> {
    let mut out = Vec::new();
    let hash_file =
        |p: &std::path::Path| std::fs::read(p).map(|b| sha_hex(&b)).unwrap_or_else(|_| "unreadable".into());
    if res.tunnel_source.starts_with("built-in") {
        out.push(("tunnel", res.tunnel_source.clone(), sha_hex(crate::config::NCSU_TUNNEL_TOML.as_bytes())));
    } else {
        out.push(("tunnel", res.tunnel_source.clone(), hash_file(std::path::Path::new(&res.tunnel_source))));
    }
    for c in res.campaigns.iter().skip(1) {
        let sha = if c.tunnel_source.starts_with("built-in") {
            sha_hex(crate::config::NCSU_TUNNEL_TOML.as_bytes())
        } else {
            hash_file(std::path::Path::new(&c.tunnel_source))
        };
        out.push(("tunnel (later campaign)", format!("{}: {}", c.name, c.tunnel_source), sha));
    }
    let ctoml = res.dir.join(crate::record::CAMPAIGN_TOML);
    let from_campaign = crate::record::read_table(&ctoml)
        .ok()
        .and_then(|t| t.get("models").and_then(|v| v.as_str()).map(|s| res.dir.join(s)));
    match models_override.map(std::path::PathBuf::from).or(from_campaign) {
        Some(p) => out.push(("models", p.display().to_string(), hash_file(&p))),
        None => out.push((
            "models",
            "built-in calibration/models.toml".into(),
            sha_hex(crate::config::MODELS_TOML.as_bytes()),
        )),
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_markup() {
        assert_eq!(escape("<script>alert(1)</script>"), "&lt;script&gt;alert(1)&lt;/script&gt;");
        assert_eq!(escape("a \"b\" & 'c'"), "a &quot;b&quot; &amp; &apos;c&apos;");
    }

    #[test]
    fn significant_digits() {
        assert_eq!(sig(123456.0, 4), "123456");
        assert_eq!(sig(0.012345, 3), "0.0123");
        assert_eq!(fixed(f64::NAN, 2), "–");
    }
}
