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

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::element::EmptyElement;
use plotters::prelude::*;

use super::analysis::{self, Deviation, FullScale};
use super::error::ReportError;
use super::reference::RefPoint;
use super::style::{self, colour};
use super::svgtext::{GlyphSink, OutlineSvg};
use super::typeset::{self, DrawLog, Typeset, escape};
use crate::correlations::SPHERE_CORRELATIONS;
use crate::reduce::bins::LoadcellBin;
use crate::reduce::tare::TareCurve;
use crate::reduce::{PlateauKind, PointResult, RunReduction};

mod chart;
mod coefficients;
mod runs;

use chart::*;
pub(super) use chart::{MARKER_R_PX, attitude_text};
use coefficients::*;
use runs::*;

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
        /// Its campaign's name when that is not the report's first campaign:
        /// its tare points are then drawn open, the first campaign's filled.
        other_campaign: Option<&'a str>,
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
    /// The marker's colour.
    pub rgb: (u8, u8, u8),
    /// The marker's shape: 0 circle, 1 triangle, 2 square, 3 diamond, 4 cross.
    pub shape: usize,
}

/// What a figure drew, in pixels: the data behind the picture, for checks
/// of its layout ([`Figure::drawn`]).
#[derive(Debug, Clone, Default)]
pub struct Drawn {
    /// The figure's size, px.
    pub size: (u32, u32),
    /// Each plot's rectangle (upper-left, lower-right corner), px: the area
    /// inside the axes, where data is drawn.
    pub plots: Vec<((i32, i32), (i32, i32))>,
    /// Each marker and error bar.
    pub bars: Vec<BarLog>,
    /// The text, lines and shape count, as the backend saw them.
    pub log: DrawLog,
}

thread_local! {
    static BAR_LOG: RefCell<Option<Vec<BarLog>>> = const { RefCell::new(None) };
    static PLOTS: RefCell<Option<Vec<PlotRect>>> = const { RefCell::new(None) };
}

/// A plot's upper-left and lower-right corner, px.
type PlotRect = ((i32, i32), (i32, i32));

/// Record a chart's plotting rectangle (for [`Figure::drawn`]).
fn note_plot<DB: DrawingBackend>(chart: &Chart<'_, DB>) {
    PLOTS.with(|p| {
        if let Some(p) = p.borrow_mut().as_mut() {
            let (xr, yr) = chart.plotting_area().get_pixel_range();
            p.push(((xr.start, yr.start), (xr.end, yr.end)));
        }
    });
}

/// Half the width of an error bar's caps, px: wider than any marker, so a
/// bar is visible however small its uncertainty.
pub(super) const CAP_HALF_PX: i32 = 12;

/// A figure written to disk.
#[derive(Debug, Clone)]
pub struct FigureFile {
    /// File stem (unique in the report).
    pub stem: String,
    /// Kind, for grouping in the report: `cd-re`, `comparison`, `sphere`, `cx-cz`, `run`, `tare`.
    pub kind: &'static str,
    /// Title (as drawn on the figure, without its markup; from run files, so escape before HTML).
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

    /// File stem that also names the run's campaign (run and tare
    /// figures; other kinds: [`Figure::stem`]), for runs of several
    /// campaigns that share an id.
    pub fn stem_with_campaign(&self) -> String {
        match self {
            Figure::Run { run, .. } => format!(
                "run_{}_{}",
                analysis::file_stem(&run.campaign),
                analysis::file_stem(&run.meta.run_id)
            ),
            Figure::Tare { run, .. } => format!(
                "tare_{}_{}",
                analysis::file_stem(&run.campaign),
                analysis::file_stem(&run.meta.run_id)
            ),
            _ => self.stem(),
        }
    }

    /// Title drawn on the figure (as text, subscripts inline).
    pub fn title(&self) -> String {
        typeset::plain(&self.title_markup())
    }

    /// Title drawn on the figure, marked up for [`Typeset`] (names from run
    /// files escaped).
    fn title_markup(&self) -> String {
        match self {
            Figure::CdRe { model, .. } => {
                format!(
                    "{}: drag coefficient against effective Reynolds number",
                    escape(&analysis::display_name(model))
                )
            }
            Figure::Comparison { series, .. } => format!(
                "Drag coefficient of {}",
                join_and(&series.iter().map(|s| escape(&analysis::display_name(&s.0))).collect::<Vec<_>>())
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
                    escape(&analysis::display_name(model))
                )
            }
            Figure::CxCz { model, .. } => {
                format!(
                    "{}: side and lift coefficients C_{{x}}, C_{{z}} (tunnel frame)",
                    escape(&analysis::display_name(model))
                )
            }
            Figure::Run { run, .. } => {
                format!(
                    "Run {} ({}): q and load-cell forces against time",
                    escape(&run.meta.run_id),
                    escape(&run.meta.model)
                )
            }
            Figure::Tare { run, .. } => {
                format!("Tare run {}: sting forces against q", escape(&run.meta.run_id))
            }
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
        let title = self.title_markup();
        match self {
            Figure::CdRe { points, refs, full_scale, .. } => {
                let s = attitude_series(points, |p| (p.cd, p.u_cd), "C_{D}", 0);
                coeff_chart(root, &title, "Drag coefficient C_{D}", &s, &[], refs, *full_scale)
            }
            Figure::Comparison { series, full_scale } => {
                let mut s = Vec::new();
                let fams = families(series.iter().flat_map(|x| x.1.iter().copied()));
                // One colour (and, with one campaign, one marker) per model and
                // attitude, the same in every campaign; campaigns differ by line style.
                let mut kinds: Vec<(&str, f64, f64)> = Vec::new();
                for (m, pts) in series {
                    for p in pts {
                        let key = (m.as_str(), p.alpha_deg, p.beta_deg);
                        if !kinds.contains(&key) {
                            kinds.push(key);
                        }
                    }
                }
                for (m, pts) in series {
                    for (fam, atts) in &fams {
                        for &(a, b) in atts {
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
                                escape(&analysis::display_name(m)),
                                attitude_text(a, b)
                            );
                            let k = kinds.iter().position(|x| *x == (m.as_str(), a, b)).unwrap_or(0);
                            let mut se = Series::of(&label, &sel, |p| (p.cd, p.u_cd), k);
                            se.marker = if fams.len() > 1 { fi } else { k };
                            se.line = (fams.len() > 1).then_some(fi);
                            s.push(se);
                        }
                    }
                }
                coeff_chart(root, &title, "Drag coefficient C_{D}", &s, &[], &[], *full_scale)
            }
            Figure::Sphere { points, deviations, refs, full_scale } => {
                let s = attitude_series(points, |p| (p.cd, p.u_cd), "sphere C_{D}", 6);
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
                                    escape(c.label),
                                    analysis::signed(d.mean_pct, 1),
                                    d.max_abs_pct
                                )
                            }
                            None => format!("{}: outside its Re range", escape(c.label)),
                        };
                        Curve { label, pts, colour: colour(i), dashed: i == 2 }
                    })
                    .collect();
                coeff_chart(root, &title, "Drag coefficient C_{D}", &s, &curves, refs, *full_scale)
            }
            Figure::CdAttitude { points, .. } => attitude_chart(root, &title, points),
            Figure::CxCz { points, .. } => {
                let mut s = attitude_series(points, |p| (p.cx, p.u_cx), "C_{x} (side)", 0);
                let n = s.len();
                let mut z = attitude_series(points, |p| (p.cz, p.u_cz), "C_{z} (lift)", 1);
                for (i, se) in s.iter_mut().enumerate() {
                    se.k = 2 * i;
                }
                for (i, se) in z.iter_mut().enumerate() {
                    se.k = 2 * i + 1;
                    se.marker += n;
                }
                s.extend(z);
                coeff_chart(root, &title, "Coefficient C_{x}, C_{z}", &s, &[], &[], FullScale::None)
            }
            Figure::Run { run, range6 } => run_chart(root, &title, run, range6),
            Figure::Tare { curve, used, other_campaign, .. } => {
                tare_chart(root, &title, curve, used, *other_campaign)
            }
        }
    }

    /// Draw the figure (into an in-memory SVG) and return where each point's
    /// marker and error bar went, in pixels: the data behind the figure, for
    /// checks that bars are visible and every series is there.
    pub fn bar_log(&self) -> Vec<BarLog> {
        self.drawn().bars
    }

    /// Draw the figure (into an in-memory SVG) and return what went where,
    /// in pixels: the plots' rectangles, every marker and bar, every string
    /// with its extent, every line, and how many shapes were drawn.
    pub fn drawn(&self) -> Drawn {
        style::register_fonts();
        BAR_LOG.with(|l| *l.borrow_mut() = Some(Vec::new()));
        PLOTS.with(|l| *l.borrow_mut() = Some(Vec::new()));
        let log = RefCell::new(DrawLog::default());
        let mut doc = String::new();
        {
            let root =
                Typeset::logged(SVGBackend::with_string(&mut doc, self.size()), &log).into_drawing_area();
            let _ = self.draw(&root);
            let _ = root.present();
        }
        Drawn {
            size: self.size(),
            plots: PLOTS.with(|l| l.borrow_mut().take()).unwrap_or_default(),
            bars: BAR_LOG.with(|l| l.borrow_mut().take()).unwrap_or_default(),
            log: log.into_inner(),
        }
    }

    /// The figure's pixels as the PNG holds them (RGB, row by row), with
    /// its width and height: for pixel checks without a PNG decoder.
    pub fn pixels(&self) -> (u32, u32, Vec<u8>) {
        style::register_fonts();
        let (w, h) = self.size();
        let mut buf = vec![255u8; w as usize * h as usize * 3];
        {
            let root = Typeset::new(BitMapBackend::with_buffer(&mut buf, (w, h))).into_drawing_area();
            let _ = self.draw(&root);
            let _ = root.present();
        }
        (w, h, buf)
    }

    /// Write `<dir>/<stem>.png` and `.svg` under the figure's own stem.
    pub fn write(&self, dir: &Path) -> Result<FigureFile, ReportError> {
        self.write_as(dir, &self.stem())
    }

    /// Write `<dir>/<stem>.png` and `.svg`.
    pub fn write_as(&self, dir: &Path, stem: &str) -> Result<FigureFile, ReportError> {
        style::register_fonts();
        let stem = stem.to_owned();
        let size = self.size();
        let png = dir.join(format!("{stem}.png"));
        let figure = |e: &dyn std::fmt::Display| ReportError::Figure {
            what: format!("figure {stem}"),
            message: e.to_string(),
        };
        {
            let root = Typeset::new(BitMapBackend::new(&png, size)).into_drawing_area();
            self.draw(&root).map_err(|e| figure(&e))?;
            root.present().map_err(|e| ReportError::Figure {
                what: format!("{}: cannot write", png.display()),
                message: e.to_string(),
            })?;
        }
        let sink = RefCell::new(GlyphSink::new(&format!("{stem}-")));
        let mut doc = String::new();
        {
            let root = Typeset::new(OutlineSvg::new(&mut doc, size, &sink)).into_drawing_area();
            self.draw(&root).map_err(|e| figure(&e))?;
            root.present().map_err(|e| figure(&e))?;
        }
        let mut svg_text = sink.into_inner().finish(doc);
        // An accessible name: the title, escaped (it may carry run ids and model names).
        if let Some(end) = svg_text.find("<svg").and_then(|i| svg_text[i..].find('>').map(|j| i + j + 1)) {
            let title = format!("\n<title>{}</title>", quick_xml::escape::escape(self.title()));
            svg_text.insert_str(end, &title);
        }
        let svg = dir.join(format!("{stem}.svg"));
        std::fs::write(&svg, &svg_text).map_err(|source| ReportError::Io {
            path: svg.clone(),
            step: "write",
            source,
        })?;
        Ok(FigureFile { stem, kind: self.kind(), title: self.title(), png, svg, svg_text })
    }
}
