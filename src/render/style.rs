//! The look shared by every picture: the embedded DejaVu Sans font (registered with
//! plotters' ab_glyph text backend once, so that no system font library is needed; its
//! licence is `fonts/DejaVuSans-LICENSE.txt`), text sizes, and the colours of pillars,
//! beads, the centre-of-mass trail, the locked-speed reference and the series of a sweep.

use plotters::style::{FontStyle, RGBColor, register_font};
use std::sync::Once;

/// The family name the embedded font is registered under.
pub const FONT: &str = "sans-serif";
/// Axis tick labels.
pub const TICK_SIZE: f64 = 16.0;
/// Axis names, legend entries and captions.
pub const LABEL_SIZE: f64 = 20.0;

/// Pillar fill (and their periodic images).
pub const PILLAR: RGBColor = RGBColor(175, 175, 175);
/// Bead fill of the worm in the movie and the last instant of the outline.
pub const BEAD: RGBColor = RGBColor(20, 60, 160);
/// The centre-of-mass path.
pub const TRAIL: RGBColor = RGBColor(205, 40, 40);
/// The start of the centre-of-mass path.
pub const START: RGBColor = RGBColor(20, 150, 40);
/// The locked speed sqrt(2) q/L (line or hollow markers).
pub const REFERENCE: RGBColor = RGBColor(110, 110, 110);

/// Series colours of a sweep, in the order of the sorted series (Okabe-Ito, readable by
/// colour-blind readers), so that a series keeps its colour in every plot of the sweep.
const PALETTE: [RGBColor; 6] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
];

/// The colour of series `i` of a sweep.
pub fn series_colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Register the embedded font (idempotent); every drawing starts with this.
pub fn ensure_font() {
    static REGISTER: Once = Once::new();
    REGISTER.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("fonts/DejaVuSans.ttf");
        if register_font(FONT, FontStyle::Normal, bytes).is_err() {
            unreachable!("the embedded DejaVu Sans is a valid TrueType font")
        }
    });
}
