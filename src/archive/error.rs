//! What stops an export, typed.
//!
//! Every way [`export_campaign`](super::export_campaign) and
//! [`export_run`](super::export_run) can fail is an [`ExportError`] naming
//! the file (and the line, the column or the key) and what was expected. A
//! run file the readers refuse is passed on as their [`RecordError`], its
//! message unchanged; an I/O, CSV or Parquet error is kept as the source of
//! the variant that names the file.

use std::path::PathBuf;

use parquet::errors::ParquetError;

use crate::record::{CampaignPathError, RecordError};

/// An export that could not be done (see the module docs).
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// A run file cannot be read, or is refused as the readers refuse it.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The campaign path names no folder of runs.
    #[error(transparent)]
    CampaignPath(#[from] CampaignPathError),
    /// The campaign is already an archive.
    #[error("{path}: is already a Parquet archive (it holds runs.parquet)")]
    AlreadyAnArchive {
        /// The folder.
        path: PathBuf,
    },
    /// The folder to export as one run has no `run.toml`.
    #[error("{path}: not a run folder (no run.toml)")]
    NotARun {
        /// The folder.
        path: PathBuf,
    },
    /// `--out` exists and is not an empty folder.
    #[error("{path}: already exists and is not empty; an archive is never overwritten (choose a new --out)")]
    OutNotEmpty {
        /// `--out`.
        path: PathBuf,
    },
    /// A file of the archive is already there.
    #[error("{path}: already exists; an archive is never overwritten")]
    Exists {
        /// The file.
        path: PathBuf,
    },
    /// A file or folder cannot be created, removed or replaced.
    #[error("{path}: cannot {step}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// What was being done, e.g. `create the folder`.
        step: &'static str,
        /// The cause.
        source: std::io::Error,
    },
    /// A finished file or folder cannot be renamed to its final name.
    #[error("{from}: cannot rename to {to}: {source}")]
    Rename {
        /// The partial file or staging folder.
        from: PathBuf,
        /// The final name.
        to: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A file the runs or the campaign name cannot be copied into the archive.
    #[error("copying {from} to {to}: {source}")]
    Copy {
        /// The file named.
        from: PathBuf,
        /// Its copy in the archive.
        to: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A CSV header cannot be read.
    #[error("{path}: line 1 (header): {source}")]
    Header {
        /// The CSV file.
        path: PathBuf,
        /// What the CSV reader said.
        source: csv::Error,
    },
    /// A column of a CSV header has no name.
    #[error("{path}: line 1 (header): column {column} has no name")]
    UnnamedColumn {
        /// The CSV file.
        path: PathBuf,
        /// 1-based column.
        column: usize,
    },
    /// A column name appears twice in a CSV header.
    #[error("{path}: line 1 (header): column `{name}` appears twice")]
    DuplicateColumn {
        /// The CSV file.
        path: PathBuf,
        /// The name.
        name: String,
    },
    /// A CSV line cannot be read.
    #[error("{path}: line {line}: {source}")]
    Csv {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// What the CSV reader said.
        source: csv::Error,
    },
    /// The rows read cannot be put into a batch of the file's columns.
    #[error("{path}: cannot make a batch of rows: {source}")]
    Batch {
        /// The Parquet file.
        path: PathBuf,
        /// What Arrow said.
        source: arrow_schema::ArrowError,
    },
    /// A Parquet file cannot be started, written or finished.
    #[error("{path}: cannot {step}: {source}")]
    Parquet {
        /// The Parquet file.
        path: PathBuf,
        /// `start the Parquet file`, `write` or `finish the Parquet file`.
        step: &'static str,
        /// What the Parquet writer said.
        source: ParquetError,
    },
    /// The zstd level is out of range.
    #[error("zstd level {level}: {source}")]
    ZstdLevel {
        /// The level asked for.
        level: i32,
        /// What the Parquet writer said (the range).
        source: ParquetError,
    },
    /// A run's `run.toml` cannot be written back as TOML for `runs.parquet`.
    #[error("run `{run_id}`: run.toml as TOML: {source}")]
    RunToml {
        /// The run.
        run_id: String,
        /// The cause.
        source: toml::ser::Error,
    },
    /// A key of `run.toml` or `campaign.toml` names a file outside the
    /// folders an archive carries.
    #[error("{path}: key `{key}` names `{named}`, outside the {outside}; an archive must carry {what}")]
    Outside {
        /// The `run.toml` or `campaign.toml`.
        path: PathBuf,
        /// The key.
        key: &'static str,
        /// The path it names.
        named: PathBuf,
        /// `campaign folder`, or `run and campaign folders`.
        outside: &'static str,
        /// What to do instead.
        what: &'static str,
    },
}
