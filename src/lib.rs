//! wtdaq: data acquisition and reduction for wind-tunnel force testing.
//!
//! The library does all the work; the `wtdaq` binary is a thin command line
//! over it (one file per subcommand in `cli/`). The reference experiment is
//! Shah (2019), NCSU: scaled Mars Tumbleweed models on a sting behind an ATI
//! Gamma six-axis load cell in the NCSU subsonic tunnel. The fixed formats
//! are in `docs/contracts.md` (run format, protocols, axes, results table).
//!
//! # The data flow
//!
//! ```text
//!  instrument ──bytes──▶ decoder ──readings──▶ pipeline ──samples, events──▶ recorder ──▶ run folder
//!  (load cell, tunnel)   protocol::*           acquire::stream             acquire::recorder  record::*
//!                                                                                            │
//!          report::write_report ◀──results── reduce::reduce_campaigns ◀──bins── reduce::bins ┘
//!          figures + report.html             results.csv, diagnostics.csv     (CSV, or archive::*)
//! ```
//!
//! 1. **Instrument → decoder.** A transport (`acquire::bytes`: TCP or
//!    serial; `acquire::netft`: UDP) hands bytes to a pure decoder of
//!    [`protocol`] (Net F/T RDT, gauge frames, ATI ASCII, tunnel text), which
//!    yields readings and notes (bad line, CRC failure) and never panics.
//! 2. **Decoder → pipeline.** `acquire::stream` turns readings into
//!    samples: sequence numbers and gaps (`acquire::seq`), the run's clock
//!    (`acquire::clock`), gauge calibration and bias ([`calibration`]),
//!    saturation, rate-limited events ([`record::EventKind`]).
//! 3. **Pipeline → recorder → run folder.** One task writes the run
//!    ([`record::RunWriter`]): `run.toml`, `loadcell.csv`, `tunnel.csv`,
//!    `events.csv`, flushed every second, so a killed recorder leaves a
//!    readable run. The live console (`acquire::live`) watches the same
//!    samples and reduces them as they come, through `reduce::live`. [`sim`] plays the
//!    instruments on loopback; [`import`] brings recordings made by other tools
//!    (LabVIEW, CSV tables) into the same format.
//! 4. **Run folder → reduction.** [`reduce`] bins each run in one streaming
//!    pass (from CSV, or from a Parquet export of [`archive`]), finds the
//!    steady holds, removes drift and the sting tare, rotates by the DCMs of
//!    [`frames`], forms C = F/(qS) and Re with [`air`] and [`units`], and
//!    gives every coefficient its GUM uncertainty.
//! 5. **Results → report.** [`report`] draws the figures and writes a
//!    self-contained HTML page with the provenance (every input's SHA-256,
//!    [`digest`]); [`plan`] works backwards from full-scale conditions to
//!    the test matrix the tunnel must run.
//!
//! Long offline work tells its progress through [`progress`]; the CLI
//! draws it. Configuration (the tunnel file, the model catalogue) is
//! [`config`]; published sphere curves are [`correlations`].
//!
//! # The layers
//!
//! Each module names only the modules on the layers below its own, so no
//! two modules name each other and a change low down never needs one
//! higher up. A unit test (`src/layers.rs`, the one place the table is
//! kept) reads every source file and fails on a reference that points
//! sideways or up.
//!
//! ```text
//!  cli/ (the binary)  demo                      top: the commands
//!  ─────────────────────────────────────────────────────────────────────
//!  acquire            daemon, recorder, live console
//!      │ (reaches reduce only through reduce::live, the live points)
//!  report             figures, HTML page
//!  reduce             bins, plateaus, tare, coefficients, uncertainty
//!  plan  sim  lvm  archive
//!                     planning, simulator, importers, Parquet export
//!  record             the run format: write, read, run discovery, file names
//!  config  calibration  protocol
//!                     tunnel and model files, ATI .cal files, wire protocols
//!  air  frames  correlations  digest  progress  warning  rng
//!                     leaves: physics, axes, curves, hashing, progress,
//!                     warnings, randomness
//!  units              units and their conversions
//! ```
//!
//! # Errors and warnings
//!
//! One error style: every library function that can fail returns a typed
//! error of its layer or module (`thiserror`), each variant naming the
//! file, line, field or option and what was expected, and keeping the
//! underlying error as its source (`record::RecordError`,
//! `reduce::ReduceError`, `report::ReportError`, `archive::ExportError`,
//! `acquire::AcquireError`, `sim::RigError`, `demo::DemoError`, …). Only the
//! binary's `cli/` uses `anyhow`, to add context; it prints an error once,
//! with each of its causes said once. No library error is a bare `String`.
//! `src/layers.rs` (`one_error_style`) checks both.
//!
//! One warning style: each layer's warnings are a type of their own with a
//! kind and a sentence ([`warning::Warn`]: `reduce::Warning`,
//! `plan::PlanWarning`, `report::ReportWarning`, `archive::ExportWarning`,
//! `acquire::ConsoleWarning`, `import::ImportWarning`), and a person sees
//! each as [`warning::line`] (`warning: SENTENCE`): every subcommand, the
//! live console's pre-flight; the report page lists the sentences. The
//! contract is docs/contracts.md §12.
//!
//! One edge is pending: `reduce` reads Parquet archives through
//! `archive` (allowed below it) until reading every stream moves into
//! `record`.

// The public surface is the re-exports of each concept module: an item no
// outside user can reach is `pub(crate)` or narrower, and every type a public
// signature names can be named (so it is documented).
#![warn(unnameable_types)]
#![warn(unreachable_pub)]
#![warn(missing_docs)]

pub mod acquire;
pub mod air;
pub mod archive;
pub mod calibration;
pub mod config;
pub mod correlations;
pub mod demo;
pub mod digest;
pub mod frames;
pub mod import;
pub mod plan;
pub mod progress;
pub mod protocol;
pub mod record;
pub mod reduce;
pub mod report;
mod rng;
pub mod sim;
pub mod units;
pub mod warning;

#[cfg(test)]
mod layers;
