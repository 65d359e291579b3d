//! Byte-stream instruments: TCP sockets and serial ports, with the decoders
//! of the line and frame formats (`ati-ascii`, `gauge-text`,
//! `gauge-frames`, `tunnel-text`).
//!
//! A [`ByteSource`] is a transport (where the bytes come from) plus a
//! [`Decoder`] (what they mean). The transports are interchangeable: every
//! format works over `tcp://` and `serial://`. Serial ports are read by a
//! small blocking thread (the `serialport` crate is synchronous) that hands
//! chunks to the async side through a bounded channel.

use std::io::Read;
use std::time::Duration;

use tokio::io::AsyncReadExt;
use tokio::net::TcpStream;
use tokio::sync::mpsc;

use super::seq::Unwrap32;
use super::source::{Note, OpenError, Reading, Source, SourceError};
use super::uri::{Format, Instrument, StreamSetup};
use crate::protocol::ati_ascii;
use crate::protocol::gauge::{self, FrameDecoder, GaugeReading};
use crate::protocol::lines::{Line, LineSplitter, shorten};
use crate::protocol::netft::CountsPerUnit;
use crate::protocol::tunnel_text;

/// Turns bytes into readings.
pub trait Decoder: Send {
    /// Decode a chunk.
    fn feed(&mut self, bytes: &[u8], out: &mut Vec<Reading>, notes: &mut Vec<Note>);
    /// Forget partial input (after a reconnect).
    fn reset(&mut self);
}

fn text_line<'a>(l: Line<'a>, notes: &mut Vec<Note>) -> Option<&'a str> {
    match l {
        Line::Text(t) if t.iter().all(|b| b.is_ascii_whitespace()) => None,
        Line::Text(t) => match std::str::from_utf8(t) {
            Ok(s) => Some(s),
            Err(_) => {
                notes.push(Note::BadLine(format!(
                    "not ASCII text: `{}`",
                    shorten(&String::from_utf8_lossy(t)).escape_debug()
                )));
                None
            }
        },
        Line::TooLong(n) => {
            notes.push(Note::BadLine(format!("{n} bytes without a line end (wrong format or baud rate?)")));
            None
        }
    }
}

/// `tunnel-text` lines.
#[derive(Default)]
pub struct TunnelTextDecoder {
    lines: LineSplitter,
}

impl Decoder for TunnelTextDecoder {
    fn feed(&mut self, bytes: &[u8], out: &mut Vec<Reading>, notes: &mut Vec<Note>) {
        self.lines.feed(bytes, &mut |l| {
            if let Some(s) = text_line(l, notes) {
                match tunnel_text::parse_line(s) {
                    Ok(t) => out.push(Reading::Tunnel(t)),
                    Err(e) => notes.push(Note::BadLine(format!("{e}: `{}`", shorten(s)))),
                }
            }
        });
    }
    fn reset(&mut self) {
        self.lines.reset();
    }
}

/// `gauge-text` lines.
#[derive(Default)]
pub struct GaugeTextDecoder {
    lines: LineSplitter,
}

impl Decoder for GaugeTextDecoder {
    fn feed(&mut self, bytes: &[u8], out: &mut Vec<Reading>, notes: &mut Vec<Note>) {
        self.lines.feed(bytes, &mut |l| {
            if let Some(s) = text_line(l, notes) {
                match gauge::parse_text(s) {
                    Ok(g) => out.push(Reading::Gauge(g)),
                    Err(e) => notes.push(Note::BadLine(format!("{e}: `{}`", shorten(s)))),
                }
            }
        });
    }
    fn reset(&mut self) {
        self.lines.reset();
    }
}

/// `gauge-frames` binary frames.
#[derive(Default)]
pub struct GaugeFrameDecoder {
    frames: FrameDecoder,
    unwrap: Unwrap32,
}

impl Decoder for GaugeFrameDecoder {
    fn feed(&mut self, bytes: &[u8], out: &mut Vec<Reading>, notes: &mut Vec<Note>) {
        let unwrap = &mut self.unwrap;
        self.frames.feed(
            bytes,
            &mut |seq, v| {
                out.push(Reading::Gauge(GaugeReading {
                    seq: unwrap.unwrap(seq),
                    gauges_v: std::array::from_fn(|i| v[i] as f64),
                    thermistor_v: v.get(6).map(|t| *t as f64),
                }))
            },
            &mut |e| match e {
                gauge::FrameError::Crc { first_seq, samples } => notes.push(Note::Crc(format!(
                    "frame dropped, bad CRC (header claims {samples} samples from seq {first_seq})"
                ))),
                gauge::FrameError::BadHeader => notes
                    .push(Note::BadRecord("sync with an impossible frame header; resynchronising".into())),
            },
        );
    }
    fn reset(&mut self) {
        // The unwrapper is kept: a bridge that kept counting keeps its numbers.
        self.frames.reset();
    }
}

/// ATI controller `QS` lines; numbers the lines itself.
pub struct AtiAsciiDecoder {
    lines: LineSplitter,
    counts: CountsPerUnit,
    next_seq: u64,
    last_status: u32,
}

impl AtiAsciiDecoder {
    /// A decoder with these counts per unit.
    pub fn new(counts: CountsPerUnit) -> AtiAsciiDecoder {
        AtiAsciiDecoder { lines: LineSplitter::new(), counts, next_seq: 0, last_status: 0 }
    }
}

impl Decoder for AtiAsciiDecoder {
    fn feed(&mut self, bytes: &[u8], out: &mut Vec<Reading>, notes: &mut Vec<Note>) {
        let (counts, next, last) = (&self.counts, &mut self.next_seq, &mut self.last_status);
        self.lines.feed(bytes, &mut |l| {
            let Some(s) = text_line(l, notes) else { return };
            let seq = *next;
            *next += 1;
            match ati_ascii::parse_line(s) {
                Ok(r) => {
                    if r.status != *last {
                        notes.push(Note::Status(r.status));
                        *last = r.status;
                    }
                    out.push(Reading::Ft {
                        seq,
                        ft_si: r.ft_si(counts),
                        status: Some(r.status),
                        gauges_v: None,
                    })
                }
                Err(e) => notes.push(Note::BadLine(format!("{e}: `{}`", shorten(s)))),
            }
        });
    }
    fn reset(&mut self) {
        self.lines.reset();
        // A new connection numbers afresh; the clock starts a new segment.
        self.next_seq = 0;
    }
}

/// The decoder for what a byte stream carries.
pub(super) fn decoder_for(stream: &StreamSetup) -> Box<dyn Decoder> {
    match stream {
        StreamSetup::Tunnel => Box::new(TunnelTextDecoder::default()),
        StreamSetup::Gauge { format: Format::GaugeFrames, .. } => Box::new(GaugeFrameDecoder::default()),
        StreamSetup::Gauge { .. } => Box::new(GaugeTextDecoder::default()),
        StreamSetup::Ft { counts } => Box::new(AtiAsciiDecoder::new(*counts)),
    }
}

impl Decoder for Box<dyn Decoder> {
    fn feed(&mut self, bytes: &[u8], out: &mut Vec<Reading>, notes: &mut Vec<Note>) {
        (**self).feed(bytes, out, notes)
    }
    fn reset(&mut self) {
        (**self).reset()
    }
}

enum Target {
    Tcp(String),
    Serial { path: String, baud: u32 },
}

enum Link {
    Tcp(TcpStream),
    Serial(mpsc::Receiver<std::io::Result<Vec<u8>>>),
}

/// A TCP or serial instrument with a decoder.
pub(super) struct ByteSource<D: Decoder> {
    target: Target,
    describe: String,
    link: Option<Link>,
    decoder: D,
    buf: Vec<u8>,
    timeout: Duration,
}

impl<D: Decoder> ByteSource<D> {
    /// A source for a `tcp://` or `serial://` instrument with this decoder.
    pub(super) fn new(
        instrument: &Instrument,
        describe: String,
        decoder: D,
        timeout: Duration,
    ) -> Result<ByteSource<D>, OpenError> {
        let target = match instrument {
            Instrument::Tcp { addr, .. } => Target::Tcp(addr.clone()),
            Instrument::Serial { device, baud, .. } => Target::Serial { path: device.clone(), baud: *baud },
            _ => return Err(OpenError::NotBytes(describe)),
        };
        Ok(ByteSource { target, describe, link: None, decoder, buf: vec![0; 1 << 16], timeout })
    }
}

fn open_serial(path: &str, baud: u32) -> Result<mpsc::Receiver<std::io::Result<Vec<u8>>>, SourceError> {
    let mut port = serialport::new(path, baud)
        .timeout(Duration::from_millis(50))
        .open_native()
        .map_err(|e| SourceError::Connect(format!("open {path}: {e}")))?;
    let (tx, rx) = mpsc::channel::<std::io::Result<Vec<u8>>>(256);
    std::thread::Builder::new()
        .name(format!("serial {path}"))
        .spawn(move || {
            let mut buf = vec![0u8; 1 << 14];
            loop {
                match port.read(&mut buf) {
                    Ok(0) => {
                        let _ = tx.blocking_send(Err(std::io::Error::new(
                            std::io::ErrorKind::UnexpectedEof,
                            "serial port closed",
                        )));
                        return;
                    }
                    Ok(n) => {
                        if tx.blocking_send(Ok(buf[..n].to_vec())).is_err() {
                            return;
                        }
                    }
                    Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {
                        if tx.is_closed() {
                            return;
                        }
                    }
                    Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                    Err(e) => {
                        let _ = tx.blocking_send(Err(e));
                        return;
                    }
                }
            }
        })
        .map_err(|e| SourceError::Connect(format!("start serial reader: {e}")))?;
    Ok(rx)
}

impl<D: Decoder> Source for ByteSource<D> {
    fn describe(&self) -> String {
        self.describe.clone()
    }

    async fn connect(&mut self, _notes: &mut Vec<Note>) -> Result<(), SourceError> {
        self.link = None;
        self.decoder.reset();
        let link = match &self.target {
            Target::Tcp(h) => {
                let s = tokio::time::timeout(self.timeout, TcpStream::connect(h.as_str()))
                    .await
                    .map_err(|_| SourceError::Connect(format!("TCP connect to {h}: no answer")))?
                    .map_err(|e| SourceError::Connect(format!("TCP connect to {h}: {e}")))?;
                let _ = s.set_nodelay(true);
                Link::Tcp(s)
            }
            Target::Serial { path, baud } => Link::Serial(open_serial(path, *baud)?),
        };
        self.link = Some(link);
        Ok(())
    }

    async fn read(&mut self, out: &mut Vec<Reading>, notes: &mut Vec<Note>) -> Result<bool, SourceError> {
        match self.link.as_mut() {
            None => Err(SourceError::Lost("not connected".into())),
            Some(Link::Tcp(s)) => {
                let n =
                    s.read(&mut self.buf).await.map_err(|e| SourceError::Lost(format!("TCP read: {e}")))?;
                if n == 0 {
                    self.link = None;
                    return Err(SourceError::Lost("the instrument closed the TCP connection".into()));
                }
                self.decoder.feed(&self.buf[..n], out, notes);
                Ok(true)
            }
            Some(Link::Serial(rx)) => match rx.recv().await {
                Some(Ok(chunk)) => {
                    self.decoder.feed(&chunk, out, notes);
                    while let Ok(Ok(more)) = rx.try_recv() {
                        self.decoder.feed(&more, out, notes);
                    }
                    Ok(true)
                }
                Some(Err(e)) => {
                    self.link = None;
                    Err(SourceError::Lost(format!("serial read: {e}")))
                }
                None => {
                    self.link = None;
                    Err(SourceError::Lost("serial reader stopped".into()))
                }
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ati_ascii_numbers_every_line_and_reports_bad_ones() {
        let cpu = CountsPerUnit {
            cpf: 100.0,
            cpt: 1000.0,
            force_unit: crate::units::ForceUnit::N,
            torque_unit: crate::units::TorqueUnit::Nm,
        };
        let mut d = AtiAsciiDecoder::new(cpu);
        let (mut out, mut notes) = (Vec::new(), Vec::new());
        d.feed(b"0,100,200,300,1000,0,0\r\n0,1,2,garbage\r\n", &mut out, &mut notes);
        d.feed(b"8, 0,0,0,0,0,0\r\n", &mut out, &mut notes);
        assert_eq!(out.len(), 2);
        assert_eq!(
            out[0],
            Reading::Ft { seq: 0, ft_si: [1.0, 2.0, 3.0, 1.0, 0.0, 0.0], status: Some(0), gauges_v: None }
        );
        assert_eq!(out[1].seq(), 2);
        assert!(matches!(&notes[0], Note::BadLine(s) if s.contains("garbage")));
        assert_eq!(notes[1], Note::Status(8));
    }

    #[test]
    fn gauge_frames_unwrap_their_sequence() {
        let mut d = GaugeFrameDecoder::default();
        let (mut out, mut notes) = (Vec::new(), Vec::new());
        let mut bytes = gauge::encode_frame(u32::MAX - 1, 6, &[0.5; 18]);
        bytes.extend(gauge::encode_frame(1, 7, &[0.25; 7]));
        d.feed(&bytes, &mut out, &mut notes);
        let seqs: Vec<u64> = out.iter().map(Reading::seq).collect();
        let w = u32::MAX as u64;
        assert_eq!(seqs, vec![w - 1, w, w + 1, w + 2]);
        assert!(notes.is_empty());
        assert!(matches!(out[3], Reading::Gauge(GaugeReading { thermistor_v: Some(t), .. }) if t == 0.25));
    }
}
