//! A whole run: prepare the output directory, step the simulation to the scene's end,
//! close the output (also when a step fails, so what was computed stays readable) and
//! summarise: mean swimming speed over the last period as V/(f L), the worst constraint
//! residual, iterations and mobility solves per step.

use crate::Vec3;
use crate::engine::{Simulation, StepError};
use crate::output::OutputError;
use crate::scene::ResolvedScene;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use thiserror::Error;

/// Why a run stopped early or could not start.
#[derive(Debug, Error)]
pub enum RunError {
    /// The output directory already holds a run.
    #[error(
        "{0}: the output directory already holds a run; pass --overwrite to replace it \
         (or choose another with --out)"
    )]
    OutputExists(PathBuf),
    /// Writing the output failed.
    #[error("output: {0}")]
    Output(#[from] OutputError),
    /// A step failed.
    #[error("{0}")]
    Step(#[from] StepError),
}

impl RunError {
    /// Whether the error is the user's input (exit code 2) rather than a failed run (1).
    pub fn is_bad_input(&self) -> bool {
        matches!(self, RunError::OutputExists(_))
    }
}

/// What a finished run measured.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// Steps taken.
    pub steps: u64,
    /// Simulated time reached.
    pub time: f64,
    /// V/(f L) of each worm over the last period (over the whole run if shorter), where
    /// V is the centre-of-mass displacement over that window divided by its duration;
    /// `None` for worms without a beat.
    pub speeds_over_fl: Vec<Option<f64>>,
    /// The largest max_j |g_j| / dL of any accepted step.
    pub max_residual_over_dl: f64,
    /// Mean Broyden iterations per step.
    pub mean_iterations: f64,
    /// Mean mobility solves per step.
    pub mean_mobility_solves: f64,
    /// Steps that did not converge at the full dt and were retried in substeps.
    pub retried_steps: u64,
    /// Wall time of the stepping.
    pub wall: Duration,
}

/// The tables a run writes; an existing run directory is recognised by them.
const TABLES: [&str; 4] = ["beads", "worms", "steps", "pillars"];

/// Make `directory` ready for a new run: refuse if it holds one, unless `overwrite`.
pub fn prepare_output(directory: &Path, overwrite: bool) -> Result<(), RunError> {
    let existing: Vec<PathBuf> = TABLES
        .iter()
        .map(|t| directory.join(t))
        .filter(|p| p.exists())
        .collect();
    if existing.is_empty() {
        return Ok(());
    }
    if !overwrite {
        return Err(RunError::OutputExists(directory.to_path_buf()));
    }
    for path in existing {
        std::fs::remove_dir_all(&path).map_err(|source| {
            RunError::Output(OutputError::Io {
                path: path.display().to_string(),
                source,
            })
        })?;
    }
    Ok(())
}

fn centres_of_mass(simulation: &Simulation) -> Vec<Vec3> {
    simulation
        .worm_positions()
        .iter()
        .map(|ys| ys.iter().sum::<Vec3>() / ys.len() as f64)
        .collect()
}

/// Step `simulation` to the end of `scene`, calling `on_step` after every step, and
/// close its output whatever happens.
pub fn run_to_end(
    scene: &ResolvedScene,
    simulation: &mut Simulation,
    mut on_step: impl FnMut(&Simulation),
) -> Result<RunSummary, RunError> {
    let start = Instant::now();
    let window_steps = scene
        .period
        .map(|p| ((p / scene.dt).round() as u64).clamp(1, scene.steps))
        .unwrap_or(scene.steps);
    let window_start_step = scene.steps - window_steps;
    let mut window_start = centres_of_mass(simulation);
    let (mut iterations, mut solves, mut worst) = (0usize, 0usize, 0.0f64);
    let mut retried_steps = 0;
    let mut taken = 0u64;
    let outcome = loop {
        if simulation.clock().step >= scene.steps {
            break Ok(());
        }
        if let Err(e) = simulation.step() {
            break Err(e);
        }
        taken += 1;
        let diagnostics = simulation.diagnostics();
        iterations += diagnostics.iterations;
        solves += diagnostics.mobility_solves;
        worst = worst.max(diagnostics.max_residual_over_dl);
        retried_steps += u64::from(diagnostics.substeps > 1);
        if simulation.clock().step == window_start_step {
            window_start = centres_of_mass(simulation);
        }
        on_step(simulation);
    };
    let closed = simulation.close_output();
    outcome?;
    closed?;
    let end = centres_of_mass(simulation);
    let window_time = window_steps as f64 * scene.dt;
    let speeds_over_fl = scene
        .worms
        .iter()
        .zip(end.iter().zip(&window_start))
        .map(|(worm, (a, b))| {
            worm.gait
                .frequency()
                .map(|f| (a - b).norm() / window_time / (f * worm.length))
        })
        .collect();
    let steps = taken.max(1) as f64;
    Ok(RunSummary {
        steps: taken,
        time: simulation.clock().time,
        speeds_over_fl,
        max_residual_over_dl: worst,
        mean_iterations: iterations as f64 / steps,
        mean_mobility_solves: solves as f64 / steps,
        retried_steps,
        wall: start.elapsed(),
    })
}
