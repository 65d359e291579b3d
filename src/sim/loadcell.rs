//! The virtual six-axis load cell: the forces of the stream on model and sting
//! taken into the sensor frame, turned into strain-gauge volts through the
//! inverse of a calibration matrix, and spoiled the way a real bridge spoils
//! them.
//!
//! Chain, per sample at device time t:
//! 1. {F}_O = q S {C}(Re_eff) for the model (thesis eq. 3.11 inverted) plus
//!    the sting's own drag ([`super::truth::sting_force_n`]), vortex shedding
//!    across the stream, and the weights.
//! 2. {F}_B = ᴮC_O {F}_O (eq. 3.9); torques about the cell's origin from the
//!    model's and the sting's lever arms along the cell's z axis.
//! 3. gauges g = C⁻¹ {F, T}_B + offset + thermal drift + mains hum + noise,
//!    quantised by a 16-bit ±10 V converter. C is the gauge-to-F/T matrix of
//!    [`SimCal`], the same numbers written to the synthetic `.cal` file, so a
//!    receiver that applies the file recovers {F, T}_B (docs/contracts.md §4).
//! 4. Sensors that report F/T themselves (Net F/T, the F/T controller) apply C
//!    to the gauges and subtract their software bias; the protocol then rounds
//!    to its counts per unit.
//!
//! The Gamma's resolution (thesis Table 3.2: 1/40 N, 1/20 N, 1/800 N·m) is
//! what its 16-bit converter and its noise allow, and that is how it is
//! modelled: the noise is set so that the F/T noise is about one resolution
//! step (σ ≈ 21 mN in Fx, 46 mN in Fz, 0.8–1.1 mN·m in the torques). The reported F/T is
//! *not* rounded again to the resolution: a second, coarse quantiser after
//! the converter's lattice (C·g takes values on a lattice about 8 mN apart in
//! Fz) does not dither, and biased hold means by up to 1.5 mN — 0.006 in C_z
//! of the sphere at the lowest q. A test keeps the reported means unbiased.

use nalgebra::{Matrix6, Vector6};

use super::rng::Rng;
use super::truth;
use super::tunnel::{self, TunnelModel};
use crate::units;

/// Nominal load-cell sample rate, Hz (thesis §3.1.8).
pub const LOADCELL_RATE_HZ: f64 = 10_000.0;
/// Full scale of the gauge converter, ±V (ATI DAQ `OutputRange="20"`, bipolar).
pub(super) const ADC_RANGE_V: f64 = 10.0;
/// Converter step: 16 bits over ±10 V.
pub(super) const ADC_STEP_V: f64 = 2.0 * ADC_RANGE_V / 65_536.0;
/// Resolution of the Gamma SI-130-10, N and N·m (thesis Table 3.2); the
/// unit tests check the simulated noise against it.
#[cfg(test)]
const RESOLUTION: [f64; 6] = [1.0 / 40.0, 1.0 / 40.0, 1.0 / 20.0, 1.0 / 800.0, 1.0 / 800.0, 1.0 / 800.0];
/// Sensing ranges of the SI-130-10, N and N·m (thesis Table 3.2).
pub(super) const RANGE: [f64; 6] = [130.0, 130.0, 400.0, 10.0, 10.0, 10.0];
/// Mains frequency at NCSU, Hz.
pub(super) const MAINS_HZ: f64 = 60.0;

/// The synthetic calibration of an SI-130-10-like Gamma: ATI's `Axis values`
/// (5 decimals, as ATI prints them) and `scale` per axis. The gauge-to-F/T
/// matrix is values / scale row by row, in N and N·m per volt.
///
/// The numbers are those of no real sensor. They come from the idealised
/// three-beam load cell of `tests/data/ati/SOURCE.md` (beams at
/// φ_b = 90° + 120° b; gauge 2b sees Fz, Tx, Ty, gauge 2b + 1 sees Fx, Fy, Tz),
/// with the amplitudes doubled for the 130 N / 10 N·m ranges and a cross-talk
/// of its own:
/// - `Fx[2b+1]` = A_F cos φ_b, `Fy[2b+1]` = A_F sin φ_b, `Fz[2b]` = A_Z,
///   `Tx[2b]` = A_T cos φ_b, `Ty[2b]` = A_T sin φ_b, `Tz[2b+1]` = −A_TZ, other
///   entries 0, with A_F = 76, A_Z = 38, A_T = 77, A_TZ = 37;
/// - plus 0.012 · A_row · sin(5 i + 11 j + 2) on row i, column j;
/// - rounded to five decimals; `scale` 4.4, 4.4, 1.4, 85, 85, 82.
///
/// With 1 mV of gauge noise this gives about one resolution step of F/T noise
/// (21 mN in Fx, 46 mN in Fz, 1.1 mN·m in Tx), and full-scale loads stay
/// inside the ±10 V converter (both tested).
pub(super) struct SimCal;

impl SimCal {
    /// Serial number written to the file.
    pub(super) const SERIAL: &'static str = "SIM13010";
    /// Axis names.
    pub(super) const AXES: [&'static str; 6] = ["Fx", "Fy", "Fz", "Tx", "Ty", "Tz"];
    /// ATI `values` of each axis row (the recipe above; a test rebuilds them).
    pub(super) const VALUES: [[f64; 6]; 6] = [
        [0.82928, 0.38319, -0.82589, -66.20843, 0.82243, 66.21571],
        [0.59917, 75.31510, -0.60523, -37.32046, 0.61125, -38.67413],
        [37.75532, -0.38588, 38.24126, 0.38801, 37.76217, -0.39012],
        [-0.88833, 0.25032, -65.79341, -0.24243, 65.79126, 0.23453],
        [76.99182, 0.92392, -38.48364, -0.92377, -38.52453, 0.92356],
        [0.42463, -36.86841, -0.42347, -37.13534, 0.42227, -36.86093],
    ];
    /// ATI `scale` of each axis.
    pub(super) const SCALE: [f64; 6] = [4.4, 4.4, 1.4, 85.0, 85.0, 82.0];

    /// The gauge-to-F/T matrix C (N, N·m per V): values / scale (docs/contracts.md §4,
    /// identity tool transform).
    pub(super) fn matrix() -> Matrix6<f64> {
        Matrix6::from_fn(|i, j| Self::VALUES[i][j] / Self::SCALE[i])
    }

    /// C⁻¹: F/T to gauge volts.
    pub(super) fn inverse() -> Matrix6<f64> {
        Self::matrix().try_inverse().expect("the synthetic calibration matrix is invertible")
    }
}

/// Round to the nearest multiple of `step`.
pub(super) fn quantise(x: f64, step: f64) -> f64 {
    (x / step).round() * step
}

/// Cross product r × F.
fn cross(r: [f64; 3], f: [f64; 3]) -> [f64; 3] {
    [r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0]]
}

/// Everything that makes a load-cell sample.
#[derive(Debug, Clone)]
pub struct LoadcellModel {
    /// Catalogue name of what is on the sting (`sting` for a tare run).
    pub model: String,
    /// Reference diameter, m.
    pub diameter_m: f64,
    /// Mounting angle α (about the tunnel x axis), degrees.
    pub alpha_deg: f64,
    /// Mounting angle β (about the tunnel z axis), degrees.
    pub beta_deg: f64,
    /// Turbulence factor of the tunnel (thesis eq. 3.3).
    pub turbulence_factor: f64,
    /// Mass of the model, kg (its weight is biased away at wind-off).
    pub model_mass_kg: f64,
    /// White noise of each gauge, V rms.
    pub noise_v: f64,
    /// Mains hum amplitude on each gauge, V.
    pub hum_v: f64,
    /// Thermal drift of each gauge's zero, V/K.
    pub drift_v_per_k: [f64; 6],
    /// Gauge zero offsets, V.
    pub offset_v: [f64; 6],
    /// Hum phase of each gauge, rad.
    hum_phase: [(f64, f64); 6],
    c: Matrix6<f64>,
    c_inv: Matrix6<f64>,
}

impl LoadcellModel {
    /// A load cell carrying `model` at (α, β); gauge offsets, drifts and hum
    /// phases are drawn from `seed`.
    pub fn new(
        model: &str,
        diameter_m: f64,
        alpha_deg: f64,
        beta_deg: f64,
        turbulence_factor: f64,
        seed: u64,
    ) -> LoadcellModel {
        let mut rng = Rng::derive(seed, 0x6761_7567);
        let offset_v = std::array::from_fn(|_| rng.range(-0.05, 0.05));
        let drift_v_per_k = std::array::from_fn(|_| rng.range(-3e-4, 3e-4));
        let hum_phase = std::array::from_fn(|_| rng.range(0.0, std::f64::consts::TAU).sin_cos());
        LoadcellModel {
            model: model.to_string(),
            diameter_m,
            alpha_deg,
            beta_deg,
            turbulence_factor,
            model_mass_kg: if model == "sting" { 0.0 } else { 0.06 },
            noise_v: 1.0e-3,
            hum_v: 3.0e-4,
            drift_v_per_k,
            offset_v,
            hum_phase,
            c: SimCal::matrix(),
            c_inv: SimCal::inverse(),
        }
    }

    /// Height of the model's centre above the cell's origin, along the cell's z, m.
    pub fn model_arm_m(&self) -> f64 {
        truth::STING_LENGTH_M + self.diameter_m / 2.0
    }

    /// The true aerodynamic force on the model in the tunnel frame, N (no
    /// shedding), at dynamic pressure q and Re_eff.
    pub fn model_force_o(&self, q_pa: f64, re_eff: f64) -> [f64; 3] {
        truth::model_force_n(&self.model, q_pa, re_eff, self.diameter_m).unwrap_or([0.0; 3])
    }

    /// {F, T}_B for the forces of the moment (tunnel frame): model force
    /// (shedding included), sting force, and the weights. Thesis eq. 3.9 for
    /// the rotation; torques r × F about the cell's origin.
    pub fn ft_body(&self, f_model_o: [f64; 3], f_sting_o: [f64; 3]) -> [f64; 6] {
        let (a, b) = (self.alpha_deg, self.beta_deg);
        let g = units::G0_MS2;
        let w_model = [0.0, 0.0, -self.model_mass_kg * g];
        let w_sting = [0.0, 0.0, -0.15 * g];
        let fm: [f64; 3] = std::array::from_fn(|i| f_model_o[i] + w_model[i]);
        let fs: [f64; 3] = std::array::from_fn(|i| f_sting_o[i] + w_sting[i]);
        let fm_b = crate::frames::to_body(fm, a, b);
        let fs_b = crate::frames::to_body(fs, a, b);
        let tm = cross([0.0, 0.0, self.model_arm_m()], fm_b);
        let ts = cross([0.0, 0.0, truth::STING_LENGTH_M / 2.0], fs_b);
        [fm_b[0] + fs_b[0], fm_b[1] + fs_b[1], fm_b[2] + fs_b[2], tm[0] + ts[0], tm[1] + ts[1], tm[2] + ts[2]]
    }

    /// Gauge volts for {F, T}_B before noise: C⁻¹ {F, T} + offsets + drift(ΔT).
    pub fn gauges_clean(&self, ft_b: &[f64; 6], delta_t_k: f64) -> [f64; 6] {
        let g: [f64; 6] = (self.c_inv * Vector6::from(*ft_b)).into();
        std::array::from_fn(|i| g[i] + self.offset_v[i] + self.drift_v_per_k[i] * delta_t_k)
    }

    /// F/T from gauge volts through C (what a sensor with its own electronics reports).
    pub fn ft_from_gauges(&self, g: &[f64; 6]) -> [f64; 6] {
        (self.c * Vector6::from(*g)).into()
    }
}

/// A sequential generator of load-cell samples (one per stream connection).
pub struct LoadcellGen {
    lc: LoadcellModel,
    tunnel: TunnelModel,
    rng: Rng,
    shed_phase: f64,
    /// Cache per tunnel millisecond: (index, q_pa, model force per unit q, shedding Hz, ΔT).
    cache: Option<(u64, f64, [f64; 3], f64, f64)>,
    t0_k: f64,
    /// Software bias of a sensor that reports F/T (Net F/T), subtracted from F/T.
    pub bias_ft: [f64; 6],
}

/// One generated sample.
#[derive(Debug, Clone, Copy)]
pub struct LoadcellOut {
    /// Gauge volts after the converter.
    pub gauges_v: [f64; 6],
    /// Device temperature, K (for a thermistor channel).
    pub t_k: f64,
}

impl LoadcellGen {
    /// A generator over the shared tunnel physics; `stream_seed` seeds its noise.
    pub fn new(lc: LoadcellModel, tunnel: TunnelModel, stream_seed: u64) -> LoadcellGen {
        let t0_k = tunnel.t_k(0.0);
        LoadcellGen {
            lc,
            tunnel,
            rng: Rng::derive(stream_seed, 0x6c63),
            shed_phase: 0.0,
            cache: None,
            t0_k,
            bias_ft: [0.0; 6],
        }
    }

    /// The load-cell model.
    pub fn model(&self) -> &LoadcellModel {
        &self.lc
    }

    /// The sample with device sequence number `seq` (t = seq / 10 kHz). Call
    /// with increasing seq; the shedding phase advances between calls.
    pub fn sample(&mut self, seq: u64) -> LoadcellOut {
        let t = seq as f64 / LOADCELL_RATE_HZ;
        let ms = (t * tunnel::TUNNEL_RATE_HZ).floor() as u64;
        let (q, f_per_q, shed_hz, dt_k) = match self.cache {
            Some((i, q, f, s, d)) if i == ms => (q, f, s, d),
            _ => {
                let st = self.tunnel.state(ms as f64 / tunnel::TUNNEL_RATE_HZ);
                let re = tunnel::re_eff(&st, self.lc.diameter_m, self.lc.turbulence_factor);
                let f = self.lc.model_force_o(1.0, re);
                let shed = truth::shedding(&self.lc.model)
                    .map_or(0.0, |(st_n, _)| st_n * st.v_ms / self.lc.diameter_m);
                let d = st.t_k - self.t0_k;
                self.cache = Some((ms, st.q_pa, f, shed, d));
                (st.q_pa, f, shed, d)
            }
        };
        self.shed_phase =
            (self.shed_phase + std::f64::consts::TAU * shed_hz / LOADCELL_RATE_HZ) % std::f64::consts::TAU;
        let mut f_model: [f64; 3] = f_per_q.map(|c| c * q);
        if let Some((_, amp)) = truth::shedding(&self.lc.model) {
            let qs = q * crate::air::disc_area(self.lc.diameter_m) * amp;
            let (s, c) = self.shed_phase.sin_cos();
            f_model[0] += qs * s;
            f_model[2] += 0.7 * qs * c;
        }
        let f_sting = truth::sting_force_n(q, self.lc.alpha_deg, self.lc.beta_deg);
        let mut ft = self.lc.ft_body(f_model, f_sting);
        // The model's own aerodynamic couple about its centre (tunnel frame), into the body frame.
        if let Some(m_o) = truth::model_moment_nm(&self.lc.model, q, self.lc.diameter_m) {
            let m_b = crate::frames::to_body(m_o, self.lc.alpha_deg, self.lc.beta_deg);
            for i in 0..3 {
                ft[3 + i] += m_b[i];
            }
        }
        let clean = self.lc.gauges_clean(&ft, dt_k);
        let (hs, hc) = (std::f64::consts::TAU * MAINS_HZ * t).sin_cos();
        let mut g = [0.0; 6];
        for i in 0..6 {
            let (ps, pc) = self.lc.hum_phase[i];
            let hum = self.lc.hum_v * (hs * pc + hc * ps);
            let v = clean[i] + hum + self.lc.noise_v * self.rng.normal();
            g[i] = quantise(v, ADC_STEP_V).clamp(-ADC_RANGE_V, ADC_RANGE_V);
        }
        LoadcellOut { gauges_v: g, t_k: self.t0_k + dt_k }
    }

    /// F/T as a sensor with its own electronics reports it: C·g − bias
    /// (the protocol rounds it to counts).
    pub fn reported_ft(&self, g: &[f64; 6]) -> [f64; 6] {
        let ft = self.lc.ft_from_gauges(g);
        std::array::from_fn(|i| ft[i] - self.bias_ft[i])
    }

    /// Set the software bias to the F/T of gauges `g` (Net F/T command 0x0042).
    pub fn set_bias(&mut self, g: &[f64; 6]) {
        self.bias_ft = self.lc.ft_from_gauges(g);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::tunnel::{AirModel, SimSchedule};

    #[test]
    fn inverse_calibration_gives_the_forces_back() {
        let c = SimCal::matrix();
        let ci = SimCal::inverse();
        let ft = [1.5, -2.0, 30.0, 0.4, -0.25, 0.05];
        let back = c * (ci * Vector6::from(ft));
        for i in 0..6 {
            assert!((back[i] - ft[i]).abs() < 1e-12, "{back:?}");
        }
        // Full-scale loads stay inside the ±10 V converter.
        for i in 0..6 {
            let mut x = [0.0; 6];
            x[i] = RANGE[i];
            assert!((ci * Vector6::from(x)).iter().all(|g| g.abs() < ADC_RANGE_V), "axis {i}");
        }
    }

    /// The constants are the recipe of [`SimCal`]'s doc, rebuilt here from it.
    #[test]
    fn calibration_values_follow_their_recipe() {
        let (a_f, a_z, a_t, a_tz) = (76.0, 38.0, 77.0, 37.0);
        let amp = [a_f, a_f, a_z, a_t, a_t, a_tz];
        let mut v = [[0.0f64; 6]; 6];
        for b in 0..3 {
            let phi = (90.0 + 120.0 * b as f64).to_radians();
            v[0][2 * b + 1] = a_f * phi.cos();
            v[1][2 * b + 1] = a_f * phi.sin();
            v[2][2 * b] = a_z;
            v[3][2 * b] = a_t * phi.cos();
            v[4][2 * b] = a_t * phi.sin();
            v[5][2 * b + 1] = -a_tz;
        }
        for i in 0..6 {
            for j in 0..6 {
                let x = v[i][j] + 0.012 * amp[i] * ((5 * i + 11 * j + 2) as f64).sin();
                let printed = format!("{x:.5}");
                assert_eq!(format!("{:.5}", SimCal::VALUES[i][j]), printed, "row {i} col {j}");
            }
        }
        // The F/T noise of 1 mV on every gauge: one resolution step, give or take.
        let c = SimCal::matrix();
        for i in 0..6 {
            let sd = 1.0e-3 * c.row(i).norm();
            assert!(sd > 0.6 * RESOLUTION[i] && sd < 1.2 * RESOLUTION[i], "axis {i}: {sd}");
        }
    }

    #[test]
    fn gauges_carry_the_rotated_model_and_sting_forces() {
        let sched = SimSchedule { wind_off_s: 1.0, transition_s: 1.0, setpoints: vec![(400.0, 5.0)] };
        let tm = TunnelModel::new(&sched, AirModel::default(), 0.0, 1);
        let mut lc = LoadcellModel::new("sphere", 0.08, 10.0, 5.0, 1.2515, 1);
        lc.noise_v = 0.0;
        lc.hum_v = 0.0;
        lc.model_mass_kg = 0.0;
        let mut g = LoadcellGen::new(lc.clone(), tm.clone(), 9);
        // Wind-off sample: the reading is the zero (offsets, weights).
        let zero = lc.ft_from_gauges(&g.sample(0).gauges_v);
        // Mid-hold: subtract the zero and rotate back; compare with truth.
        let seq = (5.0 * LOADCELL_RATE_HZ) as u64;
        let ft = lc.ft_from_gauges(&g.sample(seq).gauges_v);
        let fb: [f64; 3] = std::array::from_fn(|i| ft[i] - zero[i]);
        let fo = crate::frames::to_tunnel(fb, 10.0, 5.0);
        let st = tm.state(5.0);
        let re = tunnel::re_eff(&st, 0.08, 1.2515);
        let truth_o = truth::model_force_n("sphere", st.q_pa, re, 0.08).unwrap();
        let sting = truth::sting_force_n(st.q_pa, 10.0, 5.0);
        // Shedding is a few per cent of q S; the drag axis is free of it.
        assert!((fo[1] - truth_o[1] - sting[1]).abs() < 0.02, "{fo:?} vs {truth_o:?} + {sting:?}");
    }

    #[test]
    fn noise_is_at_the_gammas_resolution_and_counts_do_not_bias_means() {
        let sched = SimSchedule { wind_off_s: 1.0, transition_s: 1.0, setpoints: vec![(81.0, 20.0)] };
        let tm = TunnelModel::new(&sched, AirModel::default(), 0.004, 1);
        let lc = LoadcellModel::new("sphere", 0.08, 0.0, 0.0, 1.2515, 1);
        let mut g = LoadcellGen::new(lc, tm, 1);
        let n = 50_000u64;
        let (mut s1, mut s2, mut d) = ([0.0; 6], [0.0; 6], [0.0; 6]);
        for k in 0..n {
            let o = g.sample(30_000 + k);
            let ft = g.reported_ft(&o.gauges_v);
            // The coarsest counts any virtual sensor sends (the F/T controller's).
            let counts = crate::sim::wire::to_counts(&ft, 1000.0, 20_000.0);
            for i in 0..6 {
                s1[i] += ft[i];
                s2[i] += ft[i] * ft[i];
                let per = if i < 3 { 1000.0 } else { 20_000.0 };
                d[i] += counts[i] as f64 / per - ft[i];
            }
        }
        for i in 0..6 {
            let m = s1[i] / n as f64;
            let sd = (s2[i] / n as f64 - m * m).sqrt();
            // Shedding adds to Fx and Fz, turbulence to Fy: at least the noise floor.
            assert!(sd > 0.6 * RESOLUTION[i] && sd < 3.0 * RESOLUTION[i], "axis {i}: sd {sd}");
            let tol = if i < 3 { 2e-5 } else { 1e-6 };
            assert!((d[i] / n as f64).abs() < tol, "axis {i}: {}", d[i] / n as f64);
        }
    }
}
