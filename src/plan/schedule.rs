//! The schedule file (`wtdaq-schedule/1`): what `wtdaq plan --out` writes and
//! `wtdaq sim`, `wtdaq acquire --schedule` and `wtdaq report` read.
//!
//! A schedule is the set-points a run holds, and, optionally, the full-size
//! body they stand for (`full_scale_atmosphere`, `full_scale_length_m`): a
//! run recorded with a schedule keeps a copy of it, so the report can label
//! its top axis with the wind speed of that body without being told again.
//! Both full-scale keys are optional (schedules written before them stay
//! valid) but go together.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::config::TunnelConfig;

use super::{DEFAULT_TRANSITION_S, DEFAULT_WIND_OFF_S, MAX_BODY_DIAMETER_M, Planet, SCHEDULE_FORMAT};

/// The full-size body a schedule's set-points stand for: the planet whose
/// air it is in (thesis Table 3.1) and its characteristic length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FullScaleBody {
    /// The planet.
    pub planet: Planet,
    /// The body's characteristic length (diameter), m; positive and finite.
    pub length_m: f64,
}

/// One set-point of a schedule: a dynamic pressure held for a time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Setpoint {
    /// Dynamic pressure to hold, Pa.
    pub q_pa: f64,
    /// How long to hold it, s.
    pub hold_s: f64,
    /// Informational: the same q in psf.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub q_psf: Option<f64>,
    /// Informational: the tunnel speed, m/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub v_ms: Option<f64>,
    /// Informational: the model's Reynolds number.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub re_test: Option<f64>,
    /// Informational: TF · Re_test.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub re_eff: Option<f64>,
    /// Informational: below the tunnel's minimum q.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub below_min_q: Option<bool>,
}

/// A run's schedule (`wtdaq-schedule/1`): wind off, then each set-point after
/// a transition, then wind off again.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    /// The full-size body the set-points stand for, if the file says.
    pub full_scale: Option<FullScaleBody>,
    /// Wind-off time at the start and at the end, s.
    pub wind_off_s: f64,
    /// Time to move to each set-point before its hold begins, s.
    pub transition_s: f64,
    /// The set-points in order.
    pub setpoints: Vec<Setpoint>,
}

/// An error reading a schedule file: names the file, the line and the key
/// (the same error as any configuration file's).
pub type ScheduleError = crate::config::ConfigError;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSchedule {
    format: toml::Spanned<String>,
    full_scale_atmosphere: Option<toml::Spanned<String>>,
    full_scale_length_m: Option<toml::Spanned<f64>>,
    wind_off_s: Option<toml::Spanned<f64>>,
    transition_s: Option<toml::Spanned<f64>>,
    #[serde(default)]
    setpoint: Vec<toml::Spanned<RawSetpoint>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSetpoint {
    q_pa: toml::Spanned<f64>,
    hold_s: toml::Spanned<f64>,
    q_psf: Option<f64>,
    v_ms: Option<f64>,
    re_test: Option<f64>,
    re_eff: Option<f64>,
    below_min_q: Option<bool>,
}

#[derive(Serialize)]
struct SerSchedule<'a> {
    format: &'a str,
    #[serde(skip_serializing_if = "Option::is_none")]
    full_scale_atmosphere: Option<&'static str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    full_scale_length_m: Option<f64>,
    wind_off_s: f64,
    transition_s: f64,
    setpoint: &'a [Setpoint],
}

/// The longest time a schedule holds anything, s (a day).
pub const MAX_SCHEDULE_S: f64 = 86_400.0;
/// The highest q a schedule may ask for, Pa (1 MPa: far beyond any subsonic tunnel).
pub const MAX_SCHEDULE_Q_PA: f64 = 1e6;

/// Whether `q_pa` is at the set-point `sp_q_pa`: within the tunnel's steady
/// tolerance, or 10 % (a tunnel is set by hand to about the planned q).
pub(crate) fn at_setpoint(tunnel: &TunnelConfig, sp_q_pa: f64, q_pa: f64) -> bool {
    (q_pa - sp_q_pa).abs() <= tunnel.steady_tolerance(sp_q_pa).max(0.1 * sp_q_pa.abs())
}

/// Which planned set-points have no point at any of the q values `q_pa` (1-based).
pub(crate) fn setpoints_without(schedule: &Schedule, q_pa: &[f64], tunnel: &TunnelConfig) -> Vec<usize> {
    schedule
        .setpoints
        .iter()
        .enumerate()
        .filter(|(_, sp)| !q_pa.iter().any(|&q| at_setpoint(tunnel, sp.q_pa, q)))
        .map(|(i, _)| i + 1)
        .collect()
}

/// Read and parse a schedule file.
pub fn load_schedule(path: &Path) -> Result<Schedule, ScheduleError> {
    crate::config::check_regular(path)?;
    let text = std::fs::read_to_string(path)
        .map_err(|source| ScheduleError::Io { path: path.to_owned(), source })?;
    Schedule::parse(&text, path)
}

impl Schedule {
    /// Parse a schedule's text; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Schedule, ScheduleError> {
        let invalid = |message: String| ScheduleError::Invalid { path: path.to_owned(), message };
        let line_of =
            |span: std::ops::Range<usize>| text[..span.start.min(text.len())].matches('\n').count() + 1;
        let raw: RawSchedule =
            toml::from_str(text).map_err(|e| invalid(e.to_string().trim_end().to_owned()))?;
        if raw.format.get_ref() != SCHEDULE_FORMAT {
            return Err(invalid(format!(
                "line {}: `format` is \"{}\", expected \"{SCHEDULE_FORMAT}\"",
                line_of(raw.format.span()),
                raw.format.get_ref()
            )));
        }
        let nonneg = |key: &str, v: &Option<toml::Spanned<f64>>, default: f64| match v {
            None => Ok(default),
            Some(s) if s.get_ref().is_finite() && (0.0..=MAX_SCHEDULE_S).contains(s.get_ref()) => {
                Ok(*s.get_ref())
            }
            Some(s) => Err(invalid(format!(
                "line {}: `{key}` must be a number of seconds from 0 to {MAX_SCHEDULE_S} (a day), found {}",
                line_of(s.span()),
                crate::config::num(*s.get_ref())
            ))),
        };
        let full_scale = full_scale(&raw, &invalid, &line_of)?;
        let wind_off_s = nonneg("wind_off_s", &raw.wind_off_s, DEFAULT_WIND_OFF_S)?;
        let transition_s = nonneg("transition_s", &raw.transition_s, DEFAULT_TRANSITION_S)?;
        if raw.setpoint.is_empty() {
            return Err(invalid("no `[[setpoint]]` tables: a schedule needs at least one set-point".into()));
        }
        let mut setpoints = Vec::with_capacity(raw.setpoint.len());
        for (i, sp) in raw.setpoint.into_iter().enumerate() {
            let sp = sp.into_inner();
            let positive_key = |key: &str, unit: &str, max: f64, v: &toml::Spanned<f64>| {
                if v.get_ref().is_finite() && *v.get_ref() > 0.0 && *v.get_ref() <= max {
                    Ok(*v.get_ref())
                } else {
                    Err(invalid(format!(
                        "line {}: set-point {}: `{key}` must be a positive number of {unit} up to {}, found {}",
                        line_of(v.span()),
                        i + 1,
                        crate::config::num(max),
                        crate::config::num(*v.get_ref())
                    )))
                }
            };
            setpoints.push(Setpoint {
                q_pa: positive_key("q_pa", "Pa", MAX_SCHEDULE_Q_PA, &sp.q_pa)?,
                hold_s: positive_key("hold_s", "seconds", MAX_SCHEDULE_S, &sp.hold_s)?,
                q_psf: sp.q_psf,
                v_ms: sp.v_ms,
                re_test: sp.re_test,
                re_eff: sp.re_eff,
                below_min_q: sp.below_min_q,
            });
        }
        Ok(Schedule { full_scale, wind_off_s, transition_s, setpoints })
    }

    /// The schedule as `wtdaq-schedule/1` TOML text.
    pub fn to_toml_string(&self) -> String {
        let body = toml::to_string(&SerSchedule {
            format: SCHEDULE_FORMAT,
            full_scale_atmosphere: self.full_scale.map(|b| b.planet.key()),
            full_scale_length_m: self.full_scale.map(|b| b.length_m),
            wind_off_s: self.wind_off_s,
            transition_s: self.transition_s,
            setpoint: &self.setpoints,
        })
        .expect("a schedule of numbers and booleans serialises");
        format!(
            "# wtdaq set-point schedule. Each [[setpoint]] needs q_pa and hold_s;\n\
             # q_psf, v_ms, re_test, re_eff and below_min_q are informational.\n\
             # full_scale_atmosphere (mars or earth) and full_scale_length_m (m) name the\n\
             # full-size body, for the top axis of `wtdaq report`.\n{body}"
        )
    }

    /// Total run time: wind off, each transition and hold, wind off again, s.
    pub fn duration_s(&self) -> f64 {
        2.0 * self.wind_off_s + self.setpoints.iter().map(|p| self.transition_s + p.hold_s).sum::<f64>()
    }
}

/// The optional full-scale keys: both or neither, a known planet, a positive length.
fn full_scale(
    raw: &RawSchedule,
    invalid: &dyn Fn(String) -> ScheduleError,
    line_of: &dyn Fn(std::ops::Range<usize>) -> usize,
) -> Result<Option<FullScaleBody>, ScheduleError> {
    match (&raw.full_scale_atmosphere, &raw.full_scale_length_m) {
        (None, None) => Ok(None),
        (Some(a), None) => Err(invalid(format!(
            "line {}: `full_scale_atmosphere` is given without `full_scale_length_m`: give both or neither",
            line_of(a.span())
        ))),
        (None, Some(l)) => Err(invalid(format!(
            "line {}: `full_scale_length_m` is given without `full_scale_atmosphere`: give both or neither",
            line_of(l.span())
        ))),
        (Some(a), Some(l)) => {
            let planet = Planet::from_key(a.get_ref()).ok_or_else(|| {
                invalid(format!(
                    "line {}: `full_scale_atmosphere` is \"{}\", expected \"mars\" or \"earth\"",
                    line_of(a.span()),
                    a.get_ref()
                ))
            })?;
            let length_m = *l.get_ref();
            if !(length_m.is_finite() && length_m > 0.0 && length_m <= MAX_BODY_DIAMETER_M) {
                return Err(invalid(format!(
                    "line {}: `full_scale_length_m` must be a positive number of metres up to {}, found {}",
                    line_of(l.span()),
                    crate::config::num(MAX_BODY_DIAMETER_M),
                    crate::config::num(length_m)
                )));
            }
            Ok(Some(FullScaleBody { planet, length_m }))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn setpoints_match_within_ten_percent_or_the_tolerance() {
        let cfg = TunnelConfig::ncsu();
        assert!(at_setpoint(&cfg, 300.0, 320.0));
        assert!(!at_setpoint(&cfg, 300.0, 340.0));
        // Near zero the absolute tolerance applies.
        assert!(at_setpoint(&cfg, 0.0, cfg.steady_tolerance(0.0) * 0.5));
    }
}
