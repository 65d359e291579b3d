//! The Parquet archive (docs/archive.md, docs/contracts.md §9): a campaign
//! synthesised from physics (tests/it/support) is exported, read back with the
//! `parquet` crate as DuckDB or polars would see it, and reduced: the
//! points must be those of the CSV campaign. Damaged files must give an
//! error that names them.

use crate::support::cli::run as wtdaq;
use std::path::{Path, PathBuf};

use crate::support::*;
use parquet::basic::{Compression, Encoding, Type as PhysicalType};
use parquet::file::reader::{FileReader, SerializedFileReader};
use parquet::record::RowAccessor;
use wtdaq::archive::{self, ExportOptions};
use wtdaq::record::RunKind;
use wtdaq::reduce::{self, PointResult, ReduceOptions};

/// A small campaign: a tare and a sphere with a gap (1 kHz load cell, to stay fast).
fn small_campaign(dir: &Path) {
    let mut m = RunSpec::new("sphere", RunKind::Model, "sphere", Some(SPHERE));
    m.gap = Some((30.0, 40));
    m.seed = 4;
    tare_and_model(dir, 1_000.0, 3, m);
    std::fs::write(
        dir.join("sphere/events.csv"),
        "t_s,kind,detail\n0,start,\n30.04,gap,\"loadcell: 40 samples, seq 30000..30040\"\n",
    )
    .unwrap();
}

fn export(campaign: &Path) -> PathBuf {
    let out = campaign.parent().unwrap().join("archive");
    archive::export_campaign(campaign, &out, &ExportOptions::default()).unwrap();
    out
}

#[test]
fn round_trip_csv_to_parquet_to_reduce_gives_identical_points() {
    let (_tmp, dir) = campaign_dir("round-trip");
    let truth = standard_campaign(&dir);
    let out = dir.parent().unwrap().join("archive");
    let sum = archive::export_campaign(&dir, &out, &ExportOptions::default()).unwrap();
    assert_eq!(sum.runs, 4);
    assert!(sum.parquet_bytes * 2 < sum.csv_bytes, "{} vs {}", sum.parquet_bytes, sum.csv_bytes);
    let csv = reduce::reduce_campaign(&dir, &ReduceOptions::default()).unwrap();
    let pq = reduce::reduce_campaign(&out, &ReduceOptions::default()).unwrap();
    // The physics is recovered (so the comparison below is not of two empty tables) ...
    assert_eq!(
        csv.points.len(),
        truth.iter().map(|(_, t)| t.iter().filter(|p| p.q_pa > 57.46).count()).sum::<usize>()
    );
    // ... and every point is the same from the archive.
    assert_eq!(pq.points.len(), csv.points.len());
    for (a, b) in pq.points.iter().zip(&csv.points) {
        assert_eq!((&a.run_id, a.point), (&b.run_id, b.point));
        for (x, y, what) in [(a.cd, b.cd, "cd"), (a.re_eff, b.re_eff, "re_eff"), (a.u_cd, b.u_cd, "u_cd")] {
            assert!((x - y).abs() <= 1e-9 * y.abs(), "{} point {}: {what} {x} vs {y}", a.run_id, a.point);
        }
        // Every field but the campaign's name (the folder's) is the same, bit for bit.
        let a = PointResult { campaign: b.campaign.clone(), ..a.clone() };
        assert_eq!(&a, b, "the same bins give the same point, bit for bit");
    }
    for (a, b) in pq.runs.iter().zip(&csv.runs) {
        assert_eq!(a.meta, b.meta);
        assert_eq!(a.loadcell, b.loadcell.clone_with_bytes(a.loadcell.bytes));
        assert_eq!(a.tunnel.bins, b.tunnel.bins);
        assert_eq!(a.events, b.events);
        assert_eq!(a.inventory.loadcell_lost, b.inventory.loadcell_lost);
    }
    let sphere = pq.runs.iter().find(|r| r.meta.run_id == "sphere-a0").unwrap();
    assert_eq!(sphere.inventory.loadcell_lost, 500, "the gap survives the trip");
    // Provenance names the Parquet files.
    assert!(pq.inputs.iter().any(|f| f.path.ends_with("loadcell/run_id=sphere-a0/part-0.parquet")));
}

/// `Binned` equality apart from the byte count (a Parquet file is smaller).
trait WithBytes {
    fn clone_with_bytes(&self, bytes: u64) -> Self;
}
impl<B: Clone> WithBytes for wtdaq::reduce::Binned<B> {
    fn clone_with_bytes(&self, bytes: u64) -> Self {
        let mut c = self.clone();
        c.bytes = bytes;
        c
    }
}

#[test]
fn partitions_are_hive_style_and_read_back_with_the_parquet_crate() {
    let (_tmp, dir) = campaign_dir("hive");
    small_campaign(&dir);
    let out = export(&dir);
    // runs.parquet: one row per run, with the run.toml keys.
    let runs = SerializedFileReader::new(std::fs::File::open(out.join("runs.parquet")).unwrap()).unwrap();
    assert_eq!(runs.metadata().file_metadata().num_rows(), 2);
    let names: Vec<String> = runs
        .metadata()
        .file_metadata()
        .schema_descr()
        .columns()
        .iter()
        .map(|c| c.name().to_owned())
        .collect();
    for key in ["run_id", "kind", "model", "diameter_m", "alpha_deg", "beta_deg", "tare_run", "started_at"] {
        assert!(names.iter().any(|n| n == key), "{key} in {names:?}");
    }
    let ids: Vec<String> =
        runs.get_row_iter(None).unwrap().map(|r| r.unwrap().get_string(0).unwrap().clone()).collect();
    assert_eq!(ids, ["sphere", "sting"]);

    for (stream, csv) in [("loadcell", "loadcell.csv"), ("tunnel", "tunnel.csv"), ("events", "events.csv")] {
        for id in &ids {
            let part = out.join(stream).join(format!("run_id={id}")).join("part-0.parquet");
            let csv_path = dir.join(id).join(csv);
            if !csv_path.is_file() {
                assert!(!part.exists(), "{part:?}: no CSV, no partition");
                continue;
            }
            let text = std::fs::read_to_string(&csv_path).unwrap();
            let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
            let r = SerializedFileReader::new(std::fs::File::open(&part).unwrap()).unwrap();
            let md = r.metadata();
            // The CSV's columns, names and units; run_id only in the folder name.
            let cols = md.file_metadata().schema_descr();
            let got: Vec<&str> = cols.columns().iter().map(|c| c.name()).collect();
            assert_eq!(got, header, "{part:?}");
            assert_eq!(md.file_metadata().num_rows() as usize, text.lines().count() - 1, "{part:?}");
            for c in cols.columns() {
                let want = match (stream, c.name()) {
                    ("events", "kind" | "detail") => PhysicalType::BYTE_ARRAY,
                    (_, "seq") => PhysicalType::INT64,
                    _ => PhysicalType::DOUBLE,
                };
                assert_eq!(c.physical_type(), want, "{part:?} {}", c.name());
            }
            // zstd everywhere; `t_s` byte-stream-split; measurements
            // dictionary-encoded, or byte-stream-split where a column
            // chunk's values are too many to list.
            for rg in md.row_groups() {
                for c in rg.columns() {
                    assert!(matches!(c.compression(), Compression::ZSTD(_)), "{part:?}");
                    let enc: Vec<Encoding> = c.encodings().collect();
                    let name = c.column_descr().name();
                    if name == "t_s" {
                        assert!(enc.contains(&Encoding::BYTE_STREAM_SPLIT), "{part:?} {name}: {enc:?}");
                        assert!(!enc.contains(&Encoding::RLE_DICTIONARY), "{part:?} {name}: {enc:?}");
                    } else if c.column_type() == PhysicalType::DOUBLE {
                        assert!(
                            enc.contains(&Encoding::RLE_DICTIONARY)
                                || enc.contains(&Encoding::BYTE_STREAM_SPLIT),
                            "{part:?} {name}: {enc:?}"
                        );
                        if stream == "loadcell" {
                            // Quantised by the load cell's counts: a short dictionary.
                            assert!(enc.contains(&Encoding::RLE_DICTIONARY), "{part:?} {name}: {enc:?}");
                        }
                    }
                }
            }
            // The values are the CSV's, field for field.
            if stream != "events" {
                let mut rows = r.get_row_iter(None).unwrap();
                for line in text.lines().skip(1).step_by(997) {
                    let row = rows.next().unwrap().unwrap();
                    let fields: Vec<&str> = line.split(',').collect();
                    assert_eq!(row.get_double(0).unwrap(), fields[0].parse::<f64>().unwrap());
                    assert_eq!(row.get_long(1).unwrap(), fields[1].parse::<i64>().unwrap());
                    assert_eq!(row.get_double(2).unwrap(), fields[2].parse::<f64>().unwrap());
                    for _ in 0..996 {
                        rows.next();
                    }
                }
            }
        }
    }
    // The campaign's configuration travels with it when there is one.
    assert!(!out.join("campaign.toml").exists());
}

#[test]
fn cli_export_then_reduce_and_report_the_archive() {
    let (_tmp, dir) = campaign_dir("cli-archive");
    small_campaign(&dir);
    std::fs::create_dir_all(dir.join("cfg")).unwrap();
    std::fs::copy(
        concat!(env!("CARGO_MANIFEST_DIR"), "/calibration/ncsu-subsonic.toml"),
        dir.join("cfg/tunnel.toml"),
    )
    .unwrap();
    std::fs::write(dir.join("campaign.toml"), "tunnel = \"cfg/tunnel.toml\"\n").unwrap();
    let root = dir.parent().unwrap();
    let (ar, a, b) = (root.join("archive"), root.join("from-csv"), root.join("from-parquet"));
    let s = |p: &Path| p.to_str().unwrap().to_owned();
    let o = wtdaq(&["export", "parquet", &s(&dir), "--out", &s(&ar)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("2 runs") && stdout.contains("MB of Parquet"), "{stdout}");
    assert!(ar.join("campaign.toml").is_file() && ar.join("cfg/tunnel.toml").is_file());
    // Exporting again never overwrites.
    let o = wtdaq(&["export", "parquet", &s(&dir), "--out", &s(&ar)]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("never overwritten"));

    for (src, out) in [(&dir, &a), (&ar, &b)] {
        let o = wtdaq(&["reduce", &s(src), "--out", &s(out), "--quiet"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let (ra, rb) = (
        std::fs::read_to_string(a.join("results.csv")).unwrap(),
        std::fs::read_to_string(b.join("results.csv")).unwrap(),
    );
    assert!(ra.lines().count() > 3, "{ra}");
    // Every column but `campaign` (the folder's name) is the same, byte for byte.
    let drop_campaign = |t: &str| -> Vec<String> {
        let col = t.lines().next().unwrap().split(',').position(|c| c == "campaign").unwrap();
        t.lines()
            .map(|l| {
                l.split(',')
                    .enumerate()
                    .filter(|(i, _)| *i != col)
                    .map(|(_, f)| f)
                    .collect::<Vec<_>>()
                    .join(",")
            })
            .collect()
    };
    assert_eq!(drop_campaign(&ra), drop_campaign(&rb), "results.csv is the same from the archive");
    let o = wtdaq(&["report", &s(&ar), "--out", &s(&b), "--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = std::fs::read_to_string(b.join("report.html")).unwrap();
    assert!(html.contains("runs.parquet"), "provenance lists the archive's files");
}

#[test]
fn damaged_parquet_files_give_a_clear_error_naming_the_file() {
    let (_tmp, dir) = campaign_dir("damaged");
    small_campaign(&dir);
    let out = export(&dir);
    let part = out.join("loadcell/run_id=sphere/part-0.parquet");
    let good = std::fs::read(&part).unwrap();
    let damage: [(&str, Vec<u8>); 3] = [
        ("truncated", good[..good.len() / 2].to_vec()),
        ("empty", Vec::new()),
        ("not parquet", b"t_s,seq,fx_lbf\n0,0,1\n".to_vec()),
    ];
    for (what, bytes) in damage {
        std::fs::write(&part, &bytes).unwrap();
        let e = format!("{:#}", reduce::reduce_campaign(&out, &ReduceOptions::default()).unwrap_err());
        assert!(
            e.contains("run_id=sphere/part-0.parquet") && e.contains("not a readable Parquet file"),
            "{what}: {e}"
        );
        assert!(
            !e.contains("Error {") && !e.contains("ParquetError("),
            "{what}: a sentence, not a dump: {e}"
        );
    }
    // A damaged run table is named too.
    std::fs::write(&part, &good).unwrap();
    std::fs::write(out.join("runs.parquet"), b"PAR1 not really").unwrap();
    let e = format!("{:#}", reduce::reduce_campaign(&out, &ReduceOptions::default()).unwrap_err());
    assert!(e.contains("runs.parquet") && e.contains("not a readable Parquet file"), "{e}");
}

#[test]
fn bad_csv_is_named_by_line_and_column_and_leaves_no_final_file() {
    let (_tmp, dir) = campaign_dir("bad-csv");
    small_campaign(&dir);
    let p = dir.join("sphere/loadcell.csv");
    let text = std::fs::read_to_string(&p).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut f: Vec<String> = lines[1234].split(',').map(String::from).collect();
    f[4] = "12.5x".into();
    lines[1234] = f.join(",");
    std::fs::write(&p, lines.join("\n") + "\n").unwrap();
    let out = dir.parent().unwrap().join("archive");
    let e = format!("{:#}", archive::export_campaign(&dir, &out, &ExportOptions::default()).unwrap_err());
    assert!(
        e.contains(
            "sphere/loadcell.csv: line 1235, column `fz_lbf`: expected a finite number, found `12.5x`"
        ),
        "{e}"
    );
    assert!(!out.join("loadcell/run_id=sphere/part-0.parquet").exists());
    assert!(
        !out.join("loadcell/run_id=sphere/part-0.parquet.partial").exists(),
        "nothing half-written is left"
    );
    // A partial last line (a killed recorder) is exported up to the last whole line, and said.
    std::fs::write(&p, text.clone() + "99.5,99").unwrap();
    let out2 = dir.parent().unwrap().join("archive2");
    let sum = archive::export_campaign(&dir, &out2, &ExportOptions::default()).unwrap();
    assert!(sum.warnings.iter().any(|w| w.message.contains("partial line")), "{:?}", sum.warnings);
    let pq = reduce::reduce_campaign(&out2, &ReduceOptions::default()).unwrap();
    let csv = reduce::reduce_campaign(&dir, &ReduceOptions::default()).unwrap();
    assert_eq!(without_campaign(&pq.points), without_campaign(&csv.points));
}

/// `acquire --export-parquet`: the finished run, recorded as CSV from the
/// built-in virtual rig, is also written as a one-run archive beside it,
/// which reduces to the same points.
#[test]
fn acquire_exports_the_finished_run_beside_the_csv() {
    let dir = tempfile::tempdir().unwrap();
    let sched = dir.path().join("schedule.toml");
    std::fs::write(
        &sched,
        "format = \"wtdaq-schedule/1\"\nwind_off_s = 11.0\ntransition_s = 4.0\n\
         [[setpoint]]\nq_pa = 120.0\nhold_s = 12.0\n[[setpoint]]\nq_pa = 400.0\nhold_s = 12.0\n",
    )
    .unwrap();
    let run = dir.path().join("c").join("sphere-a0");
    let o = wtdaq(&[
        "acquire",
        "--loadcell",
        &format!("sim:?speed=30&seed=5&schedule={}", sched.display()),
        "--tunnel",
        "sim:",
        "--out",
        run.to_str().unwrap(),
        "--quiet",
        "--kind",
        "model",
        "--model",
        "sphere",
        "--alpha",
        "0",
        "--beta",
        "0",
        "--export-parquet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("MB of Parquet"));
    assert!(run.join("loadcell.csv").is_file(), "the CSV stays the record");
    let ar = run.join("parquet");
    assert!(ar.join("runs.parquet").is_file());
    assert!(ar.join("loadcell/run_id=sphere-a0/part-0.parquet").is_file());
    let csv = reduce::reduce_campaign(&dir.path().join("c"), &ReduceOptions::default()).unwrap();
    let pq = reduce::reduce_campaign(&ar, &ReduceOptions::default()).unwrap();
    assert_eq!(csv.points.len(), 2, "{:?}", csv.warnings);
    assert_eq!(without_campaign(&pq.points), without_campaign(&csv.points));
}

/// Points with the campaign's name (the folder's, which differs between a
/// campaign and its archive) blanked.
fn without_campaign(points: &[PointResult]) -> Vec<PointResult> {
    points.iter().map(|p| PointResult { campaign: String::new(), ..p.clone() }).collect()
}

#[test]
fn non_finite_loads_are_rejected_and_counted_alike_from_csv_and_from_the_archive() {
    use arrow_array::cast::AsArray;
    use arrow_array::types::Float64Type;
    use arrow_array::{Array, ArrayRef, Float64Array, RecordBatch};
    use parquet::arrow::ArrowWriter;
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

    let (_tmp, dir) = campaign_dir("nonfinite");
    small_campaign(&dir);
    let out = export(&dir);
    // The same two loads made non-finite in the CSV (lines 1002 and 2002)
    // and in the archive (rows 1000 and 2000), as a foreign writer might.
    let csv = dir.join("sphere/loadcell.csv");
    let mut lines: Vec<String> = std::fs::read_to_string(&csv).unwrap().lines().map(str::to_owned).collect();
    for (line, bad) in [(1002, "NaN"), (2002, "inf")] {
        let mut f: Vec<&str> = lines[line - 1].split(',').collect();
        f[2] = bad;
        lines[line - 1] = f.join(",");
    }
    std::fs::write(&csv, lines.join("\n") + "\n").unwrap();
    let part = out.join("loadcell/run_id=sphere/part-0.parquet");
    let reader = ParquetRecordBatchReaderBuilder::try_new(std::fs::File::open(&part).unwrap())
        .unwrap()
        .with_batch_size(1 << 22)
        .build()
        .unwrap();
    let batch: RecordBatch = reader.map(Result::unwrap).next().unwrap();
    let fx = batch.schema().index_of("fx_lbf").unwrap();
    let mut v = batch.column(fx).as_primitive::<Float64Type>().values().to_vec();
    (v[1000], v[2000]) = (f64::NAN, f64::INFINITY);
    let mut cols: Vec<ArrayRef> = batch.columns().to_vec();
    cols[fx] = std::sync::Arc::new(Float64Array::from(v));
    assert_eq!(cols[fx].len(), batch.num_rows());
    let batch = RecordBatch::try_new(batch.schema(), cols).unwrap();
    let mut w = ArrowWriter::try_new(std::fs::File::create(&part).unwrap(), batch.schema(), None).unwrap();
    w.write(&batch).unwrap();
    w.close().unwrap();

    let rejected = |campaign: &Path| -> (u64, Vec<(u64, String)>) {
        let r = reduce::reduce_campaign(campaign, &ReduceOptions::default()).unwrap();
        r.warnings
            .iter()
            .find_map(|w| match w {
                reduce::Warning::NonPhysicalSamples { file, count, first, .. }
                    if file.contains("loadcell") =>
                {
                    Some((*count, first.iter().map(|x| (x.line, x.reason.clone())).collect()))
                }
                _ => None,
            })
            .unwrap_or_else(|| panic!("no rejected load-cell samples in {:?}", r.warnings))
    };
    let from_csv = rejected(&dir);
    assert_eq!(from_csv.0, 2, "{from_csv:?}");
    assert_eq!(from_csv.1.iter().map(|x| x.0).collect::<Vec<_>>(), [1002, 2002]);
    assert!(from_csv.1[0].1.contains("Fx is NaN"), "{from_csv:?}");
    assert_eq!(rejected(&out), from_csv);
}
