//! The fast path of the parallel load-cell reader: well-formed lines parsed
//! in one forward pass.
//!
//! A well-formed file (no quotes in its data rows, no whitespace around
//! fields, every line with the header's field count, numbers in plain or
//! exponent notation, `\n` or `\r\n` line ends) is read here without the
//! csv crate, in one forward pass per chunk: each field is converted where
//! it starts, only the needed fields are converted. A plain decimal of up
//! to 19 digits whose digits fit a double's mantissa (what the recorder and
//! most tools write) is converted exactly by [`fixed_prefix`], digits eight
//! at a time, with an exponent too (`1.5e-05`) when the power of ten stays
//! within 10^±22; in a file of shortest round-trip output (16 to 19
//! significant digits, which a double's mantissa does not hold) those go
//! to [`long_mantissa`], exact as well, checked in 128-bit integers.
//! Anything else that is a number (more than 19 digits, larger exponents)
//! goes to `fast_float2`, the very parser the exact reader calls on the
//! same bytes ([`number_prefix`]). Every path gives `fast_float2`'s bits
//! (property tests below). Anything else makes a chunk
//! decline (`None`), and the exact reader (the csv crate, in `parallel`)
//! reads it instead, so the fast path only ever changes how fast a file is
//! read, never what is read from it.

use std::path::Path;

use super::ReadWarning;
use super::bins::SampleLimits;
use super::chunk::{Chunk, MAX_REJECTED_KEPT, TimedFt};
use super::loadcell::{LoadcellColumns, LoadcellReader};

/// Most fields a line may have for the fast path.
pub(super) const FAST_MAX_FIELDS: usize = 32;

/// 10^k, k = 0..=22: every one exact in a double.
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18,
    1e19, 1e20, 1e21, 1e22,
];

/// A plain decimal field (`-12.3456`, `7`, `+0.5`, `1.5e-05`) as the
/// double nearest its value, or `None` for anything else (whitespace,
/// `inf`, a leading or trailing `.`, more than 19 digits, digits beyond
/// 2^53, a power of ten beyond 10^±22, an empty field).
///
/// The digits are read as an integer m < 2^53 and multiplied or divided by
/// 10^j (j <= 22, from the point and the exponent): both are exact doubles,
/// and an IEEE multiplication or division rounds the exact result
/// correctly, so the result is the correctly rounded value of the decimal
/// (Clinger's fast path), bit for bit what a full float parser
/// (fast-float) gives. A mantissa of 16 to 19 digits that a double does
/// not hold goes to [`long_mantissa`], exact too.
#[cfg(test)]
fn parse_fixed(field: &[u8]) -> Option<f64> {
    decimal_prefix::<true>(field, 0).and_then(|(x, end)| (end == field.len()).then_some(x))
}

/// A whole field as a number: bit for bit what `fast_float2::parse` gives
/// for the same bytes (non-finite values included), by [`fixed_prefix`]
/// for a plain decimal whose digits fit a double's mantissa (exactly
/// rounded, so the same bits) and by `fast_float2` for anything else.
/// `None` if the field is not a number. For other readers of numeric text
/// (the table importer).
#[inline]
pub(crate) fn parse_field(field: &[u8]) -> Option<f64> {
    match fixed_prefix(field, 0) {
        Some((x, end)) if end == field.len() => Some(x),
        _ => fast_float2::parse::<f64, _>(field).ok(),
    }
}

/// The finite number at `b[p]` of a line whose fields end at `delim`
/// (or `\r`, `\n`, the end of `b`), and the index of the byte after it:
/// [`fixed_prefix`] when it ends there, else `fast_float2`, so the bits are
/// those of `fast_float2::parse` of the same bytes. The caller checks that
/// the byte after is the field's end. For other readers of numeric text
/// (the table importer's chunks); `LONG` as for [`decimal_prefix`].
#[inline(always)]
pub(crate) fn number_at<const LONG: bool>(b: &[u8], p: usize, delim: u8) -> Option<(f64, usize)> {
    if let Some((x, end)) = decimal_prefix::<LONG>(b, p) {
        match b.get(end) {
            None | Some(b'\n' | b'\r') => return Some((x, end)),
            Some(&c) if c == delim => return Some((x, end)),
            _ => {}
        }
    }
    float_prefix(b, p)
}

/// The plain decimal starting at `b[p]` (as [`parse_fixed`]) and the
/// index of the first byte after it, or `None` if there is none there. The
/// fast path reads a line with it in one pass: the byte after each field
/// must be its `,` or line end.
#[inline(always)]
pub(super) fn fixed_prefix(b: &[u8], p: usize) -> Option<(f64, usize)> {
    decimal_prefix::<false>(b, p)
}

/// [`fixed_prefix`], and with `LONG` also a mantissa of up to 19
/// significant digits that a double does not hold (m ≥ 2^53), converted
/// exactly by [`long_mantissa`]. Why a choice: a file of shortest
/// round-trip output (pandas, numpy, MATLAB) has such a mantissa in a
/// quarter of its fields, and reading them here is 10 % faster on it than
/// handing them to `fast-float2`; but the long path's call in the line loop
/// costs the recorder's short decimals 4 % (measured, 22 Dec 2026), so the
/// loops are compiled both ways and each chunk takes the one its first
/// lines call for ([`long_mantissas_likely`]). Either gives the same bits.
#[inline(always)]
fn decimal_prefix<const LONG: bool>(b: &[u8], mut p: usize) -> Option<(f64, usize)> {
    let neg = b.get(p) == Some(&b'-');
    if neg || b.get(p) == Some(&b'+') {
        p += 1;
    }
    // One whole digit before the point (`0.0056202`, `-1.25`), the common
    // case, without the eight-byte step; anything else takes it.
    let (mut m, mut end) = match (b.get(p), b.get(p + 1)) {
        (Some(&d @ b'0'..=b'9'), Some(&b'.')) => (u64::from(d - b'0'), p + 1),
        _ => digits_prefix(b, p, 0),
    };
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
    // At most 19 digits (so m did not wrap), and m exact in a double; or,
    // with LONG, at most 19 significant digits (zeros before the first
    // nonzero one, `0.0037…`, do not count).
    if int_digits + k > 19 || m >= 1 << 53 {
        return if LONG { long_prefix(b, p, neg, m, (int_digits, k), end) } else { None };
    }
    // The power of ten: -k from the point, plus the exponent if any.
    let (e, end) = exponent(b, end)?;
    let pow = e - k as i64;
    let x = match pow {
        0..=22 => m as f64 * POW10[pow as usize],
        -22..=-1 => m as f64 / POW10[(-pow) as usize],
        _ => return None,
    };
    Some((if neg { -x } else { x }, end))
}

/// The exponent at `b[p]` (`e-05`, `E+3`; 0 if there is none) and the
/// index after it; `None` for `1e` or an exponent of more than four
/// digits, which fast-float must judge.
#[inline(always)]
fn exponent(b: &[u8], p: usize) -> Option<(i64, usize)> {
    let Some(b'e' | b'E') = b.get(p) else {
        return Some((0, p));
    };
    let mut q = p + 1;
    let e_neg = b.get(q) == Some(&b'-');
    if e_neg || b.get(q) == Some(&b'+') {
        q += 1;
    }
    let (e, e_end) = digits_prefix(b, q, 0);
    if e_end == q || e_end - q > 4 {
        return None;
    }
    Some((if e_neg { -(e as i64) } else { e as i64 }, e_end))
}

/// The rest of [`decimal_prefix`] for a mantissa `m` of `digits` digits
/// (whole, after the point) from `b[p]` to `b[end]` that a double does
/// not hold: at most 19 significant digits (zeros before the first nonzero
/// one, `0.0037…`, do not count, so `m` did not wrap), converted exactly
/// by [`long_mantissa`]. Out of line and cold, so that the short path's
/// loop is laid out as if it were not there.
#[cold]
#[inline(never)]
fn long_prefix(
    b: &[u8],
    p: usize,
    neg: bool,
    m: u64,
    digits: (usize, usize),
    end: usize,
) -> Option<(f64, usize)> {
    let (n, k) = (digits.0 + digits.1, digits.1);
    if n > 19 && n - leading_zeros(b, p) > 19 {
        return None;
    }
    let (e, end) = exponent(b, end)?;
    let x = long_mantissa(m, e - k as i64)?;
    Some((if neg { -x } else { x }, end))
}

/// How many of the digits from `b[p]` (a point skipped) are zeros before
/// the first nonzero one: what does not count against the 19 digits a
/// `u64` holds.
fn leading_zeros(b: &[u8], p: usize) -> usize {
    b[p..].iter().take_while(|&&c| c == b'0' || c == b'.').filter(|&&c| c == b'0').count()
}

/// 10^k, k = 0..=22, as 128-bit integers.
const POW10_U128: [u128; 23] = {
    let mut t = [1u128; 23];
    let mut k = 1;
    while k < 23 {
        t[k] = t[k - 1] * 10;
        k += 1;
    }
    t
};

/// m · 10^pow correctly rounded, for the mantissas of 16 to 19 digits that
/// a double does not hold exactly (m ≥ 2^53: Python's, numpy's and
/// MATLAB's shortest round-trip output, `0.0037499664754265974`), where
/// Clinger's fast path does not apply; `None` where this cannot decide,
/// for the full parser to.
///
/// Why it is exact: for pow ≥ 0, m · 10^pow (pow ≤ 19) is an integer below
/// 2^128, and Rust's `u128 as f64` rounds to nearest, ties to even, as a
/// correct parser does. For pow < 0, a candidate c from two roundings
/// (m to a double, then the division) is within about an ulp of m / 10^k;
/// it is the correctly rounded value exactly when m / 10^k lies strictly
/// inside c ± half an ulp, which is checked in integers: with
/// c = M · 2^E, |m · 2^(1−E) − 2M · 10^k| < 10^k, every term below 2^128.
/// If c fails, its neighbour on the side of m / 10^k is tried; a value at a
/// midpoint (a tie) or a power of two (whose ulp below is half the one
/// above) is left to the full parser.
#[inline(always)]
fn long_mantissa(m: u64, pow: i64) -> Option<f64> {
    if (0..=19).contains(&pow) {
        return Some((u128::from(m) * POW10_U128[pow as usize]) as f64);
    }
    if !(-22..=-1).contains(&pow) {
        return None;
    }
    let p10 = POW10_U128[(-pow) as usize];
    // m · 2^(1−E) − 2M · 10^k for c, or None if c is out of this test's reach.
    let excess = |c: f64| -> Option<(bool, u128)> {
        let bits = c.to_bits();
        let (biased, frac) = ((bits >> 52) & 0x7ff, bits & ((1 << 52) - 1));
        if frac == 0 || biased == 0 {
            return None; // a power of two (or zero, subnormal)
        }
        let shift = 1076 - biased as i64; // 1 − E, E = biased − 1075
        let m = u128::from(m);
        if !(1..128).contains(&shift) || m.leading_zeros() < shift as u32 {
            return None;
        }
        let (a, b) = (m << shift, 2 * u128::from(frac | 1 << 52) * p10);
        Some((a > b, a.abs_diff(b)))
    };
    let c = m as f64 / POW10[(-pow) as usize];
    let (above, d) = excess(c)?;
    if d < p10 {
        return Some(c);
    }
    let next = f64::from_bits(if above { c.to_bits() + 1 } else { c.to_bits() - 1 });
    let (_, d) = excess(next)?;
    (d < p10).then_some(next)
}

/// The run of ASCII digits from `b[p]`, appended to `m` (wrapping: the
/// caller counts the digits), and the index after it.
///
/// Eight bytes at a time where eight are left (SWAR: the digits of one
/// 64-bit load are found and combined with three multiplications), so a
/// field costs a couple of steps instead of a loop trip per digit; the last
/// few bytes of a buffer go one at a time.
#[inline(always)]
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

/// The number starting at `b[p]` that the exact reader would read from
/// the same bytes (`fast_float2::parse` of the field), and the index of the
/// first byte after it; `None` for what is not a finite number there.
///
/// The common case, a plain decimal whose digits fit a double's mantissa,
/// goes by [`fixed_prefix`] (exactly rounded, so the same bits as
/// `fast_float2`); a field it declines or does not end at a field's end
/// (an exponent follows, or too many digits) is handed to `fast_float2`
/// itself. The caller checks that the byte after is the field's end, so
/// the bytes parsed are the whole field, as the exact reader parses it.
#[inline(always)]
pub(super) fn number_prefix<const LONG: bool>(b: &[u8], p: usize) -> Option<(f64, usize)> {
    if let Some((x, end)) = decimal_prefix::<LONG>(b, p)
        && matches!(b.get(end), Some(b',' | b'\n' | b'\r'))
    {
        return Some((x, end));
    }
    float_prefix(b, p)
}

/// The number at `b[p]` by `fast_float2` (exponents beyond 10^±22, more
/// than 19 digits, long mantissas where the caller did not read them), if finite.
#[inline(never)]
fn float_prefix(b: &[u8], p: usize) -> Option<(f64, usize)> {
    let (x, n) = fast_float2::parse_partial::<f64, _>(b.get(p..)?).ok()?;
    (n > 0 && x.is_finite()).then_some((x, p + n))
}

/// Where the field ending at `b[p]` is followed: the next field's start,
/// or after the last field of a line the next line's start (after `\n` or
/// `\r\n`); `None` if `b[p]` is not the end a well-formed line has there.
#[inline(always)]
pub(super) fn after_field(b: &[u8], p: usize, last: bool) -> Option<usize> {
    match (b.get(p), last) {
        (Some(b','), false) | (Some(b'\n'), true) => Some(p + 1),
        (Some(b'\r'), true) if b.get(p + 1) == Some(&b'\n') => Some(p + 2),
        _ => None,
    }
}

/// The end of a field the reader does not convert (the next `,`, `\r` or
/// `\n`), or `None` if it holds a quote (the exact reader would unquote it,
/// and a quoted field may hold a comma or a line end).
#[inline(always)]
pub(super) fn skip_field(b: &[u8], p: usize) -> Option<usize> {
    let rest = b.get(p..)?;
    let n = memchr::memchr3(b',', b'\n', b'\r', rest)?;
    memchr::memchr(b'"', &rest[..n]).is_none().then_some(p + n)
}

/// Whether `line` (the header, up to and with its `\n`) is one CSV record
/// the fast path can step over: its quotes pair up (so no quoted name holds
/// the line end) and a `\r`, if any, is the one of a `\r\n` end (the csv
/// crate ends a record at a lone `\r`). A UTF-8 BOM before it is fine.
pub(super) fn header_is_one_line(line: &[u8]) -> bool {
    let body = line.strip_suffix(b"\n").unwrap_or(line);
    let body = body.strip_suffix(b"\r").unwrap_or(body);
    memchr::memchr_iter(b'"', body).count().is_multiple_of(2) && memchr::memchr2(b'\r', b'\n', body).is_none()
}

/// 10^n, n = 0..=8, as integers.
const POW10_U64: [u64; 9] = [1, 10, 100, 1_000, 10_000, 100_000, 1_000_000, 10_000_000, 100_000_000];

/// The plain whole number (digits only, at most 19, a leading `+` allowed
/// as Rust's integer parser allows it) starting at `b[p]`, and the index after it.
pub(super) fn whole_prefix(b: &[u8], p: usize) -> Option<(u64, usize)> {
    let p = if b.get(p) == Some(&b'+') { p + 1 } else { p };
    let (m, end) = digits_prefix(b, p, 0);
    (end > p && end - p <= 19).then_some((m, end))
}

/// Whether the lines at the start of `b` hold a mantissa of 16 digits or
/// more (zeros and a point between digits included: `0.0037499664754265974`),
/// as shortest round-trip output does: then a chunk is read with the long
/// path in its loop ([`decimal_prefix`]). Only the first 2 KiB are looked
/// at; a wrong guess costs speed, never a value.
pub(crate) fn long_mantissas_likely(b: &[u8]) -> bool {
    let mut run = 0;
    for &c in &b[..b.len().min(2048)] {
        match c {
            b'0'..=b'9' => run += 1,
            b'.' => {}
            _ => run = 0,
        }
        if run >= 16 {
            return true;
        }
    }
    false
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
pub(super) struct FastColumns {
    /// Fields per line.
    pub(super) fields: usize,
    /// The reader's columns.
    pub(super) cols: LoadcellColumns,
}

impl FastColumns {
    pub(super) fn of(r: &LoadcellReader) -> Option<FastColumns> {
        let fields = r.s.headers.len();
        (fields <= FAST_MAX_FIELDS).then_some(FastColumns { fields, cols: r.cols })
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
    pub(super) fn parse_chunk(
        &self,
        bytes: &[u8],
        path: &Path,
        accept: Option<&SampleLimits>,
        samples: Vec<TimedFt>,
    ) -> Option<Chunk> {
        if long_mantissas_likely(bytes) {
            self.parse_chunk_with::<true>(bytes, path, accept, samples)
        } else {
            self.parse_chunk_with::<false>(bytes, path, accept, samples)
        }
    }

    /// [`Self::parse_chunk`] with the long path in its loop or not
    /// ([`decimal_prefix`]).
    fn parse_chunk_with<const LONG: bool>(
        &self,
        bytes: &[u8],
        path: &Path,
        accept: Option<&SampleLimits>,
        mut samples: Vec<TimedFt>,
    ) -> Option<Chunk> {
        let mut role = [Role::Skip; FAST_MAX_FIELDS];
        *role.get_mut(self.cols.t)? = Role::Time;
        *role.get_mut(self.cols.seq)? = Role::Seq;
        for (i, &c) in self.cols.ft.iter().enumerate() {
            *role.get_mut(c)? = Role::Ft(i);
        }
        if let Some(c) = self.cols.status {
            *role.get_mut(c)? = Role::Status;
        }
        for c in self.cols.gauges.into_iter().flatten() {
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
                p = match *r {
                    Role::Time => {
                        let (x, end) = number_prefix::<LONG>(bytes, p)?;
                        t = x;
                        end
                    }
                    Role::Seq => {
                        let (x, end) = whole_prefix(bytes, p)?;
                        seq = x;
                        end
                    }
                    Role::Ft(i) => {
                        let (x, end) = number_prefix::<LONG>(bytes, p)?;
                        ft[i] = x * self.cols.scale[i];
                        end
                    }
                    Role::Status if matches!(bytes.get(p), Some(b',' | b'\n' | b'\r')) => p,
                    Role::Status => whole_prefix(bytes, p).filter(|&(x, _)| x <= u64::from(u32::MAX))?.1,
                    Role::Gauge => number_prefix::<LONG>(bytes, p)?.1,
                    Role::Skip => skip_field(bytes, p)?,
                };
                // A blank line, a field count the exact reader reports, whitespace, a lone CR, ...
                p = after_field(bytes, p, c == last_col)?;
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
            if accept.is_some_and(|l| !l.loadcell_ok(&ft)) {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_decimals_parse_bit_for_bit_like_a_full_float_parser() {
        // The writer's formats ({:.6} times, {:.4}/{:.5}/{:.7} forces and
        // torques, f32 gauge volts) over values from the simulator's range.
        let mut rng = crate::rng::Rng::new(7);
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
        for text in [
            "9007199254740991",
            "0.0000000000000001",
            "-0.000",
            "123456789.0123456",
            "+1.5",
            "1.5e-05",
            "-2E+3",
            "7e0",
            "1e22",
            "9.007199254740991e-7",
            "-0e-5",
            // Mantissas a double does not hold (the long-mantissa path).
            "9007199254740993",
            "-0.0037499664754265974",
            "0.8749998878503392",
            "1234567890123456789e-3",
            "0.000012345678901234567",
            "1.2345678901234567e-05",
            "9999999999999999999",
        ] {
            let want: f64 = fast_float2::parse(text.as_bytes()).unwrap();
            assert_eq!(parse_fixed(text.as_bytes()).map(f64::to_bits), Some(want.to_bits()), "{text}");
        }
        // What it declines (the exact reader then decides): never a wrong value.
        for text in [
            "",
            "-",
            ".5",
            "5.",
            "1e",
            "1e+",
            " 1",
            "1 ",
            "inf",
            "NaN",
            "1.2.3",
            "--1",
            "0x10",
            "1e23",
            "1.5e-30",
            "1e00001",
            "12345678901234567890",
            "0.12345678901234567890",
        ] {
            assert_eq!(parse_fixed(text.as_bytes()), None, "{text:?}");
        }
    }

    #[test]
    fn digit_runs_of_every_length_end_at_the_first_non_digit() {
        let mut rng = crate::rng::Rng::new(11);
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

    proptest::proptest! {
        /// Decimals with an exponent, `1.5e-05` as pandas writes or
        /// `1.234e2`: where the fast path takes one, the bits are those of
        /// the full parser the exact reader uses.
        #[test]
        fn exponents_are_bit_identical_to_fast_float(
            neg in proptest::prelude::any::<bool>(),
            digits in proptest::collection::vec(0u8..10, 1..19),
            point in 0usize..18,
            e in -40i32..40,
            big_e in proptest::prelude::any::<bool>(),
        ) {
            let mut text: String = digits.iter().map(|d| char::from(b'0' + d)).collect();
            if point > 0 && point < digits.len() {
                text.insert(point, '.');
            }
            let text = format!("{}{text}{}{e:+03}", if neg { "-" } else { "" }, if big_e { 'E' } else { 'e' });
            let want: f64 = fast_float2::parse(text.as_bytes()).unwrap();
            if let Some(got) = parse_fixed(text.as_bytes()) {
                proptest::prop_assert_eq!(got.to_bits(), want.to_bits(), "{}", text);
            }
            let line = format!("{text},7\n");
            let (got, end) = number_prefix::<false>(line.as_bytes(), 0).unwrap();
            let (long, long_end) = number_prefix::<true>(line.as_bytes(), 0).unwrap();
            proptest::prop_assert_eq!((long.to_bits(), long_end), (want.to_bits(), text.len()));
            proptest::prop_assert_eq!((got.to_bits(), end), (want.to_bits(), text.len()));
        }
    }

    #[test]
    fn long_mantissas_are_bit_identical_to_fast_float() {
        // Shortest round-trip output of doubles (16 to 17 significant
        // digits, what pandas, numpy and MATLAB write), beside 18 and 19
        // digits, with zeros after the point and exponents; ties and
        // near-ties of m / 10^k come from doubles' own decimal expansions.
        let mut rng = crate::rng::Rng::new(23);
        let (mut taken, mut n) = (0, 0);
        for i in 0..300_000u32 {
            // Loads, times and conditions: 10^-5 to 10^6 in SI.
            let x = (rng.uniform() - 0.5) * 10f64.powi((i % 12) as i32 - 4);
            let digits = 16 + (i % 4) as usize;
            let texts = [
                format!("{x}"),
                format!("{x:e}"),
                format!("{x:.*e}", digits - 1),
                format!(
                    "{:.*}",
                    (digits as i32 - 1 - x.abs().log10().floor() as i32).clamp(0, 22) as usize,
                    x
                ),
            ];
            for text in texts {
                let want: f64 = fast_float2::parse(text.as_bytes()).unwrap();
                n += 1;
                if let Some(got) = parse_fixed(text.as_bytes()) {
                    assert_eq!(got.to_bits(), want.to_bits(), "{text}");
                    taken += 1;
                }
            }
        }
        // What it declines is rare here: ties, powers of two, and a total
        // power of ten beyond 10^-22 (below 10^-6 with 17 digits).
        assert!(taken * 100 > n * 97, "the fast path took only {taken} of {n} fields");
        // Exact ties and values next to them, m / 10^k at a midpoint between doubles.
        for m in [9007199254740993u64, 9007199254740995, 18014398509481985, 18014398509481987] {
            for k in 0..=3 {
                let text = format!("{m}e-{k}");
                let want: f64 = fast_float2::parse(text.as_bytes()).unwrap();
                if let Some(got) = parse_fixed(text.as_bytes()) {
                    assert_eq!(got.to_bits(), want.to_bits(), "{text}");
                }
            }
        }
    }

    proptest::proptest! {
        /// Any mantissa of 16 to 19 digits, with zeros after the point and
        /// any point position and exponent: the long-mantissa path gives
        /// the full parser's bits, or declines.
        #[test]
        fn long_mantissas_are_bit_identical_to_fast_float_for_any_digits(
            m in (1u64 << 53)..u64::MAX / 2,
            zeros in 0usize..6,
            point in 0usize..20,
            e in -12i32..12,
        ) {
            let digits = m.to_string();
            let text = if point == 0 {
                format!("0.{}{digits}e{e}", "0".repeat(zeros))
            } else {
                let at = point.min(digits.len());
                format!("{}.{}", &digits[..at], &digits[at..]).trim_end_matches('.').to_owned()
            };
            let want: f64 = fast_float2::parse(text.as_bytes()).unwrap();
            if let Some(got) = parse_fixed(text.as_bytes()) {
                proptest::prop_assert_eq!(got.to_bits(), want.to_bits(), "{}", text);
            }
        }
    }

    /// The recorder's eight columns: t_s, seq, six loads in SI.
    fn recorder_columns() -> FastColumns {
        FastColumns {
            fields: 8,
            cols: LoadcellColumns {
                t: 0,
                seq: 1,
                ft: [2, 3, 4, 5, 6, 7],
                scale: [1.0; 6],
                status: None,
                gauges: None,
            },
        }
    }

    #[test]
    fn well_formed_variants_are_read_by_the_fast_path() {
        let cols = recorder_columns();
        let p = Path::new("loadcell.csv");
        // CR LF and LF mixed, exponents, 17 significant digits, `+`, `-0`, integers.
        let text = "0,+0,1.5e-05,-0,+2,3E2,0.12345678901234567,-1.7976931348623157e308\r\n\
                    1e-3,1,1,2,3,4,5,6\n";
        let want = [1.5e-05, -0.0, 2.0, 300.0, 0.12345678901234567, -1.7976931348623157e308];
        // Read with the long path in the loop and without it: the same.
        assert!(long_mantissas_likely(text.as_bytes()));
        for c in [
            cols.parse_chunk_with::<true>(text.as_bytes(), p, None, Vec::new()).unwrap(),
            cols.parse_chunk_with::<false>(text.as_bytes(), p, None, Vec::new()).unwrap(),
        ] {
            assert_eq!((c.rows, c.newlines), (2, 2));
            assert_eq!(c.samples[0].1.map(f64::to_bits), want.map(f64::to_bits));
            assert_eq!(c.samples[1].0, 1e-3);
        }
    }

    #[test]
    fn shortest_round_trip_output_is_read_with_the_long_path() {
        // pandas' to_csv of SI loads beside the recorder's fixed decimals.
        let pandas = "19.9999,199999,-0.02499989512208706,0.8749998878503392,-0.0,\
                      -0.0037499664754265974,-0.0012499511635325233,-0.0025000153118940743\n";
        let recorder = "19.999900,199999,-0.0250,0.8750,0.0000,-0.00375,-0.00125,-0.00250\n";
        assert!(long_mantissas_likely(pandas.as_bytes()));
        assert!(!long_mantissas_likely(recorder.as_bytes()));
        assert!(!long_mantissas_likely(b""));
        // Sixteen digits only where a point is all that separates them.
        assert!(long_mantissas_likely(b"1234567.890123456,"));
        assert!(!long_mantissas_likely(b"12345678,90123456,"));
        let cols = recorder_columns();
        let p = Path::new("loadcell.csv");
        let (a, b) = (
            cols.parse_chunk_with::<true>(pandas.as_bytes(), p, None, Vec::new()).unwrap(),
            cols.parse_chunk_with::<false>(pandas.as_bytes(), p, None, Vec::new()).unwrap(),
        );
        assert_eq!(a.samples[0].1.map(f64::to_bits), b.samples[0].1.map(f64::to_bits));
        assert_eq!(a.samples[0].1[4], -0.0012499511635325233);
    }

    #[test]
    fn fast_chunks_decline_what_the_exact_reader_must_judge() {
        let cols = recorder_columns();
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
            "0.1,0,1,2,3,4,5,6\n0.0,1,1,2,3,4,5,6\n", // t_s backwards
            "0.0,1,1,2,3,4,5,6\n0.1,1,1,2,3,4,5,6\n", // seq repeated
            "0.0,-1,1,2,3,4,5,6\n",                   // negative seq
            "0.0,0,\"1\",2,3,4,5,6\n",                // quoted
            "0.0,0,1,2,3,4,5,6\r",                    // a lone CR (the csv crate ends a record there)
            "0.0,0,1,2,3\r,4,5,6\n",                  // a CR inside a line
            "0.0,0,1,2,3,4,5,NaN\n",                  // not finite
            "0.0,0,1,2,3,4,5,1e999\n",                // beyond a double
            "0.0,0,1,2,3,4,5,1e\n",                   // an exponent without digits
        ] {
            assert!(cols.parse_chunk(bad.as_bytes(), p, None, vec![(9.0, [9.0; 6])]).is_none(), "{bad:?}");
        }
    }
}
