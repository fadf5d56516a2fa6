//! `wormsim analyze` and `wormsim render` on real runs of the real binary: a short worm
//! among four pillars in a periodic box and a free swimmer. The printed and written
//! V/(f L) agree with the `worms/` table read independently, the lattice spacing is
//! recovered, the efficiency is positive, the `steps.dissipation` column is >= 0, the
//! PNGs decode; a sweep root gives one row per run with its swept field; a directory
//! that is not a run is an error naming it (exit 2); a real lattice run locked on the
//! diagonal is classified as the one-stroke diagonal gait, and a sweep root over two
//! fields gets its three phase diagrams.

use arrow_array::{Array, Float64Array, StringArray, UInt32Array};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use std::path::{Path, PathBuf};
use std::process::Command;

/// `tests/scenes/tiny_lattice.ron`.
fn lattice_scene() -> String {
    std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/tiny_lattice.ron"),
    )
    .unwrap()
}

const FREE_SCENE: &str = r#"Scene(
    name: "tiny_free",
    worms: [(beads: 15, link_length: 2.2, bending: WormNumber(22.6),
             gait: Wave((amplitude_times_length: 8.25, wavelengths_per_body: 0.75)))],
    hydrodynamics: Rpy,
    time: (step: StepsPerPeriod(60), duration: Periods(2.0)),
)"#;

/// Pillar spacing q and worm length L = 6 x 2.2 of the lattice scene.
const SPACING: f64 = 20.0;
const LENGTH: f64 = 13.2;

fn wormsim(args: &[&str]) -> (i32, String) {
    let output = Command::new(env!("CARGO_BIN_EXE_wormsim"))
        .args(args)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&output.stdout).into_owned()
        + &String::from_utf8_lossy(&output.stderr);
    (output.status.code().unwrap_or(-1), text)
}

/// A fresh scratch directory for `name` under the target directory.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Run `scene` into `out` with the binary.
fn run_scene(scene: &str, dir: &Path, out: &Path) {
    let path = dir.join("scene.ron");
    std::fs::write(&path, scene).unwrap();
    let (code, text) = wormsim(&[
        "run",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{text}");
}

/// Float64 columns of every part of a table directory (or one file), concatenated.
fn read_f64(path: &Path, names: &[&str]) -> Vec<Vec<f64>> {
    let files: Vec<PathBuf> = if path.is_dir() {
        let mut f: Vec<_> = std::fs::read_dir(path)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "parquet"))
            .collect();
        f.sort();
        f
    } else {
        vec![path.to_path_buf()]
    };
    let mut out = vec![Vec::new(); names.len()];
    for file in files {
        let reader = ParquetRecordBatchReaderBuilder::try_new(std::fs::File::open(file).unwrap())
            .unwrap()
            .build()
            .unwrap();
        for batch in reader {
            let batch = batch.unwrap();
            for (column, name) in out.iter_mut().zip(names) {
                let array = batch.column_by_name(name).unwrap();
                let values = array.as_any().downcast_ref::<Float64Array>().unwrap();
                column.extend((0..values.len()).map(|i| values.value(i)));
            }
        }
    }
    out
}

/// V/(f L) of worm 0 over the last `periods` periods (f = 1), from `worms/` directly.
fn speed_from_worms(run: &Path, periods: f64, length: f64) -> f64 {
    let columns = read_f64(&run.join("worms"), &["time", "com_x", "com_y", "com_z"]);
    let (t, x, y, z) = (&columns[0], &columns[1], &columns[2], &columns[3]);
    let end = t.len() - 1;
    let start = t
        .iter()
        .position(|&s| (s - (t[end] - periods)).abs() < 1e-9)
        .unwrap();
    let d = [x[end] - x[start], y[end] - y[start], z[end] - z[start]];
    (d[0].hypot(d[1]).hypot(d[2])) / (t[end] - t[start]) / length
}

/// The value printed in column `name` of the first row of the analysis table.
fn printed_value(text: &str, name: &str) -> f64 {
    let mut lines = text.lines().skip_while(|l| !l.contains(name));
    let header: Vec<&str> = lines.next().unwrap().split_whitespace().collect();
    let row: Vec<&str> = lines.next().unwrap().split_whitespace().collect();
    let column = header.iter().position(|h| *h == name).unwrap();
    row[column].parse().unwrap()
}

fn analysis_value(out: &Path, name: &str) -> Vec<f64> {
    read_f64(&out.join("analysis.parquet"), &[name]).remove(0)
}

/// The rows of `OUT/analysis.parquet`.
fn analysis_batch(out: &Path) -> arrow_array::RecordBatch {
    let file = std::fs::File::open(out.join("analysis.parquet")).unwrap();
    ParquetRecordBatchReaderBuilder::try_new(file)
        .unwrap()
        .build()
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
}

/// Width, height and whether more than one colour appears, of a PNG.
fn decode_png(path: &Path) -> (u32, u32, bool) {
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let mut reader = png::Decoder::new(file).read_info().unwrap();
    let mut buffer = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buffer).unwrap();
    let pixels = &buffer[..info.buffer_size()];
    let varied = pixels.chunks(3).any(|p| p != &pixels[..3]);
    (info.width, info.height, varied)
}

#[test]
fn lattice_run_is_analysed_and_rendered() {
    let dir = scratch("analysis_lattice");
    let run = dir.join("run");
    run_scene(&lattice_scene(), &dir, &run);
    let dissipation = read_f64(&run.join("steps"), &["dissipation"]).remove(0);
    assert_eq!(dissipation.len(), 180);
    let largest = dissipation.iter().copied().fold(0.0, f64::max);
    assert!(largest > 0.0);
    assert!(
        dissipation.iter().all(|&d| d >= -1e-12 * largest),
        "{dissipation:?}"
    );

    let (code, text) = wormsim(&["analyze", run.to_str().unwrap()]);
    assert_eq!(code, 0, "{text}");
    let expected = speed_from_worms(&run, 1.0, LENGTH);
    let written = analysis_value(&run, "speed_over_fl")[0];
    assert!(
        (written - expected).abs() <= 1e-12 * expected,
        "{written} vs {expected}"
    );
    let printed = printed_value(&text, "speed_over_fl");
    assert!(
        (printed - expected).abs() <= 1e-4 * expected,
        "{expected}\n{text}"
    );
    assert!(analysis_value(&run, "heading_degrees")[0].is_finite());
    assert!(analysis_value(&run, "efficiency")[0] > 0.0);
    let q_over_l = analysis_value(&run, "spacing_over_length")[0];
    assert!((q_over_l - SPACING / LENGTH).abs() < 1e-12, "{q_over_l}");
    let locked_speed = analysis_value(&run, "locked_speed_over_fl")[0];
    assert!((locked_speed - 2f64.sqrt() * SPACING / LENGTH).abs() < 1e-12);
    assert!(text.contains("square"), "{text}");

    // Two whole periods when asked for.
    let (code, text) = wormsim(&["analyze", run.to_str().unwrap(), "--periods", "2"]);
    assert_eq!(code, 0, "{text}");
    let expected = speed_from_worms(&run, 2.0, LENGTH);
    assert!((analysis_value(&run, "speed_over_fl")[0] - expected).abs() <= 1e-12 * expected);
    let (code, text) = wormsim(&["analyze", run.to_str().unwrap(), "--periods", "4"]);
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("--periods = 4"), "{text}");

    let (code, text) = wormsim(&["render", run.to_str().unwrap()]);
    assert_eq!(code, 0, "{text}");
    for (name, size) in [
        ("outline.png", (800, 800)),
        ("trajectory.png", (800, 800)),
        ("speed.png", (800, 500)),
    ] {
        let (w, h, varied) = decode_png(&run.join("render").join(name));
        assert_eq!((w, h), size, "{name}");
        assert!(varied, "{name} is a single colour");
    }
}

#[test]
fn free_swimmer_speed_and_efficiency() {
    let dir = scratch("analysis_free");
    let run = dir.join("run");
    run_scene(FREE_SCENE, &dir, &run);
    let (code, text) = wormsim(&["analyze", run.to_str().unwrap(), "--free-speed", "0.0688"]);
    assert_eq!(code, 0, "{text}");
    let expected = speed_from_worms(&run, 1.0, 33.0);
    let written = analysis_value(&run, "speed_over_fl")[0];
    assert!(
        (written - expected).abs() <= 1e-12 * expected,
        "{written} vs {expected}"
    );
    let relative = analysis_value(&run, "speed_over_free")[0];
    assert!((relative - expected / 0.0688).abs() < 1e-12);
    let efficiency = analysis_value(&run, "efficiency")[0];
    assert!(efficiency > 0.0 && efficiency < 1.0, "{efficiency}");
    // No pillars: the heading only, no lattice fields.
    let batch = analysis_batch(&run);
    assert!(batch.column_by_name("lattice").unwrap().is_null(0));
    assert!(batch.column_by_name("locked").unwrap().is_null(0));
}

#[test]
fn sweep_root_gives_a_row_per_run_with_its_field() {
    let root = scratch("analysis_sweep");
    for a in ["1", "2"] {
        run_scene(&lattice_scene(), &root, &root.join(format!("a={a}")));
    }
    let (code, text) = wormsim(&["analyze", root.to_str().unwrap()]);
    assert_eq!(code, 0, "{text}");
    assert_eq!(analysis_value(&root, "a"), vec![1.0, 2.0]);
    let batch = analysis_batch(&root);
    let runs = batch.column_by_name("run").unwrap();
    let runs = runs.as_any().downcast_ref::<StringArray>().unwrap();
    assert_eq!((runs.value(0), runs.value(1)), ("a=1", "a=2"));
    let periods = batch.column_by_name("periods").unwrap();
    assert_eq!(
        periods
            .as_any()
            .downcast_ref::<UInt32Array>()
            .unwrap()
            .value(0),
        1
    );
    let unit = batch
        .schema()
        .field_with_name("dissipation")
        .unwrap()
        .metadata()["unit"]
        .clone();
    assert_eq!(unit, "force*length/time");

    let (code, text) = wormsim(&["render", root.to_str().unwrap()]);
    assert_eq!(code, 0, "{text}");
    let (w, h, varied) = decode_png(&root.join("render").join("speed_vs_a.png"));
    assert_eq!((w, h), (900, 500));
    assert!(varied);
}

#[test]
fn a_directory_that_is_not_a_run_is_an_error_naming_it() {
    let dir = scratch("analysis_not_a_run");
    let (code, text) = wormsim(&["analyze", dir.to_str().unwrap()]);
    assert_eq!(code, 2, "{text}");
    assert!(text.contains(dir.to_str().unwrap()), "{text}");
    assert!(text.contains("not a run directory"), "{text}");
}

/// The text cell of column `name` in row `row` of `OUT/analysis.parquet`.
fn analysis_text(out: &Path, name: &str, row: usize) -> Option<String> {
    let batch = analysis_batch(out);
    let column = batch.column_by_name(name).unwrap();
    let text = column.as_any().downcast_ref::<StringArray>().unwrap();
    (!text.is_null(row)).then(|| text.value(row).to_string())
}

#[test]
fn a_real_lattice_run_locked_on_the_diagonal_is_the_one_stroke_gait() {
    // The paper's lattice with RPY (q/L = 0.47, R/L = 0.177, W = 11.3), 5 periods: the
    // worm leaves its row within about a beat and then moves one lattice diagonal per
    // beat; the classifier sees that in the last 3 periods from the output tables alone.
    let dir = scratch("analysis_gait");
    let run = dir.join("run");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/paper/lattice_rpy.ron");
    let (code, text) = wormsim(&[
        "run",
        scene.to_str().unwrap(),
        "--set",
        "time.duration=Periods(5.0)",
        "--out",
        run.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{text}");
    let (code, text) = wormsim(&["analyze", run.to_str().unwrap(), "--periods", "3"]);
    assert_eq!(code, 0, "{text}");
    assert_eq!(
        analysis_text(&run, "gait", 0).as_deref(),
        Some("diagonal_one_stroke"),
        "{text}"
    );
    for axis in ["cells_per_beat_u", "cells_per_beat_v"] {
        let cells = analysis_value(&run, axis)[0];
        // One cell per beat along each axis, to the issue's 1 % (the lock is still
        // settling after 5 beats: 0.2 % off here).
        assert!((cells.abs() - 1.0).abs() < 1e-2, "{axis} = {cells}");
    }
    assert_eq!(analysis_value(&run, "repeat_beats")[0], 1.0);
    assert!(analysis_value(&run, "winding_turns")[0].abs() < 0.05);
    // The lock's speed sqrt(2) q f, within 1 %.
    let speed = analysis_value(&run, "speed_over_fl")[0];
    let locked = 2f64.sqrt() * 0.47;
    assert!(
        (speed - locked).abs() < 0.01 * locked,
        "{speed} vs {locked}"
    );
    // No lattice, no gait: the free swimmer's row has a null gait.
    let free = dir.join("free");
    run_scene(FREE_SCENE, &dir, &free);
    let (code, text) = wormsim(&["analyze", free.to_str().unwrap()]);
    assert_eq!(code, 0, "{text}");
    assert_eq!(analysis_text(&free, "gait", 0), None);
}

#[test]
fn a_sweep_root_over_two_fields_gets_its_phase_diagrams() {
    let root = scratch("analysis_phase");
    for a in ["1", "2"] {
        for b in ["3", "4", "5"] {
            run_scene(&lattice_scene(), &root, &root.join(format!("a={a}/b={b}")));
        }
    }
    let (code, text) = wormsim(&["render", root.to_str().unwrap()]);
    assert_eq!(code, 0, "{text}");
    for name in [
        "phase_speed_over_qf.png",
        "phase_efficiency.png",
        "phase_gait.png",
    ] {
        let (w, h, varied) = decode_png(&root.join("render").join(name));
        assert_eq!((w, h), (900, 600), "{name}");
        assert!(varied, "{name} is a single colour");
    }
}

/// A sweep root with a failed variant: `analyze` and `render` leave it out, say so with
/// its error, and still analyse and draw the others.
#[test]
fn a_failed_variant_is_left_out_of_its_sweep_root_and_named() {
    let root = scratch("analysis_failed_variant");
    for a in ["1", "2"] {
        run_scene(&lattice_scene(), &root, &root.join(format!("a={a}")));
    }
    let failed = root.join("a=3");
    let scene = root.join("scene.ron");
    let (code, text) = wormsim(&[
        "run",
        scene.to_str().unwrap(),
        "--set",
        "solver=(max_iterations: 1, max_halvings: 0)",
        "--out",
        failed.to_str().unwrap(),
    ]);
    assert_ne!(code, 0, "the one-iteration run should fail: {text}");
    assert!(failed.join("wormsim.failed").is_file());
    assert!(
        failed.join("worms").is_dir(),
        "the failed run keeps its output"
    );

    let (code, text) = wormsim(&["analyze", root.to_str().unwrap()]);
    assert_eq!(code, 0, "{text}");
    assert_eq!(analysis_value(&root, "a"), vec![1.0, 2.0]);
    assert!(
        text.contains("a=3 is left out: the run failed (") && text.contains("Broyden"),
        "{text}"
    );
    let (code, text) = wormsim(&["render", root.to_str().unwrap()]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("a=3 is left out"), "{text}");
    assert!(root.join("render").join("speed_vs_a.png").is_file());
}
