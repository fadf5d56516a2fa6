//! Criterion bench of one rigid-particle (stresslet) mobility solve of the paper's lattice
//! case (15 beads, 9 pillars, box 3q x 3q x 2.08 R), exact FCM against the fast split at
//! its default accuracy, in the same run (numbers and command in BENCHMARKS.md). Every
//! solve starts its stresslet iteration cold, so each repetition does the same work.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use wormsim::Vec3;
use wormsim::mobility::{Loads, Mobility, Motion};
use wormsim::systems::hydro::fcm::{Fcm, FcmMethod, FcmSettings};
use wormsim::validate::{SplitMix64, lattice_case};

const THREADS: usize = 2;

/// Box, particles and loads of the bench.
struct Case {
    lengths: [f64; 3],
    positions: Vec<Vec3>,
    radii: Vec<f64>,
    forces: Vec<Vec3>,
    torques: Vec<Vec3>,
}

/// The lattice: 9 pillars R = 5.84 at spacing q = 0.47 L (L = 33) and a 15-bead chain
/// (a = 1, spacing 2.2) between two pillar rows, with random forces and torques.
fn lattice() -> Case {
    let (lengths, positions, radii) = lattice_case(false);
    let mut rng = SplitMix64(17);
    let forces = positions.iter().map(|_| rng.centred_vector()).collect();
    let torques = positions.iter().map(|_| rng.centred_vector()).collect();
    Case {
        lengths,
        positions,
        radii,
        forces,
        torques,
    }
}

fn lattice_stresslet_solve(c: &mut Criterion) {
    let case = lattice();
    let loads = Loads {
        positions: &case.positions,
        radii: &case.radii,
        forces: &case.forces,
        torques: &case.torques,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(THREADS)
        .build()
        .expect("thread pool");
    let mut group = c.benchmark_group("lattice_stresslets");
    group.sample_size(10);
    for method in [FcmMethod::Fast, FcmMethod::Exact] {
        let settings = FcmSettings {
            method,
            stresslets: true,
            stresslet_warm_start: false,
            ..FcmSettings::default()
        };
        let mut fcm =
            Fcm::new(&settings, 1.0, case.lengths, &case.radii, THREADS).expect("valid case");
        let mut motion = Motion::default();
        eprintln!("{}", fcm.report());
        let name = format!("{method:?}").to_lowercase();
        group.bench_function(BenchmarkId::new(name, format!("threads={THREADS}")), |b| {
            pool.install(|| b.iter(|| fcm.apply(&loads, &mut motion).expect("solve")))
        });
        eprintln!("{method:?}: {:?}", fcm.last_solve());
    }
    group.finish();
}

criterion_group!(benches, lattice_stresslet_solve);
criterion_main!(benches);
