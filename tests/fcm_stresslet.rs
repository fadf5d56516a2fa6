//! Rigid-particle stresslets (`stresslets: true`, MODEL.md section 3): the conjugate-
//! gradient solve converges and reports its iterations; one isolated particle needs none;
//! the induced stresslet of a sphere in the strain of a neighbour's Stokeslet is
//! (20/3) pi eta a^3 E; the leading change of the parallel self-mobility of a pair is
//! Batchelor's -(15/4) (a/r)^4; and the mobility with stresslets stays symmetric and lies
//! below the one without (rigidity only adds dissipation).

use nalgebra::Matrix3;
use std::f64::consts::PI;
use wormsim::Vec3;
use wormsim::mobility::{Loads, Mobility, Motion};
use wormsim::systems::hydro::fcm::{Fcm, FcmSettings, sigma_dipole, sigma_monopole};
use wormsim::systems::hydro::fcm_unbounded::regularised_stokeslet;
use wormsim::validate::{
    PeriodicStokeslet, SplitMix64, assemble_mobility, asymmetry, symmetric_eigenvalues,
};

/// Workers the backends' grid passes are split for (the results do not depend on it).
const THREADS: usize = 1;

const ETA: f64 = 1.0;

/// Rigid particles, every solve started cold (the same linear map each time).
fn rigid(tolerance: f64) -> FcmSettings {
    FcmSettings {
        stresslets: true,
        stresslet_tolerance: Some(tolerance),
        stresslet_warm_start: false,
        ..FcmSettings::default()
    }
}

/// The solves of a constraint iteration see slowly moving particles: started from the
/// previous stresslets, each solve agrees with a cold one to the stresslet tolerance, and
/// the sequence takes fewer Stokes solves.
#[test]
fn warm_start_agrees_with_cold_solves_and_saves_stokes_solves() {
    let lengths = [10.0; 3];
    let radii = [1.0, 1.0, 1.5, 1.0, 2.0, 1.0];
    let mut rng = SplitMix64(41);
    let start: Vec<Vec3> = (0..radii.len()).map(|_| rng.point_in(lengths)).collect();
    let drift: Vec<Vec3> = (0..radii.len())
        .map(|_| Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()) - Vec3::repeat(0.5))
        .collect();
    let forces: Vec<Vec3> = drift.iter().map(|d| d * 3.0 + Vec3::x()).collect();
    let torques: Vec<Vec3> = drift.iter().map(|d| d.cross(&Vec3::z())).collect();
    let mut cold = Fcm::new(&rigid(1e-6), ETA, lengths, &radii, THREADS).expect("cold");
    let warm_settings = FcmSettings {
        stresslet_warm_start: true,
        ..rigid(1e-6)
    };
    let mut warm = Fcm::new(&warm_settings, ETA, lengths, &radii, THREADS).expect("warm");
    let (mut cold_solves, mut warm_solves) = (0, 0);
    for step in 0..8 {
        let positions: Vec<Vec3> = start
            .iter()
            .zip(&drift)
            .map(|(p, d)| p + d * (0.005 * step as f64))
            .collect();
        let loads = Loads {
            positions: &positions,
            radii: &radii,
            forces: &forces,
            torques: &torques,
        };
        let (mut a, mut b) = (Motion::default(), Motion::default());
        cold.apply(&loads, &mut a).expect("cold solve");
        warm.apply(&loads, &mut b).expect("warm solve");
        assert_eq!(warm.last_solve().stresslet_warm_start, step > 0);
        assert!(warm.last_solve().stresslet_converged);
        cold_solves += cold.last_solve().stokes_solves;
        warm_solves += warm.last_solve().stokes_solves;
        let scale = a.velocities.iter().map(|v| v.norm()).fold(0.0, f64::max);
        for (va, vb) in a.velocities.iter().zip(&b.velocities) {
            assert!((va - vb).norm() < 1e-5 * scale, "step {step}: {va} vs {vb}");
        }
    }
    println!("Stokes solves over 8 solves: cold {cold_solves}, warm {warm_solves}");
    // Measured: with a drift of 0.02 a per solve 100 against 128; smaller steps save more.
    assert!(
        5 * warm_solves < 4 * cold_solves,
        "cold {cold_solves}, warm {warm_solves}"
    );
}

fn push(fcm: &mut Fcm, positions: &[Vec3], radii: &[f64], force_on_first: Vec3) -> Motion {
    let n = positions.len();
    let mut forces = vec![Vec3::zeros(); n];
    forces[0] = force_on_first;
    let torques = vec![Vec3::zeros(); n];
    let mut motion = Motion::default();
    fcm.apply(
        &Loads {
            positions,
            radii,
            forces: &forces,
            torques: &torques,
        },
        &mut motion,
    )
    .expect("solve");
    motion
}

#[test]
fn isolated_particle_needs_no_stresslet() {
    let radii = [1.0];
    let positions = [Vec3::new(1.0, 2.0, 3.0)];
    let mut plain =
        Fcm::new(&FcmSettings::default(), ETA, [10.0; 3], &radii, THREADS).expect("setup");
    let mut rigid = Fcm::new(&rigid(1e-8), ETA, [10.0; 3], &radii, THREADS).expect("setup");
    let f = Vec3::new(0.3, -1.0, 0.7);
    let (a, b) = (
        push(&mut plain, &positions, &radii, f),
        push(&mut rigid, &positions, &radii, f),
    );
    // By symmetry the strain of a lone particle's own flow vanishes (up to the grid), so
    // the residual starts below tolerance against the flow's own scale.
    assert_eq!(rigid.last_solve().stresslet_iterations, 0);
    assert!((a.velocities[0] - b.velocities[0]).norm() < 1e-9 * a.velocities[0].norm());
}

/// The velocity field of a force spread with Delta_1 and read with Xi_2 (or the reverse),
/// periodic: K = G_s + H + (s^2/2) lap H with s^2 = sigma_D^2 + sigma_X^2 (docs/fcm.md),
/// or unbounded (H = 0). Returns d_k K_ij at separation x as [k] -> matrix.
fn kernel_gradient(x: Vec3, ewald: Option<&PeriodicStokeslet>) -> [Matrix3<f64>; 3] {
    let s2 = sigma_monopole(1.0).powi(2) + sigma_dipole(1.0).powi(2);
    let k = |y: Vec3| {
        let free = regularised_stokeslet(y, s2.sqrt(), ETA);
        match ewald {
            Some(e) => free + e.pair_correction(y, s2)[0],
            None => free,
        }
    };
    let h = 1e-2;
    std::array::from_fn(|d| (k(x + Vec3::ith(d, h)) - k(x - Vec3::ith(d, h))) / (2.0 * h))
}

/// Strain rate E_ab = (d_b u_a + d_a u_b) / 2 of u = K F.
fn strain(grad: &[Matrix3<f64>; 3], force: Vec3) -> Matrix3<f64> {
    let g = Matrix3::from_fn(|a, b| (grad[b] * force)[a]);
    (g + g.transpose()) * 0.5
}

/// Velocity u_i = S_jk d_k K_ij of a stresslet S.
fn stresslet_velocity(grad: &[Matrix3<f64>; 3], s: &Matrix3<f64>) -> Vec3 {
    Vec3::from_fn(|i, _| {
        (0..3)
            .map(|j| (0..3).map(|k| s[(j, k)] * grad[k][(i, j)]).sum::<f64>())
            .sum()
    })
}

#[test]
fn pair_stresslet_matches_rigid_sphere_response_and_batchelor() {
    let l = 24.0;
    let radii = [1.0, 1.0];
    let ewald = PeriodicStokeslet::new(l, ETA);
    let mut plain = Fcm::new(&FcmSettings::default(), ETA, [l; 3], &radii, THREADS).expect("setup");
    let mut rigid = Fcm::new(&rigid(1e-9), ETA, [l; 3], &radii, THREADS).expect("setup");
    let resistance = 20.0 / 3.0 * PI * ETA;
    for r in [6.0, 8.0] {
        let positions = [Vec3::new(3.0, 5.0, 7.0), Vec3::new(3.0 + r, 5.0, 7.0)];
        let sep = positions[1] - positions[0];
        let to_second = kernel_gradient(sep, Some(&ewald));
        let to_first = kernel_gradient(-sep, Some(&ewald));
        for force in [Vec3::x(), Vec3::new(0.0, 1.0, 0.5)] {
            let a = push(&mut plain, &positions, &radii, force);
            let b = push(&mut rigid, &positions, &radii, force);
            let stats = rigid.last_solve();
            assert!(stats.stresslet_converged);
            // Induced stresslet on particle 2: (20/3) pi eta a^3 E of the first one's flow.
            let s2 = Matrix3::from_fn(|i, j| rigid.stresslet(1)[i][j]);
            let expected = strain(&to_second, force) * resistance;
            let s_err = (s2 - expected).amax() / expected.amax();
            // Its flow back at particle 1 is the change of particle 1's velocity.
            let change = b.velocities[0] - a.velocities[0];
            let predicted = stresslet_velocity(&to_first, &s2);
            let v_err = (change - predicted).norm() / predicted.norm();
            println!(
                "r/a = {r}, F = {force:?}: {} CG iterations; stresslet error {s_err:.2e}; velocity change error {v_err:.2e}",
                stats.stresslet_iterations
            );
            assert!(s_err < 5e-3, "stresslet {s2} vs {expected}");
            assert!(v_err < 1e-3, "velocity change {change} vs {predicted}");
        }
    }
    // In unbounded fluid the same expressions give Batchelor's -(15/4)(a/r)^4 along the
    // line of centres (FCM adds O(sigma^2/r^2) to it) and no r^-4 term across it.
    let r = 10.0;
    let sep = Vec3::new(r, 0.0, 0.0);
    let parallel = stresslet_velocity(
        &kernel_gradient(-sep, None),
        &(strain(&kernel_gradient(sep, None), Vec3::x()) * resistance),
    );
    let perpendicular = stresslet_velocity(
        &kernel_gradient(-sep, None),
        &(strain(&kernel_gradient(sep, None), Vec3::y()) * resistance),
    );
    let batchelor = -15.0 / 4.0 / r.powi(4) / (6.0 * PI * ETA);
    println!(
        "unbounded r/a = {r}: parallel change {:.4e} vs Batchelor {batchelor:.4e}",
        parallel.x
    );
    assert!((parallel.x / batchelor - 1.0).abs() < 0.05);
    assert!(perpendicular.y.abs() < 0.05 * batchelor.abs());
}

#[test]
fn rigid_mobility_is_symmetric_and_below_the_unconstrained_one() {
    let l = [10.0, 11.0, 12.0];
    let radii = [1.0, 1.0, 1.5, 1.0];
    let mut rng = SplitMix64(5);
    let positions: Vec<Vec3> = (0..4).map(|_| rng.point_in(l)).collect();
    let mut plain = Fcm::new(&FcmSettings::default(), ETA, l, &radii, THREADS).expect("setup");
    let mut rigid = Fcm::new(&rigid(1e-11), ETA, l, &radii, THREADS).expect("setup");
    let m0 = assemble_mobility(&mut plain, &positions, &radii).expect("solve");
    let m1 = assemble_mobility(&mut rigid, &positions, &radii).expect("solve");
    let asym = asymmetry(&m1);
    let dissipation = symmetric_eigenvalues(&(&m0 - &m1));
    println!(
        "rigid: asymmetry {asym:.2e}; eigenvalues of M - M_rigid in [{:.3e}, {:.3e}]; last solve {:?}",
        dissipation[0],
        dissipation[dissipation.len() - 1],
        rigid.last_solve()
    );
    assert!(asym < 1e-8, "asymmetry {asym}");
    assert!(
        dissipation[0] > -1e-10 * m0.amax(),
        "M_rigid exceeds M: {}",
        dissipation[0]
    );
    assert!(
        dissipation[dissipation.len() - 1] > 1e-6 * m0.amax(),
        "stresslets changed nothing"
    );
    assert!(symmetric_eigenvalues(&m1)[0] > 0.0);
}
