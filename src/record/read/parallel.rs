//! Reading a large `loadcell.csv` in parallel chunks.
//!
//! A one-hour 10 kHz run is ~3 GB; the reduction reads it on every core by
//! cutting it at line boundaries into chunks of 1 MiB, parsing a few
//! chunks at a time on the rayon pool ([`super::fast`] for plain lines, the
//! exact csv reader for the rest), and joining them in file order with the
//! checks a sequential read makes across rows ([`Stitch`]). Anything it
//! cannot split or is unsure of makes it decline, and the sequential
//! [`LoadcellReader`] reads the file instead, with its exact errors.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

use super::ReadWarning;
use super::bins::SampleLimits;
use super::chunk::{Chunk, MAX_REJECTED_KEPT, TimedFt};
use super::fast::{FastColumns, header_is_one_line};
use super::loadcell::LoadcellReader;
use super::stream::whole_lines_len;
use crate::record::RecordError;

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
    /// Chunks the fast path declined and the exact reader read instead.
    pub exact_chunks: u64,
}

/// Fill `buf` from byte `at` of `file` without moving a shared cursor
/// (`pread` on Unix, `seek_read` in a loop on Windows).
fn read_exact_at(file: &File, buf: &mut [u8], at: u64) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        std::os::unix::fs::FileExt::read_exact_at(file, buf, at)
    }
    #[cfg(windows)]
    {
        let (mut done, mut buf) = (0u64, buf);
        while !buf.is_empty() {
            match std::os::windows::fs::FileExt::seek_read(file, buf, at + done) {
                Ok(0) => return Err(std::io::ErrorKind::UnexpectedEof.into()),
                Ok(n) => {
                    buf = &mut buf[n..];
                    done += n as u64;
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }
}

/// Default chunk for [`read_loadcell_parallel`], bytes: 1 MiB, so that a
/// chunk's text, copied in by the kernel, is still in the core's cache when
/// it is parsed, and its samples when they are binned. 8 MiB chunks took
/// 12–15 % longer (0.59–0.67 s against 0.50–0.57 s for the bench campaign,
/// twice the system time: 0.25 s against 0.12 s).
pub(crate) const PARALLEL_CHUNK_BYTES: u64 = 1 << 20;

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
/// to split, its header is not one line ([`header_is_one_line`]), a chunk
/// the fast path declines holds a quote or a carriage return (a quoted
/// field may hold a newline; the csv crate ends a record at a lone `\r`),
/// a line is longer than 64 KiB, or anything is wrong at all. Errors are then reported by the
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

/// As [`read_loadcell_parallel`], with `accept` limits on each sample's
/// loads: a sample outside them is counted in the summary (the first few with
/// their lines) instead of being handed to `sink`, and the reader is
/// lenient (non-finite loads reach `accept` rather than stopping the read).
/// The limits are a concrete type, not a closure, so that the parsers'
/// per-sample test is inlined (through a `dyn Fn` it was a call per
/// sample, about 4 % of a reduction).
pub(crate) fn read_loadcell_parallel_checked(
    path: &Path,
    chunk_bytes: u64,
    accept: Option<&SampleLimits>,
    sink: &mut dyn FnMut(&[TimedFt], u64),
) -> Result<Option<LoadcellSummary>, RecordError> {
    use rayon::prelude::*;

    let mut proto = LoadcellReader::open(path)?;
    if accept.is_some() {
        proto = proto.lenient();
    }
    let file = File::open(path).map_err(|e| RecordError::io(path, e))?;
    let Some(bounds) = chunk_bounds(&file, path, chunk_bytes)? else { return Ok(None) };

    let fast = FastColumns::of(&proto);
    // Chunk buffers (text and samples) are reused: a fresh allocation
    // per chunk costs the kernel a page fault per 4 KiB, a fifth of the time.
    let text_pool: std::sync::Mutex<Vec<Vec<u8>>> = Default::default();
    let sample_pool: std::sync::Mutex<Vec<Vec<TimedFt>>> = Default::default();
    let exact_chunks = std::sync::atomic::AtomicU64::new(0);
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
        // The fast path takes well-formed lines; anything else (whitespace,
        // quotes, `NaN`, blank lines, an error) goes to the exact reader
        // below, which gives the same samples or declines.
        let samples = sample_pool.lock().ok().and_then(|mut v| v.pop()).unwrap_or_default();
        if let Some(c) = fast.as_ref().and_then(|f| f.parse_chunk(&bytes, path, accept, samples)) {
            if let Ok(mut pool) = text_pool.lock() {
                pool.push(bytes);
            }
            return Some(c);
        }
        exact_chunks.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        parse_exact(&proto, bytes, accept)
    };

    let mut stitch = Stitch::new(path, proto.warnings().to_vec());
    let wave = 2 * rayon::current_num_threads().max(1);
    let ranges: Vec<(u64, u64)> = bounds.windows(2).map(|w| (w[0], w[1])).collect();
    for group in ranges.chunks(wave) {
        let parsed: Vec<Option<Chunk>> = group.par_iter().map(|&(a, b)| parse(a, b)).collect();
        for (c, &(a, b)) in parsed.into_iter().zip(group) {
            let Some(c) = c else { return Ok(None) };
            let Some(buffer) = stitch.add(c, b - a, sink) else { return Ok(None) };
            if let Ok(mut pool) = sample_pool.lock() {
                pool.push(buffer);
            }
        }
    }
    let mut summary = stitch.finish();
    summary.exact_chunks = exact_chunks.into_inner();
    Ok(Some(summary))
}

/// Where the chunks of a parallel read start: the first data line, then the
/// first line start at or after each multiple of `chunk_bytes`, then the end
/// of the last whole line. `None` (read sequentially) for a file under two
/// chunks, a header that is not the whole first line or not one record
/// ([`header_is_one_line`]), or a line longer than the probe.
fn chunk_bounds(file: &File, path: &Path, chunk_bytes: u64) -> Result<Option<Vec<u64>>, RecordError> {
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
        read_exact_at(file, &mut probe[..n], at).map_err(|e| RecordError::io(path, e))?;
        Ok(memchr::memchr(b'\n', &probe[..n]).map(|i| at + i as u64 + 1))
    };
    // The header must be the whole first line (no blank line before it).
    let Some(data_start) = next_line_start(0, &mut probe)? else { return Ok(None) };
    if data_start == 1 || !header_is_one_line(&probe[..data_start as usize]) {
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
    Ok(Some(bounds))
}

/// One chunk read by the exact (csv crate) reader over `proto`'s columns,
/// for what the fast path declined; `None` if it holds a quote or a CR, or
/// anything the reader refuses (the sequential read then says what).
fn parse_exact(proto: &LoadcellReader, bytes: Vec<u8>, accept: Option<&SampleLimits>) -> Option<Chunk> {
    if memchr::memchr2(b'"', b'\r', &bytes).is_some() {
        return None;
    }
    let newlines = memchr::memchr_iter(b'\n', &bytes).count() as u64;
    let capacity = bytes.len() / 64;
    let mut r = proto.chunk(bytes);
    let mut samples = Vec::with_capacity(capacity);
    let mut first = None;
    let mut last = None;
    let (mut rejected, mut rejected_first) = (0u64, Vec::new());
    while let Some(x) = r.next_sample().ok()? {
        if first.is_none() {
            first = Some((r.s.line, x.t_s, x.seq));
        }
        last = Some((x.t_s, x.seq));
        if accept.is_some_and(|l| !l.loadcell_ok(&x.ft)) {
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
}

/// The parsed chunks joined in file order: what a sequential read checks
/// across rows is checked across chunk boundaries (`t_s` not backwards,
/// `seq` increasing, a jump a gap at its absolute line), and the totals and
/// warnings add up to what the sequential reader would report.
struct Stitch<'p> {
    path: &'p Path,
    warnings: Vec<ReadWarning>,
    rows: u64,
    rejected: u64,
    rejected_first: Vec<(u64, f64, [f64; 6])>,
    /// Lines before the current chunk.
    line_base: u64,
    /// `t_s` and `seq` of the last sample so far.
    prev: Option<(f64, u64)>,
}

impl<'p> Stitch<'p> {
    fn new(path: &'p Path, warnings: Vec<ReadWarning>) -> Stitch<'p> {
        Stitch { path, warnings, rows: 0, rejected: 0, rejected_first: Vec::new(), line_base: 1, prev: None }
    }

    /// Join chunk `c`, which covered `bytes` bytes, and hand its samples to
    /// `sink`; gives back the chunk's sample buffer for reuse, or `None`
    /// (read sequentially) if the chunk does not follow on in order.
    fn add(&mut self, c: Chunk, bytes: u64, sink: &mut dyn FnMut(&[TimedFt], u64)) -> Option<Vec<TimedFt>> {
        if let (Some((pt, ps)), Some((line, t, seq))) = (self.prev, c.first) {
            if t < pt || seq <= ps {
                return None;
            }
            if seq > ps + 1 {
                self.warnings.push(ReadWarning::Gap {
                    path: self.path.to_owned(),
                    line: self.line_base + line,
                    t_s: t,
                    after_seq: ps,
                    lost: seq - ps - 1,
                });
            }
        }
        for mut w in c.warnings {
            if let ReadWarning::Gap { line, .. } = &mut w {
                *line += self.line_base;
            }
            self.warnings.push(w);
        }
        sink(&c.samples, bytes);
        self.rejected += c.rejected;
        for (line, t, ft) in c.rejected_first {
            if self.rejected_first.len() < MAX_REJECTED_KEPT {
                self.rejected_first.push((self.line_base + line, t, ft));
            }
        }
        self.rows += c.rows;
        self.line_base += c.newlines;
        if c.last.is_some() {
            self.prev = c.last;
        }
        Some(c.samples)
    }

    fn finish(self) -> LoadcellSummary {
        let lost =
            self.warnings.iter().map(|w| if let ReadWarning::Gap { lost, .. } = w { *lost } else { 0 }).sum();
        LoadcellSummary {
            rows: self.rows,
            lost,
            warnings: self.warnings,
            rejected: self.rejected,
            rejected_first: self.rejected_first,
            exact_chunks: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::read::LoadcellSample;
    use crate::record::read::testfile::{HEAD, file};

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
            (format!("{HEAD}{}", body.replacen("150.0", "15.0", 1)), 100), // an error
        ];
        for (text, chunk) in cases {
            let (_d, p) = file(&text);
            let r = read_loadcell_parallel(&p, chunk, &mut |_, _| {}).unwrap();
            assert!(r.is_none(), "{:?}", &text[..20]);
        }
        // A header whose quoted name holds the line end is not one line.
        let text = format!("\"t_s\n\",seq,fx_lbf,fy_lbf,fz_lbf,tx_lbfin,ty_lbfin,tz_lbfin\n{body}");
        let (_d, p) = file(&text);
        assert!(read_loadcell_parallel(&p, 100, &mut |_, _| {}).unwrap().is_none());
    }
}
