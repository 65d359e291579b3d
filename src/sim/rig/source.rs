//! What the rig's streams say: the tunnel's text lines and the load cell's
//! gauge frames, gauge text or ATI ASCII, each sample encoded with the fate
//! (sent, dropped, corrupted) the fault injector gave it.

use super::{ATI_ASCII_CPF, ATI_ASCII_CPT, FRAME_SAMPLES};
use crate::protocol::{ati_ascii, gauge, tunnel_text};
use crate::sim::faults::{Fate, FaultTally, Injector};
use crate::sim::loadcell::LoadcellGen;
use crate::sim::rng::Rng;
use crate::sim::tunnel::{self, TUNNEL_RATE_HZ, TunnelModel, TunnelNoise};
use crate::sim::wire;

/// Produces the bytes of samples `from..to` of one stream.
pub(super) trait Source: Send {
    /// Unit size in samples (frames and datagrams pack several).
    fn unit(&self) -> u64 {
        1
    }
    /// Append the encoding of samples `from..to` (one unit) with its fate applied.
    fn encode(&mut self, from: u64, to: u64, fate: Fate, out: &mut Vec<u8>);
}

pub(super) struct TunnelSource {
    pub(super) model: TunnelModel,
    pub(super) noise: TunnelNoise,
    pub(super) rng: Rng,
    pub(super) checksum: bool,
}

impl Source for TunnelSource {
    fn encode(&mut self, from: u64, _to: u64, fate: Fate, out: &mut Vec<u8>) {
        let st = self.model.state(from as f64 / TUNNEL_RATE_HZ);
        let ch = tunnel::report(&st, self.model.air.p_pa, &self.noise, &mut self.rng);
        if fate == Fate::Drop {
            return;
        }
        let line = tunnel_text::encode_line(from, &ch, tunnel_text::Digits::Fixed, self.checksum, "\n");
        let line = match fate {
            Fate::Corrupt if self.checksum => wire::corrupt_digit(&line),
            Fate::Corrupt => wire::garble_line(&line),
            _ => line,
        };
        out.extend_from_slice(line.as_bytes());
    }
}

#[derive(Clone, Copy, PartialEq)]
pub(super) enum LcFormat {
    Frames,
    Text,
    Ascii,
}

pub(super) struct GaugeSource {
    pub(super) lcgen: LoadcellGen,
    pub(super) format: LcFormat,
    pub(super) buf: Vec<f32>,
}

impl Source for GaugeSource {
    fn unit(&self) -> u64 {
        if self.format == LcFormat::Frames { FRAME_SAMPLES } else { 1 }
    }
    fn encode(&mut self, from: u64, to: u64, fate: Fate, out: &mut Vec<u8>) {
        match self.format {
            LcFormat::Frames => {
                self.buf.clear();
                for s in from..to {
                    let o = self.lcgen.sample(s);
                    self.buf.extend(o.gauges_v.iter().map(|&v| v as f32));
                }
                if fate == Fate::Drop {
                    return;
                }
                let mut f = gauge::encode_frame(from as u32, 6, &self.buf);
                if fate == Fate::Corrupt {
                    wire::corrupt_frame(&mut f);
                }
                out.extend_from_slice(&f);
            }
            LcFormat::Text | LcFormat::Ascii => {
                let o = self.lcgen.sample(from);
                if fate == Fate::Drop {
                    return;
                }
                let line = if self.format == LcFormat::Text {
                    gauge::format_text_line(from, &o.gauges_v, None)
                } else {
                    let ft = self.lcgen.reported_ft(&o.gauges_v);
                    let counts = wire::to_counts(&ft, ATI_ASCII_CPF as f64, ATI_ASCII_CPT as f64);
                    ati_ascii::format_line(&ati_ascii::AsciiRecord { status: 0, counts })
                };
                let line = if fate == Fate::Corrupt { wire::garble_line(&line) } else { line };
                out.extend_from_slice(line.as_bytes());
            }
        }
    }
}

/// Encode `range` in units with their fates.
pub(super) fn produce(
    src: &mut dyn Source,
    inj: &mut Injector,
    tally: &FaultTally,
    range: std::ops::Range<u64>,
    out: &mut Vec<u8>,
) {
    let unit = src.unit();
    let mut s = range.start;
    while s < range.end {
        let e = (s + unit).min(range.end);
        let fate = inj.fate(e - s, tally);
        src.encode(s, e, fate, out);
        s = e;
    }
}
