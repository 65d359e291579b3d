//! What an operator at the tunnel relies on, against a real `wtdaq acquire`
//! on the virtual rig: the schedule tracker runs from the samples recorded,
//! whether or not the console is served, so a `--live off` run writes the
//! same `setpoint` events and the same planned-against-taken summary with
//! the real held times; a run ended by the rig's schedule says so; and a
//! mark adds a point (flagged, and warned about when q was not steady in
//! it), never silently removing the automatic ones.

use std::io::Read;
use std::process::Stdio;
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::support::cli::run;
use crate::support::live::{Acquire, http, json_of, start_acquire};
use crate::support::write_schedule;
use wtdaq::record::{RunMeta, read_events};
use wtdaq::reduce::PlateauSource;

/// The held time of set-point `i` in the planned-against-taken lines.
fn held_of(err: &str, i: usize) -> f64 {
    let line = err
        .lines()
        .find(|l| l.trim_start().starts_with(&format!("{i}. q")))
        .unwrap_or_else(|| panic!("no line for set-point {i}: {err}"));
    let after = line.split("held").nth(1).unwrap_or_else(|| panic!("{line}"));
    after.split_whitespace().next().unwrap().parse().unwrap()
}

/// `--live off` with `--schedule`: `setpoint` events in events.csv, every
/// set-point taken and held as long as the rig held it, and the stop reason
/// names the rig's schedule, not a `--duration` nobody gave.
#[test]
fn the_schedule_is_tracked_without_the_console() {
    let dir = tempfile::tempdir().unwrap();
    // The plan asks for 5 s holds; the rig holds each q for 12 s.
    let plan = dir.path().join("plan.toml");
    write_schedule(&plan, &[(150.0, 5.0), (400.0, 5.0)]);
    let rig = dir.path().join("rig.toml");
    write_schedule(&rig, &[(150.0, 12.0), (400.0, 12.0)]);
    let out = dir.path().join("c").join("sting-a0");
    let o = run(&[
        "acquire",
        "--loadcell",
        &format!("sim:?speed=8&seed=3&schedule={}", rig.display()),
        "--tunnel",
        "sim:",
        "--out",
        out.to_str().unwrap(),
        "--kind",
        "tare",
        "--schedule",
        plan.to_str().unwrap(),
        "--live",
        "off",
        "--quiet",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("live console off"), "{err}");

    let (events, _) = read_events(&out.join("events.csv")).unwrap();
    let held: Vec<_> = events.iter().filter(|e| e.kind == "setpoint").map(|e| e.detail.as_str()).collect();
    assert_eq!(held.len(), 2, "{events:?}");
    assert!(held[0].starts_with("set-point 1 (q 150.0 Pa) held 5 s"), "{held:?}");
    assert!(held[1].starts_with("set-point 2 (q 400.0 Pa) held 5 s"), "{held:?}");

    assert!(err.contains("schedule: 2 set-points planned, 2 taken as points"), "{err}");
    for i in [1, 2] {
        // A set-point counts as held once the hold is complete: at least 5 s,
        // and never more than the rig held it.
        let h = held_of(&err, i);
        assert!((5.0..=12.0).contains(&h), "set-point {i} held {h} s: {err}");
    }

    let meta = RunMeta::load(&out).unwrap();
    let reason = meta.extra["recorded"]["stop_reason"].as_str().unwrap().to_owned();
    assert!(reason.contains("schedule ended") && !reason.contains("--duration"), "{reason}");
    assert!(stdout.contains("schedule ended") && !stdout.contains("--duration"), "{stdout}");
}

/// Poll the status (a bounded wait on the endpoint under test: the rig's
/// schedule is time) until `want` holds; the status that satisfied it.
fn status_until(url: &str, what: &str, want: impl Fn(&Value) -> bool) -> Value {
    let t0 = Instant::now();
    loop {
        let st = json_of(url, "/api/status");
        if want(&st) {
            return st;
        }
        assert!(t0.elapsed() < Duration::from_secs(30), "waited 30 s for {what}: {st}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// One marked window across a 263 -> 659 Pa ramp: an extra point flagged
/// marked and not steady, said in a warning; both automatic points stay,
/// live and offline, and both set-points count as taken.
#[test]
fn a_mark_across_a_ramp_adds_a_flagged_point() {
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("plan.toml");
    write_schedule(&plan, &[(263.0, 5.0), (659.0, 5.0)]);
    let rig = dir.path().join("rig.toml");
    write_schedule(&rig, &[(263.0, 14.0), (659.0, 14.0)]);
    let campaign = dir.path().join("c");
    let out = campaign.join("sphere-a0");
    let Acquire { mut child, url, stderr: rx, .. } = start_acquire(
        &[
            "--loadcell",
            &format!("sim:?speed=6&seed=4&schedule={}", rig.display()),
            "--tunnel",
            "sim:",
            "--out",
            out.to_str().unwrap(),
            "--model",
            "sphere",
            "--schedule",
            plan.to_str().unwrap(),
            "--live",
            "127.0.0.1:0",
            "--quiet",
            "--json",
        ],
        Stdio::piped(),
    );
    assert_eq!(json_of(&url, "/api/status")["marks"], "add");
    // Set-point 1 held: mark start while q is still at 263 Pa.
    status_until(&url, "set-point 1 held", |s| s["setpoint"]["index"] == 2);
    let (code, _, body) = http(&url, "POST", "/api/mark?kind=start", &[], "");
    assert_eq!(code, 200, "{body}");
    // Up at 659 Pa and steady: mark end.
    status_until(&url, "q steady at 659 Pa", |s| {
        s["steady"] == true && s["q_pa"].as_f64().is_some_and(|q| q > 600.0)
    });
    let (code, _, body) = http(&url, "POST", "/api/mark?kind=end", &[], "");
    assert_eq!(code, 200, "{body}");

    let mut stdout = String::new();
    child.stdout.take().unwrap().read_to_string(&mut stdout).unwrap();
    let st = child.wait().unwrap();
    let err = rx.iter().collect::<Vec<_>>().join("\n");
    assert!(st.success(), "{err}");
    assert!(err.contains("schedule: 2 set-points planned, 2 taken as points"), "{err}");
    let summary: Value = serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("{e}: {stdout}"));
    let live: Vec<&str> =
        summary["live"]["points"].as_array().unwrap().iter().map(|p| p["window"].as_str().unwrap()).collect();
    assert_eq!(live, ["detected", "marked-not-steady", "detected"], "{}", summary["live"]["points"]);

    // Offline: the same three points, and the warning that names the window.
    let res = wtdaq::reduce::reduce_campaign(&campaign, &Default::default()).unwrap();
    let windows: Vec<PlateauSource> = res.points.iter().map(|p| p.window).collect();
    assert_eq!(
        windows,
        [PlateauSource::Detected, PlateauSource::MarkedNotSteady, PlateauSource::Detected],
        "{:?}",
        res.points.iter().map(|p| (p.q_pa, p.t_start_s, p.t_end_s)).collect::<Vec<_>>()
    );
    let auto: Vec<f64> =
        res.points.iter().filter(|p| p.window == PlateauSource::Detected).map(|p| p.q_pa).collect();
    assert!((auto[0] - 263.0).abs() < 10.0 && (auto[1] - 659.0).abs() < 20.0, "{auto:?}");
    let w: Vec<String> =
        res.warnings.iter().map(ToString::to_string).filter(|w| w.contains("not steady")).collect();
    assert_eq!(w.len(), 1, "{:?}", res.warnings);
    assert!(w[0].starts_with("sphere-a0: the marked window"), "{w:?}");
}

/// The console's mark endpoint: a body beyond the cap is refused with 413
/// and never echoed; a token with `&` and `+` is printed percent-encoded so
/// that the printed address works as given; and a mark answered just before
/// SIGTERM is in events.csv.
#[test]
fn marks_are_capped_tokens_encoded_and_the_last_mark_kept() {
    let dir = tempfile::tempdir().unwrap();
    let sched = dir.path().join("s.toml");
    write_schedule(&sched, &[(300.0, 60.0)]);
    let out = dir.path().join("c").join("sting-a0");
    let Acquire { child, url, stderr: rx, .. } = start_acquire(
        &[
            "--loadcell",
            &format!("sim:?speed=2&seed=6&schedule={}", sched.display()),
            "--tunnel",
            "sim:",
            "--out",
            out.to_str().unwrap(),
            "--kind",
            "tare",
            "--live",
            "0.0.0.0:0",
            "--live-token",
            "p&q+r",
            "--quiet",
        ],
        Stdio::piped(),
    );
    let (base, token) = url.split_once("?token=").expect("the token is printed");
    assert_eq!(token, "p%26q%2Br", "{url}");
    let (code, _, body) = http(base, "POST", &format!("/api/mark?kind=start&token={token}"), &[], "");
    assert_eq!(code, 200, "the printed token is the token: {body}");
    let big = "x".repeat(100_000);
    let (code, _, body) = http(base, "POST", &format!("/api/mark?token={token}"), &[], &big);
    assert_eq!(code, 413, "{}", &body[..body.len().min(200)]);
    assert!(body.len() < 1000, "the body is not echoed: {} bytes", body.len());
    let (code, _, body) = http(base, "POST", &format!("/api/mark?token={token}"), &[], &"y".repeat(500));
    assert_eq!(code, 400);
    assert!(body.len() < 300, "a wrong kind is not echoed whole: {body}");
    // Both instruments have delivered (a run without data from one exits
    // non-zero by design); then the last mark, and SIGTERM at once.
    status_until(base, "samples from both instruments", |st| {
        ["loadcell", "tunnel"].iter().all(|s| st[s]["samples"].as_u64().is_some_and(|n| n > 0))
    });
    let (code, _, body) = http(base, "POST", &format!("/api/mark?kind=end&token={token}"), &[], "");
    assert_eq!(code, 200, "{body}");
    let t_end: f64 = serde_json::from_str::<Value>(&body).unwrap()["t_s"].as_f64().unwrap();
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let mut child = child;
    let st = child.wait().unwrap();
    let err = rx.iter().collect::<Vec<_>>().join("\n");
    assert!(st.success(), "{err}");
    let (events, _) = read_events(&out.join("events.csv")).unwrap();
    let marks: Vec<_> = events.iter().filter(|e| e.kind == "mark").collect();
    assert_eq!(marks.len(), 2, "{events:?}");
    assert!(marks[1].detail.starts_with("end") && (marks[1].t_s - t_end).abs() < 1e-5, "{marks:?}");
}

/// Log lines written to a pipe (not a terminal) carry no ANSI colour codes.
#[test]
fn log_lines_on_a_pipe_are_plain() {
    let dir = tempfile::tempdir().unwrap();
    let o = crate::support::cli::cmd()
        .env("WTDAQ_LOG", "info")
        .args(["acquire", "--loadcell", "sim:?speed=8", "--tunnel", "sim:", "--kind", "tare"])
        .arg("--out")
        .arg(dir.path().join("c").join("sting-a0"))
        .args(["--duration", "0.5", "--live", "off", "--quiet"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("INFO"), "info lines are logged: {err}");
    assert!(!err.contains('\u{1b}'), "no escape codes on a pipe: {err:?}");
}
