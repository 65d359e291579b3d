//! Running the `wtdaq` binary under test, in one place.
//!
//! Cargo builds the binary for the integration tests and names it in
//! `CARGO_BIN_EXE_wtdaq`; `assert_cmd` finds it there. A test that runs a
//! command to its end uses [`run`] (or [`cmd`] to set stdin, a directory or
//! the environment first); a test that needs a live child process (signals,
//! killing it, reading its output while it runs) builds a
//! `std::process::Command` on [`bin`].

use std::ffi::OsStr;
use std::path::Path;
use std::process::Output;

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
