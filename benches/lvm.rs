//! LabVIEW Measurement reader and import benchmark: a thesis-sized load-cell
//! file (10 kHz, six channels, 60 s: 600 000 rows) is written once, then read
//! row by row with `LvmReader` and imported as a run's `loadcell.csv` with
//! `lvm::import_lvm`, and both are timed.
//!
//! Why a benchmark and not a test: speed depends on the machine and on who
//! else is using it, so it is measured on demand (`cargo bench --bench lvm`)
//! and the figures go in docs/lvm.md, never asserted. The row counts are
//! checked, so a reader that skips rows cannot look fast.

use std::io::Write;
use std::path::Path;
use std::time::Instant;

use wtdaq::import::lvm::{self, ImportOptions, LvmReader, Stream, parse_map};

/// Channels of the file, as the thesis VI names them, and their units.
const CHANNELS: [(&str, &str); 6] =
    [("Fx", "lbf"), ("Fy", "lbf"), ("Fz", "lbf"), ("Tx", "lbf-in"), ("Ty", "lbf-in"), ("Tz", "lbf-in")];
/// How the import maps the file's channels onto the run's columns.
const LC_MAP: &str = "fx_lbf=Fx,fy_lbf=Fy,fz_lbf=Fz,tx_lbfin=Tx,ty_lbfin=Ty,tz_lbfin=Tz";
/// Rows: 60 s at 10 kHz.
const ROWS: usize = 600_000;
/// Sample interval, s.
const DX_S: f64 = 1e-4;

/// The LabVIEW header of a one-segment, tab-separated file of `CHANNELS`.
fn header(n_rows: usize) -> String {
    let n = CHANNELS.len();
    let (date, time) = ("2019/03/14", "10:02:00.25");
    let row = |tag: &str, v: &str| format!("{tag}{}\t\n", format!("\t{v}").repeat(n));
    let mut s = format!(
        "LabVIEW Measurement\t\nWriter_Version\t2\nReader_Version\t2\nSeparator\tTab\nDecimal_Separator\t.\n\
         Multi_Headings\tYes\nX_Columns\tNo\nTime_Pref\tRelative\nOperator\tShah\nDate\t{date}\nTime\t{time}\n\
         ***End_of_Header***\t\n\t\nChannels\t{n}{}\n",
        "\t".repeat(n)
    );
    s += &row("Samples", &n_rows.to_string());
    s += &row("Date", date);
    s += &row("Time", time);
    s += "Y_Unit_Label";
    for (_, u) in CHANNELS {
        s += "\t";
        s += u;
    }
    s += "\t\n";
    s += &row("X_Dimension", "Time");
    s += &row("X0", "0.0000000000000000E+0");
    s += &row("Delta_X", &format!("{DX_S:.6E}"));
    s += &format!("***End_of_Header***{}\nX_Value", "\t".repeat(n + 1));
    for (name, _) in CHANNELS {
        s += "\t";
        s += name;
    }
    s + "\tComment\n"
}

/// Write the file: smooth made-up loads, six decimals as LabVIEW prints them.
fn write_file(path: &Path) -> std::io::Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    f.write_all(header(ROWS).as_bytes())?;
    for i in 0..ROWS {
        let x = i as f64 * DX_S;
        writeln!(
            f,
            "\t{:.6}\t{:.6}\t{:.6}\t{:.6}\t{:.6}\t{:.6}",
            (x * 3.1).sin(),
            0.2 + 0.01 * (x * 7.0).cos(),
            -0.5,
            0.01 * x,
            -0.02,
            (x * 0.3).sin()
        )?;
    }
    f.flush()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    if std::env::args().any(|a| a == "--list") {
        return Ok(());
    }
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("big.lvm");
    write_file(&path)?;
    let bytes = std::fs::metadata(&path)?.len() as f64;

    let t = Instant::now();
    let mut r = LvmReader::open(&path)?;
    r.next_segment()?;
    let mut rows = 0usize;
    while r.next_row()?.is_some() {
        rows += 1;
    }
    let read_s = t.elapsed().as_secs_f64();
    if rows != ROWS {
        return Err(format!("read {rows} rows, wrote {ROWS}").into());
    }

    let t = Instant::now();
    let opts = ImportOptions::new(Stream::Loadcell, parse_map(LC_MAP)?);
    let s = lvm::import_lvm(&path, &dir.path().join("c").join("r"), &opts)?;
    let import_s = t.elapsed().as_secs_f64();
    if s.samples != ROWS as u64 {
        return Err(format!("imported {} samples, wrote {ROWS}", s.samples).into());
    }
    println!(
        "{:.1} MB, {ROWS} rows: read {:.3} s ({:.2} M rows/s, {:.0} MB/s); import {:.3} s ({:.2} M rows/s)",
        bytes / 1e6,
        read_s,
        ROWS as f64 / read_s / 1e6,
        bytes / read_s / 1e6,
        import_s,
        ROWS as f64 / import_s / 1e6
    );
    Ok(())
}
