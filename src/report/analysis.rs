//! The numbers a report states besides the reduction's own: the Mars wind
//! speed equivalent to each tunnel point, and the sphere's deviation from
//! the published drag curves.
//!
//! Both are small pure functions of the reduced points, so the HTML table,
//! the figure legends and the tests all use the same values.

use crate::air::Atmosphere;
use crate::correlations::SphereCorrelation;
use crate::reduce::PointResult;

/// Characteristic length of the full-scale Mars Tumbleweed rover, m (thesis §1, Table 3.1).
pub(super) const MARS_ROVER_DIAMETER_M: f64 = 6.0;

/// The wind speed at which a body of diameter `length_m` in `atm` meets the
/// Reynolds number `re`: eq. 3.1, Re = ρ v d / μ, solved for v.
pub(super) fn equivalent_speed_ms(re: f64, atm: &Atmosphere, length_m: f64) -> f64 {
    re * atm.mu_pas / (atm.rho_kgm3 * length_m)
}

/// The Mars wind speed (Table 3.1 atmosphere) at which the 6 m rover meets `re_eff`.
pub fn mars_speed_ms(re_eff: f64) -> f64 {
    equivalent_speed_ms(re_eff, &Atmosphere::MARS_TABLE_3_1, MARS_ROVER_DIAMETER_M)
}

/// How far the measured sphere drag lies from one correlation.
#[derive(Debug, Clone, PartialEq)]
pub struct Deviation {
    /// The correlation's short label.
    pub label: &'static str,
    /// Its citation.
    pub citation: &'static str,
    /// Points compared (those within the correlation's Re range).
    pub n: usize,
    /// Mean of (CD_measured − CD_corr)/CD_corr, %.
    pub mean_pct: f64,
    /// Largest |(CD_measured − CD_corr)/CD_corr|, %.
    pub max_abs_pct: f64,
    /// Compared Re_eff range.
    pub re_range: (f64, f64),
}

/// Deviation of the measured sphere points from `corr`, each point at its
/// own Re_eff; points above the correlation's range of validity are left
/// out. `None` if no point is in range.
pub fn deviation(points: &[&PointResult], corr: &SphereCorrelation) -> Option<Deviation> {
    let devs: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p.re_eff > 0.0 && p.re_eff <= corr.re_max && p.cd.is_finite())
        .map(|p| {
            let c = (corr.cd)(p.re_eff);
            (p.re_eff, 100.0 * (p.cd - c) / c)
        })
        .collect();
    if devs.is_empty() {
        return None;
    }
    let n = devs.len();
    let mean_pct = devs.iter().map(|d| d.1).sum::<f64>() / n as f64;
    let max_abs_pct = devs.iter().map(|d| d.1.abs()).fold(0.0, f64::max);
    let lo = devs.iter().map(|d| d.0).fold(f64::INFINITY, f64::min);
    let hi = devs.iter().map(|d| d.0).fold(f64::NEG_INFINITY, f64::max);
    Some(Deviation {
        label: corr.label,
        citation: corr.citation,
        n,
        mean_pct,
        max_abs_pct,
        re_range: (lo, hi),
    })
}

/// `x` with an explicit sign and `dec` decimals, never "-0.0".
pub(super) fn signed(x: f64, dec: usize) -> String {
    let k = 10f64.powi(dec as i32);
    let r = (x * k).round() / k + 0.0;
    format!("{r:+.dec$}")
}

/// A model's name as an engineer writes it in a caption.
pub(super) fn display_name(model: &str) -> String {
    match model {
        "sphere" => "Sphere".into(),
        "box-kite" => "Box Kite".into(),
        "ted1" => "TED I".into(),
        "ted2" => "TED II".into(),
        "ted3" => "TED III".into(),
        "sting" => "Sting".into(),
        other => other.to_owned(),
    }
}

/// A file-name-safe form of a name taken from a run (ids may be `.` or `..`).
pub(super) fn file_stem(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' })
        .collect();
    if s.is_empty() { "_".into() } else { s }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::correlations::SPHERE_CORRELATIONS;

    #[test]
    fn mars_speed_inverts_reynolds() {
        // Independent check: Re of the rover at the returned speed, eq. 3.1.
        let v = mars_speed_ms(1.0e5);
        let m = Atmosphere::MARS_TABLE_3_1;
        let re = m.rho_kgm3 * v * 6.0 / m.mu_pas;
        assert!((re - 1.0e5).abs() < 1e-6);
        // 1e5 · 1.24e-5 / (0.0155 · 6) = 13.33 m/s
        assert!((v - 13.333).abs() < 0.01, "{v}");
    }

    fn pt(re: f64, cd: f64) -> PointResult {
        let mut p = crate::report::tests_support::blank_point();
        p.re_eff = re;
        p.cd = cd;
        p
    }

    #[test]
    fn deviation_of_a_known_offset() {
        let m = &SPHERE_CORRELATIONS[0];
        let pts: Vec<PointResult> = [5e4, 1e5, 1.5e5].iter().map(|&re| pt(re, (m.cd)(re) * 1.03)).collect();
        let refs: Vec<&PointResult> = pts.iter().collect();
        let d = deviation(&refs, m).unwrap();
        assert_eq!(d.n, 3);
        assert!((d.mean_pct - 3.0).abs() < 1e-9 && (d.max_abs_pct - 3.0).abs() < 1e-9);
        assert_eq!(d.re_range, (5e4, 1.5e5));
        // Beyond the validity range nothing is compared.
        let far = [pt(5e7, 0.2)];
        assert!(deviation(&[&far[0]], m).is_none());
    }

    #[test]
    fn signs() {
        assert_eq!(signed(-0.004, 1), "+0.0");
        assert_eq!(signed(-0.06, 1), "-0.1");
        assert_eq!(signed(2.345, 2), "+2.35");
    }

    #[test]
    fn stems_are_safe() {
        assert_eq!(file_stem(".."), "__");
        assert_eq!(file_stem("run-01.a"), "run-01_a");
        assert_eq!(file_stem("a/b<c>"), "a_b_c_");
    }
}

/// The full-scale body of a report's top axis: which atmosphere, how big.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FullScale {
    /// No top axis.
    None,
    /// A body of `diameter_m` in an atmosphere (thesis Table 3.1).
    Body {
        /// `mars` or `earth`.
        planet: &'static str,
        /// Its free stream.
        atm: Atmosphere,
        /// The body's characteristic length, m.
        diameter_m: f64,
    },
}

impl Default for FullScale {
    /// The thesis's 6 m Tumbleweed rover on Mars.
    fn default() -> FullScale {
        FullScale::Body { planet: "mars", atm: Atmosphere::MARS_TABLE_3_1, diameter_m: MARS_ROVER_DIAMETER_M }
    }
}

/// Why a `--full-scale` body was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FullScaleError {
    /// Neither `PLANET:DIAMETER_M` nor `none`.
    #[error("`{0}` is not a full-scale body: expected PLANET:DIAMETER_M (mars:6, earth:2) or none")]
    Shape(String),
    /// A planet without an atmosphere table.
    #[error("`{0}` is not an atmosphere wtdaq knows: expected mars or earth")]
    Planet(String),
    /// A diameter that is not a positive number below 10 km.
    #[error("`{given}` is not a body diameter: expected a positive number of metres, e.g. {planet}:6")]
    Diameter {
        /// The diameter as given.
        given: String,
        /// The planet it was given for.
        planet: &'static str,
    },
}

impl FullScale {
    /// Parse `mars:6`, `earth:2` (planet and body diameter in metres) or `none`.
    pub fn parse(s: &str) -> Result<FullScale, FullScaleError> {
        let t = s.trim();
        if t.eq_ignore_ascii_case("none") {
            return Ok(FullScale::None);
        }
        let Some((planet, d)) = t.split_once(':') else {
            return Err(FullScaleError::Shape(s.to_owned()));
        };
        let (planet, atm) = match planet.trim().to_ascii_lowercase().as_str() {
            "mars" => ("mars", Atmosphere::MARS_TABLE_3_1),
            "earth" => ("earth", Atmosphere::EARTH_TABLE_3_1),
            other => {
                return Err(FullScaleError::Planet(other.to_owned()));
            }
        };
        match d.trim().parse::<f64>() {
            Ok(d) if d.is_finite() && d > 0.0 && d < 1e4 => {
                Ok(FullScale::Body { planet, atm, diameter_m: d })
            }
            _ => Err(FullScaleError::Diameter { given: d.to_owned(), planet }),
        }
    }

    /// The axis as `--full-scale` spells it: `mars:6`, `earth:2`, `none`.
    pub fn spelled(&self) -> String {
        match self {
            FullScale::None => "none".into(),
            FullScale::Body { planet, diameter_m, .. } => format!("{planet}:{diameter_m}"),
        }
    }

    /// The wind speed at which the body meets `re`, m/s (`None` without a body).
    pub fn speed_ms(&self, re: f64) -> Option<f64> {
        match self {
            FullScale::None => None,
            FullScale::Body { atm, diameter_m, .. } => Some(equivalent_speed_ms(re, atm, *diameter_m)),
        }
    }

    /// "Mars wind speed at which a 6 m body meets the same Re".
    pub fn axis_label(&self) -> String {
        match self {
            FullScale::None => String::new(),
            FullScale::Body { planet, diameter_m, .. } => format!(
                "{} wind speed at which a {} m body meets the same Re (m/s)",
                capitalised(planet),
                diameter_m
            ),
        }
    }

    /// Short column heading: "Mars v, 6 m body (m/s)".
    pub fn column(&self) -> String {
        match self {
            FullScale::None => String::new(),
            FullScale::Body { planet, diameter_m, .. } => {
                format!("{} v, {} m body (m/s)", capitalised(planet), diameter_m)
            }
        }
    }
}

fn capitalised(s: &str) -> String {
    let mut c = s.chars();
    c.next().map_or_else(String::new, |f| f.to_uppercase().collect::<String>() + c.as_str())
}
