//! Mechanics checks that catch sign, index and bookkeeping errors (MODEL.md sections
//! 2 and 4): relaxation to the preferred arc, force- and torque-free internal loads,
//! the constraint tolerance over a whole run, and the integrator's order.

mod common;

use common::*;
use wormsim::arrays::SolverArrays;
use wormsim::scene::schema::{DurationSpec, SchemeSpec, StepSpec};
use wormsim::systems::constraint::{add_constraint_loads, link_residuals};
use wormsim::systems::drive::add_drive_torques;
use wormsim::systems::elastic::add_bending_torques;
use wormsim::{Simulation, Vec3};

#[test]
fn static_curvature_relaxes_to_an_arc_of_that_curvature() {
    let resolved = scene_file("arc_relaxation.ron", |_| {});
    let mut simulation = Simulation::new(&resolved).unwrap();
    run(&mut simulation, resolved.steps);
    let kappa = 0.03;
    let tangents = &simulation.worm_tangents()[0];
    for (j, pair) in tangents.windows(2).enumerate() {
        let discrete = pair[0].cross(&pair[1]).z / 2.2;
        println!("link {j}: curvature {discrete:.6}");
        assert!(
            ((discrete - kappa) / kappa).abs() < 0.01,
            "link {j}: curvature {discrete} vs preferred {kappa}"
        );
    }
}

const FREE_SWIMMER_SHORT: &str = r#"Scene(
    worms: [(
        beads: 15,
        bending: WormNumber(22.6),
        gait: Wave((amplitude_times_length: 8.25, wavelengths_per_body: 0.75)),
        placement: (heading_degrees: 30.0),
    )],
    hydrodynamics: Rpy,
    time: (step: StepsPerPeriod(4000), duration: Periods(0.25)),
)"#;

#[test]
fn internal_loads_are_force_free_and_torque_free() {
    let resolved = scene(FREE_SWIMMER_SHORT);
    let mut simulation = Simulation::new(&resolved).unwrap();
    run(&mut simulation, 200);
    let live = simulation.world().resource::<SolverArrays>();
    let committed = simulation.particles();
    let worm = &live.worms[0];
    // Elastic and drive torques of the committed configuration are pure couples.
    let mut internal = vec![Vec3::zeros(); committed.positions.len()];
    add_bending_torques(worm, &committed.tangents, &mut internal);
    add_drive_torques(worm, simulation.clock().time, &mut internal);
    let sum: Vec3 = internal.iter().sum();
    let scale = internal.iter().map(|t| t.norm()).fold(0.0, f64::max);
    assert!(
        sum.norm() < 1e-12 * scale,
        "sum of tau^E + tau^D = {sum} (scale {scale})"
    );
    // Constraint loads of the accepted multipliers on the accepted configuration.
    let mut forces = vec![Vec3::zeros(); committed.positions.len()];
    let mut torques = vec![Vec3::zeros(); committed.positions.len()];
    add_constraint_loads(
        &live.worms,
        &committed.tangents,
        &live.multipliers,
        &mut forces,
        &mut torques,
    );
    let scale = live
        .multipliers
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max);
    let force: Vec3 = forces.iter().sum();
    assert!(
        force.norm() < 1e-12 * scale,
        "sum F^C = {force} (|lambda| up to {scale})"
    );
    let torque: Vec3 = (0..committed.positions.len())
        .map(|n| torques[n] + committed.positions[n].cross(&forces[n]))
        .sum();
    let mut residuals = vec![Vec3::zeros(); live.link_count()];
    link_residuals(
        &live.worms,
        &committed.positions,
        &committed.tangents,
        &mut residuals,
    );
    let expected: Vec3 = residuals
        .iter()
        .zip(&live.multipliers)
        .map(|(g, l)| g.cross(l))
        .sum();
    let bound: f64 = residuals
        .iter()
        .zip(&live.multipliers)
        .map(|(g, l)| g.norm() * l.norm())
        .sum();
    println!(
        "|sum (tau^C + Y x F^C)| = {:.3e}, |sum g x lambda| = {:.3e}, bound {bound:.3e}",
        torque.norm(),
        expected.norm()
    );
    assert!(torque.norm() <= bound + 1e-9 * scale);
    assert!((torque - expected).norm() < 1e-9 * scale);
}

#[test]
fn every_accepted_step_meets_the_constraint_tolerance() {
    let resolved = scene_file("two_worms.ron", |s| {
        s.time.duration = DurationSpec::Periods(1.0);
    });
    let mut simulation = Simulation::new(&resolved).unwrap();
    let mut worst: f64 = 0.0;
    for _ in 0..resolved.steps {
        simulation.step().unwrap();
        let d = simulation.diagnostics();
        assert!(
            d.max_residual_over_dl < 3.1e-4,
            "step accepted at {:.3e}",
            d.max_residual_over_dl
        );
        // Independently recompute the residual from the committed state.
        let arrays = simulation.world().resource::<SolverArrays>();
        let committed = simulation.particles();
        let mut residuals = vec![Vec3::zeros(); arrays.link_count()];
        link_residuals(
            &arrays.worms,
            &committed.positions,
            &committed.tangents,
            &mut residuals,
        );
        let max = residuals.iter().map(|g| g.norm() / 2.2).fold(0.0, f64::max);
        assert!(max < 3.1e-4, "committed state has max |g|/dL = {max:.3e}");
        worst = worst.max(max);
    }
    println!(
        "worst committed max |g|/dL over {} steps: {worst:.3e}",
        resolved.steps
    );
}

/// Head position after one period at `steps_per_period`, constraints solved tightly.
fn head_after_one_period(scheme: SchemeSpec, steps_per_period: usize) -> Vec3 {
    let resolved = scene_file("free_swimmer.ron", |s| {
        s.time.step = StepSpec::StepsPerPeriod(steps_per_period);
        s.time.duration = DurationSpec::Periods(1.0);
        s.solver.tolerance = 1e-11;
        s.solver.kinematic_tolerance = 1e-11;
        s.solver.scheme = scheme;
    });
    let mut simulation = Simulation::new(&resolved).unwrap();
    run(&mut simulation, resolved.steps);
    simulation.worm_positions()[0][0]
}

fn observed_order(scheme: SchemeSpec, coarsest: usize) -> f64 {
    let y: Vec<Vec3> = [1, 2, 4, 8]
        .iter()
        .map(|k| head_after_one_period(scheme, coarsest * k))
        .collect();
    for w in y.windows(2) {
        println!("diff {:.3e}", (w[0] - w[1]).norm());
    }
    let (e1, e2) = ((y[0] - y[1]).norm(), (y[1] - y[2]).norm());
    let order = (e1 / e2).log2();
    println!("{scheme:?}: successive differences {e1:.3e}, {e2:.3e} -> order {order:.3}");
    order
}

#[test]
fn ab2_converges_at_second_order_and_euler_at_first() {
    let ab2 = observed_order(SchemeSpec::Ab2, 6000);
    assert!((ab2 - 2.0).abs() < 0.15, "Ab2 order {ab2}");
    let euler = observed_order(SchemeSpec::Euler, 2500);
    assert!((euler - 1.0).abs() < 0.15, "Euler order {euler}");
}

#[test]
fn bdf2_converges_at_second_order() {
    let bdf2 = observed_order(SchemeSpec::Bdf2, 300);
    assert!((bdf2 - 2.0).abs() < 0.15, "Bdf2 order {bdf2}");
}
