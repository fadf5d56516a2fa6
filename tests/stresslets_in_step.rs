//! The stresslets as unknowns of the implicit step (`FcmSettings::stresslets_in_step`,
//! docs/fcm.md section 2, "Stresslets in the step"). Backend level: one Stokes solve with
//! the moving particles' stresslets given and the held pillars made rigid inside it
//! reproduces the conjugate-gradient rigid solve when it is given that solve's
//! stresslets, its inner residuals (the Xi-weighted strain rates) vanish there and not
//! elsewhere, and the pillars are still and strain-free to round-off. Engine level: a
//! worm among held pillars follows the iterated full model within the tolerances, with
//! one Stokes solve per residual evaluation, and planar motion keeps the out-of-plane
//! stresslets at zero.

mod common;

use common::{
    LATTICE_PART_BOX, full_lattice_pillars, hold_chain, lattice_pillars, rigid_spheres,
    worm_between_pillars,
};
use wormsim::arrays::PillarView;
use wormsim::mobility::{Mobility, Motion};
use wormsim::systems::hydro::fcm::{Fcm, FcmMethod, FcmSettings};
use wormsim::{Simulation, Vec3};

const STRESSLET: usize = 5;

fn backend(method: FcmMethod, pillars: &PillarView) -> Fcm {
    let settings = FcmSettings {
        method,
        stresslets: true,
        stresslet_tolerance: Some(1e-12),
        stresslet_warm_start: false,
        ..FcmSettings::default()
    };
    let mut radii = vec![1.0; 6];
    radii.extend_from_slice(pillars.radii());
    Fcm::new(&settings, 1.0, LATTICE_PART_BOX, &radii, 2).expect("FCM builds")
}

/// One held solve of the chain (one bead 0.4 a from a pillar's surface), with the
/// beads' stresslets given or iterated on.
fn held_solve(fcm: &mut Fcm, given: Option<&[f64]>, pillars: &PillarView) -> (Motion, usize, f64) {
    fcm.give_inner_unknowns(given);
    let (motion, solves, mut hold) = hold_chain(fcm, 22.75, pillars.clone());
    fcm.give_inner_unknowns(None);
    assert!(
        hold.holds_in_solve(fcm),
        "the pillars are held in the solve"
    );
    (motion, solves, hold.relative_slip)
}

fn largest(values: impl Iterator<Item = f64>) -> f64 {
    values.map(f64::abs).fold(0.0, f64::max)
}

fn check(method: FcmMethod, pillars: PillarView) {
    let label = format!("{method:?}, {} pillars", pillars.len());
    let mut iterated = backend(method, &pillars);
    let (reference, _, _) = held_solve(&mut iterated, None, &pillars);
    let warm = iterated
        .warm_state()
        .expect("the rigid solve keeps its stresslets");
    let moving = STRESSLET * 6;
    let bead_stresslets = &warm.unknowns[..moving];

    let mut given = backend(method, &pillars);
    assert_eq!(given.inner_unknowns_per_particle(), STRESSLET);
    let (motion, solves, slip) = held_solve(&mut given, Some(bead_stresslets), &pillars);
    assert_eq!(solves, 1, "{label}: one Stokes solve");
    assert_eq!(
        given.last_solve().stokes_solves,
        1,
        "{label}: no iteration inside the solve"
    );
    assert!(slip < 1e-12, "{label}: slip {slip:e}");
    // The strain-rate scale of the motion, as the iteration measures it.
    let scale = largest(reference.velocities.iter().map(|v| v.norm()));
    let residuals = given
        .inner_residuals()
        .expect("the given solve answers")
        .to_vec();
    assert_eq!(residuals.len(), STRESSLET * (6 + pillars.len()));
    let beads_left = largest(residuals[..moving].iter().copied());
    let pillars_left = largest(residuals[moving..].iter().copied());
    assert!(
        beads_left < 1e-11 * scale,
        "{label}: the iterated stresslets leave strain {beads_left:e} of {scale:e}"
    );
    assert!(
        pillars_left < 1e-14 * scale,
        "{label}: rigid pillars strain at {pillars_left:e}"
    );
    let dv = largest(
        motion
            .velocities
            .iter()
            .zip(&reference.velocities)
            .map(|(a, b)| (a - b).norm()),
    );
    assert!(dv < 1e-12 * scale, "{label}: velocities differ by {dv:e}");
    // The pillars' stresslets found inside the solve are the iterated ones.
    let rigid = given
        .warm_state()
        .expect("the given solve keeps its stresslets");
    let pillar_scale = largest(warm.unknowns[moving..].iter().copied());
    let ds = largest(
        rigid.unknowns[moving..]
            .iter()
            .zip(&warm.unknowns[moving..])
            .map(|(a, b)| a - b),
    );
    assert!(
        pillar_scale > 0.0 && ds < 1e-8 * pillar_scale,
        "{label}: pillar stresslets differ by {ds:e} of {pillar_scale:e}"
    );

    // Without their stresslets the beads are not rigid: the residual is of the order of
    // the strain rates themselves.
    let zeros = vec![0.0; moving];
    held_solve(&mut given, Some(&zeros), &pillars);
    let unbalanced = largest(
        given.inner_residuals().expect("answers")[..moving]
            .iter()
            .copied(),
    );
    assert!(
        unbalanced > 1e-2 * scale,
        "{label}: zero stresslets leave strain {unbalanced:e} of {scale:e}"
    );
}

#[test]
fn exact_fcm_with_given_stresslets_reproduces_the_rigid_solve_in_one_stokes_solve() {
    check(FcmMethod::Exact, lattice_pillars());
}

#[test]
fn fast_fcm_with_given_stresslets_reproduces_the_rigid_solve_in_one_stokes_solve() {
    check(FcmMethod::Fast, lattice_pillars());
}

/// The same with a full lattice of rigid pillars, held through the block-circulant
/// inverse of one pillar's 11 unit solves (`held_lattice`).
#[test]
fn fast_fcm_with_given_stresslets_makes_a_full_lattice_of_pillars_rigid_in_one_stokes_solve() {
    check(FcmMethod::Fast, full_lattice_pillars());
}

/// Bead positions after `steps` steps, and the Stokes solves they took.
fn run(simulation: &mut Simulation, steps: usize, in_step: bool) -> (Vec<[f64; 3]>, usize) {
    let mut stokes = 0;
    for step in 0..steps {
        simulation
            .step()
            .unwrap_or_else(|e| panic!("step {step}: {e}"));
        let d = simulation.diagnostics();
        stokes += d.mobility_solves + d.hydrodynamics_iterations;
        if in_step {
            assert_eq!(d.hydrodynamics_iterations, 0, "step {step}: {d:?}");
            assert_eq!(d.mobility_solves, d.iterations + 1, "step {step}: {d:?}");
        }
        assert!(d.pillar_slip < 1e-12, "step {step}: {d:?}");
    }
    (simulation.snapshot().positions, stokes)
}

#[test]
fn the_step_with_the_stresslets_follows_the_iterated_full_model_at_a_third_of_the_solves() {
    let steps = 12;
    let mut carried = worm_between_pillars("");
    let (positions, stokes) = run(&mut carried, steps, true);
    let mut iterated = worm_between_pillars(", stresslets_in_step: false");
    let (expected, iterated_stokes) = run(&mut iterated, steps, false);
    let apart = positions
        .iter()
        .zip(&expected)
        .map(|(a, b)| (Vec3::from(*a) - Vec3::from(*b)).norm())
        .fold(0.0, f64::max);
    // Both end their steps at kinematic residuals of 1e-7 dL a step.
    assert!(apart < 2e-6, "the two full models are {apart:e} a apart");
    assert!(
        3 * stokes <= iterated_stokes,
        "{stokes} Stokes solves against {iterated_stokes} iterated"
    );
    // Planar motion: the out-of-plane stresslets (coordinates B4, B5) stay zero.
    let warm = carried
        .snapshot()
        .hydrodynamics
        .and_then(|h| h.warm)
        .expect("the backend keeps its stresslets");
    for bead in 0..6 {
        let s = &warm.unknowns[STRESSLET * bead..STRESSLET * (bead + 1)];
        assert_eq!((s[3], s[4]), (0.0, 0.0), "bead {bead}: {s:?}");
        assert!(s[..3].iter().any(|c| *c != 0.0), "bead {bead}: {s:?}");
    }
}

/// The rigid spheres, their stresslets carried by the step unless `extra` says otherwise.
fn spheres(extra: &str) -> Simulation {
    let resolved = rigid_spheres(&format!("stresslet_tolerance: 1e-9{extra}"), "Dt(0.05)");
    Simulation::new(&resolved).expect("simulation builds")
}

#[test]
fn rigid_spheres_carry_their_stresslets_in_the_step() {
    let steps = 6;
    let (positions, stokes) = run(&mut spheres(""), steps, true);
    let (expected, iterated_stokes) =
        run(&mut spheres(", stresslets_in_step: false"), steps, false);
    let apart = positions
        .iter()
        .zip(&expected)
        .map(|(a, b)| (Vec3::from(*a) - Vec3::from(*b)).norm())
        .fold(0.0, f64::max);
    assert!(apart < 1e-6, "the two rigid runs are {apart:e} a apart");
    assert!(
        stokes < iterated_stokes,
        "{stokes} Stokes solves against {iterated_stokes} iterated"
    );
}
