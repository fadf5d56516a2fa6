//! Pair mobility of the periodic solver against the closed-form unbounded FCM pair
//! (`FcmUnbounded`, MODEL.md section 6) plus the exact periodic correction from the Ewald
//! sum of the point Stokeslet (docs/fcm.md, "Periodic correction"), for all four blocks
//! and unequal radii; and against Rotne-Prager-Yamakawa beyond 6a. The Ewald sum itself is
//! checked against Hasimoto's constant and for independence of its splitting.

use std::f64::consts::PI;
use wormsim::Vec3;
use wormsim::systems::hydro::fcm::{Fcm, FcmSettings, sigma_monopole};
use wormsim::systems::hydro::fcm_unbounded::FcmUnbounded;
use wormsim::validate::{HASIMOTO_CONSTANT, PeriodicStokeslet, pair_blocks, rpy_pair};

/// Workers the backends' grid passes are split for (the results do not depend on it).
const THREADS: usize = 1;

const ETA: f64 = 1.0;

#[test]
fn ewald_sum_gives_hasimoto_constant_and_is_independent_of_splitting() {
    let l = 13.0;
    let e = PeriodicStokeslet::new(l, ETA);
    let h0 = e.regular_part(Vec3::zeros());
    let c = -h0[(0, 0)] * 6.0 * PI * ETA * l;
    assert!(
        (c - HASIMOTO_CONSTANT).abs() < 1e-12,
        "lattice constant {c}"
    );
    assert!((c - 2.837297).abs() < 1e-6);
    let other = PeriodicStokeslet::with_splitting(l, ETA, 1.7 * PI.sqrt() / l);
    for r in [Vec3::new(1.0, -2.0, 3.5), Vec3::new(6.0, 0.3, 0.0)] {
        let diff = (e.regular_part(r) - other.regular_part(r)).amax();
        assert!(diff < 1e-14 * h0.amax(), "splitting dependence {diff}");
    }
}

/// Periodic blocks minus the correction, against FcmUnbounded, at the separations of the
/// issue, parallel and perpendicular.
#[test]
fn translational_pair_mobility_matches_closed_form_plus_periodic_correction() {
    let l = 16.0;
    let radii = [1.0, 1.0];
    let mut fcm = Fcm::new(&FcmSettings::default(), ETA, [l; 3], &radii, THREADS).expect("setup");
    let ewald = PeriodicStokeslet::new(l, ETA);
    let unbounded = FcmUnbounded::new(ETA);
    let s2 = 2.0 * sigma_monopole(1.0).powi(2);
    let dir = Vec3::new(2.0, -1.0, 2.0) / 3.0;
    let perp = Vec3::new(1.0, 2.0, 0.0) / 5f64.sqrt();
    for r in [2.2, 3.0, 4.0, 6.0] {
        let p0 = Vec3::new(5.3, 11.1, 2.9);
        let positions = [p0, p0 - dir * r];
        let sep = positions[0] - positions[1];
        let periodic = pair_blocks(&mut fcm, &positions, &radii, 0, 1).expect("solve")[0];
        let corrected = periodic - ewald.pair_correction(sep, s2)[0];
        let closed = unbounded.pair(sep, 1.0, 1.0).translation;
        for (name, e) in [("parallel", dir), ("perpendicular", perp)] {
            let (m, c) = (e.dot(&(corrected * e)), e.dot(&(closed * e)));
            let err = ((m - c) / c).abs();
            println!("r/a = {r}: {name} {m:.9e} vs {c:.9e}, relative error {err:.2e}");
            // The issue asks for 1e-3; the method is exact, so hold it to 1e-5.
            assert!(err < 1e-5, "r/a = {r} {name}: {err}");
        }
    }
}

/// All four blocks for particles of radii 1 and 1.5 in a box that is not large compared
/// with the separation: the correction carries the whole periodic effect.
#[test]
fn all_pair_blocks_of_unequal_radii_match_after_periodic_correction() {
    let l = 14.0;
    let radii = [1.0, 1.5];
    let mut fcm = Fcm::new(&FcmSettings::default(), ETA, [l; 3], &radii, THREADS).expect("setup");
    let ewald = PeriodicStokeslet::new(l, ETA);
    let unbounded = FcmUnbounded::new(ETA);
    let s2 = sigma_monopole(1.0).powi(2) + sigma_monopole(1.5).powi(2);
    for sep in [Vec3::new(2.0, 1.5, -1.0), Vec3::new(-3.0, 4.0, 2.0)] {
        let positions = [Vec3::new(7.0, 7.0, 7.0), Vec3::new(7.0, 7.0, 7.0) - sep];
        let periodic = pair_blocks(&mut fcm, &positions, &radii, 0, 1).expect("solve");
        let correction = ewald.pair_correction(sep, s2);
        let closed = unbounded.pair(sep, 1.0, 1.5);
        let expected = [
            closed.translation,
            closed.translation_from_torque,
            closed.rotation_from_force,
            closed.rotation,
        ];
        for (b, name) in [
            "translation",
            "translation from torque",
            "rotation from force",
            "rotation",
        ]
        .iter()
        .enumerate()
        {
            let err = (periodic[b] - correction[b] - expected[b]).amax() / expected[b].amax();
            let size = correction[b].amax() / expected[b].amax();
            println!(
                "|r| = {:.3} {name}: relative error {err:.2e} (periodic correction is {size:.2e} of the block)",
                sep.norm()
            );
            assert!(err < 1e-5, "{name}: {err}");
        }
        // The receiver/source swap gives the transposed blocks (grand-mobility symmetry).
        let swapped = pair_blocks(&mut fcm, &positions, &radii, 1, 0).expect("solve");
        assert!((swapped[0] - periodic[0].transpose()).amax() < 1e-12 * periodic[0].amax());
        assert!((swapped[2] - periodic[1].transpose()).amax() < 1e-12 * periodic[1].amax());
    }
}

/// Beyond 6a the FCM pair is Rotne-Prager-Yamakawa to 0.1 %: checked on the periodic
/// solver after removing the periodic correction.
#[test]
fn periodic_pair_beyond_six_radii_is_rpy_after_correction() {
    let l = 20.0;
    let radii = [1.0, 1.0];
    let mut fcm = Fcm::new(&FcmSettings::default(), ETA, [l; 3], &radii, THREADS).expect("setup");
    let ewald = PeriodicStokeslet::new(l, ETA);
    let s2 = 2.0 * sigma_monopole(1.0).powi(2);
    for r in [6.5, 8.0] {
        let dir = Vec3::new(0.0, 0.6, 0.8);
        let positions = [Vec3::new(1.0, 2.0, 3.0), Vec3::new(1.0, 2.0, 3.0) - dir * r];
        let sep = dir * r;
        let corrected = pair_blocks(&mut fcm, &positions, &radii, 0, 1).expect("solve")[0]
            - ewald.pair_correction(sep, s2)[0];
        let rpy = rpy_pair(sep, 1.0, ETA);
        let perp = Vec3::x();
        for (name, e) in [("parallel", dir), ("perpendicular", perp)] {
            let (m, c) = (e.dot(&(corrected * e)), e.dot(&(rpy * e)));
            let err = ((m - c) / c).abs();
            println!("r/a = {r}: {name} vs RPY relative difference {err:.2e}");
            assert!(err < 1e-3, "r/a = {r} {name}: {err}");
        }
    }
}
