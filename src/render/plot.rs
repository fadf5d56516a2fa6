//! A plot frame on a [`Canvas`]: data ranges mapped onto a plot area (optionally with
//! equal aspect ratio), data drawn in data coordinates, then axes with ticks at 1-2-5
//! steps and their numbers, short axis labels, a title and a legend drawn around it.

use super::font::{draw_text, text_height, text_width};
use super::raster::{BLACK, Canvas, Rgb, WHITE};

/// Label scale (font pixels per glyph pixel).
const TEXT_SCALE: usize = 2;
/// Margins around the plot area: left, top, right, bottom.
const MARGINS: [f64; 4] = [90.0, 40.0, 20.0, 60.0];

/// A plot under construction.
pub struct Plot {
    canvas: Canvas,
    /// left, top, right, bottom in pixels.
    area: [f64; 4],
    x: [f64; 2],
    y: [f64; 2],
}

/// A range widened when empty, so that it maps to a non-zero width.
fn nonempty(range: [f64; 2]) -> [f64; 2] {
    let [a, b] = range;
    if b > a {
        range
    } else {
        let pad = (a.abs() * 0.1).max(0.5);
        [a - pad, a + pad]
    }
}

/// Tick positions at a 1-2-5 step covering about six intervals of `range`, and the
/// decimals their labels need.
fn ticks(range: [f64; 2]) -> (Vec<f64>, usize) {
    let raw = (range[1] - range[0]) / 6.0;
    let magnitude = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * magnitude)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * magnitude);
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    let first = (range[0] / step).ceil() as i64;
    let last = (range[1] / step).floor() as i64;
    ((first..=last).map(|i| i as f64 * step).collect(), decimals)
}

impl Plot {
    /// A `width` x `height` plot of the data ranges `x` and `y`; with `equal_aspect` the
    /// narrower range is widened about its centre so one data unit is as long in x as in y.
    pub fn new(width: usize, height: usize, x: [f64; 2], y: [f64; 2], equal_aspect: bool) -> Self {
        let [left, top, right, bottom] = MARGINS;
        let area = [left, top, width as f64 - right, height as f64 - bottom];
        let (mut x, mut y) = (nonempty(x), nonempty(y));
        if equal_aspect {
            let (w, h) = (area[2] - area[0], area[3] - area[1]);
            let scale = (w / (x[1] - x[0])).min(h / (y[1] - y[0]));
            let widen = |r: [f64; 2], pixels: f64| {
                let (centre, half) = ((r[0] + r[1]) / 2.0, pixels / scale / 2.0);
                [centre - half, centre + half]
            };
            x = widen(x, w);
            y = widen(y, h);
        }
        Self {
            canvas: Canvas::new(width, height),
            area,
            x,
            y,
        }
    }

    /// The pixel position of the data point (x, y).
    pub fn px(&self, x: f64, y: f64) -> [f64; 2] {
        let [left, top, right, bottom] = self.area;
        [
            left + (x - self.x[0]) / (self.x[1] - self.x[0]) * (right - left),
            bottom - (y - self.y[0]) / (self.y[1] - self.y[0]) * (bottom - top),
        ]
    }

    /// Pixels per data unit along x.
    fn x_scale(&self) -> f64 {
        (self.area[2] - self.area[0]) / (self.x[1] - self.x[0])
    }

    /// The data range shown along x and along y.
    pub fn ranges(&self) -> ([f64; 2], [f64; 2]) {
        (self.x, self.y)
    }

    /// A filled disc of data radius `r` (equal-aspect plots).
    pub fn disc(&mut self, x: f64, y: f64, r: f64, color: Rgb) {
        let [cx, cy] = self.px(x, y);
        let scale = self.x_scale();
        self.canvas.fill_circle(cx, cy, r * scale, color);
    }

    /// A polyline through data points, `width` pixels wide.
    pub fn polyline(&mut self, points: &[[f64; 2]], width: f64, color: Rgb) {
        for pair in points.windows(2) {
            let (a, b) = (
                self.px(pair[0][0], pair[0][1]),
                self.px(pair[1][0], pair[1][1]),
            );
            self.canvas.line(a, b, width, color);
        }
    }

    /// A filled marker of `radius` pixels at a data point.
    pub fn marker(&mut self, x: f64, y: f64, radius: f64, color: Rgb) {
        let [cx, cy] = self.px(x, y);
        self.canvas.fill_circle(cx, cy, radius, color);
    }

    /// A hollow marker of `radius` pixels at a data point.
    pub fn ring(&mut self, x: f64, y: f64, radius: f64, color: Rgb) {
        let [cx, cy] = self.px(x, y);
        self.canvas.circle(cx, cy, radius, 2.0, color);
    }

    /// Clear the margins, draw the axes, ticks, labels, title and legend; the image.
    pub fn finish(
        mut self,
        x_label: &str,
        y_label: &str,
        title: &str,
        legend: &[(String, Rgb)],
    ) -> Canvas {
        let [left, top, right, bottom] = self.area.map(|v| v.round() as i64);
        let (w, h) = (self.canvas.width() as i64, self.canvas.height() as i64);
        for [x0, y0, x1, y1] in [
            [0, 0, w, top],
            [0, bottom, w, h],
            [0, 0, left, h],
            [right, 0, w, h],
        ] {
            self.canvas.fill_rect(x0, y0, x1, y1, WHITE);
        }
        for [x0, y0, x1, y1] in [
            [left - 1, top - 1, right + 1, top + 1],
            [left - 1, bottom - 1, right + 1, bottom + 1],
            [left - 1, top - 1, left + 1, bottom + 1],
            [right - 1, top - 1, right + 1, bottom + 1],
        ] {
            self.canvas.fill_rect(x0, y0, x1, y1, BLACK);
        }
        let glyph_h = text_height(TEXT_SCALE) as i64;
        let (xs, x_decimals) = ticks(self.x);
        for x in xs {
            let px = self.px(x, self.y[0])[0].round() as i64;
            self.canvas
                .fill_rect(px - 1, bottom, px + 1, bottom + 8, BLACK);
            let label = format!("{x:.x_decimals$}");
            let half = text_width(&label, TEXT_SCALE) as i64 / 2;
            draw_text(
                &mut self.canvas,
                px - half,
                bottom + 12,
                &label,
                TEXT_SCALE,
                BLACK,
            );
        }
        let (ys, y_decimals) = ticks(self.y);
        for y in ys {
            let py = self.px(self.x[0], y)[1].round() as i64;
            self.canvas.fill_rect(left - 8, py - 1, left, py + 1, BLACK);
            let label = format!("{y:.y_decimals$}");
            let width = text_width(&label, TEXT_SCALE) as i64;
            draw_text(
                &mut self.canvas,
                left - 12 - width,
                py - glyph_h / 2,
                &label,
                TEXT_SCALE,
                BLACK,
            );
        }
        let x_width = text_width(x_label, TEXT_SCALE) as i64;
        draw_text(
            &mut self.canvas,
            (left + right - x_width) / 2,
            h - glyph_h - 6,
            x_label,
            TEXT_SCALE,
            BLACK,
        );
        draw_text(
            &mut self.canvas,
            6,
            top - glyph_h - 8,
            y_label,
            TEXT_SCALE,
            BLACK,
        );
        let title_width = text_width(title, TEXT_SCALE) as i64;
        draw_text(
            &mut self.canvas,
            right - title_width,
            top - glyph_h - 8,
            title,
            TEXT_SCALE,
            BLACK,
        );
        for (i, (label, color)) in legend.iter().enumerate() {
            let y = top + 10 + i as i64 * (glyph_h + 6);
            let width = text_width(label, TEXT_SCALE) as i64;
            let x = right - 10 - width;
            self.canvas
                .fill_rect(x - 30, y - 3, right - 4, y + glyph_h + 3, WHITE);
            self.canvas
                .fill_rect(x - 26, y + 2, x - 8, y + glyph_h - 2, *color);
            draw_text(&mut self.canvas, x, y, label, TEXT_SCALE, BLACK);
        }
        self.canvas
    }
}
