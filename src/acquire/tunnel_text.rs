//! The tunnel's text stream (docs/contracts.md §2.4).
//!
//! One line per sample (the thesis's tunnel channels at 1 kHz):
//! `seq,q_psf,q_pa,t_f,t_c,rho_kgm3,v_ms`, optionally followed by `*HH`, two
//! hex digits that must equal the XOR of every byte before the `*`. A line
//! that does not parse or whose checksum does not match is counted and
//! dropped (its sequence number then shows as a gap). q and T are given in
//! both unit sets; the SI ones (`q_pa`, `t_c`) are used.

use super::lines::{fields, float, shorten};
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
pub fn parse_line(line: &str) -> Result<TunnelLine, String> {
    let body = match line.rfind('*') {
        Some(star) => {
            let (body, tail) = (&line[..star], line[star + 1..].trim_end());
            let want = (tail.len() == 2)
                .then(|| u8::from_str_radix(tail, 16).ok())
                .flatten()
                .ok_or_else(|| format!("checksum `*{}` is not two hex digits", shorten(tail)))?;
            let got = xor_checksum(body.as_bytes());
            if got != want {
                return Err(format!("checksum mismatch: line says {want:02X}, bytes give {got:02X}"));
            }
            body
        }
        None => line,
    };
    let mut f = fields(body);
    let s = f.next().unwrap_or("");
    let seq =
        s.parse::<u64>().map_err(|_| format!("field `seq` is `{}`, expected a sample number", shorten(s)))?;
    let _q_psf = float(f.next(), "q_psf")?;
    let q_pa = float(f.next(), "q_pa")?;
    let _t_f = float(f.next(), "t_f")?;
    let t_c = float(f.next(), "t_c")?;
    let rho_kgm3 = float(f.next(), "rho_kgm3")?;
    let v_ms = float(f.next(), "v_ms")?;
    if let Some(extra) = f.next() {
        return Err(format!("unexpected field `{}` after v_ms (expected 7 fields)", shorten(extra)));
    }
    let t_k = units::degc_to_k(t_c);
    if t_k <= 0.0 {
        return Err(format!("field `t_c` is {t_c}, below absolute zero"));
    }
    if rho_kgm3 <= 0.0 {
        return Err(format!("field `rho_kgm3` is {rho_kgm3}, expected a positive density"));
    }
    Ok(TunnelLine { seq, q_pa, t_k, rho_kgm3, v_ms })
}

/// Format a sample as the tunnel does, with its checksum (for peers and tests).
pub fn format_line(t: &TunnelLine) -> String {
    let t_c = units::k_to_degc(t.t_k);
    let body = format!(
        "{},{},{},{},{},{},{}",
        t.seq,
        units::pa_to_psf(t.q_pa),
        t.q_pa,
        units::degc_to_degf(t_c),
        t_c,
        t.rho_kgm3,
        t.v_ms
    );
    format!("{body}*{:02X}\r\n", xor_checksum(body.as_bytes()))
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
            let e = parse_line(line).unwrap_err();
            assert!(e.contains(want), "{line}: {e}");
        }
    }
}
