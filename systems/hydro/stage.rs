//! The `Hydrodynamics` stage of each constraint iteration: one mobility solve of the
//! current iterate's total loads, at the accepted positions for the explicit schemes and
//! at the iterate's positions for the implicit one, through whichever backend the scene
//! chose, with the pillars held still when the scene has any, and projected onto planar
//! motion when the scene asks for it. The solve runs in the simulation's worker pool
//! (`Workers`). The backend's inner-solve work goes to the step's
//! diagnostics; an inner solve that missed its tolerance (FCM's stresslets) fails the
//! step with the backend's error. When the implicit step carries the backend's inner
//! unknowns (`SolverArrays::inner_unknowns`), the solve is given them and the backend's
//! inner residuals go back to the step.

use crate::arrays::{PillarView, SolverArrays, pick};
use crate::failure::StepFailure;
use crate::mobility::{Loads, MobilityError};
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
        inner_unknowns,
        inner_residuals,
        ..
    } = &mut *arrays;
    // The step's inner unknowns are given to this solve alone. Planar motion keeps their
    // out-of-plane part at zero, as it does the out-of-plane motion.
    let given = *loads_at_iterate && !inner_unknowns.is_empty();
    let per_particle = backend.0.inner_unknowns_per_particle();
    let out_of_plane = backend.0.out_of_plane_inner();
    if given && planar.0 {
        zero_components(inner_unknowns, per_particle, out_of_plane);
    }
    let loads = Loads {
        positions: pick(*loads_at_iterate, positions, trial_positions),
        radii,
        forces,
        torques,
    };
    // A particle whose centre is inside a pillar has no meaningful mobility: the
    // iterate went too far for the barrier to act (the constraint solve halves the step
    // that led to it, and if that does not help, the time step is retried in substeps).
    // Shallower overlaps are the barrier's to resolve.
    if hold.is_some()
        && let Some(contact) =
            pillars.deepest_entry("Hydrodynamics", loads.positions, radii, periodic_box.0)
    {
        failure.0 = Some(contact);
        return;
    }
    if given {
        backend.0.give_inner_unknowns(Some(inner_unknowns));
    }
    let solved = match hold {
        Some(mut hold) => workers
            .0
            .install(|| hold.solve(backend.0.as_mut(), &loads, motion)),
        None => workers
            .0
            .install(|| backend.0.apply(&loads, motion).map(|()| 1)),
    };
    if given {
        inner_residuals.clear();
        inner_residuals.extend_from_slice(backend.0.inner_residuals().unwrap_or_default());
        if planar.0 {
            zero_components(inner_residuals, per_particle, out_of_plane);
        }
        backend.0.give_inner_unknowns(None);
        if solved.is_ok() && inner_residuals.len() < inner_unknowns.len() {
            failure.0 = Some(StepFailure::Hydrodynamics(MobilityError::LengthMismatch {
                positions: inner_unknowns.len(),
                other: inner_residuals.len(),
                what: "inner residuals (the backend took inner unknowns it did not answer)",
            }));
            return;
        }
    }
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

/// Zero the given components of every particle's `per_particle` values.
fn zero_components(values: &mut [f64], per_particle: usize, components: &[usize]) {
    for particle in values.chunks_exact_mut(per_particle.max(1)) {
        for &c in components {
            particle[c] = 0.0;
        }
    }
}
