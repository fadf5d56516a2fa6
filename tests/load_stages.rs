//! User systems in the load stages and in `Control`, written as an extension would be.
//! A stiff tether on a worm's head, added in `External`, is solved with the step under
//! `Bdf2` (it runs at every iterate): pulled at its tail by F, the worm comes to rest
//! with the tether stretched by F / k, the force balance of a body at rest in Stokes
//! flow. The same tether evaluated at the accepted configuration and extrapolated as
//! 2 F^n - F^{n-1} (the way an explicit load enters an implicit step) makes the step
//! fail. A gait edited from a `Control` system mid-run changes the swimming speed to
//! that of a worm given the new gait from the start, and a barrier strength edited there
//! sets the next step's barrier force to eq. 19 with the new F_ref.

mod common;

use bevy_ecs::prelude::*;
use common::*;
use wormsim::arrays::SolverArrays;
use wormsim::components::{
    BarrierStrength, Beads, Gait, ParticleIndex, Position, Sphere, WormIndex,
};
use wormsim::resources::SimClock;
use wormsim::{Simulation, StepSystems, Vec3};

/// A linear spring F = -k (Y - anchor) on one bead.
#[derive(Component, Debug, Clone, Copy)]
struct Tether {
    anchor: Vec3,
    stiffness: f64,
    /// For the extrapolated variant: F at the last two accepted configurations.
    last: Vec3,
    before: Vec3,
}

/// A constant force on one bead.
#[derive(Component, Debug, Clone, Copy)]
struct Pull(Vec3);

/// `External`: tether and pull forces at the load configuration (the iterate under Bdf2).
fn tether_at_load_configuration(
    tethers: Query<(&ParticleIndex, &Tether)>,
    pulls: Query<(&ParticleIndex, &Pull)>,
    mut arrays: ResMut<SolverArrays>,
) {
    let load = arrays.load_point();
    for (p, tether) in &tethers {
        load.forces[p.0] += -tether.stiffness * (load.positions[p.0] - tether.anchor);
    }
    for (p, pull) in &pulls {
        load.forces[p.0] += pull.0;
    }
}

/// `Control`: the tether force at the accepted configuration Y^n, kept with the last one.
fn record_tether_at_accepted_state(mut tethers: Query<(&Position, &mut Tether)>) {
    for (position, mut tether) in &mut tethers {
        tether.before = tether.last;
        tether.last = -tether.stiffness * (position.0 - tether.anchor);
    }
}

/// `External`: the tether extrapolated from the accepted states, 2 F^n - F^{n-1}, and
/// the pull.
fn extrapolated_tether(
    tethers: Query<(&ParticleIndex, &Tether)>,
    pulls: Query<(&ParticleIndex, &Pull)>,
    mut arrays: ResMut<SolverArrays>,
) {
    let load = arrays.load_point();
    for (p, tether) in &tethers {
        load.forces[p.0] += 2.0 * tether.last - tether.before;
    }
    for (p, pull) in &pulls {
        load.forces[p.0] += pull.0;
    }
}

const STIFFNESS: f64 = 1e6;
const PULL: f64 = 1000.0;

/// A straight passive worm along x (head at the origin) with RPY, Bdf2 at dt = 1/300,
/// its head tethered where it starts and its tail pulled along +x; returns the
/// simulation, the step count, the anchor and the pull.
fn tethered_worm() -> (Simulation, u64, Vec3, Vec3) {
    let resolved = scene(
        r#"Scene(
            worms: [(beads: 15, bending: Modulus(300.0), gait: Passive)],
            hydrodynamics: Rpy,
            solver: (scheme: Bdf2),
            time: (step: Dt(0.0033333333333333335), duration: Time(1.0)),
            output: (frame_interval: Steps(100)),
        )"#,
    );
    let mut simulation = Simulation::new(&resolved).unwrap();
    let positions = simulation.worm_positions()[0].clone();
    let (head, tail) = (positions[0], positions[14]);
    let pull = PULL * (tail - head).normalize();
    let world = simulation.world_mut();
    let beads = world
        .query::<(&WormIndex, &Beads)>()
        .iter(world)
        .next()
        .map(|(_, b)| b.0.clone())
        .unwrap();
    world.entity_mut(beads[0]).insert(Tether {
        anchor: head,
        stiffness: STIFFNESS,
        last: Vec3::zeros(),
        before: Vec3::zeros(),
    });
    world.entity_mut(beads[14]).insert(Pull(pull));
    (simulation, resolved.steps, head, pull)
}

#[test]
fn a_stiff_tether_in_the_load_stages_is_solved_with_the_step() {
    let (mut simulation, steps, anchor, pull) = tethered_worm();
    simulation
        .add_systems(StepSystems::External, tether_at_load_configuration)
        .unwrap();
    for step in 1..=steps {
        simulation
            .step()
            .unwrap_or_else(|e| panic!("step {step}: {e}"));
    }
    // At rest every bead is force-free, so the tether carries the whole pull:
    // k (Y_head - anchor) = F.
    let stretch = simulation.worm_positions()[0][0] - anchor;
    let expected = pull / STIFFNESS;
    let error = (stretch - expected).norm() / expected.norm();
    println!("tether stretch {stretch:?}, F/k = {expected:?}, relative error {error:.3e}");
    assert!(error < 1e-4, "relative error {error:.3e}");
}

#[test]
fn the_same_tether_extrapolated_as_an_explicit_load_fails_the_step() {
    let (mut simulation, steps, _, _) = tethered_worm();
    simulation
        .add_systems(StepSystems::Control, record_tether_at_accepted_state)
        .unwrap()
        .add_systems(StepSystems::External, extrapolated_tether)
        .unwrap();
    let failed = (1..=steps).find_map(|_| simulation.step().err());
    let error = failed.expect("every step of the extrapolated tether converged");
    println!("{error}");
    assert!(error.step < steps, "{error}");
}

/// `Control` at the given step: set every wave gait's amplitude K0 to `amplitude`.
#[derive(Resource)]
struct GaitEdit {
    at_step: u64,
    amplitude: f64,
}

fn edit_gait(clock: Res<SimClock>, edit: Res<GaitEdit>, mut gaits: Query<&mut Gait>) {
    if clock.step != edit.at_step {
        return;
    }
    for mut gait in &mut gaits {
        if let Gait::Wave { amplitude, .. } = &mut *gait {
            *amplitude = edit.amplitude;
        }
    }
}

/// V/(f L) of worm 0 over the last of `periods` periods of 300 steps.
fn speed_over_last_period(simulation: &mut Simulation, periods: u64) -> f64 {
    run(simulation, 300 * (periods - 1));
    let start = com(simulation, 0);
    run(simulation, 300);
    (com(simulation, 0) - start).norm() / 33.0
}

#[test]
fn a_gait_edited_mid_run_swims_at_the_new_gaits_speed() {
    let free_swimmer = |amplitude_times_length: f64| {
        scene_file("free_swimmer.ron", |s| {
            if let wormsim::scene::schema::GaitSpec::Wave(wave) = &mut s.worms[0].gait {
                wave.amplitude_times_length = amplitude_times_length;
            }
        })
    };
    let mut reference = Simulation::new(&free_swimmer(4.0)).unwrap();
    let reference_speed = speed_over_last_period(&mut reference, 3);

    let mut edited = Simulation::new(&free_swimmer(8.25)).unwrap();
    let original_speed = speed_over_last_period(&mut edited, 2);
    edited.world_mut().insert_resource(GaitEdit {
        at_step: 600,
        amplitude: 4.0 / 33.0,
    });
    edited.add_systems(StepSystems::Control, edit_gait).unwrap();
    let edited_speed = speed_over_last_period(&mut edited, 3);
    println!(
        "V/(fL): K0 L = 8.25 {original_speed:.5}; edited to 4.0 {edited_speed:.5}; \
         K0 L = 4.0 from the start {reference_speed:.5}"
    );
    assert!(
        edited_speed < 0.5 * original_speed,
        "{edited_speed} vs {original_speed}"
    );
    assert!(
        ((edited_speed - reference_speed) / reference_speed).abs() < 0.01,
        "{edited_speed} vs {reference_speed}"
    );
}

/// `Control` at the given step: set every sphere's barrier F_ref to `strength`.
#[derive(Resource)]
struct StrengthEdit {
    at_step: u64,
    strength: f64,
}

fn edit_barrier_strength(
    clock: Res<SimClock>,
    edit: Res<StrengthEdit>,
    mut strengths: Query<&mut BarrierStrength, With<Sphere>>,
) {
    if clock.step == edit.at_step {
        for mut strength in &mut strengths {
            strength.0 = edit.strength;
        }
    }
}

/// The sphere's position before and velocity over the next step.
fn sphere_step(simulation: &mut Simulation) -> (Vec3, Vec3) {
    let before = simulation.particles().positions[0];
    run(simulation, 1);
    (before, simulation.particles().velocities[0])
}

#[test]
fn a_barrier_strength_edited_mid_run_sets_the_next_steps_barrier_force() {
    // A unit sphere inside the barrier range of a pillar of radius 3 (contact 4, R_ref =
    // 1.1 * 4), no other load, local drag, explicit Euler: the step's velocity is
    // F^B(Y^n) / (6 pi eta a) with F^B of eq. 19 written out here.
    let resolved = scene(
        r#"Scene(
            worms: [],
            pillars: [At(center: (0.0, 0.0, 0.0), radius: 3.0)],
            spheres: [(center: (4.2, 0.0, 0.0), barrier_force: 50.0)],
            hydrodynamics: LocalDrag,
            solver: (scheme: Euler),
            time: (step: Dt(0.001), duration: Time(1.0)),
        )"#,
    );
    let eq19 = |force_ref: f64, y: Vec3| {
        let (contact, r_ref) = (4.0, 4.4);
        let ratio = (r_ref * r_ref - y.norm_squared()) / (r_ref * r_ref - contact * contact);
        force_ref / contact * ratio.powi(4) * y / (6.0 * std::f64::consts::PI)
    };
    let mut simulation = Simulation::new(&resolved).unwrap();
    simulation.world_mut().insert_resource(StrengthEdit {
        at_step: 1,
        strength: 200.0,
    });
    simulation
        .add_systems(StepSystems::Control, edit_barrier_strength)
        .unwrap();
    for (step, force_ref) in [(0, 50.0), (1, 200.0), (2, 200.0)] {
        let (before, velocity) = sphere_step(&mut simulation);
        let expected = eq19(force_ref, before);
        assert!(
            (velocity - expected).norm() < 1e-12 * expected.norm(),
            "step {step}: V = {velocity} for F_ref = {force_ref}, expected {expected}"
        );
    }
}
