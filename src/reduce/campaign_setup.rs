//! Finding a campaign's runs and its configuration.
//!
//! Runs are the sub-folders of a campaign holding a `run.toml` (found by
//! `record`'s run discovery), or the runs of a Parquet archive; every other
//! sub-folder is named in a warning, so a run that is not reduced is never
//! silent. The tunnel configuration
//! comes from (first found) the command line, the campaign's
//! `campaign.toml` key `tunnel`, or the built-in NCSU tunnel; the model
//! catalogue from `campaign.toml`'s `models` or the built-in one. A run's
//! load-cell range (the bound of a physical sample and of saturation) comes
//! from its calibration file when one can be read.

use std::path::{Path, PathBuf};

use crate::config::{ModelCatalogue, TunnelConfig};
use crate::record::{self, RunMeta};

use super::campaign::ReduceOptions;
use super::error::ReduceError;
use super::warning::{NotARun, Warning};

/// The run folders of a campaign, sorted by name, and a warning for each
/// other sub-folder (one without a `run.toml`, or whose `run.toml` is not a
/// regular file), naming it: a run that is not reduced is never silent.
pub(crate) fn find_runs_explained(dir: &Path) -> Result<(Vec<PathBuf>, Vec<Warning>), ReduceError> {
    if let Some(runs) = crate::record::read::parquet::run_dirs(dir)? {
        return Ok((runs, Vec::new())); // a Parquet archive: `<archive>/<run_id>` per run
    }
    let (runs, skipped) = record::find_run_folders(dir)?;
    let warnings = skipped
        .into_iter()
        .map(|(folder, what)| {
            let reason = match what {
                Some(what) => NotARun::SpecialRunToml(what.to_owned()),
                None => NotARun::NoRunToml,
            };
            Warning::FolderNotReduced { folder, reason }
        })
        .collect();
    Ok((runs, warnings))
}

/// The load cell's rated range of a run, N and N·m: the `max` of its
/// calibration file (run.toml `calibration`, looked up as written, then
/// beside the run and in the campaign folder) when it can be read, else the
/// tunnel file's `loadcell_range_*`. The second value says which.
pub(super) fn loadcell_range(
    meta: &RunMeta,
    run_dir: &Path,
    tunnel: &TunnelConfig,
) -> ([f64; 6], Option<PathBuf>) {
    if let Some(cal) = &meta.calibration {
        let p = Path::new(cal);
        let mut candidates = vec![p.to_path_buf(), run_dir.join(p)];
        if let Some(parent) = run_dir.parent() {
            candidates.push(parent.join(p));
        }
        for c in candidates {
            if c.is_file()
                && let Ok(cal) = crate::calibration::Calibration::load(&c)
            {
                let r = cal.max_si();
                if r.iter().all(|x| x.is_finite() && *x > 0.0) {
                    return (r, Some(c));
                }
            }
        }
    }
    (tunnel.range6(), None)
}

/// Campaign-level configuration: tunnel, where it came from, and model catalogue.
pub(crate) fn campaign_config(
    dir: &Path,
    opts: &ReduceOptions,
) -> Result<(TunnelConfig, String, ModelCatalogue), ReduceError> {
    let ctoml = dir.join(record::CAMPAIGN_TOML);
    let table = if ctoml.exists() { Some(record::read_table(&ctoml)?) } else { None };
    for k in ["tunnel", "models"] {
        if let Some(v) = table.as_ref().and_then(|t| t.get(k))
            && !v.is_str()
        {
            return Err(ReduceError::CampaignKey {
                path: ctoml,
                key: k,
                found: v.type_str(),
                value: v.to_string(),
                what: if k == "tunnel" { "tunnel" } else { "model catalogue" },
            });
        }
    }
    let key = |k: &str| table.as_ref().and_then(|t| t.get(k)).and_then(|v| v.as_str()).map(|s| dir.join(s));
    let tunnel_path = opts.tunnel.clone().or_else(|| key("tunnel"));
    let (tunnel, source) = match tunnel_path {
        Some(p) => (TunnelConfig::load(&p)?, p.display().to_string()),
        None => (TunnelConfig::ncsu(), "built-in calibration/ncsu-subsonic.toml".to_owned()),
    };
    let models = match opts.models.clone().or_else(|| key("models")) {
        Some(p) => ModelCatalogue::load(&p)?,
        None => ModelCatalogue::builtin(),
    };
    Ok((tunnel, source, models))
}
