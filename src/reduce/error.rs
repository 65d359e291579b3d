//! What stops a reduction, typed.
//!
//! Every way [`reduce_campaign`](super::reduce_campaign) and
//! [`write_all`](super::write_all) can fail is a variant of
//! [`ReduceError`], naming the file (and the key, the option or the line)
//! and what was expected. An error of a lower layer (a run file that cannot
//! be read, a tunnel file that is not valid) is passed on as it is, its
//! message unchanged; an I/O error is kept as the source of the variant that
//! names the file.

use std::path::PathBuf;

use crate::config::ConfigError;
use crate::digest::HashError;
use crate::record::{CampaignPathError, RecordError};

/// A reduction that could not be done (see the module docs).
#[derive(Debug, thiserror::Error)]
pub enum ReduceError {
    /// A run's files cannot be read (the file and line are in the error).
    #[error(transparent)]
    Record(#[from] RecordError),
    /// A campaign path names no folder of runs.
    #[error(transparent)]
    CampaignPath(#[from] CampaignPathError),
    /// The tunnel file or the model catalogue is not valid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// An input file cannot be hashed for the provenance.
    #[error(transparent)]
    Hash(#[from] HashError),
    /// No campaign folder was given.
    #[error("no campaign folder given (expected at least one folder of runs)")]
    NoCampaign,
    /// The bin width is out of range.
    #[error("the bin width must be a number of seconds from 0.001 to 10, found {bin_s}")]
    BinWidth {
        /// The width asked for, s.
        bin_s: f64,
    },
    /// A key of `campaign.toml` naming a file is not a string.
    #[error(
        "{path}: key `{key}` is a {found} (`{value}`), expected a string: the path of the {what} file, relative to the campaign folder"
    )]
    CampaignKey {
        /// The `campaign.toml`.
        path: PathBuf,
        /// The key (`tunnel` or `models`).
        key: &'static str,
        /// The TOML type found.
        found: &'static str,
        /// The value found.
        value: String,
        /// What the file is (`tunnel`, `model catalogue`).
        what: &'static str,
    },
    /// `--tare MODEL_RUN=TARE_RUN` names no model run of the campaigns.
    #[error(
        "--tare {model_ref}={tare_ref}: `{model_ref}` is not a model run of the campaigns given (model runs: {known})"
    )]
    TareNotAModelRun {
        /// MODEL_RUN as given.
        model_ref: String,
        /// TARE_RUN as given.
        tare_ref: String,
        /// The model runs there are, `, `-separated (`none` when none).
        known: String,
    },
    /// Two `--tare` options give one model run two different tares.
    #[error(
        "--tare {model_ref}={tare_ref}: model run `{model_run}` already has --tare {run_id}={other_tare}; give one tare per model run"
    )]
    TwoTares {
        /// MODEL_RUN as given.
        model_ref: String,
        /// TARE_RUN as given.
        tare_ref: String,
        /// The model run (`CAMPAIGN/RUN` when several campaigns are reduced).
        model_run: String,
        /// Its run id.
        run_id: String,
        /// The tare it already has.
        other_tare: String,
    },
    /// A model run's reference area does not fit in the test section.
    #[error(
        "{path}: the model's reference area {area_m2} m² (key `{key}`) is not smaller than the test section's {section_m2:.4} m²; expected a model that fits in the tunnel"
    )]
    ModelTooBig {
        /// The run's `run.toml`.
        path: PathBuf,
        /// The reference area, m².
        area_m2: f64,
        /// The key it came from (`reference_area_m2` or `diameter_m`).
        key: &'static str,
        /// The test section's area, m².
        section_m2: f64,
    },
    /// A model run has no diameter, in its `run.toml` or the catalogue.
    #[error(
        "{path}: key `diameter_m` is missing and model `{model}` is not in the catalogue (expected the reference diameter in metres)"
    )]
    NoDiameter {
        /// The run's `run.toml`.
        path: PathBuf,
        /// The model's name.
        model: String,
    },
    /// `moment_centre_m` is not a distance.
    #[error(
        "{path}: key `moment_centre_m` is {value}, expected a distance in metres along the load cell's z axis"
    )]
    MomentCentre {
        /// The run's `run.toml`.
        path: PathBuf,
        /// The value found.
        value: String,
    },
    /// An output folder or file cannot be created or written.
    #[error("{path}: cannot {step}: {source}")]
    Write {
        /// The folder or file.
        path: PathBuf,
        /// `create` or `write`.
        step: &'static str,
        /// The cause.
        source: std::io::Error,
    },
    /// A results table cannot be created or written.
    #[error("{path}: cannot {step}: {source}")]
    Table {
        /// The table.
        path: PathBuf,
        /// `create` or `write`.
        step: &'static str,
        /// The cause.
        source: csv::Error,
    },
    /// The results cannot be put as JSON.
    #[error("{path}: cannot write the results as JSON: {source}")]
    Json {
        /// `results.json`.
        path: PathBuf,
        /// The cause.
        source: serde_json::Error,
    },
}
