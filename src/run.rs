//! A whole run in its directory. [`start`] refuses a directory that holds a run unless
//! told to overwrite or resume it, and checks before the first step that the directory
//! takes writes and that the scene fits in memory; [`resume`] continues a run from its
//! checkpoint. [`run_to_end`] steps to the scene's end, writes a checkpoint whenever the
//! output has just closed its parts, stops cleanly when a signal asks, closes the output
//! whatever happens (so what was computed stays readable) and summarises: mean swimming
//! speed over the last period as V/(f L), the worst constraint residual, iterations and
//! mobility solves per step. The summary is computed from the final checkpoint, so that
//! [`finished_summary`] reads the same one back from a run's directory alone.

use crate::Vec3;
use crate::checkpoint::{self, Checkpoint, CheckpointError};
use crate::engine::{BuildError, Simulation, StepError};
use crate::memory::{self, MemoryError};
use crate::output::{self, OutputError, TABLES};
use crate::resources::StepDiagnostics;
use crate::run_lock::{self, LockError, RunLock};
use crate::scene::{ResolvedScene, SceneError};
use crate::signals::{Signal, Stop};
use crate::snapshot::SnapshotMismatch;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use thiserror::Error;

/// Why a run stopped early or could not start.
#[derive(Debug, Error)]
pub enum RunError {
    /// The output directory already holds a run.
    #[error(
        "{0}: the output directory already holds a run; pass --resume to continue it or \
         --overwrite to replace it (or choose another with --out)"
    )]
    OutputExists(PathBuf),
    /// The output location does not take writes (permissions, read-only, full disk).
    #[error("{path}: the output location is not writable: {source}")]
    Unwritable {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The scene would not fit in the memory available.
    #[error("{0}")]
    Memory(#[from] MemoryError),
    /// The simulation could not be built.
    #[error("{0}")]
    Build(#[from] BuildError),
    /// There is no checkpoint to resume from.
    #[error(
        "{0}: no {file} here, so nothing to resume (a run killed before its first part \
         closed leaves none: start it again with `wormsim run SCENE --out DIR --overwrite`)",
        file = checkpoint::FILE_NAME
    )]
    NoCheckpoint(PathBuf),
    /// The checkpoint could not be read or is not for this engine.
    #[error("{0}")]
    CheckpointRead(CheckpointError),
    /// The scene stored in the checkpoint no longer resolves.
    #[error("the scene stored in the checkpoint: {0}")]
    CheckpointScene(SceneError),
    /// The run's parts do not match what its checkpoint counts.
    #[error(
        "{}: the run's files do not match its checkpoint, so it cannot be continued \
         safely; nothing was changed:\n  {}\nrestore those files, or start the run again \
         with `wormsim run SCENE --out {} --overwrite`",
        directory.display(),
        problems.join("\n  "),
        directory.display()
    )]
    Inconsistent {
        directory: PathBuf,
        problems: Vec<String>,
    },
    /// The checkpoint's state does not fit its own scene.
    #[error("the checkpoint does not fit its scene: {0}")]
    Snapshot(#[from] SnapshotMismatch),
    /// Writing a checkpoint failed.
    #[error("checkpoint: {0}")]
    CheckpointWrite(CheckpointError),
    /// Writing the output failed.
    #[error("output: {0}")]
    Output(#[from] OutputError),
    /// A step failed.
    #[error("{0}")]
    Step(#[from] StepError),
    /// Another process writes the directory, or it cannot be locked.
    #[error("{0}")]
    Locked(#[from] LockError),
}

impl RunError {
    /// Whether the error is the user's input or environment, found before the first step
    /// (exit code 2), rather than a failed run (1).
    pub fn is_bad_input(&self) -> bool {
        !matches!(
            self,
            RunError::CheckpointWrite(_) | RunError::Output(_) | RunError::Step(_)
        )
    }
}

/// What to do with an output directory that already holds a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Existing {
    /// Refuse to start ([`RunError::OutputExists`]).
    Refuse,
    /// Delete its tables and checkpoint and start afresh.
    Overwrite,
    /// Continue it from its checkpoint (as [`resume`]).
    Resume,
}

/// The running totals of a run, carried through checkpoints so that a resumed run's
/// summary is the uninterrupted run's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunTotals {
    /// Broyden iterations over all accepted steps.
    pub iterations: u64,
    /// Mobility solves over all accepted steps.
    pub mobility_solves: u64,
    /// The largest max_j |g_j| / dL of any accepted step.
    pub max_residual_over_dl: f64,
    /// Steps retried in substeps.
    #[serde(default)]
    pub retried_steps: u64,
    /// Each worm's centre of mass at the start of the speed window (the last period).
    pub window_start: Vec<[f64; 3]>,
    /// Wall time of the stepping (output and checkpoints included), in seconds.
    pub wall_seconds: f64,
}

impl RunTotals {
    fn new(simulation: &Simulation) -> Self {
        Self {
            iterations: 0,
            mobility_solves: 0,
            max_residual_over_dl: 0.0,
            retried_steps: 0,
            window_start: plain_centres_of_mass(simulation),
            wall_seconds: 0.0,
        }
    }

    fn add(&mut self, step: &StepDiagnostics) {
        self.iterations += step.iterations as u64;
        self.mobility_solves += step.mobility_solves as u64;
        self.max_residual_over_dl = self.max_residual_over_dl.max(step.max_residual_over_dl);
        self.retried_steps += u64::from(step.substeps > 1);
    }
}

/// How a resumed run picked up.
#[derive(Debug, Clone, PartialEq)]
pub struct Resumed {
    /// The step of the checkpoint.
    pub step: u64,
    /// Files written after the checkpoint and removed (unfinished or uncovered parts).
    pub discarded: Vec<PathBuf>,
    /// Whether the scene file given to `run --resume` differs from the stored scene
    /// (which is the one used).
    pub scene_file_differs: bool,
}

/// A run ready to step.
pub struct Run {
    /// Its scene.
    pub scene: ResolvedScene,
    /// Its simulation, output attached.
    pub simulation: Simulation,
    /// The run directory (output tables and checkpoint).
    pub directory: PathBuf,
    /// Totals so far.
    pub totals: RunTotals,
    /// Set when the run continues from a checkpoint.
    pub resumed: Option<Resumed>,
    /// This process's lock on the directory, held for the run's lifetime.
    _lock: RunLock,
}

/// What [`start`] or [`resume`] found.
pub enum Start {
    /// A run to step.
    Ready(Box<Run>),
    /// The directory holds a run that already reached its end.
    Finished(Box<Checkpoint>),
}

/// What a finished run measured.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// Steps taken (over every part of a resumed run).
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

/// What precedes a worm's speed in [`RunSummary::speed_lines`].
const SPEED_LABEL: &str = ": V/(f L) over the last period = ";

impl RunSummary {
    /// One line per beating worm, as `wormsim run` prints them:
    /// `worm 0: V/(f L) over the last period = 0.06877`.
    pub fn speed_lines(&self) -> Vec<String> {
        self.speeds_over_fl
            .iter()
            .enumerate()
            .filter_map(|(i, v)| v.map(|v| format!("worm {i}{SPEED_LABEL}{v:.5}")))
            .collect()
    }
}

/// The summary of the finished run in `directory`, from its checkpoint alone (the
/// numbers its `wormsim run` printed); the error says why there is none.
pub fn finished_summary(directory: &Path) -> Result<RunSummary, String> {
    let path = checkpoint::path(directory);
    let saved = checkpoint::read(directory)
        .map_err(|e| e.to_string())?
        .ok_or_else(|| format!("{}: no checkpoint", path.display()))?;
    if !saved.finished {
        return Err(format!(
            "{}: the run is not finished (step {})",
            path.display(),
            saved.snapshot.step
        ));
    }
    let scene = saved
        .scene()
        .map_err(|e| format!("{}: the stored scene: {e}", path.display()))?;
    let beads: usize = scene.worms.iter().map(|w| w.beads).sum();
    if saved.snapshot.positions.len() < beads {
        return Err(format!(
            "{}: holds {} positions for the {beads} beads of its scene",
            path.display(),
            saved.snapshot.positions.len()
        ));
    }
    Ok(summarise(&scene, &saved))
}

/// How [`run_to_end`] ended, when no step failed.
#[derive(Debug, Clone, PartialEq)]
pub enum RunOutcome {
    /// The scene's last step was taken.
    Finished(RunSummary),
    /// A signal stopped the run after a whole step; its checkpoint continues it.
    Stopped {
        /// The signal.
        signal: Signal,
        /// Steps taken.
        step: u64,
        /// Simulated time reached.
        time: f64,
    },
}

/// The file a failed run leaves in its directory: the error, one line. A later start or
/// resume removes it.
pub const FAILURE_FILE: &str = "wormsim.failed";

/// The error recorded by a run of `directory` that failed, if its last attempt did.
pub fn recorded_failure(directory: &Path) -> Option<String> {
    std::fs::read_to_string(directory.join(FAILURE_FILE))
        .ok()
        .map(|s| s.trim().to_string())
}

/// Create `directory` and take its lock, then forget an earlier attempt's failure.
fn lock(directory: &Path) -> Result<RunLock, RunError> {
    std::fs::create_dir_all(directory).map_err(|source| RunError::Unwritable {
        path: directory.to_path_buf(),
        source,
    })?;
    let lock = run_lock::acquire(directory)?;
    let failure = directory.join(FAILURE_FILE);
    match std::fs::remove_file(&failure) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(io_error(&failure)(e)),
        _ => Ok(lock),
    }
}

/// Bytes written (and removed again) to prove the output location takes writes.
const PROBE_BYTES: usize = 1 << 20;

/// Whether `directory` holds (part of) a run: a table directory or a checkpoint.
pub fn holds_run(directory: &Path) -> bool {
    TABLES.iter().any(|t| directory.join(t).exists()) || checkpoint::path(directory).exists()
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> RunError + '_ {
    move |source| {
        RunError::Output(OutputError::Io {
            path: path.display().to_string(),
            source,
        })
    }
}

/// Delete a run's tables and checkpoint from `directory`.
fn clear_run(directory: &Path) -> Result<(), RunError> {
    for path in TABLES
        .iter()
        .map(|t| directory.join(t))
        .filter(|p| p.exists())
    {
        std::fs::remove_dir_all(&path).map_err(io_error(&path))?;
    }
    checkpoint::remove(directory).map_err(RunError::CheckpointWrite)
}

fn write_probe(probe: &Path) -> std::io::Result<()> {
    let mut file = std::fs::File::create(probe)?;
    file.write_all(&vec![0u8; PROBE_BYTES])?;
    file.sync_all()
}

/// Create `directory` and write, sync and remove a probe file in it, so that an
/// unwritable or full location is reported before the first step.
fn probe_output(directory: &Path) -> Result<(), RunError> {
    let unwritable = |path: &Path| {
        let path = path.to_path_buf();
        move |source| RunError::Unwritable { path, source }
    };
    std::fs::create_dir_all(directory).map_err(unwritable(directory))?;
    let probe = directory.join(".wormsim-probe");
    let written = write_probe(&probe);
    if written.is_err() {
        // Best effort: a partial probe must not stay behind; the write error is reported.
        let _ = std::fs::remove_file(&probe);
    }
    written
        .and_then(|()| std::fs::remove_file(&probe))
        .map_err(unwritable(&probe))
}

/// The checks before any work: the output location takes writes, the scene fits in
/// memory (unless `force`).
fn preflight(directory: &Path, scene: &ResolvedScene, force: bool) -> Result<(), RunError> {
    probe_output(directory)?;
    memory::check_memory(scene, force)?;
    Ok(())
}

/// Set up a run of `scene` in `directory` on `threads` workers; `existing` says what to
/// do if the directory already holds a run, `force` skips the memory check.
pub fn start(
    scene: ResolvedScene,
    directory: &Path,
    existing: Existing,
    force: bool,
    threads: usize,
) -> Result<Start, RunError> {
    if holds_run(directory) && existing == Existing::Refuse {
        return Err(RunError::OutputExists(directory.to_path_buf()));
    }
    let lock = lock(directory)?;
    if holds_run(directory) {
        match existing {
            Existing::Refuse => return Err(RunError::OutputExists(directory.to_path_buf())),
            Existing::Resume => {
                return resume_locked(lock, directory, force, threads, Some(&scene));
            }
            Existing::Overwrite => clear_run(directory)?,
        }
    }
    preflight(directory, &scene, force)?;
    let mut simulation = Simulation::with_threads(&scene, threads)?;
    simulation.attach_output(directory, &scene)?;
    let totals = RunTotals::new(&simulation);
    Ok(Start::Ready(Box::new(Run {
        scene,
        simulation,
        directory: directory.to_path_buf(),
        totals,
        resumed: None,
        _lock: lock,
    })))
}

/// Continue the run in `directory` from its checkpoint: the checkpoint's checksum and
/// every part it counts are verified ([`output::verify`]) before anything is written,
/// the scene is resolved from the text stored there, files provably written after the
/// checkpoint are removed, the simulation is restored (on `threads` workers) and the
/// output continues with the next part of each table. `scene_file` is the scene a
/// `run --resume` named, only to note whether it differs from the stored one.
pub fn resume(
    directory: &Path,
    force: bool,
    threads: usize,
    scene_file: Option<&ResolvedScene>,
) -> Result<Start, RunError> {
    if !checkpoint::path(directory).exists() {
        return Err(RunError::NoCheckpoint(directory.to_path_buf()));
    }
    resume_locked(lock(directory)?, directory, force, threads, scene_file)
}

/// [`resume`] with the directory's lock already held.
fn resume_locked(
    lock: RunLock,
    directory: &Path,
    force: bool,
    threads: usize,
    scene_file: Option<&ResolvedScene>,
) -> Result<Start, RunError> {
    let saved = checkpoint::read(directory)
        .map_err(RunError::CheckpointRead)?
        .ok_or_else(|| RunError::NoCheckpoint(directory.to_path_buf()))?;
    let inconsistent = |problems| RunError::Inconsistent {
        directory: directory.to_path_buf(),
        problems,
    };
    let removable = output::verify::verify(
        directory,
        &saved.output,
        &saved.scene_text,
        saved.snapshot.step,
    )
    .map_err(inconsistent)?;
    if saved.finished {
        if !removable.is_empty() {
            return Err(inconsistent(
                removable
                    .iter()
                    .map(|p| format!("{}: not counted by a finished run", p.display()))
                    .collect(),
            ));
        }
        return Ok(Start::Finished(Box::new(saved)));
    }
    saved
        .check_compatible(&checkpoint::path(directory))
        .map_err(RunError::CheckpointRead)?;
    let scene = saved.scene().map_err(RunError::CheckpointScene)?;
    preflight(directory, &scene, force)?;
    let mut simulation = Simulation::with_threads(&scene, threads)?;
    simulation.restore(&saved.snapshot)?;
    for path in &removable {
        std::fs::remove_file(path).map_err(io_error(path))?;
    }
    simulation.attach_resumed_output(directory, &scene, &saved.output)?;
    let resumed = Resumed {
        step: saved.snapshot.step,
        discarded: removable,
        scene_file_differs: scene_file.is_some_and(|s| s.source_text != saved.scene_text),
    };
    Ok(Start::Ready(Box::new(Run {
        scene,
        simulation,
        directory: directory.to_path_buf(),
        totals: saved.totals,
        resumed: Some(resumed),
        _lock: lock,
    })))
}

fn centres_of_mass(simulation: &Simulation) -> Vec<Vec3> {
    simulation
        .worm_positions()
        .iter()
        .map(|ys| ys.iter().sum::<Vec3>() / ys.len() as f64)
        .collect()
}

fn plain_centres_of_mass(simulation: &Simulation) -> Vec<[f64; 3]> {
    centres_of_mass(simulation)
        .iter()
        .map(|c| [c.x, c.y, c.z])
        .collect()
}

/// Steps of the speed window: the last period, or the whole run if shorter.
fn window_steps(scene: &ResolvedScene) -> u64 {
    scene
        .period
        .map(|p| ((p / scene.dt).round() as u64).clamp(1, scene.steps))
        .unwrap_or(scene.steps)
}

/// Step `run` to the end of its scene, calling `on_step` after every step: a checkpoint
/// whenever the output has just closed its parts, a clean stop (parts closed, checkpoint
/// written) when `stop` asks, the output closed whatever happens and a final checkpoint
/// at the end. A run that fails leaves its error in [`FAILURE_FILE`].
pub fn run_to_end(
    run: &mut Run,
    stop: Stop,
    on_step: impl FnMut(&Simulation),
) -> Result<RunOutcome, RunError> {
    let outcome = step_to_end(run, stop, on_step);
    if let Err(e) = &outcome {
        // Best effort: the run's own error is what the caller reports.
        let _ = std::fs::write(run.directory.join(FAILURE_FILE), format!("{e}\n"));
    }
    outcome
}

/// [`run_to_end`] without recording a failure.
fn step_to_end(
    run: &mut Run,
    stop: Stop,
    mut on_step: impl FnMut(&Simulation),
) -> Result<RunOutcome, RunError> {
    let Run {
        scene,
        simulation,
        directory,
        totals,
        ..
    } = run;
    let window_start_step = scene.steps - window_steps(scene);
    let (started, wall_before) = (Instant::now(), totals.wall_seconds);
    let save = |simulation: &Simulation, totals: &mut RunTotals, finished| {
        totals.wall_seconds = wall_before + started.elapsed().as_secs_f64();
        let saved = Checkpoint::capture(scene, simulation, totals, finished);
        checkpoint::write(directory, &saved)
            .map(|()| saved)
            .map_err(RunError::CheckpointWrite)
    };
    // A checkpoint needs parts closed at the end of a step, when every row up to that
    // step is written; one closed by the initial frame (frames_per_part = 1) is not.
    simulation.take_part_boundary();
    let stepped = loop {
        if simulation.clock().step >= scene.steps {
            break Ok(None);
        }
        if let Some(signal) = stop.requested() {
            break Ok(Some(signal));
        }
        if let Err(e) = simulation.step() {
            break Err(RunError::Step(e));
        }
        totals.add(simulation.diagnostics());
        if simulation.clock().step == window_start_step {
            totals.window_start = plain_centres_of_mass(simulation);
        }
        if simulation.take_part_boundary()
            && let Err(e) = save(simulation, totals, false)
        {
            break Err(e);
        }
        on_step(simulation);
    };
    let closed = simulation.close_output();
    let signal = stepped?;
    closed?;
    let saved = save(simulation, totals, signal.is_none())?;
    Ok(match signal {
        Some(signal) => RunOutcome::Stopped {
            signal,
            step: saved.snapshot.step,
            time: saved.snapshot.time,
        },
        None => RunOutcome::Finished(summarise(scene, &saved)),
    })
}

/// The summary of the run checkpoint `saved` of `scene` records: the speeds from each
/// worm's centre of mass at the end (the snapshot's positions, worms' beads first in
/// particle order) and at the window's start (its totals).
fn summarise(scene: &ResolvedScene, saved: &Checkpoint) -> RunSummary {
    let (snapshot, totals) = (&saved.snapshot, &saved.totals);
    let window_time = window_steps(scene) as f64 * scene.dt;
    let mut first_bead = 0;
    let speeds_over_fl = scene
        .worms
        .iter()
        .zip(&totals.window_start)
        .map(|(worm, start)| {
            let beads = &snapshot.positions[first_bead..first_bead + worm.beads];
            first_bead += worm.beads;
            let end = beads.iter().map(|&p| Vec3::from(p)).sum::<Vec3>() / worm.beads as f64;
            worm.gait
                .frequency()
                .map(|f| (end - Vec3::from(*start)).norm() / window_time / (f * worm.length))
        })
        .collect();
    let steps = snapshot.step.max(1) as f64;
    RunSummary {
        steps: snapshot.step,
        time: snapshot.time,
        speeds_over_fl,
        max_residual_over_dl: totals.max_residual_over_dl,
        mean_iterations: totals.iterations as f64 / steps,
        mean_mobility_solves: totals.mobility_solves as f64 / steps,
        retried_steps: totals.retried_steps,
        wall: Duration::from_secs_f64(totals.wall_seconds),
    }
}
