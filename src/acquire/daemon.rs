//! `wtdaq acquire`: record one run from a load cell and the tunnel.
//!
//! The order of things:
//!
//! 1. parse and check both addresses, load the calibration of a gauge
//!    source (and hash it), work out the nominal rates;
//! 2. reach both instruments concurrently, retrying with backoff; one that
//!    never answers is a clear error and no run folder is written;
//! 3. create the run through [`RunWriter`]: `run.toml` with the addresses,
//!    calibration path and sha256, bias mode and units, then the CSV headers
//!    and a `start` event;
//! 4. run the two stream tasks, the recorder thread, a ticker (flushes and
//!    the status line) and the stop conditions (`--duration`, SIGINT,
//!    SIGTERM, SIGHUP, SIGQUIT, the end of a replay, an instrument that
//!    sends nothing) until one fires;
//! 5. let the streams drain, write `stop`, sync, and return a summary.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use tokio::sync::{broadcast, mpsc};

use super::bytes::{ByteSource, Decoder, decoder_for};
use super::clock::RunClock;
use super::daqmx::{DaqmxRole, DaqmxSource};
use super::error::AcquireError;
use super::live::{Console, ConsoleSummary, LiveServer};
use super::netft::NetftSource;
use super::recorder::{Live, RecorderCtx, RecorderSummary, run_recorder};
use super::replay::ReplaySource;
use super::shutdown::Trigger;
use super::source::{Note, OpenError, Reading, Source, SourceError};
use super::status::StreamStats;
use super::stream::{
    BiasMode, GaugeCal, Msg, Pipeline, Sink, StreamCfg, StreamKind, StreamTask, connect_with_retry,
    run_stream,
};
use super::uri::{Instrument, StreamSetup, Uri};
use crate::calibration::Calibration;
use crate::protocol::netft::CountsPerUnit;
use crate::record::EventKind;
use crate::record::{LoadcellUnits, RunMeta, RunWriter, WriterOptions};
use crate::units::{ForceUnit, TorqueUnit};

pub(super) use super::uri::MAX_RATE_HZ;

/// Everything `wtdaq acquire` needs.
#[derive(Debug, Clone)]
pub struct AcquireConfig {
    /// Load-cell address.
    pub loadcell: String,
    /// Tunnel address.
    pub tunnel: String,
    /// The run folder to create.
    pub out: PathBuf,
    /// Stop after this long (from when both instruments answered).
    pub duration: Option<Duration>,
    /// Why the run stops when `duration` is over, when it is not the
    /// operator's `--duration` (e.g. a virtual rig's schedule ended).
    pub duration_reason: Option<String>,
    /// The run's description (`run_id` is set from the folder name).
    pub meta: RunMeta,
    /// Give up on an instrument that does not answer within this.
    pub connect_timeout: Duration,
    /// No data for this long means an instrument went away.
    pub stall_timeout: Duration,
    /// Batches the recorder queue holds.
    pub queue: usize,
    /// Samples the reorder window holds.
    pub window: usize,
    /// Print the status line each second.
    pub status_line: bool,
    /// Handle SIGINT, SIGTERM, SIGHUP and SIGQUIT (off when embedded, e.g. in tests).
    pub signals: bool,
    /// The live console's state (docs/contracts.md §7); `None`: none kept.
    pub console: Option<super::live::ConsoleSetup>,
    /// Serve the console at this `HOST:PORT` (with this token); `None`: not served.
    pub live: Option<(String, Option<String>)>,
    /// The `--schedule` file, copied into the run as `schedule.toml` (§8).
    pub schedule_file: Option<PathBuf>,
    /// What the operator was warned of before recording (e.g. a tare run
    /// that cannot be read): each is also written to `events.csv` as an
    /// `info` event starting `warning:`, right after `start`.
    pub warnings: Vec<String>,
    /// The sources can wait (a virtual rig over TCP): when the recorder falls
    /// behind, the streams wait for room instead of dropping samples, and the
    /// instrument is held back by TCP's flow control.
    pub lossless: bool,
    /// End each stream once it has recorded up to this run time, s, and the
    /// run when both have, with this stop reason (a virtual rig's schedule,
    /// however slowly the machine records it); `--duration` stays the limit.
    pub until: Option<(f64, String)>,
}

impl AcquireConfig {
    /// Defaults for the two addresses and the run folder.
    pub fn new(loadcell: &str, tunnel: &str, out: &Path, meta: RunMeta) -> AcquireConfig {
        AcquireConfig {
            loadcell: loadcell.to_owned(),
            tunnel: tunnel.to_owned(),
            out: out.to_owned(),
            duration: None,
            duration_reason: None,
            meta,
            connect_timeout: Duration::from_secs(5),
            stall_timeout: Duration::from_secs(2),
            queue: 1024,
            window: 256,
            status_line: false,
            signals: true,
            console: None,
            live: None,
            schedule_file: None,
            warnings: Vec::new(),
            lossless: false,
            until: None,
        }
    }
}

/// One of the source kinds, so both streams run through one generic runner.
pub(super) enum AnySource {
    /// Net F/T over UDP.
    Netft(Box<NetftSource>),
    /// A TCP or serial byte stream.
    Bytes(Box<ByteSource<Box<dyn Decoder>>>),
    /// A recorded run.
    Replay(Box<ReplaySource>),
    /// Analog inputs through NI-DAQmx.
    Daqmx(Box<DaqmxSource>),
}

impl Source for AnySource {
    fn describe(&self) -> String {
        match self {
            AnySource::Netft(s) => s.describe(),
            AnySource::Bytes(s) => s.describe(),
            AnySource::Replay(s) => s.describe(),
            AnySource::Daqmx(s) => s.describe(),
        }
    }
    async fn connect(&mut self, notes: &mut Vec<Note>) -> Result<(), SourceError> {
        match self {
            AnySource::Netft(s) => s.connect(notes).await,
            AnySource::Bytes(s) => s.connect(notes).await,
            AnySource::Replay(s) => s.connect(notes).await,
            AnySource::Daqmx(s) => s.connect(notes).await,
        }
    }
    async fn read(&mut self, out: &mut Vec<Reading>, notes: &mut Vec<Note>) -> Result<bool, SourceError> {
        match self {
            AnySource::Netft(s) => s.read(out, notes).await,
            AnySource::Bytes(s) => s.read(out, notes).await,
            AnySource::Replay(s) => s.read(out, notes).await,
            AnySource::Daqmx(s) => s.read(out, notes).await,
        }
    }
    async fn drain(&mut self, out: &mut Vec<Reading>, notes: &mut Vec<Note>) {
        if let AnySource::Daqmx(s) = self {
            s.drain(out, notes).await;
        }
    }
    async fn stop(&mut self) {
        match self {
            AnySource::Netft(s) => s.stop().await,
            AnySource::Bytes(s) => s.stop().await,
            AnySource::Replay(s) => s.stop().await,
            AnySource::Daqmx(s) => s.stop().await,
        }
    }
    fn is_replay(&self) -> bool {
        matches!(self, AnySource::Replay(_))
    }
}

/// A gauge stream's calibration file: loaded, and where it came from.
struct CalFile {
    gauge: GaugeCal,
    path: PathBuf,
    sha256: String,
}

/// A stream ready to connect.
struct Planned {
    uri: Uri,
    kind: StreamKind,
    source: AnySource,
    rate_hz: f64,
    window: usize,
    cal: Option<CalFile>,
}

async fn plan(
    text: &str,
    kind: StreamKind,
    meta: &RunMeta,
    cfg: &AcquireConfig,
) -> Result<Planned, AcquireError> {
    let role = kind.name();
    let uri = Uri::parse(text).map_err(|source| AcquireError::Address { option: role, source })?;
    match kind {
        StreamKind::Loadcell if !uri.is_loadcell() => {
            return Err(AcquireError::WrongStream {
                option: role,
                uri: uri.to_string(),
                what: "load-cell",
                expected: "netft://, format=ati-ascii, gauge-text, gauge-frames, daqmx: with cal=, or replay:",
            });
        }
        StreamKind::Tunnel if !uri.is_tunnel() => {
            return Err(AcquireError::WrongStream {
                option: role,
                uri: uri.to_string(),
                what: "tunnel",
                expected: "format=tunnel-text, daqmx: with q_pa_per_v= or config=, or replay:",
            });
        }
        _ => {}
    }
    let default_rate = match kind {
        StreamKind::Loadcell => meta.loadcell_rate_hz,
        StreamKind::Tunnel => meta.tunnel_rate_hz,
    };
    if uri.rate_hz.is_none() && !(default_rate > 0.0 && default_rate <= MAX_RATE_HZ) {
        return Err(AcquireError::Rate {
            option: role,
            uri: uri.to_string(),
            rate_hz: default_rate,
            max_hz: MAX_RATE_HZ,
        });
    }
    let gauge = match (&uri.instrument, uri.stream()) {
        (_, Some(StreamSetup::Gauge { cal, bias, tool, .. })) => Some((cal, *bias, *tool)),
        (Instrument::Daqmx(a), _) => match &a.role {
            DaqmxRole::Loadcell { cal, bias, tool } => Some((cal, *bias, *tool)),
            DaqmxRole::Tunnel { .. } => None,
        },
        _ => None,
    };
    let cal = match gauge {
        Some((cal, bias, tool)) => Some(load_cal(cal, bias, tool).map_err(|e| {
            AcquireError::Calibration { option: role, uri: uri.to_string(), source: Box::new(e) }
        })?),
        None => None,
    };
    let per_try = cfg.connect_timeout.min(Duration::from_secs(2));
    let source = open_source(&uri, kind, per_try).await.map_err(|e| AcquireError::Open {
        option: role,
        uri: uri.to_string(),
        source: Box::new(e),
    })?;
    let rate_hz = match (&source, uri.rate_hz) {
        (_, Some(hz)) => hz,
        (AnySource::Replay(r), None) => r.rate_hz(),
        (_, None) => default_rate,
    };
    let window = uri.window.unwrap_or(cfg.window);
    tracing::debug!(stream = role, address = %uri, rate_hz, window, "planned");
    Ok(Planned { uri, kind, source, rate_hz, window, cal })
}

/// Attach `daqmx:` streams to their device(s): one task when both name the same one.
fn bind_daqmx(lc: &mut Planned, tun: &mut Planned, read_timeout: Duration) -> Result<(), AcquireError> {
    let (lc_hz, tn_hz) = (lc.rate_hz, tun.rate_hz);
    let pair = super::daqmx::Pair {
        loadcell: match &mut lc.source {
            AnySource::Daqmx(s) => Some((&mut **s, lc_hz)),
            _ => None,
        },
        tunnel: match &mut tun.source {
            AnySource::Daqmx(s) => Some((&mut **s, tn_hz)),
            _ => None,
        },
        read_timeout,
    };
    super::daqmx::bind(pair)?;
    Ok(())
}

/// A `daqmx:` stream's device, channels, wiring and clock, for run.toml.
fn daqmx_table(i: &super::daqmx::DaqmxInfo) -> toml::Value {
    let mut t = toml::Table::new();
    t.insert("device".into(), toml::Value::String(i.device.clone()));
    t.insert(
        "channels".into(),
        toml::Value::Array(i.channels.iter().map(|c| toml::Value::String(c.clone())).collect()),
    );
    t.insert("terminal".into(), toml::Value::String(i.terminal.name().into()));
    t.insert("range_v".into(), toml::Value::Float(i.range_v));
    if let Some(hz) = i.clock_hz {
        t.insert("clock_hz".into(), toml::Value::Float(hz));
    }
    t.insert("samples_averaged".into(), toml::Value::Integer(i.decimation as i64));
    t.insert("shared_clock".into(), toml::Value::Boolean(i.shared_clock));
    // t_s = t0 + (samples_averaged · seq) / clock_hz + t_offset_s, t0 one per device.
    t.insert("t_offset_s".into(), toml::Value::Float(i.t_offset_s()));
    t.insert("library".into(), toml::Value::String(i.library.clone()));
    toml::Value::Table(t)
}

/// Load a gauge stream's `.cal` file (with its tool transform) and hash it.
fn load_cal(
    path: &Path,
    bias: BiasMode,
    tool: Option<crate::calibration::ToolTransform>,
) -> Result<CalFile, AcquireError> {
    let mut c = Calibration::load(path)?;
    if let Some(t) = tool {
        c = c.with_tool_transform(t);
    }
    let (sha256, _) = crate::digest::sha256_file(path)?;
    Ok(CalFile { gauge: GaugeCal { cal: Arc::new(c), bias }, path: path.to_owned(), sha256 })
}

/// The source for a parsed address.
async fn open_source(uri: &Uri, kind: StreamKind, per_try: Duration) -> Result<AnySource, OpenError> {
    let describe = uri.to_string();
    Ok(match &uri.instrument {
        Instrument::Netft { addr, setup } => {
            AnySource::Netft(Box::new(NetftSource::new(addr, *setup, describe, per_try).await?))
        }
        Instrument::Daqmx(a) => AnySource::Daqmx(Box::new(DaqmxSource::new(a, describe))),
        Instrument::Replay { dir, speed } => {
            AnySource::Replay(Box::new(ReplaySource::new(dir, *speed, kind, describe)?))
        }
        i @ (Instrument::Tcp { stream, .. } | Instrument::Serial { stream, .. }) => {
            AnySource::Bytes(Box::new(ByteSource::new(i, describe, decoder_for(stream), per_try)?))
        }
    })
}

/// The file units of the load-cell stream and whether it has status words and gauge volts:
/// imperial when the sensor speaks lbf and lbf-in.
fn units_of(p: &Planned) -> (LoadcellUnits, bool, bool) {
    let imperial = |f: ForceUnit, t: TorqueUnit| {
        if f == ForceUnit::Lbf && t == TorqueUnit::LbfIn {
            LoadcellUnits::Imperial
        } else {
            LoadcellUnits::Si
        }
    };
    let of_counts =
        |c: Option<CountsPerUnit>| c.map_or(LoadcellUnits::Si, |c| imperial(c.force_unit, c.torque_unit));
    match (&p.source, &p.cal, p.uri.stream()) {
        (AnySource::Netft(s), _, _) => (of_counts(s.counts()), true, false),
        (AnySource::Replay(r), _, _) => (LoadcellUnits::Si, r.has_status, r.has_gauges),
        (AnySource::Daqmx(_), Some(c), _) => {
            (imperial(c.gauge.cal.force_unit, c.gauge.cal.torque_unit), false, true)
        }
        (AnySource::Daqmx(_), None, _) => (LoadcellUnits::Si, false, false),
        (AnySource::Bytes(_), Some(c), _) => {
            (imperial(c.gauge.cal.force_unit, c.gauge.cal.torque_unit), false, true)
        }
        (AnySource::Bytes(_), None, Some(StreamSetup::Ft { counts })) => {
            (of_counts(Some(*counts)), true, false)
        }
        (AnySource::Bytes(_), None, _) => (LoadcellUnits::Si, false, false),
    }
}

/// The outcome of a run.
#[derive(Debug, Clone, serde::Serialize)]
pub struct AcquireSummary {
    /// The run folder.
    pub run_dir: PathBuf,
    /// What the recorder wrote and the counters.
    #[serde(flatten)]
    pub recorder: RecorderSummary,
    /// The live console's final points and set-points, when it ran.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub live: Option<super::live::ConsoleSummary>,
}

/// Record a run. `live` receives 20 Hz means if given.
pub async fn acquire(
    cfg: AcquireConfig,
    live: Option<broadcast::Sender<Live>>,
) -> Result<AcquireSummary, AcquireError> {
    refuse_recorded(&cfg.out)?;
    let mut meta = cfg.meta.clone();
    meta.run_id = run_id_of(&cfg.out)?;

    // The console's listener is bound before anything is written: a bad
    // `--live` or token never leaves a run folder behind.
    let bound = match (&cfg.console, &cfg.live) {
        (Some(_), Some((addr, token))) => Some(super::live::bind(addr, token.clone()).await?),
        _ => None,
    };

    let mut lc = plan(&cfg.loadcell, StreamKind::Loadcell, &meta, &cfg).await?;
    let mut tun = plan(&cfg.tunnel, StreamKind::Tunnel, &meta, &cfg).await?;
    bind_daqmx(&mut lc, &mut tun, cfg.stall_timeout)?;

    let trigger = Trigger::new();
    if cfg.signals {
        spawn_signal_handler(trigger.clone());
    }
    // Reach both instruments before anything is written.
    tracing::info!(loadcell = %lc.uri, tunnel = %tun.uri, "reaching the instruments");
    let (mut s1, mut s2) = (trigger.subscribe(), trigger.subscribe());
    let (n1, n2) = tokio::join!(
        connect_with_retry(&mut lc.source, cfg.connect_timeout, &mut s1),
        connect_with_retry(&mut tun.source, cfg.connect_timeout, &mut s2)
    );
    let n1 = n1.map_err(|e| AcquireError::Connect { stream: "load cell", source: Box::new(e) })?;
    let n2 = n2.map_err(|e| AcquireError::Connect { stream: "tunnel", source: Box::new(e) })?;
    for p in [&mut lc, &mut tun] {
        // The device's coerced clock is the stream's rate.
        if let AnySource::Daqmx(s) = &p.source
            && let Some(hz) = s.rate_hz()
        {
            p.rate_hz = hz;
        }
    }

    describe_streams(&mut meta, &lc, &tun, cfg.schedule_file.is_some());
    let writer = create_run(&cfg, &meta, &lc, &tun)?;

    let run = RunClock::new();
    let stats = [Arc::new(StreamStats::default()), Arc::new(StreamStats::default())];
    let (tx, rx) = mpsc::channel::<Msg>(cfg.queue.max(4));
    let console = cfg.console.clone().map(|mut c| {
        // The console shows the instruments, their rates and NI DAQ devices (what describe_streams wrote).
        for k in ["loadcell_uri", "tunnel_uri", "loadcell_daqmx", "tunnel_daqmx"] {
            if let Some(v) = meta.extra.get(k) {
                c.meta.extra.insert(k.into(), v.clone());
            }
        }
        (c.meta.loadcell_rate_hz, c.meta.tunnel_rate_hz) = (meta.loadcell_rate_hz, meta.tunnel_rate_hz);
        let console = Console::new(c, run.clone(), stats.clone());
        // The warnings written after `start` are the console's first events too.
        for w in &cfg.warnings {
            console.event(0.0, &EventKind::Info, &format!("warning: {w}"));
        }
        console
    });
    let server = start_server(console.as_ref(), bound).await?;
    let ctx = RecorderCtx {
        meta: meta.clone(),
        run: run.clone(),
        stats: stats.clone(),
        status_line: cfg.status_line,
        live,
        console: console.clone(),
    };
    let recorder = std::thread::Builder::new()
        .name("recorder".into())
        .spawn(move || run_recorder(writer, rx, ctx))
        .map_err(|source| AcquireError::Thread { what: "start the recorder thread", source })?;

    let streams = Streams { run: &run, tx: &tx, trigger: &trigger, cfg: &cfg };
    let tasks = [streams.spawn(lc, n1, stats[0].clone()), streams.spawn(tun, n2, stats[1].clone())];
    let ticker = spawn_timers(&tx, &trigger, cfg.duration, cfg.duration_reason.clone());
    let first_err = join_streams(tasks).await;
    trigger.stop(cfg.until.as_ref().map_or("the replayed streams ended", |(_, why)| why.as_str()));
    let _ = ticker.await;
    let reason = trigger.reason().unwrap_or_default();
    tracing::info!(reason = %reason, "stopping: the streams are drained; the recorder finishes the run");
    let _ = tx.send(Msg::Stop(reason)).await;
    drop(tx);
    let summary = tokio::task::spawn_blocking(move || recorder.join())
        .await
        .map_err(|source| AcquireError::Join { what: "join the recorder", source })?
        .map_err(|_| AcquireError::RecorderPanicked)?
        .map_err(|e| AcquireError::Recording { path: cfg.out.clone(), source: Box::new(e) })?;
    tracing::info!(run = %cfg.out.display(), "the run is written and synced");
    let live = finish_console(console, server).await?;
    if let Some(e) = first_err {
        return Err(AcquireError::Stopped { path: cfg.out.clone(), source: Box::new(e) });
    }
    Ok(AcquireSummary { run_dir: cfg.out.clone(), recorder: summary, live })
}

/// The run_id: the `--out` folder's name (letters, digits, `.`, `_` or `-`).
fn run_id_of(out: &Path) -> Result<crate::record::RunId, AcquireError> {
    let name = out
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .ok_or_else(|| AcquireError::NoRunFolder { out: out.to_owned() })?;
    crate::record::RunId::parse(&name).map_err(|error| AcquireError::RunId { out: out.to_owned(), error })
}

/// The streams' rates, addresses, calibration and bias, into the run's meta.
fn describe_streams(meta: &mut RunMeta, lc: &Planned, tun: &Planned, schedule: bool) {
    meta.loadcell_rate_hz = lc.rate_hz;
    meta.tunnel_rate_hz = tun.rate_hz;
    meta.extra.insert("loadcell_uri".into(), toml::Value::String(lc.uri.to_string()));
    meta.extra.insert("tunnel_uri".into(), toml::Value::String(tun.uri.to_string()));
    if let Some(c) = &lc.cal {
        // The run keeps its own copy (docs/contracts.md §8); the original path is noted.
        meta.calibration = Some(crate::record::CALIBRATION_CAL.into());
        let source = c.path.to_string_lossy().into_owned();
        meta.extra.insert("calibration_source".into(), toml::Value::String(source));
        meta.extra.insert("calibration_sha256".into(), toml::Value::String(c.sha256.clone()));
        meta.extra.insert("bias".into(), toml::Value::String(c.gauge.bias.name().into()));
        if c.gauge.bias == BiasMode::None {
            meta.extra.insert("bias_gauges_v".into(), toml::Value::Array(vec![toml::Value::Float(0.0); 6]));
        }
    }
    for p in [lc, tun] {
        if let AnySource::Daqmx(s) = &p.source {
            meta.extra.insert(format!("{}_daqmx", p.kind.name()), daqmx_table(&s.info));
        }
    }
    if schedule {
        meta.extra.insert("schedule".into(), toml::Value::String(crate::record::SCHEDULE_COPY.into()));
    }
}

/// Create the run folder: `run.toml`, the CSV headers, the kept inputs and a
/// `start` event. When any step fails, what it wrote is removed again (and
/// the folder, if it made it), so a retry into the same `--out` starts clean.
fn create_run(
    cfg: &AcquireConfig,
    meta: &RunMeta,
    lc: &Planned,
    tun: &Planned,
) -> Result<RunWriter, AcquireError> {
    // Again, in case a run appeared there while the instruments were reached.
    refuse_recorded(&cfg.out)?;
    let kept = [crate::record::CALIBRATION_CAL, crate::record::SCHEDULE_COPY];
    if let Some(f) = kept.iter().find(|f| std::fs::symlink_metadata(cfg.out.join(f)).is_ok()) {
        return Err(AcquireError::AlreadyRecorded { out: cfg.out.clone(), found: (*f).to_owned() });
    }
    let made_dir = !cfg.out.exists();
    write_run_start(cfg, meta, lc, tun).inspect_err(|_| {
        for f in RUN_FILES.iter().chain(&kept) {
            let _ = std::fs::remove_file(cfg.out.join(f));
        }
        if made_dir {
            // Only if empty: nothing but what this run wrote is ever removed.
            let _ = std::fs::remove_dir(&cfg.out);
        }
    })
}

fn write_run_start(
    cfg: &AcquireConfig,
    meta: &RunMeta,
    lc: &Planned,
    tun: &Planned,
) -> Result<RunWriter, AcquireError> {
    let (units, status, gauges) = units_of(lc);
    let mut writer = RunWriter::create(&cfg.out, meta, WriterOptions { units, status, gauges })?;
    super::live::keep_inputs(
        &cfg.out,
        lc.cal.as_ref().map(|c| c.path.as_path()),
        cfg.schedule_file.as_deref(),
    )?;
    writer.event(
        0.0,
        &EventKind::Start,
        &format!("loadcell {} ({} Hz), tunnel {} ({} Hz)", lc.uri, lc.rate_hz, tun.uri, tun.rate_hz),
    )?;
    for w in &cfg.warnings {
        writer.event(0.0, &EventKind::Info, &format!("warning: {w}"))?;
    }
    writer.flush()?;
    tracing::info!(run = %cfg.out.display(), "run created");
    Ok(writer)
}

/// Serve the live console when there is one and an address for it.
async fn start_server(
    console: Option<&Arc<Console>>,
    bound: Option<super::live::Bound>,
) -> Result<Option<LiveServer>, AcquireError> {
    let (Some(c), Some(bound)) = (console, bound) else { return Ok(None) };
    let s = super::live::serve(c.clone(), bound).await?;
    tracing::info!(url = %s.url, "live console started");
    // A line nobody can read (the terminal went away) is dropped: it must
    // never end the recording (docs/robustness.md §1).
    let line = match &s.token {
        Some(t) => format!(
            "live: {}?token={} (marks need the token: the console is reachable beyond this machine)\n",
            s.url,
            // Percent-encoded, so that a browser reads `p&q+r` back as it was given.
            percent_encoding::utf8_percent_encode(t, percent_encoding::NON_ALPHANUMERIC)
        ),
        None => format!("live: {}\n", s.url),
    };
    let _ = std::io::Write::write_all(&mut std::io::stderr().lock(), line.as_bytes());
    Ok(Some(s))
}

/// What the stream tasks share.
struct Streams<'a> {
    run: &'a Arc<RunClock>,
    tx: &'a mpsc::Sender<Msg>,
    trigger: &'a Trigger,
    cfg: &'a AcquireConfig,
}

impl Streams<'_> {
    /// Start one stream's task.
    fn spawn(
        &self,
        p: Planned,
        notes: Vec<Note>,
        stats: Arc<StreamStats>,
    ) -> tokio::task::JoinHandle<Result<(), AcquireError>> {
        let scfg = StreamCfg {
            kind: p.kind,
            rate_hz: p.rate_hz,
            window: p.window,
            gauge: p.cal.map(|c| c.gauge),
            connect_timeout: self.cfg.connect_timeout,
            stall_timeout: self.cfg.stall_timeout,
        };
        let mut pipe = Pipeline::new(scfg, self.run.clone(), stats.clone());
        for n in notes {
            pipe.note(n);
        }
        if let AnySource::Replay(r) = &p.source
            && let Some(t) = r.first_t_s
        {
            pipe.anchor_at(t);
        }
        if let AnySource::Daqmx(d) = &p.source
            && let Some((anchor, offset_s)) = d.shared_anchor()
        {
            pipe.share_anchor(anchor, offset_s);
        }
        let replay = p.source.is_replay();
        let lossless = replay || self.cfg.lossless;
        let stall = if replay { Duration::from_secs(3600 * 24) } else { self.cfg.stall_timeout };
        let task = StreamTask {
            src: p.source,
            pipe,
            sink: Sink::new(self.tx.clone(), stats.clone(), p.kind, lossless),
            shutdown: self.trigger.subscribe(),
            trigger: self.trigger.clone(),
            stall,
            stats,
            until_t_s: self.cfg.until.as_ref().map(|(t, _)| *t),
        };
        tokio::spawn(run_stream(task))
    }
}

/// Ticks (flushes and the status line even when no data flows) and the `--duration` stop.
fn spawn_timers(
    tx: &mpsc::Sender<Msg>,
    trigger: &Trigger,
    duration: Option<Duration>,
    reason: Option<String>,
) -> tokio::task::JoinHandle<()> {
    if let Some(d) = duration {
        let t = trigger.clone();
        let mut sd = trigger.subscribe();
        let reason = reason.unwrap_or_else(|| format!("--duration {:.3} s reached", d.as_secs_f64()));
        tokio::spawn(async move {
            tokio::select! {
                _ = sd.recv() => {}
                _ = tokio::time::sleep(d) => t.stop(&reason),
            }
        });
    }
    let tx = tx.clone();
    let mut sd = trigger.subscribe();
    tokio::spawn(async move {
        let mut iv = tokio::time::interval(Duration::from_millis(250));
        loop {
            tokio::select! {
                _ = sd.recv() => return,
                _ = iv.tick() => { let _ = tx.send(Msg::Tick).await; }
            }
        }
    })
}

/// Wait for both stream tasks; the first error, if any.
async fn join_streams(tasks: [tokio::task::JoinHandle<Result<(), AcquireError>>; 2]) -> Option<AcquireError> {
    let mut first_err = None;
    for t in tasks {
        match t.await {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                first_err.get_or_insert(e);
            }
            Err(e) => {
                first_err.get_or_insert(AcquireError::Join { what: "a stream task failed", source: e });
            }
        }
    }
    tracing::debug!(failed = first_err.is_some(), "both stream tasks are done");
    first_err
}

/// Stop the console's server and take its last points.
async fn finish_console(
    console: Option<Arc<Console>>,
    server: Option<LiveServer>,
) -> Result<Option<ConsoleSummary>, AcquireError> {
    let url = server.as_ref().map(|s| s.url.clone());
    if let Some(s) = server {
        s.stop().await;
        tracing::debug!("live console server stopped");
    }
    match console {
        Some(c) => Ok(Some(
            tokio::task::spawn_blocking(move || c.finish(url))
                .await
                .map_err(|source| AcquireError::Join { what: "the live console's last points", source })?,
        )),
        None => Ok(None),
    }
}

/// The files of a run; `--out` must hold none of them (nothing recorded is
/// ever overwritten).
pub(super) const RUN_FILES: [&str; 4] = [
    crate::record::RUN_TOML,
    crate::record::LOADCELL_CSV,
    crate::record::TUNNEL_CSV,
    crate::record::EVENTS_CSV,
];

/// Refuse a run folder that already holds any run file (even a dangling link to one).
pub fn refuse_recorded(out: &Path) -> Result<(), AcquireError> {
    let found: Vec<&str> =
        RUN_FILES.iter().copied().filter(|f| std::fs::symlink_metadata(out.join(f)).is_ok()).collect();
    if !found.is_empty() {
        return Err(AcquireError::AlreadyRecorded { out: out.to_owned(), found: found.join(", ") });
    }
    Ok(())
}

fn spawn_signal_handler(trigger: Trigger) {
    tokio::spawn(async move {
        let mut sd = trigger.subscribe();
        #[cfg(unix)]
        {
            use tokio::signal::unix::{SignalKind, signal};
            // SIGHUP (the ssh session or terminal went away) and SIGQUIT
            // finalise the run exactly as SIGTERM and SIGINT do. SIGPIPE stays
            // ignored (Rust's default): a closed pipe never ends a recording.
            let (Ok(mut term), Ok(mut int), Ok(mut hup), Ok(mut quit)) = (
                signal(SignalKind::terminate()),
                signal(SignalKind::interrupt()),
                signal(SignalKind::hangup()),
                signal(SignalKind::quit()),
            ) else {
                return;
            };
            tokio::select! {
                _ = sd.recv() => {}
                _ = term.recv() => trigger.stop("SIGTERM"),
                _ = int.recv() => trigger.stop("SIGINT"),
                _ = hup.recv() => trigger.stop("SIGHUP"),
                _ = quit.recv() => trigger.stop("SIGQUIT"),
            }
        }
        #[cfg(windows)]
        {
            // The console's Ctrl-C and Ctrl-Break finalise the run as SIGINT does.
            use tokio::signal::windows::ctrl_break;
            let Ok(mut brk) = ctrl_break() else { return };
            tokio::select! {
                _ = sd.recv() => {}
                _ = tokio::signal::ctrl_c() => trigger.stop("Ctrl-C"),
                _ = brk.recv() => trigger.stop("Ctrl-Break"),
            }
        }
        #[cfg(not(any(unix, windows)))]
        tokio::select! {
            _ = sd.recv() => {}
            _ = tokio::signal::ctrl_c() => trigger.stop("Ctrl-C"),
        }
    });
}
