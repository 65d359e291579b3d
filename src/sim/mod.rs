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
pub(crate) mod rng;
pub mod truth;
mod tunnel;
mod wire;

pub use calfile::{sim_cal_xml, write_sim_cal};
pub use faults::{FaultCounts, Faults};
pub use loadcell::LOADCELL_RATE_HZ;
pub use rig::{ClockStart, LoadcellProtocol, Rig, RigConfig, RigHandle, RigReport, Transport};
pub use tunnel::{AirModel, FlowState, SimSchedule, TUNNEL_RATE_HZ, TunnelModel, re_eff};

/// Not a stable API: the simulator's sample generators, for the tests that
/// make synthetic runs without the rig's sockets.
#[doc(hidden)]
pub mod bench_api {
    pub use super::loadcell::{LoadcellGen, LoadcellModel, LoadcellOut};
    pub use super::rng::Rng;
    pub use super::tunnel::{TunnelNoise, report};
}

impl From<&crate::plan::Schedule> for SimSchedule {
    /// The simulator's form of a `wtdaq-schedule/1` file read by [`crate::plan::load_schedule`].
    fn from(s: &crate::plan::Schedule) -> SimSchedule {
        SimSchedule {
            wind_off_s: s.wind_off_s,
            transition_s: s.transition_s,
            setpoints: s.setpoints.iter().map(|p| (p.q_pa, p.hold_s)).collect(),
        }
    }
}
