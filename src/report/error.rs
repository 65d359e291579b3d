//! What stops a report, typed.
//!
//! [`write_report`](super::write_report) fails with a [`ReportError`]: the
//! reduction's tables could not be written (the [`ReduceError`] as it is),
//! a file or folder of the report could not be made (named, with the I/O
//! error as its source), the output folder holds files no report wrote, or
//! a figure could not be drawn. A reference file (`--reference`) that
//! cannot be read is a [`ReferenceError`](super::ReferenceError) naming
//! the file, the line and the column.

use std::path::PathBuf;

use crate::reduce::ReduceError;

/// A report that could not be written (see the module docs).
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The reduction's tables could not be written.
    #[error(transparent)]
    Reduce(#[from] ReduceError),
    /// A built-in reference data set is not valid.
    #[error(transparent)]
    Reference(#[from] super::ReferenceError),
    /// A file or folder of the report could not be read, made or removed.
    #[error("{path}: cannot {step}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// What was being done, e.g. `create`, `write`, `remove the earlier report's file`.
        step: &'static str,
        /// The cause.
        source: std::io::Error,
    },
    /// The output path is a file.
    #[error("{path}: exists and is not a folder")]
    NotAFolder {
        /// The output path.
        path: PathBuf,
    },
    /// The output folder holds files of the report's names that no earlier
    /// report wrote (nothing was written or removed).
    #[error("{}", in_the_way(dir, files))]
    FilesInTheWay {
        /// The output folder.
        dir: PathBuf,
        /// The files in the way, relative to it, sorted.
        files: Vec<String>,
    },
    /// A figure could not be drawn or its PNG written.
    #[error("{what}: {message}")]
    Figure {
        /// `figure STEM`, or the PNG's path and `cannot write`.
        what: String,
        /// What the plotting library said.
        message: String,
    },
}

/// The sentence of [`ReportError::FilesInTheWay`].
fn in_the_way(dir: &std::path::Path, files: &[String]) -> String {
    let n = files.len();
    let shown: Vec<&str> = files.iter().take(5).map(String::as_str).collect();
    let (them, s) = if n == 1 { ("it", "") } else { ("them", "s") };
    format!(
        "{}: holds {n} file{s} that no earlier `wtdaq report` wrote there ({}{}; it has no {} listing {them}): \
         a report folder holds only its report. Move {them} away, or choose another --out folder",
        dir.display(),
        shown.join(", "),
        if n > 5 { ", …" } else { "" },
        super::MANIFEST,
    )
}
