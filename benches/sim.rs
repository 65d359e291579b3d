//! Virtual rig benchmark: how fast `wtdaq sim` can go. Each load-cell
//! protocol runs 10 s of device time (2 s wind-off, a 1 s transition, a
//! 300 Pa hold of 4 s, back down, 2 s wind-off) at ×10, ×20, ×40 and ×80,
//! with clients that only count bytes, and the achieved speed-up and the CPU
//! seconds used are printed.
//!
//! Why a benchmark and not a test: speed depends on the machine and on who
//! else is using it, so it is measured on demand (`cargo bench --bench sim`)
//! and the figures go in docs/sim.md, never asserted.

use std::time::{Duration, Instant};

use tokio::io::AsyncReadExt;
use tokio::net::{TcpStream, UdpSocket};

use wtdaq::sim::{ClockStart, LoadcellProtocol, Rig, RigConfig, SimSchedule};

/// Device seconds of the schedule below.
const DEVICE_S: f64 = 10.0;
/// How long the Net F/T client waits for one more datagram before it stops, s.
const UDP_QUIET_S: f64 = 0.3;

/// The rig for one protocol at one speed.
fn cfg(loadcell: LoadcellProtocol, speed: f64) -> std::io::Result<RigConfig> {
    let cal = tempfile::NamedTempFile::new()?.into_temp_path().keep().map_err(|e| e.error)?;
    Ok(RigConfig {
        schedule: SimSchedule { wind_off_s: 2.0, transition_s: 1.0, setpoints: vec![(300.0, 4.0)] },
        speed,
        loadcell,
        clock: ClockStart::FirstConnect,
        cal_path: Some(cal),
        ..RigConfig::default()
    })
}

/// Read a TCP stream to its end (at most 30 s); the number of bytes.
async fn count_tcp(addr: std::net::SocketAddr) -> std::io::Result<usize> {
    let mut s = TcpStream::connect(addr).await?;
    let mut buf = Vec::new();
    tokio::time::timeout(Duration::from_secs(30), s.read_to_end(&mut buf)).await??;
    Ok(buf.len())
}

/// Send a Net F/T server the RDT request the loopback tests send (header
/// 0x1234, command 3) and count bytes until it has been quiet for `UDP_QUIET_S`.
async fn count_netft(addr: std::net::SocketAddr) -> std::io::Result<usize> {
    let u = UdpSocket::bind("127.0.0.1:0").await?;
    u.connect(addr).await?;
    let mut req = [0u8; 8];
    req[0..2].copy_from_slice(&0x1234u16.to_be_bytes());
    req[2..4].copy_from_slice(&3u16.to_be_bytes());
    u.send(&req).await?;
    let mut buf = vec![0u8; 65536];
    let mut n = 0;
    while let Ok(Ok(k)) = tokio::time::timeout(Duration::from_secs_f64(UDP_QUIET_S), u.recv(&mut buf)).await {
        n += k;
    }
    Ok(n)
}

/// CPU seconds (user + system) used by this process so far.
fn cpu_s() -> f64 {
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: getrusage fills the struct we pass; RUSAGE_SELF is always valid.
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    tv(u.ru_utime) + tv(u.ru_stime)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    if std::env::args().any(|a| a == "--list") {
        return Ok(());
    }
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build()?;
    for proto in [LoadcellProtocol::GaugeFrames, LoadcellProtocol::GaugeText, LoadcellProtocol::NetFt] {
        for speed in [10.0, 20.0, 40.0, 80.0] {
            let rig = Rig::start(cfg(proto, speed)?)?;
            let (lc_addr, tun_addr) = match (rig.loadcell_addr, rig.tunnel_addr) {
                (Some(l), Some(t)) => (l, t),
                _ => return Err("the rig did not report its addresses".into()),
            };
            let t0 = Instant::now();
            let cpu0 = cpu_s();
            let (lc_bytes, tun_bytes) = rt.block_on(async {
                let tun = tokio::spawn(count_tcp(tun_addr));
                let lc = if proto == LoadcellProtocol::NetFt {
                    count_netft(lc_addr).await
                } else {
                    count_tcp(lc_addr).await
                };
                let tun = tun.await.map_err(std::io::Error::other)?;
                Ok::<_, std::io::Error>((lc?, tun?))
            })?;
            let quiet = if proto == LoadcellProtocol::NetFt { UDP_QUIET_S } else { 0.0 };
            let wall = t0.elapsed().as_secs_f64() - quiet;
            let cpu = cpu_s() - cpu0;
            let r = rig.shutdown();
            println!(
                "{proto:?} speed {speed}: {DEVICE_S} s device in {wall:.3} s wall = x{:.1}, {cpu:.3} CPU s (rig + counting client); load cell {} samples ({:.2} MB), tunnel {} lines ({:.2} MB)",
                DEVICE_S / wall,
                r.loadcell.samples_sent,
                lc_bytes as f64 / 1e6,
                r.tunnel.samples_sent,
                tun_bytes as f64 / 1e6
            );
        }
    }
    Ok(())
}
