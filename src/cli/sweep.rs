//! `wormsim sweep` on this machine or as a Slurm array. Locally the plan's unfinished
//! variants run as child `wormsim run`s ([`super::runs`]), `--jobs` at once: a variant
//! that finished is skipped, a stopped one resumed, one with output but no checkpoint
//! started afresh; SIGINT and SIGTERM stop the runs with their checkpoints and the sweep
//! exits 130 or 143.

use super::runs::{Ended, Scene, Schedule, run_all};
use super::{BAD_INPUT, RUN_FAILED};
use wormsim::slurm::{self, ArrayCommand, SlurmOptions, Task};
use wormsim::sweep::{Plan, State, SweepOptions, Variant};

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
            line: None,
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
    let submitted = slurm::prepare(
        options,
        &ArrayCommand::Run,
        &root,
        &name,
        &plan.scene_text,
        &tasks,
    );
    report_submission(submitted, &tasks, "")
}

/// Print what `slurm::prepare` wrote (each task, prefixed by `what`, the script, the job
/// id) or its error; returns the exit code.
pub fn report_submission(
    submitted: Result<slurm::Submission, String>,
    tasks: &[Task],
    what: &str,
) -> u8 {
    match submitted {
        Ok(submission) => {
            for (i, task) in tasks.iter().enumerate() {
                println!("array task {i}: {what}{}", task.label);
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

/// The plan's variants in order, each once.
struct Fixed<'a> {
    plan: &'a Plan,
    /// Indices still to start, the next last.
    queue: Vec<usize>,
}

impl Schedule for Fixed<'_> {
    fn next(&mut self) -> Option<(usize, Variant)> {
        let index = self.queue.pop()?;
        Some((index, self.plan.variants[index].clone()))
    }

    fn ended(&mut self, _index: usize, _finished: bool) {}

    fn say(&self, index: usize, what: &str) {
        let _ = wormsim::print::stdout_line(&format!(
            "[{}/{}] {}: {what}",
            index + 1,
            self.plan.variants.len(),
            self.plan.variants[index].label
        ));
    }
}

/// Run the plan's unfinished variants, `jobs` at once.
fn execute(plan: &Plan) -> u8 {
    let mut schedule = Fixed {
        plan,
        queue: Vec::new(),
    };
    for (index, variant) in plan.variants.iter().enumerate() {
        match variant.state {
            State::Finished => schedule.say(index, "skipped (finished)"),
            _ => schedule.queue.push(index),
        }
    }
    schedule.queue.reverse();
    let scene = Scene {
        path: &plan.scene,
        jobs: plan.jobs,
        threads: plan.threads,
    };
    match run_all(&scene, &mut schedule) {
        Ended::Stopped(signal) => {
            wormsim::note!(
                "stopped by {}: start the same sweep again to resume the unfinished variants",
                signal.name()
            );
            signal.exit_code()
        }
        Ended::Done { failed } if failed > 0 => {
            wormsim::note!("{failed} of {} variants failed", plan.variants.len());
            RUN_FAILED
        }
        Ended::Done { .. } => 0,
    }
}
