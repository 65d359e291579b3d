//! What stops a recording, typed.
//!
//! Every way [`acquire`](super::acquire) can fail is an [`AcquireError`]:
//! an address or option that cannot be used (named as the option, with
//! what is expected), an instrument that does not answer, fails or sends
//! nothing (named by its address), or a file of the run that cannot be
//! written (the [`RecordError`] as it is). An error that stopped a run
//! already created says so and names the folder ([`AcquireError::Stopped`]).

use std::path::PathBuf;

use crate::calibration::CalError;
use crate::digest::HashError;
use crate::record::{RecordError, RunIdError};
use crate::reduce::live::ReduceError;

use super::daqmx::SetupError;
use super::uri::UriError;

/// A recording that could not be made or finished (see the module docs).
#[derive(Debug, thiserror::Error)]
pub enum AcquireError {
    /// `--loadcell` or `--tunnel` is not an address.
    #[error("--{option}: {source}")]
    Address {
        /// `loadcell` or `tunnel`.
        option: &'static str,
        /// Why.
        source: UriError,
    },
    /// The address is of the other kind of stream.
    #[error("--{option} `{uri}`: not a {what} stream (expected {expected})")]
    WrongStream {
        /// `loadcell` or `tunnel`.
        option: &'static str,
        /// The address.
        uri: String,
        /// `load-cell` or `tunnel`.
        what: &'static str,
        /// The addresses accepted.
        expected: &'static str,
    },
    /// The run's default sample rate is out of range and the address gives none.
    #[error("--{option} `{uri}`: `rate={rate_hz}`: expected a sample rate above 0 and at most {max_hz} Hz")]
    Rate {
        /// `loadcell` or `tunnel`.
        option: &'static str,
        /// The address.
        uri: String,
        /// The rate, Hz.
        rate_hz: f64,
        /// The highest rate, Hz.
        max_hz: f64,
    },
    /// A gauge stream's calibration file cannot be used.
    #[error("--{option} `{uri}`: calibration: {source}")]
    Calibration {
        /// `loadcell` or `tunnel`.
        option: &'static str,
        /// The address.
        uri: String,
        /// Why.
        source: Box<AcquireError>,
    },
    /// A calibration file cannot be read.
    #[error(transparent)]
    Cal(#[from] CalError),
    /// A calibration file cannot be hashed.
    #[error(transparent)]
    Hash(#[from] HashError),
    /// The source of an address cannot be set up.
    #[error("--{option} `{uri}`: {source}")]
    Open {
        /// `loadcell` or `tunnel`.
        option: &'static str,
        /// The address.
        uri: String,
        /// Why (a name that does not resolve, a replay that cannot be read …).
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The `daqmx:` streams cannot be set up.
    #[error(transparent)]
    Daqmx(#[from] SetupError),
    /// An instrument stopped being reached before it answered.
    #[error("{source_name}: stopped before it answered")]
    StoppedBeforeAnswer {
        /// The instrument's address.
        source_name: String,
    },
    /// An instrument cannot be used at all (bad configuration, an unreadable replay).
    #[error("{source_name}: {message}")]
    Fatal {
        /// The instrument's address.
        source_name: String,
        /// What it said.
        message: String,
    },
    /// An instrument did not answer within the connect timeout.
    #[error(
        "{source_name}: no answer after {after_s:.1} s (last error: {last}); is the instrument on and the address right?"
    )]
    NoAnswer {
        /// The instrument's address.
        source_name: String,
        /// How long it was tried, s.
        after_s: f64,
        /// The last error.
        last: String,
    },
    /// The load cell or the tunnel could not be reached.
    #[error("{stream}: {source}")]
    Connect {
        /// `load cell` or `tunnel`.
        stream: &'static str,
        /// Why.
        source: Box<AcquireError>,
    },
    /// An instrument failed while recording.
    #[error("{stream} {source_name}: {message}")]
    InstrumentFailed {
        /// `loadcell` or `tunnel`.
        stream: &'static str,
        /// The instrument's address.
        source_name: String,
        /// What it said.
        message: String,
    },
    /// An instrument accepted the connection and sent nothing.
    #[error(
        "{stream}: {source_name} accepted the connection but sent no data in {after_s:.1} s (the connect and stall timeouts); the run holds no {stream} data"
    )]
    NoData {
        /// `loadcell` or `tunnel`.
        stream: &'static str,
        /// The instrument's address.
        source_name: String,
        /// How long it was connected, s.
        after_s: f64,
    },
    /// `--out` has no folder name.
    #[error("--out `{out}`: expected a run folder path")]
    NoRunFolder {
        /// `--out`.
        out: PathBuf,
    },
    /// `--out`'s folder name is not a run id.
    #[error("--out `{out}`: the folder name is the run_id and must be {}", .error.expected())]
    RunId {
        /// `--out`.
        out: PathBuf,
        /// What is wrong with the name.
        error: RunIdError,
    },
    /// `--out` already holds a run.
    #[error("--out `{out}` already holds {found}: a run folder is never overwritten; choose a new folder")]
    AlreadyRecorded {
        /// `--out`.
        out: PathBuf,
        /// The run files there, `, `-separated.
        found: String,
    },
    /// A run file cannot be written (or read).
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The campaign's configuration or the tare run cannot be read for the live console.
    #[error(transparent)]
    Reduce(#[from] ReduceError),
    /// An input the run keeps a copy of (calibration, schedule) cannot be copied.
    #[error("{path}: cannot {step}: {source}")]
    KeepInput {
        /// The file read or written.
        path: PathBuf,
        /// What was being done.
        step: &'static str,
        /// The cause.
        source: std::io::Error,
    },
    /// `--live` is not `HOST:PORT`.
    #[error("--live `{addr}`: expected HOST:PORT with a numeric address (e.g. 127.0.0.1:8750) or `off`")]
    LiveAddress {
        /// `--live`.
        addr: String,
    },
    /// The live console cannot listen.
    #[error("--live {addr}: {what}: {source}")]
    Listen {
        /// `--live`.
        addr: String,
        /// What failed, e.g. `cannot listen`.
        what: &'static str,
        /// The cause.
        source: std::io::Error,
    },
    /// `--live-token` is empty.
    #[error("--live-token: expected a non-empty token")]
    EmptyToken,
    /// `--live` names no address this machine can listen on.
    #[error(
        "--live `{addr}`: {reason}; expected HOST:PORT (e.g. 127.0.0.1:8750, localhost:8750, [::1]:8750) \
         with a port from 0 to 65535, or `off`"
    )]
    LiveResolve {
        /// `--live`.
        addr: String,
        /// Why it does not resolve.
        reason: String,
    },
    /// `--live-token` is not a usable token.
    #[error("--live-token: {reason}")]
    Token {
        /// What is wrong and what is expected.
        reason: String,
    },
    /// A thread of the recording cannot be started.
    #[error("{what}: {source}")]
    Thread {
        /// What, e.g. `start the recorder thread`.
        what: &'static str,
        /// The cause.
        source: std::io::Error,
    },
    /// A task of the recording could not be joined.
    #[error("{what}: {source}")]
    Join {
        /// What, e.g. `join the recorder`.
        what: &'static str,
        /// The cause.
        source: tokio::task::JoinError,
    },
    /// The recorder thread panicked.
    #[error("the recorder thread panicked")]
    RecorderPanicked,
    /// The recorder could not write the run.
    #[error("recording {path}: {source}")]
    Recording {
        /// The run folder.
        path: PathBuf,
        /// Why.
        source: Box<RecordError>,
    },
    /// A stream failed after the run was created: the run is kept.
    #[error("the run in {path} was stopped and kept: {source}")]
    Stopped {
        /// The run folder.
        path: PathBuf,
        /// Why it stopped.
        source: Box<AcquireError>,
    },
}
