//! What stops the virtual rig from starting, typed.

use std::path::PathBuf;

use crate::sim::{FaultsError, ScheduleError};

/// A rig that could not start: a setting it cannot run (named, with what is
/// expected), or a socket, pseudo-terminal, file or thread it could not make.
#[derive(Debug, thiserror::Error)]
pub enum RigError {
    /// The schedule is not valid.
    #[error("schedule: {0}")]
    Schedule(#[source] ScheduleError),
    /// The load-cell faults are not valid.
    #[error("load-cell faults: {0}")]
    LoadcellFaults(#[source] FaultsError),
    /// The tunnel faults are not valid.
    #[error("tunnel faults: {0}")]
    TunnelFaults(#[source] FaultsError),
    /// The speed is not a positive number.
    #[error("speed {speed} must be a positive number")]
    Speed {
        /// The speed given.
        speed: f64,
    },
    /// The model has no simulated aerodynamics.
    #[error("model {model:?} has no simulated aerodynamics; choose one of {known:?}")]
    NoAerodynamics {
        /// The model given.
        model: String,
        /// The models the simulator knows.
        known: &'static [&'static str],
    },
    /// A mounting angle is not finite.
    #[error("{name} must be a finite angle in degrees")]
    Angle {
        /// `alpha` or `beta`.
        name: &'static str,
    },
    /// No diameter was given and the catalogue does not know the model.
    #[error("model {model:?} is not in the catalogue")]
    UnknownModel {
        /// The model given.
        model: String,
    },
    /// The synthetic calibration file cannot be written.
    #[error("writing {path}: {source}")]
    WriteCal {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A socket, the runtime or a thread of the rig cannot be made.
    #[error("cannot {what}: {source}")]
    Io {
        /// What, e.g. `bind the tunnel's TCP socket`.
        what: &'static str,
        /// The cause.
        source: std::io::Error,
    },
    /// A pseudo-terminal of a serial instrument cannot be made.
    #[error("{what}: {source}")]
    Pty {
        /// The step, e.g. `opening a pseudo-terminal pair`.
        what: &'static str,
        /// The cause.
        source: serialport::Error,
    },
    /// The pseudo-terminal made has no name to open it by.
    #[error("the pseudo-terminal has no name")]
    PtyUnnamed,
    /// The `pty` transport on a system without Unix pseudo-terminals.
    #[error("the pty transport needs a Unix pseudo-terminal; on this system use transport tcp")]
    NoPty,
    /// The simulator thread ended before it said where it listens.
    #[error("the simulator thread ended before it bound its sockets")]
    ThreadEnded,
}

/// The error of an I/O step `what` of the rig.
pub(super) fn io(what: &'static str) -> impl FnOnce(std::io::Error) -> RigError {
    move |source| RigError::Io { what, source }
}
