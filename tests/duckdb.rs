//! A sweep root read by DuckDB, as an analyst would: `wormsim sweep` over two numeric
//! fields (2 x 2 variants of a six-bead worm, 30 steps each), then
//! tests/python/check_duckdb.py reads `read_parquet('OUT/**/worms/*.parquet',
//! hive_partitioning = true, hive_types = {..: DOUBLE})` (DuckDB guesses only integer
//! and date types from folder names) and requires the swept fields as DOUBLE columns, four
//! combinations, and each combination's row count and last com_x equal to what pyarrow
//! reads from that run's own folder. The interpreter is the one of
//! `common::python()` (duckdb pinned in tests/python/requirements.txt).

mod common;

use std::path::Path;
use std::process::Command;

const SCENE: &str = r#"Scene(
    name: "tiny",
    worms: [(beads: 6, bending: WormNumber(20.0),
             gait: Wave((amplitude_times_length: 8.0, wavelengths_per_body: 0.75)))],
    hydrodynamics: Rpy,
    time: (step: StepsPerPeriod(30), duration: Periods(1.0)),
    output: (frame_interval: Steps(10), frames_per_part: 2),
)"#;

#[test]
fn duckdb_reads_a_sweep_root_with_typed_hive_columns() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("duckdb_sweep");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("scene.ron");
    std::fs::write(&scene, SCENE).unwrap();
    let out = dir.join("grid");
    let status = Command::new(env!("CARGO_BIN_EXE_wormsim"))
        .arg("sweep")
        .arg(&scene)
        .args(["--set", "worms.0.bending.WormNumber=11.3,15.1"])
        .args(["--set", "worms.0.gait.amplitude_times_length=6.0,8.0"])
        .arg("--out")
        .arg(&out)
        .args(["--jobs", "2", "--threads", "1"])
        .status()
        .unwrap();
    assert!(status.success(), "wormsim sweep failed: {status}");

    let output = Command::new(common::python())
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/check_duckdb.py"))
        .arg(&out)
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
        "check_duckdb.py: {}",
        String::from_utf8_lossy(&output.stderr)
    );
}
