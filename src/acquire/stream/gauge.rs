//! The gauge stage of a pipeline: bias, calibration and saturation.
//!
//! A gauge stream (`format=gauge-text` or `gauge-frames`) carries raw bridge
//! volts. Its [`GaugeStage`] holds the stream's calibration and its bias
//! state, so a pipeline either has both or is not a gauge pipeline: there is
//! no calibration to look up and find missing.
//!
//! The bias state machine: with `bias=start` the first
//! [`BIAS_SECONDS`](crate::calibration::BIAS_SECONDS) of samples are held, their mean
//! ([`WindOffBias`], shared with the importers) becomes the bias (a `bias` event, and `run.toml` through
//! [`Msg::Bias`]), and the held samples are then calibrated with it; with
//! `bias=none` the bias is zero from the start. Each axis is watched for
//! loads at or beyond its rating: one `saturation` event per episode, with
//! its sample count.

use std::sync::Arc;

use super::{Event, Msg, Pipeline};
use crate::acquire::status::StreamStats;
use crate::acquire::uri::BiasMode;
use crate::calibration::{AXES, Bias, Calibration, WindOffBias, bias_samples};
use crate::protocol::gauge::GaugeReading;
use crate::record::{EventKind, LoadcellSample};

/// A gauge stream's calibration and how it is biased.
#[derive(Debug, Clone)]
pub struct GaugeCal {
    /// The `.cal` file, loaded.
    pub cal: Arc<Calibration>,
    /// `bias=start` or `bias=none`.
    pub bias: BiasMode,
}

enum BiasState {
    /// Holding the first samples until `need` have come.
    Collecting { need: usize, held: Vec<(u64, f64, GaugeReading)> },
    /// The bias in use.
    Ready(Bias),
}

/// The gauge stage's state, owned by the pipeline of a gauge stream.
pub(super) struct GaugeStage {
    cal: Arc<Calibration>,
    bias: BiasState,
    need: usize,
    max_si: [f64; 6],
    saturation: [Option<(f64, u64)>; 6],
}

impl GaugeStage {
    pub(super) fn new(g: GaugeCal, rate_hz: f64) -> GaugeStage {
        let need = bias_samples(rate_hz);
        let bias = match g.bias {
            BiasMode::Start => BiasState::Collecting { need, held: Vec::new() },
            BiasMode::None => BiasState::Ready(Bias::zero()),
        };
        GaugeStage { max_si: g.cal.max_si(), cal: g.cal, bias, need, saturation: [None; 6] }
    }
}

impl Pipeline {
    /// One gauge sample, in order and stamped.
    pub(super) fn gauge(&mut self, out: u64, t_s: f64, g: GaugeReading) {
        let Some(stage) = self.gauge.as_mut() else {
            // Only a gauge decoder makes gauge readings, and a gauge address
            // always has a calibration; a source that breaks that loses the sample, counted.
            StreamStats::add(&self.stats.bad_records, 1);
            let name = self.name();
            self.event(
                t_s,
                EventKind::BadRecord,
                format!("{name}: seq {out} dropped: gauge volts on a stream with no calibration"),
            );
            return;
        };
        match &mut stage.bias {
            BiasState::Collecting { need, held } => {
                held.push((out, t_s, g));
                if held.len() >= *need {
                    self.finish_bias();
                }
            }
            BiasState::Ready(b) => {
                let (b, cal) = (*b, stage.cal.clone());
                self.calibrated(&cal, &b, out, t_s, &g);
            }
        }
    }

    /// Average what is held into the bias and calibrate the held samples with it.
    pub(super) fn finish_bias(&mut self) {
        let Some(stage) = self.gauge.as_mut() else { return };
        let BiasState::Collecting { held, .. } = &mut stage.bias else { return };
        let held = std::mem::take(held);
        let (cal, need) = (stage.cal.clone(), stage.need);
        let Some(w) = WindOffBias::of(&cal, held.iter().map(|(_, _, g)| (&g.gauges_v, g.thermistor_v)))
        else {
            return;
        };
        let b = w.bias;
        let t0 = held.first().map_or(self.last_t, |h| h.1);
        self.event(t0, EventKind::Bias, w.describe(held.len() < need));
        self.bias_msg =
            Some(Msg::Bias { gauges_v: w.mean_v, thermistor_v: w.thermistor_v, samples: w.samples });
        if let Some(stage) = self.gauge.as_mut() {
            stage.bias = BiasState::Ready(b);
        }
        for (out, t_s, g) in held {
            self.calibrated(&cal, &b, out, t_s, &g);
        }
    }

    fn calibrated(&mut self, cal: &Calibration, b: &Bias, out: u64, t_s: f64, g: &GaugeReading) {
        let ft = cal.convert(&g.gauges_v, g.thermistor_v, b);
        if let Some(i) = ft.iter().position(|v| !v.is_finite()) {
            // Finite volts can still overflow through the calibration (a
            // thermistor far out of range): drop and count, as at ingest.
            StreamStats::add(&self.stats.bad_records, 1);
            let name = self.name();
            self.event(
                t_s,
                EventKind::BadRecord,
                format!("{name}: seq {out} dropped: calibrated {} is not a finite number", AXES[i]),
            );
            return;
        }
        for i in 0..6 {
            let Some(stage) = self.gauge.as_mut() else { break };
            let sat = ft[i].abs() >= stage.max_si[i];
            match (&mut stage.saturation[i], sat) {
                (Some((_, n)), true) => *n += 1,
                (s @ None, true) => *s = Some((t_s, 1)),
                (Some(_), false) => self.end_saturation(i),
                (None, false) => {}
            }
        }
        self.loadcell.push(LoadcellSample { t_s, seq: out, ft, status: None, gauges_v: Some(g.gauges_v) });
    }

    /// Close axis `i`'s saturation episode, if one is open, with its event.
    pub(super) fn end_saturation(&mut self, i: usize) {
        let Some(stage) = self.gauge.as_mut() else { return };
        let max = stage.max_si[i];
        if let Some((t0, n)) = stage.saturation[i].take() {
            StreamStats::add(&self.stats.saturations, 1);
            let unit = if i < 3 { "N" } else { "N·m" };
            self.events.push(Event {
                t_s: t0,
                kind: EventKind::Saturation,
                detail: format!(
                    "{}: {} at or beyond its rated load ({max} {unit}) for {n} samples",
                    self.name(),
                    AXES[i]
                ),
            });
        }
    }

    /// At the end: a bias still being collected is taken from what came,
    /// or, if nothing came, said not to have been taken.
    pub(super) fn finish_gauge(&mut self) {
        let Some(stage) = self.gauge.as_mut() else { return };
        match &stage.bias {
            BiasState::Collecting { held, .. } if held.is_empty() => {
                // Nothing to average: no bias is claimed, none is written.
                let t = self.last_t;
                self.events.push(Event {
                    t_s: t,
                    kind: EventKind::Bias,
                    detail: format!("{}: no gauge samples arrived, so no bias was taken", self.name()),
                });
            }
            BiasState::Collecting { .. } => self.finish_bias(),
            BiasState::Ready(_) => {}
        }
        for i in 0..6 {
            self.end_saturation(i);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::acquire::clock::RunClock;
    use crate::acquire::source::Reading;
    use crate::acquire::stream::{StreamCfg, StreamKind};
    use std::time::{Duration, Instant};

    const TC: &str = r#"<FTSensor Serial="T" BodyStyle="B" NumGages="6" CalFileVersion="1.1">
<Calibration ForceUnits="N" TorqueUnits="N-m" DistUnits="m">
<UserAxis Name="Fx" values="10 1 0 0 0 0" max="100"/><UserAxis Name="Fy" values="0 10 0 0 0 0" max="100"/>
<UserAxis Name="Fz" values="0 0 20 0 0 0" max="100"/><UserAxis Name="Tx" values="0 0 0 1 0 0" max="10"/>
<UserAxis Name="Ty" values="0 0 0 0 1 0" max="10"/><UserAxis Name="Tz" values="0 0 0 0 0 1" max="10"/>
<BiasSlope values="0.01 -0.02 0.005 0 0.015 -0.01"/><GainSlope values="0.002 0.001 -0.003 0.004 0 0.002"/>
<Thermistor value="1.25"/></Calibration></FTSensor>"#;

    #[test]
    fn gauge_streams_are_biased_at_start_and_temperature_compensated() {
        let cal = Arc::new(Calibration::parse(TC, "tc.cal").unwrap());
        let tc = cal.temp_comp.unwrap();
        // ATI's drift model: a bridge at thermistor volts T reads
        // G = g·(1 − GS·ΔT) − BS·ΔT for a true gauge g.
        let raw = |g: [f64; 6], t: f64| -> [f64; 6] {
            let dt = t - tc.thermistor_v;
            std::array::from_fn(|i| g[i] * (1.0 - tc.gain_slope[i] * dt) - tc.bias_slope[i] * dt)
        };
        let zero = [0.02, -0.01, 0.03, 0.0, 0.01, 0.02];
        let load = [0.5, 0.2, 1.0, 0.3, -0.2, 0.1];
        let stats = Arc::new(StreamStats::default());
        let cfg = StreamCfg {
            kind: StreamKind::Loadcell,
            rate_hz: 100.0,
            window: 64,
            gauge: Some(GaugeCal { cal: cal.clone(), bias: BiasMode::Start }),
            connect_timeout: Duration::from_secs(1),
            stall_timeout: Duration::from_secs(1),
        };
        let mut p = Pipeline::new(cfg, RunClock::new(), stats);
        // 0.5 s of wind-off at 1.30 V, then the load on a bridge warmed to 1.60 V.
        let mut r: Vec<Reading> = (0..50)
            .map(|k| {
                Reading::Gauge(GaugeReading { seq: k, gauges_v: raw(zero, 1.30), thermistor_v: Some(1.30) })
            })
            .chain((50..60).map(|k| {
                Reading::Gauge(GaugeReading { seq: k, gauges_v: raw(load, 1.60), thermistor_v: Some(1.60) })
            }))
            .collect();
        p.ingest(&mut r, Instant::now());
        assert_eq!(p.loadcell.len(), 60);
        let m = cal.matrix_si();
        for s in &p.loadcell[..50] {
            assert!(s.ft.iter().all(|v| v.abs() < 1e-12), "wind-off reads zero: {:?}", s.ft);
        }
        for s in &p.loadcell[50..] {
            for i in 0..6 {
                let want: f64 = (0..6).map(|j| m[(i, j)] * (load[j] - zero[j])).sum();
                assert!((s.ft[i] - want).abs() < 1e-12, "axis {i}: {} vs {want}", s.ft[i]);
            }
            assert_eq!(s.gauges_v, Some(raw(load, 1.60)));
        }
        match p.bias_msg.take() {
            Some(Msg::Bias { thermistor_v: Some(t), samples: 50, .. }) => assert!((t - 1.30).abs() < 1e-12),
            other => panic!("{other:?}"),
        }
    }
}
