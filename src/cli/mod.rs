//! Subcommand dispatch. Each subcommand lives in its own file with its own
//! argument struct and usage text (`wtdaq help <command>`), parses its
//! arguments, calls the library and prints. Errors reach [`main`], which
//! prints them with their causes and exits non-zero.
//!
//! One spelling per concept, across every subcommand: an option that takes
//! a quantity carries its unit, as the files' column names do; the older
//! spellings stay as hidden aliases (accepted, not shown in `--help`):
//!
//! | concept | spelling | hidden aliases | subcommands |
//! |---|---|---|---|
//! | reference diameter, m | `--diameter-m` | `--diameter` | `acquire`, `sim`, `import lvm` |
//! | mounting angles, degrees | `--alpha-deg`, `--beta-deg` | `--alpha`, `--beta` | `acquire`, `sim`, `import lvm` |
//! | hold at each set-point, s | `--hold-s` | `--hold` | `plan`, `demo` |
//! | wind-off and transition times, s | `--wind-off-s`, `--transition-s` | `--wind-off`, `--transition` | `plan` |
//! | full-scale and model diameters, m | `--body-diameter-m`, `--model-diameter-m` | `--body-diameter`, `--model-diameter` | `plan` |
//! | replace an existing output | `--force` | `--replace` | `plan`, `import lvm` |
//! | less output | `--quiet`, `-q`: no progress, no summary, warnings always | | `reduce`, `report`, `export`, `acquire`, `demo` |
//! | output folder or file | `--out` | | every command that writes |
//!
//! Options whose names already say their unit (`--temp-k`, `--pressure-pa`,
//! `--utc-offset`) or that are counts and rates (`--points`, `--speed`,
//! `--drop-rate`) have one spelling. The acquisition timeouts and
//! `--duration` are seconds, as their help says.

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
    /// No progress bar, no summary (warnings are still printed).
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
        // Colour only on a terminal: a log file or a pipe gets plain text.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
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
            out::errln!("error: {}", said_once(&e));
            std::process::ExitCode::FAILURE
        }
    }
}

/// An error and its causes, `: `-separated, each said once: a cause whose
/// text the message already holds (an I/O error a typed error prints in its
/// own message and also hands out as its source) is not repeated.
fn said_once(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let t = cause.to_string();
        if t.is_empty() || text.contains(&t) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&t);
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_cause_is_said_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "No such file or directory (os error 2)");
        #[derive(Debug, thiserror::Error)]
        #[error("x.lvm: {source}")]
        struct Typed {
            source: std::io::Error,
        }
        let e = anyhow::Error::new(Typed { source: io }).context("importing x.lvm into run");
        let text = said_once(&e);
        assert_eq!(text, "importing x.lvm into run: x.lvm: No such file or directory (os error 2)");
        assert_eq!(format!("{e:#}").matches("os error 2").count(), 2, "what anyhow alone prints");
    }
}
