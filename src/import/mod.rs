//! Recordings made by other tools, brought into wtdaq runs: one core, one adapter per format.
//!
//! A lab's recordings are mostly not in wtdaq's format: LabVIEW text
//! (`.lvm`) or binary (`.tdms`) files, CSV/TSV tables from MATLAB, Excel or
//! pandas, often gauge volts rather than forces. Every format shares what
//! turns a table of channels into one stream of a `wtdaq-run/1` run, so it
//! lives here once and each format is only an adapter that reads channels:
//!
//! - **the mapping** ([`parse_map`], `--map COLUMN=SOURCE,…`): which source
//!   channel feeds which run column; the column name carries the unit
//!   (`fx_lbf`, `q_pa`, …) and the value is scaled to SI through
//!   [`crate::units`]. A source's own names with unit suffixes (`Fx (N)`,
//!   `fx [lbf]`, `q_psf`) map themselves; a file whose channels cannot be
//!   matched is refused with the channels found and a `--map` that would work;
//! - **the time**: each sample's time as the adapter gives it (a time column,
//!   `X0 + i·Δx`, a rate, waveform timing), counted from the first sample,
//!   and the run's one clock: a second stream is shifted by the difference of
//!   start times ([`ImportOptions::align`]);
//! - **gauge volts**: `g0_v … g5_v` with a `.cal` ([`GaugeOptions`]) give
//!   fx … tz by [`crate::calibration`] exactly as acquisition does (bias from
//!   the opening wind-off window, [`crate::calibration::WindOffBias`]); the
//!   volts stay in the run, the `.cal` is copied in as `calibration.cal`;
//! - **the run**: written through [`crate::record::RunWriter`] in a scratch
//!   folder and renamed into place, keeping the run's `run.toml` and events;
//!   a stream the run has is replaced only with [`ImportOptions::replace`].
//!
//! An adapter opens a [`RunImport`], hands it its channel list
//! ([`RunImport::resolve`]), the file's start ([`RunImport::align`]), each
//! sample ([`RunImport::push`]) and closes it ([`RunImport::finish`]); see
//! [`RunImport`] for the whole contract. [`lvm`] and [`csv`] are such
//! adapters; [`campaign`] imports many files named in one table. [`tdms`]
//! reads LabVIEW / NI-DAQmx TDMS files (properties, channel list, streamed
//! values) for a TDMS adapter.

pub mod campaign;
pub mod csv;
pub mod lvm;
mod map;
mod meta;
mod run;
pub mod tdms;
mod warning;

use std::path::PathBuf;
use std::str::FromStr;

use crate::calibration::CalError;
use crate::record::{LOADCELL_CSV, RecordError, RunKind, TUNNEL_CSV};

pub use map::{ChannelInfo, parse_map};
pub use run::{Format, LineMaker, Loc, RunImport, Source};
pub use warning::ImportWarning;

/// Which stream of the run a file feeds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// `loadcell.csv`.
    Loadcell,
    /// `tunnel.csv`.
    Tunnel,
}

impl Stream {
    /// `loadcell` or `tunnel`.
    pub fn as_str(self) -> &'static str {
        match self {
            Stream::Loadcell => "loadcell",
            Stream::Tunnel => "tunnel",
        }
    }
    /// The stream's file in the run folder.
    pub fn file(self) -> &'static str {
        match self {
            Stream::Loadcell => LOADCELL_CSV,
            Stream::Tunnel => TUNNEL_CSV,
        }
    }
}

impl FromStr for Stream {
    type Err = ImportError;
    fn from_str(s: &str) -> Result<Self, ImportError> {
        match s {
            "loadcell" => Ok(Stream::Loadcell),
            "tunnel" => Ok(Stream::Tunnel),
            _ => Err(ImportError::Usage(format!("unknown stream `{s}`; expected `loadcell` or `tunnel`"))),
        }
    }
}

/// `run.toml` keys set from the command line (they win over `--run-toml`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MetaOverrides {
    /// `kind`.
    pub kind: Option<RunKind>,
    /// `model`.
    pub model: Option<String>,
    /// `diameter_m`.
    pub diameter_m: Option<f64>,
    /// `alpha_deg`.
    pub alpha_deg: Option<f64>,
    /// `beta_deg`.
    pub beta_deg: Option<f64>,
    /// `tare_run`.
    pub tare_run: Option<String>,
}

/// How the gauge bias is taken (`--bias`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum BiasChoice {
    /// The mean of the opening wind-off window (`start`, the default), as acquisition's `bias=start`.
    #[default]
    Start,
    /// These gauge volts.
    Given([f64; 6]),
}

impl FromStr for BiasChoice {
    type Err = ImportError;
    /// `start`, or six volts `V,V,V,V,V,V`.
    fn from_str(s: &str) -> Result<Self, ImportError> {
        if s.trim() == "start" {
            return Ok(BiasChoice::Start);
        }
        crate::calibration::parse_array::<6>(s).map(BiasChoice::Given).map_err(|e| {
            ImportError::Usage(format!("--bias `{s}`: {e}; expected `start` or six gauge volts"))
        })
    }
}

/// Gauge volts through a calibration (`--cal FILE.cal [--bias …]`).
#[derive(Debug, Clone, PartialEq)]
pub struct GaugeOptions {
    /// The ATI `.cal` file.
    pub cal: PathBuf,
    /// How the bias is taken.
    pub bias: BiasChoice,
}

/// What to import and how.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportOptions {
    /// The stream written.
    pub stream: Stream,
    /// Run-format column → source channel (its name, or `#k`, the k-th channel, 0-based).
    /// Empty: the source's channel names map themselves (formats that allow it).
    pub map: Vec<(String, String)>,
    /// A `run.toml` to start from (missing keys are derived from the file).
    pub run_toml: Option<PathBuf>,
    /// Import only this segment (0-based; formats with segments, LVM); default all, joined.
    pub segment: Option<usize>,
    /// Hours the file's local date/time is ahead of UTC (e.g. -5 for EST; LVM headers).
    pub utc_offset_h: f64,
    /// Shift `t_s` onto an existing run's clock by the difference of start times.
    pub align: bool,
    /// Replace the stream's file if the run already has one (otherwise refused).
    pub replace: bool,
    /// Allow an alignment shift of more than one day (otherwise refused).
    pub allow_long_shift: bool,
    /// `run.toml` keys to set.
    pub meta: MetaOverrides,
    /// Gauge volts to forces through a `.cal` (the map then names `g0_v … g5_v`, no forces).
    pub gauge: Option<GaugeOptions>,
}

impl ImportOptions {
    /// Options with the defaults: all segments, UTC, aligned, no overrides, no calibration.
    pub fn new(stream: Stream, map: Vec<(String, String)>) -> ImportOptions {
        ImportOptions {
            stream,
            map,
            run_toml: None,
            segment: None,
            utc_offset_h: 0.0,
            align: true,
            replace: false,
            allow_long_shift: false,
            meta: MetaOverrides::default(),
            gauge: None,
        }
    }
}

/// What an import did.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportSummary {
    /// The stream file written.
    pub written: PathBuf,
    /// Samples written.
    pub samples: u64,
    /// Segments read (1 for formats without segments).
    pub segments: usize,
    /// `t_s` of the first sample.
    pub t_first_s: f64,
    /// `t_s` of the last sample.
    pub t_last_s: f64,
    /// The stream's rate written to `run.toml`, Hz.
    pub rate_hz: f64,
    /// The run's `started_at`.
    pub started_at: String,
    /// Shift applied to put this stream on the run's clock, s.
    pub offset_s: f64,
    /// `mark` events written (LVM's `Comment` column).
    pub marks: usize,
    /// How the gauge bias was taken, when gauge volts were calibrated.
    pub bias: Option<String>,
    /// What the reader and the mapping noticed (each names the file).
    pub warnings: Vec<ImportWarning>,
}

/// An import failed.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// The `.lvm` file is unreadable or malformed (names file and line).
    #[error(transparent)]
    Lvm(#[from] lvm::LvmError),
    /// The `.tdms` file is unreadable or malformed (names file, segment and byte offset).
    #[error(transparent)]
    Tdms(#[from] tdms::TdmsError),
    /// The CSV table is unreadable or malformed (names file, line and column).
    #[error(transparent)]
    Csv(#[from] csv::CsvError),
    /// The run could not be written or its `run.toml` is invalid.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The `.cal` file is unreadable or invalid.
    #[error(transparent)]
    Cal(#[from] CalError),
    /// A value of the file cannot be imported: the file, where, and why.
    #[error("{}: {at}: {message}", path.display())]
    At {
        /// The file.
        path: PathBuf,
        /// Where in it.
        at: Loc,
        /// What is wrong and what was expected.
        message: String,
    },
    /// The options do not fit the file.
    #[error("{0}")]
    Usage(String),
}
