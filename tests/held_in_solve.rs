//! FCM holding the pillars inside each Stokes solve (docs/fcm.md section 2, "Held pillars
//! inside each Stokes solve"): one backend solve per held solve, the pillars still to
//! round-off, and the same motion and holding loads as the two-solve correction of
//! `PillarHold` that other backends use, for the exact and the fast solve, with and
//! without stresslets; and through the engine, a worm between two such pillars, and one
//! in the paper's lattice (held as a lattice), whose every residual evaluation is one
//! backend solve and whose restored run continues bit for bit.

mod common;

use common::{
    LATTICE_PART_BOX, chain_between_pillars, full_lattice_pillars, hold_chain, lattice_pillars,
    worm_between_pillars,
};
use wormsim::arrays::PillarView;
use wormsim::mobility::{Loads, Mobility, MobilityError, Motion, WarmState};
use wormsim::systems::hydro::fcm::{Fcm, FcmMethod, FcmSettings};
use wormsim::{Simulation, Vec3};

/// The same FCM with the in-solve hold refused, so `PillarHold` corrects with extra solves.
struct TwoSolves(Fcm);

impl Mobility for TwoSolves {
    fn name(&self) -> &'static str {
        "Fcm"
    }
    fn solve_tolerance(&self) -> f64 {
        self.0.solve_tolerance()
    }
    fn warm_state(&self) -> Option<WarmState> {
        self.0.warm_state()
    }
    fn set_warm_state(&mut self, state: &WarmState) {
        self.0.set_warm_state(state)
    }
    fn apply(&mut self, loads: &Loads<'_>, motion: &mut Motion) -> Result<(), MobilityError> {
        self.0.apply(loads, motion)
    }
}

/// Where the chain passes between the pillars.
const CHAIN_Y: f64 = 23.3;

fn backend(method: FcmMethod, stresslets: bool, pillars: &PillarView) -> Fcm {
    let settings = FcmSettings {
        method,
        stresslets,
        // A tight stresslet solve, so the two holds differ by the hold alone.
        stresslet_tolerance: Some(1e-11),
        stresslet_warm_start: false,
        ..FcmSettings::default()
    };
    let mut radii = vec![1.0; 6];
    radii.extend_from_slice(pillars.radii());
    Fcm::new(&settings, 1.0, LATTICE_PART_BOX, &radii, 2).expect("FCM builds")
}

struct Held {
    motion: Motion,
    solves: usize,
    slip: f64,
    forces: Vec<Vec3>,
    torques: Vec<Vec3>,
}

fn hold(backend: &mut dyn Mobility, pillars: &PillarView) -> Held {
    let (motion, solves, hold) = hold_chain(backend, CHAIN_Y, pillars.clone());
    Held {
        motion,
        solves,
        slip: hold.relative_slip,
        forces: hold.forces.clone(),
        torques: hold.torques.clone(),
    }
}

fn largest(vectors: &[Vec3]) -> f64 {
    vectors.iter().map(|v| v.norm()).fold(0.0, f64::max)
}

fn largest_difference(a: &[Vec3], b: &[Vec3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).norm())
        .fold(0.0, f64::max)
}

fn check(method: FcmMethod, stresslets: bool, agreement: f64, pillars: PillarView) {
    let label = format!(
        "{method:?}, stresslets {stresslets}, {} pillars",
        pillars.len()
    );
    let mut own = backend(method, stresslets, &pillars);
    assert!(
        own.hold_in_solve(pillars.radii(), pillars.centres()),
        "{label}: pillars of R = 5.841 are spread in Fourier space"
    );
    // A fresh backend: `PillarHold` asks it itself.
    let inside = hold(&mut backend(method, stresslets, &pillars), &pillars);
    let outside = hold(
        &mut TwoSolves(backend(method, stresslets, &pillars)),
        &pillars,
    );
    assert_eq!(inside.solves, 1, "{label}: one backend solve");
    assert!(
        outside.solves >= 2,
        "{label}: the correction takes {}",
        outside.solves
    );
    assert!(inside.slip < 1e-12, "{label}: slip {:e}", inside.slip);
    let speed = largest(&outside.motion.velocities);
    let dv = largest_difference(&inside.motion.velocities, &outside.motion.velocities);
    let dw = largest_difference(
        &inside.motion.angular_velocities,
        &outside.motion.angular_velocities,
    );
    assert!(
        dv <= agreement * speed,
        "{label}: velocities differ by {dv:e} of {speed:e}"
    );
    assert!(
        dw <= agreement * largest(&outside.motion.angular_velocities),
        "{label}: angular velocities differ by {dw:e}"
    );
    let load = largest(&outside.forces).max(largest(&outside.torques) / 5.841);
    let df = largest_difference(&inside.forces, &outside.forces);
    let dt = largest_difference(&inside.torques, &outside.torques) / 5.841;
    assert!(
        df.max(dt) <= agreement * load,
        "{label}: holding loads differ by {:e} of {load:e}",
        df.max(dt)
    );
    // The pillars do hold: their loads are of the beads' order, not zero.
    assert!(
        load > 0.1 * largest(&chain_between_pillars(CHAIN_Y).1),
        "{label}: holding load {load:e}"
    );
}

#[test]
fn exact_fcm_holds_the_pillars_in_one_solve() {
    check(FcmMethod::Exact, false, 1e-9, lattice_pillars());
}

#[test]
fn fast_fcm_holds_the_pillars_in_one_solve() {
    check(FcmMethod::Fast, false, 1e-9, lattice_pillars());
}

#[test]
fn exact_fcm_with_stresslets_holds_the_pillars_in_every_iteration() {
    check(FcmMethod::Exact, true, 1e-7, lattice_pillars());
}

#[test]
fn fast_fcm_with_stresslets_holds_the_pillars_in_every_iteration() {
    check(FcmMethod::Fast, true, 1e-7, lattice_pillars());
}

/// A full lattice of pillars is held through the block-circulant G_hh^{-1} built from
/// one pillar's unit solves (`held_lattice`); the two-solve correction builds its dense
/// block from every pillar's.
#[test]
fn exact_fcm_holds_a_full_lattice_of_pillars_in_one_solve() {
    check(FcmMethod::Exact, false, 1e-9, full_lattice_pillars());
}

#[test]
fn fast_fcm_holds_a_full_lattice_of_pillars_in_one_solve() {
    check(FcmMethod::Fast, false, 1e-9, full_lattice_pillars());
}

#[test]
fn fast_fcm_with_stresslets_holds_a_full_lattice_of_pillars_in_every_iteration() {
    check(FcmMethod::Fast, true, 1e-7, full_lattice_pillars());
}

/// A backend told of held pillars on a lattice but then given them elsewhere (one moved
/// off its site) spreads, reads and holds them one by one: the same motion as the
/// two-solve correction of the moved pillars, and the pillars still.
#[test]
fn held_pillars_moved_off_their_lattice_are_spread_and_held_one_by_one() {
    let lattice = full_lattice_pillars();
    let mut centres = lattice.centres().to_vec();
    centres[4].x += 0.3;
    let moved = PillarView::new(centres.clone(), lattice.radii().to_vec());
    let mut told = backend(FcmMethod::Fast, false, &lattice);
    assert!(told.hold_in_solve(lattice.radii(), lattice.centres()));
    let (mut positions, mut forces, mut torques) = chain_between_pillars(CHAIN_Y);
    let moving = positions.len();
    let mut radii = vec![1.0; moving];
    positions.extend_from_slice(&centres);
    radii.extend_from_slice(moved.radii());
    forces.resize(positions.len(), Vec3::zeros());
    torques.resize(positions.len(), Vec3::zeros());
    let loads = Loads {
        positions: &positions,
        radii: &radii,
        forces: &forces,
        torques: &torques,
    };
    let mut motion = Motion::default();
    told.apply(&loads, &mut motion).expect("held solve");
    let outside = hold(
        &mut TwoSolves(backend(FcmMethod::Fast, false, &moved)),
        &moved,
    );
    let speed = largest(&outside.motion.velocities);
    let dv = largest_difference(&motion.velocities[..moving], &outside.motion.velocities);
    assert!(
        dv <= 1e-9 * speed,
        "velocities differ by {dv:e} of {speed:e}"
    );
    let slip = largest(&motion.velocities[moving..]);
    assert!(slip <= 1e-12 * speed, "the moved pillars slip at {slip:e}");
}

/// Steps `count` steps, checking that every evaluation took one backend solve and left
/// the pillars still.
fn advance_held(simulation: &mut Simulation, count: usize) {
    for step in 0..count {
        simulation
            .step()
            .unwrap_or_else(|e| panic!("step {step}: {e}"));
        let d = simulation.diagnostics();
        // One evaluation per Broyden iteration plus the initial guess's.
        assert_eq!(d.mobility_solves, d.iterations + 1, "step {step}: {d:?}");
        assert!(
            d.pillar_slip < 1e-12,
            "step {step}: slip {:e}",
            d.pillar_slip
        );
    }
}

/// Four held steps of a simulation from `build`, a snapshot, three more; the snapshot
/// restored into a fresh simulation takes the same three steps bit for bit.
fn resumes_bit_for_bit(build: impl Fn() -> Simulation) {
    let mut simulation = build();
    advance_held(&mut simulation, 4);
    let written = ron::to_string(&simulation.snapshot()).expect("snapshot serialises");
    advance_held(&mut simulation, 3);
    let expected = simulation.snapshot();

    let mut resumed = build();
    resumed
        .restore(&ron::from_str(&written).expect("snapshot reads back"))
        .expect("snapshot fits");
    advance_held(&mut resumed, 3);
    assert_eq!(resumed.snapshot(), expected);
}

#[test]
fn a_worm_between_held_pillars_takes_one_solve_per_evaluation_and_resumes_bit_for_bit() {
    resumes_bit_for_bit(|| worm_between_pillars(""));
}

/// The paper's worm in the paper's 3 x 3 lattice with the seed's full model: its pillars
/// fill the lattice, so they are spread as one and held by the block-circulant inverse.
fn worm_in_the_lattice() -> Simulation {
    let text = r#"Scene(
    worms: [(beads: 15, bending: WormNumber(11.3),
             gait: Wave((amplitude_times_length: 8.25, wavelengths_per_body: 0.75)),
             placement: (lattice_position: (1.5, 0.5)))],
    pillars: [Lattice(spacing_over_length: 0.47, radius_over_length: 0.177)],
    planar_motion: true,
    hydrodynamics: Fcm((method: Fast, stresslets: true)),
    time: (step: StepsPerPeriod(300), duration: Periods(1.0)),
)"#;
    Simulation::new(&common::scene(text)).expect("simulation builds")
}

#[test]
fn a_worm_in_a_held_lattice_takes_one_solve_per_evaluation_and_resumes_bit_for_bit() {
    resumes_bit_for_bit(worm_in_the_lattice);
}
