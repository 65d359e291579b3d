//! The fast path of the parallel load-cell reader: plain lines, plain decimals.
//!
//! What the recorder writes (fixed decimals, no quotes, no whitespace, one
//! `\n` per line) is read here without the csv crate: lines split with
//! `memchr`, only the needed fields converted, each decimal parsed exactly
//! ([`parse_fixed`]). Anything else makes a chunk decline (`None`), and the
//! exact reader of [`super::parallel`] reads it instead, so the fast path
//! only ever changes how fast a file is read, never what is read from it.

use std::path::Path;

use super::ReadWarning;
use super::loadcell::LoadcellReader;
use super::parallel::{AcceptFt, Chunk, MAX_REJECTED_KEPT};

/// Most fields a line may have for the fast path.
pub(super) const FAST_MAX_FIELDS: usize = 32;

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
pub(crate) fn parse_fixed(field: &[u8]) -> Option<f64> {
    let (neg, digits) = match field.first()? {
        b'-' => (true, &field[1..]),
        b'+' => (false, &field[1..]),
        _ => (false, field),
    };
    let mut m: u64 = 0;
    let mut n = 0usize;
    let mut dot = None;
    for (i, &c) in digits.iter().enumerate() {
        match c {
            b'0'..=b'9' => {
                n += 1;
                if n > 19 {
                    return None;
                }
                m = m * 10 + u64::from(c - b'0');
            }
            b'.' if dot.is_none() => dot = Some(i),
            _ => return None,
        }
    }
    let k = match dot {
        None => 0,
        Some(0) => return None,
        Some(i) if i + 1 == digits.len() => return None,
        Some(i) => digits.len() - i - 1,
    };
    if n == 0 || m >= 1 << 53 || k > 22 {
        return None;
    }
    let x = m as f64 / POW10[k];
    Some(if neg { -x } else { x })
}

/// A plain whole number (digits only, at most 19), or `None`.
fn parse_whole(field: &[u8]) -> Option<u64> {
    if field.is_empty() || field.len() > 19 || !field.iter().all(u8::is_ascii_digit) {
        return None;
    }
    Some(field.iter().fold(0u64, |m, &c| m * 10 + u64::from(c - b'0')))
}

/// The columns a load-cell line is read for, for the fast path.
pub(super) struct FastColumns {
    pub(super) fields: usize,
    pub(super) t: usize,
    pub(super) seq: usize,
    pub(super) ft: [usize; 6],
    pub(super) scale: [f64; 6],
    pub(super) status: Option<usize>,
    pub(super) gauges: Option<[usize; 6]>,
}

impl FastColumns {
    pub(super) fn of(r: &LoadcellReader) -> Option<FastColumns> {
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

    /// Parse a chunk of whole lines: one pass, lines split with `memchr`,
    /// fields found by their commas and only the needed ones converted
    /// (`t_s`, `seq`, the six F/T channels; `status` and gauge volts, when
    /// present, are checked as the exact reader checks them; other columns
    /// are skipped). `None` means "let the exact reader do it": anything it
    /// would read differently or refuse.
    pub(super) fn parse_chunk(
        &self,
        bytes: &[u8],
        path: &Path,
        accept: Option<&AcceptFt<'_>>,
    ) -> Option<Chunk> {
        let mut samples = Vec::with_capacity(bytes.len() / 60);
        let (mut rejected, mut rejected_first) = (0u64, Vec::new());
        let mut warnings = Vec::new();
        let (mut first, mut last) = (None, None);
        let (mut last_t, mut last_seq) = (f64::NEG_INFINITY, None::<u64>);
        let mut starts = [0usize; FAST_MAX_FIELDS + 1];
        let mut pos = 0usize;
        let mut line = 0u64;
        while pos < bytes.len() {
            let end = pos + memchr::memchr(b'\n', &bytes[pos..])?;
            let l = &bytes[pos..end];
            line += 1;
            let mut n = 0;
            for i in memchr::memchr_iter(b',', l) {
                n += 1;
                if n >= self.fields {
                    return None;
                }
                starts[n] = i + 1;
            }
            if n + 1 != self.fields {
                return None; // a blank line, or a field count the exact reader reports
            }
            starts[n + 1] = l.len() + 1;
            let field = |k: usize| &l[starts[k]..starts[k + 1] - 1];
            let t = parse_fixed(field(self.t))?;
            let seq = parse_whole(field(self.seq))?;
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
            let mut ft = [0.0; 6];
            for i in 0..6 {
                ft[i] = parse_fixed(field(self.ft[i]))? * self.scale[i];
            }
            if let Some(c) = self.status {
                let f = field(c);
                if !f.is_empty() && u32::try_from(parse_whole(f)?).is_err() {
                    return None;
                }
            }
            if let Some(g) = self.gauges {
                for c in g {
                    parse_fixed(field(c))?;
                }
            }
            (last_t, last_seq) = (t, Some(seq));
            first.get_or_insert((line, t, seq));
            last = Some((t, seq));
            pos = end + 1;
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

#[cfg(test)]
mod tests {
    use super::*;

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
        let c = cols.parse_chunk(good.as_bytes(), p, None).unwrap();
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
            assert!(cols.parse_chunk(bad.as_bytes(), p, None).is_none(), "{bad:?}");
        }
    }
}
