//! The plots of one run: the worm's outline at several instants and its centre-of-mass
//! path, both over the pillars tiled periodically across the region the worm visits,
//! with equal aspect ratio, and its speed V/(f L) over a sliding one-period window.

use super::plot::Plot;
use super::raster::Rgb;
use super::save;
use crate::analysis::AnalysisError;
use crate::analysis::data::{Pillar, RunData};
use crate::analysis::tables::read_table;
use std::path::{Path, PathBuf};

/// Instants drawn in the outline plot.
const OUTLINE_FRAMES: usize = 6;
/// Size of the map-like plots (outline, trajectory).
const MAP_SIZE: (usize, usize) = (800, 800);
/// Size of the time-series plot.
const SERIES_SIZE: (usize, usize) = (800, 500);
/// Pillar fill.
const PILLAR: Rgb = [185, 185, 185];

/// A bounding box [x0, x1] x [y0, y1] of points, widened by `margin`.
fn bounds(points: impl Iterator<Item = [f64; 2]>, margin: f64) -> ([f64; 2], [f64; 2]) {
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

/// Every periodic image of the pillars that overlaps the box `x` x `y`.
fn tiled_pillars(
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

/// A map-like plot of the box `x` x `y` with the pillars drawn in.
fn map_with_pillars(run: &RunData, x: [f64; 2], y: [f64; 2]) -> Plot {
    let mut plot = Plot::new(MAP_SIZE.0, MAP_SIZE.1, x, y, true);
    let (x, y) = plot.ranges();
    for p in tiled_pillars(&run.pillars, run.settings.periodic_box, x, y) {
        plot.disc(p.x, p.y, p.radius, PILLAR);
    }
    plot
}

/// A shade from light to dark blue for instant `i` of `n`.
fn shade(i: usize, n: usize) -> Rgb {
    let t = i as f64 / (n.max(2) - 1) as f64;
    let mix = |light: f64, dark: f64| (light + (dark - light) * t).round() as u8;
    [mix(160.0, 10.0), mix(200.0, 40.0), mix(255.0, 140.0)]
}

/// Write the run's three plots into `<run>/render/`.
pub fn render_run(dir: &Path) -> Result<Vec<PathBuf>, AnalysisError> {
    let run = RunData::load(dir)?;
    // The speed plot needs at least one period; this names the run when it is shorter.
    crate::analysis::metrics::window(&run, None)?;
    Ok(vec![
        save(&outline(&run)?, dir, "outline.png")?,
        save(&trajectory(&run), dir, "trajectory.png")?,
        save(&speed(&run), dir, "speed.png")?,
    ])
}

fn outline(run: &RunData) -> Result<super::raster::Canvas, AnalysisError> {
    let table = read_table(&run.path.join("beads"), &["frame", "worm", "x", "y"])?;
    let [frame, worm, x, y] = &table.columns[..] else {
        unreachable!("four columns were read")
    };
    let mut frames: Vec<u64> = frame.iter().map(|&f| f as u64).collect();
    frames.sort_unstable();
    frames.dedup();
    if frames.is_empty() {
        return Err(AnalysisError::new(
            &run.path.join("beads"),
            "the table has no rows",
        ));
    }
    let n = frames.len().min(OUTLINE_FRAMES);
    let chosen: Vec<u64> = (0..n)
        .map(|i| frames[(i * (frames.len() - 1)).checked_div(n - 1).unwrap_or(0)])
        .collect();
    let radius_of = |w: f64| {
        run.settings
            .worms
            .get(w as usize)
            .map(|s| s.bead_radius)
            .unwrap_or(0.0)
    };
    let margin = 0.25 * run.length;
    let (bx, by) = bounds((0..x.len()).map(|r| [x[r], y[r]]), margin);
    let mut plot = map_with_pillars(run, bx, by);
    for (i, f) in chosen.iter().enumerate() {
        let color = shade(i, n);
        for r in (0..frame.len()).filter(|&r| frame[r] as u64 == *f) {
            plot.disc(x[r], y[r], radius_of(worm[r]), color);
        }
    }
    let title = format!("{n} instants, light to dark");
    Ok(plot.finish("x", "y", &title, &[]))
}

fn trajectory(run: &RunData) -> super::raster::Canvas {
    let path: Vec<[f64; 2]> = run.coms.iter().map(|c| [c[0], c[1]]).collect();
    let (bx, by) = bounds(path.iter().copied(), 0.5 * run.length);
    let mut plot = map_with_pillars(run, bx, by);
    plot.polyline(&path, 3.0, [200, 30, 30]);
    if let (Some(first), Some(last)) = (path.first(), path.last()) {
        plot.marker(first[0], first[1], 6.0, [20, 150, 40]);
        plot.marker(last[0], last[1], 6.0, [200, 30, 30]);
    }
    let legend = [
        ("start".to_string(), [20, 150, 40]),
        ("com".to_string(), [200, 30, 30]),
    ];
    plot.finish("x", "y", "centre of mass", &legend)
}

/// V/(f L) over the one-period window ending at each frame at least a period in.
pub fn sliding_speed(run: &RunData) -> Vec<[f64; 2]> {
    let t0 = run.times.first().copied().unwrap_or(0.0);
    (0..run.times.len())
        .filter(|&i| run.times[i] - t0 >= run.period * (1.0 - 1e-6))
        .map(|i| {
            let j = run.frame_at(run.times[i] - run.period);
            let v = run.mean_velocity(j, i);
            let speed = v[0].hypot(v[1]).hypot(v[2]);
            [
                run.times[i] / run.period,
                speed / (run.frequency() * run.length),
            ]
        })
        .collect()
}

fn speed(run: &RunData) -> super::raster::Canvas {
    let points = sliding_speed(run);
    let (x, y) = bounds(points.iter().copied(), 0.0);
    let y = [0.0f64.min(y[0]), y[1] * 1.1];
    let mut plot = Plot::new(SERIES_SIZE.0, SERIES_SIZE.1, x, y, false);
    plot.polyline(&points, 3.0, [20, 60, 160]);
    plot.finish("t/T", "V/(fL)", "speed over one period", &[])
}
