//! The figures of a report, each drawn once for any plotters backend and
//! written twice: PNG (bitmap, for slides and quick looks) and SVG (vector,
//! text as outlines, for print).
//!
//! - [`Figure::CdRe`]: one model's C_D against Re_eff with 95 % error bars in
//!   both, and a top axis in the Mars wind speed at which the 6 m rover meets
//!   the same Reynolds number (thesis Figs. 3.7, 4.2, 4.4, 4.6);
//! - [`Figure::Comparison`]: the Box Kite and TED I–III on one chart (Fig. 4.7);
//! - [`Figure::Sphere`]: the validation sphere against the published
//!   correlations, with the deviation from each in the legend (Fig. 3.6);
//! - [`Figure::CxCz`]: a model's side and lift coefficients;
//! - [`Figure::Run`]: a run's q(t) and forces against time, plateaus shaded,
//!   the zero (drift) line, gaps and events marked;
//! - [`Figure::Tare`]: the sting's forces against q with the piecewise-linear
//!   interpolation the reduction used and the values taken at model points.
//!
//! Everything is drawn from the 0.1 s bins and the reduced points, never
//! from raw samples, so a figure of an hour's run costs milliseconds.

use std::cell::RefCell;
use std::path::{Path, PathBuf};

use anyhow::Context;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::element::{EmptyElement, ErrorBar};
use plotters::prelude::*;

use super::analysis::{self, Deviation, FullScale};
use super::reference::RefPoint;
use super::style::{self, colour};
use super::svgtext::{GlyphSink, OutlineSvg};
use crate::correlations::SPHERE_CORRELATIONS;
use crate::reduce::bins::LoadcellBin;
use crate::reduce::tare::TareCurve;
use crate::reduce::{PlateauKind, PointResult, RunReduction};

type DResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// One figure to draw.
pub enum Figure<'a> {
    /// C_D against Re_eff for one model.
    CdRe {
        /// Model name.
        model: String,
        /// Its points (of every campaign).
        points: Vec<&'a PointResult>,
        /// Published data that belongs on this model's figures.
        refs: Vec<RefSeries<'a>>,
        /// The top axis.
        full_scale: FullScale,
    },
    /// Several models' C_D on one chart.
    Comparison {
        /// (model, points), in legend order.
        series: Vec<(String, Vec<&'a PointResult>)>,
        /// The top axis.
        full_scale: FullScale,
    },
    /// The sphere against the correlations.
    Sphere {
        /// The sphere's points.
        points: Vec<&'a PointResult>,
        /// Deviation from each correlation (same order as `SPHERE_CORRELATIONS`).
        deviations: Vec<Option<Deviation>>,
        /// Published sphere data.
        refs: Vec<RefSeries<'a>>,
        /// The top axis.
        full_scale: FullScale,
    },
    /// C_D against the mounting angles α and β, for a model run at several attitudes.
    CdAttitude {
        /// Model name.
        model: String,
        /// Its points.
        points: Vec<&'a PointResult>,
    },
    /// Cx and Cz against Re_eff.
    CxCz {
        /// Model name.
        model: String,
        /// Its points.
        points: Vec<&'a PointResult>,
    },
    /// A run's time series.
    Run {
        /// The run.
        run: &'a RunReduction,
        /// Load-cell range per channel (saturation marks).
        range6: [f64; 6],
    },
    /// A tare run's curve.
    Tare {
        /// The tare run.
        run: &'a RunReduction,
        /// Its curve.
        curve: &'a TareCurve,
        /// Model points that took their tare from it.
        used: Vec<&'a PointResult>,
    },
}

/// Published reference points on a figure: one legend entry.
#[derive(Debug, Clone)]
pub struct RefSeries<'a> {
    /// Legend text.
    pub label: String,
    /// The points.
    pub pts: Vec<&'a RefPoint>,
}

/// Where one error bar and its marker were drawn, in pixels (for checks).
#[derive(Debug, Clone, PartialEq)]
pub struct BarLog {
    /// The series' legend text.
    pub series: String,
    /// Marker centre, px.
    pub centre_px: (i32, i32),
    /// Marker radius (half its extent), px.
    pub marker_r_px: i32,
    /// Half the vertical bar's length, px.
    pub bar_half_px: i32,
    /// Half the cap's width, px.
    pub cap_half_px: i32,
    /// The bar was drawn after (over) the marker.
    pub bar_over_marker: bool,
    /// Published reference data (open markers), not a measured point.
    pub reference: bool,
}

thread_local! {
    static BAR_LOG: RefCell<Option<Vec<BarLog>>> = const { RefCell::new(None) };
}

/// Half the width of an error bar's caps, px: wider than any marker, so a
/// bar is visible however small its uncertainty.
pub const CAP_HALF_PX: i32 = 12;

/// A figure written to disk.
#[derive(Debug, Clone)]
pub struct FigureFile {
    /// File stem (unique in the report).
    pub stem: String,
    /// Kind, for grouping in the report: `cd-re`, `comparison`, `sphere`, `cx-cz`, `run`, `tare`.
    pub kind: &'static str,
    /// Title (as drawn on the figure; from run files, so escape before HTML).
    pub title: String,
    /// The PNG.
    pub png: PathBuf,
    /// The SVG.
    pub svg: PathBuf,
    /// The SVG document (for inlining).
    pub svg_text: String,
}

impl Figure<'_> {
    /// Kind tag.
    pub fn kind(&self) -> &'static str {
        match self {
            Figure::CdRe { .. } => "cd-re",
            Figure::Comparison { .. } => "comparison",
            Figure::Sphere { .. } => "sphere",
            Figure::CdAttitude { .. } => "cd-attitude",
            Figure::CxCz { .. } => "cx-cz",
            Figure::Run { .. } => "run",
            Figure::Tare { .. } => "tare",
        }
    }

    /// File stem.
    pub fn stem(&self) -> String {
        match self {
            Figure::CdRe { model, .. } => format!("cd_re_{}", analysis::file_stem(model)),
            Figure::Comparison { .. } => "cd_re_comparison".into(),
            Figure::Sphere { .. } => "sphere_validation".into(),
            Figure::CdAttitude { model, .. } => format!("cd_attitude_{}", analysis::file_stem(model)),
            Figure::CxCz { model, .. } => format!("cx_cz_{}", analysis::file_stem(model)),
            Figure::Run { run, .. } => format!("run_{}", analysis::file_stem(&run.meta.run_id)),
            Figure::Tare { run, .. } => format!("tare_{}", analysis::file_stem(&run.meta.run_id)),
        }
    }

    /// Title drawn on the figure.
    pub fn title(&self) -> String {
        match self {
            Figure::CdRe { model, .. } => {
                format!(
                    "{}: drag coefficient against effective Reynolds number",
                    analysis::display_name(model)
                )
            }
            Figure::Comparison { series, .. } => format!(
                "Drag coefficient of {}",
                join_and(&series.iter().map(|s| analysis::display_name(&s.0)).collect::<Vec<_>>())
            ),
            Figure::Sphere { refs, .. } => {
                if refs.is_empty() {
                    "Validation sphere against published drag correlations".into()
                } else {
                    "Validation sphere against published drag correlations and data".into()
                }
            }
            Figure::CdAttitude { model, .. } => {
                format!(
                    "{}: drag coefficient against the mounting angles α and β",
                    analysis::display_name(model)
                )
            }
            Figure::CxCz { model, .. } => {
                format!("{}: side and lift coefficients Cx, Cz (tunnel frame)", analysis::display_name(model))
            }
            Figure::Run { run, .. } => {
                format!("Run {} ({}): q and load-cell forces against time", run.meta.run_id, run.meta.model)
            }
            Figure::Tare { run, .. } => format!("Tare run {}: sting forces against q", run.meta.run_id),
        }
    }

    fn size(&self) -> (u32, u32) {
        match self {
            Figure::Run { .. } => (style::WIDTH, style::DIAG_HEIGHT),
            _ => (style::WIDTH, style::HEIGHT),
        }
    }

    /// Draw on any backend.
    pub fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DResult<DB> {
        root.fill(&WHITE)?;
        let title = self.title();
        match self {
            Figure::CdRe { points, refs, full_scale, .. } => {
                let s = attitude_series(points, |p| (p.cd, p.u_cd), "C_D", 0);
                coeff_chart(root, &title, "Drag coefficient C_D", &s, &[], refs, *full_scale)
            }
            Figure::Comparison { series, full_scale } => {
                let mut s = Vec::new();
                let fams = families(series.iter().flat_map(|x| x.1.iter().copied()));
                for (i, (m, pts)) in series.iter().enumerate() {
                    for (fam, atts) in &fams {
                        for (j, &(a, b)) in atts.iter().enumerate() {
                            let sel: Vec<&PointResult> = pts
                                .iter()
                                .copied()
                                .filter(|p| &p.campaign == fam && p.alpha_deg == a && p.beta_deg == b)
                                .collect();
                            if sel.is_empty() {
                                continue;
                            }
                            let fi = fams.iter().position(|f| &f.0 == fam).unwrap_or(0);
                            let label = format!(
                                "{}{}, {}",
                                family_prefix(&fams, fam),
                                analysis::display_name(m),
                                attitude_text(a, b)
                            );
                            let mut se = Series::of(&label, &sel, |p| (p.cd, p.u_cd), i);
                            se.marker = if fams.len() > 1 { fi } else { j + i };
                            se.line = (fams.len() > 1).then_some(fi);
                            s.push(se);
                        }
                    }
                }
                coeff_chart(root, &title, "Drag coefficient C_D", &s, &[], &[], *full_scale)
            }
            Figure::Sphere { points, deviations, refs, full_scale } => {
                let s = attitude_series(points, |p| (p.cd, p.u_cd), "sphere C_D", 6);
                let (lo, hi) = x_extent(&s);
                let (a, b) = (lo * 0.9, hi * 1.1);
                let curves: Vec<Curve> = SPHERE_CORRELATIONS
                    .iter()
                    .zip(deviations)
                    .enumerate()
                    .map(|(i, (c, d))| {
                        let top = b.min(c.re_max);
                        let pts = (0..=200)
                            .map(|k| a + (top - a) * k as f64 / 200.0)
                            .filter(|&re| re > 0.0)
                            .map(|re| (re, (c.cd)(re)))
                            .collect();
                        let label = match d {
                            Some(d) => {
                                format!(
                                    "{}: deviation mean {} %, max {:.1} %",
                                    c.label,
                                    analysis::signed(d.mean_pct, 1),
                                    d.max_abs_pct
                                )
                            }
                            None => format!("{}: outside its Re range", c.label),
                        };
                        Curve { label, pts, colour: colour(i), dashed: i == 2 }
                    })
                    .collect();
                coeff_chart(root, &title, "Drag coefficient C_D", &s, &curves, refs, *full_scale)
            }
            Figure::CdAttitude { points, .. } => attitude_chart(root, &title, points),
            Figure::CxCz { points, .. } => {
                let mut s = attitude_series(points, |p| (p.cx, p.u_cx), "Cx (side)", 0);
                let n = s.len();
                let mut z = attitude_series(points, |p| (p.cz, p.u_cz), "Cz (lift)", 1);
                for (i, se) in s.iter_mut().enumerate() {
                    se.k = 2 * i;
                }
                for (i, se) in z.iter_mut().enumerate() {
                    se.k = 2 * i + 1;
                    se.marker += n;
                }
                s.extend(z);
                coeff_chart(root, &title, "Coefficient Cx, Cz", &s, &[], &[], FullScale::None)
            }
            Figure::Run { run, range6 } => run_chart(root, &title, run, range6),
            Figure::Tare { curve, used, .. } => tare_chart(root, &title, curve, used),
        }
    }

    /// Draw the figure (into an in-memory SVG) and return where each point's
    /// marker and error bar went, in pixels: the data behind the figure, for
    /// checks that bars are visible and every series is there.
    pub fn bar_log(&self) -> Vec<BarLog> {
        style::register_fonts();
        BAR_LOG.with(|l| *l.borrow_mut() = Some(Vec::new()));
        let mut doc = String::new();
        {
            let root = SVGBackend::with_string(&mut doc, self.size()).into_drawing_area();
            let _ = self.draw(&root);
            let _ = root.present();
        }
        BAR_LOG.with(|l| l.borrow_mut().take()).unwrap_or_default()
    }

    /// Write `<dir>/<stem>.png` and `.svg` under the figure's own stem.
    pub fn write(&self, dir: &Path) -> anyhow::Result<FigureFile> {
        self.write_as(dir, &self.stem())
    }

    /// Write `<dir>/<stem>.png` and `.svg`.
    pub fn write_as(&self, dir: &Path, stem: &str) -> anyhow::Result<FigureFile> {
        style::register_fonts();
        let stem = stem.to_owned();
        let size = self.size();
        let png = dir.join(format!("{stem}.png"));
        {
            let root = BitMapBackend::new(&png, size).into_drawing_area();
            self.draw(&root).map_err(|e| anyhow::anyhow!("figure {stem}: {e}"))?;
            root.present().map_err(|e| anyhow::anyhow!("{}: cannot write: {e}", png.display()))?;
        }
        let sink = RefCell::new(GlyphSink::new(&format!("{stem}-")));
        let mut doc = String::new();
        {
            let root = OutlineSvg::new(&mut doc, size, &sink).into_drawing_area();
            self.draw(&root).map_err(|e| anyhow::anyhow!("figure {stem}: {e}"))?;
            root.present().map_err(|e| anyhow::anyhow!("figure {stem}: {e}"))?;
        }
        let mut svg_text = sink.into_inner().finish(doc);
        // An accessible name: the title, escaped (it may carry run ids and model names).
        if let Some(end) = svg_text.find("<svg").and_then(|i| svg_text[i..].find('>').map(|j| i + j + 1)) {
            let title = format!("\n<title>{}</title>", quick_xml::escape::escape(self.title()));
            svg_text.insert_str(end, &title);
        }
        let svg = dir.join(format!("{stem}.svg"));
        std::fs::write(&svg, &svg_text).with_context(|| format!("{}: cannot write", svg.display()))?;
        Ok(FigureFile { stem, kind: self.kind(), title: self.title(), png, svg, svg_text })
    }
}

fn join_and(names: &[String]) -> String {
    match names {
        [] => String::new(),
        [a] => a.clone(),
        [rest @ .., last] => format!("{} and {last}", rest.join(", ")),
    }
}

/// Points with their 95 % half-widths: (x, u_x, y, u_y).
struct Series {
    label: String,
    pts: Vec<(f64, f64, f64, f64)>,
    /// Colour index.
    k: usize,
    /// Marker index (circle, triangle, square, diamond, cross).
    marker: usize,
    /// Campaign family: a line through the points, solid, dashed, dotted….
    line: Option<usize>,
}

impl Series {
    fn of(label: &str, points: &[&PointResult], y: impl Fn(&PointResult) -> (f64, f64), k: usize) -> Series {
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
type Families = Vec<(String, Vec<(f64, f64)>)>;

fn families<'p>(points: impl Iterator<Item = &'p PointResult>) -> Families {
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

fn family_prefix(fams: &Families, fam: &str) -> String {
    if fams.len() > 1 { format!("{fam}: ") } else { String::new() }
}

/// "α = 15°, β = 10°".
pub fn attitude_text(a: f64, b: f64) -> String {
    format!("α = {a}°, β = {b}°")
}

/// One series per campaign and mounting attitude: colour by attitude,
/// marker (and line style) by campaign when there are several.
fn attitude_series(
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
struct Curve {
    label: String,
    pts: Vec<(f64, f64)>,
    colour: RGBColor,
    dashed: bool,
}

/// A point that can be drawn (a failed point's NaN would poison the axis ranges).
fn usable(p: &(f64, f64, f64, f64)) -> bool {
    p.0.is_finite() && p.2.is_finite()
}

fn finite(x: f64) -> f64 {
    if x.is_finite() { x } else { 0.0 }
}

fn x_extent(series: &[Series]) -> (f64, f64) {
    let it = series.iter().flat_map(|s| s.pts.iter());
    let lo = it.clone().map(|p| p.0 - finite(p.1)).fold(f64::INFINITY, f64::min);
    let hi = it.map(|p| p.0 + finite(p.1)).fold(f64::NEG_INFINITY, f64::max);
    if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) }
}

/// A padded axis range; `head` is the extra fraction on top (room for the legend).
fn padded(lo: f64, hi: f64, head: f64) -> (f64, f64) {
    let (lo, hi) = if lo.is_finite() && hi.is_finite() { (lo, hi) } else { (0.0, 1.0) };
    let mut span = hi - lo;
    if span <= 1e-12 * hi.abs().max(lo.abs()).max(1e-30) {
        span = (hi.abs() * 0.2).max(1e-3);
    }
    let (lo, hi) = (lo - 0.08 * span, hi + (0.08 + head) * span);
    (lo, hi)
}

/// Decimals for ticks over `span` (about eight ticks).
fn decimals(span: f64) -> usize {
    let step = span / 8.0;
    if step <= 0.0 || !step.is_finite() { 2 } else { (-step.log10().floor()).max(0.0) as usize }
}

fn mesh<'a, DB: DrawingBackend + 'a>(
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
        .draw()
}

/// Marker radius of the coefficient figures, px: smaller than the error
/// bars' caps ([`CAP_HALF_PX`]).
pub const MARKER_R_PX: i32 = 7;

/// Markers of shape `k` (circle, triangle, square, diamond, cross) with a
/// legend entry; `open` draws outlines (published data), and `line` adds
/// the campaign family's line style to the legend entry.
fn draw_markers<'a, DB: DrawingBackend + 'a>(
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

fn legend<'a, DB: DrawingBackend + 'a>(chart: &mut Chart<'a, DB>, pos: SeriesLabelPosition) -> DResult<DB> {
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

/// The C-vs-Re chart behind four figure kinds.
fn coeff_chart<DB: DrawingBackend>(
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
        b.top_x_label_area_size(110);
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
type RefDrawn = (String, Vec<(f64, f64, f64)>);

/// How far series `i` of `n` is moved along x so that coincident series
/// stand apart: a fraction of the axis span.
pub fn dodge(i: usize, n: usize, span: f64) -> f64 {
    if n <= 1 { 0.0 } else { (i as f64 - (n as f64 - 1.0) / 2.0) * 0.006 * span }
}

fn coeff_body<'a, DB: DrawingBackend + 'a>(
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
    mesh(chart, "Effective Reynolds number Re_eff = TF · Re_test (× 10³)", y_desc, &xf, &yf)?;
    if y0 < 0.0 && y1 > 0.0 {
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(x0, 0.0), (x1, 0.0)],
            BLACK.stroke_width(1),
        )))?;
    }
    for c in curves {
        let st = c.colour.stroke_width(style::LINE_W);
        let col = c.colour;
        let anno = if c.dashed {
            chart.draw_series(DashedLineSeries::new(c.pts.clone(), 18, 10, st))?
        } else {
            chart.draw_series(LineSeries::new(c.pts.clone(), st))?
        };
        anno.label(c.label.clone()).legend(move |(x, y)| {
            PathElement::new(vec![(x, y), (x + 30, y)], col.stroke_width(style::LINE_W))
        });
    }
    // Published data: open grey markers, error bars where the source gives them.
    for (i, (label, pts)) in refs.iter().enumerate() {
        let col = style::REFERENCE[i % style::REFERENCE.len()];
        let xy: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, p.1)).collect();
        draw_markers(chart, 4 - (i % 5), &xy, col, label.clone(), true, None)?;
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
                    });
                }
            }
        });
    }
    let n = series.len();
    for (i, s) in series.iter().enumerate() {
        let col = colour(s.k);
        let dx = dodge(i, n, x1 - x0);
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
                    });
                }
            }
        });
    }
    Ok(())
}

/// Vertical error bars (x, low, high) with caps `cap_half` px either side
/// (plotters' `ErrorBar` would also ring the mean, hiding small markers).
fn vbars<'a, DB: DrawingBackend + 'a>(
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
fn hbars<'a, DB: DrawingBackend + 'a>(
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

/// C_D against α (left) and β (right), one series per campaign.
fn attitude_chart<DB: DrawingBackend>(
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
        mesh(&mut chart, name, "Drag coefficient C_D", &xf, &yf)?;
        for (fi, (fam, _)) in fams.iter().enumerate() {
            let col = colour(fi);
            let sel: Vec<&PointResult> =
                points.iter().copied().filter(|p| &p.campaign == fam && p.cd.is_finite()).collect();
            let dx = dodge(fi, fams.len(), x1 - x0);
            let xy: Vec<(f64, f64)> = sel.iter().map(|p| (angle(p) + dx, p.cd)).collect();
            let label = if fams.len() > 1 {
                format!("{fam}: C_D at every Re_eff, 95 % error bars")
            } else {
                "C_D at every Re_eff, 95 % error bars".to_owned()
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

/// Bins merged `m` at a time, so a long run plots at most a few thousand points.
fn merged_means(bins: &[LoadcellBin], max_points: usize) -> Vec<Option<(f64, [f64; 6])>> {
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
fn runs_of(points: &[Option<(f64, f64)>]) -> Vec<Vec<(f64, f64)>> {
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

const MAX_TRACE_POINTS: usize = 3000;

fn shade<'a, DB: DrawingBackend + 'a>(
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

fn marks<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    run: &RunReduction,
    sat: &[f64],
    y0: f64,
    y1: f64,
    with_legend: bool,
) -> DResult<DB> {
    // Start and stop are the frame's edges: not drawn. Every other event is
    // a line, labelled with its kind (in the top panel).
    let shown = |k: &str| !matches!(k, "gap" | "start" | "stop");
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
            .filter(|(k, _)| shown(k))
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
    gaps.extend(run.events.iter().filter(|e| e.kind == "gap").map(|e| e.t_s));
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

fn run_chart<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    run: &RunReduction,
    range6: &[f64; 6],
) -> DResult<DB> {
    let area = root.margin(16, 0, 0, 0).titled(title, style::title())?;
    let h = area.dim_in_pixel().1;
    let (top, bottom) = area.split_vertically(h * 9 / 20);
    let t_end = run.inventory.duration_s.max(run.loadcell.bin_s);
    let td = decimals(t_end);
    let tf = move |t: &f64| format!("{t:.td$}");
    let bin_s = run.tunnel.bin_s.max(1e-9);

    // Tunnel q, bin by bin (0.1 s means), holes left open.
    let step = run.tunnel.bins.len().div_ceil(MAX_TRACE_POINTS).max(1);
    let q: Vec<Option<(f64, f64)>> = run
        .tunnel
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
        .collect();
    let qh = q.iter().flatten().map(|p| p.1).fold(0.0, f64::max);
    let ql = q.iter().flatten().map(|p| p.1).fold(0.0, f64::min);
    let (q0, q1) = padded(ql, qh, 0.75);
    let sat: Vec<f64> = run
        .loadcell
        .bins
        .iter()
        .enumerate()
        .filter(|(_, b)| {
            b.n > 0 && (0..6).any(|i| b.max[i].abs() >= range6[i] || b.min[i].abs() >= range6[i])
        })
        .map(|(k, _)| (k as f64 + 0.5) * bin_s)
        .collect();
    {
        let mut chart = ChartBuilder::on(&top)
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
                chart.draw_series(std::iter::empty::<Rectangle<(f64, f64)>>())?.label(label).legend(
                    move |(x, y)| Rectangle::new([(x, y - 12), (x + 30, y + 12)], c.mix(0.35).filled()),
                );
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
        marks(&mut chart, run, &sat, q0, q1, true)?;
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .margin(12)
            .legend_area_size(40)
            .label_font(style::text(style::LEGEND_PX))
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .draw()?;
    }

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
    let mut chart = ChartBuilder::on(&bottom)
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
    marks(&mut chart, run, &sat, f0, f1, false)?;
    legend(&mut chart, SeriesLabelPosition::UpperLeft)
}

fn tare_chart<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    curve: &TareCurve,
    used: &[&PointResult],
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
        let bar = col.stroke_width(2);
        chart.draw_series(pts.iter().map(|p| {
            ErrorBar::new_vertical(p.q_pa, p.ft[i] - 2.0 * p.u[i], p.ft[i], p.ft[i] + 2.0 * p.u[i], bar, 16)
        }))?;
        let xy: Vec<(f64, f64)> = pts.iter().map(|p| (p.q_pa, p.ft[i])).collect();
        draw_markers(
            &mut chart,
            i,
            &xy,
            col,
            format!("{name}: tare points (± 2u), linear interpolation"),
            false,
            None,
        )?;
    }
    // The tare taken at each model point, drawn last so its legend entry comes last.
    for i in 0..3 {
        let col = colour(i);
        let a = chart
            .draw_series(used.iter().map(|p| {
                Circle::new((p.q_pa, p.tare_removed_n[i]), style::MARKER + 4, col.stroke_width(2))
            }))?;
        if i == 2 && !used.is_empty() {
            a.label("tare taken at a model point (open circles)")
                .legend(|(x, y)| Circle::new((x + 15, y), style::MARKER + 4, BLACK.stroke_width(2)));
        }
    }
    legend(&mut chart, SeriesLabelPosition::UpperLeft)
}
