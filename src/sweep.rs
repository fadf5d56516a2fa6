//! `wormsim sweep`: every combination of the values of the swept fields (the scene's
//! `sweep` block, then `--set FIELD=V1,V2,..`, which adds a field or replaces a block
//! entry's values) runs as a child `wormsim run` with `--set` overrides, in the hive-style
//! directory `OUT/<field>=<value>/<field>=<value>/..` (fields dotted, `worms.0.gait.phase`,
//! so that glob patterns pass through them). Every variant is resolved before any starts,
//! so a bad value fails at once naming its variant. A variant whose directory holds a
//! finished run of the same scene (its checkpoint says so) is skipped, one with an
//! unfinished checkpoint resumed, one without a checkpoint started afresh. `--jobs` runs
//! go at once, each with `--threads` workers, its output in `wormsim.log` in its
//! directory. SIGINT and SIGTERM are passed on to the runs (which checkpoint and stop)
//! and the sweep exits 130 or 143 once they have; a second signal ends the sweep at once.
//! A sweep that dies without passing a signal on (SIGKILL) still stops its runs: each
//! gets SIGTERM from the kernel when its parent dies (`PR_SET_PDEATHSIG`), and a run
//! holds its directory's lock while it writes, so a rerun never adds a second writer.

use crate::checkpoint;
use crate::run::{self, printed_speeds};
use crate::scene::locate::SourceMap;
use crate::scene::overrides::{self, FieldPath, Override};
use crate::scene::{self, schema::SweepSpec};
use crate::signals::{Signal, Stop};
use crate::slurm::{self, SlurmOptions, Task};
use crate::status::PLAN_FILE;
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Exit code for bad input.
const BAD_INPUT: u8 = 2;
/// Exit code when a variant failed.
const FAILED: u8 = 1;
/// Variants in one sweep at most.
pub const MAX_VARIANTS: usize = 10_000;
/// Each variant's log file.
pub const LOG_FILE: &str = "wormsim.log";

/// What `wormsim sweep` was asked.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// The scene file.
    pub scene: PathBuf,
    /// `--set FIELD=V1,V2,..` arguments.
    pub set: Vec<String>,
    /// The sweep's root directory (default: the scene's output directory).
    pub out: Option<PathBuf>,
    /// Runs at once (default: the number of cores, at most the number of runs).
    pub jobs: Option<usize>,
    /// Worker threads of each run (default: cores / jobs, at least 1).
    pub threads: Option<usize>,
    /// Write (and optionally submit) a Slurm job array instead of running here.
    pub slurm: Option<SlurmOptions>,
}

/// One swept field and its values (RON text).
struct Axis {
    field: FieldPath,
    values: Vec<String>,
}

/// What a variant's directory holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    /// No run: start one.
    Fresh,
    /// A finished run of the variant's scene: skip it.
    Finished,
    /// An unfinished run with a checkpoint: resume it.
    Unfinished,
    /// Run output without a checkpoint (killed before its first one): start afresh.
    Uncheckpointed,
}

/// One combination of values.
struct Variant {
    /// The partition path under the sweep's root, `a=1/b=2`.
    label: String,
    directory: PathBuf,
    /// The `--set` arguments of its run.
    arguments: Vec<String>,
    state: State,
}

/// A validated sweep.
struct Plan {
    scene: PathBuf,
    /// The scene file's text (before the variants' overrides).
    scene_text: String,
    /// The sweep's root directory.
    root: PathBuf,
    variants: Vec<Variant>,
    jobs: usize,
    threads: usize,
}

/// Run the sweep; returns the exit code: 0 every variant finished, 1 one failed, 2 bad
/// input, 130/143 stopped by a signal.
pub fn sweep(options: &SweepOptions) -> u8 {
    let planned = plan(options).and_then(|plan| write_plan_file(&plan).map(|()| plan));
    let plan = match planned {
        Ok(plan) => plan,
        Err(message) => {
            eprintln!("error: {message}");
            return BAD_INPUT;
        }
    };
    match &options.slurm {
        Some(slurm) => submit_array(&plan, slurm),
        None => execute(&plan),
    }
}

/// List the variants in the root's [`PLAN_FILE`], for `wormsim status`.
fn write_plan_file(plan: &Plan) -> Result<(), String> {
    let path = plan.root.join(PLAN_FILE);
    let mut text: String = plan
        .variants
        .iter()
        .map(|v| format!("{}\n", v.label))
        .collect();
    if text.is_empty() {
        text.push('\n');
    }
    if std::fs::read_to_string(&path).is_ok_and(|old| old == text) {
        // Unchanged: a repeated start touches no file.
        return Ok(());
    }
    std::fs::create_dir_all(&plan.root)
        .and_then(|()| std::fs::write(&path, text))
        .map_err(|e| format!("{}: {e}", path.display()))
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
                eprintln!("error: {}: {e}", variant.directory.display());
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
            crate::note!("error: {message}");
            BAD_INPUT
        }
    }
}

/// Split a `--set` value list at its top-level commas: `[1, 2]`, `Wave((a: 1, b: 2))`
/// and `"a,b"` stay whole.
pub fn split_values(text: &str) -> Vec<&str> {
    let (mut depth, mut start) = (0i64, 0);
    let mut parts = Vec::new();
    for (i, c) in overrides::unquoted_chars(text) {
        match c {
            '(' | '[' | '{' => depth += 1,
            ')' | ']' | '}' => depth -= 1,
            ',' if depth == 0 => {
                parts.push(text[start..i].trim());
                start = i + 1;
            }
            _ => {}
        }
    }
    parts.push(text[start..].trim());
    parts
}

/// A value as a directory name: characters that paths or glob patterns treat specially
/// are percent-encoded (numbers never are, so they read back as numeric columns).
fn directory_value(value: &str) -> String {
    value
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._-+(),:;".contains(c) {
                c.to_string()
            } else {
                let mut bytes = [0u8; 4];
                c.encode_utf8(&mut bytes)
                    .bytes()
                    .map(|b| format!("%{b:02X}"))
                    .collect()
            }
        })
        .collect()
}

/// The block's entries, then the command line's (replacing a block entry's values).
fn axes(options: &SweepOptions, text: &str, block: &[SweepSpec]) -> Result<Vec<Axis>, String> {
    let file = options.scene.display();
    let map = SourceMap::scan(text);
    let place = |path: String| match map.find(&path) {
        Some(p) => format!("{file}:{}:{}: {path}", p.line, p.column),
        None => format!("{file}: {path}"),
    };
    let mut axes = Vec::new();
    for (i, entry) in block.iter().enumerate() {
        let field = FieldPath::parse(&entry.field)
            .map_err(|e| format!("{}: {e}", place(format!("sweep[{i}].field"))))?;
        if entry.values.is_empty() {
            return Err(format!(
                "{} = []: give at least one value",
                place(format!("sweep[{i}].values"))
            ));
        }
        let values = entry.values.iter().map(|v| v.ron()).collect();
        axes.push(Axis { field, values });
    }
    for argument in &options.set {
        let malformed = |reason: String| format!("--set {argument}: {reason}");
        let (field, values) = argument
            .split_once('=')
            .ok_or_else(|| malformed("expected FIELD=V1,V2,..".into()))?;
        let field = FieldPath::parse(field).map_err(malformed)?;
        let values: Vec<String> = split_values(values).iter().map(|v| v.to_string()).collect();
        if values.iter().any(|v| v.is_empty()) {
            return Err(malformed(
                "a value is empty (values are separated by commas)".into(),
            ));
        }
        match axes.iter_mut().find(|a| a.field == field) {
            Some(axis) => axis.values = values,
            None => axes.push(Axis { field, values }),
        }
    }
    if axes.is_empty() {
        return Err(format!(
            "{file}: nothing to sweep: give --set FIELD=V1,V2,.. or a `sweep` block in the scene"
        ));
    }
    Ok(axes)
}

/// Every combination of the axes' values (the last axis varies fastest), as indices.
fn combinations(axes: &[Axis]) -> Result<Vec<Vec<usize>>, String> {
    let count = axes
        .iter()
        .try_fold(1usize, |n, a| n.checked_mul(a.values.len()))
        .filter(|&n| n <= MAX_VARIANTS)
        .ok_or_else(|| format!("the sweep has more than {MAX_VARIANTS} variants"))?;
    Ok((0..count)
        .map(|mut k| {
            let mut indices = vec![0; axes.len()];
            for (index, axis) in indices.iter_mut().zip(axes).rev() {
                *index = k % axis.values.len();
                k /= axis.values.len();
            }
            indices
        })
        .collect())
}

/// What `directory` holds, for a variant whose scene text is `text`.
fn state(directory: &Path, text: &str) -> Result<State, String> {
    if !run::holds_run(directory) {
        return Ok(State::Fresh);
    }
    match checkpoint::read(directory).map_err(|e| e.to_string())? {
        None => Ok(State::Uncheckpointed),
        Some(saved) if saved.scene_text != text => Err(format!(
            "{}: holds a run of another scene (the scene file or the sweep changed since); \
             remove it or sweep into another --out",
            directory.display()
        )),
        Some(saved) if saved.finished => Ok(State::Finished),
        Some(_) => Ok(State::Unfinished),
    }
}

/// Resolve every variant and look at its directory; every problem is reported at once.
fn plan(options: &SweepOptions) -> Result<Plan, String> {
    let path = &options.scene;
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{}: cannot read the scene: {e}", path.display()))?;
    let base = scene::parse(&text, path).map_err(|e| e.to_string())?;
    let axes = axes(options, &text, &base.scene.sweep)?;
    if options.jobs == Some(0) {
        return Err("--jobs = 0: must be at least 1".into());
    }
    if let Some(threads) = options.threads {
        crate::threads::check(threads)
            .map_err(|reason| format!("--threads = {threads}: {reason}"))?;
    }
    let mut variants = Vec::new();
    let mut problems = Vec::new();
    let mut root = options.out.clone();
    for indices in combinations(&axes)? {
        let chosen: Vec<(&Axis, &str)> = axes
            .iter()
            .zip(indices)
            .map(|(a, i)| (a, a.values[i].as_str()))
            .collect();
        let label: Vec<String> = chosen
            .iter()
            .map(|(a, v)| format!("{}={}", a.field.dotted(), directory_value(v)))
            .collect();
        let label = label.join("/");
        if variants.iter().any(|v: &Variant| v.label == label) {
            problems.push(format!(
                "variant {label} appears more than once (a value is repeated); give each \
                 value once"
            ));
            continue;
        }
        let mut arguments: Vec<String> = chosen
            .iter()
            .map(|(a, v)| format!("{}={v}", a.field))
            .collect();
        if !base.scene.sweep.is_empty() {
            arguments.push("sweep=[]".into());
        }
        let resolved = arguments
            .iter()
            .map(|a| Override::parse(a))
            .collect::<Result<Vec<_>, _>>()
            .and_then(|o| overrides::resolve(&text, path, &o));
        let resolved = match resolved {
            Ok(resolved) => resolved,
            Err(e) => {
                problems.push(format!("variant {label}: {e}"));
                continue;
            }
        };
        let root = root.get_or_insert_with(|| resolved.output_directory.clone());
        let directory = root.join(&label);
        match state(&directory, &resolved.source_text) {
            Ok(state) => variants.push(Variant {
                label,
                directory,
                arguments,
                state,
            }),
            Err(e) => problems.push(format!("variant {label}: {e}")),
        }
    }
    if !problems.is_empty() {
        return Err(problems.join("\nerror: "));
    }
    let cores = crate::threads::cores();
    let to_run = variants
        .iter()
        .filter(|v| v.state != State::Finished)
        .count();
    let jobs = options.jobs.unwrap_or(cores).min(to_run).max(1);
    let root = root.ok_or_else(|| "the sweep has no variants".to_string())?;
    Ok(Plan {
        scene: path.clone(),
        scene_text: text,
        root,
        variants,
        jobs,
        threads: options.threads.unwrap_or((cores / jobs).max(1)),
    })
}

/// A variant's run in progress.
struct Running {
    index: usize,
    child: Child,
    log: PathBuf,
    /// Where this run's output starts in the log.
    log_start: u64,
    started: Instant,
}

/// Start the run of variant `index`, its output appended to its log.
fn spawn(plan: &Plan, index: usize) -> Result<Running, String> {
    let variant = &plan.variants[index];
    let exe = std::env::current_exe().map_err(|e| format!("cannot find this program: {e}"))?;
    let log = variant.directory.join(LOG_FILE);
    let io = |e: std::io::Error| format!("{}: {e}", log.display());
    std::fs::create_dir_all(&variant.directory).map_err(io)?;
    let file = OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log)
        .map_err(io)?;
    let log_start = file.metadata().map_err(io)?.len();
    let mut command = Command::new(exe);
    command.arg("run").arg(&plan.scene);
    for argument in &variant.arguments {
        command.arg("--set").arg(argument);
    }
    command
        .arg("--out")
        .arg(&variant.directory)
        .arg("--threads")
        .arg(plan.threads.to_string());
    let sweep_pid = std::process::id();
    // SAFETY: the closure runs in the forked child before exec and calls only prctl(2)
    // and getppid(2), which are async-signal-safe, and allocates nothing.
    unsafe {
        command.pre_exec(move || {
            // The run gets SIGTERM (a clean stop with a checkpoint) when the sweep dies,
            // however it dies, so no run outlives its sweep.
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // A sweep that died before the prctl would never send it.
            if u32::try_from(libc::getppid()) != Ok(sweep_pid) {
                return Err(std::io::Error::from_raw_os_error(libc::ESRCH));
            }
            Ok(())
        });
    }
    match variant.state {
        State::Unfinished => command.arg("--resume"),
        State::Uncheckpointed => command.arg("--overwrite"),
        State::Fresh | State::Finished => &mut command,
    };
    let child = command
        .stdin(Stdio::null())
        .stderr(file.try_clone().map_err(io)?)
        .stdout(file)
        // Its own process group: a terminal's Ctrl-C reaches the run once, from here.
        .process_group(0)
        .spawn()
        .map_err(|e| format!("cannot start the run: {e}"))?;
    Ok(Running {
        index,
        child,
        log,
        log_start,
        started: Instant::now(),
    })
}

/// What this run wrote to its log.
fn run_output(running: &Running) -> String {
    let mut text = String::new();
    if let Ok(mut file) = File::open(&running.log)
        && file.seek(SeekFrom::Start(running.log_start)).is_ok()
    {
        // A log that cannot be read back only loses the detail of the line printed.
        let _ = file.read_to_string(&mut text);
    }
    text
}

/// The line for a run that exited with `code` (`None`: killed by a signal).
fn outcome(running: &Running, code: Option<i32>) -> (String, bool) {
    let output = run_output(running);
    let seconds = running.started.elapsed().as_secs_f64();
    match code {
        Some(0) => {
            let speeds = printed_speeds(&output);
            let speeds = if speeds.is_empty() {
                String::new()
            } else {
                format!(", V/(fL) = {}", speeds.join(", "))
            };
            (format!("done{speeds} ({seconds:.1} s)"), true)
        }
        Some(code)
            if [Signal::Interrupt, Signal::Terminate]
                .iter()
                .any(|s| i32::from(s.exit_code()) == code) =>
        {
            ("stopped (resumed by the next start)".into(), false)
        }
        _ => {
            let status = code.map_or("killed by a signal".into(), |c| format!("exit {c}"));
            let reason = output
                .lines()
                .rev()
                .find_map(|l| l.strip_prefix("error: "))
                .unwrap_or("no error message");
            (
                format!(
                    "failed ({status}): {reason}; log: {}",
                    running.log.display()
                ),
                false,
            )
        }
    }
}

/// Pass `signal` on to a run.
fn forward(child: &Child, signal: Signal) {
    if let Ok(pid) = libc::pid_t::try_from(child.id()) {
        // SAFETY: kill(2) takes plain integers and touches no memory of this process.
        unsafe {
            libc::kill(pid, signal.number());
        }
    }
}

/// Run the plan's unfinished variants, `jobs` at once.
fn execute(plan: &Plan) -> u8 {
    let total = plan.variants.len();
    // Progress lines that cannot be printed are dropped: the runs' logs keep the record.
    let say = |index: usize, what: &str| {
        let _ = crate::print::stdout_line(&format!(
            "[{}/{total}] {}: {what}",
            index + 1,
            plan.variants[index].label
        ));
    };
    let stop = Stop::on_signals().unwrap_or_else(|e| {
        crate::note!(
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
    let (mut running, mut failed, mut stopped) = (Vec::<Running>::new(), 0, None);
    loop {
        if stopped.is_none()
            && let Some(signal) = stop.requested()
        {
            stopped = Some(signal);
            queue.clear();
            running.iter().for_each(|r| forward(&r.child, signal));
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
                    running.push(run);
                }
                Err(e) => {
                    failed += 1;
                    say(index, &format!("failed: {e}"));
                }
            }
        }
        let mut k = 0;
        while k < running.len() {
            match running[k].child.try_wait() {
                Ok(None) => k += 1,
                exited => {
                    let run = running.swap_remove(k);
                    let code = exited.ok().flatten().and_then(|s| s.code());
                    let (line, ok) = outcome(&run, code);
                    failed += usize::from(!ok && stopped.is_none());
                    say(run.index, &line);
                }
            }
        }
        if running.is_empty() && queue.is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    if let Some(signal) = stopped {
        crate::note!(
            "stopped by {}: start the same sweep again to resume the unfinished variants",
            signal.name()
        );
        return signal.exit_code();
    }
    if failed > 0 {
        crate::note!("{failed} of {total} variants failed");
        return FAILED;
    }
    0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_split_at_top_level_commas_only() {
        assert_eq!(
            split_values("1, [1, 2],Wave((a: 1, b: 2)), \"x,y\""),
            ["1", "[1, 2]", "Wave((a: 1, b: 2))", "\"x,y\""]
        );
        assert_eq!(split_values("0.37"), ["0.37"]);
    }

    #[test]
    fn directory_values_keep_numbers_and_encode_path_characters() {
        assert_eq!(directory_value("-1.5e-3"), "-1.5e-3");
        assert_eq!(directory_value("\"a/b\" [x]"), "%22a%2Fb%22%20%5Bx%5D");
    }

    #[test]
    fn combinations_vary_the_last_field_fastest() {
        let axis = |n: usize| Axis {
            field: FieldPath::parse("a").unwrap(),
            values: vec![String::new(); n],
        };
        assert_eq!(
            combinations(&[axis(2), axis(3)]).unwrap(),
            [[0, 0], [0, 1], [0, 2], [1, 0], [1, 1], [1, 2]]
        );
        assert!(combinations(&[axis(1000), axis(1000)]).is_err());
    }
}
