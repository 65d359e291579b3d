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

mod loadcell;
mod schedule;
mod text;

pub use loadcell::LoadCell;
pub use schedule::{
    FullScaleBody, MAX_SCHEDULE_Q_PA, MAX_SCHEDULE_S, Schedule, ScheduleError, Setpoint, load_schedule,
};
pub(crate) use schedule::{at_setpoint, setpoints_without};

use serde::{Deserialize, Serialize};

use crate::air::{self, Atmosphere};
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
pub enum PlanError {
    /// A quantity that must be a positive number.
    #[error("{what} must be a positive number{unit}, found {}", crate::config::num(*.found))]
    NotPositive {
        /// The quantity (`the hold time`).
        what: &'static str,
        /// Its unit as the message reads (` of seconds`), or empty.
        unit: &'static str,
        /// The value given.
        found: f64,
    },
    /// A quantity beyond its physical bound.
    #[error("{what} must be at most {}{unit} ({why}), found {}", crate::config::num(*.max), crate::config::num(*.found))]
    TooLarge {
        /// The quantity.
        what: &'static str,
        /// Its unit, with a leading space (` m/s`), or empty.
        unit: &'static str,
        /// The bound.
        max: f64,
        /// Why the bound is there.
        why: &'static str,
        /// The value given.
        found: f64,
    },
    /// A wind range without `:`.
    #[error("wind range `{given}`: no `:` found (expected MIN:MAX in m/s, e.g. 2:30)")]
    WindRangeShape {
        /// The range as given.
        given: String,
    },
    /// A wind-range end that is not a number.
    #[error("wind range `{given}`: {which} `{value}` is not a number (expected MIN:MAX in m/s, e.g. 2:30)")]
    WindRangeNumber {
        /// The range as given.
        given: String,
        /// `MIN` or `MAX`.
        which: &'static str,
        /// The end as given (trimmed).
        value: String,
    },
    /// A wind range whose minimum is above its maximum.
    #[error("the minimum wind ({lo} m/s) is above the maximum ({hi} m/s)")]
    WindReversed {
        /// The minimum, m/s.
        lo: f64,
        /// The maximum, m/s.
        hi: f64,
    },
    /// A number of set-points outside 1 to 1000.
    #[error("the number of set-points must be 1 to 1000, found {0}")]
    PointCount(usize),
    /// A single wind speed with more than one set-point.
    #[error("the wind range {0}:{0} is a single speed; give MIN < MAX or ask for 1 set-point")]
    SingleSpeed(f64),
    /// A wind range with a single set-point.
    #[error("a wind range MIN < MAX needs at least 2 set-points")]
    TooFewPoints,
    /// A set-point that works out to a non-finite number.
    #[error(
        "set-point {index} works out to q = {} Pa, v = {} m/s: not a number a tunnel can be set to; check the wind range and the diameters",
        crate::config::num(*.q_pa),
        crate::config::num(*.v_ms)
    )]
    NotANumber {
        /// The set-point's number.
        index: usize,
        /// Its dynamic pressure, Pa.
        q_pa: f64,
        /// Its speed, m/s.
        v_ms: f64,
    },
    /// A model that blocks the whole test section.
    #[error("the model ({diameter_m} m across) does not fit in the test section ({area_m2:.3} m2)")]
    ModelTooBig {
        /// The model's diameter, m.
        diameter_m: f64,
        /// The test section's area, m².
        area_m2: f64,
    },
    /// A load-cell range that is not a positive number.
    #[error("{name}: the range of {axis} must be a positive number, found {found}")]
    LoadCellRange {
        /// The load cell.
        name: String,
        /// The axis (`Fx` … `Tz`).
        axis: &'static str,
        /// The range given, SI.
        found: f64,
    },
}

/// The planet whose near-surface air the full-size body is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Planet {
    /// Mars: CO2.
    Mars,
    /// Earth: air.
    Earth,
}

impl Planet {
    /// `mars` or `earth`, as `--atmosphere`, `--full-scale` and a schedule spell it.
    pub fn key(self) -> &'static str {
        match self {
            Planet::Mars => "mars",
            Planet::Earth => "earth",
        }
    }

    /// The planet a key names (`mars`, `earth`, any case).
    pub fn from_key(s: &str) -> Option<Planet> {
        match s.trim().to_ascii_lowercase().as_str() {
            "mars" => Some(Planet::Mars),
            "earth" => Some(Planet::Earth),
            _ => None,
        }
    }

    /// Its near-surface free stream, thesis Table 3.1.
    pub fn table_3_1(self) -> Atmosphere {
        match self {
            Planet::Mars => Atmosphere::MARS_TABLE_3_1,
            Planet::Earth => Atmosphere::EARTH_TABLE_3_1,
        }
    }
}

/// Everything a plan is computed from.
#[derive(Debug, Clone)]
pub struct PlanInput {
    /// The planet the full-size body is in (written to the schedule for the
    /// report's full-scale axis).
    pub planet: Planet,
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
            planet: Planet::Mars,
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
    /// The planet the full-size body is in (`mars` or `earth`).
    pub planet: Planet,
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
    /// Things the operator should know.
    pub warnings: Vec<PlanWarning>,
}

/// Which thing about a plan a [`PlanWarning`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanWarningKind {
    /// Set-points need more q than the tunnel gives (`max_q_psf`).
    OverMaxQ,
    /// The blockage ratio is above 1 %.
    Blockage,
    /// Set-points are below the tunnel's minimum q.
    BelowMinQ,
    /// Set-points exceed the load cell's drag range.
    OverRange,
    /// Set-points have a resolution-limited u(C_D) above the limit.
    ResolutionLimited,
}

/// Something the operator should know about a plan: its kind, and the
/// sentence (with the numbers) as [`Display`](std::fmt::Display).
/// Serialised as the sentence.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlanWarning {
    /// What it is about.
    pub kind: PlanWarningKind,
    /// The sentence.
    pub message: String,
}

impl std::fmt::Display for PlanWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl crate::warning::Warn for PlanWarning {
    fn kind(&self) -> &'static str {
        match self.kind {
            PlanWarningKind::OverMaxQ => "over-max-q",
            PlanWarningKind::Blockage => "blockage",
            PlanWarningKind::BelowMinQ => "below-min-q",
            PlanWarningKind::OverRange => "over-range",
            PlanWarningKind::ResolutionLimited => "resolution-limited",
        }
    }
}

impl Serialize for PlanWarning {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.message)
    }
}

fn positive(what: &'static str, unit: &'static str, v: f64) -> Result<(), PlanError> {
    if v.is_finite() && v > 0.0 { Ok(()) } else { Err(PlanError::NotPositive { what, unit, found: v }) }
}

/// Positive and at most `max` (a physical bound).
fn at_most(
    what: &'static str,
    unit: &'static str,
    v: f64,
    max: f64,
    why: &'static str,
) -> Result<(), PlanError> {
    positive(what, unit, v)?;
    if v > max {
        return Err(PlanError::TooLarge { what, unit, max, why, found: v });
    }
    Ok(())
}

/// The fastest full-scale wind a plan takes, m/s: beyond any wind on Earth or Mars.
pub const MAX_WIND_MS: f64 = 1000.0;
/// The largest full-scale body a plan takes, m.
pub const MAX_BODY_DIAMETER_M: f64 = 1000.0;

/// Parse a wind range `MIN:MAX` in m/s (both positive, MIN ≤ MAX).
pub fn parse_wind_range(s: &str) -> Result<(f64, f64), PlanError> {
    let (a, b) = s.split_once(':').ok_or_else(|| PlanError::WindRangeShape { given: s.to_owned() })?;
    let parse = |t: &str, which: &'static str| -> Result<f64, PlanError> {
        t.trim().parse::<f64>().map_err(|_| PlanError::WindRangeNumber {
            given: s.to_owned(),
            which,
            value: t.trim().to_owned(),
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
        return Err(PlanError::WindReversed { lo, hi });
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
    READINGS_PER_FORCE.sqrt() * units::resolution_u(resolution)
}

/// Maskell's blockage factor q_c/q = 1 + ε C_D S/C (Maskell 1963), with
/// `blockage` = S/C as a fraction. C_D corrected = C_D measured / factor.
pub fn maskell_q_factor(epsilon: f64, cd: f64, blockage: f64) -> f64 {
    1.0 + epsilon * cd * blockage
}

/// Check a plan's inputs: each must be a finite, positive number within its
/// physical bound, and the number of set-points must suit the wind range.
fn check_input(input: &PlanInput) -> Result<(), PlanError> {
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
        return Err(PlanError::PointCount(input.points));
    }
    if input.wind_min_ms == input.wind_max_ms && input.points != 1 {
        return Err(PlanError::SingleSpeed(input.wind_min_ms));
    }
    if input.wind_min_ms < input.wind_max_ms && input.points < 2 {
        return Err(PlanError::TooFewPoints);
    }
    Ok(())
}

/// The similarity maths of one plan: eq. 3.1 at full scale and in the
/// tunnel, and eq. 3.4 between them.
struct Similarity {
    /// Full-scale air.
    full: Atmosphere,
    /// Tunnel air.
    tun: Atmosphere,
    /// Turbulence factor TF.
    tf: f64,
    /// Model diameter, m.
    model_m: f64,
    /// Full-scale body diameter, m.
    body_m: f64,
}

impl Similarity {
    fn of(input: &PlanInput) -> Similarity {
        Similarity {
            full: input.full_scale_air,
            tun: input.tunnel_air,
            tf: input.tunnel.turbulence_factor,
            model_m: input.model_diameter_m,
            body_m: input.body_diameter_m,
        }
    }
    /// Eq. 3.1 at full scale.
    fn re_full(&self, wind_ms: f64) -> f64 {
        air::reynolds(self.full.rho_kgm3, wind_ms, self.body_m, self.full.mu_pas)
    }
    /// Eq. 3.1 inverted for the tunnel speed.
    fn v_for_re_test(&self, re: f64) -> f64 {
        re * self.tun.mu_pas / (self.tun.rho_kgm3 * self.model_m)
    }
    /// Eq. 3.1 in the tunnel.
    fn re_test_at(&self, v_ms: f64) -> f64 {
        air::reynolds(self.tun.rho_kgm3, v_ms, self.model_m, self.tun.mu_pas)
    }
    /// Eq. 3.1 inverted at full scale: the wind at which the body meets `re`.
    fn wind_for_re_full(&self, re: f64) -> f64 {
        re * self.full.mu_pas / (self.full.rho_kgm3 * self.body_m)
    }
}

/// The balance along the drag axis, and what it can resolve.
struct DragAxis {
    /// Range, N.
    range_n: f64,
    /// Resolution, N.
    resolution_n: f64,
    /// Resolution-limited u of one drag measurement, N.
    u_f_n: f64,
    /// Model reference area, m².
    area_m2: f64,
}

/// The `n` log-spaced set-points from `v_min_ms` to `v_max_ms`.
fn setpoints(
    input: &PlanInput,
    sim: &Similarity,
    axis: &DragAxis,
    v_min_ms: f64,
    v_max_ms: f64,
) -> Vec<PlannedSetpoint> {
    let n = input.points;
    let min_q_pa = input.tunnel.min_q_pa();
    (0..n)
        .map(|i| {
            let frac = if n == 1 { 0.0 } else { i as f64 / (n - 1) as f64 };
            let v = v_min_ms * (v_max_ms / v_min_ms).powf(frac);
            let q_pa = air::dynamic_pressure(sim.tun.rho_kgm3, v);
            let re_test = sim.re_test_at(v);
            let re_eff = air::effective_reynolds(re_test, sim.tf);
            let drag_n = input.cd_guess * q_pa * axis.area_m2;
            let u_cd = axis.u_f_n / (q_pa * axis.area_m2);
            let u_cd_pct = 100.0 * u_cd / input.cd_guess;
            PlannedSetpoint {
                index: i + 1,
                q_pa,
                q_psf: units::pa_to_psf(q_pa),
                v_ms: v,
                re_test,
                re_eff,
                wind_full_ms: sim.wind_for_re_full(re_eff),
                drag_n,
                drag_pct_of_range: 100.0 * drag_n / axis.range_n,
                u_cd,
                u_cd_pct,
                // A hair of tolerance so a set-point placed exactly at the minimum is not flagged.
                below_min_q: q_pa < min_q_pa * (1.0 - 1e-9),
                over_range: drag_n > axis.range_n,
                resolution_limited: u_cd_pct > 100.0 * MAX_U_CD_REL,
            }
        })
        .collect()
}

/// A set-point that is not a number, or a model that does not fit, is an error.
fn check_outcome(setpoints: &[PlannedSetpoint], blockage: f64, d_m: f64, c_m2: f64) -> Result<(), PlanError> {
    if let Some(p) = setpoints
        .iter()
        .find(|p| ![p.q_pa, p.v_ms, p.re_test, p.re_eff, p.drag_n, p.u_cd].iter().all(|x| x.is_finite()))
    {
        return Err(PlanError::NotANumber { index: p.index, q_pa: p.q_pa, v_ms: p.v_ms });
    }
    if blockage >= 1.0 {
        return Err(PlanError::ModelTooBig { diameter_m: d_m, area_m2: c_m2 });
    }
    Ok(())
}

/// What the operator should know about a plan.
fn warnings(input: &PlanInput, plan: &Plan) -> Vec<PlanWarning> {
    let n = input.points;
    let setpoints = &plan.setpoints;
    let blockage = plan.blockage_pct / 100.0;
    let mut warnings = Vec::new();
    let mut warn = |kind, message| warnings.push(PlanWarning { kind, message });
    let max_q_pa = input.tunnel.max_q_pa();
    let over_q = setpoints.iter().filter(|p| p.q_pa > max_q_pa).count();
    if over_q > 0 {
        warn(
            PlanWarningKind::OverMaxQ,
            format!(
                "{over_q} of {n} set-points need more than the tunnel's highest q of {:.1} psf (`max_q_psf`); \
             the highest needs {:.1} psf: use a larger model or a lower wind",
                units::pa_to_psf(max_q_pa),
                units::pa_to_psf(setpoints.iter().map(|p| p.q_pa).fold(0.0, f64::max))
            ),
        );
    }
    if blockage > BLOCKAGE_WARN_FRAC {
        warn(
            PlanWarningKind::Blockage,
            format!(
                "blockage ratio {:.2} % is above 1 %: correct C_D for blockage (Maskell estimate {:+.2} %)",
                100.0 * blockage,
                plan.maskell_cd_effect_pct
            ),
        );
    }
    let below = setpoints.iter().filter(|p| p.below_min_q).count();
    if below > 0 {
        warn(
            PlanWarningKind::BelowMinQ,
            format!(
                "{below} of {n} set-points are below the tunnel's minimum q of {} psf; the reduction discards \
             them, so full-scale Re below {:.0} (wind {:.2} m/s) cannot be tested here",
                input.tunnel.min_q_psf, plan.re_eff_at_min_q, plan.wind_full_at_min_q_ms
            ),
        );
    }
    let over = setpoints.iter().filter(|p| p.over_range).count();
    if over > 0 {
        warn(
            PlanWarningKind::OverRange,
            format!(
                "{over} set-points exceed the {} range of {} N on {}",
                input.load_cell.name, plan.drag_range_n, AXIS_NAMES[DRAG_AXIS]
            ),
        );
    }
    let coarse = setpoints.iter().filter(|p| p.resolution_limited).count();
    if coarse > 0 {
        warn(
            PlanWarningKind::ResolutionLimited,
            format!(
                "{coarse} set-points have a resolution-limited u(C_D) above {:.0} %; q must be at least \
             {:.1} Pa ({:.3} psf) for the balance to resolve C_D to {:.0} %",
                100.0 * MAX_U_CD_REL,
                plan.q_for_u_limit_pa,
                plan.q_for_u_limit_psf,
                100.0 * MAX_U_CD_REL
            ),
        );
    }
    warnings
}

/// Work out a plan (thesis §3.1.1–3.1.6). Errors name the bad input.
pub fn plan(input: &PlanInput) -> Result<Plan, PlanError> {
    check_input(input)?;
    let sim = Similarity::of(input);
    let (full, tun, tf) = (sim.full, sim.tun, sim.tf);

    // Eq. 3.1 at full scale, eq. 3.4 to the tunnel, eq. 3.1 inverted for v, eq. 3.5 for q.
    let (re_full_min, re_full_max) = (sim.re_full(input.wind_min_ms), sim.re_full(input.wind_max_ms));
    let (re_test_min, re_test_max) = (re_full_min / tf, re_full_max / tf);
    let (v_min_ms, v_max_ms) = (sim.v_for_re_test(re_test_min), sim.v_for_re_test(re_test_max));
    let q_min_pa = air::dynamic_pressure(tun.rho_kgm3, v_min_ms);
    let q_max_pa = air::dynamic_pressure(tun.rho_kgm3, v_max_ms);

    let min_q_pa = input.tunnel.min_q_pa();
    let v_at_min_q_ms = air::speed_from_q(min_q_pa, tun.rho_kgm3);
    let re_eff_at_min_q = air::effective_reynolds(sim.re_test_at(v_at_min_q_ms), tf);

    // Eq. 3.6 and Maskell.
    let s = air::disc_area(sim.model_m);
    let c = input.tunnel.section_area_m2();
    let blockage = air::blockage_ratio(s, c);
    let mq = maskell_q_factor(MASKELL_EPSILON_3D, input.cd_guess, blockage);

    // The balance along the drag axis.
    let axis = DragAxis {
        range_n: input.load_cell.range_si[DRAG_AXIS],
        resolution_n: input.load_cell.resolution_si[DRAG_AXIS],
        u_f_n: resolution_u_force(input.load_cell.resolution_si[DRAG_AXIS]),
        area_m2: s,
    };
    let q_for_u = axis.u_f_n / (MAX_U_CD_REL * input.cd_guess * s);

    let setpoints = setpoints(input, &sim, &axis, v_min_ms, v_max_ms);
    check_outcome(&setpoints, blockage, sim.model_m, c)?;

    let mut plan = Plan {
        atmosphere: input.atmosphere_name.clone(),
        planet: input.planet,
        full_scale_rho_kgm3: full.rho_kgm3,
        full_scale_mu_pas: full.mu_pas,
        body_diameter_m: sim.body_m,
        wind_min_ms: input.wind_min_ms,
        wind_max_ms: input.wind_max_ms,
        re_full_min,
        re_full_max,
        tunnel: input.tunnel.name.clone(),
        turbulence_factor: tf,
        tunnel_rho_kgm3: tun.rho_kgm3,
        tunnel_mu_pas: tun.mu_pas,
        model_diameter_m: sim.model_m,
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
        wind_full_at_min_q_ms: sim.wind_for_re_full(re_eff_at_min_q),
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
        drag_range_n: axis.range_n,
        drag_resolution_n: axis.resolution_n,
        u_drag_res_n: axis.u_f_n,
        q_for_u_limit_pa: q_for_u,
        q_for_u_limit_psf: units::pa_to_psf(q_for_u),
        hold_s: input.hold_s,
        setpoints,
        warnings: Vec::new(),
    };
    plan.warnings = warnings(input, &plan);
    Ok(plan)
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
            full_scale: Some(FullScaleBody { planet: self.planet, length_m: self.body_diameter_m }),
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
