//! Load-cell zero and its drift.
//!
//! The cell is biased at wind-off before the run, but a strain-gauge bridge
//! drifts as it warms (the thesis's cell ran for the length of a q sweep).
//! Every run opens and closes with the wind off; the mean reading in each of
//! those windows is the zero at that time, and the zero at any moment in
//! between is interpolated linearly in time. A run without its closing zero
//! (an aborted run, an old recording) is corrected with the opening zero
//! alone and flagged as not drift-corrected.

use super::bins::LoadcellBin;
use super::plateau::Plateau;
use super::stats;

/// The mean reading of one wind-off window.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Zero {
    /// Mean time of the samples, s.
    pub t_s: f64,
    /// Mean of each channel, N and N·m.
    pub mean: [f64; 6],
    /// Standard error of each mean (batch means).
    pub se: [f64; 6],
    /// Degrees of freedom of the standard errors.
    pub dof: f64,
    /// Samples averaged.
    pub n: u64,
}

/// The zero of a run as a function of time.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct DriftLine {
    /// Opening zero.
    pub start: Option<Zero>,
    /// Closing zero.
    pub end: Option<Zero>,
}

/// The mean of load-cell bins over a window, with batch-means standard errors.
pub(super) fn zero_of(bins: &[LoadcellBin], w: &Plateau) -> Option<Zero> {
    let a = w.bin_start.min(bins.len());
    let b = w.bin_end.min(bins.len());
    let slice = &bins[a..b];
    let n: u64 = slice.iter().map(|x| x.n as u64).sum();
    if n == 0 {
        return None;
    }
    let weights: Vec<f64> = slice.iter().map(|x| x.n as f64).collect();
    let t_s = slice.iter().map(|x| x.sum_t).sum::<f64>() / n as f64;
    let mut mean = [0.0; 6];
    let mut se = [0.0; 6];
    let mut dof = f64::INFINITY;
    for ch in 0..6 {
        mean[ch] = slice.iter().map(|x| x.sum[ch]).sum::<f64>() / n as f64;
        let vals: Vec<f64> =
            slice.iter().map(|x| if x.n > 0 { x.sum[ch] / x.n as f64 } else { 0.0 }).collect();
        let m = stats::choose_batch(&vals, &weights);
        let est = stats::batch_estimate(&vals, &weights, m);
        se[ch] = if est.se.is_finite() { est.se } else { 0.0 };
        dof = dof.min(est.dof.max(1.0));
    }
    Some(Zero { t_s, mean, se, dof, n })
}

impl DriftLine {
    /// Whether both zeros exist, so drift is removed.
    pub fn corrected(&self) -> bool {
        self.start.is_some() && self.end.is_some()
    }

    /// Interpolation weights (w_start, w_end) at time `t`.
    fn weights(&self, t: f64) -> (f64, f64) {
        match (self.start, self.end) {
            (Some(a), Some(b)) if b.t_s > a.t_s => {
                let w1 = (t - a.t_s) / (b.t_s - a.t_s);
                (1.0 - w1, w1)
            }
            (Some(_), _) => (1.0, 0.0),
            (None, Some(_)) => (0.0, 1.0),
            (None, None) => (0.0, 0.0),
        }
    }

    /// The zero at time `t`, each channel (0 where the run has no zero at all).
    pub fn offset_at(&self, t: f64) -> [f64; 6] {
        let (w0, w1) = self.weights(t);
        let z0 = self.start.map_or([0.0; 6], |z| z.mean);
        let z1 = self.end.map_or([0.0; 6], |z| z.mean);
        std::array::from_fn(|i| w0 * z0[i] + w1 * z1[i])
    }

    /// Standard uncertainty of the zero at `t`, each channel, and its degrees of freedom.
    pub fn u_offset_at(&self, t: f64) -> ([f64; 6], f64) {
        let (w0, w1) = self.weights(t);
        let s0 = self.start.map_or([0.0; 6], |z| z.se);
        let s1 = self.end.map_or([0.0; 6], |z| z.se);
        let dof = [self.start, self.end].iter().flatten().map(|z| z.dof).fold(f64::INFINITY, f64::min);
        (std::array::from_fn(|i| (w0 * s0[i]).hypot(w1 * s1[i])), dof)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn zero(t: f64, v: f64) -> Zero {
        Zero { t_s: t, mean: [v; 6], se: [0.01; 6], dof: 20.0, n: 1000 }
    }

    #[test]
    fn linear_in_time_between_zeros() {
        let d = DriftLine { start: Some(zero(5.0, 1.0)), end: Some(zero(105.0, 3.0)) };
        assert!(d.corrected());
        assert!((d.offset_at(55.0)[2] - 2.0).abs() < 1e-12);
        assert!((d.offset_at(5.0)[0] - 1.0).abs() < 1e-12);
        let (u, dof) = d.u_offset_at(55.0);
        assert!((u[0] - 0.01 / 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(dof, 20.0);
        // Opening zero only: constant, not drift-corrected.
        let d = DriftLine { start: Some(zero(5.0, 1.0)), end: None };
        assert!(!d.corrected());
        assert_eq!(d.offset_at(500.0), [1.0; 6]);
        assert_eq!(DriftLine::default().offset_at(3.0), [0.0; 6]);
    }

    #[test]
    fn zero_of_a_window() {
        let mut bins = vec![LoadcellBin::default(); 30];
        for (k, b) in bins.iter_mut().enumerate() {
            b.n = 10;
            b.sum_t = 10.0 * (k as f64 * 0.1 + 0.05);
            b.sum = [10.0 * 2.0; 6];
            b.sum[1] = 10.0 * if k % 2 == 0 { 1.9 } else { 2.1 };
        }
        let w = Plateau {
            bin_start: 0,
            bin_end: 20,
            t_start_s: 0.0,
            t_end_s: 2.0,
            q_pa: 0.0,
            kind: super::super::PlateauKind::WindOff,
            source: super::super::PlateauSource::Detected,
        };
        let z = zero_of(&bins, &w).unwrap();
        assert_eq!(z.n, 200);
        assert!((z.mean[1] - 2.0).abs() < 1e-12 && (z.t_s - 1.0).abs() < 1e-12);
        assert!(z.se[0] < 1e-12 && z.se[1] > 0.0);
    }
}
