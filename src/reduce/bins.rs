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
//!
//! A sample no instrument could have measured ([`SampleLimits`]: a load
//! beyond twice the load cell's rated range, q far beyond the tunnel's
//! range, a temperature, density or speed no subsonic tunnel reaches, or a
//! value that is not finite) is left out of its bin and counted, with the
//! line of the first few ([`Rejected`]), so one corrupt record costs one
//! sample instead of the run.

use std::path::Path;

use crate::archive;
use crate::config::{TunnelConfig, num};
use crate::record::{
    self, EventRow, LoadcellReader, ReadWarning, RecordError, RunMeta, TunnelReader, TunnelSample, read,
};

/// Default bin width, s.
pub(crate) const DEFAULT_BIN_S: f64 = 0.1;

/// The smaller of a bin's `lo` and a new value `x`. A tie (−0 against +0)
/// keeps `lo`, the earlier value: defined here rather than left to how the
/// compiler lowers `f64::min` (which may return either zero), so that
/// binning sample by sample and column by column agree bit for bit, and in
/// one compare-and-select instead of `min`'s NaN handling (NaN never
/// reaches a bin of the reduction; a NaN `x` leaves `lo`).
#[inline]
fn lower(lo: f64, x: f64) -> f64 {
    if x < lo { x } else { lo }
}

/// The larger of a bin's `hi` and a new value `x`, ties keeping `hi` (as [`lower`]).
#[inline]
fn higher(hi: f64, x: f64) -> f64 {
    if x > hi { x } else { hi }
}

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
                self.min[i] = lower(self.min[i], ft[i]);
                self.max[i] = higher(self.max[i], ft[i]);
            }
        }
        self.n += 1;
        self.sum_t += t;
        for i in 0..6 {
            self.sum[i] += ft[i];
            self.sum_sq[i] += ft[i] * ft[i];
        }
    }
    /// Add a run of samples given column by column (`t` and each channel
    /// as long as one another): the same sums, in the same order, as
    /// [`LoadcellBin::add`] of each sample in turn, so the same bits.
    ///
    /// The rows are walked with all six channels in each step: each
    /// channel's sums are still taken in sample order, but the running
    /// values are independent of one another, so the processor overlaps
    /// them (two channels to an SSE2 instruction) instead of waiting on one
    /// addition at a time. Channel `c` of row `i` is `ft[c][i] * scale[c]`.
    pub(crate) fn add_columns(&mut self, t: &[f64], ft: [&[f64]; 6], scale: [f64; 6]) {
        let n = t.len();
        debug_assert!(ft.iter().all(|c| c.len() == n), "columns of one length");
        if n == 0 || ft.iter().any(|c| c.len() != n) {
            return;
        }
        let (mut sum, mut sum_sq, mut lo, mut hi, mut sum_t) =
            (self.sum, self.sum_sq, self.min, self.max, self.sum_t);
        if self.n == 0 {
            lo = [0, 1, 2, 3, 4, 5].map(|c| ft[c][0] * scale[c]);
            hi = lo;
        }
        // Two passes, sums then extremes, so that fewer running values are
        // live at once (25 in one pass are more than the registers hold).
        for i in 0..n {
            sum_t += t[i];
            for c in 0..6 {
                let x = ft[c][i] * scale[c];
                sum[c] += x;
                sum_sq[c] += x * x;
            }
        }
        for i in 0..n {
            for c in 0..6 {
                let x = ft[c][i] * scale[c];
                lo[c] = lower(lo[c], x);
                hi[c] = higher(hi[c], x);
            }
        }
        (self.sum, self.sum_sq, self.min, self.max, self.sum_t) = (sum, sum_sq, lo, hi, sum_t);
        self.n += n as u32;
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
    /// Add one sample: the one binning rule of the files, the archive and the
    /// live console.
    pub fn add(&mut self, s: &crate::record::TunnelSample) {
        if self.n == 0 {
            self.min_q_pa = s.q_pa;
            self.max_q_pa = s.q_pa;
        } else {
            self.min_q_pa = lower(self.min_q_pa, s.q_pa);
            self.max_q_pa = higher(self.max_q_pa, s.q_pa);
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

/// A recorded sample left out of its bin as non-physical.
#[derive(Debug, Clone, PartialEq)]
pub struct Rejected {
    /// Line of the file.
    pub line: u64,
    /// Its `t_s`.
    pub t_s: f64,
    /// Which value and why, in words.
    pub reason: String,
}

/// Loads are rejected beyond this multiple of the rated range: a load cell's
/// electronics saturate close to the rated load, so a reading twice beyond
/// it cannot be a measurement, while readings between the range and this
/// margin are kept and flagged as saturation.
pub(crate) const LOAD_RANGE_MARGIN: f64 = 2.0;

/// The bounds of a physical sample; outside them a sample is rejected.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SampleLimits {
    /// Largest |value| of Fx, Fy, Fz (N) and Tx, Ty, Tz (N·m) kept.
    pub ft_abs_max: [f64; 6],
    /// Dynamic pressure kept, Pa (lowest, highest).
    pub q_pa: (f64, f64),
    /// Static temperature kept, K.
    pub t_k: (f64, f64),
    /// Density kept, kg/m³.
    pub rho_kgm3: (f64, f64),
    /// Speed kept, m/s.
    pub v_ms: (f64, f64),
}

const AXES: [(&str, &str); 6] =
    [("Fx", "N"), ("Fy", "N"), ("Fz", "N"), ("Tx", "N m"), ("Ty", "N m"), ("Tz", "N m")];

impl SampleLimits {
    /// Anything finite is kept (what the plain `bin_*` functions use).
    pub(crate) const FINITE: SampleLimits = SampleLimits {
        ft_abs_max: [f64::MAX; 6],
        q_pa: (f64::MIN, f64::MAX),
        t_k: (f64::MIN, f64::MAX),
        rho_kgm3: (f64::MIN, f64::MAX),
        v_ms: (f64::MIN, f64::MAX),
    };

    /// The limits of a run: loads within [`LOAD_RANGE_MARGIN`] × `range6`
    /// (the load cell's rated range, N and N·m); q from −q_max to 2·q_max
    /// with the tunnel's q_max (a transducer reads a little below zero with
    /// the wind off, never a tunnel's full q); T from 150 K to 400 K, ρ from
    /// 0.01 to 10 kg/m³ and v from 0 to 2·√(2 q_max / 0.5 kg/m³), far beyond any
    /// subsonic tunnel's air, a long way inside what a corrupt line holds.
    pub(crate) fn for_run(range6: [f64; 6], tunnel: &TunnelConfig) -> SampleLimits {
        let q_max = tunnel.max_q_pa();
        SampleLimits {
            ft_abs_max: range6.map(|r| LOAD_RANGE_MARGIN * r),
            q_pa: (-q_max, 2.0 * q_max),
            t_k: (150.0, 400.0),
            rho_kgm3: (0.01, 10.0),
            v_ms: (0.0, 2.0 * (2.0 * q_max / 0.5f64).sqrt()),
        }
    }

    /// Whether every sample of the columns is physical ([`Self::loadcell_reason`]
    /// finds nothing), checked without a branch per sample.
    /// Channel `c` of row `i` is `ft[c][i] * scale[c]`.
    pub(crate) fn loadcell_all_within(&self, ft: &[&[f64]; 6], scale: &[f64; 6]) -> bool {
        (0..6).all(|c| {
            let (max, k) = (self.ft_abs_max[c], scale[c]);
            // `<=` is false for NaN and infinity, as `loadcell_reason` rejects them.
            ft[c].chunks(1024).all(|ch| ch.iter().fold(true, |ok, x| ok & ((x * k).abs() <= max)))
        })
    }

    /// Whether a load-cell sample is physical: [`Self::loadcell_reason`]
    /// is `None`, tested without building the reason.
    #[inline]
    pub(crate) fn loadcell_ok(&self, ft: &[f64; 6]) -> bool {
        // `<=` is false for NaN, as `loadcell_reason` rejects it.
        (0..6).fold(true, |ok, i| ok & (ft[i].abs() <= self.ft_abs_max[i]))
    }

    /// Why a load-cell sample is not physical, or `None` if it is.
    pub(crate) fn loadcell_reason(&self, ft: &[f64; 6]) -> Option<String> {
        // Written so that NaN (which compares false) is rejected too.
        (0..6).find(|&i| ft[i].is_nan() || ft[i].abs() > self.ft_abs_max[i]).map(|i| {
            let (name, unit) = AXES[i];
            if ft[i].is_finite() {
                format!(
                    "{name} = {} {unit}, beyond {LOAD_RANGE_MARGIN} times the load cell's range of ±{} {unit}",
                    num(ft[i]),
                    num(self.ft_abs_max[i] / LOAD_RANGE_MARGIN)
                )
            } else {
                format!("{name} is {}, not a number", ft[i])
            }
        })
    }

    /// Whether a tunnel sample is physical: [`Self::tunnel_reason`] is
    /// `None`, tested without building the reason.
    #[inline]
    pub(crate) fn tunnel_ok(&self, s: &TunnelSample) -> bool {
        let within = |x: f64, (lo, hi): (f64, f64)| x >= lo && x <= hi; // false for NaN
        within(s.q_pa, self.q_pa)
            & within(s.t_k, self.t_k)
            & within(s.rho_kgm3, self.rho_kgm3)
            & within(s.v_ms, self.v_ms)
    }

    /// Why a tunnel sample is not physical, or `None` if it is.
    pub(crate) fn tunnel_reason(&self, s: &TunnelSample) -> Option<String> {
        let checks = [
            ("q", s.q_pa, "Pa", self.q_pa, "the tunnel's q range"),
            ("T", s.t_k, "K", self.t_k, "any tunnel air"),
            ("rho", s.rho_kgm3, "kg/m3", self.rho_kgm3, "any tunnel air"),
            ("v", s.v_ms, "m/s", self.v_ms, "the tunnel's speeds"),
        ];
        checks.into_iter().find(|(_, x, _, (lo, hi), _)| !(x >= lo && x <= hi)).map(
            |(name, x, unit, (lo, hi), what)| {
                if x.is_finite() {
                    format!("{name} = {} {unit}, outside {what} ({} to {} {unit})", num(x), num(lo), num(hi))
                } else {
                    format!("{name} is {x}, not a number")
                }
            },
        )
    }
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
    /// Samples left out as non-physical (outside the limits the load cell's
    /// range and the tunnel's q_max set for the run).
    pub rejected: u64,
    /// The first few of them, with their lines.
    pub rejected_first: Vec<Rejected>,
}

impl<B> Binned<B> {
    fn reject(&mut self, line: u64, t_s: f64, reason: String) {
        self.rejected += 1;
        if self.rejected_first.len() < read::MAX_REJECTED_KEPT {
            self.rejected_first.push(Rejected { line, t_s, reason });
        }
    }
}

/// The bin of time `t`; the small offset puts a sample stamped exactly on a
/// boundary (0.3 s = 2.9999…·0.1 in binary) into the bin it starts.
pub(crate) fn bin_index(t: f64, bin_s: f64) -> usize {
    // `as` truncates toward zero and saturates (negative and NaN to 0): for
    // every t the same index as `.floor().max(0.0) as usize`, without the
    // call to `floor` that a target without SSE4.1 makes per sample.
    (t / bin_s + 1e-9) as usize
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

/// As [`bin_loadcell_checked`], keeping every sample (the unit tests' shorthand).
#[cfg(test)]
fn bin_loadcell(
    path: &Path,
    bin_s: f64,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Binned<LoadcellBin>, RecordError> {
    bin_loadcell_chunked(path, bin_s, progress, read::PARALLEL_CHUNK_BYTES, None)
}

/// Read a `loadcell.csv` into bins, leaving out (and counting) the samples
/// outside `limits`; `progress` is called with bytes read now and then.
///
/// A large file is parsed in parallel chunks (`read::read_loadcell_parallel`)
/// and binned here in file order, so every bin sums its samples in the same
/// order as a sequential read and the bins are bit-for-bit the same; a file
/// the parallel reader declines (small, quoted, or with anything wrong in it)
/// is read sequentially, which also gives the exact error.
pub(crate) fn bin_loadcell_checked(
    path: &Path,
    bin_s: f64,
    limits: &SampleLimits,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Binned<LoadcellBin>, RecordError> {
    bin_loadcell_chunked(path, bin_s, progress, read::PARALLEL_CHUNK_BYTES, Some(limits))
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
    limits: Option<&SampleLimits>,
) -> Result<Binned<LoadcellBin>, RecordError> {
    let mut out = Binned { bin_s, ..Default::default() };
    let accept = |ft: &[f64; 6]| limits.is_none_or(|l| l.loadcell_ok(ft));
    let accept: Option<&read::AcceptFt<'_>> = limits.map(|_| &accept as _);
    let parallel = read::read_loadcell_parallel_checked(path, chunk_bytes, accept, &mut |samples, bytes| {
        for (t, ft) in samples {
            add_loadcell(&mut out, *t, ft);
        }
        progress(bytes);
    })?;
    let warnings = match parallel {
        Some(summary) => {
            out.samples = summary.rows;
            if let Some(l) = limits {
                for (line, t_s, ft) in summary.rejected_first {
                    out.reject(line, t_s, l.loadcell_reason(&ft).unwrap_or_default());
                }
                out.rejected = summary.rejected;
            }
            summary.warnings
        }
        None => {
            // Declined (or something is wrong): start again, sequentially.
            out = Binned { bin_s, ..Default::default() };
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
            r.warnings().to_vec()
        }
    };
    out.bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    collect_warnings(&mut out, &warnings);
    Ok(out)
}

/// Read a `tunnel.csv` into bins (the unit tests' shorthand: the reduction
/// calls [`bin_tunnel_checked`]).
#[cfg(test)]
fn bin_tunnel(path: &Path, bin_s: f64) -> Result<Binned<TunnelBin>, RecordError> {
    bin_tunnel_checked(path, bin_s, &SampleLimits::FINITE)
}

/// Read a `tunnel.csv` into bins, leaving out (and counting) the samples outside `limits`.
///
/// Plain files go by the fast path (`read::read_tunnel_fast`); one it
/// declines is read again, from the start, by the exact [`TunnelReader`],
/// which gives the same samples or the located error.
pub(crate) fn bin_tunnel_checked(
    path: &Path,
    bin_s: f64,
    limits: &SampleLimits,
) -> Result<Binned<TunnelBin>, RecordError> {
    let checked = *limits != SampleLimits::FINITE;
    let mut out = Binned { bin_s, ..Default::default() };
    let fast = read::read_tunnel_fast(path, &mut |line, s| {
        if !checked || limits.tunnel_ok(s) {
            add_tunnel(&mut out, s);
        } else if let Some(why) = limits.tunnel_reason(s) {
            out.reject(line, s.t_s, why);
        }
    })?;
    out.bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    if let Some(sum) = fast {
        out.samples = sum.rows;
        collect_warnings(&mut out, &sum.warnings);
        return Ok(out);
    }
    let mut r = TunnelReader::open(path)?;
    if checked {
        r = r.lenient();
    }
    let mut out = Binned { bin_s, ..Default::default() };
    while let Some(s) = r.next_sample()? {
        if checked && let Some(why) = limits.tunnel_reason(&s) {
            out.reject(r.line(), s.t_s, why);
            continue;
        }
        add_tunnel(&mut out, &s);
    }
    out.samples = r.rows();
    out.bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    collect_warnings(&mut out, r.warnings());
    Ok(out)
}

fn add_tunnel(out: &mut Binned<TunnelBin>, s: &TunnelSample) {
    let k = bin_index(s.t_s, out.bin_s);
    if k >= out.bins.len() {
        out.bins.resize(k + 1, TunnelBin::default());
    }
    out.bins[k].add(s);
    out.t_last_s = s.t_s;
}

/// Add samples given column by column, `t` never decreasing: each bin's
/// run of samples is found by a galloping search (bins are monotone in
/// `t`) and added with [`LoadcellBin::add_columns`], which sums them in
/// the order [`add_loadcell`] would, so the bins are the same bit for bit.
fn add_loadcell_columns(out: &mut Binned<LoadcellBin>, t: &[f64], ft: [&[f64]; 6], scale: [f64; 6]) {
    let mut i = 0;
    while i < t.len() {
        let k = bin_index(t[i], out.bin_s);
        let end = i + run_end(&t[i..], |x| bin_index(x, out.bin_s) == k);
        if k >= out.bins.len() {
            out.bins.resize(k + 1, LoadcellBin::default());
        }
        out.bins[k].add_columns(&t[i..end], ft.map(|c| &c[i..end]), scale);
        i = end;
    }
    if let Some(&last) = t.last() {
        out.t_last_s = last;
    }
}

/// Length of the leading run of `v` where `same` holds, for a `same` that
/// holds on a prefix of `v` and at least at `v[0]`: steps of 1, 2, 4, …
/// then a binary search, so O(log run) calls of `same`.
fn run_end(v: &[f64], same: impl Fn(f64) -> bool) -> usize {
    let (mut lo, mut step) = (1, 1);
    while lo + step <= v.len() && same(v[lo + step - 1]) {
        lo += step;
        step *= 2;
    }
    let hi = (lo + step).min(v.len());
    lo + v[lo..hi].partition_point(|&x| same(x))
}

/// Read an archived load-cell stream (docs/archive.md) into bins: the same
/// samples in the same order as from the CSV, so the same bins bit for bit.
/// A batch with every sample within `limits` (the common case) is binned
/// column by column; any other batch sample by sample.
///
/// Samples outside `limits` are left out and counted as on the CSV path;
/// a rejected sample is named by the line it had in the CSV the archive was
/// exported from (row + 2: the header is line 1).
pub(crate) fn bin_loadcell_archive(
    path: &Path,
    bin_s: f64,
    limits: &SampleLimits,
) -> Result<Binned<LoadcellBin>, RecordError> {
    let mut out = Binned { bin_s, ..Default::default() };
    let sum = archive::read::read_loadcell(path, &mut |b| {
        if limits.loadcell_all_within(&b.ft, &b.scale) {
            add_loadcell_columns(&mut out, b.t_s, b.ft, b.scale);
            return;
        }
        for (i, &t) in b.t_s.iter().enumerate() {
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
pub(crate) fn bin_tunnel_archive(
    path: &Path,
    bin_s: f64,
    limits: &SampleLimits,
) -> Result<Binned<TunnelBin>, RecordError> {
    let mut out = Binned { bin_s, ..Default::default() };
    let mut row = 0u64;
    let sum = archive::read::read_tunnel(path, &mut |s| {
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

/// The two stream files of a run folder, or of a run of an archive.
pub(crate) fn stream_files(run_dir: &Path) -> [std::path::PathBuf; 2] {
    match archive::ArchiveRun::of(run_dir) {
        Some(run) => [run.part("loadcell"), run.part("tunnel")],
        None => [run_dir.join(record::LOADCELL_CSV), run_dir.join(record::TUNNEL_CSV)],
    }
}

/// What one run's files give: its `run.toml`, both streams binned, its events.
pub(crate) type RunData = (RunMeta, Binned<LoadcellBin>, Binned<TunnelBin>, Vec<EventRow>);

/// Read a run: a run folder of CSV files, or `<archive>/<run_id>` naming a
/// run of a Parquet archive ([`archive::ArchiveRun::of`]). Both streams are
/// read at once.
pub(crate) fn read_run(
    run_dir: &Path,
    bin_s: f64,
    limits_of: impl FnOnce(&RunMeta) -> SampleLimits,
    progress: &(dyn Fn(u64) + Sync),
) -> anyhow::Result<RunData> {
    if let Some(run) = archive::ArchiveRun::of(run_dir) {
        let meta = archive::read::read_meta(&run)?;
        let limits = limits_of(&meta);
        let (lp, tp) = (run.part("loadcell"), run.part("tunnel"));
        let (lc, tn) = rayon::join(
            || bin_loadcell_archive(&lp, bin_s, &limits),
            || bin_tunnel_archive(&tp, bin_s, &limits),
        );
        let (lc, tn) = (lc?, tn?);
        progress(lc.bytes + tn.bytes);
        let events = archive::read::read_events(&run.part("events"))?;
        return Ok((meta, lc, tn, events));
    }
    let meta = RunMeta::load(run_dir)?;
    let limits = limits_of(&meta);
    let lpath = run_dir.join(record::LOADCELL_CSV);
    let tpath = run_dir.join(record::TUNNEL_CSV);
    let (lc, tn) = rayon::join(
        || bin_loadcell_checked(&lpath, bin_s, &limits, progress),
        || bin_tunnel_checked(&tpath, bin_s, &limits),
    );
    let (lc, tn) = (lc?, tn?);
    progress(tn.bytes);
    let (events, _) = record::read_events(&run_dir.join(record::EVENTS_CSV))?;
    Ok((meta, lc, tn, events))
}

/// Sum of load-cell bins `a..b`: (n, Σt, Σch).
pub(crate) fn sum_loadcell(bins: &[LoadcellBin], a: usize, b: usize) -> (u64, f64, [f64; 6]) {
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

    /// One bin as bit patterns: n, Σt, Σ, Σ², min, max.
    type BinBits = (u32, u64, [u64; 6], [u64; 6], [u64; 6], [u64; 6]);

    /// Bins as bit patterns, to compare exactly (NaN-free, so `==` on bits is equality).
    fn bits(b: &Binned<LoadcellBin>) -> Vec<BinBits> {
        b.bins
            .iter()
            .map(|x| {
                let f = |a: [f64; 6]| a.map(f64::to_bits);
                (x.n, x.sum_t.to_bits(), f(x.sum), f(x.sum_sq), f(x.min), f(x.max))
            })
            .collect()
    }

    #[test]
    fn column_binning_gives_the_bits_of_sample_by_sample_binning() {
        // Quantised loads with both zeros (the simulator writes -0.0000 and
        // 0.0000), a gap of empty bins, runs of one sample per bin and of
        // many, and batches that cut bins anywhere, with a factor to SI.
        let mut rng = crate::sim::rng::Rng::new(5);
        let (mut t, mut cols) = (Vec::new(), [(); 6].map(|_| Vec::new()));
        let mut ts = 0.0;
        for k in 0..20_000 {
            ts += if k == 9_000 {
                0.75
            } else if k > 15_000 {
                0.13
            } else {
                1e-3
            };
            t.push((ts * 1e6f64).round() / 1e6);
            for (c, col) in cols.iter_mut().enumerate() {
                let q = ((rng.uniform() - 0.5) * 6.0).round() * 0.0056202 * c as f64;
                col.push(if q == 0.0 && rng.uniform() < 0.5 { -0.0 } else { q });
            }
        }
        let scale =
            [crate::units::N_PER_LBF, 1.0, crate::units::N_PER_LBF, crate::units::NM_PER_LBFIN, 1.0, 2.5];
        let mut one = Binned { bin_s: 0.1, ..Default::default() };
        for i in 0..t.len() {
            let ft = [0, 1, 2, 3, 4, 5].map(|c| cols[c][i] * scale[c]);
            add_loadcell(&mut one, t[i], &ft);
        }
        for batch in [1, 7, 100, 999, 1000, 4096, 20_000] {
            let mut col = Binned { bin_s: 0.1, ..Default::default() };
            for a in (0..t.len()).step_by(batch) {
                let b = (a + batch).min(t.len());
                add_loadcell_columns(&mut col, &t[a..b], [0, 1, 2, 3, 4, 5].map(|c| &cols[c][a..b]), scale);
            }
            assert_eq!(bits(&col), bits(&one), "batches of {batch}");
            assert_eq!(col.t_last_s, one.t_last_s);
        }
        assert!(one.bins.iter().any(|b| b.n == 0) && one.bins.iter().any(|b| b.n == 1));
        // Ties between zeros keep the first; the extremes are the sample values.
        assert_eq!(lower(0.0, -0.0).to_bits(), 0.0f64.to_bits());
        assert_eq!(lower(-0.0, 0.0).to_bits(), (-0.0f64).to_bits());
        assert_eq!(higher(-0.0, 0.0).to_bits(), (-0.0f64).to_bits());
        assert_eq!((lower(1.0, -2.0), higher(1.0, 3.0)), (-2.0, 3.0));
    }

    #[test]
    fn runs_end_where_the_bin_changes_whatever_their_length() {
        for len in 1..300usize {
            for run in 1..=len {
                let v: Vec<f64> = (0..len).map(|i| if i < run { 1.0 } else { 2.0 }).collect();
                assert_eq!(run_end(&v, |x| x == 1.0), run, "len {len}");
            }
        }
    }

    #[test]
    fn quick_limit_checks_agree_with_the_reasons() {
        let l = SampleLimits::for_run([130.0, 130.0, 400.0, 10.0, 10.0, 10.0], &TunnelConfig::ncsu());
        for x in [0.0, -0.0, 259.9, 260.0, 260.1, -300.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let ft = [1.0, x, 2.0, 0.5, 0.1, x / 40.0];
            assert_eq!(l.loadcell_ok(&ft), l.loadcell_reason(&ft).is_none(), "{x}");
            let cols: [&[f64]; 6] = [&[ft[0]], &[ft[1]], &[ft[2]], &[ft[3]], &[ft[4]], &[ft[5]]];
            assert_eq!(l.loadcell_all_within(&cols, &[1.0; 6]), l.loadcell_ok(&ft), "{x}");
            let s = TunnelSample { t_s: 0.0, seq: None, q_pa: x, t_k: 293.0, rho_kgm3: 1.2, v_ms: 20.0 };
            assert_eq!(l.tunnel_ok(&s), l.tunnel_reason(&s).is_none(), "{x}");
            let s = TunnelSample { v_ms: x, ..s };
            assert_eq!(l.tunnel_ok(&s), l.tunnel_reason(&s).is_none(), "{x}");
        }
    }

    #[test]
    fn bin_index_is_the_floor_of_t_over_the_width_clamped_at_zero() {
        let ts =
            [0.0, -0.0, 0.3, 0.29999999, 1e-12, -1e-12, -0.05, -7.0, 3607.123456, f64::NAN, f64::INFINITY];
        for t in ts.into_iter().chain((0..100_000).map(|k| k as f64 * 1e-4 - 0.5)) {
            let want = (t / 0.1 + 1e-9).floor().max(0.0) as usize;
            assert_eq!(bin_index(t, 0.1), want, "t = {t}");
        }
        assert_eq!(bin_index(0.3, 0.1), 3);
        assert_eq!(bin_index(f64::NEG_INFINITY, 0.1), 0);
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
        let one = bin_loadcell_chunked(&p, 0.01, &|_| {}, u64::MAX, None).unwrap();
        assert!(one.partial_last_line && one.lost > 10 && one.bins.len() > 200);
        // The parallel reader takes this file (it is not falling back).
        assert!(read::read_loadcell_parallel(&p, 200, &mut |_, _| {}).unwrap().is_some());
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
        // and the same file with one value written `1.2e0` at its end, which
        // the fast path declines: the exact reader then reads all of it.
        let dir = tempfile::tempdir().unwrap();
        let cfg = TunnelConfig::ncsu();
        let limits = SampleLimits::for_run(cfg.range6(), &cfg);
        let mut binned = Vec::new();
        for last_rho in ["1.2", "1.2e0"] {
            let p = dir.path().join(format!("tunnel-{last_rho}.csv"));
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
            let fast = read::read_tunnel_fast(&p, &mut |_, _| {}).unwrap();
            assert_eq!(fast.is_some(), last_rho == "1.2", "the fast path takes only the plain file");
            let b = bin_tunnel_checked(&p, 0.1, &limits).unwrap();
            binned.push(Binned { bytes: 0, ..b });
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
}
