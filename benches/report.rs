//! Report benchmark: the closed-loop tests' standard campaign (tests/it/support:
//! a sting tare and a model at two attitudes, 10 kHz load cell, 1 kHz tunnel,
//! four runs) is synthesised, reduced, and its HTML report with every figure
//! written; the reduction and the report are timed apart.
//!
//! Why a benchmark and not a test: speed depends on the machine and on who
//! else is using it, so it is measured on demand (`cargo bench --bench
//! report`) and the figures go in docs/report.md, never asserted.
//! `WTDAQ_BENCH_REPORT_DIR=DIR` writes the report there, to look at it.

#[path = "../tests/it/support/mod.rs"]
mod support;

use std::path::PathBuf;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    if std::env::args().any(|a| a == "--list") {
        return Ok(());
    }
    let (_tmp, dir) = support::campaign_dir("speed");
    support::standard_campaign(&dir);
    let t0 = Instant::now();
    let res = wtdaq::reduce::reduce_campaign(&dir, &Default::default())?;
    let t1 = Instant::now();
    let out = std::env::var_os("WTDAQ_BENCH_REPORT_DIR").map_or_else(|| dir.join("report"), PathBuf::from);
    let rep = wtdaq::report::write_report(&res, &out, &Default::default())?;
    let t2 = Instant::now();
    let samples: u64 = res.runs.iter().map(|r| r.inventory.loadcell_samples).sum();
    let html = std::fs::metadata(&rep.html)?.len();
    println!(
        "{} runs, {samples} load-cell samples: reduce {:.2} s, report ({} figures, html {:.1} MB) {:.2} s",
        res.runs.len(),
        (t1 - t0).as_secs_f64(),
        rep.figures.len(),
        html as f64 / 1e6,
        (t2 - t1).as_secs_f64()
    );
    Ok(())
}
