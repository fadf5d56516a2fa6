//! Runs that fail well and runs that repeat (the real binary): the same scene gives
//! bit-identical data with one thread and with two; a step too large for the solver and
//! a bead entering a pillar stop with exit code 1 and an error naming the step, time,
//! stage, place and value, the output closed and readable up to the last sound step; an
//! unwritable output location is refused before any work; peak memory does not grow with
//! the frames written.

mod robust_support;

use robust_support::*;
use std::path::Path;

/// `worms` free swimmers on a grid (4 to a row, 40 apart in x, 12 apart in y), 40 steps,
/// a frame every 5 steps: with 20 worms, 300 beads, past the size where `Rpy` sums its
/// rows on the rayon pool.
fn swimmer_grid(worms: usize) -> String {
    let worm = |i: usize| {
        format!(
            "(beads: 15, bending: WormNumber(22.6), \
             gait: Wave((amplitude_times_length: 8.25, wavelengths_per_body: 0.75, phase: {phase:?})), \
             placement: (head: ({x:?}, {y:?}, 0.0), heading_degrees: 0.0)),",
            phase = 0.3 * i as f64,
            x = 40.0 * (i % 4) as f64,
            y = 12.0 * (i / 4) as f64,
        )
    };
    let worms: String = (0..worms).map(worm).collect();
    format!(
        "Scene(
    name: \"grid\",
    worms: [{worms}],
    hydrodynamics: Rpy,
    time: (step: StepsPerPeriod(4000), duration: Time(0.01)),
    output: (frame_interval: Steps(5), frames_per_part: 4),
)
"
    )
}

fn run_scene(scene: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut command = wormsim();
    command
        .arg("run")
        .arg(scene)
        .arg("--out")
        .arg(out)
        .args(extra);
    command.output().expect("run wormsim")
}

#[test]
fn runs_repeat_bit_identically_with_one_and_two_threads() {
    let dir = fresh_dir("determinism");
    let scene = write_scene(&dir, "grid.ron", &swimmer_grid(20));
    let outs = [("two_a", "2"), ("two_b", "2"), ("one", "1")].map(|(name, threads)| {
        let out = dir.join(name);
        let output = run_scene(&scene, &out, &["--threads", threads]);
        assert!(output.status.success(), "{}", describe(&output));
        out
    });
    let beads = read_table(&outs[0].join("beads"));
    assert_eq!(
        beads["bead"].len(),
        300 * 9,
        "300 beads, frames 0, 5, .., 40"
    );
    assert_same_data(&outs[0], &outs[1]);
    assert_same_data(&outs[0], &outs[2]);
}

/// The step number of "error: step N (t = ...)".
fn failed_step(stderr: &str) -> u64 {
    let rest = stderr
        .split("error: step ")
        .nth(1)
        .unwrap_or_else(|| panic!("no failed step in: {stderr}"));
    let digits: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
    digits.parse().unwrap_or_else(|e| panic!("{e}: {stderr}"))
}

/// A failed run: exit code 1, the output readable and ending with the step before the
/// failed one. Returns stderr and the failed step.
fn assert_failed_cleanly(output: &std::process::Output, out: &Path) -> (String, u64) {
    assert_eq!(output.status.code(), Some(1), "{}", describe(output));
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    let step = failed_step(&stderr);
    assert!(step > 1, "{stderr}");
    assert!(temporary_files(out).is_empty());
    let tables = read_run(out);
    assert_eq!(column_max(&tables["steps"], "step"), step - 1, "{stderr}");
    assert_eq!(tables["steps"]["step"].len() as u64, step - 1);
    (stderr, step)
}

#[test]
fn a_step_too_large_for_the_solver_stops_with_readable_output() {
    let dir = fresh_dir("too_large");
    // dt is 1.44 times the stability estimate: validation lets it through (it rejects
    // beyond 1.5), the run goes unstable within a few dozen steps.
    let text = shipped_scene("free_swimmer.ron")
        .replace("scheme: Bdf2", "scheme: Ab2")
        .replace("StepsPerPeriod(300)", "StepsPerPeriod(2900)")
        .replace(
            "frame_interval: PerPeriod(20), frames_per_part: 100",
            "frame_interval: Steps(1), frames_per_part: 4",
        );
    let scene = write_scene(&dir, "scene.ron", &text);
    let out = dir.join("out");
    let output = run_scene(&scene, &out, &[]);
    let (stderr, step) = assert_failed_cleanly(&output, &out);
    for expected in [
        "(t = ",
        "stage Constraint",
        "did not converge",
        "max |g_j|/dL = ",
        ", worm 0 link ",
    ] {
        assert!(stderr.contains(expected), "{expected:?} in {stderr}");
    }
    let beads = read_table(&out.join("beads"));
    assert_eq!(column_max(&beads, "step"), step - 1, "a frame every step");

    // The failure is the scene's, not chance: resuming fails again at the same step.
    let again = run([arg("resume"), out.as_os_str()]);
    assert_eq!(again.status.code(), Some(1), "{}", describe(&again));
    assert_eq!(failed_step(&String::from_utf8_lossy(&again.stderr)), step);
}

#[test]
fn a_bead_entering_a_pillar_stops_the_run_naming_bead_and_pillar() {
    let dir = fresh_dir("pillar");
    // A pillar in the swimmer's path and a barrier too weak to hold it off.
    let text = shipped_scene("free_swimmer.ron")
        .replace(
            "    hydrodynamics: Rpy,",
            "    pillars: [At(center: (5.5, 0.0, 0.0), radius: 4.0)],\n    \
             barrier: (strength: 1e-6),\n    hydrodynamics: Rpy,",
        )
        .replace(
            "frame_interval: PerPeriod(20), frames_per_part: 100",
            "frame_interval: Steps(100), frames_per_part: 10",
        );
    let scene = write_scene(&dir, "scene.ron", &text);
    let out = dir.join("out");
    let output = run_scene(&scene, &out, &[]);
    let (stderr, _) = assert_failed_cleanly(&output, &out);
    for expected in [
        "stage Hydrodynamics",
        "entered pillar 0",
        "max(a, R) = 4.000000",
        ", worm 0 bead ",
    ] {
        assert!(stderr.contains(expected), "{expected:?} in {stderr}");
    }
    let distance: f64 = stderr
        .split("centre distance ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no distance in {stderr}"));
    assert!(distance < 4.0, "{stderr}");
    assert!(read_table(&out.join("pillars"))["pillar"].len() > 1);
}

#[test]
fn an_unwritable_output_location_is_refused_before_any_step() {
    let dir = fresh_dir("unwritable");
    let scene = write_scene(&dir, "scene.ron", &small_swimmer(0.1));
    // A regular file where the output's parent directory should be: no user, root
    // included, can create a directory under it.
    let blocker = dir.join("blocker");
    std::fs::write(&blocker, b"not a directory").expect("write blocker");
    let out = blocker.join("out");
    let output = run_scene(&scene, &out, &[]);
    assert_eq!(output.status.code(), Some(2), "{}", describe(&output));
    assert!(
        String::from_utf8_lossy(&output.stderr).contains("not writable"),
        "{}",
        describe(&output)
    );
}

/// The "memory: peak resident X MiB" line of a run's summary, in MiB.
fn peak_mib(output: &std::process::Output) -> f64 {
    let stdout = String::from_utf8_lossy(&output.stdout);
    stdout
        .lines()
        .find_map(|l| l.strip_prefix("memory: peak resident "))
        .and_then(|l| l.strip_suffix(" MiB"))
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no peak memory in {stdout}"))
}

#[test]
fn peak_memory_does_not_grow_with_the_frames_written() {
    let dir = fresh_dir("memory");
    let peaks = [2.0, 10.0].map(|periods| {
        // A frame every step, parts of 1000 frames: the 10-period run writes 40000
        // frames (400000 bead rows, about 54 MB of values), the 2-period run 8000.
        let text = small_swimmer(periods).replace(
            "frame_interval: Steps(20), frames_per_part: 50",
            "frame_interval: Steps(1), frames_per_part: 1000",
        );
        let scene = write_scene(&dir, &format!("p{periods}.ron"), &text);
        let output = run_scene(&scene, &dir.join(format!("out{periods}")), &[]);
        assert!(output.status.success(), "{}", describe(&output));
        peak_mib(&output)
    });
    eprintln!(
        "peak resident: 2 periods {} MiB, 10 periods {} MiB",
        peaks[0], peaks[1]
    );
    // Keeping the extra 32000 frames would add over 40 MiB.
    assert!(peaks[1] < peaks[0] + 2.0, "{peaks:?}");
}
