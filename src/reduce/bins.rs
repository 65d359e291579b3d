//! Binning as the reduction sees it: the bins every run is read into.
//!
//! The bin accumulators ([`LoadcellBin`], [`TunnelBin`], [`Binned`]), the
//! sample limits and the one entry point that reads a run's streams from
//! CSV (exact or fast) or Parquet into them (`read_run`) are the record
//! layer's (`crate::record::read`): the readers fill the bins and the
//! reduction, the report and the live console take them from below. What
//! is left here is what only the reduction does with them: sums over a
//! window of whole bins.

pub use crate::record::read::bins::{Binned, Gap, LoadcellBin, Rejected, TunnelBin};
pub(crate) use crate::record::read::bins::{DEFAULT_BIN_S, SampleLimits, bin_index};
pub(crate) use crate::record::read::run::{ReadOptions, read_run, stream_files};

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

    #[test]
    fn window_sums_add_the_bins_inside_and_clamp_the_ends() {
        let mut bins = vec![LoadcellBin::default(); 4];
        for (k, b) in bins.iter_mut().enumerate() {
            for i in 0..=k {
                b.add(k as f64 * 0.1 + i as f64 * 0.01, &[1.0, 2.0, 0.0, 0.0, 0.0, k as f64]);
            }
        }
        let (n, _, s) = sum_loadcell(&bins, 1, 3);
        assert_eq!((n, s[0], s[1], s[5]), (5, 5.0, 10.0, 2.0 + 6.0));
        // A window beyond the bins sums what there is.
        assert_eq!(sum_loadcell(&bins, 2, 99).0, 7);
        assert_eq!(sum_loadcell(&bins, 9, 99).0, 0);
    }
}
