//! A large table imported on every core: the file cut into chunks of whole
//! lines, each chunk parsed and formatted by a worker thread, the lines
//! written in file order.
//!
//! Reading a table row by row is one core's work: split the fields, parse
//! the numbers, check and convert them, format the run's line, write it.
//! Almost all of it depends on nothing but the row, so the rows of a
//! chunk can be done anywhere. Three things are not local, and each is
//! carried from chunk to chunk in file order:
//!
//! - a row's `seq` (its index among the data rows: blank lines are not
//!   rows) and its line number, so a worker first parses its chunk and
//!   counts (phase 1), then takes the counts of the chunks before it from
//!   a chain that each chunk hands on once counted ([`Chain`]), then
//!   checks and formats (phase 2). A chunk only ever waits for an earlier
//!   one, which another worker already holds, so nothing deadlocks;
//! - the first sample's time in the file (`t_s` counts from it), on the
//!   same chain;
//! - time never going backwards: a worker checks its own rows; the first
//!   row of each chunk is checked against the last of the one before, in
//!   file order, by [`RunImport::t_s`], where a row-by-row read would check it.
//!
//! The rows are parsed by the same [`RowSpec`] functions and checked and
//! formatted by the same [`LineMaker`] as the row-by-row path, and the
//! first error in file order is the one reported, so a file gives the same
//! run, or the same error, either way. What this path does not take (a
//! quote anywhere in the data rows, which the csv crate must read; an RFC
//! 3339 time, whose first row sets the run's start) ends it with
//! [`Outcome::Declined`], and the caller reads the file row by row.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Condvar, Mutex, mpsc};

use super::{RowSpec, RowTime, Time};
use crate::import::{ImportError, LineMaker, Loc, RunImport};
use crate::record::RecordError;

/// How the work is cut: chunk size and threads (none: row by row).
#[derive(Debug, Clone, Copy)]
pub(super) struct Tuning {
    /// Bytes of a chunk (it ends at the last line end within).
    pub chunk_bytes: usize,
    /// Worker threads.
    pub threads: usize,
}

impl Default for Tuning {
    fn default() -> Tuning {
        Tuning {
            // 1 MB: a chunk, its parsed rows and its lines stay near the
            // core's caches between the two phases (4 MB was 25 % slower).
            chunk_bytes: 1 << 20,
            threads: std::thread::available_parallelism().map_or(2, |n| n.get()).clamp(1, 8),
        }
    }
}

/// How the import ended.
#[derive(Debug)]
pub(super) enum Outcome {
    /// Every row was written.
    Done,
    /// The file has what this path does not read; nothing is to be kept.
    Declined,
}

/// Reads the file as numbered chunks of whole lines.
struct Chunks {
    file: File,
    /// The bytes after the last line end of the chunk before.
    carry: Vec<u8>,
    next: usize,
    eof: bool,
    size: usize,
}

impl Chunks {
    /// The next chunk into `buf`, and its index; `None` at the end. A read
    /// error takes an index too (the writer meets it in order) and ends the file.
    fn next(&mut self, buf: &mut Vec<u8>) -> Result<Option<usize>, (usize, std::io::Error)> {
        buf.clear();
        if self.eof && self.carry.is_empty() {
            return Ok(None);
        }
        buf.append(&mut self.carry);
        loop {
            if !self.eof {
                // A chunk's worth, or (a line longer than that) as much again.
                let want = if buf.len() < self.size { self.size - buf.len() } else { buf.len() };
                let n = match (&mut self.file).take(want as u64).read_to_end(buf) {
                    Ok(n) => n,
                    Err(e) => {
                        (self.eof, self.next) = (true, self.next + 1);
                        self.carry.clear();
                        return Err((self.next - 1, e));
                    }
                };
                self.eof = n == 0;
            }
            if self.eof {
                break;
            }
            // Cut at the last line end; a chunk without one reads on.
            if let Some(end) = memchr::memrchr(b'\n', buf) {
                self.carry.extend_from_slice(&buf[end + 1..]);
                buf.truncate(end + 1);
                break;
            }
        }
        if buf.is_empty() {
            return Ok(None);
        }
        self.next += 1;
        Ok(Some(self.next - 1))
    }
}

/// What the chunks before one hand on: the rows and lines before it, and
/// the first sample's time in the file once a chunk has had a row.
#[derive(Debug, Clone, Copy)]
struct Carried {
    seq: u64,
    line: u64,
    x0_s: Option<f64>,
}

/// The chain of [`Carried`] from chunk to chunk, in file order.
struct Chain {
    /// The index of the chunk whose [`Carried`] is known, and it.
    state: Mutex<(usize, Carried)>,
    ready: Condvar,
}

impl Chain {
    /// Wait for chunk `idx`'s [`Carried`], hand on the next one's (`rows`
    /// rows and `lines` lines later; `first_x_s`, the chunk's first time),
    /// and return chunk `idx`'s.
    fn take(&self, idx: usize, rows: u64, lines: u64, first_x_s: Option<f64>) -> Carried {
        let mut g = self.state.lock().unwrap_or_else(|p| p.into_inner());
        while g.0 != idx {
            g = self.ready.wait(g).unwrap_or_else(|p| p.into_inner());
        }
        let c = g.1;
        g.1 = Carried { seq: c.seq + rows, line: c.line + lines, x0_s: c.x0_s.or(first_x_s) };
        g.0 = idx + 1;
        self.ready.notify_all();
        c
    }
}

/// One chunk's rows after phase 1: time in the file (NaN until known, with
/// a rate) and values per row, each row's line within the chunk.
#[derive(Default)]
struct Rows {
    x_s: Vec<f64>,
    values: Vec<Option<f64>>,
    line: Vec<u32>,
}

/// A chunk's result, for the writer.
struct Done {
    idx: usize,
    lines: Vec<u8>,
    rows: u64,
    /// The first row's line and time in the file (for the check across chunks).
    first: Option<(u64, f64)>,
    t_s: (f64, f64),
    last_x_s: f64,
    /// The chunk's first error; its rows before it are not written.
    error: Option<ImportError>,
    declined: bool,
}

/// A row phase 1 could not parse: its line within the chunk, what is
/// wrong, and its cells (byte ranges in the chunk) for the error's text.
struct BadRow {
    line: u64,
    error: super::RowError,
    cells: Vec<(usize, usize)>,
}

/// What phase 1 found in a chunk: its lines, and the row that ended it early.
struct Parsed {
    lines: u64,
    bad: Option<BadRow>,
}

/// What a column is to the fast row reader.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Role {
    /// Not read.
    Skip,
    /// The time column.
    Time,
    /// The i-th mapped value.
    Value(usize),
}

/// Each column's role, or `None` when rows must be read by the general
/// rule (a decimal comma; a column mapped twice).
fn roles(spec: &RowSpec) -> Option<Vec<Role>> {
    if spec.decimal_comma {
        return None;
    }
    let mut roles = vec![Role::Skip; spec.width];
    if let Time::Column(k, _) = spec.time {
        *roles.get_mut(k)? = Role::Time;
    }
    for (i, &k) in spec.chans.iter().enumerate() {
        let r = roles.get_mut(k)?;
        if *r != Role::Skip {
            return None;
        }
        *r = Role::Value(i);
    }
    Some(roles)
}

/// The row starting at `buf[p]`, read in one forward pass when it is
/// plain (every field read is a number from its first byte to its
/// delimiter, the header's count of fields, `\n` or `\r\n` after the last):
/// its time in the file (NaN with a rate), its values into `values`, and
/// where the next line starts. `None` for anything else, which the
/// general rule ([`RowSpec`]) then reads: a plain row's numbers are the
/// bits `fast_float2` gives for the same bytes, as the general rule's are.
#[inline]
fn fast_row<const LONG: bool>(
    spec: &RowSpec,
    roles: &[Role],
    buf: &[u8],
    mut p: usize,
    values: &mut [Option<f64>],
) -> Option<(f64, usize)> {
    let delim = spec.delimiter;
    let mut x = f64::NAN;
    let last = roles.len() - 1;
    for (k, &role) in roles.iter().enumerate() {
        let end = match role {
            Role::Skip => p + buf[p..].iter().position(|&b| b == delim || b == b'\n')?.min(buf.len() - p),
            Role::Time | Role::Value(_) => {
                let (v, end) = crate::record::number_at::<LONG>(buf, p, delim)?;
                match role {
                    Role::Time => {
                        if let Time::Column(_, scale) = spec.time {
                            x = v * scale;
                        }
                    }
                    Role::Value(i) => values[i] = Some(v),
                    Role::Skip => {}
                }
                end
            }
        };
        if k < last {
            if buf.get(end) != Some(&delim) {
                return None;
            }
            p = end + 1;
        } else {
            return match (buf.get(end), buf.get(end + 1)) {
                (None, _) => Some((x, end)),
                (Some(b'\n'), _) => Some((x, end + 1)),
                (Some(b'\r'), Some(b'\n')) => Some((x, end + 2)),
                _ => None,
            };
        }
    }
    None
}

/// Phase 1: parse the rows of `buf` into `rows`, stopping at the first
/// row that cannot be parsed. `Err(())`: declined. Plain rows are read by
/// `fast_row::<LONG>`: with the long-mantissa path in the loop for a chunk
/// whose first lines call for it (pandas' and MATLAB's 17 significant
/// digits), as the reduction's fast path does (`record::long_mantissas_likely`).
fn parse<const LONG: bool>(
    spec: &RowSpec,
    roles: Option<&[Role]>,
    buf: &[u8],
    rows: &mut Rows,
    fields: &mut Vec<(usize, usize)>,
    values: &mut [Option<f64>],
) -> Result<Parsed, ()> {
    if memchr::memchr(b'"', buf).is_some() {
        return Err(());
    }
    let delim = spec.delimiter;
    let mut scratch = Vec::new();
    let mut start = 0;
    let mut line = 0u64;
    while start < buf.len() {
        if let Some(roles) = roles {
            // The row's values are parsed into their place in `rows`, not
            // into `values` and copied there (a `memcpy` call per row).
            let at = rows.values.len();
            rows.values.resize(at + values.len(), None);
            if let Some((x, next)) = fast_row::<LONG>(spec, roles, buf, start, &mut rows.values[at..]) {
                rows.x_s.push(x);
                rows.line.push(line as u32);
                line += 1;
                start = next;
                continue;
            }
            rows.values.truncate(at);
        }
        let end = memchr::memchr(b'\n', &buf[start..]).map_or(buf.len(), |e| start + e);
        let text = &buf[start..end];
        fields.clear();
        let mut f = 0;
        for d in memchr::memchr_iter(delim, text) {
            fields.push((f, d));
            f = d + 1;
        }
        fields.push((f, text.len()));
        let cell = |k: usize| &text[fields[k].0..fields[k].1];
        let row = (|| {
            if spec.blank(fields.len(), cell)? {
                return Ok(None);
            }
            let x = match spec.time(cell, &mut scratch)? {
                RowTime::X(x) => x,
                RowTime::Rate(_) => f64::NAN,
                RowTime::Stamp(_) => return Ok(Some(None)),
            };
            spec.values(cell, values, &mut scratch)?;
            Ok(Some(Some(x)))
        })();
        match row {
            Ok(None) => {}
            // A timestamp: its first row sets the run's start; row by row.
            Ok(Some(None)) => return Err(()),
            Ok(Some(Some(x))) => {
                rows.x_s.push(x);
                rows.values.extend_from_slice(values);
                rows.line.push(line as u32);
            }
            Err(e) => {
                let cells = fields.iter().map(|&(a, b)| (start + a, start + b)).collect();
                return Ok(Parsed { lines: line, bad: Some(BadRow { line, error: e, cells }) });
            }
        }
        line += 1;
        start = end + 1;
    }
    Ok(Parsed { lines: line, bad: None })
}

/// Import the data rows of the table (from `data_start`: byte offset and
/// 1-based line) into `run` with `maker`, on `tuning.threads` threads.
pub(super) fn import(
    run: &mut RunImport,
    maker: &LineMaker,
    spec: &RowSpec,
    data_start: (u64, u64),
    tuning: Tuning,
) -> Result<Outcome, ImportError> {
    let path = spec.path;
    let io = |e| ImportError::Record(RecordError::Io { path: path.to_owned(), source: e });
    let mut file = File::open(path).map_err(io)?;
    file.seek(SeekFrom::Start(data_start.0)).map_err(io)?;
    let chunks =
        Mutex::new(Chunks { file, carry: Vec::new(), next: 0, eof: false, size: tuning.chunk_bytes });
    let chain = Chain {
        state: Mutex::new((0, Carried { seq: 0, line: data_start.1, x0_s: None })),
        ready: Condvar::new(),
    };
    let stop = AtomicBool::new(false);
    let pool: Mutex<Vec<Vec<u8>>> = Mutex::new(Vec::new());
    let (tx, rx) = mpsc::channel::<Done>();
    std::thread::scope(|s| {
        for _ in 0..tuning.threads.max(1) {
            let tx = tx.clone();
            let (chunks, chain, stop, pool) = (&chunks, &chain, &stop, &pool);
            s.spawn(move || worker(spec, maker, chunks, chain, stop, pool, tx));
        }
        drop(tx);
        let r = write_in_order(run, &rx, &pool);
        // Whatever happened, the workers stop at their next chunk.
        stop.store(true, Ordering::Release);
        drop(rx);
        r
    })
}

/// Take each chunk's result in file order and write it; the first error in
/// file order ends the import.
fn write_in_order(
    run: &mut RunImport,
    rx: &mpsc::Receiver<Done>,
    pool: &Mutex<Vec<Vec<u8>>>,
) -> Result<Outcome, ImportError> {
    let mut pending = std::collections::BTreeMap::new();
    let mut next = 0;
    for d in rx.iter() {
        pending.insert(d.idx, d);
        while let Some(d) = pending.remove(&next) {
            next += 1;
            if d.declined {
                return Ok(Outcome::Declined);
            }
            if let Some((line, x)) = d.first {
                run.t_s(Loc::Line(line), x)?;
            }
            if let Some(e) = d.error {
                return Err(e);
            }
            run.push_lines(&d.lines, d.rows, d.t_s, d.last_x_s)?;
            let mut lines = d.lines;
            lines.clear();
            pool.lock().unwrap_or_else(|p| p.into_inner()).push(lines);
        }
    }
    Ok(Outcome::Done)
}

/// A worker: take the next chunk, parse it, take its place in the chain,
/// check and format its rows, hand them to the writer; until the file or
/// the import ends.
fn worker(
    spec: &RowSpec,
    maker: &LineMaker,
    chunks: &Mutex<Chunks>,
    chain: &Chain,
    stop: &AtomicBool,
    pool: &Mutex<Vec<Vec<u8>>>,
    tx: mpsc::Sender<Done>,
) {
    let path = spec.path;
    let mut buf = Vec::new();
    let mut rows = Rows::default();
    let mut fields = Vec::new();
    let mut values = vec![None; spec.chans.len()];
    let roles = roles(spec);
    while !stop.load(Ordering::Acquire) {
        let idx = match chunks.lock().unwrap_or_else(|p| p.into_inner()).next(&mut buf) {
            Ok(Some(idx)) => idx,
            Ok(None) => return,
            Err((idx, e)) => {
                let error = ImportError::Record(RecordError::Io { path: path.to_owned(), source: e });
                let _ = tx.send(failed(idx, Some(error), false));
                chain.take(idx, 0, 0, None);
                return;
            }
        };
        rows.x_s.clear();
        rows.values.clear();
        rows.line.clear();
        let parsed = if crate::record::long_mantissas_likely(&buf) {
            parse::<true>(spec, roles.as_deref(), &buf, &mut rows, &mut fields, &mut values)
        } else {
            parse::<false>(spec, roles.as_deref(), &buf, &mut rows, &mut fields, &mut values)
        };
        let Parsed { lines, bad } = match parsed {
            Ok(p) => p,
            Err(()) => {
                chain.take(idx, 0, 0, None);
                let _ = tx.send(failed(idx, None, true));
                stop.store(true, Ordering::Release);
                return;
            }
        };
        let first_x = match spec.time {
            Time::Column(..) => rows.x_s.first().copied(),
            Time::Rate(_) => None,
        };
        let c = chain.take(idx, rows.x_s.len() as u64, lines, first_x);
        let mut out = pool.lock().unwrap_or_else(|p| p.into_inner()).pop().unwrap_or_default();
        let x0 = match spec.time {
            Time::Column(..) => c.x0_s.or(first_x).unwrap_or(0.0),
            Time::Rate(_) => 0.0,
        };
        let n = spec.chans.len();
        let mut last_x = f64::NEG_INFINITY;
        let mut first = None;
        let mut t_s = (0.0, 0.0);
        let mut error = None;
        let mut written = 0u64;
        for (j, (&x, &rel)) in rows.x_s.iter().zip(&rows.line).enumerate() {
            let seq = c.seq + j as u64;
            let x = match spec.time {
                Time::Rate(r) => seq as f64 / r,
                Time::Column(..) => x,
            };
            let line = c.line + u64::from(rel);
            if j == 0 {
                first = Some((line, x));
            }
            match maker.line(
                Loc::Line(line),
                (x, last_x, x0),
                seq,
                &rows.values[j * n..(j + 1) * n],
                &mut out,
            ) {
                Ok(t) => {
                    if j == 0 {
                        t_s.0 = t;
                    }
                    t_s.1 = t;
                    last_x = x;
                    written += 1;
                }
                Err(e) => {
                    error = Some(e);
                    break;
                }
            }
        }
        if error.is_none()
            && let Some(b) = bad
        {
            let cell = |k: usize| &buf[b.cells[k].0..b.cells[k].1];
            error = Some(spec.error(b.error, c.line + b.line, cell));
        }
        let failed = error.is_some();
        let done =
            Done { idx, lines: out, rows: written, first, t_s, last_x_s: last_x, error, declined: false };
        if tx.send(done).is_err() || failed {
            return;
        }
    }
}

/// The result of a chunk that failed before its rows: an error, or declined.
fn failed(idx: usize, error: Option<ImportError>, declined: bool) -> Done {
    Done {
        idx,
        lines: Vec::new(),
        rows: 0,
        first: None,
        t_s: (0.0, 0.0),
        last_x_s: f64::NEG_INFINITY,
        error,
        declined,
    }
}
