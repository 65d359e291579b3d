//! The streaming reader of LabVIEW Measurement files: [`LvmReader`].
//!
//! A `.lvm` file is text: a file header (`LabVIEW Measurement`, then one
//! `Tag<sep>value` line per setting, closed by `***End_of_Header***`), then
//! one or more segments. Each segment is one call of LabVIEW's "Write To
//! Measurement File": a segment header (`Channels`, and per channel
//! `Samples`, `Date`, `Time`, `Y_Unit_Label`, `X_Dimension`, `X0`,
//! `Delta_X`, …, closed by `***End_of_Header***`), a heading row
//! (`X_Value`, channel names, `Comment`) and one row per sample. Segments
//! are separated by a blank line. Per-channel header cells sit in the same
//! column as the channel's data, so with one X column per channel
//! (`X_Columns` `Multi`) every other cell is empty.
//!
//! The reader holds one row at a time: [`LvmReader::next_segment`] reads
//! the next segment header, [`LvmReader::next_row`] the next row of the
//! current segment. Empty fields are `None` (missing, not zero). Numbers use
//! the file's `Decimal_Separator`; a file without one (writer version 1)
//! may use either mark. Lines may end in LF or CR LF and may be UTF-8 or
//! Latin-1 (decided line by line; a Latin-1 line is reported once).
//! Special blocks (`***Start_Special***` … `***End_Special***`) are skipped
//! and counted. Anything malformed is an error naming the file and line; a
//! last line cut short (the writer was stopped) is left out and reported.

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};

use super::LvmError;

mod file_header;
mod lines;
mod row;
mod segment;
mod warning;

pub use file_header::{FileHeader, Tag, XColumns};
pub use lines::MAX_LINE_BYTES;
pub use row::Row;
pub use segment::{ChannelHeader, FindChannelError, SegmentHeader};
pub use warning::LvmWarning;

use lines::{Line, Lines, is_blank, tag_of, trim};
use row::{OpenSegment, RowCx, Step};
use segment::HeaderCx;

/// The tag that closes the file header and every segment header.
pub(super) const END_OF_HEADER: &str = "***End_of_Header***";

/// Where the reader is between calls.
enum State {
    /// No segment read yet.
    Start,
    /// Rows of this segment come next.
    Rows(OpenSegment),
    /// The last segment's rows ended; a segment without a header of its own repeats it.
    Between(SegmentHeader),
}

/// Streams a `.lvm` file segment by segment, row by row.
pub struct LvmReader<R> {
    lines: Lines<R>,
    header: FileHeader,
    state: State,
    /// Segments begun.
    segments: usize,
    /// Samples before the next segment, if it has no header of its own.
    next_offset: u64,
    row: Row,
}

impl LvmReader<BufReader<File>> {
    /// Open a file and read its file header.
    pub fn open(path: &Path) -> Result<Self, LvmError> {
        let f = File::open(path).map_err(|e| LvmError::Io { path: path.to_owned(), source: e })?;
        LvmReader::new(BufReader::with_capacity(1 << 16, f), path)
    }
}

impl<R: BufRead> LvmReader<R> {
    /// Read the file header from `src`; `path` names the file in errors.
    pub fn new(src: R, path: impl Into<PathBuf>) -> Result<Self, LvmError> {
        let mut lines = Lines::new(src, path.into());
        let header = file_header::read_file_header(&mut lines)?;
        Ok(LvmReader { lines, header, state: State::Start, segments: 0, next_offset: 0, row: Row::default() })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.lines.path
    }

    /// The file header.
    pub fn header(&self) -> &FileHeader {
        &self.header
    }

    /// The current segment's header.
    pub fn segment(&self) -> Option<&SegmentHeader> {
        match &self.state {
            State::Start => None,
            State::Rows(open) => Some(&open.seg),
            State::Between(seg) => Some(seg),
        }
    }

    /// What was noticed so far.
    pub fn warnings(&self) -> &[LvmWarning] {
        &self.lines.warnings
    }

    /// Is this first cell the start of data (empty, or a number)?
    fn is_data_start(&self, f0: &str) -> bool {
        f0.is_empty() || self.header.num(f0).is_ok()
    }

    /// Read the next segment's header, skipping what is left of the current
    /// segment's rows. `None` at the end of the file.
    pub fn next_segment(&mut self) -> Result<Option<&SegmentHeader>, LvmError> {
        while matches!(self.state, State::Rows(_)) {
            self.next_row()?;
        }
        let sep = self.header.separator;
        let l = loop {
            let Some(l) = self.lines.next()? else { return Ok(None) };
            if !is_blank(&l.text, sep) {
                break l;
            }
        };
        let f0 = trim(l.text.split(sep).next().unwrap_or("")).to_owned();
        let seg = if f0 == "X_Value" || self.is_data_start(&f0) {
            let State::Between(prev) = &self.state else {
                return Err(self.lines.bad(
                    l.no,
                    "data before any segment header (expected `Channels`, `Samples`, … and `***End_of_Header***`)",
                ));
            };
            let mut seg = prev.inherit(self.segments, l.no, self.next_offset);
            self.lines.push_back(l);
            self.read_heading(&mut seg, true)?;
            seg
        } else {
            self.read_segment_header(l)?
        };
        self.segments += 1;
        self.state = State::Rows(OpenSegment::new(seg));
        Ok(self.segment())
    }

    /// Read a segment header that begins with line `first`, and its heading row.
    fn read_segment_header(&mut self, first: Line) -> Result<SegmentHeader, LvmError> {
        let sep = self.header.separator;
        let start = first.no;
        let mut tags = vec![tag_of(first.no, &first.text, sep)];
        let end_line = loop {
            let Some(l) = self.lines.next()? else {
                return Err(self.lines.bad(
                    self.lines.line_no,
                    format!(
                        "the file ends inside the segment header that begins at line {start} (no `{END_OF_HEADER}`): the file is truncated"
                    ),
                ));
            };
            if trim(&l.text).starts_with(END_OF_HEADER) {
                break start.max(l.no);
            }
            if !is_blank(&l.text, sep) {
                tags.push(tag_of(l.no, &l.text, sep));
            }
        };
        let cx =
            HeaderCx { path: &self.lines.path, file: &self.header, index: self.segments, start, end_line };
        let mut seg = cx.segment(tags)?;
        self.next_offset = 0;
        self.read_heading(&mut seg, false)?;
        Ok(seg)
    }

    /// Read the heading row (`X_Value`, names, `Comment`) into `seg` if the next line is one.
    fn read_heading(&mut self, seg: &mut SegmentHeader, inherited: bool) -> Result<(), LvmError> {
        let Some(l) = self.lines.next()? else { return Ok(()) };
        let f = segment::trimmed_cells(&l.text, self.header.separator);
        if !segment::is_heading(&f) || l.partial {
            self.lines.push_back(l);
            return Ok(());
        }
        segment::apply_heading(&self.lines.path, l.no, &f, seg, inherited)
    }

    /// The open segment's rows have ended: check its counts, keep its header.
    fn end_segment(&mut self) {
        let open = match std::mem::replace(&mut self.state, State::Start) {
            State::Rows(open) => open,
            other => {
                self.state = other;
                return;
            }
        };
        let s = &open.seg;
        self.next_offset = s.row_offset + open.rows;
        if !s.inherited {
            for (c, &read) in s.channels.iter().zip(&open.counts) {
                if let Some(declared) = c.samples
                    && declared != read
                {
                    self.lines.warnings.push(LvmWarning::SamplesDiffer {
                        line: s.line,
                        channel: c.name.clone(),
                        declared,
                        read,
                    });
                }
            }
        }
        self.state = State::Between(open.seg);
    }

    /// The next row of the current segment; `None` at its end.
    pub fn next_row(&mut self) -> Result<Option<&Row>, LvmError> {
        let State::Rows(open) = &mut self.state else { return Ok(None) };
        let step = match self.lines.next()? {
            None => Step::End,
            Some(l) if l.partial => {
                self.lines.warnings.push(LvmWarning::PartialLastLine { line: l.no, bytes: l.bytes });
                Step::End
            }
            Some(l) => RowCx { path: &self.lines.path, file: &self.header }.read(l, open, &mut self.row)?,
        };
        match step {
            Step::Row => Ok(Some(&self.row)),
            Step::End => {
                self.end_segment();
                Ok(None)
            }
            Step::Next(l) => {
                self.end_segment();
                self.lines.push_back(l);
                Ok(None)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_from_any_buffered_source_row_by_row() {
        let text = "LabVIEW Measurement\t\nSeparator\tTab\nX_Columns\tOne\n***End_of_Header***\t\n\t\n\
                    Channels\t1\t\nX0\t0\t\nDelta_X\t2\t\n***End_of_Header***\t\t\nX_Value\tv\tComment\n0\t5\n2\t\n";
        let mut r = LvmReader::new(text.as_bytes(), "mem.lvm").unwrap();
        let seg = r.next_segment().unwrap().unwrap().clone();
        let row = r.next_row().unwrap().unwrap().clone();
        assert_eq!((row.line, row.values[0], seg.x_of(0, &row)), (11, Some(5.0), Some(0.0)));
        let row = r.next_row().unwrap().unwrap().clone();
        assert_eq!((row.values[0], seg.x_of(0, &row)), (None, Some(2.0)));
        assert!(r.next_row().unwrap().is_none());
        assert!(r.next_segment().unwrap().is_none());
    }
}
