//! A run directory has one writer at a time, and `wormsim status` tells what each run
//! of a sweep is doing from the directories alone. Through the real binary: two
//! concurrent resumes of one stopped run (the second exits 2 naming the first), `kill -9`
//! of the holder (a later resume is not blocked and finishes); a sweep root whose four
//! variants are finished, stopped, failed and not started, each reported as such.

mod robust_support;

use robust_support::{arg, describe, fresh_dir, run, spawn, wait_for, write_scene};
use std::path::Path;
use std::process::Child;
use std::time::{Duration, Instant};
use wormsim::checkpoint;

/// Longer than any of these runs takes: reaching it means a hang.
const HUNG: Duration = Duration::from_secs(300);

/// A 10-bead Rpy swimmer of `periods` periods, a part closing every 100 steps.
fn swimmer(periods: f64, max_iterations: usize) -> String {
    format!(
        "Scene(
    name: \"swimmer\",
    worms: [(beads: 10, bending: WormNumber(20.0),
             gait: Wave((amplitude_times_length: 8.0, wavelengths_per_body: 0.75)))],
    hydrodynamics: Rpy,
    solver: (max_iterations: {max_iterations}, max_halvings: 0),
    time: (step: StepsPerPeriod(300), duration: Periods({periods:?})),
    output: (frame_interval: Steps(2), frames_per_part: 50),
)
"
    )
}

fn signal(child: &Child, number: i32) {
    let pid = libc::pid_t::try_from(child.id()).unwrap();
    // SAFETY: kill(2) takes plain integers.
    assert_eq!(unsafe { libc::kill(pid, number) }, 0);
}

/// Start `wormsim run SCENE --out OUT [extra]`, stop it with SIGTERM after its first
/// checkpoint and require the clean stop (exit 143).
fn run_and_stop(scene: &Path, out: &Path, extra: &[&str]) {
    let mut child = robust_support::wormsim()
        .arg("run")
        .arg(scene)
        .arg("--out")
        .arg(out)
        .args(extra)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    wait_for(&checkpoint::path(out), &mut child, HUNG);
    signal(&child, libc::SIGTERM);
    assert_eq!(child.wait().unwrap().code(), Some(143));
}

/// `wormsim status DIR`'s printed lines.
fn status(dir: &Path) -> String {
    let output = run([arg("status"), dir.as_os_str()]);
    assert!(output.status.success(), "{}", describe(&output));
    String::from_utf8_lossy(&output.stdout).to_string()
}

#[test]
fn a_second_writer_exits_2_naming_the_holder_and_a_killed_holder_does_not_block() {
    let dir = fresh_dir("lock");
    let scene = write_scene(&dir, "scene.ron", &swimmer(20.0, 100));
    let out = dir.join("out");
    run_and_stop(&scene, &out, &[]);

    let mut first = spawn([arg("resume"), out.as_os_str()]);
    let start = Instant::now();
    while !status(&out).contains(&format!("running (pid {} ", first.id())) {
        assert!(start.elapsed() < HUNG, "the resume never took the lock");
        assert!(
            first.try_wait().unwrap().is_none(),
            "the resume ended early"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    for second in [
        run([arg("resume"), out.as_os_str()]),
        run([
            arg("run"),
            scene.as_os_str(),
            arg("--out"),
            out.as_os_str(),
            arg("--resume"),
        ]),
        run([
            arg("run"),
            scene.as_os_str(),
            arg("--out"),
            out.as_os_str(),
            arg("--overwrite"),
        ]),
    ] {
        assert_eq!(second.status.code(), Some(2), "{}", describe(&second));
        let stderr = String::from_utf8_lossy(&second.stderr);
        assert!(
            stderr.contains(&format!(
                "another process is writing this run (pid {} ",
                first.id()
            )),
            "{stderr}"
        );
    }

    signal(&first, libc::SIGKILL);
    first.wait().unwrap();
    let resumed = run([arg("resume"), out.as_os_str()]);
    assert!(resumed.status.success(), "{}", describe(&resumed));
    assert!(
        status(&out).contains("finished (step 6000"),
        "{}",
        status(&out)
    );
}

#[test]
fn status_names_finished_stopped_failed_and_unstarted_variants() {
    let dir = fresh_dir("status");
    write_scene(&dir, "scene.ron", &swimmer(0.3, 100));
    // The plan of a 2 x 2 sweep: `--slurm` without `--submit` only writes it.
    let planned = robust_support::wormsim()
        .current_dir(&dir)
        .args([
            "sweep",
            "scene.ron",
            "--set",
            "solver.max_iterations=100,1",
            "--set",
            "time.duration=Periods(0.3),Periods(20.0)",
            "--out",
            "root",
            "--slurm",
        ])
        .output()
        .unwrap();
    assert!(planned.status.success(), "{}", describe(&planned));
    let stdout = String::from_utf8_lossy(&planned.stdout);
    assert!(stdout.contains("submit it with: sbatch "), "{stdout}");
    assert_eq!(stdout.matches("array task ").count(), 4, "{stdout}");

    let root = dir.join("root");
    let variant = |iterations: usize, periods: &str| {
        root.join(format!(
            "solver.max_iterations={iterations}/time.duration=Periods({periods})"
        ))
    };
    let finished = run([
        arg("run"),
        write_scene(&dir, "a.ron", &swimmer(0.3, 100)).as_os_str(),
        arg("--out"),
        variant(100, "0.3").as_os_str(),
    ]);
    assert!(finished.status.success(), "{}", describe(&finished));
    run_and_stop(
        &write_scene(&dir, "b.ron", &swimmer(20.0, 100)),
        &variant(100, "20.0"),
        &[],
    );
    let failed = run([
        arg("run"),
        write_scene(&dir, "c.ron", &swimmer(0.3, 1)).as_os_str(),
        arg("--out"),
        variant(1, "0.3").as_os_str(),
    ]);
    assert_eq!(failed.status.code(), Some(1), "{}", describe(&failed));

    let report = status(&root);
    let line = |label: &str| {
        report
            .lines()
            .find(|l| l.starts_with(label))
            .unwrap_or_else(|| panic!("no line for {label}: {report}"))
            .to_string()
    };
    let finished_line = line("solver.max_iterations=100/time.duration=Periods(0.3)");
    assert!(
        finished_line.contains("finished (step 90"),
        "{finished_line}"
    );
    let stopped = line("solver.max_iterations=100/time.duration=Periods(20.0)");
    assert!(
        stopped.contains("stopped at step") && stopped.contains("resumable"),
        "{stopped}"
    );
    let failed = line("solver.max_iterations=1/time.duration=Periods(0.3)");
    assert!(
        failed.contains("failed: step 1") && failed.contains("did not converge"),
        "{failed}"
    );
    let unstarted = line("solver.max_iterations=1/time.duration=Periods(20.0)");
    assert!(unstarted.ends_with("not started"), "{unstarted}");
    assert!(
        report.contains("4 runs: 1 finished, 1 stopped, 1 failed, 1 not started"),
        "{report}"
    );
}
