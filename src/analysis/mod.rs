//! `wormsim analyze`: per-run swimming metrics read back from a run's Parquet output.
//! A run directory (one holding `worms/`) or a sweep root with runs below it in
//! hive-style `field=value/` partitions is found by [`runs`], each run's tables and
//! settings are read by [`tables`] and [`settings`], the pillar lattice is inferred by
//! [`lattice`], the metrics of MODEL.md section 5 (speed V/(f L), heading, locking on
//! V = sqrt(2) q f, efficiency E = eta L V^2 / D) are computed by [`metrics`], and
//! [`report`] prints them and writes `analysis.parquet`. [`completeness`] refuses a run
//! with gaps in its frames or steps (unless allowed, then it warns and counts them in
//! the table) and notes a run that did not reach its end.

pub mod completeness;
pub mod data;
pub mod gait;
pub mod lattice;
pub mod metrics;
pub mod report;
pub mod runs;
pub mod settings;
pub mod tables;

use std::path::{Path, PathBuf};
use thiserror::Error;

/// A problem with the input of `analyze` or `render`, naming the path it is about.
#[derive(Debug, Error)]
#[error("{}: {message}", path.display())]
pub struct AnalysisError {
    /// The file or directory at fault.
    pub path: PathBuf,
    /// What is wrong with it.
    pub message: String,
}

impl AnalysisError {
    /// An error about `path`.
    pub fn new(path: &Path, message: impl Into<String>) -> Self {
        Self {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }
}

/// The reference speed V0 that V/V0 divides by.
#[derive(Debug, Clone)]
pub enum FreeSpeed {
    /// V0/(f L) as given.
    Given(f64),
    /// The speed of another run (a free swimmer), analysed the same way.
    Run(PathBuf),
}

/// What `analyze` prints: the table, and notes about runs that are unfinished or have
/// gaps (for standard error).
#[derive(Debug, Clone)]
pub struct Printed {
    /// The table.
    pub text: String,
    /// One line per note or warning.
    pub notes: Vec<String>,
}

/// Analyse `out`, write `out/analysis.parquet` and return what to print.
pub fn analyze_and_write(out: &Path, options: &AnalyzeOptions) -> Result<Printed, AnalysisError> {
    let rows = analyze(out, options)?;
    report::write_parquet(&rows, out)?;
    Ok(Printed {
        text: report::format_table(&rows, out)?,
        notes: runs::failed_run_notes(out)
            .into_iter()
            .chain(rows.iter().flat_map(report::Row::notes))
            .collect(),
    })
}

/// Options of `wormsim analyze`.
#[derive(Debug, Clone, Default)]
pub struct AnalyzeOptions {
    /// The free-swimming speed, if known.
    pub free_speed: Option<FreeSpeed>,
    /// Whole periods at the end of each run to average over (default: the second half).
    pub periods: Option<u32>,
    /// Analyse runs with missing frames or steps (with a warning) instead of refusing.
    pub allow_gaps: bool,
}

/// The completeness of the run in `dir`, refusing gaps unless `allow_gaps`.
pub fn checked_completeness(
    dir: &Path,
    allow_gaps: bool,
) -> Result<completeness::Completeness, AnalysisError> {
    let whole = completeness::of_run(dir)?;
    if whole.has_gaps() && !allow_gaps {
        return Err(AnalysisError::new(
            dir,
            format!(
                "the output is incomplete: {}; its numbers would not be the run's (pass \
                 --allow-gaps to analyse it anyway)",
                whole.gaps()
            ),
        ));
    }
    Ok(whole)
}

/// Analyse every run under `out`, returning the rows sorted by their swept fields.
pub fn analyze(out: &Path, options: &AnalyzeOptions) -> Result<Vec<report::Row>, AnalysisError> {
    let free_speed_over_fl = match &options.free_speed {
        None => None,
        Some(FreeSpeed::Given(v0)) => Some(*v0),
        Some(FreeSpeed::Run(dir)) => {
            let run = runs::RunDir::single(dir)?;
            checked_completeness(&run.path, options.allow_gaps)?;
            Some(metrics::analyze_run(&run.path, options.periods)?.speed_over_fl)
        }
    };
    let mut rows = runs::find_runs(out)?
        .into_iter()
        .map(|run| {
            let whole = checked_completeness(&run.path, options.allow_gaps)?;
            let metrics = metrics::analyze_run(&run.path, options.periods)?;
            Ok(report::Row::new(
                out,
                run,
                metrics,
                whole,
                free_speed_over_fl,
            ))
        })
        .collect::<Result<Vec<_>, AnalysisError>>()?;
    rows.sort_by(|a, b| runs::compare_fields(&a.fields, &b.fields));
    Ok(rows)
}
