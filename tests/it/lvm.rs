//! LabVIEW Measurement files: the real fixtures read channel for channel,
//! hand-written files for each feature of the format (decimal comma, CRLF,
//! one X column per channel, empty fields, truncation, Latin-1 names,
//! several segments, special blocks, comma separator), malformed input, and
//! imports of a synthetic tunnel run (known forces at known q holds) that
//! read back exactly through the run-format readers.

use crate::support;
use approx::abs_diff_eq;
use std::path::{Path, PathBuf};

use wtdaq::import::lvm::{
    self, ImportOptions, ImportWarning, LvmError, LvmReader, LvmWarning, Stream, XColumns, parse_map,
};
use wtdaq::record::{LoadcellReader, RunKind, RunMeta, TunnelReader, read_events};
use wtdaq::units;

fn fixture(name: &str) -> PathBuf {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/lvm/ladisk")).join(name)
}

fn data(name: &str) -> PathBuf {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/lvm")).join(name)
}

fn values(f: &lvm::LvmFile, seg: usize, ch: usize) -> Vec<Option<f64>> {
    f.segments[seg].channels[ch].values.clone()
}

fn some(v: &[f64]) -> Vec<Option<f64>> {
    v.iter().map(|x| Some(*x)).collect()
}

// ---------------------------------------------------------------- fixtures

#[test]
fn short_fixture_decimal_comma_no_x_column() {
    let f = lvm::read_all(&fixture("short.lvm")).unwrap();
    let h = &f.header;
    assert_eq!(h.writer_version.as_deref(), Some("2"));
    assert_eq!((h.separator, h.decimal_separator, h.multi_headings), ('\t', ',', true));
    assert_eq!(h.x_columns, XColumns::No);
    assert_eq!(h.operator.as_deref(), Some("JS"));
    assert_eq!(h.date.as_deref(), Some("2013/02/19"));
    assert_eq!(f.segments.len(), 1);
    let s = &f.segments[0];
    assert_eq!(s.header.line, 14);
    let names: Vec<_> = s.channels.iter().map(|c| c.header.name.as_str()).collect();
    assert_eq!(names, ["Excitation (Trigger)", "Response (Trigger)"]);
    let units: Vec<_> = s.channels.iter().map(|c| c.header.unit.as_deref()).collect();
    assert_eq!(units, [Some("Newtons"), Some("m/s^2")]);
    for c in &s.channels {
        assert_eq!(c.header.samples, Some(10));
        assert_eq!(c.header.x0, Some(0.0));
        assert_eq!(c.header.dx, Some(3.90625e-5));
        assert_eq!(c.header.time.as_deref(), Some("09:51:40,7271890640258789063"));
        assert!(c.x.is_none(), "X_Columns No: no X values");
    }
    // Read by hand from the file.
    assert_eq!(
        values(&f, 0, 0),
        some(&[
            0.914018, 0.537321, 0.616905, 0.895449, 0.574460, 0.516099, 1.046658, 0.394070, 0.741586,
            0.680572
        ])
    );
    assert_eq!(
        values(&f, 0, 1),
        some(&[
            1.204792, 1.208403, 1.213915, 1.212205, 1.222088, 1.218223, 1.213408, 1.221011, 1.211888,
            1.212775
        ])
    );
    assert!(s.comments.iter().all(|c| c.is_none()));
    assert!(f.warnings.is_empty(), "{:?}", f.warnings);
}

#[test]
fn short_fixture_times_come_from_x0_and_delta_x() {
    let mut r = LvmReader::open(&fixture("short.lvm")).unwrap();
    let seg = r.next_segment().unwrap().unwrap().clone();
    let mut i = 0;
    while let Some(row) = r.next_row().unwrap() {
        assert_eq!(row.line, 24 + i);
        assert_eq!(seg.x_of(1, row), Some(i as f64 * 3.90625e-5));
        i += 1;
    }
    assert_eq!(i, 10);
    assert!(r.next_segment().unwrap().is_none());
}

#[test]
fn with_comments_fixture_utf8_names_x_column_and_comments() {
    let f = lvm::read_all(&fixture("with_comments.lvm")).unwrap();
    assert_eq!(f.header.x_columns, XColumns::One);
    assert!(!f.header.multi_headings);
    let s = &f.segments[0];
    let names: Vec<_> = s.channels.iter().map(|c| c.header.name.as_str()).collect();
    assert_eq!(names, ["Pressão ABS. (MPa)", "Temperatura (°C)", "Volume (ml)"]);
    let units: Vec<_> = s.channels.iter().map(|c| c.header.unit.as_deref().unwrap()).collect();
    assert_eq!(units, ["MPa", "°C", "ml"]);
    let x = some(&[0.0, 0.328878, 1.208397, 1.533401, 1.927769, 2.844771, 3.834297, 7.961557, 9.723275]);
    assert_eq!(s.channels[0].x.as_ref().unwrap(), &x);
    assert_eq!(
        values(&f, 0, 0),
        some(&[1.833787, 1.522167, 1.682756, 1.629925, 1.750564, 1.707209, 1.520220, 1.893370, 1.717152])
    );
    assert_eq!(
        values(&f, 0, 1),
        some(&[5.479238, 5.310735, 5.359307, 5.407757, 5.546002, 5.363078, 5.373609, 5.619287, 5.407475])
    );
    assert_eq!(
        values(&f, 0, 2),
        some(&[0.0, 89.8214, 89.8215, 89.8218, 89.8219, 89.8217, 89.8216, 89.8215, 89.8217])
    );
    let lost = Some("LOST COMMUNICATION".to_owned());
    let ok = Some("OK".to_owned());
    assert_eq!(s.comments[0], lost);
    assert_eq!(s.comments[1..7], vec![ok; 6]);
    assert_eq!(s.comments[7..], vec![lost.clone(), lost]);
    // The header declares 1 sample per channel; 9 rows were written.
    assert_eq!(f.warnings.len(), 3);
    assert!(matches!(&f.warnings[0], LvmWarning::SamplesDiffer { declared: 1, read: 9, line: 14, .. }));
}

// ---------------------------------------------------------- hand-written

#[test]
fn decimal_comma_crlf_with_one_x_column() {
    let f = lvm::read_all(&data("decimal_comma_crlf.lvm")).unwrap();
    assert_eq!(f.header.decimal_separator, ',');
    let s = &f.segments[0];
    assert_eq!(s.channels[0].header.name, "Fx");
    assert_eq!(s.channels[1].header.unit.as_deref(), Some("psf"));
    assert_eq!(s.channels[0].header.dx, Some(0.001));
    assert_eq!(values(&f, 0, 0), some(&[-1.25, 1.5, 1234.5]));
    assert_eq!(values(&f, 0, 1), some(&[0.25, -3.125, 0.000001]));
    assert_eq!(s.channels[1].x.as_ref().unwrap(), &some(&[0.0, 0.001, 0.002]));
    assert_eq!(s.comments, [None, None, Some("end".to_owned())]);
    assert!(f.warnings.is_empty(), "{:?}", f.warnings);
}

#[test]
fn multi_x_columns_give_each_channel_its_own_x() {
    let f = lvm::read_all(&data("multi_x.lvm")).unwrap();
    assert_eq!(f.header.x_columns, XColumns::Multi);
    let s = &f.segments[0];
    let (a, b) = (&s.channels[0], &s.channels[1]);
    assert_eq!((a.header.name.as_str(), b.header.name.as_str()), ("Voltage", "Acceleration"));
    // Header cells sit over their channel's column (every other cell empty).
    assert_eq!((a.header.samples, b.header.samples), (Some(3), Some(3)));
    assert_eq!((a.header.unit.as_deref(), b.header.unit.as_deref()), (Some("V"), Some("g")));
    assert_eq!((a.header.x0, a.header.dx), (Some(1.0), Some(0.5)));
    assert_eq!((b.header.x0, b.header.dx), (Some(2.0), Some(0.25)));
    assert_eq!(a.values, some(&[0.1, 0.2, 0.3]));
    assert_eq!(b.values, some(&[-9.81, -9.80, -9.79]));
    assert_eq!(a.x.as_ref().unwrap(), &some(&[1.0, 1.5, 2.0]));
    assert_eq!(b.x.as_ref().unwrap(), &some(&[2.0, 2.25, 2.5]));
}

#[test]
fn empty_fields_read_as_missing_not_zero() {
    let f = lvm::read_all(&data("empty_fields.lvm")).unwrap();
    let s = &f.segments[0];
    assert_eq!(s.header.notes, ["channel b drops out"]);
    assert_eq!(s.channels[2].header.dx, None, "an empty header cell is missing too");
    assert_eq!(values(&f, 0, 0), [Some(1.0), Some(2.0), Some(3.0), None]);
    assert_eq!(values(&f, 0, 1), [Some(10.0), None, Some(30.0), Some(40.0)]);
    assert_eq!(values(&f, 0, 2), [None, None, None, None]);
    // Declared 4, 4, 0; read 3, 3, 0.
    let differ: Vec<_> = f
        .warnings
        .iter()
        .filter_map(|w| match w {
            LvmWarning::SamplesDiffer { channel, read, .. } => Some((channel.as_str(), *read)),
            _ => None,
        })
        .collect();
    assert_eq!(differ, [("a", 3), ("b", 3)]);
}

#[test]
fn truncated_header_is_a_clear_error() {
    let e = lvm::read_all(&data("truncated_header.lvm")).unwrap_err();
    let m = e.to_string();
    assert!(matches!(e, LvmError::Bad { line: 17, .. }), "{m}");
    assert!(m.contains("truncated_header.lvm") && m.contains("segment header that begins at line 14"), "{m}");
    assert!(m.contains("truncated"), "{m}");
}

#[test]
fn truncated_last_row_is_left_out_and_reported() {
    let f = lvm::read_all(&data("truncated_row.lvm")).unwrap();
    assert_eq!(values(&f, 0, 0), some(&[1.5, 3.5]));
    assert_eq!(values(&f, 0, 1), some(&[2.5, 4.5]));
    assert!(f.warnings.contains(&LvmWarning::PartialLastLine { line: 22, bytes: 15 }), "{:?}", f.warnings);
}

#[test]
fn a_file_that_is_not_lvm_is_refused_at_line_1() {
    let e = lvm::read_all(&data("not_lvm.csv")).unwrap_err().to_string();
    assert!(e.contains("not_lvm.csv: line 1") && e.contains("not a LabVIEW Measurement"), "{e}");
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty.lvm");
    std::fs::write(&empty, "").unwrap();
    let e = lvm::read_all(&empty).unwrap_err().to_string();
    assert!(e.contains("line 1") && e.contains("empty"), "{e}");
    let e = lvm::read_all(&dir.path().join("absent.lvm")).unwrap_err().to_string();
    assert!(e.contains("absent.lvm"), "{e}");
}

#[test]
fn malformed_fields_name_line_and_column() {
    let e = lvm::read_all(&data("bad_number.lvm")).unwrap_err().to_string();
    assert!(e.contains("line 20") && e.contains("channel `A`") && e.contains("`1.o`"), "{e}");

    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(data("multi_x.lvm")).unwrap();
    let cases = [
        (base.replace("X_Columns\tMulti", "X_Columns\tTwo"), "line 7", "`X_Columns` is `Two`"),
        (base.replace("Decimal_Separator\t.", "Decimal_Separator\t;"), "line 5", "`Decimal_Separator`"),
        (base.replace("Separator\tTab", "Separator\tComma"), "line 4", "`Separator`"),
        (base.replace("Channels\t2", "Channels\ttwo"), "line 14", "`Channels` is `two`"),
        (base.replace("Delta_X\t0.500000", "Delta_X\t0,5"), "line 21", "`Delta_X` of channel 0"),
        (base.replace("Samples\t3\t\t3", "Samples\t3\t\tmany"), "line 15", "`Samples` of channel 1"),
        (base.replace("Channels\t2\t\t\t\n", ""), "", "no `Channels` line"),
        (base.replace("1.500000\t0.2", "1.500000\tx"), "line 25", "channel `Voltage`"),
        (base.replace("2.000000\t0.3", "zz\t0.3"), "line 26", "column 1"),
        (base.lines().take(5).collect::<Vec<_>>().join("\n") + "\n", "line 5", "no `***End_of_Header***`"),
        (base + "***Start_Special***\nnever closed\n", "line 27", "never closed"),
    ];
    for (i, (text, line, want)) in cases.iter().enumerate() {
        let p = dir.path().join(format!("case{i}.lvm"));
        std::fs::write(&p, text).unwrap();
        let e = lvm::read_all(&p).unwrap_err().to_string();
        assert!(e.contains(&format!("case{i}.lvm")) && e.contains(line) && e.contains(want), "case {i}: {e}");
    }
}

#[test]
fn latin1_channel_names() {
    let f = lvm::read_all(&data("latin1.lvm")).unwrap();
    let s = &f.segments[0];
    assert_eq!(s.channels[0].header.name, "Températur (°C)");
    assert_eq!(s.channels[1].header.name, "Druck Ü");
    assert_eq!(s.channels[0].header.unit.as_deref(), Some("°C"));
    assert_eq!(s.comments[0].as_deref(), Some("grüß"));
    assert_eq!(values(&f, 0, 1), some(&[101325.0, 101320.0]));
    assert!(matches!(f.warnings[0], LvmWarning::Latin1 { line: 16 }), "{:?}", f.warnings);
}

#[test]
fn several_segments_special_blocks_and_a_headerless_continuation() {
    let f = lvm::read_all(&data("segments.lvm")).unwrap();
    assert_eq!(f.segments.len(), 3);
    assert_eq!(values(&f, 0, 0), some(&[1.0, 1.1, 1.2]));
    assert_eq!(values(&f, 1, 0), some(&[2.0, 2.1]));
    assert_eq!(values(&f, 2, 0), some(&[2.2, 2.3]));
    assert_eq!(f.segments[1].header.channels[0].time.as_deref(), Some("10:02:01.5"));
    assert_eq!(f.segments[1].comments[0].as_deref(), Some("step"));
    let third = &f.segments[2].header;
    assert!(third.inherited && third.row_offset == 2 && third.channels[0].name == "q");
    assert!(f.warnings.contains(&LvmWarning::SpecialBlock { line: 27, lines: 1 }), "{:?}", f.warnings);
}

#[test]
fn comma_separator() {
    let f = lvm::read_all(&data("comma_separator.lvm")).unwrap();
    assert_eq!(f.header.separator, ',');
    assert_eq!(f.segments[0].channels[0].header.name, "Force");
    assert_eq!(values(&f, 0, 0), some(&[1.25, -1.25]));
    assert_eq!(f.segments[0].comments[0].as_deref(), Some("hello"));
}

#[test]
fn channels_json_prints_null_for_empty_fields() {
    let out = support::cli::cmd()
        .args(["import", "lvm"])
        .arg(data("empty_fields.lvm"))
        .arg("--channels-json")
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let ch = &j["segments"][0]["channels"];
    assert_eq!(ch[1]["name"], "b");
    assert_eq!(ch[1]["unit"], "N");
    assert_eq!(ch[1]["x0"], 0.0);
    assert_eq!(ch[1]["dx"], 0.1);
    assert_eq!(ch[1]["samples"], 4);
    assert_eq!(ch[1]["values"], serde_json::json!([10.0, null, 30.0, 40.0]));
    assert_eq!(ch[2]["dx"], serde_json::Value::Null);

    let out = support::cli::cmd()
        .args(["import", "lvm"])
        .arg(data("not_lvm.csv"))
        .arg("--channels-json")
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a LabVIEW Measurement"));
}

// ---------------------------------------------------------------- import

/// A synthetic LabVIEW recording of a run: wind off, three steady q holds
/// with transitions, wind off. A sphere of known drag coefficient on the
/// sting: Fy (along the stream) = C_D q S; a small side force and pitching
/// moment proportional to q; a deterministic wiggle as noise. Written as
/// the thesis's VI would: lbf, lbf·in, psf, °F, 6 decimals, tab separated.
struct Synthetic {
    loadcell: String,
    tunnel: String,
}

const LC_HZ: f64 = 200.0;
const TUN_HZ: f64 = 50.0;
const CD: f64 = 0.47;
const S_FT2: f64 = std::f64::consts::PI * 0.125 * 0.125; // d = 3 in

/// q (psf) at time t (s) of a 76 s run: 10 s off, holds of 2, 4, 6 psf for
/// 16 s each after 2 s ramps, ramp down, 10 s off.
fn q_psf(t: f64) -> f64 {
    let holds = [2.0, 4.0, 6.0];
    let mut q0 = 0.0;
    let mut t0 = 10.0;
    for q in holds {
        if t < t0 {
            return q0;
        }
        if t < t0 + 2.0 {
            return q0 + (q - q0) * (t - t0) / 2.0;
        }
        q0 = q;
        t0 += 18.0;
    }
    if t < t0 {
        q0
    } else if t < t0 + 2.0 {
        q0 * (1.0 - (t - t0) / 2.0)
    } else {
        0.0
    }
}

const RUN_S: f64 = 76.0;

fn header(date_time: (&str, &str), channels: &[(&str, &str)], dx: f64) -> String {
    let n = channels.len();
    let row = |tag: &str, v: &str| {
        let mut s = tag.to_owned();
        for _ in 0..n {
            s.push('\t');
            s.push_str(v);
        }
        s + "\t\n"
    };
    let mut s = format!(
        "LabVIEW Measurement\t\nWriter_Version\t2\nReader_Version\t2\nSeparator\tTab\nDecimal_Separator\t.\n\
         Multi_Headings\tYes\nX_Columns\tNo\nTime_Pref\tRelative\nOperator\tShah\nDate\t{}\nTime\t{}\n\
         ***End_of_Header***\t\n\t\nChannels\t{n}{}\n",
        date_time.0,
        date_time.1,
        "\t".repeat(n)
    );
    s += &row("Samples", &format!("{}", (RUN_S / dx).round()));
    s += &row("Date", date_time.0);
    s += &row("Time", date_time.1);
    s += "Y_Unit_Label";
    for (_, u) in channels {
        s += "\t";
        s += u;
    }
    s += "\t\n";
    s += &row("X_Dimension", "Time");
    s += &row("X0", "0.0000000000000000E+0");
    s += &row("Delta_X", &format!("{dx:.6E}"));
    s += &format!("***End_of_Header***{}\nX_Value", "\t".repeat(n + 1));
    for (name, _) in channels {
        s += "\t";
        s += name;
    }
    s + "\tComment\n"
}

fn synthetic() -> Synthetic {
    let wiggle = |i: usize, k: f64| 0.002 * ((i as f64) * 0.37 * k).sin();
    let mut lc = header(
        ("2019/03/14", "10:02:00.25"),
        &[("Fx", "lbf"), ("Fy", "lbf"), ("Fz", "lbf"), ("Tx", "lbf-in"), ("Ty", "lbf-in"), ("Tz", "lbf-in")],
        1.0 / LC_HZ,
    );
    let n = (RUN_S * LC_HZ) as usize;
    for i in 0..n {
        let q = q_psf(i as f64 / LC_HZ);
        let fy = CD * q * S_FT2;
        let v = [0.01 * q, fy, -0.02 * q, 0.05 * q, 0.0, -0.01 * q];
        lc += "";
        for (k, x) in v.iter().enumerate() {
            lc += &format!("\t{:.6}", x + wiggle(i, k as f64 + 1.0));
        }
        if i == (12.0 * LC_HZ) as usize {
            lc += "\tfirst hold";
        }
        lc += "\n";
    }
    let mut tu = header(
        ("2019/03/14", "10:02:00.25"),
        &[("q", "psf"), ("T", "deg F"), ("rho", "kg/m^3")],
        1.0 / TUN_HZ,
    );
    let n = (RUN_S * TUN_HZ) as usize;
    for i in 0..n {
        let q = q_psf(i as f64 / TUN_HZ);
        let t_f = 72.0 + 0.5 * (i as f64 / n as f64);
        let rho = 101_325.0 / (287.05 * units::degf_to_k(t_f));
        tu += &format!("\t{:.6}\t{:.6}\t{:.6}\n", q + 0.1 * wiggle(i, 1.0), t_f, rho);
    }
    Synthetic { loadcell: lc, tunnel: tu }
}

/// The values of an LVM channel as written in the text (what an import must reproduce).
fn lvm_column(text: &str, col: usize) -> Vec<f64> {
    text.lines()
        .skip_while(|l| !l.starts_with("X_Value"))
        .skip(1)
        .map(|l| l.split('\t').nth(col).unwrap().parse::<f64>().unwrap())
        .collect()
}

const LC_MAP: &str = "fx_lbf=Fx,fy_lbf=Fy,fz_lbf=Fz,tx_lbfin=Tx,ty_lbfin=Ty,tz_lbfin=Tz";
const TUN_MAP: &str = "q_psf=q,t_f=T,rho_kgm3=rho";

#[test]
fn imported_run_reads_back_exactly() {
    let syn = synthetic();
    let dir = tempfile::tempdir().unwrap();
    let (lc_path, tu_path) = (dir.path().join("forces.lvm"), dir.path().join("tunnel.lvm"));
    std::fs::write(&lc_path, &syn.loadcell).unwrap();
    std::fs::write(&tu_path, &syn.tunnel).unwrap();
    let run = dir.path().join("campaign").join("sphere-a0");

    let mut opts = ImportOptions::new(Stream::Loadcell, parse_map(LC_MAP).unwrap());
    opts.meta.model = Some("sphere".into());
    opts.meta.diameter_m = Some(units::in_to_m(3.0));
    opts.utc_offset_h = -4.0;
    let s = lvm::import_lvm(&lc_path, &run, &opts).unwrap();
    assert_eq!(s.samples, (RUN_S * LC_HZ) as u64);
    assert!((s.rate_hz - LC_HZ).abs() < 1e-9, "{}", s.rate_hz);
    assert_eq!(s.started_at, "2019-03-14T14:02:00.250000Z");
    assert_eq!(s.marks, 1);
    assert!(!run.join("tunnel.csv").exists(), "the tunnel is not imported yet");

    let s2 =
        lvm::import_lvm(&tu_path, &run, &ImportOptions::new(Stream::Tunnel, parse_map(TUN_MAP).unwrap()))
            .unwrap_err();
    // Without the same UTC offset the tunnel file "starts" 4 h before the run.
    assert!(s2.to_string().contains("before the run's started_at"), "{s2}");
    let mut topts = ImportOptions::new(Stream::Tunnel, parse_map(TUN_MAP).unwrap());
    topts.utc_offset_h = -4.0;
    let s2 = lvm::import_lvm(&tu_path, &run, &topts).unwrap();
    assert_eq!(s2.samples, (RUN_S * TUN_HZ) as u64);
    assert_eq!(s2.offset_s, 0.0);
    assert!(!run.join(".lvm-import.tmp").exists());

    // run.toml: the load-cell import's keys kept, both rates set.
    let meta = RunMeta::load(&run).unwrap();
    assert_eq!(
        (meta.run_id.as_str(), meta.kind, meta.model.as_str()),
        ("sphere-a0", RunKind::Model, "sphere")
    );
    assert_eq!(meta.diameter_m, Some(units::in_to_m(3.0)));
    assert!((meta.loadcell_rate_hz - LC_HZ).abs() < 1e-9 && (meta.tunnel_rate_hz - TUN_HZ).abs() < 1e-9);
    assert_eq!(meta.extra["lvm_loadcell"].as_str(), Some("forces.lvm"));
    assert_eq!(meta.extra["lvm_tunnel"].as_str(), Some("tunnel.lvm"));

    // loadcell.csv: every sample as written in the LVM, in SI.
    let cols: Vec<Vec<f64>> = (1..=6).map(|c| lvm_column(&syn.loadcell, c)).collect();
    let mut r = LoadcellReader::open(&run.join("loadcell.csv")).unwrap();
    let mut i = 0usize;
    while let Some(smp) = r.next_sample().unwrap() {
        assert_eq!(smp.seq, i as u64);
        assert!((smp.t_s - i as f64 / LC_HZ).abs() < 1e-6, "t_s {} at {i}", smp.t_s);
        for k in 0..6 {
            let want = if k < 3 { units::lbf_to_n(cols[k][i]) } else { units::lbfin_to_nm(cols[k][i]) };
            // Written to 1e-7 lbf and 1e-6 lbf·in.
            let tol = if k < 3 { units::lbf_to_n(0.51e-7) } else { units::lbfin_to_nm(0.51e-6) };
            assert!(
                abs_diff_eq!(smp.ft[k], want, epsilon = tol),
                "sample {i} axis {k}: {} vs {want}",
                smp.ft[k]
            );
        }
        i += 1;
    }
    assert_eq!(i, cols[0].len());
    assert!(r.warnings().is_empty());
    // The physics survived: the mean drag of the 4 psf hold is C_D q S.
    let fy: Vec<f64> = cols[1][(30.0 * LC_HZ) as usize..(44.0 * LC_HZ) as usize].to_vec();
    let mean = fy.iter().sum::<f64>() / fy.len() as f64;
    assert!((mean - CD * 4.0 * S_FT2).abs() < 1e-4, "{mean}");

    // tunnel.csv.
    let (q, tf, rho) = (lvm_column(&syn.tunnel, 1), lvm_column(&syn.tunnel, 2), lvm_column(&syn.tunnel, 3));
    let mut r = TunnelReader::open(&run.join("tunnel.csv")).unwrap();
    let mut i = 0usize;
    while let Some(smp) = r.next_sample().unwrap() {
        assert_eq!(smp.seq, Some(i as u64));
        assert!((smp.t_s - i as f64 / TUN_HZ).abs() < 1e-6);
        // Written to 0.1 mPa, 0.1 mK, 1 µg/m³, 10 µm/s.
        assert!(abs_diff_eq!(smp.q_pa, units::psf_to_pa(q[i]), epsilon = 0.51e-4), "{i}");
        assert!(abs_diff_eq!(smp.t_k, units::degf_to_k(tf[i]), epsilon = 0.51e-4), "{i}");
        assert!(abs_diff_eq!(smp.rho_kgm3, rho[i], epsilon = 0.51e-6), "{i}");
        // v was written from the unrounded q and ρ: allow their rounding too.
        let v = wtdaq::air::speed_from_q(smp.q_pa, smp.rho_kgm3);
        // |√(2(q+δ)/ρ) − √(2q/ρ)| ≤ √(2δ/ρ) for the 0.051 mPa rounding δ of q.
        let dv = 0.51e-5 + (2.0 * 0.51e-4 / smp.rho_kgm3).sqrt() + 1e-6 * v;
        assert!(abs_diff_eq!(smp.v_ms, v, epsilon = dv), "{i}: {} vs {v}", smp.v_ms);
        i += 1;
    }
    assert_eq!(i, q.len());

    // events.csv: start, the comment mark, stop.
    let (ev, _) = read_events(&run.join("events.csv")).unwrap();
    let kinds: Vec<_> = ev.iter().map(|e| e.kind.as_str()).collect();
    assert_eq!(kinds, ["start", "mark", "stop"]);
    assert!((ev[1].t_s - 12.0).abs() < 1e-6 && ev[1].detail.contains("first hold"));

    // The imported run reduces like a recorded one: three points at 2, 4, 6 psf with C_D as built in.
    let res = wtdaq::reduce::reduce_campaign(&dir.path().join("campaign"), &Default::default()).unwrap();
    assert_eq!(res.points.len(), 3, "{:?}", res.warnings);
    for (p, q) in res.points.iter().zip([2.0, 4.0, 6.0]) {
        assert!((units::pa_to_psf(p.q_pa) - q).abs() < 0.01, "q {} psf", units::pa_to_psf(p.q_pa));
        assert!((p.cd - CD).abs() < 0.005, "C_D {} at {q} psf", p.cd);
        assert!(p.drift_corrected);
    }

    // Re-importing the load cell is refused, changing nothing; with `replace` it replaces only its stream.
    let before = std::fs::read(run.join("tunnel.csv")).unwrap();
    let lc_before = std::fs::read(run.join("loadcell.csv")).unwrap();
    let e = lvm::import_lvm(&lc_path, &run, &opts).unwrap_err().to_string();
    assert!(e.contains("loadcell.csv already exists") && e.contains("--force"), "{e}");
    assert_eq!(std::fs::read(run.join("loadcell.csv")).unwrap(), lc_before);
    opts.replace = true;
    lvm::import_lvm(&lc_path, &run, &opts).unwrap();
    assert_eq!(std::fs::read(run.join("tunnel.csv")).unwrap(), before);
    assert_eq!(read_events(&run.join("events.csv")).unwrap().0.len(), 3, "events are merged, not repeated");
}

#[test]
fn import_through_the_command_line_with_a_run_toml() {
    let syn = synthetic();
    let dir = tempfile::tempdir().unwrap();
    let tu = dir.path().join("tunnel.lvm");
    std::fs::write(&tu, &syn.tunnel).unwrap();
    let toml = dir.path().join("meta.toml");
    std::fs::write(
        &toml,
        "kind = \"tare\"\nmodel = \"sting\"\nalpha_deg = 10.0\nbeta_deg = 0.0\noperator = \"Shah\"\n",
    )
    .unwrap();
    let run = dir.path().join("sting-a10");
    let out = support::cli::cmd()
        .args(["import", "lvm"])
        .arg(&tu)
        .arg("--out")
        .arg(&run)
        .args(["--stream", "tunnel", "--map", TUN_MAP, "--run-toml"])
        .arg(&toml)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("3800 samples"));
    let meta = RunMeta::load(&run).unwrap();
    assert_eq!((meta.kind, meta.model.as_str(), meta.alpha_deg), (RunKind::Tare, "sting", 10.0));
    assert_eq!(meta.extra["operator"].as_str(), Some("Shah"));
    assert_eq!(meta.started_at, "2019-03-14T10:02:00.250000Z");
    assert!((meta.tunnel_rate_hz - TUN_HZ).abs() < 1e-9);

    // The load cell into the same run, with the same --run-toml: the tunnel's rate is kept.
    let lc = dir.path().join("forces.lvm");
    std::fs::write(&lc, &syn.loadcell).unwrap();
    let out = support::cli::cmd()
        .args(["import", "lvm"])
        .arg(&lc)
        .arg("--out")
        .arg(&run)
        .args(["--stream", "loadcell", "--map", LC_MAP, "--run-toml"])
        .arg(&toml)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let meta = RunMeta::load(&run).unwrap();
    assert!((meta.tunnel_rate_hz - TUN_HZ).abs() < 1e-9 && (meta.loadcell_rate_hz - LC_HZ).abs() < 1e-9);
    assert_eq!((meta.kind, meta.extra["lvm_tunnel"].as_str()), (RunKind::Tare, Some("tunnel.lvm")));
    assert_eq!(TunnelReader::open(&run.join("tunnel.csv")).unwrap().count(), 3800);

    // Usage errors are clear.
    for (args, want) in [
        (vec!["--stream", "tunnel", "--map", "q_psf=q,t_f=T"], "rho_kgm3"),
        (vec!["--stream", "tunnel", "--map", "q_psf=q,t_f=T,rho_kgm3=density"], "no channel `density`"),
        (vec!["--stream", "loadcell", "--map", "fx_kg=q"], "`fx_kg` is not a load-cell column"),
        (vec!["--stream", "tunnel"], "--map"),
    ] {
        let out = support::cli::cmd()
            .args(["import", "lvm"])
            .arg(&tu)
            .arg("--out")
            .arg(dir.path().join("x"))
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(want), "{args:?}: {err}");
    }
}

#[test]
fn empty_field_in_a_mapped_channel_names_line_and_channel() {
    let dir = tempfile::tempdir().unwrap();
    let mut opts = ImportOptions::new(Stream::Tunnel, parse_map("q_psf=a,t_c=b,rho_kgm3=#0").unwrap());
    let e =
        lvm::import_lvm(&data("empty_fields.lvm"), &dir.path().join("r1"), &opts).unwrap_err().to_string();
    assert!(
        e.contains("empty_fields.lvm: line 23") && e.contains("channel `b` (column t_c) is empty"),
        "{e}"
    );
    assert!(!dir.path().join("r1").exists(), "nothing half-written is left");
    // Only mapped channels matter: channel `a` alone reads until its own gap.
    opts.map = parse_map("q_psf=a,t_c=a,rho_kgm3=a").unwrap();
    let e =
        lvm::import_lvm(&data("empty_fields.lvm"), &dir.path().join("r1"), &opts).unwrap_err().to_string();
    assert!(e.contains("line 25") && e.contains("channel `a` (column q_psf) is empty"), "{e}");
}

#[test]
fn segments_are_joined_by_their_times() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("r2");
    let opts = ImportOptions::new(Stream::Tunnel, parse_map("q_psf=q,t_c=#0,rho_kgm3=q").unwrap());
    let s = lvm::import_lvm(&data("segments.lvm"), &run, &opts).unwrap();
    assert_eq!((s.samples, s.segments), (7, 3));
    // q is labelled psf and also mapped (oddly) to t_c: said, not refused.
    let labelled = s.warnings.iter().find(|w| {
        matches!(w, ImportWarning::UnitLabel { segment: 0, channel, label, label_unit: "psf", column, .. }
            if channel == "q" && label == "psf" && column == "t_c")
    });
    let labelled = labelled.unwrap_or_else(|| panic!("{:?}", s.warnings));
    assert!(
        labelled
            .to_string()
            .ends_with("segments.lvm: segment 0: channel `q` is labelled `psf` (psf) but is mapped to t_c"),
        "{labelled}"
    );
    // The reader's own warning (the special block) comes first, naming the file.
    assert!(
        matches!(&s.warnings[0], ImportWarning::Reader { warning: LvmWarning::SpecialBlock { line: 27, lines: 1 }, file }
            if file.ends_with("segments.lvm")),
        "{:?}",
        s.warnings
    );
    let got: Vec<(f64, f64)> = TunnelReader::open(&run.join("tunnel.csv"))
        .unwrap()
        .map(|r| r.unwrap())
        .map(|t| (t.t_s, units::pa_to_psf(t.q_pa)))
        .collect();
    // Segment 1 restarts X at 0 but its Time is 1 s later; the continuation goes on from it.
    let want = [(0.0, 1.0), (0.1, 1.1), (0.2, 1.2), (1.0, 2.0), (1.1, 2.1), (1.2, 2.2), (1.3, 2.3)];
    for ((t, q), (wt, wq)) in got.iter().zip(want) {
        assert!((t - wt).abs() < 1e-6 && (q - wq).abs() < 1.1e-6, "{got:?}");
    }
    let mut one = opts.clone();
    one.segment = Some(1);
    let s = lvm::import_lvm(&data("segments.lvm"), &dir.path().join("r3"), &one).unwrap();
    assert_eq!((s.samples, s.t_last_s), (2, 0.1));
    one.segment = Some(7);
    let e = lvm::import_lvm(&data("segments.lvm"), &dir.path().join("r4"), &one).unwrap_err();
    assert!(e.to_string().contains("no segment 7; the file has 3"), "{e}");
}

#[test]
fn x_column_times_and_comment_marks_from_the_fixture() {
    // with_comments.lvm: irregular X column; map its channels as a (strange) tunnel.
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("r5");
    let map = "q_pa=Pressão ABS. (MPa),t_c=Temperatura (°C),rho_kgm3=#0";
    let opts = ImportOptions::new(Stream::Tunnel, parse_map(map).unwrap());
    let s = lvm::import_lvm(&fixture("with_comments.lvm"), &run, &opts).unwrap();
    assert_eq!(s.marks, 3, "LOST, OK, LOST: a mark each time the comment changes");
    let t: Vec<f64> = TunnelReader::open(&run.join("tunnel.csv")).unwrap().map(|r| r.unwrap().t_s).collect();
    assert_eq!(t, [0.0, 0.328878, 1.208397, 1.533401, 1.927769, 2.844771, 3.834297, 7.961557, 9.723275]);
    assert_eq!(s.started_at, "2020-08-07T09:47:02.101084Z");
}

#[test]
fn parse_map_keeps_commas_inside_names() {
    assert_eq!(
        parse_map("fx_n=Force, X,fy_n=#1").unwrap(),
        [("fx_n".to_owned(), "Force, X".to_owned()), ("fy_n".to_owned(), "#1".to_owned())]
    );
    assert!(parse_map("Fx").is_err());
    assert!(parse_map("fx_n=").is_err());
}

/// Read everything from memory: rows read, or the error.
fn read_mem(bytes: &[u8]) -> Result<u64, LvmError> {
    let mut r = LvmReader::new(bytes, "cut.lvm")?;
    let mut rows = 0;
    while r.next_segment()?.is_some() {
        while r.next_row()?.is_some() {
            rows += 1;
        }
    }
    Ok(rows)
}

#[test]
fn never_panics_on_cut_or_corrupted_files() {
    let files =
        [fixture("with_comments.lvm"), fixture("short.lvm"), data("multi_x.lvm"), data("segments.lvm")];
    for f in &files {
        let bytes = std::fs::read(f).unwrap();
        let whole = read_mem(&bytes).unwrap();
        for cut in 0..bytes.len() {
            // A located error, or fewer rows: never a panic, never more rows.
            match read_mem(&bytes[..cut]) {
                Ok(rows) => assert!(rows <= whole),
                Err(e) => {
                    assert!(e.to_string().contains("cut.lvm: line "), "{}: cut at {cut}: {e}", f.display())
                }
            }
        }
        // Every third byte replaced in turn by a tab, a comma, a letter, a NUL and 0xFF.
        for (k, bad) in [b'\t', b',', b'x', 0u8, 0xff].iter().enumerate() {
            for at in (k..bytes.len()).step_by(3) {
                let mut b = bytes.clone();
                b[at] = *bad;
                let _ = read_mem(&b);
            }
        }
    }
}

#[test]
fn a_later_starting_stream_is_shifted_onto_the_runs_clock() {
    let syn = synthetic();
    let dir = tempfile::tempdir().unwrap();
    let (lc, tu) = (dir.path().join("f.lvm"), dir.path().join("t.lvm"));
    std::fs::write(&lc, &syn.loadcell).unwrap();
    // The tunnel VI started 2.5 s after the load-cell VI.
    std::fs::write(&tu, syn.tunnel.replace("10:02:00.25", "10:02:02.75")).unwrap();
    let run = dir.path().join("r");
    lvm::import_lvm(&lc, &run, &ImportOptions::new(Stream::Loadcell, parse_map(LC_MAP).unwrap())).unwrap();
    let s =
        lvm::import_lvm(&tu, &run, &ImportOptions::new(Stream::Tunnel, parse_map(TUN_MAP).unwrap())).unwrap();
    assert!((s.offset_s - 2.5).abs() < 1e-6, "{}", s.offset_s);
    let first = TunnelReader::open(&run.join("tunnel.csv")).unwrap().next().unwrap().unwrap();
    assert!((first.t_s - 2.5).abs() < 1e-6, "{}", first.t_s);
    assert_eq!(RunMeta::load(&run).unwrap().started_at, "2019-03-14T10:02:00.250000Z");
    // Without alignment each stream starts at 0.
    let mut o = ImportOptions::new(Stream::Tunnel, parse_map(TUN_MAP).unwrap());
    o.align = false;
    o.replace = true;
    assert_eq!(lvm::import_lvm(&tu, &run, &o).unwrap().offset_s, 0.0);
}
