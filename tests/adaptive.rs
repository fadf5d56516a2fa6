//! Adaptive safety of the time stepping: a step whose Broyden solve does not converge
//! within its limit is retried from the same state as 2, 4, ... substeps, the run goes
//! on at the full dt afterwards and reports the retries; a step that cannot converge at
//! the smallest substep fails the run instead of being accepted.

mod common;

use common::*;
use wormsim::Simulation;
use wormsim::engine::StepFailure;
use wormsim::scene::schema::DurationSpec;

#[test]
fn unconverged_steps_are_retried_in_substeps_and_dt_recovers() {
    let resolved = scene_file("free_swimmer.ron", |s| {
        s.solver.max_iterations = 3;
        s.time.duration = DurationSpec::Periods(1.0);
    });
    let mut simulation = Simulation::new(&resolved).unwrap();
    let (mut retried, mut full) = (0, 0);
    for step in 1..=resolved.steps {
        simulation.step().unwrap();
        let d = simulation.diagnostics();
        assert!(d.max_residual_over_dl < 3.1e-4);
        assert!(d.substeps.is_power_of_two());
        if d.substeps > 1 {
            retried += 1;
        } else {
            full += 1;
        }
        // Time stays on the dt grid whatever the substeps.
        let clock = simulation.clock();
        assert_eq!(clock.step, step);
        assert!((clock.time - step as f64 * resolved.dt).abs() < 1e-12);
        assert_eq!(clock.substeps, 1, "dt recovers after a retried step");
    }
    println!("{retried} steps retried, {full} at the full dt");
    assert!(
        retried > 0,
        "no step needed a retry: the test does not exercise it"
    );
    assert!(full > retried, "dt did not recover after retries");
}

#[test]
fn a_step_that_cannot_converge_fails_the_run() {
    let resolved = scene_file("free_swimmer.ron", |s| {
        s.solver.max_iterations = 1;
        s.solver.max_halvings = 1;
    });
    let mut simulation = Simulation::new(&resolved).unwrap();
    let error = simulation.step().unwrap_err();
    println!("{error}");
    assert!(matches!(error.failure, StepFailure::NotConverged { .. }));
    assert!(error.to_string().contains("also as 2 substeps"), "{error}");
    assert_eq!(simulation.clock().step, 0, "nothing was accepted");
}
