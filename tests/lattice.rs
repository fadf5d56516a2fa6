//! A worm in the paper's pillar lattice (MODEL.md sections 1, 3 and 5): at every
//! accepted step the constraints hold to the paper's tolerance, no bead enters a pillar
//! and the held pillars do not move; after a few beats the worm swims along a lattice
//! diagonal at the locking speed V = sqrt(2) q f of the paper (q/L = 0.47, R/L = 0.177,
//! W = 11.3, below the critical spacing), out through the periodic box with continuous
//! coordinates. Held pillars stay still in FCM too.

mod common;

use common::*;
use wormsim::arrays::SolverArrays;
use wormsim::components::{Fixed, Position, Radius};
use wormsim::scene::resolve::separation;
use wormsim::{Simulation, Vec3};

/// The paper's lattice at q/L = 0.47, the worm started straight along a row channel.
fn lattice_scene(hydrodynamics: &str, steps_per_period: usize, periods: f64) -> String {
    format!(
        r#"Scene(
            worms: [(
                beads: 15,
                bending: WormNumber(11.3),
                gait: Wave((amplitude_times_length: 8.25, wavelengths_per_body: 0.75)),
                placement: (lattice_position: (1.5, 0.5)),
            )],
            pillars: [Lattice(spacing_over_length: 0.47, radius_over_length: 0.177)],
            hydrodynamics: {hydrodynamics},
            time: (step: StepsPerPeriod({steps_per_period}), duration: Periods({periods})),
        )"#
    )
}

/// Pillar centres and radii.
fn pillars(simulation: &mut Simulation) -> Vec<(Vec3, f64)> {
    let world = simulation.world_mut();
    let mut query = world.query::<(&Fixed, &Position, &Radius)>();
    query.iter(world).map(|(_, p, r)| (p.0, r.0)).collect()
}

/// Step through the run checking every accepted step; returns the worm's centre of mass
/// at the start of each period.
fn run_checked(simulation: &mut Simulation, steps: u64, steps_per_period: u64) -> Vec<Vec3> {
    let periodic_box = simulation
        .world()
        .resource::<wormsim::resources::PeriodicBox>()
        .0;
    let pillars = pillars(simulation);
    let mut starts = vec![com(simulation, 0)];
    let (mut worst_residual, mut worst_slip, mut closest) = (0.0f64, 0.0f64, f64::INFINITY);
    for step in 1..=steps {
        simulation
            .step()
            .unwrap_or_else(|e| panic!("step {step}: {e}"));
        let diagnostics = simulation.diagnostics();
        worst_residual = worst_residual.max(diagnostics.max_residual_over_dl);
        worst_slip = worst_slip.max(diagnostics.pillar_slip);
        let arrays = simulation.world().resource::<SolverArrays>();
        for (y, a) in simulation.particles().positions.iter().zip(&arrays.radii) {
            for (centre, radius) in &pillars {
                let gap = separation(*y, *centre, periodic_box).norm() / (a + radius);
                closest = closest.min(gap);
            }
        }
        if step % steps_per_period == 0 {
            starts.push(com(simulation, 0));
        }
    }
    println!(
        "max |g|/dL {worst_residual:.2e}, pillar slip {worst_slip:.2e} of the speed, \
         closest bead at {closest:.4} (a + R)"
    );
    assert!(
        worst_residual < 3.1e-4,
        "max |g_j|/dL = {worst_residual:.3e}"
    );
    assert!(
        worst_slip < 1e-6,
        "pillar slip {worst_slip:.3e} of the speed"
    );
    assert!(
        closest > 1.0,
        "a bead came to {closest} (a + R) of a pillar centre"
    );
    starts
}

#[test]
fn a_worm_in_the_paper_lattice_locks_onto_a_diagonal_at_sqrt2_q_f() {
    let resolved = scene(&lattice_scene("Rpy", 1000, 4.0));
    let lattice = resolved.lattice.expect("the scene has a lattice");
    let length = resolved.worms[0].length;
    let mut simulation = Simulation::new(&resolved).unwrap();
    let starts = run_checked(&mut simulation, resolved.steps, 1000);
    // The last two periods, f = 1.
    let displacement = starts[4] - starts[2];
    let speed = displacement.norm() / 2.0 / length;
    let locked = 2f64.sqrt() * lattice.spacing / length;
    let heading = displacement
        .y
        .atan2(displacement.x)
        .to_degrees()
        .rem_euclid(90.0);
    println!("V/(fL) = {speed:.4} vs sqrt(2) q/L = {locked:.4}, heading {heading:.1} deg");
    assert!(
        (speed - locked).abs() < 0.05 * locked,
        "V/(fL) = {speed:.4}, not locked at {locked:.4}"
    );
    assert!((heading - 45.0).abs() < 10.0, "heading {heading:.1} deg");
    // It swam out of the box through the periodic images, with continuous coordinates:
    // each beat moved it by about one lattice diagonal.
    let edge = resolved.periodic_box.unwrap()[0];
    let travelled = starts[4] - starts[0];
    assert!(travelled.norm() > edge, "travelled {travelled:?}");
    for pair in starts[2..].windows(2) {
        let beat = (pair[1] - pair[0]).norm();
        assert!(
            (beat - 2f64.sqrt() * lattice.spacing).abs() < 0.05 * beat,
            "beat {beat}"
        );
    }
}

#[test]
fn held_fcm_pillars_stay_still_in_the_lattice() {
    let resolved = scene(&lattice_scene("Fcm((grid_spacing_factor: 1.3))", 300, 0.02));
    let mut simulation = Simulation::new(&resolved).unwrap();
    run_checked(&mut simulation, resolved.steps, 300);
    assert!(simulation.diagnostics().mobility_solves >= 2);
}

/// The `Bdf2` Jacobian model holds the pillars near the worm still (RPY reduced
/// mobility, systems/held_model.rs): Broyden then needs about as few iterations among
/// pillars as in open fluid. Without the pillars in the model the same run needs 5.4
/// iterations per step.
#[test]
fn the_jacobian_model_with_held_pillars_keeps_the_lattice_step_short() {
    let resolved = scene(&lattice_scene("Rpy", 300, 0.3));
    let mut simulation = Simulation::new(&resolved).unwrap();
    let mut iterations = 0;
    for step in 1..=resolved.steps {
        simulation
            .step()
            .unwrap_or_else(|e| panic!("step {step}: {e}"));
        iterations += simulation.diagnostics().iterations;
    }
    let per_step = iterations as f64 / resolved.steps as f64;
    println!("{per_step:.2} Broyden iterations per step");
    assert!(per_step < 4.2, "{per_step:.2} Broyden iterations per step");
}
