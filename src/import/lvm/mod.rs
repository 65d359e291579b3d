//! LabVIEW Measurement files (`.lvm`): read them, and import them as runs.
//!
//! Labs like the thesis's recorded their tunnel data with LabVIEW's "Write
//! To Measurement File", which writes the text format NI documents as the
//! LabVIEW Measurement File (writer version 2; version 1 files, which lack
//! `Decimal_Separator`, read too). This module lets years of such
//! recordings be reprocessed with wtdaq:
//!
//! - `read`: a streaming reader ([`LvmReader`]) of the file header, every
//!   segment header and every row, one row in memory at a time;
//! - [`read_all`] / [`LvmFile::to_json`]: the whole file collected, for
//!   `wtdaq import lvm FILE --channels-json`, so any tool can check what was
//!   read (empty fields are `null`, never zero);
//! - `import` ([`import_lvm`]): one stream of a run (`loadcell.csv` or `tunnel.csv`, the
//!   `wtdaq-run/1` format) written from mapped LVM channels through the
//!   import core ([`crate::import::RunImport`]), so an old LabVIEW campaign
//!   reduces with `wtdaq reduce` like a new one.

mod import;
mod read;

use std::path::{Path, PathBuf};

pub use crate::import::{
    ImportError, ImportOptions, ImportSummary, ImportWarning, MetaOverrides, Stream, parse_map,
};
pub use import::import_lvm;
pub use read::{
    ChannelHeader, FileHeader, FindChannelError, LvmReader, LvmWarning, MAX_LINE_BYTES, Row, SegmentHeader,
    Tag, XColumns,
};

/// An error reading a `.lvm` file. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum LvmError {
    /// I/O failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is malformed at a line.
    #[error("{path}: line {line}: {message}")]
    Bad {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: u64,
        /// What is wrong and what was expected.
        message: String,
    },
}

impl LvmError {
    /// The file is malformed at `line`: `message` says what and what was expected.
    pub(crate) fn bad(path: &Path, line: u64, message: impl Into<String>) -> LvmError {
        LvmError::Bad { path: path.to_owned(), line, message: message.into() }
    }
}

/// One channel of a collected segment.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    /// The header.
    pub header: ChannelHeader,
    /// One value per row; `None` where the field was empty.
    pub values: Vec<Option<f64>>,
    /// The channel's X values, if the rows carry X columns.
    pub x: Option<Vec<Option<f64>>>,
}

/// A collected segment.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// The header.
    pub header: SegmentHeader,
    /// The channels with their values.
    pub channels: Vec<Channel>,
    /// The `Comment` cell of each row.
    pub comments: Vec<Option<String>>,
}

/// A whole `.lvm` file in memory (for inspection; imports stream instead).
#[derive(Debug, Clone, PartialEq)]
pub struct LvmFile {
    /// The file.
    pub path: PathBuf,
    /// The file header.
    pub header: FileHeader,
    /// The segments.
    pub segments: Vec<Segment>,
    /// What the reader noticed.
    pub warnings: Vec<LvmWarning>,
}

/// Read a whole file.
pub fn read_all(path: &Path) -> Result<LvmFile, LvmError> {
    let mut r = LvmReader::open(path)?;
    let mut segments = Vec::new();
    while let Some(h) = r.next_segment()? {
        let header = h.clone();
        let mut channels: Vec<Channel> = header
            .channels
            .iter()
            .enumerate()
            .map(|(i, c)| Channel {
                header: c.clone(),
                values: Vec::new(),
                x: header.has_x(i).then(Vec::new),
            })
            .collect();
        let mut comments = Vec::new();
        while let Some(row) = r.next_row()? {
            for (i, c) in channels.iter_mut().enumerate() {
                c.values.push(row.values[i]);
                if let Some(x) = &mut c.x {
                    x.push(if row.x.len() == 1 { row.x[0] } else { row.x[i] });
                }
            }
            comments.push(row.comment.clone());
        }
        segments.push(Segment { header, channels, comments });
    }
    Ok(LvmFile {
        path: path.to_owned(),
        header: r.header().clone(),
        segments,
        warnings: r.warnings().to_vec(),
    })
}

/// A number for JSON: `null` if missing; non-finite values (LabVIEW writes
/// `NaN`, `Inf`, `-Inf`) as those strings, since JSON has no such numbers.
fn json_num(v: Option<f64>) -> serde_json::Value {
    match v {
        None => serde_json::Value::Null,
        Some(x) if x.is_nan() => "NaN".into(),
        Some(x) if x.is_infinite() => (if x > 0.0 { "Inf" } else { "-Inf" }).into(),
        Some(x) => serde_json::Number::from_f64(x).map_or(serde_json::Value::Null, serde_json::Value::Number),
    }
}

impl LvmFile {
    /// `{"segments": [{"channels": [{"name", "unit", "x0", "dx", "samples", "values"}]}]}`
    /// plus the file header, each segment's line, notes and comments, each
    /// channel's X values where the rows have them, and the warnings.
    pub fn to_json(&self) -> serde_json::Value {
        use serde_json::json;
        let segments: Vec<_> = self
            .segments
            .iter()
            .map(|s| {
                let channels: Vec<_> = s
                    .channels
                    .iter()
                    .map(|c| {
                        let mut o = json!({
                            "name": c.header.name,
                            "unit": c.header.unit,
                            "x0": json_num(c.header.x0),
                            "dx": json_num(c.header.dx),
                            "samples": c.header.samples,
                            "date": c.header.date,
                            "time": c.header.time,
                            "values": c.values.iter().map(|v| json_num(*v)).collect::<Vec<_>>(),
                        });
                        if let Some(x) = &c.x {
                            o["x"] = x.iter().map(|v| json_num(*v)).collect::<Vec<_>>().into();
                        }
                        o
                    })
                    .collect();
                json!({
                    "line": s.header.line,
                    "notes": s.header.notes,
                    "inherited": s.header.inherited,
                    "rows": s.comments.len(),
                    "comments": s.comments,
                    "channels": channels,
                })
            })
            .collect();
        let h = &self.header;
        json!({
            "file": self.path.display().to_string(),
            "header": {
                "writer_version": h.writer_version,
                "separator": h.separator.to_string(),
                "decimal_separator": h.decimal_separator.to_string(),
                "multi_headings": h.multi_headings,
                "x_columns": h.x_columns,
                "time_pref": h.time_pref,
                "operator": h.operator,
                "date": h.date,
                "time": h.time,
            },
            "segments": segments,
            "warnings": self.warnings.iter().map(|w| w.to_string()).collect::<Vec<_>>(),
        })
    }
}
