//! The Parquet archive of a campaign (docs/contracts.md §9, docs/archive.md).
//!
//! Recording stays CSV (crash-safe, flushed every second, readable by eye);
//! `wtdaq export parquet` turns a finished campaign into Apache Parquet laid
//! out the Hive way, so that DuckDB, Spark or polars read many campaigns as
//! one table:
//!
//! ```text
//! DIR/runs.parquet                          one row per run: the keys of its run.toml
//! DIR/loadcell/run_id=<id>/part-0.parquet   the columns of loadcell.csv
//! DIR/tunnel/run_id=<id>/part-0.parquet     the columns of tunnel.csv
//! DIR/events/run_id=<id>/part-0.parquet     the columns of events.csv
//! DIR/campaign.toml                         copied, with the files it names
//! ```
//!
//! Column names (and so units) are those of the CSV; `t_s` and every
//! measurement are float64, `seq` and `status` int64, event text utf8.
//! Everything is zstd-compressed: `t_s` byte-stream-split (evenly stepping
//! times share their high bytes), measurements dictionary-encoded (an
//! instrument quantises what it reads; a column with too many distinct
//! values falls back to byte-stream-split), `seq` delta-encoded. The
//! `run_id` is in the folder name only (Hive partitioning), not in the files.
//!
//! `export` writes an archive ([`export_campaign`], [`export_run`]); the record layer's
//! reader (`crate::record::read`) reads one back for `wtdaq reduce`
//! and `wtdaq report`, which accept an archive folder as a campaign and give
//! the same points, bit for bit, as from the CSV runs.

mod error;
mod export;

pub use error::ExportError;
pub use export::{
    ExportOptions, ExportSummary, ExportWarning, ExportWarningKind, export_campaign, export_run,
};
// The layout is read by the record layer (reading a run from an archive);
// the export writes it.
pub use crate::record::read::parquet::{
    ArchiveRun, PART, RUNS_PARQUET, STREAMS, input_files, is_archive, part_path, run_dirs,
};

/// Key of the file metadata naming the layout.
pub const FORMAT_KEY: &str = "wtdaq.format";
/// The layout's version.
pub const FORMAT: &str = "wtdaq-archive/1";
