//! `wormsim boundary` through the real binary, on a cheap model (RPY on figure 4d's
//! lattice at W = 15.1): a grid sweep over q/L in {0.46, 0.48, .., 0.54} brackets the
//! end of the 1-1 lock between two neighbouring points; the boundary finder, into the same
//! root with a tolerance of 0.03, bisects [0.46, 0.54] onto the same grid points, so it
//! must bracket the same change with the same gaits and start no run of its own; its
//! table reads back in polars; a rerun replays the bisection from the finished runs.

mod common;

use common::{python, wormsim};
use std::path::{Path, PathBuf};
use std::process::Command;

const SPACINGS: [&str; 5] = ["0.46", "0.48", "0.5", "0.52", "0.54"];

/// The lines a Python `script` prints, given `root` as its argument.
fn python_lines(script: &str, root: &Path) -> Vec<String> {
    let output = Command::new(python())
        .args(["-c", script, root.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(output.status.success(), "{output:?}");
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .map(str::to_string)
        .collect()
}

/// The gait `wormsim analyze` reports for each grid point, read from its table.
fn grid_gaits(root: &Path) -> Vec<String> {
    let script = r#"
import sys, polars as pl
t = pl.read_parquet(sys.argv[1] + "/analysis.parquet").sort("pillars.0.spacing_over_length")
for g in t["gait"].to_list():
    print(g)
"#;
    python_lines(script, root)
}

/// The boundary table's row, read back by polars: low, high, boundary, low and high
/// gait, runs, outcome.
fn boundary_row(root: &Path) -> Vec<String> {
    let script = r#"
import sys, polars as pl
t = pl.read_parquet(sys.argv[1] + "/boundary.parquet")
assert t.height == 1, t
r = t.row(0, named=True)
f = "pillars.0.spacing_over_length"
assert r["worms.0.bending.WormNumber"] == 15.1, r
for k in [f + ".low", f + ".high", f + ".boundary", "low_gait", "high_gait", "runs", "outcome"]:
    print(r[k])
"#;
    python_lines(script, root)
}

fn fresh(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn the_boundary_finder_brackets_the_change_a_grid_brackets() {
    let root = fresh("boundary_rpy");
    let out = root.to_str().unwrap();
    let grid = format!("pillars[0].spacing_over_length={}", SPACINGS.join(","));
    let (code, text) = wormsim(&[
        "sweep",
        "scenes/paper/fig4d.ron",
        "--set",
        "hydrodynamics=Rpy",
        "--set",
        "worms[0].bending.WormNumber=15.1",
        "--set",
        &grid,
        "--out",
        out,
    ]);
    assert_eq!(code, 0, "{text}");
    let (code, text) = wormsim(&["analyze", out]);
    assert_eq!(code, 0, "{text}");
    let gaits = grid_gaits(&root);
    assert_eq!(gaits.len(), SPACINGS.len(), "{gaits:?}");
    // The grid's change: the first neighbouring pair whose gaits differ.
    let change = (0..SPACINGS.len() - 1)
        .find(|&k| gaits[k] != gaits[k + 1])
        .unwrap_or_else(|| panic!("no change of gait on the grid: {gaits:?}"));
    assert_eq!(
        gaits[..=change]
            .iter()
            .collect::<std::collections::HashSet<_>>()
            .len(),
        1,
        "one change only, so that bisection finds the grid's: {gaits:?}"
    );

    let find = |root: &str| {
        wormsim(&[
            "boundary",
            "scenes/paper/fig4d.ron",
            "--along",
            "pillars[0].spacing_over_length=0.46,0.54",
            "--tolerance",
            "0.03",
            "--set",
            "hydrodynamics=Rpy",
            "--set",
            "worms[0].bending.WormNumber=15.1",
            "--out",
            root,
        ])
    };
    let (code, text) = find(out);
    assert_eq!(code, 0, "{text}");
    assert!(
        !text.contains(": started"),
        "every probe is a grid point: {text}"
    );
    let row = boundary_row(&root);
    let low: f64 = row[0].parse().unwrap();
    let high: f64 = row[1].parse().unwrap();
    let boundary: f64 = row[2].parse().unwrap();
    assert_eq!(
        (low, high),
        (
            SPACINGS[change].parse().unwrap(),
            SPACINGS[change + 1].parse().unwrap()
        ),
        "{row:?} against the grid's {gaits:?}"
    );
    assert!((boundary - 0.5 * (low + high)).abs() < 1e-12);
    assert_eq!(row[3], gaits[change], "{row:?}");
    assert_eq!(row[4], gaits[change + 1], "{row:?}");
    assert_eq!(row[5], "4", "two ends and two midpoints: {row:?}");
    assert_eq!(row[6], "bracketed");

    // A rerun replays the bisection from the finished runs.
    let (code, again) = find(out);
    assert_eq!(code, 0, "{again}");
    assert!(!again.contains(": started"), "{again}");
    assert_eq!(boundary_row(&root), row);

    // One line along q/L is no phase diagram to draw a boundary on: render says so.
    let (code, text) = wormsim(&["render", out, "--boundary", out]);
    assert_ne!(code, 0, "{text}");
    assert!(
        text.contains("--boundary: the runs do not make a phase diagram"),
        "{text}"
    );
}

#[test]
fn bad_ranges_and_tolerances_are_refused_naming_the_option() {
    for (along, tolerance, expected) in [
        (
            "pillars[0].spacing_over_length=0.54,0.46",
            "0.01",
            "the lower first",
        ),
        (
            "pillars[0].spacing_over_length=0.46",
            "0.01",
            "give two numbers",
        ),
        (
            "pillars[0].spacing_over_length=0.46,x",
            "0.01",
            "two numbers",
        ),
        (
            "pillars[0].spacing_over_length=0.46,0.54",
            "0.5",
            "below the range's width",
        ),
        (
            "pillars[0].spacing_over_length=0.46,0.54",
            "NaN",
            "must be positive",
        ),
        (
            "pillars[0].spacing_over_length",
            "0.01",
            "expected FIELD=LOW,HIGH",
        ),
    ] {
        let (code, text) = wormsim(&[
            "boundary",
            "scenes/paper/fig4d.ron",
            "--along",
            along,
            "--tolerance",
            tolerance,
        ]);
        assert_eq!(code, 2, "{along} {tolerance}: {text}");
        assert!(text.contains("--along"), "{text}");
        assert!(text.contains(expected), "{expected:?} in {text}");
    }
}
