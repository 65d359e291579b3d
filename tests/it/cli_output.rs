//! Every subcommand survives a standard output or error that has gone away:
//! a pipe whose reader has exited (`wtdaq … | head`), or a descriptor closed
//! outright (`wtdaq … >&- 2>&-`). None may panic (exit 101); the exit status
//! is what it would have been with a terminal, and a recording is whole.

use crate::support;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Command, ExitStatus, Stdio};

use crate::support::{RunSpec, SPHERE, write_run};
use wtdaq::record::RunKind;

const CAL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/calibration/sim-gamma-si-130-10.cal");
const LVM: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/lvm/segments.lvm");

#[derive(Clone, Copy, Debug)]
enum Gone {
    /// stdout is a pipe whose reader has exited.
    StdoutReaderExited,
    /// stderr is a pipe whose reader has exited.
    StderrReaderExited,
    /// fds 1 and 2 are closed.
    BothClosed,
}

/// Run `wtdaq args` with one of its outputs gone; returns its status and
/// whatever the other output said.
fn run_with(args: &[String], gone: Gone) -> (ExitStatus, String) {
    let mut cmd = Command::new(support::cli::bin());
    cmd.args(args).stdin(Stdio::null()).current_dir(env!("CARGO_MANIFEST_DIR"));
    let broken = || {
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        Stdio::from(writer)
    };
    match gone {
        Gone::StdoutReaderExited => {
            cmd.stdout(broken()).stderr(Stdio::piped());
        }
        Gone::StderrReaderExited => {
            cmd.stdout(Stdio::piped()).stderr(broken());
        }
        Gone::BothClosed => {
            cmd.stdout(Stdio::null()).stderr(Stdio::null());
            // SAFETY: close(2) is async-signal-safe; the child closes its own fds 1 and 2.
            unsafe {
                cmd.pre_exec(|| {
                    libc::close(1);
                    libc::close(2);
                    Ok(())
                });
            }
        }
    }
    let o = cmd.output().unwrap();
    let said = match gone {
        Gone::StdoutReaderExited => String::from_utf8_lossy(&o.stderr).into_owned(),
        Gone::StderrReaderExited => String::from_utf8_lossy(&o.stdout).into_owned(),
        Gone::BothClosed => String::new(),
    };
    (o.status, said)
}

/// A tiny campaign: a sting run and a sphere run at 1 kHz, two set-points.
fn tiny_campaign(dir: &Path) {
    for (id, kind, model, truth) in
        [("sting-a0", RunKind::Tare, "sting", None), ("sphere-a0", RunKind::Model, "sphere", Some(SPHERE))]
    {
        let mut s = RunSpec::new(id, kind, model, truth);
        s.loadcell_hz = 1000.0;
        s.tunnel_hz = 200.0;
        s.setpoints_pa = vec![250.0, 600.0];
        s.hold_s = 8.0;
        s.wind_off_s = 8.0;
        if kind == RunKind::Model {
            s.tare_run = Some("sting-a0".into());
        }
        write_run(dir, &s);
    }
}

#[test]
fn no_subcommand_panics_when_its_output_is_gone() {
    let tmp = tempfile::tempdir().unwrap();
    let campaign = tmp.path().join("tiny");
    tiny_campaign(&campaign);
    let c = campaign.to_str().unwrap().to_owned();
    let t = |s: &str| tmp.path().join(s).to_str().unwrap().to_owned();
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<String>>();
    // (arguments, whether it succeeds); `{mode}` is replaced by the mode's name
    // so that commands that write files write fresh ones each time.
    let cases: Vec<(Vec<String>, bool)> = vec![
        (s(&["--help"]), true),
        (s(&["--version"]), true),
        (s(&["help", "acquire"]), true),
        (s(&["acquire", "--help"]), true),
        (s(&["reduce", "--help"]), true),
        (s(&["report", "--help"]), true),
        (s(&["sim", "--help"]), true),
        (s(&["demo", "--help"]), true),
        (s(&["plan", "--help"]), true),
        (s(&["cal", "show", "--help"]), true),
        (s(&["import", "lvm", "--help"]), true),
        (s(&["no-such-command"]), false),
        (s(&["cal", "show", CAL]), true),
        (s(&["cal", "show", CAL, "--json"]), true),
        (s(&["cal", "show", "no-such.cal"]), false),
        (s(&["cal", "apply", CAL, "--gauges", "0.1,-0.2,0,0,0,0"]), true),
        (s(&["plan", "--atmosphere", "mars", "--body-diameter", "6", "--wind", "2:30"]), true),
        (s(&["plan", "--atmosphere", "mars", "--body-diameter", "6", "--wind", "2:30", "--json"]), true),
        (s(&["import", "lvm", LVM, "--channels-json"]), true),
        (vec!["reduce".into(), c.clone(), "--out".into(), t("reduced-{mode}")], true),
        (vec!["report".into(), c.clone(), "--out".into(), t("report-{mode}"), "--quiet".into()], true),
        (s(&["reduce", "no-such-campaign"]), false),
        (vec!["sim".into(), "--write-cal".into(), t("sim-{mode}.cal")], true),
        (s(&["demo", "--hold", "1"]), false),
        (
            vec![
                "acquire".into(),
                "--loadcell".into(),
                "sim:?speed=20".into(),
                "--tunnel".into(),
                "sim:".into(),
                "--out".into(),
                t("acq-{mode}/sphere-a0"),
                "--model".into(),
                "sphere".into(),
                "--duration".into(),
                "1.5".into(),
            ],
            true,
        ),
    ];
    // The three modes run side by side (each case itself is short).
    let check = |gone: Gone| {
        for (args, ok) in &cases {
            let mode = format!("{gone:?}");
            let args: Vec<String> = args.iter().map(|a| a.replace("{mode}", &mode)).collect();
            let (status, said) = run_with(&args, gone);
            assert_ne!(status.code(), Some(101), "{gone:?} {args:?} panicked: {said}");
            assert!(status.code().is_some(), "{gone:?} {args:?} was killed by a signal: {status:?}");
            assert!(!said.contains("panicked"), "{gone:?} {args:?}: {said}");
            // clap exits 2 for a usage error; everything else 0 or 1.
            assert_eq!(status.success(), *ok, "{gone:?} {args:?}: {status:?} {said}");
        }
        // The recording is whole whichever output was gone.
        let run = tmp.path().join(format!("acq-{gone:?}")).join("sphere-a0");
        let meta = wtdaq::record::RunMeta::load(&run).unwrap();
        assert!(meta.extra.contains_key("recorded"), "{gone:?}: run.toml was finalised");
        let ev = wtdaq::record::read_events(&run.join("events.csv")).unwrap().0;
        assert!(ev.iter().any(|e| e.kind == "stop" && e.detail.contains("--duration")), "{gone:?}: {ev:?}");
        let mut r = wtdaq::record::LoadcellReader::open(&run.join("loadcell.csv")).unwrap();
        let mut n = 0;
        while let Some(s) = r.next_sample().unwrap() {
            assert!(s.ft.iter().all(|v| v.is_finite()));
            n += 1;
        }
        assert!(n > 1000, "{gone:?}: {n} rows");
        assert!(r.warnings().is_empty(), "{gone:?}: {:?}", r.warnings());
    };
    std::thread::scope(|sc| {
        for gone in [Gone::StdoutReaderExited, Gone::StderrReaderExited, Gone::BothClosed] {
            sc.spawn(move || check(gone));
        }
    });
}
