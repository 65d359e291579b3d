//! The fast path of the tunnel reader: `tunnel.csv` in large blocks,
//! well-formed lines parsed in one forward pass ([`super::fast`]'s field
//! parsers), for the reduction.
//!
//! A 1 kHz tunnel file has a tenth of the load cell's rows but more digits
//! per row; read through the csv crate it was a sixth of a CSV reduction's
//! instructions. As for the load cell, the fast path takes every
//! well-formed file (a quoted header, a BOM, `\n` or `\r\n` line ends,
//! plain or exponent notation) and declines the rest (quoted or
//! whitespace-padded data fields, `NaN`, a blank line, a field count off,
//! `t_s` backwards, `seq` not increasing, T at or below 0 K, ρ at or below
//! 0); the caller then reads the file again with the exact
//! [`TunnelReader`], which gives the same samples or the located error. So
//! the fast path changes how fast a file is read, never what is read from it.

use std::fs::File;
use std::io::Read;
use std::path::Path;

use super::fast::{
    FAST_MAX_FIELDS, after_field, header_is_one_line, long_mantissas_likely, number_prefix, skip_field,
    whole_prefix,
};
use super::stream::whole_lines_len;
use super::{ReadWarning, TunnelReader, TunnelSample};
use crate::record::RecordError;
use crate::units;

/// Bytes read per block.
const BLOCK_BYTES: usize = 4 << 20;

/// What a fast read of a `tunnel.csv` gave besides its samples: what the
/// exact reader would report.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct TunnelSummary {
    /// Rows read.
    pub rows: u64,
    /// Partial last line and gaps, in file order.
    pub warnings: Vec<ReadWarning>,
}

/// What the fast path does with a column of `tunnel.csv`.
#[derive(Clone, Copy)]
enum Role {
    Skip,
    Time,
    Seq,
    Q,
    Temp,
    Rho,
    V,
}

/// Read `path` by the fast path, handing `sink` each sample in SI with its
/// line (the header is line 1). `Ok(None)` means "declined": the caller
/// must discard what `sink` was given and read the file with
/// [`TunnelReader`]. Memory: one block and one partial line.
pub(crate) fn read_tunnel_fast(
    path: &Path,
    sink: &mut dyn FnMut(u64, &TunnelSample),
) -> Result<Option<TunnelSummary>, RecordError> {
    let r = TunnelReader::open(path)?;
    let fields = r.s.headers.len();
    if fields > FAST_MAX_FIELDS {
        return Ok(None);
    }
    let mut role = [Role::Skip; FAST_MAX_FIELDS];
    for (c, k) in [(Some(r.t), Role::Time), (r.seq, Role::Seq), (Some(r.q), Role::Q)].into_iter().chain([
        (Some(r.temp), Role::Temp),
        (Some(r.rho), Role::Rho),
        (r.v, Role::V),
    ]) {
        if let Some(c) = c {
            role[c] = k;
        }
    }
    let mut file = File::open(path).map_err(|e| RecordError::io(path, e))?;
    let whole = whole_lines_len(&mut file).map_err(|e| RecordError::io(path, e))?;
    let mut rest = file.take(whole);
    let mut lines =
        Lines { r: &r, role: &role[..fields], line: 1, last_t: f64::NEG_INFINITY, last_seq: None };
    let mut warnings = r.s.warnings.clone();
    let mut buf: Vec<u8> = Vec::with_capacity(BLOCK_BYTES);
    let mut header_done = false;
    loop {
        let kept = buf.len();
        let n = (&mut rest)
            .take((BLOCK_BYTES - kept.min(BLOCK_BYTES / 2)) as u64)
            .read_to_end(&mut buf)
            .map_err(|e| RecordError::io(path, e))?;
        if n == 0 && buf.is_empty() {
            break;
        }
        // Whole lines only (the file is cut at its last `\n`); a buffer
        // with no line end in it (a line of megabytes) is the exact
        // reader's to judge.
        let Some(end) = memchr::memrchr(b'\n', &buf).map(|i| i + 1) else { return Ok(None) };
        let mut start = 0;
        if !header_done {
            let h = memchr::memchr(b'\n', &buf).map_or(0, |i| i + 1);
            if !header_is_one_line(&buf[..h]) {
                return Ok(None);
            }
            (start, header_done) = (h, true);
        }
        if lines.parse(&buf[start..end], &mut warnings, sink).is_none() {
            return Ok(None);
        }
        buf.drain(..end);
    }
    Ok(Some(TunnelSummary { rows: lines.line - 1, warnings }))
}

/// The line-by-line state carried across blocks.
struct Lines<'a> {
    r: &'a TunnelReader,
    role: &'a [Role],
    /// The last line read (the header is line 1).
    line: u64,
    last_t: f64,
    last_seq: Option<u64>,
}

impl Lines<'_> {
    /// Parse whole lines; `None` declines. With the long path in the loop
    /// or not as the lines call for (`long_mantissas_likely`).
    fn parse(
        &mut self,
        bytes: &[u8],
        warnings: &mut Vec<ReadWarning>,
        sink: &mut dyn FnMut(u64, &TunnelSample),
    ) -> Option<()> {
        if long_mantissas_likely(bytes) {
            self.parse_with::<true>(bytes, warnings, sink)
        } else {
            self.parse_with::<false>(bytes, warnings, sink)
        }
    }

    fn parse_with<const LONG: bool>(
        &mut self,
        bytes: &[u8],
        warnings: &mut Vec<ReadWarning>,
        sink: &mut dyn FnMut(u64, &TunnelSample),
    ) -> Option<()> {
        let last_col = self.role.len().checked_sub(1)?;
        let mut p = 0usize;
        while p < bytes.len() {
            self.line += 1;
            let (mut t, mut seq, mut q, mut temp, mut rho, mut v) = (0.0, 0u64, 0.0, 0.0, 0.0, None);
            for (c, r) in self.role.iter().enumerate() {
                p = match *r {
                    Role::Seq => {
                        let (x, end) = whole_prefix(bytes, p)?;
                        seq = x;
                        end
                    }
                    Role::Skip => skip_field(bytes, p)?,
                    value => {
                        let (x, end) = number_prefix::<LONG>(bytes, p)?;
                        match value {
                            Role::Time => t = x,
                            Role::Q => q = x,
                            Role::Temp => temp = x,
                            Role::Rho => rho = x,
                            _ => v = Some(x),
                        }
                        end
                    }
                };
                p = after_field(bytes, p, c == last_col)?;
            }
            if t < self.last_t {
                return None;
            }
            self.last_t = t;
            let seq = match self.r.seq {
                Some(_) => {
                    if let Some(prev) = self.last_seq {
                        if seq <= prev {
                            return None;
                        }
                        if seq > prev + 1 {
                            warnings.push(ReadWarning::Gap {
                                path: self.r.s.path.clone(),
                                line: self.line,
                                t_s: t,
                                after_seq: prev,
                                lost: seq - prev - 1,
                            });
                        }
                    }
                    self.last_seq = Some(seq);
                    Some(seq)
                }
                None => None,
            };
            let q_pa = q * self.r.q_scale;
            let t_k = if self.r.temp_is_f { units::degf_to_k(temp) } else { units::degc_to_k(temp) };
            if t_k <= 0.0 || rho <= 0.0 {
                return None;
            }
            let v_ms = v.unwrap_or_else(|| crate::air::speed_from_q(q_pa, rho));
            sink(self.line, &TunnelSample { t_s: t, seq, q_pa, t_k, rho_kgm3: rho, v_ms });
        }
        Some(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What a read gave: each sample with its line, the rows, the warnings.
    type Read = (Vec<(u64, TunnelSample)>, u64, Vec<ReadWarning>);

    /// Every sample and warning the exact reader gives, with its line.
    fn exact(path: &Path) -> Result<Read, RecordError> {
        let mut r = TunnelReader::open(path)?;
        let mut v = Vec::new();
        while let Some(s) = r.next_sample()? {
            v.push((r.line(), s));
        }
        Ok((v, r.rows(), r.warnings().to_vec()))
    }

    fn fast(path: &Path) -> Result<Option<Read>, RecordError> {
        let mut v = Vec::new();
        Ok(read_tunnel_fast(path, &mut |line, s| v.push((line, *s)))?.map(|sum| (v, sum.rows, sum.warnings)))
    }

    #[test]
    fn the_fast_path_reads_what_the_exact_reader_reads_or_declines() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("tunnel.csv");
        // The recorder's layout, long enough for several blocks, with a gap,
        // a repeated time and a partial last line.
        let mut good = String::from("t_s,seq,q_psf,q_pa,t_f,t_c,rho_kgm3,v_ms\n");
        let mut rng = crate::rng::Rng::new(3);
        let mut seq = 0u64;
        while good.len() < 3 * BLOCK_BYTES {
            let t = seq as f64 * 1e-3;
            let q = 5.0 + rng.uniform();
            let tc = 20.0 + rng.uniform();
            good.push_str(&format!(
                "{t:.6},{seq},{:.7},{q:.4},{:.4},{tc:.4},{:.6},{:.5}\n",
                q / 47.88,
                tc * 1.8 + 32.0,
                1.2 + 0.01 * rng.uniform(),
                (2.0 * q / 1.2f64).sqrt()
            ));
            seq += if seq == 777 { 5 } else { 1 };
        }
        good.push_str("99.0,");
        std::fs::write(&p, &good).unwrap();
        let want = exact(&p).unwrap();
        assert_eq!(fast(&p).unwrap().as_ref(), Some(&want));
        assert!(want.1 > 100_000 && want.2.len() == 2, "{:?}", want.2);

        // Without `seq` and `v_ms` (a LabVIEW import), in °C and Pa.
        std::fs::write(&p, "t_s,q_pa,t_c,rho_kgm3\n0,1.0,20,1.2\n0.001,2.5,20.5,1.19\n").unwrap();
        let want = exact(&p).unwrap();
        assert_eq!(fast(&p).unwrap(), Some(want));

        // Well-formed variants it reads: a BOM and a quoted header, CR LF,
        // exponents, 17 significant digits.
        std::fs::write(
            &p,
            "\u{feff}\"t_s\",\"seq\",\"q_pa\",\"t_c\",\"rho_kgm3\"\r\n0,0,1e1,2,1.2\r\n1.5e-3,+1,12.345678901234567,20,1.1999999999999999\r\n",
        )
        .unwrap();
        let want = exact(&p).unwrap();
        assert_eq!(want.0.len(), 2);
        assert_eq!(fast(&p).unwrap(), Some(want));

        // What it declines: the exact reader then gives the samples or the error.
        let head = "t_s,seq,q_pa,t_c,rho_kgm3\n";
        for body in [
            "0,0,1, 2,1.2\n",               // whitespace
            "0,0,NaN,2,1.2\n",              // not a number
            "0,0,1,2,1.2\r0,1,1,2,1.2\n",   // a lone CR
            "0,0,1,2,1.2\n\n",              // blank line
            "0,0,1,2\n",                    // a field missing
            "0,0,1,2,1.2,3\n",              // a field too many
            "0.1,0,1,2,1.2\n0,1,1,2,1.2\n", // t_s backwards
            "0,1,1,2,1.2\n0.1,1,1,2,1.2\n", // seq repeated
            "0,0,1,-300,1.2\n",             // below 0 K
            "0,0,1,2,0\n",                  // no density
            "0,0,\"1\",2,1.2\n",            // quoted
        ] {
            std::fs::write(&p, format!("{head}{body}")).unwrap();
            assert_eq!(fast(&p).unwrap(), None, "{body:?}");
        }
        // A header the exact reader refuses is refused the same way.
        std::fs::write(&p, "t_s,q_pa,t_c\n0,1,2\n").unwrap();
        assert_eq!(fast(&p).unwrap_err().to_string(), TunnelReader::open(&p).err().unwrap().to_string());
    }
}
