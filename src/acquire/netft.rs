//! ATI Net F/T and Ethernet Axia over UDP: the [`NetftSource`] (docs/contracts.md §2.1).
//!
//! The bytes on the wire are encoded and decoded by [`crate::protocol::netft`];
//! this file adds the transport: the READCALINFO exchange on TCP, the start,
//! bias and stop requests on UDP, and the records turned into readings.
//! `ft_sequence` numbers the samples; it is unwrapped wrap-safely and put in
//! order by the stream pipeline (see `seq.rs`).

use std::net::{IpAddr, Ipv4Addr, Ipv6Addr, SocketAddr};
use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpStream, UdpSocket};

use super::seq::Unwrap32;
use super::source::{Note, OpenError, Reading, Source, SourceError};
use super::uri::NetftSetup;
use crate::protocol::netft::{
    CalInfo, Command, CountsPerUnit, NetftError, calinfo_request, decode_calinfo, decode_datagram,
    encode_request,
};

/// Why the sensor's counts per unit could not be read.
#[derive(Debug, thiserror::Error)]
pub(super) enum CalinfoError {
    /// No reply in time.
    #[error("no READCALINFO reply within {0:.1} s")]
    Timeout(f64),
    /// The TCP exchange failed at `step`.
    #[error("READCALINFO from {addr}: {step}: {source}")]
    Io {
        /// The sensor's calibration address.
        addr: SocketAddr,
        /// `connect`, `send READCALINFO` or `read READCALINFO reply`.
        step: &'static str,
        /// What the socket said.
        source: std::io::Error,
    },
    /// The reply does not decode.
    #[error("READCALINFO from {addr}: {source}")]
    Reply {
        /// The sensor's calibration address.
        addr: SocketAddr,
        /// Why the reply was refused.
        source: NetftError,
    },
}

/// Ask the sensor's TCP interface for its counts per unit.
pub(super) async fn read_calinfo(addr: SocketAddr, timeout: Duration) -> Result<CalInfo, CalinfoError> {
    let io = |step| move |source| CalinfoError::Io { addr, step, source };
    let work = async {
        let mut s = TcpStream::connect(addr).await.map_err(io("connect"))?;
        s.write_all(&calinfo_request()).await.map_err(io("send READCALINFO"))?;
        let mut b = [0u8; 24];
        s.read_exact(&mut b).await.map_err(io("read READCALINFO reply"))?;
        decode_calinfo(&b).map_err(|source| CalinfoError::Reply { addr, source })
    };
    tokio::time::timeout(timeout, work).await.map_err(|_| CalinfoError::Timeout(timeout.as_secs_f64()))?
}

/// A Net F/T or Axia sensor over UDP.
pub(super) struct NetftSource {
    addr: SocketAddr,
    calinfo_addr: SocketAddr,
    buffered: bool,
    /// Counts per unit given in the address; `None`: asked over READCALINFO.
    given: Option<CountsPerUnit>,
    /// The counts per unit in use, once known.
    counts: Option<CountsPerUnit>,
    bias_at_start: bool,
    /// The connected socket and the counts per unit its records are read with.
    link: Option<(UdpSocket, CountsPerUnit)>,
    unwrap: Unwrap32,
    buf: Vec<u8>,
    timeout: Duration,
    describe: String,
    last_status: u32,
}

impl NetftSource {
    /// A sensor at `host` (`HOST:PORT`), asked for what `setup` says;
    /// `describe` is its address as given.
    pub(super) async fn new(
        host: &str,
        setup: NetftSetup,
        describe: String,
        timeout: Duration,
    ) -> Result<NetftSource, OpenError> {
        let addr = tokio::net::lookup_host(host)
            .await
            .map_err(|source| OpenError::Resolve { host: host.to_owned(), source })?
            .next()
            .ok_or_else(|| OpenError::NoAddress(host.to_owned()))?;
        let NetftSetup { counts, buffered, bias_at_start, calport } = setup;
        Ok(NetftSource {
            addr,
            calinfo_addr: SocketAddr::new(addr.ip(), calport),
            buffered,
            given: counts,
            counts,
            bias_at_start,
            link: None,
            unwrap: Unwrap32::new(),
            buf: vec![0u8; 65536],
            timeout,
            describe,
            last_status: 0,
        })
    }

    /// The counts per unit in use, once known.
    pub(super) fn counts(&self) -> Option<CountsPerUnit> {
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
        let counts = match self.given {
            Some(c) => c,
            None => {
                let ci = read_calinfo(self.calinfo_addr, self.timeout)
                    .await
                    .map_err(|e| SourceError::Connect(e.to_string()))?;
                notes.push(Note::Info(format!(
                    "READCALINFO: {} counts/{}, {} counts/{}",
                    ci.counts.cpf, ci.counts.force_unit, ci.counts.cpt, ci.counts.torque_unit
                )));
                ci.counts
            }
        };
        self.counts = Some(counts);
        let any: IpAddr =
            if self.addr.is_ipv4() { Ipv4Addr::UNSPECIFIED.into() } else { Ipv6Addr::UNSPECIFIED.into() };
        let local = SocketAddr::new(any, 0);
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
        self.link = Some((sock, counts));
        Ok(())
    }

    async fn read(&mut self, out: &mut Vec<Reading>, notes: &mut Vec<Note>) -> Result<bool, SourceError> {
        let (sock, counts) = self.link.as_ref().ok_or_else(|| SourceError::Lost("not connected".into()))?;
        let counts = *counts;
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
                Err(e) => notes.push(Note::BadRecord(e.to_string())),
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
        if let Some((s, _)) = &self.link {
            let _ = s.send(&encode_request(Command::Stop, 0)).await;
        }
    }
}
