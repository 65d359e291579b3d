//! The shortest hold of q that the reduction turns into a point.
//!
//! A planned hold is only worth running if the plateau finder keeps it: the
//! steady test (a 1 s running mean within tolerance over a 3 s window),
//! the trim of the approach and of `settle_s` at each end, `min_hold_s`, and
//! the batch means' [`MIN_BATCHES`] batches each take some of it. Rather
//! than add those up by hand (and drift from the code when one changes),
//! [`shortest_hold_s`] asks the plateau finder itself: it builds the tunnel
//! trace of an ideal schedule (wind off, a linear ramp over the transition,
//! the hold, a ramp down, wind off) at the reduction's bin width, and finds
//! the shortest hold, to 0.1 s, from which a point plateau comes out.

use crate::config::TunnelConfig;
use crate::record::TunnelSample;

use super::bins::{DEFAULT_BIN_S, TunnelBin};
use super::plateau::{MarkMode, PlateauKind, find_plateaus_explained};
use super::stats::MIN_BATCHES;

/// Wind-off time at each end of the ideal trace, s (enough for both zeros).
const WIND_OFF_S: f64 = 15.0;
/// Tunnel samples per bin of the ideal trace.
const PER_BIN: usize = 5;
/// The longest hold searched, s.
const LONGEST_S: f64 = 600.0;
/// Search step, s.
const STEP_S: f64 = 0.1;

/// The tunnel bins of an ideal schedule: `hold_s` at `q_pa` between ramps
/// of `transition_s` and wind-off windows.
fn ideal_trace(q_pa: f64, hold_s: f64, transition_s: f64, bin_s: f64) -> Vec<TunnelBin> {
    let total = 2.0 * (WIND_OFF_S + transition_s) + hold_s;
    let q_at = |t: f64| -> f64 {
        let up = WIND_OFF_S;
        let top = up + transition_s;
        let down = top + hold_s;
        let off = down + transition_s;
        if t < up || t >= off {
            0.0
        } else if t < top {
            q_pa * (t - up) / transition_s.max(1e-9)
        } else if t < down {
            q_pa
        } else {
            q_pa * (off - t) / transition_s.max(1e-9)
        }
    };
    let n = (total / bin_s).ceil() as usize;
    let dt = bin_s / PER_BIN as f64;
    (0..n)
        .map(|k| {
            let mut b = TunnelBin::default();
            for i in 0..PER_BIN {
                let t_s = k as f64 * bin_s + i as f64 * dt;
                let q = q_at(t_s);
                let rho_kgm3 = 1.2;
                b.add(&TunnelSample {
                    t_s,
                    seq: None,
                    q_pa: q,
                    t_k: 293.15,
                    rho_kgm3,
                    v_ms: (2.0 * q / rho_kgm3).sqrt(),
                });
            }
            b
        })
        .collect()
}

/// Whether a hold of `hold_s` at `q_pa` gives a point plateau long enough
/// for the batch means.
fn makes_point(cfg: &TunnelConfig, q_pa: f64, hold_s: f64, transition_s: f64, bin_s: f64) -> bool {
    let bins = ideal_trace(q_pa, hold_s, transition_s, bin_s);
    let (plateaus, _) = find_plateaus_explained(&bins, bin_s, cfg, &[], MarkMode::Add);
    plateaus.iter().any(|p| p.kind == PlateauKind::Point && p.bin_end - p.bin_start >= MIN_BATCHES)
}

/// The shortest hold (s, to 0.1 s) at `q_pa` after a ramp of
/// `transition_s` that the reduction turns into a point, at the default bin
/// width; `None` if no hold up to 600 s does (q below the tunnel's minimum,
/// say).
pub fn shortest_hold_s(cfg: &TunnelConfig, q_pa: f64, transition_s: f64) -> Option<f64> {
    let bin_s = DEFAULT_BIN_S;
    if !makes_point(cfg, q_pa, LONGEST_S, transition_s, bin_s) {
        return None;
    }
    // Longer holds keep more of themselves: the first hold that makes a
    // point, searched by bisection on the 0.1 s grid.
    let (mut lo, mut hi) = (0usize, (LONGEST_S / STEP_S) as usize);
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if makes_point(cfg, q_pa, mid as f64 * STEP_S, transition_s, bin_s) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(hi as f64 * STEP_S)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shortest_hold_is_what_the_plateau_finder_keeps() {
        let cfg = TunnelConfig::ncsu();
        let q = 300.0;
        let h = shortest_hold_s(&cfg, q, 5.0).expect("a 300 Pa hold makes a point");
        // At least min_hold_s and the settling trimmed at both ends …
        assert!(h >= cfg.min_hold_s + 2.0 * cfg.settle_s, "{h}");
        // … and the answer is the edge: a hold that long makes a point, 0.1 s less does not.
        assert!(makes_point(&cfg, q, h, 5.0, DEFAULT_BIN_S));
        assert!(!makes_point(&cfg, q, h - STEP_S, 5.0, DEFAULT_BIN_S));
        // A 1 s and a 6 s hold are too short; the thesis's 30 s is plenty.
        assert!(h > 6.0 && h < 30.0, "{h}");
        // A longer settling time asks for a longer hold, by twice the change.
        let slow = TunnelConfig { settle_s: cfg.settle_s + 2.0, ..cfg.clone() };
        let h2 = shortest_hold_s(&slow, q, 5.0).unwrap();
        assert!((h2 - h - 4.0).abs() <= 0.25, "{h} -> {h2}");
    }

    #[test]
    fn a_hold_below_the_minimum_q_never_makes_a_point() {
        let cfg = TunnelConfig::ncsu();
        assert_eq!(shortest_hold_s(&cfg, 1.0, 5.0), None);
    }
}
