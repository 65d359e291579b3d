//! `wtdaq report`: reduce a campaign and write its figures and HTML report.

use super::out::{errln, outln};
use anyhow::Context;
use wtdaq::report::{self, ReportOptions};

const AFTER_HELP: &str = "\
Reduces the campaign exactly as `wtdaq reduce` does, then draws every figure as PNG
(1600x1000 px) and SVG (text as outlines, no font needed) and writes one
self-contained report.html (figures inline, no scripts, nothing fetched).

Writes (default reports/<campaign>/):
  report.html      summary, figures, points with 95 % uncertainties and the Mars
                   wind speed of a 6 m rover at the same Re, run inventory, blockage,
                   warnings, provenance (wtdaq version, SHA-256 of every input)
  results.csv      one row per steady point (also diagnostics.csv, runs.csv)
  figures/         cd_re_<model>, cd_re_comparison, sphere_validation,
                   cx_cz_<model>, tare_<run>, run_<run> (.png and .svg)

Example:
  wtdaq report runs/demo --out reports/demo
  xdg-open reports/demo/report.html";

/// Arguments of `wtdaq report`.
#[derive(Debug, clap::Args)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    #[command(flatten)]
    c: super::CampaignArgs,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let started = std::time::Instant::now();
    let (res, out) = args.c.reduce(true)?;
    let rep = report::write_report(
        &res,
        &out,
        &ReportOptions { progress: !args.c.quiet, models_override: args.c.models.clone() },
    )
    .with_context(|| format!("writing the report into {}", out.display()))?;
    if !args.c.quiet {
        for w in &res.warnings {
            errln!("warning: {w}");
        }
        outln!(
            "{} points from {} runs, {} figures in {:.2} s; wrote {}",
            res.points.len(),
            res.runs.len(),
            rep.figures.len(),
            started.elapsed().as_secs_f64(),
            rep.html.display()
        );
    }
    Ok(())
}
