//! The CSV plumbing every run-stream reader shares ([`CsvStream`]).
//!
//! Opening a run file (refusing FIFOs and devices, finding where its last
//! whole line ends so a killed writer's partial line is left out and said),
//! reading the header (names trimmed and lower-cased, duplicates refused),
//! looking columns up by name, parsing one field at a time with an error
//! that names the file, line and column, and the `t_s`/`seq` order checks.
//! The load-cell, tunnel and event readers are thin layers over it, so a
//! malformed file reads the same way whichever stream it is.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use csv::ByteRecord;

use super::ReadWarning;
use crate::record::RecordError;

/// The CSV plumbing both stream readers share: opening (with partial-line
/// detection), header lookup, field parsing with located errors, and the
/// `t_s`/`seq` checks.
pub(super) struct CsvStream {
    pub(super) path: PathBuf,
    pub(super) rdr: csv::Reader<Box<dyn Read + Send + Sync>>,
    pub(super) headers: Vec<String>,
    pub(super) rec: ByteRecord,
    pub(super) line: u64,
    pub(super) last_t: f64,
    pub(super) last_seq: Option<u64>,
    pub(super) warnings: Vec<ReadWarning>,
    pub(super) lost: u64,
    pub(super) rows: u64,
    /// Hand out non-finite values of the data columns (not `t_s`) for the
    /// caller to reject and count, instead of stopping at them.
    pub(super) lenient: bool,
}

/// Where the last whole line of a file ends: its length if it ends in `\n`,
/// else one past the last `\n` (0 if there is none).
pub(crate) fn whole_lines_len(file: &mut File) -> std::io::Result<u64> {
    let len = file.metadata()?.len();
    let mut end = len;
    let mut buf = vec![0u8; 4096];
    while end > 0 {
        let start = end.saturating_sub(buf.len() as u64);
        let n = (end - start) as usize;
        file.seek(SeekFrom::Start(start))?;
        file.read_exact(&mut buf[..n])?;
        if end == len && buf[n - 1] == b'\n' {
            file.seek(SeekFrom::Start(0))?;
            return Ok(len);
        }
        if let Some(i) = memchr::memrchr(b'\n', &buf[..n]) {
            file.seek(SeekFrom::Start(0))?;
            return Ok(start + i as u64 + 1);
        }
        end = start;
    }
    file.seek(SeekFrom::Start(0))?;
    Ok(0)
}

/// The csv reader every stream uses: records end at `\n`, so that a
/// record's line is the count of `\n` before it whether lines end in `\n`
/// or `\r\n` (with the csv crate's default, which also ends a record at a
/// lone `\r`, every line after a `\r\n` was counted one short). The `\r`
/// of a `\r\n` is left at the end of a line's last field, where the
/// trimming of every field ([`CsvStream::field`]) and of the header's names
/// removes it; a line holding only `\r` is a blank line ([`CsvStream::advance`]).
/// A file with lone `\r` line ends and no `\n` was never read: it is one
/// partial line ([`whole_lines_len`]).
fn builder() -> csv::ReaderBuilder {
    let mut b = csv::ReaderBuilder::new();
    b.terminator(csv::Terminator::Any(b'\n')).buffer_capacity(1 << 17);
    b
}

impl CsvStream {
    pub(super) fn open(path: &Path) -> Result<CsvStream, RecordError> {
        crate::record::check_regular_file(path)?;
        let mut file = File::open(path).map_err(|e| RecordError::io(path, e))?;
        let whole = whole_lines_len(&mut file).map_err(|e| RecordError::io(path, e))?;
        let len = file.metadata().map_err(|e| RecordError::io(path, e))?.len();
        let mut warnings = Vec::new();
        if whole < len {
            warnings.push(ReadWarning::PartialLastLine { path: path.to_owned(), bytes: len - whole });
        }
        let mut rdr = builder()
            .has_headers(true)
            .from_reader(Box::new(file.take(whole)) as Box<dyn Read + Send + Sync>);
        let headers = rdr
            .headers()
            .map_err(|e| csv_err(path, e))?
            .iter()
            .map(|h| h.trim().to_ascii_lowercase())
            .collect::<Vec<_>>();
        if headers.is_empty() || (headers.len() == 1 && headers[0].is_empty()) {
            return Err(RecordError::BadRow {
                path: path.to_owned(),
                line: 1,
                message: "no header row (expected column names such as `t_s,seq,...`)".into(),
            });
        }
        for (i, h) in headers.iter().enumerate() {
            if let Some(j) = headers[..i].iter().position(|x| x == h) {
                return Err(RecordError::BadRow {
                    path: path.to_owned(),
                    line: 1,
                    message: format!(
                        "the header names column `{h}` twice (columns {} and {}); refusing to guess which one holds the data",
                        j + 1,
                        i + 1
                    ),
                });
            }
        }
        Ok(CsvStream {
            path: path.to_owned(),
            rdr,
            headers,
            rec: ByteRecord::new(),
            line: 1,
            last_t: f64::NEG_INFINITY,
            last_seq: None,
            warnings,
            lost: 0,
            rows: 0,
            lenient: false,
        })
    }

    /// A stream over `bytes`, whole lines from the middle of this stream's
    /// file (no header row): the same columns, with line numbers counted
    /// from 1 at the first byte.
    pub(super) fn chunk(&self, bytes: Vec<u8>) -> CsvStream {
        let rdr = builder()
            .has_headers(false)
            .flexible(true)
            .from_reader(Box::new(std::io::Cursor::new(bytes)) as Box<dyn Read + Send + Sync>);
        CsvStream {
            path: self.path.clone(),
            rdr,
            headers: self.headers.clone(),
            rec: ByteRecord::new(),
            line: 0,
            last_t: f64::NEG_INFINITY,
            last_seq: None,
            warnings: Vec::new(),
            lost: 0,
            rows: 0,
            lenient: self.lenient,
        }
    }

    pub(super) fn col(&self, name: &str) -> Option<usize> {
        self.headers.iter().position(|h| h == name)
    }

    /// The first of `names` present, with its index; else a missing-column
    /// error. Where a file holds the same quantity in two units (the
    /// recorder writes `q_psf` and `q_pa`), the first of `names` is read.
    pub(super) fn col_of(&self, names: &[&str]) -> Result<(usize, usize), RecordError> {
        names.iter().enumerate().find_map(|(k, n)| self.col(n).map(|i| (i, k))).ok_or_else(|| {
            RecordError::MissingColumn {
                path: self.path.clone(),
                expected: names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(" or "),
            }
        })
    }

    /// Read the next row; false at the end. A blank line is skipped,
    /// whichever its line end.
    pub(super) fn advance(&mut self) -> Result<bool, RecordError> {
        let mut more = self.rdr.read_byte_record(&mut self.rec).map_err(|e| csv_err(&self.path, e))?;
        while more && self.rec.len() == 1 && self.rec[0] == *b"\r" {
            more = self.rdr.read_byte_record(&mut self.rec).map_err(|e| csv_err(&self.path, e))?;
        }
        if more {
            self.line = self.rec.position().map_or(self.line + 1, |p| p.line());
            if self.rec.len() != self.headers.len() {
                return Err(RecordError::BadRow {
                    path: self.path.clone(),
                    line: self.line,
                    message: format!(
                        "{} fields, expected {} as in the header",
                        self.rec.len(),
                        self.headers.len()
                    ),
                });
            }
            self.rows += 1;
        }
        Ok(more)
    }

    /// Field `col` of the current row, surrounding ASCII whitespace trimmed.
    ///
    /// Trimming here, on the few fields a reader uses, rather than with the
    /// csv crate's `Trim::All` (which rebuilds every record in a fresh
    /// allocation) gives the same fields at a third less cost per row.
    pub(super) fn field(&self, col: usize) -> &[u8] {
        self.rec[col].trim_ascii()
    }

    pub(super) fn bad(&self, col: usize, expected: &str) -> RecordError {
        RecordError::BadField {
            path: self.path.clone(),
            line: self.line,
            column: self.headers[col].clone(),
            expected: expected.into(),
            found: String::from_utf8_lossy(self.field(col)).into_owned(),
        }
    }

    pub(super) fn f64(&self, col: usize) -> Result<f64, RecordError> {
        match fast_float2::parse::<f64, _>(self.field(col)) {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(self.bad(col, "a finite number")),
        }
    }

    /// A data value: as [`Self::f64`], but a lenient stream hands out NaN
    /// and infinities (written `NaN`, `inf`, or a number beyond f64's range)
    /// for the caller to reject.
    pub(super) fn value(&self, col: usize) -> Result<f64, RecordError> {
        if !self.lenient {
            return self.f64(col);
        }
        fast_float2::parse::<f64, _>(self.field(col)).map_err(|_| self.bad(col, "a number"))
    }

    pub(super) fn u64(&self, col: usize) -> Result<u64, RecordError> {
        std::str::from_utf8(self.field(col))
            .ok()
            .and_then(|s| s.parse::<u64>().ok())
            .ok_or_else(|| self.bad(col, "a whole number >= 0"))
    }

    /// `t_s` must not go backwards.
    pub(super) fn check_time(&mut self, col: usize) -> Result<f64, RecordError> {
        let t = self.f64(col)?;
        if t < self.last_t {
            return Err(RecordError::BadRow {
                path: self.path.clone(),
                line: self.line,
                message: format!("`t_s` goes backwards: {t} after {}", self.last_t),
            });
        }
        self.last_t = t;
        Ok(t)
    }

    /// `seq` must increase; a jump is a gap, recorded as a warning.
    pub(super) fn check_seq(&mut self, col: usize, t_s: f64) -> Result<u64, RecordError> {
        let seq = self.u64(col)?;
        if let Some(prev) = self.last_seq {
            if seq <= prev {
                return Err(RecordError::BadRow {
                    path: self.path.clone(),
                    line: self.line,
                    message: format!("`seq` does not increase: {seq} after {prev}"),
                });
            }
            if seq > prev + 1 {
                let lost = seq - prev - 1;
                self.lost += lost;
                self.warnings.push(ReadWarning::Gap {
                    path: self.path.clone(),
                    line: self.line,
                    t_s,
                    after_seq: prev,
                    lost,
                });
            }
        }
        self.last_seq = Some(seq);
        Ok(seq)
    }
}

pub(super) fn csv_err(path: &Path, e: csv::Error) -> RecordError {
    let line = e.position().map_or(0, |p| p.line());
    let text = e.to_string();
    match e.into_kind() {
        csv::ErrorKind::Io(source) => RecordError::io(path, source),
        csv::ErrorKind::UnequalLengths { expected_len, len, .. } => RecordError::BadRow {
            path: path.to_owned(),
            line,
            message: format!("{len} fields, expected {expected_len} as in the header"),
        },
        csv::ErrorKind::Utf8 { err, .. } => RecordError::BadRow {
            path: path.to_owned(),
            line,
            message: format!(
                "field {} is not UTF-8 text (invalid bytes after byte {} of the field); run files are UTF-8 CSV",
                err.field() + 1,
                err.valid_up_to()
            ),
        },
        _ => RecordError::BadRow { path: path.to_owned(), line, message: text },
    }
}

/// The accessors a stream reader (a struct with a `s: CsvStream` field)
/// has over its stream: written once, for [`super::LoadcellReader`] and
/// [`super::TunnelReader`].
macro_rules! stream_accessors {
    () => {
        /// The line of the sample last read (1 is the header).
        pub fn line(&self) -> u64 {
            self.s.line
        }
        /// Partial last line and gaps seen so far.
        pub fn warnings(&self) -> &[ReadWarning] {
            &self.s.warnings
        }
        /// Samples lost in gaps so far.
        pub fn lost(&self) -> u64 {
            self.s.lost
        }
        /// Rows read so far.
        pub fn rows(&self) -> u64 {
            self.s.rows
        }
        /// The file.
        pub fn path(&self) -> &Path {
            &self.s.path
        }
    };
}
pub(super) use stream_accessors;
