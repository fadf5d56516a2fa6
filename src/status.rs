//! `wormsim status`: what each run of a sweep (or one run directory) is doing, read from
//! the directories alone, so that it answers on a cluster's login node while the runs go
//! on elsewhere. A run is *running* while a process holds its lock ([`crate::run_lock`]),
//! *failed* when its last attempt left [`crate::run::FAILURE_FILE`], *finished* or
//! *stopped* (resumable) as its checkpoint says, *interrupted* when it has output but no
//! checkpoint yet (a new start begins it afresh) and *not started* when its directory
//! holds nothing. A sweep root lists its variants in [`PLAN_FILE`], written by every
//! `wormsim sweep`, so that variants not yet started are listed too.

use crate::checkpoint;
use crate::run::{self, holds_run};
use crate::run_lock;
use std::fmt;
use std::path::{Path, PathBuf};

/// The file in a sweep root listing its variants' directories, one per line, relative
/// to the root (`field=value/field=value`).
pub const PLAN_FILE: &str = "wormsim-sweep.txt";

/// What a run directory shows.
#[derive(Debug, Clone, PartialEq)]
pub enum RunStatus {
    /// No output and no checkpoint.
    NotStarted,
    /// A live process holds the directory's lock.
    Running { holder: String },
    /// The checkpoint says the run reached its last step.
    Finished { step: u64, time: f64 },
    /// The checkpoint is of an unfinished run: a resume continues it.
    Stopped { step: u64, time: f64 },
    /// Output without a checkpoint: stopped before its first part closed.
    Interrupted,
    /// The last attempt failed with this error (or the checkpoint cannot be read).
    Failed { error: String },
}

impl RunStatus {
    /// One word for the state, as printed and tested.
    pub fn word(&self) -> &'static str {
        match self {
            Self::NotStarted => "not started",
            Self::Running { .. } => "running",
            Self::Finished { .. } => "finished",
            Self::Stopped { .. } => "stopped",
            Self::Interrupted => "interrupted",
            Self::Failed { .. } => "failed",
        }
    }
}

impl fmt::Display for RunStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let word = self.word();
        match self {
            Self::NotStarted => write!(f, "{word}"),
            Self::Running { holder } => write!(f, "{word} ({holder})"),
            Self::Finished { step, time } => write!(f, "{word} (step {step}, t = {time:.4})"),
            Self::Stopped { step, time } => {
                write!(f, "{word} at step {step}, t = {time:.4} (resumable)")
            }
            Self::Interrupted => write!(f, "{word} before its first checkpoint (restarts afresh)"),
            Self::Failed { error } => write!(f, "{word}: {error}"),
        }
    }
}

/// The status of the run directory `dir`.
pub fn run_status(dir: &Path) -> RunStatus {
    if let Some(holder) = run_lock::holder(dir) {
        return RunStatus::Running { holder };
    }
    if let Some(error) = run::recorded_failure(dir) {
        return RunStatus::Failed { error };
    }
    if !holds_run(dir) {
        return RunStatus::NotStarted;
    }
    match checkpoint::read(dir) {
        Ok(Some(saved)) if saved.finished => RunStatus::Finished {
            step: saved.snapshot.step,
            time: saved.snapshot.time,
        },
        Ok(Some(saved)) => RunStatus::Stopped {
            step: saved.snapshot.step,
            time: saved.snapshot.time,
        },
        Ok(None) => RunStatus::Interrupted,
        Err(e) => RunStatus::Failed {
            error: format!("unreadable checkpoint: {e}"),
        },
    }
}

/// Each run of `root` with its status: the variants of a sweep root's [`PLAN_FILE`], else
/// every directory at or below `root` that holds a run, labelled by its path below `root`.
pub fn statuses(root: &Path) -> Result<Vec<(String, RunStatus)>, String> {
    if !root.is_dir() {
        return Err(format!("{}: not a directory", root.display()));
    }
    let labels = match std::fs::read_to_string(root.join(PLAN_FILE)) {
        Ok(text) => text
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .map(String::from)
            .collect(),
        Err(_) => {
            let mut found = Vec::new();
            collect_runs(root, root, &mut found);
            found.sort();
            found
        }
    };
    if labels.is_empty() {
        return Err(format!(
            "{}: holds no run and no {PLAN_FILE} (not a run directory or a sweep root)",
            root.display()
        ));
    }
    Ok(labels
        .into_iter()
        .map(|label| {
            let dir = if label == "." {
                root.to_path_buf()
            } else {
                root.join(&label)
            };
            (label, run_status(&dir))
        })
        .collect())
}

/// The directories at or below `dir` that hold a run (or its lock), relative to `root`.
fn collect_runs(root: &Path, dir: &Path, found: &mut Vec<String>) {
    if holds_run(dir) || dir.join(run_lock::LOCK_FILE).exists() {
        let relative: PathBuf = dir.strip_prefix(root).unwrap_or(dir).to_path_buf();
        let label = relative.to_string_lossy().to_string();
        found.push(if label.is_empty() { ".".into() } else { label });
        return;
    }
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        if entry.file_type().is_ok_and(|t| t.is_dir()) {
            collect_runs(root, &entry.path(), found);
        }
    }
}

/// The printed report: one line per run, then the count of each state.
pub fn report(root: &Path) -> Result<String, String> {
    let statuses = statuses(root)?;
    let width = statuses.iter().map(|(l, _)| l.len()).max().unwrap_or(0);
    let mut lines: Vec<String> = statuses
        .iter()
        .map(|(label, status)| format!("{label:width$}  {status}"))
        .collect();
    let mut counts: Vec<(&str, usize)> = Vec::new();
    for (_, status) in &statuses {
        match counts.iter_mut().find(|(w, _)| *w == status.word()) {
            Some((_, n)) => *n += 1,
            None => counts.push((status.word(), 1)),
        }
    }
    let counts: Vec<String> = counts.iter().map(|(w, n)| format!("{n} {w}")).collect();
    let plural = if statuses.len() == 1 { "" } else { "s" };
    lines.push(format!(
        "{} run{plural}: {}",
        statuses.len(),
        counts.join(", ")
    ));
    Ok(lines.join("\n"))
}
