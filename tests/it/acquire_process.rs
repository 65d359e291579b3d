//! The real `wtdaq acquire` binary: killed with SIGKILL mid-run, its run still
//! reads (whole lines up to the last flush, at most one partial line); stopped
//! with SIGTERM, it shuts down cleanly; bad addresses are refused clearly.

use crate::support;
use std::io::Write;
use std::net::TcpListener;
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::support::acquire::*;
use wtdaq::calibration::Calibration;
use wtdaq::protocol::gauge;
use wtdaq::record::RunMeta;

/// Peers that stream until told to stop: a gauge bridge at `rate` Hz in
/// frames of 100, and a tunnel at 1 kHz.
fn streaming_peers(stop: Arc<AtomicBool>) -> (String, String, Vec<std::thread::JoinHandle<()>>) {
    let inv = inverse_of(&Calibration::load(FT11712).unwrap());
    let bl = TcpListener::bind("127.0.0.1:0").unwrap();
    let tl = TcpListener::bind("127.0.0.1:0").unwrap();
    let (ba, ta) = (bl.local_addr().unwrap().to_string(), tl.local_addr().unwrap().to_string());
    let s1 = stop.clone();
    let bridge = std::thread::spawn(move || {
        let Some(mut s) = accept_within(&bl, Duration::from_secs(10)) else { return };
        let t0 = Instant::now();
        let mut k = 0u64;
        while !s1.load(Ordering::Relaxed) {
            // Keep up with real time at 10 kHz.
            let due = (t0.elapsed().as_secs_f64() * 10_000.0) as u64;
            while k + 100 <= due {
                let mut v = Vec::with_capacity(600);
                for j in k..k + 100 {
                    v.extend(gauges_with(&inv, load_at(j, 10_000), [0.2; 6]).iter().map(|x| *x as f32));
                }
                if s.write_all(&gauge::encode_frame(k as u32, 6, &v)).is_err() {
                    return;
                }
                k += 100;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    });
    let s2 = stop.clone();
    let tunnel = std::thread::spawn(move || {
        let Some(mut s) = accept_within(&tl, Duration::from_secs(10)) else { return };
        let t0 = Instant::now();
        let mut k = 0u64;
        while !s2.load(Ordering::Relaxed) {
            let due = (t0.elapsed().as_secs_f64() * 1000.0) as u64;
            let mut text = String::new();
            while k < due {
                text.push_str(&wtdaq::protocol::tunnel_text::format_line(&tunnel_sample(k)));
                k += 1;
            }
            if s.write_all(text.as_bytes()).is_err() {
                return;
            }
            // Real-time pacing at 1 kHz (the test's time).
            std::thread::sleep(Duration::from_millis(5));
        }
    });
    (ba, ta, vec![bridge, tunnel])
}

fn spawn_acquire(ba: &str, ta: &str, out: &std::path::Path, extra: &[&str]) -> std::process::Child {
    acquire_command(ba, ta, out, extra).spawn().unwrap()
}

/// `wtdaq acquire` from the streaming peers into `out`, stdout and stderr piped.
fn acquire_command(ba: &str, ta: &str, out: &std::path::Path, extra: &[&str]) -> Command {
    let mut c = Command::new(support::cli::bin());
    c.args([
        "acquire",
        "--loadcell",
        &format!("tcp://{ba}?format=gauge-frames&cal={FT11712}&rate=10000"),
        "--tunnel",
        &format!("tcp://{ta}?format=tunnel-text&rate=1000"),
        "--out",
        out.to_str().unwrap(),
        "--kind",
        "model",
        "--model",
        "sphere",
        "--diameter",
        "0.08",
    ])
    .args(extra)
    .stdout(Stdio::piped())
    .stderr(Stdio::piped());
    c
}

/// Wait until the run has flushed at least `rows` load-cell rows (a bounded
/// poll on the file: the recorder says nothing about its flushes).
fn wait_rows(path: &std::path::Path, bytes: u64, limit: Duration) {
    let t0 = Instant::now();
    while t0.elapsed() < limit {
        if std::fs::metadata(path).map(|m| m.len()).unwrap_or(0) > bytes {
            return;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    panic!("{} did not grow past {bytes} bytes", path.display());
}

#[test]
fn a_recorder_killed_with_sigkill_leaves_a_readable_run() {
    let stop = Arc::new(AtomicBool::new(false));
    let (ba, ta, peers) = streaming_peers(stop.clone());
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("killed");
    let mut cmd = acquire_command(&ba, &ta, &run, &["--quiet"]);
    let mut child = cmd.env("WTDAQ_LOG", "wtdaq=debug").spawn().unwrap();
    let log = support::cli::stderr_lines(&mut child);
    // Let it record past the bias window (its debug line says when run.toml
    // holds the bias) and a few flushes.
    let bias = support::cli::wait_for_line(&log, Duration::from_secs(10), &mut Vec::new(), |l| {
        l.contains("gauge bias written to run.toml")
    });
    assert!(bias.is_some(), "the recorder never wrote the gauge bias");
    wait_rows(&run.join("loadcell.csv"), 1_000_000, Duration::from_secs(10));
    // The tunnel's 1 kHz file too, past the 1000 rows checked below.
    wait_rows(&run.join("tunnel.csv"), 100_000, Duration::from_secs(10));
    child.kill().unwrap(); // SIGKILL
    let _ = child.wait();
    stop.store(true, Ordering::Relaxed);
    for p in peers {
        p.join().unwrap();
    }
    let meta = RunMeta::load(&run).unwrap();
    assert_eq!(meta.run_id, "killed");
    assert!(meta.extra.contains_key("bias_gauges_v"), "the bias was written to run.toml before the kill");
    let (lcs, r) = read_loadcell(&run);
    assert!(lcs.len() > 5_000, "{} rows", lcs.len());
    // Whole rows only, in order, with the right loads (bias 0.2 V removed).
    check_clock(&lcs.iter().map(|s| (s.t_s, s.seq)).collect::<Vec<_>>(), 10_000.0);
    for s in lcs.iter().step_by(97) {
        let ft = load_at(s.seq, 10_000);
        assert!((s.ft[2] - ft[2]).abs() < 2e-3, "seq {}: {} vs {}", s.seq, s.ft[2], ft[2]);
    }
    for w in r.warnings() {
        // A partial last line is allowed and reported; nothing else.
        assert!(w.to_string().contains("partial"), "{w}");
    }
    let (ts, _) = read_tunnel(&run);
    assert!(ts.len() > 1000);
    // The data reach close to the kill: at most ~1 s is lost.
    let last = lcs.last().unwrap().t_s.max(ts.last().unwrap().t_s);
    assert!(last > 0.5, "last sample at {last} s");
    let (ev, _) = wtdaq::record::read_events(&run.join("events.csv")).unwrap();
    assert!(ev.iter().any(|e| e.kind == "start"));
}

#[test]
fn sigterm_stops_cleanly_with_a_status_line() {
    let stop = Arc::new(AtomicBool::new(false));
    let (ba, ta, peers) = streaming_peers(stop.clone());
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("termed");
    let mut child = spawn_acquire(&ba, &ta, &run, &[]);
    let lines = support::cli::stderr_lines(&mut child);
    wait_rows(&run.join("loadcell.csv"), 100_000, Duration::from_secs(8));
    // Stop once the first status line (a second into the run) is out.
    let mut err = Vec::new();
    let status_line =
        support::cli::wait_for_line(&lines, Duration::from_secs(10), &mut err, |l| l.contains("S/s"));
    err.extend(status_line);
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let out = child.wait_with_output().unwrap();
    stop.store(true, Ordering::Relaxed);
    for p in peers {
        p.join().unwrap();
    }
    err.extend(lines.iter());
    let stderr = err.join("\n");
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("loadcell") && stderr.contains("S/s") && stderr.contains("q "), "{stderr}");
    let ev = events(&run);
    let stop_ev = ev.iter().find(|e| e.kind == "stop").expect("a stop event");
    assert!(stop_ev.detail.contains("SIGTERM"), "{}", stop_ev.detail);
    let (lcs, r) = read_loadcell(&run);
    assert!(
        r.warnings().iter().all(|w| !w.to_string().contains("partial")),
        "a clean stop ends in a whole line"
    );
    assert!(!lcs.is_empty());
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("load-cell") && stdout.contains("SIGTERM"), "{stdout}");
}

#[test]
fn the_cli_refuses_bad_addresses_and_explains_itself() {
    let run = |args: &[&str]| {
        let o = support::cli::cmd().args(args).output().unwrap();
        (
            o.status.success(),
            String::from_utf8_lossy(&o.stdout).into_owned(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r1");
    let o = out.to_str().unwrap();
    let (ok, _, err) = run(&[
        "acquire",
        "--loadcell",
        "sim:?speed=fast",
        "--tunnel",
        "sim:",
        "--out",
        o,
        "--model",
        "sphere",
    ]);
    assert!(!ok && err.contains("`speed=fast`: expected a number"), "{err}");
    let (ok, _, err) = run(&[
        "acquire",
        "--loadcell",
        "tcp://127.0.0.1:9?format=tunnel-text",
        "--tunnel",
        "tcp://127.0.0.1:9?format=tunnel-text",
        "--out",
        o,
        "--model",
        "sphere",
    ]);
    assert!(!ok && err.contains("not a load-cell stream"), "{err}");
    let (ok, out_help, _) = run(&["acquire", "--help"]);
    assert!(ok && out_help.contains("Examples:") && out_help.contains("netft://"));
    assert!(!out.exists());
}

#[test]
fn run_toml_describes_the_run_and_duration_stops_it() {
    let stop = Arc::new(AtomicBool::new(false));
    let (ba, ta, peers) = streaming_peers(stop.clone());
    let dir = tempfile::tempdir().unwrap();
    let desc = dir.path().join("desc.toml");
    std::fs::write(
        &desc,
        "kind = \"model\"\nmodel = \"box-kite\"\ndiameter_m = 0.12\nalpha_deg = 15.0\nbeta_deg = -5.0\n\
         tare_run = \"sting-a15\"\nnotes = \"first <b>kite</b>\"\noperator = \"JS\"\n",
    )
    .unwrap();
    let run = dir.path().join("kite-a15");
    let out = support::cli::cmd()
        .args([
            "acquire",
            "--loadcell",
            &format!("tcp://{ba}?format=gauge-frames&cal={FT11712}&rate=10000"),
            "--tunnel",
            &format!("tcp://{ta}?format=tunnel-text"),
            "--out",
            run.to_str().unwrap(),
            "--run-toml",
            desc.to_str().unwrap(),
            "--duration",
            "1",
            "--quiet",
            "--json",
        ])
        .output()
        .unwrap();
    stop.store(true, Ordering::Relaxed);
    for p in peers {
        p.join().unwrap();
    }
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["stop_reason"].as_str().unwrap().contains("--duration"), "{v}");
    assert!(v["loadcell_rows"].as_u64().unwrap() > 5000, "{v}");
    let m = RunMeta::load(&run).unwrap();
    assert_eq!((m.run_id.as_str(), m.model.as_str()), ("kite-a15", "box-kite"));
    assert_eq!((m.alpha_deg, m.beta_deg, m.diameter_m), (15.0, -5.0, Some(0.12)));
    assert_eq!(m.tare_run.as_deref(), Some("sting-a15"));
    assert_eq!(m.extra["operator"].as_str(), Some("JS"));
    assert_eq!(m.extra["bias"].as_str(), Some("start"));
}

/// `sim:` for both streams: the command line starts the virtual rig and records it.
#[test]
fn acquire_from_the_built_in_rig() {
    let dir = tempfile::tempdir().unwrap();
    let sched = dir.path().join("schedule.toml");
    std::fs::write(
        &sched,
        "format = \"wtdaq-schedule/1\"\nwind_off_s = 11.0\ntransition_s = 4.0\n\
         [[setpoint]]\nq_pa = 120.0\nhold_s = 12.0\n[[setpoint]]\nq_pa = 400.0\nhold_s = 12.0\n",
    )
    .unwrap();
    let run = dir.path().join("c").join("sphere-a0");
    let o = support::cli::cmd()
        .args(["acquire", "--loadcell", &format!("sim:?speed=30&seed=3&schedule={}", sched.display())])
        .args(["--tunnel", "sim:", "--out", run.to_str().unwrap(), "--quiet"])
        .args(["--kind", "model", "--model", "sphere", "--diameter", "0.08", "--alpha", "0", "--beta", "0"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let res = wtdaq::reduce::reduce_campaign(&dir.path().join("c"), &Default::default()).unwrap();
    // Two holds above 1.2 psf, no tare (the sting's drag is in the coefficient).
    assert_eq!(res.points.len(), 2, "{:?}", res.warnings);
    assert!(res.points.iter().all(|p| p.drift_corrected && p.cd > 0.4), "{:?}", res.points);
    let o = support::cli::cmd()
        .args(["acquire", "--loadcell", "sim:", "--tunnel", "tcp://127.0.0.1:9?format=tunnel-text"])
        .args(["--out", dir.path().join("x").to_str().unwrap(), "--kind", "tare", "--model", "sting"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("both --loadcell and --tunnel"));
}

/// `WTDAQ_LOG=debug`: the daemon's diagnostics (connections, the run
/// created, the shutdown steps) go to stderr; stdout holds the summary only.
#[test]
fn wtdaq_log_debug_writes_diagnostics_to_stderr() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("c").join("sphere-a0");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_wtdaq"))
        .env("WTDAQ_LOG", "debug")
        .args(["acquire", "--loadcell", "sim:?speed=20&seed=1", "--tunnel", "sim:", "--duration", "1.5"])
        .args(["--out", run.to_str().unwrap(), "--quiet", "--live", "off"])
        .args(["--kind", "model", "--model", "sphere", "--diameter", "0.08"])
        .output()
        .unwrap();
    let (out, err) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "{err}");
    for want in ["connecting", "connected", "run created", "stopping", "the run is written and synced"] {
        assert!(err.contains(want), "no `{want}` in stderr:\n{err}");
    }
    assert!(err.contains("DEBUG") && err.contains("INFO"), "{err}");
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 1, "stdout is the summary only:\n{out}");
    assert!(lines[0].starts_with(run.to_str().unwrap()), "{out}");

    // Without WTDAQ_LOG nothing of that is logged.
    let run2 = dir.path().join("c").join("sphere-a1");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_wtdaq"))
        .env_remove("WTDAQ_LOG")
        .args(["acquire", "--loadcell", "sim:?speed=20&seed=1", "--tunnel", "sim:", "--duration", "1"])
        .args(["--out", run2.to_str().unwrap(), "--quiet", "--live", "off"])
        .args(["--kind", "model", "--model", "sphere", "--diameter", "0.08"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("connecting") && !err.contains("DEBUG") && !err.contains(" INFO "), "{err}");
}

/// A stderr whose reader went away while `WTDAQ_LOG=debug` logs: the writes
/// fail and are dropped, and the run is recorded and finalised all the same.
#[test]
fn a_closed_stderr_does_not_end_a_logged_recording() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("c").join("sphere-a0");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_wtdaq"))
        .env("WTDAQ_LOG", "trace")
        .args(["acquire", "--loadcell", "sim:?speed=20&seed=2", "--tunnel", "sim:", "--duration", "1.5"])
        .args(["--out", run.to_str().unwrap(), "--live", "off"])
        .args(["--kind", "model", "--model", "sphere", "--diameter", "0.08"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stderr.take()); // the reader of stderr is gone from the start
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{:?}", o.status);
    let meta: toml::Table = std::fs::read_to_string(run.join("run.toml")).unwrap().parse().unwrap();
    assert!(meta["recorded"]["stop_reason"].as_str().unwrap().contains("--duration"), "{meta:?}");
    assert!(String::from_utf8_lossy(&o.stdout).starts_with(run.to_str().unwrap()));
}
