//! The tare: the sting's own load, subtracted at the model's q (eq. 3.10).
//!
//! The sting alone is run through the same set-points and reduced the same
//! way. Its body-frame forces and moments at the model point's q are found
//! by linear interpolation in q between the two bracketing tare points,
//! channel by channel. The interpolation's uncertainty has two parts: the
//! tare points' own standard errors, weighted, and the curvature the straight
//! line misses, estimated as |linear − quadratic through three neighbours|/√3.
//! A model point outside the tare's q range (by more than the 1 % a set-point
//! repeats to, [`RANGE_TOL`]) is extrapolated from the two end points, flagged, and given the whole extrapolated increment as an extra
//! uncertainty: never silently.

/// How far (relative) beyond the tare's end points a model point still counts
/// as inside its range: set-points repeat to about this, so the model's and
/// the tare's top point at the same set-point differ by this much either way.
pub(crate) const RANGE_TOL: f64 = 0.01;

/// One reduced point of a tare run.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TarePoint {
    /// Mean q, Pa.
    pub q_pa: f64,
    /// Drift-corrected body-frame Fx, Fy, Fz (N), Tx, Ty, Tz (N·m).
    pub ft: [f64; 6],
    /// Standard uncertainty of each (statistical and resolution).
    pub u: [f64; 6],
    /// Degrees of freedom of `u`.
    pub dof: f64,
}

/// How the tare at a model point was obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum TareStatus {
    /// Interpolated within the tare's q range.
    Interpolated,
    /// Extrapolated beyond the tare's q range (flagged).
    Extrapolated,
    /// No tare run: nothing subtracted (flagged).
    Missing,
}

impl TareStatus {
    /// The flag written in results.csv.
    pub fn as_str(self) -> &'static str {
        match self {
            TareStatus::Interpolated => "interpolated",
            TareStatus::Extrapolated => "extrapolated",
            TareStatus::Missing => "missing",
        }
    }
}

/// A tare run's points, sorted by q.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct TareCurve {
    /// The run the points come from.
    pub run_id: String,
    /// Points in increasing q.
    pub points: Vec<TarePoint>,
}

/// The tare at one q.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TareValue {
    /// Body-frame loads to subtract.
    pub ft: [f64; 6],
    /// Their standard uncertainty.
    pub u: [f64; 6],
    /// Degrees of freedom of `u`.
    pub dof: f64,
    /// How it was obtained.
    pub status: TareStatus,
}

/// Lagrange quadratic through three points, evaluated at x.
fn quadratic(x: f64, p: [(f64, f64); 3]) -> f64 {
    let [(x0, y0), (x1, y1), (x2, y2)] = p;
    y0 * (x - x1) * (x - x2) / ((x0 - x1) * (x0 - x2))
        + y1 * (x - x0) * (x - x2) / ((x1 - x0) * (x1 - x2))
        + y2 * (x - x0) * (x - x1) / ((x2 - x0) * (x2 - x1))
}

impl TareCurve {
    /// Build from points in any order.
    pub fn new(run_id: &str, mut points: Vec<TarePoint>) -> TareCurve {
        points.sort_by(|a, b| a.q_pa.total_cmp(&b.q_pa));
        points.dedup_by(|a, b| a.q_pa == b.q_pa);
        TareCurve { run_id: run_id.to_owned(), points }
    }

    /// The q range covered, Pa.
    pub fn q_range(&self) -> Option<(f64, f64)> {
        Some((self.points.first()?.q_pa, self.points.last()?.q_pa))
    }

    /// The tare at `q_pa`, channel by channel.
    pub fn at(&self, q_pa: f64) -> TareValue {
        let p = &self.points;
        match p.len() {
            0 => {
                return TareValue {
                    ft: [0.0; 6],
                    u: [0.0; 6],
                    dof: f64::INFINITY,
                    status: TareStatus::Missing,
                };
            }
            1 => {
                // One point: proportional to q through the wind-off zero.
                let k = q_pa / p[0].q_pa;
                let status = if (q_pa - p[0].q_pa).abs() < 1e-9 {
                    TareStatus::Interpolated
                } else {
                    TareStatus::Extrapolated
                };
                let ft = p[0].ft.map(|f| f * k);
                let u = std::array::from_fn(|i| (p[0].u[i] * k).hypot(ft[i] - p[0].ft[i]));
                return TareValue { ft, u, dof: p[0].dof, status };
            }
            _ => {}
        }
        // Segment [j, j+1] bracketing q (or the end segment).
        let j = match p.iter().position(|x| x.q_pa >= q_pa) {
            Some(0) => 0,
            Some(i) => i - 1,
            None => p.len() - 2,
        };
        let (a, b) = (p[j], p[j + 1]);
        let w1 = (q_pa - a.q_pa) / (b.q_pa - a.q_pa);
        let w0 = 1.0 - w1;
        let (lo, hi) = (p[0].q_pa * (1.0 - RANGE_TOL), p[p.len() - 1].q_pa * (1.0 + RANGE_TOL));
        let inside = (lo..=hi).contains(&q_pa);
        let beyond = !(0.0..=1.0).contains(&w1);
        let mut ft = [0.0; 6];
        let mut u = [0.0; 6];
        for ch in 0..6 {
            ft[ch] = w0 * a.ft[ch] + w1 * b.ft[ch];
            let mut u2 = (w0 * a.u[ch]).powi(2) + (w1 * b.u[ch]).powi(2);
            if p.len() >= 3 {
                let k = if j + 2 < p.len() { j } else { j - 1 };
                let quad = quadratic(q_pa, [k, k + 1, k + 2].map(|i| (p[i].q_pa, p[i].ft[ch])));
                u2 += ((ft[ch] - quad).abs() / 3f64.sqrt()).powi(2);
            }
            if beyond {
                let edge = if w1 < 0.0 { a.ft[ch] } else { b.ft[ch] };
                u2 += (ft[ch] - edge).powi(2);
            }
            u[ch] = u2.sqrt();
        }
        let dof = a.dof.min(b.dof);
        TareValue {
            ft,
            u,
            dof,
            status: if inside { TareStatus::Interpolated } else { TareStatus::Extrapolated },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pt(q: f64, f: f64) -> TarePoint {
        TarePoint { q_pa: q, ft: [f, 2.0 * f, 0.0, 0.0, 0.0, 0.0], u: [0.01; 6], dof: 30.0 }
    }

    #[test]
    fn interpolates_linearly_channel_by_channel() {
        let c = TareCurve::new("sting", vec![pt(200.0, 2.0), pt(100.0, 1.0), pt(400.0, 4.0)]);
        let v = c.at(150.0);
        assert_eq!(v.status, TareStatus::Interpolated);
        assert!((v.ft[0] - 1.5).abs() < 1e-12 && (v.ft[1] - 3.0).abs() < 1e-12);
        // A straight tare has no curvature term: u = √(0.5² + 0.5²)·0.01.
        assert!((v.u[0] - 0.01 * 0.5f64.sqrt()).abs() < 1e-12, "{:?}", v.u);
        assert_eq!(c.q_range(), Some((100.0, 400.0)));
    }

    #[test]
    fn curvature_raises_the_uncertainty() {
        // F = q²/1e4: linear interpolation between 100 and 200 at 150 misses by 0.25.
        let c = TareCurve::new("s", [100.0, 200.0, 300.0].iter().map(|&q| pt(q, q * q / 1e4)).collect());
        let v = c.at(150.0);
        assert!((v.ft[0] - 2.5).abs() < 1e-12);
        assert!(v.u[0] > 0.25 / 3f64.sqrt() * 0.99, "{}", v.u[0]);
    }

    #[test]
    fn outside_the_range_is_flagged() {
        let c = TareCurve::new("s", vec![pt(100.0, 1.0), pt(200.0, 2.0)]);
        // Within 1 % of the end: the same set-point, counted as inside.
        assert_eq!(c.at(201.0).status, TareStatus::Interpolated);
        let v = c.at(300.0);
        assert_eq!(v.status, TareStatus::Extrapolated);
        assert!((v.ft[0] - 3.0).abs() < 1e-12);
        assert!(v.u[0] >= 1.0, "the whole increment beyond the last point is uncertain");
        assert_eq!(TareCurve::default().at(100.0).status, TareStatus::Missing);
        let single = TareCurve::new("s", vec![pt(100.0, 1.0)]);
        assert_eq!(single.at(100.0).status, TareStatus::Interpolated);
        assert_eq!(single.at(200.0).status, TareStatus::Extrapolated);
    }
}
