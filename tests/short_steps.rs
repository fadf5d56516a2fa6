//! The motion a step writes satisfies the rigid-particle condition (seed eq. 24) to the
//! stresslet tolerance in velocity units whatever dt is (systems/acceptance.rs, docs/fcm.md
//! section 2, "What a step's written motion satisfies"). Each case takes one step from
//! rest under `Bdf2`, with the stresslets carried by the step and with them iterated
//! inside each solve, for dt from 1e-8 to 1, by the exact and the fast FCM, and compares
//! the written V and a Omega with a conjugate-gradient rigid solve at a tolerance far
//! below the default, of the same loads at the written positions, and a held pillar's
//! holding load against the iterated solve. Before the acceptance
//! test held the inner rows to the step's displacement, a step of 1e-6 wrote the
//! velocities without stresslets (9 % off for the sphere pair) and the spheres did not
//! move.

mod common;

use common::scene;
use wormsim::arrays::SolverArrays;
use wormsim::mobility::{Loads, Mobility, Motion};
use wormsim::systems::hydro::fcm::{Fcm, FcmMethod, FcmSettings};
use wormsim::{Simulation, Vec3};

/// The steps tried, from far below any scene's to the sphere scenes' own.
const STEPS: [f64; 5] = [1e-8, 1e-6, 1e-4, 1e-2, 1.0];

/// The written motion's largest error over the largest speed.
const RELATIVE: f64 = 1e-5;

/// Two spheres of radius `radii` with their centres at `centers`, pushed by `forces`,
/// stepped once by `dt` with `fcm` inside `Fcm((stresslets: true, ...))`.
fn spheres(
    box_edge: f64,
    radii: [f64; 2],
    centers: [[f64; 3]; 2],
    forces: [[f64; 3]; 2],
    fcm: &str,
    dt: f64,
) -> String {
    let sphere = |k: usize| {
        let [x, y, z] = centers[k];
        let [fx, fy, fz] = forces[k];
        format!(
            "(center: ({x:?}, {y:?}, {z:?}), radius: {:?}, force: ({fx:?}, {fy:?}, {fz:?}))",
            radii[k]
        )
    };
    format!(
        r#"Scene(
    periodic_box: ({box_edge:?}, {box_edge:?}, {box_edge:?}),
    worms: [],
    spheres: [{}, {}],
    hydrodynamics: Fcm((stresslets: true, {fcm})),
    time: (step: Dt({dt:e}), duration: Time({dt:e})),
)"#,
        sphere(0),
        sphere(1)
    )
}

/// The sphere pair of the report: radius 1, 2.2 a apart, in a 20 a box.
fn pair(fcm: &str, dt: f64) -> String {
    spheres(
        20.0,
        [1.0, 1.0],
        [[8.9, 10.0, 10.0], [11.1, 10.0, 10.0]],
        [[0.0, 0.0, -1.0], [1.0, 0.0, 0.0]],
        fcm,
        dt,
    )
}

/// A bead beside a pillar-sized sphere (radius 5.84), 0.48 a from its surface.
fn bead_by_pillar(fcm: &str, dt: f64) -> String {
    spheres(
        30.0,
        [1.0, 5.84],
        [[8.52, 15.0, 15.0], [15.84, 15.0, 15.0]],
        [[0.0, 1.0, -1.0], [0.0, 0.0, 0.0]],
        fcm,
        dt,
    )
}

/// The rigid solve of the loads of `simulation`'s last accepted iterate at the positions
/// it wrote, and the largest error of the written V and a Omega over the largest speed.
fn written_error(simulation: &Simulation, method: FcmMethod, box_lengths: [f64; 3]) -> f64 {
    let state = simulation.particles();
    let arrays = simulation.world().resource::<SolverArrays>();
    assert_eq!(
        arrays.trial_positions, state.positions,
        "the loads are of the written positions"
    );
    let settings = FcmSettings {
        method,
        stresslets: true,
        stresslet_tolerance: Some(1e-11),
        stresslet_warm_start: false,
        ..FcmSettings::default()
    };
    let mut reference = Fcm::new(&settings, 1.0, box_lengths, &arrays.radii, 1).expect("FCM");
    let mut motion = Motion::default();
    reference
        .apply(
            &Loads {
                positions: &state.positions,
                radii: &arrays.radii,
                forces: &arrays.forces,
                torques: &arrays.torques,
            },
            &mut motion,
        )
        .expect("rigid solve");
    assert!(reference.last_solve().stresslet_converged);
    let speed = motion
        .velocities
        .iter()
        .zip(&motion.angular_velocities)
        .zip(&arrays.radii)
        .map(|((v, w), a)| v.norm().max(a * w.norm()))
        .fold(0.0, f64::max);
    let error = (0..arrays.radii.len())
        .map(|p| {
            let dv = (state.velocities[p] - motion.velocities[p]).norm();
            let dw = (state.angular_velocities[p] - motion.angular_velocities[p]).norm();
            dv.max(arrays.radii[p] * dw)
        })
        .fold(0.0, f64::max);
    error / speed
}

fn one_step(text: &str) -> Simulation {
    let mut simulation = Simulation::with_threads(&scene(text), 1).expect("simulation builds");
    simulation.step().expect("the step");
    simulation
}

/// Every step, both methods, the stresslets in the step and iterated.
fn check(case: fn(&str, f64) -> String, box_edge: f64, label: &str) {
    for (method, name) in [(FcmMethod::Exact, "Exact"), (FcmMethod::Fast, "Fast")] {
        for in_step in [true, false] {
            for dt in STEPS {
                let fcm = format!("method: {name}, stresslets_in_step: {in_step}");
                let simulation = one_step(&case(&fcm, dt));
                let error = written_error(&simulation, method, [box_edge; 3]);
                println!("{label}, {name}, in step {in_step}, dt {dt:e}: {error:.2e}");
                assert!(
                    error <= RELATIVE,
                    "{label}, {name}, stresslets in step {in_step}, dt {dt:e}: the written \
                     motion is {error:.2e} from the rigid solve's"
                );
            }
        }
    }
}

#[test]
fn a_sphere_pair_writes_the_rigid_motion_at_every_step() {
    check(pair, 20.0, "pair");
}

#[test]
fn a_bead_beside_a_pillar_sized_sphere_writes_the_rigid_motion_at_every_step() {
    check(bead_by_pillar, 30.0, "bead by pillar");
}

/// A sphere pushed from rest moves by c dt V in the first step, whatever dt is (before,
/// a step whose c dt |V| / a was below the kinematic tolerance ended without moving it,
/// and so did every later one).
#[test]
fn a_short_step_moves_the_spheres_by_their_velocity() {
    for dt in STEPS {
        let simulation = one_step(&pair("method: Fast", dt));
        let state = simulation.particles();
        let start = [Vec3::new(8.9, 10.0, 10.0), Vec3::new(11.1, 10.0, 10.0)];
        for (p, y0) in start.iter().enumerate() {
            let moved = state.positions[p] - y0;
            let expected = dt * state.velocities[p];
            // Implicit Euler's first step: Y^1 - Y^0 = dt V(Y^1), to the increment's
            // relative tolerance (1e-5) or the positions' round-off.
            let error = (moved - expected).norm();
            assert!(
                error <= 2e-5 * expected.norm() + 1e-13,
                "dt {dt:e}, sphere {p}: moved {moved:?}, dt V = {expected:?}"
            );
        }
    }
}

/// The free swimmer in the lattice's box with the seed's full model, one step of 1e-8,
/// 1e-6 and its own dt from its straight start: the bead velocities it writes are those
/// of the rigid solve of its loads (at 1e-8 they were 5.7e-4 off).
#[test]
fn a_worm_writes_the_rigid_motion_after_a_short_step() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/fcm/free_swimmer_lattice_box.ron"
    );
    let text = std::fs::read_to_string(path).expect("the scene");
    let original = "time: (step: StepsPerPeriod(300), duration: Periods(2.0))";
    assert!(text.contains(original), "the scene's time block");
    for dt in [1e-8, 1e-6, 1.0 / 300.0] {
        let short = text.replace(
            original,
            &format!("time: (step: Dt({dt:e}), duration: Time({dt:e}))"),
        );
        let simulation = one_step(&short);
        let error = written_error(&simulation, FcmMethod::Fast, [46.53, 46.53, 12.1472]);
        println!("free swimmer, dt {dt:e}: {error:.2e}");
        assert!(
            error <= RELATIVE,
            "dt {dt:e}: the written bead motion is {error:.2e} from the rigid solve's"
        );
    }
}

/// The holding load of a held pillar beside a pushed sphere, and the sphere's motion,
/// after one step of `dt` with `fcm` settings: (sphere V, pillar holding force).
fn held_step(fcm: &str, dt: f64) -> (Vec3, Vec3) {
    let text = format!(
        r#"Scene(
    periodic_box: (30.0, 30.0, 30.0),
    worms: [],
    pillars: [At(center: (15.84, 15.0, 15.0), radius: 5.84)],
    spheres: [(center: (8.52, 15.0, 15.0), force: (0.0, 1.0, -1.0))],
    hydrodynamics: Fcm((method: Fast, stresslets: true, {fcm})),
    time: (step: Dt({dt:e}), duration: Time({dt:e})),
)"#
    );
    let mut simulation = one_step(&text);
    let velocity = simulation.particles().velocities[0];
    let world = simulation.world_mut();
    let mut query = world.query::<&wormsim::components::Holding>();
    let holding: Vec<Vec3> = query.iter(world).map(|h| h.force).collect();
    assert_eq!(holding.len(), 1);
    (velocity, holding[0])
}

/// A held pillar's holding load, written with the sphere's motion, meets the rigid
/// condition too: against the iterated solve at 1e-11 (whose configuration after a step
/// this short is the same to 1e-9 a) it agrees to 1e-5 of its size at every dt.
#[test]
fn a_held_pillar_writes_the_rigid_holding_load_at_every_step() {
    for dt in [1e-8, 1e-6, 1e-4] {
        let (v, hold) = held_step("", dt);
        let (v_ref, hold_ref) = held_step(
            "stresslets_in_step: false, stresslet_tolerance: 1e-11, \
             stresslet_warm_start: false",
            dt,
        );
        let dv = (v - v_ref).norm() / v_ref.norm();
        let dh = (hold - hold_ref).norm() / hold_ref.norm();
        println!("held pillar, dt {dt:e}: V {dv:.2e}, holding force {dh:.2e}");
        assert!(dv <= RELATIVE, "dt {dt:e}: V is {dv:.2e} off");
        assert!(
            dh <= RELATIVE,
            "dt {dt:e}: the holding force is {dh:.2e} off"
        );
    }
}
