//! `wormsim render`: PNG plots of runs, drawn with the small raster of [`raster`],
//! [`font`] and [`plot`] (no plotting library). Each run gets `render/outline.png` (the
//! worm's beads at six instants among the periodically tiled pillars), `trajectory.png`
//! (the unwrapped centre-of-mass path) and `speed.png` (V/(f L) over a sliding one-period
//! window against time in periods); a sweep root also gets `render/speed_vs_<field>.png`
//! from [`sweep`].

pub mod font;
pub mod plot;
pub mod raster;
pub mod runs;
pub mod sweep;

use crate::analysis::AnalysisError;
use crate::analysis::runs::find_runs;
use raster::Canvas;
use std::path::{Path, PathBuf};

/// The folder the plots go into, inside a run or a sweep root.
pub const RENDER_DIR: &str = "render";

/// Draw every run under `out` (and the sweep's plots when it has swept fields); the
/// paths written, then a note for each unfinished run. A run with missing frames or
/// steps is refused (see [`crate::analysis::completeness`]).
pub fn render(out: &Path) -> Result<Vec<String>, AnalysisError> {
    let found = find_runs(out)?;
    let mut written = Vec::new();
    let mut notes = Vec::new();
    for run in &found {
        if !crate::analysis::checked_completeness(&run.path, false)?.finished {
            notes.push(format!(
                "note: {} is unfinished: its plots show the part written so far",
                run.path.display()
            ));
        }
        written.extend(runs::render_run(&run.path)?);
    }
    if found.iter().any(|r| !r.fields.is_empty()) {
        written.extend(sweep::render_sweep(out)?);
    }
    Ok(written
        .iter()
        .map(|p| p.display().to_string())
        .chain(notes)
        .collect())
}

/// Save `canvas` as `dir/render/name`, creating the folder.
fn save(canvas: &Canvas, dir: &Path, name: &str) -> Result<PathBuf, AnalysisError> {
    let folder = dir.join(RENDER_DIR);
    std::fs::create_dir_all(&folder)
        .map_err(|e| AnalysisError::new(&folder, format!("cannot create the folder: {e}")))?;
    let path = folder.join(name);
    canvas
        .save_png(&path)
        .map_err(|e| AnalysisError::new(&path, format!("cannot write the PNG: {e}")))?;
    Ok(path)
}
