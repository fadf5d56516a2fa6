//! Criterion benches of the FCM backend (numbers and commands in BENCHMARKS.md): one
//! mobility solve of the paper's lattice case (15 beads, 9 pillars, 160 x 160 x 45 grid)
//! with 1 and 2 threads, with and without stresslets, and with the fast split (method
//! Fast at its default accuracy); the FFT pair alone on the exact and the fast grid (to
//! compare with FFTW); solve time against grid size and against particle count. The
//! lattice solves alternate between two bead positions with the pillars held still; the
//! fast solve's pair corrections are also timed alone.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use wormsim::Vec3;
use wormsim::mobility::{Loads, Mobility, Motion};
use wormsim::systems::hydro::fcm::{FastPlan, Fcm, FcmMethod, FcmSettings, RealFft3d, fast};
use wormsim::validate::{SplitMix64, lattice_case};

/// Particles and loads of one benchmark case.
struct Case {
    box_lengths: [f64; 3],
    positions: Vec<Vec3>,
    radii: Vec<f64>,
    forces: Vec<Vec3>,
    torques: Vec<Vec3>,
}

impl Case {
    fn loads(&self) -> Loads<'_> {
        Loads {
            positions: &self.positions,
            radii: &self.radii,
            forces: &self.forces,
            torques: &self.torques,
        }
    }

    fn with_random_loads(box_lengths: [f64; 3], positions: Vec<Vec3>, radii: Vec<f64>) -> Self {
        let mut rng = SplitMix64(17);
        let forces = positions.iter().map(|_| rng.centred_vector()).collect();
        let torques = positions.iter().map(|_| rng.centred_vector()).collect();
        Self {
            box_lengths,
            positions,
            radii,
            forces,
            torques,
        }
    }
}

/// The paper's lattice run (`validate::lattice_case`, the chain straight), with random
/// loads.
fn lattice() -> Case {
    let (lengths, positions, radii) = lattice_case(false);
    Case::with_random_loads(lengths, positions, radii)
}

/// The same case with every bead (radius 1) moved by a small step and the pillars where
/// they were. The lattice benches alternate between the two, as consecutive solves of a
/// run do: held pillars never move, so what a backend keeps for pairs of still particles
/// is kept, and nothing else.
fn beads_moved(case: &Case) -> Case {
    let positions = case
        .positions
        .iter()
        .zip(&case.radii)
        .map(|(&p, &a)| {
            if a == 1.0 {
                p + Vec3::new(0.01, -0.02, 0.015)
            } else {
                p
            }
        })
        .collect();
    Case {
        positions,
        radii: case.radii.clone(),
        forces: case.forces.clone(),
        torques: case.torques.clone(),
        box_lengths: case.box_lengths,
    }
}

/// One solve per iteration, alternating between `a` and `b`.
fn alternating(fcm: &mut Fcm, a: &Case, b: &Case, motion: &mut Motion, flip: &mut bool) {
    *flip = !*flip;
    let case = if *flip { a } else { b };
    fcm.apply(&case.loads(), motion).expect("solve");
}

/// `count` unit beads at random in a cube of edge `edge`.
fn beads(count: usize, edge: f64) -> Case {
    let mut rng = SplitMix64(23);
    let positions = (0..count).map(|_| rng.point_in([edge; 3])).collect();
    Case::with_random_loads([edge; 3], positions, vec![1.0; count])
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
}

/// The case's backend, its work split for `threads` workers (the pool it solves in).
fn build(case: &Case, settings: &FcmSettings, threads: usize) -> Fcm {
    Fcm::new(settings, 1.0, case.box_lengths, &case.radii, threads).expect("valid case")
}

/// The fast split at its default accuracy.
fn fast() -> FcmSettings {
    FcmSettings {
        method: FcmMethod::Fast,
        ..FcmSettings::default()
    }
}

fn lattice_solve(c: &mut Criterion) {
    let case = lattice();
    let moved = beads_moved(&case);
    let mut group = c.benchmark_group("lattice");
    group.sample_size(20);
    for threads in [1, 2] {
        let pool = pool(threads);
        let mut fcm = build(&case, &fast(), threads);
        let (mut motion, mut flip) = (Motion::default(), false);
        if threads == 1 {
            eprintln!("{}", fcm.report());
        }
        group.bench_function(
            BenchmarkId::new("solve_fast", format!("threads={threads}")),
            |b| {
                pool.install(|| {
                    b.iter(|| alternating(&mut fcm, &case, &moved, &mut motion, &mut flip))
                })
            },
        );
    }
    // The fast solve's closed-form pair corrections alone (one part of `solve_fast`).
    let plan = FastPlan::new(&fast(), case.box_lengths, &case.radii).expect("plan");
    let mut corrections = fast::Corrections::new(&plan, &case.radii);
    let (mut motion, mut flip) = (Motion::zeros(case.radii.len()), false);
    let single = pool(1);
    group.bench_function("corrections_fast/threads=1", |b| {
        single.install(|| {
            b.iter(|| {
                flip = !flip;
                let loads = if flip { &case } else { &moved }.loads();
                corrections.add(&plan, 1.0, case.box_lengths, &loads, &mut motion)
            })
        })
    });
    for stresslets in [false, true] {
        let settings = FcmSettings {
            stresslets,
            ..FcmSettings::default()
        };
        for threads in [1, 2] {
            let pool = pool(threads);
            let mut fcm = build(&case, &settings, threads);
            let (mut motion, mut flip) = (Motion::default(), false);
            if threads == 1 && !stresslets {
                eprintln!("{}", fcm.report());
            }
            let name = if stresslets {
                "solve_stresslets"
            } else {
                "solve"
            };
            group.bench_function(BenchmarkId::new(name, format!("threads={threads}")), |b| {
                pool.install(|| {
                    b.iter(|| alternating(&mut fcm, &case, &moved, &mut motion, &mut flip))
                })
            });
            if stresslets {
                eprintln!("stresslets, {threads} threads: {:?}", fcm.last_solve());
            }
        }
    }
    group.finish();
}

fn fft_pair(c: &mut Criterion) {
    let mut group = c.benchmark_group("fft_pair");
    group.sample_size(30);
    // The exact lattice grid as given (r2c along the odd 45-point axis) and as the solver
    // stores it (the longest even axis last, see AxisOrder); the fast split's lattice
    // grids, 80 x 80 x 20 and (with stresslets) 72 x 72 x 20, as stored (y last) and with
    // the short z axis last.
    for cells in [
        [160, 160, 45],
        [160, 45, 160],
        [80, 20, 80],
        [80, 80, 20],
        [72, 20, 72],
        [72, 72, 20],
    ] {
        let n: usize = cells.iter().product();
        let mut rng = SplitMix64(5);
        let input: Vec<f64> = (0..n).map(|_| rng.uniform() - 0.5).collect();
        for threads in [1, 2] {
            let pool = pool(threads);
            let mut fft = pool.install(|| RealFft3d::new(cells, (4 * threads).max(8)));
            let mut sink = vec![0.0; fft.blocks()];
            let read = |_: usize, slab: &[f64], acc: &mut f64| *acc += slab[0];
            let name = format!("{}x{}x{}", cells[0], cells[1], cells[2]);
            group.bench_function(BenchmarkId::new(name, format!("threads={threads}")), |b| {
                pool.install(|| b.iter(|| fft.round_trip(black_box(&input), &read, &mut sink)))
            });
        }
    }
    group.finish();
}

fn grid_scaling(c: &mut Criterion) {
    let mut group = c.benchmark_group("grid_scaling");
    group.sample_size(10);
    let pool = pool(2);
    for cells in [64usize, 96, 128, 192] {
        // dx = 0.3 a: the default rule for unit beads gives exactly `cells`.
        let case = beads(10, 0.3 * cells as f64);
        let mut fcm = build(&case, &FcmSettings::default(), pool.current_num_threads());
        assert_eq!(fcm.cells(), [cells; 3]);
        let mut motion = Motion::default();
        group.throughput(Throughput::Elements((cells * cells * cells) as u64));
        group.bench_function(BenchmarkId::new("10_beads", format!("{cells}^3")), |b| {
            pool.install(|| b.iter(|| fcm.apply(&case.loads(), &mut motion).expect("solve")))
        });
    }
    group.finish();
}

fn particle_scaling(c: &mut Criterion) {
    let mut group = c.benchmark_group("particle_scaling");
    group.sample_size(10);
    let pool = pool(2);
    for count in [10usize, 100, 1000, 10_000] {
        let case = beads(count, 0.3 * 96.0);
        // The fast split up to 1000 beads.
        if count <= 1000 {
            let mut fcm = build(&case, &fast(), pool.current_num_threads());
            eprintln!("fast, {count} beads: {:?}", fcm.report().cells);
            let mut motion = Motion::default();
            group.bench_function(BenchmarkId::new("fast", count), |b| {
                pool.install(|| b.iter(|| fcm.apply(&case.loads(), &mut motion).expect("solve")))
            });
        }
        let mut fcm = build(&case, &FcmSettings::default(), pool.current_num_threads());
        let report = fcm.report();
        // Kernel-point writes per solve: every point of every stencil is spread once and
        // read back once.
        let points = 2 * report.spread_points as u64;
        eprintln!(
            "{count} beads on {:?}: {points} kernel points per solve",
            report.cells
        );
        let mut motion = Motion::default();
        group.throughput(Throughput::Elements(points));
        group.bench_function(BenchmarkId::new("96^3", count), |b| {
            pool.install(|| b.iter(|| fcm.apply(&case.loads(), &mut motion).expect("solve")))
        });
    }
    group.finish();
}

criterion_group!(
    benches,
    lattice_solve,
    fft_pair,
    grid_scaling,
    particle_scaling
);
criterion_main!(benches);
