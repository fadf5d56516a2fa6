//! `--set` overrides and `wormsim sweep` through the real binary on real files: a field
//! replaced, a defaulted field inserted, a variant written by its name; an unknown field
//! and an invalid value reported against their `--set` argument; the edited scene stored
//! in the checkpoint; a 2 x 2 sweep (one field from the scene's `sweep` block, one from
//! the command line) that runs four variants, skips them all on a second start without
//! touching a file, resumes an unfinished one, and reads back in polars as one frame
//! with two numeric partition columns (tests/python/check_sweep.py).

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::SystemTime;

/// Six beads, 30 steps; `bead_radius` is left at its default.
const SCENE: &str = r#"Scene(
    name: "tiny",
    worms: [
        (
            beads: 6,
            bending: WormNumber(20.0),
            gait: Wave((amplitude_times_length: 8.0, wavelengths_per_body: 0.75)),
        ),
    ],
    pillars: [At(center: (0.0, 30.0, 0.0), radius: 2.0)],
    hydrodynamics: Rpy,
    time: (step: StepsPerPeriod(30), duration: Periods(1.0)),
    output: (frame_interval: Steps(10), frames_per_part: 2),
    sweep: [(field: "worms[0].bending.WormNumber", values: [11.3, 15.1])],
)
"#;

/// A fresh directory holding `scene.ron`.
fn workspace(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("sweep")
        .join(name);
    if dir.exists() {
        std::fs::remove_dir_all(&dir).unwrap();
    }
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("scene.ron"), SCENE).unwrap();
    dir
}

/// Run the binary in `dir`: exit code, stdout, stderr.
fn wormsim(dir: &Path, args: &[&str]) -> (i32, String, String) {
    let output = Command::new(env!("CARGO_BIN_EXE_wormsim"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    (
        output.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&output.stdout).into_owned(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

#[test]
fn set_replaces_inserts_and_writes_variants() {
    let dir = workspace("set_check");
    let (code, out, err) = wormsim(
        &dir,
        &[
            "check",
            "scene.ron",
            "--set",
            "worms.0.beads=8",
            "--set",
            "worms[0].bead_radius=0.9",
            "--set",
            "worms[0].bending.Modulus=100",
        ],
    );
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("worm 0: N = 8, a = 0.9,"), "{out}");
    assert!(out.contains("K_b = 1.000000e2"), "{out}");
}

#[test]
fn set_errors_name_the_argument() {
    let dir = workspace("set_errors");
    let cases = [
        (
            "worms[0].bead_radus=0.9",
            "--set worms[0].bead_radus=0.9: worms[0]: unknown field `bead_radus` (did you mean `bead_radius`?)",
        ),
        (
            "pillars[0].radius=-1.0",
            "--set pillars[0].radius=-1.0: pillars[0].radius = -1: must be a finite number greater than zero",
        ),
        (
            "pillars[0].radius",
            "--set pillars[0].radius: expected FIELD=VALUE",
        ),
        ("=1.0", "--set =1.0: the field path is empty"),
        ("fluid.viscosity=2.0", "`fluid` is not written in scene.ron"),
    ];
    for (argument, expected) in cases {
        let (code, out, err) = wormsim(&dir, &["check", "scene.ron", "--set", argument]);
        assert_eq!(code, 2, "{argument}: {out}{err}");
        assert!(err.contains(expected), "{argument}: {err}");
    }
    // An error outside the overridden values keeps its place in the file.
    let (code, _, err) = wormsim(
        &dir,
        &[
            "check",
            "scene.ron",
            "--set",
            "worms[0].gait=Wave((amplitude_times_length: 8.0, wavelengths_per_body: 0.75, frequency: 2.0))",
            "--set",
            "time.step=StepsPerPeriod(0)",
        ],
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--set time.step=StepsPerPeriod(0): time.step = 0: must be at least 1"),
        "{err}"
    );
    std::fs::write(
        dir.join("scene.ron"),
        SCENE.replace("radius: 2.0", "radius: 0.0"),
    )
    .unwrap();
    let (code, _, err) = wormsim(
        &dir,
        &[
            "check",
            "scene.ron",
            "--set",
            "pillars[0].center=(0.0, 300.0, 0.0)",
        ],
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("scene.ron:10:44: pillars[0].radius = 0"),
        "{err}"
    );
}

#[test]
fn run_stores_the_overridden_scene_and_notes_the_sweep_block() {
    let dir = workspace("set_run");
    let (code, out, err) = wormsim(
        &dir,
        &[
            "run",
            "scene.ron",
            "--out",
            "out",
            "--set",
            "time.duration=Periods(0.5)",
        ],
    );
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("done: 15 steps"), "{out}");
    assert!(err.contains("ignores the scene's sweep block"), "{err}");
    let saved = wormsim::checkpoint::read(&dir.join("out"))
        .unwrap()
        .unwrap();
    assert!(saved.finished);
    assert!(
        saved.scene_text.contains("duration: Periods(0.5)"),
        "{}",
        saved.scene_text
    );
}

/// Every file under `dir` with its modification time.
fn mtimes(dir: &Path) -> BTreeMap<PathBuf, SystemTime> {
    let mut files = BTreeMap::new();
    let mut pending = vec![dir.to_path_buf()];
    while let Some(d) = pending.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let entry = entry.unwrap();
            let metadata = entry.metadata().unwrap();
            if metadata.is_dir() {
                pending.push(entry.path());
            }
            files.insert(entry.path(), metadata.modified().unwrap());
        }
    }
    files
}

fn count(text: &str, what: &str) -> usize {
    text.lines()
        .filter(|l| l.ends_with(what) || l.contains(&format!(": {what}")))
        .count()
}

#[test]
fn sweep_runs_skips_resumes_and_reads_back_as_one_frame() {
    let dir = workspace("sweep_grid");
    let args = [
        "sweep",
        "scene.ron",
        "--set",
        "worms.0.gait.amplitude_times_length=6.0,8.0",
        "--out",
        "grid",
        "--jobs",
        "2",
        "--threads",
        "1",
    ];
    let (code, out, err) = wormsim(&dir, &args);
    assert_eq!(code, 0, "{out}{err}");
    assert_eq!(count(&out, "started"), 4, "{out}");
    assert_eq!(count(&out, "done, V/(fL)"), 4, "{out}");
    let variant =
        dir.join("grid/worms.0.bending.WormNumber=15.1/worms.0.gait.amplitude_times_length=8.0");
    assert!(variant.join("worms/part-00000.parquet").exists());
    assert!(variant.join(wormsim::sweep::LOG_FILE).exists());

    let before = mtimes(&dir.join("grid"));
    let (code, out, err) = wormsim(&dir, &args);
    assert_eq!(code, 0, "{out}{err}");
    assert_eq!(count(&out, "skipped (finished)"), 4, "{out}");
    assert_eq!(
        mtimes(&dir.join("grid")),
        before,
        "a second start changed files"
    );

    let output = Command::new(common::python())
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/check_sweep.py"))
        .arg(dir.join("grid"))
        .args([
            "--fields",
            "worms.0.bending.WormNumber,worms.0.gait.amplitude_times_length",
            "--combinations",
            "4",
        ])
        .output()
        .unwrap();
    println!("{}", String::from_utf8_lossy(&output.stdout));
    assert!(
        output.status.success(),
        "check_sweep.py: {}",
        String::from_utf8_lossy(&output.stderr)
    );

    // A run whose checkpoint is not marked finished is resumed (and ends at once). The
    // checkpoint is rewritten through the library, which gives it a valid checksum (a
    // hand edit is refused as damaged).
    let mut saved = wormsim::checkpoint::read(&variant).unwrap().unwrap();
    saved.finished = false;
    wormsim::checkpoint::write(&variant, &saved).unwrap();
    let (code, out, err) = wormsim(&dir, &args);
    assert_eq!(code, 0, "{out}{err}");
    assert_eq!(count(&out, "skipped (finished)"), 3, "{out}");
    assert_eq!(count(&out, "resumed"), 1, "{out}");
    assert!(
        wormsim::checkpoint::read(&variant)
            .unwrap()
            .unwrap()
            .finished
    );
}

#[test]
fn sweep_rejects_a_bad_variant_before_starting_any() {
    let dir = workspace("sweep_bad");
    let (code, out, err) = wormsim(
        &dir,
        &[
            "sweep",
            "scene.ron",
            "--set",
            "worms[0].beads=6,1",
            "--out",
            "bad",
        ],
    );
    assert_eq!(code, 2, "{out}{err}");
    assert!(
        err.contains(
            "variant worms.0.bending.WormNumber=11.3/worms.0.beads=1: --set worms[0].beads=1: \
             worms[0].beads = 1: must be at least 2"
        ),
        "{err}"
    );
    assert!(!dir.join("bad").exists(), "nothing may start");
    let (code, _, err) = wormsim(&dir, &["sweep", "scene.ron", "--set", "worms[0].beads"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--set worms[0].beads: expected FIELD=V1,V2,.."),
        "{err}"
    );
}
