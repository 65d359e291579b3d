//! ATI Net F/T and Ethernet Axia: RDT over UDP (docs/contracts.md §2.1).
//!
//! The sensor streams 36-byte records (`u32 rdt_sequence`, `u32
//! ft_sequence`, `u32 status`, six `i32` counts, all big-endian) after an
//! 8-byte request (`0x1234`, command, sample count). In real-time mode each
//! datagram holds one record; in buffered mode several; any whole multiple
//! of 36 bytes is accepted. Counts become units with counts-per-force and
//! counts-per-torque, from the URI or from the sensor's READCALINFO reply
//! on TCP port 49151. `ft_sequence` numbers the samples; it is unwrapped
//! wrap-safely and put in order by the stream pipeline (see `seq.rs`).
//!
//! This file holds the wire codec (pure) and the [`NetftSource`].

use std::net::SocketAddr;
use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpStream, UdpSocket};

use super::seq::Unwrap32;
use super::source::{Note, Reading, Source, SourceError};
use super::uri::Uri;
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

/// Decode an RDT request (for peers): command code and sample count.
pub fn decode_request(b: &[u8]) -> Result<(u16, u32), String> {
    if b.len() != 8 {
        return Err(format!("an RDT request is 8 bytes, got {}", b.len()));
    }
    let h = u16::from_be_bytes([b[0], b[1]]);
    if h != HEADER {
        return Err(format!("RDT request header is {h:#06x}, expected 0x1234"));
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
pub fn decode_datagram(b: &[u8]) -> Result<impl Iterator<Item = RdtRecord> + '_, String> {
    if b.is_empty() || !b.len().is_multiple_of(RECORD) {
        return Err(format!("an RDT datagram is a whole number of 36-byte records, got {} bytes", b.len()));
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

    /// From URI parameters `cpf`, `cpt`, `force_unit`, `torque_unit`, if `cpf` is there.
    pub fn from_uri(uri: &Uri) -> Result<Option<CountsPerUnit>, String> {
        let (Some(cpf), Some(cpt)) = (uri.param("cpf"), uri.param("cpt")) else {
            if uri.param("cpf").is_some() || uri.param("cpt").is_some() {
                return Err("give both `cpf` and `cpt` (counts per force and per torque unit)".into());
            }
            return Ok(None);
        };
        let num = |k: &str, s: &str| match s.parse::<f64>() {
            Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
            _ => Err(format!("`{k}` is `{s}`, expected a positive number of counts per unit")),
        };
        Ok(Some(CountsPerUnit {
            cpf: num("cpf", cpf)?,
            cpt: num("cpt", cpt)?,
            force_unit: uri
                .param("force_unit")
                .unwrap_or("N")
                .parse()
                .map_err(|e| format!("`force_unit`: {e}"))?,
            torque_unit: uri
                .param("torque_unit")
                .unwrap_or("Nm")
                .parse()
                .map_err(|e| format!("`torque_unit`: {e}"))?,
        }))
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
pub fn decode_calinfo(b: &[u8]) -> Result<CalInfo, String> {
    if b.len() != 24 {
        return Err(format!("a READCALINFO reply is 24 bytes, got {}", b.len()));
    }
    let h = u16::from_be_bytes([b[0], b[1]]);
    if h != HEADER {
        return Err(format!("READCALINFO reply header is {h:#06x}, expected 0x1234"));
    }
    let force_unit = ForceUnit::from_netft_code(b[2])
        .ok_or_else(|| format!("READCALINFO force unit code {} is unknown (1-6)", b[2]))?;
    let torque_unit = TorqueUnit::from_netft_code(b[3])
        .ok_or_else(|| format!("READCALINFO torque unit code {} is unknown (1-6)", b[3]))?;
    let cpf = u32::from_be_bytes([b[4], b[5], b[6], b[7]]);
    let cpt = u32::from_be_bytes([b[8], b[9], b[10], b[11]]);
    if cpf == 0 || cpt == 0 {
        return Err(format!("READCALINFO gives cpf = {cpf}, cpt = {cpt}; counts per unit must be positive"));
    }
    let scale = std::array::from_fn(|i| u16::from_be_bytes([b[12 + 2 * i], b[13 + 2 * i]]));
    Ok(CalInfo { counts: CountsPerUnit { cpf: cpf as f64, cpt: cpt as f64, force_unit, torque_unit }, scale })
}

/// Ask the sensor's TCP interface for its counts per unit.
pub async fn read_calinfo(addr: SocketAddr, timeout: Duration) -> Result<CalInfo, String> {
    let work = async {
        let mut s = TcpStream::connect(addr).await.map_err(|e| format!("connect: {e}"))?;
        s.write_all(&calinfo_request()).await.map_err(|e| format!("send READCALINFO: {e}"))?;
        let mut b = [0u8; 24];
        s.read_exact(&mut b).await.map_err(|e| format!("read READCALINFO reply: {e}"))?;
        decode_calinfo(&b)
    };
    tokio::time::timeout(timeout, work)
        .await
        .map_err(|_| format!("no READCALINFO reply within {:.1} s", timeout.as_secs_f64()))?
        .map_err(|e| format!("READCALINFO from {addr}: {e}"))
}

/// A Net F/T or Axia sensor over UDP.
pub struct NetftSource {
    addr: SocketAddr,
    calinfo_addr: SocketAddr,
    buffered: bool,
    counts: Option<CountsPerUnit>,
    from_uri: bool,
    bias_at_start: bool,
    sock: Option<UdpSocket>,
    unwrap: Unwrap32,
    buf: Vec<u8>,
    timeout: Duration,
    describe: String,
    last_status: u32,
}

impl NetftSource {
    /// From a `netft://HOST[:PORT]?…` URI.
    pub async fn new(uri: &Uri, timeout: Duration) -> Result<NetftSource, String> {
        let host = uri.host_port(RDT_PORT)?;
        let addr = tokio::net::lookup_host(&host)
            .await
            .map_err(|e| format!("cannot resolve `{host}`: {e}"))?
            .next()
            .ok_or_else(|| format!("`{host}` resolves to no address"))?;
        let calport = match uri.param("calport") {
            Some(p) => p.parse::<u16>().map_err(|_| format!("`calport` is `{p}`, expected a TCP port"))?,
            None => CALINFO_PORT,
        };
        let buffered = match uri.param("mode").unwrap_or("realtime") {
            "realtime" | "rt" => false,
            "buffered" => true,
            other => return Err(format!("`mode` is `{other}`, expected realtime or buffered")),
        };
        let bias_at_start = match uri.param("bias").unwrap_or("none") {
            "none" => false,
            "start" | "sensor" => true,
            other => {
                return Err(format!("`bias` is `{other}`, expected none or start (a software bias command)"));
            }
        };
        let counts = CountsPerUnit::from_uri(uri)?;
        Ok(NetftSource {
            addr,
            calinfo_addr: SocketAddr::new(addr.ip(), calport),
            buffered,
            from_uri: counts.is_some(),
            counts,
            bias_at_start,
            sock: None,
            unwrap: Unwrap32::new(),
            buf: vec![0u8; 65536],
            timeout,
            describe: uri.to_string(),
            last_status: 0,
        })
    }

    /// The counts per unit in use, once known.
    pub fn counts(&self) -> Option<CountsPerUnit> {
        self.counts
    }

    fn start_command(&self) -> [u8; 8] {
        encode_request(if self.buffered { Command::Buffered } else { Command::RealTime }, 0)
    }
}

impl Source for NetftSource {
    fn describe(&self) -> String {
        self.describe.clone()
    }

    async fn connect(&mut self, notes: &mut Vec<Note>) -> Result<(), SourceError> {
        if !self.from_uri {
            let ci = read_calinfo(self.calinfo_addr, self.timeout).await.map_err(SourceError::Connect)?;
            notes.push(Note::Info(format!(
                "READCALINFO: {} counts/{}, {} counts/{}",
                ci.counts.cpf, ci.counts.force_unit, ci.counts.cpt, ci.counts.torque_unit
            )));
            self.counts = Some(ci.counts);
        }
        let local: SocketAddr = if self.addr.is_ipv4() { "0.0.0.0:0" } else { "[::]:0" }.parse().unwrap();
        let sock =
            UdpSocket::bind(local).await.map_err(|e| SourceError::Connect(format!("bind UDP: {e}")))?;
        sock.connect(self.addr)
            .await
            .map_err(|e| SourceError::Connect(format!("UDP to {}: {e}", self.addr)))?;
        if self.bias_at_start {
            sock.send(&encode_request(Command::SetBias, 0))
                .await
                .map_err(|e| SourceError::Connect(format!("send bias: {e}")))?;
            notes.push(Note::Info("software bias command sent to the sensor".into()));
        }
        // Start streaming (again after a bias, as the protocol asks).
        sock.send(&self.start_command())
            .await
            .map_err(|e| SourceError::Connect(format!("send start: {e}")))?;
        // The sensor must answer: wait for the first datagram, re-asking.
        let deadline = tokio::time::Instant::now() + self.timeout;
        loop {
            let left = deadline.saturating_duration_since(tokio::time::Instant::now());
            if left.is_zero() {
                return Err(SourceError::Connect(format!(
                    "no RDT data from {} within {:.1} s",
                    self.addr,
                    self.timeout.as_secs_f64()
                )));
            }
            match tokio::time::timeout(left.min(Duration::from_millis(250)), sock.peek_sender()).await {
                Ok(Ok(_)) => break,
                Ok(Err(e)) => {
                    // ICMP port unreachable shows up here: nobody listens yet.
                    tokio::time::sleep(left.min(Duration::from_millis(100))).await;
                    let _ = e;
                    let _ = sock.send(&self.start_command()).await;
                }
                Err(_) => {
                    let _ = sock.send(&self.start_command()).await;
                }
            }
        }
        // The unwrapper is kept across reconnects: a sensor that kept
        // counting keeps its numbers (the clock decides, see clock.rs).
        self.sock = Some(sock);
        Ok(())
    }

    async fn read(&mut self, out: &mut Vec<Reading>, notes: &mut Vec<Note>) -> Result<bool, SourceError> {
        let sock = self.sock.as_ref().ok_or_else(|| SourceError::Lost("not connected".into()))?;
        let counts = self.counts.expect("counts known after connect");
        let mut n =
            sock.recv(&mut self.buf).await.map_err(|e| SourceError::Lost(format!("UDP receive: {e}")))?;
        loop {
            match decode_datagram(&self.buf[..n]) {
                Ok(records) => {
                    for r in records {
                        if r.status != self.last_status {
                            notes.push(Note::Status(r.status));
                            self.last_status = r.status;
                        }
                        out.push(Reading::Ft {
                            seq: self.unwrap.unwrap(r.ft_sequence),
                            ft_si: counts.to_si(&r.counts),
                            status: Some(r.status),
                            gauges_v: None,
                        });
                    }
                }
                Err(e) => notes.push(Note::BadRecord(e)),
            }
            // Drain what else is already queued, without waiting.
            match sock.try_recv(&mut self.buf) {
                Ok(k) => n = k,
                Err(_) => break,
            }
            if out.len() > 4096 {
                break;
            }
        }
        Ok(true)
    }

    async fn stop(&mut self) {
        if let Some(s) = &self.sock {
            let _ = s.send(&encode_request(Command::Stop, 0)).await;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn request_bytes_are_big_endian() {
        assert_eq!(encode_request(Command::RealTime, 0), [0x12, 0x34, 0x00, 0x02, 0, 0, 0, 0]);
        assert_eq!(encode_request(Command::Buffered, 10), [0x12, 0x34, 0x00, 0x03, 0, 0, 0, 10]);
        assert_eq!(encode_request(Command::SetBias, 0)[2..4], [0x00, 0x42]);
        assert_eq!(decode_request(&encode_request(Command::Stop, 7)).unwrap(), (0, 7));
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
            let e = decode_datagram(&vec![0; bad]).err().unwrap();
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
        assert_eq!(&b[..4], &[0x12, 0x34, 2, 3]);
        assert_eq!(decode_calinfo(&b).unwrap(), ci);
        let mut bad = b;
        bad[2] = 9;
        assert!(decode_calinfo(&bad).unwrap_err().contains("force unit code 9"));
        let mut bad = b;
        bad[0] = 0;
        assert!(decode_calinfo(&bad).unwrap_err().contains("header"));
        assert!(decode_calinfo(&b[..20]).unwrap_err().contains("24 bytes"));
        let mut bad = b;
        bad[4..8].copy_from_slice(&[0; 4]);
        assert!(decode_calinfo(&bad).unwrap_err().contains("cpf = 0"));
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
