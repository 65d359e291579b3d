//! Figure text typeset as a thesis prints it: `C_{D}` drawn as a C with a
//! smaller, lowered D, the way matplotlib's mathtext draws `$C_D$`.
//!
//! Every piece of text on a figure (title, axis labels, ticks, legend,
//! annotations) reaches the drawing backend through one call,
//! `DrawingBackend::draw_text`. [`Typeset`] wraps the backend (the PNG's
//! bitmap and the SVG's outlines alike) and reads a tiny markup there:
//!
//! - `_{…}`: the text inside the braces is a subscript, drawn at
//!   [`SUB_SCALE`] of the size with its baseline [`SUB_DROP`] of the size
//!   lower, after the text before it;
//! - `_{{`: a literal `_{` (what [`escape`] makes of text from run files,
//!   so that a run id never turns into a subscript).
//!
//! Text without markup is passed through untouched, so it draws exactly as
//! plotters draws it. The wrapper also measures marked-up text for plotters'
//! layout (`estimate_text_size`), keeps every drawn string within
//! [`MAX_CHARS`], and can record what it drew ([`DrawLog`]) so that tests
//! can check a figure's layout in pixels without looking at it.

use std::cell::RefCell;

use plotters::style::{FontDesc, TextStyle};
use plotters_backend::text_anchor::{HPos, Pos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingBackend, DrawingErrorKind,
};

/// A subscript's size, as a fraction of the text's (mathtext's 0.7).
pub(super) const SUB_SCALE: f64 = 0.7;
/// How far a subscript's baseline drops below the text's, as a fraction of the text's size.
pub(super) const SUB_DROP: f64 = 0.2;
/// The longest string drawn: anything longer is cut and ends in "…".
pub(super) const MAX_CHARS: usize = 300;

/// One run of text: its characters and whether it is a subscript.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Piece {
    pub(super) text: String,
    pub(super) sub: bool,
}

/// Split marked-up text into runs (see the module's documentation).
pub(super) fn pieces(s: &str) -> Vec<Piece> {
    let mut out: Vec<Piece> = Vec::new();
    let mut base = String::new();
    let mut rest = s;
    while let Some(i) = rest.find("_{") {
        base.push_str(&rest[..i]);
        let after = &rest[i + 2..];
        if let Some(lit) = after.strip_prefix('{') {
            base.push_str("_{");
            rest = lit;
            continue;
        }
        match after.find('}') {
            Some(j) if j > 0 && !after[..j].contains('{') => {
                if !base.is_empty() {
                    out.push(Piece { text: std::mem::take(&mut base), sub: false });
                }
                out.push(Piece { text: after[..j].to_owned(), sub: true });
                rest = &after[j + 1..];
            }
            _ => {
                base.push_str("_{");
                rest = after;
            }
        }
    }
    base.push_str(rest);
    if !base.is_empty() {
        out.push(Piece { text: base, sub: false });
    }
    out
}

/// Text from outside (run ids, model and campaign names, reference labels)
/// made safe to put into marked-up text: it is drawn as it is written.
pub(crate) fn escape(s: &str) -> String {
    s.replace("_{", "_{{")
}

/// The text without its markup (subscripts inline), e.g. for an SVG title.
pub(crate) fn plain(s: &str) -> String {
    pieces(s).into_iter().map(|p| p.text).collect()
}

/// Marked-up text for the page: escaped by the template, subscripts as `<sub>`.
pub(crate) fn html(s: &str) -> maud::Markup {
    maud::html! {
        @for p in pieces(s) {
            @if p.sub { sub { (p.text) } } @else { (p.text) }
        }
    }
}

/// At most `max` characters of `s`; a longer string is cut and ends in "…".
pub(crate) fn cap(s: &str, max: usize) -> std::borrow::Cow<'_, str> {
    match s.char_indices().nth(max) {
        None => s.into(),
        Some(_) => {
            let end = s.char_indices().nth(max.saturating_sub(1)).map_or(s.len(), |(i, _)| i);
            format!("{}…", &s[..end]).into()
        }
    }
}

/// A colour.
type Rgb = (u8, u8, u8);
/// A point, px.
type Px = (i32, i32);

/// A string drawn, where it went (pixels, the ink's extent approximately:
/// the layout width, from the cap height above the baseline to the descenders).
#[derive(Debug, Clone, PartialEq)]
pub struct DrawnText {
    /// The text as given (with its markup).
    pub text: String,
    /// Its size, px.
    pub size_px: f64,
    /// Upper-left and lower-right corner, px.
    pub extent: ((i32, i32), (i32, i32)),
}

/// A polyline drawn (lines, curves, the legend's samples).
#[derive(Debug, Clone, PartialEq)]
pub struct DrawnLine {
    /// Stroke colour.
    pub rgb: (u8, u8, u8),
    /// Stroke width, px.
    pub width: u32,
    /// Its vertices, px.
    pub points: Vec<(i32, i32)>,
}

/// What a figure drew, recorded by the backend that typesets its text.
#[derive(Debug, Clone, Default)]
pub struct DrawLog {
    /// Every string.
    pub texts: Vec<DrawnText>,
    /// Every polyline.
    pub lines: Vec<DrawnLine>,
    /// Every rectangle: colour, filled, upper-left and lower-right corner, px.
    pub rects: Vec<(Rgb, bool, Px, Px)>,
    /// Shapes drawn of any kind (lines, rectangles, circles, polygons, strings).
    pub shapes: usize,
}

/// A drawing backend that typesets marked-up text (and can log what it draws).
pub(super) struct Typeset<'l, DB> {
    inner: DB,
    log: Option<&'l RefCell<DrawLog>>,
}

impl<'l, DB: DrawingBackend> Typeset<'l, DB> {
    /// Wrap `inner`.
    pub(super) fn new(inner: DB) -> Self {
        Typeset { inner, log: None }
    }

    /// Wrap `inner`, recording into `log`.
    pub(super) fn logged(inner: DB, log: &'l RefCell<DrawLog>) -> Self {
        Typeset { inner, log: Some(log) }
    }

    fn count(&self) {
        if let Some(l) = self.log {
            l.borrow_mut().shapes += 1;
        }
    }
}

/// A plain style like `st` at `size`, anchored at its upper left.
fn run_style<'a, T: BackendTextStyle>(st: &'a T, size: f64) -> TextStyle<'a> {
    TextStyle {
        font: FontDesc::new(st.family(), size, st.style()).transform(st.transform()),
        color: st.color(),
        pos: Pos::new(HPos::Left, VPos::Top),
    }
}

/// The runs of a string with their widths and offsets from the string's
/// upper left (text frame, px), and the whole string's width and height.
type Laid = (Vec<(Piece, f64, (i32, i32))>, i32, i32);

fn lay_out<T: BackendTextStyle>(pieces: Vec<Piece>, st: &T) -> Result<Laid, T::FontError> {
    let size = st.size();
    let ((_, y0), (_, y1)) = st.layout_box("")?;
    let height = y1 - y0;
    let mut x = 0;
    let mut out = Vec::with_capacity(pieces.len());
    for p in pieces {
        let s = if p.sub { size * SUB_SCALE } else { size };
        let ((a, _), (b, _)) = run_style(st, s).layout_box(&p.text).unwrap_or(((0, 0), (0, 0)));
        // Baselines sit at half the size below a run's top (plotters' placement).
        let dy = if p.sub { (size / 2.0 + SUB_DROP * size - s / 2.0).round() as i32 } else { 0 };
        out.push((p, s, (x, dy)));
        x += b - a;
    }
    Ok((out, x, height))
}

/// The offset of a box's upper left from its anchor point.
fn anchor_offset(anchor: Pos, w: i32, h: i32) -> (i32, i32) {
    let dx = match anchor.h_pos {
        HPos::Left => 0,
        HPos::Right => -w,
        HPos::Center => -w / 2,
    };
    let dy = match anchor.v_pos {
        VPos::Top => 0,
        VPos::Center => -h / 2,
        VPos::Bottom => -h,
    };
    (dx, dy)
}

type DErr<E> = DrawingErrorKind<E>;

impl<DB: DrawingBackend> DrawingBackend for Typeset<'_, DB> {
    type ErrorType = DB::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }
    fn ensure_prepared(&mut self) -> Result<(), DErr<DB::ErrorType>> {
        self.inner.ensure_prepared()
    }
    fn present(&mut self) -> Result<(), DErr<DB::ErrorType>> {
        self.inner.present()
    }
    fn draw_pixel(&mut self, point: BackendCoord, color: BackendColor) -> Result<(), DErr<DB::ErrorType>> {
        self.inner.draw_pixel(point, color)
    }
    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        s: &S,
    ) -> Result<(), DErr<DB::ErrorType>> {
        self.count();
        if let Some(l) = self.log {
            let c = s.color().rgb;
            l.borrow_mut().lines.push(DrawnLine { rgb: c, width: s.stroke_width(), points: vec![from, to] });
        }
        self.inner.draw_line(from, to, s)
    }
    fn draw_rect<S: BackendStyle>(
        &mut self,
        ul: BackendCoord,
        br: BackendCoord,
        s: &S,
        fill: bool,
    ) -> Result<(), DErr<DB::ErrorType>> {
        self.count();
        if let Some(l) = self.log {
            l.borrow_mut().rects.push((s.color().rgb, fill, ul, br));
        }
        self.inner.draw_rect(ul, br, s, fill)
    }
    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        s: &S,
    ) -> Result<(), DErr<DB::ErrorType>> {
        self.count();
        match self.log {
            Some(l) => {
                let points: Vec<BackendCoord> = path.into_iter().collect();
                l.borrow_mut().lines.push(DrawnLine {
                    rgb: s.color().rgb,
                    width: s.stroke_width(),
                    points: points.clone(),
                });
                self.inner.draw_path(points, s)
            }
            None => self.inner.draw_path(path, s),
        }
    }
    fn draw_circle<S: BackendStyle>(
        &mut self,
        c: BackendCoord,
        r: u32,
        s: &S,
        fill: bool,
    ) -> Result<(), DErr<DB::ErrorType>> {
        self.count();
        self.inner.draw_circle(c, r, s, fill)
    }
    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        s: &S,
    ) -> Result<(), DErr<DB::ErrorType>> {
        self.count();
        self.inner.fill_polygon(vert, s)
    }
    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), DErr<DB::ErrorType>> {
        self.inner.blit_bitmap(pos, size, src)
    }

    fn estimate_text_size<T: BackendTextStyle>(
        &self,
        text: &str,
        st: &T,
    ) -> Result<(u32, u32), DErr<DB::ErrorType>> {
        let text = cap(text, MAX_CHARS);
        let (_, w, h) = lay_out(pieces(&text), st).map_err(|e| DrawingErrorKind::FontError(Box::new(e)))?;
        Ok((w.max(0) as u32, h.max(0) as u32))
    }

    fn draw_text<T: BackendTextStyle>(
        &mut self,
        text: &str,
        st: &T,
        pos: BackendCoord,
    ) -> Result<(), DErr<DB::ErrorType>> {
        if st.color().alpha == 0.0 || text.is_empty() {
            return Ok(());
        }
        let text = cap(text, MAX_CHARS);
        let runs = pieces(&text);
        let (laid, w, h) = lay_out(runs, st).map_err(|e| DrawingErrorKind::FontError(Box::new(e)))?;
        let (dx, dy) = anchor_offset(st.anchor(), w, h);
        let trans = st.transform();
        let size = st.size();
        if let Some(l) = self.log {
            // Ink: from the cap height above the baseline (half the size below
            // the top, as plotters places it) to the descenders.
            let base = dy as f64 + size / 2.0;
            let a = trans.transform(dx, (base - 0.76 * size).round() as i32);
            let b = trans.transform(dx + w, (base + 0.24 * size).round() as i32);
            let ul = (pos.0 + a.0.min(b.0), pos.1 + a.1.min(b.1));
            let br = (pos.0 + a.0.max(b.0), pos.1 + a.1.max(b.1));
            let mut l = l.borrow_mut();
            l.shapes += 1;
            l.texts.push(DrawnText { text: text.to_string(), size_px: size, extent: (ul, br) });
        }
        if laid.len() == 1 && !laid[0].0.sub && text.len() == laid[0].0.text.len() {
            // Plain text: exactly what plotters draws.
            return self.inner.draw_text(&text, st, pos);
        }
        for (piece, s, (ox, oy)) in &laid {
            let (tx, ty) = trans.transform(dx + ox, dy + oy);
            self.inner.draw_text(&piece.text, &run_style(st, *s), (pos.0 + tx, pos.1 + ty))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use plotters::prelude::*;

    use super::super::style;
    use super::*;

    fn p(text: &str, sub: bool) -> Piece {
        Piece { text: text.into(), sub }
    }

    #[test]
    fn markup_splits_into_runs() {
        assert_eq!(pieces("C_{D}"), [p("C", false), p("D", true)]);
        assert_eq!(
            pieces("Re_{eff} = TF · Re_{test}"),
            [p("Re", false), p("eff", true), p(" = TF · Re", false), p("test", true)]
        );
        assert_eq!(pieces("run_7 and a_b"), [p("run_7 and a_b", false)]);
        // Unclosed or empty braces, and escaped text, are literal.
        assert_eq!(pieces("x_{ and _{}"), [p("x_{ and _{}", false)]);
        assert_eq!(pieces(&escape("id_{x}")), [p("id_{x}", false)]);
        assert_eq!(plain("C_{m x} at run_{{1}"), "Cm x at run_{1}");
    }

    #[test]
    fn the_page_gets_sub_elements_and_escaped_text() {
        assert_eq!(html("C_{D} of <b>_{{x}").into_string(), "C<sub>D</sub> of &lt;b&gt;_{x}");
    }

    #[test]
    fn cap_cuts_long_text_and_says_so() {
        assert_eq!(cap("short", 10), "short");
        let long = "é".repeat(1000);
        let c = cap(&long, 80);
        assert_eq!(c.chars().count(), 80);
        assert!(c.ends_with('…'));
    }

    /// Ink bounding box (x0, y0, x1, y1) of the dark pixels in columns x0..x1.
    fn ink(buf: &[u8], w: usize, cols: std::ops::Range<usize>) -> Option<(usize, usize, usize, usize)> {
        let mut bb: Option<(usize, usize, usize, usize)> = None;
        for (i, px) in buf.chunks(3).enumerate() {
            let (x, y) = (i % w, i / w);
            if cols.contains(&x) && px[0] < 128 {
                bb = Some(match bb {
                    None => (x, y, x, y),
                    Some((a, b, c, d)) => (a.min(x), b.min(y), c.max(x), d.max(y)),
                });
            }
        }
        bb
    }

    /// A PNG-backend pixel test: in "H_{H}" the second H's ink is smaller
    /// and its bottom lower than the first's, and no underscore is drawn
    /// (the underscore would be ink below the first H).
    #[test]
    fn a_subscript_is_drawn_smaller_and_lower_in_the_bitmap() {
        style::register_fonts();
        let (w, h) = (200usize, 100usize);
        let mut buf = vec![255u8; w * h * 3];
        let split;
        {
            let root =
                Typeset::new(BitMapBackend::with_buffer(&mut buf, (w as u32, h as u32))).into_drawing_area();
            root.draw(&Text::new("H_{H}", (20, 30), style::text(40.0))).unwrap();
            split = 20 + root.estimate_text_size("H", &style::text(40.0)).unwrap().0 as usize;
            root.present().unwrap();
        }
        let big = ink(&buf, w, 0..split).expect("the H");
        let small = ink(&buf, w, split..w).expect("the subscript H");
        let (bh, sh) = (big.3 - big.1, small.3 - small.1);
        assert!((sh as f64) < 0.8 * bh as f64 && (sh as f64) > 0.6 * bh as f64, "heights {bh} {sh}");
        assert!(small.3 > big.3 + 4, "the subscript's bottom {} is not below the base's {}", small.3, big.3);
        assert!(small.1 > big.1, "the subscript's top is not lower");
        // The layout width is the runs' widths: narrower than the raw markup.
        let root =
            Typeset::new(BitMapBackend::with_buffer(&mut buf, (w as u32, h as u32))).into_drawing_area();
        let typeset = root.estimate_text_size("H_{H}", &style::text(40.0)).unwrap().0;
        let raw = plotters::style::FontDesc::from(("sans-serif", 40.0)).box_size("H_{H}").unwrap().0;
        assert!(typeset < raw && typeset > split as u32 - 20, "{typeset} {raw}");
    }

    #[test]
    fn the_log_records_extents_of_rotated_and_anchored_text() {
        style::register_fonts();
        let log = RefCell::new(DrawLog::default());
        let mut doc = String::new();
        {
            let root =
                Typeset::logged(SVGBackend::with_string(&mut doc, (400, 300)), &log).into_drawing_area();
            let st = style::text(30.0).pos(Pos::new(HPos::Right, VPos::Top));
            root.draw(&Text::new("Right", (390, 20), st)).unwrap();
            let rot = style::text(30.0).transform(FontTransform::Rotate270);
            root.draw(&Text::new("Up C_{D}", (40, 250), rot)).unwrap();
        }
        let log = log.into_inner();
        assert_eq!(log.texts.len(), 2);
        let ((x0, _), (x1, _)) = log.texts[0].extent;
        assert_eq!(x1, 390);
        assert!(x0 < 390 - 50);
        // Rotated: tall and narrow, going up from the anchor.
        let ((a, b), (c, d)) = log.texts[1].extent;
        assert!(d - b > 2 * (c - a), "{:?}", log.texts[1].extent);
        assert!(d <= 250 && b < 200);
    }
}
