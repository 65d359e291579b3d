//! Numbers are checked at every edge of the command line: every numeric
//! option of acquire, sim, demo, cal and import is finite and in range, or
//! the subcommand stops before doing anything with an error naming the
//! option. Negative values parse where they make sense. `acquire` never
//! writes into a folder that holds a run file, and warns about an unknown
//! model before it records.

use crate::support;
use crate::support::cli::run as wtdaq;
use std::process::Output;

use wtdaq::record::RunMeta;

const CAL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/calibration/sim-gamma-si-130-10.cal");
const LVM: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/lvm/segments.lvm");

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn every_numeric_option_is_checked_and_named() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r1");
    let o = out.to_str().unwrap();
    let acq = |extra: &[&str]| {
        let mut v =
            vec!["acquire", "--loadcell", "sim:", "--tunnel", "sim:", "--out", o, "--model", "sphere"];
        v.extend_from_slice(extra);
        v.iter().map(|s| s.to_string()).collect::<Vec<_>>()
    };
    let sim_uri = |q: &str| {
        ["acquire", "--loadcell", &format!("sim:?{q}"), "--tunnel", "sim:", "--out", o, "--model", "sphere"]
            .iter()
            .map(|s| s.to_string())
            .collect::<Vec<_>>()
    };
    let v = |a: &[&str]| a.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let lvm = |extra: &[&str]| {
        let mut a = vec!["import", "lvm", LVM, "--out", o, "--stream", "tunnel", "--map", "q_psf=q"];
        a.extend_from_slice(extra);
        v(&a)
    };
    let gauge_uri = format!("tcp://127.0.0.1:9?format=gauge-frames&cal={CAL}&rate=1e308");
    let cases: Vec<(Vec<String>, &str)> = vec![
        (acq(&["--duration", "1e20"]), "--duration 1e20: expected a number of seconds"),
        (acq(&["--duration", "NaN"]), "--duration NaN"),
        (acq(&["--duration", "-1"]), "--duration -1"),
        (acq(&["--queue", "0"]), "--queue 0"),
        (acq(&["--queue", "99999999999"]), "--queue 99999999999"),
        (acq(&["--window", "10"]), "--window 10"),
        (acq(&["--connect-timeout", "inf"]), "--connect-timeout inf"),
        (acq(&["--stall-timeout", "1e9"]), "--stall-timeout 1e9"),
        (acq(&["--diameter", "1e308"]), "--diameter-m 1e308: expected a diameter in metres"),
        (acq(&["--diameter", "0"]), "--diameter-m 0"),
        (acq(&["--alpha", "1e300"]), "--alpha-deg 1e300"),
        (acq(&["--beta", "nan"]), "--beta-deg NaN"),
        (sim_uri("speed=1e308"), "`speed` 1e308"),
        (sim_uri("speed=0"), "`speed` 0"),
        (sim_uri("seed=-1"), "`seed=-1`"),
        (sim_uri("drop=2"), "`drop` 2: expected a probability"),
        (sim_uri("corrupt=nan"), "`corrupt` NaN"),
        (
            v(&["acquire", "--loadcell", &gauge_uri, "--tunnel", "tcp://127.0.0.1:9?format=tunnel-text"])
                .into_iter()
                .chain(v(&["--out", o, "--model", "sphere"]))
                .collect(),
            "`rate=1e308`",
        ),
        (v(&["sim", "--speed", "1e308"]), "--speed 1e308"),
        (v(&["sim", "--speed", "0"]), "--speed 0"),
        (v(&["sim", "--drop-rate", "1.5"]), "--drop-rate 1.5"),
        (v(&["sim", "--corrupt-rate", "-0.1"]), "--corrupt-rate -0.1"),
        (v(&["sim", "--disconnect-at", "nan"]), "--disconnect-at NaN"),
        (v(&["sim", "--disconnect-for", "0"]), "--disconnect-for 0"),
        (v(&["sim", "--alpha", "inf"]), "--alpha-deg inf"),
        (v(&["sim", "--diameter-m", "1e308"]), "--diameter-m 1e308"),
        (v(&["demo", "--speed", "1e308"]), "--speed 1e308"),
        (v(&["demo", "--hold", "1e300"]), "--hold-s 1e300"),
        (v(&["demo", "--setpoints", "100000"]), "--setpoints 100000"),
        (v(&["demo", "--parallel", "0"]), "--parallel 0"),
        (v(&["cal", "apply", CAL, "--gauges", "1e300,0,0,0,0,0"]), "--gauges: value 1 is 1e300"),
        (v(&["cal", "apply", CAL, "--gauges", "0,0,0,0,0,0", "--bias", "0,0,0,0,0,1e9"]), "--bias: value 6"),
        (
            v(&["cal", "apply", CAL, "--gauges", "0,0,0,0,0,0", "--tool", "0,0,0,1e308,0,0"]),
            "--tool: value 4",
        ),
        (lvm(&["--utc-offset", "1e9"]), "--utc-offset 1e9"),
        (lvm(&["--diameter-m", "1e308"]), "--diameter-m 1e308"),
        (lvm(&["--alpha-deg", "nan"]), "--alpha-deg NaN"),
    ];
    std::thread::scope(|s| {
        for chunk in cases.chunks(cases.len().div_ceil(4)) {
            s.spawn(move || {
                for (args, want) in chunk {
                    let args: Vec<&str> = args.iter().map(String::as_str).collect();
                    let o = wtdaq(&args);
                    let e = stderr(&o);
                    assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
                    assert!(
                        e.starts_with("error: ") && e.contains(want),
                        "{args:?}: expected `{want}` in {e}"
                    );
                    // Refused before anything started.
                    assert!(!e.contains("virtual rig"), "{args:?}: {e}");
                }
            });
        }
    });
    assert!(!out.exists(), "nothing was written");
}

#[test]
fn negative_numbers_parse_where_they_make_sense() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("sphere-a-5");
    let r = run.to_str().unwrap();
    let o = wtdaq(&[
        "acquire",
        "--loadcell",
        "sim:?speed=20",
        "--tunnel",
        "sim:",
        "--out",
        r,
        "--model",
        "sphere",
        "--alpha",
        "-5",
        "--beta",
        "-10",
        "--duration",
        "0.5",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m = RunMeta::load(&run).unwrap();
    assert_eq!((m.alpha_deg, m.beta_deg), (-5.0, -10.0));
    let cal = tmp.path().join("x.cal");
    let o = wtdaq(&["sim", "--alpha", "-5", "--beta", "-10", "--write-cal", cal.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = wtdaq(&["cal", "apply", CAL, "--gauges", "-0.1,-1,0,0,0,-2", "--bias", "-0.01,0,0,0,0,0"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let lrun = tmp.path().join("lvm-run");
    let o = wtdaq(&[
        "import",
        "lvm",
        LVM,
        "--out",
        lrun.to_str().unwrap(),
        "--stream",
        "tunnel",
        "--map",
        "q_psf=q",
        "--utc-offset",
        "-5",
        "--alpha-deg",
        "-5",
        "--beta-deg",
        "-10",
        "--model",
        "sphere",
    ]);
    let e = stderr(&o);
    assert!(!e.contains("unexpected argument"), "{e}");
    if o.status.success() {
        let m = RunMeta::load(&lrun).unwrap();
        assert_eq!((m.alpha_deg, m.beta_deg), (-5.0, -10.0));
    }
}

#[test]
fn acquire_never_writes_into_a_folder_holding_a_run_file() {
    let tmp = tempfile::tempdir().unwrap();
    for f in ["run.toml", "loadcell.csv", "tunnel.csv", "events.csv"] {
        let run = tmp.path().join(format!("holds-{}", f.replace('.', "-")));
        std::fs::create_dir_all(&run).unwrap();
        std::fs::write(run.join(f), "precious\n").unwrap();
        let o = wtdaq(&[
            "acquire",
            "--loadcell",
            "sim:",
            "--tunnel",
            "sim:",
            "--out",
            run.to_str().unwrap(),
            "--model",
            "sphere",
            "--duration",
            "1",
        ]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{f}: {e}");
        assert!(e.contains(&format!("already holds {f}")) && e.contains("never overwritten"), "{f}: {e}");
        assert_eq!(std::fs::read_to_string(run.join(f)).unwrap(), "precious\n", "{f} untouched");
        assert_eq!(std::fs::read_dir(&run).unwrap().count(), 1, "{f}: nothing else written");
    }
}

#[test]
fn an_unknown_model_is_warned_about_before_recording() {
    let tmp = tempfile::tempdir().unwrap();
    let src = support::tiny_run(&tmp.path().join("c"));
    let replay = format!("replay:{}?speed=max", src.display());
    let run = tmp.path().join("spher-a0");
    let r = run.to_str().unwrap();
    // A typo with no diameter: refused before anything is reached or written.
    let o = wtdaq(&["acquire", "--loadcell", &replay, "--tunnel", &replay, "--out", r, "--model", "spher"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("`spher` is not in the model catalogue") && e.contains("--diameter"), "{e}");
    assert!(!run.exists());
    // With a diameter it is recorded, after a warning that names it.
    let o = wtdaq(&[
        "acquire",
        "--loadcell",
        &replay,
        "--tunnel",
        &replay,
        "--out",
        r,
        "--model",
        "spher",
        "--diameter",
        "0.08",
        "--quiet",
    ]);
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(e.starts_with("warning: --model `spher` is not in the model catalogue"), "{e}");
    let m = RunMeta::load(&run).unwrap();
    assert_eq!((m.model.as_str(), m.diameter_m), ("spher", Some(0.08)));
}
