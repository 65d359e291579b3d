//! The files a report wrote, listed in its folder, so that a report folder
//! holds only the current report.
//!
//! `wtdaq report --out DIR` into a folder that already holds a report would
//! otherwise leave the old figures beside the new ones (a run that is gone,
//! a model renamed), and the page would no longer be the folder. Each report
//! therefore writes [`NAME`], one relative path a line, listing every file
//! it wrote. The next report into the folder removes exactly those files
//! (and nothing else: a file the user put there stays), then writes its own.
//! A file the report would write that no earlier report listed, or anything
//! in `figures/` that no earlier report listed, is not ours to replace: the
//! report is refused before anything is written or removed, naming the file.
//!
//! The manifest is written before the first file (listing the old files and
//! the new), so a report that fails halfway leaves a folder the next report
//! can still clean.

use std::collections::BTreeSet;
use std::path::{Component, Path};

use super::error::ReportError;

/// The manifest's file name.
pub const NAME: &str = "report-files.txt";

/// The tables the reduction writes into a report folder (`reduce::output::write_all`).
pub(super) const TABLES: [&str; 4] = ["results.csv", "diagnostics.csv", "runs.csv", "results.json"];

const HEADER: &str = "# The files wtdaq report wrote into this folder, one a line. The next report into this \
                      folder removes them (and only them) before writing its own.\n";

/// A manifest entry that is a plain relative path inside the folder.
fn safe(rel: &str) -> bool {
    let p = Path::new(rel);
    !rel.is_empty() && p.components().all(|c| matches!(c, Component::Normal(_)))
}

/// The paths an earlier report listed (unsafe entries are ignored, never removed).
fn read(dir: &Path) -> Result<BTreeSet<String>, ReportError> {
    let path = dir.join(NAME);
    match std::fs::read_to_string(&path) {
        Ok(text) => Ok(text
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty() && !l.starts_with('#') && safe(l))
            .map(str::to_owned)
            .collect()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(BTreeSet::new()),
        Err(source) => Err(ReportError::Io { path, step: "read the earlier report's list of files", source }),
    }
}

fn write(dir: &Path, files: &BTreeSet<String>) -> Result<(), ReportError> {
    let path = dir.join(NAME);
    let mut text = String::from(HEADER);
    for f in files {
        text.push_str(f);
        text.push('\n');
    }
    std::fs::write(&path, text).map_err(|source| ReportError::Io { path, step: "write", source })
}

/// The tables `wtdaq reduce --out` writes, which a report into the same
/// folder rewrites.
const REDUCE_TABLES: &[&str] = &["results.csv", "results.json", "diagnostics.csv", "runs.csv"];

/// Make `dir` ready for a report that writes `planned` (relative paths):
/// refuse a file that is in the way and not an earlier report's, then list
/// old and new files in the manifest and remove the old ones.
pub(super) fn prepare(dir: &Path, planned: &[String]) -> Result<(), ReportError> {
    if dir.exists() && !dir.is_dir() {
        return Err(ReportError::NotAFolder { path: dir.to_owned() });
    }
    let old = read(dir)?;
    // The reduction's own tables (what `wtdaq reduce --out` writes there) are
    // the report's too, and are rewritten, not refused.
    let foreign = |rel: &str| {
        let p = dir.join(rel);
        p.symlink_metadata().is_ok() && !old.contains(rel) && !REDUCE_TABLES.contains(&rel)
    };
    let mut in_the_way: Vec<String> = planned.iter().filter(|r| foreign(r)).cloned().collect();
    if let Ok(entries) = std::fs::read_dir(dir.join("figures")) {
        for e in entries.flatten() {
            let rel = format!("figures/{}", e.file_name().to_string_lossy());
            if !old.contains(&rel) && !in_the_way.contains(&rel) {
                in_the_way.push(rel);
            }
        }
    }
    if !in_the_way.is_empty() {
        in_the_way.sort();
        return Err(ReportError::FilesInTheWay { dir: dir.to_owned(), files: in_the_way });
    }
    std::fs::create_dir_all(dir).map_err(|source| ReportError::Io {
        path: dir.to_owned(),
        step: "create",
        source,
    })?;
    let mut both = old.clone();
    both.extend(planned.iter().cloned());
    write(dir, &both)?;
    for rel in &old {
        let p = dir.join(rel);
        // Only files (or links, not what they point to); a folder is never removed.
        match p.symlink_metadata() {
            Ok(m) if !m.is_dir() => std::fs::remove_file(&p).map_err(|source| ReportError::Io {
                path: p.clone(),
                step: "remove the earlier report's file",
                source,
            })?,
            _ => {}
        }
    }
    Ok(())
}

/// List exactly the files this report wrote.
pub(super) fn finish(dir: &Path, written: &[String]) -> Result<(), ReportError> {
    write(dir, &written.iter().cloned().collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_plain_relative_paths_are_trusted() {
        assert!(safe("figures/run_a.png") && safe("report.html"));
        for bad in ["", "/etc/passwd", "../x", "figures/../../x", "./x"] {
            assert!(!safe(bad), "{bad}");
        }
    }

    #[test]
    fn a_second_report_removes_the_first_ones_files_and_nothing_else() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path().join("out");
        let first = vec!["report.html".to_owned(), "figures/run_old.png".to_owned()];
        prepare(&d, &first).unwrap();
        std::fs::create_dir_all(d.join("figures")).unwrap();
        for f in &first {
            std::fs::write(d.join(f), "x").unwrap();
        }
        finish(&d, &first).unwrap();
        std::fs::write(d.join("my-notes.txt"), "mine").unwrap();
        prepare(&d, &["report.html".to_owned(), "figures/run_new.png".to_owned()]).unwrap();
        assert!(!d.join("figures/run_old.png").exists() && !d.join("report.html").exists());
        assert_eq!(std::fs::read_to_string(d.join("my-notes.txt")).unwrap(), "mine");
        // A manifest that names something outside the folder removes nothing.
        std::fs::write(tmp.path().join("victim"), "v").unwrap();
        std::fs::write(d.join(NAME), "../victim\n/tmp/x\n").unwrap();
        prepare(&d, &["report.html".to_owned()]).unwrap();
        assert!(tmp.path().join("victim").exists());
    }

    #[test]
    fn a_folder_with_files_of_no_report_is_refused_untouched() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path();
        std::fs::create_dir_all(d.join("figures")).unwrap();
        std::fs::write(d.join("figures/old.png"), "x").unwrap();
        std::fs::write(d.join("report.html"), "old").unwrap();
        let e = prepare(d, &["report.html".to_owned()]).unwrap_err().to_string();
        assert!(e.contains("figures/old.png") && e.contains("report.html") && e.contains(NAME), "{e}");
        assert_eq!(std::fs::read_to_string(d.join("report.html")).unwrap(), "old");
        assert!(!d.join(NAME).exists());
    }
}
