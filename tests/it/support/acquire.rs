//! Loopback peers and helpers shared by the acquisition tests: instruments
//! written from docs/contracts.md §2 on real sockets and pseudo-terminals, physics
//! to generate gauge volts from known loads, and the run readers.

#![allow(dead_code)]

use std::io::Write;
use std::net::{TcpListener, TcpStream};
use std::path::Path;
use std::time::Duration;

use nalgebra::{Matrix6, Vector6};
use wtdaq::acquire::AcquireConfig;
use wtdaq::calibration::Calibration;
use wtdaq::protocol::gauge;
use wtdaq::protocol::tunnel_text::{TunnelLine, format_line};
use wtdaq::record::{
    EventRow, LoadcellReader, LoadcellSample, RunKind, RunMeta, TunnelReader, TunnelSample, read_events,
};

/// The calibration the gauge tests use: the synthetic Gamma SI-65-5 of
/// tests/data/ati (SOURCE.md there), in place of the real FT11712 file the
/// tests were first written against (the name stays for them).
pub const FT11712: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/ati/synthetic-gamma-si-65-5.cal");

pub fn meta() -> RunMeta {
    let mut m = RunMeta::new("run".parse().unwrap(), RunKind::Model, "sphere");
    m.diameter_m = Some(0.08);
    m
}

/// A config for tests: no signals, no status line, short timeouts.
pub fn config(lc: &str, tun: &str, out: &Path, duration_s: f64) -> AcquireConfig {
    let mut c = AcquireConfig::new(lc, tun, out, meta());
    c.duration = Some(Duration::from_secs_f64(duration_s));
    c.signals = false;
    c.connect_timeout = Duration::from_secs(3);
    c
}

pub fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap()
}

/// A tunnel sample with physically consistent values: q from a speed
/// schedule, ρ from the ideal-gas law at 101 kPa, T fixed.
pub fn tunnel_sample(seq: u64) -> TunnelLine {
    let v = 5.0 + (seq % 400) as f64 * 0.02;
    let t_k = 295.15;
    let rho = 101_325.0 / (287.05 * t_k);
    TunnelLine { seq, q_pa: 0.5 * rho * v * v, t_k, rho_kgm3: rho, v_ms: v }
}

/// Corrupt the checksum of a formatted tunnel line.
pub fn corrupt_checksum(line: &str) -> String {
    let star = line.rfind('*').unwrap();
    let cs = u8::from_str_radix(&line[star + 1..star + 3], 16).unwrap() ^ 0x5A;
    format!("{}*{cs:02X}\r\n", &line[..star])
}

/// A TCP tunnel: accepts one connection, sends `lines`, then holds the
/// connection open until `hold` elapses.
pub fn tunnel_peer(lines: Vec<String>, hold: Duration) -> (String, std::thread::JoinHandle<()>) {
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = l.local_addr().unwrap().to_string();
    let h = std::thread::spawn(move || {
        let Some(mut s) = accept_within(&l, Duration::from_secs(10)) else { return };
        for chunk in lines.chunks(50) {
            let text: String = chunk.concat();
            if s.write_all(text.as_bytes()).is_err() {
                return;
            }
            // Paced like an instrument's line, not all at once.
            std::thread::sleep(Duration::from_millis(2));
        }
        // The instrument keeps its line open for `hold` (the test's time).
        std::thread::sleep(hold);
    });
    (addr, h)
}

/// Lines for seqs 0..n, with the checksum of every `bad_every`-th broken.
pub fn tunnel_lines(n: u64, bad: &[u64]) -> (Vec<String>, Vec<TunnelLine>) {
    let mut lines = Vec::new();
    let mut good = Vec::new();
    for s in 0..n {
        let t = tunnel_sample(s);
        let l = format_line(&t);
        if bad.contains(&s) {
            lines.push(corrupt_checksum(&l));
        } else {
            lines.push(l);
            good.push(t);
        }
    }
    (lines, good)
}

/// Gauge volts that the calibration maps to `ft_si` on top of `bias`.
pub fn gauges_for(cal: &Calibration, ft_si: [f64; 6], bias: [f64; 6]) -> [f64; 6] {
    gauges_with(&inverse_of(cal), ft_si, bias)
}

/// The inverse of a calibration's SI matrix (F/T to gauge volts).
pub fn inverse_of(cal: &Calibration) -> Matrix6<f64> {
    cal.matrix_si().try_inverse().unwrap()
}

/// Gauge volts for `ft_si` with a precomputed inverse.
pub fn gauges_with(inv: &Matrix6<f64>, ft_si: [f64; 6], bias: [f64; 6]) -> [f64; 6] {
    let g = inv * Vector6::from_column_slice(&ft_si);
    std::array::from_fn(|i| g[i] + bias[i])
}

/// A load history: wind off (zero) for `off` samples, then a smooth load.
pub fn load_at(k: u64, off: u64) -> [f64; 6] {
    if k < off {
        return [0.0; 6];
    }
    let x = (k - off) as f64 * 1e-3;
    [2.0 * x.sin(), -1.5 * x.cos() + 1.5, 20.0 * x / (1.0 + x), 0.1 * x.sin(), -0.05, 0.02 * x]
}

pub fn read_loadcell(dir: &Path) -> (Vec<LoadcellSample>, LoadcellReader) {
    let mut r = LoadcellReader::open(&dir.join("loadcell.csv")).unwrap();
    let mut v = Vec::new();
    while let Some(s) = r.next_sample().unwrap() {
        v.push(s);
    }
    (v, r)
}

pub fn read_tunnel(dir: &Path) -> (Vec<TunnelSample>, TunnelReader) {
    let mut r = TunnelReader::open(&dir.join("tunnel.csv")).unwrap();
    let mut v = Vec::new();
    while let Some(s) = r.next_sample().unwrap() {
        v.push(s);
    }
    (v, r)
}

pub fn events(dir: &Path) -> Vec<EventRow> {
    read_events(&dir.join("events.csv")).unwrap().0
}

pub fn count(ev: &[EventRow], kind: &str) -> usize {
    ev.iter().filter(|e| e.kind == kind).count()
}

/// Times follow sequence numbers at the nominal rate.
pub fn check_clock(ts: &[(f64, u64)], rate: f64) {
    let (t0, s0) = ts[0];
    for &(t, s) in ts {
        let want = t0 + (s - s0) as f64 / rate;
        assert!((t - want).abs() < 2e-6, "t {t} for seq {s}, expected {want}");
    }
}

/// Accept one connection within `limit` (so a peer never hangs a test whose
/// recorder failed before connecting). Waits on the listener with poll(2),
/// woken by the connection itself.
pub fn accept_within(l: &TcpListener, limit: Duration) -> Option<TcpStream> {
    use std::os::fd::AsRawFd;
    let deadline = std::time::Instant::now() + limit;
    loop {
        let left = deadline.checked_duration_since(std::time::Instant::now())?;
        let mut fd = libc::pollfd { fd: l.as_raw_fd(), events: libc::POLLIN, revents: 0 };
        let ms = left.as_millis().clamp(1, i32::MAX as u128) as i32;
        // SAFETY: one valid pollfd for a listener this function borrows.
        if unsafe { libc::poll(&mut fd, 1, ms) } > 0 {
            return Some(l.accept().unwrap().0);
        }
    }
}

/// Connect to a TCP peer's listener, retrying briefly (for peers that
/// restart: nothing says when the listener is back but a connection that
/// succeeds, so this is a bounded retry).
pub fn connect_retry(addr: &str) -> TcpStream {
    for _ in 0..100 {
        if let Ok(s) = TcpStream::connect(addr) {
            return s;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    panic!("cannot connect to {addr}");
}

/// A DAQ bridge on loopback TCP: 1000 samples of the loads of [`load_at`]
/// turned into gauge volts through `cal` (plus `bias`), sent as 40 gauge
/// frames of 25 samples, then the connection held open for `hold`.
pub fn gauge_frame_peer(
    cal: &Calibration,
    bias: [f64; 6],
    hold: Duration,
) -> (String, std::thread::JoinHandle<()>) {
    let mut frames = Vec::new();
    for f in 0..40u64 {
        let mut v = Vec::new();
        for k in f * 25..f * 25 + 25 {
            let g = gauges_for(cal, load_at(k, 500), bias);
            v.extend(g.iter().map(|x| *x as f32));
        }
        frames.extend(gauge::encode_frame((f * 25) as u32, 6, &v));
    }
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    let a = l.local_addr().unwrap().to_string();
    let h = std::thread::spawn(move || {
        let (mut s, _) = l.accept().unwrap();
        s.write_all(&frames).unwrap();
        // The bridge keeps its line open for `hold` (the test's time).
        std::thread::sleep(hold);
    });
    (a, h)
}
