//! Malformed scenes through the real `wormsim` binary. Every file in
//! `tests/scenes/malformed/` is one mistake; `wormsim check FILE` must exit with code 2
//! (bad input), never panic, and print one problem per mistake that names the field, the
//! offending value and `file:line:col` at the line the mistake is on. `wormsim run` must
//! refuse the same files with code 2 before it creates any output.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The exit code of `wormsim` for bad input.
const BAD_INPUT: i32 = 2;

fn malformed(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/scenes/malformed")
        .join(format!("{name}.ron"))
}

fn wormsim(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_wormsim"))
        .args(args)
        .current_dir(cwd)
        .output()
        .unwrap_or_else(|e| panic!("cannot start wormsim: {e}"))
}

/// `wormsim check` on `path`: exit code 2, no panic, nothing on stdout; returns stderr.
fn check_rejects(path: &Path) -> String {
    let out = wormsim(&["check", &path.display().to_string()], Path::new("."));
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(
        out.status.code(),
        Some(BAD_INPUT),
        "{}: expected exit code 2; stderr:\n{stderr}",
        path.display()
    );
    assert!(
        !stderr.contains("panicked"),
        "{}: panicked:\n{stderr}",
        path.display()
    );
    assert!(
        out.stdout.is_empty(),
        "{}: printed settings for a bad scene",
        path.display()
    );
    stderr
}

/// The stderr line that points at `path:line:`, which must be the only problem reported.
fn only_problem_at(stderr: &str, path: &Path, line: usize) -> String {
    let problems: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(
        problems.len(),
        1,
        "expected exactly one problem, got:\n{stderr}"
    );
    let at = format!("{}:{line}:", path.display());
    let problem = problems[0];
    let after = problem
        .find(&at)
        .map(|i| &problem[i + at.len()..])
        .unwrap_or_else(|| panic!("the problem does not point at {at}:\n{problem}"));
    let column: String = after.chars().take_while(char::is_ascii_digit).collect();
    assert!(
        !column.is_empty() && after[column.len()..].starts_with(": "),
        "no column after {at}:\n{problem}"
    );
    problem.to_string()
}

/// One test per malformed scene: the line its problem must point at and the texts
/// (field, value, reason) its message must contain. `CASES` lists them all.
macro_rules! malformed_scenes {
    ($($name:ident: line $line:literal, [$($needle:literal),+ $(,)?];)+) => {
        $(
            #[test]
            fn $name() {
                let path = malformed(stringify!($name));
                let stderr = check_rejects(&path);
                let problem = only_problem_at(&stderr, &path, $line);
                for needle in [$($needle),+] {
                    assert!(problem.contains(needle), "missing {needle:?} in:\n{problem}");
                }
            }
        )+
        const CASES: &[&str] = &[$(stringify!($name)),+];
    };
}

malformed_scenes! {
    // RON syntax and types: ron's position, worded with the field path.
    syntax_unclosed_paren: line 10, ["worms[0].gait", "expected `)`", "opened at line 7", "`placement`"];
    wrong_type_string: line 6, ["worms[0].bead_radius", "expected a number", "`\"one\"`"];
    wrong_type_float_count: line 5, ["worms[0].beads", "expected a whole number", "`15.5`"];
    negative_count: line 5, ["worms[0].beads", "`-15`", "out of range"];
    unknown_field: line 6, ["worms[0]", "unknown field `bead_radus`", "did you mean `bead_radius`?"];
    unknown_variant: line 9, ["hydrodynamics", "unknown variant `Stokesian`", "`LocalDrag`, `Rpy`, `Fcm` or `FcmUnbounded`"];
    missing_field: line 7, ["worms[0]", "`bending` is missing", "opened at line 4"];
    missing_time: line 10, ["the scene", "`time` is missing"];
    // Sizes that must be positive.
    bead_radius_zero: line 6, ["worms[0].bead_radius = 0:", "greater than zero"];
    link_length_negative: line 6, ["worms[0].link_length = -2.2:", "greater than zero"];
    viscosity_zero: line 4, ["fluid.viscosity = 0:", "greater than zero"];
    box_edge_negative: line 5, ["periodic_box[1] = -5:", "greater than zero"];
    pillar_radius_zero: line 11, ["pillars[1].radius = 0:", "greater than zero"];
    bending_zero: line 6, ["worms[0].bending = 0:", "greater than zero"];
    worm_number_negative: line 6, ["worms[0].bending = -22.6:", "greater than zero"];
    duration_negative: line 9, ["time.duration = -1:", "greater than zero"];
    tolerance_negative: line 9, ["solver.tolerance = -0.00031:", "greater than zero"];
    // Counts.
    one_bead: line 5, ["worms[0].beads = 1:", "at least 2"];
    no_worms: line 3, ["worms = []:", "at least one worm"];
    frames_per_part_zero: line 12, ["output.frames_per_part = 0:", "at least 1"];
    frame_interval_zero: line 10, ["output.frame_interval = 0:", "at least 1"];
    // Geometry at the start.
    short_links: line 7, ["worms[0].link_length = 1.5:", "at least 2a = 2"];
    overlapping_pillars: line 11, ["pillars[1] = center (6.0000, 20.0000, 0.0000):", "overlaps pillars[0]"];
    worm_inside_pillar: line 7, ["worms[0].placement = bead 3 at (-6.6000, 0.0000, 0.0000):", "inside pillars[0]", "4 beads"];
    overlapping_worms: line 12, ["worms[1].placement = bead 0 at (-1.0000, 0.5000, 0.0000):", "overlaps bead 0 of worms[0]", "15 beads"];
    self_overlapping_arc: line 7, ["worms[0].placement = bead 5", "overlaps bead 0 of the same worm"];
    pillar_wider_than_box: line 11, ["pillars[0].radius = 10:", "box edge periodic_box[2] = 15", "periodic image"];
    // Non-finite numbers.
    nan_phase: line 10, ["worms[0].gait.phase = NaN:", "must be finite"];
    infinite_head: line 10, ["worms[0].placement.head[1] = inf:", "must be finite"];
    barrier_range_infinite: line 9, ["barrier.range = inf:", "finite number greater than 1"];
    barrier_range_one: line 9, ["barrier.range = 1:", "greater than 1"];
    // Time.
    unstable_dt: line 13, ["time.step = dt = 5.000e-4:", "unstable beyond dt ~ 2.391e-4", "at least 4184 steps per period"];
    steps_per_period_passive: line 10, ["time.step = StepsPerPeriod(100):", "Wave gait", "Dt(..)"];
    periods_passive: line 9, ["time.duration = Periods(3):", "Wave gait", "Time(..)"];
    worm_number_passive: line 6, ["worms[0].bending = WormNumber(22.6):", "Wave gait", "Modulus(..)"];
    // Limits that keep `check` and `run` from allocating or running without bound.
    too_many_beads: line 5, ["worms[0].beads = 1000000000000:", "at most 1000"];
    too_many_steps: line 11, ["time.duration = 1000 over dt = 1e-9 is 1.000e12 steps:", "at most 1e9 steps"];
    max_iterations_huge: line 10, ["solver.max_iterations = 1000000000:", "at most 10000"];
    // Lattices, spheres and flow output.
    lattice_both_spacings: line 6, ["pillars[0].spacing_over_length = both given:", "not both"];
    lattice_hexagonal_odd_rows: line 8, ["pillars[0].cells[1] = 3:", "even number of rows"];
    lattice_box_mismatch: line 3, ["periodic_box = [50.0, 50.0, 12.0]:", "defines the box (46.53, 46.53, 12.14928)"];
    lattice_position_without_lattice: line 6, ["worms[0].placement.lattice_position = (1.5, 0.5):", "needs a Lattice"];
    fcm_accuracy_out_of_range: line 11, ["hydrodynamics.accuracy = 0.5:", "[1e-10, 1e-2]"];
    fcm_cutoff_beyond_the_box: line 11, ["hydrodynamics.fast_sigma = 8:", "pair cutoff 66.4", "the box's longest edge, 46.53"];
    fcm_grid_too_coarse: line 11, ["hydrodynamics.cells = [10, 10, 4]:", "Sigma = 5.60", "spacing of at most 4.41"];
    flow_without_fcm: line 7, ["output.flow = Some(..):", "needs hydrodynamics: Fcm"];
    sphere_inside_pillar: line 6, ["spheres[0].center = (1.0000, 30.0000, 0.0000):", "overlaps pillars[0]"];
    sphere_radius_zero: line 6, ["spheres[0].radius = 0:", "greater than zero"];
    // Output.
    empty_output_directory: line 11, ["output.directory = \"\":", "must name a directory"];
    name_with_separator: line 3, ["name = \"../../elsewhere\":", "out/<name>", "output.directory"];
}

/// Scenes with more than one problem, tested on their own below.
const MULTI_PROBLEM_SCENES: &[&str] = &["several_problems"];

#[test]
fn several_problems_are_all_reported_in_file_order() {
    let path = malformed("several_problems");
    let stderr = check_rejects(&path);
    let expected = [
        (3, "fluid.viscosity = -1:"),
        (7, "worms[0].bead_radius = -1:"),
        (11, "solver.tolerance = 0:"),
        (13, "output.frames_per_part = 0:"),
    ];
    let problems: Vec<&str> = stderr.lines().collect();
    assert_eq!(problems.len(), expected.len(), "{stderr}");
    for (problem, (line, needle)) in problems.iter().zip(expected) {
        let at = format!("{}:{line}:", path.display());
        assert!(
            problem.contains(&at) && problem.contains(needle),
            "expected {at} {needle} in:\n{stderr}"
        );
    }
}

#[test]
fn every_malformed_scene_has_a_test() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/malformed");
    let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|entry| entry.ok())
        .filter_map(|entry| {
            entry
                .file_name()
                .to_str()?
                .strip_suffix(".ron")
                .map(String::from)
        })
        .collect();
    on_disk.sort();
    let mut tested: Vec<String> = CASES
        .iter()
        .chain(MULTI_PROBLEM_SCENES)
        .map(|s| s.to_string())
        .collect();
    tested.sort();
    assert_eq!(
        on_disk,
        tested,
        "every file in {} needs a case here",
        dir.display()
    );
    assert!(CASES.len() >= 12);
}

/// A fresh, empty working directory for one `wormsim run`.
fn empty_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("scene_errors")
        .join(name);
    if dir.exists() {
        std::fs::remove_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    }
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    dir
}

#[test]
fn run_refuses_every_malformed_scene_and_writes_nothing() {
    for name in CASES.iter().chain(MULTI_PROBLEM_SCENES) {
        let cwd = empty_dir(name);
        let scene = malformed(name).display().to_string();
        for args in [
            vec!["run", scene.as_str()],
            vec!["run", scene.as_str(), "--out", "explicit"],
        ] {
            let out = wormsim(&args, &cwd);
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(BAD_INPUT), "{args:?}:\n{stderr}");
            assert!(!stderr.contains("panicked"), "{args:?}:\n{stderr}");
            assert!(
                stderr.contains(&scene),
                "{args:?} does not name the scene:\n{stderr}"
            );
            let written: Vec<_> = std::fs::read_dir(&cwd)
                .unwrap_or_else(|e| panic!("{}: {e}", cwd.display()))
                .collect();
            assert!(written.is_empty(), "{args:?} wrote {written:?}");
        }
    }
}

#[test]
fn unreadable_scenes_are_bad_input_naming_the_file() {
    let dir = empty_dir("unreadable");
    let not_utf8 = dir.join("not_utf8.ron");
    std::fs::write(&not_utf8, b"Scene(\xff\xfe)").unwrap_or_else(|e| panic!("{e}"));
    for path in [dir.join("no_such_scene.ron"), not_utf8] {
        let stderr = check_rejects(&path);
        assert!(
            stderr.contains(&format!("{}: cannot read the scene", path.display())),
            "{stderr}"
        );
    }
}

#[test]
fn the_shipped_scene_passes_check() {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/free_swimmer.ron");
    let out = wormsim(&["check", &scene.display().to_string()], Path::new("."));
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
