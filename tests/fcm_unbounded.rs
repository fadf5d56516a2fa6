//! `FcmUnbounded`, the closed-form FCM mobility in unbounded fluid: exact self terms,
//! a symmetric positive-definite grand mobility for mixed radii, the MODEL.md section 6
//! pair formula, Rotne-Prager-Yamakawa beyond 6a, and agreement with the periodic solver
//! as the box grows once the known periodic correction is removed.

use std::f64::consts::PI;
use wormsim::Vec3;
use wormsim::mobility::{Loads, Mobility, Motion};
use wormsim::systems::hydro::fcm::special::erf;
use wormsim::systems::hydro::fcm::{Fcm, FcmSettings, sigma_monopole};
use wormsim::systems::hydro::fcm_unbounded::FcmUnbounded;
use wormsim::validate::{
    PeriodicStokeslet, SplitMix64, assemble_mobility, asymmetry, pair_blocks, rpy_pair,
    symmetric_eigenvalues,
};

/// Workers the backends' grid passes are split for (the results do not depend on it).
const THREADS: usize = 1;

const ETA: f64 = 0.9;

#[test]
fn self_terms_are_exact() {
    let mut m = FcmUnbounded::new(ETA);
    for a in [0.5, 1.0, 5.84] {
        let motion = {
            let mut out = Motion::default();
            let loads = Loads {
                positions: &[Vec3::new(1.0, 2.0, 3.0)],
                radii: &[a],
                forces: &[Vec3::x()],
                torques: &[Vec3::z()],
            };
            m.apply(&loads, &mut out).expect("solve");
            out
        };
        assert!((motion.velocities[0].x * 6.0 * PI * ETA * a - 1.0).abs() < 1e-15);
        assert!((motion.angular_velocities[0].z * 8.0 * PI * ETA * a.powi(3) - 1.0).abs() < 1e-15);
    }
}

#[test]
fn grand_mobility_is_symmetric_positive_definite_for_mixed_radii() {
    let mut rng = SplitMix64(3);
    let radii: Vec<f64> = (0..20).map(|i| [1.0, 2.0, 5.84][i % 3]).collect();
    let positions: Vec<Vec3> = (0..20).map(|_| rng.point_in([30.0, 30.0, 12.0])).collect();
    let m = assemble_mobility(&mut FcmUnbounded::new(ETA), &positions, &radii).expect("solve");
    let asym = asymmetry(&m);
    let ev = symmetric_eigenvalues(&m);
    println!(
        "asymmetry {asym:.2e}, eigenvalues [{:.3e}, {:.3e}]",
        ev[0],
        ev[ev.len() - 1]
    );
    assert!(asym < 1e-13);
    assert!(ev[0] > 0.0);
}

/// The pair formula of MODEL.md section 6, written out with erf, for equal radii.
#[test]
fn equal_radii_pair_is_the_model_formula() {
    let a = 1.0;
    let m = FcmUnbounded::new(ETA);
    for r in [0.3, 1.0, 2.2, 3.0, 5.0] {
        let x = r / (2.0 * sigma_monopole(a));
        let big_a =
            (1.0 + 2.0 * a * a / (PI * r * r)) * erf(x) - 2.0 * a / (PI * r) * (-x * x).exp();
        let big_b =
            (1.0 - 6.0 * a * a / (PI * r * r)) * erf(x) + 6.0 * a / (PI * r) * (-x * x).exp();
        let p = m.pair(Vec3::new(0.0, r, 0.0), a, a).translation;
        let pre = 1.0 / (8.0 * PI * ETA * r);
        assert!((p[(0, 0)] / (pre * big_a) - 1.0).abs() < 1e-12, "r = {r}");
        assert!(
            (p[(1, 1)] / (pre * (big_a + big_b)) - 1.0).abs() < 1e-12,
            "r = {r}"
        );
    }
}

#[test]
fn approaches_rpy_beyond_six_radii() {
    let m = FcmUnbounded::new(ETA);
    let mut previous = f64::INFINITY;
    for r in [4.0, 6.0, 8.0, 12.0] {
        let sep = Vec3::new(r, 0.0, 0.0);
        let p = m.pair(sep, 1.0, 1.0).translation;
        let rpy = rpy_pair(sep, 1.0, ETA);
        let diff = (p - rpy).amax() / rpy.amax();
        println!("r/a = {r}: |FCM - RPY| / |RPY| = {diff:.2e}");
        assert!(diff < previous, "not approaching RPY");
        if r >= 6.0 {
            assert!(diff < 1e-3, "r/a = {r}: {diff}");
        }
        previous = diff;
    }
}

/// The periodic solver minus the periodic correction is the unbounded mobility; and
/// without subtracting anything the difference shrinks as the box grows.
#[test]
fn periodic_solver_approaches_unbounded_as_the_box_grows() {
    let radii = [1.0, 1.2];
    let sep = Vec3::new(1.5, -2.0, 2.5);
    let unbounded = FcmUnbounded::new(ETA).pair(sep, 1.0, 1.2);
    let s2 = sigma_monopole(1.0).powi(2) + sigma_monopole(1.2).powi(2);
    let mut previous = f64::INFINITY;
    for l in [10.0, 16.0, 24.0] {
        let mut fcm =
            Fcm::new(&FcmSettings::default(), ETA, [l; 3], &radii, THREADS).expect("setup");
        let positions = [Vec3::new(4.0, 4.0, 4.0), Vec3::new(4.0, 4.0, 4.0) - sep];
        let blocks = pair_blocks(&mut fcm, &positions, &radii, 0, 1).expect("solve");
        let raw = (blocks[0] - unbounded.translation).amax() / unbounded.translation.amax();
        let correction = PeriodicStokeslet::new(l, ETA).pair_correction(sep, s2);
        let corrected = (blocks[0] - correction[0] - unbounded.translation).amax()
            / unbounded.translation.amax();
        let rot =
            (blocks[3] - correction[3] - unbounded.rotation).amax() / unbounded.rotation.amax();
        println!(
            "L = {l}: raw difference {raw:.3e}, after periodic correction {corrected:.2e} (rotation {rot:.2e})"
        );
        assert!(raw < previous);
        assert!(corrected < 1e-5 && rot < 1e-5);
        previous = raw;
    }
}
