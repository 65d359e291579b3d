//! Acquisition: the instruments' transports and the `wtdaq acquire` daemon.
//!
//! A run is recorded from two streams at once, the six-axis load cell and
//! the tunnel's q/T/ρ/v, over the transports and protocols of docs/contracts.md §2:
//!
//! | file | concern |
//! |---|---|
//! | `uri` | instrument addresses (`serial://`, `tcp://`, `netft://`, `replay:`), parsed once into an [`Instrument`] ([`Uri`]) |
//! | `netft` | ATI Net F/T / Axia over UDP, READCALINFO over TCP |
//! | `bytes` | TCP and serial transports with their decoders |
//! | `replay` | a recorded run played back through the same pipeline |
//! | `daqmx` | an NI DAQ device's analog inputs through NI-DAQmx, loaded at run time |
//! | `source` | the `Source` trait every stream implements |
//! | `seq` | wrap-safe sequence numbers and the reorder window |
//! | `clock` | the run's one clock: time from sequence numbers |
//! | `stream` | the per-stream pipeline (gauge stage, event limiter), the queue's sink, the task that reconnects |
//! | `live` | the operator's live console over HTTP ([`ConsoleSetup`]), schedule-driven runs |
//! | `recorder` | the single writer of the run, flushes, live 20 Hz means ([`Live`]) |
//! | `status` | counters and the status line |
//! | `shutdown` | stopping cleanly on `--duration`, SIGINT, SIGTERM |
//! | `daemon` | putting it together: [`acquire`] |
//!
//! The daemon's diagnostics (connections, retries, reconnects, flushes, the
//! shutdown steps) go through `tracing`, never per sample; the command line
//! shows them on stderr as `WTDAQ_LOG` asks (docs/acquisition.md).
//!
//! The codecs (what the bytes mean) are in [`crate::protocol`], pure
//! functions and state machines with no I/O shared with the simulator; the
//! transports here are tested against loopback peers in `tests/acquire_*.rs`.

mod bytes;
mod clock;
mod daemon;
mod daqmx;
mod error;
pub(crate) mod live;
mod netft;
mod recorder;
mod replay;
mod seq;
mod shutdown;
mod source;
mod status;
mod stream;
mod uri;
mod warning;

pub use daemon::{AcquireConfig, AcquireSummary, acquire, refuse_recorded};
pub use daqmx::{
    AddressError as DaqmxAddressError, DaqmxAddress, DaqmxError, DaqmxRole, LoadError as DaqmxLoadError,
    Scaled, SetupError as DaqmxSetupError, Terminal, TunnelScale,
};
pub use error::AcquireError;
pub use live::{
    ConsoleSetup, ConsoleSummary, DEFAULT_ADDR as DEFAULT_LIVE_ADDR, SetpointState, check_live,
    planned_vs_taken, preflight,
};
pub use recorder::{Live, RecorderSummary};
pub use status::StatsSnapshot;
pub use uri::{BiasMode, Format, Instrument, NetftSetup, StreamSetup, Uri, UriError, sim_params};
pub use warning::{ConsoleWarning, ConsoleWarningKind};

/// The acquisition pipeline's pieces, without the sockets: the decoders,
/// the readings and notes they yield, the run clock, the stream statistics
/// and the pipeline itself. Public for the benches (`benches/acquire.rs`
/// drives the pipeline without sockets) and the tests that exercise a
/// decoder or a reading directly; not a stable API.
#[doc(hidden)]
pub mod pipeline_parts {
    pub use super::bytes::{
        AtiAsciiDecoder, Decoder, GaugeFrameDecoder, GaugeTextDecoder, TunnelTextDecoder,
    };
    pub use super::clock::RunClock;
    pub use super::source::{Note, Reading};
    pub use super::status::StreamStats;
    pub use super::stream::{Event, GaugeCal, Msg, Pipeline, StreamCfg, StreamKind};
}
