//! ATI six-axis load-cell calibration files (`.cal`, docs/contracts.md §4).
//!
//! A DAQ-family ATI transducer puts out six strain-gauge voltages (and, on
//! some bridges, a seventh thermistor voltage). Its `.cal` file holds the
//! linear map from gauge volts to forces and torques. We read it the way ATI's
//! own DAQ F/T C library does (see `docs/calibration.md` for what we learnt
//! from that library and why each step is there):
//!
//! - **version 1.0**: each `Axis` row of `values` is divided by its `scale`
//!   (the "basic matrix"), then multiplied on the left by the tool transform
//!   of `BasicTransform` (a shift `Dx, Dy, Dz` of the point about which
//!   torques are taken and a rotation `Rx, Ry, Rz`);
//! - **version 1.1**: the six `UserAxis` rows are that product already.
//!
//! An optional user tool transform ([`ToolTransform`]) is applied on top, as
//! ATI's `SetToolTransform` does. The bias is taken in *gauge* space (the
//! gauge volts at wind-off are subtracted before the matrix), and when the
//! file carries `BiasSlope`/`GainSlope` and a thermistor voltage is present,
//! every gauge is temperature-compensated first, exactly as ATI's `TempComp`.
//!
//! The matrix is kept in the file's units ([`Calibration::matrix`]) and in
//! SI ([`Calibration::matrix_si`]); [`Calibration::apply`] hands out N and
//! N·m. A broken file (truncated XML, an axis missing, a non-number) is
//! refused with a [`CalError`] naming the file, the element and what was
//! expected.

use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Matrix6, Rotation3, Vector3, Vector6};

mod bias;
mod xml;

pub use bias::{BIAS_SECONDS, WindOffBias, bias_samples};

use xml::{Attrs, Found, Problem, Raw, RawAxis, read_raw};

use crate::units::{ForceUnit, LengthUnit, TorqueUnit};

/// The six axes in the order of every matrix row and F/T vector.
pub const AXES: [&str; 6] = ["Fx", "Fy", "Fz", "Tx", "Ty", "Tz"];

/// A calibration file could not be read or is not a valid ATI calibration.
#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct CalError {
    /// The file.
    pub path: PathBuf,
    /// What is wrong: the element, the attribute, what was expected.
    pub message: String,
}

/// A tool transform: the point torques are reported about is moved by
/// (`dx`, `dy`, `dz`) and the axes are rotated by `rx`, `ry`, `rz` (applied
/// as ATI's library does, see [`tool_transform_matrix`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct ToolTransform {
    /// Shift along x, m.
    pub dx_m: f64,
    /// Shift along y, m.
    pub dy_m: f64,
    /// Shift along z, m.
    pub dz_m: f64,
    /// Rotation about x, degrees.
    pub rx_deg: f64,
    /// Rotation about y, degrees.
    pub ry_deg: f64,
    /// Rotation about z, degrees.
    pub rz_deg: f64,
}

/// A tool transform that is not six finite numbers.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("tool transform: {0} (expected dx,dy,dz in m, rx,ry,rz in degrees)")]
pub struct BadToolTransform(pub ListError);

impl ToolTransform {
    /// Parse `dx,dy,dz,rx,ry,rz` (metres and degrees).
    pub fn parse(s: &str) -> Result<ToolTransform, BadToolTransform> {
        let [dx_m, dy_m, dz_m, rx_deg, ry_deg, rz_deg] = parse_array(s).map_err(BadToolTransform)?;
        Ok(ToolTransform { dx_m, dy_m, dz_m, rx_deg, ry_deg, rz_deg })
    }
}

/// Temperature-compensation coefficients (`BiasSlope`, `GainSlope`, `Thermistor`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TempComp {
    /// Gauge offset drift per thermistor volt.
    pub bias_slope: [f64; 6],
    /// Gauge gain drift per thermistor volt.
    pub gain_slope: [f64; 6],
    /// The thermistor voltage at calibration.
    pub thermistor_v: f64,
}

impl TempComp {
    /// ATI's compensated gauge: `(G + BS·(T − T₀)) / (1 − GS·(T − T₀))`.
    pub fn compensate(&self, gauges_v: &[f64; 6], thermistor_v: f64) -> [f64; 6] {
        let dt = thermistor_v - self.thermistor_v;
        let mut out = [0.0; 6];
        for i in 0..6 {
            out[i] = (gauges_v[i] + self.bias_slope[i] * dt) / (1.0 - self.gain_slope[i] * dt);
        }
        out
    }
}

/// The wind-off reading subtracted in gauge space.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Bias {
    /// Raw gauge volts at bias.
    pub gauges_v: [f64; 6],
    /// Thermistor volts at bias, if the bridge has one.
    pub thermistor_v: Option<f64>,
    /// The temperature-compensated bias gauges, when compensation applies.
    compensated: Option<[f64; 6]>,
}

impl Bias {
    /// No bias: zero volts, and a zero compensated bias (ATI's state after
    /// `ResetDefaults`, so an unbiased reading is still temperature-compensated).
    pub fn zero() -> Bias {
        Bias { gauges_v: [0.0; 6], thermistor_v: None, compensated: Some([0.0; 6]) }
    }
}

/// One ATI calibration, ready to convert gauge volts to forces and torques.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// The file it came from.
    pub path: PathBuf,
    /// `Serial`, e.g. `FT11712`.
    pub serial: String,
    /// `BodyStyle`, e.g. `Gamma`.
    pub body_style: String,
    /// `Family`, e.g. `DAQ`.
    pub family: String,
    /// `PartNumber` of the calibration, e.g. `SI-65-5`.
    pub part_number: String,
    /// `CalDate` as written.
    pub cal_date: String,
    /// `CalFileVersion`: `1.0` or `1.1`.
    pub version: String,
    /// `ForceUnits` of the file.
    pub force_unit: ForceUnit,
    /// `TorqueUnits` of the file.
    pub torque_unit: TorqueUnit,
    /// `DistUnits` of the file.
    pub dist_unit: LengthUnit,
    /// The built-in transform (1.0 files; identity if absent), file units.
    pub basic_transform: [f64; 6],
    /// Rated load per axis, file units.
    max: [f64; 6],
    /// Gauge volts to F/T, file units: `matrix[(axis, gauge)]`.
    matrix: Matrix6<f64>,
    /// Gauge volts to N and N·m.
    matrix_si: Matrix6<f64>,
    /// Temperature compensation, when the file has it.
    pub temp_comp: Option<TempComp>,
    /// The user tool transform applied, if any.
    pub tool_transform: Option<ToolTransform>,
}

/// ATI's rotation of the axes by the angles (x, then y, then z, as ATI's
/// `TTM`): the axes turn, so components transform by the transpose of the
/// active rotation, R = (R_x(θx)·R_y(θy)·R_z(θz))ᵀ.
pub fn tool_rotation(angles_rad: [f64; 3]) -> Rotation3<f64> {
    let about = |axis, a| Rotation3::from_axis_angle(&axis, a);
    let [x, y, z] = angles_rad;
    (about(Vector3::x_axis(), x) * about(Vector3::y_axis(), y) * about(Vector3::z_axis(), z)).inverse()
}

/// ATI's tool-transform matrix: with R the [`tool_rotation`] of the angles
/// and d the shift, `F' = R F` and `T' = R (T − d × F)`: torques are moved
/// to the new point, then rotated. In blocks,
/// `[[R, 0], [−R·[d]×, R]]`, with `[d]×` the cross-product matrix of d.
/// `d` is in torque-unit per force-unit (m for N and N·m).
pub fn tool_transform_matrix(d: [f64; 3], angles_rad: [f64; 3]) -> Matrix6<f64> {
    let r: Matrix3<f64> = tool_rotation(angles_rad).into_inner();
    let shift = -r * Vector3::from(d).cross_matrix();
    let mut m = Matrix6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
    m.fixed_view_mut::<3, 3>(3, 0).copy_from(&shift);
    m
}

/// Why a list of numbers was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ListError {
    /// The wrong number of items.
    #[error("expected {expected} numbers, found {found} in `{text}`")]
    Count {
        /// How many numbers the list must have.
        expected: usize,
        /// How many items it has.
        found: usize,
        /// The list as given (trimmed).
        text: String,
    },
    /// An item that is not a finite number.
    #[error("`{0}` is not a finite number")]
    NotNumber(String),
}

/// Parse a list of exactly `n` numbers separated by commas and/or white space.
pub fn parse_list(s: &str, n: usize) -> Result<Vec<f64>, ListError> {
    let v: Vec<&str> = s.split(|c: char| c == ',' || c.is_whitespace()).filter(|t| !t.is_empty()).collect();
    if v.len() != n {
        return Err(ListError::Count { expected: n, found: v.len(), text: s.trim().to_owned() });
    }
    v.iter()
        .map(|t| match t.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(ListError::NotNumber((*t).to_owned())),
        })
        .collect()
}

/// As [`parse_list`], for exactly `N` numbers, as an array.
pub fn parse_array<const N: usize>(s: &str) -> Result<[f64; N], ListError> {
    <[f64; N]>::try_from(parse_list(s, N)?).map_err(|v| ListError::Count {
        expected: N,
        found: v.len(),
        text: s.trim().to_owned(),
    })
}

/// The units a `.cal` file states: forces, torques, distances (of the
/// `BasicTransform`) and angles (as the factor to radians).
struct FileUnits {
    force: ForceUnit,
    torque: TorqueUnit,
    dist: LengthUnit,
    angle_to_rad: f64,
}

impl FileUnits {
    fn of(cal: &Attrs, has_basic: bool) -> Result<FileUnits, Problem> {
        let force: ForceUnit =
            cal.req("ForceUnits")?.parse().map_err(|e| format!("{}: `ForceUnits`: {e}", cal.what()))?;
        let torque: TorqueUnit =
            cal.req("TorqueUnits")?.parse().map_err(|e| format!("{}: `TorqueUnits`: {e}", cal.what()))?;
        let dist: LengthUnit = match cal.get("DistUnits") {
            Some(s) => s.parse().map_err(|e| format!("{}: `DistUnits`: {e}", cal.what()))?,
            None if has_basic => {
                return Err(Problem(format!(
                    "{}: attribute `DistUnits` is missing (the BasicTransform needs it)",
                    cal.what()
                )));
            }
            None => LengthUnit::M,
        };
        let angle_to_rad = match cal.get("AngleUnits").map(|s| s.trim().to_ascii_lowercase()) {
            None => std::f64::consts::PI / 180.0,
            Some(u) if matches!(u.as_str(), "deg" | "degree" | "degrees") => std::f64::consts::PI / 180.0,
            Some(u) if matches!(u.as_str(), "rad" | "radian" | "radians") => 1.0,
            Some(u) => {
                return Err(Problem(format!(
                    "{}: `AngleUnits` is `{u}`, expected degrees or radians",
                    cal.what()
                )));
            }
        };
        Ok(FileUnits { force, torque, dist, angle_to_rad })
    }
}

/// The six rows of `axes` (`elem` names them in errors) as a matrix, each
/// divided by its scale, and their rated loads.
fn axis_rows(axes: &[Option<RawAxis>; 6], elem: &str) -> Result<(Matrix6<f64>, [f64; 6]), Problem> {
    let mut m = Matrix6::zeros();
    let mut max = [0.0; 6];
    for i in 0..6 {
        let a = axes[i].as_ref().ok_or_else(|| {
            format!("<Calibration> has no <{elem} Name=\"{}\">: the {} axis is missing", AXES[i], AXES[i])
        })?;
        for j in 0..6 {
            m[(i, j)] = a.values[j] / a.scale;
        }
        max[i] = a.max;
    }
    Ok((m, max))
}

/// The working matrix of a `version` file and its rated loads: for 1.0 the
/// `BasicTransform` times the `Axis` rows over their scales, for 1.1 the
/// `UserAxis` rows.
fn working_matrix(
    version: &str,
    sensor: &Attrs,
    found: &Found,
    units: &FileUnits,
    basic_transform: &[f64; 6],
) -> Result<(Matrix6<f64>, [f64; 6]), Problem> {
    match version {
        "1.0" => {
            let (basic, max) = axis_rows(&found.axes, "Axis")?;
            // Distances in DistUnits become torque-unit per force-unit.
            let k = units.dist.to_si() * units.force.to_si() / units.torque.to_si();
            let [dx, dy, dz, rx, ry, rz] = *basic_transform;
            let a = units.angle_to_rad;
            let t = tool_transform_matrix([dx * k, dy * k, dz * k], [rx * a, ry * a, rz * a]);
            Ok((t * basic, max))
        }
        "1.1" => axis_rows(&found.user_axes, "UserAxis"),
        other => {
            Err(Problem(format!("{}: `CalFileVersion` is `{other}`, expected 1.0 or 1.1", sensor.what())))
        }
    }
}

/// The temperature compensation a file's `BiasSlope`, `GainSlope` and `Thermistor` give.
fn temp_comp_of(found: &Found) -> Result<Option<TempComp>, Problem> {
    Ok(match (found.bias_slope, found.gain_slope) {
        (None, None) => None,
        (bs, gs) => Some(TempComp {
            bias_slope: bs.unwrap_or([0.0; 6]),
            gain_slope: gs.unwrap_or([0.0; 6]),
            thermistor_v: found.thermistor.ok_or(
                "<Calibration> has BiasSlope/GainSlope but no <Thermistor value=…>: temperature compensation needs it",
            )?,
        }),
    })
}

impl Calibration {
    /// Read and check a `.cal` file.
    pub fn load(path: impl AsRef<Path>) -> Result<Calibration, CalError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path)
            .map_err(|e| CalError { path: path.to_owned(), message: format!("cannot read: {e}") })?;
        let text = String::from_utf8(bytes)
            .map_err(|e| CalError { path: path.to_owned(), message: format!("not UTF-8 text: {e}") })?;
        Calibration::parse(&text, path)
    }

    /// Interpret the text of a `.cal` file; `path` names it in errors.
    pub fn parse(text: &str, path: impl AsRef<Path>) -> Result<Calibration, CalError> {
        let path = path.as_ref();
        Calibration::parse_inner(text, path)
            .map_err(|Problem(message)| CalError { path: path.to_owned(), message })
    }

    fn parse_inner(text: &str, path: &Path) -> Result<Calibration, Problem> {
        let Raw { sensor, calibration: cal, found } = read_raw(text)?;
        let version = sensor.get("CalFileVersion").unwrap_or("1.0").trim().to_owned();
        let gauges = sensor.get("NumGages").unwrap_or("6").trim();
        if gauges != "6" {
            return Err(Problem(format!(
                "{}: `NumGages` is `{gauges}`; only six-gauge transducers are supported",
                sensor.what()
            )));
        }
        let units = FileUnits::of(&cal, found.basic.is_some())?;
        let mut basic_transform = [0.0; 6];
        if let Some(b) = &found.basic {
            for (i, k) in ["Dx", "Dy", "Dz", "Rx", "Ry", "Rz"].iter().enumerate() {
                basic_transform[i] = b.num(k, Some(0.0))?;
            }
        }
        let (matrix, max) = working_matrix(&version, &sensor, &found, &units, &basic_transform)?;
        for (i, m) in max.iter().enumerate() {
            if *m <= 0.0 {
                return Err(Problem(format!(
                    "axis {}: `max` is {m}, expected a positive rated load",
                    AXES[i]
                )));
            }
        }
        let temp_comp = temp_comp_of(&found)?;
        let mut c = Calibration {
            path: path.to_owned(),
            serial: sensor.get("Serial").unwrap_or("").to_owned(),
            body_style: sensor.get("BodyStyle").unwrap_or("").to_owned(),
            family: sensor.get("Family").unwrap_or("").to_owned(),
            part_number: cal.get("PartNumber").unwrap_or("").to_owned(),
            cal_date: cal.get("CalDate").unwrap_or("").to_owned(),
            version,
            force_unit: units.force,
            torque_unit: units.torque,
            dist_unit: units.dist,
            basic_transform,
            max,
            matrix,
            matrix_si: Matrix6::zeros(),
            temp_comp,
            tool_transform: None,
        };
        c.matrix_si = c.to_si_matrix(&c.matrix);
        Ok(c)
    }

    fn to_si_matrix(&self, m: &Matrix6<f64>) -> Matrix6<f64> {
        let mut out = *m;
        for i in 0..6 {
            let k = if i < 3 { self.force_unit.to_si() } else { self.torque_unit.to_si() };
            out.row_mut(i).scale_mut(k);
        }
        out
    }

    /// This calibration with a user tool transform applied on top of the
    /// file's (ATI `SetToolTransform`); distances in m, angles in degrees.
    pub fn with_tool_transform(&self, t: ToolTransform) -> Calibration {
        // In SI the shift is in metres; the matrix in file units needs it in
        // torque-unit per force-unit.
        let d_file = |d_m: f64| d_m * self.force_unit.to_si() / self.torque_unit.to_si();
        let r = std::f64::consts::PI / 180.0;
        let ttm = tool_transform_matrix(
            [d_file(t.dx_m), d_file(t.dy_m), d_file(t.dz_m)],
            [t.rx_deg * r, t.ry_deg * r, t.rz_deg * r],
        );
        let mut c = self.clone();
        c.matrix = ttm * self.matrix;
        c.matrix_si = c.to_si_matrix(&c.matrix);
        c.tool_transform = Some(t);
        c
    }

    /// Gauge volts to F/T in the file's units (`matrix()[(axis, gauge)]`).
    pub fn matrix(&self) -> &Matrix6<f64> {
        &self.matrix
    }

    /// Gauge volts to N and N·m (`matrix_si()[(axis, gauge)]`).
    pub fn matrix_si(&self) -> &Matrix6<f64> {
        &self.matrix_si
    }

    /// Rated loads in the file's units.
    pub fn max(&self) -> [f64; 6] {
        self.max
    }

    /// Rated loads in N and N·m.
    pub fn max_si(&self) -> [f64; 6] {
        let mut m = self.max;
        for (i, v) in m.iter_mut().enumerate() {
            *v *= if i < 3 { self.force_unit.to_si() } else { self.torque_unit.to_si() };
        }
        m
    }

    /// A bias from a wind-off reading (ATI `Bias`): the raw gauges, and their
    /// temperature-compensated values when the file and the reading allow it.
    pub fn bias_from(&self, gauges_v: [f64; 6], thermistor_v: Option<f64>) -> Bias {
        let compensated = match (&self.temp_comp, thermistor_v) {
            (Some(tc), Some(t)) => Some(tc.compensate(&gauges_v, t)),
            _ => None,
        };
        Bias { gauges_v, thermistor_v, compensated }
    }

    /// Gauge volts to N and N·m with a bias (ATI `ConvertToFT`): with
    /// temperature compensation when the file has slopes and both the
    /// reading and the bias carry a thermistor voltage, else the plain
    /// difference `G − B`, then the matrix.
    pub fn convert(&self, gauges_v: &[f64; 6], thermistor_v: Option<f64>, bias: &Bias) -> [f64; 6] {
        let d = match (&self.temp_comp, thermistor_v, &bias.compensated) {
            (Some(tc), Some(t), Some(b)) => {
                let g = tc.compensate(gauges_v, t);
                std::array::from_fn(|i| g[i] - b[i])
            }
            _ => std::array::from_fn(|i| gauges_v[i] - bias.gauges_v[i]),
        };
        (self.matrix_si * Vector6::from(d)).into()
    }

    /// Gauge volts minus a bias in volts, to N and N·m (no temperature compensation).
    pub fn apply(&self, gauges_v: &[f64; 6], bias_v: &[f64; 6]) -> [f64; 6] {
        let d: [f64; 6] = std::array::from_fn(|i| gauges_v[i] - bias_v[i]);
        (self.matrix_si * Vector6::from(d)).into()
    }

    /// Per axis, whether |F| has reached the rated load (`max`).
    pub fn saturated(&self, ft_si: &[f64; 6]) -> [bool; 6] {
        let max = self.max_si();
        std::array::from_fn(|i| ft_si[i].abs() >= max[i])
    }

    /// N and N·m to the file's units.
    pub fn to_file_units(&self, ft_si: &[f64; 6]) -> [f64; 6] {
        to_units(ft_si, self.force_unit, self.torque_unit)
    }
}

/// N and N·m to any force and torque units.
pub fn to_units(ft_si: &[f64; 6], f: ForceUnit, t: TorqueUnit) -> [f64; 6] {
    std::array::from_fn(|i| ft_si[i] / if i < 3 { f.to_si() } else { t.to_si() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tool_transform_moves_torque_point() {
        // A 10 N force along x at the origin; moving the torque point up by
        // 0.1 m gives T = −d × F = −(0,0,0.1) × (10,0,0) = (0,−1,0).
        let m = tool_transform_matrix([0.0, 0.0, 0.1], [0.0; 3]);
        let out = m * Vector6::new(10.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let want = [10.0, 0.0, 0.0, 0.0, -1.0, 0.0];
        for i in 0..6 {
            assert!((out[i] - want[i]).abs() < 1e-12, "{out:?}");
        }
    }

    #[test]
    fn rotation_about_z_is_a_rotation() {
        let m = tool_transform_matrix([0.0; 3], [0.0, 0.0, std::f64::consts::FRAC_PI_2]);
        // ATI's R for Rz: [[cz, sz, 0], [-sz, cz, 0], [0,0,1]] (axes rotated by +Rz).
        let out = m * Vector6::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        assert!((out[0]).abs() < 1e-12 && (out[1] + 1.0).abs() < 1e-12 && (out[5] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn rotation_is_atis_written_out_matrix() {
        // ATI's TTM rotation written out by hand for angles x, y, z.
        let (x, y, z) = (0.3f64, -0.7f64, 1.1f64);
        let (sx, cx) = x.sin_cos();
        let (sy, cy) = y.sin_cos();
        let (sz, cz) = z.sin_cos();
        let want = [
            [cy * cz, sx * sy * cz + cx * sz, sx * sz - cx * sy * cz],
            [-cy * sz, -sx * sy * sz + cx * cz, sx * cz + cx * sy * sz],
            [sy, -sx * cy, cx * cy],
        ];
        let m = tool_transform_matrix([0.01, -0.02, 0.03], [x, y, z]);
        for i in 0..3 {
            for j in 0..3 {
                assert!((m[(i, j)] - want[i][j]).abs() < 1e-15, "R({i},{j})");
                assert!((m[(3 + i, 3 + j)] - want[i][j]).abs() < 1e-15, "R({i},{j}) of the torques");
                assert_eq!(m[(i, 3 + j)], 0.0, "forces do not depend on torques");
            }
        }
        // T' = R (T − d × F) for F = (1, 2, 3), T = 0, by hand.
        let (d, f) = ([0.01, -0.02, 0.03], [1.0, 2.0, 3.0]);
        let dxf = [d[1] * f[2] - d[2] * f[1], d[2] * f[0] - d[0] * f[2], d[0] * f[1] - d[1] * f[0]];
        let out = m * Vector6::new(f[0], f[1], f[2], 0.0, 0.0, 0.0);
        for i in 0..3 {
            let t: f64 = (0..3).map(|k| -want[i][k] * dxf[k]).sum();
            assert!((out[3 + i] - t).abs() < 1e-15, "T{i}: {} vs {t}", out[3 + i]);
        }
    }

    #[test]
    fn parse_list_rejects_bad_counts_and_words() {
        assert_eq!(parse_list("1, 2,3 4\t5 6", 6).unwrap(), vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert!(parse_list("1,2,3", 6).unwrap_err().to_string().contains("expected 6"));
        assert!(parse_list("1,2,3,4,5,x", 6).unwrap_err().to_string().contains("`x`"));
        assert!(parse_list("1,2,3,4,5,NaN", 6).is_err());
        assert_eq!(parse_array::<3>(" 1,2 -3.5 ").unwrap(), [1.0, 2.0, -3.5]);
        assert!(parse_array::<3>("1,2").unwrap_err().to_string().contains("expected 3 numbers, found 2"));
        let t = ToolTransform::parse("0.1, 0, -0.2, 90, 0, 45").unwrap();
        assert_eq!((t.dx_m, t.dz_m, t.rx_deg, t.rz_deg), (0.1, -0.2, 90.0, 45.0));
        let e = ToolTransform::parse("1,2,3,4,5").unwrap_err().to_string();
        assert!(e.contains("expected 6 numbers, found 5") && e.contains("dx,dy,dz in m"), "{e}");
    }

    /// A `.cal` whose first `<Calibration>` is preceded by `n` empty elements, one a line.
    fn padded_cal(n: usize, tail: &str) -> String {
        let mut s = String::from("<FTSensor Serial=\"P\" NumGages=\"6\" CalFileVersion=\"1.1\">\n");
        for _ in 0..n {
            s.push_str("<x/>\n");
        }
        s.push_str("<Calibration ForceUnits=\"N\" TorqueUnits=\"N-m\">\n");
        for (i, a) in AXES.iter().enumerate() {
            let v: Vec<&str> = (0..6).map(|j| if i == j { "1" } else { "0" }).collect();
            s.push_str(&format!("<UserAxis Name=\"{a}\" values=\"{}\" max=\"10\"/>\n", v.join(" ")));
        }
        s.push_str(tail);
        s.push_str("</Calibration></FTSensor>\n");
        s
    }

    #[test]
    fn parsing_is_linear_in_the_file_and_still_names_the_line() {
        // 200,000 empty elements, 1 MB: 88 s when every element's line was
        // counted from the top of the file; linear, it is milliseconds.
        let text = padded_cal(200_000, "");
        assert!(text.len() > 1_000_000);
        let t = std::time::Instant::now();
        Calibration::parse(&text, "big.cal").unwrap();
        let took = t.elapsed();
        assert!(took < std::time::Duration::from_secs(5), "1 MB .cal took {took:?}");
        // The line numbers are still right after the counter has run far ahead.
        let e = Calibration::parse(&padded_cal(200_000, "<BiasSlope values=\"1 2\"/>\n"), "big.cal")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 200009: <BiasSlope>"), "{e}");
    }
}
