//! The `Hydrodynamics` stage of each constraint iteration: one mobility solve of the
//! current iterate's total loads, at the accepted positions for the explicit schemes and
//! at the iterate's positions for the implicit one, through whichever backend the scene
//! chose, with the pillars held still when the scene has any, and projected onto planar
//! motion when the scene asks for it. The solve runs in the simulation's worker pool
//! (`Workers`). The backend's inner-solve work goes to the step's
//! diagnostics; an inner solve that missed its tolerance (FCM's stresslets) fails the
//! step with the backend's error.

use crate::arrays::{PillarView, SolverArrays, pick};
use crate::failure::StepFailure;
use crate::mobility::Loads;
use crate::resources::{
    Failure, Hydrodynamics, PeriodicBox, PlanarMotion, StepDiagnostics, Workers,
};
use crate::systems::hydro::pillars::PillarHold;
use bevy_ecs::prelude::*;

/// Solve (F, T) -> (V, Omega) for every bead and sphere.
#[allow(clippy::too_many_arguments)]
pub fn mobility_solve(
    mut arrays: ResMut<SolverArrays>,
    mut backend: ResMut<Hydrodynamics>,
    workers: Res<Workers>,
    hold: Option<ResMut<PillarHold>>,
    pillars: Res<PillarView>,
    periodic_box: Res<PeriodicBox>,
    planar: Res<PlanarMotion>,
    mut diagnostics: ResMut<StepDiagnostics>,
    mut failure: ResMut<Failure>,
) {
    let SolverArrays {
        positions,
        trial_positions,
        loads_at_iterate,
        radii,
        forces,
        torques,
        motion,
        ..
    } = &mut *arrays;
    let loads = Loads {
        positions: pick(*loads_at_iterate, positions, trial_positions),
        radii,
        forces,
        torques,
    };
    let solved = match hold {
        Some(mut hold) => {
            // A particle inside a pillar has no meaningful mobility: the step was too long
            // for the barrier to act (it is retried in substeps).
            if let Some(contact) =
                pillars.deepest_contact("Hydrodynamics", loads.positions, radii, periodic_box.0)
            {
                failure.0 = Some(contact);
                return;
            }
            workers
                .0
                .install(|| hold.solve(backend.0.as_mut(), &loads, motion))
        }
        None => workers
            .0
            .install(|| backend.0.apply(&loads, motion).map(|()| 1)),
    };
    diagnostics.hydrodynamics_iterations += backend.0.take_solve_stats().iterations;
    match solved {
        Ok(solves) => diagnostics.mobility_solves += solves,
        Err(error) => failure.0 = Some(StepFailure::Hydrodynamics(error)),
    }
    if planar.0 {
        motion.velocities.iter_mut().for_each(|v| v.z = 0.0);
        motion.angular_velocities.iter_mut().for_each(|w| {
            w.x = 0.0;
            w.y = 0.0;
        });
    }
}
