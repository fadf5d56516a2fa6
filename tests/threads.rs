//! The thread count is a simulation's own input: two simulations of one FCM scene, one
//! on 1 worker and one on 3, stepped in turn in one process, solve in their own pools
//! (each solve sees its simulation's count) and reach bit-identical states, the same as
//! `Simulation::with_threads` reaches. rayon's global pool, sized once per process,
//! could not serve both.

mod common;

use common::*;
use std::sync::{Arc, Mutex};
use wormsim::engine::BuildError;
use wormsim::hydrodynamics::build_backend;
use wormsim::mobility::{FlowField, Loads, Mobility, MobilityError, Motion, SolveStats, WarmState};
use wormsim::scene::ResolvedScene;
use wormsim::scene::schema::InitialJacobianSpec;
use wormsim::{Simulation, Vec3};

/// A six-bead worm beside one pillar in a thin periodic box, with FCM: 10 steps.
fn fcm_lattice() -> ResolvedScene {
    scene(
        r#"Scene(
            worms: [(beads: 6, bending: WormNumber(20.0),
                     gait: Wave((amplitude_times_length: 8.0, wavelengths_per_body: 0.75)),
                     placement: (head: (2.0, 10.0, 0.0), heading_degrees: 0.0))],
            periodic_box: (20.0, 20.0, 4.16),
            pillars: [At(center: (8.0, 15.0, 0.0), radius: 2.0)],
            hydrodynamics: Fcm(()),
            time: (step: StepsPerPeriod(60), duration: Periods(0.1666667)),
        )"#,
    )
}

/// The scene's own backend, recording the worker count rayon reports in each solve.
struct Watched {
    backend: Box<dyn Mobility>,
    workers_seen: Arc<Mutex<Vec<usize>>>,
}

impl Mobility for Watched {
    fn name(&self) -> &'static str {
        self.backend.name()
    }
    fn default_jacobian_model(&self) -> InitialJacobianSpec {
        self.backend.default_jacobian_model()
    }
    fn default_jacobian_reuse_steps(&self) -> usize {
        self.backend.default_jacobian_reuse_steps()
    }
    fn report(&self) -> Option<String> {
        self.backend.report()
    }
    fn take_solve_stats(&mut self) -> SolveStats {
        self.backend.take_solve_stats()
    }
    fn every_periodic_image(&self) -> bool {
        self.backend.every_periodic_image()
    }
    fn solve_tolerance(&self) -> f64 {
        self.backend.solve_tolerance()
    }
    fn relax_solve_tolerance(&mut self, tolerance: Option<f64>) {
        self.backend.relax_solve_tolerance(tolerance)
    }
    fn warm_state(&self) -> Option<WarmState> {
        self.backend.warm_state()
    }
    fn set_warm_state(&mut self, state: &WarmState) {
        self.backend.set_warm_state(state)
    }
    fn hold_in_solve(&mut self, held_radii: &[f64], held_centres: &[Vec3]) -> bool {
        self.backend.hold_in_solve(held_radii, held_centres)
    }
    fn held_loads(&self) -> Option<(&[Vec3], &[Vec3])> {
        self.backend.held_loads()
    }
    fn apply(&mut self, loads: &Loads<'_>, motion: &mut Motion) -> Result<(), MobilityError> {
        self.workers_seen
            .lock()
            .unwrap()
            .push(rayon::current_num_threads());
        self.backend.apply(loads, motion)
    }
    fn flow_field(
        &mut self,
        loads: &Loads<'_>,
        plane_z: Option<f64>,
    ) -> Option<Result<FlowField, MobilityError>> {
        self.backend.flow_field(loads, plane_z)
    }
}

/// A simulation of `scene` on `threads` workers and the worker counts its solves see.
fn watched(scene: &ResolvedScene, threads: usize) -> (Simulation, Arc<Mutex<Vec<usize>>>) {
    let workers_seen = Arc::new(Mutex::new(Vec::new()));
    let backend = Watched {
        backend: build_backend(scene, threads).unwrap(),
        workers_seen: workers_seen.clone(),
    };
    let simulation = Simulation::with_backend(scene, Box::new(backend), threads).unwrap();
    assert_eq!(simulation.threads(), threads);
    (simulation, workers_seen)
}

#[test]
fn simulations_with_different_thread_counts_in_one_process_agree_bit_for_bit() {
    let scene = fcm_lattice();
    assert!(scene.steps >= 10, "{} steps", scene.steps);
    let (mut one, seen_by_one) = watched(&scene, 1);
    let (mut three, seen_by_three) = watched(&scene, 3);
    let mut built = Simulation::with_threads(&scene, 3).unwrap();
    for _ in 0..scene.steps {
        one.step().unwrap_or_else(|e| panic!("1 thread: {e}"));
        three.step().unwrap_or_else(|e| panic!("3 threads: {e}"));
        built
            .step()
            .unwrap_or_else(|e| panic!("with_threads(3): {e}"));
    }
    for (seen, threads) in [(&seen_by_one, 1), (&seen_by_three, 3)] {
        let seen = seen.lock().unwrap();
        assert!(seen.len() as u64 >= scene.steps, "{} solves", seen.len());
        assert!(seen.iter().all(|&n| n == threads), "{threads}: {seen:?}");
    }
    assert_eq!(one.particles(), three.particles());
    assert_eq!(one.particles(), built.particles());
    assert_eq!(
        one.diagnostics().max_residual_over_dl,
        three.diagnostics().max_residual_over_dl
    );
    // The worm moved: what is compared is a state the solves produced.
    let start = scene.worms[0].positions.iter().sum::<Vec3>() / 6.0;
    let moved = (com(&one, 0) - start).norm();
    assert!(moved > 1e-3, "moved {moved}");
}

#[test]
fn a_thread_count_out_of_range_is_refused_naming_it() {
    let scene = fcm_lattice();
    for threads in [0, wormsim::threads::max_threads() + 1] {
        match Simulation::with_threads(&scene, threads) {
            Err(e @ BuildError::Threads { .. }) => {
                let message = e.to_string();
                assert!(
                    message.starts_with(&format!("threads = {threads}: must be between 1 and")),
                    "{message}"
                );
            }
            Err(e) => panic!("{threads}: {e}"),
            Ok(_) => panic!("{threads} threads accepted"),
        }
    }
}
