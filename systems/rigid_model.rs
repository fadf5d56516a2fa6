//! Rigid beads in the `Bdf2` Jacobian model (MODEL.md section 4, "Initial Jacobian"):
//! for a backend whose particles carry the rigidity condition (FCM with stresslets), a
//! worm's model mobility is its beads' unbounded FCM grand mobility with the stresslets
//! eliminated, M = G_AA - G_AS G_SS^{-1} G_SA (A: forces and torques, S: the five
//! stresslet coordinates of each bead), which is the rigid-sphere mobility the backend
//! approaches in a large box. Between beads one link apart the stresslets slow the
//! relative motion well below the RPY value, which is what a model without them leaves
//! Broyden to learn. When the step carries the stresslets as unknowns
//! (`FcmSettings::stresslets_in_step`) the model keeps them too, with the same blocks
//! (`split_grand`) instead of their elimination.

use crate::Vec3;
use crate::systems::hydro::fcm_grand_pair::unbounded_grand_mobility;
use nalgebra::DMatrix;

/// Unknowns per particle in the unbounded grand mobility: F, tau and five S coordinates.
const GRAND_LEN: usize = 11;

/// Stresslet coordinates per bead in the grand blocks.
pub const STRESSLET_COORDINATES: usize = GRAND_LEN - 6;

/// The blocks of a worm's unbounded FCM grand mobility that involve the stresslets, in
/// the model's order: loads A = [F_0..F_{N-1}, T_0..T_{N-1}] and stresslet coordinates
/// S = [S_0..S_{N-1}] (five each) to [V.., Omega..] and the strain-rate coordinates
/// [E_0..E_{N-1}] (G_AA is returned beside them by `split_grand`).
pub struct StressletCoupling {
    /// G_AS, 6N x 5N.
    pub loads_from_stresslets: DMatrix<f64>,
    /// G_SA, 5N x 6N.
    pub strains_from_loads: DMatrix<f64>,
    /// G_SS, 5N x 5N, negative definite (a stresslet strains the fluid against itself).
    pub strains_from_stresslets: DMatrix<f64>,
}

/// G_AA and the stresslet blocks of an 11N x 11N grand mobility of N beads ordered
/// particle by particle.
pub fn split_grand(grand: &DMatrix<f64>) -> (DMatrix<f64>, StressletCoupling) {
    let n = grand.nrows() / GRAND_LEN;
    // Force and torque rows of bead p go to 3p.. and 3(n + p).. of the model's order.
    let loads: Vec<usize> = (0..6 * n)
        .map(|k| {
            let (p, d) = if k < 3 * n {
                (k / 3, k % 3)
            } else {
                ((k - 3 * n) / 3, 3 + k % 3)
            };
            GRAND_LEN * p + d
        })
        .collect();
    let stresslets: Vec<usize> = (0..n)
        .flat_map(|p| (6..GRAND_LEN).map(move |d| GRAND_LEN * p + d))
        .collect();
    let pick = |rows: &[usize], cols: &[usize]| {
        DMatrix::from_fn(rows.len(), cols.len(), |i, j| grand[(rows[i], cols[j])])
    };
    let coupling = StressletCoupling {
        loads_from_stresslets: pick(&loads, &stresslets),
        strains_from_loads: pick(&stresslets, &loads),
        strains_from_stresslets: pick(&stresslets, &stresslets),
    };
    (pick(&loads, &loads), coupling)
}

/// The 6N x 6N rigid-bead mobility of beads of `radius` at `positions`, generalized
/// vectors ordered [F_0..F_{N-1}, T_0..T_{N-1}]; None if -G_SS is not positive definite.
pub fn rigid_bead_mobility(
    positions: &[Vec3],
    radius: f64,
    viscosity: f64,
) -> Option<DMatrix<f64>> {
    let n = positions.len();
    let (loads, coupling) = split_grand(&unbounded_grand_mobility(
        positions,
        &vec![radius; n],
        viscosity,
    ));
    // G_SS^{-1} = -(-G_SS)^{-1}.
    let opposed = -&coupling.strains_from_stresslets;
    let reduced = loads
        + &coupling.loads_from_stresslets * opposed.cholesky()?.solve(&coupling.strains_from_loads);
    Some((&reduced + reduced.transpose()) * 0.5)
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
