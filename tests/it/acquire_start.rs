//! What may and may not stop `wtdaq acquire` from recording, against the
//! real binary on the virtual rig: a tare run that cannot be read is a
//! warning (the model run is recorded, its live points untared and
//! flagged); every option, address and token is checked before the run
//! folder exists, so a refused start leaves nothing a retry trips on; and a
//! run that ends with no data from an instrument, however it ends, is an
//! error that `run.toml` names.

use std::path::Path;
use std::process::Stdio;

use crate::support::cli::run;
use crate::support::live::{Acquire, json_of, start_acquire};
use crate::support::{RunSpec, write_run};
use wtdaq::record::{RunKind, RunMeta, read_events};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A small tare run `sting-a0` in `campaign` (1 kHz load cell, one set-point).
fn small_tare(campaign: &Path) -> std::path::PathBuf {
    let mut t = RunSpec::new("sting-a0", RunKind::Tare, "sting", None);
    t.loadcell_hz = 1000.0;
    t.tunnel_hz = 100.0;
    t.setpoints_pa = vec![250.0];
    t.hold_s = 8.0;
    t.wind_off_s = 4.0;
    t.transition_s = 2.0;
    write_run(campaign, &t);
    campaign.join("sting-a0")
}

/// Replace line `n` (1-based) of a file with `with`.
fn spoil_line(path: &Path, n: usize, with: &str) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines[n - 1] = with;
    std::fs::write(path, lines.join("\n") + "\n").unwrap();
}

/// The `info` events of a run that start `warning:`.
fn warnings_in(run: &Path) -> Vec<String> {
    let (ev, _) = read_events(&run.join("events.csv")).unwrap();
    ev.into_iter()
        .filter(|e| e.kind == "info" && e.detail.starts_with("warning:"))
        .map(|e| e.detail)
        .collect()
}

/// A tare run with one bad line in its loadcell.csv (console off), or
/// without its tunnel.csv (console on): the model run is recorded anyway,
/// the warning is on stderr, in events.csv and in the console's events, and
/// the live points are flagged "no tare".
#[test]
fn a_tare_run_that_cannot_be_read_never_stops_the_model_run() {
    let tmp = tempfile::tempdir().unwrap();
    let campaign = tmp.path().join("c");
    let tare = small_tare(&campaign);
    spoil_line(&tare.join("loadcell.csv"), 40, "this is not a sample");
    // The reduction refuses the tare run, naming the line: the trap is real.
    let e = wtdaq::reduce::reduce_campaign(&campaign, &Default::default()).map(|_| ()).unwrap_err();
    assert!(format!("{e:#}").contains("40"), "{e:#}");
    let out = campaign.join("sphere-a0");
    let o = run(&[
        "acquire",
        "--loadcell",
        "sim:?speed=8&seed=2",
        "--tunnel",
        "sim:",
        "--out",
        s(&out),
        "--model",
        "sphere",
        "--tare-run",
        "sting-a0",
        "--duration",
        "1",
        "--live",
        "off",
        "--quiet",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "a bad tare run stopped the recording: {err}");
    assert!(err.contains("warning: tare run `sting-a0`") && err.contains("cannot be read"), "{err}");
    let w = warnings_in(&out);
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(w[0].contains("tare run `sting-a0`") && w[0].contains("no tare"), "{w:?}");
    let meta = RunMeta::load(&out).unwrap();
    assert!(meta.extra["recorded"]["loadcell"]["samples"].as_integer().unwrap() > 0);

    // The same tare run without its tunnel.csv, with the console served.
    std::fs::remove_file(tare.join("tunnel.csv")).unwrap();
    let out = campaign.join("sphere-a1");
    let Acquire { mut child, url, stderr: rx, before } = start_acquire(
        &[
            "--loadcell",
            "sim:?speed=4&seed=3",
            "--tunnel",
            "sim:",
            "--out",
            s(&out),
            "--model",
            "sphere",
            "--tare-run",
            "sting-a0",
            "--duration",
            "3",
            "--live",
            "127.0.0.1:0",
            "--quiet",
        ],
        Stdio::null(),
    );
    assert!(before.iter().any(|l| l.starts_with("warning: tare run `sting-a0`")), "{before:?}");
    let st = json_of(&url, "/api/status");
    assert_eq!(st["tare"], "no tare", "{st}");
    let shown = st["events"].as_array().unwrap().iter().any(|e| {
        e["kind"] == "info" && e["detail"].as_str().is_some_and(|d| d.starts_with("warning: tare run"))
    });
    assert!(shown, "the console shows the warning: {}", st["events"]);
    let status = child.wait().unwrap();
    let rest: Vec<String> = rx.iter().collect();
    assert!(status.success(), "{before:?} {rest:?}");
    assert_eq!(warnings_in(&out).len(), 1);
}

/// Nothing of a run: the folder is absent, or holds no run file and no kept input.
fn no_run_in(out: &Path) -> bool {
    ["run.toml", "loadcell.csv", "tunnel.csv", "events.csv", "calibration.cal", "schedule.toml"]
        .iter()
        .all(|f| std::fs::symlink_metadata(out.join(f)).is_err())
}

/// Bad `--live` addresses, tokens, instrument addresses and schedules are
/// refused before the run folder exists, each naming what is wrong; then a
/// retry with good values (a host name for `--live`) into the same `--out`
/// records.
#[test]
fn every_option_is_checked_before_the_run_folder_exists() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("c").join("sting-a0");
    let bad_sched = tmp.path().join("bad.toml");
    std::fs::write(&bad_sched, "format = \"wtdaq-schedule/1\"\n[[setpoint]]\nq_pa = -5\nhold_s = 10\n")
        .unwrap();
    let missing_cal = tmp.path().join("missing.cal");
    let cal = concat!(env!("CARGO_MANIFEST_DIR"), "/calibration/sim-gamma-si-130-10.cal");
    let lc_tcp = format!("tcp://127.0.0.1:9?format=gauge-frames&cal={cal}");
    let lc_bad_cal = format!("tcp://127.0.0.1:9?format=gauge-frames&cal={}", missing_cal.display());
    let tn_tcp = "tcp://127.0.0.1:9?format=tunnel-text";
    let sim = ["sim:?speed=4", "sim:"];
    let cases: Vec<([&str; 2], Vec<&str>, &str)> = vec![
        (sim, vec!["--live", "127.0.0.1:99999"], "--live `127.0.0.1:99999`"),
        (sim, vec!["--live", ""], "--live ``"),
        (sim, vec!["--live", "[::1]"], "--live `[::1]`"),
        (sim, vec!["--live", "127.0.0.1:0", "--live-token", ""], "--live-token"),
        (sim, vec!["--live", "0.0.0.0:0", "--live-token", "two words"], "--live-token"),
        (["sim:?speed=0", "sim:"], vec![], "speed"),
        ([lc_bad_cal.as_str(), tn_tcp], vec![], "missing.cal"),
        ([lc_tcp.as_str(), "tcp://127.0.0.1:9?format=tunnel-text&baud=9600"], vec![], "--tunnel"),
        (sim, vec!["--schedule", bad_sched.to_str().unwrap()], "--schedule"),
    ];
    for ([lc, tn], extra, names) in &cases {
        let mut args = vec!["acquire", "--out", s(&out), "--kind", "tare", "--duration", "1", "--quiet"];
        args.extend(["--loadcell", *lc, "--tunnel", *tn]);
        if !extra.contains(&"--live") {
            args.extend(["--live", "off"]);
        }
        args.extend(extra.iter().copied());
        let o = run(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{extra:?} was taken: {err}");
        assert!(err.contains(names), "{extra:?}: the error names {names}: {err}");
        assert!(no_run_in(&out), "{extra:?} left a run in {}: {err}", out.display());
    }
    // The retry, with a host name for the console.
    let o = run(&[
        "acquire",
        "--loadcell",
        "sim:?speed=4",
        "--tunnel",
        "sim:",
        "--out",
        s(&out),
        "--kind",
        "tare",
        "--duration",
        "1",
        "--live",
        "localhost:0",
        "--quiet",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "the retry into the same --out failed: {err}");
    assert!(err.lines().any(|l| l.starts_with("live: http://")), "{err}");
    assert!(RunMeta::load(&out).unwrap().extra["recorded"]["loadcell"]["samples"].as_integer().unwrap() > 0);
}

/// A TCP peer that accepts connections and never sends, for `hold`.
fn silent_peer(hold: std::time::Duration) -> (String, std::thread::JoinHandle<()>) {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = l.local_addr().unwrap().to_string();
    let h = std::thread::spawn(move || {
        let mut held = Vec::new();
        let t0 = std::time::Instant::now();
        while t0.elapsed() < hold {
            if let Some(s) = crate::support::acquire::accept_within(&l, hold - t0.elapsed().min(hold)) {
                held.push(s);
            }
        }
    });
    (addr, h)
}

/// A silent load cell beside a tunnel that streams, ended by `--duration`
/// long before the stall timeout: the exit status is non-zero, the error
/// names the load cell, and run.toml says `no_data = ["loadcell"]`.
#[test]
fn a_run_without_data_from_an_instrument_fails_however_it_ends() {
    let tmp = tempfile::tempdir().unwrap();
    let (lc, h1) = silent_peer(std::time::Duration::from_secs(8));
    let (lines, _) = crate::support::acquire::tunnel_lines(4000, &[]);
    let (tn, h2) = crate::support::acquire::tunnel_peer(lines, std::time::Duration::from_secs(8));
    let cal = concat!(env!("CARGO_MANIFEST_DIR"), "/calibration/sim-gamma-si-130-10.cal");
    let out = tmp.path().join("c").join("sting-a0");
    let o = run(&[
        "acquire",
        "--loadcell",
        &format!("tcp://{lc}?format=gauge-frames&cal={cal}"),
        "--tunnel",
        &format!("tcp://{tn}?format=tunnel-text"),
        "--out",
        s(&out),
        "--kind",
        "tare",
        "--duration",
        "1",
        "--stall-timeout",
        "30",
        "--live",
        "off",
        "--quiet",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "a run without load-cell data exited 0: {err}");
    assert!(err.contains("no data from the load cell"), "{err}");
    let meta = RunMeta::load(&out).unwrap();
    let rec = meta.extra["recorded"].as_table().unwrap();
    assert_eq!(rec["no_data"].as_array().unwrap(), &[toml::Value::String("loadcell".into())]);
    assert!(rec["stop_reason"].as_str().unwrap().contains("--duration"), "{rec:?}");
    assert!(rec["tunnel"]["samples"].as_integer().unwrap() > 0, "{rec:?}");
    drop((h1, h2));
}
