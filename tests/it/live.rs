//! The live console (docs/contracts.md §7) and schedule-driven runs (§8),
//! against a real `wtdaq acquire` on the virtual rig: every endpoint over
//! real loopback HTTP (JSON keys and units, SSE framing, marks landing in
//! events.csv, the token rule, the loopback default), the run's own copies
//! of its schedule and calibration, the planned-against-taken summary and
//! `wtdaq reduce`'s warnings; and the final live points against `wtdaq
//! reduce`'s for the same run.

use approx::{abs_diff_eq, assert_abs_diff_eq};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::process::{Child, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use crate::support::live::{Acquire, http, json_of, start_acquire};
use crate::support::write_schedule;
use serde_json::Value;
use wtdaq::record::{RunKind, RunMeta, read_events};

fn finish(mut child: Child, rx: mpsc::Receiver<String>) -> (String, String) {
    let mut out = String::new();
    child.stdout.take().unwrap().read_to_string(&mut out).unwrap();
    let st = child.wait().unwrap();
    let err: Vec<String> = rx.iter().collect();
    let err = err.join("\n");
    assert!(st.success(), "{err}");
    (out, err)
}

/// Read SSE from `/api/stream` for `secs`: the frames as (event, data).
/// `subscribed` hears once the first frame has come (the stream is live).
fn read_stream(url: &str, secs: f64, subscribed: mpsc::Sender<()>) -> (String, Vec<(String, String)>) {
    let host = url.trim_start_matches("http://").trim_end_matches('/').to_owned();
    let mut s = TcpStream::connect(&host).unwrap();
    s.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
    write!(s, "GET /api/stream HTTP/1.1\r\nHost: {host}\r\nAccept: text/event-stream\r\n\r\n").unwrap();
    let t0 = Instant::now();
    let mut raw = Vec::new();
    let mut buf = [0u8; 65536];
    while t0.elapsed().as_secs_f64() < secs {
        match s.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => {
                raw.extend_from_slice(&buf[..n]);
                if raw.windows(7).any(|w| w == b"\ndata: ") {
                    let _ = subscribed.send(());
                }
            }
            Err(_) => {}
        }
    }
    let text = String::from_utf8_lossy(&raw).into_owned();
    let (head, body) = text.split_once("\r\n\r\n").unwrap();
    // Chunked transfer: strip the chunk-size lines (hex alone on a line).
    let mut frames = Vec::new();
    let (mut ev, mut data) = (String::new(), String::new());
    for line in body.split("\r\n").flat_map(|c| c.split('\n')) {
        if let Some(e) = line.strip_prefix("event: ") {
            ev = e.to_owned();
        } else if let Some(d) = line.strip_prefix("data: ") {
            data = d.to_owned();
        } else if line.is_empty() && !ev.is_empty() && !data.is_empty() {
            frames.push((std::mem::take(&mut ev), std::mem::take(&mut data)));
        }
    }
    (head.to_ascii_lowercase(), frames)
}

/// Every endpoint during a schedule-driven run on the virtual rig, then the
/// run's own copies, the planned-against-taken summary and the reduction's
/// warning for the set-point that was planned but never run.
#[test]
fn the_console_serves_a_schedule_driven_run() {
    let dir = tempfile::tempdir().unwrap();
    // The plan: 120 Pa then 400 Pa; the tunnel (the rig) only runs 400 Pa.
    let plan = dir.path().join("plan.toml");
    write_schedule(&plan, &[(120.0, 12.0), (400.0, 12.0)]);
    let tunnel = dir.path().join("tunnel.toml");
    write_schedule(&tunnel, &[(400.0, 24.0)]);
    let campaign = dir.path().join("c");
    let run = campaign.join("sphere-a0");
    let Acquire { child, url, stderr: rx, before } = start_acquire(
        &[
            "--loadcell",
            &format!("sim:?speed=8&seed=5&schedule={}", tunnel.display()),
            "--tunnel",
            "sim:",
            "--out",
            run.to_str().unwrap(),
            "--model",
            "sphere",
            "--schedule",
            plan.to_str().unwrap(),
            "--live",
            "127.0.0.1:0",
            "--quiet",
        ],
        Stdio::piped(),
    );
    assert!(url.starts_with("http://127.0.0.1:"), "{url}");

    // The page: self-contained, updating from the stream.
    let (code, head, page) = http(&url, "GET", "/", &[], "");
    assert_eq!(code, 200);
    assert!(head.contains("text/html"), "{head}");
    assert!(page.contains("<canvas") && page.contains("api/stream"), "the page draws and streams");
    for external in ["src=\"http", "href=\"http", "@import", "<link"] {
        assert!(!page.contains(external), "the page loads nothing from the network: found {external}");
    }

    // Status while q is up (the rig holds 400 Pa from about 1.9 s to 4.9 s of host time).
    let t0 = Instant::now();
    let mut st = json_of(&url, "/api/status");
    while t0.elapsed() < Duration::from_secs(15)
        && !(st["q_pa"].as_f64().unwrap_or(0.0) > 300.0 && st["steady"] == true)
    {
        // A bounded poll of the endpoint under test; the rig's schedule is time.
        std::thread::sleep(Duration::from_millis(100));
        st = json_of(&url, "/api/status");
    }
    assert_eq!(st["run_id"], "sphere-a0");
    let q_pa = st["q_pa"].as_f64().expect("q_pa");
    assert!(abs_diff_eq!(q_pa, 400.0, epsilon = 40.0), "{st}");
    assert!(
        abs_diff_eq!(st["q_psf"].as_f64().unwrap(), q_pa / 47.880259, epsilon = 1e-6),
        "q_psf is q_pa in psf: {st}"
    );
    let t_c = st["t_c"].as_f64().unwrap();
    assert!((0.0..50.0).contains(&t_c), "t_c in °C: {st}");
    let rho = st["rho_kgm3"].as_f64().unwrap();
    assert!((0.9..1.4).contains(&rho), "rho in kg/m³: {st}");
    let v = st["v_ms"].as_f64().unwrap();
    assert!(abs_diff_eq!(v, (2.0 * q_pa / rho).sqrt(), epsilon = 1.0), "v = sqrt(2q/rho) in m/s: {st}");
    for s in ["loadcell", "tunnel"] {
        assert_eq!(st[s]["connected"], true, "{st}");
        for k in ["rate_hz", "samples", "lost"] {
            assert!(st[s][k].is_number(), "{s}.{k}: {st}");
        }
    }
    let lc_rate = st["loadcell"]["rate_hz"].as_f64().unwrap();
    assert!(abs_diff_eq!(lc_rate, 10_000.0, epsilon = 1500.0), "load-cell rate in run-time Hz: {st}");
    let tn_rate = st["tunnel"]["rate_hz"].as_f64().unwrap();
    assert!(abs_diff_eq!(tn_rate, 1000.0, epsilon = 150.0), "{st}");
    assert_eq!(st["forces_n"].as_array().unwrap().len(), 3);
    assert_eq!(st["torques_nm"].as_array().unwrap().len(), 3);
    // Drag of sphere and sting at 400 Pa, along the free stream (body y at α = β = 0):
    // at least the sphere's C_D q S (C_D ≈ 0.4), and far above the cross loads.
    let f: Vec<f64> = (0..3).map(|i| st["forces_n"][i].as_f64().unwrap()).collect();
    assert!(f[1].abs() > 0.4 * q_pa * std::f64::consts::PI * 0.04 * 0.04, "{st}");
    assert!(f[1].abs() > 10.0 * f[0].abs().max(f[2].abs()), "{st}");
    let pct = st["load_pct"].as_array().unwrap();
    assert_eq!(pct.len(), 6);
    assert!(pct.iter().all(|p| p.as_f64().is_some_and(|p| (0.0..100.0).contains(&p))), "{st}");
    assert!(st["steady_s"].as_f64().unwrap() >= 1.0, "{st}");
    // The console has moved past the set-point the tunnel skipped.
    let sp = &st["setpoint"];
    assert_eq!(sp["index"], 2, "{st}");
    assert_eq!(sp["q_pa"], 400.0);
    assert_abs_diff_eq!(sp["q_psf"].as_f64().unwrap(), 400.0 / 47.880259, epsilon = 1e-6);
    assert_eq!(sp["hold_s"], 12.0);
    let (held, rem) = (sp["held_s"].as_f64().unwrap(), sp["remaining"].as_f64().unwrap());
    assert!(
        held > 0.0 && abs_diff_eq!(held + rem, 12.0, epsilon = 1e-9),
        "remaining counts the hold down: {sp}"
    );
    assert!(st["points"].is_array());

    // SSE: the status at least 5 times a second, well framed, and each
    // event as it is recorded (a mark posted while listening).
    let u = url.clone();
    let (subscribed, live) = mpsc::channel();
    let listener = std::thread::spawn(move || read_stream(&u, 1.2, subscribed));
    live.recv_timeout(Duration::from_secs(5)).expect("no SSE frame within 5 s");
    let (code, _, body) = http(&url, "POST", "/api/mark", &[], "start");
    assert_eq!(code, 200, "{body}");
    let m: Value = serde_json::from_str(&body).unwrap();
    assert_eq!(m["kind"], "mark");
    assert!(m["detail"].as_str().unwrap().starts_with("start"));
    let t_start = m["t_s"].as_f64().unwrap();
    let (head, frames) = listener.join().unwrap();
    assert!(head.contains("text/event-stream"), "{head}");
    let statuses: Vec<Value> =
        frames.iter().filter(|(e, _)| e == "status").map(|(_, d)| serde_json::from_str(d).unwrap()).collect();
    assert!(statuses.len() >= 6, "{} status frames in 1.2 s", statuses.len());
    assert!(statuses.iter().all(|s| s["run_id"] == "sphere-a0" && s["t_s"].is_number()));
    let ts: Vec<f64> = statuses.iter().map(|s| s["t_s"].as_f64().unwrap()).collect();
    assert!(ts.windows(2).all(|w| w[1] >= w[0]), "run time goes forward: {ts:?}");
    let ev: Vec<Value> =
        frames.iter().filter(|(e, _)| e == "event").map(|(_, d)| serde_json::from_str(d).unwrap()).collect();
    assert!(
        ev.iter().any(|e| e["kind"] == "mark" && e["detail"].as_str().unwrap().starts_with("start")),
        "{ev:?}"
    );

    // The end mark by query; a wrong kind is refused.
    let (code, _, body) = http(&url, "POST", "/api/mark?kind=end", &[], "");
    assert_eq!(code, 200, "{body}");
    let (code, _, body) = http(&url, "POST", "/api/mark?kind=sideways", &[], "");
    assert_eq!(code, 400);
    assert!(body.contains("`start` or `end`"), "{body}");
    // The whole-run history for the charts.
    let h = json_of(&url, "/api/history");
    assert!(h["rows"].as_array().unwrap().len() > 10 && h["rows"][0].as_array().unwrap().len() == 8, "{h}");

    let (_, err) = finish(child, rx);
    // Planned against taken: set-point 1 never ran.
    assert!(err.contains("schedule: 2 set-points planned, 1 taken as points"), "{err}");
    assert!(err.lines().any(|l| l.contains(" 1. q") && l.contains("NO POINT")), "{err}");
    let before = before.join("\n");
    assert!(before.contains("pre-flight: will record") && before.contains("2 set-points"), "{before}");
    assert!(before.contains("no --tare-run"), "{before}");

    let (events, _) = read_events(&run.join("events.csv")).unwrap();
    let marks: Vec<_> = events.iter().filter(|e| e.kind == "mark").collect();
    assert_eq!(marks.len(), 2, "{events:?}");
    assert!(marks[0].detail.starts_with("start") && marks[1].detail.starts_with("end"));
    assert_abs_diff_eq!(marks[0].t_s, t_start, epsilon = 1e-5);

    // The run keeps its schedule and its calibration.
    let meta = RunMeta::load(&run).unwrap();
    assert_eq!(meta.extra["schedule"].as_str(), Some("schedule.toml"));
    assert_eq!(std::fs::read(run.join("schedule.toml")).unwrap(), std::fs::read(&plan).unwrap());
    assert_eq!(meta.calibration.as_deref(), Some("calibration.cal"));
    let (cal_sha256, _) = wtdaq::digest::sha256_file(&run.join("calibration.cal")).unwrap();
    assert_eq!(meta.extra["calibration_sha256"].as_str(), Some(cal_sha256.as_str()));
    wtdaq::calibration::Calibration::load(run.join("calibration.cal")).unwrap();

    // wtdaq reduce names the run and the planned set-point without a point.
    let res = wtdaq::reduce::reduce_campaign(&campaign, &Default::default()).unwrap();
    let w: Vec<_> =
        res.warnings.iter().map(ToString::to_string).filter(|w| w.contains("planned set-point")).collect();
    assert_eq!(w.len(), 1, "{:?}", res.warnings);
    assert!(w[0].starts_with("sphere-a0: planned set-point 1 (q 120.0 Pa"), "{w:?}");
}

/// Beyond loopback a mark needs the token (reading does not); the default
/// address is loopback.
#[test]
fn the_token_rule_and_the_loopback_default() {
    let dir = tempfile::tempdir().unwrap();
    let sched = dir.path().join("s.toml");
    write_schedule(&sched, &[(300.0, 20.0)]);
    let sim = format!("sim:?speed=8&seed=2&schedule={}", sched.display());
    let base = |out: &str| {
        vec![
            "--loadcell".to_owned(),
            sim.clone(),
            "--tunnel".into(),
            "sim:".into(),
            "--out".into(),
            dir.path().join("c").join(out).display().to_string(),
            "--kind".into(),
            "tare".into(),
            "--quiet".into(),
        ]
    };
    let mut a = base("sting-a0");
    a.extend(["--live".into(), "0.0.0.0:0".into()]);
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    let Acquire { child, url, stderr: rx, .. } = start_acquire(&a, Stdio::piped());
    let (url, token) = url.split_once("?token=").expect("a generated token is printed");
    assert!(token.len() >= 16, "{token}");
    assert_eq!(json_of(url, "/api/status")["kind"], "tare", "reading needs no token");
    let (code, _, body) = http(url, "POST", "/api/mark", &[], "start");
    assert_eq!(code, 401, "{body}");
    assert!(body.contains("token"), "{body}");
    let (code, _, _) = http(url, "POST", "/api/mark?kind=start&token=wrong", &[], "");
    assert_eq!(code, 401);
    let (code, _, body) = http(url, "POST", &format!("/api/mark?kind=start&token={token}"), &[], "");
    assert_eq!(code, 200, "{body}");
    let bearer = format!("Bearer {token}");
    let (code, _, body) = http(url, "POST", "/api/mark", &[("Authorization", &bearer)], "end");
    assert_eq!(code, 200, "{body}");

    // No --live: the default address, on loopback (or a free loopback port if 8750 is taken).
    let b = base("sting-a1");
    let b: Vec<&str> = b.iter().map(String::as_str).collect();
    let Acquire { child: child2, url: url2, stderr: rx2, .. } = start_acquire(&b, Stdio::piped());
    assert!(url2.starts_with("http://127.0.0.1:") && !url2.contains("token"), "{url2}");
    let (code, _, _) = http(&url2, "POST", "/api/mark", &[], "start");
    assert_eq!(code, 200, "on loopback anyone on the machine may mark");
    finish(child, rx);
    finish(child2, rx2);
    let (events, _) = read_events(&dir.path().join("c/sting-a0/events.csv")).unwrap();
    assert_eq!(events.iter().filter(|e| e.kind == "mark").count(), 2, "the refused marks were not written");
}

/// The final live points are `wtdaq reduce`'s points for the same run, tare included.
#[test]
fn final_live_points_equal_the_offline_reduction() {
    use wtdaq::acquire::ConsoleSetup;
    use wtdaq::acquire::{AcquireConfig, acquire};
    use wtdaq::sim::{ClockStart, Rig, RigConfig, SimSchedule};

    let dir = tempfile::tempdir().unwrap();
    let campaign = dir.path().join("c");
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
    let schedule = SimSchedule {
        wind_off_s: 10.0,
        transition_s: 4.0,
        setpoints: [150.0, 450.0].iter().map(|&q| (q, 10.0)).collect(),
    };
    let speed = 10.0;
    let mut live = Vec::new();
    for (id, model, tare) in [("sting-a0", "sting", None), ("sphere-a0", "sphere", Some("sting-a0"))] {
        let rig = Rig::start(RigConfig {
            model: model.into(),
            schedule: schedule.clone(),
            speed,
            seed: 11,
            clock: ClockStart::FirstConnect,
            cal_path: Some(dir.path().join(format!("{id}.cal"))),
            ..RigConfig::default()
        })
        .unwrap();
        let kind = if tare.is_none() { RunKind::Tare } else { RunKind::Model };
        let mut meta = RunMeta::new(id.parse().unwrap(), kind, model);
        meta.diameter_m = (kind == RunKind::Model).then_some(rig.diameter_m);
        meta.tare_run = tare.map(String::from);
        let out = campaign.join(id);
        let (setup, notes) = ConsoleSetup::for_run(&meta, &out, None).unwrap();
        if kind == RunKind::Model {
            assert!(
                setup.tare.is_some() && notes.is_empty(),
                "the tare run is read from the campaign: {notes:?}"
            );
        }
        let mut cfg = AcquireConfig::new(&rig.loadcell_uri, &rig.tunnel_uri, &out, meta);
        cfg.duration = Some(Duration::from_secs_f64((rig.duration_s - 2.0) / speed));
        cfg.signals = false;
        cfg.console = Some(setup);
        cfg.live = Some(("127.0.0.1:0".into(), None));
        let s = rt.block_on(acquire(cfg, None)).unwrap();
        live = s.live.unwrap().points;
    }
    let res = wtdaq::reduce::reduce_campaign(&campaign, &Default::default()).unwrap();
    let offline: Vec<_> = res.points.iter().filter(|p| p.run_id == "sphere-a0").collect();
    assert_eq!(live.len(), 2, "{live:?}");
    assert_eq!(live.len(), offline.len());
    for (l, o) in live.iter().zip(&offline) {
        assert_eq!(l.point, o.point);
        assert_eq!((l.t_start_s, l.t_end_s), (o.t_start_s, o.t_end_s), "the same window");
        assert_eq!(l.tare, o.tare);
        assert_eq!(l.drift_corrected, o.drift_corrected);
        assert_eq!(l.samples_loadcell, o.samples_loadcell);
        // Equal up to the rounding of the numbers in the CSV files (1e-6 N).
        assert!(abs_diff_eq!(l.cd, o.cd, epsilon = 1e-6), "cd {} vs {}", l.cd, o.cd);
        assert!(abs_diff_eq!(l.u_cd, o.u_cd, epsilon = 1e-6), "u_cd {} vs {}", l.u_cd, o.u_cd);
        assert!(
            abs_diff_eq!(l.re_eff, o.re_eff, epsilon = 1e-6 * o.re_eff),
            "re_eff {} vs {}",
            l.re_eff,
            o.re_eff
        );
        assert!(abs_diff_eq!(l.q_pa, o.q_pa, epsilon = 1e-9), "q {} vs {}", l.q_pa, o.q_pa);
    }
}
