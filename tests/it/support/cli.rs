//! Running the `wtdaq` binary under test, in one place.
//!
//! Cargo builds the binary for the integration tests and names it in
//! `CARGO_BIN_EXE_wtdaq`; `assert_cmd` finds it there. A test that runs a
//! command to its end uses [`run`] (or [`cmd`] to set stdin, a directory or
//! the environment first); a test that needs a live child process (signals,
//! killing it, reading its output while it runs) builds a
//! `std::process::Command` on [`bin`], and waits on what the child writes
//! with [`stderr_lines`] and [`wait_for_line`] (never a fixed sleep).

use std::ffi::OsStr;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Output};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Path of the `wtdaq` binary cargo built for these tests.
pub fn bin() -> &'static Path {
    assert_cmd::cargo::cargo_bin!("wtdaq")
}

/// A `wtdaq` command (no arguments yet).
pub fn cmd() -> assert_cmd::Command {
    assert_cmd::cargo::cargo_bin_cmd!("wtdaq")
}

/// Run `wtdaq ARGS` to its end with an empty stdin: its status, stdout and stderr.
pub fn run<S: AsRef<OsStr>>(args: &[S]) -> Output {
    cmd().args(args).output().unwrap_or_else(|e| panic!("cannot run {}: {e}", bin().display()))
}

/// The child's stderr line by line as it comes, read by a thread (so the
/// child never blocks on a full pipe). The channel ends when stderr closes.
/// The child must have been spawned with `stderr(Stdio::piped())`.
pub fn stderr_lines(child: &mut Child) -> mpsc::Receiver<String> {
    let err = child.stderr.take().expect("stderr is piped");
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(err).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    rx
}

/// Wait at most `limit` for the first line that `want` accepts and return
/// it; every line before it is pushed onto `seen`. `None` when the limit
/// passes or the stream ends first.
pub fn wait_for_line(
    lines: &mpsc::Receiver<String>,
    limit: Duration,
    seen: &mut Vec<String>,
    want: impl Fn(&str) -> bool,
) -> Option<String> {
    let deadline = Instant::now() + limit;
    loop {
        let left = deadline.checked_duration_since(Instant::now())?;
        let line = lines.recv_timeout(left).ok()?;
        if want(&line) {
            return Some(line);
        }
        seen.push(line);
    }
}
