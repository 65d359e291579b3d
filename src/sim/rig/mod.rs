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
//! and sends them. Device time never runs more than a small slack ahead of
//! the slowest stream serving a client (`clock.rs`): a stream held back by
//! a slow reader, or slow to make its samples, holds the others back too, so
//! the rig paces itself to what its clients take and loses nothing for being
//! late. At the end of the schedule the TCP servers close their
//! connections (the client sees end-of-stream) and the UDP and serial
//! instruments fall silent.

mod clock;
mod error;
mod netft;
mod source;
mod stream;

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use tokio::net::{TcpListener, UdpSocket};
use tokio::sync::watch;

use self::clock::{Clock, LOADCELL_LANE, Lane, Pacer, TUNNEL_LANE};
pub use self::error::RigError;
use self::error::io;
use self::netft::{NetFtServer, serve_calinfo};
use self::source::{GaugeSource, LcFormat, Source, TunnelSource};
use self::stream::{Stream, serve_tcp, spawn_pty};
use super::faults::{FaultCounts, FaultTally, Faults, Injector};
use super::loadcell::{LOADCELL_RATE_HZ, LoadcellGen, LoadcellModel};
use super::rng::Rng;
use super::tunnel::{AirModel, SimSchedule, TUNNEL_RATE_HZ, TunnelModel, TunnelNoise};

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

/// A name that is none of the choices of a rig setting.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} {given:?}: expected {expected}")]
pub struct UnknownChoice {
    /// The setting (`load-cell protocol`, `transport`).
    pub what: &'static str,
    /// The name as given.
    pub given: String,
    /// The names accepted.
    pub expected: &'static str,
}

impl std::str::FromStr for LoadcellProtocol {
    type Err = UnknownChoice;
    fn from_str(s: &str) -> Result<Self, UnknownChoice> {
        match s {
            "netft" => Ok(Self::NetFt),
            "gauge-frames" => Ok(Self::GaugeFrames),
            "gauge-text" => Ok(Self::GaugeText),
            "ati-ascii" => Ok(Self::AtiAscii),
            _ => Err(UnknownChoice {
                what: "load-cell protocol",
                given: s.to_owned(),
                expected: "netft, gauge-frames, gauge-text or ati-ascii",
            }),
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
    type Err = UnknownChoice;
    fn from_str(s: &str) -> Result<Self, UnknownChoice> {
        match s {
            "tcp" => Ok(Self::Tcp),
            "pty" | "serial" => Ok(Self::Pty),
            _ => Err(UnknownChoice { what: "transport", given: s.to_owned(), expected: "tcp or pty" }),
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
pub(super) const NETFT_CPF: u32 = 1_000_000;
pub(super) const NETFT_CPT: u32 = 1_000_000;
/// Counts per unit of the virtual F/T controller: 1 mN and 0.05 mN·m, fine
/// enough not to bias means (see [`super::loadcell`] on double quantisation).
pub(super) const ATI_ASCII_CPF: u32 = 1_000;
pub(super) const ATI_ASCII_CPT: u32 = 20_000;
/// Nominal baud rate named in serial URIs (a pty ignores it).
pub(super) const SERIAL_BAUD: u32 = 921_600;
/// Samples per gauge frame (10 ms at 10 kHz).
pub(super) const FRAME_SAMPLES: u64 = 100;
/// Records per datagram in Net F/T buffered mode.
pub(super) const NETFT_BUFFERED_RECORDS: u64 = 40;
/// Host-time tick of the servers.
const TICK: Duration = Duration::from_millis(2);

/// Everything about one simulated run.
#[derive(Debug, Clone)]
pub struct RigConfig {
    /// Catalogue name of what is on the sting (`sting` for a tare run).
    pub model: String,
    /// Mounting angle α (about the tunnel x axis), degrees (docs/contracts.md §3).
    pub alpha_deg: f64,
    /// Mounting angle β (about the tunnel z axis), degrees (docs/contracts.md §3).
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
    /// Faults of the load-cell stream.
    pub loadcell_faults: Faults,
    /// Faults of the tunnel stream.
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
    pub fn resolved_diameter_m(&self) -> Result<f64, RigError> {
        if let Some(d) = self.diameter_m {
            return Ok(d);
        }
        let cat = crate::config::ModelCatalogue::builtin();
        Ok(cat
            .get(&self.model)
            .ok_or_else(|| RigError::UnknownModel { model: self.model.clone() })?
            .diameter_m)
    }
}

/// What every server shares.
struct Shared {
    /// Device time.
    clock: Clock,
    /// Set when the rig shuts down.
    shutdown: watch::Receiver<bool>,
    /// The same, for the pty threads.
    stop_flag: Arc<AtomicBool>,
}

/// A snapshot of what the rig did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RigReport {
    /// What the faults did to the load-cell stream.
    pub loadcell: FaultCounts,
    /// What the faults did to the tunnel stream.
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
    /// Whether every stream has reached the end of the schedule.
    pub fn is_finished(&self) -> bool {
        self.finished.load(Ordering::Acquire)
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
    pub fn start(cfg: RigConfig) -> Result<RigHandle, RigError> {
        check_config(&cfg)?;
        let d = cfg.resolved_diameter_m()?;
        let tm = TunnelModel::new(&cfg.schedule, cfg.air, cfg.turbulence_rms, cfg.seed);
        let lc =
            LoadcellModel::new(&cfg.model, d, cfg.alpha_deg, cfg.beta_deg, cfg.turbulence_factor, cfg.seed);
        let duration_s = tm.duration_s();
        let cal_path = write_cal(&cfg)?;

        let (stop_tx, stop_rx) = watch::channel(false);
        let shared = Arc::new(Shared {
            clock: Clock::new(cfg.speed),
            shutdown: stop_rx,
            stop_flag: Arc::new(AtomicBool::new(false)),
        });
        let loadcell_tally = Arc::new(FaultTally::default());
        let tunnel_tally = Arc::new(FaultTally::default());
        let finished = Arc::new(AtomicBool::new(false));

        let (addr_tx, addr_rx) = std::sync::mpsc::channel::<Result<Endpoints, RigError>>();
        let thread = {
            let task = RigTask {
                cfg: cfg.clone(),
                tm,
                lc,
                shared: shared.clone(),
                lt: loadcell_tally.clone(),
                tt: tunnel_tally.clone(),
                finished: finished.clone(),
            };
            std::thread::Builder::new()
                .name("wtdaq-sim".into())
                .spawn(move || {
                    let rt = match tokio::runtime::Builder::new_current_thread().enable_all().build() {
                        Ok(rt) => rt,
                        Err(e) => {
                            let _ = addr_tx.send(Err(io("start the simulator's runtime")(e)));
                            return;
                        }
                    };
                    rt.block_on(run_rig(task, addr_tx));
                })
                .map_err(io("start the simulator thread"))?
        };
        let ep = addr_rx.recv().map_err(|_| RigError::ThreadEnded)??;
        if cfg.clock == ClockStart::Immediate {
            shared.clock.anchor_now();
        }
        Ok(RigHandle {
            loadcell_uri: loadcell_uri(cfg.loadcell, &ep.loadcell, cal_path.as_ref()),
            tunnel_uri: match &ep.tunnel {
                Endpoint::Socket(a) => format!("tcp://{a}?format=tunnel-text"),
                Endpoint::Pty(p) => format!("serial://{p}?baud={SERIAL_BAUD}&format=tunnel-text"),
            },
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

/// A rig configuration the servers can run: valid schedule and faults, a
/// positive speed, a model with simulated aerodynamics, finite angles.
fn check_config(cfg: &RigConfig) -> Result<(), RigError> {
    cfg.schedule.validate().map_err(RigError::Schedule)?;
    cfg.loadcell_faults.validate().map_err(RigError::LoadcellFaults)?;
    cfg.tunnel_faults.validate().map_err(RigError::TunnelFaults)?;
    if !(cfg.speed.is_finite() && cfg.speed > 0.0) {
        return Err(RigError::Speed { speed: cfg.speed });
    }
    if crate::sim::truth::coefficients(&cfg.model, 1e5).is_none() && cfg.model != "sting" {
        return Err(RigError::NoAerodynamics { model: cfg.model.clone(), known: &crate::sim::truth::MODELS });
    }
    for (name, a) in [("alpha", cfg.alpha_deg), ("beta", cfg.beta_deg)] {
        if !a.is_finite() {
            return Err(RigError::Angle { name });
        }
    }
    Ok(())
}

/// The synthetic calibration the gauge protocols' URIs name, written where
/// asked (or to the temp dir); `None` for protocols that report forces.
fn write_cal(cfg: &RigConfig) -> Result<Option<PathBuf>, RigError> {
    match cfg.loadcell {
        LoadcellProtocol::GaugeFrames | LoadcellProtocol::GaugeText => {
            let p = cfg.cal_path.clone().unwrap_or_else(|| {
                std::env::temp_dir().join(format!("wtdaq-sim-{}-{}.cal", std::process::id(), cfg.seed))
            });
            super::calfile::write_sim_cal(&p)
                .map_err(|source| RigError::WriteCal { path: p.clone(), source })?;
            Ok(Some(p))
        }
        _ => Ok(None),
    }
}

/// The `--loadcell` URI of a protocol served at `ep`.
fn loadcell_uri(protocol: LoadcellProtocol, ep: &Endpoint, cal_path: Option<&PathBuf>) -> String {
    let cal_q = cal_path.map(|p| p.display().to_string()).unwrap_or_default();
    match (protocol, ep) {
        (LoadcellProtocol::NetFt, Endpoint::Socket(a)) => {
            // Buffered mode: one datagram per 40 records, as ATI advises above
            // a few kHz (and the only way to keep up at --speed above ~10).
            format!("netft://{a}?mode=buffered&cpf={NETFT_CPF}&cpt={NETFT_CPT}&force_unit=N&torque_unit=Nm")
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

/// What the rig's thread runs: the configuration, the physics, and what it
/// shares with the handle.
struct RigTask {
    cfg: RigConfig,
    tm: TunnelModel,
    lc: LoadcellModel,
    shared: Arc<Shared>,
    /// The load cell's counts.
    lt: Arc<FaultTally>,
    /// The tunnel's counts.
    tt: Arc<FaultTally>,
    finished: Arc<AtomicBool>,
}

/// The servers' tasks (tokio) and threads (pty), to wait for.
#[derive(Default)]
struct Running {
    tasks: Vec<tokio::task::JoinHandle<()>>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

/// Bind the tunnel's transport and start serving it.
async fn start_tunnel(task: &RigTask, run: &mut Running) -> Result<Endpoint, RigError> {
    let cfg = &task.cfg;
    let src = TunnelSource {
        model: task.tm.clone(),
        noise: TunnelNoise::default(),
        rng: Rng::derive(cfg.seed, 0x7475_6e6e),
        checksum: cfg.tunnel_checksums,
    };
    let stream = Stream {
        src: Box::new(src),
        inj: Injector::new(cfg.tunnel_faults, cfg.seed ^ 0x7475),
        pacer: Pacer::new(
            TUNNEL_LANE,
            TUNNEL_RATE_HZ,
            1,
            task.tm.duration_s(),
            &cfg.tunnel_faults,
            cfg.speed,
        ),
        shared: task.shared.clone(),
        tally: task.tt.clone(),
    };
    Ok(match cfg.tunnel {
        Transport::Tcp => {
            let l = TcpListener::bind("127.0.0.1:0").await.map_err(io("bind the tunnel's TCP socket"))?;
            let a = l.local_addr().map_err(io("bind the tunnel's TCP socket"))?;
            run.tasks.push(tokio::spawn(serve_tcp(l, stream)));
            Endpoint::Socket(a)
        }
        Transport::Pty => {
            let (name, t) = spawn_pty(stream)?;
            run.threads.push(t);
            Endpoint::Pty(name)
        }
    })
}

/// Bind the load cell's transport and start serving it; the Net F/T's
/// READCALINFO port too.
async fn start_loadcell(
    task: &RigTask,
    run: &mut Running,
) -> Result<(Endpoint, Option<SocketAddr>), RigError> {
    let cfg = &task.cfg;
    let duration_s = task.tm.duration_s();
    let lcgen = LoadcellGen::new(task.lc.clone(), task.tm.clone(), cfg.seed);
    let inj = Injector::new(cfg.loadcell_faults, cfg.seed ^ 0x6c63);
    let (shared, tally) = (task.shared.clone(), task.lt.clone());
    let format = match cfg.loadcell {
        LoadcellProtocol::NetFt => {
            let udp = "bind the Net F/T's UDP socket";
            let sock = UdpSocket::bind("127.0.0.1:0").await.map_err(io(udp))?;
            let a = sock.local_addr().map_err(io(udp))?;
            let tcp = "bind the Net F/T's calibration-info TCP socket";
            let c = TcpListener::bind("127.0.0.1:0").await.map_err(io(tcp))?;
            let calinfo = Some(c.local_addr().map_err(io(tcp))?);
            tokio::spawn(serve_calinfo(c, shared.shutdown.clone()));
            let pacer =
                Pacer::new(LOADCELL_LANE, LOADCELL_RATE_HZ, 1, duration_s, &cfg.loadcell_faults, cfg.speed);
            let lane = Lane::new(shared.clone(), LOADCELL_LANE);
            let server = NetFtServer { sock, lcgen, inj, pacer, shared, tally, lane };
            run.tasks.push(tokio::spawn(server.serve()));
            return Ok((Endpoint::Socket(a), calinfo));
        }
        LoadcellProtocol::GaugeFrames => LcFormat::Frames,
        LoadcellProtocol::GaugeText => LcFormat::Text,
        LoadcellProtocol::AtiAscii => LcFormat::Ascii,
    };
    let src = GaugeSource { lcgen, format, buf: Vec::new() };
    let pacer =
        Pacer::new(LOADCELL_LANE, LOADCELL_RATE_HZ, src.unit(), duration_s, &cfg.loadcell_faults, cfg.speed);
    let stream = Stream { src: Box::new(src), inj, pacer, shared, tally };
    if format == LcFormat::Ascii {
        let (name, t) = spawn_pty(stream)?;
        run.threads.push(t);
        return Ok((Endpoint::Pty(name), None));
    }
    let l = TcpListener::bind("127.0.0.1:0").await.map_err(io("bind the load cell's TCP socket"))?;
    let a = l.local_addr().map_err(io("bind the load cell's TCP socket"))?;
    run.tasks.push(tokio::spawn(serve_tcp(l, stream)));
    Ok((Endpoint::Socket(a), None))
}

/// Start every server, send their endpoints to [`Rig::start`], and wait for
/// them to finish (the end of the schedule or a shutdown).
async fn run_rig(task: RigTask, addr_tx: std::sync::mpsc::Sender<Result<Endpoints, RigError>>) {
    let mut run = Running::default();
    let setup = async {
        let tunnel = start_tunnel(&task, &mut run).await?;
        let (loadcell, calinfo) = start_loadcell(&task, &mut run).await?;
        Ok::<_, RigError>(Endpoints { loadcell, calinfo, tunnel })
    };
    match setup.await {
        Err(e) => {
            let _ = addr_tx.send(Err(e));
        }
        Ok(ep) => {
            let _ = addr_tx.send(Ok(ep));
            for t in run.tasks {
                let _ = t.await;
            }
            let threads = run.threads;
            let threads_done = tokio::task::spawn_blocking(move || {
                for t in threads {
                    let _ = t.join();
                }
            });
            let _ = threads_done.await;
            task.finished.store(true, Ordering::Release);
        }
    }
}
