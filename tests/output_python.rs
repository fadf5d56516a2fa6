//! The Parquet output read back by real clients: the CLI runs a scene, then pyarrow and
//! polars (tests/python/check_output.py) check row counts, column types, metadata and
//! that each worm's centre of mass is the mean of its bead positions. The Python
//! interpreter is `$WORMSIM_PYTHON` if set, else a virtual environment made once under
//! `target/py-venv` with the pinned packages of tests/python/requirements.txt.

mod common;

use common::python;
use std::path::Path;
use std::process::Command;

#[test]
fn parquet_output_reads_back_in_pyarrow_and_polars() {
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("output_python");
    let scene = Path::new(env!("CARGO_TARGET_TMPDIR")).join("output_python.ron");
    // Two worms, 1 period at 300 steps/period = 300 steps, a frame every 15 steps
    // (21 frames with the initial one) in parts of 4 frames.
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/two_worms.ron"))
            .unwrap()
            .replace("Periods(2.0)", "Periods(1.0)")
            .replace(
                "frame_interval: PerPeriod(20), frames_per_part: 100",
                "frame_interval: Steps(15), frames_per_part: 4",
            );
    run_scene(&scene, text, &out);
    let parts = std::fs::read_dir(out.join("beads")).unwrap().count();
    assert_eq!(parts, 6, "21 frames in parts of 4 make 6 parts");
    check_with_python(
        "check_output.py",
        &out,
        &[
            "--frames", "21", "--beads", "30", "--worms", "2", "--steps", "300",
        ],
    );
}

#[test]
fn sphere_pillar_and_flow_tables_read_back_in_pyarrow_and_polars() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"));
    let out = dir.join("bodies_python");
    let scene = dir.join("bodies_python.ron");
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/bodies.ron"),
    )
    .unwrap();
    run_scene(&scene, text, &out);
    check_with_python(
        "check_bodies.py",
        &out,
        &[
            "--frames",
            "6",
            "--spheres",
            "2",
            "--pillars",
            "1",
            "--plane-nodes",
            "5184",
        ],
    );
}

/// Write `text` to `scene` and run it into `out` with the real binary.
fn run_scene(scene: &Path, text: impl AsRef<str>, out: &Path) {
    std::fs::write(scene, text.as_ref()).unwrap();
    let status = Command::new(env!("CARGO_BIN_EXE_wormsim"))
        .arg("run")
        .arg(scene)
        .arg("--out")
        .arg(out)
        .arg("--overwrite")
        .status()
        .unwrap();
    assert!(status.success(), "wormsim run failed: {status}");
}

/// Run `tests/python/<script> OUT ARGS..` and require it to pass.
fn check_with_python(script: &str, out: &Path, args: &[&str]) {
    let output = Command::new(python())
        .arg(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("tests/python")
                .join(script),
        )
        .arg(out)
        .args(args)
        .output()
        .unwrap();
    println!("{}", String::from_utf8_lossy(&output.stdout));
    assert!(
        output.status.success(),
        "{script}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
}
