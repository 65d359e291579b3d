//! The TDMS reader against the reference reader, and against hostile files.
//!
//! Cross-check: every `tests/data/tdms/*.tdms` has beside it what npTDMS
//! (the reference implementation) reads from it, `*.expected.json`, written
//! by `tests/data/tdms/make_fixtures.py`. wtdaq's reader must give the same
//! properties (file, group, channel), the same channels with the same
//! number of values, and the same values (scaled DAQmx data included). Set
//! `WTDAQ_TDMS_EXTERNAL=DIR` to check more files the same way (e.g. real
//! LabVIEW files that may not be redistributed: run
//! `make_fixtures.py --expect DIR` on them first).
//!
//! Hostile input: every fixture cut short at every byte, bytes flipped,
//! bad tags, absurd length fields, arbitrary bytes (proptest). Nothing
//! panics, nothing allocates what a length field claims, errors name the
//! segment and the byte offset, and a file cut short reads what is whole.

use std::path::{Path, PathBuf};

use proptest::prelude::*;
use serde_json::Value as J;
use wtdaq::import::tdms::{DataType, Problem, TdmsError, TdmsFile, Value};

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tdms")
}

fn fixture(name: &str) -> PathBuf {
    data_dir().join(name)
}

fn close(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-300) || (a - b).abs() < 1e-12
}

/// A property value against npTDMS's JSON of it.
fn same_value(got: &Value, want: &J) -> bool {
    match (got, want) {
        (Value::Timestamp(t), J::Object(o)) => {
            o.get("unix_s").and_then(J::as_f64).is_some_and(|w| (t.unix_seconds() - w).abs() < 1e-6)
        }
        (Value::String(s), J::String(w)) => s == w,
        (Value::Bool(b), J::Bool(w)) => b == w,
        (Value::Int(i), J::Number(w)) => w.as_i64() == Some(*i),
        (Value::UInt(u), J::Number(w)) => w.as_u64() == Some(*u),
        (Value::Float(f), J::Number(w)) => close(*f, w.as_f64().unwrap_or(f64::NAN)),
        (Value::Float(f), J::Null) => f.is_nan(),
        _ => false,
    }
}

fn check_props(what: &str, got: &[(String, Value)], want: &J) {
    let want = want.as_object().unwrap_or_else(|| panic!("{what}: properties not an object"));
    assert_eq!(got.len(), want.len(), "{what}: property count; got {got:?}");
    for (name, value) in got {
        let w = want.get(name).unwrap_or_else(|| panic!("{what}: npTDMS has no property {name}"));
        assert!(same_value(value, w), "{what}: property {name}: {value:?} vs npTDMS {w}");
    }
}

fn all_values(file: &TdmsFile, group: &str, name: &str) -> Vec<Value> {
    let id = file.find(group, name).unwrap();
    let mut r = file.read_values(id, 7).unwrap();
    let mut all = Vec::new();
    let mut chunk = Vec::new();
    while r.next_chunk(&mut chunk).unwrap() > 0 {
        assert!(chunk.len() <= 7);
        all.append(&mut chunk);
    }
    all
}

/// One file against its `*.expected.json`.
fn cross_check(path: &Path) {
    let want: J =
        serde_json::from_str(&std::fs::read_to_string(path.with_extension("expected.json")).unwrap())
            .unwrap();
    let file = TdmsFile::open(path).unwrap_or_else(|e| panic!("{e}"));
    let what = path.display().to_string();
    check_props(&format!("{what}: file"), file.properties(), &want["properties"]);
    let groups = want["groups"].as_array().unwrap();
    assert_eq!(file.groups().len(), groups.len(), "{what}: groups");
    for (g, w) in file.groups().iter().zip(groups) {
        assert_eq!(g.name, w["name"], "{what}: group order");
        check_props(&format!("{what}: group {}", g.name), &g.properties, &w["properties"]);
    }
    let chans = want["channels"].as_array().unwrap();
    assert_eq!(file.channels().len(), chans.len(), "{what}: channels");
    for w in chans {
        let (g, n) = (w["group"].as_str().unwrap(), w["name"].as_str().unwrap());
        let ch = file.channel(file.find(g, n).unwrap());
        let label = format!("{what}: {g}/{n}");
        check_props(&label, &ch.properties, &w["properties"]);
        let values = all_values(&file, g, n);
        let wv = w["values"].as_array().unwrap();
        assert_eq!(ch.len, w["len"].as_u64().unwrap(), "{label}: len");
        assert_eq!(values.len(), wv.len(), "{label}: number of values read");
        for (i, (v, x)) in values.iter().zip(wv).enumerate() {
            let ok = match (v, x) {
                (Value::Float(f), J::Bool(b)) => *f == f64::from(u8::from(*b)),
                (Value::Bool(f), J::Number(b)) => b.as_u64() == Some(u64::from(*f)),
                (Value::Float(f), J::Number(b)) => close(*f, b.as_f64().unwrap()),
                _ => same_value(v, x),
            };
            assert!(ok, "{label}[{i}]: {v:?} vs npTDMS {x}");
        }
        // Numbers read the same through the f64 path, in lockstep chunks.
        if ch.data_type.is_real() {
            let id = file.find(g, n).unwrap();
            let mut r = file.read_f64(&[id, id], 5).unwrap();
            let mut cols = vec![Vec::new(), Vec::new()];
            let mut seen = 0usize;
            while r.next_chunk(&mut cols).unwrap() > 0 {
                assert_eq!(cols[0], cols[1]);
                seen += cols[0].len();
            }
            assert_eq!(seen, wv.len(), "{label}: f64 path");
        }
    }
}

#[test]
fn every_fixture_reads_as_nptdms_reads_it() {
    let mut n = 0;
    for e in std::fs::read_dir(data_dir()).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "tdms") {
            cross_check(&p);
            n += 1;
        }
    }
    assert!(n >= 6, "fixtures missing: {n}");
}

#[test]
fn external_files_read_as_nptdms_reads_them() {
    let Ok(dir) = std::env::var("WTDAQ_TDMS_EXTERNAL") else { return };
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "tdms") && p.with_extension("expected.json").exists() {
            cross_check(&p);
        }
    }
}

#[test]
fn channel_list_has_types_units_and_timing() {
    let f = TdmsFile::open(&fixture("basic.tdms")).unwrap();
    let fx = f.channel(f.find("Measured", "fx").unwrap());
    assert_eq!(fx.data_type, DataType::F64);
    assert_eq!(fx.len, 75);
    assert_eq!(fx.unit.as_deref(), Some("N"));
    let t = fx.timing.unwrap();
    assert_eq!(t.increment_s, 1e-4);
    assert!((t.start.unwrap().unix_seconds() - 1_709_634_030.25).abs() < 1e-6);
    assert_eq!(f.channel(f.find("Notes", "text").unwrap()).data_type, DataType::String);
    assert_eq!(f.channel(f.find("Measured", "when").unwrap()).data_type, DataType::Timestamp);
    assert!(f.warnings().is_empty(), "{:?}", f.warnings());
    // Strings are not numbers; a missing channel lists what there is.
    let text = f.find("Notes", "text").unwrap();
    assert!(matches!(f.read_f64(&[text], 10), Err(TdmsError::WrongType { .. })));
    let e = f.find("Measured", "nope").unwrap_err().to_string();
    assert!(e.contains("Measured/fx") && e.contains("basic.tdms"), "{e}");
}

#[test]
fn daqmx_is_scaled_to_units_and_digital_lines_are_bits() {
    let f = TdmsFile::open(&fixture("daqmx.tdms")).unwrap();
    let ai0 = f.channel(f.find("Dev1", "ai0").unwrap());
    assert!(ai0.scaled);
    assert_eq!(ai0.data_type, DataType::DaqmxRaw);
    assert_eq!(ai0.unit.as_deref(), Some("V"));
    // Truth from the generator: raw i16 1000·j + k − 3000, volts = raw · 10/32768 + 0.01.
    let id = f.find("Dev1", "ai0").unwrap();
    let mut r = f.read_f64(&[id], 100).unwrap();
    let mut c = vec![Vec::new()];
    r.next_chunk(&mut c).unwrap();
    for (i, v) in c[0].iter().enumerate() {
        let (k, j) = ((i / 4) as f64, (i % 4) as f64);
        assert!((v - ((1000.0 * j + k - 3000.0) * 10.0 / 32768.0 + 0.01)).abs() < 1e-12);
    }
    let d = TdmsFile::open(&fixture("daqmx_digital.tdms")).unwrap();
    let line1 = d.find("Dig", "line1").unwrap();
    let mut r = d.read_f64(&[line1], 100).unwrap();
    let mut c = vec![Vec::new()];
    r.next_chunk(&mut c).unwrap();
    assert_eq!(c[0], vec![0.0, 0.0, 1.0, 1.0, 0.0, 1.0]);
}

#[test]
fn a_crash_cut_file_reads_what_is_whole_and_warns() {
    let f = TdmsFile::open(&fixture("truncated.tdms")).unwrap();
    assert_eq!(f.channel(f.find("Log", "v0").unwrap()).len, 12);
    assert_eq!(f.channel(f.find("Log", "v1").unwrap()).len, 9);
    let w = f.warnings();
    assert_eq!(w.len(), 1, "{w:?}");
    assert_eq!(w[0].segment, Some(2));
    assert!(w[0].to_string().contains("cut short"), "{}", w[0]);
}

fn fixtures() -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(data_dir()).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "tdms") {
            out.push((p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()));
        }
    }
    out.sort();
    out
}

/// Opens and reads every channel; panics are the failure, errors are fine.
fn read_everything(name: &str, bytes: Vec<u8>) -> Result<usize, TdmsError> {
    let f = TdmsFile::from_bytes(name, bytes)?;
    let mut n = 0;
    for (i, ch) in f.channels().iter().enumerate() {
        let id = wtdaq::import::tdms::ChannelId(i);
        let mut r = match f.read_values(id, 64) {
            Ok(r) => r,
            Err(TdmsError::WrongType { .. }) => continue,
            Err(e) => return Err(e),
        };
        let mut v = Vec::new();
        let mut got = 0u64;
        while r.next_chunk(&mut v)? > 0 {
            got += v.len() as u64;
            n += v.len();
        }
        assert!(got <= ch.len, "{name}: {}/{} gave {got} of {}", ch.group, ch.name, ch.len);
    }
    Ok(n)
}

#[test]
fn cut_short_at_every_byte_never_panics_and_names_the_place() {
    for (name, bytes) in fixtures() {
        let whole = read_everything(&name, bytes.clone()).unwrap();
        for cut in 0..bytes.len() {
            match read_everything(&name, bytes[..cut].to_vec()) {
                // What is whole reads: never more than the whole file.
                Ok(n) => assert!(n <= whole, "{name} cut at {cut}: {n} values of {whole}"),
                Err(TdmsError::Format { file, segment, offset, .. }) => {
                    assert_eq!(file, Path::new(&name));
                    assert!(offset <= cut as u64, "{name} cut at {cut}: offset {offset} segment {segment}");
                }
                Err(e) => panic!("{name} cut at {cut}: {e}"),
            }
        }
    }
}

#[test]
fn a_bad_tag_names_the_segment_and_offset() {
    let mut bytes = std::fs::read(fixture("incremental.tdms")).unwrap();
    // The second segment starts after the first: find its tag.
    let second = bytes.windows(4).enumerate().skip(1).find(|(_, w)| w == b"TDSm").unwrap().0;
    bytes[second] = b'X';
    let e = TdmsFile::from_bytes("bad.tdms", bytes).unwrap_err();
    match &e {
        TdmsError::Format { segment: 1, offset, problem: Problem::BadTag { .. }, .. } => {
            assert_eq!(*offset, second as u64)
        }
        other => panic!("{other}"),
    }
    let msg = e.to_string();
    assert!(msg.contains("bad.tdms") && msg.contains("segment 1") && msg.contains("TDSm"), "{msg}");
    let e = TdmsFile::from_bytes("x.tdms", b"PK\x03\x04 not a tdms file at all, but long enough".to_vec())
        .unwrap_err();
    assert!(e.to_string().contains("segment 0 at byte 0"), "{e}");
}

#[test]
fn absurd_sizes_are_refused_without_allocating_them() {
    let base = std::fs::read(fixture("incremental.tdms")).unwrap();
    // The object count (first u32 of the metadata, at 28) set to 4 billion.
    let mut b = base.clone();
    b[28..32].copy_from_slice(&u32::MAX.to_le_bytes());
    let e = TdmsFile::from_bytes("n.tdms", b).unwrap_err();
    assert!(
        matches!(e, TdmsError::Format { problem: Problem::ImplausibleSize { .. }, offset: 28, .. }),
        "{e}"
    );
    // The first object's path length (at 32) set to 4 GB.
    let mut b = base.clone();
    b[32..36].copy_from_slice(&u32::MAX.to_le_bytes());
    let e = TdmsFile::from_bytes("p.tdms", b).unwrap_err();
    assert!(
        matches!(e, TdmsError::Format { problem: Problem::ImplausibleSize { .. }, offset: 32, .. }),
        "{e}"
    );
    // A raw data offset of 2⁶³ (past the next segment): a named contradiction.
    let mut b = base.clone();
    b[20..28].copy_from_slice(&(1u64 << 63).to_le_bytes());
    let e = TdmsFile::from_bytes("o.tdms", b).unwrap_err();
    assert!(matches!(e, TdmsError::Format { problem: Problem::BadOffsets { .. }, .. }), "{e}");
    // A value count of 2⁶⁰ in a raw data index reads, as far as the data goes.
    let mut b = base;
    let at = b.windows(8).position(|w| w == b"/'G'/'a'").unwrap() + 8 + 4 + 8;
    b[at..at + 8].copy_from_slice(&(1u64 << 60).to_le_bytes());
    if let Ok(f) = TdmsFile::from_bytes("c.tdms", b.clone()) {
        assert!(f.channels().iter().all(|c| c.len < 1 << 20));
    }
    let _ = read_everything("c.tdms", b);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn mutated_fixtures_never_panic(pick in 0usize..64, edits in prop::collection::vec((any::<usize>(), any::<u8>()), 1..8)) {
        let all = fixtures();
        let (name, mut bytes) = all[pick % all.len()].clone();
        for (at, v) in edits {
            let i = at % bytes.len();
            bytes[i] = v;
        }
        let _ = read_everything(&name, bytes);
    }

    #[test]
    fn arbitrary_bytes_never_panic(tail in prop::collection::vec(any::<u8>(), 0..400), toc in any::<u32>()) {
        let mut bytes = b"TDSm".to_vec();
        bytes.extend_from_slice(&toc.to_le_bytes());
        bytes.extend_from_slice(&tail);
        let _ = read_everything("arb.tdms", bytes);
    }
}

#[test]
fn many_segments_read_in_linear_time_and_fold() {
    // 20 000 segments of one f64 each, no metadata after the first.
    let first = std::fs::read(fixture("truncated.tdms")).unwrap();
    let one = &first[..first.windows(4).enumerate().skip(1).find(|(_, w)| w == b"TDSm").unwrap().0];
    let second_start = one.len();
    let rest = &first[second_start..];
    let seg2_len = 28 + 64; // the second fixture segment: no metadata, 8 f64
    let mut bytes = one.to_vec();
    for _ in 0..20_000 {
        bytes.extend_from_slice(&rest[..seg2_len]);
    }
    let t = std::time::Instant::now();
    let f = TdmsFile::from_bytes("many.tdms", bytes).unwrap();
    assert_eq!(f.segment_count(), 20_001);
    assert_eq!(f.channel(f.find("Log", "v0").unwrap()).len, 4 * 20_001);
    let n = read_everything("many.tdms", {
        let mut b = one.to_vec();
        for _ in 0..20_000 {
            b.extend_from_slice(&rest[..seg2_len]);
        }
        b
    })
    .unwrap();
    assert_eq!(n, 8 * 20_001);
    assert!(t.elapsed().as_secs() < 20, "{:?}", t.elapsed());
}

#[test]
fn a_daqmx_load_cell_log_imports_as_a_run_stream() {
    use wtdaq::import::tdms::import_tdms;
    use wtdaq::import::{ImportOptions, Stream, parse_map};
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("t1");
    let map = parse_map(
        "fx_n=Load cell/Fx,fy_n=Load cell/Fy,fz_n=Load cell/Fz,tx_nm=Load cell/Tx,ty_nm=Load cell/Ty,tz_nm=Load cell/Tz",
    )
    .unwrap();
    let s = import_tdms(&fixture("loadcell.tdms"), &run, &ImportOptions::new(Stream::Loadcell, map)).unwrap();
    assert_eq!(s.samples, 50);
    let mut r = wtdaq::record::LoadcellReader::open(&run.join("loadcell.csv")).unwrap();
    let mut i = 0usize;
    while let Some(got) = r.next_sample().unwrap() {
        // Truth from the generator: raw i16 i·(k+1) − 40k, scaled by 0.01(k+1) and 0.5k.
        assert!((got.t_s - i as f64 * 0.001).abs() < 1e-9, "{i}: t_s {}", got.t_s);
        for k in 0..6 {
            let raw = (i * (k + 1)) as f64 - 40.0 * k as f64;
            let want = raw * 0.01 * (k + 1) as f64 + 0.5 * k as f64;
            assert!((got.ft[k] - want).abs() < 1e-9, "{i}/{k}: {} vs {want}", got.ft[k]);
        }
        i += 1;
    }
    assert_eq!(i, 50);
}

// ---- `wtdaq import tdms`: the command line over the reader and the adapter ----

/// `wtdaq import tdms ARGS…`: status, stdout, stderr.
fn tdms_cli(args: &[&str]) -> (bool, String, String) {
    let mut all = vec!["import", "tdms"];
    all.extend_from_slice(args);
    let out = crate::support::cli::run(&all);
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

/// A JSON value the command printed against npTDMS's JSON of it
/// (timestamps: ours RFC 3339, npTDMS's `{"unix_s": …}`).
fn same_json(got: &J, want: &J) -> bool {
    match (got, want) {
        (J::String(s), J::Object(o)) => {
            let Some(w) = o.get("unix_s").and_then(J::as_f64) else { return false };
            humantime::parse_rfc3339(s).is_ok_and(|t| {
                let unix = t.duration_since(std::time::UNIX_EPOCH).unwrap().as_secs_f64();
                (unix - w).abs() < 1e-5
            })
        }
        (J::Number(a), J::Number(b)) => match (a.as_i64(), b.as_i64()) {
            (Some(x), Some(y)) => x == y,
            _ => close(a.as_f64().unwrap(), b.as_f64().unwrap()),
        },
        (J::Array(a), J::Array(b)) => a.len() == b.len() && a.iter().zip(b).all(|(x, y)| same_json(x, y)),
        (J::Object(a), J::Object(b)) => {
            a.len() == b.len() && a.iter().all(|(k, v)| b.get(k).is_some_and(|w| same_json(v, w)))
        }
        _ => got == want,
    }
}

#[test]
fn channels_json_prints_what_nptdms_reads() {
    for name in ["loadcell", "basic", "daqmx", "incremental", "interleaved_big_endian"] {
        let path = fixture(&format!("{name}.tdms"));
        let (ok, out, err) = tdms_cli(&[path.to_str().unwrap(), "--channels-json"]);
        assert!(ok, "{name}: {err}");
        let got: J = serde_json::from_str(&out).unwrap_or_else(|e| panic!("{name}: not JSON ({e}): {out}"));
        let want: J =
            serde_json::from_str(&std::fs::read_to_string(path.with_extension("expected.json")).unwrap())
                .unwrap();
        assert!(
            same_json(&got["properties"], &want["properties"]),
            "{name}: file properties {}",
            got["properties"]
        );
        for key in ["groups", "channels"] {
            let (g, w) = (got[key].as_array().unwrap(), want[key].as_array().unwrap());
            assert_eq!(g.len(), w.len(), "{name}: {key}");
            for (g, w) in g.iter().zip(w) {
                for (k, wv) in w.as_object().unwrap() {
                    assert!(
                        same_json(&g[k], wv),
                        "{name}: {key} {}: `{k}` is {} where npTDMS has {wv}",
                        g["name"],
                        g[k]
                    );
                }
            }
        }
    }
}

const LOADCELL_MAP: &str = "fx_n=Load cell/Fx,fy_n=Load cell/Fy,fz_n=Load cell/Fz,tx_nm=Load cell/Tx,ty_nm=Load cell/Ty,tz_nm=Load cell/Tz";

#[test]
fn import_tdms_writes_the_load_cell_stream_of_a_run() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("lc-a0");
    let (ok, out, err) = tdms_cli(&[
        fixture("loadcell.tdms").to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
        "--stream",
        "loadcell",
        "--map",
        LOADCELL_MAP,
        "--model",
        "sphere",
        "--alpha-deg",
        "2",
    ]);
    assert!(ok, "{err}");
    assert!(out.contains("50 samples"), "{out}");
    let toml = std::fs::read_to_string(run.join("run.toml")).unwrap();
    assert!(toml.contains("sphere") && toml.contains("alpha_deg = 2"), "{toml}");
    // wf_start_time is 1700000000 s after 1970: 2023-11-14T22:13:20Z.
    assert!(toml.contains("2023-11-14T22:13:20"), "{toml}");
    let mut r = wtdaq::record::LoadcellReader::open(&run.join("loadcell.csv")).unwrap();
    let mut i = 0usize;
    while let Some(got) = r.next_sample().unwrap() {
        // The generator's formula: raw i16 i·(k+1) − 40k, scaled by 0.01(k+1) and 0.5k.
        assert!((got.t_s - i as f64 * 0.001).abs() < 1e-9, "{i}: t_s {}", got.t_s);
        for k in 0..6 {
            let want = ((i * (k + 1)) as f64 - 40.0 * k as f64) * 0.01 * (k + 1) as f64 + 0.5 * k as f64;
            assert!((got.ft[k] - want).abs() < 1e-9, "{i}/{k}: {} vs {want}", got.ft[k]);
        }
        i += 1;
    }
    assert_eq!(i, 50);
    // The stream is there now: a second import is refused without --force, and accepted with it.
    let again = |extra: &[&str]| {
        let mut a = vec![
            fixture("loadcell.tdms").to_str().unwrap().to_string(),
            "--out".into(),
            run.display().to_string(),
        ];
        a.extend(["--stream", "loadcell", "--map", LOADCELL_MAP].map(String::from));
        a.extend(extra.iter().map(|s| s.to_string()));
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        tdms_cli(&a)
    };
    let (ok, _, err) = again(&[]);
    assert!(!ok && err.contains("--force"), "{err}");
    let (ok, _, err) = again(&["--force"]);
    assert!(ok, "{err}");
    assert!(run.join("tdms_loadcell_properties.json").is_file());
    // Replaced again from a CSV table: nothing of the TDMS import is left
    // to say the stream came from it (its source key, its sidecar).
    let csv = crate::support::cli::run(&[
        "import",
        "csv",
        data_dir().join("../csv/pandas_forces.csv").to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
        "--stream",
        "loadcell",
        "--force",
    ]);
    assert!(csv.status.success(), "{}", String::from_utf8_lossy(&csv.stderr));
    let toml = std::fs::read_to_string(run.join("run.toml")).unwrap();
    assert!(toml.contains("csv_loadcell = \"pandas_forces.csv\""), "{toml}");
    assert!(!toml.contains("tdms_loadcell"), "{toml}");
    assert!(!run.join("tdms_loadcell_properties.json").exists());
}

#[test]
fn a_map_naming_a_missing_channel_lists_the_channels_there_are() {
    let dir = tempfile::tempdir().unwrap();
    let (ok, _, err) = tdms_cli(&[
        fixture("loadcell.tdms").to_str().unwrap(),
        "--out",
        dir.path().join("r").to_str().unwrap(),
        "--stream",
        "loadcell",
        "--map",
        &LOADCELL_MAP.replace("Load cell/Fz", "Load cell/Fw"),
    ]);
    assert!(!ok);
    assert!(err.contains("Load cell/Fw"), "{err}");
    assert!(err.contains("Load cell/Fx") && err.contains("Load cell/Tz"), "{err}");
    assert!(!dir.path().join("r/loadcell.csv").exists());
}

#[test]
fn a_crash_cut_file_imports_what_is_whole_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("cut");
    // Log/v0 is whole in all three segments (12 values, 0.0 … 1.1, every 1 ms).
    let (ok, out, err) = tdms_cli(&[
        fixture("truncated.tdms").to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
        "--stream",
        "loadcell",
        "--map",
        "fx_n=Log/v0,fy_n=Log/v0,fz_n=Log/v0,tx_nm=Log/v0,ty_nm=Log/v0,tz_nm=Log/v0",
    ]);
    assert!(ok, "{err}");
    assert!(err.contains("warning:") && err.contains("segment 2"), "{err}");
    assert!(out.contains("12 samples"), "{out}");
    let mut r = wtdaq::record::LoadcellReader::open(&run.join("loadcell.csv")).unwrap();
    let mut i = 0usize;
    while let Some(got) = r.next_sample().unwrap() {
        assert!((got.t_s - i as f64 * 0.001).abs() < 1e-9, "{i}: t_s {}", got.t_s);
        assert!((got.ft[0] - i as f64 * 0.1).abs() < 1e-9 && got.ft[5] == got.ft[0], "{i}: {:?}", got.ft);
        i += 1;
    }
    assert_eq!(i, 12);
}

// ---- what an import from TDMS keeps, and where its time comes from ----

use crate::support::tdms::{Chan, Data, P, Tdms, stamp, waveform};

const GAUGE_MAP: &str =
    "g0_v=Gauges/SG0,g1_v=Gauges/SG1,g2_v=Gauges/SG2,g3_v=Gauges/SG3,g4_v=Gauges/SG4,g5_v=Gauges/SG5";

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn loadcell_of(run: &Path) -> Vec<wtdaq::record::LoadcellSample> {
    let mut r = wtdaq::record::LoadcellReader::open(&run.join("loadcell.csv")).unwrap();
    let mut out = Vec::new();
    while let Some(s) = r.next_sample().unwrap() {
        out.push(s);
    }
    out
}

/// The calibration matrix of a `.cal`, read here from its XML (rows over their
/// scales; the file has no tool transform and GainMultiplier 1), not by wtdaq.
fn cal_matrix(cal: &Path) -> [[f64; 6]; 6] {
    let xml = std::fs::read_to_string(cal).unwrap();
    assert!(xml.contains("GainMultiplier=\"1\"") && xml.contains("Dx=\"0\" Dy=\"0\" Dz=\"0\""), "{xml}");
    let mut m = [[0.0; 6]; 6];
    for (i, axis) in ["Fx", "Fy", "Fz", "Tx", "Ty", "Tz"].iter().enumerate() {
        let at = xml.find(&format!("<Axis Name=\"{axis}\"")).unwrap();
        let el = &xml[at..at + xml[at..].find("/>").unwrap()];
        let attr = |k: &str| {
            let s = &el[el.find(&format!("{k}=\"")).unwrap() + k.len() + 2..];
            s[..s.find('"').unwrap()].to_owned()
        };
        let scale: f64 = attr("scale").parse().unwrap();
        for (j, v) in attr("values").split_whitespace().enumerate() {
            m[i][j] = v.parse::<f64>().unwrap() / scale;
        }
    }
    m
}

#[test]
fn gauge_volts_from_tdms_through_a_cal_give_the_matrix_times_the_unbiased_volts() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("volts-a0");
    let cal = repo("calibration/sim-gamma-si-130-10.cal");
    let (ok, out, err) = tdms_cli(&[
        fixture("gauges.tdms").to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
        "--stream",
        "loadcell",
        "--map",
        GAUGE_MAP,
        "--cal",
        cal.to_str().unwrap(),
        "--bias",
        "start",
    ]);
    assert!(ok, "{err}");
    assert!(out.contains("240 samples") && out.contains("mean of the 100 samples"), "{out}");
    // The volts as npTDMS read them (not through wtdaq's reader).
    let want: J =
        serde_json::from_str(&std::fs::read_to_string(fixture("gauges.expected.json")).unwrap()).unwrap();
    let volts: Vec<Vec<f64>> = (0..6)
        .map(|k| {
            let c =
                want["channels"].as_array().unwrap().iter().find(|c| c["name"] == format!("SG{k}")).unwrap();
            c["values"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect()
        })
        .collect();
    // 200 Hz: the bias is the mean of the first round(0.5 × 200) = 100 samples.
    let bias: Vec<f64> = volts.iter().map(|v| v[..100].iter().sum::<f64>() / 100.0).collect();
    let m = cal_matrix(&cal);
    let got = loadcell_of(&run);
    assert_eq!(got.len(), 240);
    for (i, s) in got.iter().enumerate() {
        assert!((s.t_s - i as f64 * 0.005).abs() < 1e-9, "{i}: t_s {}", s.t_s);
        for a in 0..6 {
            let f: f64 = (0..6).map(|j| m[a][j] * (volts[j][i] - bias[j])).sum();
            assert!((s.ft[a] - f).abs() < 2e-6, "sample {i} axis {a}: {} vs {f}", s.ft[a]);
            assert!((s.gauges_v.unwrap()[a] - volts[a][i]).abs() < 1e-6, "the volts are kept");
        }
    }
    // The generator's load (12, −1.5, 30 N; 0.4, −0.8, 0.1 N·m) on the hold, within its 20 µV noise.
    let truth = [12.0, -1.5, 30.0, 0.4, -0.8, 0.1];
    for s in &got[150..] {
        for a in 0..6 {
            assert!((s.ft[a] - truth[a]).abs() < if a < 3 { 0.01 } else { 1e-3 }, "{a}: {:?}", s.ft);
        }
    }
    let meta = wtdaq::record::RunMeta::load(&run).unwrap();
    assert_eq!(meta.calibration.as_deref(), Some("calibration.cal"));
    assert_eq!(std::fs::read(run.join("calibration.cal")).unwrap(), std::fs::read(&cal).unwrap());
    assert_eq!(meta.extra.get("bias_samples").and_then(|v| v.as_integer()), Some(100));
    assert_eq!(meta.loadcell_rate_hz, 200.0);
    // wf_start_time 1765000000.25 s after 1970.
    assert!(meta.started_at.starts_with("2025-12-06T05:46:40.25"), "{}", meta.started_at);
}

/// The sidecar's property list as (name → (type, value)).
fn sidecar_props(list: &J) -> std::collections::BTreeMap<String, (String, J)> {
    list.as_array()
        .unwrap()
        .iter()
        .map(|p| {
            (
                p["name"].as_str().unwrap().to_owned(),
                (p["type"].as_str().unwrap().to_owned(), p["value"].clone()),
            )
        })
        .collect()
}

/// A sidecar value against npTDMS's JSON of it.
fn same_prop(got: &J, want: &J) -> bool {
    match (got, want) {
        (J::String(s), J::Null) => s == "NaN",
        _ => same_json(got, want),
    }
}

#[test]
fn every_property_of_the_file_is_kept_with_its_type_in_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("props-a0");
    let mut o = wtdaq::import::ImportOptions::new(
        wtdaq::import::Stream::Loadcell,
        wtdaq::import::parse_map(GAUGE_MAP).unwrap(),
    );
    o.gauge = Some(wtdaq::import::GaugeOptions {
        cal: repo("calibration/sim-gamma-si-130-10.cal"),
        bias: wtdaq::import::BiasChoice::Start,
    });
    wtdaq::import::tdms::import_tdms(&fixture("gauges.tdms"), &run, &o).unwrap();
    let meta = wtdaq::record::RunMeta::load(&run).unwrap();
    let named = meta.extra.get("tdms_loadcell_properties").and_then(|v| v.as_str());
    assert_eq!(named, Some("tdms_loadcell_properties.json"));
    let got: J = serde_json::from_str(&std::fs::read_to_string(run.join(named.unwrap())).unwrap()).unwrap();
    assert_eq!(got["format"], "wtdaq-tdms-properties/1");
    assert_eq!(got["source"], "gauges.tdms");
    assert_eq!(got["imported"]["samples"], 240);
    // Every property npTDMS reads, with the same value …
    let want: J =
        serde_json::from_str(&std::fs::read_to_string(fixture("gauges.expected.json")).unwrap()).unwrap();
    let check = |what: &str, got: &J, want: &J| {
        let g = sidecar_props(got);
        let w = want.as_object().unwrap();
        assert_eq!(g.len(), w.len(), "{what}: {g:?}");
        for (k, wv) in w {
            let (_, gv) = g.get(k).unwrap_or_else(|| panic!("{what}: {k} missing"));
            assert!(same_prop(gv, wv), "{what}: {k}: {gv} vs npTDMS {wv}");
        }
        g
    };
    let file = check("file", &got["file"], &want["properties"]);
    let group = check("group", &got["groups"][0]["properties"], &want["groups"][0]["properties"]);
    assert_eq!(got["channels"].as_array().unwrap().len(), 6);
    let mut chans = Vec::new();
    for (g, w) in got["channels"].as_array().unwrap().iter().zip(want["channels"].as_array().unwrap()) {
        assert_eq!(g["name"], w["name"]);
        assert_eq!(g["len"], w["len"]);
        assert_eq!(g["type"], "f64");
        chans.push(check(g["name"].as_str().unwrap(), &g["properties"], &w["properties"]));
    }
    // … and the type the file stores it as (make_fixtures.py's `gauges()`).
    let ty = |m: &std::collections::BTreeMap<String, (String, J)>, k: &str| m[k].0.clone();
    for (k, t) in [
        ("name", "string"),
        ("datetime", "timestamp"),
        ("fixture_version", "i32"),
        ("sample_count", "u64"),
        ("air_temperature_c", "f64"),
        ("wind_on", "bool"),
    ] {
        assert_eq!(ty(&file, k), t, "file property {k}");
    }
    for (k, t) in [("excitation_v", "f64"), ("gauges", "u8"), ("lowpass_hz", "f32")] {
        assert_eq!(ty(&group, k), t, "group property {k}");
    }
    for (k, t) in
        [("wf_start_time", "timestamp"), ("wf_samples", "i32"), ("gauge", "i8"), ("zero_offset_v", "f64")]
    {
        assert_eq!(ty(&chans[3], k), t, "channel property {k}");
    }
    assert_eq!(chans[3]["gauge"].1, 3);
    // Reading and reducing the run ignore the sidecar.
    assert_eq!(loadcell_of(&run).len(), 240);
}

/// A load-cell log of `n` samples: fx … tz in N and N·m, linear in i, in group `Log`.
fn force_channels(n: usize, props: Vec<(String, P)>) -> Vec<Chan> {
    ["Fx", "Fy", "Fz", "Tx", "Ty", "Tz"]
        .iter()
        .enumerate()
        .map(|(k, name)| {
            Chan::f64("Log", name, props.clone(), (0..n).map(|i| (i * (k + 1)) as f64 * 0.01).collect())
        })
        .collect()
}

const LOG_MAP: &str = "fx_n=Log/Fx,fy_n=Log/Fy,fz_n=Log/Fz,tx_nm=Log/Tx,ty_nm=Log/Ty,tz_nm=Log/Tz";

fn import_log(file: &Tdms, dir: &Path, run: &str, extra_map: &str) -> (bool, String, String, PathBuf) {
    let path = dir.join(format!("{run}.tdms"));
    file.write(&path);
    let out = dir.join(run);
    let map = format!("{LOG_MAP}{extra_map}");
    let (ok, o, e) = tdms_cli(&[
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--stream",
        "loadcell",
        "--map",
        &map,
    ]);
    (ok, o, e, out)
}

#[test]
fn a_time_channel_of_seconds_or_timestamps_gives_t_s() {
    let dir = tempfile::tempdir().unwrap();
    let n = 300;
    // Seconds, irregular (a software-timed loop), starting at 5 s, after wf_start_time.
    let secs: Vec<f64> =
        (0..n).map(|i| 5.0 + i as f64 * 0.01 + 0.003 * ((i as f64) * 0.7).sin().abs()).collect();
    let mut channels = force_channels(n, vec![("unit_string".into(), P::Str("N".into()))]);
    let mut tprops = waveform(0.01, 1_700_000_000, "s");
    tprops.retain(|(k, _)| k != "wf_increment");
    channels.push(Chan::f64("Log", "Time", tprops, secs.clone()));
    let f = Tdms { channels, segment_len: 128, ..Tdms::default() };
    let (ok, _, err, run) = import_log(&f, dir.path(), "secs", ",t_s=Log/Time");
    assert!(ok, "{err}");
    let got = loadcell_of(&run);
    assert_eq!(got.len(), n);
    for (i, s) in got.iter().enumerate() {
        // loadcell.csv keeps t_s to 6 decimals.
        assert!((s.t_s - (secs[i] - secs[0])).abs() < 1e-6, "{i}: {} vs {}", s.t_s, secs[i] - secs[0]);
        assert!((s.ft[1] - i as f64 * 0.02).abs() < 1e-9);
    }
    let meta = wtdaq::record::RunMeta::load(&run).unwrap();
    // wf_start_time (2023-11-14T22:13:20Z) plus the channel's first value, 5 s.
    assert!(meta.started_at.starts_with("2023-11-14T22:13:25"), "{}", meta.started_at);

    // Timestamps: 2 kHz from 2023-11-14T22:13:20.5Z, counted from the first one exactly.
    let stamps: Vec<(i64, u64)> = (0..n)
        .map(|i| {
            let (s, f) = stamp(1_700_000_000 + (i / 1000) as i64, 0.5);
            (s, f + ((i % 1000) as u64) * (u64::MAX / 2000))
        })
        .collect();
    let mut channels = force_channels(n, Vec::new());
    channels.push(Chan {
        group: "Log".into(),
        name: "When".into(),
        props: Vec::new(),
        data: Data::Time(stamps),
    });
    let f = Tdms { channels, segment_len: 100, ..Tdms::default() };
    let (ok, _, err, run) = import_log(&f, dir.path(), "stamps", ",t_s=Log/When");
    assert!(ok, "{err}");
    let got = loadcell_of(&run);
    assert_eq!(got.len(), n);
    for (i, s) in got.iter().enumerate() {
        assert!((s.t_s - i as f64 * 0.0005).abs() < 1e-9, "{i}: {}", s.t_s);
    }
    let meta = wtdaq::record::RunMeta::load(&run).unwrap();
    assert!(meta.started_at.starts_with("2023-11-14T22:13:20.5"), "{}", meta.started_at);
    let side: J =
        serde_json::from_str(&std::fs::read_to_string(run.join("tdms_loadcell_properties.json")).unwrap())
            .unwrap();
    let cols = side["imported"]["columns"].as_array().unwrap();
    assert!(cols.iter().any(|c| c["column"] == "t_s" && c["channel"] == "Log/When"), "{cols:?}");
}

#[test]
fn a_time_channel_that_goes_backwards_or_is_not_finite_is_refused_naming_channel_and_sample() {
    let dir = tempfile::tempdir().unwrap();
    for (run, bad_at, bad, what) in [
        ("back", 137usize, 0.5, "goes backwards"),
        ("nan", 42, f64::NAN, "NaN"),
        ("inf", 250, f64::INFINITY, "inf"),
    ] {
        let mut secs: Vec<f64> = (0..300).map(|i| i as f64 * 0.01).collect();
        secs[bad_at] = bad;
        let mut channels = force_channels(300, Vec::new());
        channels.push(Chan::f64("Log", "Time", Vec::new(), secs));
        let f = Tdms { channels, segment_len: 100, ..Tdms::default() };
        let (ok, _, err, out) = import_log(&f, dir.path(), run, ",t_s=Log/Time");
        assert!(!ok, "{run}");
        assert!(
            err.contains("Log/Time") && err.contains(&format!("sample {bad_at}")) && err.contains(what),
            "{run}: {err}"
        );
        assert!(!out.join("loadcell.csv").exists(), "{run}: nothing is written");
    }
    // A time channel of another unit is refused naming it.
    let mut channels = force_channels(10, Vec::new());
    channels.push(Chan::f64("Log", "Time", vec![("unit_string".into(), P::Str("V".into()))], vec![0.0; 10]));
    let (ok, _, err, _) =
        import_log(&Tdms { channels, ..Tdms::default() }, dir.path(), "unit", ",t_s=Log/Time");
    assert!(!ok && err.contains("Log/Time") && err.contains("`V`"), "{err}");
}

#[test]
fn channels_of_unequal_length_import_what_they_all_have_and_warn_naming_each() {
    let dir = tempfile::tempdir().unwrap();
    let mut channels = force_channels(100, waveform(0.001, 1_700_000_000, "N"));
    // Fy stopped 3 samples early, Tz 1 sample early (a log stopped between channels).
    if let Data::F64(v) = &mut channels[1].data {
        v.truncate(97);
    }
    if let Data::F64(v) = &mut channels[5].data {
        v.truncate(99);
    }
    let f = Tdms {
        props: vec![("name".into(), P::Str("unequal".into()))],
        channels,
        segment_len: 40,
        ..Tdms::default()
    };
    let (ok, out, err, run) = import_log(&f, dir.path(), "uneq", "");
    assert!(ok, "{err}");
    assert!(out.contains("97 samples"), "{out}");
    for c in ["Log/Fx 100 values", "Log/Fy 97 values", "Log/Tz 99 values", "Log/Fz 100 values"] {
        assert!(err.contains(c), "the warning names {c}: {err}");
    }
    assert!(
        err.contains("warning:")
            && err.contains("the last 3 of Log/Fx")
            && err.contains("the last 2 of Log/Tz"),
        "{err}"
    );
    let got = loadcell_of(&run);
    assert_eq!(got.len(), 97);
    for (i, s) in got.iter().enumerate() {
        for k in 0..6 {
            assert!((s.ft[k] - (i * (k + 1)) as f64 * 0.01).abs() < 1e-9, "{i}/{k}");
        }
    }
    let side: J =
        serde_json::from_str(&std::fs::read_to_string(run.join("tdms_loadcell_properties.json")).unwrap())
            .unwrap();
    assert_eq!(side["imported"]["samples"], 97);
    let fy = side["channels"].as_array().unwrap().iter().find(|c| c["name"] == "Fy").unwrap();
    assert_eq!(fy["len"], 97, "the sidecar keeps each channel's length");
}

// ---- a campaign through TDMS reduces as the same data recorded directly ----

/// The run's start (the synthesiser's `started_at`, 2019-03-14T10:00:00Z), Unix s.
const SYNTH_START_UNIX_S: i64 = 1_552_557_600;

/// A recorded run's two streams as one LabVIEW-style TDMS file: group `Load
/// cell` (Fx … Tz in N, N·m) timed by waveform timing, or (`stamps`) by a
/// timestamp channel `Time`; group `Tunnel` (q in Pa, T in °C, rho, v) with a
/// float time channel `t` in s.
fn run_as_tdms(run: &Path, to: &Path, stamps: bool) {
    let lc = loadcell_of(run);
    let meta = wtdaq::record::RunMeta::load(run).unwrap();
    assert_eq!(meta.started_at, "2019-03-14T10:00:00Z");
    let dt = 1.0 / meta.loadcell_rate_hz;
    let mut channels = Vec::new();
    for (k, (name, unit)) in
        [("Fx", "N"), ("Fy", "N"), ("Fz", "N"), ("Tx", "N·m"), ("Ty", "N·m"), ("Tz", "N·m")]
            .iter()
            .enumerate()
    {
        let props = if stamps {
            vec![("unit_string".to_string(), P::Str(unit.to_string()))]
        } else {
            waveform(dt, SYNTH_START_UNIX_S, unit)
        };
        channels.push(Chan::f64("Load cell", name, props, lc.iter().map(|s| s.ft[k]).collect()));
    }
    if stamps {
        let rate = meta.loadcell_rate_hz.round() as i64;
        let t: Vec<(i64, u64)> = lc
            .iter()
            .map(|s| {
                let i = (s.t_s * rate as f64).round() as i64;
                stamp(SYNTH_START_UNIX_S + i / rate, (i % rate) as f64 / rate as f64)
            })
            .collect();
        channels.push(Chan {
            group: "Load cell".into(),
            name: "Time".into(),
            props: Vec::new(),
            data: Data::Time(t),
        });
    }
    let mut r = wtdaq::record::TunnelReader::open(&run.join("tunnel.csv")).unwrap();
    let mut tu = Vec::new();
    while let Some(s) = r.next_sample().unwrap() {
        tu.push(s);
    }
    let mut tp: Vec<(String, P)> = vec![("unit_string".into(), P::Str("s".into()))];
    tp.push(("wf_start_time".into(), P::Time(SYNTH_START_UNIX_S + crate::support::tdms::LV_EPOCH_S, 0)));
    channels.push(Chan::f64("Tunnel", "t", tp, tu.iter().map(|s| s.t_s).collect()));
    for (name, unit) in [("q", "Pa"), ("T", "°C"), ("rho", "kg/m^3"), ("v", "m/s")] {
        let v: Vec<f64> = tu
            .iter()
            .map(|s| match name {
                "q" => s.q_pa,
                "T" => wtdaq::units::k_to_degc(s.t_k),
                "rho" => s.rho_kgm3,
                _ => s.v_ms,
            })
            .collect();
        channels.push(Chan::f64("Tunnel", name, vec![("unit_string".into(), P::Str(unit.into()))], v));
    }
    let file = Tdms {
        props: vec![
            ("name".into(), P::Str(meta.run_id.to_string())),
            ("operator".into(), P::Str("test".into())),
            ("run_number".into(), P::I32(7)),
            ("started".into(), P::Time(SYNTH_START_UNIX_S + crate::support::tdms::LV_EPOCH_S, 0)),
            ("samples".into(), P::U64(lc.len() as u64)),
            ("wind_tunnel".into(), P::Bool(true)),
        ],
        groups: vec![
            ("Load cell".into(), vec![("sensor".into(), P::Str("SI-130-10".into()))]),
            ("Tunnel".into(), vec![("pitot_k".into(), P::F64(1.0))]),
        ],
        channels,
        segment_len: 10_000,
    };
    file.write(to);
}

#[test]
fn a_campaign_imported_from_tdms_reduces_to_the_points_recorded_directly() {
    use wtdaq::import::campaign::{CampaignDefaults, import_campaign};
    use wtdaq::import::{Format, ImportOptions, Stream};
    use wtdaq::reduce::{ReduceOptions, reduce_campaign};
    let (tmp, direct) = crate::support::campaign_dir("direct");
    let truth = crate::support::small_sting_and_sphere(&direct, (31, 32));
    let files = tmp.path().join("tdms");
    std::fs::create_dir_all(&files).unwrap();
    run_as_tdms(&direct.join("sting-a0"), &files.join("sting.tdms"), true);
    run_as_tdms(&direct.join("sphere-a0"), &files.join("sphere.tdms"), false);
    let lc = "fx_n=Load cell/Fx,fy_n=Load cell/Fy,fz_n=Load cell/Fz,tx_nm=Load cell/Tx,ty_nm=Load cell/Ty,tz_nm=Load cell/Tz";
    let tu = "q_pa=Tunnel/q,t_c=Tunnel/T,rho_kgm3=Tunnel/rho,v_ms=Tunnel/v,t_s=Tunnel/t";
    let manifest = files.join("runs.csv");
    std::fs::write(
        &manifest,
        format!(
            "file,run_id,stream,format,kind,model,diameter_m,tare_run,map\n\
             sting.tdms,sting-a0,loadcell,tdms,tare,sting,,,\"{lc},t_s=Load cell/Time\"\n\
             sting.tdms,sting-a0,tunnel,tdms,,,,,\"{tu}\"\n\
             sphere.tdms,sphere-a0,loadcell,tdms,model,sphere,0.08,sting-a0,\"{lc}\"\n\
             sphere.tdms,sphere-a0,tunnel,tdms,,,,,\"{tu}\"\n"
        ),
    )
    .unwrap();
    let imported = tmp.path().join("imported");
    let defaults = CampaignDefaults {
        format: Format::Tdms,
        opts: ImportOptions::new(Stream::Loadcell, Vec::new()),
        csv: Default::default(),
    };
    let out = import_campaign(&manifest, &imported, &defaults, &wtdaq::progress::Progress::none()).unwrap();
    for o in &out {
        assert!(o.result.is_ok(), "{:?}: {:?}", o.row, o.result);
    }
    // The same samples, on the same clock.
    for run in ["sting-a0", "sphere-a0"] {
        let (a, b) = (loadcell_of(&direct.join(run)), loadcell_of(&imported.join(run)));
        assert_eq!(a.len(), b.len(), "{run}");
        for (x, y) in a.iter().zip(&b) {
            assert!((x.t_s - y.t_s).abs() < 1e-9, "{run}: t_s {} vs {}", x.t_s, y.t_s);
        }
        let meta = wtdaq::record::RunMeta::load(&imported.join(run)).unwrap();
        assert!(meta.started_at.starts_with("2019-03-14T10:00:00"), "{run}: {}", meta.started_at);
    }
    let a = reduce_campaign(&direct, &ReduceOptions::default()).unwrap();
    let b = reduce_campaign(&imported, &ReduceOptions::default()).unwrap();
    let pa: Vec<_> = a.points.iter().filter(|p| p.run_id == "sphere-a0").collect();
    let pb: Vec<_> = b.points.iter().filter(|p| p.run_id == "sphere-a0").collect();
    assert_eq!(pa.len(), truth.len());
    assert_eq!(pb.len(), pa.len());
    for ((x, y), t) in pa.iter().zip(&pb).zip(&truth) {
        assert!(((y.cd - t.cd) / t.cd).abs() < 0.01, "q {}: imported cd {} vs true {}", t.q_pa, y.cd, t.cd);
        assert!((x.cd - y.cd).abs() < 1e-6, "direct {} vs imported {}", x.cd, y.cd);
        assert!((x.q_pa - y.q_pa).abs() < 1e-6 * x.q_pa, "q {} vs {}", x.q_pa, y.q_pa);
        assert!((x.t_start_s - y.t_start_s).abs() < 1e-6 && (x.t_end_s - y.t_end_s).abs() < 1e-6);
    }

    // The archive carries each run's TDMS properties, and reduces to the same points.
    let arch = tmp.path().join("archive");
    let o = crate::support::cli::run(&[
        "export",
        "parquet",
        imported.to_str().unwrap(),
        "--out",
        arch.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for run in ["sting-a0", "sphere-a0"] {
        for f in ["tdms_loadcell_properties.json", "tdms_tunnel_properties.json"] {
            let (src, copy) = (imported.join(run).join(f), arch.join(run).join(f));
            assert!(copy.is_file(), "the archive dropped {run}/{f}");
            assert_eq!(std::fs::read(&copy).unwrap(), std::fs::read(&src).unwrap());
        }
    }
    let side: J = serde_json::from_str(
        &std::fs::read_to_string(imported.join("sting-a0/tdms_loadcell_properties.json")).unwrap(),
    )
    .unwrap();
    let file = sidecar_props(&side["file"]);
    assert_eq!(file["run_number"], ("i32".to_string(), J::from(7)));
    assert_eq!(file["wind_tunnel"], ("bool".to_string(), J::Bool(true)));
    let c = reduce_campaign(&arch, &ReduceOptions::default()).unwrap();
    let pc: Vec<_> = c.points.iter().filter(|p| p.run_id == "sphere-a0").collect();
    assert_eq!(pc.len(), pb.len());
    for (y, z) in pb.iter().zip(&pc) {
        assert!((y.cd - z.cd).abs() < 1e-9, "folder {} vs archive {}", y.cd, z.cd);
    }
}
