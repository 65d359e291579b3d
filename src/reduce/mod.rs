//! Reduction: recorded runs to coefficient-vs-Reynolds tables.
//!
//! The method (docs/reduction.md) follows Shah (2019) §3.1.8 step by step,
//! each step a small pure function in its own file:
//!
//! 1. `bins`: one streaming pass over each run's files into 0.1 s bins
//!    (sums, extremes, counts): the sufficient statistics of everything
//!    after, so memory is bounded whatever the run's length.
//! 2. `plateau`: the steady holds of q, found on the tunnel trace (or
//!    taken from `mark` events), transitions and settling left out; the
//!    wind-off windows at both ends.
//! 3. `drift`: the load-cell zero at each wind-off window, removed by
//!    linear interpolation in time (thermal drift).
//! 4. `stats`: per-plateau means with their standard errors by batch
//!    means (10 kHz samples are strongly autocorrelated).
//! 5. `tare`: the sting-alone run reduced the same way and interpolated
//!    linearly in q at each model point (eq. 3.10).
//! 6. `coefficients`: rotation to the tunnel frame (eqs. 3.7–3.9), C = F/(qS)
//!    (eq. 3.11), Sutherland viscosity, Re_test and Re_eff = TF·Re_test
//!    (eqs. 3.1, 3.4), and the GUM uncertainty of every coefficient.
//!
//! `campaign` ties these together over a campaign folder ([`reduce_campaign`]): `runs` finds
//! the runs and the configuration, `run` reduces each run (in parallel),
//! `tare_match` gives each model run its tare, `points` its points, and
//! `inputs` lists the files for provenance. What is worth saying is a
//! typed [`Warning`]; what stops it is a typed [`ReduceError`]. `output` writes `results.csv` and `diagnostics.csv` ([`write_all`]).

pub(crate) mod bins;
pub(crate) mod campaign;
mod campaign_setup;
mod clock;
mod coefficients;
mod drift;
mod error;
mod hold;
mod inputs;
pub(crate) mod live;
pub(crate) mod output;
pub(crate) mod plateau;
pub(crate) mod points;
pub(crate) mod run_reduction;
pub(crate) mod stats;
pub(crate) mod tare;
mod tare_match;
mod warning;

pub use bins::{Binned, Gap, LoadcellBin, Rejected, TunnelBin};
pub use campaign::{CampaignResult, CampaignSource, ReduceOptions, reduce_campaign, reduce_campaigns};
pub use coefficients::PointResult;
pub use drift::{DriftLine, Zero};
pub use error::ReduceError;
pub use hold::shortest_hold_s;
pub use inputs::InputFile;
pub use output::{RESULTS_COLUMNS, summary_table, write_all};
pub use plateau::{GapCut, MARKS_KEY, MarkMode, Plateau, PlateauKind, PlateauNote, PlateauSource};
pub use points::PointGeometry;
pub use run_reduction::{ModelGeometry, RunInventory, RunReduction, reduce_run};
pub use tare::{TareCurve, TarePoint, TareStatus, TareValue};
pub use warning::{MissingZero, NotARun, RunRef, Stream, TareSource, Warning};
