//! Tests of `wtdaq plan` and `wtdaq::plan`: the thesis's case (§3.1.1–3.1.5),
//! the physics recomputed from first principles, flags, bad arguments, and the
//! `wtdaq-schedule/1` file (writing, reading, malformed input).

use crate::support::cli::run as wtdaq;
use approx::{assert_relative_eq, relative_eq};
use std::f64::consts::PI;
use std::path::Path;

use wtdaq::air::Atmosphere;
use wtdaq::config::{NCSU_TUNNEL_TOML, TunnelConfig};
use wtdaq::plan::{self, LoadCell, PlanInput, Schedule};

const PA_PER_PSF: f64 = 47.880_258_980_335_85;

fn thesis_args() -> Vec<&'static str> {
    vec!["plan", "--atmosphere", "mars", "--body-diameter", "6", "--wind", "2:30"]
}

// ---- the thesis's case -------------------------------------------------------------

#[test]
fn thesis_case_matches_section_3_1() {
    let p = plan::plan(&PlanInput::thesis()).unwrap();
    // §3.1.1: Re 15,000 to 225,000.
    assert!(relative_eq!(p.re_full_min, 15_000.0, max_relative = 1e-3), "{}", p.re_full_min);
    assert!(relative_eq!(p.re_full_max, 225_000.0, max_relative = 1e-3), "{}", p.re_full_max);
    // §3.1.4: 2.15 to 32.30 m/s, 0.06 to 13.42 psf. Table 3.1 air gives 2.19 / 32.8 m/s
    // (docs/plan.md): within 2.5 % in v, so within 5 % in q ∝ v².
    assert!(relative_eq!(p.v_min_ms, 2.15, max_relative = 0.025), "{}", p.v_min_ms);
    assert!(relative_eq!(p.v_max_ms, 32.30, max_relative = 0.025), "{}", p.v_max_ms);
    assert!(relative_eq!(p.q_min_psf, 0.06, max_relative = 0.05), "{}", p.q_min_psf);
    assert!(relative_eq!(p.q_max_psf, 13.42, max_relative = 0.05), "{}", p.q_max_psf);
    // §3.1.5: 0.55 %, below 1 %: no warning.
    assert_eq!(format!("{:.2}", p.blockage_pct), "0.55");
    assert!(!p.blockage_warning);
    assert_eq!(p.turbulence_factor, 1.2515);
}

#[test]
fn thesis_speeds_match_air_at_12_c() {
    // docs/plan.md: the thesis's 2.15 / 32.30 m/s and 13.42 psf are what sea-level air at
    // about 285.5 K (12.4 °C) gives, where Table 3.1's air gives 2.19 / 32.8 m/s.
    let mut input = PlanInput::thesis();
    input.tunnel_air = Atmosphere::earth_at(285.5, 101_325.0);
    let p = plan::plan(&input).unwrap();
    assert!(relative_eq!(p.v_min_ms, 2.15, max_relative = 0.003), "{}", p.v_min_ms);
    assert!(relative_eq!(p.v_max_ms, 32.30, max_relative = 0.003), "{}", p.v_max_ms);
    assert!(relative_eq!(p.q_max_psf, 13.42, max_relative = 0.005), "{}", p.q_max_psf);
    assert!((p.q_min_psf - 0.06).abs() < 0.0005, "{}", p.q_min_psf);
}

#[test]
fn speeds_follow_from_first_principles() {
    let p = plan::plan(&PlanInput::thesis()).unwrap();
    // Re_test = Re_full / TF = ρ v d / μ with Earth Table 3.1 air and d = 0.080 m.
    let (rho, mu, d, tf) = (1.225, 1.7885e-5, 0.080, 1.2515);
    for (w, v) in [(2.0, p.v_min_ms), (30.0, p.v_max_ms)] {
        let re_full = 0.0155 * w * 6.0 / 1.24e-5;
        let v_expect = re_full / tf * mu / (rho * d);
        assert!(relative_eq!(v, v_expect, max_relative = 1e-12), "{v} vs {v_expect}");
    }
    assert_relative_eq!(p.q_max_pa, 0.5 * rho * p.v_max_ms.powi(2), max_relative = 1e-12);
    assert_relative_eq!(p.q_max_psf * PA_PER_PSF, p.q_max_pa, max_relative = 1e-9);
    assert_relative_eq!(p.re_test_max * tf, p.re_full_max, max_relative = 1e-12);
    // Blockage: π 0.04² / (33 × 43 in²).
    let c = (33.0 * 0.0254) * (43.0 * 0.0254);
    assert_relative_eq!(p.blockage_pct, 100.0 * PI * 0.04 * 0.04 / c, max_relative = 1e-12);
}

#[test]
fn setpoints_are_log_spaced_and_span_the_range() {
    let mut input = PlanInput::thesis();
    input.points = 6;
    let p = plan::plan(&input).unwrap();
    let sp = &p.setpoints;
    assert_eq!(sp.len(), 6);
    assert!(
        relative_eq!(sp[0].re_eff, 15_000.0, max_relative = 1e-9)
            && relative_eq!(sp[5].re_eff, 225_000.0, max_relative = 1e-9)
    );
    assert!(
        relative_eq!(sp[0].wind_full_ms, 2.0, max_relative = 1e-9)
            && relative_eq!(sp[5].wind_full_ms, 30.0, max_relative = 1e-9)
    );
    let ratio = sp[1].q_pa / sp[0].q_pa;
    for w in sp.windows(2) {
        assert_relative_eq!(w[1].q_pa / w[0].q_pa, ratio, max_relative = 1e-9);
        assert_relative_eq!(w[1].v_ms / w[0].v_ms, ratio.sqrt(), max_relative = 1e-9);
        assert_relative_eq!(w[1].re_test / w[0].re_test, ratio.sqrt(), max_relative = 1e-9);
    }
    // q/v/Re of each set-point are consistent with one another.
    for s in sp {
        assert_relative_eq!(s.q_pa, 0.5 * 1.225 * s.v_ms * s.v_ms, max_relative = 1e-12);
        assert_relative_eq!(s.re_test, 1.225 * s.v_ms * 0.080 / 1.7885e-5, max_relative = 1e-12);
        assert_eq!(s.index, sp.iter().position(|x| x == s).unwrap() + 1);
    }
}

#[test]
fn forces_uncertainty_and_flags() {
    let p = plan::plan(&PlanInput::thesis()).unwrap();
    let s_ref = PI * 0.08 * 0.08 / 4.0;
    let u_f = 0.025 * (2.0f64 / 12.0).sqrt(); // Fy resolution 1/40 N, two readings, δ/√12 each
    let min_q = 1.2 * PA_PER_PSF;
    for sp in &p.setpoints {
        let f = 0.5 * sp.q_pa * s_ref;
        assert_relative_eq!(sp.drag_n, f, max_relative = 1e-12);
        assert_relative_eq!(sp.drag_pct_of_range, 100.0 * f / 130.0, max_relative = 1e-12);
        let u = u_f / (sp.q_pa * s_ref);
        assert_relative_eq!(sp.u_cd, u, max_relative = 1e-12);
        assert_relative_eq!(sp.u_cd_pct, 100.0 * u / 0.5, max_relative = 1e-12);
        assert_eq!(sp.below_min_q, sp.q_pa < min_q, "point {}", sp.index);
        assert_eq!(sp.resolution_limited, u / 0.5 > 0.05, "point {}", sp.index);
        assert!(!sp.over_range);
    }
    // The thesis's lowest speeds cannot be held (2.93 Pa < 57.5 Pa) nor resolved (u > 100 %).
    assert!(p.setpoints[0].below_min_q && p.setpoints[0].u_cd_pct > 100.0);
    assert!(!p.setpoints.last().unwrap().below_min_q);
    assert!(p.warnings.iter().any(|w| w.message.contains("minimum q")));
    // The q at which u(C_D) reaches 5 % exactly.
    assert_relative_eq!(u_f / (p.q_for_u_limit_pa * s_ref) / 0.5, 0.05, max_relative = 1e-12);
    // The tunnel's minimum q: v = √(2q/ρ), Re_eff = TF ρ v d / μ.
    let v = (2.0 * min_q / 1.225).sqrt();
    assert_relative_eq!(p.v_at_min_q_ms, v, max_relative = 1e-12);
    assert_relative_eq!(p.re_eff_at_min_q, 1.2515 * 1.225 * v * 0.08 / 1.7885e-5, max_relative = 1e-12);
}

#[test]
fn maskell_and_blockage_warning() {
    let p = plan::plan(&PlanInput::thesis()).unwrap();
    let b = p.blockage_pct / 100.0;
    assert_relative_eq!(p.maskell_q_factor, 1.0 + 2.5 * 0.5 * b, max_relative = 1e-12);
    assert_relative_eq!(
        p.maskell_cd_effect_pct,
        100.0 * (1.0 / (1.0 + 2.5 * 0.5 * b) - 1.0),
        max_relative = 1e-12
    );
    assert!(p.maskell_cd_effect_pct < 0.0 && p.maskell_cd_effect_pct > -1.0);

    // A 0.3 m model blocks 7.7 % of the section: warned, with a larger Maskell effect.
    let mut big = PlanInput::thesis();
    big.model_diameter_m = 0.3;
    let p = plan::plan(&big).unwrap();
    assert_relative_eq!(
        p.blockage_pct,
        100.0 * PI * 0.15 * 0.15 / TunnelConfig::ncsu().section_area_m2(),
        max_relative = 1e-12
    );
    assert!(p.blockage_warning);
    assert!(p.warnings.iter().any(|w| w.message.contains("blockage")), "{:?}", p.warnings);
    assert!(p.maskell_cd_effect_pct < -5.0);
}

#[test]
fn over_range_is_flagged() {
    // A 2 N load cell sees 1.66 N at the top point at C_D 0.5, 3.3 N at C_D 1.
    let mut input = PlanInput::thesis();
    input.load_cell = LoadCell::from_ranges("small".into(), [2.0, 2.0, 6.0, 0.2, 0.2, 0.2]).unwrap();
    input.cd_guess = 1.0;
    let p = plan::plan(&input).unwrap();
    let last = p.setpoints.last().unwrap();
    assert!(last.over_range && last.drag_n > 2.0);
    assert!(!p.setpoints[0].over_range);
    assert!(p.warnings.iter().any(|w| w.message.contains("exceed")));
    // Resolution scales with range: 2/130 of 1/40 N.
    assert_relative_eq!(p.drag_resolution_n, 0.025 * 2.0 / 130.0, max_relative = 1e-12);
}

#[test]
fn earth_and_state_atmospheres() {
    // A 1 m body on Earth at 10-20 m/s: Re = 1.225 × 10 × 1 / 1.7885e-5.
    let mut input = PlanInput::thesis();
    input.full_scale_air = Atmosphere::EARTH_TABLE_3_1;
    input.body_diameter_m = 1.0;
    input.wind_min_ms = 10.0;
    input.wind_max_ms = 20.0;
    let p = plan::plan(&input).unwrap();
    assert_relative_eq!(p.re_full_min, 1.225 * 10.0 / 1.7885e-5, max_relative = 1e-12);
    // Mars at 210 K, 610 Pa by the CLI: ρ = p/(R T) with R_CO2 = 188.92 J/(kg K).
    let out = wtdaq(&[
        "plan",
        "--atmosphere",
        "mars",
        "--temp-k",
        "210",
        "--pressure-pa",
        "610",
        "--body-diameter",
        "6",
        "--wind",
        "2:30",
        "--json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rho = 610.0 / (188.92 * 210.0);
    assert_relative_eq!(j["full_scale_rho_kgm3"].as_f64().unwrap(), rho, max_relative = 1e-9);
    let mu = 1.370e-5 * (210.0f64 / 273.0).powf(1.5) * (273.0 + 222.0) / (210.0 + 222.0);
    assert_relative_eq!(j["re_full_min"].as_f64().unwrap(), rho * 2.0 * 6.0 / mu, max_relative = 1e-9);
}

#[test]
fn bad_inputs_are_named() {
    let check = |f: &dyn Fn(&mut PlanInput), needle: &str| {
        let mut input = PlanInput::thesis();
        f(&mut input);
        let e = plan::plan(&input).unwrap_err().to_string();
        assert!(e.contains(needle), "`{e}` lacks `{needle}`");
    };
    check(&|i| i.body_diameter_m = -6.0, "body diameter");
    check(&|i| i.model_diameter_m = 0.0, "model diameter");
    check(&|i| i.wind_min_ms = 40.0, "above the maximum");
    check(&|i| i.wind_min_ms = -1.0, "minimum wind");
    check(&|i| i.cd_guess = f64::NAN, "drag coefficient");
    check(&|i| i.points = 0, "set-points");
    check(&|i| i.points = 1, "at least 2");
    check(&|i| i.hold_s = -30.0, "hold");
    check(
        &|i| {
            i.wind_min_ms = 5.0;
            i.wind_max_ms = 5.0;
        },
        "single speed",
    );
    // One speed, one point is fine.
    let mut one = PlanInput::thesis();
    one.wind_min_ms = 5.0;
    one.wind_max_ms = 5.0;
    one.points = 1;
    assert_eq!(plan::plan(&one).unwrap().setpoints.len(), 1);

    for (s, needle) in [
        ("2-30", "no `:`"),
        ("a:30", "MIN `a`"),
        ("2:", "MAX"),
        ("30:2", "above the maximum"),
        ("0:2", "positive"),
    ] {
        let e = plan::parse_wind_range(s).unwrap_err().to_string();
        assert!(e.contains(needle), "{s}: {e}");
    }
    assert_eq!(plan::parse_wind_range(" 2 : 30 ").unwrap(), (2.0, 30.0));
}

// ---- the command line --------------------------------------------------------------

#[test]
fn cli_json_has_the_issue_keys() {
    let mut args = thesis_args();
    args.push("--json");
    let out = wtdaq(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).expect("stdout is JSON");
    for key in [
        "re_full_min",
        "re_full_max",
        "re_test_min",
        "re_test_max",
        "v_min_ms",
        "v_max_ms",
        "q_min_psf",
        "q_max_psf",
        "blockage_pct",
    ] {
        assert!(j[key].is_number(), "{key} missing: {j}");
    }
    assert_relative_eq!(j["re_full_max"].as_f64().unwrap(), 225_000.0, max_relative = 1e-3);
    assert_relative_eq!(j["v_max_ms"].as_f64().unwrap(), 32.3, max_relative = 0.025);
    assert!((j["blockage_pct"].as_f64().unwrap() - 0.55).abs() < 0.005);
    let sp = j["setpoints"].as_array().unwrap();
    assert_eq!(sp.len(), plan::DEFAULT_POINTS);
    for s in sp {
        for key in ["q_pa", "q_psf", "v_ms", "re_test", "re_eff", "u_cd", "u_cd_pct"] {
            assert!(s[key].is_number(), "{key} missing in {s}");
        }
        assert!(s["below_min_q"].is_boolean());
    }
}

#[test]
fn cli_text_is_a_table() {
    let out = wtdaq(&thesis_args());
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("Re_full 15000 to 225000"), "{text}");
    assert!(text.contains("0.549 %"), "{text}");
    assert!(text.contains("q_psf") && text.contains("u_cd"), "{text}");
    assert!(text.contains("below-min-q"), "{text}");
    // One row per set-point.
    let rows = text.lines().filter(|l| l.get(..3).is_some_and(|h| h.trim().parse::<usize>().is_ok())).count();
    assert_eq!(rows, plan::DEFAULT_POINTS, "{text}");
}

#[test]
fn cli_bad_arguments_get_clear_errors() {
    for (args, needle) in [
        (vec!["--body-diameter", "-6", "--wind", "2:30"], "body diameter must be a positive"),
        (
            vec!["--body-diameter", "6", "--wind", "30:2"],
            "minimum wind (30 m/s) is above the maximum (2 m/s)",
        ),
        (vec!["--body-diameter", "6", "--wind", "2-30"], "MIN:MAX"),
        (vec!["--body-diameter", "6", "--wind", "2:30", "--model-diameter", "-0.08"], "model diameter"),
        (vec!["--body-diameter", "6", "--wind", "2:30", "--points", "0"], "set-points"),
        (vec!["--body-diameter", "6", "--wind", "2:30", "--hold", "-1"], "hold"),
        (
            vec!["--body-diameter", "6", "--wind", "2:30", "--tunnel", "/nonexistent/t.toml"],
            "/nonexistent/t.toml",
        ),
        (
            vec!["--body-diameter", "6", "--wind", "2:30", "--temp-k", "-5", "--pressure-pa", "600"],
            "temperature",
        ),
        (
            vec!["--body-diameter", "6", "--wind", "2:30", "--calibration", "/nonexistent/x.cal"],
            "/nonexistent/x.cal",
        ),
    ] {
        let mut all = vec!["plan", "--atmosphere", "mars"];
        all.extend(args.iter().copied());
        let out = wtdaq(&all);
        assert!(!out.status.success(), "{all:?} succeeded");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{all:?}: `{err}` lacks `{needle}`");
        assert!(!err.contains("panicked"), "{err}");
    }
    // Not a planet.
    let out = wtdaq(&["plan", "--atmosphere", "venus", "--body-diameter", "6", "--wind", "2:30"]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("venus"));
}

#[test]
fn cli_tunnel_file_is_used() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("tunnel.toml");
    let text = NCSU_TUNNEL_TOML
        .replace("turbulence_factor = 1.2515", "turbulence_factor = 1.0")
        .replace("min_q_psf = 1.2", "min_q_psf = 0.01");
    std::fs::write(&path, text).unwrap();
    let mut args = thesis_args();
    args.extend(["--json", "--tunnel", path.to_str().unwrap()]);
    let out = wtdaq(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // TF = 1: the tunnel must reach the full-scale Re itself.
    assert_relative_eq!(j["re_test_max"].as_f64().unwrap(), 225_000.0, max_relative = 1e-9);
    assert!(j["setpoints"].as_array().unwrap().iter().all(|s| s["below_min_q"] == false));
}

#[test]
fn cli_help_has_an_example() {
    let out = wtdaq(&["plan", "--help"]);
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("wtdaq plan --atmosphere mars --body-diameter-m 6 --wind 2:30"), "{text}");
}

#[test]
fn cli_out_writes_a_schedule_that_loads() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("schedule.toml");
    let mut args = thesis_args();
    args.extend(["--points", "5", "--hold", "45", "--wind-off", "12", "--out", path.to_str().unwrap()]);
    let out = wtdaq(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let s = plan::load_schedule(&path).unwrap();
    assert_eq!(s.setpoints.len(), 5);
    assert_eq!(s.wind_off_s, 12.0);
    assert_eq!(s.transition_s, 5.0);
    assert!(s.setpoints.iter().all(|p| p.hold_s == 45.0));
    // The full-scale body of --atmosphere and --body-diameter, for the report's top axis.
    assert_eq!(s.full_scale, Some(plan::FullScaleBody { planet: plan::Planet::Mars, length_m: 6.0 }));
    // Same q as the plan's, to the schedule's rounding (1 mPa).
    let mut input = PlanInput::thesis();
    input.points = 5;
    let p = plan::plan(&input).unwrap();
    for (a, b) in s.setpoints.iter().zip(&p.setpoints) {
        assert!((a.q_pa - b.q_pa).abs() <= 0.0005 + 1e-12, "{} vs {}", a.q_pa, b.q_pa);
        assert_eq!(a.below_min_q, Some(b.below_min_q));
    }
    assert_eq!(s.duration_s(), 2.0 * 12.0 + 5.0 * (5.0 + 45.0));
}

// ---- a calibration file's ranges ----------------------------------------------------

/// The synthetic Gamma SI-65-5 calibration (tests/data/ati/SOURCE.md).
const SYN_CAL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/ati/synthetic-gamma-si-65-5.cal");

#[test]
fn calibration_ranges_come_from_max() {
    // The synthetic SI-65-5 file (tests/data/ati) is in N and N-m: max 65, 65, 200 N and 5 N-m.
    let cal = wtdaq::calibration::Calibration::load(SYN_CAL).unwrap();
    let lc = LoadCell::from_calibration(&cal).unwrap();
    assert_eq!(lc.range_si, [65.0, 65.0, 200.0, 5.0, 5.0, 5.0]);
    // ATI rates the SI-65-5 at 1/80 N (Fx, Fy), 1/40 N (Fz), 1/1600 N m: Table 3.2 halved.
    for (got, want) in lc.resolution_si.iter().zip([80.0, 80.0, 40.0, 1600.0, 1600.0, 1600.0]) {
        assert!(relative_eq!(*got, 1.0 / want, max_relative = 1e-12), "{got} vs 1/{want}");
    }
    assert!(lc.name.contains("SYN6505"), "{}", lc.name);

    let mut args = thesis_args();
    args.extend(["--json", "--calibration", SYN_CAL]);
    let out = wtdaq(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["drag_range_n"].as_f64().unwrap(), 65.0);
    assert_relative_eq!(j["drag_resolution_n"].as_f64().unwrap(), 1.0 / 80.0, max_relative = 1e-12);
    // Half the resolution: half the resolution-limited u(C_D) of the Table 3.2 cell.
    let table = plan::plan(&PlanInput::thesis()).unwrap();
    let u0 = j["setpoints"][0]["u_cd"].as_f64().unwrap();
    assert_relative_eq!(u0, table.setpoints[0].u_cd / 2.0, max_relative = 1e-9);
}

#[test]
fn calibration_in_lbf_is_converted() {
    // The same file declared in lbf and lbf-in: ranges in SI scale by 4.448 N/lbf, 0.113 N m/lbf-in.
    let text = std::fs::read_to_string(SYN_CAL)
        .unwrap()
        .replace("ForceUnits=\"N\"", "ForceUnits=\"lbf\"")
        .replace("TorqueUnits=\"N-m\"", "TorqueUnits=\"lbf-in\"");
    let cal = wtdaq::calibration::Calibration::parse(&text, "lbf.cal").unwrap();
    let lc = LoadCell::from_calibration(&cal).unwrap();
    assert_relative_eq!(lc.range_si[1], 65.0 * 4.448_221_615_260_5, max_relative = 1e-12);
    assert_relative_eq!(lc.range_si[5], 5.0 * 4.448_221_615_260_5 * 0.0254, max_relative = 1e-12);
}

#[test]
fn cli_bad_calibration_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("broken.cal");
    std::fs::write(&path, "<FTSensor><Calibration>").unwrap();
    let mut args = thesis_args();
    args.extend(["--calibration", path.to_str().unwrap()]);
    let out = wtdaq(&args);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("broken.cal") && !err.contains("panicked"), "{err}");
}

// ---- the schedule file -------------------------------------------------------------

const EXAMPLE: &str = r#"format = "wtdaq-schedule/1"
# optional, seconds; defaults shown
wind_off_s = 15.0
transition_s = 5.0
[[setpoint]]
q_pa = 57.456      # required
hold_s = 30.0      # required (the thesis held 30 s)
q_psf = 1.2        # informational from here on
v_ms = 9.69
re_test = 52000.0
re_eff = 65000.0
below_min_q = false
"#;

fn parse(text: &str) -> Result<Schedule, String> {
    Schedule::parse(text, Path::new("s.toml")).map_err(|e| e.to_string())
}

#[test]
fn schedule_example_parses() {
    let s = parse(EXAMPLE).unwrap();
    assert_eq!((s.wind_off_s, s.transition_s), (15.0, 5.0));
    assert_eq!(s.setpoints.len(), 1);
    let p = &s.setpoints[0];
    assert_eq!((p.q_pa, p.hold_s), (57.456, 30.0));
    assert_eq!((p.q_psf, p.v_ms, p.re_test, p.re_eff), (Some(1.2), Some(9.69), Some(52000.0), Some(65000.0)));
    assert_eq!(p.below_min_q, Some(false));
    // A schedule without the full-scale keys (as written before them) names no body.
    assert_eq!(s.full_scale, None);
    // Only the required keys; integers accepted; defaults for the times.
    let s = parse("format = \"wtdaq-schedule/1\"\n[[setpoint]]\nq_pa = 100\nhold_s = 30\n").unwrap();
    assert_eq!((s.wind_off_s, s.transition_s), (plan::DEFAULT_WIND_OFF_S, plan::DEFAULT_TRANSITION_S));
    assert_eq!((s.setpoints[0].q_pa, s.setpoints[0].hold_s, s.setpoints[0].v_ms), (100.0, 30.0, None));
}

/// The example with a full-scale body: `atmosphere` and `length` as TOML values.
fn with_body(atmosphere: &str, length: &str) -> String {
    EXAMPLE.replacen(
        "\n",
        &format!("\nfull_scale_atmosphere = {atmosphere}\nfull_scale_length_m = {length}\n"),
        1,
    )
}

#[test]
fn schedule_with_a_full_scale_body_parses() {
    let s = parse(&with_body("\"earth\"", "2")).unwrap();
    assert_eq!(s.full_scale, Some(plan::FullScaleBody { planet: plan::Planet::Earth, length_m: 2.0 }));
    assert_eq!(s.setpoints.len(), 1);
    assert_eq!(parse(&s.to_toml_string()).unwrap(), s);
}

#[test]
fn schedule_round_trips() {
    let s = plan::plan(&PlanInput::thesis()).unwrap().schedule();
    let text = s.to_toml_string();
    assert!(text.contains("format = \"wtdaq-schedule/1\"") && text.contains("[[setpoint]]"), "{text}");
    assert_eq!(parse(&text).unwrap(), s);
    let s = parse(EXAMPLE).unwrap();
    assert_eq!(parse(&s.to_toml_string()).unwrap(), s);
}

#[test]
fn schedule_errors_name_line_and_key() {
    let cases: &[(&str, &[&str])] = &[
        (&EXAMPLE.replace("q_pa = 57.456      # required\n", ""), &["s.toml", "q_pa"]),
        (
            &EXAMPLE.replace("hold_s = 30.0 ", "hold_s = -3.0 "),
            &["s.toml", "line 7", "set-point 1", "hold_s", "-3"],
        ),
        (&EXAMPLE.replace("q_pa = 57.456", "q_pa = 0.0"), &["line 6", "q_pa", "positive"]),
        (&EXAMPLE.replace("q_pa = 57.456", "q_pa = \"high\""), &["q_pa"]),
        (&EXAMPLE.replace("wtdaq-schedule/1", "wtdaq-schedule/2"), &["line 1", "format", "wtdaq-schedule/1"]),
        (&EXAMPLE.replace("format = \"wtdaq-schedule/1\"\n", ""), &["format"]),
        (&EXAMPLE.replace("wind_off_s = 15.0", "wind_off_s = -1.0"), &["line 3", "wind_off_s"]),
        (&EXAMPLE.replace("v_ms = 9.69", "v_mps = 9.69"), &["v_mps"]),
        (&EXAMPLE.replace("hold_s = 30.0", "hold = 30.0"), &["hold"]),
        ("format = \"wtdaq-schedule/1\"\n", &["at least one set-point"]),
        ("format = \"wtdaq-schedule/1\"\n[[setpoint]\nq_pa = 1\n", &["s.toml", "line 2"]),
        ("", &["format"]),
        (&with_body("\"venus\"", "6.0"), &["s.toml", "line 2", "full_scale_atmosphere", "venus", "mars"]),
        (&with_body("\"mars\"", "-6.0"), &["s.toml", "line 3", "full_scale_length_m", "-6", "positive"]),
        (&with_body("\"mars\"", "\"6 m\""), &["s.toml", "full_scale_length_m"]),
        (&with_body("6", "6.0"), &["s.toml", "full_scale_atmosphere"]),
        (
            &with_body("\"mars\"", "6.0").replace("full_scale_length_m = 6.0\n", ""),
            &["s.toml", "line 2", "full_scale_atmosphere", "without `full_scale_length_m`"],
        ),
        (
            &EXAMPLE.replace("wind_off_s", "full_scale_length_m = 2.0\nwind_off_s"),
            &["s.toml", "line 3", "full_scale_length_m", "without `full_scale_atmosphere`"],
        ),
    ];
    for (text, needles) in cases {
        let e = parse(text).unwrap_err();
        for n in *needles {
            assert!(e.contains(n), "error `{e}` lacks `{n}` for:\n{text}");
        }
    }
    // A second set-point's error names set-point 2.
    let two = format!("{EXAMPLE}[[setpoint]]\nq_pa = 80.0\nhold_s = 0.0\n");
    let e = parse(&two).unwrap_err();
    assert!(e.contains("set-point 2") && e.contains("line 15") && e.contains("hold_s"), "{e}");
    // A missing file names the path.
    let e = plan::load_schedule(Path::new("/nonexistent/schedule.toml")).unwrap_err().to_string();
    assert!(e.contains("/nonexistent/schedule.toml"), "{e}");
}
