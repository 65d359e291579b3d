//! Segment headers: the channels of one write, and where their cells are.
//!
//! Each call of LabVIEW's "Write To Measurement File" starts a segment
//! with a header (`Channels`, and per channel `Samples`, `Date`, `Time`,
//! `Y_Unit_Label`, `X_Dimension`, `X0`, `Delta_X`, …) closed by
//! `***End_of_Header***`, then usually a heading row (`X_Value`, the
//! channel names, `Comment`). Per-channel header cells sit in the same
//! column as the channel's data, so with one X column per channel
//! (`X_Columns` `Multi`) every other cell is empty. This module turns those
//! tags into [`ChannelHeader`]s and the private [`Layout`] that tells the
//! row reader which cell is which, and checks that the heading row agrees
//! with `Channels`.

use std::path::Path;

use super::lines::trim;
use super::{FileHeader, Row, Tag, XColumns};
use crate::import::lvm::LvmError;

/// Tags that may begin a segment header (or appear in one).
pub(super) const SEGMENT_TAGS: [&str; 15] = [
    "Channels",
    "Samples",
    "Date",
    "Time",
    "Y_Unit_Label",
    "X_Dimension",
    "X0",
    "Delta_X",
    "Notes",
    "Test_Name",
    "Test_Numbers",
    "Test_Series",
    "UUT_Name",
    "UUT_M/N",
    "UUT_S/N",
];

/// One channel of a segment, from the segment header and the heading row.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ChannelHeader {
    /// Name from the heading row (`Channel N` if the segment has none).
    pub name: String,
    /// `Y_Unit_Label`.
    pub unit: Option<String>,
    /// `Samples` as declared (LabVIEW writes the count of its first write; rows may differ).
    pub samples: Option<u64>,
    /// `X0`: the X value of the first sample.
    pub x0: Option<f64>,
    /// `Delta_X`: the X step between samples.
    pub dx: Option<f64>,
    /// `Date` of the channel's first sample.
    pub date: Option<String>,
    /// `Time` of the channel's first sample.
    pub time: Option<String>,
    /// `X_Dimension` (normally `Time`).
    pub x_dimension: Option<String>,
}

impl ChannelHeader {
    /// Channel `i` before any tag names it.
    fn unnamed(i: usize) -> ChannelHeader {
        ChannelHeader {
            name: format!("Channel {i}"),
            unit: None,
            samples: None,
            x0: None,
            dx: None,
            date: None,
            time: None,
            x_dimension: None,
        }
    }
}

/// Where a segment's cells are.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Layout {
    /// Channels.
    pub n: usize,
    /// The file's X columns.
    pub x: XColumns,
    /// Column 0 holds X (or, with `X_Columns` `No`, an empty X).
    pub lead: bool,
    /// The heading row named a `Comment` column (so text after the values is a comment).
    pub comment_heading: bool,
}

impl Layout {
    /// The column of channel `i`'s value.
    pub(super) fn value_col(&self, i: usize) -> usize {
        match (self.x, self.lead) {
            (XColumns::Multi, _) => 2 * i + 1,
            (_, true) => i + 1,
            (_, false) => i,
        }
    }

    /// The column of channel `i`'s X, if rows carry one.
    pub(super) fn x_col(&self, i: usize) -> Option<usize> {
        match self.x {
            XColumns::Multi => Some(2 * i),
            XColumns::One => Some(0),
            XColumns::No => None,
        }
    }

    /// The X columns of a row, in order: none, the one shared, or one per channel.
    pub(super) fn x_cols(&self) -> impl Iterator<Item = usize> {
        let (count, step) = match self.x {
            XColumns::No => (0, 0),
            XColumns::One => (1, 0),
            XColumns::Multi => (self.n, 2),
        };
        (0..count).map(move |i| i * step)
    }

    /// The column where the `Comment` cell begins.
    pub(super) fn comment_col(&self) -> usize {
        if self.n == 0 { usize::from(self.lead) } else { self.value_col(self.n - 1) + 1 }
    }
}

/// A segment header.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SegmentHeader {
    /// 0-based segment number in the file.
    pub index: usize,
    /// Line where the segment begins.
    pub line: u64,
    /// `Notes` lines.
    pub notes: Vec<String>,
    /// The channels, in column order.
    pub channels: Vec<ChannelHeader>,
    /// Every segment-header line as written.
    pub tags: Vec<Tag>,
    /// The segment had no header of its own and repeats the previous one's
    /// channels; its rows continue the previous segment's sample count.
    pub inherited: bool,
    /// Samples before this segment that its `X0 + i·Delta_X` times continue from.
    pub row_offset: u64,
    #[serde(skip)]
    pub(super) layout: Layout,
}

/// A channel name that picks no one channel of a segment ([`SegmentHeader::find`]).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FindChannelError {
    /// `#k` beyond the last channel.
    #[error("channel #{index} does not exist; the segment has {count}")]
    NoIndex {
        /// k.
        index: usize,
        /// How many channels the segment has.
        count: usize,
    },
    /// No channel of that name.
    #[error("no channel `{name}`; the segment's channels are {channels}")]
    NoName {
        /// The name asked for.
        name: String,
        /// The segment's channels, listed.
        channels: String,
    },
    /// Several channels of that name.
    #[error("{count} channels are called `{name}`; pick one with #index")]
    Ambiguous {
        /// The name asked for.
        name: String,
        /// How many channels have it.
        count: usize,
    },
}

impl SegmentHeader {
    /// Index of the channel called `name`; `#k` picks channel k (0-based).
    /// Errors if there is none or several.
    pub fn find(&self, name: &str) -> Result<usize, FindChannelError> {
        if let Some(k) = name.strip_prefix('#').and_then(|k| k.parse::<usize>().ok()) {
            return if k < self.channels.len() {
                Ok(k)
            } else {
                Err(FindChannelError::NoIndex { index: k, count: self.channels.len() })
            };
        }
        let hits: Vec<usize> =
            self.channels.iter().enumerate().filter(|(_, c)| c.name == name).map(|(i, _)| i).collect();
        match hits.as_slice() {
            [i] => Ok(*i),
            [] => Err(FindChannelError::NoName {
                name: name.to_owned(),
                channels: self
                    .channels
                    .iter()
                    .map(|c| format!("`{}`", c.name))
                    .collect::<Vec<_>>()
                    .join(", "),
            }),
            _ => Err(FindChannelError::Ambiguous { name: name.to_owned(), count: hits.len() }),
        }
    }

    /// Whether rows carry X values for channel `ch`.
    pub fn has_x(&self, ch: usize) -> bool {
        self.layout.x_col(ch).is_some()
    }

    /// The X (time) of channel `ch` in `row`: its X column if it has a value,
    /// else `X0 + (row_offset + row index)·Delta_X`; `None` if neither is known.
    pub fn x_of(&self, ch: usize, row: &Row) -> Option<f64> {
        let from_col = match self.layout.x {
            XColumns::Multi => row.x.get(ch).copied().flatten(),
            XColumns::One => row.x.first().copied().flatten(),
            XColumns::No => None,
        };
        from_col.or_else(|| {
            let c = &self.channels[ch];
            Some(c.x0? + (self.row_offset + row.index) as f64 * c.dx?)
        })
    }

    /// This header again for a segment without one of its own, beginning at
    /// `line`, numbered `index`, its times continuing after `row_offset` samples.
    pub(super) fn inherit(&self, index: usize, line: u64, row_offset: u64) -> SegmentHeader {
        let mut s = self.clone();
        s.index = index;
        s.line = line;
        s.inherited = true;
        s.tags.clear();
        s.notes.clear();
        s.row_offset = row_offset;
        s
    }
}

/// What a segment header is read with: the file, its header, the segment's lines.
pub(super) struct HeaderCx<'a> {
    /// The file, for errors.
    pub path: &'a Path,
    /// The file header (separator, decimal mark, X columns).
    pub file: &'a FileHeader,
    /// The segment's number in the file.
    pub index: usize,
    /// Its first line.
    pub start: u64,
    /// The line of its `***End_of_Header***`.
    pub end_line: u64,
}

impl HeaderCx<'_> {
    fn bad(&self, line: u64, message: impl Into<String>) -> LvmError {
        LvmError::bad(self.path, line, message)
    }

    /// The segment header of `tags` (its heading row not yet read).
    pub(super) fn segment(&self, tags: Vec<Tag>) -> Result<SegmentHeader, LvmError> {
        let x = self.file.x_columns;
        let n = self.channel_count(&tags)?;
        let mut channels: Vec<ChannelHeader> = (0..n).map(ChannelHeader::unnamed).collect();
        let mut notes = Vec::new();
        for t in &tags {
            if t.name == "Notes" {
                notes.push(t.values.join(&self.file.separator.to_string()).trim().to_owned());
            } else {
                self.apply(t, &mut channels)?;
            }
        }
        Ok(SegmentHeader {
            index: self.index,
            line: self.start,
            notes,
            channels,
            tags,
            inherited: false,
            row_offset: 0,
            layout: Layout { n, x, lead: true, comment_heading: false },
        })
    }

    /// `Channels`: how many.
    fn channel_count(&self, tags: &[Tag]) -> Result<usize, LvmError> {
        let Some(ch_tag) = tags.iter().find(|t| t.name == "Channels") else {
            return Err(self.bad(
                self.end_line,
                format!("the segment header that begins at line {} has no `Channels` line", self.start),
            ));
        };
        let first = ch_tag.values.first();
        first.and_then(|v| v.parse::<usize>().ok()).filter(|&n| n <= 100_000).ok_or_else(|| {
            self.bad(
                ch_tag.line,
                format!("`Channels` is `{}`; expected a whole number of channels", first.map_or("", |s| s)),
            )
        })
    }

    /// Apply one per-channel tag to every channel.
    fn apply(&self, t: &Tag, channels: &mut [ChannelHeader]) -> Result<(), LvmError> {
        let multi = self.file.x_columns == XColumns::Multi;
        // Header cell of channel i (in `values`, i.e. after the tag).
        let get = |i: usize| t.values.get(if multi { 2 * i } else { i }).filter(|v| !v.is_empty()).cloned();
        for (i, c) in channels.iter_mut().enumerate() {
            match t.name.as_str() {
                "Y_Unit_Label" => c.unit = get(i),
                "X_Dimension" => c.x_dimension = get(i),
                "Date" => c.date = get(i),
                "Time" => c.time = get(i),
                "Samples" => c.samples = self.samples(t, i, get(i))?,
                "X0" => c.x0 = self.timing(t, i, get(i))?,
                "Delta_X" => c.dx = self.timing(t, i, get(i))?,
                _ => return Ok(()),
            }
        }
        Ok(())
    }

    /// `Samples` of channel `i`.
    fn samples(&self, t: &Tag, i: usize, v: Option<String>) -> Result<Option<u64>, LvmError> {
        let Some(v) = v else { return Ok(None) };
        v.parse::<u64>().map(Some).map_err(|_| {
            self.bad(
                t.line,
                format!("`Samples` of channel {i}: expected a whole number of samples, found `{v}`"),
            )
        })
    }

    /// `X0` or `Delta_X` of channel `i`.
    fn timing(&self, t: &Tag, i: usize, v: Option<String>) -> Result<Option<f64>, LvmError> {
        let Some(v) = v else { return Ok(None) };
        let x = self.file.num(&v).map_err(|_| {
            self.bad(
                t.line,
                format!(
                    "`{}` of channel {i}: expected a number (decimal mark `{}`), found `{v}`",
                    t.name, self.file.decimal_separator
                ),
            )
        })?;
        // Timing must make sense: a step of 0 puts every sample at
        // one time, a NaN anywhere makes every time NaN.
        if let Some(x) = x
            && (!x.is_finite() || (t.name == "Delta_X" && x <= 0.0))
        {
            let want = if t.name == "X0" { "a finite number" } else { "a positive, finite step" };
            return Err(self.bad(t.line, format!("`{}` of channel {i} is {x}; expected {want}", t.name)));
        }
        Ok(x)
    }
}

/// Whether trimmed cells `f` are a heading row (`X_Value`, names, `Comment`).
pub(super) fn is_heading(f: &[&str]) -> bool {
    f.first() == Some(&"X_Value") || f.iter().rev().find(|c| !c.is_empty()) == Some(&"Comment")
}

/// Take the heading row `f` (trimmed cells, at `line` of `path`) into `seg`:
/// where X stands, whether a `Comment` column was named, the channel names.
/// It must agree with `Channels`: as many names, `Comment` where it belongs.
pub(super) fn apply_heading(
    path: &Path,
    line: u64,
    f: &[&str],
    seg: &mut SegmentHeader,
    inherited: bool,
) -> Result<(), LvmError> {
    if !inherited && seg.layout.x == XColumns::No {
        seg.layout.lead = f.first() == Some(&"X_Value");
    }
    let layout = seg.layout;
    let names = f.iter().filter(|c| !c.is_empty() && **c != "X_Value" && **c != "Comment").count();
    let comment_at = f.iter().rposition(|c| *c == "Comment");
    if names > layout.n || comment_at.is_some_and(|p| p != layout.comment_col()) {
        let n = layout.n;
        return Err(LvmError::bad(
            path,
            line,
            format!(
                "the heading row has {names} channel names{}, but `Channels` says {n}; the header does not describe the data",
                comment_at.map_or(String::new(), |p| format!(" and `Comment` in column {}", p + 1))
            ),
        ));
    }
    seg.layout.comment_heading = comment_at.is_some();
    for (i, c) in seg.channels.iter_mut().enumerate() {
        if let Some(name) = f.get(layout.value_col(i)).filter(|s| !s.is_empty()) {
            c.name = (*name).to_owned();
        }
    }
    Ok(())
}

/// Trimmed cells of a line.
pub(super) fn trimmed_cells(text: &str, sep: char) -> Vec<&str> {
    super::lines::cells(text, sep).into_iter().map(trim).collect()
}
