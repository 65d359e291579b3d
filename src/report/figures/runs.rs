//! The diagnostic figures: one run's q and forces against time (plateaus,
//! zero line, gaps, events, saturation) and the sting's tare against q.

use super::*;
use crate::record::EventKind;
use plotters::element::{Drawable, PointCollection};
use plotters_backend::{BackendCoord, DrawingErrorKind};

/// Bins merged `m` at a time, so a long run plots at most a few thousand points.
pub(super) fn merged_means(bins: &[LoadcellBin], max_points: usize) -> Vec<Option<(f64, [f64; 6])>> {
    let m = bins.len().div_ceil(max_points.max(1)).max(1);
    bins.chunks(m)
        .map(|c| {
            let n: u64 = c.iter().map(|b| b.n as u64).sum();
            if n == 0 {
                return None;
            }
            let t = c.iter().map(|b| b.sum_t).sum::<f64>() / n as f64;
            let f = std::array::from_fn(|i| c.iter().map(|b| b.sum[i]).sum::<f64>() / n as f64);
            Some((t, f))
        })
        .collect()
}

/// Split a series at its holes (empty bins) so gaps are not bridged by lines.
pub(super) fn runs_of(points: &[Option<(f64, f64)>]) -> Vec<Vec<(f64, f64)>> {
    let mut out = vec![];
    let mut cur = vec![];
    for p in points {
        match p {
            Some(p) if p.1.is_finite() => cur.push(*p),
            _ => {
                if !cur.is_empty() {
                    out.push(std::mem::take(&mut cur));
                }
            }
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

pub(super) const MAX_TRACE_POINTS: usize = 3000;

pub(super) fn shade<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    run: &RunReduction,
    y0: f64,
    y1: f64,
) -> DResult<DB> {
    for p in &run.plateaus {
        let c = match p.kind {
            PlateauKind::Point => style::SHADE_POINT,
            PlateauKind::WindOff => style::SHADE_ZERO,
            PlateauKind::BelowMinQ => style::SHADE_LOW,
        };
        chart.draw_series(std::iter::once(Rectangle::new(
            [(p.t_start_s, y0), (p.t_end_s, y1)],
            c.mix(0.22).filled(),
        )))?;
    }
    Ok(())
}

/// Gaps closer than this on the time axis are one mark, px.
pub(super) const GAP_MERGE_PX: i32 = 4;
/// More gaps than this and they are drawn as a rug along the bottom edge
/// (short ticks, bands where they merge) instead of lines through the plot.
pub(super) const GAP_LINES_MAX: usize = 20;
/// Height of the gap rug's ticks, px.
const RUG_PX: i32 = 18;
/// The longest event label drawn on the figure, characters.
const EVENT_LABEL_CHARS: usize = 24;

/// Times of gaps, merged: (first, last, number of gaps) of each group of
/// gaps that lie within [`GAP_MERGE_PX`] of each other on the time axis.
pub(super) fn merge_gaps(mut times: Vec<f64>, px_per_s: f64) -> Vec<(f64, f64, usize)> {
    times.retain(|t| t.is_finite());
    times.sort_by(f64::total_cmp);
    let mut out: Vec<(f64, f64, usize)> = Vec::new();
    let merge_s = GAP_MERGE_PX as f64 / px_per_s.max(1e-12);
    for t in times {
        match out.last_mut() {
            Some(g) if t - g.1 <= merge_s => {
                g.1 = t;
                g.2 += 1;
            }
            _ => out.push((t, t, 1)),
        }
    }
    out
}

pub(super) fn marks<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    run: &RunReduction,
    sat: &[f64],
    y0: f64,
    y1: f64,
    with_legend: bool,
) -> DResult<DB> {
    // Start and stop are the frame's edges: not drawn. Every other event is
    // a line, labelled with its kind (in the top panel).
    let shown = |k: &EventKind| !matches!(k, EventKind::Gap | EventKind::Start | EventKind::Stop);
    let evs: Vec<(f64, String)> = run
        .events
        .iter()
        .filter(|e| shown(&e.kind))
        .map(|e| (e.t_s, escape(&typeset::cap(e.kind.as_str(), EVENT_LABEL_CHARS))))
        .collect();
    let ev: Vec<f64> = evs.iter().map(|e| e.0).collect();
    let a = chart.draw_series(
        ev.iter().map(|&t| PathElement::new(vec![(t, y0), (t, y1)], style::EVENT.stroke_width(1))),
    )?;
    if with_legend && !ev.is_empty() {
        let kinds: Vec<String> = run
            .inventory
            .event_counts
            .iter()
            .filter(|(k, _)| shown(&EventKind::from(k.as_str())))
            .map(|(k, n)| format!("{} {n}", escape(&typeset::cap(k, EVENT_LABEL_CHARS))))
            .collect();
        let mut text = kinds.iter().take(4).cloned().collect::<Vec<_>>().join(", ");
        if kinds.len() > 4 {
            text.push_str(&format!(" and {} more kinds", kinds.len() - 4));
        }
        a.label(format!("events: {text}")).legend(|(x, y)| {
            PathElement::new(vec![(x + 15, y - 12), (x + 15, y + 12)], style::EVENT.stroke_width(2))
        });
    }
    let (xr, _) = chart.plotting_area().get_pixel_range();
    if with_legend {
        // Labels in up to three staggered rows so that neighbours do not
        // overprint, each right of its line, or left of it where it would
        // leave the plot.
        let lab = style::text(style::TICK_PX * 0.8).color(&style::EVENT);
        let mut last: [i32; 3] = [i32::MIN; 3];
        let mut labels = Vec::new();
        for (t, k) in evs.iter().take(60) {
            let (px, _) = chart.backend_coord(&(*t, y0));
            let w = chart.plotting_area().estimate_text_size(k, &lab).map_or(0, |s| s.0 as i32);
            let dx = if px + 5 + w <= xr.end { 5 } else { -5 - w };
            if px + dx < xr.start {
                continue;
            }
            let Some(row) = (0..3).find(|&r| px + dx > last[r] + 4) else { continue };
            last[row] = px + dx + w;
            labels.push(
                EmptyElement::at((*t, y0)) + Text::new(k.clone(), (dx, -34 - 26 * row as i32), lab.clone()),
            );
        }
        chart.draw_series(labels)?;
    }
    let mut gaps: Vec<f64> = run.loadcell.gaps.iter().chain(run.tunnel.gaps.iter()).map(|g| g.t_s).collect();
    gaps.extend(run.events.iter().filter(|e| e.kind == EventKind::Gap).map(|e| e.t_s));
    let n_gaps = gaps.len();
    let (t0, t1) = (chart.x_range().start, chart.x_range().end);
    let px_per_s = (xr.end - xr.start) as f64 / (t1 - t0).max(1e-12);
    let groups = merge_gaps(gaps, px_per_s);
    let rug = n_gaps > GAP_LINES_MAX;
    let h = chart_height(chart);
    // A mark per group: a line (a band where merged gaps spread) through
    // the plot; with hundreds of gaps a rug of short ticks along the bottom
    // edge instead, so the data stays readable.
    let a = chart.draw_series(groups.iter().map(|&(a, b, _)| {
        let w = ((b - a) * px_per_s).round() as i32;
        let fill = if w > 3 { style::GAP.mix(0.45).filled() } else { style::GAP.filled() };
        if rug {
            EmptyElement::at((a, y0)) + Rectangle::new([(0, -RUG_PX), (w.max(2), 0)], fill)
        } else {
            EmptyElement::at((a, y1)) + Rectangle::new([(0, 0), (w.max(2), h)], fill)
        }
    }))?;
    if with_legend && n_gaps > 0 {
        let lost = run.inventory.loadcell_lost + run.inventory.tunnel_lost;
        let how = if rug {
            format!(
                ", red ticks along the bottom ({} mark{}, gaps within {GAP_MERGE_PX} px merged)",
                groups.len(),
                if groups.len() == 1 { "" } else { "s" }
            )
        } else if groups.len() < n_gaps {
            format!(", red lines ({} marks, gaps within {GAP_MERGE_PX} px merged)", groups.len())
        } else {
            ", red lines".to_owned()
        };
        let label =
            format!("{n_gaps} {} ({lost} samples lost){how}", if n_gaps == 1 { "gap" } else { "gaps" });
        let tall = if rug { 8 } else { 12 };
        a.label(label).legend(move |(x, y)| {
            Rectangle::new([(x + 14, y - tall), (x + 16, y + 12)], style::GAP.filled())
        });
    }
    let a =
        chart
            .draw_series(sat.iter().map(|&t| {
                EmptyElement::at((t, y1)) + TriangleMarker::new((0, 10), 9, style::GAP.filled())
            }))?;
    if with_legend && !sat.is_empty() {
        a.label(format!("saturation ({} bins)", sat.len()))
            .legend(|(x, y)| TriangleMarker::new((x + 15, y), 9, style::GAP.filled()));
    }
    Ok(())
}

/// The plotting area's height, px.
fn chart_height<DB: DrawingBackend>(chart: &Chart<'_, DB>) -> i32 {
    let (_, yr) = chart.plotting_area().get_pixel_range();
    yr.end - yr.start
}

/// Tunnel q, bin by bin (0.1 s means, merged down to at most
/// [`MAX_TRACE_POINTS`]), holes left open.
fn q_means(run: &RunReduction) -> Vec<Option<(f64, f64)>> {
    let step = run.tunnel.bins.len().div_ceil(MAX_TRACE_POINTS).max(1);
    run.tunnel
        .bins
        .chunks(step)
        .map(|c| {
            let n: u64 = c.iter().map(|b| b.n as u64).sum();
            (n > 0).then(|| {
                (
                    c.iter().map(|b| b.sum_t).sum::<f64>() / n as f64,
                    c.iter().map(|b| b.sum_q_pa).sum::<f64>() / n as f64,
                )
            })
        })
        .collect()
}

/// Mid-times of the load-cell bins that reached an axis's range.
fn saturated_times(run: &RunReduction, range6: &[f64; 6]) -> Vec<f64> {
    let bin_s = run.tunnel.bin_s.max(1e-9);
    run.loadcell
        .bins
        .iter()
        .enumerate()
        .filter(|(_, b)| crate::reduce::run_reduction::bin_saturated(b, range6))
        .map(|(k, _)| (k as f64 + 0.5) * bin_s)
        .collect()
}

pub(super) fn run_chart<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    run: &RunReduction,
    range6: &[f64; 6],
) -> DResult<DB> {
    let area = root.margin(16, 0, 0, 0).titled(title, style::title())?;
    let h = area.dim_in_pixel().1;
    let (top, bottom) = area.split_vertically(h * 9 / 20);
    let t_end = run.inventory.duration_s.max(run.loadcell.bin_s);
    let sat = saturated_times(run, range6);
    q_panel(&top, run, &sat, t_end)?;
    force_panel(&bottom, run, &sat, t_end)
}

/// The top panel: q against time, plateaus shaded, events and gaps marked.
fn q_panel<DB: DrawingBackend>(
    top: &DrawingArea<DB, Shift>,
    run: &RunReduction,
    sat: &[f64],
    t_end: f64,
) -> DResult<DB> {
    let td = decimals(t_end);
    let tf = move |t: &f64| format!("{t:.td$}");
    let q = q_means(run);
    let qh = q.iter().flatten().map(|p| p.1).fold(0.0, f64::max);
    let ql = q.iter().flatten().map(|p| p.1).fold(0.0, f64::min);
    let (q0, q1) = padded(ql, qh, 0.75);
    let mut chart = ChartBuilder::on(top)
        .margin(style::MARGIN)
        .margin_right(60)
        .x_label_area_size(70)
        .y_label_area_size(150)
        .build_cartesian_2d(0.0..t_end, q0..q1)?;
    let qd = decimals(q1 - q0);
    let qf = move |v: &f64| format!("{v:.qd$}");
    mesh(&mut chart, "", "Dynamic pressure q (Pa)", &tf, &qf)?;
    shade(&mut chart, run, q0, q1)?;
    // Legend entries for the shading.
    for (label, c) in [
        ("steady point (reduced)", style::SHADE_POINT),
        ("wind-off zero window", style::SHADE_ZERO),
        ("steady, below minimum q", style::SHADE_LOW),
    ] {
        let kinds = match label {
            "steady point (reduced)" => PlateauKind::Point,
            "wind-off zero window" => PlateauKind::WindOff,
            _ => PlateauKind::BelowMinQ,
        };
        if run.plateaus.iter().any(|p| p.kind == kinds) {
            chart
                .draw_series(std::iter::empty::<Rectangle<(f64, f64)>>())?
                .label(label)
                .legend(move |(x, y)| Rectangle::new([(x, y - 12), (x + 30, y + 12)], c.mix(0.35).filled()));
        }
    }
    let col = colour(6);
    let mut first = true;
    for seg in runs_of(&q) {
        let a = chart.draw_series(LineSeries::new(seg, col.stroke_width(2)))?;
        if first {
            a.label("q, 0.1 s means").legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 30, y)], col.stroke_width(style::LINE_W))
            });
            first = false;
        }
    }
    marks(&mut chart, run, sat, q0, q1, true)?;
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .margin(12)
        .legend_area_size(40)
        .label_font(style::text(style::LEGEND_PX))
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .draw()
}

/// The bottom panel: the load cell's forces against time with the zero line.
fn force_panel<DB: DrawingBackend>(
    bottom: &DrawingArea<DB, Shift>,
    run: &RunReduction,
    sat: &[f64],
    t_end: f64,
) -> DResult<DB> {
    let td = decimals(t_end);
    let tf = move |t: &f64| format!("{t:.td$}");
    // Forces, body frame, with the zero line.
    let f = merged_means(&run.loadcell.bins, MAX_TRACE_POINTS);
    let mut fl = f64::INFINITY;
    let mut fh = f64::NEG_INFINITY;
    for (_, v) in f.iter().flatten() {
        for x in &v[..3] {
            fl = fl.min(*x);
            fh = fh.max(*x);
        }
    }
    let (f0, f1) = padded(fl, fh, 0.45);
    let mut chart = ChartBuilder::on(bottom)
        .margin(style::MARGIN)
        .margin_right(60)
        .x_label_area_size(110)
        .y_label_area_size(150)
        .build_cartesian_2d(0.0..t_end, f0..f1)?;
    let fd = decimals(f1 - f0);
    let ff = move |v: &f64| format!("{v:.fd$}");
    mesh(&mut chart, "Time since the run's first sample t (s)", "Load-cell force, body frame (N)", &tf, &ff)?;
    shade(&mut chart, run, f0, f1)?;
    for (i, name) in ["Fx", "Fy", "Fz"].iter().enumerate() {
        let col = colour(i);
        let pts: Vec<Option<(f64, f64)>> = f.iter().map(|p| p.map(|(t, v)| (t, v[i]))).collect();
        let mut first = true;
        for seg in runs_of(&pts) {
            let a = chart.draw_series(LineSeries::new(seg, col.stroke_width(2)))?;
            if first {
                a.label(name.to_string()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 30, y)], col.stroke_width(style::LINE_W))
                });
                first = false;
            }
        }
    }
    // The zero line (drift): linear in time between the two wind-off means.
    if run.drift.start.is_some() || run.drift.end.is_some() {
        for i in 0..3 {
            let z0 = run.drift.offset_at(0.0)[i];
            let z1 = run.drift.offset_at(t_end)[i];
            let a = chart.draw_series(DashedLineSeries::new(
                vec![(0.0, z0), (t_end, z1)],
                14,
                10,
                colour(i).stroke_width(2),
            ))?;
            if i == 0 {
                let label = if run.drift.corrected() {
                    "zero line (drift), dashed"
                } else {
                    "zero (opening only, not drift-corrected)"
                };
                a.label(label).legend(|(x, y)| {
                    EmptyElement::at((x, y))
                        + PathElement::new(vec![(0, 0), (12, 0)], BLACK.stroke_width(2))
                        + PathElement::new(vec![(20, 0), (30, 0)], BLACK.stroke_width(2))
                });
            }
        }
    }
    marks(&mut chart, run, sat, f0, f1, false)?;
    legend(&mut chart, SeriesLabelPosition::UpperLeft)
}

pub(super) fn tare_chart<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    curve: &TareCurve,
    used: &[&PointResult],
    other_campaign: Option<&str>,
) -> DResult<DB> {
    let pts = &curve.points;
    let qs = pts.iter().map(|p| p.q_pa).chain(used.iter().map(|p| p.q_pa));
    let ql = qs.clone().fold(0.0, f64::min);
    let qh = qs.fold(f64::NEG_INFINITY, f64::max);
    let (x0, x1) = padded(ql, qh, 0.0);
    let mut yl = 0.0f64;
    let mut yh = 0.0f64;
    for p in pts {
        for i in 0..3 {
            yl = yl.min(p.ft[i] - 2.0 * p.u[i]);
            yh = yh.max(p.ft[i] + 2.0 * p.u[i]);
        }
    }
    for p in used {
        for i in 0..3 {
            yl = yl.min(p.tare_removed_n[i]);
            yh = yh.max(p.tare_removed_n[i]);
        }
    }
    let (y0, y1) = padded(yl, yh, 0.45);
    let mut chart = ChartBuilder::on(root)
        .caption(title, style::title())
        .margin(style::MARGIN)
        .margin_right(60)
        .x_label_area_size(110)
        .y_label_area_size(150)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    let xd = decimals(x1 - x0);
    let yd = decimals(y1 - y0);
    let xf = move |v: &f64| format!("{v:.xd$}");
    let yf = move |v: &f64| format!("{v:.yd$}");
    mesh(&mut chart, "Dynamic pressure q (Pa)", "Sting force, body frame (N)", &xf, &yf)?;
    // Fx, Fy, Fz often lie on one another (a sting's side and lift forces
    // are both near zero): each has its own line style and marker, drawn
    // widest first, so that every one shows where they coincide.
    for (i, (_, look)) in TARE_LOOKS.iter().enumerate() {
        let col = colour(i);
        let line: Vec<(f64, f64)> = pts.iter().map(|p| (p.q_pa, p.ft[i])).collect();
        dashed_line(&mut chart, line, look.dash, col.stroke_width(look.line_w))?;
        // Extrapolated stretches, dashed, as far as model points reached.
        if let (Some(first), Some(last)) = (pts.first(), pts.last()) {
            let lo = used.iter().map(|p| p.q_pa).fold(first.q_pa, f64::min);
            let hi = used.iter().map(|p| p.q_pa).fold(last.q_pa, f64::max);
            for (a, q) in [(first.q_pa, lo), (last.q_pa, hi)] {
                if (q - a).abs() > 1e-9 {
                    let v = curve.at(q).ft[i];
                    let va = curve.at(a).ft[i];
                    chart.draw_series(DashedLineSeries::new(
                        vec![(a, va), (q, v)],
                        12,
                        8,
                        col.stroke_width(2),
                    ))?;
                }
            }
        }
    }
    for (i, (name, look)) in TARE_LOOKS.iter().enumerate() {
        let col = colour(i);
        // Markers first, then the ± 2u bars over them, as on the coefficient
        // figures: the caps are wider than the marker, so a tiny u still shows.
        // Another campaign's tare points are open, the first campaign's filled.
        let xy: Vec<(f64, f64)> = pts.iter().map(|p| (p.q_pa, p.ft[i])).collect();
        let of = match other_campaign {
            None => String::new(),
            Some(c) => format!(" of {} (open)", escape(c)),
        };
        let label =
            format!("{name}: {}, {} line; tare points{of} ± 2u, linear interpolation", look.what, look.line);
        let open = look.open || other_campaign.is_some();
        let st = if open { col.stroke_width(3) } else { col.filled() };
        let (shape, r, sample) = (look.shape, look.r, Some((look.dash, col.stroke_width(look.line_w))));
        chart
            .draw_series(xy.iter().map(|&p| tare_marker(p, look, st)))?
            .label(label)
            .legend(move |(x, y)| Mark { at: (x + 16, y), shape, r, st, sample });
        let bars: Vec<(f64, f64, f64)> =
            pts.iter().map(|p| (p.q_pa, p.ft[i] - 2.0 * p.u[i], p.ft[i] + 2.0 * p.u[i])).collect();
        vbars(&mut chart, &bars, col.stroke_width(2), CAP_HALF_PX)?;
        BAR_LOG.with(|log| {
            if let Some(log) = log.borrow_mut().as_mut() {
                for (&(x, y), p) in xy.iter().zip(pts) {
                    let c = chart.backend_coord(&(x, y));
                    let top = chart.backend_coord(&(x, y + 2.0 * p.u[i]));
                    log.push(BarLog {
                        series: name.to_string(),
                        centre_px: c,
                        marker_r_px: look.r,
                        bar_half_px: (c.1 - top.1).abs(),
                        cap_half_px: CAP_HALF_PX,
                        bar_over_marker: true,
                        reference: false,
                        rgb: (col.0, col.1, col.2),
                        shape: look.shape,
                    });
                }
            }
        });
    }
    // The tare taken at each model point, drawn last so its legend entry comes last.
    for i in 0..3 {
        let col = colour(i);
        let a =
            chart
                .draw_series(used.iter().map(|p| {
                    Cross::new((p.q_pa, p.tare_removed_n[i]), style::MARKER, col.stroke_width(2))
                }))?;
        if i == 2 && !used.is_empty() {
            a.label("tare taken at a model point (crosses)")
                .legend(|(x, y)| Cross::new((x + 15, y), style::MARKER, BLACK.stroke_width(2)));
        }
    }
    legend(&mut chart, SeriesLabelPosition::UpperLeft)
}

/// How each tare component is drawn.
pub(super) struct TareLook {
    /// Marker shape (as [`BarLog::shape`]) and radius, px.
    shape: usize,
    r: i32,
    /// An open marker (a ring around whatever lies under it).
    open: bool,
    /// Dash and gap, px (`None`: solid); line width, px.
    dash: Option<(u32, u32)>,
    line_w: u32,
    /// The marker and the line in words, for the legend.
    what: &'static str,
    line: &'static str,
}

/// Fx, Fy, Fz: drawn in this order, largest first.
pub(super) const TARE_LOOKS: [(&str, TareLook); 3] = [
    (
        "Fx",
        TareLook {
            shape: 0,
            r: 11,
            open: true,
            dash: None,
            line_w: 5,
            what: "large rings",
            line: "wide solid",
        },
    ),
    (
        "Fy",
        TareLook {
            shape: 1,
            r: 9,
            open: false,
            dash: Some((18, 10)),
            line_w: 3,
            what: "triangles",
            line: "dashed",
        },
    ),
    (
        "Fz",
        TareLook {
            shape: 2,
            r: 5,
            open: false,
            dash: Some((3, 6)),
            line_w: 2,
            what: "small squares",
            line: "dotted",
        },
    ),
];

/// A marker of the tare figure at a point, optionally over a sample of its
/// line (the legend entry), drawn by hand: plotters' markers are each their
/// own type, and one series needs one type whatever its shape.
pub(super) struct Mark<C> {
    at: C,
    shape: usize,
    r: i32,
    st: ShapeStyle,
    /// Legend: the line's dash (`None`: solid) and style, 30 px wide.
    sample: Option<(Option<(u32, u32)>, ShapeStyle)>,
}

impl<'a, C> PointCollection<'a, C> for &'a Mark<C> {
    type Point = &'a C;
    type IntoIter = std::iter::Once<&'a C>;
    fn point_iter(self) -> std::iter::Once<&'a C> {
        std::iter::once(&self.at)
    }
}

impl<C, DB: DrawingBackend> Drawable<DB> for Mark<C> {
    fn draw<I: Iterator<Item = BackendCoord>>(
        &self,
        mut pos: I,
        backend: &mut DB,
        _: (u32, u32),
    ) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
        let Some((x, y)) = pos.next() else { return Ok(()) };
        if let Some((dash, st)) = &self.sample {
            let (on, off) = dash.unwrap_or((30, 0));
            let mut a = x - 15;
            while a < x + 15 {
                let b = (a + on as i32).min(x + 15);
                backend.draw_line((a, y), (b, y), st)?;
                a = b + off as i32;
            }
        }
        let r = self.r;
        match self.shape {
            0 => backend.draw_circle((x, y), r as u32, &self.st, self.st.filled),
            1 => {
                let h = (r as f64 * 0.866).round() as i32;
                let tri = [(x, y - r), (x + h, y + r / 2), (x - h, y + r / 2)];
                if self.st.filled {
                    backend.fill_polygon(tri, &self.st)
                } else {
                    backend.draw_path([tri[0], tri[1], tri[2], tri[0]], &self.st)
                }
            }
            _ => backend.draw_rect((x - r, y - r), (x + r, y + r), &self.st, self.st.filled),
        }
    }
}

/// A marker of the tare figure.
fn tare_marker<C>(at: C, look: &TareLook, st: ShapeStyle) -> Mark<C> {
    Mark { at, shape: look.shape, r: look.r, st, sample: None }
}

/// A polyline, solid or dashed `(on, off)` px.
fn dashed_line<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    line: Vec<(f64, f64)>,
    dash: Option<(u32, u32)>,
    st: ShapeStyle,
) -> DResult<DB> {
    match dash {
        None => chart.draw_series(LineSeries::new(line, st)).map(|_| ()),
        Some((on, off)) => chart.draw_series(DashedLineSeries::new(line, on, off, st)).map(|_| ()),
    }
}
