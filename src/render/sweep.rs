//! The plots of a sweep: for each numeric swept field, V/(f L) against it, one series per
//! combination of the other fields' values, with the locked speed sqrt(2) q/L of a square
//! lattice (MODEL.md section 5): a line when q/L is proportional to the field (the field
//! is the spacing), a hollow marker per run otherwise.

use super::plot::Plot;
use super::raster::Rgb;
use super::save;
use crate::analysis::report::Row;
use crate::analysis::runs::FieldValue;
use crate::analysis::{AnalysisError, AnalyzeOptions, analyze};
use std::path::{Path, PathBuf};

/// Plot size.
const SIZE: (usize, usize) = (800, 500);
/// Series colours, in turn.
const PALETTE: [Rgb; 6] = [
    [20, 60, 160],
    [200, 30, 30],
    [20, 150, 40],
    [150, 60, 170],
    [220, 130, 0],
    [0, 150, 150],
];
/// The locked-speed line or markers.
const LOCKED: Rgb = [120, 120, 120];

/// The numeric value of field `name` in `row`.
fn value(row: &Row, name: &str) -> Option<f64> {
    row.fields.iter().find_map(|(n, v)| match v {
        FieldValue::Number(x) if n == name => Some(*x),
        _ => None,
    })
}

/// The label of the other fields of `row` ("b=2, c=x"), or "" when there are none.
fn series_key(row: &Row, name: &str) -> String {
    row.fields
        .iter()
        .filter(|(n, _)| n != name)
        .map(|(n, v)| format!("{n}={v}"))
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

/// Write `OUT/render/speed_vs_<field>.png` for every numeric swept field of `out`.
pub fn render_sweep(out: &Path) -> Result<Vec<PathBuf>, AnalysisError> {
    let rows = analyze(out, &AnalyzeOptions::default())?;
    let mut names: Vec<String> = Vec::new();
    for (name, _) in rows.iter().flat_map(|r| &r.fields) {
        if !names.contains(name) && rows.iter().all(|r| value(r, name).is_some()) {
            names.push(name.clone());
        }
    }
    names
        .iter()
        .map(|name| {
            save(
                &speed_against(&rows, name),
                out,
                &format!("speed_vs_{name}.png"),
            )
        })
        .collect()
}

fn speed_against(rows: &[Row], name: &str) -> super::raster::Canvas {
    let point = |r: &Row| [value(r, name).unwrap_or(f64::NAN), r.metrics.speed_over_fl];
    let locked: Vec<[f64; 2]> = rows
        .iter()
        .filter_map(|r| Some([point(r)[0], r.metrics.locked_speed_over_fl?]))
        .collect();
    let all = rows.iter().map(point).chain(locked.iter().copied());
    let (mut x, mut y) = ([f64::INFINITY, f64::NEG_INFINITY], [0.0, f64::NEG_INFINITY]);
    for [px, py] in all {
        x = [x[0].min(px), x[1].max(px)];
        y = [y[0], y[1].max(py)];
    }
    let pad = 0.05 * (x[1] - x[0]);
    let mut plot = Plot::new(
        SIZE.0,
        SIZE.1,
        [x[0] - pad, x[1] + pad],
        [y[0], y[1] * 1.1],
        false,
    );
    let mut legend = Vec::new();
    match spacing_factor(rows, name) {
        Some(c) => {
            let line = |x: f64| [x, std::f64::consts::SQRT_2 * c * x];
            plot.polyline(&[line(x[0]), line(x[1])], 2.0, LOCKED);
            legend.push(("sqrt2 q/L".to_string(), LOCKED));
        }
        None if !locked.is_empty() => {
            for [px, py] in &locked {
                plot.ring(*px, *py, 6.0, LOCKED);
            }
            legend.push(("sqrt2 q/L".to_string(), LOCKED));
        }
        None => {}
    }
    let mut keys: Vec<String> = rows.iter().map(|r| series_key(r, name)).collect();
    keys.dedup();
    keys.sort();
    keys.dedup();
    for (i, key) in keys.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let mut points: Vec<[f64; 2]> = rows
            .iter()
            .filter(|r| series_key(r, name) == *key)
            .map(point)
            .collect();
        points.sort_by(|a, b| a[0].total_cmp(&b[0]));
        plot.polyline(&points, 2.0, color);
        for [px, py] in &points {
            plot.marker(*px, *py, 5.0, color);
        }
        let label = if key.is_empty() {
            "V/(fL)".to_string()
        } else {
            key.clone()
        };
        legend.push((label, color));
    }
    plot.finish(name, "V/(fL)", "speed", &legend)
}
