//! The fast FCM split (method Fast, docs/fcm.md section 7) against the exact FCM solve
//! and against closed forms: the paper's lattice case (15 beads, 9 pillars, 24 particles,
//! the thin box 3q x 3q x 2.08 R) block by block at the default accuracy and at a looser
//! one, and with the chain placed at random (ignored: slow); random configurations of
//! beads, spheres and pillars with unequal radii; the
//! exact periodic FCM self-mobility of a lone particle; symmetry and positive
//! definiteness of the fast grand mobility; and settings that the split cannot honour.

use wormsim::Vec3;
use wormsim::systems::hydro::fcm::{Fcm, FcmError, FcmMethod, FcmSettings};
use wormsim::validate::{
    SplitMix64, assemble_mobility, asymmetry, family_errors, fcm_periodic_translation,
    lattice_case, mixed_radii_configuration, periodic_rotation, symmetric_eigenvalues,
};

/// Workers the backends' grid passes are split for (the results do not depend on it).
const THREADS: usize = 1;

fn fast(accuracy: f64) -> FcmSettings {
    FcmSettings {
        method: FcmMethod::Fast,
        accuracy,
        ..FcmSettings::default()
    }
}

#[test]
fn lattice_mobility_matches_the_exact_solve_within_the_accuracy() {
    let (lengths, positions, radii) = lattice_case(true);
    let mut exact =
        Fcm::new(&FcmSettings::default(), 1.0, lengths, &radii, THREADS).expect("exact");
    let reference = assemble_mobility(&mut exact, &positions, &radii).expect("solve");
    // The default accuracy (1e-5) and a looser one: the error model must hold at both.
    for (settings, bound) in [
        (
            FcmSettings {
                method: FcmMethod::Fast,
                ..FcmSettings::default()
            },
            1e-5,
        ),
        (fast(1e-4), 1e-4),
    ] {
        let mut fcm = Fcm::new(&settings, 1.0, lengths, &radii, THREADS).expect("fast");
        let report = fcm.report();
        println!("{report}");
        let m = assemble_mobility(&mut fcm, &positions, &radii).expect("solve");
        let errors = family_errors(&m, &reference);
        println!(
            "accuracy {:e}: block errors {:?}",
            settings.accuracy,
            errors.map(|e| format!("{e:.3e}"))
        );
        for (block, e) in ["translation", "V per tau", "Omega per F", "rotation"]
            .iter()
            .zip(errors)
        {
            assert!(e <= bound, "{block}: {e:e} > {bound:e}");
        }
        // The fast grid is much coarser than the exact one (160 x 160 x 45).
        assert!(report.cells.iter().product::<usize>() * 4 < 160 * 160 * 45);
    }
}

/// Worst block error over `count` random configurations of 8 particles of radii
/// 1, 1.6, 2.5 and 5.84 (overlaps allowed: FCM needs no contact form), at `accuracy`.
fn worst_random_error(count: usize, accuracy: f64) -> f64 {
    let lengths = [16.0, 18.0, 13.0];
    let mut rng = SplitMix64(0xFA57);
    let radii = mixed_radii_configuration(8, lengths, &mut rng).1;
    let mut exact =
        Fcm::new(&FcmSettings::default(), 0.8, lengths, &radii, THREADS).expect("exact");
    let mut fcm = Fcm::new(&fast(accuracy), 0.8, lengths, &radii, THREADS).expect("fast");
    let mut worst: f64 = 0.0;
    for _ in 0..count {
        let (positions, radii) = mixed_radii_configuration(8, lengths, &mut rng);
        let reference = assemble_mobility(&mut exact, &positions, &radii).expect("exact");
        let m = assemble_mobility(&mut fcm, &positions, &radii).expect("fast");
        worst = family_errors(&m, &reference)
            .into_iter()
            .fold(worst, f64::max);
    }
    println!("accuracy {accuracy:e}: worst block error over {count} configurations: {worst:.3e}");
    worst
}

/// The default accuracy.
fn default_accuracy() -> f64 {
    FcmSettings::default().accuracy
}

#[test]
fn random_unequal_radii_match_the_exact_solve() {
    assert!(worst_random_error(4, default_accuracy()) <= 1e-5);
}

/// The measurement of docs/fcm.md section 7: 100 configurations (a few minutes on
/// 2 cores). The worst block there is a coupling block (V per tau) whose largest entry,
/// the coupling of the closest pair, is small in a sparse configuration. Measured worst:
/// 2.17e-5 at the default accuracy 1e-5 and 8.1e-6 at 3e-6, 2.2 and 2.7 times the
/// accuracy; docs/fcm.md takes the safety factor 3 from these. So the 1e-5 bound over
/// these configurations needs accuracy 3e-6, and the default is held to 3 times its
/// accuracy and to the 1e-4.
#[test]
#[ignore]
fn random_unequal_radii_match_the_exact_solve_100_configurations() {
    let at_default = worst_random_error(100, default_accuracy());
    assert!(at_default <= 3.0 * default_accuracy() && at_default <= 1e-4);
    assert!(worst_random_error(100, 3e-6) <= 1e-5);
}

/// The lattice box and pillars of `lattice_case` with the 15-bead chain straight, at a random
/// position and heading (tilted out of the mid-plane by up to 0.2 rad), per configuration:
/// the worst block error over `count` of them at the default accuracy.
fn worst_lattice_error(count: usize) -> f64 {
    let (lengths, mut positions, radii) = lattice_case(true);
    let mut exact =
        Fcm::new(&FcmSettings::default(), 1.0, lengths, &radii, THREADS).expect("exact");
    let mut fcm = Fcm::new(&fast(default_accuracy()), 1.0, lengths, &radii, THREADS).expect("fast");
    let mut rng = SplitMix64(0x1A77);
    let mut worst: f64 = 0.0;
    for _ in 0..count {
        let start = rng.point_in(lengths);
        let heading = 2.0 * std::f64::consts::PI * rng.uniform();
        let tilt = 0.4 * (rng.uniform() - 0.5);
        let step = Vec3::new(
            heading.cos() * tilt.cos(),
            heading.sin() * tilt.cos(),
            tilt.sin(),
        ) * 2.2;
        for (n, p) in positions.iter_mut().take(15).enumerate() {
            *p = start + step * n as f64;
        }
        let reference = assemble_mobility(&mut exact, &positions, &radii).expect("exact");
        let m = assemble_mobility(&mut fcm, &positions, &radii).expect("fast");
        worst = family_errors(&m, &reference)
            .into_iter()
            .fold(worst, f64::max);
    }
    println!("lattice, worst block error over {count} bead chains: {worst:.3e}");
    worst
}

/// The criterion's case: the lattice with the chain placed at random, 20 times (about
/// three minutes on 2 cores), within 1e-5 at the default accuracy.
#[test]
#[ignore]
fn lattice_with_random_chains_matches_the_exact_solve() {
    assert!(worst_lattice_error(20) <= 1e-5);
}

/// A lone particle in a cube: the exact periodic FCM results 1 - 2.8373 x + 4 x^3 and
/// 1 - (4 pi / 3) x^3 (docs/fcm.md section 4), whatever the position.
#[test]
fn lone_particle_has_the_periodic_fcm_self_mobility() {
    let (l, a, eta) = (12.5, 1.25, 0.9);
    let x = a / l;
    let mut fcm = Fcm::new(&fast(1e-6), eta, [l; 3], &[a], THREADS).expect("fast");
    let mut rng = SplitMix64(5);
    for _ in 0..3 {
        let m = assemble_mobility(&mut fcm, &[rng.point_in([l; 3])], &[a]).expect("solve");
        for d in 0..3 {
            let t = m[(d, d)] * 6.0 * std::f64::consts::PI * eta * a;
            let r = m[(3 + d, 3 + d)] * 8.0 * std::f64::consts::PI * eta * a.powi(3);
            assert!(
                (t / fcm_periodic_translation(x) - 1.0).abs() < 1e-5,
                "translation {t}"
            );
            assert!(
                (r / periodic_rotation(x) - 1.0).abs() < 1e-5,
                "rotation {r}"
            );
        }
    }
}

#[test]
fn fast_grand_mobility_is_symmetric_and_positive_definite() {
    let lengths = [15.0, 16.0, 14.0];
    let mut rng = SplitMix64(11);
    let (positions, radii) = mixed_radii_configuration(16, lengths, &mut rng);
    let mut fcm = Fcm::new(&fast(1e-6), 1.1, lengths, &radii, THREADS).expect("fast");
    let m = assemble_mobility(&mut fcm, &positions, &radii).expect("solve");
    let ev = symmetric_eigenvalues(&m);
    println!(
        "asymmetry {:.2e}, eigenvalues {:.3e} .. {:.3e}",
        asymmetry(&m),
        ev[0],
        ev[ev.len() - 1]
    );
    assert!(asymmetry(&m) < 1e-10);
    assert!(ev[0] > 0.0);
    assert!(((&m + m.transpose()) * 0.5).cholesky().is_some());
}

#[test]
fn settings_the_split_cannot_honour_are_rejected() {
    let lengths = [20.0, 20.0, 12.0];
    let err =
        |settings: FcmSettings| Fcm::new(&settings, 1.0, lengths, &[1.0, 5.84], THREADS).err();
    assert_eq!(err(fast(0.1)), Some(FcmError::Accuracy(0.1)));
    assert_eq!(err(fast(0.0)), Some(FcmError::Accuracy(0.0)));
    let with_sigma = |sigma| FcmSettings {
        fast_sigma: Some(sigma),
        ..fast(1e-6)
    };
    // Below sigma_D = 0.5642 of the bead.
    assert!(matches!(
        err(with_sigma(0.5)),
        Some(FcmError::FastSigmaBelowParticle { .. })
    ));
    // The bead pair's cutoff (about 8 Sigma) would exceed the box's longest edge, 20.
    match err(with_sigma(3.0)) {
        Some(FcmError::FastCutoff {
            cutoff,
            longest_edge,
            ..
        }) => {
            assert!(
                cutoff > longest_edge && longest_edge == 20.0,
                "{cutoff} {longest_edge}"
            )
        }
        other => panic!("expected FastCutoff, got {other:?}"),
    }
    // Cells so coarse that the Sigma they resolve has that cutoff, and cells too coarse
    // for a given Sigma.
    for coarse in [
        FcmSettings {
            cells: Some([4, 4, 4]),
            ..fast(1e-6)
        },
        FcmSettings {
            cells: Some([16, 16, 10]),
            fast_sigma: Some(1.0),
            ..fast(1e-6)
        },
    ] {
        assert!(matches!(err(coarse), Some(FcmError::FastUnresolved { .. })));
    }
    // A particle smaller than the one the grid was planned for is refused at the solve.
    let mut fcm = Fcm::new(&fast(1e-6), 1.0, lengths, &[1.0, 5.84], THREADS).expect("fast");
    let mut motion = wormsim::mobility::Motion::default();
    let loads = wormsim::mobility::Loads {
        positions: &[Vec3::new(1.0, 2.0, 3.0)],
        radii: &[0.5],
        forces: &[Vec3::x()],
        torques: &[Vec3::zeros()],
    };
    let e = wormsim::mobility::Mobility::apply(&mut fcm, &loads, &mut motion).unwrap_err();
    assert!(e.to_string().contains("radius 0.5"), "{e}");
}
