//! The virtual rig: a tunnel and a load cell served on loopback sockets or a
//! pseudo-terminal, speaking docs/contracts.md §2 so that the acquisition daemon
//! cannot tell them from instruments.
//!
//! [`Rig::start`] builds the physics ([`TunnelModel`], [`LoadcellModel`]),
//! binds the servers to 127.0.0.1 port 0 (or opens a pty pair), and returns a
//! [`RigHandle`] carrying the URIs `wtdaq acquire --loadcell URI --tunnel URI`
//! takes. The servers run on a tokio runtime of their own, on a thread of
//! their own, so the caller may be synchronous or async.
//!
//! The device clock starts at 0 when the rig starts (or, with
//! [`ClockStart::FirstConnect`], when the first client connects) and runs
//! `speed` times faster than the host's. Sample `seq` of a stream belongs to
//! device time seq / rate (10 kHz load cell, 1 kHz tunnel); a client that
//! connects late gets the samples of the moment, like a real instrument.
//! Every few milliseconds each server makes the samples that have fallen due
//! and sends them. At the end of the schedule the TCP servers close their
//! connections (the client sees end-of-stream) and the UDP and serial
//! instruments fall silent.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, UdpSocket};
use tokio::sync::watch;

use super::faults::{Fate, FaultCounts, FaultTally, Faults, Injector};
use super::loadcell::{LOADCELL_RATE_HZ, LoadcellGen, LoadcellModel};
use super::rng::Rng;
use super::tunnel::{self, AirModel, SimSchedule, TUNNEL_RATE_HZ, TunnelModel, TunnelNoise};
use super::wire;
use crate::protocol::netft::{CalInfo, Command, CountsPerUnit, RdtRecord, decode_request, encode_calinfo};
use crate::protocol::{ati_ascii, gauge, tunnel_text};

/// How the load cell talks (docs/contracts.md §2.1–2.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoadcellProtocol {
    /// ATI Net F/T RDT over UDP, READCALINFO over TCP (§2.1).
    NetFt,
    /// Binary gauge frames over TCP (§2.3).
    GaugeFrames,
    /// Gauge text lines over TCP (§2.3).
    GaugeText,
    /// F/T controller ASCII counts on a pseudo-terminal (§2.2).
    AtiAscii,
}

impl std::str::FromStr for LoadcellProtocol {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "netft" => Ok(Self::NetFt),
            "gauge-frames" => Ok(Self::GaugeFrames),
            "gauge-text" => Ok(Self::GaugeText),
            "ati-ascii" => Ok(Self::AtiAscii),
            _ => Err(format!(
                "unknown load-cell protocol {s:?}: expected netft, gauge-frames, gauge-text or ati-ascii"
            )),
        }
    }
}

/// How the tunnel stream travels (docs/contracts.md §2.4–2.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    /// A TCP server on 127.0.0.1.
    Tcp,
    /// A pseudo-terminal (`serial:///dev/pts/N`).
    Pty,
}

impl std::str::FromStr for Transport {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "tcp" => Ok(Self::Tcp),
            "pty" | "serial" => Ok(Self::Pty),
            _ => Err(format!("unknown transport {s:?}: expected tcp or pty")),
        }
    }
}

/// When device time 0 is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClockStart {
    /// When [`Rig::start`] returns.
    Immediate,
    /// When the first client connects (or sends its first RDT request). A
    /// pseudo-terminal cannot see its reader, so a rig with one starts at once.
    FirstConnect,
}

/// Counts per unit of the virtual Net F/T (ATI's usual 10⁶ per N and per N·m).
pub const NETFT_CPF: u32 = 1_000_000;
pub const NETFT_CPT: u32 = 1_000_000;
/// Counts per unit of the virtual F/T controller: 1 mN and 0.05 mN·m, fine
/// enough not to bias means (see [`super::loadcell`] on double quantisation).
pub const ATI_ASCII_CPF: u32 = 1_000;
pub const ATI_ASCII_CPT: u32 = 20_000;
/// Nominal baud rate named in serial URIs (a pty ignores it).
pub const SERIAL_BAUD: u32 = 921_600;
/// Samples per gauge frame (10 ms at 10 kHz).
pub const FRAME_SAMPLES: u64 = 100;
/// Records per datagram in Net F/T buffered mode.
pub const NETFT_BUFFERED_RECORDS: u64 = 40;
/// Host-time tick of the servers.
const TICK: Duration = Duration::from_millis(2);

/// Everything about one simulated run.
#[derive(Debug, Clone)]
pub struct RigConfig {
    /// Catalogue name of what is on the sting (`sting` for a tare run).
    pub model: String,
    /// Mounting angles, degrees (docs/contracts.md §3).
    pub alpha_deg: f64,
    pub beta_deg: f64,
    /// Model diameter, m; `None` takes the catalogue's.
    pub diameter_m: Option<f64>,
    /// The set-points.
    pub schedule: SimSchedule,
    /// Device seconds per host second.
    pub speed: f64,
    /// Load-cell protocol.
    pub loadcell: LoadcellProtocol,
    /// Tunnel transport.
    pub tunnel: Transport,
    /// Faults of each stream.
    pub loadcell_faults: Faults,
    pub tunnel_faults: Faults,
    /// Seed of all randomness.
    pub seed: u64,
    /// Where to write the synthetic `.cal` named in gauge URIs; `None`: a file in the temp dir.
    pub cal_path: Option<PathBuf>,
    /// The tunnel air.
    pub air: AirModel,
    /// RMS of the turbulence in q (fraction).
    pub turbulence_rms: f64,
    /// Tunnel turbulence factor (thesis eq. 3.3; NCSU 1.2515).
    pub turbulence_factor: f64,
    /// When device time starts.
    pub clock: ClockStart,
    /// Send `*HH` checksums on tunnel lines.
    pub tunnel_checksums: bool,
}

impl Default for RigConfig {
    fn default() -> RigConfig {
        RigConfig {
            model: "sphere".into(),
            alpha_deg: 0.0,
            beta_deg: 0.0,
            diameter_m: None,
            schedule: SimSchedule::default_thesis(),
            speed: 1.0,
            loadcell: LoadcellProtocol::GaugeFrames,
            tunnel: Transport::Tcp,
            loadcell_faults: Faults::none(),
            tunnel_faults: Faults::none(),
            seed: 1,
            cal_path: None,
            air: AirModel::default(),
            turbulence_rms: 0.004,
            turbulence_factor: crate::config::TunnelConfig::ncsu().turbulence_factor,
            clock: ClockStart::Immediate,
            tunnel_checksums: true,
        }
    }
}

impl RigConfig {
    /// The model diameter: the configured one or the catalogue's.
    pub fn resolved_diameter_m(&self) -> anyhow::Result<f64> {
        if let Some(d) = self.diameter_m {
            return Ok(d);
        }
        let cat = crate::config::ModelCatalogue::builtin();
        Ok(cat
            .get(&self.model)
            .with_context(|| format!("model {:?} is not in the catalogue", self.model))?
            .diameter_m)
    }
}

/// The device clock shared by the servers.
#[derive(Debug)]
struct Clock {
    anchor: OnceLock<Instant>,
    speed: f64,
}

impl Clock {
    fn anchor_now(&self) {
        let _ = self.anchor.set(Instant::now());
    }
    /// Device seconds since the anchor (0 before it).
    fn device_s(&self) -> f64 {
        self.anchor.get().map_or(0.0, |a| a.elapsed().as_secs_f64() * self.speed)
    }
    /// The first sequence number not yet due at `rate`.
    fn seq_due(&self, rate: f64) -> u64 {
        (self.device_s() * rate).floor() as u64
    }
}

/// What every server shares.
struct Shared {
    clock: Clock,
    shutdown: watch::Receiver<bool>,
    stop_flag: Arc<AtomicBool>,
}

/// A snapshot of what the rig did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RigReport {
    pub loadcell: FaultCounts,
    pub tunnel: FaultCounts,
}

/// A running rig. Dropping it shuts it down.
pub struct RigHandle {
    /// `--loadcell` URI for `wtdaq acquire` (docs/contracts.md §2.5).
    pub loadcell_uri: String,
    /// `--tunnel` URI for `wtdaq acquire`.
    pub tunnel_uri: String,
    /// Device time of the whole schedule, s.
    pub duration_s: f64,
    /// Model diameter used, m.
    pub diameter_m: f64,
    /// The synthetic calibration file (gauge protocols).
    pub cal_path: Option<PathBuf>,
    /// The load-cell socket (TCP server or Net F/T UDP port); `None` on a pty.
    pub loadcell_addr: Option<SocketAddr>,
    /// The Net F/T READCALINFO TCP port.
    pub netft_calinfo_addr: Option<SocketAddr>,
    /// The tunnel TCP server; `None` on a pty.
    pub tunnel_addr: Option<SocketAddr>,
    loadcell_tally: Arc<FaultTally>,
    tunnel_tally: Arc<FaultTally>,
    shared: Arc<Shared>,
    finished: Arc<AtomicBool>,
    stop_tx: watch::Sender<bool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl RigHandle {
    /// Counts of the load-cell stream so far.
    pub fn loadcell_counts(&self) -> FaultCounts {
        self.loadcell_tally.counts()
    }
    /// Counts of the tunnel stream so far.
    pub fn tunnel_counts(&self) -> FaultCounts {
        self.tunnel_tally.counts()
    }
    /// Both counts.
    pub fn report(&self) -> RigReport {
        RigReport { loadcell: self.loadcell_counts(), tunnel: self.tunnel_counts() }
    }
    /// Device time now, s.
    pub fn device_time_s(&self) -> f64 {
        self.shared.clock.device_s()
    }
    /// Whether every stream has reached the end of the schedule.
    pub fn is_finished(&self) -> bool {
        self.finished.load(Ordering::Acquire)
    }
    /// Wait until the schedule has run out (or `timeout`); true if it finished.
    pub fn wait_timeout(&self, timeout: Duration) -> bool {
        let until = Instant::now() + timeout;
        while !self.is_finished() {
            if Instant::now() >= until {
                return false;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        true
    }
    /// Stop the servers and return the counts.
    pub fn shutdown(mut self) -> RigReport {
        self.stop();
        self.report()
    }
    fn stop(&mut self) {
        let _ = self.stop_tx.send(true);
        self.shared.stop_flag.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for RigHandle {
    fn drop(&mut self) {
        self.stop();
    }
}

/// The virtual rig.
pub struct Rig;

impl Rig {
    /// Build the physics, start the servers, return their URIs.
    pub fn start(cfg: RigConfig) -> anyhow::Result<RigHandle> {
        cfg.schedule.validate().map_err(|e| anyhow::anyhow!("schedule: {e}"))?;
        cfg.loadcell_faults.validate().map_err(|e| anyhow::anyhow!("load-cell faults: {e}"))?;
        cfg.tunnel_faults.validate().map_err(|e| anyhow::anyhow!("tunnel faults: {e}"))?;
        if !(cfg.speed.is_finite() && cfg.speed > 0.0) {
            bail!("speed {} must be a positive number", cfg.speed);
        }
        if crate::sim::truth::coefficients(&cfg.model, 1e5).is_none() && cfg.model != "sting" {
            bail!(
                "model {:?} has no simulated aerodynamics; choose one of {:?}",
                cfg.model,
                crate::sim::truth::MODELS
            );
        }
        for (n, a) in [("alpha", cfg.alpha_deg), ("beta", cfg.beta_deg)] {
            if !a.is_finite() {
                bail!("{n} must be a finite angle in degrees");
            }
        }
        let d = cfg.resolved_diameter_m()?;
        let tm = TunnelModel::new(&cfg.schedule, cfg.air, cfg.turbulence_rms, cfg.seed);
        let lc =
            LoadcellModel::new(&cfg.model, d, cfg.alpha_deg, cfg.beta_deg, cfg.turbulence_factor, cfg.seed);
        let duration_s = tm.duration_s();

        let cal_path = match cfg.loadcell {
            LoadcellProtocol::GaugeFrames | LoadcellProtocol::GaugeText => {
                let p = cfg.cal_path.clone().unwrap_or_else(|| {
                    std::env::temp_dir().join(format!("wtdaq-sim-{}-{}.cal", std::process::id(), cfg.seed))
                });
                super::calfile::write_sim_cal(&p).with_context(|| format!("writing {}", p.display()))?;
                Some(p)
            }
            _ => None,
        };

        let (stop_tx, stop_rx) = watch::channel(false);
        let shared = Arc::new(Shared {
            clock: Clock { anchor: OnceLock::new(), speed: cfg.speed },
            shutdown: stop_rx,
            stop_flag: Arc::new(AtomicBool::new(false)),
        });
        let loadcell_tally = Arc::new(FaultTally::default());
        let tunnel_tally = Arc::new(FaultTally::default());
        let finished = Arc::new(AtomicBool::new(false));

        let (addr_tx, addr_rx) = std::sync::mpsc::channel::<anyhow::Result<Endpoints>>();
        let thread = {
            let (shared, lt, tt, fin) =
                (shared.clone(), loadcell_tally.clone(), tunnel_tally.clone(), finished.clone());
            let cfg = cfg.clone();
            std::thread::Builder::new().name("wtdaq-sim".into()).spawn(move || {
                let rt = match tokio::runtime::Builder::new_current_thread().enable_all().build() {
                    Ok(rt) => rt,
                    Err(e) => {
                        let _ = addr_tx.send(Err(e.into()));
                        return;
                    }
                };
                rt.block_on(run_rig(cfg, tm, lc, shared, lt, tt, fin, addr_tx));
            })?
        };
        let ep = addr_rx.recv().context("the simulator thread ended before it bound its sockets")??;
        if cfg.clock == ClockStart::Immediate {
            shared.clock.anchor_now();
        }
        let cal_q = cal_path.as_ref().map(|p| p.display().to_string()).unwrap_or_default();
        let loadcell_uri = match (cfg.loadcell, &ep.loadcell) {
            (LoadcellProtocol::NetFt, Endpoint::Socket(a)) => {
                // Buffered mode: one datagram per 40 records, as ATI advises above
                // a few kHz (and the only way to keep up at --speed above ~10).
                format!(
                    "netft://{a}?mode=buffered&cpf={NETFT_CPF}&cpt={NETFT_CPT}&force_unit=N&torque_unit=Nm"
                )
            }
            (LoadcellProtocol::GaugeFrames, Endpoint::Socket(a)) => {
                format!("tcp://{a}?format=gauge-frames&cal={cal_q}")
            }
            (LoadcellProtocol::GaugeText, Endpoint::Socket(a)) => {
                format!("tcp://{a}?format=gauge-text&cal={cal_q}")
            }
            (LoadcellProtocol::AtiAscii, Endpoint::Pty(p)) => format!(
                "serial://{p}?baud={SERIAL_BAUD}&format=ati-ascii&cpf={ATI_ASCII_CPF}&cpt={ATI_ASCII_CPT}&force_unit=N&torque_unit=Nm"
            ),
            _ => unreachable!("endpoints are made to match the protocol"),
        };
        let tunnel_uri = match &ep.tunnel {
            Endpoint::Socket(a) => format!("tcp://{a}?format=tunnel-text"),
            Endpoint::Pty(p) => format!("serial://{p}?baud={SERIAL_BAUD}&format=tunnel-text"),
        };
        Ok(RigHandle {
            loadcell_uri,
            tunnel_uri,
            duration_s,
            diameter_m: d,
            cal_path,
            loadcell_addr: ep.loadcell.socket(),
            netft_calinfo_addr: ep.calinfo,
            tunnel_addr: ep.tunnel.socket(),
            loadcell_tally,
            tunnel_tally,
            shared,
            finished,
            stop_tx,
            thread: Some(thread),
        })
    }
}

enum Endpoint {
    Socket(SocketAddr),
    Pty(String),
}

impl Endpoint {
    fn socket(&self) -> Option<SocketAddr> {
        match self {
            Endpoint::Socket(a) => Some(*a),
            Endpoint::Pty(_) => None,
        }
    }
}

struct Endpoints {
    loadcell: Endpoint,
    calinfo: Option<SocketAddr>,
    tunnel: Endpoint,
}

/// Produces the bytes of samples `from..to` of one stream.
trait Source: Send {
    fn rate_hz(&self) -> f64;
    /// Unit size in samples (frames and datagrams pack several).
    fn unit(&self) -> u64 {
        1
    }
    /// Append the encoding of samples `from..to` (one unit) with its fate applied.
    fn encode(&mut self, from: u64, to: u64, fate: Fate, out: &mut Vec<u8>);
}

struct TunnelSource {
    model: TunnelModel,
    noise: TunnelNoise,
    rng: Rng,
    checksum: bool,
}

impl Source for TunnelSource {
    fn rate_hz(&self) -> f64 {
        TUNNEL_RATE_HZ
    }
    fn encode(&mut self, from: u64, _to: u64, fate: Fate, out: &mut Vec<u8>) {
        let st = self.model.state(from as f64 / TUNNEL_RATE_HZ);
        let ch = tunnel::report(&st, self.model.air.p_pa, &self.noise, &mut self.rng);
        if fate == Fate::Drop {
            return;
        }
        let line = tunnel_text::encode_line(from, &ch, tunnel_text::Digits::Fixed, self.checksum, "\n");
        let line = match fate {
            Fate::Corrupt if self.checksum => wire::corrupt_digit(&line),
            Fate::Corrupt => wire::garble_line(&line),
            _ => line,
        };
        out.extend_from_slice(line.as_bytes());
    }
}

#[derive(Clone, Copy, PartialEq)]
enum LcFormat {
    Frames,
    Text,
    Ascii,
}

struct GaugeSource {
    lcgen: LoadcellGen,
    format: LcFormat,
    buf: Vec<f32>,
}

impl Source for GaugeSource {
    fn rate_hz(&self) -> f64 {
        LOADCELL_RATE_HZ
    }
    fn unit(&self) -> u64 {
        if self.format == LcFormat::Frames { FRAME_SAMPLES } else { 1 }
    }
    fn encode(&mut self, from: u64, to: u64, fate: Fate, out: &mut Vec<u8>) {
        match self.format {
            LcFormat::Frames => {
                self.buf.clear();
                for s in from..to {
                    let o = self.lcgen.sample(s);
                    self.buf.extend(o.gauges_v.iter().map(|&v| v as f32));
                }
                if fate == Fate::Drop {
                    return;
                }
                let mut f = gauge::encode_frame(from as u32, 6, &self.buf);
                if fate == Fate::Corrupt {
                    wire::corrupt_frame(&mut f);
                }
                out.extend_from_slice(&f);
            }
            LcFormat::Text | LcFormat::Ascii => {
                let o = self.lcgen.sample(from);
                if fate == Fate::Drop {
                    return;
                }
                let line = if self.format == LcFormat::Text {
                    gauge::format_text_line(from, &o.gauges_v, None)
                } else {
                    let ft = self.lcgen.reported_ft(&o.gauges_v);
                    let counts = wire::to_counts(&ft, ATI_ASCII_CPF as f64, ATI_ASCII_CPT as f64);
                    ati_ascii::format_line(&ati_ascii::AsciiRecord { status: 0, counts })
                };
                let line = if fate == Fate::Corrupt { wire::garble_line(&line) } else { line };
                out.extend_from_slice(line.as_bytes());
            }
        }
    }
}

/// Walks a stream through device time: which samples are due, the
/// disconnect fault, the end of the schedule.
struct Pacer {
    next: u64,
    end: u64,
    rate: f64,
    unit: u64,
    max_chunk: u64,
    disconnect_seq: Option<u64>,
    offline_s: f64,
}

impl Pacer {
    fn new(rate: f64, unit: u64, duration_s: f64, faults: &Faults, speed: f64) -> Pacer {
        Pacer {
            next: 0,
            end: (duration_s * rate).ceil() as u64,
            rate,
            unit,
            // 20 ms of wall time a write, bounded so a huge speed cannot make huge buffers.
            max_chunk: ((rate * speed * 0.02) as u64).clamp(unit * 4, 50_000),
            disconnect_seq: faults.disconnect_at_s.map(|t| (t * rate) as u64),
            offline_s: faults.disconnect_for_s,
        }
    }

    /// Samples due now, cut at the disconnect and whole units (the last unit of
    /// the schedule may be short).
    fn due(&self, clock: &Clock) -> std::ops::Range<u64> {
        let mut to = clock.seq_due(self.rate).min(self.end).min(self.next + self.max_chunk);
        if let Some(d) = self.disconnect_seq
            && self.next < d
        {
            to = to.min(d);
        }
        if to < self.end && self.disconnect_seq != Some(to) {
            let whole = (to - self.next) / self.unit * self.unit;
            to = self.next + whole;
        }
        self.next..to.max(self.next)
    }

    /// True when the disconnect is due (all samples before it sent).
    fn disconnect_now(&self) -> bool {
        self.disconnect_seq == Some(self.next)
    }

    fn done(&self) -> bool {
        self.next >= self.end
    }
}

/// Encode `range` in units with their fates.
fn produce(
    src: &mut dyn Source,
    inj: &mut Injector,
    tally: &FaultTally,
    range: std::ops::Range<u64>,
    out: &mut Vec<u8>,
) {
    let unit = src.unit();
    let mut s = range.start;
    while s < range.end {
        let e = (s + unit).min(range.end);
        let fate = inj.fate(e - s, tally);
        src.encode(s, e, fate, out);
        s = e;
    }
}

#[allow(clippy::too_many_arguments)]
async fn run_rig(
    cfg: RigConfig,
    tm: TunnelModel,
    lc: LoadcellModel,
    shared: Arc<Shared>,
    lt: Arc<FaultTally>,
    tt: Arc<FaultTally>,
    finished: Arc<AtomicBool>,
    addr_tx: std::sync::mpsc::Sender<anyhow::Result<Endpoints>>,
) {
    let duration_s = tm.duration_s();
    let tunnel_src = TunnelSource {
        model: tm.clone(),
        noise: TunnelNoise::default(),
        rng: Rng::derive(cfg.seed, 0x7475_6e6e),
        checksum: cfg.tunnel_checksums,
    };
    let lcgen = LoadcellGen::new(lc, tm, cfg.seed);
    let setup = async {
        let mut tasks: Vec<tokio::task::JoinHandle<()>> = Vec::new();
        let mut threads: Vec<std::thread::JoinHandle<()>> = Vec::new();
        let tunnel_inj = Injector::new(cfg.tunnel_faults, cfg.seed ^ 0x7475);
        let lc_inj = Injector::new(cfg.loadcell_faults, cfg.seed ^ 0x6c63);
        let tunnel_ep = match cfg.tunnel {
            Transport::Tcp => {
                let l = TcpListener::bind("127.0.0.1:0").await?;
                let a = l.local_addr()?;
                let p = Pacer::new(TUNNEL_RATE_HZ, 1, duration_s, &cfg.tunnel_faults, cfg.speed);
                tasks.push(tokio::spawn(serve_tcp(
                    l,
                    Box::new(tunnel_src),
                    tunnel_inj,
                    p,
                    shared.clone(),
                    tt.clone(),
                )));
                Endpoint::Socket(a)
            }
            Transport::Pty => {
                let (name, t) = spawn_pty(
                    Box::new(tunnel_src),
                    tunnel_inj,
                    &cfg.tunnel_faults,
                    duration_s,
                    cfg.speed,
                    shared.clone(),
                    tt.clone(),
                )?;
                threads.push(t);
                Endpoint::Pty(name)
            }
        };
        let mut calinfo = None;
        let lc_ep = match cfg.loadcell {
            LoadcellProtocol::GaugeFrames | LoadcellProtocol::GaugeText => {
                let format = if cfg.loadcell == LoadcellProtocol::GaugeFrames {
                    LcFormat::Frames
                } else {
                    LcFormat::Text
                };
                let src = GaugeSource { lcgen, format, buf: Vec::new() };
                let l = TcpListener::bind("127.0.0.1:0").await?;
                let a = l.local_addr()?;
                let p = Pacer::new(LOADCELL_RATE_HZ, src.unit(), duration_s, &cfg.loadcell_faults, cfg.speed);
                tasks.push(tokio::spawn(serve_tcp(l, Box::new(src), lc_inj, p, shared.clone(), lt.clone())));
                Endpoint::Socket(a)
            }
            LoadcellProtocol::AtiAscii => {
                let src = GaugeSource { lcgen, format: LcFormat::Ascii, buf: Vec::new() };
                let (name, t) = spawn_pty(
                    Box::new(src),
                    lc_inj,
                    &cfg.loadcell_faults,
                    duration_s,
                    cfg.speed,
                    shared.clone(),
                    lt.clone(),
                )?;
                threads.push(t);
                Endpoint::Pty(name)
            }
            LoadcellProtocol::NetFt => {
                let u = UdpSocket::bind("127.0.0.1:0").await?;
                let a = u.local_addr()?;
                let c = TcpListener::bind("127.0.0.1:0").await?;
                calinfo = Some(c.local_addr()?);
                tokio::spawn(serve_calinfo(c, shared.shutdown.clone()));
                let p = Pacer::new(LOADCELL_RATE_HZ, 1, duration_s, &cfg.loadcell_faults, cfg.speed);
                tasks.push(tokio::spawn(serve_netft(u, lcgen, lc_inj, p, shared.clone(), lt.clone())));
                Endpoint::Socket(a)
            }
        };
        anyhow::Ok((Endpoints { loadcell: lc_ep, calinfo, tunnel: tunnel_ep }, tasks, threads))
    };
    match setup.await {
        Err(e) => {
            let _ = addr_tx.send(Err(e));
        }
        Ok((ep, tasks, threads)) => {
            let _ = addr_tx.send(Ok(ep));
            for t in tasks {
                let _ = t.await;
            }
            let threads_done = tokio::task::spawn_blocking(move || {
                for t in threads {
                    let _ = t.join();
                }
            });
            let _ = threads_done.await;
            finished.store(true, Ordering::Release);
        }
    }
}

/// Sleep one tick; false if the rig is shutting down.
async fn tick(shutdown: &mut watch::Receiver<bool>) -> bool {
    tokio::select! {
        _ = tokio::time::sleep(TICK) => !*shutdown.borrow(),
        _ = shutdown.changed() => false,
    }
}

/// A byte-stream instrument on TCP: one client at a time; a new client may
/// connect after the previous one left (or was disconnected by a fault).
async fn serve_tcp(
    listener: TcpListener,
    mut src: Box<dyn Source>,
    mut inj: Injector,
    mut pacer: Pacer,
    shared: Arc<Shared>,
    tally: Arc<FaultTally>,
) {
    let mut shutdown = shared.shutdown.clone();
    let mut offline_from: Option<u64> = None;
    let mut out = Vec::new();
    'accept: loop {
        // Wait for a client, but not past the end of the schedule.
        let end_s = pacer.end as f64 / pacer.rate;
        let mut sock = loop {
            tokio::select! {
                r = listener.accept() => match r { Ok((s, _)) => break s, Err(_) => continue },
                _ = tokio::time::sleep(Duration::from_millis(20)) => {
                    if shared.clock.anchor.get().is_some() && shared.clock.device_s() >= end_s {
                        return;
                    }
                }
                _ = shutdown.changed() => return,
            }
        };
        let _ = sock.set_nodelay(true);
        shared.clock.anchor_now();
        FaultTally::add(&tally.connections, 1);
        let due = shared.clock.seq_due(pacer.rate).min(pacer.end);
        let start = due.max(pacer.next);
        if let Some(from) = offline_from.take() {
            FaultTally::add(&tally.samples_lost_offline, start.saturating_sub(from));
        }
        pacer.next = start;
        loop {
            if pacer.done() {
                let _ = sock.shutdown().await;
                return;
            }
            if pacer.disconnect_now() {
                pacer.disconnect_seq = None;
                FaultTally::add(&tally.disconnects, 1);
                drop(sock);
                offline_from = Some(pacer.next);
                // Stay away for the fault's duration of device time.
                let back = pacer.next as f64 / pacer.rate + pacer.offline_s;
                while shared.clock.device_s() < back {
                    if !tick(&mut shutdown).await {
                        return;
                    }
                }
                continue 'accept;
            }
            let r = pacer.due(&shared.clock);
            if r.is_empty() {
                if !tick(&mut shutdown).await {
                    return;
                }
                continue;
            }
            out.clear();
            produce(src.as_mut(), &mut inj, &tally, r.clone(), &mut out);
            pacer.next = r.end;
            let w = tokio::select! {
                w = sock.write_all(&out) => w,
                _ = shutdown.changed() => return,
            };
            if w.is_err() {
                // The client left; wait for the next.
                offline_from = Some(pacer.next);
                continue 'accept;
            }
        }
    }
}

/// A serial instrument on a pseudo-terminal, served from a thread of its own
/// (pty writes block). Returns the slave's path for `serial://` URIs.
#[allow(clippy::too_many_arguments)]
fn spawn_pty(
    mut src: Box<dyn Source>,
    mut inj: Injector,
    faults: &Faults,
    duration_s: f64,
    speed: f64,
    shared: Arc<Shared>,
    tally: Arc<FaultTally>,
) -> anyhow::Result<(String, std::thread::JoinHandle<()>)> {
    use std::io::Write;
    let (mut master, slave) = serialport::TTYPort::pair().context("opening a pseudo-terminal pair")?;
    let name = serialport::SerialPort::name(&slave).context("the pseudo-terminal has no name")?;
    serialport::SerialPort::set_timeout(&mut master, Duration::from_millis(20))?;
    let mut pacer = Pacer::new(src.rate_hz(), src.unit(), duration_s, faults, speed);
    let t = std::thread::Builder::new().name("wtdaq-sim-pty".into()).spawn(move || {
        let _slave = slave; // held open so the master stays writable before a reader comes
        // A pty cannot tell when a reader opens it: its clock starts now.
        shared.clock.anchor_now();
        let stopped = || shared.stop_flag.load(Ordering::Acquire);
        let mut out = Vec::new();
        FaultTally::add(&tally.connections, 1);
        while !stopped() && !pacer.done() {
            if pacer.disconnect_now() {
                // A serial line cannot hang up: the instrument falls silent.
                pacer.disconnect_seq = None;
                FaultTally::add(&tally.disconnects, 1);
                let from = pacer.next;
                let back = pacer.next as f64 / pacer.rate + pacer.offline_s;
                while shared.clock.device_s() < back && !stopped() {
                    std::thread::sleep(TICK);
                }
                pacer.next = shared.clock.seq_due(pacer.rate).min(pacer.end).max(from);
                FaultTally::add(&tally.samples_lost_offline, pacer.next - from);
                continue;
            }
            let r = pacer.due(&shared.clock);
            if r.is_empty() {
                std::thread::sleep(TICK);
                continue;
            }
            out.clear();
            produce(src.as_mut(), &mut inj, &tally, r.clone(), &mut out);
            pacer.next = r.end;
            // Nobody reading: the line's buffer fills and the bytes are lost,
            // as on a real serial line with no listener.
            let _ = master.write_all(&out);
        }
        // Let a reader drain what is buffered before the pty closes.
        let until = Instant::now() + Duration::from_millis(500);
        while !stopped() && Instant::now() < until {
            std::thread::sleep(TICK);
        }
    })?;
    Ok((name, t))
}

/// READCALINFO on the Net F/T's TCP port: a 20-byte request whose first byte
/// is 1 gets the 24-byte reply (docs/contracts.md §2.1).
async fn serve_calinfo(listener: TcpListener, mut shutdown: watch::Receiver<bool>) {
    loop {
        let mut sock = tokio::select! {
            r = listener.accept() => match r { Ok((s, _)) => s, Err(_) => continue },
            _ = shutdown.changed() => return,
        };
        tokio::spawn(async move {
            let mut req = [0u8; 20];
            while sock.read_exact(&mut req).await.is_ok() {
                if req[0] != 1 {
                    break;
                }
                let reply = encode_calinfo(&CalInfo {
                    counts: CountsPerUnit {
                        cpf: NETFT_CPF as f64,
                        cpt: NETFT_CPT as f64,
                        force_unit: crate::units::ForceUnit::N,
                        torque_unit: crate::units::TorqueUnit::Nm,
                    },
                    scale: [1; 6],
                });
                if sock.write_all(&reply).await.is_err() {
                    break;
                }
            }
        });
    }
}

/// The Net F/T's RDT server: streams to the client of the last start request.
async fn serve_netft(
    sock: UdpSocket,
    mut lcgen: LoadcellGen,
    mut inj: Injector,
    mut pacer: Pacer,
    shared: Arc<Shared>,
    tally: Arc<FaultTally>,
) {
    let mut shutdown = shared.shutdown.clone();
    let mut client: Option<(SocketAddr, u64, Option<u64>)> = None; // (addr, records per datagram, remaining)
    let mut rdt_seq: u32 = 0;
    let mut offline_until: Option<f64> = None;
    let mut buf = [0u8; 64];
    let mut out = Vec::new();
    loop {
        tokio::select! {
            r = sock.recv_from(&mut buf) => {
                let Ok((n, from)) = r else { continue };
                let request = decode_request(&buf[..n]).ok();
                match request.and_then(|(code, count)| Some((Command::from_code(code)?, count))) {
                    Some((Command::Stop, _)) => client = None,
                    Some((cmd @ (Command::RealTime | Command::Buffered), count)) => {
                        shared.clock.anchor_now();
                        FaultTally::add(&tally.connections, 1);
                        let per = if cmd == Command::Buffered { NETFT_BUFFERED_RECORDS } else { 1 };
                        client = Some((from, per, (count > 0).then_some(count as u64)));
                        pacer.next = pacer.next.max(shared.clock.seq_due(pacer.rate).min(pacer.end));
                        rdt_seq = 0;
                    }
                    Some((Command::SetBias, _)) => {
                        // The sensor biases on its filtered reading: the mean of
                        // the next 100 samples (10 ms).
                        let at = pacer.next.max(shared.clock.seq_due(pacer.rate));
                        let mut g = [0.0; 6];
                        for k in 0..100 {
                            let o = lcgen.sample(at + k);
                            for i in 0..6 {
                                g[i] += o.gauges_v[i] / 100.0;
                            }
                        }
                        lcgen.set_bias(&g);
                    }
                    _ => {}
                }
                continue;
            }
            _ = tokio::time::sleep(TICK) => {}
            _ = shutdown.changed() => return,
        }
        if pacer.done() {
            return;
        }
        let Some((addr, per, remaining)) = client else {
            // Not streaming: the sensor keeps sampling, nobody hears it.
            pacer.next = pacer.next.max(shared.clock.seq_due(pacer.rate).min(pacer.end));
            continue;
        };
        if let Some(until) = offline_until {
            if shared.clock.device_s() < until {
                continue;
            }
            offline_until = None;
            let from = pacer.next;
            pacer.next = shared.clock.seq_due(pacer.rate).min(pacer.end).max(from);
            FaultTally::add(&tally.samples_lost_offline, pacer.next - from);
        }
        if pacer.disconnect_now() {
            pacer.disconnect_seq = None;
            FaultTally::add(&tally.disconnects, 1);
            offline_until = Some(pacer.next as f64 / pacer.rate + pacer.offline_s);
            continue;
        }
        let r = pacer.due(&shared.clock);
        let r = match remaining {
            Some(rem) => r.start..r.end.min(r.start + rem),
            None => r,
        };
        let mut s = r.start;
        while s < r.end {
            let e = (s + per).min(r.end);
            let fate = inj.fate(e - s, &tally);
            out.clear();
            for q in s..e {
                let o = lcgen.sample(q);
                let ft = lcgen.reported_ft(&o.gauges_v);
                let counts = wire::to_counts(&ft, NETFT_CPF as f64, NETFT_CPT as f64);
                rdt_seq = rdt_seq.wrapping_add(1);
                out.extend_from_slice(
                    &RdtRecord { rdt_sequence: rdt_seq, ft_sequence: q as u32, status: 0, counts }.encode(),
                );
            }
            match fate {
                Fate::Drop => {}
                Fate::Corrupt => {
                    let _ = sock.send_to(&out[..out.len() - 5], addr).await;
                }
                Fate::Send => {
                    let _ = sock.send_to(&out, addr).await;
                }
            }
            s = e;
        }
        pacer.next = r.end;
        if let Some((_, _, Some(rem))) = client.as_mut() {
            *rem -= r.end - r.start;
            if *rem == 0 {
                client = None;
            }
        }
    }
}
