//! Binning: the accumulators a run's streams are read into, fixed-width
//! time bins.
//!
//! A bin (0.1 s by default: 1000 load-cell samples at 10 kHz) keeps the
//! count, the sums and the extremes of every channel. Means over any window
//! made of whole bins, the batch means of the reduction's statistics, its
//! zero windows and the diagnostic plots of the report all follow from the
//! bins, so a run is read once and memory stays at a few MB per hour of
//! recording whatever the sample rate.
//!
//! Why the bins are here, in the record layer, and not in the reduction:
//! they are the one form in which every reader hands a run on (CSV exact,
//! CSV fast, Parquet: [`super::run`]), and the live console bins the
//! samples it records with the same rule ([`LoadcellBin::add`],
//! [`TunnelBin::add`]). So the readers fill them and everything above
//! (reduce, report, acquire) takes them, and no arrow points up: the
//! accumulators know nothing of plateaus, tares or coefficients.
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

use super::chunk::{MAX_REJECTED_KEPT, TimedFt};
use super::{ReadWarning, TunnelSample};
use crate::config::{TunnelConfig, num};
use crate::record::time_axis::{MAX_SPAN_S, TimeAxisReport};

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
    ///
    /// Only if every sample is within `abs_max` (|x| ≤ abs_max[c], as
    /// [`SampleLimits::loadcell_ok`] tests one): otherwise the bin is left
    /// as it was and `false` returned, for the caller to take the run a
    /// sample at a time. The test costs nothing extra: the bin's extremes
    /// before the run were within the limits (every sample in it passed),
    /// so the extremes after it are within them exactly when every sample
    /// of the run is; a NaN, which no comparison catches, makes the sums NaN.
    pub(crate) fn add_columns_within(
        &mut self,
        t: &[f64],
        ft: [&[f64]; 6],
        scale: [f64; 6],
        abs_max: &[f64; 6],
    ) -> bool {
        let ok = ft.iter().all(|c| c.len() == t.len());
        self.add_with(t.len(), |i| t[i], |i, c| ft[c][i] * scale[c], ok, Some(abs_max))
    }

    /// Add a run of `(t_s, ft)` rows in order: the same sums, in the same
    /// order, as [`LoadcellBin::add`] of each row in turn, so the same bits.
    pub(crate) fn add_rows(&mut self, rows: &[TimedFt]) {
        self.add_with(rows.len(), |i| rows[i].0, |i, c| rows[i].1[c], true, None);
    }

    /// The loop behind [`LoadcellBin::add_columns_within`] and [`LoadcellBin::add_rows`]:
    /// `n` samples, the time of sample `i` by `t(i)`, channel `c` of it by
    /// `x(i, c)`; with `abs_max`, stored only if every sample is within it.
    #[inline(always)]
    fn add_with(
        &mut self,
        n: usize,
        t: impl Fn(usize) -> f64,
        x: impl Fn(usize, usize) -> f64,
        ok: bool,
        abs_max: Option<&[f64; 6]>,
    ) -> bool {
        debug_assert!(ok, "columns of one length");
        if n == 0 || !ok {
            return ok;
        }
        let (mut sum, mut sum_sq, mut lo, mut hi, mut sum_t) =
            (self.sum, self.sum_sq, self.min, self.max, self.sum_t);
        if self.n == 0 {
            lo = [0, 1, 2, 3, 4, 5].map(|c| x(0, c));
            hi = lo;
        }
        // Two passes, sums then extremes, so that fewer running values are
        // live at once (25 in one pass are more than the registers hold).
        for i in 0..n {
            sum_t += t(i);
            for c in 0..6 {
                let x = x(i, c);
                sum[c] += x;
                sum_sq[c] += x * x;
            }
        }
        for i in 0..n {
            for c in 0..6 {
                let x = x(i, c);
                lo[c] = lower(lo[c], x);
                hi[c] = higher(hi[c], x);
            }
        }
        if let Some(m) = abs_max
            && !(0..6).fold(true, |ok, c| ok & (lo[c] >= -m[c]) & (hi[c] <= m[c]) & !sum[c].is_nan())
        {
            return false;
        }
        (self.sum, self.sum_sq, self.min, self.max, self.sum_t) = (sum, sum_sq, lo, hi, sum_t);
        self.n += n as u32;
        true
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
    pub fn add(&mut self, s: &TunnelSample) {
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
    /// Anything finite is kept (a plain read: what the strict readers accept).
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
    /// Samples left out because their time lies beyond the span a run can
    /// have ([`MAX_SPAN_S`]): binning them would need more bins than memory
    /// holds (a `t_s` jumping by 1e8 s). The reduction then finds their
    /// lines ([`crate::record::time_axis::TimeAxisGuard`]) and says so.
    pub beyond_span: u64,
    /// What the clock check found in the stream's timestamps, when the
    /// reader checked them as it binned (a tunnel CSV file; `None` otherwise).
    pub clock: Option<TimeAxisReport>,
}

impl<B> Binned<B> {
    /// Count a sample left out as non-physical, naming the first few.
    pub(super) fn reject(&mut self, line: u64, t_s: f64, reason: String) {
        self.rejected += 1;
        if self.rejected_first.len() < MAX_REJECTED_KEPT {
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

/// The partial last line and the gaps a reader reported, into `out`.
pub(super) fn collect_warnings<B>(out: &mut Binned<B>, warnings: &[ReadWarning]) {
    for w in warnings {
        match w {
            ReadWarning::PartialLastLine { .. } => out.partial_last_line = true,
            ReadWarning::Gap { t_s, lost, .. } => out.gaps.push(Gap { t_s: *t_s, lost: *lost }),
        }
    }
    out.lost = out.gaps.iter().map(|g| g.lost).sum();
}

/// Whether bin `k` lies beyond the span a run can have ([`MAX_SPAN_S`]);
/// checked only when the bins would grow, so never on the per-sample path.
fn beyond_span(k: usize, bin_s: f64) -> bool {
    k as f64 * bin_s > MAX_SPAN_S
}

/// Add one load-cell sample to its bin.
pub(super) fn add_loadcell(out: &mut Binned<LoadcellBin>, t_s: f64, ft: &[f64; 6]) {
    let k = bin_index(t_s, out.bin_s);
    if k >= out.bins.len() {
        if beyond_span(k, out.bin_s) {
            out.beyond_span += 1;
            return;
        }
        out.bins.resize(k + 1, LoadcellBin::default());
    }
    out.bins[k].add(t_s, ft);
    out.t_last_s = t_s;
}

/// Add one tunnel sample to its bin.
pub(super) fn add_tunnel(out: &mut Binned<TunnelBin>, s: &TunnelSample) {
    let k = bin_index(s.t_s, out.bin_s);
    if k >= out.bins.len() {
        if beyond_span(k, out.bin_s) {
            out.beyond_span += 1;
            return;
        }
        out.bins.resize(k + 1, TunnelBin::default());
    }
    out.bins[k].add(s);
    out.t_last_s = s.t_s;
}

/// Add samples given column by column, `t` never decreasing, as long as
/// every sample is within `limits`: each bin's run of samples is found by a
/// galloping search (bins are monotone in `t`) and added with
/// [`LoadcellBin::add_columns_within`], which sums them in the order
/// [`add_loadcell`] would, so the bins are the same bit for bit. Returns
/// the index of the first sample of the first run not added (a sample in
/// it is outside the limits), for the caller to go on one sample at a time,
/// or `None` when all were added.
pub(super) fn add_loadcell_columns(
    out: &mut Binned<LoadcellBin>,
    t: &[f64],
    ft: [&[f64]; 6],
    scale: [f64; 6],
    limits: &SampleLimits,
) -> Option<usize> {
    for_each_bin_run(
        out,
        t.len(),
        |i| t[i],
        |bin, r| bin.add_columns_within(&t[r.clone()], ft.map(|c| &c[r.clone()]), scale, &limits.ft_abs_max),
    )
}

/// Walk samples `0..n`, whose times `t(i)` never decrease, one bin's run at
/// a time: each run is found by a galloping search ([`run_end`]) and handed
/// to `add` with its bin; a run beyond the span a run can have is left out
/// and counted, as [`add_loadcell`] leaves out each of its samples. If
/// `add` declines a run (`false`), the walk stops there and returns the
/// run's first index.
#[inline(always)]
fn for_each_bin_run(
    out: &mut Binned<LoadcellBin>,
    n: usize,
    t: impl Fn(usize) -> f64,
    mut add: impl FnMut(&mut LoadcellBin, std::ops::Range<usize>) -> bool,
) -> Option<usize> {
    let bin_s = out.bin_s;
    let mut i = 0;
    while i < n {
        let k = bin_index(t(i), bin_s);
        let end = i + run_end(n - i, |j| bin_index(t(i + j), bin_s) == k);
        if k >= out.bins.len() {
            if beyond_span(k, bin_s) {
                out.beyond_span += (end - i) as u64;
                i = end;
                continue;
            }
            out.bins.resize(k + 1, LoadcellBin::default());
        }
        if !add(&mut out.bins[k], i..end) {
            return Some(i);
        }
        out.t_last_s = t(end - 1);
        i = end;
    }
    None
}

/// Add samples in file order, as [`add_loadcell`] of each in turn gives
/// them, bit for bit: where `t` never decreases (what the readers hand on),
/// each bin's run of samples is found by a galloping search and added at
/// once with [`LoadcellBin::add_rows`], its running sums kept in registers
/// over the run instead of stored back to the bin after every sample.
pub(super) fn add_loadcell_rows(out: &mut Binned<LoadcellBin>, rows: &[TimedFt]) {
    if !rows.windows(2).all(|w| w[0].0 <= w[1].0) {
        for (t, ft) in rows {
            add_loadcell(out, *t, ft);
        }
        return;
    }
    for_each_bin_run(
        out,
        rows.len(),
        |i| rows[i].0,
        |bin, r| {
            bin.add_rows(&rows[r]);
            true
        },
    );
}

/// Length of the leading run of indices `0..len` where `same` holds, for a
/// `same` that holds on a prefix and at least at 0: steps of 1, 2, 4, …
/// then a binary search, so O(log run) calls of `same`.
fn run_end(len: usize, same: impl Fn(usize) -> bool) -> usize {
    let (mut lo, mut step) = (1, 1);
    while lo + step <= len && same(lo + step - 1) {
        lo += step;
        step *= 2;
    }
    // `same(lo - 1)` holds; the first index in lo..hi where it does not.
    let mut hi = (lo + step).min(len);
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if same(mid) { lo = mid + 1 } else { hi = mid }
    }
    lo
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
        let mut rng = crate::rng::Rng::new(5);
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
                let left = add_loadcell_columns(
                    &mut col,
                    &t[a..b],
                    [0, 1, 2, 3, 4, 5].map(|c| &cols[c][a..b]),
                    scale,
                    &SampleLimits::FINITE,
                );
                assert_eq!(left, None);
            }
            assert_eq!(bits(&col), bits(&one), "batches of {batch}");
            assert_eq!(col.t_last_s, one.t_last_s);
            // Rows, as the CSV readers hand them on in chunks.
            let rows: Vec<TimedFt> =
                (0..t.len()).map(|i| (t[i], [0, 1, 2, 3, 4, 5].map(|c| cols[c][i] * scale[c]))).collect();
            let mut by_rows = Binned { bin_s: 0.1, ..Default::default() };
            for chunk in rows.chunks(batch) {
                add_loadcell_rows(&mut by_rows, chunk);
            }
            assert_eq!(bits(&by_rows), bits(&one), "rows in batches of {batch}");
            assert_eq!(by_rows.t_last_s, one.t_last_s);
        }
        // Time going backwards inside a batch (no reader hands that on, but
        // the rows are then binned one by one, never merged into a wrong run),
        // and a time beyond the span a run can have (left out and counted).
        let mut rows: Vec<TimedFt> =
            (0..300).map(|i| (f64::from(i % 150) * 1e-3, [f64::from(i); 6])).collect();
        rows.push((1e12, [1.0; 6]));
        let mut want = Binned { bin_s: 0.1, ..Default::default() };
        for (t, ft) in &rows {
            add_loadcell(&mut want, *t, ft);
        }
        let mut got = Binned { bin_s: 0.1, ..Default::default() };
        add_loadcell_rows(&mut got, &rows);
        assert_eq!((bits(&got), got.beyond_span), (bits(&want), 1));
        let mut sorted = rows.clone();
        sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (mut want, mut got) =
            (Binned { bin_s: 0.1, ..Default::default() }, Binned { bin_s: 0.1, ..Default::default() });
        sorted.iter().for_each(|(t, ft)| add_loadcell(&mut want, *t, ft));
        add_loadcell_rows(&mut got, &sorted);
        assert_eq!((bits(&got), got.beyond_span, got.t_last_s), (bits(&want), 1, want.t_last_s));
        assert!(one.bins.iter().any(|b| b.n == 0) && one.bins.iter().any(|b| b.n == 1));
        // Ties between zeros keep the first; the extremes are the sample values.
        assert_eq!(lower(0.0, -0.0).to_bits(), 0.0f64.to_bits());
        assert_eq!(lower(-0.0, 0.0).to_bits(), (-0.0f64).to_bits());
        assert_eq!(higher(-0.0, 0.0).to_bits(), (-0.0f64).to_bits());
        assert_eq!((lower(1.0, -2.0), higher(1.0, 3.0)), (-2.0, 3.0));
    }

    #[test]
    fn column_binning_stops_at_the_run_of_a_sample_beyond_the_limits() {
        // 1 kHz samples within ±1 but for one of 5 at sample 1234 (in the
        // bin of samples 1200..1300) and a NaN at 2950: the column binner
        // adds the runs before each, says where it stopped, and the caller's
        // sample-by-sample rest gives the bins of binning every sample
        // that passes, one by one.
        let limits = SampleLimits { ft_abs_max: [1.0; 6], ..SampleLimits::FINITE };
        let t: Vec<f64> = (0..3000).map(|i| f64::from(i) * 1e-3).collect();
        let mut cols = [(); 6].map(|_| (0..3000).map(|i| (f64::from(i) * 0.37).sin()).collect::<Vec<f64>>());
        cols[2][1234] = 5.0;
        cols[4][2950] = f64::NAN;
        let row = |i: usize| [0, 1, 2, 3, 4, 5].map(|c| cols[c][i]);
        let mut want = Binned { bin_s: 0.1, ..Default::default() };
        for (i, &ti) in t.iter().enumerate() {
            if limits.loadcell_ok(&row(i)) {
                add_loadcell(&mut want, ti, &row(i));
            }
        }
        let mut got = Binned { bin_s: 0.1, ..Default::default() };
        let mut from = 0;
        let mut stops = Vec::new();
        while let Some(k) = add_loadcell_columns(
            &mut got,
            &t[from..],
            [0, 1, 2, 3, 4, 5].map(|c| &cols[c][from..]),
            [1.0; 6],
            &limits,
        ) {
            // Samples one by one to the end of the bin that declined, then columns again.
            let stop = from + k;
            stops.push(stop);
            let end = stop + (100 - stop % 100);
            for i in stop..end {
                if limits.loadcell_ok(&row(i)) {
                    add_loadcell(&mut got, t[i], &row(i));
                }
            }
            from = end;
        }
        assert_eq!(stops, [1200, 2900]);
        assert_eq!(bits(&got), bits(&want));
        assert_eq!(got.bins[12].n, 99);
        assert_eq!(got.bins[29].n, 99);
    }

    #[test]
    fn runs_end_where_the_bin_changes_whatever_their_length() {
        for len in 1..300usize {
            for run in 1..=len {
                let v: Vec<f64> = (0..len).map(|i| if i < run { 1.0 } else { 2.0 }).collect();
                assert_eq!(run_end(v.len(), |j| v[j] == 1.0), run, "len {len}");
            }
        }
    }

    #[test]
    fn quick_limit_checks_agree_with_the_reasons() {
        let l = SampleLimits::for_run([130.0, 130.0, 400.0, 10.0, 10.0, 10.0], &TunnelConfig::ncsu());
        for x in [0.0, -0.0, 259.9, 260.0, 260.1, -300.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let ft = [1.0, x, 2.0, 0.5, 0.1, x / 40.0];
            assert_eq!(l.loadcell_ok(&ft), l.loadcell_reason(&ft).is_none(), "{x}");
            // The column binner's test, on a fresh bin and on one holding a
            // sample: the same verdict, and a bin left as it was when it fails.
            let cols: [&[f64]; 6] = [&[ft[0]], &[ft[1]], &[ft[2]], &[ft[3]], &[ft[4]], &[ft[5]]];
            for before in [None, Some([3.0, -2.0, 1.0, 0.25, -0.1, 0.0])] {
                let mut bin = LoadcellBin::default();
                if let Some(ft0) = before {
                    bin.add(0.0, &ft0);
                }
                let was = bin;
                let took = bin.add_columns_within(&[0.0], cols, [1.0; 6], &l.ft_abs_max);
                assert_eq!(took, l.loadcell_ok(&ft), "{x}");
                assert_eq!(bin == was, !took, "{x}");
            }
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
}
