//! Published reference data overlaid on the C_D figures (`--reference FILE.csv`).
//!
//! A reference file is a CSV table with a header row: `re` (or `re_eff`) and
//! `cd`, optionally `u_cd` (an uncertainty to draw as error bars), `model`
//! (the model whose figures it belongs on; absent or empty: every C_D
//! figure) and `label` (legend text; default the file's stem). Lines that
//! begin with `#` hold the citation: their text, joined, is printed in the
//! figure's caption and in the report's references. The file's SHA-256 goes
//! into the provenance.
//!
//! A file that is not such a table gets an error naming the file, the line
//! and what was expected. The reader is one pass over the file.

use std::path::{Path, PathBuf};

/// One reference point.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RefPoint {
    /// Reynolds number.
    pub re: f64,
    /// Drag coefficient.
    pub cd: f64,
    /// Its uncertainty as given (0 when the file has none).
    pub u_cd: f64,
    /// The model's figures it belongs on (`None`: all C_D figures).
    pub model: Option<String>,
    /// Legend text.
    pub label: String,
}

/// A reference file, read.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Reference {
    /// The file.
    pub path: PathBuf,
    /// The citation (the `#` lines, joined with spaces).
    pub citation: String,
    /// SHA-256 of the file, hex.
    pub sha256: String,
    /// Size, bytes.
    pub bytes: u64,
    /// The points, in file order.
    pub points: Vec<RefPoint>,
}

impl Reference {
    /// The labels of the file's series, in order of first appearance.
    pub fn labels(&self) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for p in &self.points {
            if !out.contains(&p.label) {
                out.push(p.label.clone());
            }
        }
        out
    }

    /// The points that belong on `model`'s figures.
    pub fn for_model(&self, model: &str) -> Vec<&RefPoint> {
        self.points.iter().filter(|p| p.model.as_deref().is_none_or(|m| m == model)).collect()
    }
}

/// The published data sets shipped in `calibration/reference/` (compiled
/// in, so the demo needs no file beside the binary): Roos & Willmarth
/// (1971), sphere and flat-disc drag, CC-BY-4.0.
pub(crate) const BUILTIN: [(&str, &str); 2] = [
    (
        "calibration/reference/roos-willmarth-1971-sphere.csv",
        include_str!("../../calibration/reference/roos-willmarth-1971-sphere.csv"),
    ),
    (
        "calibration/reference/roos-willmarth-1971-disk.csv",
        include_str!("../../calibration/reference/roos-willmarth-1971-disk.csv"),
    ),
];

/// A reference file that cannot be read: names the file, and the line and
/// column when the fault is in a row.
#[derive(Debug, thiserror::Error)]
pub enum ReferenceError {
    /// The path is a FIFO, a device or a folder (refused before it is opened).
    #[error("{source} (expected a reference CSV file)")]
    NotRegular {
        /// What the path is.
        source: crate::record::RecordError,
    },
    /// The file cannot be read.
    #[error("{path}: cannot read the reference file: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not UTF-8 text.
    #[error("{path}: not a text file (expected a UTF-8 CSV table with columns re and cd)")]
    NotText {
        /// The file.
        path: PathBuf,
    },
    /// The header row cannot be read.
    #[error("{path}: cannot read the header row: {source}")]
    Header {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: csv::Error,
    },
    /// There is no header row.
    #[error("{path}: no header row (expected columns re (or re_eff) and cd, optionally u_cd, model, label)")]
    NoHeader {
        /// The file.
        path: PathBuf,
    },
    /// A required column is not in the header row.
    #[error("{path}: the header row has no column {expected} (found: {found})")]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// The column expected, e.g. "`cd`".
        expected: &'static str,
        /// The columns there are, `, `-separated.
        found: String,
    },
    /// A row is not a row of the table (a wrong number of fields …).
    #[error("{path}: line {line}: not a row of the table ({source}); expected {fields} fields")]
    BadRow {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// The number of fields of the header row.
        fields: usize,
        /// What the CSV reader said.
        source: csv::Error,
    },
    /// A quote opens a field and does not close on its line.
    #[error(
        "{path}: line {line}: field {field} opens a quote (\") that does not close on its line, which would swallow the rows after it; expected one row per line"
    )]
    OpenQuote {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// 1-based field.
        field: usize,
    },
    /// A field is not the number it must be.
    #[error("{path}: line {line}: `{column}` is \"{found}\", expected {expected}")]
    BadNumber {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// The column's name.
        column: String,
        /// What was there.
        found: String,
        /// What was expected, e.g. "a finite positive number".
        expected: &'static str,
    },
    /// An uncertainty below zero.
    #[error("{path}: line {line}: `u_cd` is {u_cd}, expected an uncertainty >= 0")]
    NegativeUncertainty {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// The value found.
        u_cd: f64,
    },
    /// The table has no rows.
    #[error("{path}: the table has no rows (expected at least one re, cd pair)")]
    NoRows {
        /// The file.
        path: PathBuf,
    },
}

/// The shipped data sets, parsed.
pub(crate) fn builtin() -> Result<Vec<Reference>, ReferenceError> {
    BUILTIN.iter().map(|(p, t)| parse(t.as_bytes(), Path::new(p))).collect()
}

/// Read a reference file.
pub fn load(path: &Path) -> Result<Reference, ReferenceError> {
    // A FIFO would wait for a writer forever: refused before it is opened.
    crate::record::check_regular_file(path).map_err(|source| ReferenceError::NotRegular { source })?;
    let bytes =
        std::fs::read(path).map_err(|source| ReferenceError::Read { path: path.to_owned(), source })?;
    parse(&bytes, path)
}

/// The `#` comment lines of a reference file (its citation) and the table
/// without them. Comment lines are kept as empty lines so that the CSV
/// reader's line numbers stay the file's.
fn split_comments(text: &str) -> (Vec<&str>, String) {
    let mut citation: Vec<&str> = Vec::new();
    let mut table = String::with_capacity(text.len());
    for line in text.split_inclusive('\n') {
        let t = line.trim_start();
        if let Some(c) = t.strip_prefix('#') {
            let c = c.trim();
            if !c.is_empty() {
                citation.push(c);
            }
            table.push('\n');
        } else {
            table.push_str(line);
        }
    }
    (citation, table)
}

/// Parse a reference file's bytes; `path` names it in errors.
pub(crate) fn parse(bytes: &[u8], path: &Path) -> Result<Reference, ReferenceError> {
    let at = || path.to_owned();
    let Ok(text) = std::str::from_utf8(bytes) else {
        return Err(ReferenceError::NotText { path: at() });
    };
    let stem = path.file_stem().map_or_else(|| "reference".into(), |s| s.to_string_lossy().into_owned());
    let (citation, table) = split_comments(text);
    let mut rdr =
        csv::ReaderBuilder::new().flexible(false).trim(csv::Trim::All).from_reader(table.as_bytes());
    let headers = rdr.headers().map_err(|source| ReferenceError::Header { path: at(), source })?.clone();
    if headers.is_empty() || headers.iter().all(|h| h.is_empty()) {
        return Err(ReferenceError::NoHeader { path: at() });
    }
    let missing = |expected| ReferenceError::MissingColumn {
        path: at(),
        expected,
        found: headers.iter().collect::<Vec<_>>().join(", "),
    };
    let col = |names: &[&str]| headers.iter().position(|h| names.contains(&h.to_ascii_lowercase().as_str()));
    let Some(i_re) = col(&["re", "re_eff"]) else {
        return Err(missing("`re` or `re_eff`"));
    };
    let Some(i_cd) = col(&["cd"]) else {
        return Err(missing("`cd`"));
    };
    let (i_u, i_model, i_label) = (col(&["u_cd"]), col(&["model"]), col(&["label"]));
    let mut points = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|source| ReferenceError::BadRow {
            path: at(),
            line: source.position().map_or(0, |p| p.line()),
            fields: headers.len(),
            source,
        })?;
        let line = rec.position().map_or(0, |p| p.line());
        // A quote that opens a field and never closes on its line swallows
        // the rows after it into one field: said, with the line it opened on.
        if let Some(i) = rec.iter().position(|f| f.contains(['\n', '\r'])) {
            return Err(ReferenceError::OpenQuote { path: at(), line, field: i + 1 });
        }
        if rec.iter().all(|f| f.is_empty()) {
            continue;
        }
        let num = |i: usize, name: &str, positive: bool| -> Result<f64, ReferenceError> {
            let f = rec.get(i).unwrap_or("");
            match f.parse::<f64>() {
                Ok(x) if x.is_finite() && (!positive || x > 0.0) => Ok(x),
                _ => Err(ReferenceError::BadNumber {
                    path: at(),
                    line,
                    column: name.to_owned(),
                    found: f.to_owned(),
                    expected: if positive { "a finite positive number" } else { "a finite number" },
                }),
            }
        };
        let re = num(i_re, headers.get(i_re).unwrap_or("re"), true)?;
        let cd = num(i_cd, "cd", true)?;
        let u_cd = match i_u {
            Some(i) if !rec.get(i).unwrap_or("").is_empty() => {
                let u = num(i, "u_cd", false)?;
                if u < 0.0 {
                    return Err(ReferenceError::NegativeUncertainty { path: at(), line, u_cd: u });
                }
                u
            }
            _ => 0.0,
        };
        let text_of =
            |i: Option<usize>| i.and_then(|i| rec.get(i)).filter(|s| !s.is_empty()).map(str::to_owned);
        points.push(RefPoint {
            re,
            cd,
            u_cd,
            model: text_of(i_model),
            label: text_of(i_label).unwrap_or_else(|| stem.clone()),
        });
    }
    if points.is_empty() {
        return Err(ReferenceError::NoRows { path: at() });
    }
    let sha256 = crate::digest::sha256_hex(bytes);
    Ok(Reference {
        path: path.to_owned(),
        citation: citation.join(" "),
        sha256,
        bytes: bytes.len() as u64,
        points,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(s: &str) -> Result<Reference, ReferenceError> {
        parse(s.as_bytes(), Path::new("data/ref-1.csv"))
    }

    #[test]
    fn reads_columns_citation_and_defaults() {
        let r = p("# Someone (1999), J. Fluids 1, 2.\n# Table 3.\nre,cd,u_cd,model\n1e4,0.41,0.01,sphere\n2e4,0.42,,\n")
            .unwrap();
        assert_eq!(r.citation, "Someone (1999), J. Fluids 1, 2. Table 3.");
        assert_eq!(r.points.len(), 2);
        assert_eq!(r.points[0].model.as_deref(), Some("sphere"));
        assert_eq!(r.points[1].model, None);
        assert_eq!(r.points[1].u_cd, 0.0);
        assert_eq!(r.points[0].label, "ref-1");
        assert_eq!(r.for_model("box-kite").len(), 1);
        assert_eq!(r.sha256.len(), 64);
        let r = p("re_eff,cd,label\n1e5,0.5,Their tunnel\n").unwrap();
        assert_eq!(r.labels(), vec!["Their tunnel".to_owned()]);
    }

    #[test]
    fn malformed_files_name_their_line() {
        let e = p("# c\nre,cd\n1e4,0.4\n2e4,abc\n").unwrap_err().to_string();
        assert!(e.contains("data/ref-1.csv: line 4") && e.contains("`cd` is \"abc\""), "{e}");
        let e = p("re,cd\n1e4,0.4\n2e4\n").unwrap_err().to_string();
        assert!(e.contains("line 3"), "{e}");
        let e = p("reynolds,cd\n1e4,0.4\n").unwrap_err().to_string();
        assert!(e.contains("no column `re`"), "{e}");
        let e = p("re,drag\n1e4,0.4\n").unwrap_err().to_string();
        assert!(e.contains("no column `cd`"), "{e}");
        let e = p("re,cd\n-1,0.4\n").unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("positive"), "{e}");
        let e = p("re,cd\ninf,0.4\n").unwrap_err().to_string();
        assert!(e.contains("finite"), "{e}");
        let e = p("# only a citation\nre,cd\n").unwrap_err().to_string();
        assert!(e.contains("no rows"), "{e}");
        let e = p("re,cd,u_cd\n1e4,0.4,-0.1\n").unwrap_err().to_string();
        assert!(e.contains("u_cd"), "{e}");
        assert!(
            parse(&[0xff, 0xfe, 0x00], Path::new("x.csv"))
                .unwrap_err()
                .to_string()
                .contains("not a text file")
        );
    }
}
