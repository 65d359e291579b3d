//! The reduction against bad recorded data and bad files (the reduce side
//! of "bad input gets a clear error, nothing is lost"): an absurd sample costs one sample, not the run; files
//! that would hang or be guessed at are refused; every run, hold and mark
//! that is left out is said.

use crate::support;
use crate::support::cli::run as wtdaq;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use crate::support::*;
use wtdaq::record::RunKind;
use wtdaq::reduce::{self, PlateauNote, ReduceOptions, TareStatus};
use wtdaq::reduce::{NotARun, Warning};

/// The warnings as printed, one a line.
fn text(warnings: &[Warning]) -> String {
    warnings.iter().map(ToString::to_string).collect::<Vec<_>>().join("\n")
}

/// A tare and a model run at 2 kHz: small enough to write and reduce in a second or two.
fn small_campaign(dir: &Path) -> Vec<PointTruth> {
    let mut m = RunSpec::new("kite", RunKind::Model, "box-kite", Some(BOX_KITE));
    m.seed = 22;
    tare_and_model(dir, 2_000.0, 21, m)
}

/// Replace line `line` (1-based, the header is line 1) of a file.
fn edit_line(path: &Path, line: usize, f: impl Fn(&str) -> String) -> String {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines[line - 1] = f(&lines[line - 1]);
    std::fs::write(path, lines.join("\n") + "\n").unwrap();
    lines[line - 1].clone()
}

/// Set the named columns of one line to `value`.
fn set_fields(path: &Path, line: usize, columns: &[&str], value: &str) {
    let header = std::fs::read_to_string(path).unwrap().lines().next().unwrap().to_owned();
    let names: Vec<&str> = header.split(',').collect();
    edit_line(path, line, |l| {
        let mut f: Vec<String> = l.split(',').map(String::from).collect();
        for c in columns {
            let i = names.iter().position(|n| n == c).unwrap_or_else(|| panic!("no column {c}"));
            f[i] = value.to_owned();
        }
        f.join(",")
    });
}

#[test]
fn one_absurd_sample_costs_one_sample_not_the_run() {
    let (_tmp, dir) = campaign_dir("absurd");
    let truth = small_campaign(&dir);
    let clean = reduce::reduce_campaign(&dir, &ReduceOptions::default()).unwrap();
    let clean_pts: Vec<_> = clean.points.iter().filter(|p| p.run_id == "kite").cloned().collect();
    assert_eq!(clean_pts.len(), truth.len(), "{clean_pts:#?}");
    // A clean run has nothing to say about its holds.
    assert!(
        !clean.warnings.iter().any(|w| matches!(
            w,
            Warning::Plateau { .. } | Warning::TooFewSamples { .. } | Warning::BelowMinQ { .. }
        )),
        "{:?}",
        clean.warnings
    );
    assert!(!text(&clean.warnings).contains("makes no point"), "{:?}", clean.warnings);

    // In the middle of the 250 Pa hold (t = 12 + 18 + 6 + 6 = 42 s): one tunnel
    // line with q = 1e308 (both units), one with T = NaN; one load-cell line with
    // Fy = 1e200 lbf and one with Fz = inf.
    let tn = dir.join("kite/tunnel.csv");
    let lc = dir.join("kite/loadcell.csv");
    let tn_line = 42_000 + 2; // 1 kHz, header on line 1
    let lc_line = 84_000 + 2; // 2 kHz
    set_fields(&tn, tn_line, &["q_pa", "q_psf"], "1e308");
    set_fields(&tn, tn_line + 500, &["t_c", "t_f"], "NaN");
    set_fields(&lc, lc_line, &["fy_lbf"], "1e200");
    set_fields(&lc, lc_line + 999, &["fz_lbf"], "inf");

    let res = reduce::reduce_campaign(&dir, &ReduceOptions::default()).unwrap();
    let pts: Vec<_> = res.points.iter().filter(|p| p.run_id == "kite").collect();
    assert_eq!(pts.len(), clean_pts.len(), "{pts:#?}");
    for ((p, c), t) in pts.iter().zip(&clean_pts).zip(&truth) {
        assert!((p.cd - c.cd).abs() <= 0.1 * c.u_cd, "cd {} vs clean {} (u {})", p.cd, c.cd, c.u_cd);
        assert!((p.cd - t.cd).abs() <= 2.0 * p.u_cd.max(0.01 * t.cd), "cd {} vs true {}", p.cd, t.cd);
        assert!((p.q_pa - c.q_pa).abs() < 0.01 * c.q_pa);
        assert!(p.cd.is_finite() && p.u_cd.is_finite());
    }
    let run = res.runs.iter().find(|r| r.meta.run_id == "kite").unwrap();
    assert_eq!((run.tunnel.rejected, run.loadcell.rejected), (2, 2));
    let rejected: Vec<(&str, u64, usize)> = res
        .warnings
        .iter()
        .filter_map(|w| match w {
            Warning::NonPhysicalSamples { run, file, count, first } if run.run_id == "kite" => {
                Some((file.as_str(), *count, first.len()))
            }
            _ => None,
        })
        .collect();
    assert_eq!(rejected, [("loadcell.csv", 2, 2), ("tunnel.csv", 2, 2)], "{:?}", res.warnings);
    let w = text(&res.warnings);
    for want in [
        format!(
            "kite: tunnel.csv: 2 non-physical samples left out of the reduction: line {tn_line} (t = 42.0000 s): q = 1e308 Pa, outside the tunnel's q range (-1225.7346 to 2451.4693 Pa)"
        ),
        format!("line {} (t = 42.5000 s): T is NaN", tn_line + 500),
        format!(
            "kite: loadcell.csv: 2 non-physical samples left out of the reduction: line {lc_line} (t = 42.0000 s): Fy = 4.448"
        ),
        format!("line {}", lc_line + 999),
    ] {
        assert!(w.contains(&want), "wanted `{want}` in\n{w}");
    }
    assert!(w.contains("beyond 2 times the load cell's range of ±130 N"), "{w}");
}

#[test]
fn a_fifo_run_file_is_refused_not_waited_on() {
    let (_tmp, dir) = campaign_dir("fifo");
    let mut m = RunSpec::new("m1", RunKind::Model, "sphere", Some(SPHERE));
    m.loadcell_hz = 1_000.0;
    m.setpoints_pa = vec![100.0];
    write_run(&dir, &m);
    for f in ["loadcell.csv", "tunnel.csv", "events.csv", "run.toml"] {
        let p = dir.join("m1").join(f);
        let keep = std::fs::read(&p).unwrap();
        std::fs::remove_file(&p).unwrap();
        assert!(Command::new("mkfifo").arg(&p).status().unwrap().success());
        // Waits on the child's exit (assert_cmd's timeout kills it after 20 s).
        let t0 = Instant::now();
        let o = support::cli::cmd()
            .args(["reduce", "-q", dir.to_str().unwrap(), "--out", dir.join("o").to_str().unwrap()])
            .timeout(Duration::from_secs(20))
            .output()
            .unwrap();
        let status = o.status;
        assert!(t0.elapsed() < Duration::from_secs(20), "reduce hangs on a FIFO {f}");
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        if f == "run.toml" {
            // The folder is not a run any more: said by name, and the campaign has no runs.
            assert!(!status.success() && err.contains("no runs found"), "{f}: {err}");
        } else {
            assert!(!status.success(), "{f}: {err}");
            assert!(
                err.contains(&format!("m1/{f}: is a FIFO (named pipe), not a regular file")),
                "{f}: {err}"
            );
        }
        std::fs::remove_file(&p).unwrap();
        std::fs::write(&p, keep).unwrap();
    }
}

#[test]
fn duplicated_columns_and_non_utf8_headers_are_refused_in_sentences() {
    let (_tmp, dir) = campaign_dir("columns");
    let mut m = RunSpec::new("m1", RunKind::Model, "sphere", Some(SPHERE));
    m.loadcell_hz = 1_000.0;
    m.setpoints_pa = vec![100.0];
    write_run(&dir, &m);
    let lc = dir.join("m1/loadcell.csv");
    let text = std::fs::read_to_string(&lc).unwrap();
    let run = |dir: &Path| {
        let o = wtdaq(&["reduce", "-q", dir.to_str().unwrap(), "--out", dir.join("o").to_str().unwrap()]);
        assert!(!o.status.success());
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    // A second `fy_lbf` where `tz_lbfin` was.
    std::fs::write(&lc, text.replacen("tz_lbfin", "fy_lbf", 1)).unwrap();
    let err = run(&dir);
    assert!(
        err.contains("m1/loadcell.csv: line 1: the header names column `fy_lbf` twice (columns 4 and 8)"),
        "{err}"
    );
    // A header with bytes that are not UTF-8.
    let mut bytes = text.clone().into_bytes();
    bytes.splice(5..5, [0xff, 0xfe]);
    std::fs::write(&lc, bytes).unwrap();
    let err = run(&dir);
    assert!(err.contains("m1/loadcell.csv: line 1: field 2 is not UTF-8 text"), "{err}");
    assert!(!err.contains("Utf8 {") && !err.contains("Position"), "{err}");
}

#[test]
fn absurd_run_and_config_values_are_refused_naming_the_key() {
    let (_tmp, dir) = campaign_dir("values");
    let mut m = RunSpec::new("m1", RunKind::Model, "sphere", Some(SPHERE));
    m.loadcell_hz = 1_000.0;
    m.setpoints_pa = vec![100.0];
    write_run(&dir, &m);
    let toml = dir.join("m1/run.toml");
    let meta = std::fs::read_to_string(&toml).unwrap();
    let reduce_err = |extra: &[&str]| {
        let mut args = vec!["reduce", "-q", dir.to_str().unwrap()];
        args.extend_from_slice(extra);
        let o = wtdaq(&args);
        assert!(!o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    // A diameter of 1e308 gave C_D = 0 and exit 0.
    std::fs::write(&toml, meta.replace("diameter_m = 0.08", "diameter_m = 1e308")).unwrap();
    let err = reduce_err(&[]);
    assert!(
        err.contains("m1/run.toml: key `diameter_m` is 1e308, expected a number above 0 to 10 m"),
        "{err}"
    );
    // Within 10 m but larger than the test section.
    std::fs::write(&toml, meta.replace("diameter_m = 0.08", "diameter_m = 2.0")).unwrap();
    let err = reduce_err(&[]);
    assert!(err.contains("m1/run.toml: the model's reference area") && err.contains("`diameter_m`"), "{err}");
    std::fs::write(&toml, &meta).unwrap();
    // The tunnel file and the model catalogue.
    let tunnel = dir.join("tunnel.toml");
    let ncsu = wtdaq::config::NCSU_TUNNEL_TOML;
    for (from, to, want) in [
        ("turbulence_factor = 1.2515", "turbulence_factor = 1e300", "key `turbulence_factor` is 1e300"),
        ("min_hold_s = 5.0", "min_hold_s = inf", "key `min_hold_s` is inf"),
        ("max_q_psf = 25.6", "max_q_psf = 0.5", "key `max_q_psf` (0.5) must be above `min_q_psf`"),
        (
            "loadcell_range_n = [130.0, 130.0, 400.0]",
            "loadcell_range_n = [130.0, 1e308, 400.0]",
            "key `loadcell_range_n`",
        ),
    ] {
        assert!(ncsu.contains(from), "{from}");
        std::fs::write(&tunnel, ncsu.replace(from, to)).unwrap();
        let err = reduce_err(&["--tunnel", tunnel.to_str().unwrap()]);
        assert!(err.contains("tunnel.toml: ") && err.contains(want), "{err}");
    }
    // campaign.toml: a path that is not a string is refused, not ignored.
    std::fs::write(dir.join("campaign.toml"), "tunnel = 5\n").unwrap();
    let err = reduce_err(&[]);
    assert!(err.contains("campaign.toml: key `tunnel` is a integer (`5`), expected a string"), "{err}");
    std::fs::remove_file(dir.join("campaign.toml")).unwrap();
    let models = dir.join("models.toml");
    std::fs::write(&models, "[sphere]\ndiameter_m = 1e308\n").unwrap();
    let err = reduce_err(&["--models", models.to_str().unwrap()]);
    assert!(err.contains("models.toml: model `sphere`: key `diameter_m` is 1e308"), "{err}");
}

#[test]
fn every_run_left_out_is_named() {
    let (_tmp, dir) = campaign_dir("named");
    small_campaign(&dir);
    // A folder of run files without run.toml, and a model the catalogue does not know.
    std::fs::create_dir_all(dir.join("stray")).unwrap();
    std::fs::copy(dir.join("kite/loadcell.csv"), dir.join("stray/loadcell.csv")).unwrap();
    let toml = dir.join("kite/run.toml");
    let meta = std::fs::read_to_string(&toml).unwrap();
    std::fs::write(&toml, meta.replace("model = \"box-kite\"", "model = \"box-kyte\"")).unwrap();
    let res = reduce::reduce_campaign(&dir, &ReduceOptions::default()).unwrap();
    let w = text(&res.warnings);
    assert!(
        res.warnings
            .iter()
            .any(|x| matches!(x, Warning::FolderNotReduced { folder, reason: NotARun::NoRunToml }
            if folder.ends_with("stray"))),
        "{w}"
    );
    assert!(
        res.warnings.iter().any(|x| matches!(x, Warning::UnknownModel { run, model, .. }
            if run.run_id == "kite" && model == "box-kyte")),
        "{w}"
    );
    assert!(w.contains("stray is not reduced: it has no run.toml"), "{w}");
    assert!(w.contains("kite: model `box-kyte` is not in the model catalogue (known: box-kite,"), "{w}");
    assert_eq!(res.points.len(), 3);
}

#[test]
fn a_tare_without_plateaus_is_warned_and_its_points_flagged() {
    let (_tmp, dir) = campaign_dir("empty-tare");
    let mut tare = RunSpec::new("sting", RunKind::Tare, "sting", None);
    tare.loadcell_hz = 1_000.0;
    tare.setpoints_pa = vec![];
    write_run(&dir, &tare);
    let mut m = RunSpec::new("kite", RunKind::Model, "box-kite", Some(BOX_KITE));
    m.loadcell_hz = 1_000.0;
    m.setpoints_pa = vec![200.0, 500.0];
    m.tare_run = Some("sting".into());
    write_run(&dir, &m);
    let res = reduce::reduce_campaign(&dir, &ReduceOptions::default()).unwrap();
    let w = text(&res.warnings);
    assert!(
        w.contains("kite: tare run sting has no steady point to subtract; reduced without a tare"),
        "{w}"
    );
    assert!(w.contains("sting: tare run without a steady point"), "{w}");
    assert!(
        res.warnings.iter().any(|x| matches!(x, Warning::MissingTare { run, tare_run } if run.run_id == "kite" && tare_run == "sting")),
        "{w}"
    );
    assert!(
        res.warnings
            .iter()
            .any(|x| matches!(x, Warning::TareWithoutPlateaus { run } if run.run_id == "sting")),
        "{w}"
    );
    assert_eq!(res.points.len(), 2);
    assert!(res.points.iter().all(|p| p.tare == TareStatus::Missing));
}

#[test]
fn holds_that_make_no_point_say_why() {
    let (_tmp, dir) = campaign_dir("holds");
    let mut m = RunSpec::new("kite", RunKind::Model, "box-kite", Some(BOX_KITE));
    m.loadcell_hz = 1_000.0;
    // 40 Pa is below the 1.2 psf minimum; the 6.5 s holds leave under 5 s after trimming.
    m.setpoints_pa = vec![40.0, 250.0];
    m.hold_s = 6.5;
    write_run(&dir, &m);
    let res = reduce::reduce_campaign(&dir, &ReduceOptions::default()).unwrap();
    let w = text(&res.warnings);
    for q in ["q = 40.0 Pa", "q = 24"] {
        assert!(
            res.warnings.iter().any(|l| matches!(l, Warning::Plateau { run, note: PlateauNote::StretchTooShort { min_hold_s, .. } }
                    if run.run_id == "kite" && *min_hold_s == 5.0)
                && l.to_string().starts_with(&format!("kite: the steady stretch at {q}"))
                && l.to_string().contains("shorter than `min_hold_s` = 5 s")),
            "{q}: {w}"
        );
    }
    assert!(res.points.is_empty());
    // Long enough holds: the low one is below the minimum q, and said to be.
    let (_tmp2, dir2) = campaign_dir("holds2");
    m.hold_s = 12.0;
    write_run(&dir2, &m);
    let res = reduce::reduce_campaign(&dir2, &ReduceOptions::default()).unwrap();
    let w = text(&res.warnings);
    assert!(w.contains("makes no point: below the tunnel's minimum q of 1.2 psf"), "{w}");
    assert!(
        res.warnings.iter().any(|x| matches!(x, Warning::BelowMinQ { run, q_pa, min_q_psf, .. }
            if run.run_id == "kite" && (q_pa - 40.0).abs() < 1.0 && *min_q_psf == 1.2)),
        "{w}"
    );
    assert_eq!(res.points.len(), 1);
}

#[test]
fn plan_refuses_absurd_numbers() {
    for (args, want) in [
        (&["--wind", "2:1e300"][..], "--wind: the maximum wind must be at most 1000 m/s"),
        (&["--wind", "2:inf"], "the maximum wind must be a positive number"),
        (&["--wind", "2:30", "--model-diameter", "1e308"], "the model diameter must be at most 10 m"),
        (&["--wind", "2:30", "--cd-guess", "1e300"], "guessed drag coefficient must be at most 100"),
        (&["--wind", "2:30", "--hold", "1e20"], "the hold time must be at most 86400 s"),
        (
            &["--wind", "2:30", "--wind-off", "1e20"],
            "--wind-off-s must be a number of seconds from 0 to 86400",
        ),
    ] {
        let mut a = vec!["plan", "--atmosphere", "mars", "--body-diameter", "6"];
        a.extend_from_slice(args);
        let o = wtdaq(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(want), "{args:?}: {err}");
    }
    // A schedule asking for q = 1e300 is refused at the line.
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("s.toml");
    std::fs::write(&p, "format = \"wtdaq-schedule/1\"\n[[setpoint]]\nq_pa = 1e300\nhold_s = 10\n").unwrap();
    let e = wtdaq::plan::load_schedule(&p).unwrap_err().to_string();
    assert!(
        e.contains("line 3: set-point 1: `q_pa` must be a positive number of Pa up to 1e6, found 1e300"),
        "{e}"
    );
}

#[test]
fn load_limits_come_from_the_runs_calibration_file() {
    let (_tmp, dir) = campaign_dir("cal-limits");
    small_campaign(&dir);
    // Fy = 20 lbf (89 N) in the 250 Pa hold: within twice the tunnel file's
    // 130 N, beyond twice the 20 N of a calibration file rated at 20 N on Fy.
    let lc = dir.join("kite/loadcell.csv");
    set_fields(&lc, 84_000 + 2, &["fy_lbf"], "20");
    let res = reduce::reduce_campaign(&dir, &ReduceOptions::default()).unwrap();
    let run = res.runs.iter().find(|r| r.meta.run_id == "kite").unwrap();
    assert_eq!(run.loadcell.rejected, 0);
    let cal =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/calibration/sim-gamma-si-130-10.cal"))
            .unwrap();
    let fy = "<Axis Name=\"Fy\"";
    let at = cal.find(fy).unwrap();
    let line_end = at + cal[at..].find('\n').unwrap();
    let small = format!("{}{}", &cal[..at], cal[at..line_end].replace("max=\"130\"", "max=\"20\""))
        + &cal[line_end..];
    assert_ne!(small, cal);
    std::fs::write(dir.join("small.cal"), small).unwrap();
    let toml = dir.join("kite/run.toml");
    let meta = std::fs::read_to_string(&toml).unwrap();
    std::fs::write(&toml, format!("calibration = \"small.cal\"\n{meta}")).unwrap();
    let res = reduce::reduce_campaign(&dir, &ReduceOptions::default()).unwrap();
    let run = res.runs.iter().find(|r| r.meta.run_id == "kite").unwrap();
    assert_eq!(run.loadcell.rejected, 1);
    let w = text(&res.warnings);
    assert!(
        w.contains(&format!("line {}", 84_000 + 2))
            && w.contains("beyond 2 times the load cell's range of ±20 N"),
        "{w}"
    );
}
