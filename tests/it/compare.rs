//! Comparison reports: several campaigns in one report, published reference
//! data, re-taring from the command line, a missing tare, and figures whose
//! error bars and series a reviewer can see.
//!
//! Campaigns are tests/it/support's physics at report-test rates: a sting tare,
//! the sphere (Clift, Grace & Weber's curve) and the Box Kite at two
//! attitudes. The second campaign's Box Kite is given 5 % more drag, so the
//! two families must differ by that in the tables.

use crate::support;
use crate::support::cli::run as wtdaq;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::support::{BOX_KITE, RunSpec, SPHERE, Truth};
use wtdaq::record::RunKind;
use wtdaq::reduce::{ReduceOptions, TareStatus, reduce_campaigns};
use wtdaq::report::FullScale;
use wtdaq::report::{Figure, figure_list_with, load_reference};

fn kite_plus_5(re: f64) -> f64 {
    1.05 * (BOX_KITE.cd)(re)
}

/// A small campaign: sting tare at α = β = 0, sphere, Box Kite at 0 and at
/// α = 15°, β = 10° (tared at 0: another attitude, used with a warning).
fn write_campaign(dir: &Path, kite: Truth, seed: u64, kite_tare: &str) {
    std::fs::create_dir_all(dir).unwrap();
    let mk = |id: &str, kind, model: &str, truth: Option<Truth>, s: u64| {
        let mut r = RunSpec::new(id, kind, model, truth);
        r.loadcell_hz = 1000.0;
        r.tunnel_hz = 100.0;
        r.setpoints_pa = vec![80.0, 160.0, 300.0];
        r.hold_s = 10.0;
        r.transition_s = 5.0;
        r.wind_off_s = 10.0;
        r.seed = seed + s;
        r
    };
    let mut tare = mk("sting0", RunKind::Tare, "sting", None, 1);
    tare.setpoints_pa = vec![70.0, 120.0, 220.0, 320.0];
    let mut sphere = mk("sphere1", RunKind::Model, "sphere", Some(SPHERE), 2);
    sphere.tare_run = Some("sting0".into());
    let mut kite0 = mk("kite-a0", RunKind::Model, "box-kite", Some(kite), 3);
    kite0.tare_run = Some(kite_tare.into());
    let mut kite15 = mk("kite-a15b10", RunKind::Model, "box-kite", Some(kite), 4);
    kite15.alpha_deg = 15.0;
    kite15.beta_deg = 10.0;
    kite15.tare_run = Some("sting0".into());
    let specs = [tare, sphere, kite0, kite15];
    std::thread::scope(|s| {
        for sp in &specs {
            s.spawn(move || support::write_run(dir, sp));
        }
    });
}

/// The repository's own copy of Roos & Willmarth's sphere data.
fn roos_sphere() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("calibration/reference/roos-willmarth-1971-sphere.csv")
}

fn two_campaigns(root: &Path) -> (PathBuf, PathBuf) {
    let (a, b) = (root.join("lab-2025"), root.join("lab-2026"));
    std::thread::scope(|s| {
        s.spawn(|| write_campaign(&a, BOX_KITE, 100, "sting0"));
        s.spawn(|| write_campaign(&b, Truth { cd: kite_plus_5, ..BOX_KITE }, 200, "sting0"));
    });
    (a, b)
}

#[test]
fn two_campaigns_and_a_reference_in_one_report() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = two_campaigns(tmp.path());
    // A reference of our own for the Box Kite, with uncertainties: three
    // points inside the measured Re range.
    let kite_ref = tmp.path().join("kite-ref.csv");
    std::fs::write(
        &kite_ref,
        "# Test data: the simulator's Box Kite law at three Re (not a measurement).\n\
         re,cd,u_cd,model,label\n8.5e4,1.23,0.02,box-kite,law\n1e5,1.22,0.02,box-kite,law\n1.3e5,1.21,0.02,box-kite,law\n",
    )
    .unwrap();
    let out = tmp.path().join("report");
    let o = wtdaq(&[
        "report",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--reference",
        roos_sphere().to_str().unwrap(),
        "--reference",
        kite_ref.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    // The table says where every point came from, and the families differ
    // by the 5 % the second campaign's Box Kite was given.
    let mut rdr = csv::Reader::from_path(out.join("results.csv")).unwrap();
    let h = rdr.headers().unwrap().clone();
    let col = |n: &str| h.iter().position(|x| x == n).unwrap();
    let rows: Vec<csv::StringRecord> = rdr.records().map(|r| r.unwrap()).collect();
    let first: Vec<&str> = h.iter().take(15).collect();
    assert_eq!(
        first,
        "model,run_id,point,q_pa,rho_kgm3,t_c,v_ms,mu_pas,re_test,re_eff,cx,cy,cz,cd,u_cd"
            .split(',')
            .collect::<Vec<_>>()
    );
    let mean_cd = |camp: &str| {
        let v: Vec<f64> = rows
            .iter()
            .filter(|r| &r[col("campaign")] == camp && &r[col("run_id")] == "kite-a0")
            .map(|r| {
                let re: f64 = r[col("re_eff")].parse().unwrap();
                r[col("cd")].parse::<f64>().unwrap() / (BOX_KITE.cd)(re)
            })
            .collect();
        assert!(v.len() >= 2, "{camp}: {v:?}");
        v.iter().sum::<f64>() / v.len() as f64
    };
    eprintln!(
        "{:?}",
        std::fs::read_to_string(out.join("report.html"))
            .unwrap()
            .split("id=\"warnings\"")
            .nth(1)
            .unwrap()
            .split("</ul>")
            .next()
    );
    let ratio = mean_cd("lab-2026") / mean_cd("lab-2025");
    assert!((ratio - 1.05).abs() < 0.01, "second campaign 5 % higher: {ratio}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    let arr = json.as_array().unwrap();
    assert_eq!(arr.len(), rows.len());
    assert_eq!(arr[0]["campaign"], "lab-2025");
    assert!(arr[0]["cd"].is_number() && arr[0]["cmx"].is_number() && arr[0]["drift_corrected"].is_boolean());
    assert_eq!(arr.last().unwrap()["campaign"], "lab-2026");

    // The HTML: both campaigns, the reference with its citation and hash.
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    for s in
        ["lab-2025", "lab-2026", "Roos, F. W. and Willmarth, W. W. (1971)", "doi:10.2514/3.6164", "CC-BY-4.0"]
    {
        assert!(html.contains(s), "report lacks {s}");
    }
    assert!(html.contains(&wtdaq::digest::sha256_hex(&std::fs::read(roos_sphere()).unwrap())));
    assert!(html.contains(&wtdaq::digest::sha256_hex(&std::fs::read(&kite_ref).unwrap())));
    // Every input of both campaigns in the provenance, named by campaign.
    for c in ["lab-2025", "lab-2026"] {
        for r in ["sting0", "sphere1", "kite-a0", "kite-a15b10"] {
            let p = format!("{c}/{r}/loadcell.csv");
            let sha = wtdaq::digest::sha256_hex(&std::fs::read(tmp.path().join(&p)).unwrap());
            assert!(html.contains(&p) && html.contains(&sha), "provenance lacks {p}");
        }
    }
    // Tables carry α and β; the summary has one row per campaign, model and attitude.
    assert!(html.contains("<th>α (°)</th><th>β (°)</th>"));
    let summary = &html[html.find("id=\"summary\"").unwrap()..html.find("id=\"figures\"").unwrap()];
    assert_eq!(
        summary.matches("<tr><td class=\"l\">lab-20").count(),
        6,
        "2 campaigns × (sphere + 2 kite attitudes)"
    );
    assert!(out.join("figures/cd_attitude_box-kite.svg").is_file());
    assert_eq!(
        rows.iter().filter(|r| &r[col("campaign")] == "lab-2025").count()
            + rows.iter().filter(|r| &r[col("campaign")] == "lab-2026").count(),
        rows.len()
    );

    // The data behind the figures: both families and the reference drawn.
    let res = reduce_campaigns(&[a, b], &ReduceOptions::default()).unwrap();
    let refs = vec![load_reference(&roos_sphere()).unwrap(), load_reference(&kite_ref).unwrap()];
    let figs = figure_list_with(&res, &refs, FullScale::default());
    let cd_kite = figs.iter().find(|f| f.stem() == "cd_re_box-kite").unwrap().bar_log();
    let labels: Vec<&str> = cd_kite.iter().map(|l| l.series.as_str()).collect();
    for want in [
        "lab-2025: C_{D} at α = 0°, β = 0°",
        "lab-2025: C_{D} at α = 15°, β = 10°",
        "lab-2026: C_{D} at α = 0°, β = 0°",
        "lab-2026: C_{D} at α = 15°, β = 10°",
    ] {
        let n = labels.iter().filter(|l| l.starts_with(want)).count();
        assert!(n >= 2, "{want}: {labels:?}");
    }
    assert_eq!(cd_kite.iter().filter(|l| l.reference && l.series == "law").count(), 3);
    let sphere = figs.iter().find(|f| f.stem() == "sphere_validation").unwrap().bar_log();
    assert!(sphere.iter().any(|l| l.reference && l.series.starts_with("Roos & Willmarth")));
    // Coincident series (same Re, two campaigns) are drawn apart.
    let a0: Vec<_> = cd_kite.iter().filter(|l| l.series.starts_with("lab-2025: C_{D} at α = 0°")).collect();
    let b0: Vec<_> = cd_kite.iter().filter(|l| l.series.starts_with("lab-2026: C_{D} at α = 0°")).collect();
    for (p, q) in a0.iter().zip(&b0) {
        assert!((p.centre_px.0 - q.centre_px.0).abs() >= 2, "{p:?} {q:?}");
    }
    // The tare figures: the first campaign's tare points filled, the other's open.
    let tares: Vec<(&str, Option<&str>)> = figs
        .iter()
        .filter_map(|f| match f {
            Figure::Tare { run, other_campaign, .. } => Some((run.campaign.as_str(), *other_campaign)),
            _ => None,
        })
        .collect();
    assert_eq!(tares, [("lab-2025", None), ("lab-2026", Some("lab-2026"))]);
}

#[test]
fn error_bars_are_never_hidden_by_markers() {
    let tmp = tempfile::tempdir().unwrap();
    let a = tmp.path().join("c");
    write_campaign(&a, BOX_KITE, 300, "sting0");
    let res = reduce_campaigns(&[a], &ReduceOptions::default()).unwrap();
    let figs = figure_list_with(&res, &[], FullScale::default());
    let mut n = 0;
    for f in figs.iter().filter(|f| {
        matches!(
            f,
            Figure::CdRe { .. } | Figure::Comparison { .. } | Figure::Sphere { .. } | Figure::CxCz { .. }
        )
    }) {
        for l in f.bar_log().iter().filter(|l| !l.reference) {
            n += 1;
            // Either the bar reaches beyond the marker, or its caps are wider than it.
            assert!(l.bar_half_px > l.marker_r_px || l.cap_half_px > l.marker_r_px, "{}: {l:?}", f.stem());
            assert!(l.cap_half_px > l.marker_r_px, "caps always wider than the marker: {l:?}");
            assert!(l.bar_over_marker);
        }
    }
    assert!(n >= 4 * 9, "every point of every coefficient figure checked: {n}");
    // A point whose uncertainty is tiny: its bar is shorter than the marker,
    // and the caps keep it visible.
    let mut tiny: Vec<wtdaq::reduce::PointResult> =
        res.points.iter().filter(|p| p.model == "sphere").cloned().collect();
    for p in &mut tiny {
        p.u_cd = 1e-6;
        p.u_re_eff = 1.0;
    }
    let fig = Figure::CdRe {
        model: "sphere".into(),
        points: tiny.iter().collect(),
        refs: vec![],
        full_scale: FullScale::None,
    };
    let log = fig.bar_log();
    assert_eq!(log.len(), tiny.len());
    for l in &log {
        assert!(l.bar_half_px < l.marker_r_px && l.cap_half_px > l.marker_r_px, "{l:?}");
    }
    // Attitude series are labelled on the C_x/C_z figure too.
    let cxcz = figs.iter().find(|f| f.stem() == "cx_cz_box-kite").unwrap().bar_log();
    assert!(cxcz.iter().any(|l| l.series.starts_with("C_{x} (side) at α = 15°, β = 10°")));
    assert!(cxcz.iter().any(|l| l.series.starts_with("C_{z} (lift) at α = 0°, β = 0°")));
}

#[test]
fn retaring_from_the_command_line_and_a_missing_tare() {
    let tmp = tempfile::tempdir().unwrap();
    let a = tmp.path().join("c");
    // kite-a0 names a tare run that is not there (the model was recorded
    // before its tare run): the report still renders, that run untared.
    write_campaign(&a, BOX_KITE, 400, "sting-later");
    let out = tmp.path().join("r");
    let o = wtdaq(&[
        "report",
        a.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--full-scale",
        "earth:2",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("names `sting-later`, which is not a tare run"), "warning in the report");
    assert!(html.contains("Earth v, 2 m body (m/s)"));
    assert!(
        out.join("figures/cd_re_box-kite.png").is_file() && out.join("figures/run_kite-a0.png").is_file()
    );
    let res = reduce_campaigns(std::slice::from_ref(&a), &ReduceOptions::default()).unwrap();
    let kite0: Vec<_> = res.points.iter().filter(|p| p.run_id == "kite-a0").collect();
    assert_eq!(kite0.len(), 3);
    assert!(kite0.iter().all(|p| p.tare == TareStatus::Missing && p.tare_run.is_none()));
    // Untared, the sting's drag is in the model's: C_D too high.
    let truth_err = |p: &wtdaq::reduce::PointResult| p.cd / (BOX_KITE.cd)(p.re_eff) - 1.0;
    assert!(
        kite0.iter().all(|p| truth_err(p) > 0.02),
        "{:?}",
        kite0.iter().map(|p| truth_err(p)).collect::<Vec<_>>()
    );

    // --tare puts the right sting run back, overriding run.toml.
    let opts = ReduceOptions { tares: vec![("kite-a0".into(), "sting0".into())], ..Default::default() };
    let res = reduce_campaigns(std::slice::from_ref(&a), &opts).unwrap();
    let kite0: Vec<_> = res.points.iter().filter(|p| p.run_id == "kite-a0").collect();
    assert!(
        kite0.iter().all(|p| p.tare == TareStatus::Interpolated && p.tare_run.as_deref() == Some("sting0"))
    );
    assert!(
        kite0.iter().all(|p| truth_err(p).abs() < 0.01),
        "{:?}",
        kite0.iter().map(|p| truth_err(p)).collect::<Vec<_>>()
    );
    assert!(!res.warnings.iter().any(|w| w.to_string().contains("sting-later")));
    // The α = 15° run tared at α = 0 says so.
    assert!(
        res.warnings.iter().any(|w| w.to_string().contains("kite-a15b10: tare run sting0 is at alpha 0"))
    );

    // Through the command line, and errors that name what is wrong.
    let out2 = tmp.path().join("r2");
    let o = wtdaq(&[
        "reduce",
        a.to_str().unwrap(),
        "--tare",
        "kite-a0=sting0",
        "--out",
        out2.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out2.join("results.csv")).unwrap();
    assert_eq!(
        csv.lines()
            .filter(|l| l.starts_with("box-kite,kite-a0,") && l.contains(",interpolated,sting0,"))
            .count(),
        3
    );
    let o = wtdaq(&["reduce", a.to_str().unwrap(), "--tare", "nosuch=sting0", "--quiet"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("`nosuch` is not a model run") && err.contains("kite-a0"),
        "{err}"
    );
    let o = wtdaq(&["reduce", a.to_str().unwrap(), "--tare", "kite-a0", "--quiet"]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("MODEL_RUN=TARE_RUN"));
    // A tare run named but not a tare run: reduced untared, flagged.
    let opts = ReduceOptions { tares: vec![("kite-a0".into(), "sphere1".into())], ..Default::default() };
    let res = reduce_campaigns(std::slice::from_ref(&a), &opts).unwrap();
    assert!(res.points.iter().filter(|p| p.run_id == "kite-a0").all(|p| p.tare == TareStatus::Missing));
    assert!(res.warnings.iter().any(|w| w.to_string().contains("--tare names `sphere1`")));
}

#[test]
fn a_malformed_reference_is_refused_naming_its_line() {
    let tmp = tempfile::tempdir().unwrap();
    let a = tmp.path().join("c");
    std::fs::create_dir_all(&a).unwrap();
    let bad = tmp.path().join("bad.csv");
    std::fs::write(&bad, "# A citation\nre,cd\n1e4,0.4\n2e4,zero point four\n").unwrap();
    let o = wtdaq(&["report", a.to_str().unwrap(), "--reference", bad.to_str().unwrap(), "--quiet"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("bad.csv: line 4") && err.contains("`cd`"), "{err}");
    let o = wtdaq(&["report", a.to_str().unwrap(), "--full-scale", "jupiter:3", "--quiet"]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("mars or earth"));
}

#[test]
fn results_csv_reads_in_python_without_options() {
    let tmp = tempfile::tempdir().unwrap();
    let a = tmp.path().join("c");
    write_campaign(&a, BOX_KITE, 500, "sting0");
    let out = tmp.path().join("r");
    let o = wtdaq(&["reduce", a.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success());
    let csv_path = out.join("results.csv");
    let n_rows = std::fs::read_to_string(&csv_path).unwrap().lines().count() - 1;
    let Ok(py) = Command::new("python3").arg("--version").output() else {
        eprintln!("python3 is not installed: the Python readability check is skipped");
        return;
    };
    assert!(py.status.success());
    // The csv module: one header row, then rows of the header's length, numbers parse.
    let script = "import csv, sys\n\
        rows = list(csv.DictReader(open(sys.argv[1], newline='')))\n\
        assert all(len(r) == len(rows[0]) for r in rows)\n\
        print(len(rows), sum(float(r['cd']) for r in rows) / len(rows), rows[0]['campaign'])\n";
    let o = Command::new("python3").args(["-c", script, csv_path.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let f: Vec<&str> = text.split_whitespace().collect();
    assert_eq!(f[0].parse::<usize>().unwrap(), n_rows);
    assert_eq!(f[2], "c");
    let res = reduce_campaigns(&[a], &ReduceOptions::default()).unwrap();
    let mean = res.points.iter().map(|p| p.cd).sum::<f64>() / res.points.len() as f64;
    assert!((f[1].parse::<f64>().unwrap() - mean).abs() < 1e-6);
    // pandas, if installed: every coefficient column numeric, no options given.
    let script = "import sys\n\
        import pandas as pd\n\
        d = pd.read_csv(sys.argv[1])\n\
        assert all(str(d[c].dtype) == 'float64' for c in ['q_pa', 're_eff', 'cd', 'u_cd', 'cmx', 'u_cmz'])\n\
        print(len(d), len(d.columns))\n";
    let o = Command::new("python3").args(["-c", script, csv_path.to_str().unwrap()]).output().unwrap();
    if String::from_utf8_lossy(&o.stderr).contains("No module named 'pandas'") {
        eprintln!("pandas is not installed: the pandas check is skipped");
        return;
    }
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let f: Vec<usize> = text.split_whitespace().map(|x| x.parse().unwrap()).collect();
    assert_eq!(f, vec![n_rows, wtdaq::reduce::RESULTS_COLUMNS.len()]);
}
