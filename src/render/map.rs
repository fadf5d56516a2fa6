//! Map-like pictures of the plane of motion (the outline, the trajectory and the movie's
//! frames): a view box around what is drawn, widened so that one length unit is as long
//! in x as in y, the pillars tiled periodically over it (every image of the periodic box
//! that reaches into the view, cut off at the plot's edge), and discs of a physical
//! radius (beads, pillars) drawn at their true size in pixels.

use super::picture::{Area, Backend, DrawResult};
use super::style::{FONT, LABEL_SIZE, PILLAR, TICK_SIZE};
use crate::analysis::data::Pillar;
use plotters::prelude::{
    ChartBuilder, Circle, Color, IntoFont, PathElement, Polygon, RGBColor, Text,
};
use plotters::style::TextStyle;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Blank space around the chart, in pixels.
const MARGIN: u32 = 12;
/// Room for the tick labels and the axis name: below the plot and left of it.
const X_LABEL_AREA: u32 = 48;
const Y_LABEL_AREA: u32 = 64;
/// Room for the caption above the plot.
const CAPTION_AREA: u32 = 36;
/// Vertices of a disc cut by the plot's edge.
const DISC_VERTICES: u32 = 96;

/// The region of the plane a map shows and the pillars in it.
#[derive(Debug, Clone, PartialEq)]
pub struct MapView {
    /// The x range shown.
    pub x: [f64; 2],
    /// The y range shown.
    pub y: [f64; 2],
    /// Every pillar and periodic image that reaches into the view.
    pub pillars: Vec<Pillar>,
}

/// The bounding box of `points` widened by `margin` on every side.
pub fn bounds(points: impl Iterator<Item = [f64; 2]>, margin: f64) -> ([f64; 2], [f64; 2]) {
    let (mut x, mut y) = (
        [f64::INFINITY, f64::NEG_INFINITY],
        [f64::INFINITY, f64::NEG_INFINITY],
    );
    for [px, py] in points {
        x = [x[0].min(px), x[1].max(px)];
        y = [y[0].min(py), y[1].max(py)];
    }
    (
        [x[0] - margin, x[1] + margin],
        [y[0] - margin, y[1] + margin],
    )
}

/// Every periodic image of `pillars` that overlaps the box `x` x `y` (the pillars as
/// they are without a periodic box).
pub fn tiled_pillars(
    pillars: &[Pillar],
    periodic_box: Option<[f64; 3]>,
    x: [f64; 2],
    y: [f64; 2],
) -> Vec<Pillar> {
    let Some([lx, ly, _]) = periodic_box else {
        return pillars.to_vec();
    };
    let images = |c: f64, r: f64, range: [f64; 2], l: f64| {
        ((range[0] - r - c) / l).floor() as i64..=((range[1] + r - c) / l).ceil() as i64
    };
    let mut out = Vec::new();
    for p in pillars {
        for i in images(p.x, p.radius, x, lx) {
            for j in images(p.y, p.radius, y, ly) {
                out.push(Pillar {
                    x: p.x + i as f64 * lx,
                    y: p.y + j as f64 * ly,
                    radius: p.radius,
                });
            }
        }
    }
    out
}

impl MapView {
    /// The view of the box `x` x `y` in a `width` x `height` picture: the narrower range
    /// is widened about its centre to equal aspect, then the pillars are tiled over it.
    pub fn new(
        x: [f64; 2],
        y: [f64; 2],
        (width, height): (u32, u32),
        pillars: &[Pillar],
        periodic_box: Option<[f64; 3]>,
    ) -> Self {
        let nonempty = |[a, b]: [f64; 2]| {
            if b > a {
                [a, b]
            } else {
                let pad = (a.abs() * 0.1).max(0.5);
                [a - pad, a + pad]
            }
        };
        let (x, y) = (nonempty(x), nonempty(y));
        let w = f64::from(width.saturating_sub(2 * MARGIN + Y_LABEL_AREA).max(1));
        let h = f64::from(
            height
                .saturating_sub(2 * MARGIN + X_LABEL_AREA + CAPTION_AREA)
                .max(1),
        );
        let scale = (w / (x[1] - x[0])).min(h / (y[1] - y[0]));
        let widen = |r: [f64; 2], pixels: f64| {
            let (centre, half) = ((r[0] + r[1]) / 2.0, pixels / scale / 2.0);
            [centre - half, centre + half]
        };
        let (x, y) = (widen(x, w), widen(y, h));
        Self {
            pillars: tiled_pillars(pillars, periodic_box, x, y),
            x,
            y,
        }
    }

    /// Draw the pillars, the axes (x and y in bead radii a) and the caption on `area`;
    /// the map to draw the rest into.
    pub fn draw<'a, DB: Backend>(
        &'a self,
        area: &'a Area<DB>,
        caption: &str,
    ) -> DrawResult<Map<'a, DB>> {
        let mut chart = ChartBuilder::on(area)
            .margin(MARGIN)
            .margin_top(MARGIN + CAPTION_AREA)
            .x_label_area_size(X_LABEL_AREA)
            .y_label_area_size(Y_LABEL_AREA)
            .build_cartesian_2d(self.x[0]..self.x[1], self.y[0]..self.y[1])?;
        let (px, py) = chart.plotting_area().get_pixel_range();
        let map = Map {
            area,
            plot: chart.plotting_area().strip_coord_spec(),
            view: self,
            x: [px.start, px.end],
            y: [py.start, py.end],
        };
        for p in &self.pillars {
            map.disc([p.x, p.y], p.radius, PILLAR)?;
        }
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x / a")
            .y_desc("y / a")
            .x_label_formatter(&|v| short_number(*v))
            .y_label_formatter(&|v| short_number(*v))
            .label_style((FONT, TICK_SIZE))
            .axis_desc_style((FONT, LABEL_SIZE))
            .draw()?;
        let centre = Pos::new(HPos::Center, VPos::Top);
        area.draw(&Text::new(
            caption.to_string(),
            ((map.x[0] + map.x[1]) / 2, MARGIN as i32),
            TextStyle::from((FONT, LABEL_SIZE).into_font()).pos(centre),
        ))?;
        Ok(map)
    }
}

/// A tick value without trailing zeros (20, 2.5).
fn short_number(v: f64) -> String {
    format!("{}", (v * 1e6).round() / 1e6)
}

/// A map being drawn: its view and the plot's pixel rectangle on the area.
pub struct Map<'a, DB: Backend> {
    area: &'a Area<DB>,
    /// The plot's rectangle as an area of its own: plotters moves points outside an
    /// area onto its edge, which clips a convex shape drawn on it to the plot.
    plot: Area<DB>,
    view: &'a MapView,
    /// Pixel columns of the plot's left and right edges.
    x: [i32; 2],
    /// Pixel rows of the plot's top and bottom edges.
    y: [i32; 2],
}

impl<DB: Backend> Map<'_, DB> {
    /// The pixel of the point `p` of the plane (y up).
    pub fn pixel(&self, p: [f64; 2]) -> (i32, i32) {
        let v = self.view;
        let u = (p[0] - v.x[0]) / (v.x[1] - v.x[0]);
        let w = (p[1] - v.y[0]) / (v.y[1] - v.y[0]);
        (
            (f64::from(self.x[0]) + u * f64::from(self.x[1] - self.x[0])).round() as i32,
            (f64::from(self.y[1]) - w * f64::from(self.y[1] - self.y[0])).round() as i32,
        )
    }

    /// A length of the plane in pixels (at least one).
    pub fn pixels(&self, length: f64) -> i32 {
        let scale = f64::from(self.x[1] - self.x[0]) / (self.view.x[1] - self.view.x[0]);
        ((length * scale).round() as i32).max(1)
    }

    /// A filled disc of physical radius `radius` at `centre`: a circle when it lies
    /// inside the plot, nothing when it lies outside, else a polygon of it clipped to
    /// the plot.
    pub fn disc(&self, centre: [f64; 2], radius: f64, colour: RGBColor) -> DrawResult<()> {
        let (cx, cy) = self.pixel(centre);
        let r = self.pixels(radius);
        let inside =
            cx - r >= self.x[0] && cx + r < self.x[1] && cy - r >= self.y[0] && cy + r < self.y[1];
        let outside =
            cx + r < self.x[0] || cx - r >= self.x[1] || cy + r < self.y[0] || cy - r >= self.y[1];
        if inside {
            self.area.draw(&Circle::new((cx, cy), r, colour.filled()))?;
        } else if !outside {
            let (x0, y0) = (cx - self.x[0], cy - self.y[0]);
            let edge: Vec<(i32, i32)> = (0..DISC_VERTICES)
                .map(|k| {
                    let angle = std::f64::consts::TAU * f64::from(k) / f64::from(DISC_VERTICES);
                    let (dx, dy) = (f64::from(r) * angle.cos(), f64::from(r) * angle.sin());
                    (x0 + dx.round() as i32, y0 + dy.round() as i32)
                })
                .collect();
            self.plot.draw(&Polygon::new(edge, colour.filled()))?;
        }
        Ok(())
    }

    /// A polyline through `points`, `width` pixels wide.
    pub fn path(
        &self,
        points: impl Iterator<Item = [f64; 2]>,
        colour: RGBColor,
        width: u32,
    ) -> DrawResult<()> {
        let pixels: Vec<(i32, i32)> = points.map(|p| self.pixel(p)).collect();
        self.area
            .draw(&PathElement::new(pixels, colour.stroke_width(width)))?;
        Ok(())
    }

    /// A filled marker of `radius` pixels at `centre`.
    pub fn marker(&self, centre: [f64; 2], radius: i32, colour: RGBColor) -> DrawResult<()> {
        self.area
            .draw(&Circle::new(self.pixel(centre), radius, colour.filled()))?;
        Ok(())
    }
}
#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::picture::Picture;
    use plotters::style::WHITE;

    #[test]
    fn pillars_are_tiled_over_the_view_and_beads_drawn_where_they_are() {
        let pillar = Pillar {
            x: 10.0,
            y: 10.0,
            radius: 3.0,
        };
        // A 20 x 20 box seen over about [-5, 45]^2: the images that reach into the view
        // are those at 10 and 30 in each direction, and every pillar listed is an image.
        let view = MapView::new(
            [-5.0, 45.0],
            [-5.0, 45.0],
            (600, 600),
            &[pillar],
            Some([20.0, 20.0, 4.0]),
        );
        let reaches_in = |p: &&Pillar| {
            p.x + p.radius > view.x[0]
                && p.x - p.radius < view.x[1]
                && p.y + p.radius > view.y[0]
                && p.y - p.radius < view.y[1]
        };
        let mut seen: Vec<(i64, i64)> = view
            .pillars
            .iter()
            .filter(reaches_in)
            .map(|p| (p.x.round() as i64, p.y.round() as i64))
            .collect();
        seen.sort_unstable();
        assert_eq!(seen, vec![(10, 10), (10, 30), (30, 10), (30, 30)]);
        for p in &view.pillars {
            assert_eq!(((p.x - 10.0) / 20.0).fract(), 0.0, "{p:?}");
            assert_eq!(((p.y - 10.0) / 20.0).fract(), 0.0, "{p:?}");
        }

        let bead = [21.0, 19.0];
        let (picture, (bead_px, pillar_px, empty_px, cut_px)) = Picture::draw(600, 600, |area| {
            area.fill(&WHITE)?;
            let map = view.draw(area, "test")?;
            map.disc(bead, 1.5, super::super::style::BEAD)?;
            Ok((
                map.pixel(bead),
                map.pixel([30.0, 30.0]),
                map.pixel([20.0, 30.0]),
                // Left of the plot, on the image at x = -10 (reaching to -7 < x0), between
                // the y ticks.
                (map.x[0] - 3, map.pixel([-10.0, 11.7]).1),
            ))
        })
        .unwrap();
        let rgb = |c: RGBColor| Some([c.0, c.1, c.2]);
        assert_eq!(
            picture.pixel(bead_px.0, bead_px.1),
            rgb(super::super::style::BEAD)
        );
        assert_eq!(picture.pixel(pillar_px.0, pillar_px.1), rgb(PILLAR));
        assert_eq!(picture.pixel(empty_px.0, empty_px.1), Some([255, 255, 255]));
        assert_eq!(picture.pixel(cut_px.0, cut_px.1), Some([255, 255, 255]));
        // Equal aspect: one length unit spans as many pixels in x as in y.
        let (dx, dy) = (pillar_px.0 - empty_px.0, bead_px.1 - pillar_px.1);
        let per_unit_x = f64::from(dx) / 10.0;
        let per_unit_y = f64::from(dy) / 11.0;
        assert!(
            (per_unit_x - per_unit_y).abs() < 0.15,
            "{per_unit_x} {per_unit_y}"
        );
    }
}
