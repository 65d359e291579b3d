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

use anyhow::{Context, bail};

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

/// The shipped data sets, parsed.
pub(crate) fn builtin() -> anyhow::Result<Vec<Reference>> {
    BUILTIN.iter().map(|(p, t)| parse(t.as_bytes(), Path::new(p))).collect()
}

/// Read a reference file.
pub fn load(path: &Path) -> anyhow::Result<Reference> {
    // A FIFO would wait for a writer forever: refused before it is opened.
    crate::record::check_regular_file(path)
        .map_err(|e| anyhow::anyhow!("{e} (expected a reference CSV file)"))?;
    let bytes =
        std::fs::read(path).with_context(|| format!("{}: cannot read the reference file", path.display()))?;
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
pub(crate) fn parse(bytes: &[u8], path: &Path) -> anyhow::Result<Reference> {
    let shown = path.display();
    let Ok(text) = std::str::from_utf8(bytes) else {
        bail!("{shown}: not a text file (expected a UTF-8 CSV table with columns re and cd)");
    };
    let stem = path.file_stem().map_or_else(|| "reference".into(), |s| s.to_string_lossy().into_owned());
    let (citation, table) = split_comments(text);
    let mut rdr =
        csv::ReaderBuilder::new().flexible(false).trim(csv::Trim::All).from_reader(table.as_bytes());
    let headers = rdr.headers().with_context(|| format!("{shown}: cannot read the header row"))?.clone();
    if headers.is_empty() || headers.iter().all(|h| h.is_empty()) {
        bail!(
            "{shown}: no header row (expected columns re (or re_eff) and cd, optionally u_cd, model, label)"
        );
    }
    let col = |names: &[&str]| headers.iter().position(|h| names.contains(&h.to_ascii_lowercase().as_str()));
    let Some(i_re) = col(&["re", "re_eff"]) else {
        bail!(
            "{shown}: the header row has no column `re` or `re_eff` (found: {})",
            headers.iter().collect::<Vec<_>>().join(", ")
        );
    };
    let Some(i_cd) = col(&["cd"]) else {
        bail!(
            "{shown}: the header row has no column `cd` (found: {})",
            headers.iter().collect::<Vec<_>>().join(", ")
        );
    };
    let (i_u, i_model, i_label) = (col(&["u_cd"]), col(&["model"]), col(&["label"]));
    let mut points = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            anyhow::anyhow!(
                "{shown}: line {line}: not a row of the table ({e}); expected {} fields",
                headers.len()
            )
        })?;
        let line = rec.position().map_or(0, |p| p.line());
        // A quote that opens a field and never closes on its line swallows
        // the rows after it into one field: said, with the line it opened on.
        if let Some(i) = rec.iter().position(|f| f.contains(['\n', '\r'])) {
            bail!(
                "{shown}: line {line}: field {} opens a quote (\") that does not close on its line, which would swallow the rows after it; expected one row per line",
                i + 1
            );
        }
        if rec.iter().all(|f| f.is_empty()) {
            continue;
        }
        let num = |i: usize, name: &str, positive: bool| -> anyhow::Result<f64> {
            let f = rec.get(i).unwrap_or("");
            match f.parse::<f64>() {
                Ok(x) if x.is_finite() && (!positive || x > 0.0) => Ok(x),
                _ => bail!(
                    "{shown}: line {line}: `{name}` is \"{f}\", expected a finite {}number",
                    if positive { "positive " } else { "" }
                ),
            }
        };
        let re = num(i_re, headers.get(i_re).unwrap_or("re"), true)?;
        let cd = num(i_cd, "cd", true)?;
        let u_cd = match i_u {
            Some(i) if !rec.get(i).unwrap_or("").is_empty() => {
                let u = num(i, "u_cd", false)?;
                if u < 0.0 {
                    bail!("{shown}: line {line}: `u_cd` is {u}, expected an uncertainty >= 0");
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
        bail!("{shown}: the table has no rows (expected at least one re, cd pair)");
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

    fn p(s: &str) -> anyhow::Result<Reference> {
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
