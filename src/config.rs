//! Configuration: the tunnel, the model catalogue and a campaign's defaults.
//!
//! A tunnel file (`calibration/ncsu-subsonic.toml`) holds what the reduction
//! needs to know of the facility: test-section size, turbulence factor, the
//! minimum q, the stated accuracy of its channels and the plateau-detection
//! tolerances. The model catalogue (`calibration/models.toml`) maps the names
//! a run's `model` key uses to diameters. Both ship inside the binary too, so
//! a campaign folder with no configuration of its own still reduces; a
//! `campaign.toml` or a run's own keys override them.
//!
//! Keys carry their units (`section_height_in`, `min_q_psf`); the methods
//! here convert to SI once.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::units;

/// The built-in NCSU tunnel file, as shipped in `calibration/`.
pub const NCSU_TUNNEL_TOML: &str = include_str!("../calibration/ncsu-subsonic.toml");
/// The built-in model catalogue, as shipped in `calibration/`.
pub const MODELS_TOML: &str = include_str!("../calibration/models.toml");

/// An error reading a configuration file: names the file and what is wrong.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not valid TOML or a key is missing or of the wrong type.
    #[error("{path}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the key.
        message: String,
    },
}

/// What a path that exists but is not a regular file is, in words; `None`
/// for a regular file (or a symbolic link to one) or a path that does not
/// exist (opening it then says so).
pub fn special_file_kind(path: &std::path::Path) -> Option<&'static str> {
    let t = std::fs::metadata(path).ok()?.file_type();
    if t.is_file() {
        return None;
    }
    if t.is_dir() {
        return Some("a folder");
    }
    #[cfg(not(unix))]
    return Some("not a file");
    #[cfg(unix)]
    special_unix(t)
}

/// The Unix kinds of file that are not regular files.
#[cfg(unix)]
fn special_unix(t: std::fs::FileType) -> Option<&'static str> {
    use std::os::unix::fs::FileTypeExt;
    if t.is_fifo() {
        Some("a FIFO (named pipe)")
    } else if t.is_socket() {
        Some("a socket")
    } else if t.is_char_device() || t.is_block_device() {
        Some("a device")
    } else {
        Some("not a file")
    }
}

/// Refuse a FIFO, device, socket or folder before reading it (a FIFO would block).
pub(crate) fn check_regular(path: &Path) -> Result<(), ConfigError> {
    match special_file_kind(path) {
        Some(what) => Err(ConfigError::Invalid {
            path: path.to_owned(),
            message: format!("is {what}, not a regular file; refused rather than read"),
        }),
        None => Ok(()),
    }
}

/// A wind tunnel's description (a `calibration/*.toml` tunnel file).
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct TunnelConfig {
    /// Human-readable name.
    pub name: String,
    /// Test-section height, in.
    pub section_height_in: f64,
    /// Test-section width, in.
    pub section_width_in: f64,
    /// Test-section length, in.
    pub section_length_in: f64,
    /// Turbulence factor TF (thesis eq. 3.3).
    pub turbulence_factor: f64,
    /// Points below this q are discarded, psf.
    pub min_q_psf: f64,
    /// Tunnel axis along the free stream (`"y"` in docs/contracts.md §3).
    pub drag_axis: String,
    /// q transducer standard uncertainty, fraction of reading.
    pub q_u_frac: f64,
    /// q transducer standard uncertainty floor, Pa.
    pub q_u_pa: f64,
    /// Temperature standard uncertainty, K.
    pub t_u_k: f64,
    /// Density standard uncertainty, fraction of reading.
    pub rho_u_frac: f64,
    /// Load-cell resolution Fx, Fy, Fz, N (thesis Table 3.2).
    pub loadcell_resolution_n: [f64; 3],
    /// Load-cell resolution Tx, Ty, Tz, N·m.
    pub loadcell_resolution_nm: [f64; 3],
    /// Load-cell sensing range Fx, Fy, Fz, N.
    pub loadcell_range_n: [f64; 3],
    /// Load-cell sensing range Tx, Ty, Tz, N·m.
    pub loadcell_range_nm: [f64; 3],
    /// Plateau detection: the steadiness tolerance, as a fraction of |q|.
    pub steady_tol_frac: f64,
    /// Plateau detection: the steadiness tolerance's floor, Pa.
    pub steady_tol_pa: f64,
    /// Shortest hold that makes a point, s.
    pub min_hold_s: f64,
    /// Trimmed from each end of a hold, s.
    pub settle_s: f64,
    /// Below this q the wind is off, Pa.
    pub wind_off_q_pa: f64,
    /// The tunnel's highest q, psf [default [`DEFAULT_MAX_Q_PSF`]]. The
    /// reduction rejects tunnel samples beyond twice this as non-physical.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_q_psf: Option<f64>,
    /// The tunnel's transducers as wired to a DAQ device (`[transducers]`,
    /// optional): what a `daqmx:` tunnel address takes when it does not say.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub transducers: Option<Transducers>,
}

/// The constants of the tunnel's transducers (docs/contracts.md §10): q_pa =
/// `q_pa_per_v`·(V − `q_offset_v`), T_c = `t_offset_c` + `t_c_per_v`·V,
/// p_pa = `p_pa_per_v`·(V − `p_offset_v`); `t_c` and `p_pa` are fixed values
/// for a quantity with no channel. Every key is optional.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Transducers {
    /// q, Pa per volt.
    pub q_pa_per_v: Option<f64>,
    /// q's zero, V.
    pub q_offset_v: Option<f64>,
    /// Temperature, °C per volt.
    pub t_c_per_v: Option<f64>,
    /// Temperature at 0 V, °C.
    pub t_offset_c: Option<f64>,
    /// Static pressure, Pa per volt.
    pub p_pa_per_v: Option<f64>,
    /// Static pressure's zero, V.
    pub p_offset_v: Option<f64>,
    /// A fixed temperature, °C.
    pub t_c: Option<f64>,
    /// A fixed static pressure, Pa.
    pub p_pa: Option<f64>,
}

/// The highest q of a tunnel whose file does not say, psf: 100 psf (4.8 kPa,
/// about 90 m/s in sea-level air), generous for any low-speed tunnel.
pub const DEFAULT_MAX_Q_PSF: f64 = 100.0;

/// A number of a configuration or metadata key outside its physical range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("key `{key}` is {}, expected a number {} {} to {}{unit}", num(*.value), if *.lo_ok { "from" } else { "above" }, num(*.lo), num(*.hi))]
pub struct OutOfRange {
    /// The key.
    pub key: String,
    /// The value given.
    pub value: f64,
    /// The lowest value allowed (or the bound above which values are).
    pub lo: f64,
    /// Whether `lo` itself is allowed.
    pub lo_ok: bool,
    /// The highest value allowed.
    pub hi: f64,
    /// The unit, with its leading space (` Pa`), or empty.
    pub unit: String,
}

/// Check that `v` of `key` is finite and within `lo..=hi` (`lo` itself
/// allowed only if `lo_ok`), naming the key in the error.
pub(crate) fn check_range(
    key: &str,
    v: f64,
    lo: f64,
    lo_ok: bool,
    hi: f64,
    unit: &str,
) -> Result<(), OutOfRange> {
    let above = if lo_ok { v >= lo } else { v > lo };
    if v.is_finite() && above && v <= hi {
        return Ok(());
    }
    Err(OutOfRange { key: key.to_owned(), value: v, lo, lo_ok, hi, unit: unit.to_owned() })
}

/// A number as a person reads it: 1e308 rather than its 309 digits.
pub(crate) fn num(v: f64) -> String {
    let sci = v.is_finite() && v != 0.0 && !(1e-4..1e6).contains(&v.abs());
    let s = if sci { format!("{v:e}") } else { format!("{v}") };
    if s.len() <= 12 {
        return s;
    }
    // Four decimals, trailing zeros dropped: -26.850000000000023 is -26.85.
    let s = if sci { format!("{v:.4e}") } else { format!("{v:.4}") };
    let (mantissa, exp) = s.split_once('e').map_or((s.as_str(), None), |(m, e)| (m, Some(e)));
    let mantissa =
        if mantissa.contains('.') { mantissa.trim_end_matches('0').trim_end_matches('.') } else { mantissa };
    match exp {
        Some(e) => format!("{mantissa}e{e}"),
        None => mantissa.to_owned(),
    }
}

impl TunnelConfig {
    /// The steadiness tolerance on q at level `q_pa`, Pa: the larger of
    /// `steady_tol_frac` of |q| and `steady_tol_pa`. The reduction's plateau
    /// finder and the live console's schedule tracker both judge q by it.
    pub(crate) fn steady_tolerance(&self, q_pa: f64) -> f64 {
        (self.steady_tol_frac * q_pa.abs()).max(self.steady_tol_pa)
    }

    /// The NCSU subsonic tunnel of the thesis (built in).
    pub fn ncsu() -> TunnelConfig {
        Self::parse(NCSU_TUNNEL_TOML, Path::new("<built-in ncsu-subsonic.toml>"))
            .expect("built-in tunnel file parses")
    }

    /// Parse a tunnel file's text; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<TunnelConfig, ConfigError> {
        let cfg: TunnelConfig = toml::from_str(text)
            .map_err(|e| ConfigError::Invalid { path: path.to_owned(), message: e.to_string() })?;
        cfg.validate(path)?;
        Ok(cfg)
    }

    /// Read and parse a tunnel file.
    pub fn load(path: &Path) -> Result<TunnelConfig, ConfigError> {
        check_regular(path)?;
        let text = std::fs::read_to_string(path)
            .map_err(|source| ConfigError::Io { path: path.to_owned(), source })?;
        Self::parse(&text, path)
    }

    fn validate(&self, path: &Path) -> Result<(), ConfigError> {
        let bad = |message: String| ConfigError::Invalid { path: path.to_owned(), message };
        // Physical ranges, generous: the largest tunnel section is 80 x 120 ft
        // (1440 in); a turbulence factor is about 1 (1 to 2 in practice).
        let checks: [(&str, f64, f64, bool, f64, &str); 15] = [
            ("section_height_in", self.section_height_in, 0.0, false, 2000.0, " in"),
            ("section_width_in", self.section_width_in, 0.0, false, 2000.0, " in"),
            ("section_length_in", self.section_length_in, 0.0, false, 5000.0, " in"),
            ("turbulence_factor", self.turbulence_factor, 0.5, true, 10.0, ""),
            ("min_hold_s", self.min_hold_s, 0.0, false, 86_400.0, " s"),
            ("min_q_psf", self.min_q_psf, 0.0, true, 1000.0, " psf"),
            ("q_u_frac", self.q_u_frac, 0.0, true, 1.0, ""),
            ("q_u_pa", self.q_u_pa, 0.0, true, 10_000.0, " Pa"),
            ("t_u_k", self.t_u_k, 0.0, true, 100.0, " K"),
            ("rho_u_frac", self.rho_u_frac, 0.0, true, 1.0, ""),
            ("steady_tol_frac", self.steady_tol_frac, 0.0, true, 1.0, ""),
            ("steady_tol_pa", self.steady_tol_pa, 0.0, true, 10_000.0, " Pa"),
            ("settle_s", self.settle_s, 0.0, true, 86_400.0, " s"),
            ("wind_off_q_pa", self.wind_off_q_pa, 0.0, true, 10_000.0, " Pa"),
            ("max_q_psf", self.max_q_psf.unwrap_or(DEFAULT_MAX_Q_PSF), 0.0, false, 10_000.0, " psf"),
        ];
        for (key, v, lo, lo_ok, hi, unit) in checks {
            check_range(key, v, lo, lo_ok, hi, unit).map_err(|e| bad(e.to_string()))?;
        }
        if self.max_q_psf.unwrap_or(DEFAULT_MAX_Q_PSF) <= self.min_q_psf {
            return Err(bad(format!(
                "key `max_q_psf` ({}) must be above `min_q_psf` ({})",
                self.max_q_psf.unwrap_or(DEFAULT_MAX_Q_PSF),
                self.min_q_psf
            )));
        }
        for (key, v, unit) in [
            ("loadcell_resolution_n", self.loadcell_resolution_n, " N"),
            ("loadcell_resolution_nm", self.loadcell_resolution_nm, " N m"),
            ("loadcell_range_n", self.loadcell_range_n, " N"),
            ("loadcell_range_nm", self.loadcell_range_nm, " N m"),
        ] {
            if v.iter().any(|x| check_range(key, *x, 0.0, false, 1e6, unit).is_err()) {
                return Err(bad(format!(
                    "key `{key}` is [{}, {}, {}], expected three numbers above 0 to 1000000{unit}",
                    v[0], v[1], v[2]
                )));
            }
        }
        if self.drag_axis != "y" {
            return Err(bad(format!(
                "key `drag_axis` is `{}`; wtdaq follows docs/contracts.md §3, where the free stream is `y`",
                self.drag_axis
            )));
        }
        Ok(())
    }

    /// Test-section cross-section, m².
    pub fn section_area_m2(&self) -> f64 {
        units::in_to_m(self.section_height_in) * units::in_to_m(self.section_width_in)
    }

    /// Minimum q, Pa.
    pub fn min_q_pa(&self) -> f64 {
        units::psf_to_pa(self.min_q_psf)
    }

    /// The tunnel's highest q, Pa (`max_q_psf`, or [`DEFAULT_MAX_Q_PSF`]).
    pub fn max_q_pa(&self) -> f64 {
        units::psf_to_pa(self.max_q_psf.unwrap_or(DEFAULT_MAX_Q_PSF))
    }

    /// Load-cell resolution of the six channels, N and N·m.
    pub fn resolution6(&self) -> [f64; 6] {
        let (f, t) = (self.loadcell_resolution_n, self.loadcell_resolution_nm);
        [f[0], f[1], f[2], t[0], t[1], t[2]]
    }

    /// Load-cell range of the six channels, N and N·m.
    pub fn range6(&self) -> [f64; 6] {
        let (f, t) = (self.loadcell_range_n, self.loadcell_range_nm);
        [f[0], f[1], f[2], t[0], t[1], t[2]]
    }

    /// Standard uncertainty of a q reading, Pa.
    pub fn q_u_at(&self, q_pa: f64) -> f64 {
        (self.q_u_frac * q_pa.abs()).hypot(self.q_u_pa)
    }
}

/// One entry of the model catalogue.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSpec {
    /// What the model is.
    #[serde(default)]
    pub description: String,
    /// Reference diameter d, m.
    pub diameter_m: f64,
    /// Standard uncertainty of d, m.
    #[serde(default)]
    pub diameter_u_m: f64,
    /// Reference area S, m²; default π d²/4.
    #[serde(default)]
    pub reference_area_m2: Option<f64>,
}

/// The largest model diameter wtdaq accepts, m: no tunnel model is bigger.
pub const MAX_MODEL_DIAMETER_M: f64 = 10.0;
/// The largest reference area wtdaq accepts, m².
pub const MAX_MODEL_AREA_M2: f64 = 100.0;

/// The model catalogue: name → specification.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ModelCatalogue {
    /// The models, by the name a run's `model` key uses.
    pub models: BTreeMap<String, ModelSpec>,
}

impl ModelCatalogue {
    /// The catalogue shipped with wtdaq (built in).
    pub fn builtin() -> ModelCatalogue {
        Self::parse(MODELS_TOML, Path::new("<built-in models.toml>")).expect("built-in catalogue parses")
    }

    /// Parse a catalogue's text; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<ModelCatalogue, ConfigError> {
        let models: BTreeMap<String, ModelSpec> = toml::from_str(text)
            .map_err(|e| ConfigError::Invalid { path: path.to_owned(), message: e.to_string() })?;
        for (name, m) in &models {
            let bad = |message: String| ConfigError::Invalid {
                path: path.to_owned(),
                message: format!("model `{name}`: {message}"),
            };
            check_range("diameter_m", m.diameter_m, 0.0, false, MAX_MODEL_DIAMETER_M, " m")
                .map_err(|e| bad(e.to_string()))?;
            check_range("diameter_u_m", m.diameter_u_m, 0.0, true, m.diameter_m, " m (below the diameter)")
                .map_err(|e| bad(e.to_string()))?;
            if let Some(a) = m.reference_area_m2 {
                check_range("reference_area_m2", a, 0.0, false, MAX_MODEL_AREA_M2, " m2")
                    .map_err(|e| bad(e.to_string()))?;
            }
        }
        Ok(ModelCatalogue { models })
    }

    /// Read and parse a catalogue file.
    pub fn load(path: &Path) -> Result<ModelCatalogue, ConfigError> {
        check_regular(path)?;
        let text = std::fs::read_to_string(path)
            .map_err(|source| ConfigError::Io { path: path.to_owned(), source })?;
        Self::parse(&text, path)
    }

    /// Look a model up by name.
    pub fn get(&self, name: &str) -> Option<&ModelSpec> {
        self.models.get(name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_tunnel_is_the_thesis_tunnel() {
        let t = TunnelConfig::ncsu();
        assert_eq!(t.turbulence_factor, 1.2515);
        assert!((t.min_q_pa() - 57.456).abs() < 0.01);
        // 33 x 43 in = 0.9155 m².
        assert!((t.section_area_m2() - 0.915_48).abs() < 1e-4);
        assert_eq!(t.drag_axis, "y");
    }

    #[test]
    fn builtin_catalogue_has_every_thesis_model() {
        let c = ModelCatalogue::builtin();
        for m in ["sphere", "box-kite", "ted1", "ted2", "ted3", "sting"] {
            assert!(c.get(m).is_some(), "{m} missing");
        }
        assert_eq!(c.get("sphere").unwrap().diameter_m, 0.080);
    }

    #[test]
    fn tunnel_file_errors_name_the_key() {
        let bad = NCSU_TUNNEL_TOML.replace("turbulence_factor = 1.2515", "turbulence_factor = \"high\"");
        let e = TunnelConfig::parse(&bad, Path::new("t.toml")).unwrap_err().to_string();
        assert!(e.contains("t.toml") && e.contains("turbulence_factor"), "{e}");
        let missing = NCSU_TUNNEL_TOML.replace("min_q_psf = 1.2", "");
        let e = TunnelConfig::parse(&missing, Path::new("t.toml")).unwrap_err().to_string();
        assert!(e.contains("min_q_psf"), "{e}");
        let neg = NCSU_TUNNEL_TOML.replace("section_width_in = 43.0", "section_width_in = -4.0");
        let e = TunnelConfig::parse(&neg, Path::new("t.toml")).unwrap_err().to_string();
        assert!(e.contains("section_width_in"), "{e}");
        let axis = NCSU_TUNNEL_TOML.replace("drag_axis = \"y\"", "drag_axis = \"x\"");
        assert!(TunnelConfig::parse(&axis, Path::new("t.toml")).is_err());
    }

    #[test]
    fn catalogue_errors() {
        let e =
            ModelCatalogue::parse("[ball]\ndiameter_m = 0.0\n", Path::new("m.toml")).unwrap_err().to_string();
        assert!(e.contains("ball") && e.contains("diameter_m"), "{e}");
        assert!(ModelCatalogue::parse("[ball]\nradius = 1.0\n", Path::new("m.toml")).is_err());
    }
}
