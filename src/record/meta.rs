//! `run.toml`: what a run is (docs/contracts.md §1).
//!
//! Read key by key rather than through a derive so that an error says which
//! key is missing or of the wrong type, in which file, and what it should be.
//! A campaign's `campaign.toml` supplies defaults for any key; the run's own
//! value wins. Keys wtdaq does not know (the recorder's URIs, the bias it
//! used, a lab's own bookkeeping) are kept in [`RunMeta::extra`] and written
//! back untouched.

use std::path::{Path, PathBuf};

use toml::{Table, Value};

use super::{RecordError, RunId};

/// The format string of this version of the run format.
pub const FORMAT: &str = "wtdaq-run/1";

/// Whether the model was on the sting or the sting ran alone.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RunKind {
    /// Model on the sting.
    Model,
    /// Sting alone (the tare).
    Tare,
}

impl RunKind {
    /// The `kind` string.
    pub fn as_str(self) -> &'static str {
        match self {
            RunKind::Model => "model",
            RunKind::Tare => "tare",
        }
    }
}

/// The contents of a `run.toml`.
#[derive(Debug, Clone, PartialEq)]
pub struct RunMeta {
    /// Run identifier, equal to the folder name.
    pub run_id: RunId,
    /// Model or tare.
    pub kind: RunKind,
    /// Model name (a catalogue entry).
    pub model: String,
    /// Reference diameter d, m (required for model runs unless the catalogue has it).
    pub diameter_m: Option<f64>,
    /// Reference area S, m²; default π d²/4.
    pub reference_area_m2: Option<f64>,
    /// Mounting angle α, degrees.
    pub alpha_deg: f64,
    /// Mounting angle β, degrees.
    pub beta_deg: f64,
    /// run_id of the sting-alone run at the same α, β.
    pub tare_run: Option<String>,
    /// Nominal load-cell rate, Hz.
    pub loadcell_rate_hz: f64,
    /// Nominal tunnel rate, Hz.
    pub tunnel_rate_hz: f64,
    /// RFC 3339 time of the first sample.
    pub started_at: String,
    /// Tunnel configuration path, relative to the campaign folder.
    pub tunnel: Option<String>,
    /// Load-cell calibration file used.
    pub calibration: Option<String>,
    /// Free text (never trusted as HTML).
    pub notes: Option<String>,
    /// Every other key, kept as written.
    pub extra: Table,
}

const KNOWN: [&str; 15] = [
    "format",
    "run_id",
    "kind",
    "model",
    "diameter_m",
    "reference_area_m2",
    "alpha_deg",
    "beta_deg",
    "tare_run",
    "loadcell_rate_hz",
    "tunnel_rate_hz",
    "started_at",
    "tunnel",
    "calibration",
    "notes",
];

/// Keys of `campaign.toml` that are about the campaign, not defaults for runs.
const CAMPAIGN_ONLY: [&str; 2] = ["models", "description"];

struct Keys<'a> {
    table: &'a Table,
    path: &'a Path,
}

impl Keys<'_> {
    fn err(&self, message: String) -> RecordError {
        RecordError::Meta { path: self.path.to_owned(), message }
    }
    fn missing(&self, key: &str, what: &str) -> RecordError {
        self.err(format!("key `{key}` is missing (expected {what})"))
    }
    fn wrong(&self, key: &str, what: &str, v: &Value) -> RecordError {
        self.err(format!("key `{key}` is a {} (`{v}`), expected {what}", v.type_str()))
    }
    fn opt_str(&self, key: &str) -> Result<Option<String>, RecordError> {
        match self.table.get(key) {
            None => Ok(None),
            Some(Value::String(s)) => Ok(Some(s.clone())),
            Some(v) => Err(self.wrong(key, "a string", v)),
        }
    }
    fn str(&self, key: &str) -> Result<String, RecordError> {
        self.opt_str(key)?.ok_or_else(|| self.missing(key, "a string"))
    }
    fn opt_f64(&self, key: &str, what: &str) -> Result<Option<f64>, RecordError> {
        let x = match self.table.get(key) {
            None => return Ok(None),
            Some(Value::Float(f)) => *f,
            Some(Value::Integer(i)) => *i as f64,
            Some(v) => return Err(self.wrong(key, what, v)),
        };
        if !x.is_finite() {
            return Err(self.err(format!("key `{key}` is {x}, expected {what}")));
        }
        Ok(Some(x))
    }
    fn f64(&self, key: &str, what: &str) -> Result<f64, RecordError> {
        self.opt_f64(key, what)?.ok_or_else(|| self.missing(key, what))
    }
    /// An optional number within `range`.
    fn opt_f64_in(&self, key: &str, what: &str, range: Range) -> Result<Option<f64>, RecordError> {
        let v = self.opt_f64(key, what)?;
        if let Some(x) = v {
            self.check(key, x, range)?;
        }
        Ok(v)
    }
    /// A required number within `range`.
    fn f64_in(&self, key: &str, what: &str, range: Range) -> Result<f64, RecordError> {
        let x = self.f64(key, what)?;
        self.check(key, x, range)?;
        Ok(x)
    }
    fn check(&self, key: &str, x: f64, r: Range) -> Result<(), RecordError> {
        crate::config::check_range(key, x, r.lo, r.lo_ok, r.hi, r.unit).map_err(|e| self.err(e.to_string()))
    }
}

/// The physical range of a numeric key: `lo` (itself allowed if `lo_ok`) to `hi`, in `unit`.
#[derive(Clone, Copy)]
struct Range {
    lo: f64,
    lo_ok: bool,
    hi: f64,
    unit: &'static str,
}

const DIAMETER_M: Range =
    Range { lo: 0.0, lo_ok: false, hi: crate::config::MAX_MODEL_DIAMETER_M, unit: " m" };
const AREA_M2: Range = Range { lo: 0.0, lo_ok: false, hi: crate::config::MAX_MODEL_AREA_M2, unit: " m2" };
const ANGLE_DEG: Range = Range { lo: -360.0, lo_ok: true, hi: 360.0, unit: " degrees" };
const RATE_HZ: Range = Range { lo: 0.0, lo_ok: false, hi: 1e7, unit: " Hz" };

impl RunMeta {
    /// Read `run.toml` from a run folder, with `campaign.toml` defaults if the
    /// run's parent folder has one.
    pub fn load(run_dir: &Path) -> Result<RunMeta, RecordError> {
        let path = run_dir.join(super::RUN_TOML);
        let mut table = read_table(&path)?;
        if let Some(parent) = run_dir.parent() {
            let cpath = parent.join(super::CAMPAIGN_TOML);
            if cpath.is_file() {
                let defaults = read_table(&cpath)?;
                for (k, v) in defaults {
                    if !CAMPAIGN_ONLY.contains(&k.as_str()) && !v.is_table() {
                        table.entry(k).or_insert(v);
                    }
                }
            }
        }
        let meta = Self::from_table(&table, &path)?;
        let folder = run_dir.file_name().map(|s| s.to_string_lossy().into_owned());
        if let Some(folder) = folder
            && folder != meta.run_id
        {
            return Err(RecordError::Meta {
                path,
                message: format!(
                    "key `run_id` is `{}` but the run's folder is `{folder}`; they must be equal",
                    meta.run_id
                ),
            });
        }
        Ok(meta)
    }

    /// Interpret a parsed `run.toml` table; `path` names it in errors.
    pub fn from_table(table: &Table, path: &Path) -> Result<RunMeta, RecordError> {
        let k = Keys { table, path };
        let format = k.str("format")?;
        if format != FORMAT {
            return Err(k.err(format!("key `format` is `{format}`, expected `{FORMAT}`")));
        }
        let run_id = k.str("run_id")?;
        let run_id = RunId::parse(&run_id)
            .map_err(|e| k.err(format!("key `run_id` is `{run_id}`, expected {}", e.expected())))?;
        let kind = match k.str("kind")?.as_str() {
            "model" => RunKind::Model,
            "tare" => RunKind::Tare,
            other => return Err(k.err(format!("key `kind` is `{other}`, expected `model` or `tare`"))),
        };
        let model = k.str("model")?;
        // Physical ranges: no model is over 10 m across, no angle beyond a
        // full turn, no instrument streams at 10 MHz.
        let diameter_m = k.opt_f64_in("diameter_m", "a float (metres)", DIAMETER_M)?;
        let reference_area_m2 = k.opt_f64_in("reference_area_m2", "a float (m²)", AREA_M2)?;
        let alpha_deg = k.f64_in("alpha_deg", "a float (degrees)", ANGLE_DEG)?;
        let beta_deg = k.f64_in("beta_deg", "a float (degrees)", ANGLE_DEG)?;
        let loadcell_rate_hz = k.f64_in("loadcell_rate_hz", "a float (Hz)", RATE_HZ)?;
        let tunnel_rate_hz = k.f64_in("tunnel_rate_hz", "a float (Hz)", RATE_HZ)?;
        let started_at = k.str("started_at")?;
        if humantime::parse_rfc3339_weak(&started_at).is_err() {
            return Err(k.err(format!(
                "key `started_at` is `{started_at}`, expected an RFC 3339 time such as 2019-03-14T10:02:00Z"
            )));
        }
        let extra = table
            .iter()
            .filter(|(key, _)| !KNOWN.contains(&key.as_str()))
            .map(|(key, v)| (key.clone(), v.clone()))
            .collect();
        Ok(RunMeta {
            run_id,
            kind,
            model,
            diameter_m,
            reference_area_m2,
            alpha_deg,
            beta_deg,
            tare_run: k.opt_str("tare_run")?,
            loadcell_rate_hz,
            tunnel_rate_hz,
            started_at,
            tunnel: k.opt_str("tunnel")?,
            calibration: k.opt_str("calibration")?,
            notes: k.opt_str("notes")?,
            extra,
        })
    }

    /// The table this meta writes as `run.toml`.
    pub fn to_table(&self) -> Table {
        let mut t = Table::new();
        let s = |v: &str| Value::String(v.to_owned());
        t.insert("format".into(), s(FORMAT));
        t.insert("run_id".into(), s(&self.run_id));
        t.insert("kind".into(), s(self.kind.as_str()));
        t.insert("model".into(), s(&self.model));
        if let Some(d) = self.diameter_m {
            t.insert("diameter_m".into(), Value::Float(d));
        }
        if let Some(a) = self.reference_area_m2 {
            t.insert("reference_area_m2".into(), Value::Float(a));
        }
        t.insert("alpha_deg".into(), Value::Float(self.alpha_deg));
        t.insert("beta_deg".into(), Value::Float(self.beta_deg));
        if let Some(r) = &self.tare_run {
            t.insert("tare_run".into(), s(r));
        }
        t.insert("loadcell_rate_hz".into(), Value::Float(self.loadcell_rate_hz));
        t.insert("tunnel_rate_hz".into(), Value::Float(self.tunnel_rate_hz));
        t.insert("started_at".into(), s(&self.started_at));
        for (key, v) in [("tunnel", &self.tunnel), ("calibration", &self.calibration), ("notes", &self.notes)]
        {
            if let Some(v) = v {
                t.insert(key.into(), s(v));
            }
        }
        for (key, v) in &self.extra {
            t.insert(key.clone(), v.clone());
        }
        t
    }

    /// The `run.toml` text of this meta. The TOML writer refuses nothing a
    /// parsed table holds; its error is passed on rather than assumed away.
    pub fn to_toml_string(&self) -> Result<String, toml::ser::Error> {
        toml::to_string(&self.to_table())
    }

    /// A model-run meta with the thesis's rates and the current time, for
    /// writers that fill in the rest.
    pub fn new(run_id: RunId, kind: RunKind, model: &str) -> RunMeta {
        RunMeta {
            run_id,
            kind,
            model: model.to_owned(),
            diameter_m: None,
            reference_area_m2: None,
            alpha_deg: 0.0,
            beta_deg: 0.0,
            tare_run: None,
            loadcell_rate_hz: 10_000.0,
            tunnel_rate_hz: 1_000.0,
            started_at: humantime::format_rfc3339_millis(std::time::SystemTime::now()).to_string(),
            tunnel: None,
            calibration: None,
            notes: None,
            extra: Table::new(),
        }
    }
}

/// Read a TOML file into a table, naming the file in errors.
pub fn read_table(path: &Path) -> Result<Table, RecordError> {
    super::check_regular_file(path)?;
    let text = std::fs::read_to_string(path).map_err(|e| RecordError::io(path, e))?;
    text.parse::<Table>()
        .map_err(|e| RecordError::Meta { path: PathBuf::from(path), message: format!("not valid TOML: {e}") })
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
format = "wtdaq-run/1"
run_id = "sphere-a0"
kind = "model"
model = "sphere"
diameter_m = 0.08
alpha_deg = 0.0
beta_deg = 0
tare_run = "sting-a0"
loadcell_rate_hz = 10000.0
tunnel_rate_hz = 1000.0
started_at = "2019-03-14T10:02:00Z"
notes = "<b>first</b> run"
operator = "JS"
"#;

    fn parse(text: &str) -> Result<RunMeta, RecordError> {
        RunMeta::from_table(&text.parse::<Table>().unwrap(), Path::new("r/run.toml"))
    }

    #[test]
    fn reads_and_round_trips() {
        let m = parse(GOOD).unwrap();
        assert_eq!(m.kind, RunKind::Model);
        assert_eq!(m.run_id, "sphere-a0");
        assert_eq!(m.beta_deg, 0.0);
        assert_eq!(m.tare_run.as_deref(), Some("sting-a0"));
        assert_eq!(m.extra.get("operator").and_then(|v| v.as_str()), Some("JS"));
        let again = parse(&m.to_toml_string().unwrap()).unwrap();
        assert_eq!(again, m);
    }

    #[test]
    fn errors_name_the_key() {
        let cases = [
            (GOOD.replace("alpha_deg = 0.0\n", ""), "`alpha_deg` is missing"),
            (GOOD.replace("alpha_deg = 0.0", "alpha_deg = \"zero\""), "`alpha_deg` is a string"),
            (GOOD.replace("kind = \"model\"", "kind = \"wind\""), "`kind` is `wind`"),
            (GOOD.replace("wtdaq-run/1", "wtdaq-run/9"), "`format`"),
            (GOOD.replace("run_id = \"sphere-a0\"", "run_id = \"a b\""), "`run_id`"),
            (
                GOOD.replace("run_id = \"sphere-a0\"", "run_id = \"..\""),
                "key `run_id` is `..`, expected letters, digits, `.`, `_` or `-`, other than `.` and `..`",
            ),
            (GOOD.replace("run_id = \"sphere-a0\"", "run_id = \".\""), "key `run_id` is `.`, expected"),
            (
                GOOD.replace("run_id = \"sphere-a0\"", "run_id = \"\""),
                "key `run_id` is ``, expected a non-empty",
            ),
            (GOOD.replace("run_id = \"sphere-a0\"", "run_id = \"../x\""), "(found '/')"),
            (GOOD.replace("run_id = \"sphere-a0\"", "run_id = \"sphère\""), "(found 'è')"),
            (GOOD.replace("run_id = \"sphere-a0\"", "run_id = 7"), "key `run_id` is a integer"),
            (GOOD.replace("diameter_m = 0.08", "diameter_m = -0.08"), "`diameter_m`"),
            (GOOD.replace("2019-03-14T10:02:00Z", "yesterday"), "`started_at`"),
            (GOOD.replace("diameter_m = 0.08", "diameter_m = 1e308"), "key `diameter_m` is 1e308, expected"),
            (GOOD.replace("diameter_m = 0.08", "diameter_m = inf"), "key `diameter_m` is inf"),
            (GOOD.replace("diameter_m = 0.08", "diameter_m = nan"), "key `diameter_m` is NaN"),
            (
                GOOD.replace("notes =", "reference_area_m2 = 1e300\nnotes ="),
                "key `reference_area_m2` is 1e300",
            ),
            (GOOD.replace("alpha_deg = 0.0", "alpha_deg = 1e9"), "key `alpha_deg` is 1e9"),
            (GOOD.replace("beta_deg = 0", "beta_deg = -1e300"), "key `beta_deg` is -1e300"),
            (GOOD.replace("loadcell_rate_hz = 10000.0", "loadcell_rate_hz = 0"), "`loadcell_rate_hz` is 0"),
            (GOOD.replace("tunnel_rate_hz = 1000.0", "tunnel_rate_hz = 1e300"), "`tunnel_rate_hz` is 1e300"),
            (
                GOOD.replace("loadcell_rate_hz = 10000.0", "loadcell_rate_hz = [1]"),
                "`loadcell_rate_hz` is a array",
            ),
        ];
        for (text, want) in cases {
            let e = parse(&text).unwrap_err().to_string();
            assert!(e.contains("r/run.toml") && e.contains(want), "{e} (wanted {want})");
        }
    }
}
