//! `wtdaq acquire`: record a run from a load cell and the tunnel.
//!
//! Parses the addresses and the run's description, builds the tokio
//! runtime, runs [`wtdaq::acquire::acquire`] and prints a summary. Stops on
//! `--duration`, Ctrl-C (SIGINT), SIGTERM, SIGHUP or SIGQUIT, always leaving a
//! finalised run; a terminal that goes away never ends a recording.

use super::out::{errln, outln};
use std::path::PathBuf;

use anyhow::Context;
use wtdaq::acquire::{AcquireConfig, AcquireSummary, acquire};
use wtdaq::record::{RunKind, RunMeta};

use super::num;

const AFTER_HELP: &str = "\
Addresses (docs/contracts.md §2.5):
  netft://HOST[:PORT][?mode=buffered][&cpf=N&cpt=N&force_unit=N&torque_unit=Nm]
        ATI Net F/T / Axia over UDP; counts per unit from READCALINFO (TCP 49151) unless given
  serial:///dev/ttyUSB0?baud=115200&format=ati-ascii&cpf=N&cpt=N
        ATI F/T controller QS stream
  tcp://HOST:PORT?format=gauge-frames&cal=FILE.cal[&bias=start|none]
  serial:///dev/ttyACM0?baud=921600&format=gauge-text&cal=FILE.cal
        raw gauge volts, calibrated with the .cal file, biased on the first 0.5 s (wind off)
  tcp://HOST:PORT?format=tunnel-text   serial:///dev/ttyS1?baud=115200&format=tunnel-text
        the tunnel's q, T, rho, v lines with *HH checksums
  daqmx:DEV/aiA:B?cal=FILE.cal[&terminal=diff|rse|nrse|pseudodiff][&range_v=10]
        an NI DAQ device's six gauge inputs, read through NI-DAQmx, calibrated as gauge frames
  daqmx:DEV/aiC[:D[:E]]?q_pa_per_v=K[&q_offset_v=V0][&t_c_per_v=K&t_offset_c=T0|&t_c=C][&p_pa=PA]
        the tunnel's transducers on an NI device: q, then temperature, then static pressure;
        config=TUNNEL.toml takes the constants from its [transducers]; both streams on one device
        share one task and its clock (the tunnel is block means). NI-DAQmx is loaded at run time
        from WTDAQ_NIDAQMX_LIB, else libnidaqmx.so / nicaiu.dll
  replay:runs/c1/sphere-a0?speed=1|4|max
        a recorded run played back through the same pipeline
  sim:[?speed=X&seed=N&schedule=SCHEDULE.toml&protocol=gauge-frames|netft|gauge-text&drop=P&corrupt=P]
        the built-in virtual rig (give it for both --loadcell and --tunnel); the run's model,
        alpha and beta are simulated; without --duration it records the whole schedule
  Any address takes rate=HZ (the nominal sample rate; defaults 10000 and 1000) and window=N
  (this stream's reorder window). Values are percent-encoded: a space is %20, an & is %26,
  a % is %25 (cal=my%20cals/a%26b.cal is the file `my cals/a&b.cal`).

Examples:
  wtdaq acquire --loadcell 'netft://192.168.1.1?mode=buffered' \\
      --tunnel 'serial:///dev/ttyUSB1?baud=115200&format=tunnel-text' \\
      --out runs/c1/sphere-a0 --kind model --model sphere --diameter-m 0.08 --alpha-deg 0 --beta-deg 0 \\
      --tare-run sting-a0 --duration 120
  wtdaq acquire --loadcell 'daqmx:Dev1/ai0:5?rate=10000&cal=calibration/FTNNNNN.cal&terminal=diff' \\
      --tunnel 'daqmx:Dev1/ai6:7?rate=1000&q_pa_per_v=248.84&t_c_per_v=100&p_pa=101325' \\
      --out runs/c1/sphere-a0 --model sphere --diameter-m 0.08
        (bench: ATI SG0..SG5 differential on ai0..ai5, q transducer on ai6, T amplifier on ai7;
        docs/acquisition.md has the wiring table)
  wtdaq acquire --loadcell 'sim:?speed=10' --tunnel sim: --out runs/try/sphere-a0 \\
      --kind model --model sphere --diameter-m 0.08 --alpha-deg 0 --beta-deg 0
  wtdaq acquire --loadcell 'tcp://127.0.0.1:7001?format=gauge-frames&cal=calibration/sim-gamma-si-130-10.cal' \\
      --tunnel 'tcp://127.0.0.1:7002?format=tunnel-text' --out runs/c1/sting-a0 --kind tare --model sting

Files written in RUN_DIR: run.toml (first, with the addresses, calibration sha256 and bias),
loadcell.csv, tunnel.csv, events.csv; flushed at least once a second and synced at the end.

Diagnostics: WTDAQ_LOG sets what the daemon logs to stderr (tracing's EnvFilter syntax, default
`warn`): WTDAQ_LOG=info shows connections, reconnects, the live console and the shutdown steps;
WTDAQ_LOG=debug adds connection attempts, retries and the recorder's run.toml updates; e.g.
WTDAQ_LOG=wtdaq::acquire=debug. Nothing is logged per sample, stdout keeps only the summary, and
a stderr that went away never ends a recording.";

/// Arguments of `wtdaq acquire`.
#[derive(Debug, clap::Args)]
#[command(
    long_about = "Record one run: the load cell and the tunnel streamed concurrently, stamped on one \
clock from their sequence numbers, written to a wtdaq-run/1 folder. Lost, duplicated, reordered, \
corrupted and saturated samples are counted and logged in events.csv; an instrument that goes away \
is reconnected with backoff. A one-line status is printed every second.",
    after_help = AFTER_HELP
)]
pub struct Args {
    /// Load-cell address (netft://, serial://, tcp://, daqmx:, replay:).
    #[arg(long)]
    loadcell: String,
    /// Tunnel address (serial:// or tcp:// with format=tunnel-text, daqmx:, or replay:).
    #[arg(long)]
    tunnel: String,
    /// The run folder to create; its name is the run_id.
    #[arg(long)]
    out: PathBuf,
    /// Stop after this many seconds (default: until Ctrl-C, SIGTERM, SIGHUP, SIGQUIT or the end of a replay).
    #[arg(long, allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Take the run's description from this TOML file (keys of run.toml; run_id is set from --out).
    #[arg(long, conflicts_with_all = ["kind", "model", "diameter", "alpha", "beta", "tare_run", "notes"])]
    run_toml: Option<PathBuf>,
    /// `model` (model on the sting) or `tare` (sting alone).
    #[arg(long, default_value = "model")]
    kind: String,
    /// Model name (a catalogue entry: sphere, box-kite, ted1, …, sting).
    #[arg(long)]
    model: Option<String>,
    /// Reference diameter d, m.
    #[arg(long = "diameter-m", alias = "diameter", value_name = "M", allow_negative_numbers = true)]
    diameter: Option<f64>,
    /// Mounting angle alpha, degrees.
    #[arg(
        long = "alpha-deg",
        alias = "alpha",
        value_name = "DEG",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    alpha: f64,
    /// Mounting angle beta, degrees.
    #[arg(
        long = "beta-deg",
        alias = "beta",
        value_name = "DEG",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    beta: f64,
    /// run_id of the sting-alone run at the same alpha, beta.
    #[arg(long)]
    tare_run: Option<String>,
    /// Free-text notes.
    #[arg(long)]
    notes: Option<String>,
    /// Give up on an instrument that does not answer within this many seconds.
    #[arg(long, allow_negative_numbers = true, default_value_t = 5.0)]
    connect_timeout: f64,
    /// Seconds without data after which an instrument counts as gone (and is reconnected).
    #[arg(long, allow_negative_numbers = true, default_value_t = 2.0)]
    stall_timeout: f64,
    /// Reorder window, samples (at least 64).
    #[arg(long, default_value_t = 256)]
    window: usize,
    /// Batches the recorder queue holds before samples are dropped (and counted).
    #[arg(long, default_value_t = 1024)]
    queue: usize,
    /// No status line.
    #[arg(long, short)]
    quiet: bool,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    json: bool,
    /// When the run is finished, also write it as Parquet into RUN_DIR/parquet/
    /// (the layout of `wtdaq export parquet`; the CSV files stay the record).
    #[arg(long)]
    export_parquet: bool,
    /// Serve the live console at HOST:PORT while recording, or `off` (a taken port falls back to a free one).
    #[arg(long, default_value = wtdaq::acquire::DEFAULT_LIVE_ADDR, value_name = "ADDR|off")]
    live: String,
    /// The token a console bound beyond loopback needs for marks (default: one is generated and printed).
    #[arg(long)]
    live_token: Option<String>,
    /// What the operator's marked windows do: `add` (each is one more point, flagged marked; the
    /// detected points stay) or `replace` (they replace the detected points). Kept in run.toml as
    /// `marks`, shown in the console and the pre-flight.
    #[arg(long, default_value = "add", value_parser = ["add", "replace"])]
    marks: String,
    /// Follow this wtdaq-schedule/1 file (as `wtdaq plan --out` writes): the console prompts each
    /// set-point and counts its hold down; the run keeps it as schedule.toml.
    #[arg(long, value_name = "FILE")]
    schedule: Option<PathBuf>,
}

/// Longest connect or stall timeout accepted, s.
const MAX_TIMEOUT_S: f64 = 3600.0;

fn meta_of(a: &Args) -> anyhow::Result<RunMeta> {
    let run_id = a.out.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    if let Some(p) = &a.run_toml {
        let text = std::fs::read_to_string(p).with_context(|| format!("--run-toml {}", p.display()))?;
        let mut table: toml::Table =
            text.parse().map_err(|e| anyhow::anyhow!("--run-toml {}: not valid TOML: {e}", p.display()))?;
        let now = humantime::format_rfc3339_millis(std::time::SystemTime::now()).to_string();
        table.insert("run_id".into(), toml::Value::String(run_id));
        table.entry("format").or_insert(toml::Value::String(wtdaq::record::FORMAT.into()));
        table.entry("started_at").or_insert(toml::Value::String(now));
        table.entry("loadcell_rate_hz").or_insert(toml::Value::Float(10_000.0));
        table.entry("tunnel_rate_hz").or_insert(toml::Value::Float(1000.0));
        table.entry("alpha_deg").or_insert(toml::Value::Float(0.0));
        table.entry("beta_deg").or_insert(toml::Value::Float(0.0));
        let m = RunMeta::from_table(&table, p)?;
        let key = |k: &str| format!("`{k}` in {}", p.display());
        if let Some(d) = m.diameter_m {
            num::diameter(&key("diameter_m"), d)?;
        }
        num::angle(&key("alpha_deg"), m.alpha_deg)?;
        num::angle(&key("beta_deg"), m.beta_deg)?;
        return Ok(m);
    }
    let kind = match a.kind.as_str() {
        "model" => RunKind::Model,
        "tare" => RunKind::Tare,
        other => anyhow::bail!("--kind `{other}`: expected model or tare"),
    };
    let model = match (&a.model, kind) {
        (Some(m), _) => m.clone(),
        (None, RunKind::Tare) => "sting".into(),
        (None, RunKind::Model) => anyhow::bail!("--model is required for a model run (or give --run-toml)"),
    };
    let run_id = run_id.parse::<wtdaq::record::RunId>().map_err(|e| {
        anyhow::anyhow!(
            "--out `{}`: the folder name is the run_id and must be {}",
            a.out.display(),
            e.expected()
        )
    })?;
    let mut m = RunMeta::new(run_id, kind, &model);
    if let Some(d) = a.diameter {
        m.diameter_m = Some(num::diameter("--diameter-m", d)?);
    } else if kind == RunKind::Model {
        m.diameter_m = wtdaq::config::ModelCatalogue::builtin().get(&model).map(|s| s.diameter_m);
    }
    m.alpha_deg = num::angle("--alpha-deg", a.alpha)?;
    m.beta_deg = num::angle("--beta-deg", a.beta)?;
    m.tare_run = a.tare_run.clone();
    m.notes = a.notes.clone();
    Ok(m)
}

/// `sim:[?speed=X&seed=N&schedule=FILE&protocol=P&drop=P&corrupt=P]` for both
/// streams: start the built-in virtual rig (docs/contracts.md §2.5) for this run's
/// model and attitude, and record from its loopback addresses.
fn sim_config(
    a: &Args,
    meta: &RunMeta,
    schedule: Option<&wtdaq::plan::Schedule>,
) -> anyhow::Result<Option<wtdaq::sim::RigConfig>> {
    use wtdaq::sim::{ClockStart, Faults, RigConfig};
    let (l, t) = (a.loadcell.starts_with("sim:"), a.tunnel.starts_with("sim:"));
    if !l && !t {
        return Ok(None);
    }
    if !(l && t) {
        anyhow::bail!("sim: is one virtual rig giving both streams: use it for both --loadcell and --tunnel");
    }
    let mut cfg = RigConfig {
        model: meta.model.clone(),
        alpha_deg: meta.alpha_deg,
        beta_deg: meta.beta_deg,
        diameter_m: meta.diameter_m,
        clock: ClockStart::FirstConnect,
        ..RigConfig::default()
    };
    if let Some(s) = schedule {
        // --schedule drives the virtual tunnel too, unless the address names its own.
        cfg.schedule = super::sim::sim_schedule(s);
    }
    let mut faults = Faults::none();
    let params = wtdaq::acquire::sim_params(&a.loadcell).map_err(|e| anyhow::anyhow!("--loadcell: {e}"))?;
    for (k, v) in &params {
        let (k, v) = (k.as_str(), v.as_str());
        let name = format!("--loadcell sim: `{k}`");
        let num = |v: &str| {
            v.parse::<f64>().with_context(|| format!("--loadcell sim: `{k}={v}`: expected a number"))
        };
        match k {
            "speed" => {
                cfg.speed = num::positive(&name, num(v)?, num::MAX_SPEED, "device seconds per second")?
            }
            "seed" => {
                cfg.seed = v.parse::<u64>().with_context(|| {
                    format!("--loadcell sim: `seed={v}`: expected a whole number from 0 to {}", u64::MAX)
                })?
            }
            "schedule" => {
                cfg.schedule = super::sim::sim_schedule(&wtdaq::plan::load_schedule(std::path::Path::new(v))?)
            }
            "protocol" => {
                cfg.loadcell = v
                    .parse()
                    .map_err(|e: wtdaq::sim::UnknownChoice| anyhow::anyhow!("--loadcell sim: {e}"))?
            }
            "drop" => faults.drop_rate = num::probability(&name, num(v)?)?,
            "corrupt" => faults.corrupt_rate = num::probability(&name, num(v)?)?,
            other => anyhow::bail!(
                "--loadcell sim: `{other}` is unknown (expected speed, seed, schedule, protocol, drop or corrupt)"
            ),
        }
    }
    cfg.loadcell_faults = faults;
    Ok(Some(cfg))
}

/// Start the virtual rig a [`sim_config`] describes; also gives its speed.
fn start_sim(cfg: wtdaq::sim::RigConfig) -> anyhow::Result<(wtdaq::sim::RigHandle, f64)> {
    let speed = cfg.speed;
    let rig = wtdaq::sim::Rig::start(cfg).context("starting the virtual rig (sim:)")?;
    errln!(
        "sim: virtual rig at {} and {} ({:.0} s of tunnel time)",
        rig.loadcell_uri,
        rig.tunnel_uri,
        rig.duration_s
    );
    Ok((rig, speed))
}

/// An unknown model is warned about before anything is recorded; a model run
/// of an unknown model must say its diameter (nothing can guess it later).
fn check_model(a: &Args, m: &RunMeta) -> anyhow::Result<()> {
    let cat = wtdaq::config::ModelCatalogue::builtin();
    if cat.get(&m.model).is_some() {
        return Ok(());
    }
    let from = match &a.run_toml {
        Some(p) => format!("`model` in {}", p.display()),
        None => "--model".to_owned(),
    };
    let known = cat.models.keys().map(String::as_str).collect::<Vec<_>>().join(", ");
    match (m.kind, m.diameter_m) {
        (RunKind::Model, None) => anyhow::bail!(
            "{from} `{}` is not in the model catalogue (known: {known}) and no diameter was given: \
             give --diameter-m in metres (or diameter_m), or use a catalogue name",
            m.model
        ),
        (_, d) => errln!(
            "{}",
            wtdaq::warning::line(&format_args!(
                "{from} `{}` is not in the model catalogue (known: {known}); recording anyway{}. \
                 Add it to the campaign's models.toml so that `wtdaq reduce` knows it.",
                m.model,
                d.map_or(String::new(), |d| format!(" with diameter {d} m"))
            ))
        ),
    }
    Ok(())
}

/// The numbers of the command line, checked before anything starts.
struct Limits {
    duration: Option<std::time::Duration>,
    connect_timeout: std::time::Duration,
    stall_timeout: std::time::Duration,
    window: usize,
    queue: usize,
}

impl Limits {
    fn of(a: &Args) -> anyhow::Result<Limits> {
        Ok(Limits {
            duration: a.duration.map(|d| num::seconds("--duration", d, num::MAX_SECONDS)).transpose()?,
            connect_timeout: num::seconds("--connect-timeout", a.connect_timeout, MAX_TIMEOUT_S)?,
            stall_timeout: num::seconds("--stall-timeout", a.stall_timeout, MAX_TIMEOUT_S)?,
            window: num::count("--window", a.window, 64, 1 << 20, "a reorder window in samples")?,
            queue: num::count("--queue", a.queue, 4, 1 << 20, "a number of queued batches")?,
        })
    }
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let mut meta = meta_of(&a)?;
    if a.marks == "replace" {
        meta.extra.insert(wtdaq::reduce::MARKS_KEY.into(), toml::Value::String(a.marks.clone()));
    }
    check_model(&a, &meta)?;
    // Every number is checked before anything starts.
    let limits = Limits::of(&a)?;
    wtdaq::acquire::refuse_recorded(&a.out)?;
    let schedule = a
        .schedule
        .as_ref()
        .map(|p| wtdaq::plan::load_schedule(p).map_err(|e| anyhow::anyhow!("--schedule: {e}")))
        .transpose()?;
    let live = match a.live.as_str() {
        "off" => None,
        addr => Some((addr.to_owned(), a.live_token.clone())),
    };
    // The console's address and token too (the daemon binds before the run folder exists).
    if let Some((addr, token)) = &live {
        wtdaq::acquire::check_live(addr, token.as_deref())?;
    }
    let sim = sim_config(&a, &meta, schedule.as_ref().filter(|_| !a.loadcell.contains("schedule=")))?;
    // Addresses are parsed (and their numbers checked) before the pre-flight too.
    for (role, text) in [("loadcell", &a.loadcell), ("tunnel", &a.tunnel)] {
        if !text.starts_with("sim:") {
            wtdaq::acquire::Uri::parse(text).map_err(|e| anyhow::anyhow!("--{role}: {e}"))?;
        }
    }
    let (setup, notes) = wtdaq::acquire::ConsoleSetup::for_run(&meta, &a.out, schedule.clone())?;
    errln!(
        "{}",
        wtdaq::acquire::preflight(&meta, &a.loadcell, &a.tunnel, schedule.as_ref(), live.is_some(), &notes)
            .trim_end()
    );
    let rig = sim.map(start_sim).transpose()?;
    let (lc, tn) = match &rig {
        Some((r, _)) => (r.loadcell_uri.clone(), r.tunnel_uri.clone()),
        None => (a.loadcell.clone(), a.tunnel.clone()),
    };
    let mut cfg = AcquireConfig::new(&lc, &tn, &a.out, meta);
    cfg.duration = limits.duration;
    if let (Some((r, speed)), None) = (&rig, cfg.duration) {
        // The whole schedule less the last 2 s of the closing wind-off, by the
        // samples' clock (a busy machine records it later, not shorter); the
        // rig waits for the recorder. Four times the schedule's host time is the limit.
        let run_s = (r.duration_s - 2.0).max(1.0);
        let limit_s = 4.0 * run_s / speed + 60.0;
        cfg.until = Some((run_s, format!("the sim: schedule ended ({:.1} s of run time)", r.duration_s)));
        cfg.lossless = true;
        cfg.duration = Some(num::seconds("the sim: schedule at this speed", limit_s, num::MAX_SECONDS)?);
        cfg.duration_reason =
            Some(format!("the time limit of {limit_s:.0} s was reached before the sim: schedule ended"));
    }
    cfg.connect_timeout = limits.connect_timeout;
    cfg.stall_timeout = limits.stall_timeout;
    cfg.window = limits.window;
    cfg.queue = limits.queue;
    cfg.status_line = !a.quiet;
    if live.is_some() || schedule.is_some() {
        cfg.console = Some(setup);
    }
    cfg.live = live;
    cfg.schedule_file = a.schedule.clone();
    cfg.warnings = notes.iter().map(ToString::to_string).collect();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("start the tokio runtime")?;
    let s = rt.block_on(acquire(cfg, None))?;
    finish(&a, &s, schedule.as_ref())
}

/// After the run: the Parquet export if asked, the summary, the schedule's plan against what was taken.
fn finish(a: &Args, s: &AcquireSummary, schedule: Option<&wtdaq::plan::Schedule>) -> anyhow::Result<()> {
    let exported = if a.export_parquet {
        // Recording stays CSV (crash-safe, flushed every second); the finished run is exported beside it.
        let out = s.run_dir.join("parquet");
        let sum = wtdaq::archive::export_run(&s.run_dir, &out, &wtdaq::archive::ExportOptions::default())
            .with_context(|| {
                format!(
                    "the run is recorded (CSV) in {}, but exporting it to Parquet failed",
                    s.run_dir.display()
                )
            })?;
        Some((out, sum))
    } else {
        None
    };
    if a.json {
        outln!("{}", serde_json::to_string_pretty(s)?);
    } else {
        let r = &s.recorder;
        outln!(
            "{}: {} load-cell and {} tunnel samples over {:.2} s ({}); lost {} + {}, duplicates {}, bad lines {}, CRC errors {}, overrun {}",
            s.run_dir.display(),
            r.loadcell_rows,
            r.tunnel_rows,
            r.last_t_s,
            r.stop_reason,
            r.loadcell.lost,
            r.tunnel.lost,
            r.loadcell.duplicates + r.tunnel.duplicates,
            r.loadcell.bad_lines + r.tunnel.bad_lines,
            r.loadcell.crc_errors,
            r.loadcell.overrun + r.tunnel.overrun
        );
    }
    if let Some((out, sum)) = exported {
        for w in &sum.warnings {
            errln!("{}", wtdaq::warning::line(w));
        }
        errln!(
            "exported to {}: {:.1} MB of CSV as {:.1} MB of Parquet",
            out.display(),
            sum.csv_bytes as f64 / 1e6,
            sum.parquet_bytes as f64 / 1e6
        );
    }
    if let (Some(l), Some(sched)) = (&s.live, schedule) {
        errln!("{}", wtdaq::acquire::planned_vs_taken(sched, l));
    }
    no_data_is_an_error(s)
}

/// A run without a sample of an instrument is an error however it ended
/// (`--duration`, a signal, the stall timeout): the exit status says so, as
/// `run.toml [recorded] no_data` does.
fn no_data_is_an_error(s: &AcquireSummary) -> anyhow::Result<()> {
    if s.recorder.no_data.is_empty() {
        return Ok(());
    }
    let names: Vec<&str> = s
        .recorder
        .no_data
        .iter()
        .map(|n| if n == "loadcell" { "the load cell" } else { "the tunnel" })
        .collect();
    anyhow::bail!(
        "{}: no data from {} ({}); the run is kept and run.toml says [recorded] no_data = {:?}",
        s.run_dir.display(),
        names.join(" or "),
        s.recorder.stop_reason,
        s.recorder.no_data
    )
}
