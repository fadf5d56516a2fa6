//! Runs that survive being stopped (the real binary, a 10-bead `Rpy` swimmer of 3000
//! steps with a part every 100 steps): killed with SIGKILL at a random moment after its
//! first checkpoint, or stopped by SIGINT or SIGTERM, a run keeps every closed part
//! readable, and resuming it completes a run whose data columns (all but
//! `wall_seconds`) are bit-identical to an uninterrupted run of the same scene.

mod robust_support;

use robust_support::*;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::Duration;
use wormsim::checkpoint;

/// 10 periods of 300 steps.
const PERIODS: f64 = 10.0;
const STEPS: u64 = 40_000;
/// How long a run may take to write its first checkpoint before the test calls it hung.
const HUNG: Duration = Duration::from_secs(300);
/// The stop comes at a random moment this long at most after the first checkpoint.
const LATEST_STOP: Duration = Duration::from_millis(500);

/// The uninterrupted run, made once for the tests of this file.
fn reference() -> &'static Path {
    static REFERENCE: OnceLock<PathBuf> = OnceLock::new();
    REFERENCE.get_or_init(|| {
        let dir = fresh_dir("reference");
        let scene = write_scene(&dir, "scene.ron", &small_swimmer(PERIODS));
        let out = dir.join("out");
        let output = run([arg("run"), scene.as_os_str(), arg("--out"), out.as_os_str()]);
        assert!(output.status.success(), "{}", describe(&output));
        out
    })
}

/// Start the small swimmer into `dir/out`; return the scene, the run directory and the
/// running child once its first checkpoint exists, after a further random delay.
fn start_and_wait(dir: &Path) -> (PathBuf, PathBuf, std::process::Child) {
    let scene = write_scene(dir, "scene.ron", &small_swimmer(PERIODS));
    let out = dir.join("out");
    let mut child = spawn([arg("run"), scene.as_os_str(), arg("--out"), out.as_os_str()]);
    wait_for(&checkpoint::path(&out), &mut child, HUNG);
    std::thread::sleep(random_delay(LATEST_STOP));
    let running = child.try_wait().map(|s| s.is_none()).unwrap_or(false);
    assert!(running, "the run ended before it could be stopped");
    (scene, out, child)
}

/// Every closed part of every table reads back.
fn assert_parts_readable(out: &Path) -> usize {
    let mut count = 0;
    for table in ["beads", "worms", "steps"] {
        for part in parts(&out.join(table)) {
            read_part(&part);
            count += 1;
        }
    }
    assert!(count >= 3, "{}: no closed parts", out.display());
    count
}

#[test]
fn a_run_killed_at_a_random_moment_resumes_bit_identically() {
    let dir = fresh_dir("killed");
    let (scene, out, mut child) = start_and_wait(&dir);
    child.kill().expect("SIGKILL");
    let status = child.wait().expect("wait");
    assert_eq!(status.code(), None, "killed by a signal, not exited");

    let closed = assert_parts_readable(&out);
    let saved = checkpoint::read(&out)
        .expect("a readable checkpoint")
        .expect("a checkpoint");
    assert!(!saved.finished);
    assert!(saved.snapshot.step < STEPS);
    eprintln!(
        "killed after checkpoint at step {}, {closed} closed parts, {} unfinished",
        saved.snapshot.step,
        temporary_files(&out).len()
    );

    let resumed = run([arg("resume"), out.as_os_str()]);
    assert!(resumed.status.success(), "{}", describe(&resumed));
    assert!(temporary_files(&out).is_empty());
    assert_same_data(reference(), &out);

    // A finished run: resume says so and succeeds; a plain run into it refuses.
    let again = run([arg("resume"), out.as_os_str()]);
    assert!(again.status.success(), "{}", describe(&again));
    assert!(
        String::from_utf8_lossy(&again.stdout).contains("the run is finished"),
        "{}",
        describe(&again)
    );
    let refused = run([arg("run"), scene.as_os_str(), arg("--out"), out.as_os_str()]);
    assert_eq!(refused.status.code(), Some(2), "{}", describe(&refused));
    assert!(String::from_utf8_lossy(&refused.stderr).contains("already holds a run"));
}

#[test]
fn sigint_and_sigterm_stop_cleanly_and_resume_bit_identically() {
    for (signal, code) in [("INT", 130), ("TERM", 143)] {
        let dir = fresh_dir(&format!("signal_{signal}"));
        let (scene, out, child) = start_and_wait(&dir);
        let sent = Command::new("kill")
            .args([format!("-{signal}"), child.id().to_string()])
            .status()
            .expect("kill");
        assert!(sent.success());
        let stopped = child.wait_with_output().expect("wait");
        assert_eq!(stopped.status.code(), Some(code), "{}", describe(&stopped));
        let message = String::from_utf8_lossy(&stopped.stderr);
        assert!(
            message.contains(&format!("stopped by SIG{signal}"))
                && message.contains(&format!("wormsim resume {}", out.display())),
            "{}",
            describe(&stopped)
        );

        // Everything is closed and the checkpoint covers exactly what was written.
        assert!(temporary_files(&out).is_empty());
        assert_parts_readable(&out);
        let saved = checkpoint::read(&out)
            .expect("a readable checkpoint")
            .expect("a checkpoint");
        assert!(!saved.finished && saved.snapshot.step < STEPS);
        let steps = read_table(&out.join("steps"));
        assert_eq!(column_max(&steps, "step"), saved.snapshot.step);
        assert_eq!(steps["step"].len() as u64, saved.snapshot.step);

        let resumed = if signal == "INT" {
            run([arg("resume"), out.as_os_str()])
        } else {
            // `run --resume` with an edited scene file continues the stored scene.
            write_scene(&dir, "scene.ron", &small_swimmer(1.0));
            let resumed = run([
                arg("run"),
                scene.as_os_str(),
                arg("--out"),
                out.as_os_str(),
                arg("--resume"),
            ]);
            assert!(
                String::from_utf8_lossy(&resumed.stderr).contains("differs"),
                "{}",
                describe(&resumed)
            );
            resumed
        };
        assert!(resumed.status.success(), "{}", describe(&resumed));
        assert_same_data(reference(), &out);
    }
}
