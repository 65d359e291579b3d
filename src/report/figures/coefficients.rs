//! The coefficient figures: C_D, Cx and Cz against Re_eff (one model, the
//! models compared, the validation sphere against its correlations) and C_D
//! against the mounting angles, with 95 % error bars and published data.

use super::*;

/// The C-vs-Re chart behind four figure kinds.
pub(super) fn coeff_chart<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    y_desc: &str,
    series: &[Series],
    curves: &[Curve],
    refs: &[RefSeries],
    full_scale: FullScale,
) -> DResult<DB> {
    let (xl, xh) = x_extent(series);
    let (x0, x1) = padded(xl, xh, 0.0);
    let it = series.iter().flat_map(|s| s.pts.iter());
    let mut yl = it.clone().map(|p| p.2 - finite(p.3)).fold(f64::INFINITY, f64::min);
    let mut yh = it.map(|p| p.2 + finite(p.3)).fold(f64::NEG_INFINITY, f64::max);
    for c in curves {
        for &(x, y) in &c.pts {
            if x >= x0 && x <= x1 && y.is_finite() {
                yl = yl.min(y);
                yh = yh.max(y);
            }
        }
    }
    // Published points within the measured Re range (they never stretch the axis).
    let refs_in: Vec<RefDrawn> = refs
        .iter()
        .map(|r| {
            (
                r.label.clone(),
                r.pts
                    .iter()
                    .filter(|p| p.re >= x0 && p.re <= x1)
                    .map(|p| (p.re, p.cd, p.u_cd))
                    .collect::<Vec<_>>(),
            )
        })
        .filter(|r| !r.1.is_empty())
        .collect();
    for (_, pts) in &refs_in {
        for &(_, y, u) in pts {
            yl = yl.min(y - u);
            yh = yh.max(y + u);
        }
    }
    let n_legend = series.len() + curves.len() + refs_in.len();
    let (y0, y1) = padded(yl, yh, 0.12 * n_legend as f64);
    let top = full_scale.speed_ms(1.0).is_some();
    let mut b = ChartBuilder::on(root);
    b.caption(title, style::title())
        .margin(style::MARGIN)
        .margin_right(60)
        .x_label_area_size(110)
        .y_label_area_size(150);
    if top {
        b.top_x_label_area_size(84);
    }
    let chart = b.build_cartesian_2d(x0..x1, y0..y1)?;
    let ranges = (x0, x1, y0, y1);
    if let (Some(m0), Some(m1)) = (full_scale.speed_ms(x0), full_scale.speed_ms(x1)) {
        // The secondary coordinates take the top label area: set them up
        // before the primary mesh, so that only the full-scale axis is drawn there.
        let md = decimals(m1 - m0);
        let mf = move |v: &f64| format!("{v:.md$}");
        let mut dual = chart.set_secondary_coord(m0..m1, y0..y1);
        coeff_body(&mut dual, ranges, y_desc, series, curves, &refs_in)?;
        dual.configure_secondary_axes()
            .x_desc(full_scale.axis_label())
            .axis_desc_style(style::text(style::LABEL_PX))
            .label_style(style::text(style::TICK_PX))
            .x_label_formatter(&mf)
            .x_labels(8)
            .axis_style(BLACK.stroke_width(2))
            .draw()?;
        legend(&mut dual, SeriesLabelPosition::UpperRight)
    } else {
        let mut chart = chart;
        coeff_body(&mut chart, ranges, y_desc, series, curves, &refs_in)?;
        legend(&mut chart, SeriesLabelPosition::UpperRight)
    }
}

/// A reference series as drawn: label and (Re, C_D, U) within the axis.
pub(super) type RefDrawn = (String, Vec<(f64, f64, f64)>);

/// How far series `i` of `n` is moved along x so that coincident series
/// stand apart: a fraction of the axis span.
pub(crate) fn dodge(i: usize, n: usize, span: f64) -> f64 {
    if n <= 1 { 0.0 } else { (i as f64 - (n as f64 - 1.0) / 2.0) * 0.006 * span }
}

pub(super) fn coeff_body<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    (x0, x1, y0, y1): (f64, f64, f64, f64),
    y_desc: &str,
    series: &[Series],
    curves: &[Curve],
    refs: &[RefDrawn],
) -> DResult<DB> {
    let xd = decimals((x1 - x0) / 1e3);
    let yd = decimals(y1 - y0);
    let xf = move |x: &f64| format!("{:.xd$}", x / 1e3);
    let yf = move |y: &f64| format!("{y:.yd$}");
    mesh(chart, "Effective Reynolds number Re_{eff} = TF · Re_{test} (× 10³)", y_desc, &xf, &yf)?;
    if y0 < 0.0 && y1 > 0.0 {
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(x0, 0.0), (x1, 0.0)],
            BLACK.stroke_width(1),
        )))?;
    }
    for c in curves {
        let st = c.colour.stroke_width(style::LINE_W);
        let col = c.colour;
        // Inside the axes only: a correlation computed beyond the plotted
        // range would otherwise run over the axes and their labels.
        let mut first = true;
        for part in clip_polyline(&c.pts, (x0, x1, y0, y1)) {
            let anno = if c.dashed {
                chart.draw_series(DashedLineSeries::new(part, 18, 10, st))?
            } else {
                chart.draw_series(LineSeries::new(part, st))?
            };
            if std::mem::take(&mut first) {
                anno.label(c.label.clone()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 30, y)], col.stroke_width(style::LINE_W))
                });
            }
        }
        if first {
            chart.draw_series(std::iter::empty::<PathElement<(f64, f64)>>())?.label(c.label.clone()).legend(
                move |(x, y)| PathElement::new(vec![(x, y), (x + 30, y)], col.stroke_width(style::LINE_W)),
            );
        }
    }
    draw_refs(chart, refs)?;
    draw_measured(chart, series, x1 - x0)
}

/// Published data: open grey markers, error bars where the source gives them.
fn draw_refs<'a, DB: DrawingBackend + 'a>(chart: &mut Chart<'a, DB>, refs: &[RefDrawn]) -> DResult<DB> {
    for (i, (label, pts)) in refs.iter().enumerate() {
        let col = style::REFERENCE[i % style::REFERENCE.len()];
        let xy: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, p.1)).collect();
        draw_markers(chart, 4 - (i % 5), &xy, col, escape(label), true, None)?;
        let bars: Vec<(f64, f64, f64)> =
            pts.iter().filter(|p| p.2 > 0.0).map(|&(x, y, u)| (x, y - u, y + u)).collect();
        vbars(chart, &bars, col.stroke_width(2), CAP_HALF_PX)?;
        BAR_LOG.with(|log| {
            if let Some(log) = log.borrow_mut().as_mut() {
                for &(x, y, u) in pts {
                    let c = chart.backend_coord(&(x, y));
                    let top = chart.backend_coord(&(x, y + u));
                    log.push(BarLog {
                        series: label.clone(),
                        centre_px: c,
                        marker_r_px: MARKER_R_PX,
                        bar_half_px: (c.1 - top.1).abs(),
                        cap_half_px: if u > 0.0 { CAP_HALF_PX } else { 0 },
                        bar_over_marker: true,
                        reference: true,
                        rgb: (col.0, col.1, col.2),
                        shape: (4 - (i % 5)) % 5,
                    });
                }
            }
        });
    }
    Ok(())
}

/// The measured series, moved apart along x by a share of `span`: a line per
/// campaign family, markers, then the 95 % bars in both coordinates over them.
fn draw_measured<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    series: &[Series],
    span: f64,
) -> DResult<DB> {
    let n = series.len();
    for (i, s) in series.iter().enumerate() {
        let col = colour(s.k);
        let dx = dodge(i, n, span);
        let pts: Vec<(f64, f64, f64, f64)> =
            s.pts.iter().map(|&(x, ux, y, uy)| (x + dx, ux, y, uy)).collect();
        if let Some(l) = s.line {
            let mut line: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, p.2)).collect();
            line.sort_by(|a, b| a.0.total_cmp(&b.0));
            let st = col.stroke_width(2);
            match l {
                0 => {
                    chart.draw_series(LineSeries::new(line, st))?;
                }
                1 => {
                    chart.draw_series(DashedLineSeries::new(line, 16, 10, st))?;
                }
                _ => {
                    chart.draw_series(DashedLineSeries::new(line, 4, 8, st))?;
                }
            }
        }
        // Markers first, then the bars over them: a bar's caps are wider
        // than the marker, so even a tiny uncertainty shows.
        let xy: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, p.2)).collect();
        draw_markers(chart, s.marker, &xy, col, s.label.clone(), false, s.line)?;
        let bar = col.stroke_width(2);
        let v: Vec<(f64, f64, f64)> =
            pts.iter().map(|&(x, _, y, uy)| (x, y - finite(uy), y + finite(uy))).collect();
        vbars(chart, &v, bar, CAP_HALF_PX)?;
        // Re_eff's bars: short caps, so that a small U(Re) does not crowd the marker.
        let h: Vec<(f64, f64, f64)> =
            pts.iter().map(|&(x, ux, y, _)| (y, x - finite(ux), x + finite(ux))).collect();
        hbars(chart, &h, bar, 5)?;
        BAR_LOG.with(|log| {
            if let Some(log) = log.borrow_mut().as_mut() {
                for &(x, _, y, uy) in &pts {
                    let c = chart.backend_coord(&(x, y));
                    let top = chart.backend_coord(&(x, y + finite(uy)));
                    log.push(BarLog {
                        series: s.label.clone(),
                        centre_px: c,
                        marker_r_px: MARKER_R_PX + if s.marker % 5 == 1 || s.marker % 5 == 3 { 2 } else { 0 },
                        bar_half_px: (c.1 - top.1).abs(),
                        cap_half_px: CAP_HALF_PX,
                        bar_over_marker: true,
                        reference: false,
                        rgb: (col.0, col.1, col.2),
                        shape: s.marker % 5,
                    });
                }
            }
        });
    }
    Ok(())
}

/// C_D against α (left) and β (right), one series per campaign.
pub(super) fn attitude_chart<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    points: &[&PointResult],
) -> DResult<DB> {
    let area = root.margin(16, 0, 0, 0).titled(title, style::title())?;
    let w = area.dim_in_pixel().0;
    let (left, right) = area.split_horizontally(w / 2);
    let fams = families(points.iter().copied());
    let ylo = points.iter().map(|p| p.cd - finite(p.u_cd)).fold(f64::INFINITY, f64::min);
    let yhi = points.iter().map(|p| p.cd + finite(p.u_cd)).fold(f64::NEG_INFINITY, f64::max);
    let (y0, y1) = padded(ylo, yhi, 0.12 * fams.len() as f64 + 0.1);
    for (panel, name, angle) in [
        (&left, "Mounting angle α (°)", (|p: &PointResult| p.alpha_deg) as fn(&PointResult) -> f64),
        (&right, "Mounting angle β (°)", |p: &PointResult| p.beta_deg),
    ] {
        let lo = points.iter().map(|p| angle(p)).fold(f64::INFINITY, f64::min);
        let hi = points.iter().map(|p| angle(p)).fold(f64::NEG_INFINITY, f64::max);
        let (x0, x1) = padded(lo, hi, 0.0);
        let mut chart = ChartBuilder::on(panel)
            .margin(style::MARGIN)
            .margin_right(30)
            .x_label_area_size(110)
            .y_label_area_size(130)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        let xd = decimals(x1 - x0);
        let yd = decimals(y1 - y0);
        let xf = move |v: &f64| format!("{v:.xd$}");
        let yf = move |v: &f64| format!("{v:.yd$}");
        mesh(&mut chart, name, "Drag coefficient C_{D}", &xf, &yf)?;
        for (fi, (fam, _)) in fams.iter().enumerate() {
            let col = colour(fi);
            let sel: Vec<&PointResult> =
                points.iter().copied().filter(|p| &p.campaign == fam && p.cd.is_finite()).collect();
            let dx = dodge(fi, fams.len(), x1 - x0);
            let xy: Vec<(f64, f64)> = sel.iter().map(|p| (angle(p) + dx, p.cd)).collect();
            let label = if fams.len() > 1 {
                format!("{}: C_{{D}} at every Re_{{eff}}, 95 % error bars", escape(fam))
            } else {
                "C_{D} at every Re_{eff}, 95 % error bars".to_owned()
            };
            draw_markers(&mut chart, fi, &xy, col, label, false, None)?;
            let bars: Vec<(f64, f64, f64)> =
                sel.iter().map(|p| (angle(p) + dx, p.cd - finite(p.u_cd), p.cd + finite(p.u_cd))).collect();
            vbars(&mut chart, &bars, col.stroke_width(2), CAP_HALF_PX)?;
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    }
    Ok(())
}
