//! `wtdaq import csv` of a large table, side by side with polars.
//!
//! A pandas-style load-cell table (index, `time`, `Fx (N)` … `Tz (N·m)`; 10 kHz,
//! about 500 MB) is written once; then `import_csv` turns it into a run's
//! `loadcell.csv`, and `benches/polars_import.py` has polars read the same
//! table and write the same columns, in the same run of the bench. The load
//! of the machine (`/proc/loadavg`) is printed beside the figures: the
//! machine may be shared. Rows are counted on both sides, so neither can
//! look fast by skipping.
//!
//! `cargo bench --bench import [-- --mb N]` (default 500).

use std::io::Write;
use std::path::Path;
use std::process::Command;
use std::time::Instant;

use wtdaq::import::csv::{CsvOptions, import_csv};
use wtdaq::import::{ImportOptions, Stream};

fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .unwrap_or_default()
        .split_whitespace()
        .take(3)
        .collect::<Vec<_>>()
        .join(" ")
}

/// Write about `mb` MB of table; returns the rows.
fn write_table(path: &Path, mb: u64) -> std::io::Result<u64> {
    let mut f = std::io::BufWriter::with_capacity(1 << 20, std::fs::File::create(path)?);
    writeln!(f, ",time,Fx (N),Fy (N),Fz (N),Tx (N·m),Ty (N·m),Tz (N·m)")?;
    let (mut bytes, mut i) = (0u64, 0u64);
    let mut line = String::new();
    while bytes < mb * 1_000_000 {
        use std::fmt::Write as _;
        let t = i as f64 * 1e-4;
        line.clear();
        let _ = write!(line, "{i},{t}");
        for k in 0..6 {
            let v = (k as f64 + 1.0) * (0.37 * t + k as f64).sin() * 12.5;
            let _ = write!(line, ",{v:.9}");
        }
        line.push('\n');
        f.write_all(line.as_bytes())?;
        bytes += line.len() as u64;
        i += 1;
    }
    f.flush()?;
    Ok(i)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mb = args
        .iter()
        .position(|a| a == "--mb")
        .and_then(|k| args.get(k + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(500);
    let dir = tempfile::tempdir().expect("temp dir");
    let table = dir.path().join("table.csv");
    let rows = write_table(&table, mb).expect("write the table");
    let size = std::fs::metadata(&table).map(|m| m.len()).unwrap_or(0) as f64 / 1e6;
    println!("table: {rows} rows, {size:.0} MB; load before: {}", loadavg());

    let run = dir.path().join("c").join("r1");
    let t = Instant::now();
    let s =
        import_csv(&table, &run, &ImportOptions::new(Stream::Loadcell, Vec::new()), &CsvOptions::default())
            .expect("import");
    let ours = t.elapsed().as_secs_f64();
    assert_eq!(s.samples, rows);
    println!("wtdaq import csv: {ours:.2} s ({:.0} MB/s); load: {}", size / ours, loadavg());

    let out = dir.path().join("polars.csv");
    let t = Instant::now();
    match Command::new("python3").arg("benches/polars_import.py").arg(&table).arg(&out).output() {
        Ok(o) if o.status.success() => {
            let peer = t.elapsed().as_secs_f64();
            let n: u64 = String::from_utf8_lossy(&o.stdout).trim().parse().unwrap_or(0);
            assert_eq!(n, rows, "polars read every row");
            println!(
                "polars read_csv + write_csv: {peer:.2} s ({:.0} MB/s); load: {}",
                size / peer,
                loadavg()
            );
            println!("wtdaq is {:.2}x polars", peer / ours);
        }
        Ok(o) => println!("polars failed: {}", String::from_utf8_lossy(&o.stderr)),
        Err(e) => println!("cannot run python3 ({e}); pip install polars"),
    }
}
