//! The live console in a real headless Chromium (what an operator sees): during a run on
//! the virtual rig, the page's own scripts must fill the DOM with numbers
//! that update and agree with `/api/status`; a screenshot is kept for a
//! person to look at. Ignored by `cargo test` (a machine may have no
//! Chromium); `.ci/run` installs Chromium with `scripts/install-chromium.sh`
//! and runs this with `cargo test --test live_browser -- --ignored`.
//!
//! A binary of its own, apart from `tests/it`, because it is the one test
//! run alone: `--ignored` on `tests/it` would also run that binary's slow
//! ignored tests, and CI runs this one only once Chromium is installed.

#[path = "it/support/mod.rs"]
mod support;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;
use support::live::{Acquire, json_of, start_acquire};

/// Chromium on PATH, as Debian (`chromium`) or others (`chromium-browser`) name it.
fn find_chromium() -> PathBuf {
    let path = std::env::var_os("PATH").unwrap_or_default();
    for dir in std::env::split_paths(&path) {
        for name in ["chromium", "chromium-browser"] {
            let p = dir.join(name);
            if p.is_file() {
                return p;
            }
        }
    }
    panic!(
        "Chromium is not on PATH (neither `chromium` nor `chromium-browser`); run scripts/install-chromium.sh first"
    );
}

/// Run a child to its end, killing it if it takes longer than `limit`
/// (assert_cmd waits on the child's exit with that timeout).
fn run_bounded(mut cmd: Command, limit: Duration) -> Output {
    cmd.stdin(Stdio::null());
    let dbg = format!("{cmd:?}");
    let t0 = Instant::now();
    let o = assert_cmd::Command::from_std(cmd).timeout(limit).output().unwrap();
    assert!(t0.elapsed() < limit, "{dbg} did not finish within {limit:?} and was killed");
    o
}

/// Headless Chromium on the console page, real time: the page's `?selftest`
/// frame keeps it loading, so Chromium acts at its `--timeout` (ms).
fn chromium(exe: &Path, profile: &Path, url: &str, what: &[&str]) -> Output {
    let mut cmd = Command::new(exe);
    cmd.args(["--headless=new", "--disable-gpu", "--no-sandbox", "--no-first-run", "--hide-scrollbars"])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg("--timeout=3000")
        .args(what)
        .arg(format!("{url}?selftest=1"));
    let out = run_bounded(cmd, Duration::from_secs(40));
    assert!(out.status.success(), "chromium failed: {}", String::from_utf8_lossy(&out.stderr));
    out
}

fn status(url: &str) -> Value {
    json_of(url, "/api/status")
}

/// The text of the element with this id in a dumped DOM (`<b id="q_pa" …>TEXT<`).
fn text_of(dom: &str, id: &str) -> String {
    let at = dom.find(&format!("id=\"{id}\"")).unwrap_or_else(|| panic!("no #{id} in the DOM"));
    let rest = &dom[at..];
    let open = rest.find('>').unwrap() + 1;
    let close = rest[open..].find('<').unwrap();
    rest[open..open + close].to_owned()
}

fn number_of(dom: &str, id: &str) -> f64 {
    let t = text_of(dom, id);
    t.parse().unwrap_or_else(|_| panic!("#{id} shows {t:?}, not a number"))
}

/// What the page counted: `<body data-updates="N">`.
fn updates_of(dom: &str) -> u64 {
    let at = dom.find("data-updates=\"").expect("the page's script never updated <body data-updates>") + 14;
    let end = dom[at..].find('"').unwrap();
    dom[at..at + end].parse().unwrap()
}

#[test]
#[ignore = "needs Chromium: run scripts/install-chromium.sh, then cargo test --test live_browser -- --ignored (.ci/run does both)"]
fn the_console_in_headless_chromium_shows_the_live_numbers() {
    let exe = find_chromium();
    let dir = tempfile::tempdir().unwrap();
    // The virtual tunnel: 2 s wind-off, then 400 Pa held for 30 s.
    let schedule = dir.path().join("tunnel.toml");
    std::fs::write(
        &schedule,
        "format = \"wtdaq-schedule/1\"\nwind_off_s = 2.0\ntransition_s = 2.0\n[[setpoint]]\nq_pa = 400.0\nhold_s = 30.0\n",
    )
    .unwrap();
    let run = dir.path().join("c").join("sting-a0");
    let Acquire { mut child, url, stderr: _rx, .. } = start_acquire(
        &[
            "--loadcell",
            &format!("sim:?seed=3&schedule={}", schedule.display()),
            "--tunnel",
            "sim:",
            "--out",
            run.to_str().unwrap(),
            "--kind",
            "tare",
            "--live",
            "127.0.0.1:0",
            "--quiet",
        ],
        Stdio::null(),
    );
    // The console's URL without a trailing `/`.
    let url = url.trim_end_matches('/').to_owned();
    let result = std::panic::catch_unwind(|| {
        // Wait until q is steady at the set-point.
        let t0 = Instant::now();
        loop {
            let st = status(&url);
            if st["steady"] == true && st["q_pa"].as_f64().unwrap_or(0.0) > 300.0 {
                break;
            }
            assert!(t0.elapsed() < Duration::from_secs(20), "q never became steady: {st}");
            std::thread::sleep(Duration::from_millis(100));
        }
        let profile = dir.path().join("chromium-profile");
        let mut shown = Vec::new();
        for _ in 0..2 {
            let out = chromium(&exe, &profile, &url, &["--dump-dom"]);
            let st = status(&url);
            let dom = String::from_utf8_lossy(&out.stdout).into_owned();
            let updates = updates_of(&dom);
            assert!(updates >= 3, "the page showed only {updates} updates in 3 s of real time");
            assert_eq!(text_of(&dom, "run_id"), "sting-a0");
            let (q_pa, q_psf, t_s) =
                (number_of(&dom, "q_pa"), number_of(&dom, "q_psf"), number_of(&dom, "t_s"));
            let q_now = st["q_pa"].as_f64().unwrap();
            // The DOM was dumped just before /api/status was read; q is steady.
            assert!(
                (q_pa - q_now).abs() <= 0.02 * q_now,
                "the page shows q = {q_pa} Pa, /api/status {q_now} Pa"
            );
            assert!((q_psf - q_pa / 47.880259).abs() < 2e-3, "q in psf {q_psf} is not q in Pa {q_pa}");
            let dt = st["t_s"].as_f64().unwrap() - t_s;
            assert!((0.0..3.0).contains(&dt), "the page's t = {t_s} s lags /api/status by {dt} s");
            assert_eq!(text_of(&dom, "steady"), "STEADY");
            shown.push(t_s);
        }
        assert!(shown[1] > shown[0], "the page's t did not advance between two loads: {shown:?}");

        // A screenshot for a person to look at.
        let png = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("live-console-browser.png");
        let _ = std::fs::remove_file(&png);
        chromium(
            &exe,
            &profile,
            &url,
            &[&format!("--screenshot={}", png.display()), "--window-size=1280,900"],
        );
        let bytes = std::fs::read(&png).expect("chromium wrote no screenshot");
        assert!(bytes.starts_with(b"\x89PNG") && bytes.len() > 10_000, "the screenshot is not a picture");
        eprintln!("screenshot: {}", png.display());
    });
    let _ = child.kill();
    let _ = child.wait();
    if let Err(e) = result {
        std::panic::resume_unwind(e);
    }
}
