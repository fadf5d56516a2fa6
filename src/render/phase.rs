//! The phase diagrams of a sweep over two numeric fields (the paper's figures 6 and 7):
//! one cell per run on the grid of the two fields' values (q/L across when it is swept,
//! the other field up), coloured by V/(q f) (a continuous scale with its colour bar),
//! by the efficiency E = eta L V^2 / D (MODEL.md section 5), and by the gait of
//! [`crate::analysis::gait`] (one colour per gait, with a legend). On the V/(q f) and E
//! maps the separatrix is drawn along every cell edge between a run in the one-stroke
//! diagonal lock (V = sqrt(2) q f) and one that is not: where the 1-1 lock ends. The
//! boundaries of `wormsim boundary` roots given to `render --boundary` are drawn on every
//! map as lines through their points (the field bisected along across, the lines' field
//! up), each in its own colour and named in the key.

use super::picture::{Area, Backend, DrawResult, Picture};
use super::style::{FONT, LABEL_SIZE, TICK_SIZE};
use super::sweep::field_symbol;
use super::{drawing_error, render_dir};
use crate::analysis::gait::Gait;
use crate::analysis::report::Row;
use crate::analysis::runs::FieldValue;
use crate::analysis::{AnalysisError, AnalyzeOptions, analyze};
use crate::boundary::{Curve, read_curve};
use plotters::prelude::{
    ChartBuilder, Circle, Color, IntoFont, PathElement, RGBColor, Rectangle, Text, WHITE,
};
use std::path::{Path, PathBuf};

/// Picture size.
pub const SIZE: (u32, u32) = (900, 600);
/// Width of the colour bar's or the gait legend's column.
const KEY_WIDTH: u32 = 260;
/// The separatrix (not a colour of the scale or of a gait).
pub const SEPARATRIX: RGBColor = RGBColor(230, 0, 126);

/// What a map shows in its cells.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// V/(q f) = (V/(f L)) / (q/L).
    SpeedOverQf,
    /// E = eta L V^2 / D.
    Efficiency,
    /// The gait, categorical.
    Gait,
}

impl Quantity {
    /// The file name stem.
    fn stem(self) -> &'static str {
        match self {
            Self::SpeedOverQf => "phase_speed_over_qf",
            Self::Efficiency => "phase_efficiency",
            Self::Gait => "phase_gait",
        }
    }

    /// The caption.
    fn caption(self) -> &'static str {
        match self {
            Self::SpeedOverQf => "V / (q f)",
            Self::Efficiency => "efficiency E = η L V² / D",
            Self::Gait => "gait",
        }
    }

    /// The number a run's cell shows (None for the gait map or a missing lattice).
    fn value(self, row: &Row) -> Option<f64> {
        match self {
            Self::SpeedOverQf => Some(row.metrics.speed_over_fl / row.metrics.spacing_over_length?),
            Self::Efficiency => Some(row.metrics.efficiency),
            Self::Gait => None,
        }
    }
}

/// Where things landed, in pixels (for checks of the picture).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Layout {
    /// Each separatrix segment's ends.
    pub separatrix: Vec<[(i32, i32); 2]>,
    /// Each run's cell centre, in the order of the rows.
    pub cells: Vec<(i32, i32)>,
    /// Each boundary's points.
    pub boundaries: Vec<Vec<(i32, i32)>>,
}

/// The colours of the boundaries drawn, in the order given (then repeating).
/// (Each is drawn over a black edge, so that it shows on every colour of the maps.)
const BOUNDARY_COLOURS: [RGBColor; 3] = [
    RGBColor(255, 255, 255),
    RGBColor(255, 0, 0),
    RGBColor(0, 255, 255),
];

/// The black edge under a boundary's line.
const BOUNDARY_EDGE: RGBColor = RGBColor(0, 0, 0);

/// The numeric value of field `name` in `row`.
fn value(row: &Row, name: &str) -> Option<f64> {
    row.fields.iter().find_map(|(n, v)| match v {
        FieldValue::Number(x) if n == name => Some(*x),
        _ => None,
    })
}

/// The two swept fields of a phase diagram, (across, up): q/L across when swept. A field
/// with one value in every row (`--set hydrodynamics=Rpy` on a sweep) is no axis.
pub fn axes(rows: &[Row]) -> Option<(String, String)> {
    let mut names: Vec<String> = Vec::new();
    for (name, _) in rows.iter().flat_map(|r| &r.fields) {
        if !names.contains(name) {
            names.push(name.clone());
        }
    }
    let text = |r: &Row, name: &str| {
        r.fields
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| format!("{v:?}"))
    };
    names.retain(|n| {
        let first = rows.first().and_then(|r| text(r, n));
        rows.iter().any(|r| text(r, n) != first)
    });
    let numeric = names
        .iter()
        .all(|n| rows.iter().all(|r| value(r, n).is_some()));
    let distinct = |n: &String| {
        let mut v: Vec<f64> = rows.iter().filter_map(|r| value(r, n)).collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v.len() >= 2
    };
    if names.len() != 2 || !numeric || !names.iter().all(distinct) {
        return None;
    }
    let spacing_first = field_symbol(&names[1]) == "q/L";
    let (a, b) = (names[0].clone(), names[1].clone());
    Some(if spacing_first { (b, a) } else { (a, b) })
}

/// The sorted distinct values and each one's cell edges (half-way to the neighbours;
/// the end cells as wide as their neighbour gap).
fn edges(values: &mut Vec<f64>) -> Vec<[f64; 2]> {
    values.sort_by(f64::total_cmp);
    values.dedup();
    let n = values.len();
    (0..n)
        .map(|i| {
            let gap = |a: usize, b: usize| values[b] - values[a];
            let below = if i > 0 { gap(i - 1, i) } else { gap(0, 1) };
            let above = if i + 1 < n {
                gap(i, i + 1)
            } else {
                gap(n - 2, n - 1)
            };
            [values[i] - below / 2.0, values[i] + above / 2.0]
        })
        .collect()
}

/// Whether the run moves one lattice diagonal per beat.
fn in_lock(row: &Row) -> bool {
    row.metrics
        .gait
        .as_ref()
        .is_some_and(|g| g.gait == Gait::DiagonalOneStroke)
}

/// The gait colours, in the order of [`Gait::ALL`].
const GAIT_COLOURS: [RGBColor; 9] = [
    RGBColor(0, 114, 178),
    RGBColor(86, 180, 233),
    RGBColor(0, 158, 115),
    RGBColor(230, 159, 0),
    RGBColor(240, 228, 66),
    RGBColor(213, 94, 0),
    RGBColor(120, 120, 120),
    RGBColor(160, 100, 200),
    RGBColor(30, 30, 30),
];

/// The colour of `gait`.
pub fn gait_colour(gait: Gait) -> RGBColor {
    GAIT_COLOURS[Gait::ALL.iter().position(|g| *g == gait).unwrap_or(8)]
}

/// The continuous scale at s in [0, 1] (viridis through five stops).
pub fn scale_colour(s: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let x = s.clamp(0.0, 1.0) * 4.0;
    let i = (x.floor() as usize).min(3);
    let f = x - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |p: f64, q: f64| (p + f * (q - p)).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Write `OUT/render/phase_*.png` for a sweep over exactly two numeric fields, with the
/// boundaries of the `wormsim boundary` roots `boundaries` drawn on them.
pub fn render_phase(out: &Path, boundaries: &[PathBuf]) -> Result<Vec<PathBuf>, AnalysisError> {
    let rows = analyze(out, &AnalyzeOptions::default())?;
    let Some((across, up)) = axes(&rows) else {
        if let Some(root) = boundaries.first() {
            return Err(AnalysisError::new(
                root,
                "--boundary: the runs do not make a phase diagram (two numeric swept fields) \
                 to draw it on",
            ));
        }
        return Ok(Vec::new());
    };
    let mut curves = Vec::new();
    for root in boundaries {
        let curve = read_curve(root).map_err(|e| AnalysisError::new(root, e))?;
        if curve.along_field != across || curve.line_field != up {
            return Err(AnalysisError::new(
                root,
                format!(
                    "--boundary: its lines are of {} along {}, the map has {across} across and \
                     {up} up",
                    curve.line_field, curve.along_field
                ),
            ));
        }
        curves.push(curve);
    }
    let folder = render_dir(out)?;
    let mut written = Vec::new();
    for quantity in [Quantity::SpeedOverQf, Quantity::Efficiency, Quantity::Gait] {
        let png = folder.join(format!("{}.png", quantity.stem()));
        let (w, h) = SIZE;
        Picture::draw(w, h, |a| {
            phase_map(a, &rows, (&across, &up), quantity, &curves)
        })
        .and_then(|(picture, _)| picture.write_png(&png))
        .map_err(|e| drawing_error(&png, &e))?;
        written.push(png);
    }
    Ok(written)
}

/// The map of `quantity` over the fields `(across, up)`, with its key beside it.
pub fn phase_map<DB: Backend>(
    area: &Area<DB>,
    rows: &[Row],
    (across, up): (&str, &str),
    quantity: Quantity,
    curves: &[Curve],
) -> DrawResult<Layout> {
    area.fill(&WHITE)?;
    let (plot_area, key_area) = area.split_horizontally(area.dim_in_pixel().0 - KEY_WIDTH);
    let mut xs: Vec<f64> = rows.iter().filter_map(|r| value(r, across)).collect();
    let mut ys: Vec<f64> = rows.iter().filter_map(|r| value(r, up)).collect();
    let (x_edges, y_edges) = (edges(&mut xs), edges(&mut ys));
    let index =
        |values: &[f64], v: Option<f64>| v.and_then(|v| values.iter().position(|x| *x == v));
    let cell_of = |r: &Row| Some((index(&xs, value(r, across))?, index(&ys, value(r, up))?));
    let numbers: Vec<f64> = rows.iter().filter_map(|r| quantity.value(r)).collect();
    let low = numbers.iter().copied().fold(f64::INFINITY, f64::min);
    let high = numbers.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let span = if high > low { high - low } else { 1.0 };

    let x_range = x_edges[0][0]..x_edges[x_edges.len() - 1][1];
    let y_range = y_edges[0][0]..y_edges[y_edges.len() - 1][1];
    let mut chart = ChartBuilder::on(&plot_area)
        .margin(12)
        .caption(quantity.caption(), (FONT, LABEL_SIZE).into_font())
        .x_label_area_size(48)
        .y_label_area_size(64)
        .build_cartesian_2d(x_range, y_range)?;
    chart
        .configure_mesh()
        .x_desc(field_symbol(across))
        .y_desc(field_symbol(up))
        .label_style((FONT, TICK_SIZE))
        .axis_desc_style((FONT, LABEL_SIZE))
        .disable_mesh()
        .draw()?;

    let mut layout = Layout::default();
    let mut grid: Vec<Vec<Option<bool>>> = vec![vec![None; ys.len()]; xs.len()];
    for row in rows {
        let Some((i, j)) = cell_of(row) else {
            continue;
        };
        let colour = match (quantity, &row.metrics.gait) {
            (Quantity::Gait, Some(g)) => gait_colour(g.gait),
            (Quantity::Gait, None) => WHITE,
            _ => quantity
                .value(row)
                .map_or(WHITE, |v| scale_colour((v - low) / span)),
        };
        let ([x0, x1], [y0, y1]) = (x_edges[i], y_edges[j]);
        chart.draw_series(std::iter::once(Rectangle::new(
            [(x0, y0), (x1, y1)],
            colour.filled(),
        )))?;
        layout.cells.push(chart.backend_coord(&(xs[i], ys[j])));
        grid[i][j] = Some(in_lock(row));
    }
    if quantity != Quantity::Gait {
        let mut segments: Vec<[(f64, f64); 2]> = Vec::new();
        for i in 0..xs.len() {
            for j in 0..ys.len() {
                let here = grid[i][j];
                let differs =
                    |other: Option<bool>| here.is_some() && other.is_some() && here != other;
                if i + 1 < xs.len() && differs(grid[i + 1][j]) {
                    let x = x_edges[i][1];
                    segments.push([(x, y_edges[j][0]), (x, y_edges[j][1])]);
                }
                if j + 1 < ys.len() && differs(grid[i][j + 1]) {
                    let y = y_edges[j][1];
                    segments.push([(x_edges[i][0], y), (x_edges[i][1], y)]);
                }
            }
        }
        for segment in &segments {
            chart.draw_series(std::iter::once(PathElement::new(
                segment.to_vec(),
                SEPARATRIX.stroke_width(4),
            )))?;
            layout
                .separatrix
                .push(segment.map(|p| chart.backend_coord(&p)));
        }
    }
    for (k, curve) in curves.iter().enumerate() {
        let colour = BOUNDARY_COLOURS[k % BOUNDARY_COLOURS.len()];
        let points: Vec<(f64, f64)> = curve.points.iter().map(|&(l, b)| (b, l)).collect();
        for (style, width, radius) in [(BOUNDARY_EDGE, 5, 7), (colour, 3, 5)] {
            chart.draw_series(std::iter::once(PathElement::new(
                points.clone(),
                style.stroke_width(width),
            )))?;
            chart.draw_series(
                points
                    .iter()
                    .map(|&p| Circle::new(p, radius, style.filled())),
            )?;
        }
        layout
            .boundaries
            .push(points.iter().map(|p| chart.backend_coord(p)).collect());
    }
    let below = match quantity {
        Quantity::Gait => gait_key(&key_area, rows)?,
        _ => scale_key(&key_area, low, high)?,
    };
    for (k, curve) in curves.iter().enumerate() {
        let colour = BOUNDARY_COLOURS[k % BOUNDARY_COLOURS.len()];
        let y = below + 30 * k as i32;
        for (style, width) in [(BOUNDARY_EDGE, 5), (colour, 3)] {
            key_area.draw(&PathElement::new(
                vec![(20, y), (50, y)],
                style.stroke_width(width),
            ))?;
        }
        key_area.draw(&Text::new(
            format!("boundary: {}", curve.name),
            (58, y - 9),
            (FONT, TICK_SIZE).into_font(),
        ))?;
    }
    Ok(layout)
}

/// The colour bar from `low` to `high` with five labels, and the separatrix's entry; the
/// height below them where more entries go.
fn scale_key<DB: Backend>(area: &Area<DB>, low: f64, high: f64) -> DrawResult<i32> {
    const TOP: i32 = 60;
    const HEIGHT: i32 = 400;
    const LEFT: i32 = 20;
    const WIDTH: i32 = 30;
    for k in 0..HEIGHT {
        let s = 1.0 - f64::from(k) / f64::from(HEIGHT - 1);
        area.draw(&Rectangle::new(
            [(LEFT, TOP + k), (LEFT + WIDTH, TOP + k + 1)],
            scale_colour(s).filled(),
        ))?;
    }
    for t in 0..=4 {
        let s = f64::from(t) / 4.0;
        let y = TOP + ((1.0 - s) * f64::from(HEIGHT - 1)).round() as i32;
        area.draw(&Text::new(
            format!("{:.3}", low + s * (high - low)),
            (LEFT + WIDTH + 8, y - 8),
            (FONT, TICK_SIZE).into_font(),
        ))?;
    }
    let y = TOP + HEIGHT + 40;
    area.draw(&PathElement::new(
        vec![(LEFT, y), (LEFT + WIDTH, y)],
        SEPARATRIX.stroke_width(4),
    ))?;
    area.draw(&Text::new(
        "end of the 1-1 lock",
        (LEFT + WIDTH + 8, y - 9),
        (FONT, TICK_SIZE).into_font(),
    ))?;
    Ok(y + 30)
}

/// One square and name per gait found in `rows`; the height below them.
fn gait_key<DB: Backend>(area: &Area<DB>, rows: &[Row]) -> DrawResult<i32> {
    const ROW: i32 = 30;
    const TOP: i32 = 60;
    let found: Vec<Gait> = Gait::ALL
        .into_iter()
        .filter(|g| {
            rows.iter()
                .any(|r| r.metrics.gait.as_ref().is_some_and(|m| m.gait == *g))
        })
        .collect();
    for (k, gait) in found.iter().enumerate() {
        let y = TOP + ROW * k as i32;
        area.draw(&Rectangle::new(
            [(10, y), (30, y + 20)],
            gait_colour(*gait).filled(),
        ))?;
        area.draw(&Text::new(
            gait.label(),
            (38, y + 1),
            (FONT, TICK_SIZE).into_font(),
        ))?;
    }
    Ok(TOP + ROW * found.len() as i32 + 20)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::completeness::Completeness;
    use crate::analysis::gait::GaitMetrics;
    use crate::analysis::metrics::Metrics;

    /// A 4 x 3 sweep over q/L in {0.45, 0.48, 0.51, 0.54} and W in {5, 10, 15}: locked
    /// 1-1 (V/(f L) = sqrt(2) q/L) up to q/L = 0.48 at W = 5 and 10 and up to 0.45 at
    /// W = 15; slower (V/(f L) = q/(2 L)) and switching above.
    fn rows() -> Vec<Row> {
        let mut rows = Vec::new();
        for w in [5.0, 10.0, 15.0] {
            for q in [0.45, 0.48, 0.51, 0.54] {
                let locked = q <= if w < 12.0 { 0.48 } else { 0.45 };
                let v = if locked {
                    std::f64::consts::SQRT_2 * q
                } else {
                    0.5 * q
                };
                let gait = if locked {
                    Gait::DiagonalOneStroke
                } else {
                    Gait::Switching
                };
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
                        periods: 4,
                        t_start: 4.0,
                        t_end: 8.0,
                        speed_over_fl: v,
                        heading_degrees: 45.0,
                        lattice: None,
                        spacing_over_length: Some(q),
                        folded_heading_degrees: Some(45.0),
                        locked_speed_over_fl: Some(std::f64::consts::SQRT_2 * q),
                        locked: Some(locked),
                        dissipation: 1.0,
                        efficiency: v * v,
                        gait: Some(GaitMetrics {
                            gait,
                            mode: None,
                            beats: 4,
                            cells_per_beat: [1.0, 1.0],
                            path_per_beat: 1.4,
                            repeat_beats: locked.then_some(1),
                            repeat_cells: locked.then_some([1.0, 1.0]),
                            winding_turns: 0.0,
                            line_offset_cells: 0.2,
                        }),
                    },
                    completeness: Completeness {
                        finished: true,
                        missing_frames: 0,
                        missing_steps: 0,
                    },
                    speed_over_free: None,
                });
            }
        }
        rows
    }

    fn is(picture: &Picture, (x, y): (i32, i32), colour: RGBColor) -> bool {
        picture
            .pixel(x, y)
            .is_some_and(|p| p == [colour.0, colour.1, colour.2])
    }

    #[test]
    fn a_field_of_one_value_is_no_axis() {
        let mut rows = rows();
        for row in &mut rows {
            row.fields
                .push(("hydrodynamics".into(), FieldValue::Text("Rpy".into())));
        }
        assert_eq!(
            axes(&rows),
            Some((
                "pillars.0.spacing_over_length".into(),
                "worms.0.bending.WormNumber".into()
            ))
        );
    }

    #[test]
    fn q_over_l_goes_across_and_the_other_field_up() {
        let (across, up) = axes(&rows()).unwrap();
        assert_eq!(field_symbol(&across), "q/L");
        assert_eq!(field_symbol(&up), "W");
        assert!(axes(&rows()[..1]).is_none(), "one run is no diagram");
    }

    #[test]
    fn the_separatrix_runs_along_the_edges_where_the_lock_ends() {
        let rows = rows();
        let fields = (
            "pillars.0.spacing_over_length",
            "worms.0.bending.WormNumber",
        );
        let (w, h) = SIZE;
        let (picture, layout) = Picture::draw(w, h, |a| {
            phase_map(a, &rows, fields, Quantity::SpeedOverQf, &[])
        })
        .unwrap();
        assert_eq!((picture.width, picture.height), SIZE);
        // Locked: (0.45, 0.48) at W = 5 and 10, 0.45 at W = 15. The boundary: a vertical
        // edge at q/L = 0.495 for W = 5 and 10, one at 0.465 for W = 15, and the
        // horizontal edge between W = 10 and 15 over the q/L = 0.48 cell: 4 segments.
        assert_eq!(layout.separatrix.len(), 4, "{:?}", layout.separatrix);
        let cell = |q: f64, w: f64| {
            let i = rows
                .iter()
                .position(|r| value(r, fields.0) == Some(q) && value(r, fields.1) == Some(w))
                .unwrap();
            layout.cells[i]
        };
        // Half-way between the centres of the cells (0.48, 5) and (0.51, 5) the line is
        // drawn, and the cell centres keep their scale colours.
        let (a, b) = (cell(0.48, 5.0), cell(0.51, 5.0));
        assert!(is(&picture, ((a.0 + b.0) / 2, a.1), SEPARATRIX));
        assert!(!is(&picture, a, SEPARATRIX) && !is(&picture, b, SEPARATRIX));
        // Half-way between (0.48, 10) and (0.48, 15), on the horizontal edge.
        let (a, b) = (cell(0.48, 10.0), cell(0.48, 15.0));
        assert!(is(&picture, (a.0, (a.1 + b.1) / 2), SEPARATRIX));
        // Not between two locked cells, nor between two unlocked ones.
        let (a, b) = (cell(0.45, 5.0), cell(0.48, 5.0));
        assert!(!is(&picture, ((a.0 + b.0) / 2, a.1), SEPARATRIX));
        let (a, b) = (cell(0.51, 10.0), cell(0.54, 10.0));
        assert!(!is(&picture, ((a.0 + b.0) / 2, a.1), SEPARATRIX));
        // The fastest cell (V/(q f) = sqrt 2) is the scale's top colour.
        assert!(is(&picture, cell(0.45, 15.0), scale_colour(1.0)));
        assert!(is(&picture, cell(0.54, 15.0), scale_colour(0.0)));
    }

    #[test]
    fn the_gait_map_colours_each_cell_by_its_gait_without_a_separatrix() {
        let rows = rows();
        let fields = (
            "pillars.0.spacing_over_length",
            "worms.0.bending.WormNumber",
        );
        let (w, h) = SIZE;
        let (picture, layout) =
            Picture::draw(w, h, |a| phase_map(a, &rows, fields, Quantity::Gait, &[])).unwrap();
        assert!(layout.separatrix.is_empty());
        for (row, &centre) in rows.iter().zip(&layout.cells) {
            let gait = row.metrics.gait.as_ref().unwrap().gait;
            assert!(is(&picture, centre, gait_colour(gait)), "{}", row.run);
        }
    }

    #[test]
    fn boundaries_are_drawn_through_their_points_on_every_map() {
        let rows = rows();
        let fields = (
            "pillars.0.spacing_over_length",
            "worms.0.bending.WormNumber",
        );
        let curve = |name: &str, points: Vec<(f64, f64)>| Curve {
            name: name.into(),
            line_field: fields.1.into(),
            along_field: fields.0.into(),
            points,
        };
        let curves = [
            curve("full", vec![(5.0, 0.497), (10.0, 0.492), (15.0, 0.466)]),
            curve("rpy", vec![(5.0, 0.52), (15.0, 0.50)]),
        ];
        let (w, h) = SIZE;
        for quantity in [Quantity::SpeedOverQf, Quantity::Efficiency, Quantity::Gait] {
            let (picture, layout) =
                Picture::draw(w, h, |a| phase_map(a, &rows, fields, quantity, &curves)).unwrap();
            assert_eq!(layout.boundaries.len(), 2);
            assert_eq!(layout.boundaries[0].len(), 3);
            for (points, colour) in layout.boundaries.iter().zip(BOUNDARY_COLOURS) {
                for &p in points {
                    assert!(is(&picture, p, colour), "{quantity:?} at {p:?}");
                }
            }
            // The first boundary's points run up with W, left as the lock ends sooner.
            let first = &layout.boundaries[0];
            assert!(
                first[0].1 > first[2].1 && first[0].0 > first[2].0,
                "{first:?}"
            );
        }
    }

    #[test]
    fn the_pictures_of_a_sweep_root_are_written() {
        let folder = std::env::temp_dir().join(format!("wormsim-phase-{}", std::process::id()));
        std::fs::create_dir_all(&folder).unwrap();
        let rows = rows();
        let png = folder.join("phase.png");
        let fields = (
            "pillars.0.spacing_over_length",
            "worms.0.bending.WormNumber",
        );
        let (w, h) = SIZE;
        let (picture, _) = Picture::draw(w, h, |a| {
            phase_map(a, &rows, fields, Quantity::Efficiency, &[])
        })
        .unwrap();
        picture.write_png(&png).unwrap();
        let decoder =
            png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
        let reader = decoder.read_info().unwrap();
        assert_eq!((reader.info().width, reader.info().height), SIZE);
        std::fs::remove_dir_all(&folder).unwrap();
    }
}
