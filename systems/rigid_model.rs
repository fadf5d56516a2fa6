//! Rigid beads in the `Bdf2` Jacobian model (MODEL.md section 4, "Initial Jacobian"):
//! for a backend whose particles carry the rigidity condition (FCM with stresslets), a
//! worm's model mobility is its beads' unbounded FCM grand mobility with the stresslets
//! eliminated, M = G_AA - G_AS G_SS^{-1} G_SA (A: forces and torques, S: the five
//! stresslet coordinates of each bead), which is the rigid-sphere mobility the backend
//! approaches in a large box. Between beads one link apart the stresslets slow the
//! relative motion well below the RPY value, which is what a model without them leaves
//! Broyden to learn.

use crate::Vec3;
use crate::systems::hydro::fcm_grand_pair::unbounded_grand_mobility;
use nalgebra::DMatrix;

/// Unknowns per particle in the unbounded grand mobility: F, tau and five S coordinates.
const GRAND_LEN: usize = 11;

/// The 6N x 6N rigid-bead mobility of beads of `radius` at `positions`, generalized
/// vectors ordered [F_0..F_{N-1}, T_0..T_{N-1}]; None if -G_SS is not positive definite.
pub fn rigid_bead_mobility(
    positions: &[Vec3],
    radius: f64,
    viscosity: f64,
) -> Option<DMatrix<f64>> {
    let n = positions.len();
    let grand = unbounded_grand_mobility(positions, &vec![radius; n], viscosity);
    // Force and torque rows of bead p go to 3p.. and 3(n + p).. of the model's order.
    let loads: Vec<usize> = (0..n)
        .flat_map(|p| (0..6).map(move |d| GRAND_LEN * p + d))
        .collect();
    let model_index = |k: usize| {
        let (p, d) = (k / 6, k % 6);
        if d < 3 {
            3 * p + d
        } else {
            3 * (n + p) + d - 3
        }
    };
    let stresslets: Vec<usize> = (0..n)
        .flat_map(|p| (6..GRAND_LEN).map(move |d| GRAND_LEN * p + d))
        .collect();
    let pick = |rows: &[usize], cols: &[usize]| {
        DMatrix::from_fn(rows.len(), cols.len(), |i, j| grand[(rows[i], cols[j])])
    };
    // E <- S is negative definite (a stresslet strains the fluid against itself), so
    // G_SS^{-1} = -(-G_SS)^{-1}.
    let opposed = -pick(&stresslets, &stresslets);
    let g_sa = pick(&stresslets, &loads);
    let reduced =
        pick(&loads, &loads) + pick(&loads, &stresslets) * opposed.cholesky()?.solve(&g_sa);
    let mut m = DMatrix::zeros(6 * n, 6 * n);
    for i in 0..6 * n {
        for j in 0..6 * n {
            m[(model_index(i), model_index(j))] = 0.5 * (reduced[(i, j)] + reduced[(j, i)]);
        }
    }
    Some(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An isolated bead keeps its FCM self mobility, 1/(6 pi eta a) and 1/(8 pi eta a^3),
    /// and two beads one link apart closing in along their line of centres are slowed by
    /// the stresslets below the stresslet-free FCM pair value (G_AA alone).
    #[test]
    fn rigid_beads_keep_the_self_terms_and_resist_closing_in() {
        let eta = 1.3;
        let one = rigid_bead_mobility(&[Vec3::zeros()], 1.0, eta).unwrap();
        let pi = std::f64::consts::PI;
        assert!((one[(0, 0)] * 6.0 * pi * eta - 1.0).abs() < 1e-10);
        assert!((one[(3, 3)] * 8.0 * pi * eta - 1.0).abs() < 1e-10);

        let pair = [Vec3::zeros(), Vec3::new(2.2, 0.0, 0.0)];
        let rigid = rigid_bead_mobility(&pair, 1.0, eta).unwrap();
        // V_0x - V_1x for F_0x = +1, F_1x = -1 (force x of bead p is index 3p).
        let closing = (rigid[(0, 0)] - rigid[(0, 3)]) - (rigid[(3, 0)] - rigid[(3, 3)]);
        let grand = unbounded_grand_mobility(&pair, &[1.0, 1.0], eta);
        let free = (grand[(0, 0)] - grand[(0, 11)]) - (grand[(11, 0)] - grand[(11, 11)]);
        assert!(closing > 0.0 && closing < 0.9 * free, "{closing} vs {free}");
        // The model stays symmetric positive definite.
        assert!(rigid.clone().cholesky().is_some());
    }
}
