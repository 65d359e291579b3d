//! The tunnel's text stream (docs/contracts.md §2.4).
//!
//! One line per sample (the thesis's tunnel channels at 1 kHz):
//! `seq,q_psf,q_pa,t_f,t_c,rho_kgm3,v_ms`, optionally followed by `*HH`, two
//! hex digits that must equal the XOR of every byte before the `*`. A line
//! that does not parse or whose checksum does not match is counted and
//! dropped (its sequence number then shows as a gap). q and T are given in
//! both unit sets; the SI ones (`q_pa`, `t_c`) are used.
//!
//! Why here: the acquisition daemon parses these lines with [`parse_line`];
//! the simulator and the test peers write them with [`encode_line`], one
//! checksum rule for both.

use super::lines::{LineError, fields, float, shorten};
use crate::units;

/// One tunnel sample as sent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TunnelLine {
    /// Device sample number.
    pub seq: u64,
    /// Dynamic pressure, Pa.
    pub q_pa: f64,
    /// Static temperature, K.
    pub t_k: f64,
    /// Density, kg/m³.
    pub rho_kgm3: f64,
    /// Free-stream speed, m/s.
    pub v_ms: f64,
}

/// The XOR of all bytes of `s`.
pub fn xor_checksum(s: &[u8]) -> u8 {
    s.iter().fold(0, |a, b| a ^ b)
}

/// Parse one line (without its line end).
pub fn parse_line(line: &str) -> Result<TunnelLine, LineError> {
    let body = match line.rfind('*') {
        Some(star) => {
            let (body, tail) = (&line[..star], line[star + 1..].trim_end());
            let want = (tail.len() == 2)
                .then(|| u8::from_str_radix(tail, 16).ok())
                .flatten()
                .ok_or_else(|| LineError::ChecksumFormat(shorten(tail)))?;
            let got = xor_checksum(body.as_bytes());
            if got != want {
                return Err(LineError::ChecksumMismatch { line: want, bytes: got });
            }
            body
        }
        None => line,
    };
    let mut f = fields(body);
    let s = f.next().unwrap_or("");
    let seq = s.parse::<u64>().map_err(|_| LineError::Bad {
        field: "seq".into(),
        value: shorten(s),
        expected: "a sample number",
    })?;
    let _q_psf = float(f.next(), "q_psf")?;
    let q_pa = float(f.next(), "q_pa")?;
    let _t_f = float(f.next(), "t_f")?;
    let t_c = float(f.next(), "t_c")?;
    let rho_kgm3 = float(f.next(), "rho_kgm3")?;
    let v_ms = float(f.next(), "v_ms")?;
    if let Some(extra) = f.next() {
        return Err(LineError::Extra { value: shorten(extra), after: "v_ms", expected: "7" });
    }
    let t_k = units::degc_to_k(t_c);
    if t_k <= 0.0 {
        return Err(LineError::OutOfRange { field: "t_c", value: t_c, why: "below absolute zero" });
    }
    if rho_kgm3 <= 0.0 {
        return Err(LineError::OutOfRange {
            field: "rho_kgm3",
            value: rho_kgm3,
            why: "expected a positive density",
        });
    }
    Ok(TunnelLine { seq, q_pa, t_k, rho_kgm3, v_ms })
}

/// The six channels of a line, in the units the line gives them
/// (thesis §3.1.8: the tunnel reports q and T in both unit sets).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TunnelChannels {
    /// Dynamic pressure, psf.
    pub q_psf: f64,
    /// Dynamic pressure, Pa.
    pub q_pa: f64,
    /// Static temperature, °F.
    pub t_f: f64,
    /// Static temperature, °C.
    pub t_c: f64,
    /// Density, kg/m³.
    pub rho_kgm3: f64,
    /// Free-stream speed, m/s.
    pub v_ms: f64,
}

impl TunnelChannels {
    /// The channels of a sample: psf and °F derived from its SI values.
    pub fn from_sample(t: &TunnelLine) -> TunnelChannels {
        let t_c = units::k_to_degc(t.t_k);
        TunnelChannels {
            q_psf: units::pa_to_psf(t.q_pa),
            q_pa: t.q_pa,
            t_f: units::degc_to_degf(t_c),
            t_c,
            rho_kgm3: t.rho_kgm3,
            v_ms: t.v_ms,
        }
    }
}

/// How a sender writes its numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Digits {
    /// As the tunnel's data system prints them: q_psf and ρ with 5
    /// decimals, q_pa, T_F and T_C with 3, v with 4.
    Fixed,
    /// The shortest text that reads back as the same number (test peers
    /// that compare what was recorded with what was sent).
    Exact,
}

/// One line, `seq,q_psf,q_pa,t_f,t_c,rho_kgm3,v_ms`, with the `*HH` checksum
/// if `checksum`, ended by `ending` (`"\n"` or `"\r\n"`, both accepted).
pub fn encode_line(seq: u64, c: &TunnelChannels, digits: Digits, checksum: bool, ending: &str) -> String {
    let body = match digits {
        Digits::Fixed => format!(
            "{seq},{:.5},{:.3},{:.3},{:.3},{:.5},{:.4}",
            c.q_psf, c.q_pa, c.t_f, c.t_c, c.rho_kgm3, c.v_ms
        ),
        Digits::Exact => {
            format!("{seq},{},{},{},{},{},{}", c.q_psf, c.q_pa, c.t_f, c.t_c, c.rho_kgm3, c.v_ms)
        }
    };
    if checksum {
        format!("{body}*{:02X}{ending}", xor_checksum(body.as_bytes()))
    } else {
        format!("{body}{ending}")
    }
}

/// Format a sample exactly, with its checksum and CR LF (for peers and tests).
pub fn format_line(t: &TunnelLine) -> String {
    encode_line(t.seq, &TunnelChannels::from_sample(t), Digits::Exact, true, "\r\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_with_and_without_checksum() {
        let r = parse_line("7,2.0,95.76,68.0,20.0,1.2,12.6").unwrap();
        assert_eq!(r.seq, 7);
        assert_eq!(r.q_pa, 95.76);
        assert!((r.t_k - 293.15).abs() < 1e-12);
        // Checksum computed by hand: XOR of the bytes of "1,0,0,32,0,1,0".
        let body = "1,0,0,32,0,1,0";
        let x = body.bytes().fold(0u8, |a, b| a ^ b);
        // Six commas cancel, four zeros cancel: '1' ^ '3' ^ '2' ^ '1' = 0x33 ^ 0x32 = 0x01.
        assert_eq!(x, 0x01);
        assert_eq!(xor_checksum(body.as_bytes()), 0x01);
        assert!(parse_line(&format!("{body}*{x:02X}")).is_ok());
        assert!(parse_line(&format!("{body}*{x:02x}")).is_ok());
        let line = format_line(&r);
        assert_eq!(parse_line(line.trim_end()).unwrap().seq, 7);
    }

    #[test]
    fn lines_are_written_as_the_tunnel_writes_them() {
        let c = TunnelChannels { q_psf: 1.2, q_pa: 57.456, t_f: 71.6, t_c: 22.0, rho_kgm3: 1.19, v_ms: 9.8 };
        let body = "7,1.20000,57.456,71.600,22.000,1.19000,9.8000";
        assert_eq!(encode_line(7, &c, Digits::Fixed, false, "\n"), format!("{body}\n"));
        // The checksum by hand: the XOR of the body's bytes.
        let x = body.bytes().fold(0u8, |a, b| a ^ b);
        assert_eq!(encode_line(7, &c, Digits::Fixed, true, "\n"), format!("{body}*{x:02X}\n"));
        assert_eq!(encode_line(1, &c, Digits::Exact, false, "\r\n"), "1,1.2,57.456,71.6,22,1.19,9.8\r\n");
        let t = TunnelLine { seq: 5, q_pa: 95.76, t_k: 293.15, rho_kgm3: 1.2, v_ms: 12.6 };
        let back = parse_line(format_line(&t).trim_end()).unwrap();
        assert_eq!((back.seq, back.q_pa, back.rho_kgm3, back.v_ms), (5, 95.76, 1.2, 12.6));
        assert!((back.t_k - 293.15).abs() < 1e-9);
    }

    #[test]
    fn bad_lines_are_refused_with_the_reason() {
        let good = format_line(&TunnelLine { seq: 3, q_pa: 100.0, t_k: 295.0, rho_kgm3: 1.18, v_ms: 13.0 });
        let good = good.trim_end();
        let star = good.rfind('*').unwrap();
        let wrong =
            format!("{}*{:02X}", &good[..star], u8::from_str_radix(&good[star + 1..], 16).unwrap() ^ 1);
        let flipped = good.replacen("100", "101", 1);
        for (line, want) in [
            (wrong.as_str(), "checksum mismatch"),
            (flipped.as_str(), "checksum mismatch"),
            ("1,0,0,0,0,1,0*G1", "not two hex digits"),
            ("1,0,0,0,0,1,0*", "not two hex digits"),
            ("x,0,0,0,0,1,0", "`seq` is `x`"),
            ("1,0,0,0,0,1", "`v_ms` is missing"),
            ("1,0,abc,0,0,1,0", "`q_pa` is `abc`"),
            ("1,0,0,0,0,-1,0", "positive density"),
            ("1,0,0,0,-300,1,0", "absolute zero"),
            ("1,0,0,0,0,1,0,5", "unexpected field"),
        ] {
            let e = parse_line(line).unwrap_err().to_string();
            assert!(e.contains(want), "{line}: {e}");
        }
    }
}
