//! The instrument side of the wire protocols of docs/contracts.md §2: the
//! simulator's samples become exactly the bytes a real tunnel data system,
//! DAQ bridge or ATI sensor would send. The encoders themselves are in
//! [`crate::protocol`], shared with the acquisition daemon; this file adds
//! what only an instrument does: its ADC's counts, and the damage a noisy
//! line does in transit. The servers that send them are in [`super::rig`].

/// F/T in N and N·m to counts.
pub(super) fn to_counts(ft: &[f64; 6], cpf: f64, cpt: f64) -> [i32; 6] {
    std::array::from_fn(|i| {
        let c = if i < 3 { cpf } else { cpt };
        (ft[i] * c).round().clamp(i32::MIN as f64, i32::MAX as f64) as i32
    })
}

/// Corrupt a text line in transit: one digit of the line's middle changes,
/// so a checksum no longer matches. The line ending is kept.
pub(super) fn corrupt_digit(line: &str) -> String {
    let mut b = line.as_bytes().to_vec();
    let mid = b.len() / 2;
    if let Some(i) = (mid..b.len()).chain(0..mid).find(|&i| b[i].is_ascii_digit()) {
        b[i] = b'0' + (b[i] - b'0' + 1) % 10;
    }
    String::from_utf8(b).expect("ASCII in, ASCII out")
}

/// Garble a text line that has no checksum so that it no longer parses: a
/// field becomes `#?` (a burst of line noise).
pub(super) fn garble_line(line: &str) -> String {
    let end = line.trim_end_matches(['\r', '\n']);
    let ending = &line[end.len()..];
    match end.rfind(',') {
        Some(i) => format!("{}#?{}", &end[..=i], ending),
        None => format!("#?{ending}"),
    }
}

/// Corrupt a gauge frame in transit: flip one payload bit, CRC unchanged.
pub(super) fn corrupt_frame(frame: &mut [u8]) {
    let i = 10 + (frame.len() - 12) / 2;
    frame[i] ^= 0x10;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::gauge::{FrameDecoder, FrameError, encode_frame};
    use crate::protocol::tunnel_text::{self, Digits, TunnelChannels};

    #[test]
    fn a_corrupted_frame_fails_its_crc() {
        let mut f = encode_frame(0x0102_0304, 6, &[1.0; 12]);
        corrupt_frame(&mut f);
        let mut errs = Vec::new();
        FrameDecoder::new()
            .feed(&f, &mut |_, _| panic!("a corrupted frame was accepted"), &mut |e| errs.push(e));
        assert_eq!(errs, vec![FrameError::Crc { first_seq: 0x0102_0304, samples: 2 }]);
    }

    #[test]
    fn corrupted_and_garbled_lines_fail_to_parse() {
        let c = TunnelChannels { q_psf: 1.2, q_pa: 57.456, t_f: 71.6, t_c: 22.0, rho_kgm3: 1.19, v_ms: 9.8 };
        let l = tunnel_text::encode_line(7, &c, Digits::Fixed, true, "\n");
        assert!(tunnel_text::parse_line(l.trim_end()).is_ok());
        let bad = corrupt_digit(&l);
        assert_eq!(bad.len(), l.len());
        assert!(bad.ends_with('\n'));
        let e = tunnel_text::parse_line(bad.trim_end()).unwrap_err().to_string();
        assert!(e.contains("checksum mismatch"), "{e}");
        assert_eq!(garble_line("1,2,3\r\n"), "1,2,#?\r\n");
        assert_eq!(garble_line("123\n"), "#?\n");
    }

    #[test]
    fn counts_are_rounded_and_clamped() {
        assert_eq!(
            to_counts(&[1.0, -0.5004, 0.0, 1e10, -1e10, 0.25], 1000.0, 2.0),
            [1000, -500, 0, i32::MAX, i32::MIN, 1]
        );
    }
}
