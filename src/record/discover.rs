//! Run discovery: which sub-folders of a campaign folder are runs.
//!
//! A run is a sub-folder holding a `run.toml` that is a regular file. Every
//! other sub-folder is handed back too, with what its `run.toml` is when it
//! is there but not a regular file, so the caller can name it: a run that is
//! not reduced or exported is never silent. It lives with the run format
//! because both the reduction and the Parquet export list a campaign's runs.

use std::path::{Path, PathBuf};

use super::CampaignPathError;

/// A sub-folder that is not a run, and what its `run.toml` is when it is
/// there but not a regular file (`None`: there is no `run.toml`).
pub(crate) type NotARunFolder = (PathBuf, Option<&'static str>);

/// The run folders of the campaign folder `dir`, sorted by name, and every
/// other sub-folder, sorted by name. Fails when `dir` is not a folder or
/// holds no run.
pub(crate) fn find_run_folders(dir: &Path) -> Result<(Vec<PathBuf>, Vec<NotARunFolder>), CampaignPathError> {
    let path = || dir.to_owned();
    if std::fs::symlink_metadata(dir).is_err() {
        return Err(CampaignPathError::Missing { path: path() });
    }
    if !dir.is_dir() {
        return Err(CampaignPathError::NotAFolder { path: path() });
    }
    let list = |source| CampaignPathError::CannotList { path: path(), source };
    let mut runs = Vec::new();
    let mut skipped = Vec::new();
    for e in std::fs::read_dir(dir).map_err(list)? {
        let p = e.map_err(list)?.path();
        if !p.is_dir() {
            continue;
        }
        let toml = p.join(super::RUN_TOML);
        if toml.is_file() {
            runs.push(p);
        } else {
            let what = super::special_file_kind(&toml);
            skipped.push((p, what));
        }
    }
    runs.sort();
    skipped.sort_by(|a, b| a.0.cmp(&b.0));
    if runs.is_empty() {
        return Err(CampaignPathError::NoRuns { path: path() });
    }
    Ok((runs, skipped))
}
