//! ATI Net F/T and Ethernet Axia: the RDT and READCALINFO wire codec
//! (docs/contracts.md §2.1).
//!
//! The sensor streams 36-byte records (`u32 rdt_sequence`, `u32
//! ft_sequence`, `u32 status`, six `i32` counts, all big-endian) over UDP
//! after an 8-byte request (`0x1234`, command, sample count). In real-time
//! mode each datagram holds one record; in buffered mode several; any whole
//! multiple of 36 bytes is accepted. Counts become units with
//! counts-per-force and counts-per-torque, from the instrument address or
//! from the sensor's 24-byte READCALINFO reply on TCP port 49151.
//!
//! Why here: the acquisition daemon (`acquire::netft`) sends requests and
//! decodes records, the simulator (`sim::rig`) decodes requests and sends
//! records; both use these functions, so the two ends cannot drift apart.
//! The byte layouts are checked against hand-built fixtures in the tests
//! below and in `tests/fuzz.rs`, never against these encoders alone.

use crate::units::{ForceUnit, TorqueUnit};

/// Request header.
pub const HEADER: u16 = 0x1234;
/// One RDT record, bytes.
pub const RECORD: usize = 36;
/// Default RDT port.
pub const RDT_PORT: u16 = 49152;
/// Default port of the TCP calibration-info interface.
pub const CALINFO_PORT: u16 = 49151;

/// RDT commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u16)]
pub enum Command {
    /// Stop streaming.
    Stop = 0x0000,
    /// Real-time streaming: one record per datagram.
    RealTime = 0x0002,
    /// Buffered streaming: several records per datagram.
    Buffered = 0x0003,
    /// Set the software bias.
    SetBias = 0x0042,
}

impl Command {
    /// The command of a code, if known.
    pub fn from_code(c: u16) -> Option<Command> {
        Some(match c {
            0x0000 => Command::Stop,
            0x0002 => Command::RealTime,
            0x0003 => Command::Buffered,
            0x0042 => Command::SetBias,
            _ => return None,
        })
    }
}

/// The 8-byte RDT request.
pub fn encode_request(cmd: Command, sample_count: u32) -> [u8; 8] {
    let mut b = [0u8; 8];
    b[0..2].copy_from_slice(&HEADER.to_be_bytes());
    b[2..4].copy_from_slice(&(cmd as u16).to_be_bytes());
    b[4..8].copy_from_slice(&sample_count.to_be_bytes());
    b
}

/// Why a Net F/T message was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NetftError {
    /// A message of the wrong size.
    #[error("{what} is {expected}, got {got}")]
    Length {
        /// The message (`an RDT request`, …).
        what: &'static str,
        /// The size it has (`8 bytes`, …).
        expected: &'static str,
        /// The size received, with its unit.
        got: String,
    },
    /// A message whose header is not `0x1234`.
    #[error("{what} header is {header:#06x}, expected 0x1234")]
    Header {
        /// The message.
        what: &'static str,
        /// The header received.
        header: u16,
    },
    /// A READCALINFO unit code outside 1–6.
    #[error("READCALINFO {which} unit code {code} is unknown (1-6)")]
    UnitCode {
        /// `force` or `torque`.
        which: &'static str,
        /// The code received.
        code: u8,
    },
    /// READCALINFO counts per unit of zero.
    #[error("READCALINFO gives cpf = {cpf}, cpt = {cpt}; counts per unit must be positive")]
    Counts {
        /// Counts per force unit.
        cpf: u32,
        /// Counts per torque unit.
        cpt: u32,
    },
}

/// Decode an RDT request (for peers): command code and sample count.
pub fn decode_request(b: &[u8]) -> Result<(u16, u32), NetftError> {
    if b.len() != 8 {
        return Err(NetftError::Length {
            what: "an RDT request",
            expected: "8 bytes",
            got: b.len().to_string(),
        });
    }
    let h = u16::from_be_bytes([b[0], b[1]]);
    if h != HEADER {
        return Err(NetftError::Header { what: "RDT request", header: h });
    }
    Ok((u16::from_be_bytes([b[2], b[3]]), u32::from_be_bytes([b[4], b[5], b[6], b[7]])))
}

/// One RDT record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RdtRecord {
    /// Datagram-level counter.
    pub rdt_sequence: u32,
    /// The sensor's sample number.
    pub ft_sequence: u32,
    /// Status word (0 healthy).
    pub status: u32,
    /// Fx, Fy, Fz, Tx, Ty, Tz in counts.
    pub counts: [i32; 6],
}

impl RdtRecord {
    /// The 36 wire bytes.
    pub fn encode(&self) -> [u8; RECORD] {
        let mut b = [0u8; RECORD];
        b[0..4].copy_from_slice(&self.rdt_sequence.to_be_bytes());
        b[4..8].copy_from_slice(&self.ft_sequence.to_be_bytes());
        b[8..12].copy_from_slice(&self.status.to_be_bytes());
        for (i, c) in self.counts.iter().enumerate() {
            b[12 + 4 * i..16 + 4 * i].copy_from_slice(&c.to_be_bytes());
        }
        b
    }

    fn decode(b: &[u8]) -> RdtRecord {
        let u = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
        RdtRecord {
            rdt_sequence: u(0),
            ft_sequence: u(4),
            status: u(8),
            counts: std::array::from_fn(|k| u(12 + 4 * k) as i32),
        }
    }
}

/// The records of one datagram; refused unless it is a non-empty whole
/// multiple of 36 bytes.
pub fn decode_datagram(b: &[u8]) -> Result<impl Iterator<Item = RdtRecord> + '_, NetftError> {
    if b.is_empty() || !b.len().is_multiple_of(RECORD) {
        return Err(NetftError::Length {
            what: "an RDT datagram",
            expected: "a whole number of 36-byte records",
            got: format!("{} bytes", b.len()),
        });
    }
    Ok(b.chunks_exact(RECORD).map(RdtRecord::decode))
}

/// Counts per unit and the units they give.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CountsPerUnit {
    /// Counts per force unit.
    pub cpf: f64,
    /// Counts per torque unit.
    pub cpt: f64,
    /// The force unit.
    pub force_unit: ForceUnit,
    /// The torque unit.
    pub torque_unit: TorqueUnit,
}

impl CountsPerUnit {
    /// Counts to N and N·m.
    pub fn to_si(&self, counts: &[i32; 6]) -> [f64; 6] {
        let kf = self.force_unit.to_si() / self.cpf;
        let kt = self.torque_unit.to_si() / self.cpt;
        std::array::from_fn(|i| counts[i] as f64 * if i < 3 { kf } else { kt })
    }
}

/// The 20-byte READCALINFO request (first byte 1).
pub fn calinfo_request() -> [u8; 20] {
    let mut b = [0u8; 20];
    b[0] = 1;
    b
}

/// The READCALINFO reply.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalInfo {
    /// Counts per unit and units.
    pub counts: CountsPerUnit,
    /// The scale factors of the six axes (informational).
    pub scale: [u16; 6],
}

/// Encode a READCALINFO reply (for peers).
pub fn encode_calinfo(c: &CalInfo) -> [u8; 24] {
    let mut b = [0u8; 24];
    b[0..2].copy_from_slice(&HEADER.to_be_bytes());
    b[2] = c.counts.force_unit.netft_code();
    b[3] = c.counts.torque_unit.netft_code();
    b[4..8].copy_from_slice(&(c.counts.cpf as u32).to_be_bytes());
    b[8..12].copy_from_slice(&(c.counts.cpt as u32).to_be_bytes());
    for (i, s) in c.scale.iter().enumerate() {
        b[12 + 2 * i..14 + 2 * i].copy_from_slice(&s.to_be_bytes());
    }
    b
}

/// Decode a READCALINFO reply.
pub fn decode_calinfo(b: &[u8]) -> Result<CalInfo, NetftError> {
    if b.len() != 24 {
        return Err(NetftError::Length {
            what: "a READCALINFO reply",
            expected: "24 bytes",
            got: b.len().to_string(),
        });
    }
    let h = u16::from_be_bytes([b[0], b[1]]);
    if h != HEADER {
        return Err(NetftError::Header { what: "READCALINFO reply", header: h });
    }
    let force_unit =
        ForceUnit::from_netft_code(b[2]).ok_or(NetftError::UnitCode { which: "force", code: b[2] })?;
    let torque_unit =
        TorqueUnit::from_netft_code(b[3]).ok_or(NetftError::UnitCode { which: "torque", code: b[3] })?;
    let cpf = u32::from_be_bytes([b[4], b[5], b[6], b[7]]);
    let cpt = u32::from_be_bytes([b[8], b[9], b[10], b[11]]);
    if cpf == 0 || cpt == 0 {
        return Err(NetftError::Counts { cpf, cpt });
    }
    let scale = std::array::from_fn(|i| u16::from_be_bytes([b[12 + 2 * i], b[13 + 2 * i]]));
    Ok(CalInfo { counts: CountsPerUnit { cpf: cpf as f64, cpt: cpt as f64, force_unit, torque_unit }, scale })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn request_bytes_are_big_endian() {
        assert_eq!(encode_request(Command::RealTime, 0), [0x12, 0x34, 0x00, 0x02, 0, 0, 0, 0]);
        assert_eq!(encode_request(Command::Buffered, 10), [0x12, 0x34, 0x00, 0x03, 0, 0, 0, 10]);
        assert_eq!(encode_request(Command::SetBias, 0)[2..4], [0x00, 0x42]);
        assert_eq!(decode_request(&[0x12, 0x34, 0, 0, 0, 0, 0, 7]).unwrap(), (0, 7));
        for c in [Command::Stop, Command::RealTime, Command::Buffered, Command::SetBias] {
            assert_eq!(Command::from_code(c as u16), Some(c));
        }
        assert_eq!(Command::from_code(0x0001), None);
        assert!(decode_request(&[0x12, 0x35, 0, 2, 0, 0, 0, 0]).is_err());
        assert!(decode_request(&[0x12]).is_err());
    }

    #[test]
    fn records_decode_from_hand_built_bytes() {
        let mut b = vec![0, 0, 0, 1, 0xFF, 0xFF, 0xFF, 0xFF, 0, 0, 0, 0];
        for c in [1000i32, -1000, 5, -5, 0, i32::MIN] {
            b.extend_from_slice(&c.to_be_bytes());
        }
        let r: Vec<_> = decode_datagram(&b).unwrap().collect();
        assert_eq!(r[0].rdt_sequence, 1);
        assert_eq!(r[0].ft_sequence, u32::MAX);
        assert_eq!(r[0].counts, [1000, -1000, 5, -5, 0, i32::MIN]);
        assert_eq!(r[0].encode().to_vec(), b);
        let two: Vec<u8> = b.iter().chain(b.iter()).copied().collect();
        assert_eq!(decode_datagram(&two).unwrap().count(), 2);
        for bad in [0usize, 35, 37, 71] {
            let e = decode_datagram(&vec![0; bad]).err().unwrap().to_string();
            assert!(e.contains("36-byte"), "{e}");
        }
    }

    #[test]
    fn calinfo_round_trip_and_errors() {
        let ci = CalInfo {
            counts: CountsPerUnit {
                cpf: 1_000_000.0,
                cpt: 1_000_000.0,
                force_unit: ForceUnit::N,
                torque_unit: TorqueUnit::Nm,
            },
            scale: [1, 2, 3, 4, 5, 6],
        };
        let b = encode_calinfo(&ci);
        // Built by hand from the table in docs/contracts.md §2.1: header,
        // unit codes (N = 2, N·m = 3), cpf and cpt 1 000 000 = 0x000F4240,
        // six u16 scale words, all big-endian.
        let mut hand = vec![0x12, 0x34, 2, 3, 0x00, 0x0F, 0x42, 0x40, 0x00, 0x0F, 0x42, 0x40];
        for k in 1..=6u8 {
            hand.extend_from_slice(&[0, k]);
        }
        assert_eq!(b.to_vec(), hand);
        assert_eq!(decode_calinfo(&b).unwrap(), ci);
        let mut bad = b;
        bad[2] = 9;
        assert!(decode_calinfo(&bad).unwrap_err().to_string().contains("force unit code 9"));
        let mut bad = b;
        bad[0] = 0;
        assert!(decode_calinfo(&bad).unwrap_err().to_string().contains("header"));
        assert!(decode_calinfo(&b[..20]).unwrap_err().to_string().contains("24 bytes"));
        let mut bad = b;
        bad[4..8].copy_from_slice(&[0; 4]);
        assert!(decode_calinfo(&bad).unwrap_err().to_string().contains("cpf = 0"));
        assert_eq!(calinfo_request()[0], 1);
    }

    #[test]
    fn counts_to_si() {
        let c = CountsPerUnit {
            cpf: 1000.0,
            cpt: 2000.0,
            force_unit: ForceUnit::Lbf,
            torque_unit: TorqueUnit::LbfIn,
        };
        let ft = c.to_si(&[1000, 0, -500, 2000, 0, 0]);
        assert!((ft[0] - crate::units::N_PER_LBF).abs() < 1e-12);
        assert!((ft[2] + 0.5 * crate::units::N_PER_LBF).abs() < 1e-12);
        assert!((ft[3] - crate::units::NM_PER_LBFIN).abs() < 1e-12);
    }
}
