//! The instrument side of the wire protocols of docs/contracts.md §2: encoders that
//! turn simulated samples into exactly the bytes a real tunnel data system,
//! DAQ bridge or ATI sensor would send. The servers that send them are in
//! [`super::rig`].

use super::tunnel::TunnelChannels;

/// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection), docs/contracts.md §2.3.
pub const GAUGE_CRC: crc::Crc<u16> = crc::Crc::<u16>::new(&crc::CRC_16_IBM_3740);
/// Sync bytes that open a gauge frame.
pub const FRAME_SYNC: [u8; 2] = [0xA5, 0x5A];
/// Gauge frame format version.
pub const FRAME_VERSION: u8 = 1;
/// Net F/T RDT header word.
pub const RDT_HEADER: u16 = 0x1234;
/// Net F/T RDT commands (docs/contracts.md §2.1).
pub const RDT_STOP: u16 = 0x0000;
pub const RDT_REALTIME: u16 = 0x0002;
pub const RDT_BUFFERED: u16 = 0x0003;
pub const RDT_BIAS: u16 = 0x0042;
/// Size of one RDT record, bytes.
pub const RDT_RECORD_LEN: usize = 36;

/// XOR of every byte, the `*HH` checksum of a tunnel line (docs/contracts.md §2.4).
pub fn xor_checksum(bytes: &[u8]) -> u8 {
    bytes.iter().fold(0, |a, b| a ^ b)
}

/// One tunnel-text line, `seq,q_psf,q_pa,t_f,t_c,rho_kgm3,v_ms[*HH]\n`.
pub fn tunnel_text_line(seq: u64, c: &TunnelChannels, checksum: bool) -> String {
    let body = format!(
        "{seq},{:.5},{:.3},{:.3},{:.3},{:.5},{:.4}",
        c.q_psf, c.q_pa, c.t_f, c.t_c, c.rho_kgm3, c.v_ms
    );
    if checksum {
        let x = xor_checksum(body.as_bytes());
        format!("{body}*{x:02X}\n")
    } else {
        format!("{body}\n")
    }
}

/// Append `v` with six decimals (integer arithmetic: the gauge-text stream
/// formats 60 000 numbers per device second, and this is several times faster
/// than `{:.6}`). Same digits as `{:.6}` for |v| < 9·10¹², away from ties.
fn push_fixed6(s: &mut String, v: f64) {
    use std::fmt::Write;
    let micro = (v * 1e6).round() as i64;
    let sign = if micro < 0 { "-" } else { "" };
    let m = micro.unsigned_abs();
    let _ = write!(s, "{sign}{}.{:06}", m / 1_000_000, m % 1_000_000);
}

/// One gauge-text line, `seq,g0,…,g5[,thermistor]\n` in volts (docs/contracts.md §2.3).
pub fn gauge_text_line(seq: u64, g: &[f64; 6], thermistor_v: Option<f64>) -> String {
    let mut s = String::with_capacity(80);
    s.push_str(&seq.to_string());
    for &v in g.iter().chain(thermistor_v.as_ref()) {
        s.push(',');
        push_fixed6(&mut s, v);
    }
    s.push('\n');
    s
}

/// One binary gauge frame (docs/contracts.md §2.3): sync, version, channels, first
/// seq, count, f32 volts sample after sample, CRC over bytes 2..9+4cn. All
/// little-endian. `volts.len()` must be a multiple of `channels`.
pub fn gauge_frame(first_seq: u32, channels: u8, volts: &[f32]) -> Vec<u8> {
    let c = channels as usize;
    assert!(c > 0 && volts.len().is_multiple_of(c), "whole samples only");
    let n = (volts.len() / c) as u16;
    let mut out = Vec::with_capacity(12 + 4 * volts.len());
    out.extend_from_slice(&FRAME_SYNC);
    out.push(FRAME_VERSION);
    out.push(channels);
    out.extend_from_slice(&first_seq.to_le_bytes());
    out.extend_from_slice(&n.to_le_bytes());
    for v in volts {
        out.extend_from_slice(&v.to_le_bytes());
    }
    let crc = GAUGE_CRC.checksum(&out[2..]);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

/// One Net F/T RDT record, 36 bytes big-endian (docs/contracts.md §2.1).
pub fn rdt_record(
    rdt_sequence: u32,
    ft_sequence: u32,
    status: u32,
    counts: &[i32; 6],
) -> [u8; RDT_RECORD_LEN] {
    let mut out = [0u8; RDT_RECORD_LEN];
    out[0..4].copy_from_slice(&rdt_sequence.to_be_bytes());
    out[4..8].copy_from_slice(&ft_sequence.to_be_bytes());
    out[8..12].copy_from_slice(&status.to_be_bytes());
    for (i, c) in counts.iter().enumerate() {
        out[12 + 4 * i..16 + 4 * i].copy_from_slice(&c.to_be_bytes());
    }
    out
}

/// An 8-byte RDT request: header, command, sample count.
pub fn rdt_request(command: u16, sample_count: u32) -> [u8; 8] {
    let mut out = [0u8; 8];
    out[0..2].copy_from_slice(&RDT_HEADER.to_be_bytes());
    out[2..4].copy_from_slice(&command.to_be_bytes());
    out[4..8].copy_from_slice(&sample_count.to_be_bytes());
    out
}

/// Parse an RDT request: `(command, sample_count)`, or `None` if it is not one.
pub fn parse_rdt_request(b: &[u8]) -> Option<(u16, u32)> {
    if b.len() != 8 || u16::from_be_bytes([b[0], b[1]]) != RDT_HEADER {
        return None;
    }
    Some((u16::from_be_bytes([b[2], b[3]]), u32::from_be_bytes([b[4], b[5], b[6], b[7]])))
}

/// The 24-byte READCALINFO reply (docs/contracts.md §2.1): header, force and torque
/// unit codes, counts per force and per torque, six scale words.
pub fn calinfo_reply(force_unit: u8, torque_unit: u8, cpf: u32, cpt: u32) -> [u8; 24] {
    let mut out = [0u8; 24];
    out[0..2].copy_from_slice(&RDT_HEADER.to_be_bytes());
    out[2] = force_unit;
    out[3] = torque_unit;
    out[4..8].copy_from_slice(&cpf.to_be_bytes());
    out[8..12].copy_from_slice(&cpt.to_be_bytes());
    for i in 0..6 {
        out[12 + 2 * i..14 + 2 * i].copy_from_slice(&1u16.to_be_bytes());
    }
    out
}

/// One line of the F/T controller's `QS` stream, `status, Fx, …, Tz` in counts, CR LF.
pub fn ati_ascii_line(status: u32, counts: &[i32; 6]) -> String {
    format!(
        "{status}, {}, {}, {}, {}, {}, {}\r\n",
        counts[0], counts[1], counts[2], counts[3], counts[4], counts[5]
    )
}

/// F/T in N and N·m to counts.
pub fn to_counts(ft: &[f64; 6], cpf: f64, cpt: f64) -> [i32; 6] {
    std::array::from_fn(|i| {
        let c = if i < 3 { cpf } else { cpt };
        (ft[i] * c).round().clamp(i32::MIN as f64, i32::MAX as f64) as i32
    })
}

/// Corrupt a text line in transit: one digit of the line's middle changes,
/// so a checksum no longer matches. The line ending is kept.
pub fn corrupt_digit(line: &str) -> String {
    let mut b = line.as_bytes().to_vec();
    let mid = b.len() / 2;
    if let Some(i) = (mid..b.len()).chain(0..mid).find(|&i| b[i].is_ascii_digit()) {
        b[i] = b'0' + (b[i] - b'0' + 1) % 10;
    }
    String::from_utf8(b).expect("ASCII in, ASCII out")
}

/// Garble a text line that has no checksum so that it no longer parses: a
/// field becomes `#?` (a burst of line noise).
pub fn garble_line(line: &str) -> String {
    let end = line.trim_end_matches(['\r', '\n']);
    let ending = &line[end.len()..];
    match end.rfind(',') {
        Some(i) => format!("{}#?{}", &end[..=i], ending),
        None => format!("#?{ending}"),
    }
}

/// Corrupt a gauge frame in transit: flip one payload bit, CRC unchanged.
pub fn corrupt_frame(frame: &mut [u8]) {
    let i = 10 + (frame.len() - 12) / 2;
    frame[i] ^= 0x10;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_is_ccitt_false() {
        // The catalogue check value of CRC-16/CCITT-FALSE.
        assert_eq!(GAUGE_CRC.checksum(b"123456789"), 0x29B1);
    }

    #[test]
    fn frame_layout() {
        let f = gauge_frame(0x0102_0304, 6, &[1.0; 12]);
        assert_eq!(f.len(), 10 + 4 * 12 + 2);
        assert_eq!(&f[..4], &[0xA5, 0x5A, 1, 6]);
        assert_eq!(&f[4..8], &[4, 3, 2, 1]);
        assert_eq!(&f[8..10], &[2, 0]);
        assert_eq!(&f[10..14], &1.0f32.to_le_bytes());
        let crc = u16::from_le_bytes([f[58], f[59]]);
        assert_eq!(crc, GAUGE_CRC.checksum(&f[2..58]));
        let mut g = f.clone();
        corrupt_frame(&mut g);
        assert_ne!(u16::from_le_bytes([g[58], g[59]]), GAUGE_CRC.checksum(&g[2..58]));
    }

    #[test]
    fn text_lines_and_corruption() {
        let c = TunnelChannels { q_psf: 1.2, q_pa: 57.456, t_f: 71.6, t_c: 22.0, rho_kgm3: 1.19, v_ms: 9.8 };
        let l = tunnel_text_line(7, &c, true);
        assert!(l.starts_with("7,1.20000,57.456,71.600,22.000,1.19000,9.8000*"), "{l}");
        let (body, hh) = l.trim_end().split_once('*').unwrap();
        assert_eq!(u8::from_str_radix(hh, 16).unwrap(), xor_checksum(body.as_bytes()));
        let bad = corrupt_digit(&l);
        let (b2, h2) = bad.trim_end().split_once('*').unwrap();
        assert_eq!(h2, hh);
        assert_ne!(u8::from_str_radix(h2, 16).unwrap(), xor_checksum(b2.as_bytes()));
        assert_eq!(garble_line("1,2,3\r\n"), "1,2,#?\r\n");
        assert_eq!(ati_ascii_line(0, &[1, -2, 3, 4, 5, 6]), "0, 1, -2, 3, 4, 5, 6\r\n");
        assert_eq!(
            gauge_text_line(3, &[0.5; 6], None),
            "3,0.500000,0.500000,0.500000,0.500000,0.500000,0.500000\n"
        );
    }

    #[test]
    fn rdt_encoding() {
        let r = rdt_record(1, 2, 0, &[-1, 2, 3, 4, 5, 6]);
        assert_eq!(&r[0..12], &[0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 0]);
        assert_eq!(&r[12..16], &[0xFF; 4]);
        assert_eq!(parse_rdt_request(&rdt_request(RDT_BUFFERED, 10)), Some((RDT_BUFFERED, 10)));
        assert_eq!(parse_rdt_request(&[0; 8]), None);
        assert_eq!(parse_rdt_request(&[0x12, 0x34]), None);
        let c = calinfo_reply(2, 3, 1_000_000, 1_000_000);
        assert_eq!(&c[0..4], &[0x12, 0x34, 2, 3]);
    }
}
