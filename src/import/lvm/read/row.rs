//! Data rows: one line of a segment read into a [`Row`].
//!
//! A row has, by the segment's layout, an X cell (none, one shared, or one
//! per channel), one value cell per channel and a `Comment` cell. Empty
//! fields are `None` (missing, not zero). The row reader also decides where
//! a segment ends: at a blank line, or at a line that begins the next
//! segment's heading or header (which is read again by the segment reader).

use std::path::Path;

use super::lines::{Line, cells, trim};
use super::segment::SEGMENT_TAGS;
use super::{FileHeader, SegmentHeader};
use crate::import::lvm::LvmError;

/// One data row.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Row {
    /// 1-based line number.
    pub line: u64,
    /// 0-based row number in its segment.
    pub index: u64,
    /// X values: none (`X_Columns` `No`), one, or one per channel.
    pub x: Vec<Option<f64>>,
    /// One value per channel; `None` where the field is empty.
    pub values: Vec<Option<f64>>,
    /// The `Comment` cell, if not empty.
    pub comment: Option<String>,
}

/// A segment whose rows are being read.
pub(super) struct OpenSegment {
    /// Its header.
    pub seg: SegmentHeader,
    /// Non-empty values read per channel.
    pub counts: Vec<u64>,
    /// Rows read.
    pub rows: u64,
}

impl OpenSegment {
    /// Open `seg` for its rows.
    pub(super) fn new(seg: SegmentHeader) -> OpenSegment {
        let counts = vec![0; seg.channels.len()];
        OpenSegment { seg, counts, rows: 0 }
    }
}

/// What a line was to the segment being read.
pub(super) enum Step {
    /// A row, now in the row buffer.
    Row,
    /// The segment ended at this (blank) line.
    End,
    /// The segment ended; this line begins what comes next.
    Next(Line),
}

/// What rows are read with: the file and its header.
pub(super) struct RowCx<'a> {
    /// The file, for errors.
    pub path: &'a Path,
    /// The file header (separator, decimal mark).
    pub file: &'a FileHeader,
}

impl RowCx<'_> {
    fn bad(&self, line: u64, message: impl Into<String>) -> LvmError {
        LvmError::bad(self.path, line, message)
    }

    /// Read line `l` of the open segment into `row`.
    pub(super) fn read(&self, l: Line, open: &mut OpenSegment, row: &mut Row) -> Result<Step, LvmError> {
        let layout = open.seg.layout;
        let f = cells(&l.text, self.file.separator);
        let all_empty = f.iter().all(|c| trim(c).is_empty());
        // A blank line ends the segment. A row whose every field is empty is a
        // row of missing values only if it has a field for every channel and
        // more than two (with one channel and no X the two cannot be told apart).
        if all_empty && (f.len() <= 2 || f.len() <= layout.value_col(layout.n.saturating_sub(1))) {
            return Ok(Step::End);
        }
        let f0 = trim(f.first().copied().unwrap_or_default());
        if !f0.is_empty() && self.file.num(f0).is_err() {
            if f0 == "X_Value" || SEGMENT_TAGS.contains(&f0) {
                return Ok(Step::Next(l));
            }
            let what = if layout.lead { "an X value" } else { "a value" };
            return Err(self.bad(l.no, format!("column 1: expected {what} (a number), found `{f0}`")));
        }
        // A row may leave out trailing empty fields, but numbers beyond the
        // channels `Channels` declares (where no Comment column was named)
        // mean the header does not describe the data.
        let extra = layout.comment_col();
        if !layout.comment_heading && f.get(extra).is_some_and(|c| matches!(self.file.num(c), Ok(Some(_)))) {
            return Err(self.bad(
                l.no,
                format!(
                    "column {}: a number beyond the {} channels `Channels` declares; the header does not describe the data",
                    extra + 1,
                    layout.n
                ),
            ));
        }
        row.line = l.no;
        row.index = open.rows;
        self.values(&l, &f, open, row)?;
        self.xs(&l, &f, open, row)?;
        row.comment = f.get(extra..).filter(|c| !c.is_empty()).and_then(|c| {
            let c = c.join(&self.file.separator.to_string());
            let c = c.trim();
            (!c.is_empty()).then(|| c.to_owned())
        });
        open.rows += 1;
        Ok(Step::Row)
    }

    /// The channels' values of cells `f`, counted per channel.
    fn values(&self, l: &Line, f: &[&str], open: &mut OpenSegment, row: &mut Row) -> Result<(), LvmError> {
        row.values.clear();
        for (i, ch) in open.seg.channels.iter().enumerate() {
            let c = open.seg.layout.value_col(i);
            let v = match f.get(c) {
                None => None,
                Some(s) => self.file.num(s).map_err(|_| {
                    self.bad(
                        l.no,
                        format!(
                            "column {} (channel `{}`): expected a number (decimal mark `{}`), found `{}`",
                            c + 1,
                            ch.name,
                            self.file.decimal_separator,
                            trim(s)
                        ),
                    )
                })?,
            };
            if v.is_some() {
                open.counts[i] += 1;
            }
            row.values.push(v);
        }
        Ok(())
    }

    /// The X values of cells `f`.
    fn xs(&self, l: &Line, f: &[&str], open: &OpenSegment, row: &mut Row) -> Result<(), LvmError> {
        row.x.clear();
        for c in open.seg.layout.x_cols() {
            let v = match f.get(c) {
                None => None,
                Some(s) => self.file.num(s).map_err(|_| {
                    self.bad(
                        l.no,
                        format!("column {} (X_Value): expected a number, found `{}`", c + 1, trim(s)),
                    )
                })?,
            };
            row.x.push(v);
        }
        Ok(())
    }
}
