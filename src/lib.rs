//! wtdaq: data acquisition and reduction for wind-tunnel force testing.
//!
//! The library does all the work; the `wtdaq` binary is a thin command line
//! over it (one file per subcommand in `cli/`). The reference experiment is
//! Shah (2019), NCSU: scaled Mars Tumbleweed models on a sting behind an ATI
//! Gamma six-axis load cell in the NCSU subsonic tunnel. The fixed formats
//! are in `docs/` (run format, protocols, axes, results table).
//!
//! - [`units`], [`air`], [`frames`]: physics as small pure functions, SI inside.
//! - [`config`]: the tunnel file and the model catalogue.
//! - [`protocol`]: the instruments' wire protocols, shared by [`acquire`] and [`sim`].
//! - [`record`]: the `wtdaq-run/1` run format, streaming reader and writer.
//! - [`reduce`]: runs to coefficient-vs-Reynolds tables with uncertainties.
//! - [`archive`]: campaigns exported to Parquet (docs/archive.md), read back by `reduce`.

pub mod acquire;
pub mod air;
pub mod archive;
pub mod calibration;
pub mod config;
pub mod correlations;
pub mod demo;
pub mod digest;
pub mod frames;
pub mod lvm;
pub mod plan;
pub mod progress;
pub mod protocol;
pub mod record;
pub mod reduce;
pub mod report;
pub mod sim;
pub mod units;
