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

/// The value of an attribute of `<body>` (the page's `data-…` notes for this test).
fn body_attr<'a>(dom: &'a str, name: &str) -> Option<&'a str> {
    let body = &dom[dom.find("<body")?..];
    let body = &body[..body.find('>')?];
    let at = body.find(&format!("{name}=\""))? + name.len() + 2;
    let end = body[at..].find('"')?;
    Some(&body[at..at + end])
}

/// What the page counted: `<body data-updates="N">`.
fn updates_of(dom: &str) -> u64 {
    body_attr(dom, "data-updates")
        .expect("the page's script never updated <body data-updates>")
        .parse()
        .unwrap()
}

fn body_number(dom: &str, name: &str) -> f64 {
    let v = body_attr(dom, name).unwrap_or_else(|| panic!("the page set no {name} on <body>"));
    v.parse().unwrap_or_else(|_| panic!("{name}={v:?} is not a number"))
}

/// The text inside the element with this id, its child elements' text included
/// (each tag read as a space), up to its closing `</div>`.
fn inner_text(dom: &str, id: &str) -> String {
    let at = dom.find(&format!("id=\"{id}\"")).unwrap_or_else(|| panic!("no #{id} in the DOM"));
    let rest = &dom[at..];
    let rest = &rest[rest.find('>').unwrap() + 1..];
    let rest = &rest[..rest.find("</div>").unwrap_or(rest.len())];
    let mut out = String::new();
    let mut in_tag = false;
    for c in rest.chars() {
        match c {
            '<' => {
                in_tag = true;
                out.push(' ');
            }
            '>' => in_tag = false,
            c if !in_tag => out.push(c),
            _ => {}
        }
    }
    out
}

/// The whole seconds in an instruction such as `keep the wind off 7 s more, …`.
fn seconds_in(text: &str, before: &str) -> f64 {
    let at = text.find(before).unwrap_or_else(|| panic!("{text:?} does not say `{before}`")) + before.len();
    let n: String = text[at..].chars().take_while(|c| c.is_ascii_digit()).collect();
    n.parse().unwrap_or_else(|_| panic!("no seconds after `{before}` in {text:?}"))
}

#[test]
#[ignore = "needs Chromium: run scripts/install-chromium.sh, then cargo test --test live_browser -- --ignored (.ci/run does both)"]
fn the_console_in_headless_chromium_shows_the_live_numbers() {
    let exe = find_chromium();
    let dir = tempfile::tempdir().unwrap();
    // The plan the console follows and the virtual tunnel runs: 12 s wind-off,
    // then 400 Pa (8.35 psf) held for 30 s.
    let schedule = dir.path().join("plan.toml");
    std::fs::write(
        &schedule,
        "format = \"wtdaq-schedule/1\"\nwind_off_s = 12.0\ntransition_s = 2.0\n[[setpoint]]\nq_pa = 400.0\nhold_s = 30.0\n",
    )
    .unwrap();
    let run = dir.path().join("c").join("sting-a0");
    let Acquire { mut child, url, stderr: _rx, .. } = start_acquire(
        &[
            "--loadcell",
            "sim:?seed=3",
            "--tunnel",
            "sim:",
            "--schedule",
            schedule.to_str().unwrap(),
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
        let profile = dir.path().join("chromium-profile");
        // The opening wind-off: the badge says WIND OFF, not STEADY, and the
        // instruction counts the window down.
        let t0 = Instant::now();
        loop {
            let st = status(&url);
            if st["wind_off"] == true {
                break;
            }
            assert!(t0.elapsed() < Duration::from_secs(10), "the wind-off was never shown: {st}");
            std::thread::sleep(Duration::from_millis(100));
        }
        let out = chromium(&exe, &profile, &url, &["--dump-dom", "--window-size=1280,800"]);
        let st = status(&url);
        let dom = String::from_utf8_lossy(&out.stdout).into_owned();
        assert!(updates_of(&dom) >= 3, "the page took too few updates: {}", updates_of(&dom));
        assert_eq!(st["wind_off"], true, "the opening wind-off ended before the page was read: {st}");
        assert_eq!(text_of(&dom, "steady"), "WIND OFF");
        let said = text_of(&dom, "instruction");
        assert!(
            said.starts_with("keep the wind off ") && said.ends_with(" s more, then set q to 8.35 psf"),
            "{said:?}"
        );
        let left = seconds_in(&said, "keep the wind off ");
        let now_left = st["wind_off_window"]["remaining_s"].as_f64().unwrap();
        // The DOM was dumped just before /api/status was read.
        assert!(
            (now_left.ceil()..=now_left.ceil() + 2.0).contains(&left),
            "the page counts {left} s down, /api/status {now_left} s"
        );
        assert_eq!(number_of(&dom, "windoff_left"), left, "the wind-off box and the instruction differ");

        // Wait until q is steady at the set-point.
        loop {
            let st = status(&url);
            if st["steady"] == true && st["q_pa"].as_f64().unwrap_or(0.0) > 300.0 {
                break;
            }
            assert!(t0.elapsed() < Duration::from_secs(40), "q never became steady: {st}");
            std::thread::sleep(Duration::from_millis(100));
        }
        let mut shown = Vec::new();
        for _ in 0..2 {
            let out = chromium(&exe, &profile, &url, &["--dump-dom", "--window-size=1280,800"]);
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

            // The instruction, in the largest text on the page.
            let said = text_of(&dom, "instruction");
            assert!(said.starts_with("hold q at 8.35 psf: ") && said.ends_with(" s to go"), "{said:?}");
            assert_eq!(
                body_attr(&dom, "data-largest"),
                Some("instruction"),
                "the largest text is not the instruction"
            );

            // The 60 s charts were filled from /api/history when the page opened:
            // they reach back 10 s and more before the first status the page took.
            assert!(body_number(&dom, "data-history-rows") > 20.0, "the page took no history");
            let (from, first) = (body_number(&dom, "data-q60-from"), body_number(&dom, "data-first-t"));
            assert!(
                from <= first - 10.0 && from >= first - 61.0,
                "the 60 s chart starts at {from} s, the page's first status was at {first} s"
            );

            // Forces and torques in charts of their own, each with a legend and its unit.
            for id in ["c_q60", "c_f60", "c_frun", "c_t60", "c_trun"] {
                assert!(dom.contains(&format!("<canvas id=\"{id}\"")), "no chart #{id}");
            }
            assert_eq!(text_of(&dom, "t_forces"), "Forces, N");
            assert_eq!(text_of(&dom, "t_torques"), "Torques, N·m");
            assert_eq!(
                inner_text(&dom, "leg_forces").split_whitespace().collect::<Vec<_>>(),
                ["Fx", "Fy", "Fz"]
            );
            assert_eq!(
                inner_text(&dom, "leg_torques").split_whitespace().collect::<Vec<_>>(),
                ["Tx", "Ty", "Tz"]
            );

            // The channel nearest its rating and its headroom, legible at a few %.
            let m = &st["load_max"];
            assert_eq!(text_of(&dom, "headroom_ch"), m["channel"].as_str().unwrap(), "{st}");
            let pct_text = text_of(&dom, "headroom_pct");
            let pct: f64 = pct_text.trim_end_matches(" %").parse().unwrap();
            let pct_now = m["pct"].as_f64().unwrap();
            assert!(
                pct > 0.0 && (pct - pct_now).abs() <= 0.25 * pct_now,
                "the page: {pct_text}, /api/status {m}"
            );
            assert!(
                pct_now >= 10.0 || pct_text.contains('.'),
                "{pct_text}: a low share is shown with decimals"
            );
            let room = inner_text(&dom, "headroom");
            assert!(room.contains("headroom") && room.contains(m["unit"].as_str().unwrap()), "{room}");

            // Long event lines wrap: the events panel never scrolls sideways.
            let long =
                st["events"].as_array().unwrap().iter().any(|e| e["detail"].as_str().unwrap().len() > 80);
            assert!(long, "no event long enough to need wrapping: {}", st["events"]);
            assert_eq!(
                body_attr(&dom, "data-events-overflow"),
                Some("0"),
                "the events panel scrolls sideways"
            );

            // The instruments: the load cell's source and state.
            let lc = inner_text(&dom, "inst_loadcell");
            let source = st["loadcell"]["source"].as_str().unwrap();
            assert!(lc.contains("connected") && lc.contains(source), "{lc:?}, /api/status source {source}");
            shown.push(t_s);
        }
        assert!(shown[1] > shown[0], "the page's t did not advance between two loads: {shown:?}");

        // Screenshots for a person to look at, at the two sizes of docs/live.md.
        for (w, h) in [(1400, 1000), (1280, 800)] {
            let png = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("live-console-{w}x{h}.png"));
            let _ = std::fs::remove_file(&png);
            chromium(
                &exe,
                &profile,
                &url,
                &[&format!("--screenshot={}", png.display()), &format!("--window-size={w},{h}")],
            );
            let bytes = std::fs::read(&png).expect("chromium wrote no screenshot");
            assert!(bytes.starts_with(b"\x89PNG") && bytes.len() > 10_000, "the screenshot is not a picture");
            eprintln!("screenshot: {}", png.display());
        }
    });
    let _ = child.kill();
    let _ = child.wait();
    if let Err(e) = result {
        std::panic::resume_unwind(e);
    }
}
