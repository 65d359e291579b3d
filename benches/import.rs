//! `wtdaq import csv` of a large table, side by side with polars.
//!
//! A pandas-style load-cell table (index, `time`, `Fx (N)` … `Tz (N·m)`; 10 kHz,
//! about 500 MB) is written once; then `import_csv` turns it into a run's
//! `loadcell.csv`, and `benches/polars_import.py` has polars read the same
//! table and write the same columns, in the same run of the bench. Both
//! leave the file on disk (wtdaq's run writer syncs before it renames the
//! stream into the run; the polars script calls `fsync` and says how long
//! that took). Before each timed run the machine's dirty pages are synced
//! (`sync`), the other side's output is already deleted (neither pays for
//! the other's writing or freeing), and the table is read once untimed
//! (both read it from the page cache). The load
//! of the machine (`/proc/loadavg`) is printed beside the figures: the
//! machine may be shared. Rows are counted on both sides, so neither can
//! look fast by skipping.
//!
//! `cargo bench --bench import [-- --mb N] [--runs N]` (default 500 MB,
//! 3 runs of each, interleaved; medians printed). `--keep FILE`
//! writes the table to FILE (and leaves it); `--table FILE` times that table
//! instead of writing one; `--no-polars` skips the peer (for a profile).

use std::io::Write;
use std::path::Path;
use std::process::Command;
use std::time::Instant;

use wtdaq::import::csv::{CsvOptions, import_csv};
use wtdaq::import::{ImportOptions, Stream};

#[path = "common/cpu.rs"]
mod cpu;
use cpu::cpu_s;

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

/// The data rows of a table written by [`write_table`] (its lines less the header).
fn count_rows(path: &Path) -> std::io::Result<u64> {
    let bytes = std::fs::read(path)?;
    Ok(bytes.iter().filter(|&&b| b == b'\n').count() as u64 - 1)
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
    // `--table FILE`: time an existing table (written by an earlier run with
    // `--keep FILE`) instead of writing one: for profiling the import alone.
    let given = args.iter().position(|a| a == "--table").and_then(|k| args.get(k + 1));
    let keep = args.iter().position(|a| a == "--keep").and_then(|k| args.get(k + 1));
    let (table, rows) = match (given, keep) {
        (Some(t), _) => {
            let t = std::path::PathBuf::from(t);
            let rows = count_rows(&t).expect("read the table");
            (t, rows)
        }
        (None, Some(k)) => {
            let t = std::path::PathBuf::from(k);
            (t.clone(), write_table(&t, mb).expect("write the table"))
        }
        (None, None) => {
            let t = dir.path().join("table.csv");
            (t.clone(), write_table(&t, mb).expect("write the table"))
        }
    };
    let no_peer = args.iter().any(|a| a == "--no-polars");
    let size = std::fs::metadata(&table).map(|m| m.len()).unwrap_or(0) as f64 / 1e6;
    println!("table: {rows} rows, {size:.0} MB; load before: {}", loadavg());

    let runs: usize = args
        .iter()
        .position(|a| a == "--runs")
        .and_then(|k| args.get(k + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(3)
        .max(1);
    // Interleaved: wtdaq, polars, wtdaq, polars, …; so both see the same load.
    let (mut ours, mut peer, mut peer_fsync) = (Vec::new(), Vec::new(), Vec::new());
    for r in 0..runs {
        let run = dir.path().join("c").join(format!("r{r}"));
        // Each timed run starts with nothing of the one before still being
        // written or freed (both sides: deleting 400 MB is disk work too).
        quiet_disk();
        warm(&table);
        let (t, c) = (Instant::now(), cpu_s(true));
        let opts = ImportOptions::new(Stream::Loadcell, Vec::new());
        let s = import_csv(&table, &run, &opts, &CsvOptions::default()).expect("import");
        let (wall, cpu) = (t.elapsed().as_secs_f64(), cpu_s(true) - c);
        assert_eq!(s.samples, rows);
        println!(
            "wtdaq import csv: {wall:.2} s ({:.0} MB/s), CPU {cpu:.2} s; load: {}",
            size / wall,
            loadavg()
        );
        ours.push((wall, cpu));
        let _ = std::fs::remove_dir_all(&run);
        if no_peer {
            continue;
        }
        let out = dir.path().join("polars.csv");
        // Not in polars' time: truncating the last run's file, as wtdaq's
        // run folder is removed outside its time.
        let _ = std::fs::remove_file(&out);
        quiet_disk();
        warm(&table);
        let (t, c) = (Instant::now(), cpu_s(false));
        match Command::new("python3").arg("benches/polars_import.py").arg(&table).arg(&out).output() {
            Ok(o) if o.status.success() => {
                let (wall, cpu) = (t.elapsed().as_secs_f64(), cpu_s(false) - c);
                let text = String::from_utf8_lossy(&o.stdout);
                let n: u64 = text.lines().next().and_then(|l| l.trim().parse().ok()).unwrap_or(0);
                assert_eq!(n, rows, "polars read every row");
                let fsync_s: f64 = text
                    .lines()
                    .find_map(|l| l.strip_prefix("fsync_s "))
                    .and_then(|v| v.trim().parse().ok())
                    .unwrap_or(f64::NAN);
                println!(
                    "polars read_csv + write_csv + fsync: {wall:.2} s ({:.0} MB/s; {fsync_s:.2} s of it the fsync), CPU {cpu:.2} s; load: {}",
                    size / wall,
                    loadavg()
                );
                peer.push((wall, cpu));
                peer_fsync.push((fsync_s, 0.0));
            }
            Ok(o) => {
                println!("polars failed: {}", String::from_utf8_lossy(&o.stderr));
                return;
            }
            Err(e) => {
                println!("cannot run python3 ({e}); pip install polars");
                return;
            }
        }
    }
    let median = |v: &[(f64, f64)], f: fn(&(f64, f64)) -> f64| {
        let mut x: Vec<f64> = v.iter().map(f).collect();
        x.sort_by(f64::total_cmp);
        x[x.len() / 2]
    };
    let (w, c) = (median(&ours, |x| x.0), median(&ours, |x| x.1));
    println!("wtdaq median of {runs}: {w:.2} s wall, {c:.2} s CPU ({:.0} MB/s)", size / w);
    if !peer.is_empty() {
        let (pw, pc) = (median(&peer, |x| x.0), median(&peer, |x| x.1));
        let pf = median(&peer_fsync, |x| x.0);
        println!(
            "polars median of {runs}: {pw:.2} s wall ({pf:.2} s of it the fsync), {pc:.2} s CPU ({:.0} MB/s)",
            size / pw
        );
        println!("wtdaq is {:.2}x polars in wall time, {:.2}x in CPU time", pw / w, pc / c);
    }
}

/// Read `table` once, untimed, so that both sides read it from the page
/// cache (this machine's cache has been seen to lose it between runs).
fn warm(table: &Path) {
    if let Ok(mut f) = std::fs::File::open(table) {
        let _ = std::io::copy(&mut f, &mut std::io::sink());
    }
}

/// `sync`: every dirty page of the machine on disk before a timed run, so
/// that neither side pays for the other's writes.
fn quiet_disk() {
    let _ = Command::new("sync").status();
}
