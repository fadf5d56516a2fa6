//! The one hydrodynamics seam: `wormsim check` prints the report of the backend the
//! engine builds for the scene (every particle radius with its count and spreading
//! mode, the same grid) for every FCM scene shipped in `scenes/`, and the backend's static
//! memory estimate is for the grid it then builds; the backend's inner
//! solve reaches the step's diagnostics, and a stresslet solve stopped at its iteration
//! limit fails the step with an error naming the stresslet solve.

mod common;

use common::*;
use std::path::{Path, PathBuf};
use std::process::Command;
use wormsim::Simulation;
use wormsim::hydrodynamics::{Fcm, backend_memory, particle_radii};
use wormsim::resources::Hydrodynamics;
use wormsim::scene::schema::HydrodynamicsSpec;

/// Workers the backends' grid passes are split for (the results do not depend on it).
const THREADS: usize = 1;

fn scenes(directory: &Path, found: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(directory).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            scenes(&path, found);
        } else if path.extension().is_some_and(|e| e == "ron") {
            found.push(path);
        }
    }
}

/// The lines of `check`'s output from the FCM report's title to the line before
/// `output:`.
fn printed_report(scene: &Path) -> String {
    let output = Command::new(env!("CARGO_BIN_EXE_wormsim"))
        .arg("check")
        .arg(scene)
        .output()
        .unwrap();
    assert!(output.status.success(), "{output:?}");
    let text = String::from_utf8_lossy(&output.stdout).into_owned();
    let start = text
        .find("FCM (")
        .unwrap_or_else(|| panic!("{}: no FCM report in\n{text}", scene.display()));
    let end = start + text[start..].find("\noutput:").unwrap();
    text[start..end].to_string()
}

#[test]
fn check_prints_the_fcm_report_of_the_backend_the_engine_builds() {
    let mut found = Vec::new();
    scenes(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes"),
        &mut found,
    );
    found.sort();
    let mut checked = 0;
    for path in found {
        let resolved = wormsim::scene::load(&path).unwrap();
        if !matches!(resolved.scene.hydrodynamics, HydrodynamicsSpec::Fcm(_)) {
            continue;
        }
        let printed = printed_report(&path);
        let simulation = Simulation::new(&resolved).unwrap();
        let built = simulation.world().resource::<Hydrodynamics>().0.report();
        assert_eq!(Some(printed.clone()), built, "{}", path.display());
        let HydrodynamicsSpec::Fcm(settings) = &resolved.scene.hydrodynamics else {
            unreachable!()
        };
        let edges = resolved.periodic_box.unwrap();
        let fcm = Fcm::new(
            settings,
            resolved.viscosity,
            edges,
            &particle_radii(&resolved),
            THREADS,
        );
        let cells = fcm.unwrap().cells().map(|c| c as u64);
        let estimate = backend_memory(&resolved);
        assert_eq!(estimate.grid, Some(cells), "{}", path.display());
        // Every particle (beads, spheres, pillars) is counted under its radius.
        let radii = particle_radii(&resolved);
        let mut distinct = radii.clone();
        distinct.sort_by(f64::total_cmp);
        distinct.dedup();
        for radius in distinct {
            let count = radii.iter().filter(|&&r| r == radius).count();
            // The report prints each radius rounded (to 12 significant digits).
            let line = format!("radius {radius}");
            let listed = printed
                .lines()
                .find(|l| {
                    l.trim_start()
                        .strip_prefix("radius ")
                        .and_then(|rest| rest.split_whitespace().next())
                        .and_then(|shown| shown.parse::<f64>().ok())
                        .is_some_and(|shown| (shown - radius).abs() <= 1e-11 * radius)
                })
                .unwrap_or_else(|| panic!("{}: no {line} in\n{printed}", path.display()));
            assert!(
                listed.contains(&format!("x{count} ")),
                "{}: {listed} should count {count}",
                path.display()
            );
        }
        if !resolved.pillars.is_empty() {
            assert!(
                printed.contains("spread in Fourier space"),
                "{}: the pillars' spectral spreading is missing:\n{printed}",
                path.display()
            );
        }
        checked += 1;
    }
    // The sphere-only scene, the paper's lattice and the three scenes/fcm boxes.
    assert!(checked >= 5, "only {checked} FCM scenes found");
}

/// The rigid spheres with the stresslet iteration capped at `limit` conjugate-gradient
/// steps (the stresslets are solved inside each mobility solve, not by the step).
fn capped_spheres(limit: usize) -> wormsim::scene::ResolvedScene {
    rigid_spheres(
        &format!(
            "stresslet_tolerance: 1e-10, stresslet_max_iterations: {limit}, \
             stresslet_inexact_early_iterates: false, stresslets_in_step: false"
        ),
        "Dt(0.5)",
    )
}

#[test]
fn stresslet_iterations_reach_the_step_diagnostics() {
    let resolved = capped_spheres(100);
    let mut simulation = Simulation::new(&resolved).unwrap();
    simulation.step().unwrap();
    let diagnostics = simulation.diagnostics();
    println!(
        "{} mobility solves, {} stresslet iterations",
        diagnostics.mobility_solves, diagnostics.hydrodynamics_iterations
    );
    // Three unequal spheres about 0.2 a apart strain each other: to 1e-10 (at every
    // iterate: the scene turns the inexact early iterates off) no solve converges in one
    // stresslet iteration.
    assert!(diagnostics.hydrodynamics_iterations > diagnostics.mobility_solves);
}

#[test]
fn a_stresslet_solve_at_its_iteration_limit_fails_the_step() {
    let resolved = capped_spheres(1);
    let mut simulation = Simulation::new(&resolved).unwrap();
    let error = simulation
        .step()
        .expect_err("a stresslet solve capped at one iteration was accepted");
    let message = error.to_string();
    println!("{message}");
    assert!(
        message.contains("stage Hydrodynamics")
            && message.contains("stresslet solve did not converge in 1 iterations"),
        "{message}"
    );
}
