//! The virtual tunnel: dynamic pressure stepping through a set-point schedule,
//! the air's slowly drifting temperature, its density and speed.
//!
//! The tunnel's physical state is a pure function of device time t (seconds
//! since the rig started), so the tunnel stream and the load cell — which run
//! at different rates on different sockets — see one and the same flow
//! without sharing mutable state:
//! - q follows the commanded set-point as a first-order lag (time constant τ):
//!   an exponential approach with no overshoot. Wind-off (q = 0) opens and
//!   closes the schedule.
//! - turbulence multiplies q by 1 + ε(t), ε a sum of a few incommensurate
//!   sinusoids of seeded frequency and phase (a deterministic stand-in for the
//!   low-frequency unsteadiness of a closed-circuit tunnel, ≈ 0.4 % rms).
//! - T drifts linearly; ρ = p/(R T) (ideal gas); μ by Sutherland; v = √(2q/ρ)
//!   (thesis eq. 3.5); Re_eff = TF·ρvd/μ (eqs. 3.1, 3.4).
//!
//! The reported channels add instrument noise to what the tunnel's own
//! transducers would read.

use crate::air;
use crate::units;

use super::rng::Rng;
/// The tunnel's reported channels (docs/contracts.md §2.4, thesis §3.1.8).
pub(super) use crate::protocol::tunnel_text::TunnelChannels;

/// Nominal rate of the tunnel stream, Hz (thesis §3.1.8).
pub const TUNNEL_RATE_HZ: f64 = 1000.0;

/// Why a [`SimSchedule`] is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScheduleError {
    /// The wind-off or transition time is negative or not finite.
    #[error("wind_off_s and transition_s must be finite and >= 0")]
    Times,
    /// No set-points.
    #[error("the schedule has no set-points")]
    Empty,
    /// Set-point `n` (from 1) has a negative pressure or a hold that is not positive.
    #[error("set-point {n}: q_pa = {q_pa}, hold_s = {hold_s}: need q >= 0 and hold > 0")]
    Setpoint {
        /// The set-point's number, from 1.
        n: usize,
        /// Its dynamic pressure.
        q_pa: f64,
        /// Its hold time.
        hold_s: f64,
    },
}

/// A set-point schedule: wind-off, then each set-point after a transition and
/// held, then a transition back to wind-off. The format `wtdaq plan` writes is
/// read by [`crate::plan`]; this is the simulator's own plain form of it.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSchedule {
    /// Wind-off at each end, s.
    pub wind_off_s: f64,
    /// Time allowed for q to move to each new set-point, s.
    pub transition_s: f64,
    /// `(q_pa, hold_s)` in order.
    pub setpoints: Vec<(f64, f64)>,
}

impl SimSchedule {
    /// The built-in schedule: the thesis's analysed q range, 1.2 to 13.42 psf
    /// (§3.1.4, §3.2), eight log-spaced set-points held 30 s each, with 15 s
    /// wind-off and 5 s transitions (a 5.25-minute run). The lowest point sits
    /// 2 % above the 1.2 psf minimum: exactly at it, the noise of the hold's
    /// mean q would decide whether the reduction keeps the point.
    pub fn default_thesis() -> SimSchedule {
        let (lo, hi) = (1.02 * units::psf_to_pa(1.2), units::psf_to_pa(13.42));
        let n = 8;
        let setpoints = (0..n).map(|i| (lo * (hi / lo).powf(i as f64 / (n - 1) as f64), 30.0)).collect();
        SimSchedule { wind_off_s: 15.0, transition_s: 5.0, setpoints }
    }

    /// Check the numbers make a schedule: finite, non-negative, at least one set-point.
    pub fn validate(&self) -> Result<(), ScheduleError> {
        let ok = |x: f64| x.is_finite() && x >= 0.0;
        if !ok(self.wind_off_s) || !ok(self.transition_s) {
            return Err(ScheduleError::Times);
        }
        if self.setpoints.is_empty() {
            return Err(ScheduleError::Empty);
        }
        for (i, &(q, h)) in self.setpoints.iter().enumerate() {
            if !(ok(q) && h.is_finite() && h > 0.0) {
                return Err(ScheduleError::Setpoint { n: i + 1, q_pa: q, hold_s: h });
            }
        }
        Ok(())
    }

    /// Total device time of the schedule, s.
    pub fn duration_s(&self) -> f64 {
        let holds: f64 = self.setpoints.iter().map(|&(_, h)| self.transition_s + h).sum();
        2.0 * self.wind_off_s + holds + self.transition_s
    }

    /// The commanded segments: `(start_s, target_q_pa)`, starting with wind-off at 0.
    pub fn segments(&self) -> Vec<(f64, f64)> {
        let mut out = vec![(0.0, 0.0)];
        let mut t = self.wind_off_s;
        for &(q, h) in &self.setpoints {
            out.push((t, q));
            t += self.transition_s + h;
        }
        out.push((t, 0.0));
        out
    }

    /// The steady windows `(from_s, to_s, q_pa)` of each hold, for tests and docs.
    pub fn holds(&self) -> Vec<(f64, f64, f64)> {
        let mut t = self.wind_off_s;
        self.setpoints
            .iter()
            .map(|&(q, h)| {
                let w = (t + self.transition_s, t + self.transition_s + h, q);
                t += self.transition_s + h;
                w
            })
            .collect()
    }
}

/// First-order response of q to a step in its set-point (no overshoot):
/// q(t) = s + (q₀ − s) e^(−t/τ).
pub(super) fn first_order(q0: f64, target: f64, dt_s: f64, tau_s: f64) -> f64 {
    target + (q0 - target) * (-dt_s / tau_s).exp()
}

/// The air in the tunnel: static pressure, the starting temperature and its drift.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AirModel {
    /// Static pressure, Pa (Raleigh, ~100 m above sea level).
    pub p_pa: f64,
    /// Air temperature at t = 0, °C.
    pub t0_c: f64,
    /// Temperature drift, K/s (the closed circuit warms slowly as it runs).
    pub drift_k_per_s: f64,
}

impl Default for AirModel {
    fn default() -> AirModel {
        AirModel { p_pa: 100_900.0, t0_c: 22.0, drift_k_per_s: 1.0e-3 }
    }
}

/// The true state of the flow at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowState {
    /// Dynamic pressure including turbulence, Pa.
    pub q_pa: f64,
    /// Temperature, K.
    pub t_k: f64,
    /// Density, kg/m³.
    pub rho_kgm3: f64,
    /// Free-stream speed, m/s.
    pub v_ms: f64,
}

/// Number of sinusoids in the turbulence model.
const TURB_MODES: usize = 6;

/// The tunnel's physics as functions of device time.
#[derive(Debug, Clone)]
pub struct TunnelModel {
    segments: Vec<(f64, f64)>,
    /// q at the start of each segment, Pa.
    q_start: Vec<f64>,
    /// First-order time constant of q, s.
    pub tau_s: f64,
    /// The air.
    pub air: AirModel,
    /// Turbulence modes: (amplitude, angular frequency rad/s, phase rad).
    turb: [(f64, f64, f64); TURB_MODES],
    duration_s: f64,
}

impl TunnelModel {
    /// The tunnel for a schedule. τ is a sixth of the transition (q is within
    /// 0.25 % of the set-point when the hold begins), at most 1 s.
    /// `turbulence_rms` is the rms of ε (e.g. 0.004).
    pub fn new(schedule: &SimSchedule, air: AirModel, turbulence_rms: f64, seed: u64) -> TunnelModel {
        let tau_s = (schedule.transition_s / 6.0).clamp(0.02, 1.0);
        let segments = schedule.segments();
        let mut q_start = Vec::with_capacity(segments.len());
        let mut q = 0.0;
        for (i, &(t0, target)) in segments.iter().enumerate() {
            q_start.push(q);
            if let Some(&(t1, _)) = segments.get(i + 1) {
                q = first_order(q, target, t1 - t0, tau_s);
            }
        }
        let mut rng = Rng::derive(seed, 0x7475_7262);
        // Each of n modes of amplitude a contributes a²/2 to the variance.
        let a = turbulence_rms * (2.0 / TURB_MODES as f64).sqrt();
        let turb = std::array::from_fn(|_| {
            let f_hz = 10f64.powf(rng.range(-0.5, 1.3)); // 0.3 .. 20 Hz
            (a, std::f64::consts::TAU * f_hz, rng.range(0.0, std::f64::consts::TAU))
        });
        TunnelModel { segments, q_start, tau_s, air, turb, duration_s: schedule.duration_s() }
    }

    /// Device time at which the schedule ends, s.
    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }

    /// The mean (turbulence-free) q at device time t, Pa: the first-order
    /// response to the schedule's steps.
    pub fn q_mean_pa(&self, t_s: f64) -> f64 {
        let i = self.segments.partition_point(|&(t0, _)| t0 <= t_s).saturating_sub(1);
        let (t0, target) = self.segments[i];
        first_order(self.q_start[i], target, (t_s - t0).max(0.0), self.tau_s)
    }

    /// The turbulence factor 1 + ε(t).
    pub fn turbulence(&self, t_s: f64) -> f64 {
        1.0 + self.turb.iter().map(|&(a, w, p)| a * (w * t_s + p).sin()).sum::<f64>()
    }

    /// Air temperature at t, K (linear drift).
    pub fn t_k(&self, t_s: f64) -> f64 {
        units::degc_to_k(self.air.t0_c + self.air.drift_k_per_s * t_s)
    }

    /// The full flow state at t (turbulence included).
    pub fn state(&self, t_s: f64) -> FlowState {
        let t_k = self.t_k(t_s);
        let rho = air::ideal_gas_density(self.air.p_pa, t_k, air::R_AIR_JKGK);
        let q = self.q_mean_pa(t_s) * self.turbulence(t_s);
        FlowState { q_pa: q, t_k, rho_kgm3: rho, v_ms: air::speed_from_q(q, rho) }
    }
}

/// Effective Reynolds number of a model of diameter d in a flow (thesis eqs. 3.1, 3.4).
pub fn re_eff(s: &FlowState, d_m: f64, turbulence_factor: f64) -> f64 {
    let mu = air::sutherland_mu_air(s.t_k);
    air::effective_reynolds(air::reynolds(s.rho_kgm3, s.v_ms, d_m, mu), turbulence_factor)
}

/// Instrument noise of the tunnel's transducers (standard deviations).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TunnelNoise {
    /// q: fraction of reading.
    pub q_frac: f64,
    /// q: floor, Pa.
    pub q_pa: f64,
    /// Temperature, K.
    pub t_k: f64,
}

impl Default for TunnelNoise {
    fn default() -> TunnelNoise {
        TunnelNoise { q_frac: 0.001, q_pa: 0.05, t_k: 0.02 }
    }
}

/// What the tunnel reports for a true state: noisy q and T; ρ and v computed
/// from them by the tunnel's own ideal-gas and eq. 3.5 arithmetic, as its
/// data system does.
pub fn report(s: &FlowState, p_pa: f64, noise: &TunnelNoise, rng: &mut Rng) -> TunnelChannels {
    let q_sd = noise.q_frac * s.q_pa.abs() + noise.q_pa;
    let q_pa = s.q_pa + q_sd * rng.normal();
    let t_k = s.t_k + noise.t_k * rng.normal();
    let rho = air::ideal_gas_density(p_pa, t_k, air::R_AIR_JKGK);
    let t_c = units::k_to_degc(t_k);
    TunnelChannels {
        q_psf: units::pa_to_psf(q_pa),
        q_pa,
        t_f: units::degc_to_degf(t_c),
        t_c,
        rho_kgm3: rho,
        v_ms: air::speed_from_q(q_pa, rho),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sched() -> SimSchedule {
        SimSchedule { wind_off_s: 10.0, transition_s: 5.0, setpoints: vec![(100.0, 20.0), (300.0, 20.0)] }
    }

    #[test]
    fn default_schedule_spans_the_thesis_range() {
        let s = SimSchedule::default_thesis();
        s.validate().unwrap();
        assert_eq!(s.setpoints.len(), 8);
        assert!((s.setpoints[0].0 - 1.02 * 57.456).abs() < 0.01);
        assert!(s.setpoints[0].0 > crate::config::TunnelConfig::ncsu().min_q_pa() * 1.015);
        assert!((units::pa_to_psf(s.setpoints[7].0) - 13.42).abs() < 1e-9);
        assert!((s.duration_s() - (30.0 + 8.0 * 35.0 + 5.0)).abs() < 1e-9);
    }

    #[test]
    fn first_order_settles_without_overshoot_and_wind_is_off_at_both_ends() {
        let m = TunnelModel::new(&sched(), AirModel::default(), 0.0, 1);
        assert_eq!(m.q_mean_pa(0.0), 0.0);
        assert_eq!(m.q_mean_pa(9.99), 0.0);
        // Monotone rise to 100 Pa, never above it.
        let mut prev = 0.0;
        for i in 0..2500 {
            let q = m.q_mean_pa(10.0 + i as f64 * 0.01);
            assert!(q >= prev - 1e-12 && q <= 100.0 + 1e-9, "t {}: {q}", 10.0 + i as f64 * 0.01);
            prev = q;
        }
        // Settled within 0.3 % when the hold starts, and the e-folding time is τ.
        assert!((m.q_mean_pa(15.0) - 100.0).abs() < 0.3);
        assert!((m.q_mean_pa(10.0 + m.tau_s) - 100.0 * (1.0 - (-1f64).exp())).abs() < 1e-9);
        // Back to wind-off at the end.
        let end = m.duration_s();
        assert!((end - 75.0).abs() < 1e-12);
        assert!(m.q_mean_pa(end - 0.5).abs() < 0.01);
    }

    #[test]
    fn density_is_ideal_gas_and_speed_follows_q() {
        let m = TunnelModel::new(&sched(), AirModel::default(), 0.004, 3);
        let s = m.state(30.0);
        let t_k = 273.15 + 22.0 + 0.03;
        assert!((s.t_k - t_k).abs() < 1e-9);
        assert!((s.rho_kgm3 - 100_900.0 / (287.052_87 * t_k)).abs() < 1e-9);
        assert!((0.5 * s.rho_kgm3 * s.v_ms * s.v_ms - s.q_pa).abs() < 1e-9);
        // Turbulence: about 0.4 % rms, zero mean.
        let n = 20_000;
        let e: Vec<f64> = (0..n).map(|i| m.turbulence(i as f64 * 0.01) - 1.0).collect();
        let mean = e.iter().sum::<f64>() / n as f64;
        let rms = (e.iter().map(|x| x * x).sum::<f64>() / n as f64).sqrt();
        assert!(mean.abs() < 1e-3 && (0.002..0.006).contains(&rms), "mean {mean} rms {rms}");
    }

    #[test]
    fn reported_channels_are_consistent() {
        let m = TunnelModel::new(&sched(), AirModel::default(), 0.0, 3);
        let mut rng = Rng::new(5);
        let c = report(&m.state(30.0), 100_900.0, &TunnelNoise::default(), &mut rng);
        assert!((c.q_pa - 100.0).abs() < 1.0);
        assert!((units::psf_to_pa(c.q_psf) - c.q_pa).abs() < 1e-9);
        assert!((units::degc_to_degf(c.t_c) - c.t_f).abs() < 1e-9);
        assert!((c.v_ms - (2.0 * c.q_pa / c.rho_kgm3).sqrt()).abs() < 1e-9);
        assert!(sched().validate().is_ok());
        let bad = SimSchedule { setpoints: vec![(f64::NAN, 1.0)], ..sched() };
        assert!(bad.validate().unwrap_err().to_string().contains("set-point 1"));
    }
}
