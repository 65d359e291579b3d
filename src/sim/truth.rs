//! Ground truth of the virtual rig: the aerodynamic coefficients the simulated
//! models are given, as pure functions of the effective Reynolds number, and
//! the drag of the bare sting.
//!
//! End-to-end tests compare what `wtdaq reduce` recovers from a simulated
//! campaign against these functions, so they are public and deliberately
//! simple. Coefficients are in the tunnel frame O (docs/contracts.md §3: x across the
//! flow, y along it, z up), referred to q·S with S = π d²/4 (thesis eq. 3.11);
//! C_D is C_y. They do not depend on the mounting attitude: a model turned on
//! the sting meets the same free stream, which is what the rotation of eqs.
//! 3.7–3.9 then has to undo. That is a simplification for the sphere-like
//! Tumbleweeds (symmetric to within their sail pattern) and exact for the sphere.
//!
//! Sources of the numbers:
//! - sphere: Clift, Grace & Weber (1978) standard drag curve
//!   ([`crate::correlations::sphere_cd_clift_grace_weber_1978`]) at Re_eff; a
//!   small downward C_z because the sting's wake lowers the pressure beneath the
//!   sphere (thesis §3.2.1), and C_x ≈ 0.
//! - Box Kite: three orthogonal circular plates, one facing the flow (thesis
//!   §3.2.2). A disc normal to the flow has C_D ≈ 1.17 on its own area
//!   (Hoerner 1965, *Fluid-Dynamic Drag*, ch. 3); the two edge-on plates add
//!   skin friction and corner interference, taken here as +0.05, with the
//!   slight fall of C_D with Re the thesis saw (Fig. 3.7) as a weak power law.
//! - TED I–III: below the Box Kite, because part of the stream passes over the
//!   outer structure (thesis §4.4); TED I lowest, TED II highest of the three.
//!   The ratios are ours, chosen inside that ordering.

use crate::air;

/// The models the rig can carry, in the catalogue's names (calibration/models.toml).
pub const MODELS: [&str; 6] = ["sphere", "box-kite", "ted1", "ted2", "ted3", "sting"];

/// Box Kite C_D at Re_eff = 10⁵: normal disc 1.17 + 0.05 for the edge-on plates.
pub const BOX_KITE_CD_1E5: f64 = 1.22;
/// Exponent of the Box Kite's slight fall of C_D with Re: C_D ∝ Re^−0.02.
pub const BOX_KITE_RE_EXPONENT: f64 = -0.02;
/// TED C_D as fractions of the Box Kite's at the same Re_eff (thesis §4.4 ordering).
pub const TED_FRACTION: [(&str, f64); 3] = [("ted1", 0.78), ("ted2", 0.92), ("ted3", 0.86)];

/// Sphere C_z from the sting wake (negative: pushed down, thesis §3.2.1), for an 80 mm sphere.
pub const SPHERE_CZ: f64 = -0.03;
/// Sphere C_x: almost zero (thesis §3.2.1).
pub const SPHERE_CX: f64 = 0.002;

/// Box Kite C_D(Re_eff) = 1.22 (Re_eff/10⁵)^−0.02 (thesis §3.2.2, Fig. 3.7).
pub fn box_kite_cd(re_eff: f64) -> f64 {
    BOX_KITE_CD_1E5 * (re_eff.max(1.0) / 1e5).powf(BOX_KITE_RE_EXPONENT)
}

/// Ground-truth coefficients `[C_x, C_y (= C_D), C_z]` of a model in the
/// tunnel frame at an effective Reynolds number (thesis eqs. 3.4, 3.11).
/// `None` for a name that is not a model (the bare `sting` has no coefficients:
/// its force is [`sting_force_n`]).
/// Re_eff below 1 (wind-off) is taken as 1, so coefficients stay finite.
pub fn coefficients(model: &str, re_eff: f64) -> Option<[f64; 3]> {
    let re_eff = if re_eff.is_finite() { re_eff.max(1.0) } else { 1.0 };
    match model {
        "sphere" => {
            Some([SPHERE_CX, crate::correlations::sphere_cd_clift_grace_weber_1978(re_eff), SPHERE_CZ])
        }
        "box-kite" => Some([0.01, box_kite_cd(re_eff), -0.02]),
        _ => {
            let f = TED_FRACTION.iter().find(|(n, _)| *n == model)?.1;
            Some([0.008, f * box_kite_cd(re_eff), -0.015])
        }
    }
}

/// Aerodynamic moment coefficients of a model about its own centre, in the
/// tunnel frame O, referred to q·S·d: `[C_mx, C_my, C_mz]`. Small, constant,
/// known values (ours, not measured): a symmetric body has none on average;
/// these stand for the slight asymmetry of a 3D-printed model, so that the
/// reduction's moments can be checked against a known truth. `None` for
/// names that are not models (the bare sting).
pub fn moment_coefficients(model: &str) -> Option<[f64; 3]> {
    match model {
        "sphere" => Some([0.002, -0.001, 0.0015]),
        "box-kite" => Some([0.012, -0.004, 0.006]),
        "ted1" | "ted2" | "ted3" => Some([0.008, -0.003, 0.004]),
        _ => None,
    }
}

/// The model's aerodynamic couple about its centre, tunnel frame, N·m:
/// {M}_O = q S d {C_m} (S = π d²/4).
pub fn model_moment_nm(model: &str, q_pa: f64, d_m: f64) -> Option<[f64; 3]> {
    let c = moment_coefficients(model)?;
    let qsd = q_pa * air::disc_area(d_m) * d_m;
    Some(c.map(|ci| qsd * ci))
}

/// Strouhal number and fluctuating side-force coefficient amplitude of a
/// model's vortex shedding: f = St·v/d. Sphere St ≈ 0.18 in the subcritical
/// range (Achenbach 1974, *J. Fluid Mech.* 62); bluff plates ≈ 0.13.
pub fn shedding(model: &str) -> Option<(f64, f64)> {
    match model {
        "sphere" => Some((0.18, 0.03)),
        "box-kite" | "ted1" | "ted2" | "ted3" => Some((0.13, 0.05)),
        _ => None,
    }
}

/// Diameter of the sting, m (calibration/models.toml `sting`).
pub const STING_DIAMETER_M: f64 = 0.0127;
/// Length of sting exposed to the stream between the load cell and the model, m.
pub const STING_LENGTH_M: f64 = 0.20;
/// Cross-flow drag coefficient of the sting, a finite circular cylinder at
/// subcritical Re_d ≈ 10⁴ (White, *Fluid Mechanics*, Table 7.3: ≈ 1.0 for L/d ≈ 16).
pub const STING_CD: f64 = 1.0;
/// Skin-friction coefficient along the sting's axis.
pub const STING_CF: f64 = 0.005;

/// The force of the stream on the bare sting in the tunnel frame O, N.
///
/// The sting stands along the load cell's z axis. By the cross-flow principle
/// a cylinder at an angle to the stream carries q·C_D·d·L·sin²φ normal to its
/// axis (φ the angle between axis and stream) plus skin friction
/// q·C_f·π d L·cos φ along it. The axis in O is ᴼC_B·(0,0,1) (thesis eqs. 3.8–3.9).
pub fn sting_force_n(q_pa: f64, alpha_deg: f64, beta_deg: f64) -> [f64; 3] {
    let axis = crate::frames::to_tunnel([0.0, 0.0, 1.0], alpha_deg, beta_deg);
    let stream = [0.0, 1.0, 0.0];
    let cos_phi: f64 = axis.iter().zip(stream).map(|(a, u)| a * u).sum();
    // Normal component of the unit stream: u − (u·a)a, of length sin φ.
    let normal: [f64; 3] = std::array::from_fn(|i| stream[i] - cos_phi * axis[i]);
    let sin_phi = normal.iter().map(|x| x * x).sum::<f64>().sqrt();
    let cross = q_pa * STING_CD * STING_DIAMETER_M * STING_LENGTH_M * sin_phi;
    let axial = q_pa * STING_CF * std::f64::consts::PI * STING_DIAMETER_M * STING_LENGTH_M * cos_phi;
    std::array::from_fn(|i| cross * normal[i] + axial * axis[i])
}

/// The force on a model at dynamic pressure q (thesis eqs. 3.5, 3.11 inverted):
/// {F}_O = q S {C}, with the coefficients at the Re_eff of the moment. N.
pub fn model_force_n(model: &str, q_pa: f64, re_eff: f64, d_m: f64) -> Option<[f64; 3]> {
    let c = coefficients(model, re_eff)?;
    let s = air::disc_area(d_m);
    Some(c.map(|ci| q_pa * s * ci))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sphere_is_the_clift_grace_weber_curve() {
        // Clift, Grace & Weber (1978) Table 5.2, 4.4e4 < Re ≤ 3.38e5:
        // log10 CD = −4.3390 + 1.5809 w − 0.1546 w², w = log10 Re. At Re = 1e5 (w = 5):
        // −4.3390 + 7.9045 − 3.8650 = −0.2995, CD = 0.50176.
        let c = coefficients("sphere", 1e5).unwrap();
        assert!((c[1] - 0.501_76).abs() < 5e-5, "{c:?}");
        assert!(c[0].abs() < 0.01 && c[2] < 0.0, "sting wake pushes the sphere down: {c:?}");
    }

    #[test]
    fn box_kite_falls_slightly_and_teds_sit_below_in_thesis_order() {
        let (lo, hi) = (6e4, 2.2e5);
        let (a, b) = (box_kite_cd(lo), box_kite_cd(hi));
        assert!(b < a && a / b < 1.05, "slight fall: {a} -> {b}");
        assert!((1.1..1.3).contains(&a), "three plates, one facing the flow: {a}");
        for re in [lo, 1e5, hi] {
            let cd = |m| coefficients(m, re).unwrap()[1];
            assert!(cd("ted1") < cd("ted3") && cd("ted3") < cd("ted2") && cd("ted2") < cd("box-kite"));
        }
        assert!(coefficients("sting", 1e5).is_none());
        assert!(coefficients("nonsense", 1e5).is_none());
    }

    #[test]
    fn sting_drag_is_along_the_stream_at_zero_attitude_and_scales_with_q() {
        let f = sting_force_n(100.0, 0.0, 0.0);
        let expect = 100.0 * STING_CD * STING_DIAMETER_M * STING_LENGTH_M;
        assert!((f[1] - expect).abs() < 1e-12 && f[0].abs() < 1e-12 && f[2].abs() < 1e-12, "{f:?}");
        let g = sting_force_n(200.0, 20.0, 10.0);
        let h = sting_force_n(100.0, 20.0, 10.0);
        for i in 0..3 {
            assert!((g[i] - 2.0 * h[i]).abs() < 1e-12);
        }
        // Pitched, the sting sees less cross-flow and gains a vertical component.
        assert!(h[1] < expect && h[2].abs() > 1e-3, "{h:?}");
    }
}
