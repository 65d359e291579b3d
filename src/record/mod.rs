//! The recorded-run format, `wtdaq-run/1` (docs/contracts.md §1).
//!
//! A run is a folder: `run.toml` (what was tested and how), `loadcell.csv`
//! (six-axis forces and torques in the load-cell frame, one row per sample),
//! `tunnel.csv` (q, temperature, density, speed) and optionally `events.csv`
//! (start, stop, bias, gaps, marks, errors). Every writer in wtdaq (the
//! acquisition recorder, the LabVIEW importer, the simulator) goes through
//! [`RunWriter`]; every reader (reduce, replay, report) through `read`.
//!
//! Files are CSV with their units in the column names; readers accept either
//! unit set and hand out SI. Readers stream (a one-hour 10 kHz run is ~3 GB),
//! name the file, line and column of anything malformed, read a file whose
//! writer was killed up to its last whole line, and report gaps in `seq`
//! without ever shifting samples in time.

mod campaign_set;
mod discover;
mod event;
mod fixed;
mod meta;
pub(crate) mod read;
mod run_id;
pub mod time_axis;
mod write;

pub use campaign_set::{CampaignPathError, SameCampaign, distinct_campaigns};
pub(crate) use discover::find_run_folders;
pub use event::EventKind;
pub use meta::{FORMAT, RunKind, RunMeta, read_table};
pub use read::{
    EventRow, LoadcellReader, LoadcellSample, ReadWarning, TunnelReader, TunnelSample, read_events,
};
pub(crate) use read::{long_mantissas_likely, number_at, parse_field};
pub use run_id::{RunId, RunIdError, RunIdFault};
pub use write::{LoadcellUnits, PRECISION, Precision, RunWriter, WriterOptions};
pub(crate) use write::{format_loadcell, format_tunnel};

/// Kept at its old path: the check lives in [`crate::config`], the lowest
/// layer that refuses special files.
pub use crate::config::special_file_kind;

use std::path::PathBuf;

/// Names of the files of a run folder.
pub const RUN_TOML: &str = "run.toml";
/// The load-cell stream.
pub const LOADCELL_CSV: &str = "loadcell.csv";
/// The tunnel stream.
pub const TUNNEL_CSV: &str = "tunnel.csv";
/// The event log.
pub const EVENTS_CSV: &str = "events.csv";
/// The run's own copy of the calibration file it was recorded or imported with.
pub const CALIBRATION_CAL: &str = "calibration.cal";
/// A campaign's defaults.
pub const CAMPAIGN_TOML: &str = "campaign.toml";
/// The run's own copy of its schedule (docs/contracts.md §8).
pub(crate) const SCHEDULE_COPY: &str = "schedule.toml";
/// The sidecars an import from TDMS keeps in a run: every property of the
/// source file (file, groups, channels, with their TDMS types), one per
/// stream, as (`run.toml` key, file name); `run.toml` names each by its key.
pub const TDMS_PROPERTIES: [(&str, &str); 2] = [
    ("tdms_loadcell_properties", "tdms_loadcell_properties.json"),
    ("tdms_tunnel_properties", "tdms_tunnel_properties.json"),
];

/// An error reading or writing a run. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// I/O failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A required column is not in the header.
    #[error("{path}: line 1 (header): missing column {expected}")]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// What was expected, e.g. "`fx_lbf` or `fx_n`".
        expected: String,
    },
    /// A field could not be read as what it must be.
    #[error("{path}: line {line}, column `{column}`: expected {expected}, found `{found}`")]
    BadField {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: u64,
        /// The column's header name.
        column: String,
        /// What was expected.
        expected: String,
        /// What was there.
        found: String,
    },
    /// A row is malformed as a whole (wrong number of fields, time going backwards, …).
    #[error("{path}: line {line}: {message}")]
    BadRow {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: u64,
        /// What is wrong.
        message: String,
    },
    /// A run file is a FIFO, a device, a socket or a folder: reading it
    /// could wait forever or read something that is not a recording.
    #[error(
        "{path}: is {what}, not a regular file; a run file must be a regular file (refused rather than read)"
    )]
    NotRegular {
        /// The file.
        path: PathBuf,
        /// What it is, e.g. "a FIFO (named pipe)".
        what: &'static str,
    },
    /// A Parquet file of an archive cannot be read as one (docs/archive.md).
    #[error("{path}: {message}")]
    Archive {
        /// The file.
        path: PathBuf,
        /// What is wrong and what to do.
        message: String,
    },
    /// `run.toml` or `campaign.toml` is invalid.
    #[error("{path}: {message}")]
    Meta {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the key.
        message: String,
    },
}

/// Refuse a path that is a FIFO, a device, a socket or a folder, before
/// anything opens it (opening a FIFO for reading blocks until a writer comes).
pub fn check_regular_file(path: &std::path::Path) -> Result<(), RecordError> {
    match special_file_kind(path) {
        Some(what) => Err(RecordError::NotRegular { path: path.to_owned(), what }),
        None => Ok(()),
    }
}

impl RecordError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> RecordError {
        RecordError::Io { path: path.into(), source }
    }
}
