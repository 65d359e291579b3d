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

mod parallel;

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

/// Parse a number cell: `None` if empty. The bits are `fast_float2`'s for
/// the trimmed cell ([`crate::record::parse_field`]).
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
    crate::record::parse_field(cell).map(Some).ok_or(())
}

/// An open table: the csv reader past the header.
struct Table {
    rdr: csv::Reader<Box<dyn Read>>,
    info: TableInfo,
    /// The first data row, when the first row was not a header.
    first: Option<csv::ByteRecord>,
    /// Where the data rows start: byte offset in the file, 1-based line.
    data_start: (u64, u64),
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
        let bom = if head.starts_with(b"\xEF\xBB\xBF") { 3 } else { 0 };
        let body = head[bom as usize..].to_vec();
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
        let data_start = if header { (bom + rdr.position().byte(), rdr.position().line()) } else { (bom, 1) };
        let first = (!header).then_some(rec);
        Ok(Table { rdr, info: TableInfo { delimiter, header, columns }, first, data_start })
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
#[derive(Debug, Clone, Copy)]
enum Time {
    /// Column k, scaled to seconds; or RFC 3339 timestamps.
    Column(usize, f64),
    /// Row i at i / rate.
    Rate(f64),
}

/// What one row's cells are read by: the table's shape and the columns wanted.
struct RowSpec<'a> {
    path: &'a Path,
    /// The columns' names (for errors).
    names: &'a [String],
    delimiter: u8,
    width: usize,
    header: bool,
    time: Time,
    /// The mapped columns, in [`RunImport::columns`] order.
    chans: &'a [usize],
    decimal_comma: bool,
    utc_offset_h: f64,
}

/// A row's time as its cells give it.
enum RowTime {
    /// Seconds in the file.
    X(f64),
    /// An RFC 3339 timestamp.
    Stamp(std::time::SystemTime),
    /// Given by the rate (Hz): the row's index over it.
    Rate(f64),
}

/// What is wrong with a row's cells.
#[derive(Debug)]
enum RowError {
    /// This many fields, not the header's.
    Fields(usize),
    /// The time cell (column k) is empty.
    TimeEmpty(usize),
    /// Column k is not a number.
    NotNumber(usize),
}

impl RowSpec<'_> {
    /// Whether a row of `n` fields is a blank line (skipped), or an error if it has the wrong count.
    #[inline]
    fn blank<'c>(&self, n: usize, cell: impl Fn(usize) -> &'c [u8]) -> Result<bool, RowError> {
        if n == self.width {
            return Ok(false);
        }
        if n == 1 && cell(0).trim_ascii().is_empty() {
            return Ok(true);
        }
        Err(RowError::Fields(n))
    }

    /// The row's time, from its cells.
    #[inline]
    fn time<'c>(&self, cell: impl Fn(usize) -> &'c [u8], scratch: &mut Vec<u8>) -> Result<RowTime, RowError> {
        match self.time {
            Time::Rate(r) => Ok(RowTime::Rate(r)),
            Time::Column(k, scale) => match number(cell(k), self.decimal_comma, scratch) {
                Ok(Some(v)) => Ok(RowTime::X(v * scale)),
                Ok(None) => Err(RowError::TimeEmpty(k)),
                Err(()) => {
                    timestamp(cell(k), self.utc_offset_h).map(RowTime::Stamp).ok_or(RowError::NotNumber(k))
                }
            },
        }
    }

    /// The mapped cells' values, into `values`.
    #[inline]
    fn values<'c>(
        &self,
        cell: impl Fn(usize) -> &'c [u8],
        values: &mut [Option<f64>],
        scratch: &mut Vec<u8>,
    ) -> Result<(), RowError> {
        for (v, &k) in values.iter_mut().zip(self.chans) {
            *v = number(cell(k), self.decimal_comma, scratch).map_err(|()| RowError::NotNumber(k))?;
        }
        Ok(())
    }

    /// The error `e` at `line`, with the cells of the row for the text of a bad number.
    fn error<'c>(&self, e: RowError, line: u64, cell: impl Fn(usize) -> &'c [u8]) -> ImportError {
        let path = self.path;
        match e {
            RowError::Fields(n) => bad(
                path,
                line,
                format!(
                    "{n} fields, expected {} (as the {} has)",
                    self.width,
                    if self.header { "header" } else { "first row" }
                ),
            )
            .into(),
            RowError::TimeEmpty(k) => ImportError::At {
                path: path.to_owned(),
                at: Loc::Line(line),
                message: format!("the time (column `{}`) is empty", self.names[k]),
            },
            RowError::NotNumber(k) => {
                let text = String::from_utf8_lossy(cell(k).trim_ascii());
                let hint = if !self.decimal_comma && text.contains(',') {
                    " (a decimal comma? pass --decimal-comma)"
                } else {
                    ""
                };
                bad(
                    path,
                    line,
                    format!(
                        "column {} (`{}`): expected a number, found `{text}`{hint}",
                        k + 1,
                        self.names[k]
                    ),
                )
                .into()
            }
        }
    }
}

/// Import the table `path` as stream `opts.stream` of the run in `run_dir`.
///
/// A table whose data rows have no quotes, imported into a stream without
/// a `.cal`, is read in chunks parsed and formatted on every core
/// (the `parallel` module), each sample checked as [`RunImport::push`] checks it;
/// anything else (quoted fields, timestamps as the time, gauge volts
/// through a `.cal`) row by row with the csv crate. The run written, and
/// any error, are the same either way.
pub fn import_csv(
    path: &Path,
    run_dir: &Path,
    opts: &ImportOptions,
    csv_opts: &CsvOptions,
) -> Result<ImportSummary, ImportError> {
    import_csv_with(path, run_dir, opts, csv_opts, parallel::Tuning::default())
}

fn import_csv_with(
    path: &Path,
    run_dir: &Path,
    opts: &ImportOptions,
    csv_opts: &CsvOptions,
    tuning: parallel::Tuning,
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
    let names: Vec<String> = cols.iter().map(|c| c.name.clone()).collect();
    let spec = RowSpec {
        path,
        names: &names,
        delimiter: t.info.delimiter,
        width: cols.len(),
        header: t.info.header,
        time,
        chans: &chans,
        decimal_comma: csv_opts.decimal_comma,
        utc_offset_h: opts.utc_offset_h,
    };
    if tuning.threads > 0
        && let Some(maker) = run.line_maker()?
    {
        match parallel::import(&mut run, &maker, &spec, t.data_start, tuning)? {
            parallel::Outcome::Done => return run.finish(1),
            // Quotes in the data, or timestamps: read again, row by row.
            parallel::Outcome::Declined => run.discard_samples(),
        }
    }
    let mut rec = t.first.take().unwrap_or_default();
    let mut have = !rec.is_empty();
    let mut values: Vec<Option<f64>> = vec![None; chans.len()];
    let mut scratch = Vec::new();
    let mut i: u64 = 0;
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
        let cell = |k: usize| &rec[k];
        match spec.blank(rec.len(), cell) {
            Ok(true) => continue,
            Ok(false) => {}
            Err(e) => return Err(spec.error(e, line, cell)),
        }
        let x = match spec.time(cell, &mut scratch).map_err(|e| spec.error(e, line, cell))? {
            RowTime::X(x) => x,
            RowTime::Rate(r) => i as f64 / r,
            RowTime::Stamp(ts) => {
                if i == 0 {
                    run.align(Some(ts))?;
                }
                ts.duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
            }
        };
        spec.values(cell, &mut values, &mut scratch).map_err(|e| spec.error(e, line, cell))?;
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

    use super::parallel::Tuning;
    use crate::import::Stream;

    /// Import `text` (written to a file) with `tuning`; the stream file's
    /// bytes and the summary's counts, or the error's text.
    fn import_text(
        text: &[u8],
        (stream, map): (Stream, &[(&str, &str)]),
        csv_opts: &CsvOptions,
        tuning: Tuning,
    ) -> Result<(Vec<u8>, u64, f64, f64), Refused> {
        let dir = tempfile::tempdir().unwrap();
        let table = dir.path().join("table.csv");
        std::fs::write(&table, text).unwrap();
        let run = dir.path().join("c").join("r1");
        let map = map.iter().map(|(c, k)| (c.to_string(), k.to_string())).collect();
        let opts = ImportOptions::new(stream, map);
        // The file's path differs per call: compare errors without it.
        let strip = |e: ImportError| Refused(e.to_string().replace(&table.display().to_string(), "TABLE"));
        let s = import_csv_with(&table, &run, &opts, csv_opts, tuning).map_err(strip)?;
        let bytes = std::fs::read(run.join(stream.file())).unwrap();
        Ok((bytes, s.samples, s.t_first_s, s.t_last_s))
    }

    /// An import's error, as its text (without the file's path).
    #[derive(Debug, PartialEq)]
    struct Refused(String);

    const SEQUENTIAL: Tuning = Tuning { chunk_bytes: 0, threads: 0 };

    /// The parallel path gives the row-by-row path's run (bit for bit) or
    /// its error (word for word), for tiny chunks on 1 to 3 threads.
    fn same_either_way(
        text: &[u8],
        stream: (Stream, &[(&str, &str)]),
        csv_opts: &CsvOptions,
    ) -> Result<(Vec<u8>, u64, f64, f64), Refused> {
        let want = import_text(text, stream, csv_opts, SEQUENTIAL);
        for (chunk_bytes, threads) in [(1, 1), (7, 2), (64, 3), (1000, 2), (4 << 20, 2)] {
            let got = import_text(text, stream, csv_opts, Tuning { chunk_bytes, threads });
            assert_eq!(
                got.as_ref().map(|g| String::from_utf8_lossy(&g.0).into_owned()).map_err(|e| &e.0),
                want.as_ref().map(|w| String::from_utf8_lossy(&w.0).into_owned()).map_err(|e| &e.0),
                "chunks of {chunk_bytes} bytes on {threads} threads, for\n{}",
                String::from_utf8_lossy(text)
            );
            assert_eq!(got, want);
        }
        want
    }

    /// A load-cell table of `rows` rows at 10 kHz (forces of a few N with
    /// many digits, as pandas writes them), in the given style.
    fn table(rows: usize, seed: u64, delim: u8, crlf: bool, header: &str) -> Vec<u8> {
        let mut rng = crate::rng::Rng::new(seed);
        let d = delim as char;
        let eol = if crlf { "\r\n" } else { "\n" };
        let mut s = String::new();
        if !header.is_empty() {
            s.push_str(&header.replace(',', &d.to_string()));
            s.push_str(eol);
        }
        for i in 0..rows {
            if header.starts_with(',') || (header.is_empty() && seed.is_multiple_of(2)) {
                s.push_str(&format!("{i}{d}"));
            }
            s.push_str(&format!("{}", i as f64 * 1e-4));
            for k in 0..6 {
                let v = (k as f64 + 1.0) * rng.normal();
                let cell = match rng.next_u64() % 4 {
                    0 => format!("{v}"),
                    1 => format!("{v:.3}"),
                    2 => format!("{v:e}"),
                    _ => format!("{:.0}", v * 10.0),
                };
                s.push(d);
                s.push_str(&cell);
            }
            s.push_str(eol);
        }
        s.into_bytes()
    }

    const LC: (Stream, &[(&str, &str)]) = (Stream::Loadcell, &[]);
    const TUNNEL: (Stream, &[(&str, &str)]) = (Stream::Tunnel, &[]);

    const HEADER: &str = "time,Fx (N),Fy (N),Fz (N),Tx (N·m),Ty (N·m),Tz (N·m)";

    #[test]
    fn parallel_chunks_write_the_rows_the_row_by_row_read_writes() {
        for seed in 0..6 {
            let crlf = seed % 2 == 1;
            let delim = [b',', b'\t', b';'][seed as usize % 3];
            // pandas' unnamed index column before the time, on some.
            let header = if seed < 3 { format!(",{HEADER}") } else { HEADER.to_owned() };
            let text = table(300, seed, delim, crlf, &header);
            let (bytes, n, t0, t1) = same_either_way(&text, LC, &CsvOptions::default()).unwrap();
            assert_eq!(n, 300);
            assert_eq!((t0, t1), (0.0, 299.0 * 1e-4 - 0.0));
            assert_eq!(bytes.iter().filter(|&&b| b == b'\n').count(), 301);
        }
        // A BOM, blank lines (empty, CR only, spaces) and no line end at the end.
        let mut text = b"\xEF\xBB\xBF".to_vec();
        text.extend(table(50, 9, b',', false, HEADER));
        let mid = text.len() / 2 + text[text.len() / 2..].iter().position(|&b| b == b'\n').unwrap() + 1;
        text.splice(mid..mid, b"\n\r\n   \n".iter().copied());
        text.pop();
        let (_, n, _, _) = same_either_way(&text, LC, &CsvOptions::default()).unwrap();
        assert_eq!(n, 50);
        // No header (the columns by number), a rate, a decimal comma, pounds.
        let text = table(40, 3, b';', true, "")
            .iter()
            .map(|&b| if b == b'.' { b',' } else { b })
            .collect::<Vec<_>>();
        let opts = CsvOptions { decimal_comma: true, rate_hz: Some(2000.0), ..Default::default() };
        let map = [
            ("fx_lbf", "#1"),
            ("fy_lbf", "#2"),
            ("fz_lbf", "#3"),
            ("tx_lbfin", "#4"),
            ("ty_lbfin", "#5"),
            ("tz_lbfin", "#6"),
        ];
        let (bytes, n, _, t1) = same_either_way(&text, (Stream::Loadcell, &map), &opts).unwrap();
        assert_eq!((n, t1), (40, 39.0 / 2000.0));
        assert!(bytes.starts_with(b"t_s,seq,fx_lbf,"), "{}", String::from_utf8_lossy(&bytes));
    }

    #[test]
    fn a_tunnel_table_is_the_same_either_way() {
        let mut s = String::from("time [ms],q (Pa),T (°C),rho (kg/m^3)\n");
        for i in 0..200 {
            s.push_str(&format!("{},{},{},1.2{}\n", i, 250.0 + (i % 7) as f64 * 0.01, 21.5, i % 10));
        }
        let (_, n, _, t1) = same_either_way(s.as_bytes(), TUNNEL, &CsvOptions::default()).unwrap();
        assert_eq!((n, t1), (200, 0.199));
        // A negative density at row 150: the same error, naming line 152.
        let bad = s.replacen(",1.24\n", ",-1.24\n", 15);
        let e = same_either_way(bad.as_bytes(), TUNNEL, &CsvOptions::default()).unwrap_err().0;
        assert!(e.contains("line 6:") && e.contains("must both be positive"), "{e}");
    }

    #[test]
    fn parallel_chunks_report_the_row_by_row_error() {
        let good = String::from_utf8(table(120, 5, b',', false, HEADER)).unwrap();
        let lines: Vec<&str> = good.lines().collect();
        let with = |row: usize, line: &str| {
            let mut l = lines.clone();
            l[row] = line;
            l.join("\n") + "\n"
        };
        let cases = [
            (with(60, "0.0059,1,2,3,4,5"), "line 61: 6 fields, expected 7"),
            (with(60, "0.0059,1,2,x,4,5,6"), "line 61: column 4 (`Fz (N)`): expected a number, found `x`"),
            (with(60, "0.0059,1,2,3,4,5,6,7"), "line 61: 8 fields"),
            (with(60, "0.0059,1,2,,4,5,6"), "line 61: channel `Fz (N)` (column fz_n) is empty"),
            (with(60, "0.0059,1,2,3,inf,5,6"), "line 61: channel `Tx (N·m)` (column tx_nm) is inf"),
            (with(60, ",1,2,3,4,5,6"), "line 61: the time (column `time`) is empty"),
            (with(60, "NaN,1,2,3,4,5,6"), "line 61: the time is NaN"),
            (with(60, "0.001,1,2,3,4,5,6"), "line 61: time goes backwards: 0.001 s after 0.0058"),
            (with(1, "5,1,2,3,4,5,6"), "line 3: time goes backwards"),
            (with(60, "0.0059,1,2,1;5,4,5,6"), "expected a number, found `1;5`"),
            (with(60, "0.0059,1,2,\"3\",4,5,6"), ""),
        ];
        for (text, want) in cases {
            let got = same_either_way(text.as_bytes(), LC, &CsvOptions::default());
            match got {
                Err(Refused(e)) => assert!(!want.is_empty() && e.contains(want), "{e}\nwanted: {want}"),
                // A quoted field: read row by row, and imported.
                Ok((_, n, _, _)) => assert!(want.is_empty() && n == 120, "{n} rows; wanted {want}"),
            }
        }
        // The first error in the file wins, whichever chunk finds it first.
        let two = with(100, "0.0099,1,2,x,4,5,6");
        let two = two.replace("\n0.003,", "\n0.003,,");
        let e = same_either_way(two.as_bytes(), LC, &CsvOptions::default()).unwrap_err().0;
        assert!(e.contains("line 32: 8 fields"), "{e}");
    }

    #[test]
    fn timestamps_as_the_time_are_read_row_by_row() {
        let mut s = String::from("Time,Fx (N),Fy (N),Fz (N),Tx (N·m),Ty (N·m),Tz (N·m)\n");
        for i in 0..30 {
            s.push_str(&format!("2019-03-01T12:00:{:02}.{:03}Z,1,2,3,0.1,0.2,0.3\n", i / 10, (i % 10) * 100));
        }
        let (_, n, _, t1) = same_either_way(s.as_bytes(), LC, &CsvOptions::default()).unwrap();
        assert_eq!(n, 30);
        // Timestamps are seconds since 1970 in a double: 0.24 µs apart.
        assert!((t1 - 2.9).abs() < 1e-6, "{t1}");
    }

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
