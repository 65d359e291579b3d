//! Steady holds of dynamic pressure, found on the tunnel trace.
//!
//! The operator steps q through set-points and holds each (the thesis held
//! 30 s). A hold is where the tunnel is steady, with no trend whatever the
//! noise: at each 0.1 s bin, the mean of q over the 1.5 s before it and the
//! mean over the 1.5 s after it differ by at most the tunnel's steadiness
//! tolerance, max(`steady_tol_frac`·q, `steady_tol_pa`) at the 1 s running
//! mean q there (near the ends of the run, the two halves of the side there
//! is are compared). Interruptions shorter than 1 s between steady bins at
//! the same level are closed. Each steady stretch is then trimmed: first while the
//! running mean is still approaching the hold's level (the tail of the
//! first-order response), then by `settle_s` at each end. Stretches shorter
//! than `min_hold_s` are not points. The stretches with q below
//! `wind_off_q_pa` at the start and end of the run are the wind-off zero
//! windows.
//!
//! Where the operator marked the holds (`mark` events whose detail starts
//! with `start` and `end`), each marked window is one more point, flagged
//! as marked; the detected points stay. Only a run recorded with
//! `marks = "replace"` in its `run.toml` (`wtdaq acquire --marks replace`)
//! has its marked windows replace the detected points. A marked window whose
//! q is not steady by the test above (every bin of it) is kept, flagged
//! `marked-not-steady`, and said in a note.

use crate::config::TunnelConfig;
use crate::record::{EventKind, EventRow};

use super::bins::{TunnelBin, bin_index};

/// What a plateau is used for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlateauKind {
    /// Wind off (a zero window).
    WindOff,
    /// A steady point at or above the tunnel's minimum q.
    Point,
    /// A steady point below the tunnel's minimum q (discarded from results).
    BelowMinQ,
}

/// How a plateau was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlateauSource {
    /// Found on the q trace.
    Detected,
    /// Marked by the operator (`mark` events), and steady throughout.
    Marked,
    /// Marked by the operator, but q is not steady over the whole window.
    MarkedNotSteady,
}

impl PlateauSource {
    /// Its name in the tables and the console: `detected`, `marked` or
    /// `marked-not-steady` (as serialised).
    pub fn as_str(self) -> &'static str {
        match self {
            PlateauSource::Detected => "detected",
            PlateauSource::Marked => "marked",
            PlateauSource::MarkedNotSteady => "marked-not-steady",
        }
    }

    /// Whether the operator marked it.
    pub fn is_marked(self) -> bool {
        matches!(self, PlateauSource::Marked | PlateauSource::MarkedNotSteady)
    }
}

/// What the operator's marked windows do to the detected points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum MarkMode {
    /// Each marked window is an extra point; the detected points stay.
    #[default]
    Add,
    /// The marked windows replace the detected points (wind-off windows stay).
    Replace,
}

impl MarkMode {
    /// The run's mode from `run.toml`'s `marks` key (`add` when absent).
    pub fn of_meta(meta: &crate::record::RunMeta) -> MarkMode {
        match meta.extra.get(MARKS_KEY).and_then(|v| v.as_str()) {
            Some("replace") => MarkMode::Replace,
            _ => MarkMode::Add,
        }
    }

    /// `add` or `replace`.
    pub fn as_str(self) -> &'static str {
        match self {
            MarkMode::Add => "add",
            MarkMode::Replace => "replace",
        }
    }
}

/// The `run.toml` key that holds a run's [`MarkMode`].
pub const MARKS_KEY: &str = "marks";

/// A window of steady conditions, in whole bins.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Plateau {
    /// First bin.
    pub bin_start: usize,
    /// One past the last bin.
    pub bin_end: usize,
    /// Start time, s.
    pub t_start_s: f64,
    /// End time, s.
    pub t_end_s: f64,
    /// Mean q over the window, Pa.
    pub q_pa: f64,
    /// Use.
    pub kind: PlateauKind,
    /// Origin.
    pub source: PlateauSource,
}

impl Plateau {
    /// Length, s.
    pub fn duration_s(&self) -> f64 {
        self.t_end_s - self.t_start_s
    }
}

/// Mean q of bins a..b (NaN if they are empty).
fn mean_q(bins: &[TunnelBin], a: usize, b: usize) -> f64 {
    let (n, s) = bins[a..b].iter().fold((0u64, 0.0), |(n, s), x| (n + x.n as u64, s + x.sum_q_pa));
    s / n as f64
}

/// Centred running mean of q over `half` bins either side; NaN where no samples.
pub(crate) fn running_mean_q(bins: &[TunnelBin], half: usize) -> Vec<f64> {
    let n = bins.len();
    let mut cn = vec![0u64; n + 1];
    let mut cs = vec![0.0; n + 1];
    for (i, b) in bins.iter().enumerate() {
        cn[i + 1] = cn[i] + b.n as u64;
        cs[i + 1] = cs[i] + b.sum_q_pa;
    }
    (0..n)
        .map(|i| {
            let a = i.saturating_sub(half);
            let b = (i + half + 1).min(n);
            let k = cn[b] - cn[a];
            if k == 0 { f64::NAN } else { (cs[b] - cs[a]) / k as f64 }
        })
        .collect()
}

/// The plateaus of [`find_plateaus_explained`] without its notes (the unit
/// tests' shorthand).
#[cfg(test)]
fn find_plateaus(bins: &[TunnelBin], bin_s: f64, cfg: &TunnelConfig, events: &[EventRow]) -> Vec<Plateau> {
    find_plateaus_explained(bins, bin_s, cfg, events, MarkMode::Replace).0
}

/// Why a steady stretch ends short: the gap in the tunnel stream next to it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GapCut {
    /// It ends at a gap that starts at this time, s.
    EndsAtGap(f64),
    /// It starts after a gap that ends at this time, s.
    StartsAfterGap(f64),
}

/// What the plateau finder says about a steady stretch that made no
/// plateau, or about bad `mark` events.
#[derive(Debug, Clone, PartialEq)]
pub enum PlateauNote {
    /// A steady stretch with the wind on, too short once trimmed.
    StretchTooShort {
        /// Its level, Pa.
        q_pa: f64,
        /// Its start and end before trimming, s.
        t_s: (f64, f64),
        /// What is left after trimming, s.
        left_s: f64,
        /// The tunnel's `settle_s`, s.
        settle_s: f64,
        /// The tunnel's `min_hold_s`, s.
        min_hold_s: f64,
        /// The gap in the tunnel stream that cuts it, if one does.
        cut: Option<GapCut>,
    },
    /// A mark `start` followed by another `start` before any `end`.
    MarkStartBeforeNextStart {
        /// The unclosed start, s.
        start_s: f64,
        /// The next start, s.
        next_s: f64,
    },
    /// A mark `end` at or before its `start`.
    MarkInverted {
        /// The end, s.
        end_s: f64,
        /// The start, s.
        start_s: f64,
    },
    /// A mark `end` with no `start`.
    MarkEndWithoutStart {
        /// The end, s.
        end_s: f64,
    },
    /// A mark `start` never ended.
    MarkStartWithoutEnd {
        /// The start, s.
        start_s: f64,
    },
    /// A marked window reaching outside the run.
    MarkOutsideRun {
        /// The window, s.
        window_s: (f64, f64),
        /// The run's length, s.
        t_run_s: f64,
        /// It lies wholly outside, so it is ignored (else its part inside is used).
        ignored: bool,
    },
    /// A marked window whose q is not steady throughout (kept, flagged).
    MarkNotSteady {
        /// The window, s.
        window_s: (f64, f64),
        /// Lowest and highest 1 s running mean of q in it, Pa.
        q_range_pa: (f64, f64),
    },
    /// A marked window with no tunnel samples.
    MarkWithoutSamples {
        /// The window, s.
        window_s: (f64, f64),
    },
}

impl std::fmt::Display for PlateauNote {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PlateauNote::StretchTooShort { q_pa, t_s, left_s, settle_s, min_hold_s, cut } => {
                write!(
                    f,
                    "the steady stretch at q = {q_pa:.1} Pa ({:.2} psf) from {:.1} s to {:.1} s makes no point: \
                     {left_s:.1} s of it is left after trimming the approach and `settle_s` = {settle_s} s at each end, \
                     shorter than `min_hold_s` = {min_hold_s} s",
                    crate::units::pa_to_psf(*q_pa),
                    t_s.0,
                    t_s.1,
                )?;
                match cut {
                    Some(GapCut::EndsAtGap(t)) => {
                        write!(f, "; it ends at a gap in the tunnel stream at {t:.1} s")
                    }
                    Some(GapCut::StartsAfterGap(t)) => {
                        write!(f, "; it starts after a gap in the tunnel stream that ends at {t:.1} s")
                    }
                    None => Ok(()),
                }
            }
            PlateauNote::MarkStartBeforeNextStart { start_s, next_s } => write!(
                f,
                "the mark `start` at {start_s:.1} s has no `end` before the next `start` at {next_s:.1} s; it is ignored"
            ),
            PlateauNote::MarkInverted { end_s, start_s } => write!(
                f,
                "the mark `end` at {end_s:.1} s is not after its `start` at {start_s:.1} s (inverted); the window is ignored"
            ),
            PlateauNote::MarkEndWithoutStart { end_s } => {
                write!(f, "the mark `end` at {end_s:.1} s has no `start`; it is ignored")
            }
            PlateauNote::MarkStartWithoutEnd { start_s } => {
                write!(f, "the mark `start` at {start_s:.1} s has no `end`; it is ignored")
            }
            PlateauNote::MarkOutsideRun { window_s: (t0, t1), t_run_s, ignored } => write!(
                f,
                "the marked window {t0:.1} s to {t1:.1} s reaches outside the run (0 to {t_run_s:.1} s){}",
                if *ignored { "; it is ignored" } else { "; only its part inside is used" }
            ),
            PlateauNote::MarkNotSteady { window_s: (t0, t1), q_range_pa: (lo, hi) } => write!(
                f,
                "the marked window {t0:.1} s to {t1:.1} s is not steady (q from {lo:.1} to {hi:.1} Pa); \
                 it is kept as a point flagged marked-not-steady"
            ),
            PlateauNote::MarkWithoutSamples { window_s: (t0, t1) } => {
                write!(
                    f,
                    "the marked window {t0:.1} s to {t1:.1} s holds no tunnel samples; it makes no point"
                )
            }
        }
    }
}

/// A run's tunnel trace with what the plateau search derives from it once.
struct Trace<'a> {
    bins: &'a [TunnelBin],
    bin_s: f64,
    cfg: &'a TunnelConfig,
    /// Bins per second.
    per_s: usize,
    /// Half the 3 s window of the steady test, bins.
    half_w: usize,
    /// The 1 s running mean of q.
    smooth: Vec<f64>,
    /// Cumulative sample counts and q sums (window means).
    cn: Vec<u64>,
    cs: Vec<f64>,
}

impl<'a> Trace<'a> {
    fn new(bins: &'a [TunnelBin], bin_s: f64, cfg: &'a TunnelConfig) -> Trace<'a> {
        let n = bins.len();
        let per_s = (1.0 / bin_s).round().max(1.0) as usize;
        let smooth = running_mean_q(bins, per_s / 2);
        let half_w = (1.5 * per_s as f64).round() as usize;
        let mut cn = vec![0u64; n + 1];
        let mut cs = vec![0.0; n + 1];
        for (i, b) in bins.iter().enumerate() {
            cn[i + 1] = cn[i] + b.n as u64;
            cs[i + 1] = cs[i] + b.sum_q_pa;
        }
        Trace { bins, bin_s, cfg, per_s, half_w, smooth, cn, cs }
    }

    fn n(&self) -> usize {
        self.bins.len()
    }

    /// Mean q of bins a..b (NaN where empty).
    fn wmean(&self, a: usize, b: usize) -> f64 {
        let k = self.cn[b] - self.cn[a];
        if k == 0 { f64::NAN } else { (self.cs[b] - self.cs[a]) / k as f64 }
    }

    /// Whether bin i is steady: the mean of q over the 1.5 s before it and
    /// over the 1.5 s after it differ by less than the tolerance (no trend,
    /// whatever the noise).
    fn steady_at(&self, i: usize) -> bool {
        let (n, half_w) = (self.n(), self.half_w);
        let a = i.saturating_sub(half_w);
        let b = (i + half_w).min(n);
        let tol = self.cfg.steady_tolerance(self.smooth[i]);
        if b - i < half_w / 2 || i - a < half_w / 2 {
            // Too close to an end for a two-sided test: judge by the side there is.
            let (m1, m2) = if i - a < half_w / 2 {
                (self.wmean(i, (i + half_w / 2).min(n)), self.wmean((i + half_w / 2).min(n), b))
            } else {
                (self.wmean(a, a + (i - a) / 2), self.wmean(a + (i - a) / 2, i + 1))
            };
            return m1.is_finite() && m2.is_finite() && (m2 - m1).abs() <= tol;
        }
        let (m1, m2) = (self.wmean(a, i), self.wmean(i, b));
        let empty = self.bins[a..b].iter().any(|x| x.n == 0);
        !empty && m1.is_finite() && m2.is_finite() && (m2 - m1).abs() <= tol
    }

    /// The steady bins, short interruptions (< 1 s) of a steady stretch at
    /// the same level closed.
    fn steady(&self) -> Vec<bool> {
        let n = self.n();
        let smooth = &self.smooth;
        let mut steady: Vec<bool> = (0..n).map(|i| self.steady_at(i)).collect();
        let mut i = 0;
        while i < n {
            if steady[i] {
                i += 1;
                continue;
            }
            let a = i;
            while i < n && !steady[i] {
                i += 1;
            }
            if a > 0
                && i < n
                && i - a < self.per_s
                && (smooth[a - 1] - smooth[i]).abs() <= self.cfg.steady_tolerance(smooth[i])
            {
                steady[a..i].iter_mut().for_each(|s| *s = true);
            }
        }
        steady
    }

    /// The plateau of the steady stretch a0..b0, trimmed (the approach to
    /// its level, then `settle_s` at each end), or, if too little is left,
    /// the note saying so (`None` for a short wobble not worth saying).
    fn stretch(&self, a0: usize, b0: usize) -> Result<Plateau, Option<PlateauNote>> {
        let (n, cfg, smooth, bin_s) = (self.n(), self.cfg, &self.smooth, self.bin_s);
        let settle = (cfg.settle_s / bin_s).round() as usize;
        let min_bins = (cfg.min_hold_s / bin_s).ceil() as usize;
        // The wind-off windows at the very ends extend to the ends of the run.
        let touches_start = a0 <= self.half_w;
        let touches_end = b0 + self.half_w >= n;
        let level = {
            let mut v: Vec<f64> = smooth[a0..b0].to_vec();
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let tol = cfg.steady_tolerance(level);
        let (mut a, mut b) = (a0, b0);
        // Trim the tail of the approach to the level, then the settling margin.
        while a < b && (smooth[a] - level).abs() > tol / 2.0 {
            a += 1;
        }
        while b > a && (smooth[b - 1] - level).abs() > tol / 2.0 {
            b -= 1;
        }
        let windoff = level.abs() < cfg.wind_off_q_pa;
        if !(windoff && touches_start) {
            a += settle;
        } else {
            a = 0;
        }
        if !(windoff && touches_end) {
            b = b.saturating_sub(settle);
        } else {
            b = n;
        }
        let too_short = b <= a
            || b - a < min_bins.min(if windoff { 2 * self.per_s } else { min_bins })
            || (!windoff && b - a < min_bins);
        if too_short {
            // A stretch with the wind on that is steady for at least 1 s and
            // makes no point is said; short wobbles during a ramp are not.
            return Err((!windoff && b0 - a0 >= self.per_s).then(|| PlateauNote::StretchTooShort {
                q_pa: level,
                t_s: (a0 as f64 * bin_s, b0 as f64 * bin_s),
                left_s: b.saturating_sub(a) as f64 * bin_s,
                settle_s: cfg.settle_s,
                min_hold_s: cfg.min_hold_s,
                cut: self.gap_cut(a0, b0),
            }));
        }
        let mut p = window_of(self.bins, bin_s, cfg, a, b, PlateauSource::Detected);
        if windoff {
            p.kind = PlateauKind::WindOff;
        }
        Ok(p)
    }

    /// The gap in the tunnel stream that cuts the stretch a0..b0, if one does.
    fn gap_cut(&self, a0: usize, b0: usize) -> Option<GapCut> {
        let (bins, n) = (self.bins, self.n());
        // The steady test needs `half_w` whole bins either side, so a
        // stretch cut by a gap ends (or starts) up to 2·half_w from it.
        let reach = 2 * self.half_w + 1;
        let before = bins[a0.saturating_sub(reach)..a0].iter().rposition(|x| x.n == 0);
        let after = bins[b0..(b0 + reach).min(n)].iter().position(|x| x.n == 0);
        match (before, after) {
            (_, Some(k)) => Some(GapCut::EndsAtGap((b0 + k) as f64 * self.bin_s)),
            (Some(k), None) => {
                Some(GapCut::StartsAfterGap((a0.saturating_sub(reach) + k + 1) as f64 * self.bin_s))
            }
            _ => None,
        }
    }

    /// The detected plateaus, in time order, and the notes on stretches that made none.
    fn detected(&self) -> (Vec<Plateau>, Vec<PlateauNote>) {
        let n = self.n();
        let steady = self.steady();
        let (mut out, mut notes) = (Vec::new(), Vec::new());
        let mut i = 0;
        while i < n {
            if !steady[i] {
                i += 1;
                continue;
            }
            let a0 = i;
            while i < n && steady[i] {
                i += 1;
            }
            match self.stretch(a0, i) {
                Ok(p) => out.push(p),
                Err(note) => notes.extend(note),
            }
        }
        (out, notes)
    }

    /// Add the marked windows to `out` as points (or, with
    /// [`MarkMode::Replace`], put them in place of the detected points).
    fn apply_marks(
        &self,
        out: &mut Vec<Plateau>,
        events: &[EventRow],
        mode: MarkMode,
        notes: &mut Vec<PlateauNote>,
    ) {
        let (marked, mark_notes) = marked_windows_explained(events);
        notes.extend(mark_notes);
        let n = self.n();
        let t_run = n as f64 * self.bin_s;
        if marked.is_empty() {
            return;
        }
        if mode == MarkMode::Replace {
            // Keep the detected wind-off windows (zeros); the marks are the points.
            out.retain(|p| p.kind == PlateauKind::WindOff);
        }
        let steady = self.steady();
        for (t0, t1) in marked {
            if t0 < 0.0 || t1 > t_run {
                notes.push(PlateauNote::MarkOutsideRun {
                    window_s: (t0, t1),
                    t_run_s: t_run,
                    ignored: t0 >= t_run || t1 <= 0.0,
                });
            }
            let a = bin_index(t0, self.bin_s).min(n);
            let b = bin_index(t1, self.bin_s).min(n);
            if b <= a {
                continue;
            }
            let mut p = window_of(self.bins, self.bin_s, self.cfg, a, b, PlateauSource::Marked);
            if p.q_pa.is_finite() {
                if steady[a..b].iter().any(|s| !s) {
                    p.source = PlateauSource::MarkedNotSteady;
                    let q = self.smooth[a..b].iter().copied().filter(|q| q.is_finite());
                    let lo = q.clone().fold(f64::INFINITY, f64::min);
                    let hi = q.fold(f64::NEG_INFINITY, f64::max);
                    notes.push(PlateauNote::MarkNotSteady { window_s: (t0, t1), q_range_pa: (lo, hi) });
                }
                out.push(p);
            } else {
                notes.push(PlateauNote::MarkWithoutSamples { window_s: (t0, t1) });
            }
        }
        out.sort_by(|x, y| x.t_start_s.total_cmp(&y.t_start_s));
    }
}

/// Find the plateaus of a run's tunnel trace (and marks), in time order,
/// and say why each steady stretch of q with the
/// wind on that made no plateau was dropped (too short after trimming, cut
/// by a gap in the tunnel stream), and what is wrong with any `mark`
/// events (a start with no end, an end with no start, an end before its
/// start, a window outside the run).
pub(crate) fn find_plateaus_explained(
    bins: &[TunnelBin],
    bin_s: f64,
    cfg: &TunnelConfig,
    events: &[EventRow],
    marks: MarkMode,
) -> (Vec<Plateau>, Vec<PlateauNote>) {
    if bins.is_empty() {
        return (Vec::new(), marked_windows_explained(events).1);
    }
    let trace = Trace::new(bins, bin_s, cfg);
    let (mut out, mut notes) = trace.detected();
    trace.apply_marks(&mut out, events, marks, &mut notes);
    (out, notes)
}

/// The plateau of bins a..b, classified by its mean q.
fn window_of(
    bins: &[TunnelBin],
    bin_s: f64,
    cfg: &TunnelConfig,
    a: usize,
    b: usize,
    source: PlateauSource,
) -> Plateau {
    let q_pa = mean_q(bins, a, b);
    let kind = if q_pa < cfg.wind_off_q_pa {
        PlateauKind::WindOff
    } else if q_pa < cfg.min_q_pa() {
        PlateauKind::BelowMinQ
    } else {
        PlateauKind::Point
    };
    Plateau {
        bin_start: a,
        bin_end: b,
        t_start_s: a as f64 * bin_s,
        t_end_s: b as f64 * bin_s,
        q_pa,
        kind,
        source,
    }
}

/// Operator-marked windows: `mark` events whose detail starts with `start`
/// (or `begin`) open a window, `end` (or `stop`) closes it. With them, what
/// is wrong with the marks: a start with no end (or followed by another start), an end with no start, an end at
/// or before its start. Those marks make no window.
pub(crate) fn marked_windows_explained(events: &[EventRow]) -> (Vec<(f64, f64)>, Vec<PlateauNote>) {
    let mut out = Vec::new();
    let mut notes = Vec::new();
    let mut open: Option<f64> = None;
    for e in events.iter().filter(|e| e.kind == EventKind::Mark) {
        let d = e.detail.trim().to_ascii_lowercase();
        if d.starts_with("start") || d.starts_with("begin") {
            if let Some(t0) = open {
                notes.push(PlateauNote::MarkStartBeforeNextStart { start_s: t0, next_s: e.t_s });
            }
            open = Some(e.t_s);
        } else if d.starts_with("end") || d.starts_with("stop") {
            match open.take() {
                Some(t0) if e.t_s > t0 => out.push((t0, e.t_s)),
                Some(t0) => notes.push(PlateauNote::MarkInverted { end_s: e.t_s, start_s: t0 }),
                None => notes.push(PlateauNote::MarkEndWithoutStart { end_s: e.t_s }),
            }
        }
    }
    if let Some(t0) = open {
        notes.push(PlateauNote::MarkStartWithoutEnd { start_s: t0 });
    }
    (out, notes)
}

/// The opening and closing wind-off windows of a run, if it has them.
pub(crate) fn zero_windows(plateaus: &[Plateau], n_bins: usize) -> (Option<Plateau>, Option<Plateau>) {
    let first = plateaus.first().filter(|p| p.kind == PlateauKind::WindOff && p.bin_start == 0).copied();
    let last = plateaus
        .last()
        .filter(|p| p.kind == PlateauKind::WindOff && p.bin_end >= n_bins && Some(**p) != first)
        .copied();
    (first, last)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Tunnel bins of a stepped q trace with first-order response (τ = 1.5 s),
    /// 0.1 s bins, 100 samples each, a little deterministic ripple.
    fn stepped(steps: &[(f64, f64)]) -> Vec<TunnelBin> {
        let tau = 1.5;
        let mut q = 0.0f64;
        let mut out = Vec::new();
        let mut t = 0.0f64;
        for &(target, dur) in steps {
            let nb = (dur / 0.1) as usize;
            for _ in 0..nb {
                let mut b = TunnelBin::default();
                for k in 0..100 {
                    q += (target - q) * (0.001 / tau);
                    let ripple = 0.002 * q * ((t * 37.0).sin());
                    let v = q + ripple;
                    b.n += 1;
                    b.sum_t += t;
                    b.sum_q_pa += v;
                    let _ = k;
                    t += 0.001;
                }
                out.push(b);
            }
        }
        out
    }

    #[test]
    fn finds_holds_and_zeros() {
        let cfg = TunnelConfig::ncsu();
        let bins = stepped(&[(0.0, 15.0), (30.0, 30.0), (100.0, 30.0), (300.0, 30.0), (0.0, 15.0)]);
        let p = find_plateaus(&bins, 0.1, &cfg, &[]);
        let kinds: Vec<_> = p.iter().map(|p| p.kind).collect();
        assert_eq!(
            kinds,
            [
                PlateauKind::WindOff,
                PlateauKind::BelowMinQ,
                PlateauKind::Point,
                PlateauKind::Point,
                PlateauKind::WindOff
            ],
            "{p:#?}"
        );
        // Holds lie inside their set-point windows, settled: the 100 Pa hold is
        // 45..75 s; with τ = 1.5 s it is within 0.5 % after ~8 s.
        let h = p[2];
        assert!(h.t_start_s > 48.0 && h.t_start_s < 56.0, "{h:?}");
        assert!(h.t_end_s < 75.0 && h.t_end_s > 72.0, "{h:?}");
        assert!((h.q_pa - 100.0).abs() < 0.5, "{h:?}");
        assert!(h.duration_s() >= 15.0);
        let (z0, z1) = zero_windows(&p, bins.len());
        assert_eq!(z0.unwrap().bin_start, 0);
        assert_eq!(z1.unwrap().bin_end, bins.len());
    }

    #[test]
    fn short_holds_are_not_points() {
        let cfg = TunnelConfig::ncsu();
        let bins = stepped(&[(0.0, 12.0), (200.0, 4.0), (400.0, 40.0), (0.0, 12.0)]);
        let p = find_plateaus(&bins, 0.1, &cfg, &[]);
        let points: Vec<_> = p.iter().filter(|p| p.kind == PlateauKind::Point).collect();
        assert_eq!(points.len(), 1, "{p:#?}");
        assert!((points[0].q_pa - 400.0).abs() < 2.0);
    }

    /// Marks add a point; the detected ones stay. A window across a ramp is
    /// kept, flagged not steady, and said.
    #[test]
    fn marks_add_points_and_flag_an_unsteady_window() {
        let cfg = TunnelConfig::ncsu();
        let bins = stepped(&[(0.0, 15.0), (100.0, 30.0), (300.0, 30.0), (0.0, 15.0)]);
        let ev = |t: f64, d: &str| EventRow { t_s: t, kind: EventKind::Mark, detail: d.into() };
        let detected = find_plateaus_explained(&bins, 0.1, &cfg, &[], MarkMode::Add).0;
        let n_detected = detected.iter().filter(|p| p.kind == PlateauKind::Point).count();
        assert_eq!(n_detected, 2, "{detected:#?}");
        // One steady mark inside the 300 Pa hold, one across the 100 -> 300 Pa step.
        let events = vec![ev(40.0, "start"), ev(50.0, "end"), ev(60.0, "start"), ev(70.0, "end")];
        let (p, notes) = find_plateaus_explained(&bins, 0.1, &cfg, &events, MarkMode::Add);
        let pts: Vec<_> = p.iter().filter(|p| p.kind == PlateauKind::Point).collect();
        assert_eq!(pts.len(), 4, "{p:#?}");
        assert_eq!(pts.iter().filter(|p| p.source == PlateauSource::Detected).count(), 2);
        let across: Vec<_> = pts.iter().filter(|p| p.source == PlateauSource::MarkedNotSteady).collect();
        assert_eq!(across.len(), 1, "{p:#?}");
        assert!((across[0].t_start_s - 40.0).abs() < 1e-9, "{across:?}");
        assert_eq!(pts.iter().filter(|p| p.source == PlateauSource::Marked).count(), 1);
        let said: Vec<_> = notes.iter().filter(|n| matches!(n, PlateauNote::MarkNotSteady { .. })).collect();
        assert_eq!(said.len(), 1, "{notes:?}");
        assert!(said[0].to_string().contains("40.0 s to 50.0 s is not steady"), "{}", said[0]);
    }

    #[test]
    fn marks_replace_detected_points() {
        let cfg = TunnelConfig::ncsu();
        let bins = stepped(&[(0.0, 15.0), (100.0, 30.0), (300.0, 30.0), (0.0, 15.0)]);
        let ev = |t: f64, d: &str| EventRow { t_s: t, kind: EventKind::Mark, detail: d.into() };
        let events = vec![ev(25.0, "start hold 1"), ev(40.0, "end"), ev(41.0, "note: door open")];
        let p = find_plateaus(&bins, 0.1, &cfg, &events);
        let pts: Vec<_> = p.iter().filter(|p| p.kind != PlateauKind::WindOff).collect();
        assert_eq!(pts.len(), 1);
        assert_eq!(pts[0].source, PlateauSource::Marked);
        assert!((pts[0].t_start_s - 25.0).abs() < 1e-9 && (pts[0].t_end_s - 40.0).abs() < 1e-9);
        assert_eq!(p.first().unwrap().kind, PlateauKind::WindOff);
    }

    #[test]
    fn run_without_closing_zero() {
        let cfg = TunnelConfig::ncsu();
        let bins = stepped(&[(0.0, 15.0), (100.0, 30.0), (300.0, 30.0)]);
        let p = find_plateaus(&bins, 0.1, &cfg, &[]);
        let (z0, z1) = zero_windows(&p, bins.len());
        assert!(z0.is_some() && z1.is_none(), "{p:#?}");
    }

    #[test]
    fn steady_stretches_that_make_no_point_say_why() {
        let cfg = TunnelConfig::ncsu();
        // A 12 s hold at 200 Pa (τ = 1.5 s): steady for the last 4 s or so, under
        // 5 s once the approach and the settling are trimmed.
        let bins = stepped(&[(0.0, 12.0), (200.0, 12.0), (400.0, 30.0), (0.0, 12.0)]);
        let (p, notes) = find_plateaus_explained(&bins, 0.1, &cfg, &[], MarkMode::Replace);
        assert_eq!(p.iter().filter(|p| p.kind == PlateauKind::Point).count(), 1, "{p:#?}");
        assert_eq!(notes.len(), 1, "{notes:#?}");
        let PlateauNote::StretchTooShort { q_pa, left_s, min_hold_s, cut, .. } = notes[0] else {
            panic!("{notes:?}")
        };
        assert!(
            (190.0..210.0).contains(&q_pa) && left_s < 5.0 && min_hold_s == 5.0 && cut.is_none(),
            "{notes:?}"
        );
        let text = notes[0].to_string();
        assert!(
            text.starts_with("the steady stretch at q = 19")
                || text.starts_with("the steady stretch at q = 20"),
            "{text}"
        );
        assert!(text.contains("shorter than `min_hold_s` = 5 s"), "{text}");
        // A 30 s hold cut in two by a 20 s gap in the tunnel stream: pieces too short, the gap named.
        let mut bins = stepped(&[(0.0, 12.0), (300.0, 40.0), (0.0, 12.0)]);
        for b in &mut bins[250..450] {
            *b = TunnelBin::default();
        }
        let (p, notes) = find_plateaus_explained(&bins, 0.1, &cfg, &[], MarkMode::Replace);
        assert!(p.iter().all(|p| p.kind == PlateauKind::WindOff), "{p:#?}");
        let cuts: Vec<_> = notes
            .iter()
            .filter_map(|n| match n {
                PlateauNote::StretchTooShort { cut: Some(c), .. } => Some(*c),
                _ => None,
            })
            .collect();
        let near = |a: f64, b: f64| (a - b).abs() < 1e-9;
        assert!(cuts.iter().any(|c| matches!(c, GapCut::EndsAtGap(t) if near(*t, 25.0))), "{notes:#?}");
        assert!(cuts.iter().any(|c| matches!(c, GapCut::StartsAfterGap(t) if near(*t, 45.0))), "{notes:#?}");
        let all = notes.iter().map(ToString::to_string).collect::<Vec<_>>().join("\n");
        assert!(all.contains("ends at a gap in the tunnel stream at 25.0 s"), "{all}");
        assert!(all.contains("starts after a gap in the tunnel stream that ends at 45.0 s"), "{all}");
        // A clean run has nothing to say.
        let bins = stepped(&[(0.0, 15.0), (100.0, 30.0), (300.0, 30.0), (0.0, 15.0)]);
        assert!(find_plateaus_explained(&bins, 0.1, &cfg, &[], MarkMode::Replace).1.is_empty());
    }

    #[test]
    fn bad_marks_are_said() {
        let cfg = TunnelConfig::ncsu();
        let bins = stepped(&[(0.0, 15.0), (100.0, 30.0), (300.0, 30.0), (0.0, 15.0)]);
        let ev = |t: f64, d: &str| EventRow { t_s: t, kind: EventKind::Mark, detail: d.into() };
        let events = vec![
            ev(2.0, "end"),      // no start
            ev(20.0, "start a"), // followed by another start
            ev(25.0, "start b"),
            ev(40.0, "end b"), // a good window
            ev(50.0, "start c"),
            ev(45.0, "end c"), // inverted
            ev(80.0, "start d"),
            ev(500.0, "end d"),  // beyond the run's 90 s
            ev(85.0, "start e"), // never ended
        ];
        let (p, notes) = find_plateaus_explained(&bins, 0.1, &cfg, &events, MarkMode::Replace);
        assert_eq!(
            notes[..4],
            [
                PlateauNote::MarkEndWithoutStart { end_s: 2.0 },
                PlateauNote::MarkStartBeforeNextStart { start_s: 20.0, next_s: 25.0 },
                PlateauNote::MarkInverted { end_s: 45.0, start_s: 50.0 },
                PlateauNote::MarkStartWithoutEnd { start_s: 85.0 },
            ]
        );
        assert!(
            matches!(notes[4], PlateauNote::MarkOutsideRun { window_s: (80.0, 500.0), t_run_s, ignored: false }
                if (t_run_s - 90.0).abs() < 1e-9),
            "{notes:?}"
        );
        let all = notes.iter().map(ToString::to_string).collect::<Vec<_>>().join("\n");
        for want in [
            "the mark `end` at 2.0 s has no `start`",
            "the mark `start` at 20.0 s has no `end` before the next `start` at 25.0 s",
            "the mark `end` at 45.0 s is not after its `start` at 50.0 s (inverted)",
            "the marked window 80.0 s to 500.0 s reaches outside the run (0 to 90.0 s); only its part inside is used",
            "the mark `start` at 85.0 s has no `end`",
        ] {
            assert!(all.contains(want), "wanted `{want}` in\n{all}");
        }
        // The window from 80 s catches the end of the ramp down: kept, flagged, said.
        assert!(matches!(notes[5], PlateauNote::MarkNotSteady { window_s: (80.0, 500.0), .. }), "{all}");
        assert_eq!(notes.len(), 6, "{all}");
        let marked: Vec<_> = p.iter().filter(|p| p.source.is_marked()).collect();
        assert_eq!(marked.len(), 2, "{p:#?}");
        assert!((marked[0].t_start_s - 25.0).abs() < 1e-9 && (marked[1].t_end_s - 90.0).abs() < 1e-9);
    }
}
