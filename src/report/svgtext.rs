//! SVG with its text as glyph outlines: the font travels with the figure.
//!
//! plotters' SVG backend writes text as `<text font-family="sans-serif">`,
//! which a viewer renders with whatever font it has, so widths, and with
//! them the layout plotters computed, change from machine to machine. This
//! backend wraps it and draws text itself: each glyph of the embedded
//! DejaVu Sans ([`super::style`]) is written once as a `<path>` in `<defs>`
//! (in font units) and placed with `<use>`, at the position and with the
//! anchor and rotation plotters asked for, the way plotters' bitmap
//! renderer places them. The file needs no font and looks the same
//! everywhere, in a browser, in Inkscape or inlined in the HTML report
//! (glyph ids carry a per-figure prefix so several figures can share a page).

use std::collections::HashMap;
use std::fmt::Write as _;
use std::sync::OnceLock;

use ab_glyph::{Font, FontRef, GlyphId, OutlineCurve, PxScale, ScaleFont};
use plotters::backend::SVGBackend;
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingBackend, DrawingErrorKind, FontStyle,
    FontTransform,
};

use super::style;

/// The three faces, parsed once.
fn faces() -> &'static [FontRef<'static>; 3] {
    static FACES: OnceLock<[FontRef<'static>; 3]> = OnceLock::new();
    FACES.get_or_init(|| {
        [FontStyle::Normal, FontStyle::Bold, FontStyle::Oblique]
            .map(|s| FontRef::try_from_slice(style::font_bytes(s)).expect("the embedded DejaVu faces parse"))
    })
}

fn face_index(s: FontStyle) -> usize {
    match s {
        FontStyle::Normal => 0,
        FontStyle::Bold => 1,
        FontStyle::Oblique | FontStyle::Italic => 2,
    }
}

/// The glyph definitions and placed text of one figure.
#[derive(Debug, Default)]
pub(super) struct GlyphSink {
    prefix: String,
    ids: HashMap<(usize, GlyphId), String>,
    defs: String,
    body: String,
}

impl GlyphSink {
    /// A sink whose element ids start with `prefix` (unique per figure).
    pub(super) fn new(prefix: &str) -> GlyphSink {
        GlyphSink { prefix: prefix.to_owned(), ..GlyphSink::default() }
    }

    fn glyph_ref(&mut self, face: usize, id: GlyphId) -> Option<String> {
        if let Some(r) = self.ids.get(&(face, id)) {
            return Some(r.clone());
        }
        let outline = faces()[face].outline(id)?;
        let mut d = String::new();
        let mut last = None;
        let pt = |d: &mut String, p: ab_glyph::Point| {
            let _ = write!(d, "{} {} ", p.x.round(), p.y.round());
        };
        for c in &outline.curves {
            let (start, end) = match c {
                OutlineCurve::Line(a, b) | OutlineCurve::Quad(a, _, b) | OutlineCurve::Cubic(a, _, _, b) => {
                    (*a, *b)
                }
            };
            if last != Some(start) {
                if last.is_some() {
                    d.push_str("Z ");
                }
                d.push('M');
                pt(&mut d, start);
            }
            match c {
                OutlineCurve::Line(_, b) => {
                    d.push('L');
                    pt(&mut d, *b);
                }
                OutlineCurve::Quad(_, c1, b) => {
                    d.push('Q');
                    pt(&mut d, *c1);
                    pt(&mut d, *b);
                }
                OutlineCurve::Cubic(_, c1, c2, b) => {
                    d.push('C');
                    pt(&mut d, *c1);
                    pt(&mut d, *c2);
                    pt(&mut d, *b);
                }
            }
            last = Some(end);
        }
        d.push('Z');
        let name = format!("{}g{}-{}", self.prefix, face, id.0);
        let _ = writeln!(self.defs, "<path id=\"{name}\" d=\"{d}\"/>");
        self.ids.insert((face, id), name.clone());
        Some(name)
    }

    /// Put the definitions and text into a finished SVG document (before `</svg>`).
    pub(super) fn finish(self, mut svg: String) -> String {
        let tail = svg.rfind("</svg>").unwrap_or(svg.len());
        let insert = format!("<defs>\n{}</defs>\n{}", self.defs, self.body);
        svg.insert_str(tail, &insert);
        svg
    }
}

fn svg_colour(c: BackendColor) -> String {
    format!("#{:02X}{:02X}{:02X}", c.rgb.0, c.rgb.1, c.rgb.2)
}

/// An SVG backend that writes text as outlines into a [`GlyphSink`].
pub(super) struct OutlineSvg<'a> {
    inner: SVGBackend<'a>,
    sink: &'a std::cell::RefCell<GlyphSink>,
}

impl<'a> OutlineSvg<'a> {
    /// Draw into `buf` (a complete SVG document once the backend is dropped);
    /// the text goes into `sink`, to be merged with [`GlyphSink::finish`].
    pub(super) fn new(
        buf: &'a mut String,
        size: (u32, u32),
        sink: &'a std::cell::RefCell<GlyphSink>,
    ) -> Self {
        OutlineSvg { inner: SVGBackend::with_string(buf, size), sink }
    }
}

type DErr = DrawingErrorKind<std::io::Error>;

impl DrawingBackend for OutlineSvg<'_> {
    type ErrorType = std::io::Error;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }
    fn ensure_prepared(&mut self) -> Result<(), DErr> {
        self.inner.ensure_prepared()
    }
    fn present(&mut self) -> Result<(), DErr> {
        self.inner.present()
    }
    fn draw_pixel(&mut self, point: BackendCoord, color: BackendColor) -> Result<(), DErr> {
        self.inner.draw_pixel(point, color)
    }
    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        s: &S,
    ) -> Result<(), DErr> {
        self.inner.draw_line(from, to, s)
    }
    fn draw_rect<S: BackendStyle>(
        &mut self,
        ul: BackendCoord,
        br: BackendCoord,
        s: &S,
        fill: bool,
    ) -> Result<(), DErr> {
        self.inner.draw_rect(ul, br, s, fill)
    }
    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        s: &S,
    ) -> Result<(), DErr> {
        self.inner.draw_path(path, s)
    }
    fn draw_circle<S: BackendStyle>(
        &mut self,
        c: BackendCoord,
        r: u32,
        s: &S,
        fill: bool,
    ) -> Result<(), DErr> {
        self.inner.draw_circle(c, r, s, fill)
    }
    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        s: &S,
    ) -> Result<(), DErr> {
        self.inner.fill_polygon(vert, s)
    }
    fn blit_bitmap(&mut self, pos: BackendCoord, size: (u32, u32), src: &[u8]) -> Result<(), DErr> {
        self.inner.blit_bitmap(pos, size, src)
    }

    fn draw_text<T: BackendTextStyle>(&mut self, text: &str, st: &T, pos: BackendCoord) -> Result<(), DErr> {
        let color = st.color();
        if color.alpha == 0.0 || text.is_empty() {
            return Ok(());
        }
        let ((x0, y0), (x1, y1)) =
            st.layout_box(text).map_err(|e| DrawingErrorKind::FontError(Box::new(e)))?;
        let (w, h) = (x1 - x0, y1 - y0);
        let dx = match st.anchor().h_pos {
            HPos::Left => 0,
            HPos::Right => -w,
            HPos::Center => -w / 2,
        };
        let dy = match st.anchor().v_pos {
            VPos::Top => 0,
            VPos::Center => -h / 2,
            VPos::Bottom => -h,
        };
        let face = face_index(st.style());
        let size = st.size() as f32;
        let font = faces()[face].as_scaled(PxScale::from(size));
        let (sx, sy) = (font.h_scale_factor(), font.v_scale_factor());
        let base_y = pos.1 as f32 + dy as f32 + size / 2.0;
        let mut pen = pos.0 as f32 + dx as f32;
        let mut sink = self.sink.borrow_mut();
        let rotate = match st.transform() {
            FontTransform::None => None,
            FontTransform::Rotate90 => Some(90),
            FontTransform::Rotate180 => Some(180),
            FontTransform::Rotate270 => Some(270),
        };
        let mut out = String::new();
        match rotate {
            Some(a) => {
                let _ = write!(out, "<g transform=\"rotate({a} {} {})\" ", pos.0, pos.1);
            }
            None => out.push_str("<g "),
        }
        let _ = writeln!(out, "fill=\"{}\" fill-opacity=\"{}\">", svg_colour(color), color.alpha);
        let mut prev: Option<GlyphId> = None;
        for ch in text.chars() {
            let id = font.glyph_id(ch);
            if let Some(p) = prev {
                pen += font.kern(p, id);
            }
            prev = Some(id);
            if let Some(r) = sink.glyph_ref(face, id) {
                let _ = writeln!(
                    out,
                    "<use href=\"#{r}\" transform=\"translate({:.2} {:.2}) scale({:.5} {:.5})\"/>",
                    pen, base_y, sx, -sy
                );
            }
            pen += font.h_advance(id);
        }
        out.push_str("</g>\n");
        sink.body.push_str(&out);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use std::cell::RefCell;

    use plotters::prelude::*;
    use plotters::style::text_anchor::{HPos, Pos, VPos};

    use super::*;

    fn render(f: impl Fn(&DrawingArea<OutlineSvg<'_>, plotters::coord::Shift>)) -> String {
        style::register_fonts();
        let sink = RefCell::new(GlyphSink::new("t-"));
        let mut doc = String::new();
        {
            let root = OutlineSvg::new(&mut doc, (400, 200), &sink).into_drawing_area();
            f(&root);
            root.present().unwrap();
        }
        sink.into_inner().finish(doc)
    }

    #[test]
    fn text_becomes_shared_glyph_outlines() {
        let svg = render(|root| {
            root.draw(&Text::new("AVA A", (10, 50), style::text(30.0))).unwrap();
        });
        assert!(!svg.contains("<text"), "{svg}");
        // Glyphs are defined once and placed once per occurrence (the space has no outline).
        assert_eq!(svg.matches("<path id=\"t-g0-").count(), 2);
        assert_eq!(svg.matches("<use href=\"#t-g0-").count(), 4);
        assert!(svg.trim_end().ends_with("</svg>"));
        let defs = svg.find("<defs>").unwrap();
        assert!(defs > svg.find("<svg").unwrap());
    }

    #[test]
    fn anchors_and_rotation_follow_plotters() {
        // Right-anchored text ends where it is placed: its first glyph starts
        // one layout width to the left.
        style::register_fonts();
        let st = style::text(30.0).pos(Pos::new(HPos::Right, VPos::Top));
        let width = plotters::style::FontDesc::from(("sans-serif", 30.0)).box_size("Hello").unwrap().0;
        let svg = render(|root| {
            root.draw(&Text::new("Hello", (300, 50), st.clone())).unwrap();
        });
        let at = svg.find("translate(").unwrap() + "translate(".len();
        let x: f64 = svg[at..].split(' ').next().unwrap().parse().unwrap();
        assert!((x - (300.0 - width as f64)).abs() < 1.0, "first glyph at {x}, width {width}");
        let rot = render(|root| {
            root.draw(&Text::new("Fy", (40, 100), style::text(30.0).transform(FontTransform::Rotate270)))
                .unwrap();
        });
        assert!(rot.contains("rotate(270 40 100)"), "{rot}");
    }
}
