//! Air and atmosphere: viscosity, density, Reynolds number, dynamic pressure.
//!
//! Small pure functions, each carrying the equation it implements. Inputs and
//! outputs are SI: K, Pa, kg/m³, m/s, m, Pa·s.

/// Sutherland's constant for air, K (docs/contracts.md §3).
pub const SUTHERLAND_S_AIR_K: f64 = 110.4;
/// Sutherland's C₁ for air, kg/(m·s·K^½) (docs/contracts.md §3).
pub const SUTHERLAND_C1_AIR: f64 = 1.458e-6;
/// Specific gas constant of dry air, J/(kg·K).
pub const R_AIR_JKGK: f64 = 287.052_87;
/// Specific gas constant of carbon dioxide, J/(kg·K).
pub const R_CO2_JKGK: f64 = 188.92;

/// Dynamic viscosity of air by Sutherland's law, Pa·s:
/// μ = C₁ T^1.5 / (T + S), C₁ = 1.458·10⁻⁶, S = 110.4 K (docs/contracts.md §3).
pub fn sutherland_mu_air(t_k: f64) -> f64 {
    SUTHERLAND_C1_AIR * t_k.powf(1.5) / (t_k + SUTHERLAND_S_AIR_K)
}

/// Sutherland's law in its reference form, Pa·s:
/// μ = μ_ref (T/T_ref)^1.5 (T_ref + S)/(T + S). Used for gases other than air
/// (Mars CO₂: μ_ref = 1.370·10⁻⁵ Pa·s at 273 K, S = 222 K).
pub fn sutherland_mu_ref(t_k: f64, mu_ref_pas: f64, t_ref_k: f64, s_k: f64) -> f64 {
    mu_ref_pas * (t_k / t_ref_k).powf(1.5) * (t_ref_k + s_k) / (t_k + s_k)
}

/// Density from the ideal-gas law, kg/m³: ρ = p / (R T).
pub fn ideal_gas_density(p_pa: f64, t_k: f64, r_jkgk: f64) -> f64 {
    p_pa / (r_jkgk * t_k)
}

/// Reynolds number Re = ρ v d / μ (thesis eq. 3.1).
pub fn reynolds(rho_kgm3: f64, v_ms: f64, d_m: f64, mu_pas: f64) -> f64 {
    rho_kgm3 * v_ms * d_m / mu_pas
}

/// Effective (free-air) Reynolds number of a tunnel test: Re_eff = TF · Re_test
/// (thesis eqs. 3.3–3.4).
pub fn effective_reynolds(re_test: f64, turbulence_factor: f64) -> f64 {
    turbulence_factor * re_test
}

/// Dynamic pressure q = ½ ρ v² (thesis eq. 3.5), Pa.
pub fn dynamic_pressure(rho_kgm3: f64, v_ms: f64) -> f64 {
    0.5 * rho_kgm3 * v_ms * v_ms
}

/// Free-stream speed from dynamic pressure, v = √(2q/ρ) (eq. 3.5 inverted), m/s.
/// A slightly negative q (transducer noise at wind-off) gives 0.
pub fn speed_from_q(q_pa: f64, rho_kgm3: f64) -> f64 {
    (2.0 * q_pa.max(0.0) / rho_kgm3).sqrt()
}

/// Blockage ratio of a model in a test section, as a fraction (thesis eq. 3.6):
/// frontal area / test-section cross-section.
pub fn blockage_ratio(frontal_area_m2: f64, section_area_m2: f64) -> f64 {
    frontal_area_m2 / section_area_m2
}

/// Frontal (reference) area of a body of diameter d, S = π d²/4, m².
pub fn disc_area(d_m: f64) -> f64 {
    std::f64::consts::PI * d_m * d_m / 4.0
}

/// A planet's near-surface free-stream properties (thesis Table 3.1).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Atmosphere {
    /// Density, kg/m³.
    pub rho_kgm3: f64,
    /// Dynamic viscosity, Pa·s.
    pub mu_pas: f64,
}

impl Atmosphere {
    /// Earth at sea level, thesis Table 3.1.
    pub const EARTH_TABLE_3_1: Atmosphere = Atmosphere { rho_kgm3: 1.225, mu_pas: 1.7885e-5 };
    /// Mars near the surface, thesis Table 3.1.
    pub const MARS_TABLE_3_1: Atmosphere = Atmosphere { rho_kgm3: 0.0155, mu_pas: 1.24e-5 };

    /// Kinematic viscosity ν = μ/ρ, m²/s.
    pub fn nu_m2s(&self) -> f64 {
        self.mu_pas / self.rho_kgm3
    }

    /// Earth air at a given temperature and pressure (ideal gas, Sutherland).
    pub fn earth_at(t_k: f64, p_pa: f64) -> Atmosphere {
        Atmosphere { rho_kgm3: ideal_gas_density(p_pa, t_k, R_AIR_JKGK), mu_pas: sutherland_mu_air(t_k) }
    }

    /// Mars CO₂ at a given temperature and pressure (ideal gas; Sutherland with
    /// μ_ref = 1.370·10⁻⁵ Pa·s at 273 K, S = 222 K).
    pub fn mars_at(t_k: f64, p_pa: f64) -> Atmosphere {
        Atmosphere {
            rho_kgm3: ideal_gas_density(p_pa, t_k, R_CO2_JKGK),
            mu_pas: sutherland_mu_ref(t_k, 1.370e-5, 273.0, 222.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sutherland_at_sea_level() {
        // ISA sea level: 1.7894e-5 Pa·s at 288.15 K.
        let mu = sutherland_mu_air(288.15);
        assert!((mu - 1.7894e-5).abs() < 0.0005e-5, "mu = {mu}");
        // Rises with temperature.
        assert!(sutherland_mu_air(300.0) > mu);
        // Reference form reproduces itself at the reference temperature.
        assert!((sutherland_mu_ref(273.0, 1.37e-5, 273.0, 222.0) - 1.37e-5).abs() < 1e-18);
    }

    #[test]
    fn table_3_1_reynolds() {
        // A 6 m rover on Mars at 2 m/s and 30 m/s: Re 15,000 and 225,000 (thesis §3.1.1).
        let m = Atmosphere::MARS_TABLE_3_1;
        let lo = reynolds(m.rho_kgm3, 2.0, 6.0, m.mu_pas);
        let hi = reynolds(m.rho_kgm3, 30.0, 6.0, m.mu_pas);
        assert!((lo - 15_000.0).abs() / 15_000.0 < 0.001, "{lo}");
        assert!((hi - 225_000.0).abs() / 225_000.0 < 0.001, "{hi}");
        assert!((Atmosphere::EARTH_TABLE_3_1.nu_m2s() - 1.46e-5).abs() < 0.005e-5);
    }

    #[test]
    fn q_and_speed_round_trip() {
        let q = dynamic_pressure(1.2, 20.0);
        assert!((q - 240.0).abs() < 1e-12);
        assert!((speed_from_q(q, 1.2) - 20.0).abs() < 1e-12);
        assert_eq!(speed_from_q(-0.3, 1.2), 0.0);
    }

    #[test]
    fn ideal_gas_sea_level() {
        let rho = ideal_gas_density(101_325.0, 288.15, R_AIR_JKGK);
        assert!((rho - 1.2250).abs() < 1e-4, "{rho}");
    }

    #[test]
    fn thesis_blockage() {
        // 80 mm model in the 33 x 43 in section: 0.55 % (thesis eq. 3.6).
        let section = crate::units::in_to_m(33.0) * crate::units::in_to_m(43.0);
        let b = blockage_ratio(disc_area(0.080), section) * 100.0;
        assert!((b - 0.55).abs() < 0.005, "{b}");
    }
}
