//! Units and their conversions, in one place.
//!
//! wtdaq works in SI inside (N, N·m, Pa, K, m, kg/m³, m/s). The instruments
//! and the people at the tunnel speak lbf, lbf·in, psf and °F; those units
//! appear only at the edges (file columns, command-line options, reports) and
//! are converted here and nowhere else. Every conversion factor is exact by
//! definition (the international pound and inch, standard gravity).

use std::fmt;
use std::str::FromStr;

/// 1 lbf in newtons (international avoirdupois pound × standard gravity).
pub const N_PER_LBF: f64 = 4.448_221_615_260_5;
/// 1 inch in metres.
pub const M_PER_IN: f64 = 0.0254;
/// 1 foot in metres.
pub const M_PER_FT: f64 = 0.3048;
/// 1 lbf·in in N·m.
pub const NM_PER_LBFIN: f64 = N_PER_LBF * M_PER_IN;
/// 1 lbf/ft² (psf) in pascals.
pub const PA_PER_PSF: f64 = N_PER_LBF / (M_PER_FT * M_PER_FT);
/// 0 °C in kelvin.
pub const K_AT_0C: f64 = 273.15;
/// Standard gravity, m/s², used for kgf and gf.
pub const G0_MS2: f64 = 9.806_65;

/// Pounds-force to newtons.
pub fn lbf_to_n(f_lbf: f64) -> f64 {
    f_lbf * N_PER_LBF
}
/// Newtons to pounds-force.
pub fn n_to_lbf(f_n: f64) -> f64 {
    f_n / N_PER_LBF
}
/// Pound-force inches to newton metres.
pub fn lbfin_to_nm(t_lbfin: f64) -> f64 {
    t_lbfin * NM_PER_LBFIN
}
/// Newton metres to pound-force inches.
pub fn nm_to_lbfin(t_nm: f64) -> f64 {
    t_nm / NM_PER_LBFIN
}
/// psf to pascals.
pub fn psf_to_pa(q_psf: f64) -> f64 {
    q_psf * PA_PER_PSF
}
/// Pascals to psf.
pub fn pa_to_psf(q_pa: f64) -> f64 {
    q_pa / PA_PER_PSF
}
/// Degrees Fahrenheit to kelvin.
pub fn degf_to_k(t_f: f64) -> f64 {
    (t_f - 32.0) * 5.0 / 9.0 + K_AT_0C
}
/// Degrees Celsius to kelvin.
pub fn degc_to_k(t_c: f64) -> f64 {
    t_c + K_AT_0C
}
/// Kelvin to degrees Celsius.
pub fn k_to_degc(t_k: f64) -> f64 {
    t_k - K_AT_0C
}
/// Degrees Celsius to degrees Fahrenheit.
pub fn degc_to_degf(t_c: f64) -> f64 {
    t_c * 9.0 / 5.0 + 32.0
}
/// Inches to metres.
pub fn in_to_m(x_in: f64) -> f64 {
    x_in * M_PER_IN
}

/// Standard uncertainty of a rectangular distribution of full width `r`
/// (a digital resolution step), in the step's own unit: r / (2√3) = r/√12
/// (GUM, JCGM 100:2008, 4.3.7 and F.2.2.1). The one formula for the
/// reduction and the planner, so it lives below both.
pub(crate) fn resolution_u(r: f64) -> f64 {
    r / (2.0 * 3f64.sqrt())
}

/// A force unit as it appears in column names, ATI files and Net F/T codes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum ForceUnit {
    /// newton
    N,
    /// pound-force
    Lbf,
    /// kilo-pound-force
    Klbf,
    /// kilonewton
    Kn,
    /// kilogram-force
    Kgf,
    /// gram-force
    Gf,
}

impl ForceUnit {
    /// Newtons per one of this unit.
    pub fn to_si(self) -> f64 {
        match self {
            ForceUnit::N => 1.0,
            ForceUnit::Lbf => N_PER_LBF,
            ForceUnit::Klbf => 1000.0 * N_PER_LBF,
            ForceUnit::Kn => 1000.0,
            ForceUnit::Kgf => G0_MS2,
            ForceUnit::Gf => G0_MS2 / 1000.0,
        }
    }
    /// The suffix used in `wtdaq-run/1` column names (`fx_n`, `fx_lbf`), where defined.
    pub fn column_suffix(self) -> Option<&'static str> {
        match self {
            ForceUnit::N => Some("n"),
            ForceUnit::Lbf => Some("lbf"),
            _ => None,
        }
    }
    /// The name ATI uses (`N`, `lbf`, `klbf`, `kN`, `kg`, `g`).
    pub fn ati_name(self) -> &'static str {
        match self {
            ForceUnit::N => "N",
            ForceUnit::Lbf => "lbf",
            ForceUnit::Klbf => "klbf",
            ForceUnit::Kn => "kN",
            ForceUnit::Kgf => "kg",
            ForceUnit::Gf => "g",
        }
    }
    /// Net F/T READCALINFO unit code (1 lbf, 2 N, 3 klbf, 4 kN, 5 kg, 6 g).
    pub fn from_netft_code(code: u8) -> Option<ForceUnit> {
        Some(match code {
            1 => ForceUnit::Lbf,
            2 => ForceUnit::N,
            3 => ForceUnit::Klbf,
            4 => ForceUnit::Kn,
            5 => ForceUnit::Kgf,
            6 => ForceUnit::Gf,
            _ => return None,
        })
    }
    /// The Net F/T READCALINFO code of this unit.
    pub fn netft_code(self) -> u8 {
        match self {
            ForceUnit::Lbf => 1,
            ForceUnit::N => 2,
            ForceUnit::Klbf => 3,
            ForceUnit::Kn => 4,
            ForceUnit::Kgf => 5,
            ForceUnit::Gf => 6,
        }
    }
}

/// A unit name that is not one of the units of its kind.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {kind} unit `{given}` (expected {expected})")]
pub struct UnknownUnit {
    /// `force`, `torque` or `length`.
    pub kind: &'static str,
    /// The name as given (trimmed).
    pub given: String,
    /// The names accepted.
    pub expected: &'static str,
}

impl FromStr for ForceUnit {
    type Err = UnknownUnit;
    fn from_str(s: &str) -> Result<Self, UnknownUnit> {
        Ok(match s.trim().to_ascii_lowercase().as_str() {
            "n" | "newton" | "newtons" => ForceUnit::N,
            "lbf" | "lb" | "lbs" | "pound" | "pounds" => ForceUnit::Lbf,
            "klbf" | "klb" => ForceUnit::Klbf,
            "kn" => ForceUnit::Kn,
            "kg" | "kgf" => ForceUnit::Kgf,
            "g" | "gf" => ForceUnit::Gf,
            other => {
                return Err(UnknownUnit {
                    kind: "force",
                    given: other.to_owned(),
                    expected: "N, lbf, klbf, kN, kg or g",
                });
            }
        })
    }
}

impl fmt::Display for ForceUnit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.ati_name())
    }
}

/// A torque unit as it appears in column names, ATI files and Net F/T codes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum TorqueUnit {
    /// newton metre
    Nm,
    /// newton millimetre
    Nmm,
    /// pound-force inch
    LbfIn,
    /// pound-force foot
    LbfFt,
    /// kilogram-force centimetre
    KgfCm,
    /// kilonewton metre
    KNm,
}

impl TorqueUnit {
    /// N·m per one of this unit.
    pub fn to_si(self) -> f64 {
        match self {
            TorqueUnit::Nm => 1.0,
            TorqueUnit::Nmm => 1e-3,
            TorqueUnit::LbfIn => NM_PER_LBFIN,
            TorqueUnit::LbfFt => N_PER_LBF * M_PER_FT,
            TorqueUnit::KgfCm => G0_MS2 * 0.01,
            TorqueUnit::KNm => 1000.0,
        }
    }
    /// The suffix used in `wtdaq-run/1` column names (`tx_nm`, `tx_lbfin`), where defined.
    pub fn column_suffix(self) -> Option<&'static str> {
        match self {
            TorqueUnit::Nm => Some("nm"),
            TorqueUnit::LbfIn => Some("lbfin"),
            _ => None,
        }
    }
    /// The name ATI uses (`N-m`, `N-mm`, `lbf-in`, `lbf-ft`, `kg-cm`, `kN-m`).
    pub fn ati_name(self) -> &'static str {
        match self {
            TorqueUnit::Nm => "N-m",
            TorqueUnit::Nmm => "N-mm",
            TorqueUnit::LbfIn => "lbf-in",
            TorqueUnit::LbfFt => "lbf-ft",
            TorqueUnit::KgfCm => "kg-cm",
            TorqueUnit::KNm => "kN-m",
        }
    }
    /// Net F/T READCALINFO unit code (1 lbf-in, 2 lbf-ft, 3 N-m, 4 N-mm, 5 kg-cm, 6 kN-m).
    pub fn from_netft_code(code: u8) -> Option<TorqueUnit> {
        Some(match code {
            1 => TorqueUnit::LbfIn,
            2 => TorqueUnit::LbfFt,
            3 => TorqueUnit::Nm,
            4 => TorqueUnit::Nmm,
            5 => TorqueUnit::KgfCm,
            6 => TorqueUnit::KNm,
            _ => return None,
        })
    }
    /// The Net F/T READCALINFO code of this unit.
    pub fn netft_code(self) -> u8 {
        match self {
            TorqueUnit::LbfIn => 1,
            TorqueUnit::LbfFt => 2,
            TorqueUnit::Nm => 3,
            TorqueUnit::Nmm => 4,
            TorqueUnit::KgfCm => 5,
            TorqueUnit::KNm => 6,
        }
    }
}

impl FromStr for TorqueUnit {
    type Err = UnknownUnit;
    fn from_str(s: &str) -> Result<Self, UnknownUnit> {
        let norm: String = s
            .trim()
            .to_ascii_lowercase()
            .chars()
            .filter(|c| !matches!(c, '-' | '_' | '·' | ' ' | '*' | '.'))
            .collect();
        Ok(match norm.as_str() {
            "nm" => TorqueUnit::Nm,
            "nmm" => TorqueUnit::Nmm,
            "lbfin" | "lbin" | "inlb" | "inlbf" => TorqueUnit::LbfIn,
            "lbfft" | "lbft" | "ftlb" | "ftlbf" => TorqueUnit::LbfFt,
            "kgcm" | "kgfcm" => TorqueUnit::KgfCm,
            "knm" => TorqueUnit::KNm,
            _ => {
                return Err(UnknownUnit {
                    kind: "torque",
                    given: s.trim().to_owned(),
                    expected: "N-m, N-mm, lbf-in, lbf-ft, kg-cm or kN-m",
                });
            }
        })
    }
}

impl fmt::Display for TorqueUnit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.ati_name())
    }
}

/// A length unit of ATI's `DistUnits`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LengthUnit {
    /// metre
    M,
    /// millimetre
    Mm,
    /// centimetre
    Cm,
    /// inch
    In,
    /// foot
    Ft,
}

impl LengthUnit {
    /// Metres per one of this unit.
    pub fn to_si(self) -> f64 {
        match self {
            LengthUnit::M => 1.0,
            LengthUnit::Mm => 1e-3,
            LengthUnit::Cm => 1e-2,
            LengthUnit::In => M_PER_IN,
            LengthUnit::Ft => M_PER_FT,
        }
    }
}

impl FromStr for LengthUnit {
    type Err = UnknownUnit;
    fn from_str(s: &str) -> Result<Self, UnknownUnit> {
        Ok(match s.trim().to_ascii_lowercase().as_str() {
            "m" => LengthUnit::M,
            "mm" => LengthUnit::Mm,
            "cm" => LengthUnit::Cm,
            "in" | "inch" | "inches" => LengthUnit::In,
            "ft" | "foot" | "feet" => LengthUnit::Ft,
            other => {
                return Err(UnknownUnit {
                    kind: "length",
                    given: other.to_owned(),
                    expected: "m, mm, cm, in or ft",
                });
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, rel: f64) -> bool {
        ((a - b) / b).abs() < rel
    }

    #[test]
    fn pound_force_and_torque() {
        assert!(close(lbf_to_n(1.0), 4.448_221_6, 1e-8));
        assert!(close(lbfin_to_nm(1.0), 0.112_984_83, 1e-8));
        assert!(close(nm_to_lbfin(lbfin_to_nm(3.7)), 3.7, 1e-14));
        assert!(close(n_to_lbf(130.0), 29.225, 1e-4));
    }

    #[test]
    fn dynamic_pressure() {
        // 1 psf = 47.880 259 Pa (NIST SP 811).
        assert!(close(psf_to_pa(1.0), 47.880_259, 1e-7));
        assert!(close(pa_to_psf(psf_to_pa(13.42)), 13.42, 1e-14));
        // The thesis's minimum q: 1.2 psf = 57.46 Pa.
        assert!(close(psf_to_pa(1.2), 57.456_31, 1e-6));
    }

    #[test]
    fn temperature() {
        assert!(close(degf_to_k(32.0), 273.15, 1e-12));
        assert!(close(degf_to_k(212.0), 373.15, 1e-12));
        assert!(close(degf_to_k(-40.0), degc_to_k(-40.0), 1e-12));
        assert!(close(degc_to_degf(20.0), 68.0, 1e-12));
        assert!(close(k_to_degc(300.0), 26.85, 1e-12));
    }

    #[test]
    fn unit_names_parse() {
        assert_eq!("N".parse::<ForceUnit>().unwrap(), ForceUnit::N);
        assert_eq!("lbf".parse::<ForceUnit>().unwrap(), ForceUnit::Lbf);
        assert_eq!("N-m".parse::<TorqueUnit>().unwrap(), TorqueUnit::Nm);
        assert_eq!("lbf-in".parse::<TorqueUnit>().unwrap(), TorqueUnit::LbfIn);
        assert!("furlong".parse::<ForceUnit>().is_err());
        assert!("N-furlong".parse::<TorqueUnit>().is_err());
        for c in 1..=6 {
            assert_eq!(ForceUnit::from_netft_code(c).unwrap().netft_code(), c);
            assert_eq!(TorqueUnit::from_netft_code(c).unwrap().netft_code(), c);
        }
        assert!(ForceUnit::from_netft_code(0).is_none());
        assert!(close(TorqueUnit::LbfFt.to_si(), 12.0 * NM_PER_LBFIN, 1e-12));
    }
}
