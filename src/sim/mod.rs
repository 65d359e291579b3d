//! `wtdaq sim`: a virtual wind tunnel and six-axis load cell.
//!
//! The simulator stands in for the NCSU rig of Shah (2019) so that the whole
//! pipeline — acquisition, reduction, report — can be run and tested without
//! a tunnel. It speaks the instruments' own wire protocols (docs/contracts.md §2) on
//! loopback sockets and pseudo-terminals, so the acquisition daemon takes it
//! for hardware, and it knows the ground truth its data were made from, so a
//! reduction of its data can be checked against that truth.
//!
//! - [`truth`]: the coefficients of each model as functions of Re_eff, the sting's drag.
//! - `tunnel`: q through a set-point schedule, temperature drift, density.
//! - `loadcell`: forces to the sensor frame to gauge volts, with the ills of a real bridge.
//! - `calfile`: the synthetic `.cal` file of the virtual Gamma.
//! - `wire`: counts from forces and damage in transit; the encoders themselves
//!   are the shared ones of [`crate::protocol`].
//! - `faults`: lost samples, corrupted frames, disconnects, and their tally.
//! - `rig`: the servers and the handle the demo and the tests drive ([`Rig`], [`RigHandle`]).
//!
//! See docs/sim.md for a walk-through.

mod calfile;
mod faults;
mod loadcell;
mod rig;
pub mod truth;
mod tunnel;
mod wire;

/// The seeded generator, at the bottom layer so tests below the simulator
/// can draw from it too.
pub(crate) use crate::rng;

pub use calfile::{sim_cal_xml, write_sim_cal};
pub use faults::{FaultCounts, Faults, FaultsError};
pub use loadcell::LOADCELL_RATE_HZ;
pub use rig::{
    ClockStart, LoadcellProtocol, Rig, RigConfig, RigError, RigHandle, RigReport, Transport, UnknownChoice,
};
pub use tunnel::{AirModel, FlowState, ScheduleError, SimSchedule, TUNNEL_RATE_HZ, TunnelModel, re_eff};

/// The simulator's sample generators and its seeded generator, without the
/// rig's sockets: public for the tests that make synthetic runs from them;
/// not a stable API.
#[doc(hidden)]
pub mod generators {
    pub use super::loadcell::{LoadcellGen, LoadcellModel, LoadcellOut};
    pub use super::rng::Rng;
    pub use super::tunnel::{TunnelNoise, report};
}
