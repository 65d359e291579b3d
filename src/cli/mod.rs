//! Subcommand dispatch. Each subcommand lives in its own file with its own
//! argument struct and usage text (`wtdaq help <command>`), parses its
//! arguments, calls the library and prints. Errors reach [`main`], which
//! prints them with their causes and exits non-zero.

use clap::{Parser, Subcommand};

mod acquire;
mod cal;
mod demo;
mod export;
mod import;
mod num;
mod out;
mod plan;
mod progress;
mod reduce;
mod report;
mod sim;

/// Data acquisition and reduction for wind-tunnel force testing.
#[derive(Debug, Parser)]
#[command(name = "wtdaq", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Reduce a campaign's runs to a coefficient-vs-Reynolds table.
    Reduce(reduce::Args),
    /// Write plots and a self-contained HTML report of a campaign.
    Report(report::Args),
    // An explicit `about` (not a doc comment) keeps acquire's own long_about.
    #[command(about = "Record a run from a load cell and the tunnel.")]
    Acquire(acquire::Args),
    /// Run a virtual tunnel and load cell on loopback.
    Sim(sim::Args),
    /// Record, reduce and report a whole simulated campaign.
    Demo(demo::Args),
    /// Plan a test matrix from full-scale conditions.
    Plan(plan::Args),
    /// Read and apply ATI calibration files.
    #[command(subcommand)]
    Cal(cal::Command),
    /// Import recordings from other tools.
    #[command(subcommand)]
    Import(import::Command),
    /// Export a campaign to an archive format (Parquet).
    #[command(subcommand)]
    Export(export::Command),
}

/// What `reduce` and `report` both take: the campaign and its configuration.
#[derive(Debug, clap::Args)]
pub(crate) struct CampaignArgs {
    /// The campaign folder (a folder of run folders, or a Parquet archive from
    /// `wtdaq export parquet`); several give one comparison, each campaign a
    /// series family.
    #[arg(required = true, num_args = 1..)]
    campaigns: Vec<std::path::PathBuf>,
    /// Output folder [default: reports/<campaign name>].
    #[arg(long)]
    out: Option<std::path::PathBuf>,
    /// Tunnel configuration overriding the campaign's (e.g. calibration/ncsu-subsonic.toml).
    #[arg(long)]
    tunnel: Option<std::path::PathBuf>,
    /// Model catalogue overriding the campaign's.
    #[arg(long)]
    models: Option<std::path::PathBuf>,
    /// Re-tare: subtract TARE_RUN's sting load from MODEL_RUN's, overriding
    /// run.toml's `tare_run` (repeatable; either may be CAMPAIGN/RUN).
    #[arg(long = "tare", value_name = "MODEL_RUN=TARE_RUN", value_parser = parse_tare)]
    tares: Vec<(String, String)>,
    /// No progress bar, no summary.
    #[arg(long, short)]
    quiet: bool,
}

impl CampaignArgs {
    /// Reduce the campaign; returns the result and the output folder.
    pub(crate) fn reduce(
        &self,
        hash_inputs: bool,
    ) -> anyhow::Result<(wtdaq::reduce::CampaignResult, std::path::PathBuf)> {
        use anyhow::Context;
        let opts = wtdaq::reduce::ReduceOptions {
            tunnel: self.tunnel.clone(),
            models: self.models.clone(),
            bin_s: None,
            progress: progress::bars(!self.quiet),
            hash_inputs,
            tares: self.tares.clone(),
        };
        let shown = self.campaigns.iter().map(|c| c.display().to_string()).collect::<Vec<_>>().join(", ");
        let res = wtdaq::reduce::reduce_campaigns(&self.campaigns, &opts)
            .with_context(|| format!("reducing {shown}"))?;
        let default = res.campaigns.iter().map(|c| c.name.as_str()).collect::<Vec<_>>().join("_vs_");
        let out = self.out.clone().unwrap_or_else(|| std::path::PathBuf::from("reports").join(default));
        Ok((res, out))
    }
}

/// `--tare MODEL_RUN=TARE_RUN`.
fn parse_tare(s: &str) -> anyhow::Result<(String, String)> {
    match s.split_once('=') {
        Some((m, t)) if !m.trim().is_empty() && !t.trim().is_empty() => {
            Ok((m.trim().to_owned(), t.trim().to_owned()))
        }
        _ => Err(anyhow::anyhow!("`{s}` is not MODEL_RUN=TARE_RUN (e.g. --tare box-kite-a0=sting-a0)")),
    }
}

/// Parse the command line, run the subcommand, report errors.
pub fn main() -> std::process::ExitCode {
    out::guard_std_fds();
    let cli = Cli::parse();
    tracing_subscriber::fmt()
        .log_internal_errors(false)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("WTDAQ_LOG").unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let result = match cli.command {
        Command::Reduce(a) => reduce::run(a),
        Command::Report(a) => report::run(a),
        Command::Acquire(a) => acquire::run(a),
        Command::Sim(a) => sim::run(a),
        Command::Demo(a) => demo::run(a),
        Command::Plan(a) => plan::run(a),
        Command::Cal(c) => cal::run(c),
        Command::Import(c) => import::run(c),
        Command::Export(c) => export::run(c),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        // The reader of stdout went away: it wants no more, and that is no failure.
        Err(e) if out::is_output_closed(&e) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            out::errln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
