//! Text tables (CSV, TSV, semicolon-separated) from MATLAB, Excel, pandas
//! or a LabVIEW spreadsheet file: the CSV adapter of the import core.
//!
//! Older campaigns sit in tables, one row per sample, one column per
//! channel, written by whatever tool was at hand, so the reader takes what
//! those tools write:
//!
//! - the delimiter (`,`, `;`, tab) is detected from the first line unless given;
//!   numbers may use a decimal comma (Excel in much of Europe writes `;` and `1,5`);
//! - a UTF-8 byte-order mark (Excel's "CSV UTF-8"), CR LF line ends, quoted
//!   header cells (pandas, MATLAB `writetable`), exponent notation, blank lines;
//! - a header row, or none (MATLAB `writematrix`, LabVIEW "Write To
//!   Spreadsheet File"): then the columns are `#0`, `#1`, …;
//! - unit suffixes in header names (`Fx (N)`, `fx [lbf]`, `q_psf`): with no
//!   `--map` the names map themselves (see [`crate::import::RunImport::resolve`]);
//! - the time from a time column (`t_s`, `time`, `Time (s)`, `t [ms]`, or
//!   `--time-column`; seconds, or RFC 3339 timestamps, which give the run's
//!   start) or a rate (`--rate`, sample i at i/rate).
//!
//! The file is read once, row by row (only the mapped columns are parsed),
//! and every malformed row is an error naming the line: a row with another
//! number of fields than the header, a cell that is not a number (naming
//! the column, with a hint when it looks like a decimal comma).

use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

use super::{ChannelInfo, Format, ImportError, ImportOptions, ImportSummary, Loc, RunImport, Source};

/// An error reading a table. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    /// I/O failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is malformed at a line.
    #[error("{}: line {line}: {message}", path.display())]
    Bad {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: u64,
        /// What is wrong and what was expected.
        message: String,
    },
}

/// How a table is read (the format options of `wtdaq import csv`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CsvOptions {
    /// The field delimiter; `None`: detected from the first line (`,`, `;` or tab).
    pub delimiter: Option<u8>,
    /// Numbers use a decimal comma (`1,5`).
    pub decimal_comma: bool,
    /// The time column: a header name or `#k`; `None`: found by its name, unless `rate_hz`.
    pub time_column: Option<String>,
    /// Samples per second, when there is no time column (sample i at i/rate s).
    pub rate_hz: Option<f64>,
}

/// Parse `--delimiter`: `,`, `;`, `tab` (or `\t`), `comma`, `semicolon`, `|`.
pub fn parse_delimiter(s: &str) -> Result<u8, ImportError> {
    Ok(match s {
        "," | "comma" => b',',
        ";" | "semicolon" => b';',
        "tab" | "\\t" | "\t" => b'\t',
        "|" | "pipe" => b'|',
        " " | "space" => b' ',
        _ => {
            return Err(ImportError::Usage(format!(
                "--delimiter `{s}`: expected `,`, `;`, `tab`, `|` or `space`"
            )));
        }
    })
}

/// A table's shape: its delimiter, whether it has a header, its columns.
#[derive(Debug, Clone, PartialEq)]
pub struct TableInfo {
    /// The delimiter used.
    pub delimiter: u8,
    /// The first row is a header.
    pub header: bool,
    /// The columns (header names, or `#k`).
    pub columns: Vec<ChannelInfo>,
}

impl TableInfo {
    /// `{"delimiter", "header", "columns": [{"index", "name", "time", "loadcell", "tunnel"}]}`:
    /// each column with the run column its name maps to, if any, and whether it is a time column.
    pub fn to_json(&self) -> serde_json::Value {
        use super::map::{auto_column, time_scale};
        let cols: Vec<_> = self
            .columns
            .iter()
            .enumerate()
            .map(|(k, c)| {
                serde_json::json!({
                    "index": k,
                    "name": c.name,
                    "time": time_scale(c).is_some(),
                    "loadcell": auto_column(super::Stream::Loadcell, c),
                    "tunnel": auto_column(super::Stream::Tunnel, c),
                })
            })
            .collect();
        let d = match self.delimiter {
            b'\t' => "tab".to_owned(),
            b => (b as char).to_string(),
        };
        serde_json::json!({ "delimiter": d, "header": self.header, "columns": cols })
    }
}

/// The delimiter the first line suggests: the most frequent of tab, `;`, `,` outside quotes.
fn detect_delimiter(first_line: &[u8]) -> u8 {
    let mut counts = [(b'\t', 0usize), (b';', 0), (b',', 0)];
    let mut quoted = false;
    for &b in first_line {
        if b == b'"' {
            quoted = !quoted;
        } else if !quoted && let Some(c) = counts.iter_mut().find(|(d, _)| *d == b) {
            c.1 += 1;
        }
    }
    counts.iter().max_by_key(|(_, n)| *n).filter(|(_, n)| *n > 0).map_or(b',', |(d, _)| *d)
}

/// Parse a number cell: `None` if empty.
#[inline]
fn number(cell: &[u8], decimal_comma: bool, buf: &mut Vec<u8>) -> Result<Option<f64>, ()> {
    let cell = cell.trim_ascii();
    if cell.is_empty() {
        return Ok(None);
    }
    let cell = if decimal_comma && cell.contains(&b',') {
        buf.clear();
        buf.extend(cell.iter().map(|&b| if b == b',' { b'.' } else { b }));
        &buf[..]
    } else {
        cell
    };
    match fast_float2::parse::<f64, _>(cell) {
        Ok(v) => Ok(Some(v)),
        Err(_) => Err(()),
    }
}

/// An open table: the csv reader past the header.
struct Table {
    rdr: csv::Reader<Box<dyn Read>>,
    info: TableInfo,
    /// The first data row, when the first row was not a header.
    first: Option<csv::ByteRecord>,
}

fn bad(path: &Path, line: u64, message: impl Into<String>) -> CsvError {
    CsvError::Bad { path: path.to_owned(), line, message: message.into() }
}

impl Table {
    fn open(path: &Path, opts: &CsvOptions) -> Result<Table, CsvError> {
        let io = |e| CsvError::Io { path: path.to_owned(), source: e };
        let mut f = BufReader::with_capacity(1 << 20, File::open(path).map_err(io)?);
        // Peek the start for the BOM and the first line.
        let mut head = Vec::new();
        (&mut f).take(64 * 1024).read_to_end(&mut head).map_err(io)?;
        let body = head.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(&head).to_vec();
        if body.is_empty() {
            return Err(bad(
                path,
                1,
                "the file is empty; expected a table (a header row and one row per sample)",
            ));
        }
        let first_line = body.split(|&b| b == b'\n').next().unwrap_or(&[]);
        let delimiter = opts.delimiter.unwrap_or_else(|| detect_delimiter(first_line));
        if delimiter == b',' && opts.decimal_comma && opts.delimiter.is_none() {
            return Err(bad(
                path,
                1,
                "--decimal-comma with a comma-separated file: give the real delimiter with --delimiter (e.g. `;`)",
            ));
        }
        let src: Box<dyn Read> = Box::new(std::io::Cursor::new(body).chain(f));
        let mut rdr = csv::ReaderBuilder::new()
            .delimiter(delimiter)
            .has_headers(false)
            .flexible(true)
            // No `Trim::All`: it rebuilds every record in a new allocation.
            // Each cell read is trimmed on its own (`number`, `timestamp`,
            // the header names), which is the same rule.
            // LF ends a record; the CR before it is trimmed with its cell.
            // (With CR LF as the terminator the reader counts a record's line
            // before its LF.)
            .terminator(csv::Terminator::Any(b'\n'))
            .buffer_capacity(1 << 20)
            .from_reader(src);
        let mut rec = csv::ByteRecord::new();
        let ok = rdr.read_byte_record(&mut rec).map_err(|e| csv_err(path, e))?;
        if !ok {
            return Err(bad(path, 1, "the file has no rows"));
        }
        let mut scratch = Vec::new();
        let header = rec.iter().any(|c| number(c, opts.decimal_comma, &mut scratch).is_err());
        let columns: Vec<ChannelInfo> = if header {
            rec.iter().map(|c| ChannelInfo::new(String::from_utf8_lossy(c).trim().to_owned(), None)).collect()
        } else {
            (0..rec.len()).map(|k| ChannelInfo::new(format!("#{k}"), None)).collect()
        };
        let first = (!header).then_some(rec);
        Ok(Table { rdr, info: TableInfo { delimiter, header, columns }, first })
    }
}

fn csv_err(path: &Path, e: csv::Error) -> CsvError {
    let line = e.position().map_or(0, |p| p.line());
    match e.into_kind() {
        csv::ErrorKind::Io(e) => CsvError::Io { path: path.to_owned(), source: e },
        other => bad(path, line, format!("{other:?}")),
    }
}

/// Read a table's shape (delimiter, header, columns) without importing it.
pub fn inspect(path: &Path, opts: &CsvOptions) -> Result<TableInfo, CsvError> {
    Ok(Table::open(path, opts)?.info)
}

/// How the time of each row is found.
enum Time {
    /// Column k, scaled to seconds; or RFC 3339 timestamps.
    Column(usize, f64),
    /// Row i at i / rate.
    Rate(f64),
}

/// Import the table `path` as stream `opts.stream` of the run in `run_dir`.
pub fn import_csv(
    path: &Path,
    run_dir: &Path,
    opts: &ImportOptions,
    csv_opts: &CsvOptions,
) -> Result<ImportSummary, ImportError> {
    let mut run = RunImport::begin(Source::new(path, Format::Csv), run_dir, opts)?;
    let mut t = Table::open(path, csv_opts)?;
    let cols = &t.info.columns;
    let usage = |m: String| ImportError::Usage(format!("{}: {m}", path.display()));
    let time = match (&csv_opts.time_column, csv_opts.rate_hz) {
        (Some(_), Some(_)) => return Err(usage("give --time-column or --rate, not both".into())),
        (None, Some(r)) if r.is_finite() && r > 0.0 => Time::Rate(r),
        (None, Some(r)) => {
            return Err(usage(format!("--rate {r}: expected a positive number of samples per second")));
        }
        (Some(name), None) => {
            let k = super::map::find_channel(cols, name).map_err(|e| {
                usage(format!("--time-column {name}: {e}; the columns found: {}", super::map::found(cols)))
            })?;
            Time::Column(k, super::map::time_scale(&cols[k]).unwrap_or(1.0))
        }
        (None, None) => {
            match cols.iter().enumerate().find_map(|(k, c)| super::map::time_scale(c).map(|s| (k, s))) {
                Some((k, s)) => Time::Column(k, s),
                None => {
                    return Err(usage(format!(
                        "no time column (a column named t_s, time, `Time (s)`, …); the columns found: {}. Pass --time-column NAME or --rate HZ",
                        super::map::found(cols)
                    )));
                }
            }
        }
    };
    let time_col = match time {
        Time::Column(k, _) => Some(k),
        Time::Rate(r) => {
            run.set_rate(r);
            None
        }
    };
    let chans = run.resolve(cols, time_col)?;
    if let Some(k) = time_col
        && chans.contains(&k)
    {
        return Err(usage(format!("the time column `{}` is also mapped to a run column", cols[k].name)));
    }
    let width = cols.len();
    let names: Vec<String> = cols.iter().map(|c| c.name.clone()).collect();
    let dc = csv_opts.decimal_comma;
    let mut rec = t.first.take().unwrap_or_default();
    let mut have = !rec.is_empty();
    let mut values: Vec<Option<f64>> = vec![None; chans.len()];
    let mut scratch = Vec::new();
    let mut i: u64 = 0;
    let not_number = |line: u64, k: usize, cell: &[u8]| -> ImportError {
        let text = String::from_utf8_lossy(cell.trim_ascii());
        let hint = if !dc && text.contains(',') { " (a decimal comma? pass --decimal-comma)" } else { "" };
        bad(path, line, format!("column {} (`{}`): expected a number, found `{text}`{hint}", k + 1, names[k]))
            .into()
    };
    loop {
        if !have {
            match t.rdr.read_byte_record(&mut rec) {
                Ok(true) => {}
                Ok(false) => break,
                Err(e) => return Err(csv_err(path, e).into()),
            }
        }
        have = false;
        let line = rec.position().map_or(0, |p| p.line());
        if rec.len() != width {
            if rec.len() == 1 && rec.get(0).is_some_and(|c| c.trim_ascii().is_empty()) {
                continue;
            }
            return Err(bad(
                path,
                line,
                format!(
                    "{} fields, expected {width} (as the {} has)",
                    rec.len(),
                    if t.info.header { "header" } else { "first row" }
                ),
            )
            .into());
        }
        let x = match time {
            Time::Rate(r) => i as f64 / r,
            Time::Column(k, scale) => {
                let cell = &rec[k];
                match number(cell, dc, &mut scratch) {
                    Ok(Some(v)) => v * scale,
                    Ok(None) => {
                        return Err(
                            run.at(Loc::Line(line), format!("the time (column `{}`) is empty", names[k]))
                        );
                    }
                    Err(()) => match timestamp(cell, opts.utc_offset_h) {
                        Some(ts) => {
                            if i == 0 {
                                run.align(Some(ts))?;
                            }
                            ts.duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
                        }
                        None => return Err(not_number(line, k, cell)),
                    },
                }
            }
        };
        for (v, &k) in values.iter_mut().zip(&chans) {
            *v = number(&rec[k], dc, &mut scratch).map_err(|()| not_number(line, k, &rec[k]))?;
        }
        let t_s = run.t_s(Loc::Line(line), x)?;
        run.push(Loc::Line(line), t_s, &values)?;
        i += 1;
    }
    run.finish(1)
}

/// An RFC 3339 timestamp cell (`2019-03-01T12:00:00.5Z`, or with a space and no zone,
/// read as local time `utc_offset_h` ahead of UTC).
fn timestamp(cell: &[u8], utc_offset_h: f64) -> Option<std::time::SystemTime> {
    let s = std::str::from_utf8(cell).ok()?.trim();
    if !s.as_bytes().first()?.is_ascii_digit() || !s.contains('-') {
        return None;
    }
    let t = humantime::parse_rfc3339_weak(s).ok()?;
    let zoned = s.ends_with('Z') || s.ends_with('z');
    if zoned || utc_offset_h == 0.0 {
        return Some(t);
    }
    let off = std::time::Duration::try_from_secs_f64(utc_offset_h.abs() * 3600.0).ok()?;
    if utc_offset_h > 0.0 { t.checked_sub(off) } else { t.checked_add(off) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delimiters_are_detected_outside_quotes() {
        assert_eq!(detect_delimiter(b"t\tFx\tFy"), b'\t');
        assert_eq!(detect_delimiter(b"t;Fx;Fy"), b';');
        assert_eq!(detect_delimiter(b"\"a;b\",c,d"), b',');
        assert_eq!(detect_delimiter(b"single"), b',');
    }

    #[test]
    fn numbers_and_decimal_commas() {
        let mut b = Vec::new();
        assert_eq!(number(b" 1.5e3 ", false, &mut b), Ok(Some(1500.0)));
        assert_eq!(number(b"-2,25", true, &mut b), Ok(Some(-2.25)));
        assert_eq!(number(b"", false, &mut b), Ok(None));
        assert!(number(b"1,5", false, &mut b).is_err());
        assert!(number(b"x", false, &mut b).is_err());
        assert_eq!(parse_delimiter("tab").unwrap(), b'\t');
        assert!(parse_delimiter("::").is_err());
    }

    #[test]
    fn timestamps_read_in_utc_or_local_time() {
        let t = timestamp(b"2019-03-01T12:00:00.5Z", -5.0).unwrap();
        assert_eq!(humantime::format_rfc3339_millis(t).to_string(), "2019-03-01T12:00:00.500Z");
        let t = timestamp(b"2019-03-01 12:00:00", -5.0).unwrap();
        assert_eq!(humantime::format_rfc3339(t).to_string(), "2019-03-01T17:00:00Z");
        assert!(timestamp(b"12.5", 0.0).is_none());
    }
}
