//! Raw strain-gauge volts from a DAQ bridge (docs/contracts.md §2.3).
//!
//! Two encodings of the same thing, six gauge voltages per sample (and
//! optionally a seventh, the thermistor):
//!
//! - `gauge-text`: one line per sample, `seq,g0,g1,g2,g3,g4,g5[,thermistor]`;
//! - `gauge-frames`: binary frames of many samples, little-endian:
//!   sync `A5 5A`, version 1, channels c (6 or 7), `u32` first sequence
//!   number, `u16` sample count n, `4·c·n` bytes of `f32` volts, and a
//!   CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF; the `crc` crate's
//!   `CRC_16_IBM_3740`) over bytes 2 … 9+4cn.
//!
//! The frame decoder is a resynchronising state machine: a bad CRC or an
//! impossible header is counted, and the search for the next sync starts
//! one byte after the bad one, so one corrupted frame costs that frame only.
//! Calibration (gauge volts → F/T) happens later, in the stream pipeline.
//!
//! Why here: the acquisition daemon decodes these streams and the simulator
//! (`sim::rig`) encodes them with [`encode_frame`] and [`format_text_line`];
//! one CRC, one sync and one header layout serve both.

use crc::{CRC_16_IBM_3740, Crc, Table};

use super::lines::{LineError, fields, float, shorten};

/// The frame sync bytes.
pub const SYNC: [u8; 2] = [0xA5, 0x5A];
/// The frame version this decoder speaks.
pub const VERSION: u8 = 1;
/// Header bytes before the samples.
pub const HEADER: usize = 10;
/// The most samples a frame may carry (larger is taken as corruption).
pub const MAX_SAMPLES: usize = 8192;

/// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no xor-out).
pub static CRC16: Crc<u16, Table<16>> = Crc::<u16, Table<16>>::new(&CRC_16_IBM_3740);

/// One sample of gauge volts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaugeReading {
    /// Device sequence number (unwrapped for frames).
    pub seq: u64,
    /// Gauge volts g0..g5.
    pub gauges_v: [f64; 6],
    /// Thermistor volts, when the bridge sends a seventh channel.
    pub thermistor_v: Option<f64>,
}

/// Parse one `gauge-text` line.
pub fn parse_text(line: &str) -> Result<GaugeReading, LineError> {
    let mut f = fields(line);
    let seq_s = f.next().unwrap_or("");
    let seq = seq_s.parse::<u64>().map_err(|_| LineError::Bad {
        field: "seq".into(),
        value: shorten(seq_s),
        expected: "a sample number",
    })?;
    let mut g = [0.0; 6];
    for (i, v) in g.iter_mut().enumerate() {
        *v = float(f.next(), &format!("g{i}"))?;
    }
    let thermistor_v = match f.next() {
        None => None,
        Some(t) => Some(float(Some(t), "thermistor")?),
    };
    if let Some(extra) = f.next() {
        return Err(LineError::Extra {
            value: shorten(extra),
            after: "the thermistor",
            expected: "at most 8",
        });
    }
    Ok(GaugeReading { seq, gauges_v: g, thermistor_v })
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

/// One `gauge-text` line, `seq,g0,…,g5[,thermistor]\n`, volts with six
/// decimals, as a DAQ bridge sends it.
pub fn format_text_line(seq: u64, gauges_v: &[f64; 6], thermistor_v: Option<f64>) -> String {
    let mut s = String::with_capacity(80);
    s.push_str(&seq.to_string());
    for &v in gauges_v.iter().chain(thermistor_v.as_ref()) {
        s.push(',');
        push_fixed6(&mut s, v);
    }
    s.push('\n');
    s
}

/// Encode samples (each `c` volts, c = 6 or 7) as one frame, as a DAQ
/// bridge sends it (the simulator, test peers).
pub fn encode_frame(first_seq: u32, channels: u8, volts: &[f32]) -> Vec<u8> {
    let c = channels as usize;
    assert!(c == 6 || c == 7, "a frame carries 6 or 7 channels");
    assert!(volts.len().is_multiple_of(c) && volts.len() / c <= MAX_SAMPLES);
    let n = volts.len() / c;
    let mut out = Vec::with_capacity(HEADER + 4 * volts.len() + 2);
    out.extend_from_slice(&SYNC);
    out.push(VERSION);
    out.push(channels);
    out.extend_from_slice(&first_seq.to_le_bytes());
    out.extend_from_slice(&(n as u16).to_le_bytes());
    for v in volts {
        out.extend_from_slice(&v.to_le_bytes());
    }
    let crc = CRC16.checksum(&out[2..]);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

/// What went wrong with a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameError {
    /// The CRC did not match; the frame was dropped.
    Crc {
        /// The sequence number the header claimed (not trustworthy).
        first_seq: u32,
        /// Samples the header claimed.
        samples: u16,
    },
    /// A sync was found but the header is impossible (version, channels, count).
    BadHeader,
}

/// Counts kept by the decoder.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FrameStats {
    /// Good frames.
    pub frames: u64,
    /// Frames dropped for a bad CRC.
    pub crc_errors: u64,
    /// Syncs with an impossible header.
    pub bad_headers: u64,
    /// Bytes skipped while looking for a sync.
    pub skipped_bytes: u64,
}

/// Streaming decoder of `gauge-frames`.
#[derive(Debug, Default)]
pub struct FrameDecoder {
    buf: Vec<u8>,
    start: usize,
    /// Counters.
    pub stats: FrameStats,
}

impl FrameDecoder {
    /// An empty decoder.
    pub fn new() -> FrameDecoder {
        FrameDecoder { buf: Vec::with_capacity(1 << 16), start: 0, stats: FrameStats::default() }
    }

    /// Forget buffered bytes (after a reconnect).
    pub fn reset(&mut self) {
        self.buf.clear();
        self.start = 0;
    }

    /// Feed bytes; every good frame's samples go to `sample(first_seq + i,
    /// volts)` (volts: c values), every bad one to `error`.
    pub fn feed(
        &mut self,
        bytes: &[u8],
        sample: &mut impl FnMut(u32, &[f32]),
        error: &mut impl FnMut(FrameError),
    ) {
        // Work on the unconsumed buffer plus the new bytes.
        if self.start > 0 && self.start == self.buf.len() {
            self.buf.clear();
            self.start = 0;
        }
        let from_buf = self.start < self.buf.len();
        if from_buf {
            self.buf.extend_from_slice(bytes);
            let data = std::mem::take(&mut self.buf);
            let used = self.decode(&data[self.start..], sample, error);
            self.buf = data;
            self.start += used;
            if self.start > (1 << 16) {
                self.buf.drain(..self.start);
                self.start = 0;
            }
        } else {
            // Fast path: decode straight from the caller's bytes.
            let used = self.decode(bytes, sample, error);
            self.buf.clear();
            self.start = 0;
            self.buf.extend_from_slice(&bytes[used..]);
        }
    }

    /// Decode as many frames as `data` holds; returns the bytes consumed.
    fn decode(
        &mut self,
        data: &[u8],
        sample: &mut impl FnMut(u32, &[f32]),
        error: &mut impl FnMut(FrameError),
    ) -> usize {
        let mut pos = 0;
        let mut vals = [0f32; 7];
        loop {
            // Find a sync.
            let Some(i) = find_sync(&data[pos..]) else {
                // Keep a trailing A5 that may start a sync.
                let keep = usize::from(data.last() == Some(&SYNC[0]) && data.len() > pos);
                self.stats.skipped_bytes += (data.len() - pos - keep) as u64;
                return data.len() - keep;
            };
            self.stats.skipped_bytes += i as u64;
            pos += i;
            let d = &data[pos..];
            if d.len() < HEADER {
                return pos;
            }
            let c = d[3] as usize;
            let n = u16::from_le_bytes([d[8], d[9]]) as usize;
            if d[2] != VERSION || !(c == 6 || c == 7) || n == 0 || n > MAX_SAMPLES {
                self.stats.bad_headers += 1;
                error(FrameError::BadHeader);
                pos += 1;
                continue;
            }
            let len = HEADER + 4 * c * n + 2;
            if d.len() < len {
                return pos;
            }
            let first_seq = u32::from_le_bytes([d[4], d[5], d[6], d[7]]);
            let want = u16::from_le_bytes([d[len - 2], d[len - 1]]);
            if CRC16.checksum(&d[2..len - 2]) != want {
                self.stats.crc_errors += 1;
                error(FrameError::Crc { first_seq, samples: n as u16 });
                pos += 1;
                continue;
            }
            self.stats.frames += 1;
            let body = &d[HEADER..len - 2];
            for (k, s) in body.chunks_exact(4 * c).enumerate() {
                for (j, b) in s.chunks_exact(4).enumerate() {
                    vals[j] = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
                }
                sample(first_seq.wrapping_add(k as u32), &vals[..c]);
            }
            pos += len;
        }
    }
}

fn find_sync(d: &[u8]) -> Option<usize> {
    let mut from = 0;
    while let Some(i) = memchr::memchr(SYNC[0], &d[from..]) {
        let at = from + i;
        if at + 1 >= d.len() {
            return None;
        }
        if d[at + 1] == SYNC[1] {
            return Some(at);
        }
        from = at + 1;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_is_ccitt_false() {
        // The catalogue check value of CRC-16/CCITT-FALSE.
        assert_eq!(CRC16.checksum(b"123456789"), 0x29B1);
    }

    #[test]
    fn decodes_a_hand_built_frame() {
        // Built byte by byte from the table in docs/contracts.md §2.3.
        let mut f = vec![0xA5, 0x5A, 1, 6, 0x10, 0x00, 0x00, 0x00, 0x02, 0x00];
        for k in 0..12 {
            f.extend_from_slice(&(k as f32 * 0.5).to_le_bytes());
        }
        let crc = CRC16.checksum(&f[2..]);
        f.extend_from_slice(&crc.to_le_bytes());
        assert_eq!(f, encode_frame(16, 6, &(0..12).map(|k| k as f32 * 0.5).collect::<Vec<_>>()));
        let mut d = FrameDecoder::new();
        let mut got = Vec::new();
        d.feed(&f, &mut |s, v| got.push((s, v.to_vec())), &mut |e| panic!("{e:?}"));
        assert_eq!(got.len(), 2);
        assert_eq!(got[0], (16, vec![0.0, 0.5, 1.0, 1.5, 2.0, 2.5]));
        assert_eq!(got[1].0, 17);
    }

    fn frames(n: usize) -> (Vec<u8>, Vec<(u32, Vec<f32>)>) {
        let mut bytes = Vec::new();
        let mut want = Vec::new();
        for k in 0..n {
            let c = if k % 3 == 0 { 7 } else { 6 };
            let v: Vec<f32> = (0..c * 4).map(|i| (k * 100 + i) as f32 * 0.001).collect();
            bytes.extend(encode_frame(1000 + 4 * k as u32, c as u8, &v));
            for s in 0..4 {
                want.push((1000 + (4 * k + s) as u32, v[s * c..(s + 1) * c].to_vec()));
            }
        }
        (bytes, want)
    }

    #[test]
    fn any_chunking_gives_the_same_samples() {
        let (bytes, want) = frames(20);
        for chunk in [1, 2, 3, 7, 10, 64, 1000, bytes.len()] {
            let mut d = FrameDecoder::new();
            let mut got = Vec::new();
            for c in bytes.chunks(chunk) {
                d.feed(c, &mut |s, v| got.push((s, v.to_vec())), &mut |e| panic!("{e:?}"));
            }
            assert_eq!(got, want, "chunk {chunk}");
            assert_eq!(d.stats.skipped_bytes, 0);
        }
    }

    #[test]
    fn a_corrupt_frame_is_dropped_and_the_next_found() {
        let (mut bytes, want) = frames(5);
        let flen = encode_frame(0, 6, &[0.0; 24]).len();
        // Frame 0 has 7 channels; corrupt a volt byte of frame 1.
        let f0 = encode_frame(0, 7, &[0.0; 28]).len();
        bytes[f0 + 20] ^= 0x40;
        // Garbage between frames 2 and 3, including a false sync.
        let at = f0 + 2 * flen;
        bytes.splice(at..at, [0x00, 0xA5, 0x5A, 0x09, 0xA5, 0x13]);
        let mut d = FrameDecoder::new();
        let mut got = Vec::new();
        let mut errs = Vec::new();
        for c in bytes.chunks(13) {
            d.feed(c, &mut |s, v| got.push((s, v.to_vec())), &mut |e| errs.push(e));
        }
        let expect: Vec<_> = want.iter().filter(|(s, _)| !(1004..1008).contains(s)).cloned().collect();
        assert_eq!(got, expect);
        assert_eq!(d.stats.crc_errors, 1);
        assert_eq!(d.stats.bad_headers, 1);
        assert!(errs.contains(&FrameError::Crc { first_seq: 1004, samples: 4 }));
    }

    #[test]
    fn impossible_headers_resync() {
        let good = encode_frame(7, 6, &[1.0; 6]);
        for bad in [
            vec![0xA5, 0x5A, 2, 6, 0, 0, 0, 0, 1, 0],
            vec![0xA5, 0x5A, 1, 9, 0, 0, 0, 0, 1, 0],
            vec![0xA5, 0x5A, 1, 6, 0, 0, 0, 0, 0, 0],
            vec![0xA5, 0x5A, 1, 6, 0, 0, 0, 0, 0xFF, 0xFF],
        ] {
            let mut d = FrameDecoder::new();
            let mut got = Vec::new();
            let input: Vec<u8> = bad.iter().chain(good.iter()).copied().collect();
            d.feed(&input, &mut |s, _| got.push(s), &mut |_| {});
            assert_eq!(got, vec![7], "{bad:?}");
            assert_eq!(d.stats.bad_headers, 1);
        }
    }

    #[test]
    fn text_lines_are_written_with_six_decimals() {
        assert_eq!(
            format_text_line(3, &[0.5, -0.25, 0.0, 1.0, -2.0000004, 1e-7], None),
            "3,0.500000,-0.250000,0.000000,1.000000,-2.000000,0.000000\n"
        );
        assert_eq!(
            format_text_line(0, &[0.0; 6], Some(1.2345678)),
            "0,0.000000,0.000000,0.000000,0.000000,0.000000,0.000000,1.234568\n"
        );
        let r = parse_text(format_text_line(9, &[0.1; 6], Some(2.5)).trim_end()).unwrap();
        assert_eq!((r.seq, r.gauges_v, r.thermistor_v), (9, [0.1; 6], Some(2.5)));
    }

    #[test]
    fn text_lines_parse_and_fail_clearly() {
        let r = parse_text("42, 0.1,-0.2,0.3,0.4,0.5,0.6").unwrap();
        assert_eq!(r.seq, 42);
        assert_eq!(r.gauges_v, [0.1, -0.2, 0.3, 0.4, 0.5, 0.6]);
        assert_eq!(r.thermistor_v, None);
        assert_eq!(parse_text("1,0,0,0,0,0,0,1.25").unwrap().thermistor_v, Some(1.25));
        for (line, want) in [
            ("x,0,0,0,0,0,0", "`seq` is `x`"),
            ("-1,0,0,0,0,0,0", "`seq`"),
            ("1,0,0,0,0,0", "`g5` is missing"),
            ("1,0,0,zz,0,0,0", "`g2` is `zz`"),
            ("1,0,0,0,0,0,0,1,9", "unexpected field `9`"),
            ("", "`seq`"),
        ] {
            let e = parse_text(line).unwrap_err().to_string();
            assert!(e.contains(want), "{line}: {e}");
        }
    }
}
