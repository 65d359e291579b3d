//! The file header of a `.lvm` file: its grammar and its settings.
//!
//! The file begins with `LabVIEW Measurement`, then one `Tag<sep>value`
//! line per setting, closed by `***End_of_Header***`. The settings decide
//! how everything after is read: the field separator (named on the
//! `Separator` line, which is itself written with it), the decimal mark,
//! which X columns the rows carry. So the header is read whole, the
//! separator found first, then every tag applied; a malformed setting is an
//! error naming its line.

use std::io::BufRead;

use super::lines::{Line, Lines, is_blank, separator_char, tag_of, trim};
use super::{END_OF_HEADER, LvmWarning};
use crate::import::lvm::LvmError;

const MAGIC: &str = "LabVIEW Measurement";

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

impl FileHeader {
    /// The defaults of a file that sets nothing: tabs, decimal point, one X column.
    fn with_separator(separator: char) -> FileHeader {
        FileHeader {
            writer_version: None,
            reader_version: None,
            separator,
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
        }
    }

    /// Parse one numeric field in the file's decimal mark: `Ok(None)` if empty.
    pub(super) fn num(&self, s: &str) -> Result<Option<f64>, ()> {
        super::lines::parse_num(s, self.decimal_separator, self.decimal_given)
    }

    /// Apply one header line; a malformed value is returned as `(line, message)`.
    fn apply(&mut self, tag: &Tag) -> Result<(), (u64, String)> {
        let v = tag.values.first().cloned().filter(|v| !v.is_empty());
        let bad = |what: &str, expected: &str| {
            Err((tag.line, format!("`{what}` is `{}`; expected {expected}", v.as_deref().unwrap_or(""))))
        };
        match (tag.name.as_str(), v.as_deref()) {
            ("Writer_Version", _) => self.writer_version = v.clone(),
            ("Reader_Version", _) => self.reader_version = v.clone(),
            ("Decimal_Separator", Some(".")) => (self.decimal_separator, self.decimal_given) = ('.', true),
            ("Decimal_Separator", Some(",")) => (self.decimal_separator, self.decimal_given) = (',', true),
            ("Decimal_Separator", _) => return bad("Decimal_Separator", "`.` or `,`"),
            ("Multi_Headings", Some("Yes")) => self.multi_headings = true,
            ("Multi_Headings", Some("No")) => self.multi_headings = false,
            ("Multi_Headings", _) => return bad("Multi_Headings", "`Yes` or `No`"),
            ("X_Columns", Some("No")) => self.x_columns = XColumns::No,
            ("X_Columns", Some("One")) => self.x_columns = XColumns::One,
            ("X_Columns", Some("Multi")) => self.x_columns = XColumns::Multi,
            ("X_Columns", _) => return bad("X_Columns", "`No`, `One` or `Multi`"),
            ("Time_Pref", _) => self.time_pref = v.clone(),
            ("Operator", _) => self.operator = v.clone(),
            ("Description", _) => self.description = Some(tag.values.join(" ")),
            ("Project", _) => self.project = v.clone(),
            ("Date", _) => self.date = v.clone(),
            ("Time", _) => self.time = v.clone(),
            _ => {}
        }
        Ok(())
    }

    /// The line of the first tag called `name` (0 if none).
    fn line_of(&self, name: &str) -> u64 {
        self.tags.iter().find(|t| t.name == name).map_or(0, |t| t.line)
    }
}

/// Read the file header: the magic line, the tags, the closing `***End_of_Header***`.
pub(super) fn read_file_header<R: BufRead>(lines: &mut Lines<R>) -> Result<FileHeader, LvmError> {
    let (guess, header_lines) = read_header_lines(lines)?;
    let sep = find_separator(lines, &header_lines, guess)?;
    let mut h = FileHeader::with_separator(sep);
    let mut first_error = None;
    for l in &header_lines {
        if is_blank(&l.text, sep) {
            continue;
        }
        let tag = tag_of(l.no, &l.text, sep);
        if let Err(e) = h.apply(&tag) {
            first_error.get_or_insert(e);
        }
        h.tags.push(tag);
    }
    if let Some((line, message)) = first_error {
        return Err(lines.bad(line, message));
    }
    if h.decimal_given && h.decimal_separator == sep {
        return Err(lines.bad(
            h.line_of("Decimal_Separator"),
            "the decimal mark is the field separator; the file cannot be read",
        ));
    }
    if let Some(v) = &h.writer_version {
        let major = v.split(['.', ',']).next().and_then(|m| m.parse::<u32>().ok());
        if major.is_none_or(|m| m > 2) {
            lines
                .warnings
                .push(LvmWarning::WriterVersion { line: h.line_of("Writer_Version"), version: v.clone() });
        }
    }
    Ok(h)
}

/// The magic line and the header's lines up to its end; with the character
/// after the magic (the separator, if the writer put one there).
fn read_header_lines<R: BufRead>(lines: &mut Lines<R>) -> Result<(Option<char>, Vec<Line>), LvmError> {
    let Some(first) = lines.next()? else {
        return Err(
            lines.bad(1, format!("the file is empty; a LabVIEW Measurement file begins with `{MAGIC}`"))
        );
    };
    let t = first.text.trim_start_matches('\u{feff}');
    if !t.starts_with(MAGIC) {
        let shown: String = t.chars().take(40).collect();
        return Err(lines.bad(
            1,
            format!("not a LabVIEW Measurement (.lvm) file: it begins with `{shown}`, expected `{MAGIC}`"),
        ));
    }
    let guess = t[MAGIC.len()..].chars().next();
    let mut out = Vec::new();
    loop {
        let Some(l) = lines.next()? else {
            return Err(lines.bad(
                lines.line_no,
                format!("the file ends inside its file header (no `{END_OF_HEADER}`): the file is truncated"),
            ));
        };
        if trim(&l.text).starts_with(END_OF_HEADER) {
            return Ok((guess, out));
        }
        out.push(l);
    }
}

/// The separator: named on the `Separator` line, which is itself written
/// with it right after the tag; else the character after the magic, else tab.
fn find_separator<R>(lines: &Lines<R>, header_lines: &[Line], guess: Option<char>) -> Result<char, LvmError> {
    let fallback = guess.filter(|c| !c.is_alphanumeric()).unwrap_or('\t');
    let Some(l) = header_lines.iter().find(|l| l.text.starts_with("Separator")) else {
        return Ok(fallback);
    };
    let rest = &l.text["Separator".len()..];
    let Some(written) = rest.chars().next() else {
        return Err(lines.bad(l.no, "`Separator` has no value (expected `Tab`, `Comma` or a character)"));
    };
    let value = trim(rest[written.len_utf8()..].split(written).next().unwrap_or(""));
    match separator_char(value) {
        Some(c) if c == written => Ok(c),
        Some(c) => Err(lines.bad(
            l.no,
            format!("`Separator` says {value:?} ({c:?}) but the line itself is separated by {written:?}"),
        )),
        None => Err(lines
            .bad(l.no, format!("`Separator` is `{value}`; expected `Tab`, `Comma` or a single character"))),
    }
}
