//! `Rpy`: the free-space Rotne-Prager-Yamakawa mobility with its rotational and
//! translation-rotation blocks (Rotne & Prager 1969; Wajnryb, Mizerski, Zuk & Szymczak
//! 2013 for the overlapping forms). Far apart (r >= a_i + a_j) the blocks are those of
//! the regularised Stokeslet and rotlet, valid for any radii; overlapping equal spheres
//! use the overlap forms, which keep the grand mobility positive definite. Pairs are
//! summed per particle in a fixed order, in parallel over particles, so the result does
//! not depend on the thread count.

use crate::Vec3;
use crate::mobility::{Loads, Mobility, MobilityError, Motion, check_loads};
use nalgebra::Matrix3;
use rayon::prelude::*;
use std::f64::consts::PI;

/// Free-space RPY in a fluid of viscosity `viscosity`.
#[derive(Debug, Clone)]
pub struct Rpy {
    viscosity: f64,
}

/// The 3x3 blocks coupling particle j's loads to particle i's motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairBlocks {
    /// V_i from F_j.
    pub translation: Matrix3<f64>,
    /// Omega_i from T_j.
    pub rotation: Matrix3<f64>,
    /// Omega_i from F_j (its transpose gives V_j from T_i).
    pub coupling: Matrix3<f64>,
}

/// The cross-product matrix [v]x, with [v]x w = v x w.
fn cross_matrix(v: Vec3) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

impl Rpy {
    /// An RPY backend for fluid viscosity eta.
    pub fn new(viscosity: f64) -> Self {
        Self { viscosity }
    }

    /// The pair blocks for particles of radii `ai`, `aj` at separation `r_ij = Y_i - Y_j`
    /// (i != j), or `None` for overlapping unequal spheres (no form implemented).
    pub fn pair(&self, r_ij: Vec3, ai: f64, aj: f64) -> Option<PairBlocks> {
        let eta = self.viscosity;
        let r = r_ij.norm();
        let rhat = r_ij / r;
        let rr = rhat * rhat.transpose();
        let identity = Matrix3::identity();
        if r >= ai + aj {
            let sum_sq = ai * ai + aj * aj;
            let translation = ((1.0 + sum_sq / (3.0 * r * r)) * identity
                + (1.0 - sum_sq / (r * r)) * rr)
                / (8.0 * PI * eta * r);
            let rotation = -(identity - 3.0 * rr) / (16.0 * PI * eta * r.powi(3));
            // Omega_i = F_j x rhat / (8 pi eta r^2) = -[rhat]x F_j / (8 pi eta r^2).
            let coupling = -cross_matrix(rhat) / (8.0 * PI * eta * r * r);
            return Some(PairBlocks {
                translation,
                rotation,
                coupling,
            });
        }
        if (ai - aj).abs() > 1e-12 * ai.max(aj) {
            return None;
        }
        let a = ai;
        let x = r / a;
        let translation =
            ((1.0 - 9.0 * x / 32.0) * identity + (3.0 * x / 32.0) * rr) / (6.0 * PI * eta * a);
        let rotation = ((1.0 - 27.0 * x / 32.0 + 5.0 * x.powi(3) / 64.0) * identity
            + (9.0 * x / 32.0 - 3.0 * x.powi(3) / 64.0) * rr)
            / (8.0 * PI * eta * a.powi(3));
        let coupling = -(x - 3.0 * x * x / 8.0) * cross_matrix(rhat) / (16.0 * PI * eta * a * a);
        Some(PairBlocks {
            translation,
            rotation,
            coupling,
        })
    }
}

impl Mobility for Rpy {
    fn name(&self) -> &'static str {
        "Rpy"
    }

    fn apply(&mut self, loads: &Loads<'_>, motion: &mut Motion) -> Result<(), MobilityError> {
        check_loads(loads)?;
        let n = loads.len();
        motion.reset(n);
        let eta = self.viscosity;
        let rows: Vec<Result<(Vec3, Vec3), MobilityError>> = (0..n)
            .into_par_iter()
            .map(|i| {
                let ai = loads.radii[i];
                let mut v = loads.forces[i] / (6.0 * PI * eta * ai);
                let mut w = loads.torques[i] / (8.0 * PI * eta * ai.powi(3));
                for j in (0..n).filter(|&j| j != i) {
                    let r_ij = loads.positions[i] - loads.positions[j];
                    let blocks = self.pair(r_ij, ai, loads.radii[j]).ok_or(
                        MobilityError::UnsupportedOverlap {
                            backend: "Rpy",
                            first: i.min(j),
                            second: i.max(j),
                            separation: r_ij.norm(),
                            contact: ai + loads.radii[j],
                        },
                    )?;
                    // V_i gets M_tt F_j + M_tr T_j, where M_tr(i, j) = M_rt(j, i)^T and
                    // M_rt(j, i) is the coupling at r_ji = -r_ij, i.e. -coupling.
                    v += blocks.translation * loads.forces[j]
                        - blocks.coupling.transpose() * loads.torques[j];
                    w += blocks.rotation * loads.torques[j] + blocks.coupling * loads.forces[j];
                }
                Ok((v, w))
            })
            .collect();
        for (i, row) in rows.into_iter().enumerate() {
            let (v, w) = row?;
            motion.velocities[i] = v;
            motion.angular_velocities[i] = w;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The overlap forms meet the far forms at contact r = 2a.
    #[test]
    fn overlap_forms_are_continuous_at_contact() {
        let rpy = Rpy::new(1.3);
        let a = 0.7;
        let direction = Vec3::new(0.3, -0.5, 0.8).normalize();
        let inside = rpy.pair(direction * (2.0 * a - 1e-9), a, a).unwrap();
        let outside = rpy.pair(direction * (2.0 * a + 1e-9), a, a).unwrap();
        for (p, q) in [
            (inside.translation, outside.translation),
            (inside.rotation, outside.rotation),
            (inside.coupling, outside.coupling),
        ] {
            assert!((p - q).norm() < 1e-7 * q.norm(), "{p} vs {q}");
        }
    }

    /// Far field: the coupling is the Stokeslet's vorticity, Omega = F x r / (8 pi eta r^3).
    #[test]
    fn coupling_is_half_the_stokeslet_vorticity() {
        let eta = 2.0;
        let rpy = Rpy::new(eta);
        let r_ij = Vec3::new(3.0, 4.0, 1.0);
        let force = Vec3::new(-1.0, 0.5, 2.0);
        let blocks = rpy.pair(r_ij, 1.0, 1.0).unwrap();
        let expected = force.cross(&r_ij) / (8.0 * PI * eta * r_ij.norm().powi(3));
        assert!((blocks.coupling * force - expected).norm() < 1e-15);
    }
}
