//! The one way a run's streams are read: [`read_run`].
//!
//! A run is a folder of CSV files or a run of a Parquet archive
//! (`<archive>/<run_id>`, docs/archive.md). Whichever it is, `read_run`
//! reads its `run.toml`, both streams at once (into [`Binned`] columns of
//! [`super::bins`]) and its events, and hands back the same bins bit for
//! bit. The ways of reading are private details of this file:
//!
//! - CSV, exact: the csv-crate readers ([`LoadcellReader`],
//!   [`TunnelReader`]), one row at a time; they name the line and column of
//!   anything malformed, and they are the reference the others agree with.
//! - CSV, fast (the default): the load cell in parallel chunks
//!   (`parallel`, its lines parsed by `fast`), the tunnel in blocks
//!   (`fast_tunnel`). Either declines what it is not sure of, and the
//!   exact reader then reads the file from its start, so the fast path only
//!   ever changes how fast a file is read, never what is read from it.
//!   [`CsvPath::Exact`] skips it (the equivalence tests compare the two).
//! - Parquet: the archive reader (`parquet`), batches of columns binned
//!   column by column.
//!
//! Binning happens here, in the record layer, because the bins are what
//! every reader yields: the reduction, the report and the live console
//! take them from below and nothing here knows what is done with them.

use std::path::{Path, PathBuf};

use super::bins::{
    Binned, LoadcellBin, SampleLimits, TunnelBin, add_loadcell, add_loadcell_columns, add_loadcell_rows,
    add_tunnel, collect_warnings,
};
use super::parallel::{PARALLEL_CHUNK_BYTES, read_loadcell_parallel_checked};
use super::parquet::{self, ArchiveRun};
use super::{EventRow, LoadcellReader, TunnelReader, fast_tunnel, read_events};
use crate::record::time_axis::TimeAxisGuard;
use crate::record::{self, RecordError, RunMeta};

/// How CSV streams are read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum CsvPath {
    /// The fast path where it applies, the exact reader where it declines.
    Fast,
    /// The exact reader only.
    #[cfg_attr(not(test), allow(dead_code))]
    Exact,
}

/// How [`read_run`] reads a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ReadOptions {
    /// Bin width, s.
    pub(crate) bin_s: f64,
    /// How CSV streams are read.
    pub(crate) csv: CsvPath,
    /// Size of the parallel load-cell reader's chunks, bytes (a file under
    /// two chunks is read sequentially; the tests make it small).
    pub(crate) chunk_bytes: u64,
}

impl ReadOptions {
    /// Bins of `bin_s` seconds, CSV by the fast path.
    pub(crate) fn binned(bin_s: f64) -> ReadOptions {
        ReadOptions { bin_s, csv: CsvPath::Fast, chunk_bytes: PARALLEL_CHUNK_BYTES }
    }
}

/// What one run's files give: its `run.toml`, both streams binned, its events.
pub(crate) type RunData = (RunMeta, Binned<LoadcellBin>, Binned<TunnelBin>, Vec<EventRow>);

/// The two stream files of a run folder, or of a run of an archive.
pub(crate) fn stream_files(run_dir: &Path) -> [PathBuf; 2] {
    match ArchiveRun::of(run_dir) {
        Some(run) => [run.part("loadcell"), run.part("tunnel")],
        None => [run_dir.join(record::LOADCELL_CSV), run_dir.join(record::TUNNEL_CSV)],
    }
}

/// Read a run: a run folder of CSV files, or `<archive>/<run_id>` naming a
/// run of a Parquet archive ([`ArchiveRun::of`]). `limits_of` gives the
/// sample limits once the run's `run.toml` is read; samples outside them are
/// left out and counted. Both streams are read at once; `progress` is
/// called with bytes read now and then.
pub(crate) fn read_run(
    run_dir: &Path,
    opts: &ReadOptions,
    limits_of: impl FnOnce(&RunMeta) -> SampleLimits,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<RunData, RecordError> {
    if let Some(run) = ArchiveRun::of(run_dir) {
        let meta = parquet::read_meta(&run)?;
        let limits = limits_of(&meta);
        let (lp, tp) = (run.part("loadcell"), run.part("tunnel"));
        let (lc, tn) = rayon::join(
            || bin_loadcell_parquet(&lp, opts.bin_s, &limits),
            || bin_tunnel_parquet(&tp, opts.bin_s, &limits),
        );
        let (lc, tn) = (lc?, tn?);
        progress(lc.bytes + tn.bytes);
        let events = parquet::read_events(&run.part("events"))?;
        return Ok((meta, lc, tn, events));
    }
    let meta = RunMeta::load(run_dir)?;
    let limits = limits_of(&meta);
    let lpath = run_dir.join(record::LOADCELL_CSV);
    let tpath = run_dir.join(record::TUNNEL_CSV);
    let (lc, tn) = rayon::join(
        || bin_loadcell_csv(&lpath, opts, Some(&limits), progress),
        || bin_tunnel_csv(&tpath, opts, &limits),
    );
    let (lc, tn) = (lc?, tn?);
    progress(tn.bytes);
    let (events, _) = read_events(&run_dir.join(record::EVENTS_CSV))?;
    Ok((meta, lc, tn, events))
}

/// Read a `loadcell.csv` into bins, leaving out (and counting) the samples
/// outside `limits` (`None`: a strict read, every sample finite or an error).
///
/// By the fast path, a large file is parsed in parallel chunks and binned
/// here in file order, so every bin sums its samples in the same order as a
/// sequential read and the bins are bit-for-bit the same; a file the
/// parallel reader declines (small, or with anything it is unsure of) is
/// read sequentially by the exact reader, which also gives the exact error.
fn bin_loadcell_csv(
    path: &Path,
    opts: &ReadOptions,
    limits: Option<&SampleLimits>,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Binned<LoadcellBin>, RecordError> {
    let bin_s = opts.bin_s;
    if opts.csv == CsvPath::Exact {
        return bin_loadcell_exact(path, bin_s, limits, progress);
    }
    let mut out = Binned { bin_s, ..Default::default() };
    let parallel = read_loadcell_parallel_checked(path, opts.chunk_bytes, limits, &mut |samples, bytes| {
        add_loadcell_rows(&mut out, samples);
        progress(bytes);
    })?;
    // Declined (or something is wrong): start again, sequentially.
    let Some(summary) = parallel else { return bin_loadcell_exact(path, bin_s, limits, progress) };
    out.samples = summary.rows;
    if let Some(l) = limits {
        for (line, t_s, ft) in summary.rejected_first {
            out.reject(line, t_s, l.loadcell_reason(&ft).unwrap_or_default());
        }
        out.rejected = summary.rejected;
    }
    out.bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    collect_warnings(&mut out, &summary.warnings);
    Ok(out)
}

/// A `loadcell.csv` into bins by the exact reader, one row at a time.
fn bin_loadcell_exact(
    path: &Path,
    bin_s: f64,
    limits: Option<&SampleLimits>,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Binned<LoadcellBin>, RecordError> {
    let mut out = Binned { bin_s, ..Default::default() };
    let mut r = LoadcellReader::open(path)?;
    if limits.is_some() {
        r = r.lenient();
    }
    let mut since = 0u64;
    while let Some(s) = r.next_sample()? {
        if let Some(why) = limits.and_then(|l| l.loadcell_reason(&s.ft)) {
            out.reject(r.line(), s.t_s, why);
            continue;
        }
        add_loadcell(&mut out, s.t_s, &s.ft);
        since += 1;
        if since == 65_536 {
            progress(since * 60);
            since = 0;
        }
    }
    out.samples = r.rows();
    out.bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    collect_warnings(&mut out, r.warnings());
    Ok(out)
}

/// Read a `tunnel.csv` into bins, leaving out (and counting) the samples
/// outside `limits` ([`SampleLimits::FINITE`]: a strict read).
///
/// By the fast path, plain files go by `fast_tunnel`; one it declines is
/// read again, from the start, by the exact [`TunnelReader`], which gives
/// the same samples or the located error. Every timestamp read (rejected
/// samples too) is checked by a [`TimeAxisGuard`] in the same pass, and its
/// report kept in [`Binned::clock`]: the tunnel file is read once.
fn bin_tunnel_csv(
    path: &Path,
    opts: &ReadOptions,
    limits: &SampleLimits,
) -> Result<Binned<TunnelBin>, RecordError> {
    let checked = *limits != SampleLimits::FINITE;
    let bin_s = opts.bin_s;
    if opts.csv == CsvPath::Fast {
        let mut out = Binned { bin_s, ..Default::default() };
        let mut guard = TimeAxisGuard::new(path);
        let fast = fast_tunnel::read_tunnel_fast(path, &mut |line, s| {
            guard.check(line, s.t_s);
            if !checked || limits.tunnel_ok(s) {
                add_tunnel(&mut out, s);
            } else if let Some(why) = limits.tunnel_reason(s) {
                out.reject(line, s.t_s, why);
            }
        })?;
        if let Some(sum) = fast {
            out.samples = sum.rows;
            out.bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
            out.clock = Some(guard.finish());
            collect_warnings(&mut out, &sum.warnings);
            return Ok(out);
        }
    }
    let mut r = TunnelReader::open(path)?;
    if checked {
        r = r.lenient();
    }
    let mut out = Binned { bin_s, ..Default::default() };
    let mut guard = TimeAxisGuard::new(path);
    while let Some(s) = r.next_sample()? {
        guard.check(r.line(), s.t_s);
        if checked && let Some(why) = limits.tunnel_reason(&s) {
            out.reject(r.line(), s.t_s, why);
            continue;
        }
        add_tunnel(&mut out, &s);
    }
    out.samples = r.rows();
    out.bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    out.clock = Some(guard.finish());
    collect_warnings(&mut out, r.warnings());
    Ok(out)
}

/// Read an archived load-cell stream (docs/archive.md) into bins: the same
/// samples in the same order as from the CSV, so the same bins bit for bit.
/// A batch with every sample within `limits` (the common case) is binned
/// column by column; any other batch sample by sample.
///
/// Samples outside `limits` are left out and counted as on the CSV path;
/// a rejected sample is named by the line it had in the CSV the archive was
/// exported from (row + 2: the header is line 1).
fn bin_loadcell_parquet(
    path: &Path,
    bin_s: f64,
    limits: &SampleLimits,
) -> Result<Binned<LoadcellBin>, RecordError> {
    let mut out = Binned { bin_s, ..Default::default() };
    let sum = parquet::read_loadcell(path, &mut |b| {
        // Whole bins' runs by columns while every sample passes; from the
        // first run with one that does not, sample by sample.
        let Some(from) = add_loadcell_columns(&mut out, b.t_s, b.ft, b.scale, limits) else {
            return;
        };
        for (i, &t) in b.t_s.iter().enumerate().skip(from) {
            let ft = b.row(i);
            match limits.loadcell_reason(&ft) {
                Some(why) => out.reject(b.first_line + i as u64, t, why),
                None => add_loadcell(&mut out, t, &ft),
            }
        }
    })?;
    out.samples = sum.rows;
    out.bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    collect_warnings(&mut out, &sum.warnings);
    Ok(out)
}

/// Read an archived tunnel stream into bins.
fn bin_tunnel_parquet(
    path: &Path,
    bin_s: f64,
    limits: &SampleLimits,
) -> Result<Binned<TunnelBin>, RecordError> {
    let mut out = Binned { bin_s, ..Default::default() };
    let mut row = 0u64;
    let sum = parquet::read_tunnel(path, &mut |s| {
        row += 1;
        match if limits.tunnel_ok(s) { None } else { limits.tunnel_reason(s) } {
            Some(why) => out.reject(row + 1, s.t_s, why),
            None => add_tunnel(&mut out, s),
        }
    })?;
    out.samples = sum.rows;
    out.bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    collect_warnings(&mut out, &sum.warnings);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::TunnelConfig;
    use crate::record::read::bins::Gap;
    use crate::record::read::parallel::read_loadcell_parallel;

    /// As [`bin_loadcell_csv`] by the fast path with chunks of `chunk_bytes`.
    fn bin_loadcell_chunked(
        path: &Path,
        bin_s: f64,
        progress: &(dyn Fn(u64) + Sync),
        chunk_bytes: u64,
        limits: Option<&SampleLimits>,
    ) -> Result<Binned<LoadcellBin>, RecordError> {
        let opts = ReadOptions { chunk_bytes, ..ReadOptions::binned(bin_s) };
        bin_loadcell_csv(path, &opts, limits, progress)
    }

    /// Every sample kept, by the fast path.
    fn bin_loadcell(
        path: &Path,
        bin_s: f64,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Binned<LoadcellBin>, RecordError> {
        bin_loadcell_chunked(path, bin_s, progress, PARALLEL_CHUNK_BYTES, None)
    }

    /// A tunnel file by the fast path, samples outside `limits` left out.
    fn bin_tunnel_checked(
        path: &Path,
        bin_s: f64,
        limits: &SampleLimits,
    ) -> Result<Binned<TunnelBin>, RecordError> {
        bin_tunnel_csv(path, &ReadOptions::binned(bin_s), limits)
    }

    /// A strict read of a tunnel file.
    fn bin_tunnel(path: &Path, bin_s: f64) -> Result<Binned<TunnelBin>, RecordError> {
        bin_tunnel_checked(path, bin_s, &SampleLimits::FINITE)
    }

    #[test]
    fn bins_hold_sums_and_gaps() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("loadcell.csv");
        let mut text = String::from("t_s,seq,fx_n,fy_n,fz_n,tx_nm,ty_nm,tz_nm\n");
        // 100 Hz for 1 s, samples 40..49 lost.
        for k in (0..100).filter(|k| !(40..50).contains(k)) {
            text.push_str(&format!("{},{k},{},1,0,0,0,0\n", k as f64 * 0.01, k as f64));
        }
        std::fs::write(&p, text).unwrap();
        let b = bin_loadcell(&p, 0.1, &|_| {}).unwrap();
        assert_eq!(b.samples, 90);
        assert_eq!(b.lost, 10);
        assert_eq!(b.gaps, vec![Gap { t_s: 0.5, lost: 10 }]);
        assert_eq!(b.bins.len(), 10);
        assert_eq!(b.bins[4].n, 0);
        // Bin 2 holds samples 20..29: mean Fx 24.5, min 20, max 29.
        assert_eq!(b.bins[2].n, 10);
        assert!((b.bins[2].mean()[0] - 24.5).abs() < 1e-12);
        assert_eq!((b.bins[2].min[0], b.bins[2].max[0]), (20.0, 29.0));
        assert_eq!(b.bins.iter().map(|x| x.n).sum::<u32>(), 90);
        assert!((b.bins.iter().map(|x| x.sum[1]).sum::<f64>() - 90.0).abs() < 1e-12);
    }

    /// A 10 kHz-like file with noisy values, gaps and a partial last line.
    fn noisy_file(dir: &Path, rows: usize) -> std::path::PathBuf {
        let p = dir.join("loadcell.csv");
        let mut text = String::from("t_s,seq,fx_lbf,fy_lbf,fz_lbf,tx_lbfin,ty_lbfin,tz_lbfin\n");
        let mut x = 0.123_456_789f64;
        for k in 0..rows {
            if k % 97 == 13 || k % 211 == 0 {
                continue; // lost samples
            }
            x = (x * 3.987_654_321).fract();
            text.push_str(&format!(
                "{:.6},{k},{},{},{},{},0,{}\n",
                k as f64 * 0.0007,
                x - 0.5,
                x * 1e-3,
                -x,
                x / 7.0,
                1.0 / (1.0 + x)
            ));
        }
        text.push_str("0.9,9");
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn parallel_chunks_give_the_same_bins_as_one_pass() {
        let dir = tempfile::tempdir().unwrap();
        let p = noisy_file(dir.path(), 3000);
        let one = bin_loadcell_chunked(&p, 0.01, &|_| {}, u64::MAX, None).unwrap();
        assert!(one.partial_last_line && one.lost > 10 && one.bins.len() > 200);
        // The parallel reader takes this file (it is not falling back).
        assert!(read_loadcell_parallel(&p, 200, &mut |_, _| {}).unwrap().is_some());
        for chunk in [50, 61, 200, 997, 4096, 40_000] {
            let par = bin_loadcell_chunked(&p, 0.01, &|_| {}, chunk, None).unwrap();
            // Bit-for-bit: same sums in the same order.
            assert_eq!(par, one, "chunk {chunk}");
        }
    }

    #[test]
    fn parallel_chunks_report_the_sequential_error() {
        let dir = tempfile::tempdir().unwrap();
        let p = noisy_file(dir.path(), 2000);
        let text = std::fs::read_to_string(&p).unwrap();
        let bad = [
            text.replacen(",1500,", ",1500x,", 1),
            text.replacen("1.050000,1500,", "0.050000,1500,", 1),
            text.replacen(",1500,", ",1499,", 1),
        ];
        for t in bad {
            std::fs::write(&p, &t).unwrap();
            let want = bin_loadcell_chunked(&p, 0.01, &|_| {}, u64::MAX, None).unwrap_err().to_string();
            for chunk in [64, 1000] {
                let got = bin_loadcell_chunked(&p, 0.01, &|_| {}, chunk, None).unwrap_err().to_string();
                assert_eq!(got, want);
            }
            assert!(want.contains("line 1478"), "{want}");
        }
    }

    #[test]
    fn non_physical_samples_are_left_out_with_their_lines_in_both_readers() {
        let dir = tempfile::tempdir().unwrap();
        let p = noisy_file(dir.path(), 3000);
        let text = std::fs::read_to_string(&p).unwrap();
        // Line 1 is the header; corrupt three data lines far apart.
        let mut lines: Vec<String> = text.split('\n').map(String::from).collect();
        let bad = [(200usize, 2usize, "1e200"), (1500, 4, "NaN"), (2600, 6, "-inf")];
        for &(line, col, v) in &bad {
            let mut f: Vec<&str> = lines[line - 1].split(',').collect();
            f[col] = v;
            lines[line - 1] = f.join(",");
        }
        std::fs::write(&p, lines.join("\n")).unwrap();
        let cfg = TunnelConfig::ncsu();
        let limits = SampleLimits::for_run(cfg.range6(), &cfg);
        let seq = bin_loadcell_chunked(&p, 0.01, &|_| {}, u64::MAX, Some(&limits)).unwrap();
        assert_eq!(seq.rejected, 3);
        let got: Vec<u64> = seq.rejected_first.iter().map(|r| r.line).collect();
        assert_eq!(got, [200, 1500, 2600]);
        assert!(seq.rejected_first[0].reason.starts_with("Fx = 4.448"), "{:?}", seq.rejected_first);
        assert!(seq.rejected_first[1].reason.contains("Fz is NaN"), "{:?}", seq.rejected_first);
        assert!(seq.rejected_first[2].reason.contains("Ty is -inf"), "{:?}", seq.rejected_first);
        // The bins are those of the file without the three lines.
        let mut clean = lines.clone();
        for &(line, _, _) in bad.iter().rev() {
            clean.remove(line - 1);
        }
        let q = dir.path().join("clean.csv");
        std::fs::write(&q, clean.join("\n")).unwrap();
        let want = bin_loadcell_chunked(&q, 0.01, &|_| {}, u64::MAX, None).unwrap();
        assert_eq!(seq.bins, want.bins);
        // Without limits, the same file is an error at the NaN (the plain reader is strict).
        let e = bin_loadcell_chunked(&p, 0.01, &|_| {}, u64::MAX, None).unwrap_err().to_string();
        assert!(e.contains("line 1500") && e.contains("expected a finite number"), "{e}");
        // The parallel reader gives the same bins and the same lines.
        for chunk in [64, 997, 4096] {
            let par = bin_loadcell_chunked(&p, 0.01, &|_| {}, chunk, Some(&limits)).unwrap();
            assert_eq!(par, seq, "chunk {chunk}");
        }
    }

    #[test]
    fn the_tunnel_fast_path_bins_and_rejects_what_the_exact_reader_does() {
        // Plain decimals, with a gap in seq, samples beyond the limits (q far
        // beyond the tunnel's range, T of 73 K) that only the limits reject,
        // and the same file with one value written ` 1.2` (padded) at its end, which
        // the fast path declines: the exact reader then reads all of it.
        let dir = tempfile::tempdir().unwrap();
        let cfg = TunnelConfig::ncsu();
        let limits = SampleLimits::for_run(cfg.range6(), &cfg);
        let mut binned = Vec::new();
        for last_rho in ["1.2", " 1.2"] {
            let p = dir.path().join(format!("tunnel-{}.csv", last_rho.len()));
            let mut text = String::from("t_s,seq,q_psf,q_pa,t_f,t_c,rho_kgm3,v_ms\n");
            let mut seq = 0;
            for k in 0..30_000 {
                let q = match k {
                    777 => 99_999.0,
                    _ => 100.0 + (k % 17) as f64 * 0.25,
                };
                let tc = if k == 1234 { -200.0 } else { 20.0 + (k % 5) as f64 * 0.1 };
                let rho =
                    if k == 29_999 { last_rho.to_owned() } else { format!("{:.6}", 1.2 - k as f64 * 1e-7) };
                text.push_str(&format!(
                    "{:.6},{seq},{:.7},{q:.4},{:.4},{tc:.4},{rho},{:.5}\n",
                    k as f64 * 1e-3,
                    q / crate::units::PA_PER_PSF,
                    tc * 1.8 + 32.0,
                    (2.0 * q / 1.2f64).sqrt()
                ));
                seq += if k == 5000 { 3 } else { 1 };
            }
            std::fs::write(&p, text).unwrap();
            let fast = fast_tunnel::read_tunnel_fast(&p, &mut |_, _| {}).unwrap();
            assert_eq!(fast.is_some(), last_rho == "1.2", "the fast path takes only the plain file");
            let b = bin_tunnel_checked(&p, 0.1, &limits).unwrap();
            // Both paths checked the clock of every sample, rejected ones too.
            let clock = b.clock.as_ref().map(|c| (c.checked, c.issues.len()));
            assert_eq!(clock, Some((30_000, 0)), "{}", p.display());
            binned.push(Binned { bytes: 0, clock: None, ..b });
        }
        let b = &binned[0];
        assert_eq!((b.samples, b.rejected, b.lost), (30_000, 2, 2));
        let lines: Vec<u64> = b.rejected_first.iter().map(|r| r.line).collect();
        assert_eq!(lines, [779, 1236]);
        assert_eq!(binned[0], binned[1]);
    }

    #[test]
    fn tunnel_samples_outside_the_limits_are_left_out() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("tunnel.csv");
        let mut text = String::from("t_s,seq,q_pa,t_c,rho_kgm3,v_ms\n");
        for k in 0..100 {
            let (q, t, rho) = match k {
                10 => ("1e308", "20", "1.2"),
                20 => ("100", "-300", "1.2"),
                30 => ("100", "20", "0"),
                40 => ("100", "inf", "1.2"),
                _ => ("100", "20", "1.2"),
            };
            text.push_str(&format!("{},{k},{q},{t},{rho},12.9\n", k as f64 * 0.01));
        }
        std::fs::write(&p, text).unwrap();
        let cfg = TunnelConfig::ncsu();
        let limits = SampleLimits::for_run(cfg.range6(), &cfg);
        let b = bin_tunnel_checked(&p, 0.1, &limits).unwrap();
        assert_eq!(b.rejected, 4);
        let lines: Vec<u64> = b.rejected_first.iter().map(|r| r.line).collect();
        assert_eq!(lines, [12, 22, 32, 42]);
        assert!(b.rejected_first[0].reason.starts_with("q = 1e308 Pa, outside the tunnel's q range"));
        assert!(
            b.rejected_first[1].reason.starts_with("T = -26.85 K, outside any tunnel air (150 to 400 K)"),
            "{:?}",
            b.rejected_first[1]
        );
        assert!(b.rejected_first[2].reason.starts_with("rho = 0 kg/m3"), "{:?}", b.rejected_first[2]);
        assert!(b.rejected_first[3].reason.starts_with("T is inf"), "{:?}", b.rejected_first[3]);
        assert_eq!(b.bins.iter().map(|x| x.n).sum::<u32>(), 96);
        assert!(b.bins.iter().all(|x| (x.q_pa() - 100.0).abs() < 1e-9));
        // The plain reader stops at the first of them as before.
        assert!(bin_tunnel(&p, 0.1).is_err());
    }

    /// How one number is written: the ways tools write floats.
    fn write_number(x: f64, how: u8) -> String {
        match how % 7 {
            0 => format!("{x:.4}"),        // the recorder's fixed decimals
            1 => format!("{x}"),           // shortest round trip, up to 17 digits, never an exponent
            2 => py_repr(x),               // pandas / Python: `1.5e-05`
            3 => format!("{x:e}"),         // always an exponent: `1.5e-5`
            4 => format!("{x:+}"),         // a leading `+`
            5 => format!("{}", x.round()), // an integer without a point (`-0` for a small negative)
            _ => format!("{x:.18e}"),      // numpy's `savetxt` default (`%.18e`)
        }
    }

    /// `x` as Python's `repr(float)` writes it (two-digit exponent below 1e-4).
    fn py_repr(x: f64) -> String {
        let a = x.abs();
        if a != 0.0 && !(1e-4..1e16).contains(&a) {
            let s = format!("{x:e}");
            let (m, e) = s.split_once('e').unwrap();
            let (sign, digits) = e.strip_prefix('-').map_or(("+", e), |d| ("-", d));
            return format!("{m}e{sign}{digits:0>2}");
        }
        let s = format!("{x}");
        if s.contains('.') { s } else { format!("{s}.0") }
    }

    /// One file's text in a style: header names (quoted or not), a BOM or
    /// not, and per line LF or CR LF as `crlf` says; each value of row `r`,
    /// column `c` written as `how(r, c)` says.
    fn styled(
        names: &[&str],
        rows: &[Vec<f64>],
        integer_cols: &[usize],
        bom: bool,
        quoted: bool,
        how: &dyn Fn(usize, usize) -> u8,
        crlf: &dyn Fn(usize) -> bool,
    ) -> String {
        let mut text = String::from(if bom { "\u{feff}" } else { "" });
        let head: Vec<String> =
            names.iter().map(|n| if quoted { format!("\"{n}\"") } else { (*n).to_owned() }).collect();
        text.push_str(&head.join(","));
        text.push_str(if crlf(0) { "\r\n" } else { "\n" });
        for (r, row) in rows.iter().enumerate() {
            let fields: Vec<String> = row
                .iter()
                .enumerate()
                .map(|(c, &x)| {
                    if integer_cols.contains(&c) {
                        format!("{}", x as u64)
                    } else {
                        write_number(x, how(r, c))
                    }
                })
                .collect();
            text.push_str(&fields.join(","));
            text.push_str(if crlf(r + 1) { "\r\n" } else { "\n" });
        }
        text
    }

    /// Binned streams as text that tells every bit apart (`{:?}` of an
    /// f64 is its shortest round trip, `-0.0` apart from `0.0`), bytes read
    /// and the clock report (it names the file) left out.
    fn shown<B: std::fmt::Debug>(b: Binned<B>) -> String {
        format!("{:?}", Binned { bytes: 0, clock: None, ..b })
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]

        /// For random values written in every well-formed style (quoted or
        /// unquoted header, a BOM, LF and CR LF mixed in one file, `-0`,
        /// `+`, integers, exponents, 17 and 19 significant digits), the fast
        /// path takes the whole file, and gives the exact reader's bins, bit
        /// for bit, and its warnings (gaps at their lines, the partial last
        /// line, the rejected samples at their lines).
        #[test]
        fn every_well_formed_style_reads_by_the_fast_path_to_the_exact_bits(
            seed in proptest::prelude::any::<u64>(),
            rows in 40usize..400,
            bom in proptest::prelude::any::<bool>(),
            quoted in proptest::prelude::any::<bool>(),
            crlf_mode in 0u8..3,
            format_mode in 0u8..8,
            partial in proptest::prelude::any::<bool>(),
        ) {
            let mut rng = crate::rng::Rng::new(seed);
            // How each value is written: one format for the whole file, or (mode 7) any per value.
            let picks: Vec<u8> = (0..rows * 8).map(|_| (rng.uniform() * 7.0) as u8).collect();
            // (`t_s` never as a rounded integer, which would step it backwards.)
            let how = |r: usize, c: usize| match if format_mode < 7 { format_mode } else { picks[r * 8 + c] } {
                5 if c == 0 => 1,
                h => h,
            };
            let ends: Vec<bool> = (0..=rows).map(|_| rng.uniform() < 0.5).collect();
            let crlf = |r: usize| match crlf_mode { 0 => false, 1 => true, _ => ends[r] };
            let cfg = TunnelConfig::ncsu();
            let limits = SampleLimits::for_run(cfg.range6(), &cfg);
            let dir = tempfile::tempdir().unwrap();

            // The load cell: small, large, zero and negative-zero loads; gaps in seq; a few
            // loads beyond the limits.
            let (mut t, mut seq) = (0.0f64, 0u64);
            let mut lc = Vec::new();
            for _ in 0..rows {
                t += [1e-4, 1e-3, 0.05][(rng.uniform() * 3.0) as usize];
                seq += if rng.uniform() < 0.05 { 3 } else { 1 };
                let mut row = vec![(t * 1e4).round() / 1e4, seq as f64];
                for _ in 0..6 {
                    let u = rng.uniform();
                    row.push(match (u * 8.0) as u8 {
                        0 => 0.0,
                        1 => -0.0,
                        2 => (rng.uniform() - 0.5) * 1e-6,
                        3 => (rng.uniform() - 0.5) * 1e4,
                        4 if u > 0.52 => 9e9,
                        _ => (rng.uniform() - 0.5) * 20.0,
                    });
                }
                lc.push(row);
            }
            let names = ["t_s", "seq", "fx_lbf", "fy_lbf", "fz_n", "tx_lbfin", "ty_nm", "tz_lbfin"];
            let mut text = styled(&names, &lc, &[1], bom, quoted, &how, &crlf);
            if partial {
                text.push_str("9.5,99");
            }
            let p = dir.path().join("loadcell.csv");
            std::fs::write(&p, &text).unwrap();
            let exact = ReadOptions { csv: CsvPath::Exact, ..ReadOptions::binned(0.01) };
            let fast = ReadOptions { chunk_bytes: 512, ..ReadOptions::binned(0.01) };
            let want = bin_loadcell_csv(&p, &exact, Some(&limits), &|_| {}).unwrap();
            let got = bin_loadcell_csv(&p, &fast, Some(&limits), &|_| {}).unwrap();
            proptest::prop_assert_eq!(shown(got), shown(want));
            // The fast path read every chunk, and its warnings are the exact reader's.
            let sum = read_loadcell_parallel_checked(&p, 512, Some(&limits), &mut |_, _| {}).unwrap();
            let sum = sum.expect("the parallel reader declined a well-formed file");
            proptest::prop_assert_eq!(sum.exact_chunks, 0);
            let mut r = LoadcellReader::open(&p).unwrap().lenient();
            while r.next_sample().unwrap().is_some() {}
            proptest::prop_assert_eq!(&sum.warnings, &r.warnings().to_vec());

            // The tunnel, in the recorder's columns (two of them not read).
            let mut tn = Vec::new();
            let (mut t, mut seq) = (0.0f64, 0u64);
            for _ in 0..rows {
                t += 1e-3;
                seq += if rng.uniform() < 0.05 { 2 } else { 1 };
                let q = if rng.uniform() < 0.03 { 1e7 } else { rng.uniform() * 900.0 };
                let tc = 15.0 + 10.0 * rng.uniform();
                let rho = 1.1 + 0.2 * rng.uniform();
                tn.push(vec![(t * 1e4).round() / 1e4, seq as f64, q / 47.88, q, tc * 1.8 + 32.0, tc, rho, (2.0 * q / rho).sqrt()]);
            }
            let names = ["t_s", "seq", "q_psf", "q_pa", "t_f", "t_c", "rho_kgm3", "v_ms"];
            let mut text = styled(&names, &tn, &[1], bom, quoted, &how, &crlf);
            if partial {
                text.push_str("9.5,99,1");
            }
            let p = dir.path().join("tunnel.csv");
            std::fs::write(&p, &text).unwrap();
            let want = bin_tunnel_csv(&p, &exact, &limits).unwrap();
            let got = bin_tunnel_csv(&p, &fast, &limits).unwrap();
            proptest::prop_assert_eq!(shown(got), shown(want));
            let mut lines = Vec::new();
            let sum = fast_tunnel::read_tunnel_fast(&p, &mut |line, _| lines.push(line)).unwrap();
            let sum = sum.expect("the tunnel fast path declined a well-formed file");
            let mut r = TunnelReader::open(&p).unwrap().lenient();
            let mut exact_lines = Vec::new();
            while r.next_sample().unwrap().is_some() {
                exact_lines.push(r.line());
            }
            proptest::prop_assert_eq!(lines, exact_lines);
            proptest::prop_assert_eq!(&sum.warnings, &r.warnings().to_vec());
        }
    }

    #[test]
    fn irregular_files_fall_back_to_the_exact_reader_with_its_bins_or_its_error() {
        // Quoted data fields, ragged rows, non-numbers, whitespace, a lone CR:
        // the fast path declines and the result is the exact reader's.
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("loadcell.csv");
        let head = "t_s,seq,fx_lbf,fy_lbf,fz_lbf,tx_lbfin,ty_lbfin,tz_lbfin\n";
        let body: String = (0..400).map(|k| format!("{},{k},1.5,2,3,4,5,6\n", k as f64 * 1e-3)).collect();
        let cfg = TunnelConfig::ncsu();
        let limits = SampleLimits::for_run(cfg.range6(), &cfg);
        let exact = ReadOptions { csv: CsvPath::Exact, ..ReadOptions::binned(0.01) };
        let fast = ReadOptions { chunk_bytes: 512, ..ReadOptions::binned(0.01) };
        for (what, text) in [
            ("a quoted field", body.replacen(",300,1.5,", ",300,\"1.5\",", 1)),
            ("whitespace", body.replacen(",300,1.5,", ",300, 1.5 ,", 1)),
            ("NaN", body.replacen(",300,1.5,", ",300,NaN,", 1)),
            ("a ragged row", body.replacen(",300,1.5,", ",300,", 1)),
            ("a non-number", body.replacen(",300,1.5,", ",300,x1,", 1)),
            ("a lone CR", body.replacen(",300,1.5,2,3,4,5,6\n", ",300,1.5,2,3,4,5,6\r", 1)),
        ] {
            std::fs::write(&p, format!("{head}{text}")).unwrap();
            let want =
                bin_loadcell_csv(&p, &exact, Some(&limits), &|_| {}).map(shown).map_err(|e| e.to_string());
            let got =
                bin_loadcell_csv(&p, &fast, Some(&limits), &|_| {}).map(shown).map_err(|e| e.to_string());
            assert_eq!(got, want, "{what}");
            let sum = read_loadcell_parallel_checked(&p, 512, Some(&limits), &mut |_, _| {});
            assert!(
                sum.as_ref().map_or(true, |s| s.as_ref().is_none_or(|s| s.exact_chunks > 0)),
                "{what}: the fast path took it"
            );
        }
    }
}
