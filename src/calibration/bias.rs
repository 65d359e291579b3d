//! The wind-off bias, taken the one way acquisition and import share.
//!
//! A gauge stream is biased with the wind off: the first
//! [`BIAS_SECONDS`] of gauge readings are averaged, gauge by gauge (and the
//! thermistor, when every reading has one), and that mean becomes the
//! [`Bias`] subtracted in gauge space before the matrix. Acquisition's gauge
//! stage and every importer of gauge volts call these functions, so a run
//! recorded live and the same volts imported from a file give the same forces.

use super::{Bias, Calibration};

/// Seconds of wind-off gauge readings averaged for a `start` bias.
pub const BIAS_SECONDS: f64 = 0.5;

/// How many readings at `rate_hz` make the [`BIAS_SECONDS`] window (at least one).
pub fn bias_samples(rate_hz: f64) -> usize {
    ((BIAS_SECONDS * rate_hz).round() as usize).max(1)
}

/// The mean of the wind-off readings and the bias it gives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindOffBias {
    /// The bias to subtract.
    pub bias: Bias,
    /// The mean gauge volts.
    pub mean_v: [f64; 6],
    /// The mean thermistor volts, when every reading had one.
    pub thermistor_v: Option<f64>,
    /// Readings averaged.
    pub samples: usize,
}

impl WindOffBias {
    /// The bias of `readings` (gauge volts and thermistor volts) under `cal`;
    /// `None` if there are none.
    pub fn of<'a>(
        cal: &Calibration,
        readings: impl IntoIterator<Item = (&'a [f64; 6], Option<f64>)>,
    ) -> Option<WindOffBias> {
        let mut sum = [0.0; 6];
        let (mut n, mut therm_sum, mut therm_all) = (0usize, 0.0, true);
        for (g, t) in readings {
            for i in 0..6 {
                sum[i] += g[i];
            }
            match t {
                Some(t) => therm_sum += t,
                None => therm_all = false,
            }
            n += 1;
        }
        if n == 0 {
            return None;
        }
        let k = n as f64;
        let mean_v = sum.map(|s| s / k);
        let thermistor_v = therm_all.then_some(therm_sum / k);
        Some(WindOffBias { bias: cal.bias_from(mean_v, thermistor_v), mean_v, thermistor_v, samples: n })
    }

    /// The `bias` event's text: `gauge bias, mean of N samples at wind-off…: [V, …] V`;
    /// `short` says the data ended before the window did.
    pub fn describe(&self, short: bool) -> String {
        let short = if short { " (the run ended before 0.5 s of data)" } else { "" };
        format!(
            "gauge bias, mean of {} samples at wind-off{short}: [{}] V{}",
            self.samples,
            self.mean_v.iter().map(|v| format!("{v:.6}")).collect::<Vec<_>>().join(", "),
            self.thermistor_v.map_or(String::new(), |t| format!(", thermistor {t:.6} V"))
        )
    }
}
