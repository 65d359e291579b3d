//! The diagnostic figures: one run's q and forces against time (plateaus,
//! zero line, gaps, events, saturation) and the sting's tare against q.

use super::*;
use crate::record::EventKind;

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
    let evs: Vec<(f64, &str)> =
        run.events.iter().filter(|e| shown(&e.kind)).map(|e| (e.t_s, e.kind.as_str())).collect();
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
            .map(|(k, n)| format!("{k} {n}"))
            .collect();
        a.label(format!("events: {}", kinds.join(", "))).legend(|(x, y)| {
            PathElement::new(vec![(x + 15, y - 12), (x + 15, y + 12)], style::EVENT.stroke_width(2))
        });
    }
    if with_legend {
        // Labels in up to three staggered rows so that neighbours do not overprint.
        let lab = style::text(style::TICK_PX * 0.8).color(&style::EVENT);
        let mut last: [i32; 3] = [i32::MIN; 3];
        let mut labels = Vec::new();
        for &(t, k) in evs.iter().take(60) {
            let (px, _) = chart.backend_coord(&(t, y0));
            let w = 14 * k.chars().count() as i32 + 12;
            let Some(row) = (0..3).find(|&r| px > last[r] + 4) else { continue };
            last[row] = px + w;
            labels.push(
                EmptyElement::at((t, y0)) + Text::new(k.to_owned(), (5, -34 - 26 * row as i32), lab.clone()),
            );
        }
        chart.draw_series(labels)?;
    }
    let mut gaps: Vec<f64> = run.loadcell.gaps.iter().chain(run.tunnel.gaps.iter()).map(|g| g.t_s).collect();
    gaps.extend(run.events.iter().filter(|e| e.kind == EventKind::Gap).map(|e| e.t_s));
    let a = chart.draw_series(
        gaps.iter().map(|&t| PathElement::new(vec![(t, y0), (t, y1)], style::GAP.stroke_width(3))),
    )?;
    if with_legend && !gaps.is_empty() {
        let lost = run.inventory.loadcell_lost + run.inventory.tunnel_lost;
        a.label(format!("gap ({lost} samples lost)")).legend(|(x, y)| {
            PathElement::new(vec![(x + 15, y - 12), (x + 15, y + 12)], style::GAP.stroke_width(3))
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
    for (i, name) in ["Fx", "Fy", "Fz"].iter().enumerate() {
        let col = colour(i);
        let line: Vec<(f64, f64)> = pts.iter().map(|p| (p.q_pa, p.ft[i])).collect();
        chart.draw_series(LineSeries::new(line, col.stroke_width(2)))?;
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
        // Markers first, then the ± 2u bars over them, as on the coefficient
        // figures: the caps are wider than the marker, so a tiny u still shows.
        // Another campaign's tare points are open, the first campaign's filled.
        let xy: Vec<(f64, f64)> = pts.iter().map(|p| (p.q_pa, p.ft[i])).collect();
        let label = match other_campaign {
            None => format!("{name}: tare points (± 2u), linear interpolation"),
            Some(c) => format!("{name}: tare points of {c} (open, ± 2u), linear interpolation"),
        };
        draw_markers(&mut chart, i, &xy, col, label, other_campaign.is_some(), None)?;
        let bars: Vec<(f64, f64, f64)> =
            pts.iter().map(|p| (p.q_pa, p.ft[i] - 2.0 * p.u[i], p.ft[i] + 2.0 * p.u[i])).collect();
        vbars(&mut chart, &bars, col.stroke_width(2), CAP_HALF_PX)?;
    }
    // The tare taken at each model point, drawn last so its legend entry comes last.
    for i in 0..3 {
        let col = colour(i);
        let a = chart
            .draw_series(used.iter().map(|p| {
                Circle::new((p.q_pa, p.tare_removed_n[i]), style::MARKER + 4, col.stroke_width(2))
            }))?;
        if i == 2 && !used.is_empty() {
            a.label("tare taken at a model point (large open circles)")
                .legend(|(x, y)| Circle::new((x + 15, y), style::MARKER + 4, BLACK.stroke_width(2)));
        }
    }
    legend(&mut chart, SeriesLabelPosition::UpperLeft)
}
