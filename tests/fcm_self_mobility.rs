//! Self-mobility of one particle in a cubic periodic box against Hasimoto (MODEL.md
//! section 6) at random positions and in all three directions, against the exact FCM
//! periodic result 1 - 2.8372975 x + 4 x^3 (docs/fcm.md), and the rotational
//! self-mobility against 1 - (4 pi/3) x^3; for the grid and the Fourier spreading routes.

use std::f64::consts::PI;
use wormsim::Vec3;
use wormsim::systems::hydro::fcm::{Fcm, FcmSettings};
use wormsim::validate::{
    SplitMix64, assemble_mobility, fcm_periodic_translation, hasimoto_translation,
    periodic_rotation,
};

/// Workers the backends' grid passes are split for (the results do not depend on it).
const THREADS: usize = 1;

/// Translational (over 1/(6 pi eta a)) and rotational (over 1/(8 pi eta a^3)) diagonal
/// self-mobilities at `samples` random positions, three directions each, and the largest
/// off-diagonal entry relative to the diagonal (zero by the symmetry of one particle).
struct SelfMobilities {
    translation: Vec<f64>,
    rotation: Vec<f64>,
    off_diagonal: f64,
    fcm: Fcm,
}

fn self_mobilities(
    settings: &FcmSettings,
    radius: f64,
    box_edge: f64,
    samples: usize,
    seed: u64,
) -> SelfMobilities {
    let eta = 0.8;
    let mut fcm = Fcm::new(settings, eta, [box_edge; 3], &[radius], THREADS).expect("valid setup");
    let mut rng = SplitMix64(seed);
    let (mut t, mut r, mut off) = (Vec::new(), Vec::new(), 0.0f64);
    for _ in 0..samples {
        // Unwrapped positions, up to a few boxes away: the solver wraps them.
        let p = rng.point_in([box_edge; 3]) + Vec3::new(-2.0, 1.0, 3.0) * box_edge;
        let m = assemble_mobility(&mut fcm, &[p], &[radius]).expect("solve");
        for d in 0..3 {
            t.push(m[(d, d)] * 6.0 * PI * eta * radius);
            r.push(m[(3 + d, 3 + d)] * 8.0 * PI * eta * radius.powi(3));
            for e in (0..6).filter(|&e| e != d) {
                off = off.max(m[(d, e)].abs() / m[(d, d)]);
            }
        }
    }
    SelfMobilities {
        translation: t,
        rotation: r,
        off_diagonal: off,
        fcm,
    }
}

fn worst_relative_error(values: &[f64], reference: f64) -> f64 {
    values
        .iter()
        .map(|v| ((v - reference) / reference).abs())
        .fold(0.0, f64::max)
}

#[test]
fn translation_matches_hasimoto_at_a_over_l_0_1() {
    let x = 0.1;
    let SelfMobilities {
        translation: t,
        rotation: r,
        off_diagonal,
        fcm,
    } = self_mobilities(&FcmSettings::default(), 1.0, 1.0 / x, 5, 11);
    assert_eq!(fcm.cells(), [36, 36, 36]);
    assert!(off_diagonal < 1e-9, "off-diagonal {off_diagonal}");
    let hasimoto = worst_relative_error(&t, hasimoto_translation(x));
    let exact = worst_relative_error(&t, fcm_periodic_translation(x));
    let rotation = worst_relative_error(&r, periodic_rotation(x));
    println!("a/L = 0.1: Hasimoto {hasimoto:.3e}, exact FCM {exact:.3e}, rotation {rotation:.3e}");
    assert!(hasimoto <= 3e-4, "Hasimoto error {hasimoto}");
    // FCM differs from Hasimoto's sphere only in the x^3 coefficient (4 vs 4 pi/3) and
    // the x^6 term, so against its own periodic result it is exact up to the numerics.
    assert!(exact <= 1e-7, "exact-FCM error {exact}");
    assert!(rotation <= 2e-4, "rotation error {rotation}");
    assert!(rotation <= 1e-8, "rotation is exact for FCM: {rotation}");
}

#[test]
fn translation_matches_hasimoto_at_a_over_l_0_05() {
    let x = 0.05;
    let SelfMobilities {
        translation: t,
        off_diagonal,
        fcm,
        ..
    } = self_mobilities(&FcmSettings::default(), 1.0, 1.0 / x, 3, 12);
    assert_eq!(fcm.cells(), [72, 72, 72]);
    assert!(off_diagonal < 1e-9, "off-diagonal {off_diagonal}");
    let hasimoto = worst_relative_error(&t, hasimoto_translation(x));
    let exact = worst_relative_error(&t, fcm_periodic_translation(x));
    println!("a/L = 0.05: Hasimoto {hasimoto:.3e}, exact FCM {exact:.3e}");
    assert!(hasimoto <= 5e-5, "Hasimoto error {hasimoto}");
    assert!(exact <= 1e-7, "exact-FCM error {exact}");
}

/// A radius large against the grid spacing goes through the Fourier route; it must meet
/// the same references.
#[test]
fn large_particle_in_fourier_space_matches_hasimoto() {
    let radius = 3.0;
    let x = 0.1;
    let settings = FcmSettings {
        // Resolve as for a unit bead, so a = 3 is wide on the grid and narrow in k.
        cells: Some([90, 90, 90]),
        ..FcmSettings::default()
    };
    let SelfMobilities {
        translation: t,
        rotation: r,
        off_diagonal,
        fcm,
    } = self_mobilities(&settings, radius, radius / x, 3, 13);
    assert!(off_diagonal < 1e-9, "off-diagonal {off_diagonal}");
    assert!(
        fcm.report().radii[0].fourier_modes.is_some(),
        "expected the Fourier route"
    );
    let exact = worst_relative_error(&t, fcm_periodic_translation(x));
    let rotation = worst_relative_error(&r, periodic_rotation(x));
    assert!(worst_relative_error(&t, hasimoto_translation(x)) <= 3e-4);
    assert!(exact <= 1e-6, "exact-FCM error {exact}");
    assert!(rotation <= 1e-6, "rotation error {rotation}");
}

/// Grid convergence of the self-mobility at a/L = 0.1 (the table in docs/fcm.md).
/// Run with `cargo test --release --test fcm_self_mobility -- --ignored --nocapture`.
#[test]
#[ignore = "prints the grid-convergence table of docs/fcm.md"]
fn grid_convergence_table() {
    let x = 0.1;
    println!(
        "| grid_spacing_factor | cells | dx / a | translation error vs exact FCM | rotation error | off-diagonal / diagonal |"
    );
    println!("|---|---|---|---|---|---|");
    for factor in [1.2, 1.0, 0.9, 0.8, 2.0 / 3.0, 0.5] {
        let settings = FcmSettings {
            grid_spacing_factor: factor,
            ..FcmSettings::default()
        };
        let s = self_mobilities(&settings, 1.0, 1.0 / x, 4, 21);
        println!(
            "| {factor:.3} | {} | {:.4} | {:.2e} | {:.2e} | {:.1e} |",
            s.fcm.cells()[0],
            s.fcm.spacing()[0],
            worst_relative_error(&s.translation, fcm_periodic_translation(x)),
            worst_relative_error(&s.rotation, periodic_rotation(x)),
            s.off_diagonal
        );
    }
    println!();
    println!(
        "| gaussian_tolerance | half-width (cells) | translation error vs exact FCM | rotation error |"
    );
    println!("|---|---|---|---|");
    for tol in [1e-3, 1e-5, 1e-7, 1e-9, 1e-12] {
        let settings = FcmSettings {
            gaussian_tolerance: tol,
            ..FcmSettings::default()
        };
        let s = self_mobilities(&settings, 1.0, 1.0 / x, 4, 21);
        println!(
            "| {tol:.0e} | {} | {:.2e} | {:.2e} |",
            s.fcm.report().radii[0].half_width_cells[0],
            worst_relative_error(&s.translation, fcm_periodic_translation(x)),
            worst_relative_error(&s.rotation, periodic_rotation(x))
        );
    }
}
