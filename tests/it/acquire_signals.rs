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
