//! `wormsim render`: the pictures of runs, drawn with plotters ([`picture`], with the
//! embedded font and colours of [`style`]). Each run gets `render/outline.png` (the worm's
//! beads at six instants among the periodically tiled pillars, [`map`]; `outline_last.png`
//! the same over the last two beats),
//! `trajectory.png` (the unwrapped centre-of-mass path) and `speed.png`/`.svg` (V/(f L)
//! over a sliding one-period window against t/T), from [`runs`], and in a square lattice
//! `gaits.png` (the same with the classified gait's stretches marked, [`segments`]); a sweep root also gets
//! `render/speed_vs_<field>.png`/`.svg` from [`sweep`] and, over two numeric fields, the
//! phase diagrams `render/phase_*.png` from [`phase`]; with a movie asked for, each run
//! gets `render/movie.gif` (and `movie.mp4`) from [`movie`].

pub mod map;
pub mod movie;
pub mod phase;
pub mod picture;
pub mod runs;
pub mod segments;
pub mod style;
pub mod sweep;

use crate::analysis::AnalysisError;
use crate::analysis::runs::{failed_run_notes, find_runs};
use movie::MovieOptions;
use std::path::{Path, PathBuf};

/// The folder the pictures go into, inside a run or a sweep root.
pub const RENDER_DIR: &str = "render";

/// What `render` draws beyond each run's pictures.
#[derive(Debug, Clone, Default)]
pub struct RenderOptions {
    /// Each run's movie.
    pub movie: Option<MovieOptions>,
    /// W0 of f/f0 = W / W0, for a sweep over W.
    pub frequency_reference: Option<f64>,
    /// Roots of `wormsim boundary` whose boundaries go on the phase diagrams.
    pub boundaries: Vec<PathBuf>,
}

/// Draw every run under `out` (and the sweep's plots when it has swept fields, against
/// f/f0 = W / W0 too with a frequency reference W0, with the boundaries asked for on its
/// phase diagrams), and with a movie asked for each run's movie, calling
/// `progress(done, total)` after each movie frame; the paths written, then a note for
/// each unfinished run. A run with missing frames or steps is refused (see
/// [`crate::analysis::completeness`]).
pub fn render(
    out: &Path,
    options: &RenderOptions,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Vec<String>, AnalysisError> {
    let (movie, frequency_reference) = (options.movie.as_ref(), options.frequency_reference);
    if let Some(options) = movie {
        options.check().map_err(|e| AnalysisError::new(out, e))?;
    }
    if let Some(w0) = frequency_reference.filter(|w0| !(w0.is_finite() && *w0 > 0.0)) {
        return Err(AnalysisError::new(
            out,
            format!(
                "--frequency-reference = {w0}: the reference worm number must be a positive number"
            ),
        ));
    }
    let found = find_runs(out)?;
    let mut written = Vec::new();
    let mut notes = failed_run_notes(out);
    for run in &found {
        if !crate::analysis::checked_completeness(&run.path, false)?.finished {
            notes.push(format!(
                "note: {} is unfinished: its plots show the part written so far",
                run.path.display()
            ));
        }
        written.extend(runs::render_run(&run.path)?);
        if let Some(options) = movie {
            written.extend(movie::render_movie(&run.path, options, progress)?);
        }
    }
    if found.iter().any(|r| !r.fields.is_empty()) {
        written.extend(sweep::render_sweep(out, frequency_reference)?);
        written.extend(phase::render_phase(out, &options.boundaries)?);
    }
    Ok(written
        .iter()
        .map(|p| p.display().to_string())
        .chain(notes)
        .collect())
}

/// `dir/render`, created if missing.
fn render_dir(dir: &Path) -> Result<PathBuf, AnalysisError> {
    let folder = dir.join(RENDER_DIR);
    std::fs::create_dir_all(&folder)
        .map_err(|e| AnalysisError::new(&folder, format!("cannot create the folder: {e}")))?;
    Ok(folder)
}

/// The error of drawing or writing the picture at `path`.
fn drawing_error(path: &Path, e: &dyn std::fmt::Display) -> AnalysisError {
    AnalysisError::new(path, format!("cannot draw or write the picture: {e}"))
}
