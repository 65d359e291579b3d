//! `wtdaq import`: bring recordings made by other tools into wtdaq.
//!
//! One subcommand per source format: `lvm` (LabVIEW Measurement files),
//! `csv` (text tables) and `tdms` (LabVIEW / NI-DAQmx TDMS files). The library ([`wtdaq::import`]) does the reading and
//! writing; this file parses arguments, draws the campaign's progress and prints.

use super::out::{errln, outln};
use std::path::PathBuf;

use anyhow::Context;

use super::num;
use wtdaq::import::campaign::{CampaignDefaults, import_campaign};
use wtdaq::import::csv::{CsvOptions, parse_delimiter};
use wtdaq::import::{
    BiasChoice, Format, GaugeOptions, ImportOptions, ImportSummary, MetaOverrides, Stream, parse_map,
};
use wtdaq::record::RunKind;

/// `wtdaq import` subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum Command {
    /// Read a LabVIEW Measurement (.lvm) file: show its channels or import it as a run stream.
    #[command(long_about = LVM_ABOUT, after_help = LVM_EXAMPLES)]
    Lvm(Box<LvmArgs>),
    /// Import a text table (CSV, TSV, semicolon-separated) from MATLAB, Excel, pandas or LabVIEW as a run stream.
    #[command(long_about = CSV_ABOUT, after_help = CSV_EXAMPLES)]
    Csv(Box<CsvArgs>),
    /// Read a LabVIEW / NI-DAQmx TDMS (.tdms) file: show its properties and channels or import it as a run stream.
    #[command(long_about = TDMS_ABOUT, after_help = TDMS_EXAMPLES)]
    Tdms(Box<TdmsArgs>),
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
Delta_X), with the --kind/--model/… options on top.

Gauge volts: map g0_v … g5_v and pass --cal FILE.cal; fx … tz are computed as acquisition
does (bias: the mean of the opening 0.5 s wind-off window, or --bias V,V,V,V,V,V), the volts
are kept, and the .cal is copied into the run. A whole campaign: --campaign DIR --runs runs.csv
(see docs/import.md).";

const LVM_EXAMPLES: &str = "\
Examples:
  wtdaq import lvm tests/data/lvm/ladisk/short.lvm --channels-json | jq '.segments[0].channels[].name'
  wtdaq import lvm tests/data/lvm/example_forces.lvm --out runs/2019/sphere-a0 --stream loadcell \\
      --map fx_lbf=Fx,fy_lbf=Fy,fz_lbf=Fz,tx_lbfin=Tx,ty_lbfin=Ty,tz_lbfin=Tz \\
      --model sphere --diameter-m 0.0762 --utc-offset -5
  wtdaq import lvm tests/data/lvm/example_tunnel.lvm --out runs/2019/sphere-a0 --stream tunnel \\
      --map q_psf=q,t_f=T,rho_kgm3=rho --utc-offset -5";

const CSV_ABOUT: &str = "\
Import a text table as one stream of a wtdaq-run/1 run folder: CSV, TSV or semicolon-separated
(--delimiter, detected by default), with a decimal comma (--decimal-comma), a UTF-8 BOM, CR LF
line ends, quoted header cells, exponent notation; a header row or none (columns #0, #1, …).

--map says which column feeds which run column (COLUMN=HEADER or COLUMN=#k). Without --map,
header names that carry their unit map themselves: fx_n, `Fx (N)`, `fx [lbf]`, `Tz (N·m)`,
q_psf, `T (°C)`, `rho (kg/m^3)`, `g0 (V)`. A table that cannot be matched is refused with the
columns found and a --map that would work. The time is a time column (t_s, time, `Time (s)`,
`t [ms]`, RFC 3339 timestamps, or --time-column NAME) or a rate (--rate HZ).

Gauge volts (g0_v … g5_v) take --cal FILE.cal [--bias start|V,…] as for lvm. The run.toml
options, --run-toml, --force and the alignment onto an existing run's clock are as for lvm.
A whole campaign: --campaign DIR --runs runs.csv (one row per file; see docs/import.md).";

const CSV_EXAMPLES: &str = "\
Examples:
  wtdaq import csv tests/data/csv/pandas_forces.csv --out runs/csv/sphere-a0 --stream loadcell --model sphere
  wtdaq import csv tests/data/csv/excel_semicolon.csv --out runs/csv/sphere-a0 --stream tunnel \\
      --decimal-comma --map q_pa=q,t_c=T,rho_kgm3=rho
  wtdaq import csv tests/data/csv/daq_volts.tsv --out runs/csv/volts-a0 --stream loadcell \\
      --cal tests/data/ati/synthetic-gamma-si-65-5.cal --rate 1000
  wtdaq import csv --campaign runs/csv-campaign --runs tests/data/csv/campaign/runs.csv";

const TDMS_ABOUT: &str = "\
Read a TDMS file, as LabVIEW's TDMS functions and NI-DAQmx logging write it (incremental
metadata, interleaved or DAQmx raw data with NI scaling, big-endian segments, a last segment
cut short by a crash: what is whole is read, with a warning).

With --channels-json, print the file's properties, every group with its properties and every
channel with its type, length, properties and values (numbers scaled as NI scaling says,
timestamps as RFC 3339 strings, non-finite numbers as null) so any tool can check the reading.

With --out, write one stream of a wtdaq-run/1 run folder: --map names each run column's
channel as GROUP/CHANNEL (fx_n=Load cell/Fx, q_pa=Tunnel/q, g0_v=Dev1/ai0, …); without --map,
channel names that carry their unit map themselves. t_s is the first mapped channel's waveform
timing: wf_start_offset + i·wf_increment; started_at is its wf_start_time. Or a time channel,
t_s=GROUP/CHANNEL: float seconds (unit_string s or ms), or TDMS timestamps counted from the
first (which is then started_at); one going backwards or not finite is refused, naming the
sample. The mapped channels must share one rate; of unequal lengths, the samples they all have
are imported, with a warning naming each channel's length. Every file, group and channel
property (with its TDMS type) is kept in the run as tdms_<stream>_properties.json. Gauge volts (g0_v … g5_v) take --cal FILE.cal [--bias start|V,…]; the
run.toml options, --run-toml, --force and the alignment onto an existing run's clock are as
for lvm. A whole campaign: --campaign DIR --runs runs.csv (format tdms; see docs/import.md).";

const TDMS_EXAMPLES: &str = "\
Examples:
  wtdaq import tdms tests/data/tdms/loadcell.tdms --channels-json | jq '.channels[].name'
  wtdaq import tdms tests/data/tdms/loadcell.tdms --out runs/tdms/lc-a0 --stream loadcell \\
      --map 'fx_n=Load cell/Fx,fy_n=Load cell/Fy,fz_n=Load cell/Fz,tx_nm=Load cell/Tx,ty_nm=Load cell/Ty,tz_nm=Load cell/Tz' \\
      --model sphere";

/// What every import writes, and how (shared by `lvm` and `csv`).
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Run folder to write (its name is the run_id).
    #[arg(long, value_name = "RUN_DIR", required_unless_present_any = ["channels_json", "runs"], requires = "stream", conflicts_with = "runs")]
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
    /// Gauge volts g0_v … g5_v to forces through this ATI calibration file (copied into the run).
    #[arg(long, value_name = "FILE.cal")]
    pub cal: Option<PathBuf>,
    /// The gauge bias: `start` (the mean of the opening 0.5 s, wind off) or six volts V,V,V,V,V,V.
    #[arg(long, requires = "cal", value_name = "start|V,…", allow_hyphen_values = true)]
    pub bias: Option<String>,
    /// Import many files into run folders under DIR, as the --runs manifest names them.
    #[arg(long, value_name = "DIR", requires = "runs")]
    pub campaign: Option<PathBuf>,
    /// The campaign's manifest: a CSV table, one row per file (file, run_id, stream, kind, model, alpha_deg, …).
    #[arg(long, value_name = "runs.csv", requires = "campaign")]
    pub runs: Option<PathBuf>,
    /// No progress bar (campaigns).
    #[arg(long, short)]
    pub quiet: bool,
}

/// `wtdaq import lvm`.
#[derive(Debug, clap::Args)]
pub struct LvmArgs {
    /// The .lvm file.
    #[arg(required_unless_present = "runs")]
    pub file: Option<PathBuf>,
    /// Print the channels read, as JSON, and stop.
    #[arg(
        long,
        conflicts_with_all = ["out", "stream", "map", "run_toml", "segment", "no_align", "replace", "allow_long_shift", "kind", "model",
            "diameter_m", "alpha_deg", "beta_deg", "tare_run", "cal", "campaign"]
    )]
    pub channels_json: bool,
    /// Import only this segment (0-based, as in --channels-json); default: all, joined.
    #[arg(long)]
    pub segment: Option<usize>,
    /// Hours the LVM's Date/Time (local time of the lab) is ahead of UTC, e.g. -5 for EST.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub utc_offset: f64,
    #[command(flatten)]
    pub run: RunArgs,
}

/// The import options `--channels-json` (which only prints) conflicts with.
const IMPORT_OPTIONS: [&str; 15] = [
    "out",
    "stream",
    "map",
    "run_toml",
    "no_align",
    "replace",
    "allow_long_shift",
    "kind",
    "model",
    "diameter_m",
    "alpha_deg",
    "beta_deg",
    "tare_run",
    "cal",
    "campaign",
];

/// `wtdaq import csv`.
#[derive(Debug, clap::Args)]
pub struct CsvArgs {
    /// The table (.csv, .tsv, .txt).
    #[arg(required_unless_present = "runs")]
    pub file: Option<PathBuf>,
    /// Print the table's delimiter, header and columns (with the run column each name maps to), as JSON, and stop.
    #[arg(
        long,
        conflicts_with_all = IMPORT_OPTIONS
    )]
    pub channels_json: bool,
    /// The field delimiter: `,`, `;`, `tab`, `|` (default: detected from the first line).
    #[arg(long, value_name = "DELIM")]
    pub delimiter: Option<String>,
    /// Numbers use a decimal comma (1,5).
    #[arg(long)]
    pub decimal_comma: bool,
    /// The time column (header name or #k), in s (or the unit its name gives, `t [ms]`) or RFC 3339 timestamps.
    #[arg(long, value_name = "NAME", conflicts_with = "rate")]
    pub time_column: Option<String>,
    /// Samples per second, for a table without a time column (row i at i/rate s).
    #[arg(long, value_name = "HZ")]
    pub rate: Option<f64>,
    /// Hours the time column's timestamps without a zone are ahead of UTC (e.g. -5 for EST).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub utc_offset: f64,
    #[command(flatten)]
    pub run: RunArgs,
}

/// `wtdaq import tdms`.
#[derive(Debug, clap::Args)]
pub struct TdmsArgs {
    /// The .tdms file.
    #[arg(required_unless_present = "runs")]
    pub file: Option<PathBuf>,
    /// Print the file's properties, groups and channels (with their values), as JSON, and stop.
    #[arg(
        long,
        conflicts_with_all = IMPORT_OPTIONS
    )]
    pub channels_json: bool,
    #[command(flatten)]
    pub run: RunArgs,
}

pub fn run(c: Command) -> anyhow::Result<()> {
    match c {
        Command::Lvm(a) => lvm(*a),
        Command::Csv(a) => csv(*a),
        Command::Tdms(a) => tdms(*a),
    }
}

/// The import options the shared arguments give.
fn options(r: &RunArgs, utc_offset: f64) -> anyhow::Result<ImportOptions> {
    let map = match &r.map {
        Some(m) => parse_map(m).map_err(|e| anyhow::anyhow!("--map: {e}"))?,
        None => Vec::new(),
    };
    let stream = match r.stream {
        Some(StreamArg::Tunnel) => Stream::Tunnel,
        _ => Stream::Loadcell,
    };
    num::within("--utc-offset", utc_offset, -14.0, 14.0, "hours")?;
    if let Some(d) = r.diameter_m {
        num::diameter("--diameter-m", d)?;
    }
    for (name, v) in [("--alpha-deg", r.alpha_deg), ("--beta-deg", r.beta_deg)] {
        if let Some(v) = v {
            num::angle(name, v)?;
        }
    }
    let mut opts = ImportOptions::new(stream, map);
    opts.run_toml = r.run_toml.clone();
    opts.utc_offset_h = utc_offset;
    opts.align = !r.no_align;
    opts.replace = r.replace;
    opts.allow_long_shift = r.allow_long_shift;
    opts.meta = MetaOverrides {
        kind: r.kind.map(|k| match k {
            KindArg::Model => RunKind::Model,
            KindArg::Tare => RunKind::Tare,
        }),
        model: r.model.clone(),
        diameter_m: r.diameter_m,
        alpha_deg: r.alpha_deg,
        beta_deg: r.beta_deg,
        tare_run: r.tare_run.clone(),
    };
    if let Some(cal) = &r.cal {
        let bias = match &r.bias {
            Some(b) => b.parse::<BiasChoice>()?,
            None => BiasChoice::Start,
        };
        opts.gauge = Some(GaugeOptions { cal: cal.clone(), bias });
    }
    Ok(opts)
}

/// Print what one import did.
fn print_summary(s: &ImportSummary) -> anyhow::Result<()> {
    for w in &s.warnings {
        errln!("{}", wtdaq::warning::line(w));
    }
    outln!(
        "{}: {} samples from {} segment(s), t_s {:.6} … {:.6} s, {:.6} Hz, started_at {}{}{}{}",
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
        s.bias.as_ref().map_or(String::new(), |b| format!(", gauge bias {b}")),
    );
    Ok(())
}

/// `--campaign DIR --runs runs.csv`: every row, a named error for each that failed.
fn campaign(r: &RunArgs, defaults: CampaignDefaults) -> anyhow::Result<()> {
    let (Some(dir), Some(runs)) = (&r.campaign, &r.runs) else {
        anyhow::bail!("--campaign needs --runs");
    };
    let outcomes = import_campaign(runs, dir, &defaults, &super::progress::bars(!r.quiet))
        .with_context(|| format!("importing the campaign {} into {}", runs.display(), dir.display()))?;
    let mut failed = 0;
    for o in &outcomes {
        match &o.result {
            Ok(s) => print_summary(s)?,
            Err(e) => {
                failed += 1;
                errln!(
                    "error: {} (run {}, {}): {e}",
                    o.row.file.display(),
                    o.row.run_id,
                    o.row.stream.as_str()
                );
            }
        }
    }
    let ok = outcomes.len() - failed;
    outln!("{}: {ok} of {} files imported into {}", runs.display(), outcomes.len(), dir.display());
    if failed > 0 {
        anyhow::bail!(
            "{failed} of {} files of {} could not be imported (named above)",
            outcomes.len(),
            runs.display()
        );
    }
    Ok(())
}

fn lvm(a: LvmArgs) -> anyhow::Result<()> {
    if a.channels_json {
        let Some(file) = &a.file else { anyhow::bail!("--channels-json needs a FILE") };
        let f = wtdaq::import::lvm::read_all(file)?;
        for w in &f.warnings {
            errln!("{}", wtdaq::warning::line(&format_args!("{}: {w}", file.display())));
        }
        outln!("{}", serde_json::to_string_pretty(&f.to_json())?);
        return Ok(());
    }
    let mut opts = options(&a.run, a.utc_offset)?;
    opts.segment = a.segment;
    if a.run.campaign.is_some() {
        return campaign(&a.run, CampaignDefaults { format: Format::Lvm, opts, csv: CsvOptions::default() });
    }
    let (Some(file), Some(out)) = (a.file, a.run.out) else {
        anyhow::bail!("give FILE and --out RUN_DIR, or --campaign DIR --runs runs.csv");
    };
    let s = wtdaq::import::lvm::import_lvm(&file, &out, &opts)
        .with_context(|| format!("importing {} into {}", file.display(), out.display()))?;
    print_summary(&s)
}

fn csv(a: CsvArgs) -> anyhow::Result<()> {
    let opts = options(&a.run, a.utc_offset)?;
    let rate_hz = match a.rate {
        Some(r) => Some(num::positive("--rate", r, 1e9, "samples per second")?),
        None => None,
    };
    let csv_opts = CsvOptions {
        delimiter: a.delimiter.as_deref().map(parse_delimiter).transpose()?,
        decimal_comma: a.decimal_comma,
        time_column: a.time_column,
        rate_hz,
    };
    if a.channels_json {
        let Some(file) = &a.file else { anyhow::bail!("--channels-json needs a FILE") };
        let t = wtdaq::import::csv::inspect(file, &csv_opts)?;
        outln!("{}", serde_json::to_string_pretty(&t.to_json())?);
        return Ok(());
    }
    if a.run.campaign.is_some() {
        return campaign(&a.run, CampaignDefaults { format: Format::Csv, opts, csv: csv_opts });
    }
    let (Some(file), Some(out)) = (a.file, a.run.out) else {
        anyhow::bail!("give FILE and --out RUN_DIR, or --campaign DIR --runs runs.csv");
    };
    let s = wtdaq::import::csv::import_csv(&file, &out, &opts, &csv_opts)
        .with_context(|| format!("importing {} into {}", file.display(), out.display()))?;
    print_summary(&s)
}

fn tdms(a: TdmsArgs) -> anyhow::Result<()> {
    if a.channels_json {
        let Some(file) = &a.file else { anyhow::bail!("--channels-json needs a FILE") };
        let f = wtdaq::import::tdms::TdmsFile::open(file)?;
        for w in f.warnings() {
            errln!("{}", wtdaq::warning::line(&format_args!("{}: {w}", file.display())));
        }
        outln!("{}", serde_json::to_string_pretty(&tdms_json(&f)?)?);
        return Ok(());
    }
    let opts = options(&a.run, 0.0)?;
    if a.run.campaign.is_some() {
        return campaign(&a.run, CampaignDefaults { format: Format::Tdms, opts, csv: CsvOptions::default() });
    }
    let (Some(file), Some(out)) = (a.file, a.run.out) else {
        anyhow::bail!("give FILE and --out RUN_DIR, or --campaign DIR --runs runs.csv");
    };
    let s = wtdaq::import::tdms::import_tdms(&file, &out, &opts)
        .with_context(|| format!("importing {} into {}", file.display(), out.display()))?;
    print_summary(&s)
}

/// A TDMS file as JSON: its properties, groups and channels with their values.
fn tdms_json(f: &wtdaq::import::tdms::TdmsFile) -> anyhow::Result<serde_json::Value> {
    use serde_json::{Map, Value as J, json};
    use wtdaq::import::tdms::ChannelId;
    let props = |p: &[(String, wtdaq::import::tdms::Value)]| -> J {
        J::Object(p.iter().map(|(k, v)| (k.clone(), v.to_json())).collect::<Map<_, _>>())
    };
    let groups: Vec<J> =
        f.groups().iter().map(|g| json!({ "name": g.name, "properties": props(&g.properties) })).collect();
    let mut channels = Vec::with_capacity(f.channels().len());
    for (i, c) in f.channels().iter().enumerate() {
        let mut values = Vec::new();
        let mut reader = f.read_values(ChannelId(i), 1 << 16)?;
        let mut chunk = Vec::new();
        while reader.next_chunk(&mut chunk)? > 0 {
            values.extend(chunk.drain(..).map(|v| v.to_json()));
        }
        channels.push(json!({
            "group": c.group,
            "name": c.name,
            "type": c.data_type.name(),
            "unit": c.unit,
            "len": c.len,
            "properties": props(&c.properties),
            "values": values,
        }));
    }
    Ok(json!({
        "file": f.path().display().to_string(),
        "properties": props(f.properties()),
        "groups": groups,
        "channels": channels,
    }))
}
