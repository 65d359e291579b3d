//! Means of autocorrelated samples and their honest standard errors.
//!
//! Load-cell samples at 10 kHz are far from independent: vortex shedding,
//! tunnel unsteadiness and the sting's own vibration correlate them over
//! milliseconds to seconds, so σ/√N would understate the error of a mean by
//! an order of magnitude. The method of batch means groups consecutive
//! samples into batches long enough that the batch means are nearly
//! uncorrelated; the standard error of the mean is then the standard
//! deviation of the batch means over √(number of batches), with
//! (batches − 1) degrees of freedom, and the effective sample count is
//! N_eff = σ²/SE². The batch length is chosen per plateau: the shortest of
//! 0.1 s … 10 s whose batch means have a lag-1 autocorrelation below 0.2
//! while at least 10 batches remain.
//!
//! Coverage: the combined standard uncertainty is expanded to 95 % with
//! Student's t at the Welch–Satterthwaite effective degrees of freedom
//! (GUM, JCGM 100:2008, G.4).

use statrs::distribution::{ContinuousCDF, StudentsT};

use crate::units::resolution_u;

/// Batch lengths tried, in bins.
pub(crate) const BATCH_CANDIDATES: [usize; 9] = [1, 2, 5, 10, 20, 30, 50, 70, 100];
/// Fewest batches a standard error is computed from.
pub(crate) const MIN_BATCHES: usize = 10;
/// Largest lag-1 autocorrelation of batch means accepted.
pub(crate) const MAX_LAG1: f64 = 0.2;

/// Group per-bin means (with their sample counts as weights) into batches of `m` bins.
/// Empty bins (weight 0) contribute nothing; a batch with no samples is dropped.
pub(crate) fn batches(values: &[f64], weights: &[f64], m: usize) -> Vec<(f64, f64)> {
    values
        .chunks(m)
        .zip(weights.chunks(m))
        .filter_map(|(v, w)| {
            let sw: f64 = w.iter().sum();
            if sw <= 0.0 {
                return None;
            }
            let s: f64 = v.iter().zip(w).filter(|(_, w)| **w > 0.0).map(|(v, w)| v * w).sum();
            Some((s / sw, sw))
        })
        .collect()
}

/// Mean and sample variance of `x`.
pub(crate) fn mean_var(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = if x.len() > 1 { x.iter().map(|a| (a - m) * (a - m)).sum::<f64>() / (n - 1.0) } else { f64::NAN };
    (m, v)
}

/// Lag-1 autocorrelation of `x` (0 for fewer than 3 values or no spread).
pub(crate) fn lag1_autocorrelation(x: &[f64]) -> f64 {
    if x.len() < 3 {
        return 0.0;
    }
    let (m, _) = mean_var(x);
    let den: f64 = x.iter().map(|a| (a - m) * (a - m)).sum();
    if den <= 0.0 {
        return 0.0;
    }
    let num: f64 = x.windows(2).map(|w| (w[0] - m) * (w[1] - m)).sum();
    num / den
}

/// The standard error of a mean by batch means.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub(crate) struct BatchEstimate {
    /// Bins per batch.
    pub batch_bins: usize,
    /// Batches used.
    pub n_batches: usize,
    /// Standard error of the mean.
    pub se: f64,
    /// Degrees of freedom (batches − 1).
    pub dof: f64,
    /// Lag-1 autocorrelation of the batch means.
    pub lag1: f64,
}

/// Standard error of the weighted mean of per-bin values by batches of `m` bins.
pub(crate) fn batch_estimate(values: &[f64], weights: &[f64], m: usize) -> BatchEstimate {
    let b = batches(values, weights, m);
    let x: Vec<f64> = b.iter().map(|(v, _)| *v).collect();
    let (_, var) = mean_var(&x);
    BatchEstimate {
        batch_bins: m,
        n_batches: x.len(),
        se: (var / x.len() as f64).sqrt(),
        dof: x.len().saturating_sub(1) as f64,
        lag1: lag1_autocorrelation(&x),
    }
}

/// Choose the batch length for a series: the shortest candidate whose batch
/// means are nearly uncorrelated with at least [`MIN_BATCHES`] batches; failing
/// that, the candidate with the least autocorrelation (the longest batches
/// still giving 3 or more).
pub(crate) fn choose_batch(values: &[f64], weights: &[f64]) -> usize {
    choose_batch_by(|m| {
        let est = batch_estimate(values, weights, m);
        (est.n_batches, est.lag1)
    })
}

/// The batch-length rule of [`choose_batch`] (method of batch means: the
/// batch means of [`BATCH_CANDIDATES`] bins tried in turn, the first with at
/// least [`MIN_BATCHES`] batches and a lag-1 autocorrelation below
/// [`MAX_LAG1`] taken; Law & Kelton, *Simulation Modeling and Analysis*,
/// §9.5.3) for any series: `batches_of(m)` gives the number of batches of
/// `m` bins and the lag-1 autocorrelation of their means. A point's
/// coefficients use it on the coefficient formed batch by batch.
pub(crate) fn choose_batch_by(mut batches_of: impl FnMut(usize) -> (usize, f64)) -> usize {
    let mut best: Option<(f64, usize)> = None;
    for &m in &BATCH_CANDIDATES {
        let (n_batches, lag1) = batches_of(m);
        if n_batches < 3 {
            break;
        }
        if n_batches >= MIN_BATCHES && lag1 < MAX_LAG1 {
            return m;
        }
        if best.is_none_or(|(l, _)| lag1 < l) {
            best = Some((lag1, m));
        }
    }
    best.map_or(1, |(_, m)| m)
}

/// Sample variance of `n` values from their sum and sum of squares, as a
/// bin keeps them: s² = (Σx²/n − x̄²)·n/(n − 1) (GUM, JCGM 100:2008, eq. 4),
/// never negative (rounding of the one-pass form).
pub(crate) fn variance_from_sums(n: f64, sum: f64, sum_sq: f64) -> f64 {
    let m = sum / n;
    ((sum_sq / n - m * m) * n / (n - 1.0)).max(0.0)
}

/// Student's t for 95 % two-sided coverage at `dof` degrees of freedom (1.96 when infinite).
pub(crate) fn t95(dof: f64) -> f64 {
    if !dof.is_finite() || dof > 1e6 {
        return 1.959_963_984_540_054;
    }
    StudentsT::new(0.0, 1.0, dof.max(1.0)).map(|t| t.inverse_cdf(0.975)).unwrap_or(12.706)
}

/// Welch–Satterthwaite effective degrees of freedom of a sum of independent
/// standard uncertainties `u_i` with `dof_i` (∞ for Type B components).
pub(crate) fn welch_satterthwaite(components: &[(f64, f64)]) -> f64 {
    let uc2: f64 = components.iter().map(|(u, _)| u * u).sum();
    let den: f64 =
        components.iter().filter(|(_, d)| d.is_finite() && *d > 0.0).map(|(u, d)| u.powi(4) / d).sum();
    if den <= 0.0 { f64::INFINITY } else { uc2 * uc2 / den }
}

/// Standard uncertainty a quantiser of step `r` leaves in the *mean* of
/// samples whose noise has standard deviation `sigma`. Noise dithers the
/// quantiser: the bias of the mean is bounded by (r/π)·exp(−2π²σ²/r²)
/// (Widrow & Kollár, *Quantization Noise*, 2008, ch. 5, the first term of the
/// characteristic-function series). With no noise it is the resolution's
/// rectangular r/(2√3); with σ ≳ r/2 it vanishes.
pub(crate) fn quantisation_u(r: f64, sigma: f64) -> f64 {
    let x = sigma / r;
    resolution_u(r) * (-2.0 * std::f64::consts::PI.powi(2) * x * x).exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// AR(1) series x_k = φ x_{k-1} + e_k, deterministic pseudo-random e.
    fn ar1(n: usize, phi: f64, seed: u64) -> Vec<f64> {
        let mut s = seed;
        let mut x = 0.0;
        (0..n)
            .map(|_| {
                // xorshift, Box–Muller
                let mut u = || {
                    s ^= s << 13;
                    s ^= s >> 7;
                    s ^= s << 17;
                    (s >> 11) as f64 / (1u64 << 53) as f64
                };
                let (u1, u2) = (u().max(1e-300), u());
                let e = (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos();
                x = phi * x + e;
                x
            })
            .collect()
    }

    #[test]
    fn t_quantiles() {
        assert!((t95(1.0) - 12.706).abs() < 1e-3);
        assert!((t95(10.0) - 2.228).abs() < 1e-3);
        assert!((t95(f64::INFINITY) - 1.960).abs() < 1e-3);
    }

    #[test]
    fn welch_satterthwaite_limits() {
        // One Type A component: its own dof.
        assert!((welch_satterthwaite(&[(1.0, 9.0)]) - 9.0).abs() < 1e-12);
        // Two equal components with 9 dof each: 18.
        assert!((welch_satterthwaite(&[(1.0, 9.0), (1.0, 9.0)]) - 18.0).abs() < 1e-9);
        assert!(welch_satterthwaite(&[(1.0, f64::INFINITY)]).is_infinite());
    }

    #[test]
    fn batch_means_see_autocorrelation() {
        // AR(1) with φ = 0.9: the variance of the mean is (1+φ)/(1-φ) = 19 times
        // the naive one. Batch means must find a larger SE than σ/√N.
        let n = 20_000;
        let x = ar1(n, 0.9, 7);
        let w = vec![1.0; n];
        let (_, var) = mean_var(&x);
        let naive = (var / n as f64).sqrt();
        let m = choose_batch(&x, &w);
        let est = batch_estimate(&x, &w, m);
        let ratio = est.se / naive;
        assert!(m >= 10, "batch {m}");
        assert!(ratio > 3.0 && ratio < 6.0, "se ratio {ratio} (theory √19 = 4.36)");
        // White noise: batch length 1 is accepted.
        let white = ar1(5_000, 0.0, 3);
        assert_eq!(choose_batch(&white, &vec![1.0; 5_000]), 1);
    }

    #[test]
    fn one_pass_variance_matches_two_pass() {
        let x = [1.0, 2.0, 4.0, 7.0];
        let (_, var) = mean_var(&x);
        let (sum, sum_sq) = (x.iter().sum::<f64>(), x.iter().map(|a| a * a).sum::<f64>());
        assert!((variance_from_sums(4.0, sum, sum_sq) - var).abs() < 1e-12);
        assert!((var - 7.0).abs() < 1e-12, "mean 3.5, squares 6.25+2.25+0.25+12.25 = 21, / 3");
        // A constant whose one-pass variance rounds below zero is 0, not negative.
        let v = variance_from_sums(3.0, 0.3, 0.029_999_999_999);
        assert!((0.0..1e-12).contains(&v), "{v}");
    }

    #[test]
    fn the_batch_rule_takes_the_first_uncorrelated_length() {
        // Correlated until 5 bins per batch: 5 is taken.
        let lag = |m: usize| (1000 / m, if m < 5 { 0.5 } else { 0.1 });
        assert_eq!(choose_batch_by(lag), 5);
        // Never uncorrelated: the least correlated while at least 3 batches remain.
        let lag = |m: usize| (100 / m, 1.0 / m as f64 + 0.3);
        assert_eq!(choose_batch_by(lag), 30, "100/50 = 2 batches is too few");
        // Too few batches from the start: 1.
        assert_eq!(choose_batch_by(|_| (2, 0.0)), 1);
    }

    #[test]
    fn batches_skip_empty_bins() {
        let b = batches(&[1.0, f64::NAN, 3.0, 5.0], &[1.0, 0.0, 1.0, 2.0], 2);
        assert_eq!(b, vec![(1.0, 1.0), (13.0 / 3.0, 3.0)]);
        assert!((resolution_u(1.0 / 40.0) - 0.007_216_9).abs() < 1e-6);
        assert_eq!(quantisation_u(0.025, 0.0), resolution_u(0.025));
        assert!(quantisation_u(0.025, 0.0125) < 0.01 * resolution_u(0.025));
    }
}
