//! The balance as the planner sees it: a six-axis load cell's range and
//! resolution per axis, from thesis Table 3.2 or from a calibration file's
//! `max`, so a plan can say which set-points the balance resolves.

use super::{AXIS_NAMES, PlanError};
use crate::calibration::Calibration;
use serde::Serialize;

/// A six-axis load cell as the planner sees it: ranges and resolutions per
/// axis, SI (N for Fx..Fz, N·m for Tx..Tz).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoadCell {
    /// What it is and where the figures come from.
    pub name: String,
    /// Sensing range per axis (±), N and N·m.
    pub range_si: [f64; 6],
    /// Resolution (one count of the smallest change it reports) per axis, N and N·m.
    pub resolution_si: [f64; 6],
}

impl LoadCell {
    /// Thesis Table 3.2: ATI Gamma IP65 (SI-130-10): ranges Fx, Fy 130 N,
    /// Fz 400 N, Tx..Tz 10 N·m; resolutions 1/40 N, 1/40 N, 1/20 N, 1/800 N·m.
    pub fn gamma_ip65_table_3_2() -> LoadCell {
        LoadCell {
            name: "ATI Gamma IP65 SI-130-10 (thesis Table 3.2)".into(),
            range_si: [130.0, 130.0, 400.0, 10.0, 10.0, 10.0],
            resolution_si: [1.0 / 40.0, 1.0 / 40.0, 1.0 / 20.0, 1.0 / 800.0, 1.0 / 800.0, 1.0 / 800.0],
        }
    }

    /// A load cell known by its ranges alone (a `.cal` file's per-axis `max`,
    /// in SI). Resolutions are Table 3.2's scaled by the ratio of ranges, axis
    /// by axis: a Gamma's resolution is a fixed fraction of its calibrated
    /// range (ATI rates SI-65-5 at 1/80 N and SI-32-2.5 at 1/160 N against
    /// SI-130-10's 1/40 N), and we assume the same of any other sensor.
    pub fn from_ranges(name: String, range_si: [f64; 6]) -> Result<LoadCell, PlanError> {
        let t = Self::gamma_ip65_table_3_2();
        let mut resolution_si = [0.0; 6];
        for i in 0..6 {
            if !(range_si[i].is_finite() && range_si[i] > 0.0) {
                return Err(PlanError::LoadCellRange { name, axis: AXIS_NAMES[i], found: range_si[i] });
            }
            resolution_si[i] = t.resolution_si[i] * range_si[i] / t.range_si[i];
        }
        Ok(LoadCell { name, range_si, resolution_si })
    }

    /// The load cell of an ATI calibration file: its per-axis `max` (converted
    /// from the file's force and torque units to SI) are the ranges, and the
    /// resolutions are scaled from Table 3.2 as in [`LoadCell::from_ranges`].
    pub fn from_calibration(cal: &Calibration) -> Result<LoadCell, PlanError> {
        let name = format!(
            "ATI {} {} serial {} ({}: ranges from `max` in {}/{}, resolution scaled from Table 3.2)",
            cal.body_style,
            cal.part_number,
            cal.serial,
            cal.path.display(),
            cal.force_unit,
            cal.torque_unit
        );
        Self::from_ranges(name, cal.max_si())
    }
}
