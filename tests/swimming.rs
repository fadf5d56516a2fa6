//! The free swimmer against the paper (MODEL.md section 5) and Purcell's point: with
//! RPY it swims head first at V/(f L) within 5 % of 0.0664; with isotropic local drag it
//! cannot swim at all; every accepted step satisfies the paper's constraint tolerance.

mod common;

use common::*;
use wormsim::Simulation;
use wormsim::scene::schema::HydrodynamicsSpec;

#[test]
fn rpy_free_swimmer_swims_head_first_at_the_papers_speed() {
    let (speed, displacement, worst) = free_swimmer_speed(4000, 3.0);
    println!("V/(fL) = {speed:.5}, displacement {displacement:?}, worst residual {worst:.3e}");
    // Heading 0: head first means towards +x.
    assert!(
        displacement.x > 0.0,
        "the worm swims tail first: {displacement:?}"
    );
    let paper = 0.0664;
    assert!(
        ((speed - paper) / paper).abs() < 0.05,
        "V/(fL) = {speed:.5}, paper {paper}"
    );
    assert!(
        worst < 3.1e-4,
        "a step was accepted with max |g|/dL = {worst:.3e}"
    );
}

#[test]
fn rpy_speed_is_converged_in_dt() {
    let (coarse, _, _) = free_swimmer_speed(4000, 2.0);
    let (fine, _, _) = free_swimmer_speed(8000, 2.0);
    println!("V/(fL): 4000 steps/period {coarse:.6}, 8000 steps/period {fine:.6}");
    assert!(((coarse - fine) / fine).abs() < 2e-3, "{coarse} vs {fine}");
}

#[test]
fn local_drag_cannot_propel_a_worm() {
    let resolved = scene_file("free_swimmer.ron", |s| {
        s.hydrodynamics = HydrodynamicsSpec::LocalDrag;
        s.time.duration = wormsim::scene::schema::DurationSpec::Periods(2.0);
    });
    let mut simulation = Simulation::new(&resolved).unwrap();
    run(&mut simulation, 4000);
    let start = com(&simulation, 0);
    run(&mut simulation, 4000);
    let speed = (com(&simulation, 0) - start).norm() / 33.0;
    println!("LocalDrag V/(fL) = {speed:.3e}");
    assert!(speed < 1e-6, "V/(fL) = {speed:.3e} with local drag");
}
