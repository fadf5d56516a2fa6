//! `wormsim boundary` on this machine, or as a Slurm array of its pending lines (each task
//! `wormsim boundary --line K` on a node): the lines' probes run as child `wormsim run`s
//! ([`super::runs`]), `--jobs` at once across the lines (each line's next probe waits for
//! its last), and each finished probe's gait is read back from its directory by the
//! analysis of `wormsim analyze` (its classifier over the second half of the run). A
//! probe that finished before is not run again. The table goes to the root as the lines
//! finish, and is printed at the end.

use super::runs::{Ended, Scene, Schedule, run_all};
use super::{BAD_INPUT, RUN_FAILED};
use std::collections::BTreeMap;
use wormsim::analysis::metrics::analyze_run;
use wormsim::boundary::{self, BoundaryOptions, BoundaryPlan, Outcome};
use wormsim::slurm::{self, ArrayCommand, SlurmOptions, Task};
use wormsim::sweep::{State, Variant};

/// Run the bisections; returns the exit code: 0 every line bracketed or without a
/// change, 1 a line failed, 2 bad input, 130/143 stopped by a signal.
pub fn boundary(options: &BoundaryOptions) -> u8 {
    let plan = match boundary::plan(options) {
        Ok(plan) => plan,
        Err(message) => {
            wormsim::note!("error: {message}");
            return BAD_INPUT;
        }
    };
    let mut schedule = Lines {
        plan,
        only: options.line,
        probes: Vec::new(),
        running: BTreeMap::new(),
    };
    schedule.classify_finished();
    if let Some(slurm) = &options.slurm {
        return submit_array(&schedule.plan, options, slurm);
    }
    let (path, jobs, threads) = (
        schedule.plan.scene.path.clone(),
        schedule.plan.jobs,
        schedule.plan.threads,
    );
    let scene = Scene {
        path: &path,
        jobs,
        threads,
    };
    let ended = run_all(&scene, &mut schedule);
    let plan = &schedule.plan;
    let written = boundary::write_table(plan);
    let _ = wormsim::print::stdout_line(&boundary::format_table(plan));
    match &written {
        Ok(path) => {
            let _ = wormsim::print::stdout_line(&format!("table: {}", path.display()));
        }
        Err(e) => wormsim::note!("error: {e}"),
    }
    match ended {
        Ended::Stopped(signal) => {
            wormsim::note!(
                "stopped by {}: start the same command again to continue the bisections",
                signal.name()
            );
            signal.exit_code()
        }
        Ended::Done { .. } => {
            let failed = plan
                .lines
                .iter()
                .filter(|l| matches!(l.bisection.outcome(), Outcome::Failed(_)))
                .count();
            if failed > 0 || written.is_err() {
                wormsim::note!("{failed} of {} lines failed", plan.lines.len());
                RUN_FAILED
            } else {
                0
            }
        }
    }
}

/// Write the Slurm job array of the lines still pending (and submit it if asked).
fn submit_array(plan: &BoundaryPlan, options: &BoundaryOptions, slurm: &SlurmOptions) -> u8 {
    let root = match std::path::absolute(&plan.root) {
        Ok(root) => root,
        Err(e) => {
            wormsim::note!("error: {}: {e}", plan.root.display());
            return BAD_INPUT;
        }
    };
    let tasks: Vec<Task> = plan
        .lines
        .iter()
        .enumerate()
        .filter(|(_, l)| l.bisection.outcome() == Outcome::Pending)
        .map(|(k, l)| Task {
            label: l.label(),
            directory: root.clone(),
            // The command's own --set lists, so that the task's lines are these.
            arguments: options.set.clone(),
            line: Some(k),
        })
        .collect();
    if tasks.is_empty() {
        println!("every line is done: nothing to submit");
        return 0;
    }
    let name = plan
        .scene
        .path
        .file_name()
        .map_or("scene.ron".into(), |n| n.to_string_lossy().to_string());
    let command = ArrayCommand::Boundary {
        along: options.along.clone(),
        tolerance: options.tolerance,
    };
    let submitted = slurm::prepare(slurm, &command, &root, &name, &plan.scene.text, &tasks);
    super::sweep::report_submission(submitted, &tasks, "line ")
}

/// The lines' bisections as a schedule of probes.
struct Lines {
    plan: BoundaryPlan,
    /// The one line whose probes run (`--line`), else every line's.
    only: Option<usize>,
    /// Every probe started: (line, value, variant).
    probes: Vec<(usize, f64, Variant)>,
    /// Values in flight per line.
    running: BTreeMap<usize, Vec<f64>>,
}

impl Lines {
    /// Record what the finished probe `(line, value)` at `variant` shows, or the line's
    /// failure.
    fn record(&mut self, line: usize, value: f64, variant: &Variant) {
        let bisection = &mut self.plan.lines[line].bisection;
        let analysed = analyze_run(&variant.directory, None).map_err(|e| e.to_string());
        match analysed.map(|m| m.gait.map(|g| g.gait.name())) {
            Ok(Some(gait)) => bisection.record(value, gait),
            Ok(None) => {
                bisection.failed = Some(format!(
                    "{}: no gait (the classifier needs a square pillar lattice)",
                    variant.label
                ))
            }
            Err(e) => bisection.failed = Some(format!("{}: {e}", variant.label)),
        }
    }

    /// Follow every line through the probes that finished before (a rerun replays the
    /// bisection), up to its first probe still to run.
    fn classify_finished(&mut self) {
        for line in 0..self.plan.lines.len() {
            loop {
                let finished: Vec<(f64, Variant)> = self.plan.lines[line]
                    .bisection
                    .wanted()
                    .into_iter()
                    .filter_map(|v| match self.plan.probe(line, v) {
                        Ok(variant) if variant.state == State::Finished => Some((v, variant)),
                        _ => None,
                    })
                    .collect();
                if finished.is_empty() {
                    break;
                }
                for (value, variant) in finished {
                    self.say_of(&variant, "finished before");
                    self.record(line, value, &variant);
                }
            }
            let _ = boundary::write_table(&self.plan);
        }
    }

    fn say_of(&self, variant: &Variant, what: &str) {
        let _ = wormsim::print::stdout_line(&format!("{}: {what}", variant.label));
    }
}

impl Schedule for Lines {
    fn next(&mut self) -> Option<(usize, Variant)> {
        for line in 0..self.plan.lines.len() {
            if self.only.is_some_and(|only| only != line) {
                continue;
            }
            let in_flight = self.running.get(&line).cloned().unwrap_or_default();
            // A midpoint waits for the probes in flight; the two ends run side by side.
            let wanted = self.plan.lines[line].bisection.wanted();
            if wanted.len() == 1 && !in_flight.is_empty() {
                continue;
            }
            let Some(value) = wanted.into_iter().find(|v| !in_flight.contains(v)) else {
                continue;
            };
            match self.plan.probe(line, value) {
                Ok(variant) if variant.state == State::Finished => {
                    self.record(line, value, &variant);
                    return self.next();
                }
                Ok(variant) => {
                    self.running.entry(line).or_default().push(value);
                    self.probes.push((line, value, variant.clone()));
                    return Some((self.probes.len() - 1, variant));
                }
                Err(e) => self.plan.lines[line].bisection.failed = Some(e),
            }
        }
        None
    }

    fn ended(&mut self, index: usize, finished: bool) {
        let (line, value, variant) = self.probes[index].clone();
        if let Some(values) = self.running.get_mut(&line) {
            values.retain(|v| *v != value);
        }
        if finished {
            self.record(line, value, &variant);
        } else {
            self.plan.lines[line].bisection.failed =
                Some(format!("{}: the run did not finish", variant.label));
        }
        let _ = boundary::write_table(&self.plan);
    }

    fn say(&self, index: usize, what: &str) {
        self.say_of(&self.probes[index].2, what);
    }
}
