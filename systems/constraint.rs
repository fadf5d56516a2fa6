//! The `Constraint` stage's physics (MODEL.md section 2, "Inextensibility"): the link
//! constraints g_j = Y_{j+1} - Y_j - (dL/2)(t_j + t_{j+1}), the forces and torques their
//! multipliers exert, F^C_n = lambda_{n-1} - lambda_n and
//! tau^C_n = -(dL/2) t_n x (lambda_{n-1} + lambda_n) (with lambda_{-1} = lambda_{N-1} = 0),
//! and the linearisation dg/dlambda under isotropic self-drag that starts Broyden's method.

use crate::Vec3;
use crate::arrays::WormLayout;
use nalgebra::{DMatrix, Matrix3};

/// Add F^C and tau^C of `multipliers` to `forces` and `torques`, with the tangents
/// `tangents` (t^n for the explicit schemes, the iterate's for the implicit one).
pub fn add_constraint_loads(
    worms: &[WormLayout],
    tangents: &[Vec3],
    multipliers: &[Vec3],
    forces: &mut [Vec3],
    torques: &mut [Vec3],
) {
    for worm in worms {
        let half = 0.5 * worm.link_length;
        for (j, l) in multipliers[worm.links.clone()].iter().enumerate() {
            let (n, next) = (worm.beads.start + j, worm.beads.start + j + 1);
            // Link j pulls bead j by -lambda_j and bead j+1 by +lambda_j.
            forces[n] -= l;
            forces[next] += l;
            torques[n] -= half * tangents[n].cross(l);
            torques[next] -= half * tangents[next].cross(l);
        }
    }
}

/// g_j of the configuration (`positions`, `tangents`) for every worm, into `residuals`.
pub fn link_residuals(
    worms: &[WormLayout],
    positions: &[Vec3],
    tangents: &[Vec3],
    residuals: &mut [Vec3],
) {
    for worm in worms {
        for (j, link) in worm.links.clone().enumerate() {
            let n = worm.beads.start + j;
            residuals[link] = positions[n + 1]
                - positions[n]
                - 0.5 * worm.link_length * (tangents[n] + tangents[n + 1]);
        }
    }
}

/// dg/dlambda of one worm under isotropic self-drag, linearised about tangents t^n:
/// with V_n = mu_t F_n and Omega_n = mu_r tau_n advanced by `dt_weight` = c dt,
///   dg_j/dlambda_j     = c dt [2 mu_t I + (dL/2)^2 mu_r (P_j + P_{j+1})]
///   dg_j/dlambda_{j+1} = c dt [-mu_t I + (dL/2)^2 mu_r P_{j+1}]   (and its mirror),
/// where P_n = I - t_n t_n^T. The matrix is symmetric positive definite.
pub fn local_drag_jacobian(
    worm: &WormLayout,
    tangents: &[Vec3],
    translational_mobility: f64,
    rotational_mobility: f64,
    dt_weight: f64,
) -> DMatrix<f64> {
    let links = worm.links.len();
    let mut jacobian = DMatrix::zeros(3 * links, 3 * links);
    let identity = Matrix3::identity();
    let projector = |n: usize| identity - tangents[n] * tangents[n].transpose();
    let rotational = 0.25 * worm.link_length * worm.link_length * rotational_mobility;
    for j in 0..links {
        let (p_j, p_next) = (
            projector(worm.beads.start + j),
            projector(worm.beads.start + j + 1),
        );
        let diagonal =
            dt_weight * (2.0 * translational_mobility * identity + rotational * (p_j + p_next));
        jacobian
            .fixed_view_mut::<3, 3>(3 * j, 3 * j)
            .copy_from(&diagonal);
        if j + 1 < links {
            let off = dt_weight * (-translational_mobility * identity + rotational * p_next);
            jacobian
                .fixed_view_mut::<3, 3>(3 * j, 3 * (j + 1))
                .copy_from(&off);
            jacobian
                .fixed_view_mut::<3, 3>(3 * (j + 1), 3 * j)
                .copy_from(&off.transpose());
        }
    }
    jacobian
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Summed over a worm, constraint forces vanish and constraint torques about the
    /// origin equal sum_j g_j x lambda_j (MODEL.md: force- and torque-free).
    #[test]
    fn constraint_loads_are_force_free_and_torque_free_up_to_the_residual() {
        let n = 6;
        let mut arrays = crate::arrays::SolverArrays::single_worm(n, 2.2);
        for i in 0..n {
            let angle = 0.4 * i as f64;
            arrays.tangents[i] = Vec3::new(angle.cos(), angle.sin(), 0.1 * angle).normalize();
            arrays.positions[i] = Vec3::new(2.0 * i as f64, (i as f64).sin(), 0.3 * i as f64);
        }
        for (j, l) in arrays.multipliers.iter_mut().enumerate() {
            *l = Vec3::new(1.0 + j as f64, -0.5 * j as f64, 0.25);
        }
        let crate::arrays::SolverArrays {
            worms,
            tangents,
            multipliers,
            forces,
            torques,
            ..
        } = &mut arrays;
        add_constraint_loads(worms, tangents, multipliers, forces, torques);
        let total_force: Vec3 = arrays.forces.iter().sum();
        assert!(total_force.norm() < 1e-12);
        let torque_about_origin: Vec3 = (0..n)
            .map(|i| arrays.torques[i] + arrays.positions[i].cross(&arrays.forces[i]))
            .sum();
        let mut residuals = vec![Vec3::zeros(); n - 1];
        link_residuals(
            &arrays.worms,
            &arrays.positions,
            &arrays.tangents,
            &mut residuals,
        );
        let expected: Vec3 = residuals
            .iter()
            .zip(&arrays.multipliers)
            .map(|(g, l)| g.cross(l))
            .sum();
        assert!(
            (torque_about_origin - expected).norm() < 1e-10,
            "{torque_about_origin} vs {expected}"
        );
    }
}
