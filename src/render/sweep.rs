//! The plots of a sweep: for each numeric swept field, V/(f L) against it, one series per
//! combination of the other fields' values (coloured in the same order in every plot of
//! the sweep), with the locked speed sqrt(2) q/L of a square lattice (MODEL.md section 5):
//! a line when q/L is proportional to the field (the field is the spacing), a hollow
//! marker per run otherwise. Fields are named by their physical symbol (`W`, `q/L`) and
//! the legend has its own column right of the plot, so it never covers data. Given the
//! worm number W0 of a reference frequency f0, a swept W is also plotted as f/f0 =
//! W / W0 (`speed_vs_frequency.png`): W = f eta L^4 / K_b, so at fixed K_b the
//! frequency is proportional to W.

use super::picture::{Area, Backend, DrawResult, Picture, write_svg};
use super::style::{FONT, LABEL_SIZE, REFERENCE, TICK_SIZE, series_colour};
use super::{drawing_error, render_dir};
use crate::analysis::report::Row;
use crate::analysis::runs::FieldValue;
use crate::analysis::{AnalysisError, AnalyzeOptions, analyze};
use plotters::prelude::{
    ChartBuilder, Circle, Color, EmptyElement, IntoFont, LineSeries, PathElement, RGBColor,
    Rectangle, Text, WHITE,
};
use std::path::{Path, PathBuf};

/// Plot size.
pub const SIZE: (u32, u32) = (900, 500);
/// Width of the legend column.
const LEGEND_WIDTH: u32 = 190;

/// Where things landed in a drawn plot, in pixels (for checks of the picture).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Layout {
    /// The legend's box: left, top, right, bottom.
    pub legend: [i32; 4],
    /// Each run's point.
    pub points: Vec<(i32, i32)>,
    /// Points on the reference line sqrt(2) q/L, when it is a line.
    pub reference_line: Vec<(i32, i32)>,
}

/// The symbol of the swept field `path` (`worms.0.bending.WormNumber` is W), or the path.
pub fn field_symbol(path: &str) -> &str {
    const SYMBOLS: [(&str, &str); 6] = [
        ("bending.WormNumber", "W"),
        ("spacing_over_length", "q/L"),
        ("gait.amplitude_times_length", "K0 L"),
        ("gait.wavelengths_per_body", "k L / 2π"),
        ("gait.frequency", "f"),
        ("bead_radius", "a"),
    ];
    SYMBOLS
        .iter()
        .find(|(suffix, _)| path.ends_with(suffix))
        .map_or(path, |(_, symbol)| symbol)
}

/// The numeric value of field `name` in `row`.
fn value(row: &Row, name: &str) -> Option<f64> {
    row.fields.iter().find_map(|(n, v)| match v {
        FieldValue::Number(x) if n == name => Some(*x),
        _ => None,
    })
}

/// The label of the other fields of `row` ("W = 11.3, f = 2"), or "" when there are none.
fn series_key(row: &Row, name: &str) -> String {
    row.fields
        .iter()
        .filter(|(n, _)| n != name)
        .map(|(n, v)| format!("{} = {v}", field_symbol(n)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// q/L = c x for one constant c over every row, when every row has a lattice.
fn spacing_factor(rows: &[Row], name: &str) -> Option<f64> {
    let ratios: Vec<f64> = rows
        .iter()
        .map(|r| Some(r.metrics.spacing_over_length? / value(r, name).filter(|x| *x != 0.0)?))
        .collect::<Option<_>>()?;
    let c = *ratios.first()?;
    let distinct = rows.iter().any(|r| value(r, name) != value(&rows[0], name));
    let proportional = ratios.iter().all(|r| (r - c).abs() <= 1e-6 * c.abs());
    (distinct && proportional).then_some(c)
}

/// The numeric swept fields of `rows` (those numeric in every row), in order.
fn numeric_fields(rows: &[Row]) -> Vec<String> {
    let mut names: Vec<String> = Vec::new();
    for (name, _) in rows.iter().flat_map(|r| &r.fields) {
        if !names.contains(name) && rows.iter().all(|r| value(r, name).is_some()) {
            names.push(name.clone());
        }
    }
    names
}

/// The name of the frequency axis f/f0.
pub const FREQUENCY: &str = "f/f0";

/// `rows` with the swept worm number W replaced by f/f0 = W / `w0` (None without W).
pub fn as_frequency(rows: &[Row], w0: f64) -> Option<Vec<Row>> {
    let name = numeric_fields(rows)
        .into_iter()
        .find(|n| field_symbol(n) == "W")?;
    Some(
        rows.iter()
            .map(|r| {
                let mut row = r.clone();
                for (n, v) in &mut row.fields {
                    if *n == name
                        && let FieldValue::Number(w) = v
                    {
                        *n = FREQUENCY.to_string();
                        *v = FieldValue::Number(*w / w0);
                    }
                }
                row
            })
            .collect(),
    )
}

/// Write `OUT/render/speed_vs_<field>.png` and `.svg` for every numeric swept field, and
/// with `frequency_reference` W0 `speed_vs_frequency.png`/`.svg` against f/f0 = W / W0.
pub fn render_sweep(
    out: &Path,
    frequency_reference: Option<f64>,
) -> Result<Vec<PathBuf>, AnalysisError> {
    let rows = analyze(out, &AnalyzeOptions::default())?;
    let folder = render_dir(out)?;
    let mut plots: Vec<(String, Vec<Row>, String)> = numeric_fields(&rows)
        .into_iter()
        .map(|name| (format!("speed_vs_{name}"), rows.clone(), name))
        .collect();
    if let Some(frequency_rows) = frequency_reference.and_then(|w0| as_frequency(&rows, w0)) {
        plots.push((
            "speed_vs_frequency".to_string(),
            frequency_rows,
            FREQUENCY.to_string(),
        ));
    }
    let mut written = Vec::new();
    for (stem, rows, name) in &plots {
        let (w, h) = SIZE;
        let png = folder.join(format!("{stem}.png"));
        Picture::draw(w, h, |a| speed_against(a, rows, name))
            .and_then(|(picture, _)| picture.write_png(&png))
            .map_err(|e| drawing_error(&png, &e))?;
        let svg = png.with_extension("svg");
        write_svg(&svg, w, h, |a| speed_against(a, rows, name))
            .map_err(|e| drawing_error(&svg, &e))?;
        written.extend([png, svg]);
    }
    Ok(written)
}

/// V/(f L) against field `name`, the locked speed, and the legend beside the plot.
pub fn speed_against<DB: Backend>(area: &Area<DB>, rows: &[Row], name: &str) -> DrawResult<Layout> {
    area.fill(&WHITE)?;
    let (plot_area, legend_area) = area.split_horizontally(area.dim_in_pixel().0 - LEGEND_WIDTH);
    let point = |r: &Row| (value(r, name).unwrap_or(f64::NAN), r.metrics.speed_over_fl);
    let locked: Vec<(f64, f64)> = rows
        .iter()
        .filter_map(|r| Some((point(r).0, r.metrics.locked_speed_over_fl?)))
        .collect();
    let (mut x, mut top) = ([f64::INFINITY, f64::NEG_INFINITY], 0.0f64);
    for (px, py) in rows.iter().map(point).chain(locked.iter().copied()) {
        x = [x[0].min(px), x[1].max(px)];
        top = top.max(py);
    }
    let pad = if x[1] > x[0] {
        0.05 * (x[1] - x[0])
    } else {
        0.5
    };
    let top = if top > 0.0 { 1.1 * top } else { 1.0 };
    let symbol = field_symbol(name);
    let mut chart = ChartBuilder::on(&plot_area)
        .margin(12)
        .caption(
            format!("swimming speed against {symbol}"),
            (FONT, LABEL_SIZE).into_font(),
        )
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(x[0] - pad..x[1] + pad, 0.0..top)?;
    chart
        .configure_mesh()
        .x_desc(symbol)
        .y_desc("V / (f L)")
        .label_style((FONT, TICK_SIZE))
        .axis_desc_style((FONT, LABEL_SIZE))
        .max_light_lines(0)
        .draw()?;

    let mut layout = Layout::default();
    let mut legend: Vec<(String, RGBColor, bool)> = Vec::new();
    match spacing_factor(rows, name) {
        Some(c) => {
            let line = |x: f64| (x, std::f64::consts::SQRT_2 * c * x);
            let ends = [line(x[0] - pad), line(x[1] + pad)];
            chart.draw_series(LineSeries::new(ends, REFERENCE.stroke_width(2)))?;
            layout.reference_line = (0..=8)
                .map(|i| chart.backend_coord(&line(x[0] + (x[1] - x[0]) * f64::from(i) / 8.0)))
                .collect();
            legend.push(("√2 q/L (locked)".to_string(), REFERENCE, false));
        }
        None if !locked.is_empty() => {
            chart.draw_series(
                locked
                    .iter()
                    .map(|&p| Circle::new(p, 7, REFERENCE.stroke_width(2))),
            )?;
            legend.push(("√2 q/L (locked)".to_string(), REFERENCE, true));
        }
        None => {}
    }
    let mut keys: Vec<String> = rows.iter().map(|r| series_key(r, name)).collect();
    keys.sort();
    keys.dedup();
    for (i, key) in keys.iter().enumerate() {
        let colour = series_colour(i);
        let mut points: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| series_key(r, name) == *key)
            .map(point)
            .collect();
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        chart.draw_series(LineSeries::new(
            points.iter().copied(),
            colour.stroke_width(2),
        ))?;
        chart.draw_series(points.iter().map(|&p| Circle::new(p, 5, colour.filled())))?;
        layout
            .points
            .extend(points.iter().map(|p| chart.backend_coord(p)));
        let label = if key.is_empty() {
            "V/(fL)".to_string()
        } else {
            key.clone()
        };
        legend.push((label, colour, true));
    }
    layout.legend = draw_legend(&legend_area, &legend)?;
    Ok(layout)
}

/// The legend entries (label, colour, with a marker) in a framed box at the top of
/// `area`; the box in pixels of the whole picture.
fn draw_legend<DB: Backend>(
    area: &Area<DB>,
    entries: &[(String, RGBColor, bool)],
) -> DrawResult<[i32; 4]> {
    const ROW: i32 = 28;
    const TOP: i32 = 48;
    let (width, _) = area.dim_in_pixel();
    let (left, right) = (4, width as i32 - 8);
    let bottom = TOP + 8 + ROW * entries.len() as i32;
    area.draw(&Rectangle::new(
        [(left, TOP), (right, bottom)],
        REFERENCE.stroke_width(1),
    ))?;
    for (i, (label, colour, marker)) in entries.iter().enumerate() {
        let y = TOP + 4 + ROW * i as i32 + ROW / 2;
        area.draw(&PathElement::new(
            vec![(left + 8, y), (left + 38, y)],
            colour.stroke_width(2),
        ))?;
        if *marker {
            area.draw(
                &(EmptyElement::at((left + 23, y)) + Circle::new((0, 0), 5, colour.filled())),
            )?;
        }
        area.draw(&Text::new(
            label.clone(),
            (left + 46, y - 9),
            (FONT, TICK_SIZE).into_font(),
        ))?;
    }
    let (x0, y0) = area.get_base_pixel();
    Ok([x0 + left, y0 + TOP, x0 + right, y0 + bottom])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::metrics::Metrics;
    use plotters::style::RGBColor;

    /// A sweep over W and q/L: V/(f L) = 0.2 + 0.1 W / 10 (well below the locked line).
    fn rows() -> Vec<Row> {
        let mut rows = Vec::new();
        for w in [11.3, 15.1] {
            for q in [0.43, 0.47, 0.51, 0.55, 0.60] {
                rows.push(Row {
                    run: format!("W={w}/q={q}"),
                    fields: vec![
                        ("worms.0.bending.WormNumber".into(), FieldValue::Number(w)),
                        (
                            "pillars.0.spacing_over_length".into(),
                            FieldValue::Number(q),
                        ),
                    ],
                    metrics: Metrics {
                        periods: 1,
                        t_start: 0.0,
                        t_end: 1.0,
                        speed_over_fl: 0.2 + 0.01 * w,
                        heading_degrees: 45.0,
                        lattice: None,
                        spacing_over_length: Some(q),
                        folded_heading_degrees: Some(45.0),
                        locked_speed_over_fl: Some(std::f64::consts::SQRT_2 * q),
                        locked: Some(false),
                        dissipation: 1.0,
                        efficiency: 0.1,
                        gait: None,
                    },
                    speed_over_free: None,
                    completeness: crate::analysis::completeness::Completeness {
                        finished: true,
                        missing_frames: 0,
                        missing_steps: 0,
                    },
                });
            }
        }
        rows
    }

    fn near(picture: &Picture, (x, y): (i32, i32), colour: RGBColor, reach: i32) -> bool {
        let close = |p: [u8; 3]| {
            let d = |a: u8, b: u8| (i32::from(a) - i32::from(b)).abs();
            d(p[0], colour.0) + d(p[1], colour.1) + d(p[2], colour.2) <= 30
        };
        (-reach..=reach)
            .flat_map(|dx| (-reach..=reach).map(move |dy| (x + dx, y + dy)))
            .any(|(px, py)| picture.pixel(px, py).is_some_and(close))
    }

    #[test]
    fn fields_are_named_by_their_symbols() {
        assert_eq!(field_symbol("worms.0.bending.WormNumber"), "W");
        assert_eq!(field_symbol("pillars.0.spacing_over_length"), "q/L");
        assert_eq!(field_symbol("scale"), "scale");
        let row = &rows()[0];
        assert_eq!(series_key(row, "pillars.0.spacing_over_length"), "W = 11.3");
    }

    #[test]
    fn points_and_reference_line_are_drawn_where_they_belong_and_the_legend_is_clear() {
        let rows = rows();
        let (w, h) = SIZE;
        let (picture, layout) = Picture::draw(w, h, |a| {
            speed_against(a, &rows, "pillars.0.spacing_over_length")
        })
        .unwrap();
        assert_eq!((picture.width, picture.height), SIZE);
        assert_eq!(layout.points.len(), rows.len());
        let [left, top, right, bottom] = layout.legend;
        assert!(left < right && top < bottom, "{:?}", layout.legend);
        // Series 0 is W = 11.3 (the first five rows), series 1 is W = 15.1; every marker
        // (radius 5) lies clear of the legend box and shows its series' colour.
        for (i, &(x, y)) in layout.points.iter().enumerate() {
            let overlaps = x + 5 >= left && x - 5 <= right && y + 5 >= top && y - 5 <= bottom;
            assert!(
                !overlaps,
                "point {i} at {x},{y} under the legend {:?}",
                layout.legend
            );
            assert!(near(&picture, (x, y), series_colour(i / 5), 0), "point {i}");
        }
        // The q/L line sqrt(2) q/L, with no data on it here, shows all along its length.
        assert_eq!(layout.reference_line.len(), 9);
        for &p in &layout.reference_line {
            assert!(
                near(&picture, p, REFERENCE, 1),
                "reference line missing at {p:?}"
            );
        }
        // And it is where sqrt(2) q/L is: it rises (pixel y falls) from left to right.
        let ys: Vec<i32> = layout.reference_line.iter().map(|p| p.1).collect();
        assert!(ys.windows(2).all(|w| w[1] < w[0]), "{ys:?}");
        // Outside the plot, right of the legend box, the picture is blank.
        assert_eq!(picture.pixel(right + 4, bottom + 40), Some([255, 255, 255]));
    }

    #[test]
    fn a_swept_worm_number_becomes_the_frequency_over_its_reference() {
        let rows = as_frequency(&rows(), 22.6).unwrap();
        assert_eq!(value(&rows[0], FREQUENCY), Some(11.3 / 22.6));
        assert_eq!(value(&rows[9], FREQUENCY), Some(15.1 / 22.6));
        assert_eq!(series_key(&rows[0], FREQUENCY), "q/L = 0.43");
        assert!(numeric_fields(&rows).contains(&FREQUENCY.to_string()));
        let without_w: Vec<Row> = rows.clone();
        assert!(
            as_frequency(&without_w, 22.6).is_none(),
            "W is already gone"
        );
    }

    #[test]
    fn the_svg_names_the_axes_and_series_in_physical_symbols() {
        let rows = rows();
        let path = std::env::temp_dir().join(format!("wormsim-sweep-{}.svg", std::process::id()));
        let (w, h) = SIZE;
        write_svg(&path, w, h, |a| {
            speed_against(a, &rows, "pillars.0.spacing_over_length")
        })
        .unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        // The SVG backend writes each text on a line of its own.
        for label in [
            "q/L",
            "V / (f L)",
            "W = 11.3",
            "W = 15.1",
            "√2 q/L (locked)",
        ] {
            let needle = format!("\n{label}\n");
            assert!(text.contains(&needle), "{label} missing from the SVG");
        }
        assert!(!text.contains("WormNumber"), "a field path in the SVG");
    }
}
