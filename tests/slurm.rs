//! Sweeps on a real Slurm: `.ci/slurm-up` starts a single-node cluster on this machine
//! (installing Debian's slurm-wlm and munge when they are missing, which needs root), a
//! 2 x 2 sweep is submitted with `wormsim sweep --slurm --submit`, the array runs, and
//! the four variants read back as one polars frame; a boundary's two lines run as a
//! two-task array and a local rerun finds every probe finished. Then a long variant is requeued
//! mid-run with `scontrol requeue`: its run checkpoints on the SIGTERM, the task starts
//! again, resumes, and its output is bit-identical to an uninterrupted run. The daemons
//! are stopped (by their pid files) when the test ends, pass or fail. If Slurm cannot be
//! started the test fails with the reason; `WORMSIM_SLURM=skip` skips it, saying so.

mod common;
mod robust_support;

use robust_support::{arg, assert_same_data, describe, fresh_dir, run, small_swimmer, write_scene};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

/// The 2 x 2 sweep submitted to the cluster.
const GRID: &[&str] = &[
    "sweep",
    "scene.ron",
    "--set",
    "worms.0.bending.WormNumber=15.0,20.0",
    "--set",
    "worms.0.gait.amplitude_times_length=6.0,8.0",
    "--out",
    "grid",
    "--slurm",
    "--submit",
];

/// The longest the array may take to finish (the runs take seconds).
const ARRAY_LIMIT: Duration = Duration::from_secs(300);

/// A running test cluster, stopped when dropped.
struct Cluster {
    state: PathBuf,
    conf: String,
}

impl Cluster {
    /// Start the cluster, or `None` when the user skips the Slurm tests.
    fn start() -> Option<Self> {
        if std::env::var("WORMSIM_SLURM").is_ok_and(|v| v == "skip") {
            eprintln!("skipped: WORMSIM_SLURM=skip");
            return None;
        }
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let state = Path::new(env!("CARGO_TARGET_TMPDIR")).join("slurm-state");
        let output = Command::new(root.join(".ci/slurm-up"))
            .arg(&state)
            .output()
            .expect("cannot run .ci/slurm-up");
        let stdout = String::from_utf8_lossy(&output.stdout);
        let conf = stdout
            .lines()
            .find_map(|l| l.strip_prefix("SLURM_CONF="))
            .filter(|_| output.status.success())
            .unwrap_or_else(|| {
                // Stop whatever did start before failing.
                let _ = Command::new(root.join(".ci/slurm-down"))
                    .arg(&state)
                    .status();
                panic!(
                    "cannot start the test Slurm cluster (set WORMSIM_SLURM=skip to skip \
                     this test): {}",
                    String::from_utf8_lossy(&output.stderr).trim()
                )
            })
            .to_string();
        Some(Self { state, conf })
    }

    /// A Slurm client command against this cluster.
    fn command(&self, program: &str) -> Command {
        let mut command = Command::new(program);
        command.env("SLURM_CONF", &self.conf);
        command
    }

    /// `wormsim ARGS` with this cluster's configuration.
    fn wormsim(&self, dir: &Path, args: &[&str]) -> Output {
        let output = robust_support::wormsim()
            .current_dir(dir)
            .env("SLURM_CONF", &self.conf)
            .args(args)
            .output()
            .expect("cannot run wormsim");
        assert!(output.status.success(), "{}", describe(&output));
        output
    }

    /// The job id that `wormsim sweep --submit` printed.
    fn submitted(output: &Output) -> String {
        let stdout = String::from_utf8_lossy(&output.stdout);
        stdout
            .lines()
            .find_map(|l| l.strip_prefix("submitted job "))
            .and_then(|rest| rest.split_whitespace().next())
            .unwrap_or_else(|| panic!("no job id in: {stdout}"))
            .to_string()
    }

    /// The states of the job's tasks still known to the controller.
    /// The states of `job`'s tasks still queued. A failed `squeue` (slurmctld slow to
    /// answer on a loaded machine) prints nothing, which must not read as "no task
    /// left": it is asked again until it answers.
    fn states(&self, job: &str) -> Vec<String> {
        let start = Instant::now();
        loop {
            let output = self
                .command("squeue")
                .args(["-h", "-j", job, "-o", "%T"])
                .output()
                .expect("squeue");
            if output.status.success() {
                return String::from_utf8_lossy(&output.stdout)
                    .lines()
                    .map(str::to_string)
                    .collect();
            }
            assert!(
                start.elapsed() < ARRAY_LIMIT,
                "squeue kept failing: {}",
                describe(&output)
            );
            std::thread::sleep(Duration::from_millis(250));
        }
    }

    /// Wait until no task of `job` is pending or running.
    fn wait_done(&self, job: &str) {
        let start = Instant::now();
        while !self.states(job).is_empty() {
            assert!(
                start.elapsed() < ARRAY_LIMIT,
                "job {job} still queued after {ARRAY_LIMIT:?}: {:?}",
                self.states(job)
            );
            std::thread::sleep(Duration::from_millis(250));
        }
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let down = Path::new(env!("CARGO_MANIFEST_DIR")).join(".ci/slurm-down");
        let _ = Command::new(down).arg(&self.state).status();
    }
}

#[test]
fn a_sweep_runs_as_a_job_array_and_a_requeued_task_resumes_bit_identically() {
    let Some(cluster) = Cluster::start() else {
        return;
    };
    let dir = fresh_dir("slurm");
    write_scene(&dir, "scene.ron", &small_swimmer(1.0));

    // A 2 x 2 array; every variant finishes and reads back as one frame.
    let fields = "worms.0.bending.WormNumber,worms.0.gait.amplitude_times_length";
    let output = cluster.wormsim(&dir, GRID);
    let job = Cluster::submitted(&output);
    cluster.wait_done(&job);
    let status = cluster.wormsim(&dir, &["status", "grid"]);
    let status = String::from_utf8_lossy(&status.stdout);
    assert!(status.contains("4 runs: 4 finished"), "{status}");
    let polars = Command::new(common::python())
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/check_sweep.py"))
        .arg(dir.join("grid"))
        .args(["--fields", fields, "--combinations", "4"])
        .output()
        .unwrap();
    assert!(polars.status.success(), "{}", describe(&polars));
    // Submitting again submits nothing: every variant is finished.
    let again = cluster.wormsim(&dir, GRID);
    let again = String::from_utf8_lossy(&again.stdout);
    assert!(again.contains("nothing to submit"), "{again}");

    // A boundary as an array, one task per line (RPY on figure 4d's lattice at two W):
    // each task bisects its line on its node; a local rerun then finds every probe
    // finished, and a second submission has nothing to submit.
    let fig4d = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/paper/fig4d.ron");
    let boundary = |extra: &[&str]| {
        let mut args = vec![
            "boundary",
            fig4d.to_str().unwrap(),
            "--along",
            "pillars[0].spacing_over_length=0.46,0.54",
            "--tolerance",
            "0.03",
            "--set",
            "hydrodynamics=Rpy",
            "--set",
            "worms[0].bending.WormNumber=11.3,15.1",
            "--out",
            "edge",
        ];
        args.extend(extra);
        cluster.wormsim(&dir, &args)
    };
    let output = boundary(&["--slurm", "--submit"]);
    let submitted = String::from_utf8_lossy(&output.stdout);
    assert!(submitted.contains("(2 tasks)"), "{submitted}");
    let job = Cluster::submitted(&output);
    cluster.wait_done(&job);
    let local = boundary(&[]);
    let local = String::from_utf8_lossy(&local.stdout);
    assert!(
        !local.contains(": started"),
        "every probe ran in the array: {local}"
    );
    let outcomes = local.matches(" bracketed").count() + local.matches("no change (").count();
    assert_eq!(outcomes, 2, "{local}");
    let again = boundary(&["--slurm"]);
    let again = String::from_utf8_lossy(&again.stdout);
    assert!(again.contains("every line is done"), "{again}");

    // A long variant, requeued once it has checkpointed: it resumes and ends identical to
    // an uninterrupted run of the same scene.
    write_scene(&dir, "long.ron", &small_swimmer(20.0));
    let reference = dir.join("reference");
    let local = run([
        arg("run"),
        dir.join("long.ron").as_os_str(),
        arg("--out"),
        reference.as_os_str(),
    ]);
    assert!(local.status.success(), "{}", describe(&local));
    let output = cluster.wormsim(
        &dir,
        &[
            "sweep",
            "long.ron",
            "--set",
            "worms.0.bending.WormNumber=20.0",
            "--out",
            "requeue",
            "--slurm",
            "--submit",
        ],
    );
    let job = Cluster::submitted(&output);
    let variant = dir.join("requeue/worms.0.bending.WormNumber=20.0");
    let start = Instant::now();
    while !wormsim::checkpoint::path(&variant).exists() {
        assert!(start.elapsed() < ARRAY_LIMIT, "the task never checkpointed");
        std::thread::sleep(Duration::from_millis(20));
    }
    let task = format!("{job}_0");
    let requeued = cluster
        .command("scontrol")
        .args(["requeue", &task])
        .output()
        .unwrap();
    assert!(requeued.status.success(), "{}", describe(&requeued));
    // Slurm holds a requeued job back for a while (BeginTime); release it now, but in a
    // later second than the requeue: slurmd refuses a credential made in the second its
    // job was revoked ("job credential revoked"), and the task then ends without
    // restarting.
    let requeued_at = Instant::now();
    let start = Instant::now();
    while cluster.states(&job) != ["PENDING"] {
        assert!(start.elapsed() < ARRAY_LIMIT, "{:?}", cluster.states(&job));
        std::thread::sleep(Duration::from_millis(100));
    }
    std::thread::sleep(Duration::from_secs(2).saturating_sub(requeued_at.elapsed()));
    let released = cluster
        .command("scontrol")
        .args(["update", &format!("JobId={task}"), "StartTime=now"])
        .output()
        .unwrap();
    assert!(released.status.success(), "{}", describe(&released));
    // Wait for the restarted task's own last line rather than for the queue to empty:
    // squeue can list no task for a moment while the released task is being started.
    let start = Instant::now();
    let logs = loop {
        let logs = task_logs(&dir.join("requeue/slurm"));
        let restart = logs.find("(restart 1)");
        if restart.is_some_and(|at| logs[at..].contains("task 0: wormsim exited")) {
            break logs;
        }
        if start.elapsed() > ARRAY_LIMIT {
            let job_state = cluster
                .command("scontrol")
                .args(["show", "job", &task])
                .output()
                .unwrap();
            panic!(
                "the requeued task did not finish a restart: {logs}\n{}",
                describe(&job_state)
            );
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    cluster.wait_done(&job);
    assert!(
        logs.contains("wormsim exited 143"),
        "the run was not stopped cleanly: {logs}"
    );
    assert!(
        logs.contains("(restart 1)") && logs.contains("--resume"),
        "{logs}"
    );
    assert!(logs.trim_end().ends_with("wormsim exited 0"), "{logs}");
    assert_same_data(&reference, &variant);
}

/// Every task log (`*.out`) of every submission under `slurm`, concatenated (empty while
/// there is none yet).
fn task_logs(slurm: &Path) -> String {
    let Ok(submissions) = std::fs::read_dir(slurm) else {
        return String::new();
    };
    submissions
        .flat_map(|submission| std::fs::read_dir(submission.unwrap().path()).unwrap())
        .map(|f| f.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "out"))
        .map(|p| std::fs::read_to_string(p).unwrap_or_default())
        .collect()
}

#[test]
fn bad_slurm_options_and_a_missing_sbatch_are_reported_without_writing_a_script() {
    let dir = fresh_dir("slurm_options");
    write_scene(&dir, "scene.ron", &small_swimmer(0.1));
    let sweep = |extra: &[&str], path: Option<&str>| {
        let mut command = robust_support::wormsim();
        command.current_dir(&dir).args([
            "sweep",
            "scene.ron",
            "--set",
            "worms.0.bending.WormNumber=15.0,20.0",
            "--out",
            "grid",
        ]);
        command.args(extra);
        if let Some(path) = path {
            command.env("PATH", path);
        }
        command.output().unwrap()
    };
    for (extra, message) in [
        (
            &["--slurm", "--cpus-per-task", "0"][..],
            "--cpus-per-task 0",
        ),
        (&["--slurm", "--array-limit", "0"][..], "--array-limit 0"),
        (
            &["--slurm", "--signal-seconds", "0"][..],
            "--signal-seconds 0",
        ),
        (&["--submit"][..], "--slurm"),
        (&["--slurm", "--cpus-per-task", "-1"][..], "-1"),
        // A value with a newline would end the #SBATCH block and run as a shell line.
        (
            &["--slurm", "--partition", "debug\ntouch PWNED"][..],
            "--partition = \"debug\\ntouch PWNED\": control characters",
        ),
        (
            &["--slurm", "--sbatch-arg=--mem=1G\ntouch PWNED"][..],
            "--sbatch-arg = ",
        ),
        (&["--slurm", "--account", "lab\r#"][..], "--account = "),
        (
            &["--slurm", "--set", "name=\"x\\ntouch PWNED\\n#\""][..],
            "name = \"x\\ntouch PWNED\\n#\": must not contain control characters",
        ),
    ] {
        let output = sweep(extra, None);
        assert_eq!(
            output.status.code(),
            Some(2),
            "{extra:?}: {}",
            describe(&output)
        );
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(stderr.contains(message), "{extra:?}: {stderr}");
    }
    assert!(
        !dir.join("grid/slurm").exists(),
        "a refused sweep wrote a script"
    );
    assert!(!dir.join("PWNED").exists() && !dir.join("grid/PWNED").exists());
    let output = sweep(&["--slurm", "--submit"], Some("/nonexistent"));
    assert_eq!(output.status.code(), Some(2), "{}", describe(&output));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("cannot run sbatch"), "{stderr}");
}
