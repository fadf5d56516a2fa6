//! Held pillars with FCM stresslets (MODEL.md section 3): the stresslet iteration starts
//! from the last solve and the held-pillar iteration from the last pillar loads, so a
//! resumed run must carry both to continue bit for bit; the warm start must save Stokes
//! solves without moving the trajectory by more than the tolerances allow.

use std::path::Path;
use wormsim::Simulation;
use wormsim::scene;

/// A six-bead worm between two held pillars in a thin periodic box, FCM with stresslets
/// on a coarse grid, `extra` appended to the Fcm settings.
fn scene_text(extra: &str) -> String {
    format!(
        r#"Scene(
    worms: [(beads: 6, bending: WormNumber(20.0),
             gait: Wave((amplitude_times_length: 8.0, wavelengths_per_body: 0.75)),
             placement: (head: (4.0, 10.0, 2.2), heading_degrees: 0.0))],
    periodic_box: (20.0, 20.0, 4.4),
    pillars: [
        At(center: (10.0, 5.0, 2.2), radius: 2.0),
        At(center: (10.0, 15.0, 2.2), radius: 2.0),
    ],
    planar_motion: true,
    hydrodynamics: Fcm((stresslets: true, cells: (40, 40, 8){extra})),
    time: (step: StepsPerPeriod(200), duration: Periods(1.0)),
)"#
    )
}

fn simulation(text: &str) -> Simulation {
    let source = scene::parse(text, Path::new("<test>")).expect("scene parses");
    let resolved = scene::resolve::resolve(&source).expect("scene resolves");
    Simulation::new(&resolved).expect("simulation builds")
}

/// What `count` steps took.
struct Work {
    /// Stokes solves: mobility solves plus stresslet iterations.
    stokes: usize,
    /// Mobility (backend) solves.
    solves: usize,
    /// Broyden iterations.
    iterations: usize,
    /// The worst pillar slip of an accepted step.
    slip: f64,
}

/// Steps `count` steps.
fn advance(simulation: &mut Simulation, count: usize) -> Work {
    let mut work = Work {
        stokes: 0,
        solves: 0,
        iterations: 0,
        slip: 0.0,
    };
    for step in 0..count {
        simulation
            .step()
            .unwrap_or_else(|e| panic!("step {step}: {e}"));
        let d = simulation.diagnostics();
        work.stokes += d.mobility_solves + d.hydrodynamics_iterations;
        work.solves += d.mobility_solves;
        work.iterations += d.iterations;
        work.slip = work.slip.max(d.pillar_slip);
    }
    work
}

/// The largest distance between the two runs' particles.
fn largest_difference(a: &Simulation, b: &Simulation) -> f64 {
    let (a, b) = (a.particles().positions, b.particles().positions);
    a.iter()
        .zip(&b)
        .map(|(p, q)| (p - q).norm())
        .fold(0.0, f64::max)
}

#[test]
fn a_restored_run_continues_bit_identically_with_the_warm_start() {
    let text = scene_text("");
    let mut simulation = simulation(&text);
    advance(&mut simulation, 6);
    let saved = simulation.snapshot();
    let hydrodynamics = saved.hydrodynamics.as_ref().expect("warm state is saved");
    let warm = hydrodynamics.warm.as_ref().expect("stresslets are saved");
    assert_eq!(warm.unknowns.len(), 5 * warm.radii.len());
    assert!(warm.unknowns.iter().any(|s| *s != 0.0));
    assert_eq!(hydrodynamics.pillar_forces.len(), 2);
    let written = ron::to_string(&saved).expect("snapshot serialises");
    advance(&mut simulation, 4);
    let expected = simulation.snapshot();

    let mut resumed = self::simulation(&text);
    resumed
        .restore(&ron::from_str(&written).expect("snapshot reads back"))
        .expect("snapshot fits");
    advance(&mut resumed, 4);
    assert_eq!(resumed.snapshot(), expected);
}

#[test]
fn the_warm_start_saves_stokes_solves_and_keeps_the_trajectory() {
    let steps = 8;
    let mut warm = simulation(&scene_text(""));
    let mut cold = simulation(&scene_text(", stresslet_warm_start: false"));
    let (warm, cold) = (&mut warm, &mut cold);
    let Work {
        stokes: warm_stokes,
        slip: warm_slip,
        ..
    } = advance(warm, steps);
    let Work {
        stokes: cold_stokes,
        slip: cold_slip,
        ..
    } = advance(cold, steps);
    println!(
        "Stokes solves over {steps} steps: warm {warm_stokes}, cold {cold_stokes}; \
         slip warm {warm_slip:.2e}, cold {cold_slip:.2e}"
    );
    assert!(
        2 * warm_stokes < cold_stokes,
        "warm {warm_stokes} vs cold {cold_stokes}"
    );
    // The held solve stops at 0.3 of the stresslet tolerance (1e-5 here).
    assert!(warm_slip <= 3e-6, "warm slip {warm_slip:.3e}");
    assert!(cold_slip <= 3e-6, "cold slip {cold_slip:.3e}");
    let worst = largest_difference(warm, cold);
    // Both runs meet the kinematic tolerance 1e-7 dL (dL = 2.2 a) at every step.
    assert!(worst < 1e-6, "positions differ by {worst:.3e} a");
}

/// The early constraint iterates of a step solve the stresslets only as accurately as
/// their residual needs (systems/inexact.rs): fewer Stokes solves per mobility solve, and
/// the same trajectory as with the full stresslet tolerance at every iterate.
#[test]
fn inexact_early_iterates_save_stokes_solves_and_keep_the_trajectory() {
    let steps = 8;
    let mut inexact = simulation(&scene_text(""));
    let mut full = simulation(&scene_text(", stresslet_inexact_early_iterates: false"));
    let (a, b) = (advance(&mut inexact, steps), advance(&mut full, steps));
    let per_solve = |w: &Work| w.stokes as f64 / w.solves as f64;
    println!(
        "inexact: {} Stokes solves, {:.2} per mobility solve, {} Broyden iterations; \
         full: {} Stokes solves, {:.2} per mobility solve, {} Broyden iterations",
        a.stokes,
        per_solve(&a),
        a.iterations,
        b.stokes,
        per_solve(&b),
        b.iterations
    );
    assert!(
        per_solve(&a) <= 3.0,
        "{:.2} Stokes solves per mobility solve",
        per_solve(&a)
    );
    assert!(
        a.stokes < b.stokes,
        "inexact {} vs full {}",
        a.stokes,
        b.stokes
    );
    // The step ends on an iterate at the full tolerance: the slip bound is the same.
    assert!(a.slip <= 3e-6, "slip {:.3e}", a.slip);
    let worst = largest_difference(&inexact, &full);
    assert!(worst < 1e-6, "positions differ by {worst:.3e} a");
}
