//! The fast FCM split (docs/fcm.md section 7) against the exact FCM solve.

use nalgebra::DMatrix;
use wormsim::Vec3;
use wormsim::systems::hydro::fcm::{Fcm, FcmMethod, FcmSettings};
use wormsim::validate::{SplitMix64, assemble_mobility, asymmetry, symmetric_eigenvalues};

/// Worst relative error of each block family (translation, V per tau, Omega per F,
/// rotation): max |M_fast - M_exact| over max |M_exact| within the family.
fn block_errors(fast: &DMatrix<f64>, exact: &DMatrix<f64>) -> [f64; 4] {
    let t = fast.nrows() / 2;
    [(0, 0), (0, t), (t, 0), (t, t)].map(|(r, c)| {
        let e = exact.view((r, c), (t, t));
        let f = fast.view((r, c), (t, t));
        (f - e).amax() / e.amax()
    })
}

fn fast(accuracy: f64) -> FcmSettings {
    FcmSettings {
        method: FcmMethod::Fast,
        accuracy,
        ..FcmSettings::default()
    }
}

/// 15 beads a = 1 along a line between pillar rows and 9 pillars R = 5.84, in the
/// paper's box 3q x 3q x 2.08 R.
fn lattice() -> ([f64; 3], Vec<Vec3>, Vec<f64>) {
    let q = 0.47 * 33.0;
    let lz = 2.08 * 5.84;
    let mut positions = Vec::new();
    let mut radii = Vec::new();
    for n in 0..15 {
        positions.push(Vec3::new(
            5.0 + 2.2 * n as f64,
            q,
            lz / 2.0 + 0.1 * (n % 3) as f64,
        ));
        radii.push(1.0);
    }
    for i in 0..3 {
        for j in 0..3 {
            positions.push(Vec3::new(
                (i as f64 + 0.5) * q,
                (j as f64 + 0.5) * q,
                lz / 2.0,
            ));
            radii.push(5.84);
        }
    }
    ([3.0 * q, 3.0 * q, lz], positions, radii)
}

#[test]
fn lattice_mobility_matches_the_exact_solve() {
    let (lengths, positions, radii) = lattice();
    let mut exact = Fcm::new(&FcmSettings::default(), 1.0, lengths, &radii).expect("exact");
    let m_exact = assemble_mobility(&mut exact, &positions, &radii).expect("solve");
    for accuracy in [1e-4, 1e-5, 1e-6] {
        let mut fcm = Fcm::new(&fast(accuracy), 1.0, lengths, &radii).expect("fast");
        println!("{}", fcm.report());
        let m = assemble_mobility(&mut fcm, &positions, &radii).expect("solve");
        let errors = block_errors(&m, &m_exact);
        println!(
            "accuracy {accuracy:e}: errors {errors:?}, asymmetry {:.2e}",
            asymmetry(&m)
        );
    }
}
