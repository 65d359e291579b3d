//! The look of every figure: one embedded font, one palette, one set of sizes.
//!
//! Figures are made for print: 1600 × 1000 px (a page-wide figure at about
//! 200 dpi), labels at 30 px and titles at 40 px, so that text stays legible
//! when the figure is shrunk to a column. The font is DejaVu Sans, compiled
//! into the binary (the `dejavu` crate) and registered with plotters'
//! `ab_glyph` renderer as the `sans-serif` family: no system font is looked
//! up, so a figure renders the same on every machine. The SVG files carry
//! the same glyphs as outlines ([`super::svgtext`]).

use std::sync::Once;

use plotters::style::{FontFamily, FontStyle, RGBColor, TextStyle};

/// Figure width, px.
pub(super) const WIDTH: u32 = 1600;
/// Figure height, px.
pub(super) const HEIGHT: u32 = 1000;
/// Height of a run diagnostic (two panels), px.
pub(super) const DIAG_HEIGHT: u32 = 1300;
/// Title size, px.
pub(super) const TITLE_PX: f64 = 40.0;
/// Axis description size, px.
pub(super) const LABEL_PX: f64 = 32.0;
/// Tick label size, px.
pub(super) const TICK_PX: f64 = 28.0;
/// Legend and annotation size, px.
pub(super) const LEGEND_PX: f64 = 28.0;
/// Outer margin, px.
pub(super) const MARGIN: u32 = 24;
/// Marker radius, px.
pub(super) const MARKER: i32 = 10;
/// Line width of data lines, px.
pub(super) const LINE_W: u32 = 3;

/// The font family every figure uses.
pub(super) const FAMILY: FontFamily<'static> = FontFamily::SansSerif;

/// Series colours (Okabe–Ito, distinguishable by colour-blind readers and in grey).
pub(super) const PALETTE: [RGBColor; 7] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(86, 180, 233),
    RGBColor(230, 159, 0),
    RGBColor(0, 0, 0),
];

/// Colour of the i-th series.
pub(super) fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Shading of a steady point window.
pub(super) const SHADE_POINT: RGBColor = RGBColor(0, 158, 115);
/// Shading of a wind-off (zero) window.
pub(super) const SHADE_ZERO: RGBColor = RGBColor(86, 180, 233);
/// Shading of a steady hold below the minimum q.
pub(super) const SHADE_LOW: RGBColor = RGBColor(150, 150, 150);
/// Gaps in the recording.
pub(super) const GAP: RGBColor = RGBColor(200, 0, 0);
/// Recorded events.
pub(super) const EVENT: RGBColor = RGBColor(110, 110, 110);
/// Published reference data (open markers): dark grey, then a dark red-purple.
pub(super) const REFERENCE: [RGBColor; 2] = [RGBColor(60, 60, 60), RGBColor(120, 40, 90)];
/// Grid lines.
pub(super) const GRID: RGBColor = RGBColor(225, 225, 225);

static FONTS: Once = Once::new();

/// Register the embedded font with plotters (idempotent, thread-safe).
pub(super) fn register_fonts() {
    FONTS.call_once(|| {
        for (style, bytes) in [
            (FontStyle::Normal, dejavu::sans::regular()),
            (FontStyle::Bold, dejavu::sans::bold()),
            (FontStyle::Oblique, dejavu::sans::oblique()),
            (FontStyle::Italic, dejavu::sans::oblique()),
        ] {
            // The bytes are DejaVu's own TTFs: parsing them cannot fail.
            let _ = plotters::style::register_font(FAMILY.as_str(), style, bytes);
        }
    });
}

/// The font's bytes for a plotters style (for the SVG outlines).
pub(super) fn font_bytes(style: FontStyle) -> &'static [u8] {
    match style {
        FontStyle::Bold => dejavu::sans::bold(),
        FontStyle::Oblique | FontStyle::Italic => dejavu::sans::oblique(),
        FontStyle::Normal => dejavu::sans::regular(),
    }
}

/// Text at `px`.
pub(super) fn text(px: f64) -> TextStyle<'static> {
    TextStyle::from((FAMILY, px))
}

/// Title text.
pub(super) fn title() -> TextStyle<'static> {
    TextStyle::from((FAMILY, TITLE_PX, FontStyle::Bold))
}
