//! A small RGB raster: a white canvas with filled rectangles, filled circles, circle
//! outlines and thick line segments (pixels whose centre lies within half the width of
//! the segment), written out as an 8-bit RGB PNG.

use std::io::BufWriter;
use std::path::Path;

/// An RGB colour.
pub type Rgb = [u8; 3];

/// Black.
pub const BLACK: Rgb = [0, 0, 0];
/// White.
pub const WHITE: Rgb = [255, 255, 255];

/// A width x height image, row-major from the top-left.
pub struct Canvas {
    width: usize,
    height: usize,
    pixels: Vec<Rgb>,
}

impl Canvas {
    /// A white canvas.
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            pixels: vec![WHITE; width * height],
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    fn set(&mut self, x: i64, y: i64, color: Rgb) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            self.pixels[y as usize * self.width + x as usize] = color;
        }
    }

    /// Colour every pixel of `[x0, x1) x [y0, y1)`.
    pub fn fill_rect(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, color: Rgb) {
        let (width, height) = (self.width as i64, self.height as i64);
        let clamp_x = |v: i64| v.clamp(0, width);
        let clamp_y = |v: i64| v.clamp(0, height);
        for y in clamp_y(y0)..clamp_y(y1) {
            for x in clamp_x(x0)..clamp_x(x1) {
                self.set(x, y, color);
            }
        }
    }

    /// Colour the pixels whose centres satisfy `inside(px, py)` within a bounding box.
    fn fill_where(&mut self, bounds: [f64; 4], color: Rgb, inside: impl Fn(f64, f64) -> bool) {
        let [x0, y0, x1, y1] = bounds;
        let (xa, xb) = (
            (x0.floor() as i64).max(0),
            (x1.ceil() as i64).min(self.width as i64),
        );
        let (ya, yb) = (
            (y0.floor() as i64).max(0),
            (y1.ceil() as i64).min(self.height as i64),
        );
        for y in ya..yb {
            for x in xa..xb {
                if inside(x as f64 + 0.5, y as f64 + 0.5) {
                    self.set(x, y, color);
                }
            }
        }
    }

    /// A filled disc of radius `r` (at least half a pixel) centred at (`cx`, `cy`).
    pub fn fill_circle(&mut self, cx: f64, cy: f64, r: f64, color: Rgb) {
        let r = r.max(0.5);
        let bounds = [cx - r, cy - r, cx + r, cy + r];
        self.fill_where(bounds, color, |x, y| (x - cx).hypot(y - cy) <= r);
    }

    /// A circle outline of radius `r` and line width `w`.
    pub fn circle(&mut self, cx: f64, cy: f64, r: f64, w: f64, color: Rgb) {
        let outer = r + w / 2.0;
        let bounds = [cx - outer, cy - outer, cx + outer, cy + outer];
        self.fill_where(bounds, color, |x, y| {
            ((x - cx).hypot(y - cy) - r).abs() <= w / 2.0
        });
    }

    /// A line segment of width `w` with round ends.
    pub fn line(&mut self, from: [f64; 2], to: [f64; 2], w: f64, color: Rgb) {
        let h = (w / 2.0).max(0.5);
        let bounds = [
            from[0].min(to[0]) - h,
            from[1].min(to[1]) - h,
            from[0].max(to[0]) + h,
            from[1].max(to[1]) + h,
        ];
        let (dx, dy) = (to[0] - from[0], to[1] - from[1]);
        let length2 = dx * dx + dy * dy;
        self.fill_where(bounds, color, |x, y| {
            let t = if length2 > 0.0 {
                (((x - from[0]) * dx + (y - from[1]) * dy) / length2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (x - from[0] - t * dx).hypot(y - from[1] - t * dy) <= h
        });
    }

    /// Write the canvas as an 8-bit RGB PNG.
    pub fn save_png(&self, path: &Path) -> Result<(), String> {
        let file = std::fs::File::create(path).map_err(|e| e.to_string())?;
        let mut encoder =
            png::Encoder::new(BufWriter::new(file), self.width as u32, self.height as u32);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().map_err(|e| e.to_string())?;
        let data: Vec<u8> = self.pixels.iter().flatten().copied().collect();
        writer.write_image_data(&data).map_err(|e| e.to_string())?;
        writer.finish().map_err(|e| e.to_string())
    }
}
