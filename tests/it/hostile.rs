//! Hostile inputs, one group per surface: run folders, reference files,
//! archives, plans and the command line. Each case is something a user or
//! a broken instrument can hand wtdaq; each must end in a clear error or a
//! warning that names the file and line, never a crash, a hang, a silent
//! double count or a file replaced without being asked.
//!
//! These belong with the robustness suite (`robust_reduce`); the campaign
//! synthesiser is `support`'s.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use crate::support;
use crate::support::cli::run as wtdaq;
use crate::support::*;
use wtdaq::record::RunKind;

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A tare and a model run of three holds at 1 kHz, the model tared by the
/// tare: small enough to write and reduce in a second.
fn small_campaign(dir: &Path) {
    let mut tare = RunSpec::new("sting", RunKind::Tare, "sting", None);
    tare.loadcell_hz = 1_000.0;
    tare.tunnel_hz = 100.0;
    tare.seed = 31;
    write_run(dir, &tare);
    let mut m = RunSpec::new("kite", RunKind::Model, "box-kite", Some(BOX_KITE));
    m.loadcell_hz = 1_000.0;
    m.tunnel_hz = 100.0;
    m.tare_run = Some("sting".into());
    m.seed = 32;
    write_run(dir, &m);
}

/// The number of points in a reduction's results.csv.
fn points_in(out: &Path) -> usize {
    let text = std::fs::read_to_string(out.join("results.csv")).unwrap();
    text.lines().skip(1).filter(|l| !l.trim().is_empty()).count()
}

/// Rewrite the `t_s` (first) field of every data line of a CSV with `f(line, t_s)`.
fn retime(path: &Path, f: impl Fn(usize, f64) -> f64) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut out = String::with_capacity(text.len() + 1024);
    for (i, l) in text.lines().enumerate() {
        let line = i + 1;
        if line == 1 {
            out.push_str(l);
        } else {
            let (t, rest) = l.split_once(',').unwrap();
            out.push_str(&format!("{},{rest}", f(line, t.parse().unwrap())));
        }
        out.push('\n');
    }
    std::fs::write(path, out).unwrap();
}

fn lines_of(path: &Path) -> usize {
    std::fs::read_to_string(path).unwrap().lines().count()
}

/// Run `wtdaq ARGS`; a process still running after 20 s is killed and the
/// test fails ("hangs").
fn bounded(args: &[&str]) -> Output {
    let mut child = Command::new(support::cli::bin())
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if t0.elapsed() > Duration::from_secs(20) {
            child.kill().unwrap();
            panic!("wtdaq {args:?} hangs");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn mkfifo(p: &Path) {
    let _ = std::fs::remove_file(p);
    assert!(Command::new("mkfifo").arg(p).status().unwrap().success());
}

// ---------------------------------------------------------------- the command line

#[test]
fn one_campaign_under_several_spellings_is_reduced_once() {
    let (tmp, dir) = campaign_dir("c1");
    small_campaign(&dir);
    let once = tmp.path().join("once");
    let o = wtdaq(&["reduce", "-q", s(&dir), "--out", s(&once)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let n = points_in(&once);
    assert!(n >= 3, "{n}");
    let link = tmp.path().join("link");
    std::os::unix::fs::symlink(&dir, &link).unwrap();
    let slash = format!("{}/", s(&dir));
    let dotted = tmp.path().join(".").join("c1");
    let twice = tmp.path().join("twice");
    let o = wtdaq(&["reduce", s(&dir), &slash, s(&link), s(&dotted), "--out", s(&twice)]);
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert_eq!(points_in(&twice), n, "the same campaign counted again: {e}");
    assert_eq!(e.matches("it is reduced once").count(), 3, "{e}");
    assert!(e.contains(s(&link)), "{e}");
}

#[test]
fn two_tares_for_one_model_run_are_an_error() {
    let (tmp, dir) = campaign_dir("c2");
    small_campaign(&dir);
    let out = tmp.path().join("o");
    let o =
        wtdaq(&["reduce", "-q", s(&dir), "--tare", "kite=sting", "--tare", "kite=other", "--out", s(&out)]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("--tare kite=other") && e.contains("already has --tare kite=sting"), "{e}");
    assert!(!out.join("results.csv").exists());
    // The same pair twice is one pair.
    let o =
        wtdaq(&["reduce", "-q", s(&dir), "--tare", "kite=sting", "--tare", "kite=sting", "--out", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn quiet_drops_the_summary_but_never_a_warning() {
    let (tmp, dir) = campaign_dir("c3");
    small_campaign(&dir);
    // A tare run that does not exist: every point of kite is untared.
    let toml = dir.join("kite/run.toml");
    let text = std::fs::read_to_string(&toml).unwrap().replace("tare_run = \"sting\"", "tare_run = \"nope\"");
    std::fs::write(&toml, text).unwrap();
    for cmd in ["reduce", "report"] {
        let out = tmp.path().join(cmd);
        let o = wtdaq(&[cmd, "-q", s(&dir), "--out", s(&out)]);
        let e = stderr(&o);
        assert!(o.status.success(), "{e}");
        assert!(e.contains("warning: kite: ") && e.contains("nope"), "{cmd} -q hid the warning: {e}");
        assert!(stdout(&o).is_empty(), "{cmd} -q printed a summary: {}", stdout(&o));
    }
}

#[test]
fn a_missing_folder_or_file_is_said_not_to_exist_once() {
    let tmp = tempfile::tempdir().unwrap();
    let gone = tmp.path().join("no-such-campaign");
    for cmd in ["reduce", "report"] {
        let o = wtdaq(&[cmd, s(&gone), "--out", s(&tmp.path().join("o"))]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{e}");
        assert!(e.contains("no-such-campaign: does not exist"), "{cmd}: {e}");
        assert!(!e.contains("not a campaign folder"), "{cmd}: {e}");
    }
    let o = wtdaq(&["export", "parquet", s(&gone), "--out", s(&tmp.path().join("a"))]);
    assert!(stderr(&o).contains("does not exist"), "{}", stderr(&o));
    // A missing .lvm: its OS error said once.
    let lvm = tmp.path().join("missing.lvm");
    let o = wtdaq(&["import", "lvm", s(&lvm), "--channels-json"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert_eq!(e.matches("No such file or directory").count(), 1, "{e}");
}

#[test]
fn one_spelling_per_concept_and_the_old_ones_still_work() {
    // The canonical spellings carry their unit; the old ones are hidden aliases.
    let plan = |body: &str, hold: &str| {
        let o = wtdaq(&["plan", "--atmosphere", "mars", body, "6", "--wind", "2:30", hold, "30", "--json"]);
        assert!(o.status.success(), "{body} {hold}: {}", stderr(&o));
        stdout(&o)
    };
    assert_eq!(plan("--body-diameter-m", "--hold-s"), plan("--body-diameter", "--hold"));
    for (cmd, canonical, old) in [
        (&["acquire"][..], "--diameter-m", "--diameter "),
        (&["acquire"], "--alpha-deg", "--alpha "),
        (&["acquire"], "--beta-deg", "--beta "),
        (&["sim"], "--alpha-deg", "--alpha "),
        (&["sim"], "--diameter-m", "--diameter "),
        (&["import", "lvm"], "--alpha-deg", "--alpha "),
        (&["import", "lvm"], "--force", "--replace"),
        (&["plan"], "--body-diameter-m", "--body-diameter "),
        (&["plan"], "--model-diameter-m", "--model-diameter "),
        (&["plan"], "--hold-s", "--hold "),
        (&["plan"], "--wind-off-s", "--wind-off "),
        (&["plan"], "--transition-s", "--transition "),
        (&["demo"], "--hold-s", "--hold "),
    ] {
        let mut a = cmd.to_vec();
        a.push("--help");
        let help = stdout(&wtdaq(&a));
        assert!(help.contains(canonical), "{cmd:?} --help lacks {canonical}: {help}");
        assert!(!help.contains(old), "{cmd:?} --help still shows {old}");
    }
    let o = wtdaq(&["sim", "--alpha", "inf"]);
    assert!(stderr(&o).contains("--alpha-deg inf"), "{}", stderr(&o));
}

// ---------------------------------------------------------------- run folders

#[test]
fn an_absurd_jump_of_the_tunnel_clock_is_named_not_a_crash() {
    let (tmp, dir) = campaign_dir("j1");
    small_campaign(&dir);
    let t = dir.join("kite/tunnel.csv");
    let last = lines_of(&t);
    retime(&t, |line, ts| if line == last { ts + 1e8 } else { ts });
    let o = bounded(&["reduce", "-q", s(&dir), "--out", s(&tmp.path().join("o"))]);
    let e = stderr(&o);
    assert!(o.status.code().is_some(), "killed by a signal: {:?} {e}", o.status);
    assert!(e.contains("kite/tunnel.csv") && e.contains(&format!("line {last}")), "{e}");
}

#[test]
fn an_absurd_jump_of_the_loadcell_clock_costs_one_sample() {
    let (tmp, dir) = campaign_dir("j2");
    small_campaign(&dir);
    let l = dir.join("kite/loadcell.csv");
    let last = lines_of(&l);
    retime(&l, |line, ts| if line == last { ts + 1e8 } else { ts });
    let out = tmp.path().join("o");
    let o = bounded(&["reduce", s(&dir), "--out", s(&out)]);
    let e = stderr(&o);
    assert!(o.status.success(), "{:?} {e}", o.status);
    assert!(points_in(&out) >= 3, "{e}");
    assert!(e.contains("kite: loadcell.csv") && e.contains(&format!("line {last}")), "{e}");
}

#[test]
fn repeated_tunnel_timestamps_are_said_with_their_line() {
    let (tmp, dir) = campaign_dir("r1");
    small_campaign(&dir);
    let t = dir.join("kite/tunnel.csv");
    let n = lines_of(&t);
    let (a, b) = (n / 2, n / 2 + 1000.min(n / 4));
    let text = std::fs::read_to_string(&t).unwrap();
    let t_a: f64 = text.lines().nth(a - 1).unwrap().split(',').next().unwrap().parse().unwrap();
    retime(&t, |line, ts| if (a..b).contains(&line) { t_a } else { ts });
    let o = wtdaq(&["reduce", "-q", s(&dir), "--out", s(&tmp.path().join("o"))]);
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(
        e.contains("kite: tunnel.csv: the clock stood still")
            && e.contains(&format!("{} samples", b - a - 1))
            && e.contains(&format!("from line {}", a + 1)),
        "{e}"
    );
}

#[test]
fn an_all_zero_tunnel_clock_is_named_as_why_the_points_are_lost() {
    let (tmp, dir) = campaign_dir("z1");
    small_campaign(&dir);
    retime(&dir.join("kite/tunnel.csv"), |_, _| 0.0);
    let o = wtdaq(&["reduce", "-q", s(&dir), "--out", s(&tmp.path().join("o"))]);
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(e.contains("kite: no steady point") && e.contains("the tunnel clock is bad"), "{e}");
    assert!(e.contains("stood still") && e.contains("from line 3"), "{e}");
}

#[test]
fn an_hour_long_gap_of_the_tunnel_clock_is_said_with_its_line() {
    let (tmp, dir) = campaign_dir("g1");
    small_campaign(&dir);
    let t = dir.join("kite/tunnel.csv");
    let mid = lines_of(&t) / 2;
    retime(&t, |line, ts| if line >= mid { ts + 3600.0 } else { ts });
    let o = wtdaq(&["reduce", "-q", s(&dir), "--out", s(&tmp.path().join("o"))]);
    let e = stderr(&o);
    assert!(o.status.code().is_some(), "{e}");
    assert!(
        e.contains("kite: tunnel.csv: the clock jumps forward") && e.contains(&format!("line {mid}")),
        "{e}"
    );
}

// ---------------------------------------------------------------- reference files

#[test]
fn a_fifo_reference_is_refused_not_waited_on() {
    let (tmp, dir) = campaign_dir("f1");
    small_campaign(&dir);
    let fifo = tmp.path().join("ref.csv");
    mkfifo(&fifo);
    let o = bounded(&["report", "-q", s(&dir), "--reference", s(&fifo), "--out", s(&tmp.path().join("o"))]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("ref.csv: is a FIFO (named pipe), not a regular file"), "{e}");
}

#[test]
fn an_unterminated_quote_in_a_reference_names_its_line() {
    let (tmp, dir) = campaign_dir("q1");
    small_campaign(&dir);
    let r = tmp.path().join("ref.csv");
    std::fs::write(
        &r,
        "# Someone (1999)\nre,cd,label\n1e5,0.5,a\n2e5,0.45,\"Their tunnel\n3e5,0.4,b\n4e5,0.4,c\n",
    )
    .unwrap();
    let o = wtdaq(&["report", "-q", s(&dir), "--reference", s(&r), "--out", s(&tmp.path().join("o"))]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("ref.csv: line 4") && e.contains("quote"), "{e}");
}

// ---------------------------------------------------------------- archives

/// A small campaign exported to `<tmp>/arch`.
fn exported(tmp: &Path, dir: &Path) -> PathBuf {
    let arch = tmp.join("arch");
    let o = wtdaq(&["export", "parquet", s(dir), "--out", s(&arch), "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    arch
}

#[test]
fn a_fifo_archive_part_file_is_refused_not_waited_on() {
    let (tmp, dir) = campaign_dir("a1");
    small_campaign(&dir);
    let arch = exported(tmp.path(), &dir);
    for stream in ["loadcell", "tunnel", "events"] {
        let part = arch.join(stream).join("run_id=kite/part-0.parquet");
        if !part.exists() {
            continue;
        }
        let keep = tmp.path().join("keep.parquet");
        std::fs::rename(&part, &keep).unwrap();
        mkfifo(&part);
        let o = bounded(&["reduce", "-q", s(&arch), "--out", s(&tmp.path().join("o"))]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{stream}: {e}");
        assert!(e.contains("part-0.parquet: is a FIFO (named pipe)"), "{stream}: {e}");
        std::fs::remove_file(&part).unwrap();
        std::fs::rename(&keep, &part).unwrap();
    }
}

#[test]
fn a_failed_export_leaves_nothing_and_the_retry_succeeds() {
    let (tmp, dir) = campaign_dir("e1");
    small_campaign(&dir);
    // The model's load-cell file breaks near its end, after the tare run's files are written.
    let l = dir.join("kite/loadcell.csv");
    let good = std::fs::read_to_string(&l).unwrap();
    let n = good.lines().count();
    let bad: String = good
        .lines()
        .enumerate()
        .map(|(i, x)| if i + 1 == n - 1 { "0.5,oops\n".into() } else { format!("{x}\n") })
        .collect();
    std::fs::write(&l, bad).unwrap();
    let arch = tmp.path().join("arch");
    let o = wtdaq(&["export", "parquet", s(&dir), "--out", s(&arch), "-q"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let left: Vec<String> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != "e1")
        .collect();
    assert!(left.is_empty(), "a failed export left {left:?}");
    std::fs::write(&l, good).unwrap();
    let o = wtdaq(&["export", "parquet", s(&dir), "--out", s(&arch), "-q"]);
    assert!(o.status.success(), "the retry was refused: {}", stderr(&o));
    assert!(arch.join("runs.parquet").is_file());
}

#[test]
fn an_export_carries_every_file_run_toml_names() {
    let (tmp, dir) = campaign_dir("e2");
    small_campaign(&dir);
    let run = dir.join("kite");
    let cal = std::fs::read_dir("tests/data/ati")
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|x| x == "cal"))
        .expect("an ATI .cal fixture");
    std::fs::copy(&cal, run.join("calibration.cal")).unwrap();
    let o = wtdaq(
        &["plan", "--atmosphere", "mars", "--body-diameter-m", "6", "--wind", "2:30", "--out"]
            .iter()
            .copied()
            .chain([s(&run.join("schedule.toml"))])
            .collect::<Vec<_>>(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let toml = run.join("run.toml");
    let text = std::fs::read_to_string(&toml).unwrap();
    // At the top: keys after a [table] header would belong to that table.
    std::fs::write(&toml, format!("calibration = \"calibration.cal\"\nschedule = \"schedule.toml\"\n{text}"))
        .unwrap();
    let arch = exported(tmp.path(), &dir);
    for f in ["calibration.cal", "schedule.toml"] {
        let copy = arch.join("kite").join(f);
        assert!(copy.is_file(), "the archive dropped {f}");
        assert_eq!(std::fs::read(&copy).unwrap(), std::fs::read(run.join(f)).unwrap(), "{f}");
    }
    // The archive reduces as the folder does.
    let (a, b) = (tmp.path().join("ra"), tmp.path().join("rb"));
    assert!(wtdaq(&["reduce", "-q", s(&dir), "--out", s(&a)]).status.success());
    assert!(wtdaq(&["reduce", "-q", s(&arch), "--out", s(&b)]).status.success());
    assert_eq!(points_in(&a), points_in(&b));
}

// ---------------------------------------------------------------- plans

fn plan_args<'a>(extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec!["plan", "--atmosphere", "mars", "--body-diameter-m", "6", "--wind", "2:30"];
    a.extend_from_slice(extra);
    a
}

#[test]
fn plan_out_never_replaces_a_file_without_force() {
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("run.toml");
    std::fs::write(&p, "precious = true\n").unwrap();
    let o = wtdaq(&plan_args(&["--out", s(&p)]));
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("run.toml: already exists") && e.contains("--force"), "{e}");
    assert_eq!(std::fs::read_to_string(&p).unwrap(), "precious = true\n");
    let o = wtdaq(&plan_args(&["--out", s(&p), "--force"]));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read_to_string(&p).unwrap().contains("wtdaq-schedule/1"));
    let fifo = tmp.path().join("fifo.toml");
    mkfifo(&fifo);
    let o = bounded(&plan_args(&["--out", s(&fifo), "--force"]));
    assert!(stderr(&o).contains("is a FIFO"), "{}", stderr(&o));
}

#[test]
fn plan_warns_of_holds_too_short_to_make_a_point() {
    let mut needs = Vec::new();
    for hold in ["1", "6"] {
        let o = wtdaq(&plan_args(&["--hold-s", hold]));
        let e = stderr(&o);
        assert!(o.status.success(), "{e}");
        assert!(e.contains("can never make a point") && e.contains(&format!("({hold} s)")), "{hold}: {e}");
        let need: f64 =
            e.split("makes a point is ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
        needs.push(need);
    }
    assert_eq!(needs[0], needs[1]);
    // The hold it names makes points: a simulated run of it reduces to a point per hold.
    let need = needs[0];
    assert!(need > 6.0 && need < 30.0, "{need}");
    let (tmp, dir) = campaign_dir("h1");
    let mut m = RunSpec::new("s1", RunKind::Model, "sphere", Some(SPHERE));
    m.loadcell_hz = 1_000.0;
    m.tunnel_hz = 100.0;
    m.hold_s = need.ceil();
    m.setpoints_pa = vec![250.0, 600.0];
    write_run(&dir, &m);
    let out = tmp.path().join("o");
    let o = wtdaq(&["reduce", "-q", s(&dir), "--out", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(points_in(&out), 2, "{}", stderr(&o));
    let o = wtdaq(&plan_args(&["--hold-s", "30"]));
    assert!(!stderr(&o).contains("can never make a point"), "{}", stderr(&o));
}
