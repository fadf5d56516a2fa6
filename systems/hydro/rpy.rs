//! `Rpy`: the free-space Rotne-Prager-Yamakawa mobility with its rotational and
//! translation-rotation blocks (Rotne & Prager 1969; Wajnryb, Mizerski, Zuk & Szymczak
//! 2013 for the overlapping forms). Far apart (r >= a_i + a_j) the blocks are those of
//! the regularised Stokeslet and rotlet, valid for any radii; overlapping equal spheres
//! use the overlap forms, which keep the grand mobility positive definite. Pairs are
//! summed per particle in a fixed order, in parallel over particles, so the result does
//! not depend on the thread count. With a periodic box each pair interacts through its
//! nearest image only (no lattice sums): not periodic hydrodynamics, but it makes the
//! obstacles of a pillar lattice act on a worm wherever it has swum to. The nearest image
//! jumps where a pair's separation along an axis crosses half the box edge, and so would
//! the mobility; within [`IMAGE_BLEND`] of the box edge of that crossing the pair
//! interacts through both images instead, weighted by a smooth step that gives each half
//! at the crossing (docs/MODEL.md section 3, "RPY in a periodic box"). The velocities are
//! then smooth functions of the positions, as an implicit step needs: with the jump, a
//! step whose root lay at it had none, and Broyden's method stalled with the residual
//! at the jump's size (figure 6 at W = 11, q/L = 0.47, t = 2.28 T).

use crate::Vec3;
use crate::geometry::separation;
use crate::mobility::{Loads, Mobility, MobilityError, Motion, check_loads};
use nalgebra::{DMatrix, Matrix3};
use rayon::prelude::*;
use std::f64::consts::PI;

/// Free-space RPY in a fluid of viscosity `viscosity`.
#[derive(Debug, Clone)]
pub struct Rpy {
    viscosity: f64,
    periodic_box: Option<[f64; 3]>,
}

/// The scalar coefficients of the pair blocks for particles i, j at separation r_ij:
///   M_tt = tt_identity I + tt_rr r r^T,  M_rr = rr_identity I + rr_rr r r^T,
///   M_rt w = coupling (w x r)   (r the unit vector from j to i).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairCoefficients {
    /// Isotropic part of translation from force.
    pub tt_identity: f64,
    /// Radial part of translation from force.
    pub tt_rr: f64,
    /// Isotropic part of rotation from torque.
    pub rr_identity: f64,
    /// Radial part of rotation from torque.
    pub rr_rr: f64,
    /// Rotation of i from force on j: Omega_i = coupling F_j x rhat.
    pub coupling: f64,
    /// Translation of i from torque on j: V_i = coupling_from_torque T_j x rhat, the
    /// coupling of j's rotation to i's force (symmetry of the grand mobility); the same
    /// as `coupling` but for overlapping unequal spheres.
    pub coupling_from_torque: f64,
}

impl PairCoefficients {
    /// V_i and Omega_i from the loads (F_j, T_j) for unit separation `rhat`.
    #[inline]
    pub fn apply(&self, rhat: Vec3, force: Vec3, torque: Vec3) -> (Vec3, Vec3) {
        let velocity = self.tt_identity * force
            + self.tt_rr * rhat.dot(&force) * rhat
            + self.coupling_from_torque * torque.cross(&rhat);
        let angular = self.rr_identity * torque
            + self.rr_rr * rhat.dot(&torque) * rhat
            + self.coupling * force.cross(&rhat);
        (velocity, angular)
    }
}

/// The 3x3 blocks coupling particle j's loads to particle i's motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairBlocks {
    /// V_i from F_j.
    pub translation: Matrix3<f64>,
    /// Omega_i from T_j.
    pub rotation: Matrix3<f64>,
    /// Omega_i from F_j.
    pub coupling: Matrix3<f64>,
    /// V_i from T_j (the transpose of Omega_j from F_i: the same matrix but for
    /// overlapping unequal spheres).
    pub coupling_from_torque: Matrix3<f64>,
}

impl PairBlocks {
    /// Write the blocks into a mobility matrix: particle i's velocity and angular
    /// velocity rows start at `rows[0]` and `rows[1]`, particle j's force and torque
    /// columns at `cols[0]` and `cols[1]`.
    pub fn place(&self, m: &mut DMatrix<f64>, rows: [usize; 2], cols: [usize; 2]) {
        m.fixed_view_mut::<3, 3>(rows[0], cols[0])
            .copy_from(&self.translation);
        m.fixed_view_mut::<3, 3>(rows[1], cols[1])
            .copy_from(&self.rotation);
        m.fixed_view_mut::<3, 3>(rows[1], cols[0])
            .copy_from(&self.coupling);
        m.fixed_view_mut::<3, 3>(rows[0], cols[1])
            .copy_from(&self.coupling_from_torque);
    }
}

/// The rotation of a sphere of radius `ai` from a force on one of radius `aj` that
/// overlaps it at distance `r` (Zuk et al. 2014): the coefficient of F_j x rhat.
fn overlap_coupling(eta: f64, r: f64, ai: f64, aj: f64) -> f64 {
    (ai - aj + r).powi(2) * (aj * aj + 2.0 * aj * (ai + r) - 3.0 * (ai - r).powi(2))
        / (8.0 * r * r)
        / (16.0 * PI * eta * ai.powi(3) * aj)
}

/// The cross-product matrix [v]x, with [v]x w = v x w.
fn cross_matrix(v: Vec3) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Below this many particles the pair sums run on one thread (rayon's overhead wins).
const PARALLEL_THRESHOLD: usize = 256;

/// Half-width of the band around half the box edge where a pair interacts through both
/// of its images, as a fraction of the edge.
pub const IMAGE_BLEND: f64 = 1.0 / 16.0;

/// The weight of the farther image along one axis for a nearest-image separation
/// component `d` on an edge `edge`: 0 up to (1/2 - IMAGE_BLEND) edge, rising as
/// S(u) = u^3 (10 - 15 u + 6 u^2) (continuous to the second derivative) to 1/2 at half
/// the edge, u = (|d| / edge - 1/2 + IMAGE_BLEND) / (2 IMAGE_BLEND).
fn farther_image_weight(d: f64, edge: f64) -> f64 {
    let u = ((d.abs() / edge - 0.5 + IMAGE_BLEND) / (2.0 * IMAGE_BLEND)).clamp(0.0, 0.5);
    u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
}

/// The images through which a pair at nearest-image separation `d` interacts in a box
/// of edges `edges`, with their weights (summing to 1), the first `count` of the array:
/// the nearest alone away from the half-edge bands, both images along each axis within
/// one.
fn weighted_images(d: Vec3, edges: [f64; 3]) -> ([(Vec3, f64); 8], usize) {
    let mut images = [(d, 1.0); 8];
    let mut count = 1;
    for axis in 0..3 {
        let far = farther_image_weight(d[axis], edges[axis]);
        if far == 0.0 {
            continue;
        }
        let shift = -edges[axis] * d[axis].signum();
        for k in 0..count {
            let (image, weight) = images[k];
            let mut farther = image;
            farther[axis] += shift;
            images[k] = (image, weight * (1.0 - far));
            images[count + k] = (farther, weight * far);
        }
        count *= 2;
    }
    (images, count)
}

impl Rpy {
    /// An RPY backend for fluid viscosity eta.
    pub fn new(viscosity: f64) -> Self {
        Self {
            viscosity,
            periodic_box: None,
        }
    }

    /// Pairs interact through their nearest periodic image in a box of these edges.
    pub fn with_nearest_image(mut self, periodic_box: Option<[f64; 3]>) -> Self {
        self.periodic_box = periodic_box;
        self
    }

    /// The pair coefficients for radii `ai`, `aj` at distance `r` (i != j), or `None`
    /// when one sphere's centre region holds the other whole (r <= |ai - aj|, no form
    /// implemented). Overlapping spheres, |ai - aj| < r < ai + aj, use the overlap forms
    /// of Zuk, Wajnryb, Mizerski & Szymczak (2014, J. Fluid Mech. 741 R5), which meet
    /// the far forms at contact and reduce to Rotne & Prager's for equal radii.
    pub fn coefficients(&self, r: f64, ai: f64, aj: f64) -> Option<PairCoefficients> {
        let eta = self.viscosity;
        if r >= ai + aj {
            let sum_sq = ai * ai + aj * aj;
            let stokeslet = 1.0 / (8.0 * PI * eta * r);
            let rotlet_dipole = 1.0 / (16.0 * PI * eta * r.powi(3));
            return Some(PairCoefficients {
                tt_identity: stokeslet * (1.0 + sum_sq / (3.0 * r * r)),
                tt_rr: stokeslet * (1.0 - sum_sq / (r * r)),
                rr_identity: -rotlet_dipole,
                rr_rr: 3.0 * rotlet_dipole,
                coupling: 1.0 / (8.0 * PI * eta * r * r),
                coupling_from_torque: 1.0 / (8.0 * PI * eta * r * r),
            });
        }
        if (ai - aj).abs() > 1e-12 * ai.max(aj) {
            return Self::unequal_overlap(eta, r, ai, aj);
        }
        let a = ai;
        let x = r / a;
        let translation = 1.0 / (6.0 * PI * eta * a);
        let rotation = 1.0 / (8.0 * PI * eta * a.powi(3));
        Some(PairCoefficients {
            tt_identity: translation * (1.0 - 9.0 * x / 32.0),
            tt_rr: translation * (3.0 * x / 32.0),
            rr_identity: rotation * (1.0 - 27.0 * x / 32.0 + 5.0 * x.powi(3) / 64.0),
            rr_rr: rotation * (9.0 * x / 32.0 - 3.0 * x.powi(3) / 64.0),
            coupling: (x - 3.0 * x * x / 8.0) / (16.0 * PI * eta * a * a),
            coupling_from_torque: (x - 3.0 * x * x / 8.0) / (16.0 * PI * eta * a * a),
        })
    }

    /// The overlap forms for unequal radii (Zuk et al. 2014, eqs. 2.6-2.8), with
    /// s = ai + aj, d = ai - aj: Omega_i from F_j is the coupling of i's rotation to j's
    /// force, so it is not symmetric in the radii.
    fn unequal_overlap(eta: f64, r: f64, ai: f64, aj: f64) -> Option<PairCoefficients> {
        let d = ai - aj;
        if r <= d.abs() {
            return None;
        }
        let (r2, r3, d2) = (r * r, r * r * r, d * d);
        let translation = 1.0 / (6.0 * PI * eta * ai * aj);
        let rotation = 1.0 / (8.0 * PI * eta * ai.powi(3) * aj.powi(3));
        let squares = ai * ai + aj * aj;
        let inner = ai * ai + 4.0 * ai * aj + aj * aj;
        Some(PairCoefficients {
            tt_identity: translation * (16.0 * r3 * (ai + aj) - (d2 + 3.0 * r2).powi(2))
                / (32.0 * r3),
            tt_rr: translation * 3.0 * (d2 - r2).powi(2) / (32.0 * r3),
            rr_identity: rotation
                * (5.0 * r3 * r3 - 27.0 * r2 * r2 * squares
                    + 32.0 * r3 * (ai.powi(3) + aj.powi(3))
                    - 9.0 * r2 * (ai * ai - aj * aj).powi(2)
                    - d2 * d2 * inner)
                / (64.0 * r3),
            rr_rr: rotation * 3.0 * (d2 - r2).powi(2) * (inner - r2) / (64.0 * r3),
            coupling: overlap_coupling(eta, r, ai, aj),
            coupling_from_torque: overlap_coupling(eta, r, aj, ai),
        })
    }

    /// The pair blocks as matrices (for assembling and checking the grand mobility).
    pub fn pair(&self, r_ij: Vec3, ai: f64, aj: f64) -> Option<PairBlocks> {
        let r = r_ij.norm();
        let rhat = r_ij / r;
        let c = self.coefficients(r, ai, aj)?;
        let rr = rhat * rhat.transpose();
        let identity = Matrix3::identity();
        Some(PairBlocks {
            translation: c.tt_identity * identity + c.tt_rr * rr,
            rotation: c.rr_identity * identity + c.rr_rr * rr,
            // F x rhat = -[rhat]x F.
            coupling: -c.coupling * cross_matrix(rhat),
            coupling_from_torque: -c.coupling_from_torque * cross_matrix(rhat),
        })
    }

    /// Motion of particle i from every particle's loads, summed over j in order.
    fn row(&self, loads: &Loads<'_>, i: usize) -> Result<(Vec3, Vec3), MobilityError> {
        let eta = self.viscosity;
        let ai = loads.radii[i];
        let mut v = loads.forces[i] / (6.0 * PI * eta * ai);
        let mut w = loads.torques[i] / (8.0 * PI * eta * ai.powi(3));
        for j in (0..loads.len()).filter(|&j| j != i) {
            let nearest = separation(loads.positions[i], loads.positions[j], self.periodic_box);
            let (images, count) = match self.periodic_box {
                Some(edges) => weighted_images(nearest, edges),
                None => ([(nearest, 1.0); 8], 1),
            };
            for &(r_ij, weight) in &images[..count] {
                let r = r_ij.norm();
                let c = self.coefficients(r, ai, loads.radii[j]).ok_or(
                    MobilityError::UnsupportedOverlap {
                        backend: "Rpy",
                        first: i.min(j),
                        second: i.max(j),
                        separation: r,
                        contact: ai + loads.radii[j],
                    },
                )?;
                let (dv, dw) = c.apply(r_ij / r, loads.forces[j], loads.torques[j]);
                v += weight * dv;
                w += weight * dw;
            }
        }
        Ok((v, w))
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
        let this = &*self;
        let write = |(i, (v, w)): (usize, (&mut Vec3, &mut Vec3))| {
            let (vi, wi) = this.row(loads, i)?;
            *v = vi;
            *w = wi;
            Ok::<(), MobilityError>(())
        };
        let rows = motion
            .velocities
            .iter_mut()
            .zip(motion.angular_velocities.iter_mut());
        if n < PARALLEL_THRESHOLD {
            rows.enumerate().try_for_each(write)
        } else {
            let rows = motion
                .velocities
                .par_iter_mut()
                .zip(motion.angular_velocities.par_iter_mut());
            rows.enumerate().try_for_each(write)
        }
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

    /// Unequal overlapping spheres: the forms meet the far forms at contact, tend to the
    /// equal-radii forms as the radii meet, and the grand mobility of a bead pressed into
    /// a pillar-sized sphere is symmetric and positive definite.
    #[test]
    fn unequal_overlap_forms_meet_the_far_forms_and_the_equal_ones() {
        let rpy = Rpy::new(0.7);
        let (a, big) = (1.0, 5.841);
        let contact = a + big;
        for (ai, aj) in [(a, big), (big, a)] {
            let inside = rpy.coefficients(contact - 1e-9, ai, aj).unwrap();
            let outside = rpy.coefficients(contact + 1e-9, ai, aj).unwrap();
            for (p, q) in [
                (inside.tt_identity, outside.tt_identity),
                (inside.tt_rr, outside.tt_rr),
                (inside.rr_identity, outside.rr_identity),
                (inside.rr_rr, outside.rr_rr),
                (inside.coupling, outside.coupling),
                (inside.coupling_from_torque, outside.coupling_from_torque),
            ] {
                assert!((p - q).abs() < 1e-7 * q.abs(), "{ai}, {aj}: {p} vs {q}");
            }
        }
        let r = 1.3;
        let equal = rpy.coefficients(r, 1.0, 1.0).unwrap();
        let near = Rpy::unequal_overlap(0.7, r, 1.0, 1.0 + 1e-7).unwrap();
        for (p, q) in [
            (near.tt_identity, equal.tt_identity),
            (near.tt_rr, equal.tt_rr),
            (near.rr_identity, equal.rr_identity),
            (near.rr_rr, equal.rr_rr),
            (near.coupling, equal.coupling),
        ] {
            assert!((p - q).abs() < 1e-6 * q.abs().max(1e-3), "{p} vs {q}");
        }
        assert!(
            rpy.coefficients(4.0, a, big).is_none(),
            "a bead inside the pillar"
        );
        for overlap in [0.01, 0.3, 0.9] {
            let positions = [
                Vec3::zeros(),
                Vec3::new(contact - overlap, 0.2, 0.0).normalize() * (contact - overlap),
                Vec3::new(-8.0, 2.5, 0.5),
            ];
            let matrix =
                crate::validate::assemble_mobility(&mut Rpy::new(0.7), &positions, &[big, a, a])
                    .unwrap();
            let asymmetry = (&matrix - matrix.transpose()).norm() / matrix.norm();
            assert!(
                asymmetry < 1e-14,
                "overlap {overlap}: asymmetry {asymmetry}"
            );
            let smallest = matrix.symmetric_eigenvalues().min();
            assert!(
                smallest > 0.0,
                "overlap {overlap}: smallest eigenvalue {smallest}"
            );
        }
    }

    /// The grand mobility assembled column by column from `apply` is symmetric and
    /// positive definite, overlapping pairs included.
    #[test]
    fn grand_mobility_is_symmetric_positive_definite() {
        let positions: Vec<Vec3> = (0..8)
            .map(|i| {
                let t = i as f64;
                Vec3::new(1.7 * t, (1.3 * t).sin() * 1.5, 0.4 * (0.7 * t).cos())
            })
            .collect();
        let radii = vec![1.0; positions.len()];
        let matrix =
            crate::validate::assemble_mobility(&mut Rpy::new(0.9), &positions, &radii).unwrap();
        let asymmetry = (&matrix - matrix.transpose()).norm() / matrix.norm();
        assert!(asymmetry < 1e-14, "asymmetry {asymmetry}");
        let smallest = matrix.symmetric_eigenvalues().min();
        assert!(smallest > 0.0, "smallest eigenvalue {smallest}");
    }

    /// In a periodic box the motion is continuous where the nearest image changes
    /// (a pair's separation crossing half the edge), smooth within the blend band, and
    /// the nearest image's alone outside it; the pair stays symmetric (M_ij = M_ji^T).
    #[test]
    fn images_blend_smoothly_across_half_the_box() {
        let edges = [20.0, 24.0, 30.0];
        let rpy = Rpy::new(1.0).with_nearest_image(Some(edges));
        let force = Vec3::new(0.3, -1.0, 0.5);
        let velocity = |x: f64| {
            let positions = [Vec3::new(1.0, 2.0, 3.0), Vec3::new(1.0 + x, 2.5, 3.2)];
            let loads = Loads {
                positions: &positions,
                radii: &[1.0, 2.0],
                forces: &[Vec3::zeros(), force],
                torques: &[Vec3::zeros(); 2],
            };
            let mut motion = Motion::default();
            Rpy::apply(&mut rpy.clone(), &loads, &mut motion).unwrap();
            motion.velocities[0]
        };
        let (below, above) = (velocity(10.0 - 1e-9), velocity(10.0 + 1e-9));
        assert!(
            (below - above).norm() < 1e-9 * below.norm(),
            "{below} vs {above}"
        );
        // Outside the band: the nearest image only, as free-space RPY gives it.
        let near = velocity(10.0 - 20.0 * IMAGE_BLEND - 1e-6);
        let r = Vec3::new(-(10.0 - 20.0 * IMAGE_BLEND - 1e-6), -0.5, -0.2);
        let c = Rpy::new(1.0).coefficients(r.norm(), 1.0, 2.0).unwrap();
        let (expected, _) = c.apply(r / r.norm(), force, Vec3::zeros());
        assert!((near - expected).norm() < 1e-15);
        // Smooth: second differences across the crossing are of the order of h^2.
        let h = 1e-3;
        let curvature = (velocity(10.0 + h) - 2.0 * velocity(10.0) + velocity(10.0 - h)).norm();
        assert!(
            curvature < 1e-5 * below.norm(),
            "second difference {curvature:e}"
        );
        let positions = [Vec3::new(0.0, 0.0, 0.0), Vec3::new(9.9, 11.8, 14.5)];
        let matrix = crate::validate::assemble_mobility(
            &mut Rpy::new(1.0).with_nearest_image(Some(edges)),
            &positions,
            &[1.0, 1.0],
        )
        .unwrap();
        let asymmetry = (&matrix - matrix.transpose()).norm() / matrix.norm();
        assert!(asymmetry < 1e-14, "asymmetry {asymmetry}");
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
