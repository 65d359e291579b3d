//! Streaming readers of `loadcell.csv`, `tunnel.csv` and `events.csv`.
//!
//! Columns are found by header name, so extra columns and any column order
//! are fine; units come from the names (`fx_lbf` or `fx_n`, `q_psf` or
//! `q_pa`, `t_f` or `t_c`) and every sample is handed out in SI. A reader
//! holds one row at a time: memory does not grow with the run.
//!
//! What is wrong in a file is an error that names the file, the line and the
//! column and says what was expected: a missing column, a field that is not
//! a finite number, `t_s` going backwards, `seq` not increasing. Two things
//! are not errors but are said: a partial last line (the writer was killed;
//! the file is read up to its last whole line) and a jump in `seq` (lost
//! samples: the gap is recorded, and the samples after it keep their own
//! times).
//!
//! - `stream`: the CSV plumbing all readers share (opening, header,
//!   located field errors, order checks);
//! - `loadcell`, `tunnel`, `events`: one reader per file of a run
//!   ([`LoadcellReader`], [`TunnelReader`], [`read_events`]);
//! - `run`: the one entry point that reads a whole run, from CSV (exact
//!   or fast) or from a Parquet archive, into the bins of `bins`;
//! - `parallel`, `fast` and `fast_tunnel`: the fast CSV path, private to
//!   `run` (the load-cell file in parallel chunks, the tunnel file in
//!   blocks, plain lines parsed in one pass), with the types they share in
//!   `chunk`, so that nothing imports in a circle;
//! - `parquet`: an archive's layout and its streams read back, through
//!   `positioned` (the file read by positioned reads).
//!
//! The arrows inside point one way: `run` → `parallel` → `fast` →
//! `chunk`; `run` → `fast_tunnel` → `fast`; all → `stream`, `bins`.

pub(crate) mod bins;
mod chunk;
mod events;
mod fast;
mod fast_tunnel;
mod loadcell;
mod parallel;
pub(crate) mod parquet;
mod positioned;
pub(crate) mod run;
mod stream;
mod tunnel;

use std::path::PathBuf;

pub use events::{EventRow, read_events};
pub(crate) use fast::{long_mantissas_likely, number_at, parse_field};
pub use loadcell::{LoadcellReader, LoadcellSample};
pub(crate) use stream::whole_lines_len;
pub use tunnel::{TunnelReader, TunnelSample};

/// Something a reader noticed that is not fatal.
#[derive(Debug, Clone, PartialEq)]
pub enum ReadWarning {
    /// The file ended in a partial line, which was not read.
    PartialLastLine {
        /// The file.
        path: PathBuf,
        /// Bytes left unread after the last whole line.
        bytes: u64,
    },
    /// A jump in `seq`: samples the instrument sent were lost.
    Gap {
        /// The file.
        path: PathBuf,
        /// Line of the first sample after the gap.
        line: u64,
        /// `t_s` of the first sample after the gap.
        t_s: f64,
        /// `seq` of the sample before the gap.
        after_seq: u64,
        /// Samples missing.
        lost: u64,
    },
}

impl std::fmt::Display for ReadWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ReadWarning::PartialLastLine { path, bytes } => write!(
                f,
                "{}: ends in a partial line ({bytes} bytes, the writer was stopped mid-line); read up to the last whole line",
                path.display()
            ),
            ReadWarning::Gap { path, line, t_s, after_seq, lost } => write!(
                f,
                "{}: line {line}: {lost} samples lost after seq {after_seq} (t = {t_s:.4} s)",
                path.display()
            ),
        }
    }
}

/// A temporary `loadcell.csv` and the header the readers' tests write.
#[cfg(test)]
pub(crate) mod testfile {
    use std::io::Write;
    use std::path::PathBuf;

    /// A load-cell header in imperial units.
    pub(crate) const HEAD: &str = "t_s,seq,fx_lbf,fy_lbf,fz_lbf,tx_lbfin,ty_lbfin,tz_lbfin\n";

    /// `text` as `loadcell.csv` in a fresh temporary folder.
    pub(crate) fn file(text: &str) -> (tempfile::TempDir, PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("loadcell.csv");
        std::fs::File::create(&p).unwrap().write_all(text.as_bytes()).unwrap();
        (dir, p)
    }
}
