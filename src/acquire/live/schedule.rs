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
    /// Feed the tracker every tunnel bin completed since the last call: the
    /// sample stream drives it, whether or not anyone reads the status.
    pub(super) fn track_schedule(&self, g: &mut Inner) {
        if self.setup.schedule.is_none() {
            return;
        }
        // The last bin is still filling; every one before it is complete.
        let complete = g.tn.bins.len().saturating_sub(1);
        for k in g.tracked..complete {
            let (steady, steady_s) = steady_of(&g.tn.bins[..k + 2], g.tn.bin_s, &self.setup.tunnel);
            let b = g.tn.bins[k];
            let q_pa = (b.n > 0).then(|| b.q_pa());
            // Events at the end of the bin that decided them, on the run's clock.
            let t_s = (k + 1) as f64 * g.tn.bin_s;
            self.advance_schedule(g, t_s, steady, steady_s, q_pa);
        }
        g.tracked = g.tracked.max(complete);
    }

    /// Move the tracker on with the steadiness and q of one complete bin.
    fn advance_schedule(&self, g: &mut Inner, t_s: f64, steady: bool, steady_s: f64, q_pa: Option<f64>) {
        let Some(sched) = &self.setup.schedule else { return };
        let tunnel = &self.setup.tunnel;
        let n = sched.setpoints.len();
        if let (true, Some(q)) = (steady, q_pa) {
            // The tunnel may have moved on to a later set-point: follow it.
            if let Some(j) = (g.current..n).find(|&j| at_setpoint(tunnel, sched.setpoints[j].q_pa, q))
                && j > g.current
            {
                for k in g.current..j {
                    if !g.setpoints[k].held {
                        g.pending.push((
                            t_s,
                            EventKind::Setpoint,
                            format!("set-point {} left before its hold was complete", k + 1),
                        ));
                    }
                }
                g.current = j;
            }
        }
        if g.current >= n {
            return;
        }
        let k = g.current;
        let sp = &sched.setpoints[k];
        let here = steady && q_pa.is_some_and(|q| at_setpoint(tunnel, sp.q_pa, q));
        let held_s = if here { steady_s } else { 0.0 };
        let st = &mut g.setpoints[k];
        st.held_s = st.held_s.max(held_s);
        if here && held_s >= sp.hold_s && !st.held {
            st.held = true;
            g.pending.push((
                t_s,
                EventKind::Setpoint,
                format!("set-point {} (q {:.1} Pa) held {:.0} s", k + 1, sp.q_pa, sp.hold_s),
            ));
            g.current += 1;
        }
    }

    /// The set-point part of the status, from the tracker as it stands and
    /// the latest steadiness and q. Reads only.
    pub(super) fn schedule_view(&self, g: &Inner, steady: bool, steady_s: f64, q_pa: Option<f64>) -> Value {
        let Some(sched) = &self.setup.schedule else { return Value::Null };
        let n = sched.setpoints.len();
        if g.current >= n {
            return json!({"index": null, "done": true, "planned": n,
                "held": g.setpoints.iter().filter(|s| s.held).count()});
        }
        let k = g.current;
        let sp = &sched.setpoints[k];
        let here = steady && q_pa.is_some_and(|q| at_setpoint(&self.setup.tunnel, sp.q_pa, q));
        let held_s = if here { steady_s } else { 0.0 };
        let remaining = (sp.hold_s - held_s).max(0.0);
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
pub(super) mod tests {
    use super::*;
    use crate::record::TunnelSample;

    /// One tunnel bin per value of q (Pa), for the console's unit tests.
    pub(in crate::acquire::live) fn bins_of(q: &[f64]) -> Vec<TunnelBin> {
        q.iter()
            .map(|&q| {
                let mut b = TunnelBin::default();
                b.add(&TunnelSample { t_s: 0.0, seq: None, q_pa: q, t_k: 293.0, rho_kgm3: 1.2, v_ms: 1.0 });
                b
            })
            .collect()
    }

    fn sample(t_s: f64, q_pa: f64) -> TunnelSample {
        TunnelSample { t_s, seq: None, q_pa, t_k: 293.0, rho_kgm3: 1.2, v_ms: 1.0 }
    }

    /// The samples move the tracker; reading the status moves nothing.
    #[test]
    fn the_samples_drive_the_tracker_and_reads_only_read() {
        use std::sync::Arc;
        let sched = Schedule::parse(
            "format = \"wtdaq-schedule/1\"\nwind_off_s = 1.0\ntransition_s = 1.0\n\
             [[setpoint]]\nq_pa = 300.0\nhold_s = 2.0\n",
            std::path::Path::new("s.toml"),
        )
        .unwrap();
        let setup = crate::acquire::live::ConsoleSetup {
            meta: crate::record::RunMeta::new("r1".parse().unwrap(), crate::record::RunKind::Tare, "sting"),
            tunnel: TunnelConfig::ncsu(),
            models: crate::config::ModelCatalogue::builtin(),
            tare: None,
            schedule: Some(sched),
        };
        let stats = [Arc::default(), Arc::default()];
        let c = Console::new(setup, crate::acquire::clock::RunClock::new(), stats);
        // 1 s wind off, then 4 s at 300 Pa, at 100 Hz: no status read at all.
        let batch: Vec<TunnelSample> =
            (0..500).map(|k| sample(k as f64 * 0.01, if k < 100 { 0.0 } else { 300.0 })).collect();
        c.tunnel(&batch[..250]);
        let before = c.status();
        for _ in 0..50 {
            assert_eq!(c.status()["setpoint"], before["setpoint"], "a read changed the tracker");
        }
        assert!(c.take_pending().is_empty(), "not held 2 s yet, and reads queue nothing");
        c.tunnel(&batch[250..]);
        let pending = c.take_pending();
        assert_eq!(pending.len(), 1, "{pending:?}");
        assert_eq!(pending[0].1, EventKind::Setpoint);
        assert!(pending[0].2.contains("set-point 1 (q 300.0 Pa) held 2 s"), "{pending:?}");
        // Held from about 1.0 s (steady counts back over the flat bins) to 3 s or more.
        let t = pending[0].0;
        assert!((3.0..3.3).contains(&t), "{t}");
        assert_eq!(c.status()["setpoint"]["done"], true);
        let done = c.finish(None);
        assert!(done.setpoints[0].held && done.setpoints[0].held_s >= 2.0, "{:?}", done.setpoints);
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
