//! The one trait every instrument stream implements: [`Source`].
//!
//! A source knows how to reach its instrument ([`Source::connect`], called
//! again after the instrument goes away) and how to wait for the next
//! readings ([`Source::read`]). It hands over [`Reading`]s carrying the
//! *device's* sequence number (unwrapped to 64 bits) in arrival order, plus
//! [`Note`]s about what it had to throw away (bad lines, CRC failures,
//! malformed datagrams) or saw (status words). Everything after that —
//! putting samples back in order, gaps and duplicates, the clock, bias and
//! calibration, saturation, events, queues — is the same for every source and
//! lives in `stream.rs`. Sources: `netft.rs` (UDP), `bytes.rs` (TCP and serial
//! byte streams with the ati-ascii, gauge and tunnel decoders of
//! [`crate::protocol`]), `replay.rs`.

use std::future::Future;

use crate::protocol::gauge::GaugeReading;
use crate::protocol::tunnel_text::TunnelLine;

/// One sample as an instrument delivered it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reading {
    /// Forces and torques, already in N and N·m (Net F/T, ATI controller, replay).
    Ft {
        /// Device sequence number.
        seq: u64,
        /// Fx, Fy, Fz (N), Tx, Ty, Tz (N·m).
        ft_si: [f64; 6],
        /// Device status word.
        status: Option<u32>,
        /// Raw gauge volts recorded beside the F/T (replay of a gauge run).
        gauges_v: Option<[f64; 6]>,
    },
    /// Raw gauge volts, to be calibrated.
    Gauge(GaugeReading),
    /// A tunnel sample.
    Tunnel(TunnelLine),
}

impl Reading {
    /// The device sequence number.
    pub fn seq(&self) -> u64 {
        match self {
            Reading::Ft { seq, .. } => *seq,
            Reading::Gauge(g) => g.seq,
            Reading::Tunnel(t) => t.seq,
        }
    }
}

/// Something a source noticed besides samples.
#[derive(Debug, Clone, PartialEq)]
pub enum Note {
    /// A text line that did not parse or failed its checksum (dropped).
    BadLine(String),
    /// A binary frame dropped for a bad CRC.
    Crc(String),
    /// A malformed datagram or frame header (dropped).
    BadRecord(String),
    /// The device status word changed to this value.
    Status(u32),
    /// Worth recording, not a fault (READCALINFO values, a bias command).
    Info(String),
    /// An instrument's own error report (an `error` event).
    Error(String),
}

/// Why a source stopped delivering.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub(super) enum SourceError {
    /// Could not reach the instrument (will be retried with backoff).
    #[error("{0}")]
    Connect(String),
    /// The connection was lost (reconnect).
    #[error("{0}")]
    Lost(String),
    /// Cannot go on at all (bad configuration, unreadable replay file).
    #[error("{0}")]
    Fatal(String),
}

/// Why a source could not be set up from its address (before it connects).
#[derive(Debug, thiserror::Error)]
pub(super) enum OpenError {
    /// The host name does not resolve.
    #[error("cannot resolve `{host}`: {source}")]
    Resolve {
        /// The host as given.
        host: String,
        /// What the resolver said.
        source: std::io::Error,
    },
    /// The host name resolves to nothing.
    #[error("`{0}` resolves to no address")]
    NoAddress(String),
    /// A byte-stream source given another kind of address.
    #[error("`{0}` is not tcp:// or serial://")]
    NotBytes(String),
    /// The replayed run's `meta.toml` cannot be read.
    #[error("replay: {0}")]
    ReplayMeta(#[from] crate::record::RecordError),
    /// The replayed run's streams cannot be opened.
    #[error(transparent)]
    Source(#[from] SourceError),
}

/// An instrument stream.
pub(super) trait Source: Send {
    /// The address, for messages.
    fn describe(&self) -> String;

    /// Reach the instrument (again). Errors are retried with backoff.
    fn connect(&mut self, notes: &mut Vec<Note>) -> impl Future<Output = Result<(), SourceError>> + Send;

    /// Wait for readings and append them to `out`; `Ok(false)` means the
    /// stream has ended for good (a replay at its end).
    fn read(
        &mut self,
        out: &mut Vec<Reading>,
        notes: &mut Vec<Note>,
    ) -> impl Future<Output = Result<bool, SourceError>> + Send;

    /// The run is stopping: append what the instrument already delivered
    /// and the source holds (an NI-DAQmx device's queued blocks), then stop
    /// it. Called once, on shutdown, before [`Source::stop`]; by default nothing.
    fn drain(&mut self, _out: &mut Vec<Reading>, _notes: &mut Vec<Note>) -> impl Future<Output = ()> + Send {
        async {}
    }

    /// Tell the instrument to stop (best effort), before the source is dropped.
    fn stop(&mut self) -> impl Future<Output = ()> + Send {
        async {}
    }

    /// A recorded stream is not live: a missing instrument is not retried.
    fn is_replay(&self) -> bool {
        false
    }
}
