//! The tunnel stream reader: `tunnel.csv` to [`TunnelSample`]s in SI.
//!
//! q is read as `q_pa` or `q_psf`, the static temperature as `t_c` or `t_f`
//! (handed out in K), the density as `rho_kgm3`; the speed is the file's
//! `v_ms` or, where it has none, √(2q/ρ). `seq` is optional on this stream
//! (a LabVIEW export has none); where present it is checked like the load
//! cell's.

use std::path::Path;

use super::ReadWarning;
use super::stream::{CsvStream, stream_accessors};
use crate::record::RecordError;
use crate::units;

/// One tunnel sample, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TunnelSample {
    /// Seconds since the run's first sample.
    pub t_s: f64,
    /// Device sample number, where recorded.
    pub seq: Option<u64>,
    /// Dynamic pressure, Pa.
    pub q_pa: f64,
    /// Static temperature, K.
    pub t_k: f64,
    /// Density, kg/m³.
    pub rho_kgm3: f64,
    /// Free-stream speed, m/s (√(2q/ρ) when the file has no `v_ms`).
    pub v_ms: f64,
}

/// Streams the samples of a `tunnel.csv`.
pub struct TunnelReader {
    pub(super) s: CsvStream,
    pub(super) t: usize,
    pub(super) seq: Option<usize>,
    pub(super) q: usize,
    pub(super) q_scale: f64,
    pub(super) temp: usize,
    pub(super) temp_is_f: bool,
    pub(super) rho: usize,
    pub(super) v: Option<usize>,
}

impl TunnelReader {
    /// Open a `tunnel.csv` and resolve its columns.
    pub fn open(path: &Path) -> Result<TunnelReader, RecordError> {
        let s = CsvStream::open(path)?;
        let t = s.col_of(&["t_s"])?.0;
        let seq = s.col("seq");
        let (q, qk) = s.col_of(&["q_pa", "q_psf"])?;
        let (temp, tk) = s.col_of(&["t_c", "t_f"])?;
        let rho = s.col_of(&["rho_kgm3"])?.0;
        let v = s.col("v_ms");
        Ok(TunnelReader {
            s,
            t,
            seq,
            q,
            q_scale: if qk == 0 { 1.0 } else { units::PA_PER_PSF },
            temp,
            temp_is_f: tk == 1,
            rho,
            v,
        })
    }

    /// The next sample, or `None` at the end of the file.
    pub fn next_sample(&mut self) -> Result<Option<TunnelSample>, RecordError> {
        if !self.s.advance()? {
            return Ok(None);
        }
        let t_s = self.s.check_time(self.t)?;
        let seq = match self.seq {
            Some(c) => Some(self.s.check_seq(c, t_s)?),
            None => None,
        };
        let q_pa = self.s.value(self.q)? * self.q_scale;
        let temp = self.s.value(self.temp)?;
        let t_k = if self.temp_is_f { units::degf_to_k(temp) } else { units::degc_to_k(temp) };
        if t_k <= 0.0 && !self.s.lenient {
            return Err(self.s.bad(self.temp, "a temperature above absolute zero"));
        }
        let rho_kgm3 = self.s.value(self.rho)?;
        if rho_kgm3 <= 0.0 && !self.s.lenient {
            return Err(self.s.bad(self.rho, "a positive density"));
        }
        let v_ms = match self.v {
            Some(c) => self.s.value(c)?,
            None => crate::air::speed_from_q(q_pa, rho_kgm3),
        };
        Ok(Some(TunnelSample { t_s, seq, q_pa, t_k, rho_kgm3, v_ms }))
    }

    /// Hand out non-finite and non-physical values (NaN, inf, T at or
    /// below 0 K, ρ at or below 0) instead of stopping at them, for a caller
    /// that rejects and counts non-physical samples (the reduction). `t_s`
    /// and `seq` are checked as always.
    pub fn lenient(mut self) -> TunnelReader {
        self.s.lenient = true;
        self
    }
    stream_accessors!();
}

impl Iterator for TunnelReader {
    type Item = Result<TunnelSample, RecordError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.next_sample().transpose()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tunnel_units_and_derived_speed() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("tunnel.csv");
        std::fs::write(&p, "t_s,q_psf,t_f,rho_kgm3\n0,1.0,32,1.2\n").unwrap();
        let mut r = TunnelReader::open(&p).unwrap();
        let s = r.next_sample().unwrap().unwrap();
        assert!((s.q_pa - 47.880_259).abs() < 1e-5);
        assert!((s.t_k - 273.15).abs() < 1e-12);
        assert!((s.v_ms - (2.0 * s.q_pa / 1.2f64).sqrt()).abs() < 1e-12);
        assert!(r.next_sample().unwrap().is_none());

        std::fs::write(&p, "t_s,q_pa,t_c\n0,1.0,20\n").unwrap();
        let e = TunnelReader::open(&p).err().unwrap().to_string();
        assert!(e.contains("tunnel.csv") && e.contains("`rho_kgm3`"), "{e}");
        std::fs::write(&p, "t_s,q_pa,t_c,rho_kgm3\n0,1.0,20,-1\n").unwrap();
        let e = TunnelReader::open(&p).unwrap().next_sample().unwrap_err().to_string();
        assert!(e.contains("positive density"), "{e}");
    }
}
