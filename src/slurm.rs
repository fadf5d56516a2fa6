//! `wormsim sweep --slurm`: a sweep's unfinished variants as one Slurm job array (and
//! `wormsim boundary --slurm`: its unfinished lines, task i running line i's bisection
//! with `wormsim boundary --line`, its probes one after the other into the root). Each
//! submission gets its own folder `ROOT/slurm/<stamp>/` holding a copy of the scene (so an
//! edit of the scene file cannot change a pending array), the self-contained sbatch
//! script `sweep.sbatch` and the tasks' Slurm logs. Array task i runs variant i into its
//! hive-partitioned directory with `wormsim run`, resuming when the directory holds a
//! checkpoint and starting afresh otherwise; its output goes to the variant's
//! `wormsim.log` as in a local sweep. The script asks for `--requeue` and for SIGUSR1
//! `--signal-seconds` before the time limit: it passes SIGTERM on to the run, which
//! checkpoints and exits 143, and then requeues its own task, which resumes. A requeue or
//! `scancel` from outside sends SIGTERM to the run directly, with the same clean stop.
//! Two copies of a task never write one directory: the run's lock refuses the second.

use crate::checkpoint;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{SystemTime, UNIX_EPOCH};

/// What the job array asks of Slurm (each maps to the sbatch option of the same name).
#[derive(Debug, Clone, Default)]
pub struct SlurmOptions {
    /// Submit the script with `sbatch` and print the job id (else only write it).
    pub submit: bool,
    /// `--partition`.
    pub partition: Option<String>,
    /// `--time` (Slurm's formats: `MM`, `HH:MM:SS`, `D-HH`, ...).
    pub time: Option<String>,
    /// `--cpus-per-task`, also each run's `--threads`. Default: 1.
    pub cpus_per_task: Option<usize>,
    /// `--array=...%K`: at most K tasks at once.
    pub array_limit: Option<usize>,
    /// `--account`.
    pub account: Option<String>,
    /// Seconds before the time limit at which the task is told to checkpoint and requeue
    /// itself (`--signal=B:USR1@S`). Default: 120.
    pub signal_seconds: Option<u32>,
    /// More sbatch options, passed through verbatim (`--sbatch-arg=--mem=4G`).
    pub extra: Vec<String>,
}

/// One variant (or one boundary line) the array runs.
#[derive(Debug, Clone)]
pub struct Task {
    /// Its hive path below the sweep's root, for messages.
    pub label: String,
    /// Its run directory (absolute); a boundary line's is the root.
    pub directory: PathBuf,
    /// The `--set FIELD=VALUE` arguments of its run.
    pub arguments: Vec<String>,
    /// The boundary line it is (`wormsim boundary --line`), for a boundary's array.
    pub line: Option<usize>,
}

/// What each task of the array runs.
#[derive(Debug, Clone, PartialEq)]
pub enum ArrayCommand {
    /// `wormsim run` of its variant into its directory, resuming from its checkpoint.
    Run,
    /// `wormsim boundary --line K` of its line into the root, along `along` to
    /// `tolerance`: the line's probes one after the other, replayed from the finished
    /// ones on a requeue.
    Boundary {
        /// The `--along FIELD=LOW,HIGH` argument.
        along: String,
        /// The `--tolerance`.
        tolerance: f64,
    },
}

/// What [`prepare`] wrote (and, with `submit`, the job id sbatch answered).
#[derive(Debug, Clone)]
pub struct Submission {
    /// The sbatch script.
    pub script: PathBuf,
    /// The job id, when submitted.
    pub job_id: Option<String>,
}

/// Write the array's folder for `tasks` of the sweep of `scene_text` rooted at `root`
/// (absolute), and submit it if asked.
pub fn prepare(
    options: &SlurmOptions,
    command: &ArrayCommand,
    root: &Path,
    scene_name: &str,
    scene_text: &str,
    tasks: &[Task],
) -> Result<Submission, String> {
    if tasks.is_empty() {
        return Err("every variant is finished: nothing to submit".into());
    }
    for (name, value) in [
        ("--cpus-per-task", options.cpus_per_task),
        ("--array-limit", options.array_limit),
    ] {
        if value == Some(0) {
            return Err(format!("{name} 0: give at least 1"));
        }
    }
    if options.signal_seconds == Some(0) {
        return Err("--signal-seconds 0: give at least 1".into());
    }
    let exe = std::env::current_exe().map_err(|e| format!("cannot find this program: {e}"))?;
    // Every value that lands on an `#SBATCH` line or in the script is one line of text:
    // a newline would end the directive block and start a shell line.
    let mut lines: Vec<(String, String)> = [
        ("--partition", &options.partition),
        ("--time", &options.time),
        ("--account", &options.account),
    ]
    .into_iter()
    .filter_map(|(name, value)| value.clone().map(|v| (name.to_string(), v)))
    .collect();
    lines.extend(
        options
            .extra
            .iter()
            .map(|e| ("--sbatch-arg".to_string(), e.clone())),
    );
    lines.push(("the sweep's root".into(), root.to_string_lossy().into()));
    lines.push(("this program's path".into(), exe.to_string_lossy().into()));
    lines.push(("the scene's file name".into(), scene_name.into()));
    if let ArrayCommand::Boundary { along, .. } = command {
        lines.push(("--along".into(), along.clone()));
    }
    for (name, value) in &lines {
        if value.chars().any(char::is_control) {
            return Err(format!(
                "{name} = {value:?}: control characters (newlines, tabs, escapes) cannot go \
                 into the sbatch script"
            ));
        }
    }
    let stamp = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_millis());
    let folder = root
        .join("slurm")
        .join(format!("{stamp}-{}", std::process::id()));
    let io = |path: &Path| {
        let path = path.display().to_string();
        move |e: std::io::Error| format!("{path}: {e}")
    };
    std::fs::create_dir_all(&folder).map_err(io(&folder))?;
    let scene = folder.join(scene_name);
    std::fs::write(&scene, scene_text).map_err(io(&scene))?;
    let script = folder.join(match command {
        ArrayCommand::Run => "sweep.sbatch",
        ArrayCommand::Boundary { .. } => "boundary.sbatch",
    });
    let text = script_text(options, command, &exe, &scene, &folder, tasks);
    std::fs::write(&script, text).map_err(io(&script))?;
    let job_id = if options.submit {
        Some(submit(&script)?)
    } else {
        None
    };
    Ok(Submission { script, job_id })
}

/// `sbatch --parsable SCRIPT`, answering the job id.
fn submit(script: &Path) -> Result<String, String> {
    let output = Command::new("sbatch")
        .arg("--parsable")
        .arg(script)
        .output()
        .map_err(|e| {
            format!(
                "cannot run sbatch ({e}): is Slurm installed here? The script is written; \
                 submit it with `sbatch {}` where Slurm is",
                script.display()
            )
        })?;
    if !output.status.success() {
        return Err(format!(
            "sbatch {} failed ({}): {}",
            script.display(),
            output.status,
            String::from_utf8_lossy(&output.stderr).trim()
        ));
    }
    let answer = String::from_utf8_lossy(&output.stdout);
    // `--parsable` prints `jobid` or `jobid;cluster`.
    let id = answer.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() {
        return Err(format!("sbatch {} printed no job id", script.display()));
    }
    Ok(id)
}

/// A word quoted for bash.
fn quoted(word: &str) -> String {
    format!("'{}'", word.replace('\'', r"'\''"))
}

fn path_quoted(path: &Path) -> String {
    quoted(&path.to_string_lossy())
}

/// The sbatch script.
fn script_text(
    options: &SlurmOptions,
    command: &ArrayCommand,
    exe: &Path,
    scene: &Path,
    folder: &Path,
    tasks: &[Task],
) -> String {
    let mut header = vec![
        "#!/usr/bin/env bash".to_string(),
        "# A wormsim sweep (or boundary) as a Slurm job array: `sbatch` this file. Written"
            .to_string(),
        "# by `wormsim sweep --slurm` (`boundary --slurm`); task i runs variant (line) i,"
            .to_string(),
        "# see the case below.".to_string(),
        format!("#SBATCH --job-name=wormsim-{}", job_name(scene)),
    ];
    let last = tasks.len() - 1;
    let array = match options.array_limit {
        Some(k) => format!("0-{last}%{k}"),
        None => format!("0-{last}"),
    };
    header.push(format!("#SBATCH --array={array}"));
    header.push(format!(
        "#SBATCH --cpus-per-task={}",
        options.cpus_per_task.unwrap_or(1)
    ));
    header.push("#SBATCH --requeue".into());
    header.push(format!(
        "#SBATCH --signal=B:USR1@{}",
        options.signal_seconds.unwrap_or(120)
    ));
    header.push(format!(
        "#SBATCH --output={}/%A_%a.out",
        folder.to_string_lossy()
    ));
    // A requeued task appends to its log instead of replacing the earlier attempt's.
    header.push("#SBATCH --open-mode=append".into());
    for (name, value) in [
        ("partition", &options.partition),
        ("time", &options.time),
        ("account", &options.account),
    ] {
        if let Some(value) = value {
            header.push(format!("#SBATCH --{name}={value}"));
        }
    }
    header.extend(options.extra.iter().map(|e| format!("#SBATCH {e}")));

    let mut cases = Vec::new();
    for (i, task) in tasks.iter().enumerate() {
        let sets: Vec<String> = task
            .arguments
            .iter()
            .map(|a| format!("--set {}", quoted(a)))
            .collect();
        let line = task.line.map_or(String::new(), |k| format!(" line={k};"));
        cases.push(format!(
            "  {i}) dir={}; sets=({});{line} ;;  # {}",
            path_quoted(&task.directory),
            sets.join(" "),
            task.label
        ));
    }
    let threads = r#"--threads "${SLURM_CPUS_PER_TASK:-1}""#;
    let launch = match command {
        ArrayCommand::Run => format!(
            r#"# Resume from the checkpoint if there is one, else start afresh (a directory without a
# checkpoint holds at most the output of a run stopped before its first part closed).
if [ -f "$dir"/{checkpoint} ]; then mode=--resume; else mode=--overwrite; fi
echo "task $SLURM_ARRAY_TASK_ID (restart ${{SLURM_RESTART_COUNT:-0}}) on $(hostname): $dir $mode"
start() {{
  "$wormsim" run "$scene" "${{sets[@]}}" --out "$dir" $mode {threads} \
    >> "$dir"/wormsim.log 2>&1 < /dev/null &
}}"#,
            checkpoint = checkpoint::FILE_NAME,
        ),
        ArrayCommand::Boundary { along, tolerance } => format!(
            r#"# The line's bisection, replayed from its finished probes when requeued.
echo "task $SLURM_ARRAY_TASK_ID (restart ${{SLURM_RESTART_COUNT:-0}}) on $(hostname): line $line"
start() {{
  "$wormsim" boundary "$scene" --along {along} --tolerance {tolerance:e} "${{sets[@]}}" \
    --line "$line" --out "$dir" --jobs 1 {threads} \
    >> "$dir"/boundary-line-"$line".log 2>&1 < /dev/null &
}}"#,
            along = quoted(along),
        ),
    };
    format!(
        r#"{header}
set -u
wormsim={exe}
scene={scene}
case "${{SLURM_ARRAY_TASK_ID:?run this script with sbatch}}" in
{cases}
  *) echo "no variant for array task $SLURM_ARRAY_TASK_ID" >&2; exit 2 ;;
esac
mkdir -p "$dir" || exit 2
{launch}
# SIGUSR1 (sent --signal seconds before the time limit): stop the run cleanly, then
# requeue this task. SIGTERM (scancel, requeue, preemption) reaches the run directly.
warned=0
trap 'warned=1; kill -TERM "$pid" 2>/dev/null' USR1
trap ':' TERM
start
pid=$!
while kill -0 "$pid" 2>/dev/null; do wait "$pid"; done
wait "$pid"; status=$?
echo "task $SLURM_ARRAY_TASK_ID: wormsim exited $status"
if [ "$warned" = 1 ] && [ "$status" = 143 ]; then
  scontrol requeue "${{SLURM_ARRAY_JOB_ID}}_${{SLURM_ARRAY_TASK_ID}}"
fi
exit "$status"
"#,
        header = header.join("\n"),
        exe = path_quoted(exe),
        scene = path_quoted(scene),
        cases = cases.join("\n"),
    )
}

/// The scene file's stem, reduced to characters a job name takes.
fn job_name(scene: &Path) -> String {
    scene
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default()
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._-".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn words_are_quoted_for_bash() {
        assert_eq!(quoted("a b"), "'a b'");
        assert_eq!(quoted("it's"), r"'it'\''s'");
    }
}
