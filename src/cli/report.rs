//! `wtdaq report`: reduce a campaign and write its figures and HTML report.

use super::out::{errln, outln};
use super::progress;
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

Several campaigns give one comparison: each is a series family (its own marker and
line style, its name in the legend), every point and input file is labelled with its
campaign. --reference FILE.csv overlays published data (columns re or re_eff, cd,
optional u_cd, model, label; '#' lines hold the citation). --tare MODEL_RUN=TARE_RUN
re-tares a model run against another sting run. --full-scale sets the top axis;
without it the axis is the full-scale body the runs' schedule.toml files name
(`wtdaq plan --out` writes it, `wtdaq acquire --schedule` keeps a copy in the run),
else mars:6. Runs whose schedules disagree give a warning and the default axis.

Examples:
  wtdaq report runs/demo --out reports/demo
  wtdaq report runs/demo --reference calibration/reference/roos-willmarth-1971-sphere.csv
  wtdaq report runs/demo demo-2/runs --full-scale earth:2 --out reports/compare
  xdg-open reports/demo/report.html";

/// Arguments of `wtdaq report`.
#[derive(Debug, clap::Args)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    #[command(flatten)]
    c: super::CampaignArgs,
    /// Published data to overlay on the C_D figures (repeatable).
    #[arg(long = "reference", value_name = "FILE.csv")]
    references: Vec<std::path::PathBuf>,
    /// Top axis of the C_D figures: the wind speed at which a full-scale body meets
    /// the same Re: PLANET:DIAMETER_M (mars:6, earth:2), or none [default: the body
    /// in the runs' schedule.toml, else mars:6].
    #[arg(long, value_name = "PLANET:D_M|none", value_parser = parse_full_scale)]
    full_scale: Option<wtdaq::report::FullScale>,
}

fn parse_full_scale(s: &str) -> Result<wtdaq::report::FullScale, wtdaq::report::FullScaleError> {
    wtdaq::report::FullScale::parse(s)
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let started = std::time::Instant::now();
    // Reference files first: a malformed one stops before the long reduction.
    let references =
        args.references.iter().map(|p| report::load_reference(p)).collect::<Result<Vec<_>, _>>()?;
    let (res, out) = args.c.reduce(true)?;
    let rep = report::write_report(
        &res,
        &out,
        &ReportOptions {
            progress: progress::bars(!args.c.quiet),
            models_override: args.c.models.clone(),
            references,
            full_scale: args.full_scale,
        },
    )
    .with_context(|| format!("writing the report into {}", out.display()))?;
    // Warnings are never quiet: `-q` drops the summary only.
    for w in &res.warnings {
        errln!("{}", wtdaq::warning::line(w));
    }
    for w in &rep.warnings {
        errln!("{}", wtdaq::warning::line(w));
    }
    if !args.c.quiet {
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
