//! Binning: one streaming pass over a run into fixed-width time bins.
//!
//! A bin (0.1 s by default: 1000 load-cell samples at 10 kHz) keeps the
//! count, the sums and the extremes of every channel. Means over any window
//! made of whole bins, the batch means of [`super::stats`], the zero windows
//! of [`super::drift`] and the diagnostic plots of the report all follow
//! from the bins, so a run is read once and memory stays at a few MB per
//! hour of recording whatever the sample rate.
//!
//! Bins are indexed by ⌊t_s / width⌋; a gap in the recording leaves bins
//! with `n = 0`, and samples keep their recorded times (nothing shifts).

use std::path::Path;

use crate::record::{LoadcellReader, ReadWarning, RecordError, TunnelReader, read};

/// Default bin width, s.
pub const DEFAULT_BIN_S: f64 = 0.1;

/// Sufficient statistics of the load-cell samples in one bin.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LoadcellBin {
    /// Samples in the bin.
    pub n: u32,
    /// Σ t_s.
    pub sum_t: f64,
    /// Σ of Fx, Fy, Fz (N) and Tx, Ty, Tz (N·m), load-cell frame.
    pub sum: [f64; 6],
    /// Σ of squares per channel.
    pub sum_sq: [f64; 6],
    /// Smallest value per channel.
    pub min: [f64; 6],
    /// Largest value per channel.
    pub max: [f64; 6],
}

impl LoadcellBin {
    /// Mean of each channel (NaN for an empty bin).
    pub fn mean(&self) -> [f64; 6] {
        let n = self.n as f64;
        self.sum.map(|s| s / n)
    }
    /// Mean time of the samples, s.
    pub fn t_mean(&self) -> f64 {
        self.sum_t / self.n as f64
    }
    /// Add one sample (the reading of a run and the live console bin alike).
    pub fn add(&mut self, t: f64, ft: &[f64; 6]) {
        if self.n == 0 {
            self.min = *ft;
            self.max = *ft;
        } else {
            for i in 0..6 {
                self.min[i] = self.min[i].min(ft[i]);
                self.max[i] = self.max[i].max(ft[i]);
            }
        }
        self.n += 1;
        self.sum_t += t;
        for i in 0..6 {
            self.sum[i] += ft[i];
            self.sum_sq[i] += ft[i] * ft[i];
        }
    }
}

/// Sufficient statistics of the tunnel samples in one bin.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TunnelBin {
    /// Samples in the bin.
    pub n: u32,
    /// Σ t_s.
    pub sum_t: f64,
    /// Σ q, Pa.
    pub sum_q_pa: f64,
    /// Σ T, K.
    pub sum_t_k: f64,
    /// Σ ρ, kg/m³.
    pub sum_rho_kgm3: f64,
    /// Σ v, m/s.
    pub sum_v_ms: f64,
    /// Smallest q, Pa.
    pub min_q_pa: f64,
    /// Largest q, Pa.
    pub max_q_pa: f64,
}

impl TunnelBin {
    /// Mean q, Pa.
    pub fn q_pa(&self) -> f64 {
        self.sum_q_pa / self.n as f64
    }
    /// Mean time, s.
    pub fn t_mean(&self) -> f64 {
        self.sum_t / self.n as f64
    }
    /// Add one sample, in the same order of operations as [`bin_tunnel`]
    /// (the live console bins with it).
    pub fn add(&mut self, s: &crate::record::TunnelSample) {
        if self.n == 0 {
            self.min_q_pa = s.q_pa;
            self.max_q_pa = s.q_pa;
        } else {
            self.min_q_pa = self.min_q_pa.min(s.q_pa);
            self.max_q_pa = self.max_q_pa.max(s.q_pa);
        }
        self.n += 1;
        self.sum_t += s.t_s;
        self.sum_q_pa += s.q_pa;
        self.sum_t_k += s.t_k;
        self.sum_rho_kgm3 += s.rho_kgm3;
        self.sum_v_ms += s.v_ms;
    }
}

/// A gap in a stream: samples the instrument sent that never arrived.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gap {
    /// Time of the first sample after the gap, s.
    pub t_s: f64,
    /// Samples lost.
    pub lost: u64,
}

/// A whole stream, binned.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Binned<B> {
    /// Bin width, s.
    pub bin_s: f64,
    /// Bin k covers [k·bin_s, (k+1)·bin_s).
    pub bins: Vec<B>,
    /// Samples read.
    pub samples: u64,
    /// Samples lost (sum of `gaps`).
    pub lost: u64,
    /// Gaps in `seq`.
    pub gaps: Vec<Gap>,
    /// Time of the last sample, s.
    pub t_last_s: f64,
    /// The file ended in a partial line (writer killed); it was skipped.
    pub partial_last_line: bool,
    /// Bytes read.
    pub bytes: u64,
}

/// The bin of time `t`; the small offset puts a sample stamped exactly on a
/// boundary (0.3 s = 2.9999…·0.1 in binary) into the bin it starts.
pub fn bin_index(t: f64, bin_s: f64) -> usize {
    (t / bin_s + 1e-9).floor().max(0.0) as usize
}

fn collect_warnings<B>(out: &mut Binned<B>, warnings: &[ReadWarning]) {
    for w in warnings {
        match w {
            ReadWarning::PartialLastLine { .. } => out.partial_last_line = true,
            ReadWarning::Gap { t_s, lost, .. } => out.gaps.push(Gap { t_s: *t_s, lost: *lost }),
        }
    }
    out.lost = out.gaps.iter().map(|g| g.lost).sum();
}

/// Read a `loadcell.csv` into bins; `progress` is called with bytes read now and then.
///
/// A large file is parsed in parallel chunks ([`read::read_loadcell_parallel`])
/// and binned here in file order, so every bin sums its samples in the same
/// order as a sequential read and the bins are bit-for-bit the same; a file
/// the parallel reader declines (small, quoted, or with anything wrong in it)
/// is read sequentially, which also gives the exact error.
pub fn bin_loadcell(
    path: &Path,
    bin_s: f64,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Binned<LoadcellBin>, RecordError> {
    bin_loadcell_chunked(path, bin_s, progress, read::PARALLEL_CHUNK_BYTES)
}

fn add_loadcell(out: &mut Binned<LoadcellBin>, t_s: f64, ft: &[f64; 6]) {
    let k = bin_index(t_s, out.bin_s);
    if k >= out.bins.len() {
        out.bins.resize(k + 1, LoadcellBin::default());
    }
    out.bins[k].add(t_s, ft);
    out.t_last_s = t_s;
}

fn bin_loadcell_chunked(
    path: &Path,
    bin_s: f64,
    progress: &(dyn Fn(u64) + Sync),
    chunk_bytes: u64,
) -> Result<Binned<LoadcellBin>, RecordError> {
    let mut out = Binned { bin_s, ..Default::default() };
    let parallel = read::read_loadcell_parallel(path, chunk_bytes, &mut |samples, bytes| {
        for (t, ft) in samples {
            add_loadcell(&mut out, *t, ft);
        }
        progress(bytes);
    })?;
    let warnings = match parallel {
        Some(summary) => {
            out.samples = summary.rows;
            summary.warnings
        }
        None => {
            // Declined (or something is wrong): start again, sequentially.
            out = Binned { bin_s, ..Default::default() };
            let mut r = LoadcellReader::open(path)?;
            let mut since = 0u64;
            while let Some(s) = r.next_sample()? {
                add_loadcell(&mut out, s.t_s, &s.ft);
                since += 1;
                if since == 65_536 {
                    progress(since * 60);
                    since = 0;
                }
            }
            out.samples = r.rows();
            r.warnings().to_vec()
        }
    };
    out.bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    collect_warnings(&mut out, &warnings);
    Ok(out)
}

/// Read a `tunnel.csv` into bins.
pub fn bin_tunnel(path: &Path, bin_s: f64) -> Result<Binned<TunnelBin>, RecordError> {
    let mut r = TunnelReader::open(path)?;
    let mut out = Binned { bin_s, ..Default::default() };
    while let Some(s) = r.next_sample()? {
        let k = bin_index(s.t_s, bin_s);
        if k >= out.bins.len() {
            out.bins.resize(k + 1, TunnelBin::default());
        }
        let b = &mut out.bins[k];
        if b.n == 0 {
            b.min_q_pa = s.q_pa;
            b.max_q_pa = s.q_pa;
        } else {
            b.min_q_pa = b.min_q_pa.min(s.q_pa);
            b.max_q_pa = b.max_q_pa.max(s.q_pa);
        }
        b.n += 1;
        b.sum_t += s.t_s;
        b.sum_q_pa += s.q_pa;
        b.sum_t_k += s.t_k;
        b.sum_rho_kgm3 += s.rho_kgm3;
        b.sum_v_ms += s.v_ms;
        out.t_last_s = s.t_s;
    }
    out.samples = r.rows();
    out.bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    collect_warnings(&mut out, r.warnings());
    Ok(out)
}

/// Sum of load-cell bins `a..b`: (n, Σt, Σch).
pub fn sum_loadcell(bins: &[LoadcellBin], a: usize, b: usize) -> (u64, f64, [f64; 6]) {
    let mut n = 0u64;
    let mut st = 0.0;
    let mut s = [0.0; 6];
    for bin in &bins[a.min(bins.len())..b.min(bins.len())] {
        n += bin.n as u64;
        st += bin.sum_t;
        for i in 0..6 {
            s[i] += bin.sum[i];
        }
    }
    (n, st, s)
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let (n, _, s) = sum_loadcell(&b.bins, 0, 10);
        assert_eq!(n, 90);
        assert!((s[1] - 90.0).abs() < 1e-12);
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
        let one = bin_loadcell_chunked(&p, 0.01, &|_| {}, u64::MAX).unwrap();
        assert!(one.partial_last_line && one.lost > 10 && one.bins.len() > 200);
        // The parallel reader takes this file (it is not falling back).
        assert!(read::read_loadcell_parallel(&p, 200, &mut |_, _| {}).unwrap().is_some());
        for chunk in [50, 61, 200, 997, 4096, 40_000] {
            let par = bin_loadcell_chunked(&p, 0.01, &|_| {}, chunk).unwrap();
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
            let want = bin_loadcell_chunked(&p, 0.01, &|_| {}, u64::MAX).unwrap_err().to_string();
            for chunk in [64, 1000] {
                let got = bin_loadcell_chunked(&p, 0.01, &|_| {}, chunk).unwrap_err().to_string();
                assert_eq!(got, want);
            }
            assert!(want.contains("line 1478"), "{want}");
        }
    }
}
