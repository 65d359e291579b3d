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
//! `export` writes an archive ([`export_campaign`], [`export_run`]); `read` reads one back for `wtdaq reduce`
//! and `wtdaq report`, which accept an archive folder as a campaign and give
//! the same points, bit for bit, as from the CSV runs.

mod export;
pub(crate) mod read;

use std::path::{Path, PathBuf};

pub use export::{ExportOptions, ExportSummary, export_campaign, export_run};

use crate::record::RunId;

/// The run table of an archive.
pub const RUNS_PARQUET: &str = "runs.parquet";
/// The streams of an archive, each a folder of `run_id=<id>` partitions.
pub const STREAMS: [&str; 3] = ["loadcell", "tunnel", "events"];
/// The one file of each partition.
pub const PART: &str = "part-0.parquet";
/// Key of the file metadata naming the layout.
pub const FORMAT_KEY: &str = "wtdaq.format";
/// The layout's version.
pub const FORMAT: &str = "wtdaq-archive/1";

/// Whether `dir` is an archive (it holds a `runs.parquet`).
pub fn is_archive(dir: &Path) -> bool {
    dir.join(RUNS_PARQUET).is_file()
}

/// The partition file of `stream` for run `run_id` in archive `root`.
pub fn part_path(root: &Path, stream: &str, run_id: &RunId) -> PathBuf {
    root.join(stream).join(format!("run_id={run_id}")).join(PART)
}

/// A run of an archive, named the way the reduction names run folders:
/// `<archive>/<run_id>` (a path that need not exist on disk).
#[derive(Debug, Clone, PartialEq)]
pub struct ArchiveRun {
    /// The archive folder.
    pub root: PathBuf,
    /// The run.
    pub run_id: RunId,
}

impl ArchiveRun {
    /// The archive run that `run_dir` names, if its parent folder is an
    /// archive, `run_dir` itself is not a run folder on disk and its name is
    /// a valid run id.
    pub fn of(run_dir: &Path) -> Option<ArchiveRun> {
        let root = run_dir.parent()?;
        if run_dir.join(crate::record::RUN_TOML).is_file() || !is_archive(root) {
            return None;
        }
        let run_id = run_dir.file_name()?.to_str()?.parse().ok()?;
        Some(ArchiveRun { root: root.to_owned(), run_id })
    }
    /// The partition file of `stream`.
    pub fn part(&self, stream: &str) -> PathBuf {
        part_path(&self.root, stream, &self.run_id)
    }
}

/// The runs of an archive as the reduction's run "folders" (`<archive>/<run_id>`),
/// sorted by run_id; `None` if `dir` is not an archive.
pub fn run_dirs(dir: &Path) -> anyhow::Result<Option<Vec<PathBuf>>> {
    if !is_archive(dir) {
        return Ok(None);
    }
    let mut ids: Vec<RunId> = read::read_runs(dir)?.into_iter().map(|m| m.run_id).collect();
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
