//! The fast FCM split with stresslets (method Fast, `stresslets: true`, docs/fcm.md
//! section 7) against the exact FCM solve: the grand mobility with every stresslet block
//! (one Stokes solve per column, no rigidity iteration) and the rigid-particle mobility
//! after eliminating the stresslets (the conjugate-gradient iteration), on random
//! configurations of beads, spheres and pillars with unequal radii; the symmetry and
//! positive definiteness of both fast matrices; and the exact periodic FCM with stresslets
//! approaching the unbounded closed form as the box grows.

use nalgebra::DMatrix;
use wormsim::Vec3;
use wormsim::systems::hydro::fcm::{Fcm, FcmMethod, FcmSettings};
use wormsim::systems::hydro::fcm_grand_pair::unbounded_grand_mobility;
use wormsim::validate::{
    SplitMix64, assemble_grand_mobility, assemble_mobility, asymmetry, family_errors,
    grand_family_errors, grand_scaled_errors, lattice_case, mixed_radii_configuration,
    onsager_form, symmetric_eigenvalues,
};

/// Workers the backends' grid passes are split for (the results do not depend on it).
const THREADS: usize = 1;

const ETA: f64 = 0.8;

/// The fast split's accuracy target in these tests, below the default 1e-5.
const ACCURACY: f64 = 1e-6;

/// Rigid particles, solved cold to a tolerance far below the accuracy compared.
fn rigid(method: FcmMethod) -> FcmSettings {
    FcmSettings {
        method,
        accuracy: ACCURACY,
        stresslets: true,
        stresslet_tolerance: Some(1e-10),
        stresslet_warm_start: false,
        ..FcmSettings::default()
    }
}

fn grand(fcm: &mut Fcm, positions: &[Vec3], radii: &[f64]) -> DMatrix<f64> {
    let all: Vec<usize> = (0..positions.len()).collect();
    assemble_grand_mobility(fcm, positions, radii, &all)
        .expect("built with stresslets")
        .expect("solve")
}

/// Worst error of the grand mobility (every entry over its self-mobilities,
/// `grand_scaled_errors`) and of the rigid mobility's blocks over `count` random
/// configurations of 8 particles of radii 1, 1.6, 2.5 and 5.84 (overlaps allowed).
fn worst_random_errors(count: usize) -> (f64, f64) {
    let lengths = [16.0, 18.0, 13.0];
    let mut rng = SplitMix64(0x57E5);
    let radii = mixed_radii_configuration(8, lengths, &mut rng).1;
    let mut exact =
        Fcm::new(&rigid(FcmMethod::Exact), ETA, lengths, &radii, THREADS).expect("exact");
    let mut fast = Fcm::new(&rigid(FcmMethod::Fast), ETA, lengths, &radii, THREADS).expect("fast");
    let (mut worst_grand, mut worst_rigid) = (0.0f64, 0.0f64);
    for _ in 0..count {
        let (positions, radii) = mixed_radii_configuration(8, lengths, &mut rng);
        let (m, reference) = (
            grand(&mut fast, &positions, &radii),
            grand(&mut exact, &positions, &radii),
        );
        let errors = grand_scaled_errors(&m, &reference, &radii, ETA);
        let family_max = grand_family_errors(&m, &reference);
        let reference = assemble_mobility(&mut exact, &positions, &radii).expect("exact");
        let m = assemble_mobility(&mut fast, &positions, &radii).expect("fast");
        let rigid = family_errors(&m, &reference);
        println!(
            "grand families {:?} (over the family's largest entry {:?})\nrigid blocks {:?}",
            errors.map(|e| format!("{e:.2e}")),
            family_max.map(|e| format!("{e:.2e}")),
            rigid.map(|e| format!("{e:.2e}"))
        );
        worst_grand = errors.into_iter().fold(worst_grand, f64::max);
        worst_rigid = rigid.into_iter().fold(worst_rigid, f64::max);
    }
    println!("worst over {count} configurations: grand {worst_grand:.3e}, rigid {worst_rigid:.3e}");
    (worst_grand, worst_rigid)
}

#[test]
fn random_unequal_radii_match_the_exact_solve_with_stresslets() {
    let (grand, rigid) = worst_random_errors(2);
    assert!(grand <= ACCURACY, "grand {grand:e}");
    assert!(rigid <= 1e-5, "rigid {rigid:e}");
}

/// The measurement of docs/fcm.md section 7 (stresslets), 100 configurations (about 16
/// minutes on 2 cores). Measured with Sigma from the cost model: grand mobility 7.1e-7
/// and rigid mobility 6.7e-7, both within the accuracy target 1e-6. (The grand
/// mobility's largest deviation over each family's largest entry is 4.5e-5, in the
/// Omega <- S family, whose largest entry is the closest pair's coupling:
/// `grand_scaled_errors` says why that measure is not the target's.)
#[test]
#[ignore]
fn random_unequal_radii_match_the_exact_solve_with_stresslets_100_configurations() {
    let (grand, rigid) = worst_random_errors(100);
    assert!(grand <= ACCURACY, "grand {grand:e}");
    assert!(rigid <= 1e-5, "rigid {rigid:e}");
}

/// The lattice case: the columns of two beads (one at the chain's end, one next to a
/// pillar) and of two pillars, every family within the accuracy aim.
#[test]
fn lattice_grand_mobility_with_stresslets_matches_the_exact_solve() {
    let (lengths, positions, radii) = lattice_case(true);
    let sources = [0, 7, 15, 19];
    let columns = |method| {
        let mut fcm = Fcm::new(&rigid(method), ETA, lengths, &radii, THREADS).expect("backend");
        println!("{}", fcm.report());
        assemble_grand_mobility(&mut fcm, &positions, &radii, &sources)
            .expect("built with stresslets")
            .expect("solve")
    };
    let errors = grand_scaled_errors(
        &columns(FcmMethod::Fast),
        &columns(FcmMethod::Exact),
        &radii,
        ETA,
    );
    println!("family errors {:?}", errors.map(|e| format!("{e:.2e}")));
    for (f, e) in errors.iter().enumerate() {
        assert!(*e <= ACCURACY, "family {f}: {e:e}");
    }
}

#[test]
fn fast_grand_and_rigid_mobilities_are_symmetric_and_positive_definite() {
    let lengths = [15.0, 16.0, 14.0];
    let mut rng = SplitMix64(12);
    let (positions, radii) = mixed_radii_configuration(10, lengths, &mut rng);
    let mut fast = Fcm::new(&rigid(FcmMethod::Fast), ETA, lengths, &radii, THREADS).expect("fast");
    let m = onsager_form(&grand(&mut fast, &positions, &radii));
    let rigid = assemble_mobility(&mut fast, &positions, &radii).expect("solve");
    for (name, m, bound) in [("grand", &m, 1e-10), ("rigid", &rigid, 1e-8)] {
        let ev = symmetric_eigenvalues(m);
        println!(
            "{name}: asymmetry {:.2e}, eigenvalues {:.3e} .. {:.3e}",
            asymmetry(m),
            ev[0],
            ev[ev.len() - 1]
        );
        assert!(asymmetry(m) < bound, "{name}: {:e}", asymmetry(m));
        assert!(((m + m.transpose()) * 0.5).cholesky().is_some(), "{name}");
    }
}

/// Two particles (a = 1 and 1.6, 3.2 apart) in growing cubes: every grand block of the
/// exact periodic FCM approaches the unbounded closed form, each doubling of the box
/// cutting the difference at least fourfold (the periodic images of the dipole blocks
/// fall off like (r / L)^3); the force-velocity family, whose periodic correction is
/// O(a / L), is left out.
#[test]
fn periodic_fcm_with_stresslets_approaches_the_unbounded_blocks() {
    let radii = [1.0, 1.6];
    let positions = [Vec3::zeros(), Vec3::new(1.7, -2.1, 1.6)];
    let reference = unbounded_grand_mobility(&positions, &radii, ETA);
    let mut previous: Option<[f64; 9]> = None;
    for l in [12.0, 24.0] {
        let centred: Vec<Vec3> = positions
            .iter()
            .map(|p| p + Vec3::repeat(l / 2.0))
            .collect();
        let mut fcm =
            Fcm::new(&rigid(FcmMethod::Exact), ETA, [l; 3], &radii, THREADS).expect("exact");
        let m = assemble_grand_mobility(&mut fcm, &centred, &radii, &[1])
            .expect("exact")
            .expect("solve");
        // Only particle 1's columns were filled; compare those.
        let mut masked = reference.clone();
        for c in 0..11 {
            masked.column_mut(c).fill(0.0);
        }
        let errors = grand_family_errors(&m, &masked);
        println!(
            "L = {l}: family errors {:?}",
            errors.map(|e| format!("{e:.2e}"))
        );
        if let Some(previous) = previous {
            for f in 1..9 {
                assert!(
                    errors[f] < previous[f] / 4.0,
                    "family {f}: {} then {}",
                    previous[f],
                    errors[f]
                );
            }
        }
        previous = Some(errors);
    }
}
