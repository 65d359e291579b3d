//! `wtdaq export parquet`: a campaign's CSV runs to a Parquet archive.

use super::out::{errln, outln};
use super::progress;
use anyhow::Context;
use wtdaq::archive::{self, ExportOptions};

const AFTER_HELP: &str = "\
Writes the campaign as Apache Parquet, partitioned the Hive way (docs/contracts.md
section 9, docs/archive.md), so that DuckDB, Spark or polars read many campaigns as
one table, and `wtdaq reduce` / `wtdaq report` take the folder as a campaign:

  DIR/runs.parquet                          one row per run (the keys of run.toml)
  DIR/loadcell/run_id=<id>/part-0.parquet   the columns of loadcell.csv
  DIR/tunnel/run_id=<id>/part-0.parquet     the columns of tunnel.csv
  DIR/events/run_id=<id>/part-0.parquet     the columns of events.csv
  DIR/campaign.toml                         copied, with the files it names

Column names and units are those of the CSV; everything is zstd-compressed,
t_s byte-stream-split, measurements dictionary-encoded. The CSV runs are left as they are; DIR must be new or empty.

Example:
  wtdaq demo --out runs/demo
  wtdaq export parquet runs/demo --out archive/demo
  wtdaq reduce archive/demo --out reports/demo-archive";

/// Export subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum Command {
    /// Write a campaign as Hive-partitioned Parquet (docs/archive.md).
    #[command(after_help = AFTER_HELP)]
    Parquet(ParquetArgs),
}

/// Arguments of `wtdaq export parquet`.
#[derive(Debug, clap::Args)]
pub struct ParquetArgs {
    /// The campaign folder (a folder of run folders, each with a run.toml).
    campaign: std::path::PathBuf,
    /// The archive folder to write (new or empty).
    #[arg(long)]
    out: std::path::PathBuf,
    /// zstd compression level, 1 (fastest) to 22 (smallest).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(i32).range(1..=22))]
    zstd_level: i32,
    /// No progress bar, no summary (warnings are still printed).
    #[arg(long, short)]
    quiet: bool,
}

pub fn run(c: Command) -> anyhow::Result<()> {
    match c {
        Command::Parquet(a) => parquet(a),
    }
}

fn parquet(a: ParquetArgs) -> anyhow::Result<()> {
    let started = std::time::Instant::now();
    let opts = ExportOptions { progress: progress::bars(!a.quiet), zstd_level: a.zstd_level };
    let sum = archive::export_campaign(&a.campaign, &a.out, &opts)
        .with_context(|| format!("exporting {} to {}", a.campaign.display(), a.out.display()))?;
    // Warnings are never quiet: `-q` drops the summary only.
    for w in &sum.warnings {
        errln!("{}", wtdaq::warning::line(w));
    }
    if !a.quiet {
        let secs = started.elapsed().as_secs_f64();
        outln!(
            "{} runs, {} rows: {:.1} MB of CSV to {:.1} MB of Parquet ({:.1}x smaller) in {:.2} s ({:.0} MB/s); wrote {}",
            sum.runs,
            sum.rows,
            sum.csv_bytes as f64 / 1e6,
            sum.parquet_bytes as f64 / 1e6,
            sum.csv_bytes as f64 / sum.parquet_bytes.max(1) as f64,
            secs,
            sum.csv_bytes as f64 / 1e6 / secs.max(1e-9),
            a.out.display()
        );
    }
    Ok(())
}
