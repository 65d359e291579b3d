//! The campaigns a command was given, each once.
//!
//! A campaign is a folder, and one folder has many spellings: `runs/demo`,
//! `./runs/demo/`, `runs/../runs/demo`, or a symbolic link to it. Reducing
//! each spelling as its own campaign would count every point twice (a
//! 3-point campaign giving 6 points). [`distinct_campaigns`] resolves each
//! path to the folder it names (`std::fs::canonicalize`), keeps the first
//! spelling of each folder and says which ones it merged; a path that does
//! not exist is an error that says so.

use std::fmt;
use std::path::{Path, PathBuf};

/// A campaign path that cannot be used: it names no folder, or a folder
/// that holds no run (from [`distinct_campaigns`] and run discovery).
#[derive(Debug, thiserror::Error)]
pub enum CampaignPathError {
    /// Nothing is there.
    #[error(
        "{path}: does not exist (expected a campaign folder of runs, each with a run.toml, or a Parquet archive)"
    )]
    Missing {
        /// The path as given.
        path: PathBuf,
    },
    /// The path cannot be resolved (permissions, a loop of links …).
    #[error("{path}: cannot be resolved to a folder: {source}")]
    Unresolved {
        /// The path as given.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The path is there but is not a folder.
    #[error("{path}: not a campaign folder (expected a folder of runs, each with a run.toml)")]
    NotAFolder {
        /// The path as given.
        path: PathBuf,
    },
    /// The folder cannot be listed.
    #[error("{path}: cannot list: {source}")]
    CannotList {
        /// The folder.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The folder holds no run.
    #[error("{path}: no runs found (expected sub-folders with a run.toml)")]
    NoRuns {
        /// The folder.
        path: PathBuf,
    },
}

/// A campaign given more than once, under another spelling.
#[derive(Debug, Clone, PartialEq)]
pub struct SameCampaign {
    /// The later spelling, left out.
    pub given: PathBuf,
    /// The first spelling, kept.
    pub kept: PathBuf,
    /// The folder both name.
    pub folder: PathBuf,
}

impl fmt::Display for SameCampaign {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "campaign {} is {} again (both name {}); it is reduced once",
            self.given.display(),
            self.kept.display(),
            self.folder.display()
        )
    }
}

/// The campaigns `paths` name, each once, in the order given (first spelling
/// kept), and the spellings merged into an earlier one.
pub fn distinct_campaigns(paths: &[PathBuf]) -> Result<(Vec<PathBuf>, Vec<SameCampaign>), CampaignPathError> {
    let mut kept: Vec<(PathBuf, PathBuf)> = Vec::new();
    let mut merged = Vec::new();
    for p in paths {
        let folder = canonical(p)?;
        match kept.iter().find(|(_, f)| *f == folder) {
            Some((first, _)) => merged.push(SameCampaign { given: p.clone(), kept: first.clone(), folder }),
            None => kept.push((p.clone(), folder)),
        }
    }
    Ok((kept.into_iter().map(|(p, _)| p).collect(), merged))
}

fn canonical(p: &Path) -> Result<PathBuf, CampaignPathError> {
    // `symlink_metadata` sees a dangling link, which `canonicalize` calls missing.
    if std::fs::symlink_metadata(p).is_err() {
        return Err(CampaignPathError::Missing { path: p.to_owned() });
    }
    std::fs::canonicalize(p).map_err(|source| match source.kind() {
        std::io::ErrorKind::NotFound => CampaignPathError::Missing { path: p.to_owned() },
        _ => CampaignPathError::Unresolved { path: p.to_owned(), source },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_spelling_of_one_folder_is_one_campaign() {
        let tmp = tempfile::tempdir().unwrap();
        let a = tmp.path().join("a");
        let b = tmp.path().join("b");
        std::fs::create_dir_all(&a).unwrap();
        std::fs::create_dir_all(&b).unwrap();
        let link = tmp.path().join("link-to-a");
        std::os::unix::fs::symlink(&a, &link).unwrap();
        let given = vec![
            a.clone(),
            b.clone(),
            tmp.path().join("./a/"),
            tmp.path().join("b/../a"),
            link.clone(),
            b.join("."),
        ];
        let (dirs, merged) = distinct_campaigns(&given).unwrap();
        assert_eq!(dirs, vec![a.clone(), b.clone()]);
        assert_eq!(merged.len(), 4);
        assert!(merged.iter().take(3).all(|m| m.kept == a));
        assert_eq!(merged[3].kept, b);
        assert!(
            merged[2].to_string().contains("link-to-a") && merged[2].to_string().contains("reduced once")
        );
    }

    #[test]
    fn a_missing_folder_is_said_to_not_exist() {
        let tmp = tempfile::tempdir().unwrap();
        let e = distinct_campaigns(&[tmp.path().join("nope")]).unwrap_err().to_string();
        assert!(e.contains("nope: does not exist"), "{e}");
        let dangling = tmp.path().join("dangling");
        std::os::unix::fs::symlink(tmp.path().join("gone"), &dangling).unwrap();
        let e = distinct_campaigns(&[dangling]).unwrap_err().to_string();
        assert!(e.contains("dangling: does not exist"), "{e}");
    }
}
