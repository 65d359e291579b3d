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
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

use super::LvmError;

/// The tag that closes the file header and every segment header.
pub const END_OF_HEADER: &str = "***End_of_Header***";
const START_SPECIAL: &str = "***Start_Special***";
const END_SPECIAL: &str = "***End_Special***";
const MAGIC: &str = "LabVIEW Measurement";
/// The longest line read, in bytes (a row of 100,000 channels fits); a longer
/// one is an error, so a corrupted file cannot fill the memory.
pub const MAX_LINE_BYTES: usize = 16 << 20;

/// Tags that may begin a segment header (or appear in one).
const SEGMENT_TAGS: [&str; 15] = [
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

/// Which X columns the data rows carry (`X_Columns`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum XColumns {
    /// No X values: times come from `X0` and `Delta_X` (LabVIEW still writes an empty first column).
    No,
    /// One X column shared by every channel.
    One,
    /// One X column before each channel.
    Multi,
}

/// One header line as written: its tag and the cells after it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Tag {
    /// 1-based line number.
    pub line: u64,
    /// The tag (first cell).
    pub name: String,
    /// The other cells, trailing empty cells removed.
    pub values: Vec<String>,
}

/// The file header.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FileHeader {
    /// `Writer_Version`.
    pub writer_version: Option<String>,
    /// `Reader_Version`.
    pub reader_version: Option<String>,
    /// The field separator (`Separator`: `Tab`, `Comma`, … or the character itself).
    pub separator: char,
    /// The decimal mark (`Decimal_Separator`, `.` unless given).
    pub decimal_separator: char,
    /// Whether the file named its decimal mark (writer version 2).
    pub decimal_given: bool,
    /// `Multi_Headings`: every segment has its own header.
    pub multi_headings: bool,
    /// `X_Columns`.
    pub x_columns: XColumns,
    /// `Time_Pref` (`Absolute` or `Relative`).
    pub time_pref: Option<String>,
    /// `Operator`.
    pub operator: Option<String>,
    /// `Description`.
    pub description: Option<String>,
    /// `Project`.
    pub project: Option<String>,
    /// `Date` (`YYYY/MM/DD`, local time of the writer).
    pub date: Option<String>,
    /// `Time` (`HH:MM:SS.fraction`).
    pub time: Option<String>,
    /// Every header line, known tags included, in file order.
    pub tags: Vec<Tag>,
}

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

/// Where a segment's cells are.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Layout {
    n: usize,
    x: XColumns,
    /// Column 0 holds X (or, with `X_Columns` `No`, an empty X).
    lead: bool,
    /// The heading row named a `Comment` column (so text after the values is a comment).
    comment_heading: bool,
}

impl Layout {
    fn value_col(&self, i: usize) -> usize {
        match (self.x, self.lead) {
            (XColumns::Multi, _) => 2 * i + 1,
            (_, true) => i + 1,
            (_, false) => i,
        }
    }
    fn x_col(&self, i: usize) -> Option<usize> {
        match self.x {
            XColumns::Multi => Some(2 * i),
            XColumns::One => Some(0),
            XColumns::No => None,
        }
    }
    fn comment_col(&self) -> usize {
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
    layout: Layout,
}

impl SegmentHeader {
    /// Index of the channel called `name`; `#k` picks channel k (0-based).
    /// Errors if there is none or several.
    pub fn find(&self, name: &str) -> Result<usize, String> {
        if let Some(k) = name.strip_prefix('#').and_then(|k| k.parse::<usize>().ok()) {
            return if k < self.channels.len() {
                Ok(k)
            } else {
                Err(format!("channel #{k} does not exist; the segment has {}", self.channels.len()))
            };
        }
        let hits: Vec<usize> =
            self.channels.iter().enumerate().filter(|(_, c)| c.name == name).map(|(i, _)| i).collect();
        match hits.as_slice() {
            [i] => Ok(*i),
            [] => Err(format!(
                "no channel `{name}`; the segment's channels are {}",
                self.channels.iter().map(|c| format!("`{}`", c.name)).collect::<Vec<_>>().join(", ")
            )),
            _ => Err(format!("{} channels are called `{name}`; pick one with #index", hits.len())),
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
}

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

/// Something the reader noticed that is not an error.
#[derive(Debug, Clone, PartialEq)]
pub enum LvmWarning {
    /// The file ends in a line without its newline (the writer was stopped); it was not read.
    PartialLastLine {
        /// Its line number.
        line: u64,
        /// Its length in bytes.
        bytes: usize,
    },
    /// A line is not UTF-8 and was read as Latin-1 (said once per file).
    Latin1 {
        /// The first such line.
        line: u64,
    },
    /// A channel's non-empty values differ from its declared `Samples`.
    SamplesDiffer {
        /// Line of the segment header.
        line: u64,
        /// The channel.
        channel: String,
        /// `Samples` in the header.
        declared: u64,
        /// Non-empty values read.
        read: u64,
    },
    /// The writer is newer than this reader knows.
    WriterVersion {
        /// The `Writer_Version` line.
        line: u64,
        /// Its value.
        version: String,
    },
    /// A special block was skipped.
    SpecialBlock {
        /// Its first line.
        line: u64,
        /// Lines inside it.
        lines: u64,
    },
}

impl std::fmt::Display for LvmWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LvmWarning::PartialLastLine { line, bytes } => write!(
                f,
                "line {line}: the file ends in a partial line ({bytes} bytes, no newline; the writer was stopped?), not read"
            ),
            LvmWarning::Latin1 { line } => {
                write!(f, "line {line}: not UTF-8, read as Latin-1 (and so is every such line)")
            }
            LvmWarning::SamplesDiffer { line, channel, declared, read } => write!(
                f,
                "segment at line {line}: channel `{channel}` declares {declared} samples, {read} values read"
            ),
            LvmWarning::WriterVersion { line, version } => {
                write!(f, "line {line}: Writer_Version {version} is newer than 2; read as version 2")
            }
            LvmWarning::SpecialBlock { line, lines } => {
                write!(f, "line {line}: special block of {lines} lines skipped")
            }
        }
    }
}

struct Line {
    no: u64,
    text: String,
    partial: bool,
    bytes: usize,
}

/// Streams a `.lvm` file segment by segment, row by row.
pub struct LvmReader<R> {
    src: R,
    path: PathBuf,
    line_no: u64,
    raw: Vec<u8>,
    pending: Option<Line>,
    header: FileHeader,
    seg: Option<SegmentHeader>,
    in_data: bool,
    segments: usize,
    next_offset: u64,
    row: Row,
    counts: Vec<u64>,
    rows_in_segment: u64,
    warnings: Vec<LvmWarning>,
    latin1_seen: bool,
}

impl LvmReader<BufReader<File>> {
    /// Open a file and read its file header.
    pub fn open(path: &Path) -> Result<Self, LvmError> {
        let f = File::open(path).map_err(|e| LvmError::Io { path: path.to_owned(), source: e })?;
        LvmReader::new(BufReader::with_capacity(1 << 16, f), path)
    }
}

fn trim(s: &str) -> &str {
    s.trim_matches(|c: char| c == ' ' || c == '\u{feff}')
}

fn is_blank(text: &str, sep: char) -> bool {
    text.chars().all(|c| c == sep || c.is_whitespace())
}

/// Parse one numeric field: `Ok(None)` if empty.
fn parse_num(s: &str, dec: char, dec_given: bool) -> Result<Option<f64>, ()> {
    let s = trim(s);
    if s.is_empty() {
        return Ok(None);
    }
    let b = s.as_bytes();
    let mut buf = [0u8; 64];
    if b.len() > buf.len() {
        return Err(());
    }
    for (o, &c) in buf.iter_mut().zip(b) {
        *o = match c {
            b',' if dec == ',' || !dec_given => b'.',
            b'.' if dec == ',' => return Err(()),
            c => c,
        };
    }
    fast_float2::parse::<f64, _>(&buf[..b.len()]).map(Some).map_err(|_| ())
}

fn separator_char(value: &str) -> Option<char> {
    match value {
        "Tab" => Some('\t'),
        "Comma" => Some(','),
        "Semicolon" => Some(';'),
        "Space" => Some(' '),
        v => {
            let mut c = v.chars();
            match (c.next(), c.next()) {
                (Some(ch), None) => Some(ch),
                _ => None,
            }
        }
    }
}

fn cells(text: &str, sep: char) -> Vec<&str> {
    text.split(sep).collect()
}

fn tag_of(no: u64, text: &str, sep: char) -> Tag {
    let mut f = cells(text, sep).into_iter().map(|s| trim(s).to_owned());
    let name = f.next().unwrap_or_default();
    let mut values: Vec<String> = f.collect();
    while values.last().is_some_and(|v| v.is_empty()) {
        values.pop();
    }
    Tag { line: no, name, values }
}

impl<R: BufRead> LvmReader<R> {
    /// Read the file header from `src`; `path` names the file in errors.
    pub fn new(src: R, path: impl Into<PathBuf>) -> Result<Self, LvmError> {
        let mut r = LvmReader {
            src,
            path: path.into(),
            line_no: 0,
            raw: Vec::with_capacity(256),
            pending: None,
            header: FileHeader {
                writer_version: None,
                reader_version: None,
                separator: '\t',
                decimal_separator: '.',
                decimal_given: false,
                multi_headings: false,
                x_columns: XColumns::One,
                time_pref: None,
                operator: None,
                description: None,
                project: None,
                date: None,
                time: None,
                tags: Vec::new(),
            },
            seg: None,
            in_data: false,
            segments: 0,
            next_offset: 0,
            row: Row::default(),
            counts: Vec::new(),
            rows_in_segment: 0,
            warnings: Vec::new(),
            latin1_seen: false,
        };
        r.read_file_header()?;
        Ok(r)
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The file header.
    pub fn header(&self) -> &FileHeader {
        &self.header
    }

    /// The current segment's header.
    pub fn segment(&self) -> Option<&SegmentHeader> {
        self.seg.as_ref()
    }

    /// What was noticed so far.
    pub fn warnings(&self) -> &[LvmWarning] {
        &self.warnings
    }

    fn bad(&self, line: u64, message: impl Into<String>) -> LvmError {
        LvmError::Bad { path: self.path.clone(), line, message: message.into() }
    }

    /// The next physical line, decoded, without its line ending.
    fn raw_line(&mut self) -> Result<Option<Line>, LvmError> {
        if let Some(l) = self.pending.take() {
            return Ok(Some(l));
        }
        self.raw.clear();
        let n = (&mut self.src)
            .take(MAX_LINE_BYTES as u64 + 1)
            .read_until(b'\n', &mut self.raw)
            .map_err(|e| LvmError::Io { path: self.path.clone(), source: e })?;
        if n == 0 {
            return Ok(None);
        }
        self.line_no += 1;
        if n > MAX_LINE_BYTES {
            return Err(self.bad(
                self.line_no,
                format!(
                    "the line is longer than {} MiB without a line end; the file is corrupted or not a LabVIEW Measurement file",
                    MAX_LINE_BYTES >> 20
                ),
            ));
        }
        let partial = self.raw.last() != Some(&b'\n');
        let mut end = self.raw.len();
        if !partial {
            end -= 1;
            if end > 0 && self.raw[end - 1] == b'\r' {
                end -= 1;
            }
        }
        let bytes = &self.raw[..end];
        let text = match std::str::from_utf8(bytes) {
            Ok(s) => s.to_owned(),
            Err(_) => {
                if !self.latin1_seen {
                    self.latin1_seen = true;
                    self.warnings.push(LvmWarning::Latin1 { line: self.line_no });
                }
                bytes.iter().map(|&b| char::from(b)).collect()
            }
        };
        Ok(Some(Line { no: self.line_no, text, partial, bytes: n }))
    }

    /// The next line outside special blocks.
    fn line(&mut self) -> Result<Option<Line>, LvmError> {
        loop {
            let Some(l) = self.raw_line()? else { return Ok(None) };
            if !trim(&l.text).starts_with(START_SPECIAL) {
                return Ok(Some(l));
            }
            let start = l.no;
            let mut inside = 0;
            loop {
                match self.raw_line()? {
                    None => {
                        return Err(self.bad(
                            start,
                            format!(
                                "the special block opened here is never closed with `{END_SPECIAL}`: the file is truncated"
                            ),
                        ));
                    }
                    Some(l) if trim(&l.text).starts_with(END_SPECIAL) => break,
                    Some(_) => inside += 1,
                }
            }
            self.warnings.push(LvmWarning::SpecialBlock { line: start, lines: inside });
        }
    }

    fn read_file_header(&mut self) -> Result<(), LvmError> {
        let Some(first) = self.line()? else {
            return Err(
                self.bad(1, format!("the file is empty; a LabVIEW Measurement file begins with `{MAGIC}`"))
            );
        };
        let t = first.text.trim_start_matches('\u{feff}');
        if !t.starts_with(MAGIC) {
            let shown: String = t.chars().take(40).collect();
            return Err(self.bad(
                1,
                format!(
                    "not a LabVIEW Measurement (.lvm) file: it begins with `{shown}`, expected `{MAGIC}`"
                ),
            ));
        }
        let guess = t[MAGIC.len()..].chars().next();
        let mut lines = Vec::new();
        loop {
            let Some(l) = self.line()? else {
                return Err(self.bad(
                    self.line_no,
                    format!(
                        "the file ends inside its file header (no `{END_OF_HEADER}`): the file is truncated"
                    ),
                ));
            };
            if trim(&l.text).starts_with(END_OF_HEADER) {
                break;
            }
            lines.push(l);
        }
        // The separator: named on the `Separator` line, which is itself
        // written with it right after the tag.
        let mut sep = guess.filter(|c| !c.is_alphanumeric()).unwrap_or('\t');
        if let Some(l) = lines.iter().find(|l| l.text.starts_with("Separator")) {
            let rest = &l.text["Separator".len()..];
            let Some(written) = rest.chars().next() else {
                return Err(
                    self.bad(l.no, "`Separator` has no value (expected `Tab`, `Comma` or a character)")
                );
            };
            let value = trim(rest[written.len_utf8()..].split(written).next().unwrap_or(""));
            match separator_char(value) {
                Some(c) if c == written => sep = c,
                Some(c) => {
                    return Err(self.bad(
                        l.no,
                        format!(
                            "`Separator` says {value:?} ({c:?}) but the line itself is separated by {written:?}"
                        ),
                    ));
                }
                None => {
                    return Err(self.bad(
                        l.no,
                        format!("`Separator` is `{value}`; expected `Tab`, `Comma` or a single character"),
                    ));
                }
            }
        }
        let h = &mut self.header;
        h.separator = sep;
        let mut errors = Vec::new();
        for l in &lines {
            if is_blank(&l.text, sep) {
                continue;
            }
            let tag = tag_of(l.no, &l.text, sep);
            let v = tag.values.first().cloned().filter(|v| !v.is_empty());
            match tag.name.as_str() {
                "Writer_Version" => h.writer_version = v.clone(),
                "Reader_Version" => h.reader_version = v.clone(),
                "Decimal_Separator" => match v.as_deref() {
                    Some(".") => (h.decimal_separator, h.decimal_given) = ('.', true),
                    Some(",") => (h.decimal_separator, h.decimal_given) = (',', true),
                    other => errors.push((
                        l.no,
                        format!("`Decimal_Separator` is `{}`; expected `.` or `,`", other.unwrap_or("")),
                    )),
                },
                "Multi_Headings" => match v.as_deref() {
                    Some("Yes") => h.multi_headings = true,
                    Some("No") => h.multi_headings = false,
                    other => errors.push((
                        l.no,
                        format!("`Multi_Headings` is `{}`; expected `Yes` or `No`", other.unwrap_or("")),
                    )),
                },
                "X_Columns" => match v.as_deref() {
                    Some("No") => h.x_columns = XColumns::No,
                    Some("One") => h.x_columns = XColumns::One,
                    Some("Multi") => h.x_columns = XColumns::Multi,
                    other => errors.push((
                        l.no,
                        format!("`X_Columns` is `{}`; expected `No`, `One` or `Multi`", other.unwrap_or("")),
                    )),
                },
                "Time_Pref" => h.time_pref = v.clone(),
                "Operator" => h.operator = v.clone(),
                "Description" => h.description = Some(tag.values.join(" ")),
                "Project" => h.project = v.clone(),
                "Date" => h.date = v.clone(),
                "Time" => h.time = v.clone(),
                _ => {}
            }
            h.tags.push(tag);
        }
        if let Some((line, message)) = errors.into_iter().next() {
            return Err(self.bad(line, message));
        }
        if self.header.decimal_given && self.header.decimal_separator == sep {
            let line = self.header.tags.iter().find(|t| t.name == "Decimal_Separator").map_or(0, |t| t.line);
            return Err(self.bad(line, "the decimal mark is the field separator; the file cannot be read"));
        }
        if let Some(v) = &self.header.writer_version {
            let major = v.split(['.', ',']).next().and_then(|m| m.parse::<u32>().ok());
            if major.is_none_or(|m| m > 2) {
                let line = self.header.tags.iter().find(|t| t.name == "Writer_Version").map_or(0, |t| t.line);
                self.warnings.push(LvmWarning::WriterVersion { line, version: v.clone() });
            }
        }
        Ok(())
    }

    fn num(&self, s: &str) -> Result<Option<f64>, ()> {
        parse_num(s, self.header.decimal_separator, self.header.decimal_given)
    }

    /// Is this first cell the start of data (empty, or a number)?
    fn is_data_start(&self, f0: &str) -> bool {
        f0.is_empty() || self.num(f0).is_ok()
    }

    /// Read the next segment's header, skipping what is left of the current
    /// segment's rows. `None` at the end of the file.
    pub fn next_segment(&mut self) -> Result<Option<&SegmentHeader>, LvmError> {
        while self.in_data {
            self.next_row()?;
        }
        loop {
            let Some(l) = self.line()? else { return Ok(None) };
            let sep = self.header.separator;
            if is_blank(&l.text, sep) {
                continue;
            }
            let f0 = trim(l.text.split(sep).next().unwrap_or("")).to_owned();
            if f0 == "X_Value" || self.is_data_start(&f0) {
                let Some(prev) = &self.seg else {
                    return Err(self.bad(
                        l.no,
                        "data before any segment header (expected `Channels`, `Samples`, … and `***End_of_Header***`)",
                    ));
                };
                let mut s = prev.clone();
                s.index = self.segments;
                s.line = l.no;
                s.inherited = true;
                s.tags.clear();
                s.notes.clear();
                s.row_offset = self.next_offset;
                self.seg = Some(s);
                self.pending = Some(l);
                self.read_heading(true)?;
            } else {
                self.read_segment_header(l)?;
            }
            self.segments += 1;
            let n = self.seg.as_ref().map_or(0, |s| s.channels.len());
            self.counts = vec![0; n];
            self.rows_in_segment = 0;
            self.in_data = true;
            return Ok(self.seg.as_ref());
        }
    }

    fn read_segment_header(&mut self, first: Line) -> Result<(), LvmError> {
        let sep = self.header.separator;
        let start = first.no;
        let mut tags = vec![tag_of(first.no, &first.text, sep)];
        let mut end_line = first.no;
        loop {
            let Some(l) = self.line()? else {
                return Err(self.bad(
                    self.line_no,
                    format!(
                        "the file ends inside the segment header that begins at line {start} (no `{END_OF_HEADER}`): the file is truncated"
                    ),
                ));
            };
            if trim(&l.text).starts_with(END_OF_HEADER) {
                end_line = end_line.max(l.no);
                break;
            }
            if !is_blank(&l.text, sep) {
                tags.push(tag_of(l.no, &l.text, sep));
            }
        }
        let x = self.header.x_columns;
        let Some(ch_tag) = tags.iter().find(|t| t.name == "Channels") else {
            return Err(self.bad(
                end_line,
                format!("the segment header that begins at line {start} has no `Channels` line"),
            ));
        };
        let n = ch_tag
            .values
            .first()
            .and_then(|v| v.parse::<usize>().ok())
            .filter(|&n| n <= 100_000)
            .ok_or_else(|| {
                self.bad(
                    ch_tag.line,
                    format!(
                        "`Channels` is `{}`; expected a whole number of channels",
                        ch_tag.values.first().map_or("", |s| s)
                    ),
                )
            })?;
        // Header cell of channel i (in `values`, i.e. after the tag).
        let cell = |i: usize| if x == XColumns::Multi { 2 * i } else { i };
        let mut channels: Vec<ChannelHeader> = (0..n)
            .map(|i| ChannelHeader {
                name: format!("Channel {i}"),
                unit: None,
                samples: None,
                x0: None,
                dx: None,
                date: None,
                time: None,
                x_dimension: None,
            })
            .collect();
        let mut notes = Vec::new();
        for t in &tags {
            let get = |i: usize| t.values.get(cell(i)).filter(|v| !v.is_empty()).cloned();
            match t.name.as_str() {
                "Notes" => notes.push(t.values.join(&sep.to_string()).trim().to_owned()),
                "Y_Unit_Label" => (0..n).for_each(|i| channels[i].unit = get(i)),
                "X_Dimension" => (0..n).for_each(|i| channels[i].x_dimension = get(i)),
                "Date" => (0..n).for_each(|i| channels[i].date = get(i)),
                "Time" => (0..n).for_each(|i| channels[i].time = get(i)),
                "Samples" => {
                    for i in 0..n {
                        channels[i].samples = match get(i) {
                            None => None,
                            Some(v) => Some(v.parse::<u64>().map_err(|_| {
                                self.bad(
                                    t.line,
                                    format!(
                                        "`Samples` of channel {i}: expected a whole number of samples, found `{v}`"
                                    ),
                                )
                            })?),
                        };
                    }
                }
                "X0" | "Delta_X" => {
                    for i in 0..n {
                        let v = match get(i) {
                            None => None,
                            Some(v) => self.num(&v).map_err(|_| {
                                self.bad(
                                    t.line,
                                    format!(
                                        "`{}` of channel {i}: expected a number (decimal mark `{}`), found `{v}`",
                                        t.name, self.header.decimal_separator
                                    ),
                                )
                            })?,
                        };
                        // Timing must make sense: a step of 0 puts every sample at
                        // one time, a NaN anywhere makes every time NaN.
                        if let Some(x) = v
                            && (!x.is_finite() || (t.name == "Delta_X" && x <= 0.0))
                        {
                            let want =
                                if t.name == "X0" { "a finite number" } else { "a positive, finite step" };
                            return Err(self.bad(
                                t.line,
                                format!("`{}` of channel {i} is {x}; expected {want}", t.name),
                            ));
                        }
                        if t.name == "X0" {
                            channels[i].x0 = v;
                        } else {
                            channels[i].dx = v;
                        }
                    }
                }
                _ => {}
            }
        }
        self.seg = Some(SegmentHeader {
            index: self.segments,
            line: start,
            notes,
            channels,
            tags,
            inherited: false,
            row_offset: 0,
            layout: Layout { n, x, lead: true, comment_heading: false },
        });
        self.next_offset = 0;
        self.read_heading(false)
    }

    /// Read the heading row (`X_Value`, names, `Comment`) if the next line is one.
    fn read_heading(&mut self, inherited: bool) -> Result<(), LvmError> {
        let sep = self.header.separator;
        let Some(l) = self.line()? else { return Ok(()) };
        let f: Vec<&str> = cells(&l.text, sep).into_iter().map(trim).collect();
        let is_heading =
            f.first() == Some(&"X_Value") || f.iter().rev().find(|c| !c.is_empty()) == Some(&"Comment");
        if !is_heading || l.partial {
            self.pending = Some(l);
            return Ok(());
        }
        let seg = self.seg.as_mut().expect("a segment is open");
        if !inherited && seg.layout.x == XColumns::No {
            seg.layout.lead = f.first() == Some(&"X_Value");
        }
        let layout = seg.layout;
        // The heading must agree with `Channels`: as many names, `Comment` where it belongs.
        let names = f.iter().filter(|c| !c.is_empty() && **c != "X_Value" && **c != "Comment").count();
        let comment_at = f.iter().rposition(|c| *c == "Comment");
        if names > layout.n || comment_at.is_some_and(|p| p != layout.comment_col()) {
            let n = layout.n;
            return Err(self.bad(
                l.no,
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

    fn end_segment(&mut self) {
        self.in_data = false;
        if let Some(s) = &self.seg {
            self.next_offset = s.row_offset + self.rows_in_segment;
            if !s.inherited {
                for (c, &read) in s.channels.iter().zip(&self.counts) {
                    if let Some(declared) = c.samples
                        && declared != read
                    {
                        self.warnings.push(LvmWarning::SamplesDiffer {
                            line: s.line,
                            channel: c.name.clone(),
                            declared,
                            read,
                        });
                    }
                }
            }
        }
    }

    /// The next row of the current segment; `None` at its end.
    pub fn next_row(&mut self) -> Result<Option<&Row>, LvmError> {
        if !self.in_data {
            return Ok(None);
        }
        let sep = self.header.separator;
        let Some(l) = self.line()? else {
            self.end_segment();
            return Ok(None);
        };
        if l.partial {
            self.warnings.push(LvmWarning::PartialLastLine { line: l.no, bytes: l.bytes });
            self.end_segment();
            return Ok(None);
        }
        let seg = self.seg.as_ref().expect("a segment is open");
        let layout = seg.layout;
        let f = cells(&l.text, sep);
        let all_empty = f.iter().all(|c| trim(c).is_empty());
        // A blank line ends the segment. A row whose every field is empty is a
        // row of missing values only if it has a field for every channel and
        // more than two (with one channel and no X the two cannot be told apart).
        if all_empty && (f.len() <= 2 || f.len() <= layout.value_col(layout.n.saturating_sub(1))) {
            self.end_segment();
            return Ok(None);
        }
        let f0 = trim(f[0]);
        if !f0.is_empty() && self.num(f0).is_err() {
            if f0 == "X_Value" || SEGMENT_TAGS.contains(&f0) {
                self.end_segment();
                self.pending = Some(l);
                return Ok(None);
            }
            let what = if layout.lead { "an X value" } else { "a value" };
            return Err(self.bad(l.no, format!("column 1: expected {what} (a number), found `{f0}`")));
        }
        // A row may leave out trailing empty fields, but numbers beyond the
        // channels `Channels` declares (where no Comment column was named)
        // mean the header does not describe the data.
        let extra = layout.comment_col();
        if !layout.comment_heading && f.get(extra).is_some_and(|c| matches!(self.num(c), Ok(Some(_)))) {
            return Err(self.bad(
                l.no,
                format!(
                    "column {}: a number beyond the {} channels `Channels` declares; the header does not describe the data",
                    extra + 1,
                    layout.n
                ),
            ));
        }
        let mut row = std::mem::take(&mut self.row);
        row.line = l.no;
        row.index = self.rows_in_segment;
        row.values.clear();
        row.x.clear();
        for i in 0..layout.n {
            let c = layout.value_col(i);
            let v = match f.get(c) {
                None => None,
                Some(s) => self.num(s).map_err(|_| {
                    self.bad(
                        l.no,
                        format!(
                            "column {} (channel `{}`): expected a number (decimal mark `{}`), found `{}`",
                            c + 1,
                            seg.channels[i].name,
                            self.header.decimal_separator,
                            trim(s)
                        ),
                    )
                })?,
            };
            if v.is_some() {
                self.counts[i] += 1;
            }
            row.values.push(v);
        }
        let nx = match layout.x {
            XColumns::No => 0,
            XColumns::One => 1,
            XColumns::Multi => layout.n,
        };
        for i in 0..nx {
            let c = layout.x_col(i).expect("X columns exist");
            let v = match f.get(c) {
                None => None,
                Some(s) => self.num(s).map_err(|_| {
                    self.bad(
                        l.no,
                        format!("column {} (X_Value): expected a number, found `{}`", c + 1, trim(s)),
                    )
                })?,
            };
            row.x.push(v);
        }
        let cc = layout.comment_col();
        row.comment = if f.len() > cc {
            let c = f[cc..].join(&sep.to_string());
            let c = c.trim();
            (!c.is_empty()).then(|| c.to_owned())
        } else {
            None
        };
        self.rows_in_segment += 1;
        self.row = row;
        Ok(Some(&self.row))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_follow_the_decimal_mark() {
        assert_eq!(parse_num(" 1,5E-3 ", ',', true), Ok(Some(1.5e-3)));
        assert_eq!(parse_num("1.5", ',', true), Err(()), "a point in a decimal-comma file");
        assert_eq!(parse_num("1,5", '.', true), Err(()), "a comma in a decimal-point file");
        assert_eq!(parse_num("1,5", '.', false), Ok(Some(1.5)), "version 1: either mark");
        assert_eq!(parse_num("", '.', true), Ok(None));
        assert_eq!(parse_num("-Inf", '.', true), Ok(Some(f64::NEG_INFINITY)));
        assert!(parse_num("NaN", '.', true).unwrap().unwrap().is_nan());
        assert_eq!(parse_num("1.2.3", '.', true), Err(()));
        assert_eq!(parse_num(&"1".repeat(70), '.', true), Err(()));
    }

    #[test]
    fn separators_by_name_or_character() {
        assert_eq!(separator_char("Tab"), Some('\t'));
        assert_eq!(separator_char("Comma"), Some(','));
        assert_eq!(separator_char(";"), Some(';'));
        assert_eq!(separator_char("Pipe"), None);
    }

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
