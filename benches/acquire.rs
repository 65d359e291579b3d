//! Acquisition benchmark: sustained loss-free rate over loopback and CPU use
//! at the thesis's rates. Run with `cargo bench --bench acquire`; the figures
//! go in docs/performance-acquire.md.
//!
//! 1. Codec throughput: decoding gauge frames (CRC included) and pushing
//!    them through the pipeline (sequencer, clock, bias, calibration), no I/O.
//! 2. End to end, in process: a TCP gauge bridge paced at R samples/s in
//!    frames of 500, the tunnel at 1 kHz, `acquire()` recording to disk for a
//!    few seconds; R is raised until samples are lost or the recorder falls
//!    behind. Reported: the highest R with no loss.
//! 3. CPU: the real `wtdaq acquire` binary recording 10 kHz gauge frames and
//!    the 1 kHz tunnel for 10 s; user+system CPU over wall time.
//! 4. The same with the live console served and two SSE clients connected
//!    (the rig in its own `wtdaq sim` process): CPU, losses, frames sent.
//! 5. `daqmx:` against the NI-DAQmx stand-in (tests/daqmx_stub): CPU of
//!    10 kHz × 8 channels on one device (six gauges, the tunnel's q and T as
//!    block means), alone and with the live console and two SSE clients, and
//!    the highest rate per channel recorded without loss.
//!    `cargo bench --bench acquire -- daqmx` runs this part alone.

use std::io::Write;
use std::net::TcpListener;
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use wtdaq::acquire::BiasMode;
use wtdaq::acquire::pipeline_parts::Reading;
use wtdaq::acquire::pipeline_parts::RunClock;
use wtdaq::acquire::pipeline_parts::StreamStats;
use wtdaq::acquire::pipeline_parts::{GaugeCal, Pipeline, StreamCfg, StreamKind};
use wtdaq::acquire::{AcquireConfig, acquire};
use wtdaq::calibration::Calibration;
use wtdaq::protocol::gauge::{self, FrameDecoder, GaugeReading};
use wtdaq::protocol::tunnel_text::{TunnelLine, format_line};
use wtdaq::record::{RunKind, RunMeta};

const CAL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/ati/synthetic-gamma-si-65-5.cal");

fn frames(first: u64, n_frames: usize, per: usize) -> Vec<u8> {
    let mut out = Vec::new();
    for f in 0..n_frames {
        let s0 = first + (f * per) as u64;
        let v: Vec<f32> = (0..per * 6).map(|i| 0.1 + ((s0 as usize * 6 + i) % 1000) as f32 * 1e-4).collect();
        out.extend(gauge::encode_frame(s0 as u32, 6, &v));
    }
    out
}

fn codec() {
    let bytes = frames(0, 2000, 500); // 1 M samples
    let mut d = FrameDecoder::new();
    let t = Instant::now();
    let mut n = 0u64;
    for c in bytes.chunks(65536) {
        d.feed(c, &mut |_, v| n += v.len() as u64 / 6, &mut |_| {});
    }
    let dt = t.elapsed().as_secs_f64();
    println!(
        "frame decode + CRC: {:.1} M samples/s ({:.0} MB/s)",
        n as f64 / dt / 1e6,
        bytes.len() as f64 / dt / 1e6
    );

    let cal = Arc::new(Calibration::load(CAL).unwrap());
    let cfg = StreamCfg {
        kind: StreamKind::Loadcell,
        rate_hz: 1e6,
        window: 256,
        gauge: Some(GaugeCal { cal, bias: BiasMode::Start }),
        connect_timeout: Duration::from_secs(1),
        stall_timeout: Duration::from_secs(1),
    };
    let mut p = Pipeline::new(cfg, RunClock::new(), Arc::new(StreamStats::default()));
    let mut d = FrameDecoder::new();
    let mut readings = Vec::with_capacity(70_000);
    let t = Instant::now();
    let mut total = 0usize;
    for c in bytes.chunks(65536) {
        d.feed(
            c,
            &mut |s, v| {
                readings.push(Reading::Gauge(GaugeReading {
                    seq: s as u64,
                    gauges_v: std::array::from_fn(|i| v[i] as f64),
                    thermistor_v: None,
                }))
            },
            &mut |_| {},
        );
        p.ingest(&mut readings, Instant::now());
        total += p.loadcell.len();
        p.loadcell.clear();
        p.events.clear();
    }
    p.finish();
    total += p.loadcell.len();
    let dt = t.elapsed().as_secs_f64();
    println!(
        "decode + sequence + clock + bias + calibrate: {:.1} M samples/s ({total} samples)",
        total as f64 / dt / 1e6
    );
}

/// The recorder's floor: RunWriter alone writing rows with gauge columns.
fn writer_only() {
    use wtdaq::record::{LoadcellSample, LoadcellUnits, RunWriter, WriterOptions};
    let dir = tempfile::tempdir().unwrap();
    let opts = WriterOptions { units: LoadcellUnits::Si, status: false, gauges: true };
    let mut w = RunWriter::create(&dir.path().join("w"), &meta(), opts).unwrap();
    let n = 1_000_000u64;
    let t = Instant::now();
    for k in 0..n {
        let x = k as f64 * 1e-6;
        let s = LoadcellSample {
            t_s: x,
            seq: k,
            ft: [x.sin(), 1.5 - x, 20.0 * x, 0.1 * x, -0.05, 0.02 * x],
            status: None,
            gauges_v: Some([0.1 + x, 0.2, 0.3 - x, 0.4, 0.5, 0.6 + x]),
        };
        w.loadcell(&s).unwrap();
    }
    w.finish().unwrap();
    let dt = t.elapsed().as_secs_f64();
    println!("RunWriter alone, F/T + 6 gauge columns: {:.2} M rows/s", n as f64 / dt / 1e6);
}

fn meta() -> RunMeta {
    let mut m = RunMeta::new("b".parse().unwrap(), RunKind::Model, "sphere");
    m.diameter_m = Some(0.08);
    m
}

/// A gauge bridge paced at `rate` samples/s (frames of `per`), and a 1 kHz tunnel.
fn peers(
    rate: f64,
    per: usize,
    stop: Arc<AtomicBool>,
) -> (String, String, Vec<std::thread::JoinHandle<u64>>) {
    let bl = TcpListener::bind("127.0.0.1:0").unwrap();
    let tl = TcpListener::bind("127.0.0.1:0").unwrap();
    let (ba, ta) = (bl.local_addr().unwrap().to_string(), tl.local_addr().unwrap().to_string());
    // Pre-encode a ring of frames; the sequence field is patched per send.
    let s1 = stop.clone();
    let b = std::thread::spawn(move || {
        let (mut s, _) = bl.accept().unwrap();
        let template = frames(0, 1, per);
        let t0 = Instant::now();
        let mut k = 0u64;
        let mut buf = Vec::with_capacity(template.len() * 64);
        while !s1.load(Ordering::Relaxed) {
            let due = (t0.elapsed().as_secs_f64() * rate) as u64;
            buf.clear();
            while k + per as u64 <= due && buf.len() < (4 << 20) {
                let mut f = template.clone();
                f[4..8].copy_from_slice(&(k as u32).to_le_bytes());
                let crc = gauge::CRC16.checksum(&f[2..f.len() - 2]);
                let n = f.len();
                f[n - 2..].copy_from_slice(&crc.to_le_bytes());
                buf.extend_from_slice(&f);
                k += per as u64;
            }
            if !buf.is_empty() && s.write_all(&buf).is_err() {
                break;
            }
            std::thread::sleep(Duration::from_micros(500));
        }
        k
    });
    let s2 = stop.clone();
    let t = std::thread::spawn(move || {
        let (mut s, _) = tl.accept().unwrap();
        let t0 = Instant::now();
        let mut k = 0u64;
        while !s2.load(Ordering::Relaxed) {
            let due = (t0.elapsed().as_secs_f64() * 1000.0) as u64;
            let mut text = String::new();
            while k < due {
                text.push_str(&format_line(&TunnelLine {
                    seq: k,
                    q_pa: 100.0,
                    t_k: 295.0,
                    rho_kgm3: 1.18,
                    v_ms: 13.0,
                }));
                k += 1;
            }
            if s.write_all(text.as_bytes()).is_err() {
                break;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        k
    });
    (ba, ta, vec![b, t])
}

fn end_to_end(rate: f64, secs: f64) -> (f64, u64, u64, u64) {
    let stop = Arc::new(AtomicBool::new(false));
    let (ba, ta, hs) = peers(rate, 500, stop.clone());
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bench");
    let lc = format!("tcp://{ba}?format=gauge-frames&cal={CAL}&rate={rate}&bias=none");
    let tun = format!("tcp://{ta}?format=tunnel-text");
    let mut cfg = AcquireConfig::new(&lc, &tun, &out, meta());
    cfg.duration = Some(Duration::from_secs_f64(secs));
    cfg.signals = false;
    cfg.stall_timeout = Duration::from_secs(5);
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
    let t = Instant::now();
    let s = rt.block_on(acquire(cfg, None)).unwrap();
    let wall = t.elapsed().as_secs_f64();
    stop.store(true, Ordering::Relaxed);
    let sent: Vec<u64> = hs.into_iter().map(|h| h.join().unwrap()).collect();
    let r = s.recorder;
    // Samples recorded per second of the run, and how far the bridge got.
    let rows = r.loadcell_rows;
    let behind = sent[0].saturating_sub(rows);
    let _ = wall;
    (rows as f64 / secs, r.loadcell.lost + r.loadcell.overrun, behind, rows)
}

fn children_cpu_s() -> f64 {
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut ru) };
    ru.ru_utime.tv_sec as f64
        + ru.ru_utime.tv_usec as f64 * 1e-6
        + ru.ru_stime.tv_sec as f64
        + ru.ru_stime.tv_usec as f64 * 1e-6
}

/// CPU seconds and wall seconds of one `wtdaq acquire` run of `secs` at 10 kHz + 1 kHz.
fn run_binary(secs: u32) -> (f64, f64) {
    let stop = Arc::new(AtomicBool::new(false));
    let (ba, ta, hs) = peers(10_000.0, 100, stop.clone());
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cpu");
    let cpu0 = children_cpu_s();
    let t = Instant::now();
    let st = Command::new(env!("CARGO_BIN_EXE_wtdaq"))
        .args([
            "acquire",
            "--loadcell",
            &format!("tcp://{ba}?format=gauge-frames&cal={CAL}&rate=10000"),
            "--tunnel",
            &format!("tcp://{ta}?format=tunnel-text"),
            "--out",
            out.to_str().unwrap(),
            "--model",
            "sphere",
            "--duration",
            &secs.to_string(),
            "--quiet",
        ])
        .stdout(std::process::Stdio::null())
        .status()
        .unwrap();
    let wall = t.elapsed().as_secs_f64();
    stop.store(true, Ordering::Relaxed);
    for h in hs {
        h.join().unwrap();
    }
    assert!(st.success());
    (children_cpu_s() - cpu0, wall)
}

fn cpu_of_binary() {
    let (c2, w2) = run_binary(2);
    let (c12, w12) = run_binary(12);
    println!(
        "wtdaq acquire at 10 kHz gauge frames (+ calibration, 6 gauge columns) + 1 kHz tunnel: \
         12 s run {c12:.2} s CPU over {w12:.2} s wall = {:.1} % of one core; steady state (12 s run minus 2 s run) {:.1} %",
        100.0 * c12 / w12,
        100.0 * (c12 - c2) / (w12 - w2)
    );
}

/// The live console's cost: `wtdaq acquire --live` recording 10 kHz gauge
/// frames + the 1 kHz tunnel from a `wtdaq sim` process (so the rig's CPU is
/// not counted) for `secs`, with two SSE clients reading `/api/stream`
/// throughout. Returns (CPU s, wall s, lost + overrun, status frames read).
fn run_live(secs: u32) -> (f64, f64, u64, usize) {
    use std::io::{BufRead, BufReader, Read};
    let dir = tempfile::tempdir().unwrap();
    let mut sim = Command::new(env!("CARGO_BIN_EXE_wtdaq"))
        .args(["sim", "--speed", "1", "--cal", dir.path().join("sim.cal").to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(sim.stdout.take().unwrap()).lines().map_while(Result::ok);
    let (mut lc, mut tn) = (None, None);
    for l in lines.by_ref() {
        if let Some(u) = l.strip_prefix("loadcell-uri=") {
            lc = Some(u.to_owned());
        } else if let Some(u) = l.strip_prefix("tunnel-uri=") {
            tn = Some(u.to_owned());
        }
        if lc.is_some() && tn.is_some() {
            break;
        }
    }
    std::thread::spawn(move || for _ in lines {});
    let (lc, tn) = (lc.expect("sim printed its load-cell address"), tn.expect("and its tunnel's"));
    let cpu0 = children_cpu_s();
    let t = Instant::now();
    let mut acq = Command::new(env!("CARGO_BIN_EXE_wtdaq"))
        .args(["acquire", "--loadcell", &lc, "--tunnel", &tn, "--out"])
        .arg(dir.path().join("c").join("live"))
        .args([
            "--model",
            "sphere",
            "--duration",
            &secs.to_string(),
            "--quiet",
            "--json",
            "--live",
            "127.0.0.1:0",
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(acq.stderr.take().unwrap()).lines().map_while(Result::ok);
    let url = err.by_ref().find_map(|l| l.strip_prefix("live: ").map(|u| u.trim().to_owned())).unwrap();
    std::thread::spawn(move || for _ in err {});
    let host = url.trim_start_matches("http://").trim_end_matches('/').to_owned();
    let clients: Vec<_> = (0..2)
        .map(|_| {
            let host = host.clone();
            std::thread::spawn(move || {
                let mut s = std::net::TcpStream::connect(&host).unwrap();
                write!(s, "GET /api/stream HTTP/1.1\r\nHost: {host}\r\n\r\n").unwrap();
                let mut text = Vec::new();
                let _ = s.read_to_end(&mut text);
                String::from_utf8_lossy(&text).matches("event: status").count()
            })
        })
        .collect();
    let mut out = String::new();
    acq.stdout.take().unwrap().read_to_string(&mut out).unwrap();
    assert!(acq.wait().unwrap().success());
    let wall = t.elapsed().as_secs_f64();
    let cpu = children_cpu_s() - cpu0;
    let frames: usize = clients.into_iter().map(|c| c.join().unwrap()).sum();
    let _ = sim.kill();
    let _ = sim.wait();
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let lost = ["loadcell", "tunnel"]
        .iter()
        .map(|k| v[k]["lost"].as_u64().unwrap() + v[k]["overrun"].as_u64().unwrap())
        .sum();
    (cpu, wall, lost, frames)
}

fn live_cpu() {
    let (c2, w2, _, _) = run_live(2);
    let (c, w, lost, frames) = run_live(20);
    println!(
        "wtdaq acquire --live at 10 kHz + 1 kHz with two SSE clients: 20 s run {c:.2} s CPU over {w:.2} s wall = {:.1} % of one core; \
         steady state (20 s minus 2 s run) {:.1} %; lost + overrun {lost}; {frames} status frames to the two clients ({:.1}/s each)",
        100.0 * c / w,
        100.0 * (c - c2) / (w - w2),
        frames as f64 / w / 2.0
    );
}

#[path = "../tests/it/support/daqmx.rs"]
mod daqmx_support;

/// One `wtdaq acquire` of `daqmx:` streams from the stand-in for `secs` at
/// `rate` per channel (the tunnel at rate / 10), optionally with the live
/// console and two SSE clients. Returns (CPU s, wall s, lost + overrun, load-cell rows).
fn run_daqmx(rate: f64, secs: f64, live: bool) -> (f64, f64, u64, u64) {
    use std::io::{BufRead, BufReader, Read};
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("c").join("daqmx");
    let cpu0 = children_cpu_s();
    let t = Instant::now();
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_wtdaq"));
    cmd.env("WTDAQ_NIDAQMX_LIB", daqmx_support::stub_lib())
        .args(["acquire", "--loadcell"])
        .arg(format!("daqmx:Dev1/ai0:5?rate={rate}&cal={CAL}"))
        .arg("--tunnel")
        .arg(format!("daqmx:Dev1/ai6:7?rate={}&q_pa_per_v=250&t_c_per_v=10&p_pa=101325", rate / 10.0))
        .arg("--out")
        .arg(&out)
        .args([
            "--model",
            "sphere",
            "--diameter",
            "0.08",
            "--quiet",
            "--json",
            "--duration",
            &secs.to_string(),
        ])
        .args(["--live", if live { "127.0.0.1:0" } else { "off" }])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped());
    let mut acq = cmd.spawn().unwrap();
    let mut err = BufReader::new(acq.stderr.take().unwrap()).lines().map_while(Result::ok);
    let mut clients = Vec::new();
    if live {
        let url = err.by_ref().find_map(|l| l.strip_prefix("live: ").map(|u| u.trim().to_owned())).unwrap();
        let host = url.trim_start_matches("http://").trim_end_matches('/').to_owned();
        for _ in 0..2 {
            let host = host.clone();
            clients.push(std::thread::spawn(move || {
                let mut s = std::net::TcpStream::connect(&host).unwrap();
                write!(s, "GET /api/stream HTTP/1.1\r\nHost: {host}\r\n\r\n").unwrap();
                let mut text = Vec::new();
                let _ = s.read_to_end(&mut text);
            }));
        }
    }
    let errs = std::thread::spawn(move || err.collect::<Vec<_>>().join("\n"));
    let mut text = String::new();
    acq.stdout.take().unwrap().read_to_string(&mut text).unwrap();
    let ok = acq.wait().unwrap().success();
    let wall = t.elapsed().as_secs_f64();
    let cpu = children_cpu_s() - cpu0;
    let errs = errs.join().unwrap();
    assert!(ok, "{errs}");
    for c in clients {
        c.join().unwrap();
    }
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let lost = ["loadcell", "tunnel"]
        .iter()
        .map(|k| v[k]["lost"].as_u64().unwrap() + v[k]["overrun"].as_u64().unwrap())
        .sum();
    (cpu, wall, lost, v["loadcell_rows"].as_u64().unwrap_or(0))
}

fn daqmx() {
    for live in [false, true] {
        let (c2, w2, _, _) = run_daqmx(10_000.0, 2.0, live);
        let (c, w, lost, rows) = run_daqmx(10_000.0, 12.0, live);
        println!(
            "daqmx: 10 kHz x 8 channels on one device (6 gauges + q, T block-averaged to 1 kHz){}: 12 s run {c:.2} s CPU \
             over {w:.2} s wall = {:.1} % of one core; steady state (12 s minus 2 s run) {:.1} %; lost + overrun {lost}; {rows} load-cell rows",
            if live { ", live console + two SSE clients" } else { "" },
            100.0 * c / w,
            100.0 * (c - c2) / (w - w2)
        );
    }
    let mut best = 0.0;
    for rate in [50_000.0, 100_000.0, 200_000.0, 400_000.0] {
        let secs = 3.0;
        let (c, w, lost, rows) = run_daqmx(rate, secs, false);
        let ok = lost == 0 && rows as f64 >= 0.9 * rate * secs;
        println!(
            "daqmx at {rate:>7.0} S/s per channel x 8: {rows} load-cell rows in {secs} s, lost + overrun {lost}, \
             {:.0} % of one core: {}",
            100.0 * c / w,
            if ok { "ok" } else { "falls behind" }
        );
        if !ok {
            break;
        }
        best = rate;
    }
    println!("daqmx: loss-free up to at least {best:.0} S/s per channel (8 channels) against the stand-in");
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    if std::env::args().skip(1).any(|a| a == "live") {
        // Only the daemon's CPU with the live console and two viewers.
        live_cpu();
        return;
    }
    if std::env::args().skip(1).any(|a| a == "daqmx") {
        let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
        println!(
            "machine: {} CPUs, load average {}",
            std::thread::available_parallelism().map_or(0, |n| n.get()),
            load.trim()
        );
        daqmx();
        return;
    }
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!(
        "machine: {} CPUs, load average {}",
        std::thread::available_parallelism().map_or(0, |n| n.get()),
        load.trim()
    );
    codec();
    writer_only();
    let mut best = 0.0;
    for rate in [250_000.0, 500_000.0, 1_000_000.0, 1_500_000.0, 2_000_000.0, 3_000_000.0] {
        let (got, lost, behind, rows) = end_to_end(rate, 3.0);
        // TCP pushes back: a pipeline that cannot keep up records fewer rows.
        let ok = lost == 0 && got >= 0.95 * rate;
        println!(
            "end to end at {rate:>9.0} S/s offered: {got:>9.0} S/s recorded ({rows} rows), lost/overrun {lost}, sent but not recorded by the end {behind}: {}",
            if ok { "ok" } else { "falls behind" }
        );
        if !ok {
            break;
        }
        best = rate;
    }
    println!("sustained loss-free rate: at least {best:.0} gauge samples/s");
    cpu_of_binary();
    live_cpu();
    daqmx();
}
