//! Held pillars (MODEL.md section 3, "Pillars held fixed"): every mobility solve of the
//! moving particles also carries the pillars, whose forces and torques are the unknowns
//! fixed by V_pillar = 0 and Omega_pillar = 0. A backend that can hold them inside its
//! own solve (`Mobility::hold_in_solve`: FCM, whose pillars are spread in Fourier space)
//! does so, and a held solve is one backend solve. Otherwise pillars, which never move,
//! have the pillar-pillar block M_pp of the grand mobility built once per run (6P
//! unit-load solves with the pillars alone) and inverted; each solve then costs two
//! backend solves: one with the pillars unloaded, which gives their slip V_p = M_pw F,
//! and one with the loads F_p = -M_pp^{-1} V_p that cancel it. Backends whose pillar
//! block depends on the other particles (FCM with stresslets) take further corrections
//! of the same kind until the slip is below [`SLIP_TOLERANCE`] of the fastest
//! particle's speed, or, for a backend whose solve is itself accurate only to a
//! tolerance (stresslets), below
//! [`SLIP_PER_SOLVE_TOLERANCE`] times that tolerance: a tighter slip would be below the
//! solve's own error. Such a backend's held solve also starts from the last solve's
//! pillar loads, so that a constraint iterate close to the last one is often held by
//! its first solve.

use crate::Vec3;
use crate::arrays::PillarView;
use crate::components::{Fixed, Holding};
use crate::mobility::{Loads, Mobility, MobilityError, Motion, assemble_mobility};
use crate::resources::StepDiagnostics;
use crate::systems::barrier::BarrierBodies;
use bevy_ecs::prelude::*;
use nalgebra::{DMatrix, DVector};

/// Accept the held pillars when max(|V_p|, |Omega_p| R_p) is below this fraction of the
/// fastest moving particle's speed.
pub const SLIP_TOLERANCE: f64 = 1e-10;

/// The held slip allowed per unit of the backend's own solve tolerance.
pub const SLIP_PER_SOLVE_TOLERANCE: f64 = 0.3;

/// Backend solves allowed per held solve (the first, unloaded one included).
const MAX_SOLVES: usize = 8;

/// The pillars of a scene and what is known about them.
#[derive(Resource, Debug, Clone)]
pub struct PillarHold {
    pillars: PillarView,
    /// (M_pp)^{-1}, generalized vectors ordered [F_0..F_{P-1}, T_0..T_{P-1}].
    inverse: Option<DMatrix<f64>>,
    /// Force F_p each pillar exerts on the fluid in the last solve.
    pub forces: Vec<Vec3>,
    /// Torque each pillar exerts on the fluid in the last solve.
    pub torques: Vec<Vec3>,
    /// max(|V_p|, |Omega_p| R_p) over the pillars after the last solve, over the fastest
    /// moving particle's speed (0 when nothing moves).
    pub relative_slip: f64,
    positions: Vec<Vec3>,
    all_radii: Vec<f64>,
    all_forces: Vec<Vec3>,
    all_torques: Vec<Vec3>,
    motion: Motion,
    /// Whether the backend holds the pillars inside its solves (asked at the first solve).
    in_solve: Option<bool>,
}

impl PillarHold {
    /// Hold the pillars of `pillars`.
    pub fn new(pillars: PillarView) -> Self {
        let count = pillars.len();
        Self {
            pillars,
            inverse: None,
            forces: vec![Vec3::zeros(); count],
            torques: vec![Vec3::zeros(); count],
            relative_slip: 0.0,
            positions: Vec::new(),
            all_radii: Vec::new(),
            all_forces: Vec::new(),
            all_torques: Vec::new(),
            motion: Motion::default(),
            in_solve: None,
        }
    }

    /// Number of pillars.
    pub fn len(&self) -> usize {
        self.pillars.len()
    }

    /// Whether there are no pillars.
    pub fn is_empty(&self) -> bool {
        self.pillars.is_empty()
    }

    /// Build (M_pp)^{-1} once.
    fn ensure_inverse(&mut self, backend: &mut dyn Mobility) -> Result<(), MobilityError> {
        if self.inverse.is_some() {
            return Ok(());
        }
        // The unit-load solves of the pillars alone must not replace the warm start of
        // the solves of every particle (a resumed run builds M_pp again mid-run).
        let warm = backend.warm_state();
        let matrix = assemble_mobility(backend, self.pillars.centres(), self.pillars.radii());
        if let Some(warm) = &warm {
            backend.set_warm_state(warm);
        }
        let matrix = matrix?;
        let symmetric = (&matrix + matrix.transpose()) * 0.5;
        let inverse =
            symmetric
                .cholesky()
                .map(|c| c.inverse())
                .ok_or(MobilityError::PillarMobility {
                    backend: backend.name(),
                })?;
        self.inverse = Some(inverse);
        Ok(())
    }

    /// Whether `backend` holds the pillars inside its solves (asked once, at the first
    /// solve or before it).
    pub fn holds_in_solve(&mut self, backend: &mut dyn Mobility) -> bool {
        *self.in_solve.get_or_insert_with(|| {
            backend.hold_in_solve(self.pillars.radii(), self.pillars.centres())
        })
    }

    /// Solve for the moving particles' motion with the pillars held still; returns the
    /// number of backend solves this took (the one-off M_pp build not counted).
    pub fn solve(
        &mut self,
        backend: &mut dyn Mobility,
        loads: &Loads<'_>,
        motion: &mut Motion,
    ) -> Result<usize, MobilityError> {
        let in_solve = self.holds_in_solve(backend);
        if !in_solve {
            self.ensure_inverse(backend)?;
        }
        let moving = loads.len();
        self.positions.clear();
        self.positions.extend_from_slice(loads.positions);
        self.positions.extend_from_slice(self.pillars.centres());
        self.all_radii.clear();
        self.all_radii.extend_from_slice(loads.radii);
        self.all_radii.extend_from_slice(self.pillars.radii());
        let solve_tolerance = backend.solve_tolerance();
        let tolerance = SLIP_TOLERANCE.max(SLIP_PER_SOLVE_TOLERANCE * solve_tolerance);
        // An exact solve, or one that holds the pillars itself, starts from unloaded
        // pillars (the same map every time); an inexact one from the last solve's loads.
        if solve_tolerance == 0.0 || in_solve {
            self.forces.fill(Vec3::zeros());
            self.torques.fill(Vec3::zeros());
        }
        let mut solves = 0;
        loop {
            self.all_forces.clear();
            self.all_forces.extend_from_slice(loads.forces);
            self.all_forces.extend_from_slice(&self.forces);
            self.all_torques.clear();
            self.all_torques.extend_from_slice(loads.torques);
            self.all_torques.extend_from_slice(&self.torques);
            let extended = Loads {
                positions: &self.positions,
                radii: &self.all_radii,
                forces: &self.all_forces,
                torques: &self.all_torques,
            };
            backend.apply(&extended, &mut self.motion)?;
            solves += 1;
            if let Some((forces, torques)) = backend.held_loads() {
                for (total, added) in self.forces.iter_mut().zip(forces) {
                    *total += added;
                }
                for (total, added) in self.torques.iter_mut().zip(torques) {
                    *total += added;
                }
            }
            let speed = self.motion.velocities[..moving]
                .iter()
                .map(|v| v.norm())
                .fold(0.0, f64::max);
            let slip = (0..self.len())
                .map(|p| {
                    let v = self.motion.velocities[moving + p].norm();
                    let w =
                        self.motion.angular_velocities[moving + p].norm() * self.pillars.radii()[p];
                    v.max(w)
                })
                .fold(0.0, f64::max);
            self.relative_slip = if speed > 0.0 { slip / speed } else { slip };
            if slip == 0.0 || slip <= tolerance * speed {
                break;
            }
            if solves == MAX_SOLVES {
                return Err(MobilityError::PillarsNotHeld {
                    relative_slip: self.relative_slip,
                    solves,
                });
            }
            self.ensure_inverse(backend)?;
            self.correct(moving);
        }
        motion.reset(moving);
        motion
            .velocities
            .copy_from_slice(&self.motion.velocities[..moving]);
        motion
            .angular_velocities
            .copy_from_slice(&self.motion.angular_velocities[..moving]);
        Ok(solves)
    }

    /// F_p += -M_pp^{-1} (V_p, Omega_p) from the last solve's pillar motion.
    fn correct(&mut self, moving: usize) {
        let p = self.len();
        let slip = DVector::from_iterator(
            6 * p,
            self.motion.velocities[moving..]
                .iter()
                .chain(&self.motion.angular_velocities[moving..])
                .flat_map(|v| v.iter().copied()),
        );
        let Some(inverse) = &self.inverse else {
            return;
        };
        let change = -(inverse * slip);
        for k in 0..p {
            self.forces[k] += Vec3::new(change[3 * k], change[3 * k + 1], change[3 * k + 2]);
            let t = 3 * (p + k);
            self.torques[k] += Vec3::new(change[t], change[t + 1], change[t + 2]);
        }
    }
}

/// `Commit`: each pillar's holding force and torque from the accepted solve: the load
/// it exerts on the fluid less the barrier's reactions on it.
pub fn commit_holding(
    hold: Option<Res<PillarHold>>,
    barrier: Res<BarrierBodies>,
    mut diagnostics: ResMut<StepDiagnostics>,
    mut pillars: Query<(&Fixed, &mut Holding)>,
) {
    let Some(hold) = hold else {
        return;
    };
    for (fixed, mut holding) in &mut pillars {
        let p = fixed.pillar_index;
        holding.force = hold.forces[p] - barrier.pillar_reactions[p];
        holding.torque = hold.torques[p];
    }
    diagnostics.pillar_slip = diagnostics.pillar_slip.max(hold.relative_slip);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::systems::hydro::rpy::Rpy;

    /// A towed sphere next to a held pillar: the pillar stays still, and the sphere's
    /// velocity is what the reduced mobility M_ss - M_sp M_pp^{-1} M_ps gives.
    #[test]
    fn held_pillar_is_still_and_slows_a_towed_sphere() {
        let mut backend = Rpy::new(1.0);
        let pillar = Vec3::new(0.0, 0.0, 0.0);
        let mut hold = PillarHold::new(PillarView::new(vec![pillar], vec![3.0]));
        let sphere = Vec3::new(5.0, 1.0, 0.0);
        let force = Vec3::new(-1.0, 0.2, 0.1);
        let loads = Loads {
            positions: &[sphere],
            radii: &[1.0],
            forces: &[force],
            torques: &[Vec3::zeros()],
        };
        let mut motion = Motion::default();
        let solves = hold.solve(&mut backend, &loads, &mut motion).unwrap();
        assert_eq!(solves, 2);
        assert!(hold.relative_slip < 1e-12, "slip {}", hold.relative_slip);

        let grand = assemble_mobility(&mut Rpy::new(1.0), &[sphere, pillar], &[1.0, 3.0]).unwrap();
        // Generalized order [F_s, F_p, T_s, T_p]: sphere rows/cols {0..3, 6..9}.
        let moving: Vec<usize> = (0..3).chain(6..9).collect();
        let held: Vec<usize> = (3..6).chain(9..12).collect();
        let pick = |rows: &[usize], cols: &[usize]| {
            DMatrix::from_fn(rows.len(), cols.len(), |i, j| grand[(rows[i], cols[j])])
        };
        let reduced = pick(&moving, &moving)
            - pick(&moving, &held)
                * pick(&held, &held).try_inverse().unwrap()
                * pick(&held, &moving);
        let expected = reduced * DVector::from_row_slice(&[force.x, force.y, force.z, 0., 0., 0.]);
        let got = motion.velocities[0];
        let error = (got - Vec3::new(expected[0], expected[1], expected[2])).norm();
        assert!(error < 1e-12 * got.norm(), "{got} vs {expected}");
        // The pillar slows the sphere below its free drift F / (6 pi eta a).
        assert!(got.norm() < force.norm() / (6.0 * std::f64::consts::PI));
    }
}
