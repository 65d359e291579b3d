//! ATI calibration files: the synthetic Gamma SI-65-5 file of tests/data/ati
//! (1.0 and 1.1, CRLF; the structure of a real ATI file, numbers from a
//! documented recipe), a second synthetic sensor's 1.0/1.1 pair (the 1.0
//! transform must reproduce the UserAxis rows computed outside wtdaq), hand-written 1.1 files (LF,
//! other units, temperature compensation), broken files, and the `wtdaq cal`
//! command line.

use crate::support;
use approx::{abs_diff_eq, assert_abs_diff_eq};
use std::path::{Path, PathBuf};

use nalgebra::{Matrix6, Vector6};
use wtdaq::calibration::{Calibration, ToolTransform};
use wtdaq::units::{ForceUnit, N_PER_LBF, NM_PER_LBFIN, TorqueUnit};

/// The synthetic 1.0 file (tests/data/ati/SOURCE.md).
const SYN: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/ati/synthetic-gamma-si-65-5.cal");
/// The same sensor as a 1.1 file with its `UserAxis` rows.
const SYN_11: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/ati/synthetic-gamma-si-65-5-v1.1.cal");

/// The `values` of the synthetic file, rebuilt from its recipe
/// (tests/data/ati/SOURCE.md): an idealised three-beam load cell plus a
/// deterministic cross-talk, rounded to the five printed decimals.
fn recipe_values() -> [[f64; 6]; 6] {
    let (a_f, a_z, a_t, a_tz) = (38.0, 19.0, 38.5, 18.5);
    let amp = [a_f, a_f, a_z, a_t, a_t, a_tz];
    let mut v = [[0.0f64; 6]; 6];
    for b in 0..3 {
        let phi = (90.0 + 120.0 * b as f64).to_radians();
        v[0][2 * b + 1] = a_f * phi.cos();
        v[1][2 * b + 1] = a_f * phi.sin();
        v[2][2 * b] = a_z;
        v[3][2 * b] = a_t * phi.cos();
        v[4][2 * b] = a_t * phi.sin();
        v[5][2 * b + 1] = -a_tz;
    }
    for (i, row) in v.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x += 0.015 * amp[i] * ((7 * i + 3 * j + 1) as f64).sin();
            *x = (*x * 1e5).round() / 1e5;
        }
    }
    v
}

/// `scale` of each axis of the synthetic file.
const S: [f64; 6] = [4.4, 4.4, 1.4, 85.0, 85.0, 82.0];
/// `BasicTransform` Dz of the synthetic file, m.
const DZ: f64 = 0.0115;

/// A value of the synthetic file as printed in it (`%.5f`).
fn printed(x: f64) -> String {
    format!("{x:.5}")
}

#[test]
fn synthetic_header_units_and_max() {
    let c = Calibration::load(SYN).unwrap();
    assert_eq!(c.serial, "SYN6505");
    assert_eq!(c.body_style, "Gamma");
    assert_eq!(c.part_number, "SI-65-5");
    assert_eq!(c.cal_date, "12/15/2026");
    assert_eq!(c.version, "1.0");
    assert_eq!(c.force_unit, ForceUnit::N);
    assert_eq!(c.torque_unit, TorqueUnit::Nm);
    assert_eq!(c.max(), [65.0, 65.0, 200.0, 5.0, 5.0, 5.0]);
    assert_eq!(c.max_si(), [65.0, 65.0, 200.0, 5.0, 5.0, 5.0]);
    assert!(c.temp_comp.is_none());
    assert_eq!(c.basic_transform, [0.0, 0.0, DZ, 0.0, 0.0, 0.0]);
}

#[test]
fn synthetic_matrix_is_basic_transform_times_axis_over_scale() {
    let c = Calibration::load(SYN).unwrap();
    let m = c.matrix();
    let v = recipe_values();
    let b: Vec<Vec<f64>> = (0..6).map(|i| (0..6).map(|j| v[i][j] / S[i]).collect()).collect();
    for j in 0..6 {
        // Forces are untouched by a pure shift.
        for i in 0..3 {
            assert!(abs_diff_eq!(m[(i, j)], b[i][j], epsilon = 1e-12), "F row {i} col {j}");
        }
        // Torques about the point Dz above the gauge centre: T' = T − d × F,
        // d = (0, 0, Dz): Tx' = Tx + Dz·Fy, Ty' = Ty − Dz·Fx, Tz' = Tz.
        assert!(abs_diff_eq!(m[(3, j)], b[3][j] + DZ * b[1][j], epsilon = 1e-12), "Tx col {j}");
        assert!(abs_diff_eq!(m[(4, j)], b[4][j] - DZ * b[0][j], epsilon = 1e-12), "Ty col {j}");
        assert!(abs_diff_eq!(m[(5, j)], b[5][j], epsilon = 1e-12), "Tz col {j}");
    }
    // Same matrix in SI (N, N·m) for this file.
    assert_eq!(c.matrix_si(), m);
}

/// A second synthetic sensor, SI-130-10-like (serial SYN13010), as a 1.0 file
/// (Axis, scale, BasicTransform) and as a 1.1 file that adds the UserAxis
/// rows. Both sets of rows are printed by
/// `python3 tests/data/ati/make_synthetic_cal.py --si-130-10`, which computes
/// the UserAxis rows as ATI does (the tool transform times values / scale) on
/// its own, outside wtdaq. Our 1.0 interpretation must reproduce them to
/// their five printed decimals.
fn syn13010(version: &str, with_user: bool) -> String {
    let mut s = format!(
        r#"<?xml version="1.0" encoding="utf-8"?>
<FTSensor Serial="SYN13010" BodyStyle="Gamma" Family="DAQ" NumGages="6" CalFileVersion="{version}">
  <Calibration PartNumber="SI-130-10" CalDate="12/16/2026" ForceUnits="N" TorqueUnits="N-m" DistUnits="m">
    <Axis Name="Fx" values="   0.68197   0.49274  -0.40243 -33.19700  -0.00664  33.19323 " max="130" scale="2.34"/>
    <Axis Name="Fy" values="  -0.71919  37.09198   0.48772 -18.06529  -0.09926 -19.49102 " max="130" scale="2.34"/>
    <Axis Name="Fz" values="  18.96804   0.15630  18.32063  -0.31479  18.70078   0.37197 " max="400" scale="0.75"/>
    <Axis Name="Tx" values="  -0.74599  -0.21478 -31.67860   0.56887  32.00134  -0.73987 " max="10" scale="44.8"/>
    <Axis Name="Ty" values="  38.03899   0.11181 -19.32556  -0.49507 -18.25530   0.71899 " max="10" scale="44.8"/>
    <Axis Name="Tz" values="  -0.35764 -18.60329   0.35577 -18.39487  -0.23940 -18.94095 " max="10" scale="43.1"/>
    <BasicTransform Dx="0" Dy="0" Dz="0.012" Rx="0" Ry="0" Rz="0"/>
"#
    );
    if with_user {
        s.push_str(
            r#"    <UserAxis Name="Fx" values="   0.29144   0.21057  -0.17198 -14.18675  -0.00284  14.18514 " max="130"/>
    <UserAxis Name="Fy" values="  -0.30735  15.85127   0.20843  -7.72021  -0.04242  -8.32950 " max="130"/>
    <UserAxis Name="Fz" values="  25.29072   0.20840  24.42751  -0.41972  24.93437   0.49596 " max="400"/>
    <UserAxis Name="Tx" values="  -0.02034   0.18542  -0.70461  -0.07994   0.71381  -0.11647 " max="10"/>
    <UserAxis Name="Ty" values="   0.84559  -0.00003  -0.42931   0.15919  -0.40745  -0.15417 " max="10"/>
    <UserAxis Name="Tz" values="  -0.00830  -0.43163   0.00825  -0.42680  -0.00555  -0.43947 " max="10"/>
"#,
        );
    }
    s.push_str("  </Calibration>\n</FTSensor>\n");
    s
}

#[test]
fn version_1_0_reproduces_the_user_axis_rows() {
    let v10 = Calibration::parse(&syn13010("1.0", false), "syn13010-1.0.cal").unwrap();
    let v11 = Calibration::parse(&syn13010("1.1", true), "syn13010-1.1.cal").unwrap();
    assert_eq!(v11.version, "1.1");
    assert_eq!(v11.max(), [130.0, 130.0, 400.0, 10.0, 10.0, 10.0]);
    for i in 0..6 {
        for j in 0..6 {
            let (a, b) = (v10.matrix()[(i, j)], v11.matrix()[(i, j)]);
            assert!(abs_diff_eq!(a, b, epsilon = 6e-5), "row {i} col {j}: 1.0 gives {a}, the UserAxis {b}");
        }
    }
    // A 1.1 file ignores the Axis rows: spoil them and nothing changes.
    let text = syn13010("1.1", true);
    assert_eq!(text.matches("-33.19700").count(), 1);
    let spoilt = text.replace("-33.19700", "-99.0");
    let v11b = Calibration::parse(&spoilt, "x.cal").unwrap();
    assert_eq!(v11b.matrix(), v11.matrix());
}

fn inverse(m: &Matrix6<f64>) -> Matrix6<f64> {
    m.try_inverse().expect("calibration matrix is invertible")
}

fn gauges_for(cal: &Calibration, ft_si: [f64; 6], bias: [f64; 6]) -> [f64; 6] {
    let g = inverse(cal.matrix_si()) * Vector6::from_column_slice(&ft_si);
    std::array::from_fn(|i| g[i] + bias[i])
}

#[test]
fn bias_is_subtracted_in_gauge_space() {
    let c = Calibration::load(SYN).unwrap();
    let truth = [12.0, -7.5, 40.0, 0.8, -0.3, 0.05];
    let bias = [0.31, -0.12, 0.05, 0.44, -0.27, 0.09];
    let g = gauges_for(&c, truth, bias);
    let ft = c.apply(&g, &bias);
    let b = c.bias_from(bias, None);
    let ft2 = c.convert(&g, None, &b);
    for i in 0..6 {
        assert!(abs_diff_eq!(ft[i], truth[i], epsilon = 1e-9), "{i}: {ft:?}");
        assert!(abs_diff_eq!(ft2[i], truth[i], epsilon = 1e-9), "{i}");
    }
    // Without the bias the offset shows up as a load.
    let unbiased = c.apply(&g, &[0.0; 6]);
    assert!((unbiased[2] - truth[2]).abs() > 0.5);
}

#[test]
fn user_tool_transform_moves_the_torque_point() {
    // A pure force F applied at point p (sensor frame) gives the sensor
    // T = p × F about its own reference point. Moving the reference to p
    // must leave F and give zero torque.
    let c = Calibration::load(SYN).unwrap();
    let p = [0.02, -0.01, 0.15];
    let f = [3.0, -4.0, 10.0];
    let t = [p[1] * f[2] - p[2] * f[1], p[2] * f[0] - p[0] * f[2], p[0] * f[1] - p[1] * f[0]];
    let g = gauges_for(&c, [f[0], f[1], f[2], t[0], t[1], t[2]], [0.0; 6]);
    let moved =
        c.with_tool_transform(ToolTransform { dx_m: p[0], dy_m: p[1], dz_m: p[2], ..Default::default() });
    let ft = moved.apply(&g, &[0.0; 6]);
    for i in 0..3 {
        assert!(abs_diff_eq!(ft[i], f[i], epsilon = 1e-9), "F{i}: {ft:?}");
        assert!(abs_diff_eq!(ft[3 + i], 0.0, epsilon = 1e-9), "T{i}: {ft:?}");
    }
    // A 90° rotation about z: the new x axis is the old y, as ATI's TTM
    // (F' = R F with R = [[cz, sz, 0], [−sz, cz, 0], [0, 0, 1]]).
    let rot = c.with_tool_transform(ToolTransform { rz_deg: 90.0, ..Default::default() });
    let g = gauges_for(&c, [1.0, 2.0, 3.0, 0.0, 0.0, 0.5], [0.0; 6]);
    let ft = rot.apply(&g, &[0.0; 6]);
    let want = [2.0, -1.0, 3.0, 0.0, 0.0, 0.5];
    for i in 0..6 {
        assert!(abs_diff_eq!(ft[i], want[i], epsilon = 1e-9), "{i}: {ft:?}");
    }
}

/// A hand-written 1.1 file: LF line endings, imperial units, an identity-like
/// UserAxis matrix and temperature compensation.
const IMPERIAL_TC: &str = r#"<?xml version="1.0" encoding="utf-8"?>
<FTSensor Serial="FT-TEST" BodyStyle="Delta" Family="DAQ" NumGages="6" CalFileVersion="1.1">
  <Calibration PartNumber="US-15-50" CalDate="1/2/2020" ForceUnits="lbf" TorqueUnits="lbf-in" DistUnits="in">
    <UserAxis Name="Fx" values="10 0 0 0 0 0" max="15"/>
    <UserAxis Name="Fy" values="0 10 0 0 0 0" max="15"/>
    <UserAxis Name="Fz" values="0 0 20 0 0 0" max="30"/>
    <UserAxis Name="Tx" values="0 0 0 5 0 0" max="50"/>
    <UserAxis Name="Ty" values="0 0 0 0 5 0" max="50"/>
    <UserAxis Name="Tz" values="0 0 0 0 0 5" max="50"/>
    <BiasSlope values="0.010 -0.020 0.005 0.000 0.015 -0.010"/>
    <GainSlope values="0.002 0.001 -0.003 0.004 0.000 0.002"/>
    <Thermistor value="1.25"/>
  </Calibration>
</FTSensor>
"#;

#[test]
fn imperial_units_convert_to_si() {
    let c = Calibration::parse(IMPERIAL_TC, "imp.cal").unwrap();
    assert_eq!(c.force_unit, ForceUnit::Lbf);
    assert_eq!(c.torque_unit, TorqueUnit::LbfIn);
    let ft = c.apply(&[0.1, 0.0, 0.5, 1.0, 0.0, 0.0], &[0.0; 6]);
    assert_abs_diff_eq!(ft[0], 1.0 * N_PER_LBF, epsilon = 1e-12);
    assert_abs_diff_eq!(ft[2], 10.0 * N_PER_LBF, epsilon = 1e-12);
    assert_abs_diff_eq!(ft[3], 5.0 * NM_PER_LBFIN, epsilon = 1e-12);
    let back = c.to_file_units(&ft);
    assert!(abs_diff_eq!(back[0], 1.0, epsilon = 1e-12) && abs_diff_eq!(back[3], 5.0, epsilon = 1e-12));
    assert_abs_diff_eq!(c.max_si()[2], 30.0 * N_PER_LBF, epsilon = 1e-9);
}

#[test]
fn basic_transform_distance_units_follow_the_file() {
    // Inches with lbf and lbf-in: a 2 in shift adds 2 lbf-in per lbf.
    let file = |fu: &str, tu: &str, du: &str, dz: &str| {
        format!(
            r#"<FTSensor Serial="X" BodyStyle="Y" NumGages="6" CalFileVersion="1.0"><Calibration ForceUnits="{fu}" TorqueUnits="{tu}" DistUnits="{du}">
<Axis Name="Fx" values="1 0 0 0 0 0" max="1" scale="1"/><Axis Name="Fy" values="0 1 0 0 0 0" max="1" scale="1"/>
<Axis Name="Fz" values="0 0 1 0 0 0" max="1" scale="1"/><Axis Name="Tx" values="0 0 0 1 0 0" max="1" scale="1"/>
<Axis Name="Ty" values="0 0 0 0 1 0" max="1" scale="1"/><Axis Name="Tz" values="0 0 0 0 0 1" max="1" scale="1"/>
<BasicTransform Dx="0" Dy="0" Dz="{dz}" Rx="0" Ry="0" Rz="0"/></Calibration></FTSensor>"#
        )
    };
    let c = Calibration::parse(&file("lbf", "lbf-in", "in", "2"), "a.cal").unwrap();
    assert_abs_diff_eq!(c.matrix()[(3, 1)], 2.0, epsilon = 1e-12);
    // N with N-mm and a shift in mm: 10 mm adds 10 N-mm per N.
    let c = Calibration::parse(&file("N", "N-mm", "mm", "10"), "b.cal").unwrap();
    assert_abs_diff_eq!(c.matrix()[(3, 1)], 10.0, epsilon = 1e-12);
    assert_abs_diff_eq!(c.matrix_si()[(3, 1)], 0.010, epsilon = 1e-15);
    // N and N-m with a shift in mm: 10 mm is 0.01 N-m per N.
    let c = Calibration::parse(&file("N", "N-m", "mm", "10"), "c.cal").unwrap();
    assert_abs_diff_eq!(c.matrix()[(4, 0)], -0.010, epsilon = 1e-15);
}

#[test]
fn temperature_compensation_follows_atis_model() {
    // ATI's model of a gauge at thermistor volts T (T0 at calibration):
    // the compensated gauge (G + BS·ΔT)/(1 − GS·ΔT) is the true gauge; so a
    // warm bridge reads G = g_true·(1 − GS·ΔT) − BS·ΔT.
    let c = Calibration::parse(IMPERIAL_TC, "imp.cal").unwrap();
    let tc = c.temp_comp.unwrap();
    assert_eq!(tc.thermistor_v, 1.25);
    let raw = |g_true: [f64; 6], t: f64| -> [f64; 6] {
        let dt = t - 1.25;
        std::array::from_fn(|i| g_true[i] * (1.0 - tc.gain_slope[i] * dt) - tc.bias_slope[i] * dt)
    };
    let zero_true = [0.02, -0.01, 0.03, 0.00, 0.01, 0.02];
    let load_true = [0.12, 0.09, 0.53, 1.01, -0.49, 0.22];
    // Bias at 1.30 V, measurement after the bridge warmed to 1.60 V.
    let bias = c.bias_from(raw(zero_true, 1.30), Some(1.30));
    let g = raw(load_true, 1.60);
    let ft = c.to_file_units(&c.convert(&g, Some(1.60), &bias));
    let m = c.matrix();
    for i in 0..6 {
        let want: f64 = (0..6).map(|j| m[(i, j)] * (load_true[j] - zero_true[j])).sum();
        assert!(abs_diff_eq!(ft[i], want, epsilon = 1e-9), "{i}: {} vs {want}", ft[i]);
    }
    // Without the thermistor the drift is not removed.
    let plain = c.to_file_units(&c.convert(&g, None, &bias));
    let want0: f64 = 10.0 * (load_true[0] - zero_true[0]);
    assert!((plain[0] - want0).abs() > 1e-3);
}

#[test]
fn saturation_is_flagged_per_axis_at_max() {
    let c = Calibration::load(SYN).unwrap();
    let s = c.saturated(&[64.9, -65.0, 10.0, 0.0, 5.2, -4.99]);
    assert_eq!(s, [false, true, false, false, true, false]);
}

#[test]
fn crlf_and_lf_read_alike() {
    let crlf = std::fs::read_to_string(SYN).unwrap();
    assert!(crlf.contains("\r\n"));
    let lf = crlf.replace("\r\n", "\n");
    let a = Calibration::parse(&crlf, "a.cal").unwrap();
    let b = Calibration::parse(&lf, "b.cal").unwrap();
    assert_eq!(a.matrix(), b.matrix());
}

/// The tool-transform matrix of a shift d (no rotation), as ATI's TTM builds it:
/// F' = F, T' = T − d × F.
fn shift_ttm(d: [f64; 3]) -> Matrix6<f64> {
    let mut t = Matrix6::identity();
    let cross = [[0.0, -d[2], d[1]], [d[2], 0.0, -d[0]], [-d[1], d[0], 0.0]];
    for i in 0..3 {
        for j in 0..3 {
            t[(3 + i, j)] = -cross[i][j];
        }
    }
    t
}

#[test]
fn synthetic_1_1_user_axis_is_the_1_0_product() {
    let v10 = Calibration::load(SYN).unwrap();
    let v11 = Calibration::load(SYN_11).unwrap();
    assert_eq!((v10.version.as_str(), v11.version.as_str()), ("1.0", "1.1"));
    assert_eq!(v11.serial, "SYN6505");
    assert_eq!(v11.max(), [65.0, 65.0, 200.0, 5.0, 5.0, 5.0]);
    // The recipe's basic matrix, moved by the BasicTransform shift.
    let v = recipe_values();
    let want = shift_ttm([0.0, 0.0, DZ]) * Matrix6::from_fn(|i, j| v[i][j] / S[i]);
    for i in 0..6 {
        for j in 0..6 {
            // UserAxis rows are printed to five decimals.
            let (a, b) = (v11.matrix()[(i, j)], want[(i, j)]);
            assert!(abs_diff_eq!(a, b, epsilon = 5e-6 + 1e-12), "1.1 row {i} col {j}: {a} vs {b}");
            assert!(abs_diff_eq!(v10.matrix()[(i, j)], b, epsilon = 1e-12), "1.0 row {i} col {j}");
        }
    }
}

#[test]
fn broken_files_are_refused_with_the_reason() {
    let good = std::fs::read_to_string(SYN).unwrap();
    let v = recipe_values();
    let fz0 = printed(v[2][0]);
    let fz_tail = format!("{:9.5} {:9.5} ", v[2][4], v[2][5]);
    let fz_cut = format!("{:9.5} ", v[2][4]);
    let fz0_bad = format!("{}x{}", &fz0[..4], &fz0[4..]);
    assert!(good.contains(&fz0) && good.contains(&fz_tail), "the file follows its recipe");
    let cut = good.find("<Axis Name=\"Tx\"").unwrap();
    let not_a_number = format!("`{fz0_bad}` is not a finite number");
    let cases: Vec<(String, &str)> = vec![
        (good[..cut + 30].to_string(), "truncated"),
        (good[..cut].to_string(), "truncated"),
        (
            good.lines().filter(|l| !l.contains("Name=\"Tz\"")).collect::<Vec<_>>().join("\n"),
            "Tz axis is missing",
        ),
        (good.replace(&fz0, &fz0_bad), &not_a_number),
        (good.replace(&fz_tail, &fz_cut), "expected 6 numbers, found 5"),
        (good.replace("max=\"200\"", "max=\"lots\""), "attribute `max` is `lots`"),
        (
            good.replace("scale=\"85\"", "scale=\"0\"").replacen("scale=\"0\"", "scale=\"1\"", 1),
            "`scale` is 0",
        ),
        (good.replace("ForceUnits=\"N\"", "ForceUnits=\"furlong\""), "unknown force unit `furlong`"),
        (good.replace("ForceUnits=\"N\" ", ""), "attribute `ForceUnits` is missing"),
        (good.replace("CalFileVersion=\"1.0\"", "CalFileVersion=\"2.0\""), "`CalFileVersion` is `2.0`"),
        (good.replace("CalFileVersion=\"1.0\"", "CalFileVersion=\"1.1\""), "no <UserAxis Name=\"Fx\">"),
        (good.replace("FTSensor", "Sensor"), "expected <FTSensor>"),
        (
            good.replace("<Axis Name=\"Fx\"", "<Axis Name=\"Fx\" ").replace("Name=\"Fy\"", "Name=\"Fx\""),
            "appears twice",
        ),
        ("hello, I am not XML".to_string(), "no <FTSensor>"),
        (good.replace("</Calibration>", "</Calibrashun>"), "`</Calibrashun>` was found"),
        (good.replace("<BasicTransform Dx=\"0\"", "<BasicTransform Dx=\"zero\""), "`Dx` is `zero`"),
    ];
    for (text, want) in cases {
        let e = Calibration::parse(&text, "dir/broken.cal").unwrap_err().to_string();
        assert!(e.starts_with("dir/broken.cal: ") && e.contains(want), "got `{e}`, wanted `{want}`");
    }
    let e = Calibration::load("/nonexistent/x.cal").unwrap_err().to_string();
    assert!(e.contains("/nonexistent/x.cal") && e.contains("cannot read"), "{e}");
    // Slopes without the thermistor reference cannot compensate.
    let e =
        Calibration::parse(&IMPERIAL_TC.replace("<Thermistor value=\"1.25\"/>", ""), "t.cal").unwrap_err();
    assert!(e.to_string().contains("no <Thermistor"), "{e}");
}

fn wtdaq(args: &[&str]) -> (bool, String, String) {
    let out = support::cli::run(args);
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn cli_show_and_apply_json() {
    let vals = recipe_values();
    let (ok, out, err) = wtdaq(&["cal", "show", SYN, "--json"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["serial"], "SYN6505");
    assert_eq!(v["body_style"], "Gamma");
    assert_eq!(v["part_number"], "SI-65-5");
    assert_eq!(v["cal_date"], "12/15/2026");
    assert_eq!(v["force_unit"], "N");
    assert_eq!(v["torque_unit"], "N-m");
    assert_eq!(v["max"][2], 200.0);
    assert_abs_diff_eq!(v["matrix"][0][3].as_f64().unwrap(), vals[0][3] / S[0], epsilon = 1e-12);
    assert_eq!(v["matrix"].as_array().unwrap().len(), 6);

    // One volt on gauge 2 with a 0.25 V bias: column 2 of the matrix × 0.75.
    let (ok, out, err) =
        wtdaq(&["cal", "apply", SYN, "--gauges", "0,0,1,0,0,0", "--bias", "0,0,0.25,0,0,0", "--json"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_abs_diff_eq!(v["ft"][2].as_f64().unwrap(), 0.75 * vals[2][2] / S[2], epsilon = 1e-9);
    assert_abs_diff_eq!(
        v["ft"][3].as_f64().unwrap(),
        0.75 * (vals[3][2] / S[3] + DZ * vals[1][2] / S[1]),
        epsilon = 1e-9
    );
    assert_eq!(v["saturated"], serde_json::json!([false, false, false, false, false, false]));
    // Twenty volts on gauge 2 is far beyond the 200 N rating in Fz.
    let (ok, out, _) = wtdaq(&["cal", "apply", SYN, "--gauges", "0,0,20,0,0,0", "--json"]);
    assert!(ok);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["saturated"][2], true);
    // Plain text names the axes and units.
    let (ok, out, _) = wtdaq(&["cal", "show", SYN]);
    assert!(ok && out.contains("SYN6505") && out.contains("Tz"));
}

#[test]
fn cli_refuses_broken_files_and_bad_arguments() {
    let dir = tempfile::tempdir().unwrap();
    let p: PathBuf = dir.path().join("cut.cal");
    let good = std::fs::read_to_string(SYN).unwrap();
    std::fs::write(&p, &good[..good.len() / 2]).unwrap();
    let ps = p.to_str().unwrap();
    let (ok, _, err) = wtdaq(&["cal", "show", ps]);
    assert!(!ok && err.contains(ps) && err.contains("truncated"), "{err}");
    let (ok, _, err) = wtdaq(&["cal", "apply", SYN, "--gauges", "1,2,3"]);
    assert!(!ok && err.contains("--gauges") && err.contains("expected 6 numbers"), "{err}");
    assert!(Path::new(SYN).exists());
}
