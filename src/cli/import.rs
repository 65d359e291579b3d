//! `wtdaq import`: bring recordings made by other tools into wtdaq.
//!
//! One subcommand per source format; today `lvm` (LabVIEW Measurement
//! files). The library ([`wtdaq::lvm`]) does the reading and writing; this
//! file parses arguments and prints.

use super::out::{errln, outln};
use std::path::PathBuf;

use anyhow::Context;

use super::num;
use wtdaq::lvm::{ImportOptions, MetaOverrides, Stream, parse_map};
use wtdaq::record::RunKind;

/// `wtdaq import` subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum Command {
    /// Read a LabVIEW Measurement (.lvm) file: show its channels or import it as a run stream.
    #[command(long_about = LVM_ABOUT, after_help = LVM_EXAMPLES)]
    Lvm(Box<LvmArgs>),
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum StreamArg {
    /// loadcell.csv: fx … tz (+ status, g0_v … g5_v).
    Loadcell,
    /// tunnel.csv: q, temperature, density (+ speed).
    Tunnel,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum KindArg {
    /// Model on the sting.
    Model,
    /// Sting alone.
    Tare,
}

const LVM_ABOUT: &str = "\
Read a LabVIEW Measurement (.lvm) file, as written by LabVIEW's \"Write To Measurement File\".

With --channels-json, print every segment and channel as read (name, unit, x0, dx, declared
samples, values; empty fields are null) so any tool can check the reading.

With --out, write one stream of a wtdaq-run/1 run folder: --stream says which, --map says
which LVM channel feeds which run-format column (the column names carry the units: fx_lbf or
fx_n, tx_lbfin or tx_nm, q_psf or q_pa, t_f or t_c, rho_kgm3, optional v_ms). seq counts
0, 1, 2, …; t_s comes from the X column or X0 + i·Delta_X. Import the load cell and then the
tunnel into the same folder: each import writes only its own stream file, keeps run.toml
(updating its rate) and merges events.csv. A stream the run already has is replaced only with
--force; a stream that would be shifted more than a day onto the run's clock is refused
unless --allow-long-shift. run.toml comes from --run-toml (missing keys are
derived), an existing run.toml, or the LVM header (started_at from Date/Time, rate from
Delta_X), with the --kind/--model/… options on top.";

const LVM_EXAMPLES: &str = "\
Examples:
  wtdaq import lvm tests/data/lvm/ladisk/short.lvm --channels-json | jq '.segments[0].channels[].name'
  wtdaq import lvm tests/data/lvm/example_forces.lvm --out runs/2019/sphere-a0 --stream loadcell \\
      --map fx_lbf=Fx,fy_lbf=Fy,fz_lbf=Fz,tx_lbfin=Tx,ty_lbfin=Ty,tz_lbfin=Tz \\
      --model sphere --diameter-m 0.0762 --utc-offset -5
  wtdaq import lvm tests/data/lvm/example_tunnel.lvm --out runs/2019/sphere-a0 --stream tunnel \\
      --map q_psf=q,t_f=T,rho_kgm3=rho --utc-offset -5";

/// `wtdaq import lvm`.
#[derive(Debug, clap::Args)]
pub struct LvmArgs {
    /// The .lvm file.
    pub file: PathBuf,
    /// Print the channels read, as JSON, and stop.
    #[arg(
        long,
        conflicts_with_all = ["out", "stream", "map", "run_toml", "segment", "no_align", "replace", "allow_long_shift", "kind", "model",
            "diameter_m", "alpha_deg", "beta_deg", "tare_run"]
    )]
    pub channels_json: bool,
    /// Run folder to write (its name is the run_id).
    #[arg(long, value_name = "RUN_DIR", required_unless_present = "channels_json", requires_all = ["stream", "map"])]
    pub out: Option<PathBuf>,
    /// Which stream of the run the file feeds.
    #[arg(long, value_enum)]
    pub stream: Option<StreamArg>,
    /// COLUMN=CHANNEL,… (a channel may also be given as #k, its 0-based index).
    #[arg(long, value_name = "COLUMN=CHANNEL,...")]
    pub map: Option<String>,
    /// A run.toml to start from; keys it lacks are derived from the file.
    #[arg(long, value_name = "FILE")]
    pub run_toml: Option<PathBuf>,
    /// Import only this segment (0-based, as in --channels-json); default: all, joined.
    #[arg(long)]
    pub segment: Option<usize>,
    /// Hours the LVM's Date/Time (local time of the lab) is ahead of UTC, e.g. -5 for EST.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub utc_offset: f64,
    /// Do not shift t_s onto an existing run's clock by the difference of start times.
    #[arg(long)]
    pub no_align: bool,
    /// Replace the stream's file if the run already has one (refused otherwise).
    #[arg(long = "force", alias = "replace")]
    pub replace: bool,
    /// Accept an alignment that shifts the stream by more than a day (refused otherwise).
    #[arg(long)]
    pub allow_long_shift: bool,
    /// run.toml `kind`.
    #[arg(long, value_enum)]
    pub kind: Option<KindArg>,
    /// run.toml `model` (a catalogue name such as sphere).
    #[arg(long)]
    pub model: Option<String>,
    /// run.toml `diameter_m`.
    #[arg(long, alias = "diameter", value_name = "M")]
    pub diameter_m: Option<f64>,
    /// run.toml `alpha_deg`.
    #[arg(long, alias = "alpha", value_name = "DEG", allow_negative_numbers = true)]
    pub alpha_deg: Option<f64>,
    /// run.toml `beta_deg`.
    #[arg(long, alias = "beta", value_name = "DEG", allow_negative_numbers = true)]
    pub beta_deg: Option<f64>,
    /// run.toml `tare_run`.
    #[arg(long)]
    pub tare_run: Option<String>,
}

pub fn run(c: Command) -> anyhow::Result<()> {
    match c {
        Command::Lvm(a) => lvm(*a),
    }
}

fn lvm(a: LvmArgs) -> anyhow::Result<()> {
    if a.channels_json {
        let f = wtdaq::lvm::read_all(&a.file)?;
        for w in &f.warnings {
            errln!("warning: {}: {w}", a.file.display());
        }
        outln!("{}", serde_json::to_string_pretty(&f.to_json())?);
        return Ok(());
    }
    let (Some(out), Some(stream), Some(map)) = (a.out, a.stream, a.map) else {
        anyhow::bail!("--out needs --stream and --map");
    };
    let map = parse_map(&map).map_err(|e| anyhow::anyhow!("--map: {e}"))?;
    let stream = match stream {
        StreamArg::Loadcell => Stream::Loadcell,
        StreamArg::Tunnel => Stream::Tunnel,
    };
    num::within("--utc-offset", a.utc_offset, -14.0, 14.0, "hours")?;
    if let Some(d) = a.diameter_m {
        num::diameter("--diameter-m", d)?;
    }
    for (name, v) in [("--alpha-deg", a.alpha_deg), ("--beta-deg", a.beta_deg)] {
        if let Some(v) = v {
            num::angle(name, v)?;
        }
    }
    let mut opts = ImportOptions::new(stream, map);
    opts.run_toml = a.run_toml;
    opts.segment = a.segment;
    opts.utc_offset_h = a.utc_offset;
    opts.align = !a.no_align;
    opts.replace = a.replace;
    opts.allow_long_shift = a.allow_long_shift;
    opts.meta = MetaOverrides {
        kind: a.kind.map(|k| match k {
            KindArg::Model => RunKind::Model,
            KindArg::Tare => RunKind::Tare,
        }),
        model: a.model,
        diameter_m: a.diameter_m,
        alpha_deg: a.alpha_deg,
        beta_deg: a.beta_deg,
        tare_run: a.tare_run,
    };
    let s = wtdaq::lvm::import_lvm(&a.file, &out, &opts)
        .with_context(|| format!("importing {} into {}", a.file.display(), out.display()))?;
    for w in &s.warnings {
        errln!("warning: {w}");
    }
    outln!(
        "{}: {} samples from {} segment(s), t_s {:.6} … {:.6} s, {:.6} Hz, started_at {}{}{}",
        s.written.display(),
        s.samples,
        s.segments,
        s.t_first_s,
        s.t_last_s,
        s.rate_hz,
        s.started_at,
        if s.offset_s != 0.0 {
            format!(", shifted {:.6} s onto the run's clock", s.offset_s)
        } else {
            String::new()
        },
        if s.marks > 0 { format!(", {} comment marks", s.marks) } else { String::new() },
    );
    Ok(())
}
