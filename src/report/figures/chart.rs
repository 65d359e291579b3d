//! The drawing helpers every figure shares: series and their families,
//! axis ranges and tick formats, the mesh, markers, error bars and the legend.

use super::*;

pub(super) fn join_and(names: &[String]) -> String {
    match names {
        [] => String::new(),
        [a] => a.clone(),
        [rest @ .., last] => format!("{} and {last}", rest.join(", ")),
    }
}

/// Points with their 95 % half-widths: (x, u_x, y, u_y).
pub(super) struct Series {
    pub(super) label: String,
    pub(super) pts: Vec<(f64, f64, f64, f64)>,
    /// Colour index.
    pub(super) k: usize,
    /// Marker index (circle, triangle, square, diamond, cross).
    pub(super) marker: usize,
    /// Campaign family: a line through the points, solid, dashed, dotted….
    pub(super) line: Option<usize>,
}

impl Series {
    pub(super) fn of(
        label: &str,
        points: &[&PointResult],
        y: impl Fn(&PointResult) -> (f64, f64),
        k: usize,
    ) -> Series {
        Series {
            label: label.to_owned(),
            pts: points
                .iter()
                .map(|p| {
                    let (v, u) = y(p);
                    (p.re_eff, p.u_re_eff, v, u)
                })
                .filter(usable)
                .collect(),
            k,
            marker: k,
            line: None,
        }
    }
}

/// The campaigns of a set of points in order of appearance, each with its
/// mounting attitudes (α, β) in order of appearance.
pub(super) type Families = Vec<(String, Vec<(f64, f64)>)>;

pub(super) fn families<'p>(points: impl Iterator<Item = &'p PointResult>) -> Families {
    let mut out: Families = Vec::new();
    for p in points {
        let i = match out.iter().position(|f| f.0 == p.campaign) {
            Some(i) => i,
            None => {
                out.push((p.campaign.clone(), Vec::new()));
                out.len() - 1
            }
        };
        if !out[i].1.contains(&(p.alpha_deg, p.beta_deg)) {
            out[i].1.push((p.alpha_deg, p.beta_deg));
        }
    }
    out
}

pub(super) fn family_prefix(fams: &Families, fam: &str) -> String {
    if fams.len() > 1 { format!("{}: ", escape(fam)) } else { String::new() }
}

/// "α = 15°, β = 10°".
pub(crate) fn attitude_text(a: f64, b: f64) -> String {
    format!("α = {a}°, β = {b}°")
}

/// One series per campaign and mounting attitude: colour by attitude,
/// marker (and line style) by campaign when there are several.
pub(super) fn attitude_series(
    points: &[&PointResult],
    y: impl Fn(&PointResult) -> (f64, f64) + Copy,
    what: &str,
    k0: usize,
) -> Vec<Series> {
    let fams = families(points.iter().copied());
    let mut all_atts: Vec<(f64, f64)> = Vec::new();
    for f in &fams {
        for a in &f.1 {
            if !all_atts.contains(a) {
                all_atts.push(*a);
            }
        }
    }
    let mut out = Vec::new();
    for (fi, (fam, atts)) in fams.iter().enumerate() {
        for &(a, b) in atts {
            let j = all_atts.iter().position(|x| *x == (a, b)).unwrap_or(0);
            let sel: Vec<&PointResult> = points
                .iter()
                .copied()
                .filter(|p| &p.campaign == fam && p.alpha_deg == a && p.beta_deg == b)
                .collect();
            let label =
                format!("{}{what} at {}, 95 % error bars", family_prefix(&fams, fam), attitude_text(a, b));
            let k = if all_atts.len() > 1 {
                j
            } else if fams.len() > 1 {
                fi
            } else {
                k0
            };
            let mut s = Series::of(&label, &sel, y, k);
            s.marker = if fams.len() > 1 { fi } else { j };
            s.line = (fams.len() > 1).then_some(fi);
            out.push(s);
        }
    }
    out
}

/// A reference curve.
pub(super) struct Curve {
    pub(super) label: String,
    pub(super) pts: Vec<(f64, f64)>,
    pub(super) colour: RGBColor,
    pub(super) dashed: bool,
}

/// A point that can be drawn (a failed point's NaN would poison the axis ranges).
pub(super) fn usable(p: &(f64, f64, f64, f64)) -> bool {
    p.0.is_finite() && p.2.is_finite()
}

pub(super) fn finite(x: f64) -> f64 {
    if x.is_finite() { x } else { 0.0 }
}

pub(super) fn x_extent(series: &[Series]) -> (f64, f64) {
    let it = series.iter().flat_map(|s| s.pts.iter());
    let lo = it.clone().map(|p| p.0 - finite(p.1)).fold(f64::INFINITY, f64::min);
    let hi = it.map(|p| p.0 + finite(p.1)).fold(f64::NEG_INFINITY, f64::max);
    if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) }
}

/// A padded axis range; `head` is the extra fraction on top (room for the legend).
pub(super) fn padded(lo: f64, hi: f64, head: f64) -> (f64, f64) {
    let (lo, hi) = if lo.is_finite() && hi.is_finite() { (lo, hi) } else { (0.0, 1.0) };
    let mut span = hi - lo;
    if span <= 1e-12 * hi.abs().max(lo.abs()).max(1e-30) {
        span = (hi.abs() * 0.2).max(1e-3);
    }
    let (lo, hi) = (lo - 0.08 * span, hi + (0.08 + head) * span);
    (lo, hi)
}

/// Decimals for ticks over `span` (about eight ticks).
pub(super) fn decimals(span: f64) -> usize {
    let step = span / 8.0;
    if step <= 0.0 || !step.is_finite() { 2 } else { (-step.log10().floor()).max(0.0) as usize }
}

pub(super) fn mesh<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    x_desc: &str,
    y_desc: &str,
    x_fmt: &dyn Fn(&f64) -> String,
    y_fmt: &dyn Fn(&f64) -> String,
) -> DResult<DB> {
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .axis_desc_style(style::text(style::LABEL_PX))
        .label_style(style::text(style::TICK_PX))
        .x_label_formatter(x_fmt)
        .y_label_formatter(y_fmt)
        .x_labels(8)
        .y_labels(8)
        .bold_line_style(style::GRID)
        .light_line_style(TRANSPARENT)
        .axis_style(BLACK.stroke_width(2))
        .draw()?;
    note_plot(chart);
    Ok(())
}

/// Marker radius of the coefficient figures, px: smaller than the error
/// bars' caps ([`CAP_HALF_PX`]).
pub(crate) const MARKER_R_PX: i32 = 7;

/// Markers of shape `k` (circle, triangle, square, diamond, cross) with a
/// legend entry; `open` draws outlines (published data), and `line` adds
/// the campaign family's line style to the legend entry.
pub(super) fn draw_markers<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    k: usize,
    pts: &[(f64, f64)],
    col: RGBColor,
    label: String,
    open: bool,
    line: Option<usize>,
) -> DResult<DB> {
    let r = MARKER_R_PX;
    let fill = if open { col.stroke_width(3) } else { col.filled() };
    macro_rules! go {
        ($shape:expr) => {{
            let shape = $shape;
            chart.draw_series(pts.iter().map(|&p| EmptyElement::at(p) + shape(fill)))?.label(label).legend(
                move |(x, y)| {
                    let seg: Vec<(i32, i32)> = match line {
                        None => vec![],
                        Some(0) => vec![(x, y), (x + 30, y)],
                        Some(_) => vec![(x, y), (x + 10, y)],
                    };
                    let seg2: Vec<(i32, i32)> = match line {
                        Some(l) if l > 0 => vec![(x + 20, y), (x + 30, y)],
                        _ => vec![],
                    };
                    EmptyElement::at((x + 15, y))
                        + shape(fill)
                        + PathElement::new(
                            seg.into_iter().map(|(a, b)| (a - x - 15, b - y)).collect::<Vec<_>>(),
                            col.stroke_width(2),
                        )
                        + PathElement::new(
                            seg2.into_iter().map(|(a, b)| (a - x - 15, b - y)).collect::<Vec<_>>(),
                            col.stroke_width(2),
                        )
                },
            );
        }};
    }
    match k % 5 {
        0 => go!(move |f: ShapeStyle| Circle::new((0, 0), r, f)),
        1 => go!(move |f: ShapeStyle| TriangleMarker::new((0, 0), r + 2, f)),
        2 => go!(move |f: ShapeStyle| Rectangle::new([(-r + 1, -r + 1), (r - 1, r - 1)], f)),
        3 => {
            go!(move |f: ShapeStyle| Polygon::new(vec![(0, -r - 1), (r + 1, 0), (0, r + 1), (-r - 1, 0)], f))
        }
        _ => go!(move |_f: ShapeStyle| Cross::new((0, 0), r, col.stroke_width(3))),
    }
    Ok(())
}

pub(super) fn legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    pos: SeriesLabelPosition,
) -> DResult<DB> {
    chart
        .configure_series_labels()
        .position(pos)
        .margin(16)
        .legend_area_size(40)
        .label_font(style::text(style::LEGEND_PX))
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .draw()
}

/// Vertical error bars (x, low, high) with caps `cap_half` px either side
/// (plotters' `ErrorBar` would also ring the mean, hiding small markers).
pub(super) fn vbars<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    bars: &[(f64, f64, f64)],
    st: ShapeStyle,
    cap_half: i32,
) -> DResult<DB> {
    chart.draw_series(bars.iter().map(|&(x, lo, hi)| PathElement::new(vec![(x, lo), (x, hi)], st)))?;
    chart.draw_series(bars.iter().flat_map(|&(x, lo, hi)| {
        [lo, hi].map(|y| EmptyElement::at((x, y)) + PathElement::new(vec![(-cap_half, 0), (cap_half, 0)], st))
    }))?;
    Ok(())
}

/// Horizontal error bars (y, low, high) with caps `cap_half` px up and down.
pub(super) fn hbars<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    bars: &[(f64, f64, f64)],
    st: ShapeStyle,
    cap_half: i32,
) -> DResult<DB> {
    chart.draw_series(bars.iter().map(|&(y, lo, hi)| PathElement::new(vec![(lo, y), (hi, y)], st)))?;
    chart.draw_series(bars.iter().flat_map(|&(y, lo, hi)| {
        [lo, hi].map(|x| EmptyElement::at((x, y)) + PathElement::new(vec![(0, -cap_half), (0, cap_half)], st))
    }))?;
    Ok(())
}

/// The parts of a polyline inside the rectangle `[x0, x1] × [y0, y1]`, cut
/// where it crosses the edges (each segment clipped by Liang and Barsky's
/// method): plotters draws a line wherever its coordinates go, over the axes
/// and the labels, so every curve that may leave the axes is clipped first.
/// A non-finite vertex breaks the line.
pub(super) fn clip_polyline(
    pts: &[(f64, f64)],
    (x0, x1, y0, y1): (f64, f64, f64, f64),
) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut open = false;
    for w in pts.windows(2) {
        let ((ax, ay), (bx, by)) = (w[0], w[1]);
        if !(ax.is_finite() && ay.is_finite() && bx.is_finite() && by.is_finite()) {
            open = false;
            continue;
        }
        let (dx, dy) = (bx - ax, by - ay);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        let mut inside = true;
        for (p, q) in [(-dx, ax - x0), (dx, x1 - ax), (-dy, ay - y0), (dy, y1 - ay)] {
            if p == 0.0 {
                if q < 0.0 {
                    inside = false;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
            }
        }
        if !inside || t0 > t1 {
            open = false;
            continue;
        }
        let a = (ax + t0 * dx, ay + t0 * dy);
        let b = (ax + t1 * dx, ay + t1 * dy);
        match out.last_mut() {
            Some(run) if open && t0 == 0.0 => run.push(b),
            _ => out.push(vec![a, b]),
        }
        // The next segment continues this run only if this one reached its end.
        open = t1 == 1.0;
    }
    out
}
