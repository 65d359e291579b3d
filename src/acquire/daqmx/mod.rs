//! `daqmx:`: a load cell's gauges and the tunnel's transducers read from an
//! NI DAQ device through NI-DAQmx (docs/contracts.md §10).
//!
//! Most labs wire an ATI load cell's six gauge outputs (ATI's "DAQ F/T"
//! set-up) and the tunnel's transducers to an NI card and read them with
//! NI-DAQmx; this source does the same, so no bridge program is needed.
//!
//! | file | concern |
//! |---|---|
//! | `ffi` | the library loaded at run time, the eleven functions, [`Task`](ffi::Task) |
//! | `address` | `daqmx:` addresses |
//! | `convert` | volts to q, T, ρ, v; block means; terminal names |
//! | `mod.rs` | the device thread and the [`DaqmxSource`] each stream reads |
//!
//! **One device, one clock.** A device runs one analog-input task at a
//! time. When the load cell and the tunnel name the same device, [`bind`]
//! makes one [`Device`] with all channels at the load-cell rate; each
//! stream's source receives its own channels, and tunnel sample `k` is the
//! mean of scans `n·k … n·k + n − 1` (`n = rate_loadcell / rate_tunnel`).
//! Both streams' times come from the one scan counter and one anchor
//! ([`SharedAnchor`]): load-cell scan `j` is at `t0 + j / clock_hz`, tunnel
//! sample `k` at `t0 + (n·k + (n − 1)/2) / clock_hz`, the mean time of its
//! scans, whichever stream's first block is processed first (run.toml says
//! so: `shared_clock`, `t_offset_s`).
//!
//! **One count per device.** The device thread numbers scans on from where
//! it was when it restarts the task (after an overflow, a timeout or an
//! error): the scans the host clock says were missed are skipped, rounded
//! up to a whole tunnel block, so `seq` never goes back, an outage is a
//! `gap` of the scans missed, and a shared clock stays shared.
//!
//! **Off the async runtime.** `DAQmxReadAnalogF64` blocks; a device's task
//! lives on its own thread, which reads blocks of about 20 ms and hands
//! them to the streams over bounded channels. The thread starts, restarts
//! and stops the task:
//! - -200279 (the input buffer overflowed): the task is restarted at once;
//!   the streams see the loss as a disconnect and a `gap` whose length
//!   comes from the host clock (the count goes on, above);
//! - -200284 (a read timed out): a stall, handled the same way;
//! - any other negative code: an `error` event with NI's extended message,
//!   the task is cleared and the stream reconnects;
//! - a positive code: a warning, recorded as an event once per change.
//!
//! Gauge volts go to the pipeline's gauge stage (calibration, bias,
//! saturation) exactly as gauge frames do.

mod address;
mod convert;
mod ffi;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc as std_mpsc;
use std::time::{Duration, Instant};

use tokio::sync::mpsc;

pub use address::{AddressError, DaqmxAddress, DaqmxRole};
pub(in crate::acquire) use address::{LOADCELL_KEYS, TUNNEL_KEYS, parse as parse_address};
pub(crate) use convert::BlockMean;
pub use convert::{Scaled, Terminal, TunnelScale};
pub use ffi::{DaqmxError, LoadError};

use super::clock::SharedAnchor;
use super::source::{Note, Reading, Source, SourceError};
use crate::protocol::gauge::GaugeReading;

/// Why a `daqmx:` pair of streams cannot be set up (before anything is recorded).
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    /// The library is missing.
    #[error(transparent)]
    Load(#[from] LoadError),
    /// The load cell's channels do not match its calibration.
    #[error(
        "--loadcell `{uri}`: {n} channels ({list}) but the calibration `{cal}` has six gauges \
         (G0 … G5): name six channels in the .cal's gauge order, e.g. {device}/ai0:5"
    )]
    ChannelCount {
        /// The address.
        uri: String,
        /// How many it names.
        n: usize,
        /// Which.
        list: String,
        /// The calibration file.
        cal: String,
        /// The device.
        device: String,
    },
    /// Both streams on one device, but they cannot share its clock.
    #[error("--loadcell and --tunnel on device {device}: {why}")]
    Shared {
        /// The device.
        device: String,
        /// What is wrong.
        why: String,
    },
    /// The tunnel's transducer constants are incomplete or the tunnel file is bad.
    #[error("--tunnel `{uri}`: {why}")]
    Tunnel {
        /// The address.
        uri: String,
        /// What is wrong.
        why: String,
    },
}

/// Samples per channel the host buffer holds, in seconds of data.
const BUFFER_S: f64 = 10.0;
/// Each read asks for this many seconds of scans.
const READ_BLOCK_S: f64 = 0.02;

/// What the device thread tells a stream.
#[derive(Debug)]
enum DevMsg {
    /// The task runs at this (coerced) rate; scans count from 0.
    Started { rate_hz: f64 },
    /// The task could not be set up or started.
    StartFailed(DaqmxError),
    /// Scans starting at `seq0`: this stream's channels, interleaved.
    Data { seq0: u64, volts: Vec<f64> },
    /// A positive status code.
    Warning(i32, String),
    /// -200279: samples lost; the task is being restarted.
    Overflow(DaqmxError),
    /// -200284: no samples within the read timeout; the task is being restarted.
    Timeout(DaqmxError),
    /// Any other error; the task is cleared.
    Failed(DaqmxError),
}

/// What a stream tells the device thread.
enum Cmd {
    /// Start the task if it is not running.
    Start,
    /// End the thread.
    Stop,
}

/// One group of channels with its wiring.
#[derive(Debug, Clone)]
struct Group {
    physical: Vec<String>,
    terminal: Terminal,
    range_v: f64,
}

/// What one device's task reads.
#[derive(Debug, Clone)]
struct TaskPlan {
    groups: Vec<Group>,
    rate_hz: f64,
    read_timeout_s: f64,
    /// After a restart the count goes on from a multiple of this (the tunnel's block).
    align: u64,
}

impl TaskPlan {
    fn width(&self) -> usize {
        self.groups.iter().map(|g| g.physical.len()).sum()
    }
}

/// A stream's slice of the scans.
struct Consumer {
    offset: usize,
    width: usize,
    tx: mpsc::Sender<DevMsg>,
}

/// The handle the streams share: commands to the device thread.
#[derive(Debug)]
struct Device {
    cmd: std::sync::Mutex<std_mpsc::Sender<Cmd>>,
    /// The run is stopping: the device thread ending is no fault.
    stopping: AtomicBool,
}

impl Device {
    fn send(&self, c: Cmd) {
        if let Ok(tx) = self.cmd.lock() {
            let _ = tx.send(c);
        }
    }
}

impl Drop for Device {
    fn drop(&mut self) {
        self.send(Cmd::Stop);
    }
}

/// What run.toml records of a `daqmx:` stream.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct DaqmxInfo {
    /// The device.
    pub(crate) device: String,
    /// The physical channels in order.
    pub(crate) channels: Vec<String>,
    /// Terminal configuration.
    pub(crate) terminal: Terminal,
    /// ± volts.
    pub(crate) range_v: f64,
    /// The device's coerced sample clock, Hz (of the task).
    pub(crate) clock_hz: Option<f64>,
    /// Scans averaged per sample (tunnel on a shared clock), else 1.
    pub(crate) decimation: usize,
    /// Whether the other stream shares this device's clock.
    pub(crate) shared_clock: bool,
    /// The library loaded.
    pub(crate) library: String,
}

impl DaqmxInfo {
    /// Seconds from the time of a sample's first scan to its time: the
    /// centre of the `decimation` scans it averages, `(n − 1) / (2 clock_hz)`.
    pub(crate) fn t_offset_s(&self) -> f64 {
        self.clock_hz.map_or(0.0, |c| (self.decimation.max(1) - 1) as f64 / (2.0 * c))
    }
}

/// What a source turns scans into.
enum Convert {
    Gauges,
    Tunnel { scale: TunnelScale, mean: BlockMean },
}

/// One stream of a `daqmx:` device.
pub(in crate::acquire) struct DaqmxSource {
    describe: String,
    addr: DaqmxAddress,
    convert: Convert,
    device: Option<Arc<Device>>,
    rx: Option<mpsc::Receiver<DevMsg>>,
    pending: Option<DevMsg>,
    connect_wait: Duration,
    last_warning: Option<i32>,
    /// The device clock shared with the other stream, if it is.
    anchor: Option<Arc<SharedAnchor>>,
    /// What run.toml records.
    pub(in crate::acquire) info: DaqmxInfo,
}

impl DaqmxSource {
    /// An unbound source for a parsed address; [`bind`] attaches it to its device.
    pub(in crate::acquire) fn new(addr: &DaqmxAddress, describe: String) -> DaqmxSource {
        let info = DaqmxInfo {
            device: addr.device.clone(),
            channels: addr.channels.clone(),
            terminal: addr.terminal,
            range_v: addr.range_v,
            clock_hz: None,
            decimation: 1,
            shared_clock: false,
            library: String::new(),
        };
        DaqmxSource {
            describe,
            addr: addr.clone(),
            convert: Convert::Gauges,
            device: None,
            rx: None,
            pending: None,
            connect_wait: Duration::from_secs(3),
            last_warning: None,
            anchor: None,
            info,
        }
    }

    /// The stream's sample rate once connected: the coerced clock over the decimation.
    pub(in crate::acquire) fn rate_hz(&self) -> Option<f64> {
        self.info.clock_hz.map(|c| c / self.info.decimation as f64)
    }

    /// The anchor this stream shares with the other on one device clock,
    /// and its offset (the centre of a block-mean sample), once connected.
    pub(in crate::acquire) fn shared_anchor(&self) -> Option<(Arc<SharedAnchor>, f64)> {
        self.anchor.clone().map(|a| (a, self.info.t_offset_s()))
    }

    fn reset(&mut self) {
        if let Convert::Tunnel { mean, .. } = &mut self.convert {
            mean.reset();
        }
    }

    fn take(&mut self, seq0: u64, volts: &[f64], out: &mut Vec<Reading>) {
        match &mut self.convert {
            Convert::Gauges => {
                for (i, s) in volts.chunks_exact(6).enumerate() {
                    let gauges_v = [s[0], s[1], s[2], s[3], s[4], s[5]];
                    out.push(Reading::Gauge(GaugeReading {
                        seq: seq0 + i as u64,
                        gauges_v,
                        thermistor_v: None,
                    }));
                }
            }
            Convert::Tunnel { scale, mean } => {
                mean.push(seq0, volts, &mut |k, m| out.push(Reading::Tunnel(scale.sample(k, m))));
            }
        }
    }
}

/// The streams' plan: both sources, the load cell's calibration path (for
/// the channel check), the tunnel file if any, and the read timeout.
pub(in crate::acquire) struct Pair<'a> {
    /// The load-cell source, if it is `daqmx:`, with its rate and address text.
    pub(in crate::acquire) loadcell: Option<(&'a mut DaqmxSource, f64)>,
    /// The tunnel source, if it is `daqmx:`, with its rate.
    pub(in crate::acquire) tunnel: Option<(&'a mut DaqmxSource, f64)>,
    /// The reads' timeout (the stall timeout).
    pub(in crate::acquire) read_timeout: Duration,
}

/// Load the library, check the channels, resolve the tunnel's constants and
/// start the device thread(s) (idle until a stream connects). Nothing is
/// written; every error here comes before the run folder exists.
pub(in crate::acquire) fn bind(pair: Pair<'_>) -> Result<(), SetupError> {
    let Pair { loadcell, tunnel, read_timeout } = pair;
    if loadcell.is_none() && tunnel.is_none() {
        return Ok(());
    }
    let api = ffi::Api::load()?;
    if let Some((lc, _)) = &loadcell {
        let DaqmxRole::Loadcell { cal, .. } = &lc.addr.role else { unreachable!("a load-cell address") };
        if lc.addr.channels.len() != 6 {
            return Err(SetupError::ChannelCount {
                uri: lc.describe.clone(),
                n: lc.addr.channels.len(),
                list: lc.addr.channels.join(", "),
                cal: cal.display().to_string(),
                device: lc.addr.device.clone(),
            });
        }
    }
    let mut tunnel = tunnel;
    if let Some((t, _)) = &mut tunnel {
        let DaqmxRole::Tunnel { config, .. } = &t.addr.role else { unreachable!("a tunnel address") };
        let bad = |why: String| SetupError::Tunnel { uri: t.describe.clone(), why };
        let file = match config {
            Some(p) => Some(crate::config::TunnelConfig::load(p).map_err(|e| bad(e.to_string()))?),
            None => None,
        };
        let scale = t.addr.tunnel_scale(file.as_ref()).map_err(|e| bad(e.to_string()))?;
        if scale.channels() != t.addr.channels.len() {
            return Err(bad(format!(
                "{} channels named but the transducers describe {}",
                t.addr.channels.len(),
                scale.channels()
            )));
        }
        t.convert = Convert::Tunnel { scale, mean: BlockMean::new(1, scale.channels()) };
    }
    let timeout_s = read_timeout.as_secs_f64().clamp(0.1, 60.0);
    let group =
        |a: &DaqmxAddress| Group { physical: a.channels.clone(), terminal: a.terminal, range_v: a.range_v };
    let wait = read_timeout + Duration::from_secs(2);
    match (loadcell, tunnel) {
        (Some((lc, lc_hz)), Some((tn, tn_hz))) if lc.addr.device == tn.addr.device => {
            let device = lc.addr.device.clone();
            let shared = |why: String| SetupError::Shared { device: device.clone(), why };
            if let Some(c) = lc.addr.channels.iter().find(|c| tn.addr.channels.contains(c)) {
                return Err(shared(format!("channel {c} is named by both")));
            }
            let n = lc_hz / tn_hz;
            if !(n >= 1.0 && (n - n.round()).abs() < 1e-9) {
                return Err(shared(format!(
                    "one task samples both at the load-cell rate, so the tunnel rate ({tn_hz} Hz) must divide \
                     it ({lc_hz} Hz) a whole number of times"
                )));
            }
            let n = n.round() as usize;
            let plan = TaskPlan {
                groups: vec![group(&lc.addr), group(&tn.addr)],
                rate_hz: lc_hz,
                read_timeout_s: timeout_s,
                align: n as u64,
            };
            let (txa, rxa) = mpsc::channel(256);
            let (txb, rxb) = mpsc::channel(256);
            let wl = lc.addr.channels.len();
            let consumers = vec![
                Consumer { offset: 0, width: wl, tx: txa },
                Consumer { offset: wl, width: tn.addr.channels.len(), tx: txb },
            ];
            let dev = spawn_device(api.clone(), plan, consumers);
            if let Convert::Tunnel { scale, .. } = tn.convert {
                tn.convert = Convert::Tunnel { scale, mean: BlockMean::new(n, scale.channels()) };
            }
            let anchor = SharedAnchor::new();
            for (s, rx, dec) in [(&mut *lc, rxa, 1), (&mut *tn, rxb, n)] {
                s.device = Some(dev.clone());
                s.anchor = Some(anchor.clone());
                s.rx = Some(rx);
                s.connect_wait = wait;
                s.info.decimation = dec;
                s.info.shared_clock = true;
                s.info.library = api.path.clone();
            }
        }
        (lc, tn) => {
            for (s, hz) in [lc, tn].into_iter().flatten() {
                let plan = TaskPlan {
                    groups: vec![group(&s.addr)],
                    rate_hz: hz,
                    read_timeout_s: timeout_s,
                    align: 1,
                };
                let (tx, rx) = mpsc::channel(256);
                let consumers = vec![Consumer { offset: 0, width: s.addr.channels.len(), tx }];
                s.device = Some(spawn_device(api.clone(), plan, consumers));
                s.rx = Some(rx);
                s.connect_wait = wait;
                s.info.library = api.path.clone();
            }
        }
    }
    Ok(())
}

fn spawn_device(api: Arc<ffi::Api>, plan: TaskPlan, consumers: Vec<Consumer>) -> Arc<Device> {
    let (tx, rx) = std_mpsc::channel();
    let name = format!(
        "daqmx-{}",
        plan.groups[0].physical.first().map_or("", |c| c.split('/').next().unwrap_or(""))
    );
    // The thread ends on Stop, when the handle is dropped, or when no stream listens.
    let _ = std::thread::Builder::new().name(name).spawn(move || run_device(&api, &plan, &consumers, &rx));
    Arc::new(Device { cmd: std::sync::Mutex::new(tx), stopping: AtomicBool::new(false) })
}

/// Create, configure and start the task; its coerced rate.
fn open_task(api: &Arc<ffi::Api>, plan: &TaskPlan) -> Result<(ffi::Task, f64), DaqmxError> {
    let task = ffi::Task::create(api)?;
    for g in &plan.groups {
        task.add_voltage_channels(&g.physical.join(","), g.terminal.ni(), g.range_v)?;
    }
    let buffer = (plan.rate_hz * BUFFER_S).clamp(1000.0, u32::MAX as f64) as u64;
    task.timing(plan.rate_hz, buffer)?;
    task.input_buffer(buffer as u32)?;
    let rate = task.clock_rate()?;
    task.start()?;
    Ok((task, rate))
}

/// Send to every stream; false when none listens any more.
fn broadcast(consumers: &[Consumer], mut msg: impl FnMut() -> DevMsg) -> bool {
    let mut any = false;
    for c in consumers {
        any |= c.tx.blocking_send(msg()).is_ok();
    }
    any
}

/// The device thread: start on request, read, restart after an overflow or a timeout.
fn run_device(api: &Arc<ffi::Api>, plan: &TaskPlan, consumers: &[Consumer], cmd: &std_mpsc::Receiver<Cmd>) {
    let width = plan.width();
    let mut restart = false;
    // The device's scan count, on across restarts, and when the last scans came.
    let mut seq = 0u64;
    let mut last_data: Option<Instant> = None;
    'idle: loop {
        if !restart {
            match cmd.recv() {
                Ok(Cmd::Start) => {}
                Ok(Cmd::Stop) | Err(_) => return,
            }
        }
        restart = false;
        let (task, rate_hz) = match open_task(api, plan) {
            Ok(t) => t,
            Err(e) => {
                if !broadcast(consumers, || DevMsg::StartFailed(e.clone())) {
                    return;
                }
                continue 'idle;
            }
        };
        if let Some(at) = last_data {
            // The restarted task counts from 0: number on from where the device would be.
            let missed = (at.elapsed().as_secs_f64() * rate_hz).round() as u64;
            seq = (seq + missed).next_multiple_of(plan.align.max(1));
            // Counted from here on: a restart that fails again is not counted twice.
            last_data = Some(Instant::now());
        }
        tracing::info!(device = %plan.groups[0].physical.join(","), rate_hz, seq, "NI-DAQmx task started");
        if !broadcast(consumers, || DevMsg::Started { rate_hz }) {
            return;
        }
        let block = ((rate_hz * READ_BLOCK_S).ceil() as usize).max(1);
        let mut buf = vec![0.0f64; block * width];
        let mut last_warning = 0;
        loop {
            match cmd.try_recv() {
                Ok(Cmd::Stop) | Err(std_mpsc::TryRecvError::Disconnected) => return,
                Ok(Cmd::Start) | Err(std_mpsc::TryRecvError::Empty) => {}
            }
            let (code, n) = task.read(block, plan.read_timeout_s, &mut buf);
            if n > 0 {
                let scans = &buf[..n * width];
                let mut any = false;
                for c in consumers {
                    let volts = if c.offset == 0 && c.width == width {
                        scans.to_vec()
                    } else {
                        scans
                            .chunks_exact(width)
                            .flat_map(|s| &s[c.offset..c.offset + c.width])
                            .copied()
                            .collect()
                    };
                    any |= c.tx.blocking_send(DevMsg::Data { seq0: seq, volts }).is_ok();
                }
                if !any {
                    return;
                }
                seq += n as u64;
                last_data = Some(Instant::now());
            }
            if code == 0 {
                continue;
            }
            if code > 0 {
                if code != last_warning {
                    last_warning = code;
                    let text = task.describe(code);
                    broadcast(consumers, || DevMsg::Warning(code, text.clone()));
                }
                continue;
            }
            let err = task.read_error(code);
            drop(task);
            tracing::warn!(code, error = %err, "NI-DAQmx read failed");
            let ok = match code {
                ffi::ERR_OVERFLOW => {
                    restart = true;
                    broadcast(consumers, || DevMsg::Overflow(err.clone()))
                }
                ffi::ERR_TIMEOUT => {
                    restart = true;
                    broadcast(consumers, || DevMsg::Timeout(err.clone()))
                }
                _ => broadcast(consumers, || DevMsg::Failed(err.clone())),
            };
            if !ok {
                return;
            }
            continue 'idle;
        }
    }
}

impl Source for DaqmxSource {
    fn describe(&self) -> String {
        self.describe.clone()
    }

    async fn connect(&mut self, notes: &mut Vec<Note>) -> Result<(), SourceError> {
        let (Some(dev), Some(rx)) = (&self.device, &mut self.rx) else {
            return Err(SourceError::Fatal("the NI-DAQmx device was not set up".into()));
        };
        dev.send(Cmd::Start);
        let deadline = tokio::time::Instant::now() + self.connect_wait;
        loop {
            let msg = match tokio::time::timeout_at(deadline, rx.recv()).await {
                Err(_) => return Err(SourceError::Connect("the NI-DAQmx task did not start".into())),
                Ok(None) => return Err(SourceError::Fatal("the NI-DAQmx device thread ended".into())),
                Ok(Some(m)) => m,
            };
            match msg {
                DevMsg::Started { rate_hz } => {
                    let first = self.info.clock_hz.is_none();
                    self.info.clock_hz = Some(rate_hz);
                    self.reset();
                    if first {
                        notes.push(Note::Info(format!(
                            "NI-DAQmx task on {} ({}), {} terminals, ±{} V, sample clock {rate_hz} Hz{}",
                            self.info.device,
                            self.info.channels.join(", "),
                            self.info.terminal.name(),
                            self.info.range_v,
                            if self.info.shared_clock { ", shared by both streams" } else { "" }
                        )));
                    }
                    return Ok(());
                }
                DevMsg::StartFailed(e) => return Err(SourceError::Connect(e.to_string())),
                d @ DevMsg::Data { .. } => {
                    // The task kept running (a slow read, not a restart): go on with its count.
                    self.pending = Some(d);
                    return Ok(());
                }
                DevMsg::Warning(code, text) => {
                    notes.push(Note::Info(format!("NI-DAQmx warning {code}: {text}")))
                }
                DevMsg::Overflow(_) | DevMsg::Timeout(_) | DevMsg::Failed(_) => {}
            }
        }
    }

    async fn read(&mut self, out: &mut Vec<Reading>, notes: &mut Vec<Note>) -> Result<bool, SourceError> {
        let Some(rx) = self.rx.as_mut() else {
            return Err(SourceError::Fatal("the NI-DAQmx device was not set up".into()));
        };
        let mut msg = match self.pending.take() {
            Some(m) => m,
            None => match rx.recv().await {
                Some(m) => m,
                // The other stream stopped the shared device for the run's end: so does this one.
                None if self.device.as_ref().is_some_and(|d| d.stopping.load(Ordering::Relaxed)) => {
                    std::future::pending().await
                }
                None => return Err(SourceError::Fatal("the NI-DAQmx device thread ended".into())),
            },
        };
        // Take what is queued too, up to a batch.
        loop {
            match msg {
                DevMsg::Data { seq0, volts } => self.take(seq0, &volts, out),
                DevMsg::Started { rate_hz } => {
                    // A restart this stream did not see the cause of (the other stream did).
                    self.info.clock_hz = Some(rate_hz);
                    self.reset();
                    return Err(SourceError::Lost("the NI-DAQmx task was restarted".into()));
                }
                DevMsg::Warning(code, text) => {
                    if self.last_warning != Some(code) {
                        self.last_warning = Some(code);
                        notes.push(Note::Info(format!("NI-DAQmx warning {code}: {text}")));
                    }
                }
                DevMsg::Overflow(e) => {
                    return Err(SourceError::Lost(format!(
                        "the device's input buffer overflowed and samples were lost ({e}); the task is restarted"
                    )));
                }
                DevMsg::Timeout(e) => return Err(SourceError::Lost(format!("no samples in time ({e})"))),
                DevMsg::Failed(e) | DevMsg::StartFailed(e) => {
                    notes.push(Note::Error(e.to_string()));
                    return Err(SourceError::Lost(format!("NI-DAQmx error {}", e.code)));
                }
            }
            if out.len() >= 8192 {
                return Ok(true);
            }
            let Some(rx) = self.rx.as_mut() else { return Ok(true) };
            match rx.try_recv() {
                Ok(m) => msg = m,
                Err(_) => return Ok(true),
            }
        }
    }

    async fn drain(&mut self, out: &mut Vec<Reading>, notes: &mut Vec<Note>) {
        // Stop the task and take every block it read before it stopped: the
        // scans queued for this stream are the run's, up to the last read.
        let Some(dev) = self.device.clone() else { return };
        dev.stopping.store(true, Ordering::Relaxed);
        dev.send(Cmd::Stop);
        let deadline = tokio::time::Instant::now() + self.connect_wait;
        let mut next = self.pending.take();
        loop {
            let msg = match next.take() {
                Some(m) => m,
                None => {
                    let Some(rx) = self.rx.as_mut() else { return };
                    match tokio::time::timeout_at(deadline, rx.recv()).await {
                        Ok(Some(m)) => m,
                        // The thread ended (all is taken), or did not in time.
                        Ok(None) | Err(_) => return,
                    }
                }
            };
            match msg {
                DevMsg::Data { seq0, volts } => self.take(seq0, &volts, out),
                DevMsg::Warning(code, text) if self.last_warning != Some(code) => {
                    self.last_warning = Some(code);
                    notes.push(Note::Info(format!("NI-DAQmx warning {code}: {text}")));
                }
                _ => {}
            }
        }
    }

    async fn stop(&mut self) {
        if let Some(d) = &self.device {
            d.send(Cmd::Stop);
        }
    }
}
