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

mod export;

use std::path::{Path, PathBuf};

pub use export::{ExportOptions, ExportSummary, export_campaign, export_run};
// The layout is read by the record layer (reading a run from an archive);
// the export writes it.
pub use crate::record::read::parquet::{ArchiveRun, PART, RUNS_PARQUET, STREAMS, is_archive, part_path};

use crate::record::RunId;

/// Key of the file metadata naming the layout.
pub const FORMAT_KEY: &str = "wtdaq.format";
/// The layout's version.
pub const FORMAT: &str = "wtdaq-archive/1";

/// The runs of an archive as the reduction's run "folders" (`<archive>/<run_id>`),
/// sorted by run_id; `None` if `dir` is not an archive.
pub fn run_dirs(dir: &Path) -> anyhow::Result<Option<Vec<PathBuf>>> {
    if !is_archive(dir) {
        return Ok(None);
    }
    let mut ids: Vec<RunId> =
        crate::record::read::parquet::read_runs(dir)?.into_iter().map(|m| m.run_id).collect();
    ids.sort();
    if ids.is_empty() {
        anyhow::bail!("{}: holds no runs", dir.join(RUNS_PARQUET).display());
    }
    Ok(Some(ids.into_iter().map(|id| dir.join(id)).collect()))
}

/// Every file of an archive that results depend on, for provenance.
pub fn input_files(dir: &Path, run_ids: &[&RunId]) -> Vec<PathBuf> {
    let mut files = vec![dir.join(RUNS_PARQUET)];
    for id in run_ids {
        for s in STREAMS {
            let p = part_path(dir, s, id);
            if p.is_file() {
                files.push(p);
            }
        }
    }
    files
}
