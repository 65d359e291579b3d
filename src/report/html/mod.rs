//! The HTML report: one self-contained file.
//!
//! Everything is inside the page: the figures as inline SVG (their text as
//! glyph outlines, so no font is fetched), one inline style sheet, no
//! script. Nothing is loaded from anywhere; the only URLs are the plain-text
//! citations. The page is a maud template: every string that comes from a
//! run's files (run ids, model names, notes, event details, warnings, paths,
//! reference labels and citations) is escaped by the template engine before
//! it reaches the page, so a note is text, never markup. The only
//! unescaped insertions are the style sheet below and the figures' SVG,
//! which wtdaq draws itself (their titles are escaped where they are drawn).

mod caption;
mod tables;

use maud::{DOCTYPE, Markup, PreEscaped, html};

use super::analysis::FullScale;
use super::analysis::{self, Deviation};
use super::figures::FigureFile;
use super::reference::Reference;
use crate::correlations::SPHERE_CORRELATIONS;
use crate::reduce::CampaignResult;
use crate::units;

/// The page's style. It fits a 1280 px window without sideways scrolling:
/// the page is at most 1250 px wide including its padding, a figure is as
/// wide as the page, every table is its own scroll box (a wide table
/// scrolls inside the page, never the page), and long words (paths,
/// hashes, names) break in running text.
const CSS: &str = "
*, *::before, *::after { box-sizing: border-box; }
body { font-family: 'DejaVu Sans', 'Helvetica Neue', Arial, sans-serif; margin: 2em auto; max-width: 1250px;
  color: #111; line-height: 1.45; padding: 0 1em; }
h1, h2, p, li, figcaption, summary { overflow-wrap: anywhere; }
h1 { font-size: 1.8em; margin-bottom: 0.2em; }
h2 { border-bottom: 2px solid #0072b2; padding-bottom: 0.15em; margin-top: 2em; }
table { border-collapse: collapse; font-size: 0.86em; margin: 0.8em 0; display: block; max-width: 100%;
  overflow-x: auto; }
img, svg { max-width: 100%; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.5em; text-align: right; vertical-align: top; }
th { background: #eef3f8; }
td.l, th.l { text-align: left; }
tr:nth-child(even) td { background: #fafafa; }
figure { margin: 1.5em 0; page-break-inside: avoid; }
figure svg { width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { font-size: 0.92em; margin-top: 0.4em; }
.warn { color: #8a3a00; }
.mono, code { font-family: 'DejaVu Sans Mono', monospace; font-size: 0.9em; }
.scroll { overflow-x: auto; max-width: 100%; }
sub { font-size: 0.72em; }
nav ul { columns: 2; }
@media print { nav { display: none; } h2 { page-break-before: auto; } }
";

use crate::reduce::output::sig;

fn fixed(x: f64, dec: usize) -> String {
    if x.is_finite() { format!("{x:.dec$}") } else { "–".into() }
}

/// Inline SVG body of a figure (the document without any XML prolog).
fn inline_svg(f: &FigureFile) -> &str {
    let s = &f.svg_text;
    s.find("<svg").map_or(s.as_str(), |i| &s[i..])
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

/// The sections of the page, as (anchor, heading) in page order.
const SECTIONS: [(&str, &str); 9] = [
    ("summary", "Summary"),
    ("figures", "Figures"),
    ("sphere", "Sphere validation"),
    ("references", "Reference data"),
    ("points", "Points"),
    ("runs", "Run inventory"),
    ("blockage", "Blockage"),
    ("warnings", "Warnings"),
    ("provenance", "Provenance"),
];

/// The figures, inline, numbered, each with its caption and file names.
fn figures(
    res: &CampaignResult,
    figs: &[FigureFile],
    devs: &[Option<Deviation>],
    refs: &[Reference],
    fs: FullScale,
) -> Markup {
    html! {
        h2 id="figures" { "Figures" }
        @for (i, f) in figs.iter().enumerate() {
            figure id={ "fig-" (f.stem) } {
                (PreEscaped(inline_svg(f)))
                figcaption {
                    b { "Figure " (i + 1) "." } " " (f.title) ". "
                    (super::typeset::html(&caption::caption(f, res, devs, refs, fs))) " "
                    span.mono { "figures/" (f.stem) ".png" } ", " span.mono { "figures/" (f.stem) ".svg" }
                }
            }
        }
    }
}

/// Where every number came from: the configuration and the input files, hashed.
fn provenance(res: &CampaignResult, models_override: Option<&str>, refs: &[Reference]) -> Markup {
    html! {
        h2 id="provenance" { "Provenance" }
        p {
            "wtdaq " (env!("CARGO_PKG_VERSION")) " (reduction and report). The same input files give \
             the same report, byte for byte."
        }
        table {
            tr { th.l { "Configuration" } th.l { "Source" } th.l { "SHA-256" } }
            @for (what, source, sha) in configuration(res, models_override) {
                tr { td.l { (what) } td.l.mono { (source) } td.l.mono { (sha) } }
            }
            @for r in refs {
                tr { td.l { "reference data" } td.l.mono { (r.path.display()) } td.l.mono { (r.sha256) } }
            }
        }
        div.scroll { table {
            tr { th.l { "Input file" } th { "Bytes" } th.l { "SHA-256" } }
            @for f in &res.inputs {
                tr { td.l.mono { (shown_input(res, &f.path)) } td { (f.bytes) } td.l.mono { (f.sha256) } }
            }
        } }
    }
}

/// The report page with published data and a full-scale axis.
pub(super) fn render_full(
    res: &CampaignResult,
    figs: &[FigureFile],
    models_override: Option<&str>,
    refs: &[Reference],
    fs: FullScale,
    report_warnings: &[super::ReportWarning],
) -> String {
    let sphere = super::sphere_points(res);
    let devs: Vec<Option<Deviation>> =
        SPHERE_CORRELATIONS.iter().map(|c| analysis::deviation(&sphere, c)).collect();
    let models = super::model_order(&res.points);
    let dirs = res.campaigns.iter().map(|c| c.dir.display().to_string()).collect::<Vec<_>>().join(", ");
    let page = html! {
        (DOCTYPE)
        html lang="en" {
            head {
                meta charset="utf-8";
                meta name="viewport" content="width=device-width, initial-scale=1";
                title { "wtdaq report: " (res.campaign) }
                style { (PreEscaped(CSS)) }
            }
            body {
                h1 { "Wind-tunnel campaign " (res.campaign) }
                p {
                    "Reduced and reported by wtdaq " (env!("CARGO_PKG_VERSION")) " from the raw runs in "
                    span.mono { (dirs) } "."
                }
                (tables::campaigns(res))
                nav { h2 { "Contents" } ul { @for (id, t) in SECTIONS { li { a href={ "#" (id) } { (t) } } } } }
                (tables::summary(res, fs, &models, &devs, res.warnings.len() + report_warnings.len()))
                (figures(res, figs, &devs, refs, fs))
                (tables::sphere(&sphere, &devs))
                (tables::references(refs))
                (tables::points(res, fs))
                (tables::runs(res))
                (tables::blockage(res))
                (tables::warnings(res, report_warnings))
                (provenance(res, models_override, refs))
                p { "Units: SI throughout; q in Pa (" (sig(units::PA_PER_PSF, 6)) " Pa per psf)." }
            }
        }
    };
    let mut out = page.into_string();
    out.push('\n');
    out
}

/// The tunnel and model configuration with their hashes.
fn configuration(res: &CampaignResult, models_override: Option<&str>) -> Vec<(&'static str, String, String)> {
    let mut out = Vec::new();
    let hash_file = |p: &std::path::Path| {
        std::fs::read(p).map(|b| crate::digest::sha256_hex(&b)).unwrap_or_else(|_| "unreadable".into())
    };
    if res.tunnel_source.starts_with("built-in") {
        out.push((
            "tunnel",
            res.tunnel_source.clone(),
            crate::digest::sha256_hex(crate::config::NCSU_TUNNEL_TOML.as_bytes()),
        ));
    } else {
        out.push(("tunnel", res.tunnel_source.clone(), hash_file(std::path::Path::new(&res.tunnel_source))));
    }
    for c in res.campaigns.iter().skip(1) {
        let sha = if c.tunnel_source.starts_with("built-in") {
            crate::digest::sha256_hex(crate::config::NCSU_TUNNEL_TOML.as_bytes())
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
            crate::digest::sha256_hex(crate::config::MODELS_TOML.as_bytes()),
        )),
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn significant_digits() {
        assert_eq!(sig(123456.0, 4), "123456");
        assert_eq!(sig(0.012345, 3), "0.0123");
        assert_eq!(fixed(f64::NAN, 2), "–");
    }

    #[test]
    fn the_template_escapes_markup() {
        let s = "<script>alert(1)</script> & \"q\"";
        let m = html! { td { (s) } };
        assert_eq!(m.into_string(), "<td>&lt;script&gt;alert(1)&lt;/script&gt; &amp; &quot;q&quot;</td>");
    }
}
