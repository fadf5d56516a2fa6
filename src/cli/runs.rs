//! Variants of a scene run as child `wormsim run`s ([`ChildRun`]), `jobs` at once, from a
//! [`Schedule`] that may add variants as runs end (the sweep's fixed list, the boundary
//! finder's bisection). Each run has `threads` workers and its output in [`LOG_FILE`] in
//! its directory; a stopped variant is resumed (`--resume`), one with output but no
//! checkpoint started afresh (`--overwrite`). When a run exits, its line is read back
//! from its directory: a finished run's speeds from its checkpoint
//! ([`run::finished_summary`]), a failed run's error from what the directory records
//! ([`status::run_status`]). SIGINT and SIGTERM are passed on to the runs (which
//! checkpoint and stop) and the schedule ends once they have; a second signal ends the
//! process at once. A parent that dies without passing a signal on (SIGKILL) still stops
//! its runs (each child's `PR_SET_PDEATHSIG`), and a run holds its directory's lock while
//! it writes, so a rerun never adds a second writer.

use super::child_run::{ChildRun, Exit};
use std::ffi::OsString;
use std::path::Path;
use std::time::Duration;
use wormsim::run;
use wormsim::signals::{Signal, Stop};
use wormsim::status::{self, RunStatus};
use wormsim::sweep::{LOG_FILE, State, Variant};

/// What the runs are of, and how many at once.
pub struct Scene<'a> {
    /// The scene file.
    pub path: &'a Path,
    /// Runs at once.
    pub jobs: usize,
    /// Worker threads of each run.
    pub threads: usize,
}

/// Where the variants to run come from.
pub trait Schedule {
    /// The next variant to start now (an index the schedule knows it by), if any.
    fn next(&mut self) -> Option<(usize, Variant)>;
    /// The run of variant `index` ended, `finished` or not (failed, or stopped).
    fn ended(&mut self, index: usize, finished: bool);
    /// Print a progress line about variant `index`.
    fn say(&self, index: usize, what: &str);
}

/// How [`run_all`] ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ended {
    /// Nothing was left to start or running; `failed` runs did not finish.
    Done {
        /// Runs that failed (or could not start).
        failed: usize,
    },
    /// A signal stopped the runs (each with its checkpoint).
    Stopped(Signal),
}

/// Run what `schedule` gives, `scene.jobs` at once, until it gives nothing more and no
/// run is left.
pub fn run_all(scene: &Scene<'_>, schedule: &mut dyn Schedule) -> Ended {
    let stop = Stop::on_signals().unwrap_or_else(|e| {
        wormsim::note!(
            "warning: cannot handle SIGINT/SIGTERM ({e}); a signal will not reach the runs"
        );
        Stop::never()
    });
    let (mut running, mut failed, mut stopped) = (Vec::<(usize, ChildRun)>::new(), 0, None);
    loop {
        if stopped.is_none()
            && let Some(signal) = stop.requested()
        {
            stopped = Some(signal);
            running.iter().for_each(|(_, run)| run.forward(signal));
        }
        // Whether the schedule had nothing more to give, and whether a run ended since
        // (which may give it more).
        let (mut exhausted, mut ended) = (false, false);
        while stopped.is_none() && running.len() < scene.jobs {
            let Some((index, variant)) = schedule.next() else {
                exhausted = true;
                break;
            };
            match spawn(scene, &variant) {
                Ok(run) => {
                    let verb = match variant.state {
                        State::Unfinished => "resumed",
                        _ => "started",
                    };
                    schedule.say(index, verb);
                    running.push((index, run));
                }
                Err(e) => {
                    failed += 1;
                    schedule.say(index, &format!("failed: {e}"));
                    schedule.ended(index, false);
                    ended = true;
                }
            }
        }
        let mut k = 0;
        while k < running.len() {
            match running[k].1.exited() {
                None => k += 1,
                Some(exit) => {
                    let (index, run) = running.swap_remove(k);
                    let (line, ok) = outcome(&run, exit);
                    failed += usize::from(!ok && stopped.is_none());
                    schedule.say(index, &line);
                    if stopped.is_none() {
                        schedule.ended(index, ok);
                        ended = true;
                    }
                }
            }
        }
        if running.is_empty() {
            if let Some(signal) = stopped {
                return Ended::Stopped(signal);
            }
            if exhausted && !ended {
                return Ended::Done { failed };
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The `wormsim` arguments of `variant`'s run.
fn run_arguments(scene: &Scene<'_>, variant: &Variant) -> Vec<OsString> {
    let mut arguments: Vec<OsString> = vec!["run".into(), scene.path.into()];
    for argument in &variant.arguments {
        arguments.extend(["--set".into(), argument.into()]);
    }
    arguments.extend([
        "--out".into(),
        variant.directory.clone().into(),
        "--threads".into(),
        scene.threads.to_string().into(),
    ]);
    match variant.state {
        State::Unfinished => arguments.push("--resume".into()),
        State::Uncheckpointed => arguments.push("--overwrite".into()),
        State::Fresh | State::Finished => {}
    }
    arguments
}

/// Start `variant`'s run, its output appended to its log.
fn spawn(scene: &Scene<'_>, variant: &Variant) -> Result<ChildRun, String> {
    let directory = &variant.directory;
    ChildRun::spawn(
        &run_arguments(scene, variant),
        directory,
        &directory.join(LOG_FILE),
    )
}

/// The line for a run that ended with `exit`, read back from its directory, and whether
/// it finished.
fn outcome(running: &ChildRun, exit: Exit) -> (String, bool) {
    let seconds = running.started.elapsed().as_secs_f64();
    let log = running.log.display();
    match exit {
        Exit::Finished => match run::finished_summary(&running.directory) {
            Ok(summary) => {
                let speeds: Vec<String> = summary
                    .speeds_over_fl
                    .iter()
                    .flatten()
                    .map(|v| format!("{v:.5}"))
                    .collect();
                let speeds = if speeds.is_empty() {
                    String::new()
                } else {
                    format!(", V/(fL) = {}", speeds.join(", "))
                };
                (format!("done{speeds} ({seconds:.1} s)"), true)
            }
            Err(e) => (
                format!("failed: the run exited 0 but {e}; log: {log}"),
                false,
            ),
        },
        Exit::Stopped => ("stopped (resumed by the next start)".into(), false),
        Exit::Failed(code) => {
            let how = code.map_or("killed by a signal".into(), |c| format!("exit {c}"));
            let reason = match status::run_status(&running.directory) {
                RunStatus::Failed { error } => error,
                other => format!("no error recorded in its directory, which shows: {other}"),
            };
            (format!("failed ({how}): {reason}; log: {log}"), false)
        }
    }
}
