//! Provenance: every file a reduction's results depend on, with its size
//! and (when asked, for the report) its SHA-256, so a result can be traced
//! to the exact bytes it came from.

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::record;

use super::campaign::Loaded;
use super::error::ReduceError;

/// A file the results depend on, with its hash (provenance).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct InputFile {
    /// Path.
    pub path: PathBuf,
    /// Size, bytes.
    pub bytes: u64,
    /// SHA-256, hex (empty unless [`super::ReduceOptions::hash_inputs`]).
    pub sha256: String,
}

impl InputFile {
    /// The file at `path`, hashed (with [`crate::digest::sha256_file`]).
    pub(crate) fn hashed(path: &Path) -> Result<InputFile, crate::digest::HashError> {
        let (sha256, bytes) = crate::digest::sha256_file(path)?;
        Ok(InputFile { path: path.to_owned(), bytes, sha256 })
    }
}

/// The input files of the campaigns: the tunnel file given on the command
/// line, each campaign's `campaign.toml` (and archive files), and each
/// run's files; hashed in parallel if `hash`.
pub(super) fn input_files(
    tunnel: Option<&Path>,
    loaded: &[Loaded],
    hash: bool,
) -> Result<Vec<InputFile>, ReduceError> {
    let mut files: Vec<PathBuf> = tunnel.map(Path::to_owned).into_iter().collect();
    for l in loaded {
        let ctoml = l.source.dir.join(record::CAMPAIGN_TOML);
        if ctoml.is_file() {
            files.push(ctoml);
        }
        if crate::record::read::parquet::is_archive(&l.source.dir) {
            let ids: Vec<_> = l.runs.iter().map(|r| &r.meta.run_id).collect();
            files.extend(crate::record::read::parquet::input_files(&l.source.dir, &ids));
        }
        for r in &l.runs {
            for f in [record::RUN_TOML, record::LOADCELL_CSV, record::TUNNEL_CSV, record::EVENTS_CSV] {
                let p = r.dir.join(f);
                if p.is_file() {
                    files.push(p);
                }
            }
        }
    }
    if hash {
        return Ok(files.par_iter().map(|p| InputFile::hashed(p)).collect::<Result<_, _>>()?);
    }
    Ok(files
        .into_iter()
        .map(|path| {
            let bytes = std::fs::metadata(&path).map_or(0, |m| m.len());
            InputFile { path, bytes, sha256: String::new() }
        })
        .collect())
}
