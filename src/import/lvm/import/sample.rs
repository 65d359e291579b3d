//! One row of mapped channels as one sample of the run.
//!
//! Each mapped channel's value is checked (present, finite; a status word
//! whole and 32-bit), scaled to SI by its target, and the sample written to
//! the stream: a [`LoadcellSample`] or a [`TunnelSample`] (whose speed,
//! unless mapped, follows from q and density).

use super::map::{Plan, Target};
use super::{Cx, ImportError, Stream};
use crate::import::lvm::{Row, SegmentHeader};
use crate::record::{LoadcellSample, RunWriter, TunnelSample};
use crate::units;

/// The mapped quantities of one row, in SI.
#[derive(Debug, Default)]
struct Values {
    ft: [f64; 6],
    gauges_v: [f64; 6],
    status: Option<u32>,
    q_pa: f64,
    t_k: f64,
    rho_kgm3: f64,
    v_ms: Option<f64>,
}

/// A channel's value is unusable: `what` follows "is".
fn bad_value(cx: &Cx, line: u64, channel: &str, col: &str, what: String) -> ImportError {
    cx.at(line, format!("channel `{channel}` (column {col}) is {what}"))
}

/// The mapped values of `row` (channels `chans` of `seg`, in plan order).
fn values(
    cx: &Cx,
    plan: &Plan,
    seg: &SegmentHeader,
    chans: &[usize],
    row: &Row,
) -> Result<Values, ImportError> {
    let mut out = Values::default();
    for ((col, t), &c) in plan.targets.iter().zip(chans) {
        let name = &seg.channels[c].name;
        let val = match row.values[c] {
            Some(v) if v.is_finite() => v,
            Some(v) => {
                return Err(bad_value(
                    cx,
                    row.line,
                    name,
                    col,
                    format!("{v}; the run format needs finite numbers"),
                ));
            }
            None => {
                let what = "empty; the run format has no missing values".to_owned();
                return Err(bad_value(cx, row.line, name, col, what));
            }
        };
        match *t {
            Target::Ft(i, k) => out.ft[i] = val * k,
            Target::Gauge(i) => out.gauges_v[i] = val,
            Target::Status => {
                if val < 0.0 || val.fract() != 0.0 || val > u32::MAX as f64 {
                    let what = format!("{val}; expected a 32-bit status word");
                    return Err(bad_value(cx, row.line, name, "status", what));
                }
                out.status = Some(val as u32)
            }
            Target::Q(k) => out.q_pa = val * k,
            Target::Temp(f) => out.t_k = if f { units::degf_to_k(val) } else { units::degc_to_k(val) },
            Target::Rho => out.rho_kgm3 = val,
            Target::V => out.v_ms = Some(val),
        }
    }
    Ok(out)
}

/// Where one sample comes from and what it is.
pub(super) struct SampleAt<'a> {
    /// The segment.
    pub seg: &'a SegmentHeader,
    /// The mapped channels, in plan order.
    pub chans: &'a [usize],
    /// The row.
    pub row: &'a Row,
    /// Its time, s.
    pub t_s: f64,
    /// Its sequence number.
    pub seq: u64,
}

/// Write the sample `at` to `w`.
pub(super) fn write(cx: &Cx, plan: &Plan, w: &mut RunWriter, at: &SampleAt) -> Result<(), ImportError> {
    let v = values(cx, plan, at.seg, at.chans, at.row)?;
    match cx.opts.stream {
        Stream::Loadcell => w.loadcell(&LoadcellSample {
            t_s: at.t_s,
            seq: at.seq,
            ft: v.ft,
            status: v.status,
            gauges_v: plan.gauges.then_some(v.gauges_v),
        })?,
        Stream::Tunnel => {
            if v.t_k <= 0.0 || v.rho_kgm3 <= 0.0 {
                return Err(cx.at(
                    at.row.line,
                    format!("temperature {} K and density {} kg/m³ must both be positive", v.t_k, v.rho_kgm3),
                ));
            }
            w.tunnel(&TunnelSample {
                t_s: at.t_s,
                seq: Some(at.seq),
                q_pa: v.q_pa,
                t_k: v.t_k,
                rho_kgm3: v.rho_kgm3,
                v_ms: v.v_ms.unwrap_or_else(|| crate::air::speed_from_q(v.q_pa, v.rho_kgm3)),
            })?
        }
    }
    Ok(())
}
