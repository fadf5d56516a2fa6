//! What a careful but hostile user tries (the real binary), listed in one table,
//! [`CASES`]: a run directory copied from a fixture (a stopped run, a finished run, or
//! none), tampered with, then one command, which must end with the expected exit code
//! and say the expected words. Every case also holds that nothing panicked and that a
//! refusal (any exit code but 0) changed no file of the run directory. To add a case,
//! add one line. The cases that need a process running alongside (two writers, a sweep
//! killed with SIGKILL) and a full standard output follow the table.

mod robust_support;

use arrow_array::{BooleanArray, UInt32Array};
use robust_support::*;
use std::collections::BTreeMap;
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant, SystemTime};
use wormsim::checkpoint;

/// How long a fixture run may take to reach the point a test waits for.
const HUNG: Duration = Duration::from_secs(300);

/// The run directory a case starts from.
#[derive(Clone, Copy)]
enum Fixture {
    /// An empty directory.
    None,
    /// [`stopped`]: a run stopped by SIGTERM after its tenth beads part.
    Stopped,
    /// [`finished`]: a finished run of 2 periods, 7 parts a table.
    Finished,
    /// [`bodies`]: a finished FCM run with a held pillar, two spheres and flow output.
    Bodies,
}

/// One hostile input.
struct Case {
    name: &'static str,
    fixture: Fixture,
    /// What the user does to the copied run directory first.
    tamper: fn(&Path),
    /// The command; `RUN` is the copied run directory, `OTHER` a finished run of another
    /// scene, `SCENE` the shipped free swimmer, `FCM` an FCM scene.
    args: &'static [&'static str],
    code: i32,
    /// Words the command's stdout or stderr must hold.
    says: &'static [&'static str],
    /// A further check of the run directory afterwards.
    then: fn(&Path),
}

const HALVINGS_32: &[&str] = &["check", "SCENE", "--set", "solver.max_halvings=32"];
const SPLICE: &str = "worms[0].gait.frequency=2.0), bending: WormNumber(5.0";

#[rustfmt::skip]
const CASES: &[Case] = &[
    // resume trusts nothing it reads
    Case { name: "closed part deleted", fixture: Fixture::Stopped, tamper: |r| remove(r, "beads", 1), args: &["resume", "RUN"], code: 2, says: &["part-00001.parquet: missing", "--overwrite"], then: nothing },
    Case { name: "beads part truncated", fixture: Fixture::Stopped, tamper: |r| truncate(r, "beads", 2), args: &["resume", "RUN"], code: 2, says: &["beads/part-00002.parquet: not readable Parquet"], then: nothing },
    Case { name: "worms part truncated", fixture: Fixture::Stopped, tamper: |r| truncate(r, "worms", 0), args: &["resume", "RUN"], code: 2, says: &["worms/part-00000.parquet: not readable Parquet"], then: nothing },
    Case { name: "steps part truncated", fixture: Fixture::Stopped, tamper: |r| truncate(r, "steps", 3), args: &["resume", "RUN"], code: 2, says: &["steps/part-00003.parquet: not readable Parquet"], then: nothing },
    Case { name: "part of another run copied in", fixture: Fixture::Stopped, tamper: |r| foreign_part(r, "worms", 1), args: &["resume", "RUN"], code: 2, says: &["worms/part-00001.parquet: written by another scene"], then: nothing },
    Case { name: "checkpoint of another scene", fixture: Fixture::Stopped, tamper: foreign_checkpoint, args: &["resume", "RUN"], code: 2, says: &["written by another scene than the checkpoint's"], then: nothing },
    Case { name: "checkpoint counters edited", fixture: Fixture::Stopped, tamper: edit_frames_written, args: &["resume", "RUN"], code: 2, says: &["damaged or was edited"], then: nothing },
    Case { name: "checkpoint truncated", fixture: Fixture::Stopped, tamper: truncate_checkpoint, args: &["resume", "RUN"], code: 2, says: &["damaged or was edited"], then: nothing },
    Case { name: "copied part beyond the checkpoint", fixture: Fixture::Stopped, tamper: |r| copy_part(r, "beads", 0, 99), args: &["resume", "RUN"], code: 2, says: &["part 99 is not counted by the checkpoint", "not after the checkpoint's step"], then: nothing },
    Case { name: "run --resume checks the same", fixture: Fixture::Stopped, tamper: |r| remove(r, "steps", 0), args: &["run", "SCENE", "--out", "RUN", "--resume"], code: 2, says: &["steps/part-00000.parquet: missing"], then: nothing },
    Case { name: "finished run with a part deleted", fixture: Fixture::Finished, tamper: |r| remove(r, "worms", 3), args: &["resume", "RUN"], code: 2, says: &["worms/part-00003.parquet: missing"], then: nothing },
    Case { name: "pillars part truncated", fixture: Fixture::Bodies, tamper: |r| truncate(r, "pillars", 0), args: &["resume", "RUN"], code: 2, says: &["pillars/part-00000.parquet: not readable Parquet"], then: nothing },
    Case { name: "spheres part truncated", fixture: Fixture::Bodies, tamper: |r| truncate(r, "spheres", 0), args: &["resume", "RUN"], code: 2, says: &["spheres/part-00000.parquet: not readable Parquet"], then: nothing },
    Case { name: "flow part truncated", fixture: Fixture::Bodies, tamper: |r| truncate(r, "flow", 0), args: &["resume", "RUN"], code: 2, says: &["flow/part-00000.parquet: not readable Parquet"], then: nothing },
    Case { name: "finished run, untouched", fixture: Fixture::Finished, tamper: nothing, args: &["resume", "RUN"], code: 0, says: &["the run is finished"], then: nothing },
    Case { name: "unfinished .tmp part is cleared", fixture: Fixture::Stopped, tamper: stray_tmp_part, args: &["resume", "RUN"], code: 0, says: &["removed 1 file(s) written after the checkpoint", "done: 12000 steps"], then: no_tmp_parts },
    // analyze and render read only whole runs
    Case { name: "analyze: a worms part deleted", fixture: Fixture::Finished, tamper: |r| remove(r, "worms", 5), args: &["analyze", "RUN"], code: 2, says: &["50 frame(s) missing from worms/", "--allow-gaps"], then: no_analysis },
    Case { name: "analyze: a steps part deleted", fixture: Fixture::Finished, tamper: |r| remove(r, "steps", 2), args: &["analyze", "RUN"], code: 2, says: &["100 step(s) missing from steps/"], then: no_analysis },
    Case { name: "analyze --allow-gaps warns", fixture: Fixture::Finished, tamper: |r| remove(r, "worms", 5), args: &["analyze", "RUN", "--allow-gaps"], code: 0, says: &["warning: run .: 50 frame(s) missing"], then: analysis_counts_50_missing_frames },
    Case { name: "analyze: an unfinished run", fixture: Fixture::Stopped, tamper: nothing, args: &["analyze", "RUN"], code: 0, says: &["note: run . is unfinished"], then: analysis_says_unfinished },
    Case { name: "render: a worms part deleted", fixture: Fixture::Finished, tamper: |r| remove(r, "worms", 5), args: &["render", "RUN"], code: 2, says: &["50 frame(s) missing"], then: nothing },
    // numbers in range before anything is built
    Case { name: "FCM in a 10000^3 box (the report's)", fixture: Fixture::None, tamper: nothing, args: &["check", "FCM", "--set", "periodic_box=(10000.0, 10000.0, 10000.0)", "--set", "hydrodynamics=Fcm(())"], code: 2, says: &["hydrodynamics: not built", "the run needs about"], then: nothing },
    Case { name: "FCM grid whose size overflows", fixture: Fixture::None, tamper: nothing, args: &["check", "FCM", "--set", "periodic_box=(1e6, 1e6, 1e6)", "--set", "hydrodynamics=Fcm(())"], code: 2, says: &["hydrodynamics: not built", "the run needs about"], then: nothing },
    Case { name: "FCM grid of a 1e300 box: run", fixture: Fixture::None, tamper: nothing, args: &["run", "FCM", "--out", "RUN", "--set", "periodic_box=(1e300, 1e300, 1e300)"], code: 2, says: &["periodic_box[0] = 1e300: must be at most 1e6 times the smallest particle radius (1)"], then: nothing },
    Case { name: "threads beyond the cap: run", fixture: Fixture::None, tamper: nothing, args: &["run", "SCENE", "--out", "RUN", "--threads", "99999999999"], code: 2, says: &["--threads = 99999999999: must be between 1 and"], then: nothing },
    Case { name: "threads beyond the cap: resume", fixture: Fixture::Stopped, tamper: nothing, args: &["resume", "RUN", "--threads", "99999999999"], code: 2, says: &["--threads = 99999999999"], then: nothing },
    Case { name: "threads beyond the cap: sweep", fixture: Fixture::None, tamper: nothing, args: &["sweep", "SCENE", "--out", "RUN", "--set", "worms[0].bending.WormNumber=15.0,20.0", "--threads", "99999999999"], code: 2, says: &["--threads = 99999999999"], then: nothing },
    Case { name: "halvings that would wrap", fixture: Fixture::None, tamper: nothing, args: HALVINGS_32, code: 2, says: &["solver.max_halvings = 32: must be at most 16"], then: nothing },
    Case { name: "halvings of 40", fixture: Fixture::None, tamper: nothing, args: &["check", "SCENE", "--set", "solver.max_halvings=40"], code: 2, says: &["solver.max_halvings = 40"], then: nothing },
    Case { name: "halvings at the cap pass", fixture: Fixture::None, tamper: nothing, args: &["check", "SCENE", "--set", "solver.max_halvings=16"], code: 0, says: &["resolved settings"], then: nothing },
    Case { name: "a frequency whose period overflows", fixture: Fixture::None, tamper: nothing, args: &["check", "SCENE", "--set", "worms[0].gait.frequency=1e-310"], code: 2, says: &["worms[0].gait.frequency = the period 1/f = inf"], then: nothing },
    Case { name: "steps per period giving dt = 0", fixture: Fixture::None, tamper: nothing, args: &["check", "SCENE", "--set", "worms[0].gait.frequency=1e308", "--set", "time.step=StepsPerPeriod(1000000000000000000)"], code: 2, says: &["time.step = dt = 0"], then: nothing },
    // one --set, one field
    Case { name: "--set splicing a second field", fixture: Fixture::None, tamper: nothing, args: &["check", "SCENE", "--set", SPLICE], code: 2, says: &["is not one RON value"], then: nothing },
    Case { name: "--set hiding a comment", fixture: Fixture::None, tamper: nothing, args: &["check", "SCENE", "--set", "worms[0].gait.frequency=2.0 // x"], code: 2, says: &["holds a comment"], then: nothing },
    Case { name: "--set of two values", fixture: Fixture::None, tamper: nothing, args: &["check", "SCENE", "--set", "time.duration=Periods(2.0) Periods(3.0)"], code: 2, says: &["is not one RON value"], then: nothing },
    // a sweep never runs two writers on one directory
    Case { name: "sweep with a repeated value", fixture: Fixture::None, tamper: nothing, args: &["sweep", "SCENE", "--out", "RUN", "--set", "worms[0].bending.WormNumber=15.0,20.0,15.0"], code: 2, says: &["worms.0.bending.WormNumber=15.0 appears more than once"], then: nothing },
];

#[test]
fn every_hostile_input_gets_a_clear_answer() {
    let root = fresh_dir("cases");
    let mut failures = Vec::new();
    for (index, case) in CASES.iter().enumerate() {
        let run_dir = root.join(format!("case{index}"));
        match case.fixture {
            Fixture::None => {}
            Fixture::Stopped => copy_dir(stopped(), &run_dir),
            Fixture::Finished => copy_dir(finished().0, &run_dir),
            Fixture::Bodies => copy_dir(bodies(), &run_dir),
        }
        (case.tamper)(&run_dir);
        let before = listing(&run_dir);
        let args: Vec<OsString> = case.args.iter().map(|a| substitute(a, &run_dir)).collect();
        let output = wormsim().args(&args).output().expect("run wormsim");
        let text = describe(&output);
        let mut problems = Vec::new();
        if output.status.code() != Some(case.code) {
            problems.push(format!(
                "exit code {:?}, expected {}",
                output.status.code(),
                case.code
            ));
        }
        for words in case.says {
            if !text.contains(words) {
                problems.push(format!("does not say {words:?}"));
            }
        }
        if text.contains("panicked") {
            problems.push("panicked".into());
        }
        if case.code != 0 && listing(&run_dir) != before {
            problems.push("the refusal changed the run directory".into());
        }
        if problems.is_empty()
            && let Err(e) = std::panic::catch_unwind(|| (case.then)(&run_dir))
        {
            let message = e
                .downcast_ref::<String>()
                .map(String::as_str)
                .or_else(|| e.downcast_ref::<&str>().copied())
                .unwrap_or("a panic");
            problems.push(format!("the check afterwards failed: {message}"));
        }
        if !problems.is_empty() {
            failures.push(format!("{}: {}\n{text}", case.name, problems.join("; ")));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

/// Expand the placeholders of a case's argument.
fn substitute(arg: &str, run_dir: &Path) -> OsString {
    match arg {
        "RUN" => run_dir.into(),
        "OTHER" => finished().1.into(),
        "SCENE" => manifest_path("scenes/free_swimmer.ron").into(),
        // The exact grid is what these cases size (the scene's own fast split sizes its
        // coarse grid from the bead, not the box).
        "FCM" => manifest_path("scenes/fcm/free_swimmer_box_1.5L.ron").into(),
        other => other.into(),
    }
}

fn manifest_path(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(relative)
}

/// The small swimmer of `periods` periods run to its end in `dir/out`.
fn finished_run(dir: &Path, periods: f64) -> PathBuf {
    let scene = write_scene(dir, "scene.ron", &small_swimmer(periods));
    let out = dir.join("out");
    let output = run([arg("run"), scene.as_os_str(), arg("--out"), out.as_os_str()]);
    assert!(output.status.success(), "{}", describe(&output));
    out
}

/// A finished run of 2 periods (600 steps, a part every 100: 7 parts of frames, 6 of
/// steps) and a finished run of another scene (1 period).
fn finished() -> (&'static Path, &'static Path) {
    static RUNS: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    let (a, b) = RUNS.get_or_init(|| {
        (
            finished_run(&fresh_dir("finished"), 2.0),
            finished_run(&fresh_dir("other"), 1.0),
        )
    });
    (a, b)
}

/// `tests/scenes/bodies.ron` run to its end: every table a run can write, one part each.
fn bodies() -> &'static Path {
    static RUN: OnceLock<PathBuf> = OnceLock::new();
    RUN.get_or_init(|| {
        let dir = fresh_dir("bodies");
        let scene = manifest_path("tests/scenes/bodies.ron");
        let out = dir.join("out");
        let output = run([arg("run"), scene.as_os_str(), arg("--out"), out.as_os_str()]);
        assert!(output.status.success(), "{}", describe(&output));
        out
    })
}

/// The small swimmer of 40 periods (12000 steps) stopped by SIGTERM once its tenth
/// beads part (steps 900 to 1000, past the third period) is closed.
fn stopped() -> &'static Path {
    static RUN: OnceLock<PathBuf> = OnceLock::new();
    RUN.get_or_init(|| {
        let dir = fresh_dir("stopped");
        let scene = write_scene(&dir, "scene.ron", &small_swimmer(40.0));
        let out = dir.join("out");
        let mut child = spawn([arg("run"), scene.as_os_str(), arg("--out"), out.as_os_str()]);
        wait_for(&out.join("beads/part-00009.parquet"), &mut child, HUNG);
        signal(&child, libc::SIGTERM);
        let output = child.wait_with_output().expect("wait for the run");
        assert_eq!(output.status.code(), Some(143), "{}", describe(&output));
        out
    })
}

fn signal(child: &Child, signal: i32) {
    let pid = i32::try_from(child.id()).expect("a pid fits i32");
    // SAFETY: kill(2) with plain integers.
    assert_eq!(unsafe { libc::kill(pid, signal) }, 0);
}

/// Copy the directory tree `from` to `to`.
fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("create the copy");
    for entry in std::fs::read_dir(from).expect("list the fixture") {
        let path = entry.expect("an entry").path();
        let target = to.join(path.file_name().expect("a name"));
        if path.is_dir() {
            copy_dir(&path, &target);
        } else {
            std::fs::copy(&path, &target).expect("copy a file");
        }
    }
}

/// Every file below `dir` (the lock file aside) with its length and modification time.
fn listing(dir: &Path) -> BTreeMap<PathBuf, (u64, SystemTime)> {
    let mut files = BTreeMap::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return files;
    };
    for entry in entries {
        let path = entry.expect("an entry").path();
        if path.is_dir() {
            files.extend(listing(&path));
        } else if !path.ends_with(wormsim::run_lock::LOCK_FILE) {
            let meta = std::fs::metadata(&path).expect("metadata");
            files.insert(path, (meta.len(), meta.modified().expect("mtime")));
        }
    }
    files
}

fn part(run_dir: &Path, table: &str, number: usize) -> PathBuf {
    run_dir
        .join(table)
        .join(format!("part-{number:05}.parquet"))
}

fn nothing(_: &Path) {}

fn remove(run_dir: &Path, table: &str, number: usize) {
    std::fs::remove_file(part(run_dir, table, number)).expect("remove a part");
}

/// Cut a part to half its length.
fn truncate(run_dir: &Path, table: &str, number: usize) {
    let path = part(run_dir, table, number);
    let file = std::fs::OpenOptions::new()
        .write(true)
        .open(&path)
        .expect("open a part");
    let length = file.metadata().expect("metadata").len();
    file.set_len(length / 2).expect("truncate a part");
}

fn copy_part(run_dir: &Path, table: &str, from: usize, to: usize) {
    std::fs::copy(part(run_dir, table, from), part(run_dir, table, to)).expect("copy a part");
}

/// Put the other scene's part in place of this run's.
fn foreign_part(run_dir: &Path, table: &str, number: usize) {
    std::fs::copy(
        part(finished().1, table, number),
        part(run_dir, table, number),
    )
    .expect("copy a foreign part");
}

fn foreign_checkpoint(run_dir: &Path) {
    std::fs::copy(checkpoint::path(finished().1), checkpoint::path(run_dir))
        .expect("copy a foreign checkpoint");
}

/// Add 50 to the checkpoint's frames written (as if to make resume number frames on).
fn edit_frames_written(run_dir: &Path) {
    let path = checkpoint::path(run_dir);
    let text = std::fs::read_to_string(&path).expect("read the checkpoint");
    let (head, rest) = text.split_once("frames_written: ").expect("frames_written");
    let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
    let edited: u64 = digits.parse::<u64>().expect("a count") + 50;
    let text = format!("{head}frames_written: {edited}{}", &rest[digits.len()..]);
    std::fs::write(&path, text).expect("write the checkpoint");
}

/// Drop the checkpoint's last line (its checksum).
fn truncate_checkpoint(run_dir: &Path) {
    let path = checkpoint::path(run_dir);
    let text = std::fs::read_to_string(&path).expect("read the checkpoint");
    let body = text.trim_end().rsplit_once('\n').expect("lines").0;
    std::fs::write(&path, body).expect("write the checkpoint");
}

/// An unfinished part, as a run killed while writing leaves one.
fn stray_tmp_part(run_dir: &Path) {
    let path = run_dir.join("beads").join("part-00099.parquet.tmp");
    std::fs::write(path, b"PAR1 half a part").expect("write a .tmp part");
}

fn no_tmp_parts(run_dir: &Path) {
    assert!(temporary_files(run_dir).is_empty());
    let saved = checkpoint::read(run_dir)
        .expect("read")
        .expect("a checkpoint");
    assert!(saved.finished);
}

fn no_analysis(run_dir: &Path) {
    assert!(!run_dir.join("analysis.parquet").exists());
}

/// A column of the run's `analysis.parquet`.
fn analysis_column<T: Clone + 'static>(run_dir: &Path, name: &str) -> T {
    let batches = read_part(&run_dir.join("analysis.parquet"));
    let column = batches[0]
        .column_by_name(name)
        .unwrap_or_else(|| panic!("no {name}"));
    column
        .as_any()
        .downcast_ref::<T>()
        .unwrap_or_else(|| panic!("{name}: unexpected type"))
        .clone()
}

fn analysis_counts_50_missing_frames(run_dir: &Path) {
    assert_eq!(
        analysis_column::<UInt32Array>(run_dir, "missing_frames").value(0),
        50
    );
    assert_eq!(
        analysis_column::<UInt32Array>(run_dir, "missing_steps").value(0),
        0
    );
    assert!(analysis_column::<BooleanArray>(run_dir, "finished").value(0));
}

fn analysis_says_unfinished(run_dir: &Path) {
    assert!(!analysis_column::<BooleanArray>(run_dir, "finished").value(0));
    assert_eq!(
        analysis_column::<UInt32Array>(run_dir, "missing_frames").value(0),
        0
    );
}

/// Wait until `dir` can be locked (no process holds it); false if `limit` passes first.
fn wait_unlocked(dir: &Path, limit: Duration) -> bool {
    let start = Instant::now();
    while start.elapsed() < limit {
        if wormsim::run_lock::holder(dir).is_none() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

/// A run being written is not written by a second process: `resume` and
/// `run --overwrite` of its directory are refused, naming the writer, and change nothing.
#[test]
fn a_run_being_written_gets_no_second_writer() {
    let dir = fresh_dir("two_writers");
    let scene = write_scene(&dir, "scene.ron", &small_swimmer(400.0));
    let out = dir.join("out");
    let mut child = spawn([arg("run"), scene.as_os_str(), arg("--out"), out.as_os_str()]);
    wait_for(&checkpoint::path(&out), &mut child, HUNG);
    let writer = format!("pid {}", child.id());
    for args in [
        vec![arg("resume"), out.as_os_str()],
        vec![
            arg("run"),
            scene.as_os_str(),
            arg("--out"),
            out.as_os_str(),
            arg("--overwrite"),
        ],
    ] {
        let output = wormsim().args(&args).output().expect("run wormsim");
        assert_eq!(output.status.code(), Some(2), "{}", describe(&output));
        let text = describe(&output);
        assert!(
            text.contains("another process is writing this run") && text.contains(&writer),
            "{text}"
        );
        assert!(out.join("beads/part-00000.parquet").exists(), "{text}");
    }
    signal(&child, libc::SIGTERM);
    let output = child.wait_with_output().expect("wait for the run");
    assert_eq!(output.status.code(), Some(143), "{}", describe(&output));
}

/// A sweep killed by SIGKILL (no chance to pass a signal on) leaves no run going: each
/// variant's run gets SIGTERM from the kernel, checkpoints and lets go of its directory.
#[test]
fn the_runs_of_a_killed_sweep_stop() {
    let dir = fresh_dir("killed_sweep");
    let scene = write_scene(&dir, "scene.ron", &small_swimmer(400.0));
    let root = dir.join("sweep");
    let mut sweep = wormsim()
        .args([
            arg("sweep"),
            scene.as_os_str(),
            arg("--out"),
            root.as_os_str(),
        ])
        .args([
            "--set",
            "worms[0].bending.WormNumber=15.0,20.0",
            "--jobs",
            "2",
            "--threads",
            "1",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start the sweep");
    let variants = [
        "worms.0.bending.WormNumber=15.0",
        "worms.0.bending.WormNumber=20.0",
    ]
    .map(|label| root.join(label));
    for variant in &variants {
        wait_for(&checkpoint::path(variant), &mut sweep, HUNG);
    }
    signal(&sweep, libc::SIGKILL);
    sweep.wait().expect("reap the sweep");
    for variant in &variants {
        // A run asked to stop finishes its step and closes its parts within a second;
        // one left going would hold its lock for minutes.
        assert!(
            wait_unlocked(variant, Duration::from_secs(20)),
            "{}: its run outlived the sweep",
            variant.display()
        );
        let saved = checkpoint::read(variant)
            .expect("read")
            .expect("a checkpoint");
        assert!(!saved.finished, "{}", variant.display());
        assert!(temporary_files(variant).is_empty(), "{}", variant.display());
    }
}

/// A run whose standard output is full (`> /dev/full`) finishes its data, then exits 3
/// saying so, instead of panicking in the summary.
#[test]
fn a_full_standard_output_ends_the_run_cleanly_after_its_data() {
    let dir = fresh_dir("full_stdout");
    let scene = write_scene(&dir, "scene.ron", &small_swimmer(0.5));
    let out = dir.join("out");
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .expect("/dev/full");
    let output = wormsim()
        .args([arg("run"), scene.as_os_str(), arg("--out"), out.as_os_str()])
        .stdout(full)
        .output()
        .expect("run wormsim");
    let text = describe(&output);
    assert_eq!(output.status.code(), Some(3), "{text}");
    assert!(
        text.contains("cannot write to standard output") && !text.contains("panicked"),
        "{text}"
    );
    let saved = checkpoint::read(&out).expect("read").expect("a checkpoint");
    assert!(saved.finished, "{text}");
    assert_eq!(column_max(&read_table(&out.join("steps")), "step"), 150);
}
