//! Closed-loop tests of the reduction: a campaign synthesised from physics
//! (tests/it/support) is reduced and compared with its known truth.

use crate::support::cli::run as wtdaq;

use crate::support::*;
use wtdaq::record::RunKind;
use wtdaq::reduce::{self, ReduceOptions, TareStatus};
use wtdaq::reduce::{MissingZero, Stream, Warning};

#[test]
fn recovers_coefficients_and_reynolds_numbers() {
    let (_tmp, dir) = campaign_dir("closed-loop");
    let truth = standard_campaign(&dir);
    let res = reduce::reduce_campaign(&dir, &ReduceOptions::default()).unwrap();
    let mut covered = 0;
    let mut total = 0;
    for (run_id, pts) in &truth {
        let got: Vec<_> = res.points.iter().filter(|p| &p.run_id == run_id).collect();
        // 40 Pa (0.84 psf) is below the 1.2 psf minimum: left out.
        let expected: Vec<_> = pts.iter().filter(|p| p.q_pa > 57.46).collect();
        assert_eq!(got.len(), expected.len(), "{run_id}: {got:#?}");
        for (p, t) in got.iter().zip(&expected) {
            let e_cd = (p.cd - t.cd) / t.cd;
            let e_re = (p.re_eff - t.re_eff) / t.re_eff;
            println!(
                "{run_id} q {:7.1} cd {:.4} true {:.4} err {:+.3} % u_cd {:.4} ({:.2} %)  re {:.0} true {:.0} err {:+.3} %  cx {:+.4}/{:+.4} cz {:+.4}/{:+.4} tare {:?}",
                p.q_pa,
                p.cd,
                t.cd,
                100.0 * e_cd,
                p.u_cd,
                100.0 * p.u_cd / p.cd,
                p.re_eff,
                t.re_eff,
                100.0 * e_re,
                p.cx,
                t.cx,
                p.cz,
                t.cz,
                p.tare
            );
            assert!((p.q_pa - t.q_pa).abs() / t.q_pa < 0.01, "{run_id}: q {} vs {}", p.q_pa, t.q_pa);
            assert!(e_cd.abs() < 0.01, "{run_id} q {}: cd {} vs true {}", t.q_pa, p.cd, t.cd);
            assert!(e_re.abs() < 0.005, "{run_id} q {}: re_eff {} vs true {}", t.q_pa, p.re_eff, t.re_eff);
            assert!((p.cx - t.cx).abs() < 0.01, "{run_id}: cx {} vs {}", p.cx, t.cx);
            assert!((p.cz - t.cz).abs() < 0.01, "{run_id}: cz {} vs {}", p.cz, t.cz);
            println!(
                "   budget: stat {:.5} q {:.5} res {:.5} zero {:.5} tare {:.5} area {:.5} k {:.3} dof {:.1} batch {} s x {}",
                p.u_cd_stat,
                p.u_cd_q,
                p.u_cd_res,
                p.u_cd_zero,
                p.u_cd_tare,
                p.u_cd_area,
                p.k95,
                p.dof_eff,
                p.batch_s,
                p.n_batches
            );
            assert!(p.u_cd > 0.0 && p.u_cd < 0.05 * p.cd, "u_cd {} is not a sensible size", p.u_cd);
            assert_eq!(p.tare, TareStatus::Interpolated);
            assert!(p.drift_corrected);
            total += 1;
            if (p.cd - t.cd).abs() <= p.u_cd {
                covered += 1;
            }
        }
    }
    assert!(covered * 10 >= total * 8, "u_cd covers the true error at only {covered} of {total} points");
    // The gap is found and reported, not shifted.
    let sphere = res.runs.iter().find(|r| r.meta.run_id == "sphere-a0").unwrap();
    assert_eq!(sphere.inventory.loadcell_lost, 500);
    assert_eq!(sphere.loadcell.gaps.len(), 1);
    assert!((sphere.loadcell.gaps[0].t_s - 58.05).abs() < 1e-3, "{:?}", sphere.loadcell.gaps);
    assert!(
        res.warnings.iter().any(|w| matches!(w,
            Warning::SamplesLost { run, stream: Stream::Loadcell, lost: 500, gaps: 1 } if run.run_id == "sphere-a0")
            && w.to_string() == "sphere-a0: 500 load-cell samples lost in 1 gaps"),
        "{:?}",
        res.warnings
    );
    // The drift was seen: the zero moved by the synthesised 0.08 N over the run.
    let (z0, z1) = (sphere.drift.start.unwrap(), sphere.drift.end.unwrap());
    assert!(((z1.mean[1] - z0.mean[1]) - 0.08 * (z1.t_s - z0.t_s) / 96.0).abs() < 0.01);
    // Blockage of an 80 mm model in the NCSU section: 0.55 %.
    assert!((res.points[0].blockage_pct - 0.549).abs() < 0.002);
}

#[test]
fn missing_closing_zero_and_tare_range_are_flagged() {
    let (_tmp, dir) = campaign_dir("flags");
    let mut tare = RunSpec::new("sting", RunKind::Tare, "sting", None);
    tare.setpoints_pa = vec![100.0, 300.0];
    tare.loadcell_hz = 2_000.0;
    write_run(&dir, &tare);
    let mut m = RunSpec::new("kite", RunKind::Model, "box-kite", Some(BOX_KITE));
    m.setpoints_pa = vec![200.0, 500.0];
    m.tare_run = Some("sting".into());
    m.closing_wind_off = false;
    m.loadcell_hz = 2_000.0;
    let truth = write_run(&dir, &m);
    let res = reduce::reduce_campaign(&dir, &ReduceOptions::default()).unwrap();
    let pts: Vec<_> = res.points.iter().filter(|p| p.run_id == "kite").collect();
    assert_eq!(pts.len(), 2, "{pts:#?}");
    assert_eq!(pts[0].tare, TareStatus::Interpolated);
    assert_eq!(pts[1].tare, TareStatus::Extrapolated);
    assert!(pts.iter().all(|p| !p.drift_corrected));
    assert!(
        res.warnings.iter().any(|w| matches!(w,
            Warning::MissingZero { run, missing: MissingZero::Closing } if run.run_id == "kite")
            && w.to_string().starts_with("kite: ")
            && w.to_string().contains("not drift-corrected")),
        "{:?}",
        res.warnings
    );
    assert!(
        res.warnings.iter().any(|w| matches!(w,
            Warning::ExtrapolatedTare { run, points: 1 } if run.run_id == "kite")
            && w.to_string().contains("outside the tare's q range")),
        "{:?}",
        res.warnings
    );
    // Without the closing zero the drift is not removed: the error grows, but by
    // no more than the whole run's zero drift of Fy (the drag axis) over q·S, on
    // top of the 1 % the drift-corrected reduction meets; and u_cd says the tare
    // was extrapolated.
    let area_m2 = std::f64::consts::PI * m.d_m * m.d_m / 4.0;
    for (p, t) in pts.iter().zip(&truth) {
        let bound = m.drift_fy_n.abs() / (t.q_pa * area_m2) + 0.01 * t.cd;
        assert!((p.cd - t.cd).abs() < bound, "q {}: cd {} vs true {} (bound {bound})", t.q_pa, p.cd, t.cd);
    }
    assert!(pts[1].u_cd_tare > pts[0].u_cd_tare);
}

#[test]
fn cli_writes_the_contract_tables() {
    let (_tmp, dir) = campaign_dir("cli");
    let mut tare = RunSpec::new("sting", RunKind::Tare, "sting", None);
    tare.loadcell_hz = 1_000.0;
    write_run(&dir, &tare);
    let mut m = RunSpec::new("ted2", RunKind::Model, "ted2", Some(BOX_KITE));
    m.tare_run = Some("sting".into());
    m.loadcell_hz = 1_000.0;
    write_run(&dir, &m);
    // The operator marked 38 s to 46 s, inside the 250 Pa hold (36 s to 48 s):
    // one more point, flagged as marked.
    let events = dir.join("ted2").join("events.csv");
    let mut text = std::fs::read_to_string(&events).unwrap();
    text.push_str("38.000000,mark,start hold 2\n46.000000,mark,end\n");
    std::fs::write(&events, text).unwrap();
    let out = dir.parent().unwrap().join("out");
    let o = wtdaq(&["reduce", dir.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("ted2") && stdout.contains("4 points from 2 runs"), "{stdout}");
    let results = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let header = results.lines().next().unwrap();
    assert!(
        header
            .starts_with("model,run_id,point,q_pa,rho_kgm3,t_c,v_ms,mu_pas,re_test,re_eff,cx,cy,cz,cd,u_cd"),
        "{header}"
    );
    assert_eq!(results.lines().count(), 5);
    // Which points the operator marked: the `window` column, by its name.
    let mut r = csv::Reader::from_path(out.join("results.csv")).unwrap();
    let col = r.headers().unwrap().iter().position(|h| h == "window").expect("a window column");
    let start = r.headers().unwrap().iter().position(|h| h == "t_start_s").unwrap();
    let rows: Vec<(String, f64)> = r
        .records()
        .map(|rec| {
            let rec = rec.unwrap();
            (rec[col].to_owned(), rec[start].parse().unwrap())
        })
        .collect();
    let marked: Vec<f64> = rows.iter().filter(|(w, _)| w == "marked").map(|&(_, t)| t).collect();
    assert!(marked.len() == 1 && (marked[0] - 38.0).abs() < 0.6, "{rows:?}");
    assert_eq!(rows.iter().filter(|(w, _)| w == "detected").count(), 3, "{rows:?}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    let windows: Vec<&str> = json.as_array().unwrap().iter().map(|p| p["window"].as_str().unwrap()).collect();
    assert_eq!(windows.iter().filter(|w| **w == "marked").count(), 1, "{windows:?}");
    for f in ["diagnostics.csv", "runs.csv"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let diag = std::fs::read_to_string(out.join("diagnostics.csv")).unwrap();
    assert!(diag.lines().any(|l| l.starts_with("ted2,wind-off")), "{diag}");
}

#[test]
fn cli_refuses_bad_input_clearly() {
    let (_tmp, dir) = campaign_dir("bad");
    // Not a campaign.
    let o = wtdaq(&["reduce", dir.join("nope").to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("nope: does not exist"));
    // A run whose loadcell.csv has a non-number.
    let mut m = RunSpec::new("m1", RunKind::Model, "sphere", Some(SPHERE));
    m.loadcell_hz = 500.0;
    m.setpoints_pa = vec![100.0];
    write_run(&dir, &m);
    let lc = dir.join("m1/loadcell.csv");
    let text = std::fs::read_to_string(&lc).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines[5] = lines[5].replacen(',', ",x", 3);
    std::fs::write(&lc, lines.join("\n") + "\n").unwrap();
    let o = wtdaq(&["reduce", dir.to_str().unwrap(), "--out", dir.join("o").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("m1/loadcell.csv: line 6, column"), "{err}");
    // A tare_run that does not exist: reduced without a tare, flagged, not refused.
    std::fs::write(&lc, text).unwrap();
    let toml = dir.join("m1/run.toml");
    let meta = std::fs::read_to_string(&toml).unwrap();
    std::fs::write(&toml, format!("{meta}tare_run = \"ghost\"\n")).unwrap();
    let o = wtdaq(&["reduce", dir.to_str().unwrap(), "--out", dir.join("o").to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && err.contains("`tare_run` in") && err.contains("names `ghost`"), "{err}");
    let results = std::fs::read_to_string(dir.join("o/results.csv")).unwrap();
    assert!(results.lines().skip(1).all(|l| l.contains(",missing,")), "{results}");
    // A key of the wrong type.
    std::fs::write(&toml, meta.replace("alpha_deg = 0.0", "alpha_deg = \"level\"")).unwrap();
    let o = wtdaq(&["reduce", dir.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("m1/run.toml") && err.contains("`alpha_deg` is a string"),
        "{err}"
    );
}

#[test]
fn killed_recorder_run_still_reduces() {
    let (_tmp, dir) = campaign_dir("partial");
    let mut m = RunSpec::new("m1", RunKind::Model, "sphere", Some(SPHERE));
    m.loadcell_hz = 1_000.0;
    m.setpoints_pa = vec![100.0, 300.0];
    write_run(&dir, &m);
    let lc = dir.join("m1/loadcell.csv");
    let mut text = std::fs::read_to_string(&lc).unwrap();
    text.push_str("71.5,71500,0.1,0.");
    std::fs::write(&lc, text).unwrap();
    let res = reduce::reduce_campaign(&dir, &ReduceOptions::default()).unwrap();
    assert!(res.runs[0].inventory.partial_last_line);
    assert!(res.warnings.iter().any(|w| matches!(w, Warning::PartialLastLine { run } if run.run_id == "m1")
        && w.to_string().contains("partial line")));
    assert_eq!(res.points.len(), 2);
}
