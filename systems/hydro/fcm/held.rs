//! Held particles inside each Stokes solve (MODEL.md section 3, "Pillars held fixed").
//! When every held particle (the pillars) is spread in Fourier space, one Stokes solve
//! holds them itself: the kz-planes they touch are projected and read first, their
//! velocity and angular velocity from every other source (with the fast split's
//! near-field corrections) is cancelled by the loads (F_h, T_h) = -G_hh^{-1} (V_h, Omega_h),
//! and those loads are spread onto the same planes before the planes are transformed
//! back. G_hh is the held particles' block of one Stokes solve (forces and torques to
//! velocities and angular velocities), built once from 6H unit solves and inverted. A
//! held solve therefore costs one pass of transforms plus a second pass over a few
//! planes, and leaves the held particles still to round-off. With stresslets every
//! conjugate-gradient solve is held the same way, so the iteration runs on the Schur
//! complement G_SS - G_Sh G_hh^{-1} G_hS, symmetric positive definite like G itself.
//! When the caller gives the stresslets of the moving particles (`Mobility::give_inner_unknowns`,
//! the implicit step), the held particles are made rigid in the same pass: their
//! stresslets join the held loads and their Xi-weighted strain rates the held motion,
//! (F_h, T_h, S_h) = -G_hh^{-1} (V_h, Omega_h, W_h) with the 11H x 11H block of unit
//! forces, torques and stresslets, built once from 11H unit solves.

use super::grid::AxisOrder;
use super::held_lattice::{CirculantInverse, Lattice};
use super::spread::{Moments, Source};
use super::stresslet::{self, PER_PARTICLE};
use crate::Vec3;
use nalgebra::{DMatrix, DVector};

/// G_hh^{-1}: dense, or block circulant when the held particles fill a lattice.
#[derive(Debug, Clone)]
enum HeldInverse {
    Dense(DMatrix<f64>),
    Lattice(CirculantInverse),
}

/// Index of held particle `h`'s unknown `c` (F or V: 0..3, T or Omega: 3..6, S or W:
/// 6..11) among those of `count` held particles, ordered [F.., T.., S..].
pub(super) fn slot(h: usize, c: usize, count: usize) -> usize {
    match c {
        0..3 => 3 * h + c,
        3..6 => 3 * (count + h) + c - 3,
        _ => 6 * count + PER_PARTICLE * h + c - 6,
    }
}

/// The held particles of a backend and the state of holding them.
#[derive(Debug, Clone)]
pub(super) struct HeldBlock {
    /// Radii of the held particles: the last `radii.len()` of every held solve's loads.
    pub radii: Vec<f64>,
    /// The kz-planes (from 0) that any held particle's spectrum touches.
    pub planes: usize,
    /// Whether the solves of the current call are held.
    pub active: bool,
    /// Whether the last call of the backend was held (and succeeded).
    pub held_last: bool,
    /// Index of the first held particle in the current loads.
    pub first: usize,
    /// Fourier stencil index of each held particle in the current loads.
    pub fourier: Vec<usize>,
    /// Whether the current call also holds the stresslets (rigid held particles).
    pub rigid: bool,
    /// G_hh^{-1} of forces and torques, generalized vectors ordered
    /// [F_0..F_{H-1}, T_0..T_{H-1}], and the held positions it was built for.
    inverse: Option<(HeldInverse, Vec<Vec3>)>,
    /// G_hh^{-1} with the stresslets, ordered [F.., T.., S..] (5 coordinates each) from
    /// [V.., Omega.., W..], and the held positions it was built for.
    rigid_inverse: Option<(HeldInverse, Vec<Vec3>)>,
    /// The loads the last Stokes solve added to the held particles (physical axes).
    pub solve_forces: Vec<Vec3>,
    pub solve_torques: Vec<Vec3>,
    /// The stresslet coordinates the last Stokes solve gave the held particles (rigid).
    pub solve_stresslets: Vec<[f64; PER_PARTICLE]>,
    /// The same loads as sources in storage axes.
    pub sources: Vec<Source>,
    /// The loads the hold added over the last call of the backend.
    pub forces: Vec<Vec3>,
    pub torques: Vec<Vec3>,
    /// The forces and torques of the current sources (physical axes): what the fast
    /// split's corrections of the held rows read.
    pub all_forces: Vec<Vec3>,
    pub all_torques: Vec<Vec3>,
    /// Corrections of the held rows (the fast split with stresslets).
    pub row_moments: Vec<Moments>,
    /// Velocity and angular velocity of each held particle before its loads.
    pub velocities: Vec<Vec3>,
    pub angular_velocities: Vec<Vec3>,
    /// Xi-weighted strain-rate coordinates of each held particle before its loads
    /// (`stresslet::coordinates` of its gradient moment; rigid only).
    pub strains: Vec<[f64; PER_PARTICLE]>,
}

impl HeldBlock {
    /// Hold particles of `radii`, whose spectra touch the first `planes` kz-planes.
    pub fn new(radii: &[f64], planes: usize) -> Self {
        let count = radii.len();
        let zeros = vec![Vec3::zeros(); count];
        Self {
            radii: radii.to_vec(),
            planes,
            active: false,
            held_last: false,
            first: 0,
            fourier: Vec::with_capacity(count),
            rigid: false,
            inverse: None,
            rigid_inverse: None,
            solve_forces: zeros.clone(),
            solve_torques: zeros.clone(),
            solve_stresslets: vec![[0.0; PER_PARTICLE]; count],
            sources: vec![Source::default(); count],
            forces: zeros.clone(),
            torques: zeros.clone(),
            all_forces: Vec::new(),
            all_torques: Vec::new(),
            row_moments: vec![Moments::default(); count],
            velocities: zeros.clone(),
            angular_velocities: zeros,
            strains: vec![[0.0; PER_PARTICLE]; count],
        }
    }

    /// Unknowns per held particle in the current mode: F and T, and S when rigid.
    pub fn per_particle(&self) -> usize {
        if self.rigid { 6 + PER_PARTICLE } else { 6 }
    }

    /// Number of held particles.
    pub fn len(&self) -> usize {
        self.radii.len()
    }

    /// Whether loads of these radii and positions end with the held particles (more
    /// particles than the held ones, the last of them of the held radii).
    pub fn matches(&self, radii: &[f64]) -> bool {
        let count = self.len();
        radii.len() > count && radii[radii.len() - count..] == self.radii[..]
    }

    /// The current mode's inverse and the positions it was built for.
    fn mode_inverse(&self) -> Option<&(HeldInverse, Vec<Vec3>)> {
        if self.rigid {
            self.rigid_inverse.as_ref()
        } else {
            self.inverse.as_ref()
        }
    }

    /// Whether the current mode's inverse was built for the held particles at these
    /// positions.
    pub fn built_for(&self, held_positions: &[Vec3]) -> bool {
        self.mode_inverse()
            .is_some_and(|(_, positions)| positions == held_positions)
    }

    /// Invert the current mode's block G_hh, whose columns are the held motion of each
    /// unit load. Forces and torques alone: symmetrized first, false when it is not
    /// positive definite. Rigid: [[M, B], [-B^T, A]] with M and A positive definite (the
    /// W rows are minus the strain rates), so x^T G x > 0 and it is inverted by LU; false
    /// when singular.
    pub fn set_block(&mut self, block: DMatrix<f64>, held_positions: &[Vec3]) -> bool {
        let inverse = if self.rigid {
            block.lu().try_inverse()
        } else {
            let symmetric = (&block + block.transpose()) * 0.5;
            symmetric.cholesky().map(|c| c.inverse())
        };
        self.set_inverse(inverse.map(HeldInverse::Dense), held_positions)
    }

    /// As `set_block`, for held particles on `lattice`: `kernel[D]` is the block from
    /// held particle 0 to the one in its cell offset D (rows [V, Omega, W] of the
    /// receiver, columns [F, T, S] of particle 0, in `slot` order of one particle).
    pub fn set_lattice_block(
        &mut self,
        lattice: Lattice,
        kernel: &[DMatrix<f64>],
        held_positions: &[Vec3],
    ) -> bool {
        let inverse = CirculantInverse::new(lattice, kernel, !self.rigid);
        self.set_inverse(inverse.map(HeldInverse::Lattice), held_positions)
    }

    fn set_inverse(&mut self, inverse: Option<HeldInverse>, held_positions: &[Vec3]) -> bool {
        let built = inverse.map(|inverse| (inverse, held_positions.to_vec()));
        let ok = built.is_some();
        if self.rigid {
            self.rigid_inverse = built;
        } else {
            self.inverse = built;
        }
        ok
    }

    /// The loads that cancel `velocities` and `angular_velocities` (the held particles'
    /// motion from every other source): into `solve_forces`, `solve_torques` and
    /// `sources`.
    /// When rigid, `strains` is cancelled too and the stresslets join the loads
    /// (`solve_stresslets`).
    pub fn cancel(&mut self, order: AxisOrder) {
        let count = self.len();
        let Some((inverse, _)) = self.mode_inverse() else {
            return;
        };
        let strains = self
            .strains
            .iter()
            .take(if self.rigid { count } else { 0 })
            .flatten();
        let motion = DVector::from_iterator(
            self.per_particle() * count,
            self.velocities
                .iter()
                .chain(&self.angular_velocities)
                .flat_map(|v| v.iter().copied())
                .chain(strains.copied()),
        );
        let loads = -match inverse {
            HeldInverse::Dense(inverse) => inverse * motion,
            HeldInverse::Lattice(inverse) => inverse.apply(&motion, |h, c| slot(h, c, count)),
        };
        for h in 0..count {
            let f = Vec3::new(loads[3 * h], loads[3 * h + 1], loads[3 * h + 2]);
            let t = 3 * (count + h);
            let t = Vec3::new(loads[t], loads[t + 1], loads[t + 2]);
            self.solve_forces[h] = f;
            self.solve_torques[h] = t;
            self.sources[h] = Source::force_torque(f.into(), t.into()).to_storage(order);
            if self.rigid {
                let at = 6 * count + PER_PARTICLE * h;
                let s: [f64; PER_PARTICLE] = std::array::from_fn(|c| loads[at + c]);
                self.solve_stresslets[h] = s;
                self.sources[h] += Source::stresslet(stresslet::matrix(&s)).to_storage(order);
            }
        }
    }
}

/// The force and torque of a source (storage axes of `order`) in physical axes: the
/// dipole's antisymmetric part is (1/2) eps . tau.
pub(super) fn force_and_torque(source: &Source, order: AxisOrder) -> (Vec3, Vec3) {
    let force = order.to_physical(source.force);
    let g = order.tensor_to_physical(source.dipole);
    let torque = [g[1][2] - g[2][1], g[2][0] - g[0][2], g[0][1] - g[1][0]];
    (force.into(), torque.into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_torque_of_a_source_is_read_back() {
        for order in [
            AxisOrder::for_cells([10, 20, 30]),
            AxisOrder::for_cells([30, 20, 10]),
        ] {
            let (f, t) = ([1.0, -2.0, 3.0], [0.5, 4.0, -6.0]);
            let source = Source::force_torque(f, t).to_storage(order);
            let (force, torque) = force_and_torque(&source, order);
            assert_eq!(force, Vec3::from(f));
            assert!((torque - Vec3::from(t)).norm() < 1e-15);
        }
    }
}
