//! The free swimmer against the paper (MODEL.md section 5) and Purcell's point: with
//! RPY it swims head first at V/(f L) within 5 % of 0.0664, converged in dt with both
//! schemes (BDF2 at 300 steps per period within 1 % of 4x smaller steps); with isotropic
//! local drag it cannot swim at all.

mod common;

use common::*;
use wormsim::Simulation;
use wormsim::scene::schema::{HydrodynamicsSpec, SchemeSpec};

#[test]
fn rpy_free_swimmer_swims_head_first_at_the_papers_speed() {
    let (speed, displacement, worst) = free_swimmer_speed(SchemeSpec::Bdf2, 300, 3.0);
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
fn bdf2_at_300_steps_per_period_is_within_one_percent_of_4x_smaller_steps() {
    let (coarse, _, _) = free_swimmer_speed(SchemeSpec::Bdf2, 300, 3.0);
    let (fine, _, _) = free_swimmer_speed(SchemeSpec::Bdf2, 1200, 3.0);
    let difference = ((coarse - fine) / fine).abs();
    println!(
        "Bdf2 V/(fL): 300 steps/period {coarse:.6}, 1200 {fine:.6}, difference {difference:.2e}"
    );
    assert!(difference < 0.01, "{coarse} vs {fine}");
}

#[test]
fn ab2_speed_is_converged_in_dt_and_agrees_with_bdf2() {
    let (coarse, _, _) = free_swimmer_speed(SchemeSpec::Ab2, 4000, 3.0);
    let (fine, _, _) = free_swimmer_speed(SchemeSpec::Ab2, 8000, 3.0);
    let (implicit, _, _) = free_swimmer_speed(SchemeSpec::Bdf2, 1200, 3.0);
    println!(
        "Ab2 V/(fL): 4000 steps/period {coarse:.6}, 8000 {fine:.6}; Bdf2 at 1200: {implicit:.6}"
    );
    assert!(((coarse - fine) / fine).abs() < 2e-3, "{coarse} vs {fine}");
    assert!(
        ((fine - implicit) / fine).abs() < 2e-3,
        "{fine} vs {implicit}"
    );
}

#[test]
fn local_drag_cannot_propel_a_worm() {
    let resolved = scene_file("free_swimmer.ron", |s| {
        s.hydrodynamics = HydrodynamicsSpec::LocalDrag;
        s.time.duration = wormsim::scene::schema::DurationSpec::Periods(2.0);
    });
    let mut simulation = Simulation::new(&resolved).unwrap();
    run(&mut simulation, 300);
    let start = com(&simulation, 0);
    run(&mut simulation, 300);
    let speed = (com(&simulation, 0) - start).norm() / 33.0;
    println!("LocalDrag V/(fL) = {speed:.3e}");
    assert!(speed < 1e-6, "V/(fL) = {speed:.3e} with local drag");
}
