//! One time step of the paper's free swimmer with `Rpy` (after one period of warm-up, so
//! the multiplier extrapolation is in its steady regime), and as its yardstick one RPY
//! mobility solve of the same 15 beads: the ratio is what a step costs in solves,
//! Broyden and bookkeeping included.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::path::Path;
use wormsim::mobility::{Loads, Mobility, Motion};
use wormsim::systems::hydro::rpy::Rpy;
use wormsim::{Simulation, Vec3};

fn free_swimmer() -> (wormsim::scene::ResolvedScene, Simulation) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/free_swimmer.ron");
    let scene = wormsim::scene::load(&path).expect("scenes/free_swimmer.ron loads");
    let mut simulation = Simulation::new(&scene).expect("the free swimmer builds");
    for _ in 0..4000 {
        simulation.step().expect("the free swimmer steps");
    }
    (scene, simulation)
}

fn bench_step(c: &mut Criterion) {
    let (_, mut simulation) = free_swimmer();
    c.bench_function("free_swimmer_step_rpy", |b| {
        b.iter(|| simulation.step().expect("the free swimmer steps"))
    });
    let positions = simulation.worm_positions()[0].clone();
    let radii = vec![1.0; positions.len()];
    let forces: Vec<Vec3> = (0..positions.len())
        .map(|i| Vec3::new(i as f64, 1.0, 0.0))
        .collect();
    let torques = vec![Vec3::new(0.0, 0.0, 2.0); positions.len()];
    let mut rpy = Rpy::new(1.0);
    let mut motion = Motion::default();
    c.bench_function("rpy_mobility_solve_15", |b| {
        b.iter(|| {
            let loads = Loads {
                positions: &positions,
                radii: &radii,
                forces: &forces,
                torques: &torques,
            };
            rpy.apply(black_box(&loads), &mut motion)
                .expect("RPY solves");
        })
    });
}

criterion_group!(benches, bench_step);
criterion_main!(benches);
