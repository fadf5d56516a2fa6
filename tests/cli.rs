//! The command line as a user meets it: `wormsim validate` runs the FCM validation cases
//! and passes them all; `wormsim check` on an FCM scene reports the grid the spacing rule
//! chose and the Gaussian support, and how its held pillars are held (as a lattice, or
//! one by one); every shipped scene checks clean.

mod common;

use common::wormsim;
use std::path::Path;

#[test]
fn validate_passes_every_case() {
    let (code, text) = wormsim(&["validate"]);
    assert_eq!(code, 0, "{text}");
    assert!(
        text.contains("self-mobility vs Hasimoto, a/L = 0.1"),
        "{text}"
    );
    assert!(text.contains(" 0 failed"), "{text}");
    assert!(!text.contains("FAIL"), "{text}");
}

#[test]
fn check_reports_the_fcm_grid_of_the_lattice_box() {
    let (code, text) = wormsim(&[
        "check",
        "scenes/fcm/free_swimmer_lattice_box.ron",
        "--set",
        "hydrodynamics=Fcm(())",
    ]);
    assert_eq!(code, 0, "{text}");
    // dx <= (2/3) sigma_X(a) = 0.3032 a: 46.53 / 0.3032 = 153.5 -> 160 and
    // 12.1472 / 0.3032 = 40.1 -> 45 (the next 2^i 3^j 5^k).
    assert!(text.contains("160 x 160 x 45 cells"), "{text}");
    assert!(text.contains("Gaussians cut below 1e-7 of peak"), "{text}");
    assert!(text.contains("bending is implicit"), "{text}");
}

#[test]
fn check_reports_how_the_held_pillars_are_held() {
    let (code, text) = wormsim(&["check", "scenes/paper/lattice.ron"]);
    assert_eq!(code, 0, "{text}");
    assert!(
        text.contains(
            "held         9 particles in each solve, filling a 3 x 3 x 1 lattice: spread as \
             one, G_hh from 11 unit solves"
        ),
        "{text}"
    );
    // The swarm's 18 x 18 pillars: spread in Fourier space as one, although one by one
    // they would be spread on the grid.
    let (code, text) = wormsim(&[
        "check",
        "scenes/swarm.ron",
        "--set",
        "hydrodynamics=Fcm((method: Fast, stresslets: true))",
    ]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("filling a 18 x 18 x 1 lattice"), "{text}");
    let pillar_line = text
        .lines()
        .find(|l| l.trim_start().starts_with("radius 5.841"));
    assert!(
        pillar_line.is_some_and(|l| l.contains("x324") && l.contains("spread in Fourier space")),
        "{text}"
    );
    // One more pillar of the same radius (0.177 L), off the lattice and its plane: every
    // pillar's unit solves and a dense inverse.
    let (code, text) = wormsim(&[
        "check",
        "scenes/paper/lattice.ron",
        "--set",
        "pillars=[Lattice(spacing_over_length: 0.47, radius_over_length: 0.177, cells: (3, 3)), \
         At(center: (23.265, 38.775, 6.07), radius: 5.840999999999999)]",
    ]);
    assert_eq!(code, 0, "{text}");
    assert!(
        text.contains(
            "held         10 particles in each solve: G_hh from 110 unit solves, inverted as a \
             dense matrix"
        ),
        "{text}"
    );
}

#[test]
fn every_shipped_scene_checks_clean() {
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut paths: Vec<_> = std::fs::read_dir(&scenes)
        .unwrap()
        .chain(std::fs::read_dir(scenes.join("fcm")).unwrap())
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "ron"))
        .collect();
    paths.sort();
    assert!(paths.len() >= 7, "{paths:?}");
    for path in paths {
        let (code, text) = wormsim(&["check", path.to_str().unwrap()]);
        assert_eq!(code, 0, "{}: {text}", path.display());
    }
}
