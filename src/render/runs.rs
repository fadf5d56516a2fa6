//! The pictures of one run: the worm's outline at several instants and its centre-of-mass
//! path, both over the pillars tiled periodically across the region the worm visits, at
//! equal aspect (PNG), and its speed V/(f L) over a sliding one-period window against
//! t/T (PNG and SVG).

use super::map::{MapView, bounds};
use super::picture::{Area, Backend, DrawResult, Picture, write_svg};
use super::style::{BEAD, FONT, LABEL_SIZE, START, TICK_SIZE, TRAIL};
use super::{drawing_error, render_dir, segments};
use crate::analysis::AnalysisError;
use crate::analysis::data::RunData;
use crate::analysis::gait;
use crate::analysis::tables::read_table;
use plotters::prelude::{ChartBuilder, Color, IntoFont, LineSeries, RGBColor, WHITE};
use std::path::{Path, PathBuf};

/// Instants drawn in the outline plot.
const OUTLINE_FRAMES: usize = 6;
/// Size of the map-like plots (outline, trajectory).
pub const MAP_SIZE: (u32, u32) = (800, 800);
/// Size of the time-series plot.
pub const SERIES_SIZE: (u32, u32) = (800, 500);

/// The beads of a run: per frame, its time and each bead's (worm, x, y).
pub struct Beads {
    /// Frame times, in frame order.
    pub times: Vec<f64>,
    /// Each frame's beads as (worm, [x, y]).
    pub frames: Vec<Vec<(usize, [f64; 2])>>,
}

impl Beads {
    /// Read the `beads/` table of `run`.
    pub fn load(run: &RunData) -> Result<Self, AnalysisError> {
        let dir = run.path.join("beads");
        let table = read_table(&dir, &["frame", "time", "worm", "x", "y"])?;
        let [frame, time, worm, x, y] = &table.columns[..] else {
            unreachable!("five columns were read")
        };
        let mut rows: Vec<usize> = (0..frame.len()).collect();
        rows.sort_by(|&a, &b| frame[a].total_cmp(&frame[b]));
        let (mut times, mut frames) = (Vec::new(), Vec::<Vec<_>>::new());
        let mut last = None;
        for r in rows {
            if last != Some(frame[r]) {
                last = Some(frame[r]);
                times.push(time[r]);
                frames.push(Vec::new());
            }
            if let Some(beads) = frames.last_mut() {
                beads.push((worm[r] as usize, [x[r], y[r]]));
            }
        }
        if frames.is_empty() {
            return Err(AnalysisError::new(&dir, "the table has no rows"));
        }
        Ok(Self { times, frames })
    }

    /// Every bead position of every frame.
    pub fn positions(&self) -> impl Iterator<Item = [f64; 2]> + '_ {
        self.frames.iter().flatten().map(|(_, p)| *p)
    }
}

/// The bead radius a of worm `w` of `run`.
pub fn bead_radius(run: &RunData, w: usize) -> f64 {
    run.settings.worms.get(w).map_or(0.0, |s| s.bead_radius)
}

/// A shade from light blue to the bead colour for instant `i` of `n`.
fn shade(i: usize, n: usize) -> RGBColor {
    let t = i as f64 / (n.max(2) - 1) as f64;
    let mix = |light: u8, dark: u8| {
        (f64::from(light) + (f64::from(dark) - f64::from(light)) * t).round() as u8
    };
    RGBColor(mix(170, BEAD.0), mix(205, BEAD.1), mix(250, BEAD.2))
}

/// Write the run's pictures into `<run>/render/`; the paths written.
pub fn render_run(dir: &Path) -> Result<Vec<PathBuf>, AnalysisError> {
    let run = RunData::load(dir)?;
    // The speed plot needs at least one period; this names the run when it is shorter.
    crate::analysis::metrics::window(&run, None)?;
    let beads = Beads::load(&run)?;
    let folder = render_dir(dir)?;
    let mut written = Vec::new();
    let mut png = |name: &str, picture: DrawResult<Picture>| {
        let path = folder.join(name);
        picture
            .and_then(|p| p.write_png(&path))
            .map_err(|e| drawing_error(&path, &e))?;
        written.push(path);
        Ok::<_, AnalysisError>(())
    };
    png("outline.png", outline_picture(&run, &beads).map(|(p, _)| p))?;
    png(
        "outline_last.png",
        last_beats_picture(&run, &beads).map(|(p, _)| p),
    )?;
    let (w, h) = MAP_SIZE;
    let trajectory = Picture::draw(w, h, |a| trajectory(a, &run));
    png("trajectory.png", trajectory.map(|(p, ())| p))?;
    let points = sliding_speed(&run);
    let (w, h) = SERIES_SIZE;
    png(
        "speed.png",
        Picture::draw(w, h, |a| speed(a, &points)).map(|(p, ())| p),
    )?;
    let svg = folder.join("speed.svg");
    write_svg(&svg, w, h, |a| speed(a, &points)).map_err(|e| drawing_error(&svg, &e))?;
    written.push(svg);
    let periods = |(from, to, gait): (f64, f64, _)| (from / run.period, to / run.period, gait);
    let gaits: Vec<_> = run
        .cell_path()
        .map(|path| gait::segments(&path, segments::WINDOW_BEATS))
        .unwrap_or_default()
        .into_iter()
        .map(periods)
        .collect();
    if !gaits.is_empty() {
        let path = folder.join("gaits.png");
        segments::picture(&points, &gaits)
            .and_then(|(p, _)| p.write_png(&path))
            .map_err(|e| drawing_error(&path, &e))?;
        written.push(path);
    }
    Ok(written)
}

/// The outline picture of `run` (`render/outline.png`) and the pixel centres of the
/// beads of its last instant, drawn in the bead colour.
pub fn outline_picture(run: &RunData, beads: &Beads) -> DrawResult<(Picture, Vec<(i32, i32)>)> {
    Picture::draw(MAP_SIZE.0, MAP_SIZE.1, |a| outline(a, run, beads, 0))
}

/// Beats at the end of a run that `outline_last.png` shows.
pub const LAST_BEATS: f64 = 2.0;

/// `render/outline_last.png`: as [`outline_picture`] over the frames of the last
/// [`LAST_BEATS`] beats only (the settled gait's shape, in a view fitted to them).
pub fn last_beats_picture(run: &RunData, beads: &Beads) -> DrawResult<(Picture, Vec<(i32, i32)>)> {
    let end = beads.times.last().copied().unwrap_or(0.0);
    let first = beads
        .times
        .partition_point(|&t| t < end - LAST_BEATS * run.period * (1.0 + 1e-9));
    Picture::draw(MAP_SIZE.0, MAP_SIZE.1, |a| outline(a, run, beads, first))
}

/// The beads at a few instants from frame `first` on, light to dark, among the tiled
/// pillars, in a view fitted to those frames; the pixel centres of the last instant's
/// beads.
fn outline<DB: Backend>(
    area: &Area<DB>,
    run: &RunData,
    beads: &Beads,
    first: usize,
) -> DrawResult<Vec<(i32, i32)>> {
    area.fill(&WHITE)?;
    let count = beads.frames.len() - first;
    let n = count.min(OUTLINE_FRAMES);
    let chosen: Vec<usize> = (0..n)
        .map(|i| first + (i * (count - 1)).checked_div(n - 1).unwrap_or(0))
        .collect();
    let shown = beads.frames[first..].iter().flatten().map(|(_, p)| *p);
    let (x, y) = bounds(shown, 0.25 * run.length);
    let view = MapView::new(x, y, MAP_SIZE, &run.pillars, run.settings.periodic_box);
    let t = |f: usize| beads.times[f] / run.period;
    let caption = format!(
        "beads at {n} instants, t/T = {:.2} (light) to {:.2} (dark)",
        t(chosen[0]),
        t(chosen[n - 1])
    );
    let map = view.draw(area, &caption)?;
    for (i, &f) in chosen.iter().enumerate() {
        for &(w, p) in &beads.frames[f] {
            map.disc(p, bead_radius(run, w), shade(i, n))?;
        }
    }
    Ok(beads.frames[chosen[n - 1]]
        .iter()
        .map(|&(_, p)| map.pixel(p))
        .collect())
}

/// The centre-of-mass path over the tiled pillars, from its start (green).
fn trajectory<DB: Backend>(area: &Area<DB>, run: &RunData) -> DrawResult<()> {
    area.fill(&WHITE)?;
    let path: Vec<[f64; 2]> = run.coms.iter().map(|c| [c[0], c[1]]).collect();
    let (x, y) = bounds(path.iter().copied(), 0.5 * run.length);
    let view = MapView::new(x, y, MAP_SIZE, &run.pillars, run.settings.periodic_box);
    let map = view.draw(area, "centre of mass: start (green) to end (red)")?;
    map.path(path.iter().copied(), TRAIL, 3)?;
    if let (Some(&first), Some(&last)) = (path.first(), path.last()) {
        map.marker(first, 7, START)?;
        map.marker(last, 7, TRAIL)?;
    }
    Ok(())
}

/// V/(f L) over the one-period window ending at each frame at least a period in, against
/// t/T.
pub fn sliding_speed(run: &RunData) -> Vec<(f64, f64)> {
    let t0 = run.times.first().copied().unwrap_or(0.0);
    (0..run.times.len())
        .filter(|&i| run.times[i] - t0 >= run.period * (1.0 - 1e-6))
        .map(|i| {
            let j = run.frame_at(run.times[i] - run.period);
            let v = run.mean_velocity(j, i);
            let speed = v[0].hypot(v[1]).hypot(v[2]);
            (
                run.times[i] / run.period,
                speed / (run.frequency() * run.length),
            )
        })
        .collect()
}

/// The sliding speed against t/T.
fn speed<DB: Backend>(area: &Area<DB>, points: &[(f64, f64)]) -> DrawResult<()> {
    area.fill(&WHITE)?;
    let (x, y) = bounds(points.iter().map(|&(x, y)| [x, y]), 0.0);
    let x = if x[1] > x[0] {
        x
    } else {
        [x[0] - 0.5, x[0] + 0.5]
    };
    let top = if y[1] > 0.0 { 1.1 * y[1] } else { 1.0 };
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .caption("speed over the last period", (FONT, LABEL_SIZE).into_font())
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(x[0]..x[1], 0.0f64.min(y[0])..top)?;
    chart
        .configure_mesh()
        .x_desc("t / T")
        .y_desc("V / (f L)")
        .label_style((FONT, TICK_SIZE))
        .axis_desc_style((FONT, LABEL_SIZE))
        .max_light_lines(0)
        .draw()?;
    chart.draw_series(LineSeries::new(
        points.iter().copied(),
        BEAD.stroke_width(3),
    ))?;
    Ok(())
}
