//! `wormsim sweep` on this machine or as a Slurm array. Locally the plan's unfinished
//! variants run as child `wormsim run`s ([`ChildRun`]), `--jobs` at once, each with
//! `--threads` workers and its output in [`LOG_FILE`] in its directory; a variant that
//! finished is skipped, a stopped one resumed (`--resume`), one with output but no
//! checkpoint started afresh (`--overwrite`). When a run exits, its line is read back
//! from its directory: a finished run's speeds from its checkpoint
//! ([`run::finished_summary`]), a failed run's error from what the directory records
//! ([`status::run_status`]). SIGINT and SIGTERM are passed on to the runs (which
//! checkpoint and stop) and the sweep exits 130 or 143 once they have; a second signal
//! ends the sweep at once. A sweep that dies without passing a signal on (SIGKILL) still
//! stops its runs (each child's `PR_SET_PDEATHSIG`), and a run holds its directory's
//! lock while it writes, so a rerun never adds a second writer.

use super::child_run::{ChildRun, Exit};
use super::{BAD_INPUT, RUN_FAILED};
use std::ffi::OsString;
use std::time::Duration;
use wormsim::run;
use wormsim::signals::Stop;
use wormsim::slurm::{self, SlurmOptions, Task};
use wormsim::status::{self, RunStatus};
use wormsim::sweep::{LOG_FILE, Plan, State, SweepOptions};

/// Run the sweep; returns the exit code: 0 every variant finished, 1 one failed, 2 bad
/// input, 130/143 stopped by a signal.
pub fn sweep(options: &SweepOptions) -> u8 {
    let plan = match wormsim::sweep::prepare(options) {
        Ok(plan) => plan,
        Err(message) => {
            wormsim::note!("error: {message}");
            return BAD_INPUT;
        }
    };
    match &options.slurm {
        Some(slurm) => submit_array(&plan, slurm),
        None => execute(&plan),
    }
}

/// Write the Slurm job array of the unfinished variants (and submit it if asked).
fn submit_array(plan: &Plan, options: &SlurmOptions) -> u8 {
    let mut tasks = Vec::new();
    for variant in &plan.variants {
        if variant.state == State::Finished {
            println!("{}: skipped (finished)", variant.label);
            continue;
        }
        let directory = match std::path::absolute(&variant.directory) {
            Ok(directory) => directory,
            Err(e) => {
                wormsim::note!("error: {}: {e}", variant.directory.display());
                return BAD_INPUT;
            }
        };
        tasks.push(Task {
            label: variant.label.clone(),
            directory,
            arguments: variant.arguments.clone(),
        });
    }
    if tasks.is_empty() {
        println!("every variant is finished: nothing to submit");
        return 0;
    }
    let root = std::path::absolute(&plan.root).unwrap_or_else(|_| plan.root.clone());
    let name = plan
        .scene
        .file_name()
        .map_or("scene.ron".into(), |n| n.to_string_lossy().to_string());
    match slurm::prepare(options, &root, &name, &plan.scene_text, &tasks) {
        Ok(submission) => {
            for (i, task) in tasks.iter().enumerate() {
                println!("array task {i}: {}", task.label);
            }
            println!("script: {}", submission.script.display());
            match submission.job_id {
                Some(id) => println!("submitted job {id} ({} tasks)", tasks.len()),
                None => println!("submit it with: sbatch {}", submission.script.display()),
            }
            0
        }
        Err(message) => {
            wormsim::note!("error: {message}");
            BAD_INPUT
        }
    }
}

/// The `wormsim` arguments of variant `index`'s run.
fn run_arguments(plan: &Plan, index: usize) -> Vec<OsString> {
    let variant = &plan.variants[index];
    let mut arguments: Vec<OsString> = vec!["run".into(), plan.scene.clone().into()];
    for argument in &variant.arguments {
        arguments.extend(["--set".into(), argument.into()]);
    }
    arguments.extend([
        "--out".into(),
        variant.directory.clone().into(),
        "--threads".into(),
        plan.threads.to_string().into(),
    ]);
    match variant.state {
        State::Unfinished => arguments.push("--resume".into()),
        State::Uncheckpointed => arguments.push("--overwrite".into()),
        State::Fresh | State::Finished => {}
    }
    arguments
}

/// Start the run of variant `index`, its output appended to its log.
fn spawn(plan: &Plan, index: usize) -> Result<ChildRun, String> {
    let directory = &plan.variants[index].directory;
    ChildRun::spawn(
        &run_arguments(plan, index),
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

/// Run the plan's unfinished variants, `jobs` at once.
fn execute(plan: &Plan) -> u8 {
    let total = plan.variants.len();
    // Progress lines that cannot be printed are dropped: the runs' logs keep the record.
    let say = |index: usize, what: &str| {
        let _ = wormsim::print::stdout_line(&format!(
            "[{}/{total}] {}: {what}",
            index + 1,
            plan.variants[index].label
        ));
    };
    let stop = Stop::on_signals().unwrap_or_else(|e| {
        wormsim::note!(
            "warning: cannot handle SIGINT/SIGTERM ({e}); a signal will not reach the runs"
        );
        Stop::never()
    });
    let mut queue = Vec::new();
    for (index, variant) in plan.variants.iter().enumerate() {
        match variant.state {
            State::Finished => say(index, "skipped (finished)"),
            _ => queue.push(index),
        }
    }
    queue.reverse();
    let (mut running, mut failed, mut stopped) = (Vec::<(usize, ChildRun)>::new(), 0, None);
    loop {
        if stopped.is_none()
            && let Some(signal) = stop.requested()
        {
            stopped = Some(signal);
            queue.clear();
            running.iter().for_each(|(_, run)| run.forward(signal));
        }
        while running.len() < plan.jobs
            && let Some(index) = queue.pop()
        {
            match spawn(plan, index) {
                Ok(run) => {
                    say(
                        index,
                        match plan.variants[index].state {
                            State::Unfinished => "resumed",
                            _ => "started",
                        },
                    );
                    running.push((index, run));
                }
                Err(e) => {
                    failed += 1;
                    say(index, &format!("failed: {e}"));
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
                    say(index, &line);
                }
            }
        }
        if running.is_empty() && queue.is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    if let Some(signal) = stopped {
        wormsim::note!(
            "stopped by {}: start the same sweep again to resume the unfinished variants",
            signal.name()
        );
        return signal.exit_code();
    }
    if failed > 0 {
        wormsim::note!("{failed} of {total} variants failed");
        return RUN_FAILED;
    }
    0
}
