//! Test planning: from full-scale conditions to a tunnel set-point schedule.
//!
//! A scaled model in a wind tunnel stands in for a full-size body only if the
//! flows are dynamically similar; here, as in Shah (2019, §3.1.1–3.1.6), only
//! the Reynolds number is matched. The reasoning runs:
//!
//! 1. full scale: Re_full = ρ v D / μ of the body in its own atmosphere over
//!    the range of winds it meets (eq. 3.1, Table 3.1);
//! 2. the tunnel's free-stream turbulence makes a sphere behave as if at a
//!    higher Reynolds number: TF · Re_test = Re_full (eqs. 3.3–3.4), so the
//!    tunnel need only reach Re_test = Re_full / TF;
//! 3. with the model's diameter and the tunnel air that fixes the speeds, and
//!    the speeds fix the dynamic pressures the operator sets (eq. 3.5);
//! 4. the model's frontal area over the test section is the blockage ratio
//!    (eq. 3.6), with a Maskell estimate of what it does to C_D;
//! 5. the expected drag F = C_D q S at a guessed C_D, against the load cell's
//!    range and resolution (Table 3.2), says which set-points the balance can
//!    resolve and which the tunnel cannot hold (below its minimum q).
//!
//! [`plan`] does all of it as pure arithmetic on a [`PlanInput`] and returns a
//! [`Plan`] (serialised for `wtdaq plan --json`). [`Schedule`] is the
//! `wtdaq-schedule/1` file that `wtdaq plan --out` writes and `wtdaq sim` and
//! an operator's run sheet read.

use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::air::{self, Atmosphere};
use crate::calibration::Calibration;
use crate::config::TunnelConfig;
use crate::units;

/// Maskell's wake-blockage factor ε for three-dimensional bluff bodies in a
/// closed test section: q_c/q = 1 + ε C_D S/C (Maskell 1963, ARC R&M 3400;
/// the value 5/2 is the one commonly used for 3-D bluff bodies).
pub const MASKELL_EPSILON_3D: f64 = 2.5;
/// Blockage ratio above which the planner warns (thesis §3.1.5: "less than
/// 1 %, therefore no blockage correction").
pub const BLOCKAGE_WARN_FRAC: f64 = 0.01;
/// A set-point whose resolution-limited relative uncertainty of C_D exceeds
/// this is flagged.
pub const MAX_U_CD_REL: f64 = 0.05;
/// Drag coefficient assumed when none is given (a subcritical sphere is about 0.47–0.5).
pub const DEFAULT_CD_GUESS: f64 = 0.5;
/// Number of set-points when none is given.
pub const DEFAULT_POINTS: usize = 8;
/// Hold at each set-point, s (the thesis held 30 s).
pub const DEFAULT_HOLD_S: f64 = 30.0;
/// Wind-off time at the start and end of a run, s (docs/contracts.md §1 asks ≥ 10 s).
pub const DEFAULT_WIND_OFF_S: f64 = 15.0;
/// Time to move from one set-point to the next, s.
pub const DEFAULT_TRANSITION_S: f64 = 5.0;
/// The `format` key of a schedule file.
pub const SCHEDULE_FORMAT: &str = "wtdaq-schedule/1";
/// Index of the drag axis among (Fx, Fy, Fz, Tx, Ty, Tz): y is the free stream (docs/contracts.md §3).
pub const DRAG_AXIS: usize = 1;
/// Axis names in load-cell order.
pub const AXIS_NAMES: [&str; 6] = ["Fx", "Fy", "Fz", "Tx", "Ty", "Tz"];
/// Readings that make one force measurement: the wind-on reading minus the
/// wind-off bias, each quantised independently.
pub const READINGS_PER_FORCE: f64 = 2.0;

/// An error in a plan's inputs: names the quantity and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct PlanError(pub String);

fn bad(msg: String) -> PlanError {
    PlanError(msg)
}

/// A six-axis load cell as the planner sees it: ranges and resolutions per
/// axis, SI (N for Fx..Fz, N·m for Tx..Tz).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoadCell {
    /// What it is and where the figures come from.
    pub name: String,
    /// Sensing range per axis (±), N and N·m.
    pub range_si: [f64; 6],
    /// Resolution (one count of the smallest change it reports) per axis, N and N·m.
    pub resolution_si: [f64; 6],
}

impl LoadCell {
    /// Thesis Table 3.2: ATI Gamma IP65 (SI-130-10): ranges Fx, Fy 130 N,
    /// Fz 400 N, Tx..Tz 10 N·m; resolutions 1/40 N, 1/40 N, 1/20 N, 1/800 N·m.
    pub fn gamma_ip65_table_3_2() -> LoadCell {
        LoadCell {
            name: "ATI Gamma IP65 SI-130-10 (thesis Table 3.2)".into(),
            range_si: [130.0, 130.0, 400.0, 10.0, 10.0, 10.0],
            resolution_si: [1.0 / 40.0, 1.0 / 40.0, 1.0 / 20.0, 1.0 / 800.0, 1.0 / 800.0, 1.0 / 800.0],
        }
    }

    /// A load cell known by its ranges alone (a `.cal` file's per-axis `max`,
    /// in SI). Resolutions are Table 3.2's scaled by the ratio of ranges, axis
    /// by axis: a Gamma's resolution is a fixed fraction of its calibrated
    /// range (ATI rates SI-65-5 at 1/80 N and SI-32-2.5 at 1/160 N against
    /// SI-130-10's 1/40 N), and we assume the same of any other sensor.
    pub fn from_ranges(name: String, range_si: [f64; 6]) -> Result<LoadCell, PlanError> {
        let t = Self::gamma_ip65_table_3_2();
        let mut resolution_si = [0.0; 6];
        for i in 0..6 {
            if !(range_si[i].is_finite() && range_si[i] > 0.0) {
                return Err(bad(format!(
                    "{name}: the range of {} must be a positive number, found {}",
                    AXIS_NAMES[i], range_si[i]
                )));
            }
            resolution_si[i] = t.resolution_si[i] * range_si[i] / t.range_si[i];
        }
        Ok(LoadCell { name, range_si, resolution_si })
    }

    /// The load cell of an ATI calibration file: its per-axis `max` (converted
    /// from the file's force and torque units to SI) are the ranges, and the
    /// resolutions are scaled from Table 3.2 as in [`LoadCell::from_ranges`].
    pub fn from_calibration(cal: &Calibration) -> Result<LoadCell, PlanError> {
        let name = format!(
            "ATI {} {} serial {} ({}: ranges from `max` in {}/{}, resolution scaled from Table 3.2)",
            cal.body_style,
            cal.part_number,
            cal.serial,
            cal.path.display(),
            cal.force_unit,
            cal.torque_unit
        );
        Self::from_ranges(name, cal.max_si())
    }
}

/// Everything a plan is computed from.
#[derive(Debug, Clone)]
pub struct PlanInput {
    /// Name of the full-scale atmosphere, for the report.
    pub atmosphere_name: String,
    /// Full-scale free-stream properties.
    pub full_scale_air: Atmosphere,
    /// Full-scale body diameter D, m.
    pub body_diameter_m: f64,
    /// Lowest full-scale wind, m/s.
    pub wind_min_ms: f64,
    /// Highest full-scale wind, m/s.
    pub wind_max_ms: f64,
    /// Model diameter d, m.
    pub model_diameter_m: f64,
    /// Air in the tunnel (the thesis takes Earth Table 3.1).
    pub tunnel_air: Atmosphere,
    /// The tunnel: turbulence factor, minimum q, section.
    pub tunnel: TunnelConfig,
    /// The balance.
    pub load_cell: LoadCell,
    /// Guessed drag coefficient.
    pub cd_guess: f64,
    /// Number of log-spaced set-points.
    pub points: usize,
    /// Hold at each set-point, s.
    pub hold_s: f64,
}

impl PlanInput {
    /// The thesis's case: a 6 m rover on Mars (Table 3.1) in 2–30 m/s winds,
    /// the 80 mm model in the NCSU tunnel with Earth Table 3.1 air, the Gamma
    /// load cell of Table 3.2.
    pub fn thesis() -> PlanInput {
        PlanInput {
            atmosphere_name: "Mars (thesis Table 3.1)".into(),
            full_scale_air: Atmosphere::MARS_TABLE_3_1,
            body_diameter_m: 6.0,
            wind_min_ms: 2.0,
            wind_max_ms: 30.0,
            model_diameter_m: 0.080,
            tunnel_air: Atmosphere::EARTH_TABLE_3_1,
            tunnel: TunnelConfig::ncsu(),
            load_cell: LoadCell::gamma_ip65_table_3_2(),
            cd_guess: DEFAULT_CD_GUESS,
            points: DEFAULT_POINTS,
            hold_s: DEFAULT_HOLD_S,
        }
    }
}

/// One planned set-point.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlannedSetpoint {
    /// 1-based number in the schedule.
    pub index: usize,
    /// Dynamic pressure to set, Pa.
    pub q_pa: f64,
    /// The same, psf (the NCSU tunnel's readout).
    pub q_psf: f64,
    /// Tunnel speed, m/s.
    pub v_ms: f64,
    /// Reynolds number of the model in the tunnel (eq. 3.1).
    pub re_test: f64,
    /// Effective Reynolds number TF · Re_test = the full-scale Re it stands for (eq. 3.4).
    pub re_eff: f64,
    /// The full-scale wind that Re_eff corresponds to, m/s.
    pub wind_full_ms: f64,
    /// Expected drag C_D q S, N.
    pub drag_n: f64,
    /// Expected drag as a percentage of the drag axis's range.
    pub drag_pct_of_range: f64,
    /// Resolution-limited standard uncertainty of C_D (k = 1).
    pub u_cd: f64,
    /// The same relative to the guessed C_D, %.
    pub u_cd_pct: f64,
    /// q is below the tunnel's minimum: the point would be discarded.
    pub below_min_q: bool,
    /// The expected drag exceeds the load cell's range.
    pub over_range: bool,
    /// The resolution-limited uncertainty exceeds [`MAX_U_CD_REL`].
    pub resolution_limited: bool,
}

/// A test plan: the thesis §3.1 reasoning for one case, and its set-points.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Plan {
    /// Full-scale atmosphere's name.
    pub atmosphere: String,
    /// Full-scale density, kg/m³.
    pub full_scale_rho_kgm3: f64,
    /// Full-scale viscosity, Pa·s.
    pub full_scale_mu_pas: f64,
    /// Full-scale body diameter, m.
    pub body_diameter_m: f64,
    /// Full-scale wind range, m/s.
    pub wind_min_ms: f64,
    /// Full-scale wind range, m/s.
    pub wind_max_ms: f64,
    /// Full-scale Reynolds number at the lowest wind.
    pub re_full_min: f64,
    /// Full-scale Reynolds number at the highest wind.
    pub re_full_max: f64,
    /// The tunnel's name.
    pub tunnel: String,
    /// Turbulence factor TF.
    pub turbulence_factor: f64,
    /// Tunnel air density, kg/m³.
    pub tunnel_rho_kgm3: f64,
    /// Tunnel air viscosity, Pa·s.
    pub tunnel_mu_pas: f64,
    /// Model diameter, m.
    pub model_diameter_m: f64,
    /// Tunnel Reynolds number needed for the lowest wind, Re_full_min / TF.
    pub re_test_min: f64,
    /// Tunnel Reynolds number needed for the highest wind.
    pub re_test_max: f64,
    /// Tunnel speed range, m/s.
    pub v_min_ms: f64,
    /// Tunnel speed range, m/s.
    pub v_max_ms: f64,
    /// Dynamic-pressure range, Pa.
    pub q_min_pa: f64,
    /// Dynamic-pressure range, Pa.
    pub q_max_pa: f64,
    /// Dynamic-pressure range, psf.
    pub q_min_psf: f64,
    /// Dynamic-pressure range, psf.
    pub q_max_psf: f64,
    /// The tunnel's minimum q, psf.
    pub tunnel_min_q_psf: f64,
    /// The tunnel's minimum q, Pa.
    pub tunnel_min_q_pa: f64,
    /// Speed at the tunnel's minimum q, m/s.
    pub v_at_min_q_ms: f64,
    /// Effective Reynolds number at the tunnel's minimum q: the lowest full-scale Re it can stand for.
    pub re_eff_at_min_q: f64,
    /// The full-scale wind that corresponds to, m/s.
    pub wind_full_at_min_q_ms: f64,
    /// Model reference (frontal) area S = π d²/4, m².
    pub reference_area_m2: f64,
    /// Test-section cross-section C, m².
    pub section_area_m2: f64,
    /// Blockage ratio S/C, % (eq. 3.6).
    pub blockage_pct: f64,
    /// The blockage ratio exceeds 1 %.
    pub blockage_warning: bool,
    /// Maskell's ε used.
    pub maskell_epsilon: f64,
    /// Maskell's q_c/q = 1 + ε C_D S/C at the guessed C_D.
    pub maskell_q_factor: f64,
    /// Change Maskell's correction would make to C_D, % (negative: the tunnel reads high).
    pub maskell_cd_effect_pct: f64,
    /// Guessed drag coefficient.
    pub cd_guess: f64,
    /// The balance.
    pub load_cell: LoadCell,
    /// The drag axis (docs/contracts.md §3: y).
    pub drag_axis: String,
    /// Drag-axis range, N.
    pub drag_range_n: f64,
    /// Drag-axis resolution, N.
    pub drag_resolution_n: f64,
    /// Resolution-limited standard uncertainty of one drag measurement, N.
    pub u_drag_res_n: f64,
    /// The q above which the resolution-limited u(C_D) is within [`MAX_U_CD_REL`], Pa.
    pub q_for_u_limit_pa: f64,
    /// The same, psf.
    pub q_for_u_limit_psf: f64,
    /// Hold at each set-point, s.
    pub hold_s: f64,
    /// The set-points, log-spaced in q (and so in v and Re).
    pub setpoints: Vec<PlannedSetpoint>,
    /// Things the operator should know, in words.
    pub warnings: Vec<String>,
}

fn positive(what: &str, unit: &str, v: f64) -> Result<(), PlanError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(bad(format!("{what} must be a positive number{unit}, found {}", crate::config::num(v))))
    }
}

/// Positive and at most `max` (a physical bound).
fn at_most(what: &str, unit: &str, v: f64, max: f64, why: &str) -> Result<(), PlanError> {
    positive(what, unit, v)?;
    if v > max {
        return Err(bad(format!(
            "{what} must be at most {}{unit} ({why}), found {}",
            crate::config::num(max),
            crate::config::num(v)
        )));
    }
    Ok(())
}

/// The fastest full-scale wind a plan takes, m/s: beyond any wind on Earth or Mars.
pub const MAX_WIND_MS: f64 = 1000.0;
/// The largest full-scale body a plan takes, m.
pub const MAX_BODY_DIAMETER_M: f64 = 1000.0;

/// Parse a wind range `MIN:MAX` in m/s (both positive, MIN ≤ MAX).
pub fn parse_wind_range(s: &str) -> Result<(f64, f64), PlanError> {
    let expected = "expected MIN:MAX in m/s, e.g. 2:30";
    let (a, b) =
        s.split_once(':').ok_or_else(|| bad(format!("wind range `{s}`: no `:` found ({expected})")))?;
    let parse = |t: &str, which: &str| -> Result<f64, PlanError> {
        t.trim().parse::<f64>().map_err(|_| {
            bad(format!("wind range `{s}`: {which} `{}` is not a number ({expected})", t.trim()))
        })
    };
    let (lo, hi) = (parse(a, "MIN")?, parse(b, "MAX")?);
    check_wind(lo, hi)?;
    Ok((lo, hi))
}

fn check_wind(lo: f64, hi: f64) -> Result<(), PlanError> {
    let why = "faster than any wind on Earth or Mars";
    at_most("the minimum wind", " m/s", lo, MAX_WIND_MS, why)?;
    at_most("the maximum wind", " m/s", hi, MAX_WIND_MS, why)?;
    if lo > hi {
        return Err(bad(format!("the minimum wind ({lo} m/s) is above the maximum ({hi} m/s)")));
    }
    Ok(())
}

/// Resolution-limited standard uncertainty of a force, N.
///
/// A reading quantised to a resolution δ lies anywhere in a band δ wide: a
/// rectangular distribution of half-width δ/2, standard uncertainty
/// (δ/2)/√3 = δ/√12 (GUM, JCGM 100:2008, 4.3.7 and F.2.2.1). A force is the
/// wind-on reading minus the wind-off bias, two independent readings, so
/// u(F) = √2 · δ/√12.
pub fn resolution_u_force(resolution: f64) -> f64 {
    READINGS_PER_FORCE.sqrt() * crate::reduce::stats::resolution_u(resolution)
}

/// Maskell's blockage factor q_c/q = 1 + ε C_D S/C (Maskell 1963), with
/// `blockage` = S/C as a fraction. C_D corrected = C_D measured / factor.
pub fn maskell_q_factor(epsilon: f64, cd: f64, blockage: f64) -> f64 {
    1.0 + epsilon * cd * blockage
}

/// Work out a plan (thesis §3.1.1–3.1.6). Errors name the bad input.
pub fn plan(input: &PlanInput) -> Result<Plan, PlanError> {
    positive("the body diameter", " of metres", input.body_diameter_m)?;
    at_most("the body diameter", " m", input.body_diameter_m, MAX_BODY_DIAMETER_M, "a full-scale body")?;
    positive("the model diameter", " of metres", input.model_diameter_m)?;
    at_most(
        "the model diameter",
        " m",
        input.model_diameter_m,
        crate::config::MAX_MODEL_DIAMETER_M,
        "a wind-tunnel model",
    )?;
    check_wind(input.wind_min_ms, input.wind_max_ms)?;
    positive("the guessed drag coefficient", "", input.cd_guess)?;
    at_most("the guessed drag coefficient", "", input.cd_guess, 100.0, "no body's C_D is larger")?;
    positive("the hold time", " of seconds", input.hold_s)?;
    at_most("the hold time", " s", input.hold_s, 86_400.0, "a day")?;
    positive("the full-scale density", " of kg/m3", input.full_scale_air.rho_kgm3)?;
    positive("the full-scale viscosity", " of Pa s", input.full_scale_air.mu_pas)?;
    positive("the tunnel air density", " of kg/m3", input.tunnel_air.rho_kgm3)?;
    positive("the tunnel air viscosity", " of Pa s", input.tunnel_air.mu_pas)?;
    if input.points == 0 || input.points > 1000 {
        return Err(bad(format!("the number of set-points must be 1 to 1000, found {}", input.points)));
    }
    if input.wind_min_ms == input.wind_max_ms && input.points != 1 {
        return Err(bad(format!(
            "the wind range {0}:{0} is a single speed; give MIN < MAX or ask for 1 set-point",
            input.wind_min_ms
        )));
    }
    if input.wind_min_ms < input.wind_max_ms && input.points < 2 {
        return Err(bad("a wind range MIN < MAX needs at least 2 set-points".into()));
    }

    let full = input.full_scale_air;
    let tun = input.tunnel_air;
    let tf = input.tunnel.turbulence_factor;
    let d = input.model_diameter_m;
    let big_d = input.body_diameter_m;

    // Eq. 3.1 at full scale, eq. 3.4 to the tunnel, eq. 3.1 inverted for v, eq. 3.5 for q.
    let re_full = |w: f64| air::reynolds(full.rho_kgm3, w, big_d, full.mu_pas);
    let v_for_re_test = |re: f64| re * tun.mu_pas / (tun.rho_kgm3 * d);
    let re_test_at = |v: f64| air::reynolds(tun.rho_kgm3, v, d, tun.mu_pas);
    let wind_for_re_full = |re: f64| re * full.mu_pas / (full.rho_kgm3 * big_d);

    let (re_full_min, re_full_max) = (re_full(input.wind_min_ms), re_full(input.wind_max_ms));
    let (re_test_min, re_test_max) = (re_full_min / tf, re_full_max / tf);
    let (v_min_ms, v_max_ms) = (v_for_re_test(re_test_min), v_for_re_test(re_test_max));
    let q_min_pa = air::dynamic_pressure(tun.rho_kgm3, v_min_ms);
    let q_max_pa = air::dynamic_pressure(tun.rho_kgm3, v_max_ms);

    let min_q_pa = input.tunnel.min_q_pa();
    let v_at_min_q_ms = air::speed_from_q(min_q_pa, tun.rho_kgm3);
    let re_eff_at_min_q = air::effective_reynolds(re_test_at(v_at_min_q_ms), tf);

    // Eq. 3.6 and Maskell.
    let s = air::disc_area(d);
    let c = input.tunnel.section_area_m2();
    let blockage = air::blockage_ratio(s, c);
    let mq = maskell_q_factor(MASKELL_EPSILON_3D, input.cd_guess, blockage);

    // The balance along the drag axis.
    let range = input.load_cell.range_si[DRAG_AXIS];
    let resolution = input.load_cell.resolution_si[DRAG_AXIS];
    let u_f = resolution_u_force(resolution);
    let q_for_u = u_f / (MAX_U_CD_REL * input.cd_guess * s);

    let n = input.points;
    let setpoints: Vec<PlannedSetpoint> = (0..n)
        .map(|i| {
            let frac = if n == 1 { 0.0 } else { i as f64 / (n - 1) as f64 };
            let v = v_min_ms * (v_max_ms / v_min_ms).powf(frac);
            let q_pa = air::dynamic_pressure(tun.rho_kgm3, v);
            let re_test = re_test_at(v);
            let re_eff = air::effective_reynolds(re_test, tf);
            let drag_n = input.cd_guess * q_pa * s;
            let u_cd = u_f / (q_pa * s);
            let u_cd_pct = 100.0 * u_cd / input.cd_guess;
            PlannedSetpoint {
                index: i + 1,
                q_pa,
                q_psf: units::pa_to_psf(q_pa),
                v_ms: v,
                re_test,
                re_eff,
                wind_full_ms: wind_for_re_full(re_eff),
                drag_n,
                drag_pct_of_range: 100.0 * drag_n / range,
                u_cd,
                u_cd_pct,
                // A hair of tolerance so a set-point placed exactly at the minimum is not flagged.
                below_min_q: q_pa < min_q_pa * (1.0 - 1e-9),
                over_range: drag_n > range,
                resolution_limited: u_cd_pct > 100.0 * MAX_U_CD_REL,
            }
        })
        .collect();

    if let Some(p) = setpoints
        .iter()
        .find(|p| ![p.q_pa, p.v_ms, p.re_test, p.re_eff, p.drag_n, p.u_cd].iter().all(|x| x.is_finite()))
    {
        return Err(bad(format!(
            "set-point {} works out to q = {} Pa, v = {} m/s: not a number a tunnel can be set to; \
             check the wind range and the diameters",
            p.index,
            crate::config::num(p.q_pa),
            crate::config::num(p.v_ms)
        )));
    }
    if blockage >= 1.0 {
        return Err(bad(format!(
            "the model ({} m across) does not fit in the test section ({:.3} m2)",
            d, c
        )));
    }
    let mut warnings = Vec::new();
    let max_q_pa = input.tunnel.max_q_pa();
    let over_q = setpoints.iter().filter(|p| p.q_pa > max_q_pa).count();
    if over_q > 0 {
        warnings.push(format!(
            "{over_q} of {n} set-points need more than the tunnel's highest q of {:.1} psf (`max_q_psf`); \
             the highest needs {:.1} psf: use a larger model or a lower wind",
            units::pa_to_psf(max_q_pa),
            units::pa_to_psf(setpoints.iter().map(|p| p.q_pa).fold(0.0, f64::max))
        ));
    }
    if blockage > BLOCKAGE_WARN_FRAC {
        warnings.push(format!(
            "blockage ratio {:.2} % is above 1 %: correct C_D for blockage (Maskell estimate {:+.2} %)",
            100.0 * blockage,
            100.0 * (1.0 / mq - 1.0)
        ));
    }
    let below = setpoints.iter().filter(|p| p.below_min_q).count();
    if below > 0 {
        warnings.push(format!(
            "{below} of {n} set-points are below the tunnel's minimum q of {} psf; the reduction discards \
             them, so full-scale Re below {:.0} (wind {:.2} m/s) cannot be tested here",
            input.tunnel.min_q_psf,
            re_eff_at_min_q,
            wind_for_re_full(re_eff_at_min_q)
        ));
    }
    let over = setpoints.iter().filter(|p| p.over_range).count();
    if over > 0 {
        warnings.push(format!(
            "{over} set-points exceed the {} range of {range} N on {}",
            input.load_cell.name, AXIS_NAMES[DRAG_AXIS]
        ));
    }
    let coarse = setpoints.iter().filter(|p| p.resolution_limited).count();
    if coarse > 0 {
        warnings.push(format!(
            "{coarse} set-points have a resolution-limited u(C_D) above {:.0} %; q must be at least \
             {:.1} Pa ({:.3} psf) for the balance to resolve C_D to {:.0} %",
            100.0 * MAX_U_CD_REL,
            q_for_u,
            units::pa_to_psf(q_for_u),
            100.0 * MAX_U_CD_REL
        ));
    }

    Ok(Plan {
        atmosphere: input.atmosphere_name.clone(),
        full_scale_rho_kgm3: full.rho_kgm3,
        full_scale_mu_pas: full.mu_pas,
        body_diameter_m: big_d,
        wind_min_ms: input.wind_min_ms,
        wind_max_ms: input.wind_max_ms,
        re_full_min,
        re_full_max,
        tunnel: input.tunnel.name.clone(),
        turbulence_factor: tf,
        tunnel_rho_kgm3: tun.rho_kgm3,
        tunnel_mu_pas: tun.mu_pas,
        model_diameter_m: d,
        re_test_min,
        re_test_max,
        v_min_ms,
        v_max_ms,
        q_min_pa,
        q_max_pa,
        q_min_psf: units::pa_to_psf(q_min_pa),
        q_max_psf: units::pa_to_psf(q_max_pa),
        tunnel_min_q_psf: input.tunnel.min_q_psf,
        tunnel_min_q_pa: min_q_pa,
        v_at_min_q_ms,
        re_eff_at_min_q,
        wind_full_at_min_q_ms: wind_for_re_full(re_eff_at_min_q),
        reference_area_m2: s,
        section_area_m2: c,
        blockage_pct: 100.0 * blockage,
        blockage_warning: blockage > BLOCKAGE_WARN_FRAC,
        maskell_epsilon: MASKELL_EPSILON_3D,
        maskell_q_factor: mq,
        maskell_cd_effect_pct: 100.0 * (1.0 / mq - 1.0),
        cd_guess: input.cd_guess,
        load_cell: input.load_cell.clone(),
        drag_axis: "y".into(),
        drag_range_n: range,
        drag_resolution_n: resolution,
        u_drag_res_n: u_f,
        q_for_u_limit_pa: q_for_u,
        q_for_u_limit_psf: units::pa_to_psf(q_for_u),
        hold_s: input.hold_s,
        setpoints,
        warnings,
    })
}

/// Round to `decimals` places, keeping a small non-zero value non-zero.
fn round_to(x: f64, decimals: i32) -> f64 {
    let k = 10f64.powi(decimals);
    let r = (x * k).round() / k;
    if r == 0.0 { x } else { r }
}

impl Plan {
    /// The schedule that runs this plan, with the default wind-off and transition times.
    pub fn schedule(&self) -> Schedule {
        Schedule {
            wind_off_s: DEFAULT_WIND_OFF_S,
            transition_s: DEFAULT_TRANSITION_S,
            setpoints: self
                .setpoints
                .iter()
                .map(|p| Setpoint {
                    // Rounded for the run sheet: 1 mPa is far below any tunnel's resolution.
                    q_pa: round_to(p.q_pa, 3),
                    hold_s: self.hold_s,
                    q_psf: Some(round_to(p.q_psf, 4)),
                    v_ms: Some(round_to(p.v_ms, 3)),
                    re_test: Some(p.re_test.round()),
                    re_eff: Some(p.re_eff.round()),
                    below_min_q: Some(p.below_min_q),
                })
                .collect(),
        }
    }

    /// The plan as a readable report with a table of set-points.
    pub fn to_text(&self) -> String {
        let mut o = String::new();
        let w = &mut o;
        let _ = writeln!(
            w,
            "Full scale   {} m body in {}: rho {:.5} kg/m3, mu {:.4e} Pa s; wind {} to {} m/s",
            self.body_diameter_m,
            self.atmosphere,
            self.full_scale_rho_kgm3,
            self.full_scale_mu_pas,
            self.wind_min_ms,
            self.wind_max_ms
        );
        let _ = writeln!(w, "             Re_full {:.0} to {:.0}", self.re_full_min, self.re_full_max);
        let _ = writeln!(
            w,
            "Tunnel       {}, TF {}: Re_test = Re_full/TF = {:.0} to {:.0}",
            self.tunnel, self.turbulence_factor, self.re_test_min, self.re_test_max
        );
        let _ = writeln!(
            w,
            "             {} mm model in air of rho {:.4} kg/m3, mu {:.4e} Pa s",
            self.model_diameter_m * 1000.0,
            self.tunnel_rho_kgm3,
            self.tunnel_mu_pas
        );
        let _ = writeln!(
            w,
            "             v {:.2} to {:.2} m/s, q {:.2} to {:.1} Pa ({:.3} to {:.2} psf)",
            self.v_min_ms, self.v_max_ms, self.q_min_pa, self.q_max_pa, self.q_min_psf, self.q_max_psf
        );
        let _ = writeln!(
            w,
            "             minimum q {} psf ({:.2} Pa): v {:.2} m/s, Re_eff {:.0} = full-scale wind {:.2} m/s",
            self.tunnel_min_q_psf,
            self.tunnel_min_q_pa,
            self.v_at_min_q_ms,
            self.re_eff_at_min_q,
            self.wind_full_at_min_q_ms
        );
        let _ = writeln!(
            w,
            "Blockage     {:.3} % (S {:.4e} m2 / C {:.4} m2){}; Maskell (eps {}, CD {}): q x {:.5}, CD {:+.2} %",
            self.blockage_pct,
            self.reference_area_m2,
            self.section_area_m2,
            if self.blockage_warning { " ABOVE 1 %" } else { "" },
            self.maskell_epsilon,
            self.cd_guess,
            self.maskell_q_factor,
            self.maskell_cd_effect_pct
        );
        let _ = writeln!(
            w,
            "Load cell    {}: Fy range {} N, resolution {:.4} N, u(F) = sqrt(2) res/sqrt(12) = {:.4} N",
            self.load_cell.name, self.drag_range_n, self.drag_resolution_n, self.u_drag_res_n
        );
        let _ = writeln!(
            w,
            "             u(CD) <= {:.0} % needs q >= {:.1} Pa ({:.3} psf) at CD {}",
            100.0 * MAX_U_CD_REL,
            self.q_for_u_limit_pa,
            self.q_for_u_limit_psf,
            self.cd_guess
        );
        let _ = writeln!(w);
        let _ = writeln!(
            w,
            "{:>3} {:>8} {:>9} {:>7} {:>9} {:>9} {:>9} {:>8} {:>7} {:>8} {:>7}  flags",
            "#",
            "q_psf",
            "q_pa",
            "v_ms",
            "re_test",
            "re_eff",
            "wind_ms",
            "drag_n",
            "%range",
            "u_cd",
            "u_cd_%"
        );
        for p in &self.setpoints {
            let mut flags = Vec::new();
            if p.below_min_q {
                flags.push("below-min-q");
            }
            if p.over_range {
                flags.push("over-range");
            }
            if p.resolution_limited {
                flags.push("u>5%");
            }
            let _ = writeln!(
                w,
                "{:>3} {:>8.3} {:>9.2} {:>7.2} {:>9.0} {:>9.0} {:>9.2} {:>8.4} {:>7.2} {:>8.5} {:>7.2}  {}",
                p.index,
                p.q_psf,
                p.q_pa,
                p.v_ms,
                p.re_test,
                p.re_eff,
                p.wind_full_ms,
                p.drag_n,
                p.drag_pct_of_range,
                p.u_cd,
                p.u_cd_pct,
                flags.join(",")
            );
        }
        for warning in &self.warnings {
            let _ = writeln!(w, "\nwarning: {warning}");
        }
        o
    }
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
    wind_off_s: f64,
    transition_s: f64,
    setpoint: &'a [Setpoint],
}

/// The longest time a schedule holds anything, s (a day).
pub const MAX_SCHEDULE_S: f64 = 86_400.0;
/// The highest q a schedule may ask for, Pa (1 MPa: far beyond any subsonic tunnel).
pub const MAX_SCHEDULE_Q_PA: f64 = 1e6;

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
        Ok(Schedule { wind_off_s, transition_s, setpoints })
    }

    /// The schedule as `wtdaq-schedule/1` TOML text.
    pub fn to_toml_string(&self) -> String {
        let body = toml::to_string(&SerSchedule {
            format: SCHEDULE_FORMAT,
            wind_off_s: self.wind_off_s,
            transition_s: self.transition_s,
            setpoint: &self.setpoints,
        })
        .expect("a schedule of numbers and booleans serialises");
        format!(
            "# wtdaq set-point schedule. Each [[setpoint]] needs q_pa and hold_s;\n\
             # q_psf, v_ms, re_test, re_eff and below_min_q are informational.\n{body}"
        )
    }

    /// Total run time: wind off, each transition and hold, wind off again, s.
    pub fn duration_s(&self) -> f64 {
        2.0 * self.wind_off_s + self.setpoints.iter().map(|p| self.transition_s + p.hold_s).sum::<f64>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resolution_uncertainty_is_rectangular() {
        // δ/√12 per reading, √2 for the bias difference: δ/√6.
        assert!((resolution_u_force(1.0) - 1.0 / 6f64.sqrt()).abs() < 1e-15);
    }

    #[test]
    fn maskell_factor() {
        assert_eq!(maskell_q_factor(2.5, 0.5, 0.0), 1.0);
        assert!((maskell_q_factor(2.5, 0.5, 0.01) - 1.0125).abs() < 1e-15);
    }

    #[test]
    fn ranges_scale_resolution() {
        let lc = LoadCell::from_ranges("x".into(), [65.0, 65.0, 200.0, 5.0, 5.0, 5.0]).unwrap();
        assert!((lc.resolution_si[1] - 1.0 / 80.0).abs() < 1e-15);
        assert!((lc.resolution_si[5] - 1.0 / 1600.0).abs() < 1e-15);
        assert!(LoadCell::from_ranges("x".into(), [65.0, 0.0, 200.0, 5.0, 5.0, 5.0]).is_err());
    }
}
