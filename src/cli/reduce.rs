//! `wtdaq reduce`: a campaign's runs to `results.csv`.

use super::out::{errln, out, outln};
use wtdaq::reduce;

const AFTER_HELP: &str = "\
Each run folder under CAMPAIGN (run.toml, loadcell.csv, tunnel.csv, events.csv) is
read once, its steady q holds found, the wind-off zeros at both ends removed as a
linear drift, the tare run's sting load interpolated in q and subtracted, forces
rotated by the alpha/beta direction cosines and turned into C = F/(qS) against the
turbulence-corrected Reynolds number. Points below the tunnel's minimum q (NCSU:
1.2 psf) are left out. u_cd is the expanded 95 % uncertainty.

Several CAMPAIGN folders are reduced together into one table, each point labelled
with its campaign. --tare MODEL_RUN=TARE_RUN overrides run.toml's tare_run; a model
whose tare is missing or invalid is reduced without one and flagged.

Writes (default reports/<campaign>/):
  results.csv      one row per steady point (model, run_id, point, q_pa, ..., cd, u_cd,
                   ..., campaign, cmx, cmy, cmz and their uncertainties)
  results.json     the same, one object per point, for scripts
  diagnostics.csv  every plateau: window, samples, gaps, zero and tare removed, budget
  runs.csv         the run inventory: samples, gaps, drift, saturation, events

Examples:
  wtdaq reduce runs/demo --out reports/demo
  wtdaq reduce runs/demo --tare box-kite-a15b10=sting-a0 --out reports/retared";

/// Arguments of `wtdaq reduce`.
#[derive(Debug, clap::Args)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    #[command(flatten)]
    c: super::CampaignArgs,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let started = std::time::Instant::now();
    let (res, out) = args.c.reduce(false)?;
    let paths = reduce::write_all(&res, &out)?;
    // Warnings are never quiet: `-q` drops the table and the summary only.
    for w in &res.warnings {
        errln!("{}", wtdaq::warning::line(w));
    }
    if !args.c.quiet {
        out!("{}", reduce::summary_table(&res));
        let bytes: u64 = res.runs.iter().map(|r| r.inventory.bytes).sum();
        let secs = started.elapsed().as_secs_f64();
        outln!(
            "{} points from {} runs ({:.1} MB in {:.2} s); wrote {}",
            res.points.len(),
            res.runs.len(),
            bytes as f64 / 1e6,
            secs,
            paths.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
        );
    }
    Ok(())
}
