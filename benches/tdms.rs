//! TDMS reader benchmark: a LabVIEW-style hour at 10 kHz, six float64
//! channels (36 M values each, ≈ 1.7 GB), written once to
//! `target/tdms-bench/hour.tdms` as LabVIEW writes a steady log (one
//! segment per second: the first with metadata, the rest raw data only).
//!
//! Timed, side by side in the same run:
//! 1. wtdaq's reader: open (the metadata pass) and every value of the six
//!    channels decoded to f64, in 64 Ki-value chunks;
//! 2. the same, then each row written as CSV (`t_s` and six columns) with
//!    the `csv` crate — the shape of an import's output;
//! 3. `wtdaq import tdms` itself (the library call): the run's
//!    `loadcell.csv` through the run writer, with its checks and sidecar;
//! 4. npTDMS reading the file into numpy (`benches/tdms_nptdms.py`), and
//!    npTDMS + pandas writing the same CSV (`--csv`), if Python has them.
//!
//! The sums of every channel are compared between wtdaq and npTDMS, so a
//! reader that skips values cannot look fast. Peak RSS is read from
//! `getrusage` (this process; the Python script reports its own).
//!
//! `cargo bench --bench tdms`. `TDMS_BENCH_SECONDS=N` writes an N-second
//! file instead (default 3600); `TDMS_BENCH_CSV=0` skips the CSV legs,
//! `TDMS_BENCH_PEERS=0` the Python ones (npTDMS + pandas takes minutes).
//! Figures go in docs/tdms.md with the machine's load, never asserted.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use wtdaq::import::tdms::TdmsFile;

const RATE_HZ: usize = 10_000;
const CHANNELS: [&str; 6] = ["Fx", "Fy", "Fz", "Tx", "Ty", "Tz"];

fn le_str(s: &str) -> Vec<u8> {
    let mut v = (s.len() as u32).to_le_bytes().to_vec();
    v.extend_from_slice(s.as_bytes());
    v
}

/// The first segment's metadata: root, group, six f64 channels of `n` values with timing.
fn metadata(n: u64) -> Vec<u8> {
    let mut m = Vec::new();
    m.extend_from_slice(&(2 + CHANNELS.len() as u32).to_le_bytes());
    m.extend(le_str("/"));
    m.extend_from_slice(&u32::MAX.to_le_bytes());
    m.extend_from_slice(&1u32.to_le_bytes());
    m.extend(le_str("name"));
    m.extend_from_slice(&0x20u32.to_le_bytes());
    m.extend(le_str("bench hour"));
    m.extend(le_str("/'Load cell'"));
    m.extend_from_slice(&u32::MAX.to_le_bytes());
    m.extend_from_slice(&0u32.to_le_bytes());
    for c in CHANNELS {
        m.extend(le_str(&format!("/'Load cell'/'{c}'")));
        m.extend_from_slice(&20u32.to_le_bytes());
        m.extend_from_slice(&10u32.to_le_bytes());
        m.extend_from_slice(&1u32.to_le_bytes());
        m.extend_from_slice(&n.to_le_bytes());
        m.extend_from_slice(&2u32.to_le_bytes());
        m.extend(le_str("unit_string"));
        m.extend_from_slice(&0x20u32.to_le_bytes());
        m.extend(le_str("N"));
        m.extend(le_str("wf_increment"));
        m.extend_from_slice(&10u32.to_le_bytes());
        m.extend_from_slice(&(1.0 / RATE_HZ as f64).to_le_bytes());
    }
    m
}

fn write_file(path: &Path, seconds: usize) -> std::io::Result<()> {
    let mut f = std::io::BufWriter::with_capacity(1 << 20, std::fs::File::create(path)?);
    let meta = metadata(RATE_HZ as u64);
    let data_len = (RATE_HZ * CHANNELS.len() * 8) as u64;
    let mut block = Vec::with_capacity(data_len as usize);
    for s in 0..seconds {
        let (toc, m): (u32, &[u8]) = if s == 0 { (0b1110, &meta) } else { (0b1000, &[]) };
        f.write_all(b"TDSm")?;
        f.write_all(&toc.to_le_bytes())?;
        f.write_all(&4713u32.to_le_bytes())?;
        f.write_all(&(m.len() as u64 + data_len).to_le_bytes())?;
        f.write_all(&(m.len() as u64).to_le_bytes())?;
        f.write_all(m)?;
        block.clear();
        for (c, _) in CHANNELS.iter().enumerate() {
            for i in 0..RATE_HZ {
                let t = (s * RATE_HZ + i) as f64 / RATE_HZ as f64;
                let v = (c as f64 + 1.0) * 10.0
                    + (t * (0.5 + c as f64)).sin()
                    + ((i * 7919 + c) % 1000) as f64 * 1e-4;
                block.extend_from_slice(&v.to_le_bytes());
            }
        }
        f.write_all(&block)?;
    }
    f.flush()
}

fn peak_rss_mb() -> f64 {
    // SAFETY: getrusage fills the struct it is given; a zeroed rusage is valid.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: RUSAGE_SELF with a valid pointer.
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    u.ru_maxrss as f64 / 1024.0
}

fn read_all(path: &Path, csv_out: Option<&Path>) -> (f64, Vec<f64>, u64) {
    let t0 = Instant::now();
    let file = TdmsFile::open(path).expect("open");
    let ids: Vec<_> = CHANNELS.iter().map(|c| file.find("Load cell", c).unwrap()).collect();
    let dt = file.channel(ids[0]).timing.unwrap().increment_s;
    let mut r = file.read_f64(&ids, 1 << 16).unwrap();
    let mut cols = vec![Vec::new(); ids.len()];
    let mut sums = vec![0.0; ids.len()];
    let mut rows = 0u64;
    let mut w = csv_out.map(|p| {
        let mut w = csv::Writer::from_writer(std::io::BufWriter::with_capacity(
            1 << 20,
            std::fs::File::create(p).unwrap(),
        ));
        let mut h = vec!["t_s".to_string()];
        h.extend(CHANNELS.iter().map(|c| format!("{}_n", c.to_lowercase())));
        w.write_record(&h).unwrap();
        w
    });
    let mut fields: Vec<String> = vec![String::new(); 7];
    while let Ok(n) = r.next_chunk(&mut cols) {
        if n == 0 {
            break;
        }
        for (s, c) in sums.iter_mut().zip(&cols) {
            *s += c.iter().sum::<f64>();
        }
        if let Some(w) = w.as_mut() {
            use std::fmt::Write as _;
            for i in 0..n {
                fields[0].clear();
                write!(fields[0], "{}", ((rows + i as u64) as f64) * dt).unwrap();
                for (k, c) in cols.iter().enumerate() {
                    fields[k + 1].clear();
                    write!(fields[k + 1], "{}", c[i]).unwrap();
                }
                w.write_record(&fields).unwrap();
            }
        }
        rows += n as u64;
    }
    if let Some(mut w) = w {
        w.flush().unwrap();
    }
    (t0.elapsed().as_secs_f64(), sums, rows)
}

fn python_peer(path: &Path, csv_out: Option<&Path>) -> Option<String> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/tdms_nptdms.py");
    let mut cmd = Command::new("python3");
    cmd.arg(script).arg(path);
    if let Some(c) = csv_out {
        cmd.arg("--csv").arg(c);
    }
    match cmd.output() {
        Ok(o) if o.status.success() => Some(String::from_utf8_lossy(&o.stdout).into_owned()),
        Ok(o) => {
            eprintln!("npTDMS peer failed: {}", String::from_utf8_lossy(&o.stderr));
            None
        }
        Err(e) => {
            eprintln!("npTDMS peer not run: {e}");
            None
        }
    }
}

fn main() {
    let seconds: usize =
        std::env::var("TDMS_BENCH_SECONDS").ok().and_then(|s| s.parse().ok()).unwrap_or(3600);
    let csv_legs = std::env::var("TDMS_BENCH_CSV").map_or(true, |v| v != "0");
    let peers = std::env::var("TDMS_BENCH_PEERS").map_or(true, |v| v != "0");
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/tdms-bench");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("hour-{seconds}s.tdms"));
    if !path.exists() {
        let t = Instant::now();
        write_file(&path, seconds).unwrap();
        println!("wrote {} in {:.1} s", path.display(), t.elapsed().as_secs_f64());
    }
    let bytes = std::fs::metadata(&path).unwrap().len();
    println!(
        "file: {:.2} GB, {} s at {RATE_HZ} Hz × {} channels",
        bytes as f64 / 1e9,
        seconds,
        CHANNELS.len()
    );
    // Warm the page cache the same way for both readers.
    let _ = read_all(&path, None);
    let (secs, sums, rows) = read_all(&path, None);
    assert_eq!(rows, (seconds * RATE_HZ) as u64);
    println!(
        "wtdaq read: {secs:.2} s ({:.0} MB/s), peak RSS so far {:.0} MB",
        bytes as f64 / 1e6 / secs,
        peak_rss_mb()
    );
    let csv_path = dir.join("wtdaq.csv");
    if csv_legs {
        let (csecs, _, _) = read_all(&path, Some(&csv_path));
        println!("wtdaq read + CSV: {csecs:.2} s, peak RSS {:.0} MB", peak_rss_mb());
    }
    if let Some(out) = python_peer(&path, None).filter(|_| peers) {
        print!("npTDMS → numpy: {out}");
        let want: Vec<f64> = out
            .lines()
            .find_map(|l| l.strip_prefix("sums "))
            .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
            .unwrap_or_default();
        for (a, b) in sums.iter().zip(&want) {
            assert!((a - b).abs() <= 1e-7 * a.abs(), "sums differ: wtdaq {a} npTDMS {b}");
        }
        println!("sums agree with npTDMS ({} channels)", want.len());
    }
    if csv_legs
        && peers
        && let Some(out) = python_peer(&path, Some(&dir.join("pandas.csv")))
    {
        print!("npTDMS + pandas → CSV: {out}");
    }
    if csv_legs {
        // The real thing: `wtdaq import tdms` into a run (the run writer's
        // loadcell.csv, checks, sidecar, run.toml), through the library.
        let run = dir.join("import").join("hour-a0");
        let _ = std::fs::remove_dir_all(dir.join("import"));
        let map: Vec<(String, String)> = CHANNELS
            .iter()
            .zip(["fx_n", "fy_n", "fz_n", "tx_nm", "ty_nm", "tz_nm"])
            .map(|(c, col)| (col.to_owned(), format!("Load cell/{c}")))
            .collect();
        let opts = wtdaq::import::ImportOptions::new(wtdaq::import::Stream::Loadcell, map);
        let t = Instant::now();
        let s = wtdaq::import::tdms::import_tdms(&path, &run, &opts).expect("import tdms");
        let isecs = t.elapsed().as_secs_f64();
        assert_eq!(s.samples, rows);
        let out_mb = std::fs::metadata(run.join("loadcell.csv")).map_or(0, |m| m.len()) as f64 / 1e6;
        println!(
            "wtdaq import tdms (a run's loadcell.csv, {out_mb:.0} MB): {isecs:.2} s, peak RSS so far {:.0} MB",
            peak_rss_mb()
        );
        let _ = std::fs::remove_dir_all(dir.join("import"));
    }
    let _ = std::fs::remove_file(&csv_path);
    let _ = std::fs::remove_file(dir.join("pandas.csv"));
}
