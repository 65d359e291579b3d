//! `wtdaq import csv`, gauge volts through a `.cal`, and whole campaigns:
//! tables as MATLAB, Excel, pandas and LabVIEW write them (tests/data/csv,
//! written by its make_fixtures.py), the hostile ones, volts checked against
//! an independent calibration with nalgebra, and a closed loop from the
//! synthesiser's known truth through CSV tables and the reduction.

use crate::support;

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
use wtdaq::import::campaign::{CampaignDefaults, import_campaign};
use wtdaq::import::csv::{CsvOptions, import_csv};
use wtdaq::import::lvm::import_lvm;
use wtdaq::import::{BiasChoice, Format, GaugeOptions, ImportError, ImportOptions, Stream, parse_map};
use wtdaq::progress::Progress;
use wtdaq::record::{LoadcellReader, LoadcellSample, RunMeta, TunnelReader, TunnelSample, read_events};
use wtdaq::units;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
const CAL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/ati/synthetic-gamma-si-65-5.cal");

fn data(name: &str) -> PathBuf {
    Path::new(ROOT).join("tests/data/csv").join(name)
}

fn loadcell(run: &Path) -> Vec<LoadcellSample> {
    let mut r = LoadcellReader::open(&run.join("loadcell.csv")).unwrap();
    let mut v = Vec::new();
    while let Some(s) = r.next_sample().unwrap() {
        v.push(s);
    }
    v
}

fn tunnel(run: &Path) -> Vec<TunnelSample> {
    let mut r = TunnelReader::open(&run.join("tunnel.csv")).unwrap();
    let mut v = Vec::new();
    while let Some(s) = r.next_sample().unwrap() {
        v.push(s);
    }
    v
}

/// The cells of a plain numeric CSV (no quotes), rows of f64, header skipped if `header`.
fn numbers(path: &Path, delim: char, header: bool, decimal_comma: bool) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap();
    let text = text.trim_start_matches('\u{feff}');
    text.lines()
        .skip(header as usize)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            l.trim_end_matches('\r')
                .split(delim)
                .map(|c| {
                    let c = if decimal_comma { c.replace(',', ".") } else { c.to_owned() };
                    c.trim().parse::<f64>().unwrap()
                })
                .collect()
        })
        .collect()
}

fn opts(stream: Stream, map: &str) -> ImportOptions {
    ImportOptions::new(stream, if map.is_empty() { Vec::new() } else { parse_map(map).unwrap() })
}

fn rate(hz: f64) -> CsvOptions {
    CsvOptions { rate_hz: Some(hz), ..Default::default() }
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn a_pandas_table_maps_itself_by_its_headers() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("p1");
    let s = import_csv(&data("pandas_forces.csv"), &run, &opts(Stream::Loadcell, ""), &CsvOptions::default())
        .unwrap();
    assert_eq!(s.samples, 50);
    assert!((s.rate_hz - 1000.0).abs() < 1e-6, "{}", s.rate_hz);
    let rows = numbers(&data("pandas_forces.csv"), ',', true, false);
    let got = loadcell(&run);
    assert_eq!(got.len(), rows.len());
    for (g, r) in got.iter().zip(&rows) {
        // Columns: index, time, Fx … Tz in N and N·m.
        assert!((g.t_s - r[1]).abs() < 1e-9);
        for k in 0..6 {
            assert!((g.ft[k] - r[2 + k]).abs() < 1e-6, "{k}: {} vs {}", g.ft[k], r[2 + k]);
        }
    }
    let meta = RunMeta::load(&run).unwrap();
    assert_eq!(meta.extra.get("csv_loadcell").and_then(|v| v.as_str()), Some("pandas_forces.csv"));
    let (events, _) = read_events(&run.join("events.csv")).unwrap();
    assert!(events[0].detail.contains("pandas_forces.csv"), "{events:?}");
}

#[test]
fn matlab_labview_and_pandas_tables_of_the_same_samples_agree() {
    let dir = tempfile::tempdir().unwrap();
    let pandas = dir.path().join("pandas");
    import_csv(&data("pandas_forces.csv"), &pandas, &opts(Stream::Loadcell, ""), &CsvOptions::default())
        .unwrap();
    // MATLAB writematrix: no header, lbf and lbf·in, time in column 0.
    let matlab = dir.path().join("matlab");
    let m = "fx_lbf=#1,fy_lbf=#2,fz_lbf=#3,tx_lbfin=#4,ty_lbfin=#5,tz_lbfin=#6";
    let t0 = CsvOptions { time_column: Some("#0".into()), ..Default::default() };
    import_csv(&data("matlab_forces.csv"), &matlab, &opts(Stream::Loadcell, m), &t0).unwrap();
    let head = std::fs::read_to_string(matlab.join("loadcell.csv")).unwrap();
    assert!(head.lines().next().unwrap().contains("fx_lbf"), "written in the units mapped");
    // LabVIEW spreadsheet: tabs, no header, %.6f.
    let lv = dir.path().join("labview");
    let m = "fx_n=#1,fy_n=#2,fz_n=#3,tx_nm=#4,ty_nm=#5,tz_nm=#6";
    import_csv(&data("labview_spreadsheet.txt"), &lv, &opts(Stream::Loadcell, m), &t0).unwrap();
    let (p, mt, l) = (loadcell(&pandas), loadcell(&matlab), loadcell(&lv));
    assert_eq!((p.len(), mt.len(), l.len()), (50, 50, 50));
    for i in 0..50 {
        for k in 0..6 {
            assert!((p[i].ft[k] - mt[i].ft[k]).abs() < 2e-6, "matlab {i} {k}");
            assert!((p[i].ft[k] - l[i].ft[k]).abs() < 1.1e-6, "labview {i} {k}");
        }
        assert!((p[i].t_s - l[i].t_s).abs() < 1e-9);
    }
}

#[test]
fn an_excel_semicolon_table_with_decimal_commas_bom_and_crlf() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("x1");
    let csv = CsvOptions { decimal_comma: true, ..Default::default() };
    let s = import_csv(
        &data("excel_semicolon.csv"),
        &run,
        &opts(Stream::Tunnel, "q_pa=q,t_c=T,rho_kgm3=rho"),
        &csv,
    )
    .unwrap();
    assert_eq!(s.samples, 20);
    let rows = numbers(&data("excel_semicolon.csv"), ';', true, true);
    let got = tunnel(&run);
    for (g, r) in got.iter().zip(&rows) {
        assert!((g.t_s - r[0]).abs() < 1e-9);
        assert!((g.q_pa - r[1]).abs() < 1e-4);
        assert!((g.t_k - units::degc_to_k(r[2])).abs() < 1e-4);
        assert!((g.rho_kgm3 - r[3]).abs() < 1e-6);
        assert!((g.v_ms - (2.0 * r[1] / r[3]).sqrt()).abs() < 1e-4);
    }
    // Without --decimal-comma the first number says what to do.
    let e = import_csv(
        &data("excel_semicolon.csv"),
        &dir.path().join("x2"),
        &opts(Stream::Tunnel, "q_pa=q,t_c=T,rho_kgm3=rho"),
        &CsvOptions::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("line 2") && e.contains("column 2 (`q`)") && e.contains("--decimal-comma"), "{e}");
    assert!(!dir.path().join("x2").exists(), "a failed import leaves nothing");
}

#[test]
fn tabs_quotes_exponents_and_unit_suffixes() {
    let dir = tempfile::tempdir().unwrap();
    // The file a new user brought: tab-separated, run-format names.
    let tsv = write(
        dir.path(),
        "a.tsv",
        "t_s\tfx_n\tfy_n\tfz_n\ttx_nm\tty_nm\ttz_nm\n0\t1\t2\t3\t4\t5\t6\n0.5\t1.5E+01\t-2e-3\t3\t4\t5\t6\n",
    );
    import_csv(&tsv, &dir.path().join("t1"), &opts(Stream::Loadcell, ""), &CsvOptions::default()).unwrap();
    let g = loadcell(&dir.path().join("t1"));
    assert_eq!((g[1].ft[0], g[1].ft[1], g[1].t_s), (15.0, -0.002, 0.5));
    // Quoted headers with units in brackets, imperial, CRLF, a BOM, ms.
    let q = write(
        dir.path(),
        "b.csv",
        "\u{feff}\"t [ms]\",\"fx [lbf]\",\"fy [lbf]\",\"fz [lbf]\",\"tx [lbf-in]\",\"ty [lbf-in]\",\"tz [lbf-in]\"\r\n\
         0,1,0,0,1,0,0\r\n10,2,0,0,2,0,0\r\n",
    );
    let s =
        import_csv(&q, &dir.path().join("t2"), &opts(Stream::Loadcell, ""), &CsvOptions::default()).unwrap();
    assert!((s.rate_hz - 100.0).abs() < 1e-9, "10 ms apart: {}", s.rate_hz);
    let g = loadcell(&dir.path().join("t2"));
    assert!((g[1].ft[0] - 2.0 * units::N_PER_LBF).abs() < 1e-6);
    assert!((g[1].ft[3] - 2.0 * units::NM_PER_LBFIN).abs() < 1e-6);
    // Tunnel names with suffixes: q_psf, T (°F), rho (kg/m^3); a rate instead of a time column.
    let t = write(dir.path(), "c.csv", "q_psf,T (°F),rho (kg/m^3)\n5,68,1.2\n5.1,68.1,1.2\n");
    import_csv(&t, &dir.path().join("t3"), &opts(Stream::Tunnel, ""), &rate(10.0)).unwrap();
    let g = tunnel(&dir.path().join("t3"));
    assert!((g[0].q_pa - units::psf_to_pa(5.0)).abs() < 1e-4);
    assert!((g[0].t_k - units::degf_to_k(68.0)).abs() < 1e-4);
    assert_eq!(g[1].t_s, 0.1);
}

#[test]
fn unmatched_columns_are_refused_with_the_map_that_would_work() {
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "m.csv", "time,A,B,C,D,E,F\n0,1,2,3,4,5,6\n0.1,1,2,3,4,5,6\n");
    let e = import_csv(&f, &dir.path().join("u1"), &opts(Stream::Loadcell, ""), &CsvOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("m.csv") && e.contains("`A` (#1)") && e.contains("`F` (#6)"), "{e}");
    let suggested =
        e.rsplit("--map ").next().filter(|s| *s != e).unwrap_or_else(|| panic!("no --map in: {e}")).trim();
    assert_eq!(suggested, "fx_n=A,fy_n=B,fz_n=C,tx_nm=D,ty_nm=E,tz_nm=F");
    // The suggestion works.
    import_csv(&f, &dir.path().join("u2"), &opts(Stream::Loadcell, suggested), &CsvOptions::default())
        .unwrap();
    // A map naming a column that is not there lists the columns.
    let e = import_csv(
        &f,
        &dir.path().join("u3"),
        &opts(Stream::Tunnel, "q_pa=q,t_c=B,rho_kgm3=C"),
        &CsvOptions::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("no channel `q`") && e.contains("`time` (#0)"), "{e}");
    // No time column and no rate.
    let nt = write(dir.path(), "n.csv", "fx_n,fy_n,fz_n,tx_nm,ty_nm,tz_nm\n1,2,3,4,5,6\n");
    let e = import_csv(&nt, &dir.path().join("u4"), &opts(Stream::Loadcell, ""), &CsvOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("--rate") && e.contains("--time-column"), "{e}");
}

#[test]
fn malformed_rows_name_their_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let head = "t_s,fx_n,fy_n,fz_n,tx_nm,ty_nm,tz_nm\n0,1,2,3,4,5,6\n";
    let cases = [
        ("ragged.csv", format!("{head}0.1,1,2,3\n"), vec!["line 3", "4 fields, expected 7"]),
        ("word.csv", format!("{head}0.1,1,2,x3,4,5,6\n"), vec!["line 3", "column 4 (`fz_n`)", "`x3`"]),
        ("empty.csv", format!("{head}0.1,1,,3,4,5,6\n"), vec!["line 3", "fy_n", "empty"]),
        ("nan.csv", format!("{head}0.1,1,2,NaN,4,5,6\n"), vec!["line 3", "fz_n", "finite"]),
        ("back.csv", format!("{head}-1,1,2,3,4,5,6\n"), vec!["line 3", "backwards"]),
        ("nothing.csv", "t_s,fx_n,fy_n,fz_n,tx_nm,ty_nm,tz_nm\n".to_owned(), vec!["no data rows"]),
        ("blank.csv", String::new(), vec!["empty"]),
    ];
    for (name, text, want) in cases {
        let f = write(dir.path(), name, &text);
        let e = import_csv(&f, &dir.path().join("r"), &opts(Stream::Loadcell, ""), &CsvOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains(name), "{name}: {e}");
        for w in want {
            assert!(e.contains(w), "{name}: `{w}` not in: {e}");
        }
        assert!(!dir.path().join("r").exists(), "{name}: nothing left behind");
    }
}

/// The synthetic calibration worked out here from its XML, independently of
/// `wtdaq::calibration`: rows over their scales, then the BasicTransform's
/// shift of the torque point (Dz = 0.0115 m, no rotation): T' = T − d × F.
fn independent_matrix() -> Matrix6<f64> {
    let xml = std::fs::read_to_string(CAL).unwrap();
    let mut basic = Matrix6::zeros();
    for (i, axis) in ["Fx", "Fy", "Fz", "Tx", "Ty", "Tz"].iter().enumerate() {
        let at = xml.find(&format!("<Axis Name=\"{axis}\"")).unwrap();
        let el = &xml[at..at + xml[at..].find("/>").unwrap()];
        let attr = |k: &str| {
            let s = &el[el.find(&format!("{k}=\"")).unwrap() + k.len() + 2..];
            s[..s.find('"').unwrap()].to_owned()
        };
        let scale: f64 = attr("scale").parse().unwrap();
        for (j, v) in attr("values").split_whitespace().enumerate() {
            basic[(i, j)] = v.parse::<f64>().unwrap() / scale;
        }
    }
    let d = Vector3::new(0.0, 0.0, 0.0115);
    let mut t = Matrix6::identity();
    let shift: Matrix3<f64> = -d.cross_matrix();
    t.fixed_view_mut::<3, 3>(3, 0).copy_from(&shift);
    t * basic
}

#[test]
fn gauge_volts_through_the_cal_as_acquisition_computes_them() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("v1");
    let mut o = opts(Stream::Loadcell, "");
    o.gauge = Some(GaugeOptions { cal: CAL.into(), bias: BiasChoice::Start });
    let s = import_csv(&data("daq_volts.tsv"), &run, &o, &rate(1000.0)).unwrap();
    assert_eq!(s.samples, 1000);
    assert!(s.bias.as_deref().unwrap_or("").contains("500 samples"), "{:?}", s.bias);
    let volts = numbers(&data("daq_volts.tsv"), '\t', true, false);
    let mut bias = Vector6::zeros();
    for r in &volts[..500] {
        bias += Vector6::from_row_slice(r) / 500.0;
    }
    let m = independent_matrix();
    let got = loadcell(&run);
    assert_eq!(got.len(), 1000);
    for (i, (g, r)) in got.iter().zip(&volts).enumerate() {
        let want = m * (Vector6::from_row_slice(r) - bias);
        for k in 0..6 {
            assert!((g.ft[k] - want[k]).abs() < 2e-6, "sample {i} axis {k}: {} vs {}", g.ft[k], want[k]);
        }
        let v = g.gauges_v.expect("the volts are kept");
        for k in 0..6 {
            assert!((v[k] - r[k]).abs() < 1e-6);
        }
    }
    // The wind-off window reads zero; the load does not.
    assert!(got[..500].iter().all(|g| g.ft[2].abs() < 0.1) && got[600].ft[2].abs() > 5.0);
    let meta = RunMeta::load(&run).unwrap();
    assert_eq!(meta.calibration.as_deref(), Some("calibration.cal"));
    let copy = std::fs::read(run.join("calibration.cal")).unwrap();
    assert_eq!(copy, std::fs::read(CAL).unwrap());
    let sha = meta.extra.get("calibration_sha256").and_then(|v| v.as_str()).unwrap();
    assert_eq!(sha, wtdaq::digest::sha256_hex(&copy));
    assert_eq!(meta.extra.get("bias").and_then(|v| v.as_str()), Some("start"));
    assert_eq!(meta.extra.get("bias_samples").and_then(|v| v.as_integer()), Some(500));
    let (events, _) = read_events(&run.join("events.csv")).unwrap();
    assert!(
        events.iter().any(|e| e.kind.as_str() == "bias" && e.detail.contains("mean of 500 samples")),
        "{events:?}"
    );

    // A given bias: the volts less those, no window.
    let given = [0.01, -0.02, 0.03, 0.0, -0.01, 0.02];
    let mut o = opts(Stream::Loadcell, "");
    o.gauge = Some(GaugeOptions { cal: CAL.into(), bias: BiasChoice::Given(given) });
    import_csv(&data("daq_volts.tsv"), &dir.path().join("v2"), &o, &rate(1000.0)).unwrap();
    let g = loadcell(&dir.path().join("v2"));
    let want = m * (Vector6::from_row_slice(&volts[7]) - Vector6::from_row_slice(&given));
    assert!((g[7].ft[1] - want[1]).abs() < 2e-6);
    let meta = RunMeta::load(&dir.path().join("v2")).unwrap();
    assert_eq!(meta.extra.get("bias").and_then(|v| v.as_str()), Some("given"));

    // Volts without --cal say what is missing.
    let e = import_csv(
        &data("daq_volts.tsv"),
        &dir.path().join("v3"),
        &opts(Stream::Loadcell, ""),
        &rate(1000.0),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("--cal"), "{e}");
}

#[test]
fn lvm_gauge_volts_through_the_cal() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("l1");
    let lvm = Path::new(ROOT).join("tests/data/lvm/example_forces.lvm");
    let mut o = opts(Stream::Loadcell, "g0_v=Fx,g1_v=Fy,g2_v=Fz,g3_v=Tx,g4_v=Ty,g5_v=Tz");
    o.gauge = Some(GaugeOptions { cal: CAL.into(), bias: BiasChoice::Start });
    let s = import_lvm(&lvm, &run, &o).unwrap();
    assert_eq!(s.samples, 20);
    let lv = wtdaq::import::lvm::read_all(&lvm).unwrap();
    let col = |k: usize, i: usize| lv.segments[0].channels[k].values[i].unwrap();
    // 20 samples at 10 kHz is shorter than the 0.5 s window: all of it is the bias.
    let mut bias = Vector6::zeros();
    for i in 0..20 {
        bias += Vector6::from_fn(|k, _| col(k, i)) / 20.0;
    }
    let m = independent_matrix();
    for (i, g) in loadcell(&run).iter().enumerate() {
        let want = m * (Vector6::from_fn(|k, _| col(k, i)) - bias);
        for k in 0..6 {
            assert!((g.ft[k] - want[k]).abs() < 2e-6, "{i} {k}");
        }
    }
    let meta = RunMeta::load(&run).unwrap();
    assert_eq!(meta.extra.get("bias_samples").and_then(|v| v.as_integer()), Some(20));
    let (events, _) = read_events(&run.join("events.csv")).unwrap();
    assert!(events.iter().any(|e| e.detail.contains("ended before 0.5 s")), "{events:?}");
}

fn defaults(format: Format) -> CampaignDefaults {
    CampaignDefaults {
        format,
        opts: ImportOptions::new(Stream::Loadcell, Vec::new()),
        csv: CsvOptions::default(),
    }
}

#[test]
fn a_campaign_with_one_bad_file_imports_the_rest_and_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("src");
    std::fs::create_dir_all(&src).unwrap();
    for f in ["pandas_forces.csv", "excel_semicolon.csv"] {
        std::fs::copy(data(f), src.join(f)).unwrap();
    }
    write(&src, "broken.csv", "t_s,fx_n,fy_n,fz_n,tx_nm,ty_nm,tz_nm\n0,1,2,3,4,5,6\n0.1,1,2\n");
    let manifest = write(
        &src,
        "runs.csv",
        "file,run_id,stream,model,alpha_deg,map,decimal_comma\n\
         pandas_forces.csv,r1,loadcell,sphere,5,,\n\
         excel_semicolon.csv,r1,tunnel,,,\"q_pa=q,t_c=T,rho_kgm3=rho\",true\n\
         broken.csv,r2,loadcell,sphere,10,,\n\
         excel_semicolon.csv,r2,tunnel,,,\"q_pa=q,t_c=T,rho_kgm3=rho\",true\n\
         missing.csv,r3,loadcell,,,,\n",
    );
    let camp = dir.path().join("camp");
    let out = import_campaign(&manifest, &camp, &defaults(Format::Csv), &Progress::none()).unwrap();
    assert_eq!(out.len(), 5);
    let ok: Vec<bool> = out.iter().map(|o| o.result.is_ok()).collect();
    assert_eq!(ok, [true, true, false, false, false]);
    let e = out[2].result.as_ref().unwrap_err().to_string();
    assert!(e.contains("broken.csv") && e.contains("line 3"), "{e}");
    let e = out[3].result.as_ref().unwrap_err().to_string();
    assert!(e.contains("line 4") && e.contains("half a run"), "{e}");
    let e = out[4].result.as_ref().unwrap_err().to_string();
    assert!(e.contains("missing.csv"), "{e}");
    let meta = RunMeta::load(&camp.join("r1")).unwrap();
    assert_eq!((meta.model.as_str(), meta.alpha_deg), ("sphere", 5.0));
    assert!(camp.join("r1/tunnel.csv").exists() && !camp.join("r2").exists());

    // The command line: the rest imported, the bad ones named, the exit status says so.
    let camp2 = dir.path().join("camp2");
    let o = support::cli::run(&[
        "import",
        "csv",
        "--campaign",
        camp2.to_str().unwrap(),
        "--runs",
        manifest.to_str().unwrap(),
        "--quiet",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("broken.csv") && err.contains("3 of 5 files"), "{err}");
    assert!(camp2.join("r1/loadcell.csv").exists());
    // A manifest with an unknown column is refused before anything is imported.
    let bad = write(&src, "bad_runs.csv", "file,run_id,colour\nx.csv,r,red\n");
    let e = import_campaign(&bad, &dir.path().join("c3"), &defaults(Format::Csv), &Progress::none())
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown column `colour`"), "{e}");
}

/// Write a synthesised run's streams as foreign tables: the load cell as
/// pandas would (index, `time`, `Fx (N)` …), the tunnel as Excel in a
/// decimal-comma locale (`;`, BOM, CR LF).
fn as_foreign_tables(run: &Path, out: &Path, name: &str) {
    let lc = loadcell(run);
    let mut t = String::from(",time,Fx (N),Fy (N),Fz (N),Tx (N·m),Ty (N·m),Tz (N·m)\n");
    for (i, s) in lc.iter().enumerate() {
        t.push_str(&format!("{i},{}", s.t_s));
        for v in s.ft {
            t.push_str(&format!(",{v:.9}"));
        }
        t.push('\n');
    }
    std::fs::write(out.join(format!("{name}_lc.csv")), t).unwrap();
    let mut t = String::from("\u{feff}\"t_s\";\"q (Pa)\";\"T (°C)\";\"rho (kg/m^3)\"\r\n");
    for s in tunnel(run) {
        let cells = [
            format!("{}", s.t_s),
            format!("{:.5}", s.q_pa),
            format!("{:.5}", units::k_to_degc(s.t_k)),
            format!("{:.7e}", s.rho_kgm3),
        ];
        t.push_str(&cells.iter().map(|c| c.replace('.', ",")).collect::<Vec<_>>().join(";"));
        t.push_str("\r\n");
    }
    std::fs::write(out.join(format!("{name}_tu.csv")), t).unwrap();
}

#[test]
fn closed_loop_a_campaign_from_csv_tables_reduces_to_the_truth() {
    use wtdaq::reduce::{ReduceOptions, reduce_campaign};
    let (_tmp, direct) = support::campaign_dir("direct");
    let truth = support::small_sting_and_sphere(&direct, (21, 22));
    let tables = direct.parent().unwrap().join("tables");
    std::fs::create_dir_all(&tables).unwrap();
    as_foreign_tables(&direct.join("sting-a0"), &tables, "sting");
    as_foreign_tables(&direct.join("sphere-a0"), &tables, "sphere");
    let manifest = write(
        &tables,
        "runs.csv",
        "file,run_id,stream,kind,model,diameter_m,tare_run,decimal_comma\n\
         sting_lc.csv,sting-a0,loadcell,tare,sting,,,\n\
         sting_tu.csv,sting-a0,tunnel,,,,,true\n\
         sphere_lc.csv,sphere-a0,loadcell,model,sphere,0.08,sting-a0,\n\
         sphere_tu.csv,sphere-a0,tunnel,,,,,true\n",
    );
    let imported = direct.parent().unwrap().join("imported");
    let out = import_campaign(&manifest, &imported, &defaults(Format::Csv), &Progress::none()).unwrap();
    for o in &out {
        assert!(o.result.is_ok(), "{:?}: {:?}", o.row, o.result);
    }
    let a = reduce_campaign(&direct, &ReduceOptions::default()).unwrap();
    let b = reduce_campaign(&imported, &ReduceOptions::default()).unwrap();
    let pa: Vec<_> = a.points.iter().filter(|p| p.run_id == "sphere-a0").collect();
    let pb: Vec<_> = b.points.iter().filter(|p| p.run_id == "sphere-a0").collect();
    assert_eq!(pa.len(), truth.len());
    assert_eq!(pb.len(), truth.len());
    for ((x, y), t) in pa.iter().zip(&pb).zip(&truth) {
        assert!(((y.cd - t.cd) / t.cd).abs() < 0.01, "q {}: imported cd {} vs true {}", t.q_pa, y.cd, t.cd);
        assert!((x.cd - y.cd).abs() < 1e-4, "direct {} vs imported {}", x.cd, y.cd);
    }
}

#[test]
fn the_campaign_fixture_reduces_to_its_built_in_drag() {
    use wtdaq::reduce::{ReduceOptions, reduce_campaign};
    let dir = tempfile::tempdir().unwrap();
    let camp = dir.path().join("csv-campaign");
    let out = import_campaign(&data("campaign/runs.csv"), &camp, &defaults(Format::Csv), &Progress::none())
        .unwrap();
    for o in &out {
        assert!(o.result.is_ok(), "{:?}: {:?}", o.row, o.result);
    }
    let r = reduce_campaign(&camp, &ReduceOptions::default()).unwrap();
    let pts: Vec<_> = r.points.iter().filter(|p| p.run_id == "sphere-a0").collect();
    assert_eq!(pts.len(), 3, "{pts:#?}");
    for p in pts {
        assert!((p.cd - 0.47).abs() < 0.02, "cd {}", p.cd);
    }
}

#[test]
fn errors_are_typed() {
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "w.csv", "t_s,fx_n,fy_n,fz_n,tx_nm,ty_nm,tz_nm\n0,1,2,3,4,5,6\n0.1,1,2\n");
    let e = import_csv(&f, &dir.path().join("e1"), &opts(Stream::Loadcell, ""), &CsvOptions::default())
        .unwrap_err();
    assert!(matches!(e, ImportError::Csv(wtdaq::import::csv::CsvError::Bad { line: 3, .. })), "{e:?}");
}
