//! Streaming readers of `loadcell.csv`, `tunnel.csv` and `events.csv`.
//!
//! Columns are found by header name, so extra columns and any column order
//! are fine; units come from the names (`fx_lbf` or `fx_n`, `q_psf` or
//! `q_pa`, `t_f` or `t_c`) and every sample is handed out in SI. A reader
//! holds one row at a time: memory does not grow with the run.
//!
//! What is wrong in a file is an error that names the file, the line and the
//! column and says what was expected: a missing column, a field that is not
//! a finite number, `t_s` going backwards, `seq` not increasing. Two things
//! are not errors but are said: a partial last line (the writer was killed;
//! the file is read up to its last whole line) and a jump in `seq` (lost
//! samples: the gap is recorded, and the samples after it keep their own
//! times).

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use csv::ByteRecord;

use super::RecordError;
use crate::units;

/// Something a reader noticed that is not fatal.
#[derive(Debug, Clone, PartialEq)]
pub enum ReadWarning {
    /// The file ended in a partial line, which was not read.
    PartialLastLine {
        /// The file.
        path: PathBuf,
        /// Bytes left unread after the last whole line.
        bytes: u64,
    },
    /// A jump in `seq`: samples the instrument sent were lost.
    Gap {
        /// The file.
        path: PathBuf,
        /// Line of the first sample after the gap.
        line: u64,
        /// `t_s` of the first sample after the gap.
        t_s: f64,
        /// `seq` of the sample before the gap.
        after_seq: u64,
        /// Samples missing.
        lost: u64,
    },
}

impl std::fmt::Display for ReadWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ReadWarning::PartialLastLine { path, bytes } => write!(
                f,
                "{}: ends in a partial line ({bytes} bytes, the writer was stopped mid-line); read up to the last whole line",
                path.display()
            ),
            ReadWarning::Gap { path, line, t_s, after_seq, lost } => write!(
                f,
                "{}: line {line}: {lost} samples lost after seq {after_seq} (t = {t_s:.4} s)",
                path.display()
            ),
        }
    }
}

/// One load-cell sample, SI, in the load-cell frame B.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadcellSample {
    /// Seconds since the run's first sample.
    pub t_s: f64,
    /// Device sample number.
    pub seq: u64,
    /// Fx, Fy, Fz in N and Tx, Ty, Tz in N·m.
    pub ft: [f64; 6],
    /// Device status word, where recorded.
    pub status: Option<u32>,
    /// Raw gauge volts g0..g5, where recorded (single precision, as on the wire).
    pub gauges_v: Option<[f64; 6]>,
}

/// One tunnel sample, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TunnelSample {
    /// Seconds since the run's first sample.
    pub t_s: f64,
    /// Device sample number, where recorded.
    pub seq: Option<u64>,
    /// Dynamic pressure, Pa.
    pub q_pa: f64,
    /// Static temperature, K.
    pub t_k: f64,
    /// Density, kg/m³.
    pub rho_kgm3: f64,
    /// Free-stream speed, m/s (√(2q/ρ) when the file has no `v_ms`).
    pub v_ms: f64,
}

/// The CSV plumbing both stream readers share: opening (with partial-line
/// detection), header lookup, field parsing with located errors, and the
/// `t_s`/`seq` checks.
struct CsvStream {
    path: PathBuf,
    rdr: csv::Reader<Box<dyn Read + Send + Sync>>,
    headers: Vec<String>,
    rec: ByteRecord,
    line: u64,
    last_t: f64,
    last_seq: Option<u64>,
    warnings: Vec<ReadWarning>,
    lost: u64,
    rows: u64,
    /// Hand out non-finite values of the data columns (not `t_s`) for the
    /// caller to reject and count, instead of stopping at them.
    lenient: bool,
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

impl CsvStream {
    fn open(path: &Path) -> Result<CsvStream, RecordError> {
        super::check_regular_file(path)?;
        let mut file = File::open(path).map_err(|e| RecordError::io(path, e))?;
        let whole = whole_lines_len(&mut file).map_err(|e| RecordError::io(path, e))?;
        let len = file.metadata().map_err(|e| RecordError::io(path, e))?.len();
        let mut warnings = Vec::new();
        if whole < len {
            warnings.push(ReadWarning::PartialLastLine { path: path.to_owned(), bytes: len - whole });
        }
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(true)
            .buffer_capacity(1 << 17)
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
    fn chunk(&self, bytes: Vec<u8>) -> CsvStream {
        let rdr = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .buffer_capacity(1 << 17)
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

    fn col(&self, name: &str) -> Option<usize> {
        self.headers.iter().position(|h| h == name)
    }

    /// The first of `names` present, with its index; else a missing-column
    /// error. Where a file holds the same quantity in two units (the
    /// recorder writes `q_psf` and `q_pa`), the first of `names` is read.
    fn col_of(&self, names: &[&str]) -> Result<(usize, usize), RecordError> {
        names.iter().enumerate().find_map(|(k, n)| self.col(n).map(|i| (i, k))).ok_or_else(|| {
            RecordError::MissingColumn {
                path: self.path.clone(),
                expected: names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(" or "),
            }
        })
    }

    /// Read the next row; false at the end.
    fn advance(&mut self) -> Result<bool, RecordError> {
        let more = self.rdr.read_byte_record(&mut self.rec).map_err(|e| csv_err(&self.path, e))?;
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
    fn field(&self, col: usize) -> &[u8] {
        self.rec[col].trim_ascii()
    }

    fn bad(&self, col: usize, expected: &str) -> RecordError {
        RecordError::BadField {
            path: self.path.clone(),
            line: self.line,
            column: self.headers[col].clone(),
            expected: expected.into(),
            found: String::from_utf8_lossy(self.field(col)).into_owned(),
        }
    }

    fn f64(&self, col: usize) -> Result<f64, RecordError> {
        match fast_float2::parse::<f64, _>(self.field(col)) {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(self.bad(col, "a finite number")),
        }
    }

    /// A data value: as [`Self::f64`], but a lenient stream hands out NaN
    /// and infinities (written `NaN`, `inf`, or a number beyond f64's range)
    /// for the caller to reject.
    fn value(&self, col: usize) -> Result<f64, RecordError> {
        if !self.lenient {
            return self.f64(col);
        }
        fast_float2::parse::<f64, _>(self.field(col)).map_err(|_| self.bad(col, "a number"))
    }

    fn u64(&self, col: usize) -> Result<u64, RecordError> {
        std::str::from_utf8(self.field(col))
            .ok()
            .and_then(|s| s.parse::<u64>().ok())
            .ok_or_else(|| self.bad(col, "a whole number >= 0"))
    }

    /// `t_s` must not go backwards.
    fn check_time(&mut self, col: usize) -> Result<f64, RecordError> {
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
    fn check_seq(&mut self, col: usize, t_s: f64) -> Result<u64, RecordError> {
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

fn csv_err(path: &Path, e: csv::Error) -> RecordError {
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

/// Streams the samples of a `loadcell.csv`.
pub struct LoadcellReader {
    s: CsvStream,
    t: usize,
    seq: usize,
    ft: [usize; 6],
    scale: [f64; 6],
    status: Option<usize>,
    gauges: Option<[usize; 6]>,
}

impl LoadcellReader {
    /// A reader of the same columns over `bytes`, whole lines from the middle of the file.
    fn chunk(&self, bytes: Vec<u8>) -> LoadcellReader {
        LoadcellReader {
            s: self.s.chunk(bytes),
            t: self.t,
            seq: self.seq,
            ft: self.ft,
            scale: self.scale,
            status: self.status,
            gauges: self.gauges,
        }
    }

    /// Open a `loadcell.csv` and resolve its columns.
    pub fn open(path: &Path) -> Result<LoadcellReader, RecordError> {
        let s = CsvStream::open(path)?;
        let t = s.col_of(&["t_s"])?.0;
        let seq = s.col_of(&["seq"])?.0;
        let mut ft = [0; 6];
        let mut scale = [0.0; 6];
        for (i, axis) in ["fx", "fy", "fz"].iter().enumerate() {
            let (c, k) = s.col_of(&[&format!("{axis}_n"), &format!("{axis}_lbf")])?;
            ft[i] = c;
            scale[i] = if k == 0 { 1.0 } else { units::N_PER_LBF };
        }
        for (i, axis) in ["tx", "ty", "tz"].iter().enumerate() {
            let (c, k) = s.col_of(&[&format!("{axis}_nm"), &format!("{axis}_lbfin")])?;
            ft[3 + i] = c;
            scale[3 + i] = if k == 0 { 1.0 } else { units::NM_PER_LBFIN };
        }
        let status = s.col("status");
        let gauges = (0..6).map(|i| s.col(&format!("g{i}_v"))).collect::<Option<Vec<_>>>().map(|v| {
            let mut g = [0; 6];
            g.copy_from_slice(&v);
            g
        });
        Ok(LoadcellReader { s, t, seq, ft, scale, status, gauges })
    }

    /// The next sample, or `None` at the end of the file.
    pub fn next_sample(&mut self) -> Result<Option<LoadcellSample>, RecordError> {
        if !self.s.advance()? {
            return Ok(None);
        }
        let t_s = self.s.check_time(self.t)?;
        let seq = self.s.check_seq(self.seq, t_s)?;
        let mut ft = [0.0; 6];
        for i in 0..6 {
            ft[i] = self.s.value(self.ft[i])? * self.scale[i];
        }
        let status = match self.status {
            Some(c) if !self.s.field(c).is_empty() => {
                Some(u32::try_from(self.s.u64(c)?).map_err(|_| self.s.bad(c, "a 32-bit status word"))?)
            }
            _ => None,
        };
        let gauges_v = match self.gauges {
            Some(cols) => {
                let mut g = [0.0; 6];
                for i in 0..6 {
                    // Gauge volts are single precision, as on the wire (docs/contracts.md §2.3).
                    g[i] = self.s.value(cols[i])? as f32 as f64;
                }
                Some(g)
            }
            None => None,
        };
        Ok(Some(LoadcellSample { t_s, seq, ft, status, gauges_v }))
    }

    /// Hand out non-finite loads (NaN, inf) instead of stopping at them, for
    /// a caller that rejects and counts non-physical samples (the
    /// reduction). `t_s` and `seq` are checked as always.
    pub fn lenient(mut self) -> LoadcellReader {
        self.s.lenient = true;
        self
    }
    /// The line of the sample last read (1 is the header).
    pub fn line(&self) -> u64 {
        self.s.line
    }

    /// Whether the file records raw gauge volts.
    pub fn has_gauges(&self) -> bool {
        self.gauges.is_some()
    }
    /// Whether the file records device status words.
    pub fn has_status(&self) -> bool {
        self.status.is_some()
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
}

impl Iterator for LoadcellReader {
    type Item = Result<LoadcellSample, RecordError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.next_sample().transpose()
    }
}

/// What [`read_loadcell_parallel`] read: the same totals and warnings the
/// sequential [`LoadcellReader`] would report.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct LoadcellSummary {
    /// Rows read.
    pub rows: u64,
    /// Samples lost in gaps.
    pub lost: u64,
    /// Partial last line and gaps, in file order.
    pub warnings: Vec<ReadWarning>,
    /// Samples the `accept` test refused (never handed to the sink).
    pub rejected: u64,
    /// The first [`MAX_REJECTED_KEPT`] of them: (line, t_s, ft), in file order.
    pub rejected_first: Vec<(u64, f64, [f64; 6])>,
}

/// A test of one sample's loads: false rejects it.
pub(crate) type AcceptFt<'a> = dyn Fn(&[f64; 6]) -> bool + Sync + 'a;

/// How many rejected samples a read keeps to name in its warning (the
/// rest are only counted, so memory stays bounded whatever the file holds).
pub(crate) const MAX_REJECTED_KEPT: usize = 16;

/// One load-cell sample as binning needs it: `t_s` and Fx..Tz (N, N·m).
pub(crate) type TimedFt = (f64, [f64; 6]);

/// Default chunk for [`read_loadcell_parallel`], bytes.
pub(crate) const PARALLEL_CHUNK_BYTES: u64 = 8 << 20;

/// Read a `loadcell.csv` in parallel: the file is cut at line boundaries into
/// chunks of about `chunk_bytes`, a few chunks at a time are parsed on the
/// rayon pool (each with its own reader over the same columns), and `sink`
/// is handed each chunk's `(t_s, ft)` samples in file order with the bytes
/// it covered. What a sequential read checks across rows is checked here
/// across chunk boundaries too: the first `t_s` and `seq` of each chunk
/// against the last of the one before, gaps reported at their absolute line.
///
/// Memory stays bounded: one call holds at most two chunks per pool thread
/// at once (their text while parsing, then their samples, ~56 bytes a row).
///
/// `Ok(None)` means "read it sequentially instead": the file is too small
/// to split, has a quote or a carriage return anywhere (a quoted field may
/// hold a newline; `\r` line ends count lines differently), a line longer
/// than 64 KiB, or anything wrong at all. Errors are then reported by the
/// sequential [`LoadcellReader`], exactly as before, at their exact line.
/// The caller must discard what `sink` was given before `Ok(None)`.
#[cfg_attr(not(test), allow(dead_code))]
pub(crate) fn read_loadcell_parallel(
    path: &Path,
    chunk_bytes: u64,
    sink: &mut dyn FnMut(&[TimedFt], u64),
) -> Result<Option<LoadcellSummary>, RecordError> {
    read_loadcell_parallel_checked(path, chunk_bytes, None, sink)
}

/// As [`read_loadcell_parallel`], with an `accept` test of each sample's
/// loads: a sample it refuses is counted in the summary (the first few with
/// their lines) instead of being handed to `sink`, and the reader is
/// lenient (non-finite loads reach `accept` rather than stopping the read).
pub(crate) fn read_loadcell_parallel_checked(
    path: &Path,
    chunk_bytes: u64,
    accept: Option<&AcceptFt<'_>>,
    sink: &mut dyn FnMut(&[TimedFt], u64),
) -> Result<Option<LoadcellSummary>, RecordError> {
    use rayon::prelude::*;
    use std::os::unix::fs::FileExt;

    let mut proto = LoadcellReader::open(path)?;
    if accept.is_some() {
        proto = proto.lenient();
    }
    let file = File::open(path).map_err(|e| RecordError::io(path, e))?;
    let len = file.metadata().map_err(|e| RecordError::io(path, e))?.len();
    let chunk_bytes = chunk_bytes.max(1);
    if len < chunk_bytes.saturating_mul(2) {
        return Ok(None);
    }
    let whole = {
        let mut f = File::open(path).map_err(|e| RecordError::io(path, e))?;
        whole_lines_len(&mut f).map_err(|e| RecordError::io(path, e))?
    };
    const PROBE: usize = 64 << 10;
    let mut probe = vec![0u8; PROBE];
    // The first line where the next `\n` at or after `at` ends, or None.
    let next_line_start = |at: u64, probe: &mut Vec<u8>| -> Result<Option<u64>, RecordError> {
        let n = ((whole - at) as usize).min(PROBE);
        file.read_exact_at(&mut probe[..n], at).map_err(|e| RecordError::io(path, e))?;
        Ok(memchr::memchr(b'\n', &probe[..n]).map(|i| at + i as u64 + 1))
    };
    // The header must be the whole first line (no blank line before it).
    let Some(data_start) = next_line_start(0, &mut probe)? else { return Ok(None) };
    if data_start == 1 || memchr::memchr2(b'"', b'\r', &probe[..data_start as usize]).is_some() {
        return Ok(None);
    }
    // Line boundaries: data_start, then the first line start at or after each multiple of chunk_bytes.
    let mut bounds = vec![data_start];
    let mut at = data_start + chunk_bytes;
    while at < whole {
        let Some(b) = next_line_start(at - 1, &mut probe)? else { return Ok(None) };
        if b >= whole {
            break;
        }
        bounds.push(b);
        at = b + chunk_bytes;
    }
    bounds.push(whole);

    let fast = FastColumns::of(&proto);
    // Chunk buffers (text and samples) are reused: a fresh 8 MB allocation
    // per chunk costs the kernel a page fault per 4 KiB, a fifth of the time.
    let text_pool: std::sync::Mutex<Vec<Vec<u8>>> = Default::default();
    let sample_pool: std::sync::Mutex<Vec<Vec<TimedFt>>> = Default::default();
    let parse = |a: u64, b: u64| -> Option<Chunk> {
        // Read into capacity, uninitialised or reused (no zeroing pass).
        let mut bytes = text_pool.lock().ok().and_then(|mut v| v.pop()).unwrap_or_default();
        bytes.clear();
        let mut f = File::open(path).ok()?;
        f.seek(SeekFrom::Start(a)).ok()?;
        bytes.reserve((b - a) as usize);
        f.take(b - a).read_to_end(&mut bytes).ok()?;
        if bytes.len() as u64 != b - a {
            return None;
        }
        // The fast path takes plain lines of plain decimals; anything else
        // (whitespace, exponents, quotes, CR, blank lines, an error) goes
        // to the exact reader below, which gives the same samples or declines.
        let samples = sample_pool.lock().ok().and_then(|mut v| v.pop()).unwrap_or_default();
        if let Some(c) = fast.as_ref().and_then(|f| f.parse_chunk(&bytes, path, accept, samples)) {
            if let Ok(mut pool) = text_pool.lock() {
                pool.push(bytes);
            }
            return Some(c);
        }
        if memchr::memchr2(b'"', b'\r', &bytes).is_some() {
            return None;
        }
        let newlines = memchr::memchr_iter(b'\n', &bytes).count() as u64;
        let mut r = proto.chunk(bytes);
        let mut samples = Vec::with_capacity(((b - a) / 64) as usize);
        let mut first = None;
        let mut last = None;
        let (mut rejected, mut rejected_first) = (0u64, Vec::new());
        while let Some(x) = r.next_sample().ok()? {
            if first.is_none() {
                first = Some((r.s.line, x.t_s, x.seq));
            }
            last = Some((x.t_s, x.seq));
            if accept.is_some_and(|ok| !ok(&x.ft)) {
                rejected += 1;
                if rejected_first.len() < MAX_REJECTED_KEPT {
                    rejected_first.push((r.s.line, x.t_s, x.ft));
                }
                continue;
            }
            samples.push((x.t_s, x.ft));
        }
        Some(Chunk {
            samples,
            newlines,
            first,
            last,
            rows: r.s.rows,
            warnings: r.s.warnings,
            rejected,
            rejected_first,
        })
    };

    let mut warnings: Vec<ReadWarning> = proto.warnings().to_vec();
    let mut rows = 0u64;
    let (mut rejected, mut rejected_first) = (0u64, Vec::new());
    let mut line_base = 1u64; // lines before the current chunk
    let mut prev: Option<(f64, u64)> = None;
    let wave = 2 * rayon::current_num_threads().max(1);
    let ranges: Vec<(u64, u64)> = bounds.windows(2).map(|w| (w[0], w[1])).collect();
    for group in ranges.chunks(wave) {
        let parsed: Vec<Option<Chunk>> = group.par_iter().map(|&(a, b)| parse(a, b)).collect();
        for (c, &(a, b)) in parsed.into_iter().zip(group) {
            let Some(c) = c else { return Ok(None) };
            if let (Some((pt, ps)), Some((line, t, seq))) = (prev, c.first) {
                if t < pt || seq <= ps {
                    return Ok(None);
                }
                if seq > ps + 1 {
                    warnings.push(ReadWarning::Gap {
                        path: path.to_owned(),
                        line: line_base + line,
                        t_s: t,
                        after_seq: ps,
                        lost: seq - ps - 1,
                    });
                }
            }
            for mut w in c.warnings {
                if let ReadWarning::Gap { line, .. } = &mut w {
                    *line += line_base;
                }
                warnings.push(w);
            }
            sink(&c.samples, b - a);
            rejected += c.rejected;
            for (line, t, ft) in c.rejected_first {
                if rejected_first.len() < MAX_REJECTED_KEPT {
                    rejected_first.push((line_base + line, t, ft));
                }
            }
            rows += c.rows;
            line_base += c.newlines;
            if c.last.is_some() {
                prev = c.last;
            }
            if let Ok(mut pool) = sample_pool.lock() {
                pool.push(c.samples);
            }
        }
    }
    let lost = warnings.iter().map(|w| if let ReadWarning::Gap { lost, .. } = w { *lost } else { 0 }).sum();
    Ok(Some(LoadcellSummary { rows, lost, warnings, rejected, rejected_first }))
}

/// One chunk of [`read_loadcell_parallel`], parsed.
struct Chunk {
    samples: Vec<TimedFt>,
    newlines: u64,
    first: Option<(u64, f64, u64)>, // (line in chunk, t_s, seq)
    last: Option<(f64, u64)>,
    rows: u64,
    warnings: Vec<ReadWarning>,
    /// Samples the caller's `accept` refused (non-physical), and the first few: (line in chunk, t_s, ft).
    rejected: u64,
    rejected_first: Vec<(u64, f64, [f64; 6])>,
}

/// Most fields a line may have for the fast path.
const FAST_MAX_FIELDS: usize = 32;

/// 10^k, k = 0..=22: every one exact in a double.
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18,
    1e19, 1e20, 1e21, 1e22,
];

/// A plain fixed-decimal field (`-12.3456`, `7`, `0.5`) as the double
/// nearest its value, or `None` for anything else (whitespace, exponent,
/// `inf`, a leading or trailing `.`, more than 19 digits, an empty field).
///
/// The digits are read as an integer m < 2^53 and divided by 10^k (k <= 22):
/// both are exact doubles, and IEEE division rounds the exact quotient
/// correctly, so the result is the correctly rounded value of the decimal,
/// bit for bit what a full float parser (fast-float) gives.
#[cfg(test)]
fn parse_fixed(field: &[u8]) -> Option<f64> {
    fixed_prefix(field, 0).and_then(|(x, end)| (end == field.len()).then_some(x))
}

/// The plain fixed decimal starting at `b[p]` (as [`parse_fixed`]) and the
/// index of the first byte after it, or `None` if there is none there. The
/// fast path reads a line with it in one pass: the byte after each field
/// must be its `,` or `\n`.
#[inline]
fn fixed_prefix(b: &[u8], mut p: usize) -> Option<(f64, usize)> {
    let neg = b.get(p) == Some(&b'-');
    if neg || b.get(p) == Some(&b'+') {
        p += 1;
    }
    let (mut m, mut end) = digits_prefix(b, p, 0);
    let int_digits = end - p;
    if int_digits == 0 {
        return None; // empty, `-`, `.5`
    }
    let mut k = 0;
    if b.get(end) == Some(&b'.') {
        let (mf, frac_end) = digits_prefix(b, end + 1, m);
        k = frac_end - (end + 1);
        if k == 0 {
            return None; // `5.`
        }
        (m, end) = (mf, frac_end);
    }
    // At most 19 digits (so m did not wrap), and m exact in a double.
    if int_digits + k > 19 || m >= 1 << 53 {
        return None;
    }
    let x = m as f64 / POW10[k];
    Some((if neg { -x } else { x }, end))
}

/// The run of ASCII digits from `b[p]`, appended to `m` (wrapping: the
/// caller counts the digits), and the index after it.
///
/// Eight bytes at a time where eight are left (SWAR: the digits of one
/// 64-bit load are found and combined with three multiplications), so a
/// field costs a couple of steps instead of a loop trip per digit; the last
/// few bytes of a buffer go one at a time.
#[inline]
fn digits_prefix(b: &[u8], mut p: usize, mut m: u64) -> (u64, usize) {
    const ONES: u64 = 0x0101_0101_0101_0101;
    while let Some(word) = b.get(p..p + 8).and_then(|w| <[u8; 8]>::try_from(w).ok()) {
        // Byte i of `d` is its digit's value where bytes 0..=i are digits
        // (no borrow reaches a byte from digits before it); the first
        // non-digit gets its top bit set, whatever it is.
        let d = u64::from_le_bytes(word).wrapping_sub(0x30 * ONES);
        let non_digit = (d | d.wrapping_add(0x76 * ONES)) & (0x80 * ONES);
        let n = (non_digit.trailing_zeros() / 8) as usize; // 8 when all are digits
        if n == 0 {
            return (m, p);
        }
        // Keep the n digits, as the last n of an 8-digit number with leading zeros.
        let v = d << (8 * (8 - n));
        let v = v.wrapping_mul(10).wrapping_add(v >> 8);
        let v = ((v & 0x0000_00FF_0000_00FF).wrapping_mul(100 + (1_000_000 << 32))
            + ((v >> 16) & 0x0000_00FF_0000_00FF).wrapping_mul(1 + (10_000 << 32)))
            >> 32;
        m = m.wrapping_mul(POW10_U64[n]).wrapping_add(v);
        p += n;
        if n < 8 {
            return (m, p);
        }
    }
    while let Some(&c) = b.get(p) {
        let d = c.wrapping_sub(b'0');
        if d > 9 {
            break;
        }
        m = m.wrapping_mul(10).wrapping_add(u64::from(d));
        p += 1;
    }
    (m, p)
}

/// 10^n, n = 0..=8, as integers.
const POW10_U64: [u64; 9] = [1, 10, 100, 1_000, 10_000, 100_000, 1_000_000, 10_000_000, 100_000_000];

/// The plain whole number (digits only, at most 19) starting at `b[p]`, and the index after it.
fn whole_prefix(b: &[u8], p: usize) -> Option<(u64, usize)> {
    let (m, end) = digits_prefix(b, p, 0);
    (end > p && end - p <= 19).then_some((m, end))
}

/// What the fast path does with a column of `loadcell.csv`.
#[derive(Clone, Copy)]
enum Role {
    Skip,
    Time,
    Seq,
    Ft(usize),
    Status,
    Gauge,
}

/// The columns a load-cell line is read for, for the fast path.
struct FastColumns {
    fields: usize,
    t: usize,
    seq: usize,
    ft: [usize; 6],
    scale: [f64; 6],
    status: Option<usize>,
    gauges: Option<[usize; 6]>,
}

impl FastColumns {
    fn of(r: &LoadcellReader) -> Option<FastColumns> {
        let fields = r.s.headers.len();
        (fields <= FAST_MAX_FIELDS).then_some(FastColumns {
            fields,
            t: r.t,
            seq: r.seq,
            ft: r.ft,
            scale: r.scale,
            status: r.status,
            gauges: r.gauges,
        })
    }

    /// Parse a chunk of whole lines in one forward pass: each field is
    /// converted where it starts and must end at its `,` (the last at the
    /// `\n`), so lines and fields are found by the same scan that reads
    /// the digits. Only the needed columns are converted (`t_s`, `seq`, the
    /// six F/T channels; `status` and gauge volts, when present, are checked
    /// as the exact reader checks them); other columns are skipped to their
    /// comma. `None` means "let the exact reader do it": anything it would
    /// read differently or refuse.
    /// `samples` is a buffer to fill (its contents are dropped).
    fn parse_chunk(
        &self,
        bytes: &[u8],
        path: &Path,
        accept: Option<&AcceptFt<'_>>,
        mut samples: Vec<TimedFt>,
    ) -> Option<Chunk> {
        let mut role = [Role::Skip; FAST_MAX_FIELDS];
        *role.get_mut(self.t)? = Role::Time;
        *role.get_mut(self.seq)? = Role::Seq;
        for (i, &c) in self.ft.iter().enumerate() {
            *role.get_mut(c)? = Role::Ft(i);
        }
        if let Some(c) = self.status {
            *role.get_mut(c)? = Role::Status;
        }
        for c in self.gauges.into_iter().flatten() {
            *role.get_mut(c)? = Role::Gauge;
        }
        let role = role.get(..self.fields)?;
        let last_col = self.fields.checked_sub(1)?;
        samples.clear();
        samples.reserve(bytes.len() / 60);
        let (mut rejected, mut rejected_first) = (0u64, Vec::new());
        let mut warnings = Vec::new();
        let (mut first, mut last) = (None, None);
        let (mut last_t, mut last_seq) = (f64::NEG_INFINITY, None::<u64>);
        let mut p = 0usize;
        let mut line = 0u64;
        while p < bytes.len() {
            line += 1;
            let (mut t, mut seq, mut ft) = (0.0, 0u64, [0.0; 6]);
            for (c, r) in role.iter().enumerate() {
                let term = if c == last_col { b'\n' } else { b',' };
                p = match *r {
                    Role::Time => {
                        let (x, end) = fixed_prefix(bytes, p)?;
                        t = x;
                        end
                    }
                    Role::Seq => {
                        let (x, end) = whole_prefix(bytes, p)?;
                        seq = x;
                        end
                    }
                    Role::Ft(i) => {
                        let (x, end) = fixed_prefix(bytes, p)?;
                        ft[i] = x * self.scale[i];
                        end
                    }
                    Role::Status if bytes.get(p) == Some(&term) => p,
                    Role::Status => whole_prefix(bytes, p).filter(|&(x, _)| x <= u64::from(u32::MAX))?.1,
                    Role::Gauge => fixed_prefix(bytes, p)?.1,
                    Role::Skip => p + memchr::memchr2(b',', b'\n', bytes.get(p..)?)?,
                };
                // A blank line, a field count the exact reader reports, whitespace, CR, ...
                if bytes.get(p) != Some(&term) {
                    return None;
                }
                p += 1;
            }
            if t < last_t {
                return None;
            }
            if let Some(prev) = last_seq {
                if seq <= prev {
                    return None;
                }
                if seq > prev + 1 {
                    warnings.push(ReadWarning::Gap {
                        path: path.to_owned(),
                        line,
                        t_s: t,
                        after_seq: prev,
                        lost: seq - prev - 1,
                    });
                }
            }
            (last_t, last_seq) = (t, Some(seq));
            first.get_or_insert((line, t, seq));
            last = Some((t, seq));
            if accept.is_some_and(|ok| !ok(&ft)) {
                rejected += 1;
                if rejected_first.len() < MAX_REJECTED_KEPT {
                    rejected_first.push((line, t, ft));
                }
                continue;
            }
            samples.push((t, ft));
        }
        Some(Chunk { samples, newlines: line, first, last, rows: line, warnings, rejected, rejected_first })
    }
}

/// Streams the samples of a `tunnel.csv`.
pub struct TunnelReader {
    s: CsvStream,
    t: usize,
    seq: Option<usize>,
    q: usize,
    q_scale: f64,
    temp: usize,
    temp_is_f: bool,
    rho: usize,
    v: Option<usize>,
}

impl TunnelReader {
    /// Open a `tunnel.csv` and resolve its columns.
    pub fn open(path: &Path) -> Result<TunnelReader, RecordError> {
        let s = CsvStream::open(path)?;
        let t = s.col_of(&["t_s"])?.0;
        let seq = s.col("seq");
        let (q, qk) = s.col_of(&["q_pa", "q_psf"])?;
        let (temp, tk) = s.col_of(&["t_c", "t_f"])?;
        let rho = s.col_of(&["rho_kgm3"])?.0;
        let v = s.col("v_ms");
        Ok(TunnelReader {
            s,
            t,
            seq,
            q,
            q_scale: if qk == 0 { 1.0 } else { units::PA_PER_PSF },
            temp,
            temp_is_f: tk == 1,
            rho,
            v,
        })
    }

    /// The next sample, or `None` at the end of the file.
    pub fn next_sample(&mut self) -> Result<Option<TunnelSample>, RecordError> {
        if !self.s.advance()? {
            return Ok(None);
        }
        let t_s = self.s.check_time(self.t)?;
        let seq = match self.seq {
            Some(c) => Some(self.s.check_seq(c, t_s)?),
            None => None,
        };
        let q_pa = self.s.value(self.q)? * self.q_scale;
        let temp = self.s.value(self.temp)?;
        let t_k = if self.temp_is_f { units::degf_to_k(temp) } else { units::degc_to_k(temp) };
        if t_k <= 0.0 && !self.s.lenient {
            return Err(self.s.bad(self.temp, "a temperature above absolute zero"));
        }
        let rho_kgm3 = self.s.value(self.rho)?;
        if rho_kgm3 <= 0.0 && !self.s.lenient {
            return Err(self.s.bad(self.rho, "a positive density"));
        }
        let v_ms = match self.v {
            Some(c) => self.s.value(c)?,
            None => crate::air::speed_from_q(q_pa, rho_kgm3),
        };
        Ok(Some(TunnelSample { t_s, seq, q_pa, t_k, rho_kgm3, v_ms }))
    }

    /// Hand out non-finite and non-physical values (NaN, inf, T at or
    /// below 0 K, ρ at or below 0) instead of stopping at them, for a caller
    /// that rejects and counts non-physical samples (the reduction). `t_s`
    /// and `seq` are checked as always.
    pub fn lenient(mut self) -> TunnelReader {
        self.s.lenient = true;
        self
    }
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
}

impl Iterator for TunnelReader {
    type Item = Result<TunnelSample, RecordError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.next_sample().transpose()
    }
}

/// One row of `events.csv`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EventRow {
    /// Seconds since the run's first sample.
    pub t_s: f64,
    /// What happened.
    pub kind: super::EventKind,
    /// Free text.
    pub detail: String,
}

/// Read a run's `events.csv`; a run without one has no events.
pub fn read_events(path: &Path) -> Result<(Vec<EventRow>, Vec<ReadWarning>), RecordError> {
    if !path.exists() {
        return Ok((Vec::new(), Vec::new()));
    }
    let mut s = CsvStream::open(path)?;
    let t = s.col_of(&["t_s"])?.0;
    let kind = s.col_of(&["kind"])?.0;
    let detail = s.col("detail");
    let mut out = Vec::new();
    while s.advance()? {
        let t_s = s.f64(t)?;
        let k = String::from_utf8_lossy(s.field(kind)).into_owned();
        if k.is_empty() {
            return Err(s.bad(kind, "an event kind"));
        }
        let d = detail.map(|c| String::from_utf8_lossy(s.field(c)).into_owned()).unwrap_or_default();
        out.push(EventRow { t_s, kind: super::EventKind::from(k.as_str()), detail: d });
    }
    Ok((out, s.warnings))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn file(text: &str) -> (tempfile::TempDir, PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("loadcell.csv");
        std::fs::File::create(&p).unwrap().write_all(text.as_bytes()).unwrap();
        (dir, p)
    }

    const HEAD: &str = "t_s,seq,fx_lbf,fy_lbf,fz_lbf,tx_lbfin,ty_lbfin,tz_lbfin\n";

    fn read_all(text: &str) -> Result<(Vec<LoadcellSample>, Vec<ReadWarning>), RecordError> {
        let (_d, p) = file(text);
        let mut r = LoadcellReader::open(&p)?;
        let mut v = Vec::new();
        while let Some(s) = r.next_sample()? {
            v.push(s);
        }
        Ok((v, r.warnings().to_vec()))
    }

    #[test]
    fn reads_lbf_as_newtons() {
        let (v, w) = read_all(&format!("{HEAD}0.0,0,1,2,3,1,0,0\n0.0001,1,1,2,3,0,0,2\n")).unwrap();
        assert_eq!(v.len(), 2);
        assert!(w.is_empty());
        assert!((v[0].ft[0] - 4.448_221_615_260_5).abs() < 1e-12);
        assert!((v[1].ft[5] - 2.0 * 0.112_984_829_027_616_7).abs() < 1e-12);
    }

    #[test]
    fn columns_by_name_any_order_si_units() {
        let (v, _) =
            read_all("seq,t_s,tz_nm,ty_nm,tx_nm,fz_n,fy_n,fx_n,status\n5,0.5,6,5,4,3,2,1,0\n").unwrap();
        assert_eq!(v[0].ft, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(v[0].seq, 5);
        assert_eq!(v[0].status, Some(0));
    }

    #[test]
    fn whitespace_around_fields_and_names_is_ignored() {
        let (v, _) = read_all(
            " seq , t_s ,tz_nm,ty_nm,tx_nm,fz_n,fy_n, fx_n ,status\n 5 ,\t0.5 , 6,5 ,4,3,2, 1 , 0 \n6,0.6,6,5,4,3,2,1,\n",
        )
        .unwrap();
        assert_eq!(v[0].ft, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!((v[0].seq, v[0].t_s, v[0].status), (5, 0.5, Some(0)));
        assert_eq!(v[1].status, None);
        let e = read_all(&format!("{HEAD}0.0,0,1,2, x ,1,0,0\n")).unwrap_err().to_string();
        assert!(e.contains("column `fz_lbf`: expected a finite number, found `x`"), "{e}");
    }

    #[test]
    fn partial_last_line_is_dropped_and_said() {
        let (v, w) =
            read_all(&format!("{HEAD}0.0,0,1,2,3,1,0,0\n0.0001,1,1,2,3,0,0,2\n0.0002,2,1,2.")).unwrap();
        assert_eq!(v.len(), 2);
        assert!(matches!(w[0], ReadWarning::PartialLastLine { bytes: 13, .. }), "{w:?}");
    }

    #[test]
    fn gaps_are_reported_not_shifted() {
        let (v, w) = read_all(&format!("{HEAD}0.0,0,1,2,3,1,0,0\n0.0004,4,1,2,3,0,0,2\n")).unwrap();
        assert_eq!(v[1].t_s, 0.0004);
        match &w[0] {
            ReadWarning::Gap { line, lost, after_seq, .. } => {
                assert_eq!((*line, *lost, *after_seq), (3, 3, 0));
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn malformed_input_names_file_line_and_column() {
        let cases = [
            (
                "t_s,seq,fx_lbf,fy_lbf,fz_lbf,tx_lbfin,ty_lbfin\n0,0,1,2,3,4,5\n",
                "missing column `tz_nm` or `tz_lbfin`",
            ),
            (
                &*format!("{HEAD}0.0,0,1,2,3,1,0,0\n0.1,1,1,x2,3,1,0,0\n"),
                "line 3, column `fy_lbf`: expected a finite number, found `x2`",
            ),
            (
                &*format!("{HEAD}0.0,0,1,2,NaN,1,0,0\n"),
                "line 2, column `fz_lbf`: expected a finite number, found `NaN`",
            ),
            (&*format!("{HEAD}0.0,0,1,2,,1,0,0\n"), "column `fz_lbf`: expected a finite number, found ``"),
            (&*format!("{HEAD}0.2,0,1,2,3,1,0,0\n0.1,1,1,2,3,1,0,0\n"), "line 3: `t_s` goes backwards"),
            (&*format!("{HEAD}0.1,3,1,2,3,1,0,0\n0.2,3,1,2,3,1,0,0\n"), "line 3: `seq` does not increase"),
            (&*format!("{HEAD}0.1,-3,1,2,3,1,0,0\n"), "column `seq`: expected a whole number"),
            (&*format!("{HEAD}0.1,3,1,2,3,1,0\n"), "line 2: 7 fields, expected 8"),
        ];
        for (text, want) in cases {
            let e = read_all(text).unwrap_err().to_string();
            assert!(e.contains("loadcell.csv") && e.contains(want), "got: {e}\nwanted: {want}");
        }
    }

    #[test]
    fn parallel_read_matches_sequential_samples_gaps_and_lines() {
        // Gaps inside chunks and right at chunk starts, blank lines, a partial last line.
        let mut text = String::from(HEAD);
        for k in 0..400u64 {
            if k % 37 == 5 || k % 50 == 0 {
                continue;
            }
            let fy = if k % 3 == 0 { " 0.5 \t" } else { "0.5" };
            text.push_str(&format!(
                "{:.4},{k},{},{fy},-1,0,0,{}\n",
                k as f64 * 1e-4,
                k as f64 * 0.125,
                k % 7
            ));
            if k % 90 == 3 {
                text.push('\n');
            }
        }
        text.push_str("0.5,77");
        let (_d, p) = file(&text);
        let mut r = LoadcellReader::open(&p).unwrap();
        let want: Vec<LoadcellSample> = r.by_ref().map(|s| s.unwrap()).collect();
        let want_w = r.warnings().to_vec();
        assert!(want_w.len() > 15);
        for chunk in [40, 41, 100, 333, 1000] {
            let mut got = Vec::new();
            let sum = read_loadcell_parallel(&p, chunk, &mut |s, _| got.extend_from_slice(s))
                .unwrap()
                .unwrap_or_else(|| panic!("chunk {chunk}: declined"));
            let want_s: Vec<(f64, [f64; 6])> = want.iter().map(|s| (s.t_s, s.ft)).collect();
            assert_eq!(got, want_s, "chunk {chunk}");
            assert_eq!(sum.warnings, want_w, "chunk {chunk}");
            assert_eq!(sum.rows, want.len() as u64);
            assert_eq!(
                sum.lost,
                want_w
                    .iter()
                    .map(|w| if let ReadWarning::Gap { lost, .. } = w { *lost } else { 0 })
                    .sum::<u64>()
            );
        }
    }

    #[test]
    fn parallel_read_declines_what_it_cannot_split() {
        let body: String = (0..200).map(|k| format!("{k}.0,{k},1,2,3,4,5,6\n")).collect();
        let cases = [
            (format!("{HEAD}{body}"), 1 << 20), // small: one chunk
            (format!("\n{HEAD}{body}"), 100),   // blank line before the header
            (format!("{HEAD}{}", body.replacen("5.0,5,1", "5.0,5,\"1\"", 1)), 100), // a quoted field
            (format!("{HEAD}{}", body.replace('\n', "\r\n")), 100), // CR LF
            (format!("{HEAD}{}", body.replacen("150.0", "15.0", 1)), 100), // an error
        ];
        for (text, chunk) in cases {
            let (_d, p) = file(&text);
            let r = read_loadcell_parallel(&p, chunk, &mut |_, _| {}).unwrap();
            assert!(r.is_none(), "{:?}", &text[..20]);
        }
    }

    #[test]
    fn fixed_decimals_parse_bit_for_bit_like_a_full_float_parser() {
        // The writer's formats ({:.6} times, {:.4}/{:.5}/{:.7} forces and
        // torques, f32 gauge volts) over values from the simulator's range.
        let mut rng = crate::sim::rng::Rng::new(7);
        let mut n = 0;
        for k in 0..200_000u32 {
            let x = (rng.uniform() - 0.5) * 10f64.powi((k % 9) as i32 - 3);
            for text in [
                format!("{x:.6}"),
                format!("{x:.4}"),
                format!("{x:.7}"),
                format!("{x:.12}"),
                format!("{}", x as f32),
                format!("{}", k as f64 * 1e-4),
            ] {
                let want: f64 = fast_float2::parse(text.as_bytes()).unwrap();
                if let Some(got) = parse_fixed(text.as_bytes()) {
                    assert_eq!(got.to_bits(), want.to_bits(), "{text}");
                    n += 1;
                }
            }
        }
        assert!(n > 500_000, "the fast path took only {n} fields");
        // Exact edge cases: the largest mantissa, 22 decimals, negative zero.
        for text in ["9007199254740991", "0.0000000000000001", "-0.000", "123456789.0123456", "+1.5"] {
            let want: f64 = fast_float2::parse(text.as_bytes()).unwrap();
            assert_eq!(parse_fixed(text.as_bytes()).map(f64::to_bits), Some(want.to_bits()), "{text}");
        }
        // What it declines (the exact reader then decides): never a wrong value.
        for text in
            ["", "-", ".5", "5.", "1e3", " 1", "1 ", "inf", "NaN", "1.2.3", "--1", "9007199254740993", "0x10"]
        {
            assert_eq!(parse_fixed(text.as_bytes()), None, "{text:?}");
        }
    }

    #[test]
    fn digit_runs_of_every_length_end_at_the_first_non_digit() {
        let mut rng = crate::sim::rng::Rng::new(11);
        for len in 0..=24usize {
            for stop in [b',', b'\n', b'.', b'-', b'/', b':', b'x', b' ', 0x00, 0x7f, 0xb9, 0xff] {
                for tail in [&b""[..], b"9", b"12345678901"] {
                    let digits: Vec<u8> =
                        (0..len).map(|_| b'0' + (rng.uniform() * 10.0) as u8 % 10).collect();
                    let mut buf = b"7,".to_vec();
                    buf.extend_from_slice(&digits);
                    buf.push(stop);
                    buf.extend_from_slice(tail);
                    let want = digits
                        .iter()
                        .fold(0u64, |m, &c| m.wrapping_mul(10).wrapping_add(u64::from(c - b'0')));
                    assert_eq!(
                        digits_prefix(&buf, 2, 0),
                        (want, 2 + len),
                        "{:?}",
                        String::from_utf8_lossy(&buf)
                    );
                    // Appended to digits already read, as the fraction of a decimal is.
                    let (m, _) = digits_prefix(&buf, 2, 42);
                    let scale = 10u64.wrapping_pow(len as u32);
                    assert_eq!(m, 42u64.wrapping_mul(scale).wrapping_add(want));
                }
            }
        }
    }

    proptest::proptest! {
        /// The claim behind the fast path: a mantissa below 2^53 divided by
        /// an exact power of ten is the correctly rounded value, so bit for
        /// bit what the standard library's full parser gives, for every
        /// plain decimal, wherever the field ends (`,` or `\n` after it).
        #[test]
        fn fixed_decimals_are_bit_identical_to_str_parse(
            neg in proptest::prelude::any::<bool>(),
            digits in proptest::collection::vec(0u8..10, 1..20),
            dot in proptest::prelude::any::<proptest::sample::Index>(),
            with_dot in proptest::prelude::any::<bool>(),
        ) {
            let mut text: String = digits.iter().map(|d| char::from(b'0' + d)).collect();
            if with_dot && digits.len() > 1 {
                text.insert(1 + dot.index(digits.len() - 1), '.');
            }
            if neg {
                text.insert(0, '-');
            }
            let want: f64 = text.parse().unwrap();
            let m: u64 = digits.iter().fold(0, |m, &d| m * 10 + u64::from(d));
            match parse_fixed(text.as_bytes()) {
                Some(got) => proptest::prop_assert_eq!(got.to_bits(), want.to_bits(), "{}", text),
                None => proptest::prop_assert!(m >= 1 << 53, "declined {}", text),
            }
            let line = format!("{text},7\n");
            if let Some((got, end)) = fixed_prefix(line.as_bytes(), 0) {
                proptest::prop_assert_eq!((got.to_bits(), end), (want.to_bits(), text.len()));
            }
        }
    }

    #[test]
    fn fast_chunks_decline_what_the_exact_reader_must_judge() {
        let cols = FastColumns {
            fields: 8,
            t: 0,
            seq: 1,
            ft: [2, 3, 4, 5, 6, 7],
            scale: [1.0; 6],
            status: None,
            gauges: None,
        };
        let p = Path::new("loadcell.csv");
        let good = "0.0,0,1,2,3,4,5,6\n0.1,1,1,2,3,4,5,6\n0.2,5,1,2,3,4,5,6\n";
        let c = cols.parse_chunk(good.as_bytes(), p, None, vec![(9.0, [9.0; 6])]).unwrap();
        assert_eq!((c.rows, c.newlines, c.samples.len()), (3, 3, 3));
        assert_eq!(c.first, Some((1, 0.0, 0)));
        assert!(matches!(c.warnings[..], [ReadWarning::Gap { line: 3, lost: 3, after_seq: 1, .. }]));
        for bad in [
            "0.0,0,1,2,3,4,5,6\n\n",                  // blank line
            "0.0,0,1,2,3,4,5\n",                      // 7 fields
            "0.0,0,1,2,3,4,5,6,7\n",                  // 9 fields
            "0.0,0,1,2,x,4,5,6\n",                    // not a number
            "0.0,0,1,2, 3,4,5,6\n",                   // whitespace (the exact reader trims it)
            "0.0,0,1,2,3e1,4,5,6\n",                  // exponent
            "0.1,0,1,2,3,4,5,6\n0.0,1,1,2,3,4,5,6\n", // t_s backwards
            "0.0,1,1,2,3,4,5,6\n0.1,1,1,2,3,4,5,6\n", // seq repeated
            "0.0,-1,1,2,3,4,5,6\n",                   // negative seq
            "0.0,0,\"1\",2,3,4,5,6\n",                // quoted
            "0.0,0,1,2,3,4,5,6\r\n",                  // CR LF
        ] {
            assert!(cols.parse_chunk(bad.as_bytes(), p, None, vec![(9.0, [9.0; 6])]).is_none(), "{bad:?}");
        }
    }

    #[test]
    fn tunnel_units_and_derived_speed() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("tunnel.csv");
        std::fs::write(&p, "t_s,q_psf,t_f,rho_kgm3\n0,1.0,32,1.2\n").unwrap();
        let mut r = TunnelReader::open(&p).unwrap();
        let s = r.next_sample().unwrap().unwrap();
        assert!((s.q_pa - 47.880_259).abs() < 1e-5);
        assert!((s.t_k - 273.15).abs() < 1e-12);
        assert!((s.v_ms - (2.0 * s.q_pa / 1.2f64).sqrt()).abs() < 1e-12);
        assert!(r.next_sample().unwrap().is_none());

        std::fs::write(&p, "t_s,q_pa,t_c\n0,1.0,20\n").unwrap();
        let e = TunnelReader::open(&p).err().unwrap().to_string();
        assert!(e.contains("tunnel.csv") && e.contains("`rho_kgm3`"), "{e}");
        std::fs::write(&p, "t_s,q_pa,t_c,rho_kgm3\n0,1.0,20,-1\n").unwrap();
        let e = TunnelReader::open(&p).unwrap().next_sample().unwrap_err().to_string();
        assert!(e.contains("positive density"), "{e}");
    }

    #[test]
    fn events_with_quoted_detail() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("events.csv");
        std::fs::write(&p, "t_s,kind,detail\n0,start,\n12.5,gap,\"loadcell: 3 samples, seq 10..13\"\n")
            .unwrap();
        let (ev, _) = read_events(&p).unwrap();
        assert_eq!(ev.len(), 2);
        assert_eq!(ev[1].detail, "loadcell: 3 samples, seq 10..13");
        assert!(read_events(&dir.path().join("none.csv")).unwrap().0.is_empty());
    }
}
