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

use anyhow::Context;
use tokio::sync::{broadcast, mpsc};

use super::bytes::{ByteSource, Decoder, decoder_for};
use super::clock::RunClock;
use super::netft::NetftSource;
use super::recorder::{Live, RecorderCtx, RecorderSummary, run_recorder};
use super::replay::ReplaySource;
use super::shutdown::Trigger;
use super::source::{Note, Reading, Source, SourceError};
use super::status::StreamStats;
use super::stream::{BiasMode, Msg, Pipeline, Sink, StreamCfg, StreamKind, connect_with_retry, run_stream};
use super::uri::{Format, Scheme, Uri};
use crate::calibration::{Calibration, ToolTransform};
use crate::record::EventKind;
use crate::record::{LoadcellUnits, RunMeta, RunWriter, WriterOptions};
use crate::units::{ForceUnit, TorqueUnit};

/// The fastest nominal sample rate accepted, Hz.
pub const MAX_RATE_HZ: f64 = 1e6;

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
}

impl AcquireConfig {
    /// Defaults for the two addresses and the run folder.
    pub fn new(loadcell: &str, tunnel: &str, out: &Path, meta: RunMeta) -> AcquireConfig {
        AcquireConfig {
            loadcell: loadcell.to_owned(),
            tunnel: tunnel.to_owned(),
            out: out.to_owned(),
            duration: None,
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
        }
    }
}

/// One of the source kinds, so both streams run through one generic runner.
pub enum AnySource {
    /// Net F/T over UDP.
    Netft(Box<NetftSource>),
    /// A TCP or serial byte stream.
    Bytes(Box<ByteSource<Box<dyn Decoder>>>),
    /// A recorded run.
    Replay(Box<ReplaySource>),
}

impl Source for AnySource {
    fn describe(&self) -> String {
        match self {
            AnySource::Netft(s) => s.describe(),
            AnySource::Bytes(s) => s.describe(),
            AnySource::Replay(s) => s.describe(),
        }
    }
    async fn connect(&mut self, notes: &mut Vec<Note>) -> Result<(), SourceError> {
        match self {
            AnySource::Netft(s) => s.connect(notes).await,
            AnySource::Bytes(s) => s.connect(notes).await,
            AnySource::Replay(s) => s.connect(notes).await,
        }
    }
    async fn read(&mut self, out: &mut Vec<Reading>, notes: &mut Vec<Note>) -> Result<bool, SourceError> {
        match self {
            AnySource::Netft(s) => s.read(out, notes).await,
            AnySource::Bytes(s) => s.read(out, notes).await,
            AnySource::Replay(s) => s.read(out, notes).await,
        }
    }
    async fn stop(&mut self) {
        match self {
            AnySource::Netft(s) => s.stop().await,
            AnySource::Bytes(s) => s.stop().await,
            AnySource::Replay(s) => s.stop().await,
        }
    }
    fn is_replay(&self) -> bool {
        matches!(self, AnySource::Replay(_))
    }
}

/// A stream ready to connect.
struct Planned {
    uri: Uri,
    source: AnySource,
    rate_hz: f64,
    cal: Option<(Arc<Calibration>, String, String)>,
    bias: BiasMode,
}

async fn plan(text: &str, kind: StreamKind, meta: &RunMeta, cfg: &AcquireConfig) -> anyhow::Result<Planned> {
    let role = kind.name();
    let uri = Uri::parse(text).map_err(|e| anyhow::anyhow!("--{role}: {e}"))?;
    match kind {
        StreamKind::Loadcell if !uri.is_loadcell() => {
            anyhow::bail!(
                "--loadcell `{uri}`: not a load-cell stream (expected netft://, format=ati-ascii, gauge-text, gauge-frames, or replay:)"
            )
        }
        StreamKind::Tunnel if !uri.is_tunnel() => {
            anyhow::bail!("--tunnel `{uri}`: not a tunnel stream (expected format=tunnel-text or replay:)")
        }
        _ => {}
    }
    let per_try = cfg.connect_timeout.min(Duration::from_secs(2));
    let default_rate = match kind {
        StreamKind::Loadcell => meta.loadcell_rate_hz,
        StreamKind::Tunnel => meta.tunnel_rate_hz,
    };
    let mut rate_hz =
        uri.positive("rate").map_err(|e| anyhow::anyhow!("--{role} `{uri}`: {e}"))?.unwrap_or(default_rate);
    if !(rate_hz > 0.0 && rate_hz <= MAX_RATE_HZ) {
        anyhow::bail!(
            "--{role} `{uri}`: `rate={}`: expected a sample rate above 0 and at most {MAX_RATE_HZ} Hz",
            uri.param("rate").map_or_else(|| rate_hz.to_string(), str::to_owned)
        );
    }
    let mut cal = None;
    let mut bias = BiasMode::None;
    let source = match &uri.scheme {
        Scheme::Netft(_) => AnySource::Netft(Box::new(
            NetftSource::new(&uri, per_try).await.map_err(|e| anyhow::anyhow!("--{role} `{uri}`: {e}"))?,
        )),
        Scheme::Replay(_) => {
            let r = ReplaySource::new(&uri, kind).map_err(|e| anyhow::anyhow!("--{role} `{uri}`: {e}"))?;
            if uri.param("rate").is_none() {
                rate_hz = r.rate_hz();
            }
            AnySource::Replay(Box::new(r))
        }
        Scheme::Tcp(_) | Scheme::Serial(_) => {
            if matches!(uri.format, Some(Format::GaugeText | Format::GaugeFrames)) {
                let path = uri.param("cal").expect("checked by the URI parser");
                let mut c =
                    Calibration::load(path).with_context(|| format!("--{role} `{uri}`: calibration"))?;
                if let Some(t) = uri.param("tool") {
                    let t = ToolTransform::parse(t).map_err(|e| anyhow::anyhow!("--{role} `{uri}`: {e}"))?;
                    c = c.with_tool_transform(t);
                }
                let (sha, _) = crate::digest::sha256_file(Path::new(path))?;
                cal = Some((Arc::new(c), path.to_owned(), sha));
                bias = match uri.param("bias").unwrap_or("start") {
                    "start" => BiasMode::Start,
                    "none" => BiasMode::None,
                    other => anyhow::bail!("--{role} `{uri}`: `bias={other}`, expected start or none"),
                };
            }
            let d = decoder_for(&uri).map_err(|e| anyhow::anyhow!("--{role} `{uri}`: {e}"))?;
            AnySource::Bytes(Box::new(
                ByteSource::new(&uri, d, per_try).map_err(|e| anyhow::anyhow!("--{role} `{uri}`: {e}"))?,
            ))
        }
    };
    Ok(Planned { uri, source, rate_hz, cal, bias })
}

/// The file units of the load-cell stream: imperial when the sensor speaks lbf and lbf-in.
fn units_of(p: &Planned) -> (LoadcellUnits, bool, bool) {
    let imperial = |f: ForceUnit, t: TorqueUnit| {
        if f == ForceUnit::Lbf && t == TorqueUnit::LbfIn {
            LoadcellUnits::Imperial
        } else {
            LoadcellUnits::Si
        }
    };
    match &p.source {
        AnySource::Netft(s) => {
            (s.counts().map_or(LoadcellUnits::Si, |c| imperial(c.force_unit, c.torque_unit)), true, false)
        }
        AnySource::Bytes(_) => match (&p.cal, p.uri.format) {
            (Some((c, _, _)), _) => (imperial(c.force_unit, c.torque_unit), false, true),
            (None, Some(Format::AtiAscii)) => {
                let c = crate::protocol::netft::CountsPerUnit::from_uri(&p.uri).ok().flatten();
                (c.map_or(LoadcellUnits::Si, |c| imperial(c.force_unit, c.torque_unit)), true, false)
            }
            _ => (LoadcellUnits::Si, false, false),
        },
        AnySource::Replay(r) => (LoadcellUnits::Si, r.has_status, r.has_gauges),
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
) -> anyhow::Result<AcquireSummary> {
    let run_id = cfg
        .out
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .ok_or_else(|| anyhow::anyhow!("--out `{}`: expected a run folder path", cfg.out.display()))?;
    let run_id = crate::record::RunId::parse(&run_id).map_err(|e| {
        anyhow::anyhow!(
            "--out `{}`: the folder name is the run_id and must be {}",
            cfg.out.display(),
            e.expected()
        )
    })?;
    refuse_recorded(&cfg.out)?;
    let mut meta = cfg.meta.clone();
    meta.run_id = run_id;

    let mut lc = plan(&cfg.loadcell, StreamKind::Loadcell, &meta, &cfg).await?;
    let mut tun = plan(&cfg.tunnel, StreamKind::Tunnel, &meta, &cfg).await?;

    let trigger = Trigger::new();
    if cfg.signals {
        spawn_signal_handler(trigger.clone());
    }
    // Reach both instruments before anything is written.
    let (mut s1, mut s2) = (trigger.subscribe(), trigger.subscribe());
    let (n1, n2) = tokio::join!(
        connect_with_retry(&mut lc.source, cfg.connect_timeout, &mut s1),
        connect_with_retry(&mut tun.source, cfg.connect_timeout, &mut s2)
    );
    let n1 = n1.context("load cell")?;
    let n2 = n2.context("tunnel")?;

    meta.loadcell_rate_hz = lc.rate_hz;
    meta.tunnel_rate_hz = tun.rate_hz;
    meta.extra.insert("loadcell_uri".into(), toml::Value::String(lc.uri.to_string()));
    meta.extra.insert("tunnel_uri".into(), toml::Value::String(tun.uri.to_string()));
    if let Some((_, path, sha)) = &lc.cal {
        // The run keeps its own copy (docs/contracts.md §8); the original path is noted.
        meta.calibration = Some(super::live::CALIBRATION_COPY.into());
        meta.extra.insert("calibration_source".into(), toml::Value::String(path.clone()));
        meta.extra.insert("calibration_sha256".into(), toml::Value::String(sha.clone()));
        let mode = if lc.bias == BiasMode::Start { "start" } else { "none" };
        meta.extra.insert("bias".into(), toml::Value::String(mode.into()));
        if lc.bias == BiasMode::None {
            meta.extra.insert("bias_gauges_v".into(), toml::Value::Array(vec![toml::Value::Float(0.0); 6]));
        }
    }
    if cfg.schedule_file.is_some() {
        meta.extra.insert("schedule".into(), toml::Value::String(super::live::SCHEDULE_COPY.into()));
    }
    let (units, status, gauges) = units_of(&lc);
    // Again, in case a run appeared there while the instruments were reached.
    refuse_recorded(&cfg.out)?;
    let mut writer = RunWriter::create(&cfg.out, &meta, WriterOptions { units, status, gauges })?;
    super::live::keep_inputs(
        &cfg.out,
        lc.cal.as_ref().map(|(_, p, _)| Path::new(p)),
        cfg.schedule_file.as_deref(),
    )?;
    writer.event(
        0.0,
        &EventKind::Start,
        &format!("loadcell {} ({} Hz), tunnel {} ({} Hz)", lc.uri, lc.rate_hz, tun.uri, tun.rate_hz),
    )?;
    writer.flush()?;

    let run = RunClock::new();
    let stats = [Arc::new(StreamStats::default()), Arc::new(StreamStats::default())];
    let (tx, rx) = mpsc::channel::<Msg>(cfg.queue.max(4));
    let console = cfg.console.clone().map(|c| super::live::Console::new(c, run.clone(), stats.clone()));
    let server = match (&console, &cfg.live) {
        (Some(c), Some((addr, token))) => Some(super::live::serve(c.clone(), addr, token.clone()).await?),
        _ => None,
    };
    if let Some(s) = &server {
        // A line nobody can read (the terminal went away) is dropped: it must
        // never end the recording (docs/robustness.md §1).
        let line = match &s.token {
            Some(t) => format!(
                "live: {}?token={t} (marks need the token: the console is reachable beyond this machine)\n",
                s.url
            ),
            None => format!("live: {}\n", s.url),
        };
        let _ = std::io::Write::write_all(&mut std::io::stderr().lock(), line.as_bytes());
    }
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
        .context("start the recorder thread")?;

    let mut tasks = Vec::new();
    for (p, notes, kind, st) in
        [(lc, n1, StreamKind::Loadcell, stats[0].clone()), (tun, n2, StreamKind::Tunnel, stats[1].clone())]
    {
        let scfg = StreamCfg {
            kind,
            rate_hz: p.rate_hz,
            window: cfg.window,
            cal: p.cal.as_ref().map(|(c, _, _)| c.clone()),
            bias: p.bias,
            connect_timeout: cfg.connect_timeout,
            stall_timeout: cfg.stall_timeout,
        };
        let mut pipe = Pipeline::new(scfg, run.clone(), st.clone());
        for n in notes {
            pipe.note(n);
        }
        if let AnySource::Replay(r) = &p.source
            && let Some(t) = r.first_t_s
        {
            pipe.anchor_at(t);
        }
        let lossless = p.source.is_replay();
        let stall = if lossless { Duration::from_secs(3600 * 24) } else { cfg.stall_timeout };
        let sink = Sink::new(tx.clone(), st.clone(), kind, lossless);
        let fut = run_stream(p.source, pipe, sink, trigger.subscribe(), trigger.clone(), stall, st);
        tasks.push(tokio::spawn(fut));
    }
    // Ticks: flushes and the status line even when no data flows.
    let ticker = {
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
    };
    if let Some(d) = cfg.duration {
        let t = trigger.clone();
        let mut sd = trigger.subscribe();
        tokio::spawn(async move {
            tokio::select! {
                _ = sd.recv() => {}
                _ = tokio::time::sleep(d) => t.stop(&format!("--duration {:.3} s reached", d.as_secs_f64())),
            }
        });
    }
    let mut first_err = None;
    for t in tasks {
        match t.await {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                first_err.get_or_insert(e);
            }
            Err(e) => {
                first_err.get_or_insert(anyhow::anyhow!("a stream task failed: {e}"));
            }
        }
    }
    trigger.stop("the replayed streams ended");
    let _ = ticker.await;
    let reason = trigger.reason().unwrap_or_default();
    let _ = tx.send(Msg::Stop(reason)).await;
    drop(tx);
    let summary = tokio::task::spawn_blocking(move || recorder.join())
        .await
        .context("join the recorder")?
        .map_err(|_| anyhow::anyhow!("the recorder thread panicked"))?
        .with_context(|| format!("recording {}", cfg.out.display()))?;
    let url = server.as_ref().map(|s| s.url.clone());
    if let Some(s) = server {
        s.stop().await;
    }
    let live = match console {
        Some(c) => Some(
            tokio::task::spawn_blocking(move || c.finish(url))
                .await
                .context("the live console's last points")?,
        ),
        None => None,
    };
    if let Some(e) = first_err {
        return Err(e.context(format!("the run in {} was stopped and kept", cfg.out.display())));
    }
    Ok(AcquireSummary { run_dir: cfg.out.clone(), recorder: summary, live })
}

/// The files of a run; `--out` must hold none of them (nothing recorded is
/// ever overwritten).
pub const RUN_FILES: [&str; 4] = [
    crate::record::RUN_TOML,
    crate::record::LOADCELL_CSV,
    crate::record::TUNNEL_CSV,
    crate::record::EVENTS_CSV,
];

/// Refuse a run folder that already holds any run file (even a dangling link to one).
pub fn refuse_recorded(out: &Path) -> anyhow::Result<()> {
    let found: Vec<&str> =
        RUN_FILES.iter().copied().filter(|f| std::fs::symlink_metadata(out.join(f)).is_ok()).collect();
    if !found.is_empty() {
        anyhow::bail!(
            "--out `{}` already holds {}: a run folder is never overwritten; choose a new folder",
            out.display(),
            found.join(", ")
        );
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
        #[cfg(not(unix))]
        tokio::select! {
            _ = sd.recv() => {}
            _ = tokio::signal::ctrl_c() => trigger.stop("Ctrl-C"),
        }
    });
}
