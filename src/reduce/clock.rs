//! A run's files and its tunnel clock, checked before the run is binned.
//!
//! Two things would otherwise hang or mislead the reduction: a stream file
//! that is not a regular file (a FIFO waits forever for a writer, in a run
//! folder or as a part file of an archive), and a tunnel clock that is
//! wrong (stuck, jumping an hour, or jumping so far that the bins would not
//! fit in memory). The tunnel file's timestamps are checked by a
//! [`TimeAxisGuard`] as the run reader bins them (one pass over the file;
//! the binner leaves out what lies beyond a run's span, so memory stays
//! bounded); what it finds becomes the run's [`Warning::Clock`]s here, and
//! a timestamp the binner could not place makes the run refused with its
//! file and line. The load-cell file is large, so its timestamps are read
//! again only when the binner left samples out, to name their lines.

use std::path::Path;

use crate::record::read::parquet::{ArchiveRun, STREAMS};
use crate::record::time_axis::{ClockIssue, TimeAxisGuard, TimeAxisReport};
use crate::record::{self, LoadcellReader, RecordError};

use super::warning::{RunRef, Warning};

/// Refuse a run whose stream files (CSV, or an archive's part files) are
/// FIFOs, devices, sockets or folders, before anything opens them.
pub(crate) fn check_run_files(run_dir: &Path) -> Result<(), RecordError> {
    let files: Vec<std::path::PathBuf> = match ArchiveRun::of(run_dir) {
        Some(run) => STREAMS.iter().map(|s| run.part(s)).collect(),
        None => [record::RUN_TOML, record::LOADCELL_CSV, record::TUNNEL_CSV, record::EVENTS_CSV]
            .iter()
            .map(|f| run_dir.join(f))
            .collect(),
    };
    files.iter().try_for_each(|f| record::check_regular_file(f))
}

/// The load-cell clock of a CSV run folder, checked: read only when the
/// binner left samples out as beyond a run's span (a load-cell file is large,
/// so its timestamps are not read twice otherwise), to name their lines.
pub(crate) fn loadcell_clock(run_dir: &Path) -> Option<TimeAxisReport> {
    if ArchiveRun::of(run_dir).is_some() {
        return None;
    }
    let path = run_dir.join(record::LOADCELL_CSV);
    let mut r = LoadcellReader::open(&path).ok()?.lenient();
    let mut guard = TimeAxisGuard::new(&path);
    while let Ok(Some(s)) = r.next_sample() {
        guard.check(r.line(), s.t_s);
    }
    Some(guard.finish())
}

/// Refuse a tunnel clock with a timestamp the binner cannot place (beyond
/// the span a run can have), naming the file and line.
pub(crate) fn refuse_unbinnable(report: &TimeAxisReport) -> Result<(), RecordError> {
    for issue in &report.issues {
        if let ClockIssue::OutOfSpan(k) = issue {
            return Err(RecordError::BadRow {
                path: report.file.clone(),
                line: k.first_line,
                message: format!("the clock cannot be binned: {issue}"),
            });
        }
    }
    Ok(())
}

/// The run's warnings about the clock of its stream `file` (`tunnel.csv`, `loadcell.csv`).
pub(crate) fn clock_warnings(at: &RunRef, file: &str, report: &TimeAxisReport) -> Vec<Warning> {
    report
        .issues
        .iter()
        .map(|issue| Warning::Clock { run: at.clone(), file: file.to_owned(), issue: issue.clone() })
        .collect()
}

/// What is wrong with a run's tunnel clock, from its warnings.
pub(crate) fn tunnel_clock_issues(warnings: &[Warning]) -> Vec<ClockIssue> {
    warnings
        .iter()
        .filter_map(|w| match w {
            Warning::Clock { file, issue, .. } if file == record::TUNNEL_CSV => Some(issue.clone()),
            _ => None,
        })
        .collect()
}
