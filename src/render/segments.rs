//! `render/gaits.png` of a run in a square lattice: V/(f L) over a sliding one-period
//! window against t/T (as `speed.png`), over bands that mark the stretches of one gait
//! found by [`crate::analysis::gait::segments`] in windows of [`WINDOW_BEATS`] beats,
//! each band in its gait's colour of the gait map, with a legend of the gaits shown.

use super::phase::gait_colour;
use super::picture::{Area, Backend, DrawResult, Picture};
use super::style::{BEAD, FONT, LABEL_SIZE, TICK_SIZE};
use crate::analysis::gait::Gait;
use plotters::prelude::{ChartBuilder, Color, IntoFont, LineSeries, Rectangle, Text, WHITE};

/// Beats in each classified window.
pub const WINDOW_BEATS: u32 = 4;
/// Picture size.
pub const SIZE: (u32, u32) = (1100, 500);
/// Width of the legend column.
const LEGEND_WIDTH: u32 = 260;

/// Where the bands landed: each segment's pixel rectangle (left, top, right, bottom).
pub type Bands = Vec<[i32; 4]>;

/// Draw the speed `points` (t/T, V/(f L)) over the gait `segments` (t_from/T, t_to/T,
/// gait).
pub fn picture(
    points: &[(f64, f64)],
    segments: &[(f64, f64, Gait)],
) -> DrawResult<(Picture, Bands)> {
    Picture::draw(SIZE.0, SIZE.1, |a| gait_speed(a, points, segments))
}

fn gait_speed<DB: Backend>(
    area: &Area<DB>,
    points: &[(f64, f64)],
    segments: &[(f64, f64, Gait)],
) -> DrawResult<Bands> {
    area.fill(&WHITE)?;
    let (plot_area, legend_area) = area.split_horizontally(area.dim_in_pixel().0 - LEGEND_WIDTH);
    let ends = points
        .iter()
        .map(|p| p.0)
        .chain(segments.iter().flat_map(|s| [s.0, s.1]));
    let (x0, x1) = ends.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    let (x0, x1) = if x1 > x0 { (x0, x1) } else { (0.0, 1.0) };
    let top = 1.1 * points.iter().map(|p| p.1).fold(0.0, f64::max);
    let top = if top > 0.0 { top } else { 1.0 };
    let mut chart = ChartBuilder::on(&plot_area)
        .margin(12)
        .caption(
            format!("speed over the last period, gaits in windows of {WINDOW_BEATS} beats"),
            (FONT, LABEL_SIZE).into_font(),
        )
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(x0..x1, 0.0..top)?;
    chart
        .configure_mesh()
        .x_desc("t / T")
        .y_desc("V / (f L)")
        .label_style((FONT, TICK_SIZE))
        .axis_desc_style((FONT, LABEL_SIZE))
        .disable_mesh()
        .draw()?;
    let mut bands = Vec::new();
    for &(from, to, gait) in segments {
        chart.draw_series(std::iter::once(Rectangle::new(
            [(from, 0.0), (to, top)],
            gait_colour(gait).mix(0.45).filled(),
        )))?;
        let (left, upper) = chart.backend_coord(&(from, top));
        let (right, lower) = chart.backend_coord(&(to, 0.0));
        bands.push([left, upper, right, lower]);
    }
    chart.draw_series(LineSeries::new(
        points.iter().copied(),
        BEAD.stroke_width(3),
    ))?;
    let mut shown: Vec<Gait> = segments.iter().map(|s| s.2).collect();
    shown.sort();
    shown.dedup();
    for (k, gait) in shown.iter().enumerate() {
        let y = 60 + 30 * k as i32;
        legend_area.draw(&Rectangle::new(
            [(10, y), (30, y + 20)],
            gait_colour(*gait).mix(0.45).filled(),
        ))?;
        legend_area.draw(&Text::new(
            gait.label(),
            (38, y + 1),
            (FONT, TICK_SIZE).into_font(),
        ))?;
    }
    Ok(bands)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_stretch_is_a_band_in_its_gait_colour_behind_the_speed() {
        let points: Vec<(f64, f64)> = (10..=160).map(|i| (f64::from(i) / 10.0, 0.6)).collect();
        let segments = [
            (0.0, 6.0, Gait::DiagonalTwoOne),
            (6.0, 16.0, Gait::BetweenRows),
        ];
        let (picture, bands) = picture(&points, &segments).unwrap();
        assert_eq!((picture.width, picture.height), SIZE);
        assert_eq!(bands.len(), 2);
        // The bands meet at t/T = 6 and the first is 6/16 of the width of both.
        assert_eq!(bands[0][2], bands[1][0]);
        let width = f64::from(bands[1][2] - bands[0][0]);
        let first = f64::from(bands[0][2] - bands[0][0]);
        assert!((first / width - 6.0 / 16.0).abs() < 0.01, "{bands:?}");
        // Low in each band (the speed line is at 0.6 of 0.66): the gait's colour at
        // 45 % over white.
        for (band, gait) in bands.iter().zip([Gait::DiagonalTwoOne, Gait::BetweenRows]) {
            let c = gait_colour(gait);
            let over_white = |x: u8| (0.45 * f64::from(x) + 0.55 * 255.0).round() as i32;
            let p = picture
                .pixel((band[0] + band[2]) / 2, band[3] - 20)
                .unwrap();
            let expected = [over_white(c.0), over_white(c.1), over_white(c.2)];
            for (got, want) in p.iter().zip(expected) {
                assert!((i32::from(*got) - want).abs() <= 2, "{p:?} vs {expected:?}");
            }
        }
    }
}
