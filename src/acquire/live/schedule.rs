//! The schedule tracker of the live console (docs/contracts.md §8).
//!
//! A schedule-driven run (`--schedule`) plans set-points of q, each to be
//! held steady for `hold_s`. Here: whether q is steady and for how long
//! (from the console's complete 0.1 s bins), whether it is at a set-point
//! (within the tunnel's steady tolerance or 10 %), the tracker that follows
//! the tunnel from set-point to set-point and notes each hold completed or
//! left early as a `setpoint` event, and the comparisons of planned against
//! taken that `wtdaq acquire` prints at the end and `wtdaq reduce` warns with.
//! Kept apart from the console's bins and JSON because it is the one part
//! with its own state machine.

use serde_json::{Value, json};

use super::{Console, ConsoleSummary, Inner, STEADY_MIN_S, num};
use crate::config::TunnelConfig;
use crate::plan::{Schedule, at_setpoint};
use crate::record::EventKind;
use crate::reduce::live::TunnelBin;
use crate::units;

/// The end-of-run comparison of a schedule-driven run: each planned
/// set-point, whether its hold was complete, and whether it gave a point.
pub fn planned_vs_taken(schedule: &Schedule, summary: &ConsoleSummary) -> String {
    let n = schedule.setpoints.len();
    let taken = n - summary.setpoints_without_point.len();
    let mut out = format!("schedule: {n} set-points planned, {taken} taken as points\n");
    for (i, sp) in schedule.setpoints.iter().enumerate() {
        let held = summary.setpoints.get(i).map_or(0.0, |s| s.held_s);
        let point = if summary.setpoints_without_point.contains(&(i + 1)) { "NO POINT" } else { "point" };
        out.push_str(&format!(
            "  {:>2}. q {:7.2} psf ({:7.1} Pa), hold {:4.0} s: held {:5.1} s, {point}\n",
            i + 1,
            units::pa_to_psf(sp.q_pa),
            sp.q_pa,
            sp.hold_s,
            held
        ));
    }
    out.trim_end().to_owned()
}

impl Console {
    /// Move the tracker on with the latest steadiness and q; the set-point part of the status.
    pub(super) fn advance_schedule(
        &self,
        g: &mut Inner,
        steady: bool,
        steady_s: f64,
        q_pa: Option<f64>,
    ) -> Value {
        let Some(sched) = &self.setup.schedule else { return Value::Null };
        let tunnel = &self.setup.tunnel;
        let n = sched.setpoints.len();
        if let (true, Some(q)) = (steady, q_pa) {
            // The tunnel may have moved on to a later set-point: follow it.
            if let Some(j) = (g.current..n).find(|&j| at_setpoint(tunnel, sched.setpoints[j].q_pa, q))
                && j > g.current
            {
                let t = self.now_s(g);
                for k in g.current..j {
                    if !g.setpoints[k].held {
                        g.pending.push((
                            t,
                            EventKind::Setpoint,
                            format!("set-point {} left before its hold was complete", k + 1),
                        ));
                    }
                }
                g.current = j;
            }
        }
        if g.current >= n {
            return json!({"index": null, "done": true, "planned": n,
                "held": g.setpoints.iter().filter(|s| s.held).count()});
        }
        let k = g.current;
        let sp = &sched.setpoints[k];
        let here = steady && q_pa.is_some_and(|q| at_setpoint(tunnel, sp.q_pa, q));
        let held_s = if here { steady_s } else { 0.0 };
        let st = &mut g.setpoints[k];
        st.held_s = st.held_s.max(held_s);
        let remaining = (sp.hold_s - held_s).max(0.0);
        if here && held_s >= sp.hold_s && !st.held {
            st.held = true;
            let t = self.now_s(g);
            g.pending.push((
                t,
                EventKind::Setpoint,
                format!("set-point {} (q {:.1} Pa) held {:.0} s", k + 1, sp.q_pa, sp.hold_s),
            ));
            g.current += 1;
        }
        let next = sched.setpoints.get(k + 1).map(|s| json!({"index": k + 2, "q_pa": num(s.q_pa), "q_psf": num(units::pa_to_psf(s.q_pa)), "hold_s": num(s.hold_s)}));
        json!({
            "index": k + 1,
            "of": n,
            "q_pa": num(sp.q_pa),
            "q_psf": num(units::pa_to_psf(sp.q_pa)),
            "hold_s": num(sp.hold_s),
            "held_s": num(held_s),
            "remaining": num(remaining),
            "at_setpoint": here,
            "next": next,
            "done": false,
        })
    }
}

/// Whether q is steady and for how long, from the complete 0.1 s bins.
pub(super) fn steady_of(bins: &[TunnelBin], bin_s: f64, tunnel: &TunnelConfig) -> (bool, f64) {
    let done = &bins[..bins.len().saturating_sub(1)];
    let per_s = (STEADY_MIN_S / bin_s).round() as usize;
    if done.len() < per_s {
        return (false, 0.0);
    }
    let last = &done[done.len() - per_s..];
    if last.iter().any(|b| b.n == 0) {
        return (false, 0.0);
    }
    let q_ref = last.iter().map(|b| b.q_pa()).sum::<f64>() / per_s as f64;
    let tol = tunnel.steady_tolerance(q_ref);
    let held = done.iter().rev().take_while(|b| b.n > 0 && (b.q_pa() - q_ref).abs() <= tol).count();
    let steady_s = held as f64 * bin_s;
    (held >= per_s, steady_s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::TunnelSample;

    fn bins_of(q: &[f64]) -> Vec<TunnelBin> {
        q.iter()
            .map(|&q| {
                let mut b = TunnelBin::default();
                b.add(&TunnelSample { t_s: 0.0, seq: None, q_pa: q, t_k: 293.0, rho_kgm3: 1.2, v_ms: 1.0 });
                b
            })
            .collect()
    }

    #[test]
    fn steady_counts_the_time_within_tolerance() {
        let cfg = TunnelConfig::ncsu();
        // A ramp, then 3 s flat at 300 Pa, then a bin still filling.
        let mut q: Vec<f64> = (0..20).map(|k| 100.0 + 10.0 * k as f64).collect();
        q.extend(std::iter::repeat_n(300.0, 30));
        q.push(0.0);
        let (steady, s) = steady_of(&bins_of(&q), 0.1, &cfg);
        assert!(steady);
        assert!((s - 3.0).abs() < 0.25, "{s}");
        // Still ramping: not steady.
        let ramp: Vec<f64> = (0..40).map(|k| 100.0 + 20.0 * k as f64).collect();
        assert!(!steady_of(&bins_of(&ramp), 0.1, &cfg).0);
    }
}
