//! The second pass: decoding the values of the channels asked for.
//!
//! Each raw source of a channel is a list of [`Extent`]s; a [`Cursor`] walks
//! it, and every step reads at most [`MAX_READ_BYTES`] from the file (one
//! positioned read) and decodes it to `f64`, so memory stays bounded
//! whatever the file's size, the stride, or what a length field claims.

use super::meta::{Decode, Extent};
use super::source::Source;
use super::types::{DataType, Timestamp, Value};

/// The most bytes one step reads.
pub(crate) const MAX_READ_BYTES: u64 = 4 << 20;

/// A read position in a list of extents.
#[derive(Debug, Clone, Default)]
pub(crate) struct Cursor {
    ext: usize,
    chunk: u64,
    val: u64,
}

/// A string-data problem found while decoding (offset in the file).
#[derive(Debug)]
pub(crate) enum ReadError {
    Io(std::io::Error),
    BadStrings { offset: u64, why: &'static str },
}

impl From<std::io::Error> for ReadError {
    fn from(e: std::io::Error) -> Self {
        ReadError::Io(e)
    }
}

impl Cursor {
    /// Step past a chunk or an extent whose values are all read; true if the
    /// cursor moved (the caller looks again).
    fn step_past_end(&mut self, e: &Extent) -> bool {
        if self.chunk >= e.n_chunks {
            self.ext += 1;
            self.chunk = 0;
            self.val = 0;
            true
        } else if self.val >= e.count {
            self.chunk += 1;
            self.val = 0;
            true
        } else {
            false
        }
    }

    /// The next run of at most `max` values: (file offset of the first, count, extent).
    fn next_run<'e>(&mut self, extents: &'e [Extent], max: u64) -> Option<(u64, u64, &'e Extent)> {
        loop {
            let e = extents.get(self.ext)?;
            if self.step_past_end(e) {
                continue;
            }
            let size = u64::from(e.decode.ty.size().unwrap_or(1));
            let by_bytes = MAX_READ_BYTES.saturating_sub(size).checked_div(e.stride).map_or(max, |k| k + 1);
            let n = max.min(e.count - self.val).min(by_bytes);
            let offset = e.offset + self.chunk * e.chunk_bytes + self.val * e.stride;
            self.val += n;
            return Some((offset, n, e));
        }
    }

    /// Appends up to `max` numbers from the extents to `out`; how many.
    pub(crate) fn read_f64(
        &mut self,
        src: &Source,
        extents: &[Extent],
        max: usize,
        buf: &mut Vec<u8>,
        out: &mut Vec<f64>,
    ) -> Result<usize, ReadError> {
        let mut left = max as u64;
        while left > 0 {
            let Some((offset, n, e)) = self.next_run(extents, left) else { break };
            let size = e.decode.ty.size().unwrap_or(1) as usize;
            let span = (n as usize - 1) * e.stride as usize + size;
            buf.resize(span, 0);
            src.read_exact_at(offset, &mut buf[..span])?;
            decode_f64(&buf[..span], n as usize, e.stride as usize, e.decode, out);
            left -= n;
        }
        Ok(max - left as usize)
    }

    /// Appends up to `max` values (strings, timestamps, numbers) to `out`.
    pub(crate) fn read_values(
        &mut self,
        src: &Source,
        extents: &[Extent],
        max: usize,
        buf: &mut Vec<u8>,
        out: &mut Vec<Value>,
    ) -> Result<usize, ReadError> {
        let mut left = max as u64;
        while left > 0 {
            let Some(e) = extents.get(self.ext) else { break };
            if e.decode.ty != DataType::String {
                let Some((offset, n, e)) = self.next_run(extents, left) else { break };
                let size = e.decode.ty.size().unwrap_or(1) as usize;
                let span = (n as usize - 1) * e.stride as usize + size;
                buf.resize(span, 0);
                src.read_exact_at(offset, &mut buf[..span])?;
                decode_values(&buf[..span], n as usize, e.stride as usize, e.decode, out);
                left -= n;
                continue;
            }
            // Strings: `count` end offsets, then the bytes.
            if self.step_past_end(e) {
                continue;
            }
            let base = e.offset + self.chunk * e.chunk_bytes;
            let data = base + e.count * 4;
            let n = left.min(e.count - self.val).min(MAX_READ_BYTES / 4);
            let first = self.val;
            // The start of value `first` is the end of value `first - 1`.
            let mut ends = vec![0u8; (n as usize + usize::from(first > 0)) * 4];
            src.read_exact_at(base + (first - u64::from(first > 0)) * 4, &mut ends)?;
            let be = e.decode.big_endian;
            let mut rd = ends.chunks_exact(4).map(|b| {
                let a = [b[0], b[1], b[2], b[3]];
                u64::from(if be { u32::from_be_bytes(a) } else { u32::from_le_bytes(a) })
            });
            let mut start = if first > 0 { rd.next().unwrap_or(0) } else { 0 };
            for end in rd {
                if end < start || end > e.str_bytes {
                    return Err(ReadError::BadStrings {
                        offset: base,
                        why: "a string end offset out of order or past the data",
                    });
                }
                let mut s = vec![0u8; (end - start) as usize];
                src.read_exact_at(data + start, &mut s)?;
                out.push(Value::String(String::from_utf8_lossy(&s).into_owned()));
                start = end;
            }
            self.val += n;
            left -= n;
        }
        Ok(max - left as usize)
    }
}

macro_rules! each {
    ($bytes:expr, $n:expr, $stride:expr, $size:literal, $conv:expr, $out:expr) => {{
        let conv = $conv;
        if $stride == $size {
            $out.extend($bytes.chunks_exact($size).take($n).map(|b| conv(b.try_into().unwrap())));
        } else {
            $out.extend((0..$n).map(|i| conv($bytes[i * $stride..i * $stride + $size].try_into().unwrap())));
        }
    }};
}

fn timestamp(b: [u8; 16], be: bool) -> Timestamp {
    let lo: [u8; 8] = b[0..8].try_into().unwrap();
    let hi: [u8; 8] = b[8..16].try_into().unwrap();
    if be {
        Timestamp { seconds: i64::from_be_bytes(lo), fractions: u64::from_be_bytes(hi) }
    } else {
        Timestamp { seconds: i64::from_le_bytes(hi), fractions: u64::from_le_bytes(lo) }
    }
}

/// Decodes `n` values `stride` bytes apart to doubles.
fn decode_f64(bytes: &[u8], n: usize, stride: usize, d: Decode, out: &mut Vec<f64>) {
    let be = d.big_endian;
    if let Some(bit) = d.bit {
        // A digital line: one bit of an integer sample.
        let mut ints = Vec::with_capacity(n);
        decode_f64(bytes, n, stride, Decode { bit: None, ..d }, &mut ints);
        out.extend(ints.into_iter().map(|v| ((v as u64 >> bit) & 1) as f64));
        return;
    }
    match (d.ty, be) {
        (DataType::I8, _) => each!(bytes, n, stride, 1, |b: [u8; 1]| f64::from(b[0] as i8), out),
        (DataType::U8, _) => each!(bytes, n, stride, 1, |b: [u8; 1]| f64::from(b[0]), out),
        (DataType::Bool, _) => each!(bytes, n, stride, 1, |b: [u8; 1]| f64::from(u8::from(b[0] != 0)), out),
        (DataType::I16, false) => each!(bytes, n, stride, 2, |b| f64::from(i16::from_le_bytes(b)), out),
        (DataType::I16, true) => each!(bytes, n, stride, 2, |b| f64::from(i16::from_be_bytes(b)), out),
        (DataType::U16, false) => each!(bytes, n, stride, 2, |b| f64::from(u16::from_le_bytes(b)), out),
        (DataType::U16, true) => each!(bytes, n, stride, 2, |b| f64::from(u16::from_be_bytes(b)), out),
        (DataType::I32, false) => each!(bytes, n, stride, 4, |b| f64::from(i32::from_le_bytes(b)), out),
        (DataType::I32, true) => each!(bytes, n, stride, 4, |b| f64::from(i32::from_be_bytes(b)), out),
        (DataType::U32, false) => each!(bytes, n, stride, 4, |b| f64::from(u32::from_le_bytes(b)), out),
        (DataType::U32, true) => each!(bytes, n, stride, 4, |b| f64::from(u32::from_be_bytes(b)), out),
        (DataType::I64, false) => each!(bytes, n, stride, 8, |b| i64::from_le_bytes(b) as f64, out),
        (DataType::I64, true) => each!(bytes, n, stride, 8, |b| i64::from_be_bytes(b) as f64, out),
        (DataType::U64, false) => each!(bytes, n, stride, 8, |b| u64::from_le_bytes(b) as f64, out),
        (DataType::U64, true) => each!(bytes, n, stride, 8, |b| u64::from_be_bytes(b) as f64, out),
        (DataType::F32 | DataType::F32Unit, false) => {
            each!(bytes, n, stride, 4, |b| f64::from(f32::from_le_bytes(b)), out)
        }
        (DataType::F32 | DataType::F32Unit, true) => {
            each!(bytes, n, stride, 4, |b| f64::from(f32::from_be_bytes(b)), out)
        }
        (DataType::F64 | DataType::F64Unit, false) => each!(bytes, n, stride, 8, f64::from_le_bytes, out),
        (DataType::F64 | DataType::F64Unit, true) => each!(bytes, n, stride, 8, f64::from_be_bytes, out),
        (DataType::Timestamp, _) => each!(bytes, n, stride, 16, |b| timestamp(b, be).unix_seconds(), out),
        // Types that are not one real number never reach here (checked by the caller).
        _ => out.extend(std::iter::repeat_n(f64::NAN, n)),
    }
}

/// Decodes `n` values to [`Value`]s (timestamps and complex kept as such).
fn decode_values(bytes: &[u8], n: usize, stride: usize, d: Decode, out: &mut Vec<Value>) {
    let be = d.big_endian;
    match d.ty {
        DataType::Timestamp if d.bit.is_none() => {
            each!(bytes, n, stride, 16, |b| Value::Timestamp(timestamp(b, be)), out)
        }
        DataType::Bool => each!(bytes, n, stride, 1, |b: [u8; 1]| Value::Bool(b[0] != 0), out),
        DataType::ComplexF32 => each!(
            bytes,
            n,
            stride,
            8,
            |b: [u8; 8]| {
                let f =
                    |x: [u8; 4]| f64::from(if be { f32::from_be_bytes(x) } else { f32::from_le_bytes(x) });
                Value::Complex(f(b[0..4].try_into().unwrap()), f(b[4..8].try_into().unwrap()))
            },
            out
        ),
        DataType::ComplexF64 => each!(
            bytes,
            n,
            stride,
            16,
            |b: [u8; 16]| {
                let f = |x: [u8; 8]| if be { f64::from_be_bytes(x) } else { f64::from_le_bytes(x) };
                Value::Complex(f(b[0..8].try_into().unwrap()), f(b[8..16].try_into().unwrap()))
            },
            out
        ),
        _ => {
            let mut v = Vec::with_capacity(n);
            decode_f64(bytes, n, stride, d, &mut v);
            out.extend(v.into_iter().map(Value::Float));
        }
    }
}
