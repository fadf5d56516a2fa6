//! Where the pictures are drawn: an RGB pixel buffer that plotters' bitmap backend draws
//! into and that is written as a PNG (or handed to the movie encoder), and an SVG file
//! drawn through plotters' SVG backend, both behind one closure type so that a plot is
//! written once for either.

use super::style::ensure_font;
use plotters::coord::Shift;
use plotters::prelude::{BitMapBackend, DrawingArea, DrawingBackend, IntoDrawingArea, SVGBackend};
use std::error::Error;
use std::path::Path;

/// What a drawing step returns: plotters' errors, boxed.
pub type DrawResult<T> = Result<T, Box<dyn Error>>;

/// An RGB image, 3 bytes a pixel, rows from the top.
#[derive(Debug, Clone, PartialEq)]
pub struct Picture {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// The pixels, row-major.
    pub rgb: Vec<u8>,
}

impl Picture {
    /// Draw a `width` x `height` picture with `draw`, which gets the whole area (white)
    /// and returns what it wants to report about the layout.
    pub fn draw<T>(
        width: u32,
        height: u32,
        draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> DrawResult<T>,
    ) -> DrawResult<(Self, T)> {
        ensure_font();
        let mut rgb = vec![255; 3 * width as usize * height as usize];
        let layout = {
            let area = BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
            let layout = draw(&area)?;
            area.present()?;
            layout
        };
        Ok((Self { width, height, rgb }, layout))
    }

    /// The colour of pixel (x, y), or None outside the picture.
    pub fn pixel(&self, x: i32, y: i32) -> Option<[u8; 3]> {
        let inside = (0..self.width as i32).contains(&x) && (0..self.height as i32).contains(&y);
        inside.then(|| {
            let i = 3 * (y as usize * self.width as usize + x as usize);
            [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
        })
    }

    /// Write the picture as an 8-bit RGB PNG.
    pub fn write_png(&self, path: &Path) -> DrawResult<()> {
        let file = std::io::BufWriter::new(std::fs::File::create(path)?);
        let mut encoder = png::Encoder::new(file, self.width, self.height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.write_header()?.write_image_data(&self.rgb)?;
        Ok(())
    }
}

/// Draw a `width` x `height` SVG file at `path` with `draw`.
pub fn write_svg<T>(
    path: &Path,
    width: u32,
    height: u32,
    draw: impl FnOnce(&DrawingArea<SVGBackend<'_>, Shift>) -> DrawResult<T>,
) -> DrawResult<T> {
    ensure_font();
    let area = SVGBackend::new(path, (width, height)).into_drawing_area();
    let layout = draw(&area)?;
    area.present()?;
    Ok(layout)
}

/// The drawing area type a plot function is generic over.
pub type Area<DB> = DrawingArea<DB, Shift>;

/// Backends whose errors can be boxed.
pub trait Backend: DrawingBackend<ErrorType: 'static> {}
impl<DB: DrawingBackend<ErrorType: 'static>> Backend for DB {}
