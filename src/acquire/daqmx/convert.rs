//! Volts to what the run records, as small pure functions.
//!
//! - the tunnel's transducers: q_pa = K·(V − V0) from a differential-pressure
//!   transducer, T_c = T0 + K·V from a temperature channel (or a fixed T),
//!   p_pa = K·(V − V0) from a static-pressure channel (or a fixed p); then
//!   ρ = p/(R·T) and v = √(2q/ρ) with [`crate::air`]'s functions;
//! - [`BlockMean`]: the means of consecutive blocks of n interleaved samples,
//!   which turn one clock's samples at the load-cell rate into tunnel samples
//!   at `rate / n` when both streams share one device;
//! - the terminal configuration's names and NI constants.
//!
//! The gauge channels need no conversion here: their volts go to the same
//! gauge stage (calibration, bias, saturation) as gauge frames.

use super::ffi;
use crate::air;
use crate::protocol::tunnel_text::TunnelLine;
use crate::units;

/// How the analog inputs are wired (`terminal=`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Terminal {
    /// Differential (the default; what an ATI DAQ F/T cable is meant for).
    Diff,
    /// Referenced single-ended.
    Rse,
    /// Non-referenced single-ended.
    Nrse,
    /// Pseudo-differential.
    PseudoDiff,
}

impl Terminal {
    /// From a URI value.
    pub fn parse(s: &str) -> Option<Terminal> {
        Some(match s {
            "diff" => Terminal::Diff,
            "rse" => Terminal::Rse,
            "nrse" => Terminal::Nrse,
            "pseudodiff" => Terminal::PseudoDiff,
            _ => return None,
        })
    }
    /// The URI name.
    pub fn name(self) -> &'static str {
        match self {
            Terminal::Diff => "diff",
            Terminal::Rse => "rse",
            Terminal::Nrse => "nrse",
            Terminal::PseudoDiff => "pseudodiff",
        }
    }
    /// NI's constant (`DAQmx_Val_Diff`, …).
    pub(crate) fn ni(self) -> i32 {
        match self {
            Terminal::Diff => ffi::VAL_DIFF,
            Terminal::Rse => ffi::VAL_RSE,
            Terminal::Nrse => ffi::VAL_NRSE,
            Terminal::PseudoDiff => ffi::VAL_PSEUDO_DIFF,
        }
    }
}

/// A channel's linear scale or a fixed value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Scaled {
    /// Read from the next channel: value = `per_v`·(V − `offset_v`).
    Channel {
        /// Units per volt.
        per_v: f64,
        /// Volts at zero.
        offset_v: f64,
    },
    /// Not measured: this value.
    Fixed(f64),
}

/// The tunnel's transducers: what each of up to three channels means.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TunnelScale {
    /// q, Pa per volt.
    pub q_pa_per_v: f64,
    /// q's zero, V.
    pub q_offset_v: f64,
    /// Temperature, °C: `Channel { per_v: K, offset_v: -T0/K }` is T0 + K·V.
    pub t_c: Scaled,
    /// Static pressure, Pa.
    pub p_pa: Scaled,
}

impl TunnelScale {
    /// How many channels these transducers read (1 to 3).
    pub fn channels(&self) -> usize {
        1 + matches!(self.t_c, Scaled::Channel { .. }) as usize
            + matches!(self.p_pa, Scaled::Channel { .. }) as usize
    }

    /// The tunnel sample of one scan of volts (q first, then T, then p, as present).
    pub fn sample(&self, seq: u64, volts: &[f64]) -> TunnelLine {
        let q_pa = self.q_pa_per_v * (volts[0] - self.q_offset_v);
        let mut next = 1;
        let mut value = |s: Scaled| match s {
            Scaled::Fixed(x) => x,
            Scaled::Channel { per_v, offset_v } => {
                let v = volts.get(next).copied().unwrap_or(f64::NAN);
                next += 1;
                per_v * (v - offset_v)
            }
        };
        let t_c = value(self.t_c);
        let p_pa = value(self.p_pa);
        let t_k = units::degc_to_k(t_c);
        let rho_kgm3 = air::ideal_gas_density(p_pa, t_k, air::R_AIR_JKGK);
        TunnelLine { seq, q_pa, t_k, rho_kgm3, v_ms: air::speed_from_q(q_pa, rho_kgm3) }
    }
}

/// The temperature scale `T_c = t0_c + per_v·V` as a [`Scaled`].
pub(crate) fn temperature_scale(per_v: f64, t0_c: f64) -> Scaled {
    Scaled::Channel { per_v, offset_v: -t0_c / per_v }
}

/// Means of consecutive blocks of `n` scans of `width` channels, aligned to
/// the device's scan counter: block `k` is scans `n·k … n·k + n − 1`, so a
/// tunnel sample's number says which scans it averages, across restarts too.
#[derive(Debug, Clone)]
pub(crate) struct BlockMean {
    n: usize,
    sum: Vec<f64>,
    count: usize,
    /// The scan number the next scan must have to continue the block.
    next_scan: Option<u64>,
}

impl BlockMean {
    /// Blocks of `n` scans (1: every scan) of `width` channels.
    pub(crate) fn new(n: usize, width: usize) -> BlockMean {
        BlockMean { n: n.max(1), sum: vec![0.0; width], count: 0, next_scan: None }
    }

    /// Drop a partial block (the task was restarted).
    pub(crate) fn reset(&mut self) {
        self.sum.iter_mut().for_each(|s| *s = 0.0);
        self.count = 0;
        self.next_scan = None;
    }

    /// Add interleaved scans, the first being scan `scan0` of the device's
    /// count; `out(k, means)` for each block `k` completed. Scans before the
    /// first block boundary, and a block broken by a jump in the count, are
    /// dropped (never averaged across a hole).
    pub(crate) fn push(&mut self, scan0: u64, scans: &[f64], out: &mut impl FnMut(u64, &[f64])) {
        let (w, n) = (self.sum.len(), self.n as u64);
        if self.next_scan != Some(scan0) {
            self.reset();
        }
        for (i, scan) in scans.chunks_exact(w).enumerate() {
            let seq = scan0 + i as u64;
            if self.count == 0 && !seq.is_multiple_of(n) {
                continue;
            }
            for (s, v) in self.sum.iter_mut().zip(scan) {
                *s += v;
            }
            self.count += 1;
            if self.count == self.n {
                let k = self.n as f64;
                self.sum.iter_mut().for_each(|s| *s /= k);
                out(seq / n, &self.sum);
                self.sum.iter_mut().for_each(|s| *s = 0.0);
                self.count = 0;
            }
        }
        self.next_scan = Some(scan0 + (scans.len() / w.max(1)) as u64);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tunnel_quantities_follow_from_the_transducers() {
        // 1 V on a 250 Pa/V transducer with a 0.02 V zero; 20 °C + 10 °C/V × 0.5 V; 101325 Pa fixed.
        let s = TunnelScale {
            q_pa_per_v: 250.0,
            q_offset_v: 0.02,
            t_c: temperature_scale(10.0, 20.0),
            p_pa: Scaled::Fixed(101_325.0),
        };
        assert_eq!(s.channels(), 2);
        let t = s.sample(7, &[1.0, 0.5]);
        assert_eq!(t.seq, 7);
        assert!((t.q_pa - 245.0).abs() < 1e-9);
        assert!((t.t_k - 298.15).abs() < 1e-9);
        // Written out from the physics: rho = p / (R T), v = sqrt(2 q / rho).
        let rho = 101_325.0 / (287.052_87 * 298.15);
        assert!((t.rho_kgm3 - rho).abs() < 1e-12);
        assert!((t.v_ms - (2.0 * 245.0 / rho).sqrt()).abs() < 1e-9);
        // All three from channels: p = 20000 Pa/V × (5 V − 0) .
        let s3 = TunnelScale { p_pa: Scaled::Channel { per_v: 20_000.0, offset_v: 0.0 }, ..s };
        let t3 = s3.sample(0, &[1.0, 0.5, 5.0]);
        assert!((t3.rho_kgm3 - 100_000.0 / (287.052_87 * 298.15)).abs() < 1e-12);
        // A missing channel gives NaN (dropped and counted downstream), never a panic.
        assert!(s3.sample(0, &[1.0]).rho_kgm3.is_nan());
    }

    #[test]
    fn block_means_span_reads_and_follow_the_scan_count() {
        let mut b = BlockMean::new(3, 2);
        let mut got = Vec::new();
        b.push(0, &[1.0, 10.0, 2.0, 20.0], &mut |i, m| got.push((i, m.to_vec())));
        assert!(got.is_empty(), "a block completes only with its third scan");
        b.push(2, &[3.0, 30.0, 4.0, 40.0, 5.0, 50.0, 6.0, 60.0], &mut |i, m| got.push((i, m.to_vec())));
        assert_eq!(got, vec![(0, vec![2.0, 20.0]), (1, vec![5.0, 50.0])]);
        b.push(6, &[7.0, 70.0], &mut |_, _| {});
        // A restart that counts on from scan 10: the partial block 2 is dropped,
        // scan 10 is not a block start, block 4 (scans 12..=14) is the next.
        got.clear();
        b.push(10, &[9.0, 9.0, 8.0, 8.0, 1.0, 1.0, 1.0, 1.0, 4.0, 4.0], &mut |i, m| {
            got.push((i, m.to_vec()))
        });
        assert_eq!(got, vec![(4, vec![2.0, 2.0])], "blocks follow the device's count, never a hole");
        b.reset();
        got.clear();
        b.push(15, &[3.0, 3.0, 3.0, 3.0, 3.0, 3.0], &mut |i, m| got.push((i, m.to_vec())));
        assert_eq!(got, vec![(5, vec![3.0, 3.0])]);
    }

    #[test]
    fn terminal_names_map_to_ni_constants() {
        for (s, c) in [("diff", 10106), ("rse", 10083), ("nrse", 10078), ("pseudodiff", 12529)] {
            let t = Terminal::parse(s).unwrap();
            assert_eq!((t.name(), t.ni()), (s, c));
        }
        assert_eq!(Terminal::parse("differential"), None);
    }
}
