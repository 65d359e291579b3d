//! The physical lines of a `.lvm` file and the cells inside them.
//!
//! Everything above the header grammar lives here: one line at a time
//! (LF or CR LF, UTF-8 or Latin-1 decided line by line, at most
//! [`MAX_LINE_BYTES`]), special blocks skipped and counted, one line of
//! look-ahead that a reader can push back, and the small cell helpers
//! (trimming, blank lines, tags, numbers in the file's decimal mark). The
//! segment and row readers build on it without touching bytes.

use std::io::{BufRead, Read};
use std::path::PathBuf;

use super::{LvmWarning, Tag};
use crate::import::lvm::LvmError;

const START_SPECIAL: &str = "***Start_Special***";
const END_SPECIAL: &str = "***End_Special***";
/// The longest line read, in bytes (a row of 100,000 channels fits); a longer
/// one is an error, so a corrupted file cannot fill the memory.
pub const MAX_LINE_BYTES: usize = 16 << 20;

/// One decoded line.
pub(super) struct Line {
    /// 1-based line number.
    pub no: u64,
    /// The text, without its line ending.
    pub text: String,
    /// The file ended before the line's newline.
    pub partial: bool,
    /// Bytes read for it.
    pub bytes: usize,
}

/// The lines of one file, with what was noticed reading them.
pub(super) struct Lines<R> {
    src: R,
    /// The file, for errors.
    pub path: PathBuf,
    /// The number of the last physical line read.
    pub line_no: u64,
    raw: Vec<u8>,
    pending: Option<Line>,
    latin1_seen: bool,
    /// Every warning of the file so far, in the order noticed.
    pub warnings: Vec<LvmWarning>,
}

impl<R> Lines<R> {
    /// Lines of `src`, named `path` in errors.
    pub(super) fn new(src: R, path: PathBuf) -> Self {
        Lines {
            src,
            path,
            line_no: 0,
            raw: Vec::with_capacity(256),
            pending: None,
            latin1_seen: false,
            warnings: Vec::new(),
        }
    }

    /// An error at `line` of this file.
    pub(super) fn bad(&self, line: u64, message: impl Into<String>) -> LvmError {
        LvmError::bad(&self.path, line, message)
    }

    /// Give back a line read ahead: the next [`Lines::next`] returns it.
    pub(super) fn push_back(&mut self, line: Line) {
        self.pending = Some(line);
    }
}

impl<R: BufRead> Lines<R> {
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
        let text = self.decode(end);
        Ok(Some(Line { no: self.line_no, text, partial, bytes: n }))
    }

    /// The first `end` bytes of the raw line as text: UTF-8, else Latin-1 (reported once).
    fn decode(&mut self, end: usize) -> String {
        let bytes = &self.raw[..end];
        match std::str::from_utf8(bytes) {
            Ok(s) => s.to_owned(),
            Err(_) => {
                if !self.latin1_seen {
                    self.latin1_seen = true;
                    self.warnings.push(LvmWarning::Latin1 { line: self.line_no });
                }
                bytes.iter().map(|&b| char::from(b)).collect()
            }
        }
    }

    /// The next line outside special blocks.
    pub(super) fn next(&mut self) -> Result<Option<Line>, LvmError> {
        loop {
            let Some(l) = self.raw_line()? else { return Ok(None) };
            if !trim(&l.text).starts_with(START_SPECIAL) {
                return Ok(Some(l));
            }
            self.skip_special(l.no)?;
        }
    }

    /// Skip the special block opened at line `start`, up to its close.
    fn skip_special(&mut self, start: u64) -> Result<(), LvmError> {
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
        Ok(())
    }
}

/// A cell without its padding (spaces, a byte-order mark).
pub(super) fn trim(s: &str) -> &str {
    s.trim_matches(|c: char| c == ' ' || c == '\u{feff}')
}

/// Whether a line has nothing but separators and white space.
pub(super) fn is_blank(text: &str, sep: char) -> bool {
    text.chars().all(|c| c == sep || c.is_whitespace())
}

/// Parse one numeric field: `Ok(None)` if empty.
pub(super) fn parse_num(s: &str, dec: char, dec_given: bool) -> Result<Option<f64>, ()> {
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

/// The character a `Separator` value names (`Tab`, `Comma`, … or the character itself).
pub(super) fn separator_char(value: &str) -> Option<char> {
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

/// The cells of a line.
pub(super) fn cells(text: &str, sep: char) -> Vec<&str> {
    text.split(sep).collect()
}

/// A header line as a [`Tag`]: its first cell and the trimmed others, trailing empty ones removed.
pub(super) fn tag_of(no: u64, text: &str, sep: char) -> Tag {
    let mut f = cells(text, sep).into_iter().map(|s| trim(s).to_owned());
    let name = f.next().unwrap_or_default();
    let mut values: Vec<String> = f.collect();
    while values.last().is_some_and(|v| v.is_empty()) {
        values.pop();
    }
    Tag { line: no, name, values }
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
}
