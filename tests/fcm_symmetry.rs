//! Structure of the assembled FCM grand mobility for 20 particles of mixed radii in a
//! non-cubic box: symmetry (translation, rotation and both couplings), positive
//! definiteness, translation invariance (whole cells: round-off; random shift: measured),
//! agreement of the grid and Fourier spreading routes, and bit-identical results for
//! thread pools of 1, 2 and 4 threads.

use nalgebra::DMatrix;
use wormsim::Vec3;
use wormsim::mobility::{Loads, Mobility, Motion};
use wormsim::systems::hydro::fcm::{Fcm, FcmSettings};
use wormsim::validate::{SplitMix64, assemble_mobility, asymmetry, symmetric_eigenvalues};

/// Workers the backends' grid passes are split for (the results do not depend on it).
const THREADS: usize = 1;

const LENGTHS: [f64; 3] = [12.0, 14.0, 17.0];
const ETA: f64 = 1.3;

fn configuration(n: usize, seed: u64) -> (Vec<Vec3>, Vec<f64>) {
    let mut rng = SplitMix64(seed);
    let radii = (0..n).map(|i| [1.0, 1.6, 2.5][i % 3]).collect();
    let positions = (0..n).map(|_| rng.point_in(LENGTHS)).collect();
    (positions, radii)
}

fn assemble(fcm: &mut Fcm, positions: &[Vec3], radii: &[f64]) -> DMatrix<f64> {
    assemble_mobility(fcm, positions, radii).expect("solve")
}

#[test]
fn grand_mobility_is_symmetric_positive_definite_and_translation_invariant() {
    let (positions, radii) = configuration(20, 7);
    let mut fcm = Fcm::new(&FcmSettings::default(), ETA, LENGTHS, &radii, THREADS).expect("setup");
    let report = fcm.report();
    assert!(
        report.radii.iter().any(|r| r.fourier_modes.is_some()),
        "both routes exercised:\n{report}"
    );
    assert!(report.radii.iter().any(|r| r.fourier_modes.is_none()));
    let m = assemble(&mut fcm, &positions, &radii);
    let n = positions.len();
    let asym = asymmetry(&m);
    // Each block separately: translation, rotation, and the two couplings (V from tau
    // against Omega from F transposed).
    let t = 3 * n;
    let block_asym = |r0: usize, c0: usize| {
        let a = m.view((r0, c0), (t, t)).into_owned();
        let b = m.view((c0, r0), (t, t)).transpose();
        (a - b).amax() / m.view((r0, c0), (t, t)).amax()
    };
    let (tt, rr, tr) = (block_asym(0, 0), block_asym(t, t), block_asym(0, t));
    println!(
        "asymmetry: whole {asym:.2e}, translation {tt:.2e}, rotation {rr:.2e}, coupling {tr:.2e}"
    );
    assert!(asym < 1e-10 && tt < 1e-10 && rr < 1e-10 && tr < 1e-10);
    let symmetric = (&m + m.transpose()) * 0.5;
    assert!(symmetric.clone().cholesky().is_some(), "Cholesky failed");
    let ev = symmetric_eigenvalues(&m);
    println!(
        "eigenvalues: smallest {:.4e}, largest {:.4e}",
        ev[0],
        ev[ev.len() - 1]
    );
    assert!(ev[0] > 0.0);

    let spacing = fcm.spacing();
    let cells = Vec3::new(5.0 * spacing[0], -3.0 * spacing[1], 11.0 * spacing[2]);
    let shifted: Vec<Vec3> = positions.iter().map(|p| p + cells).collect();
    let by_cells = (assemble(&mut fcm, &shifted, &radii) - &m).amax() / m.amax();
    let random = Vec3::new(0.3171, -4.2389, 9.0523);
    let moved: Vec<Vec3> = positions.iter().map(|p| p + random).collect();
    let by_random = (assemble(&mut fcm, &moved, &radii) - &m).amax() / m.amax();
    println!("translation invariance: whole cells {by_cells:.2e}, random vector {by_random:.2e}");
    assert!(by_cells < 1e-12, "whole-cell shift changed M by {by_cells}");
    assert!(by_random < 1e-5, "random shift changed M by {by_random}");
}

#[test]
fn grid_and_fourier_routes_agree() {
    let (positions, radii) = configuration(6, 8);
    let mut both = Fcm::new(&FcmSettings::default(), ETA, LENGTHS, &radii, THREADS).expect("setup");
    let grid_only = FcmSettings {
        fourier_spreading: false,
        ..FcmSettings::default()
    };
    let mut grid = Fcm::new(&grid_only, ETA, LENGTHS, &radii, THREADS).expect("setup");
    assert!(
        grid.report()
            .radii
            .iter()
            .all(|r| r.fourier_modes.is_none())
    );
    let (a, b) = (
        assemble(&mut both, &positions, &radii),
        assemble(&mut grid, &positions, &radii),
    );
    let diff = (&a - &b).amax() / a.amax();
    println!("grid vs Fourier route: {diff:.2e}");
    assert!(diff < 1e-7, "routes differ by {diff}");
}

fn solve_in_pool(
    threads: usize,
    build_threads: usize,
    loads: &Loads<'_>,
    settings: &FcmSettings,
) -> Motion {
    let pool = |t| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .expect("pool")
    };
    let mut fcm = pool(build_threads)
        .install(|| Fcm::new(settings, ETA, LENGTHS, loads.radii, build_threads).expect("setup"));
    let mut motion = Motion::default();
    pool(threads)
        .install(|| fcm.apply(loads, &mut motion))
        .expect("solve");
    motion
}

#[test]
fn results_are_bit_identical_across_thread_counts() {
    let (positions, radii) = configuration(30, 9);
    let mut rng = SplitMix64(99);
    let forces: Vec<Vec3> = (0..30).map(|_| rng.centred_vector()).collect();
    let torques: Vec<Vec3> = (0..30).map(|_| rng.centred_vector()).collect();
    let loads = Loads {
        positions: &positions,
        radii: &radii,
        forces: &forces,
        torques: &torques,
    };
    for stresslets in [false, true] {
        let settings = FcmSettings {
            stresslets,
            ..FcmSettings::default()
        };
        let one = solve_in_pool(1, 1, &loads, &settings);
        for (threads, build) in [(2, 2), (2, 4), (4, 1)] {
            let other = solve_in_pool(threads, build, &loads, &settings);
            assert_eq!(
                one.velocities, other.velocities,
                "{threads} threads, stresslets {stresslets}"
            );
            assert_eq!(one.angular_velocities, other.angular_velocities);
        }
    }
}

/// A box whose z count is odd is stored with an even axis last (the cheap real-to-complex
/// transform). The same physical problem rotated cyclically, so that its z count is even,
/// must give the rotated mobility.
#[test]
fn storage_axis_order_does_not_change_the_physics() {
    let a_box = [12.0, 14.0, 13.5];
    let b_box = [13.5, 12.0, 14.0];
    let (positions, radii) = configuration(5, 10);
    let cyclic = |v: &Vec3| Vec3::new(v.z, v.x, v.y);
    let b_positions: Vec<Vec3> = positions.iter().map(cyclic).collect();
    let mut a = Fcm::new(&FcmSettings::default(), ETA, a_box, &radii, THREADS).expect("setup");
    let mut b = Fcm::new(&FcmSettings::default(), ETA, b_box, &radii, THREADS).expect("setup");
    assert_eq!(a.cells(), [40, 48, 45]);
    assert_eq!(b.cells(), [45, 40, 48]);
    let ma = assemble(&mut a, &positions, &radii);
    let mb = assemble(&mut b, &b_positions, &radii);
    // Q maps every 3-vector block of A's unknowns to B's frame.
    let q = DMatrix::from_fn(ma.nrows(), ma.ncols(), |r, c| {
        let same_block = r / 3 == c / 3;
        let p = [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        if same_block { p[r % 3][c % 3] } else { 0.0 }
    });
    let rotated = &q * &ma * q.transpose();
    let diff = (&rotated - &mb).amax() / mb.amax();
    println!("axis order: rotated A vs B {diff:.2e}");
    assert!(diff < 1e-12, "{diff}");
}
