//! Inexact early iterates of the implicit step (docs/fcm.md section 2, "Inexact early
//! iterates"): a backend whose solve iterates internally (FCM's stresslets) need only
//! be as accurate as the constraint iterate it serves. Its error in V, held pillars'
//! slip included, is about [`ERROR_PER_TOLERANCE`] times its tolerance times the fastest
//! speed, so in the scaled
//! kinematic residual R_Y / dL it is tau e with e = ERROR_PER_TOLERANCE c dt |V|max / dL.
//! The first iterate of a step solves at [`LOOSEST`]; each later one at the tolerance
//! whose error is [`FORCING`] times the last kinematic residual, never tighter than the
//! backend's own; and a step is accepted only from an iterate that used the backend's
//! own tolerance, so that the velocities it writes meet that tolerance whatever dt is
//! (a relaxed iterate's error in the position residual, c dt times its error in V,
//! vanishes at short steps while its error in V does not).

use crate::mobility::Mobility;
use crate::systems::hydro::pillars::SLIP_PER_SOLVE_TOLERANCE;

/// The motion error a stresslet solve stopped at tolerance tau leaves, about tau / 10 of
/// the speed (docs/fcm.md section 2).
const STRESSLET_ERROR_PER_TOLERANCE: f64 = 0.1;

/// Error in V per unit inner tolerance, relative to the fastest speed: the stresslet
/// solve's own error plus the held pillars' slip, which follows the tolerance.
pub const ERROR_PER_TOLERANCE: f64 = STRESSLET_ERROR_PER_TOLERANCE + SLIP_PER_SOLVE_TOLERANCE;

/// The loosest inner tolerance an iterate uses.
pub const LOOSEST: f64 = 0.1;

/// An iterate's inner error as a fraction of the last kinematic residual.
pub const FORCING: f64 = 0.03;

/// The inner tolerances of the current step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct InnerAccuracy {
    /// The backend's own tolerance (0 for a backend without inner solves).
    pub own: f64,
    /// The tolerance of the latest iterate's solves.
    pub used: f64,
}

impl InnerAccuracy {
    /// Set `backend` up for the first iterate of a step.
    pub fn start(backend: &mut dyn Mobility) -> Self {
        backend.relax_solve_tolerance(None);
        let own = backend.solve_tolerance();
        if own > 0.0 {
            backend.relax_solve_tolerance(Some(LOOSEST));
        }
        Self {
            own,
            used: backend.solve_tolerance(),
        }
    }

    /// Whether the latest iterate is accurate enough to end the step: it used the
    /// backend's own tolerance.
    pub fn settled(&self) -> bool {
        self.used <= self.own
    }

    /// Set `backend` up for the next iterate after one with kinematic residual
    /// `kinematic`.
    pub fn next(&mut self, backend: &mut dyn Mobility, kinematic: f64, error_per_tolerance: f64) {
        if self.own == 0.0 {
            return;
        }
        let wanted = if error_per_tolerance > 0.0 {
            FORCING * kinematic / error_per_tolerance
        } else {
            LOOSEST
        };
        backend.relax_solve_tolerance(Some(wanted.min(LOOSEST).max(self.own)));
        self.used = backend.solve_tolerance();
    }

    /// Set `backend` up for the next iterate at its own tolerance: the last one met every
    /// other condition of the step, so only its inner accuracy is missing (its kinematic
    /// residual may be at round-off, where the forcing above would keep it relaxed).
    pub fn tighten(&mut self, backend: &mut dyn Mobility) {
        backend.relax_solve_tolerance(None);
        self.used = backend.solve_tolerance();
    }

    /// Give `backend` its own tolerance back (the step is over).
    pub fn finish(backend: &mut dyn Mobility) {
        backend.relax_solve_tolerance(None);
    }
}
