//! A recording outlives its terminal: a real `wtdaq acquire` on the built-in
//! rig is sent SIGHUP (an ssh session dropping), SIGQUIT and SIGPIPE, or has
//! its output pipe closed after two lines (`acquire … 2>&1 | head -n 2`).
//! SIGHUP and SIGQUIT finalise the run as SIGTERM does: a `stop` event that
//! names the signal and `[recorded]` in run.toml. SIGPIPE and a closed pipe
//! never end it.

use crate::support;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use wtdaq::record::{RunMeta, read_events};

fn acquire(out: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(support::cli::bin());
    c.args(["acquire", "--loadcell", "sim:?speed=4", "--tunnel", "sim:", "--out", out.to_str().unwrap()])
        .args(["--model", "sphere", "--diameter", "0.08"])
        .args(extra)
        .stdin(Stdio::null());
    c
}

/// Wait until the run's load-cell file has grown past `bytes`.
fn wait_recording(run: &Path, bytes: u64) {
    let t0 = Instant::now();
    while std::fs::metadata(run.join("loadcell.csv")).map(|m| m.len()).unwrap_or(0) <= bytes {
        assert!(t0.elapsed() < Duration::from_secs(20), "{} is not recording", run.display());
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn kill(child: &Child, sig: i32) {
    // SAFETY: sends a signal to our own child process.
    assert_eq!(unsafe { libc::kill(child.id() as i32, sig) }, 0);
}

/// The run is finalised: a stop event naming `why`, `[recorded]` in run.toml, whole lines.
fn assert_finalised(run: &Path, why: &str) {
    let (ev, _) = read_events(&run.join("events.csv")).unwrap();
    let stop = ev.iter().find(|e| e.kind == "stop").unwrap_or_else(|| panic!("no stop event: {ev:?}"));
    assert!(stop.detail.contains(why), "{}", stop.detail);
    let meta = RunMeta::load(run).unwrap();
    let rec = meta.extra.get("recorded").and_then(|v| v.as_table()).expect("[recorded] in run.toml");
    let rows = rec["loadcell"].as_table().unwrap()["samples"].as_integer().unwrap();
    assert!(rows > 1000, "{rows} load-cell samples");
    let mut r = wtdaq::record::LoadcellReader::open(&run.join("loadcell.csv")).unwrap();
    while r.next_sample().unwrap().is_some() {}
    assert!(r.warnings().is_empty(), "a clean stop ends in whole lines: {:?}", r.warnings());
}

#[test]
fn sighup_and_sigquit_finalise_the_run_like_sigterm() {
    let tmp = tempfile::tempdir().unwrap();
    std::thread::scope(|s| {
        for (sig, name) in [(libc::SIGHUP, "SIGHUP"), (libc::SIGQUIT, "SIGQUIT")] {
            let run = tmp.path().join(name.to_lowercase());
            s.spawn(move || {
                let child = acquire(&run, &["--quiet"])
                    .stdout(Stdio::piped())
                    .stderr(Stdio::piped())
                    .spawn()
                    .unwrap();
                wait_recording(&run, 200_000);
                kill(&child, sig);
                let o = child.wait_with_output().unwrap();
                assert!(o.status.success(), "{name}: {:?} {}", o.status, String::from_utf8_lossy(&o.stderr));
                assert_finalised(&run, name);
            });
        }
    });
}

#[test]
fn sigpipe_and_a_closed_output_pipe_never_end_a_recording() {
    let tmp = tempfile::tempdir().unwrap();
    std::thread::scope(|s| {
        // SIGPIPE sent outright: ignored, the run goes on until SIGTERM.
        let run = tmp.path().join("piped");
        s.spawn(move || {
            let mut child =
                acquire(&run, &["--quiet"]).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
            wait_recording(&run, 200_000);
            kill(&child, libc::SIGPIPE);
            // It records on after the signal: the file grows by another 200 kB.
            let after = std::fs::metadata(run.join("loadcell.csv")).unwrap().len();
            wait_recording(&run, after + 200_000);
            assert!(child.try_wait().unwrap().is_none(), "SIGPIPE ended the recording");
            kill(&child, libc::SIGTERM);
            assert!(child.wait().unwrap().success());
            assert_finalised(&run, "SIGTERM");
        });
        // `acquire … 2>&1 | head -n 2`: the reader takes two lines and leaves;
        // the status lines after them fail to write, and the run records on
        // to its --duration.
        let run = tmp.path().join("headed");
        s.spawn(move || {
            let (reader, writer) = std::io::pipe().unwrap();
            let mut child = acquire(&run, &["--duration", "3.5"])
                .stdout(writer.try_clone().unwrap())
                .stderr(writer)
                .spawn()
                .unwrap();
            let mut lines = BufReader::new(reader).lines();
            for _ in 0..2 {
                lines.next().expect("a line").unwrap();
            }
            drop(lines);
            let t0 = Instant::now();
            let status = child.wait().unwrap();
            assert!(status.success(), "{status:?}");
            assert!(t0.elapsed() > Duration::from_secs(1), "it recorded on after the pipe closed");
            assert_finalised(&run, "--duration");
        });
    });
}

/// An instrument pair in this process, paced by the wall clock: gauge frames
/// of 25 samples at 1 kHz and tunnel lines at 100 Hz, numbered from 0, until
/// `stop` is set or the client leaves. Returns the two addresses.
fn paced_instruments(stop: std::sync::Arc<std::sync::atomic::AtomicBool>) -> (String, String) {
    use std::io::Write;
    use std::sync::atomic::Ordering;
    let cal = wtdaq::calibration::Calibration::load(std::path::Path::new(CAL)).unwrap();
    let inv = support::acquire::inverse_of(&cal);
    let lc = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let tn = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addrs = (lc.local_addr().unwrap().to_string(), tn.local_addr().unwrap().to_string());
    let s1 = stop.clone();
    std::thread::spawn(move || {
        let Some(mut s) = support::acquire::accept_within(&lc, Duration::from_secs(20)) else { return };
        let t0 = Instant::now();
        let mut k = 0u64;
        while !s1.load(Ordering::Acquire) {
            let due = (t0.elapsed().as_secs_f64() * 1000.0) as u64 / 25 * 25;
            while k < due {
                let mut v = Vec::with_capacity(150);
                for j in k..k + 25 {
                    let g = support::acquire::gauges_with(&inv, support::acquire::load_at(j, 500), [0.01; 6]);
                    v.extend(g.iter().map(|x| *x as f32));
                }
                if s.write_all(&wtdaq::protocol::gauge::encode_frame(k as u32, 6, &v)).is_err() {
                    return;
                }
                k += 25;
            }
            // The instrument's own pace: a frame every 25 ms.
            std::thread::sleep(Duration::from_millis(5));
        }
    });
    std::thread::spawn(move || {
        let Some(mut s) = support::acquire::accept_within(&tn, Duration::from_secs(20)) else { return };
        let t0 = Instant::now();
        let mut k = 0u64;
        while !stop.load(Ordering::Acquire) {
            let due = (t0.elapsed().as_secs_f64() * 100.0) as u64;
            while k < due {
                let line = wtdaq::protocol::tunnel_text::format_line(&support::acquire::tunnel_sample(k));
                if s.write_all(line.as_bytes()).is_err() {
                    return;
                }
                k += 1;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    });
    addrs
}

const CAL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/calibration/sim-gamma-si-130-10.cal");

/// Ctrl-Z and fg: the daemon stopped (SIGSTOP) for 3 s, three times its
/// 1 s stall timeout, while the instruments in this process go on sending;
/// after SIGCONT it reads what the sockets kept: no disconnect, no gap, no
/// sample lost, every sequence number once.
#[test]
fn a_stopped_and_continued_daemon_keeps_what_the_instruments_sent() {
    use std::sync::atomic::{AtomicBool, Ordering};
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("c").join("sting-a0");
    let stop = std::sync::Arc::new(AtomicBool::new(false));
    let (lc, tn) = paced_instruments(stop.clone());
    let child = Command::new(support::cli::bin())
        .args(["acquire", "--loadcell", &format!("tcp://{lc}?format=gauge-frames&cal={CAL}&rate=1000")])
        .args(["--tunnel", &format!("tcp://{tn}?format=tunnel-text&rate=100")])
        .args(["--out", run.to_str().unwrap(), "--kind", "tare", "--stall-timeout", "1"])
        .args(["--live", "off", "--quiet"])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_recording(&run, 20_000);
    kill(&child, libc::SIGSTOP);
    // Stopped longer than the stall timeout: the subject of the test.
    std::thread::sleep(Duration::from_secs(3));
    kill(&child, libc::SIGCONT);
    // It records on: another 2 s of samples after what was buffered.
    let after = std::fs::metadata(run.join("loadcell.csv")).unwrap().len();
    wait_recording(&run, after + 150_000);
    kill(&child, libc::SIGTERM);
    let o = child.wait_with_output().unwrap();
    stop.store(true, Ordering::Release);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let (ev, _) = read_events(&run.join("events.csv")).unwrap();
    for kind in ["disconnect", "reconnect", "gap", "overrun", "error"] {
        assert!(ev.iter().all(|e| e.kind != kind), "a `{kind}` after SIGCONT: {ev:?}");
    }
    let meta = RunMeta::load(&run).unwrap();
    let rec = meta.extra["recorded"].as_table().unwrap();
    for s in ["loadcell", "tunnel"] {
        assert_eq!(rec[s]["lost"].as_integer(), Some(0), "{s}: {rec:?}");
        assert_eq!(rec[s]["reconnects"].as_integer(), Some(0), "{s}: {rec:?}");
    }
    let (samples, _) = support::acquire::read_loadcell(&run);
    // The 3 s it was stopped are in: what the socket kept was read.
    assert!(samples.len() > 3000, "{} load-cell samples", samples.len());
    for (i, w) in samples.windows(2).enumerate() {
        assert_eq!(w[1].seq, w[0].seq + 1, "load-cell row {i}: seq {} then {}", w[0].seq, w[1].seq);
    }
}
