//! The explicit schemes (`Euler`, `Ab2`; MODEL.md section 4): the load stages run once
//! per step at the accepted configuration Y^n, t^n and time t^n, the unknowns are the
//! multipliers lambda alone, and each constraint iteration advances a tentative
//! configuration from Y^n with the iterate's motion and measures its link residuals
//! g_j. Broyden's method starts from dg/dlambda under isotropic self-drag.

use crate::arrays::SolverArrays;
use crate::failure::StepFailure;
use crate::resources::{
    Failure, Fluid, InitialJacobianSpec, SimClock, SolverConfig, StepDiagnostics,
};
use crate::systems::broyden::{Broyden, contiguous_block};
use crate::systems::constraint::{link_residuals, local_drag_jacobian};
use crate::systems::hydro::local::LocalDrag;
use crate::systems::integrate::{StepInput, advance, velocity_weights};
use crate::systems::solve::{
    ConstraintProgress, broyden_iterate, flatten, record_evaluation, vector_at,
};
use bevy_ecs::prelude::*;

/// `Prepare`: the load stages evaluate at the accepted configuration and time t^n.
pub fn load_at_accepted_state(clock: Res<SimClock>, mut arrays: ResMut<SolverArrays>) {
    arrays.loads_at_iterate = false;
    arrays.load_time = clock.time;
}

/// Explicit schemes: the unknowns are the multipliers; J_0 = dg/dlambda under self-drag.
pub fn start_explicit_solve(
    config: Res<SolverConfig>,
    clock: Res<SimClock>,
    fluid: Res<Fluid>,
    arrays: Res<SolverArrays>,
    mut progress: ResMut<ConstraintProgress>,
    mut failure: ResMut<Failure>,
) {
    let (weight, _) = velocity_weights(config.scheme, arrays.history.is_some());
    let drag = LocalDrag::new(fluid.viscosity);
    let dt_weight = weight * clock.step_dt();
    let broyden = match config.initial_jacobian {
        InitialJacobianSpec::LocalDrag
        | InitialJacobianSpec::Rpy
        | InitialJacobianSpec::RigidFcm
        | InitialJacobianSpec::Auto => {
            let blocks = arrays
                .worms
                .iter()
                .map(|w| {
                    let a = arrays.radii[w.beads.start];
                    let matrix = local_drag_jacobian(
                        w,
                        &arrays.tangents,
                        drag.translational(a),
                        drag.rotational(a),
                        dt_weight,
                    );
                    contiguous_block(3 * w.links.start..3 * w.links.end, matrix)
                })
                .collect();
            Broyden::from_blocks(blocks)
        }
        InitialJacobianSpec::Identity => {
            let a = arrays.radii.first().copied().unwrap_or(1.0);
            Ok(Broyden::scaled_identity(
                2.0 * dt_weight * drag.translational(a),
            ))
        }
    };
    *progress = ConstraintProgress {
        unknowns: flatten(&arrays.multipliers),
        ..Default::default()
    };
    match broyden {
        Ok(b) => progress.broyden = Some(b),
        Err(e) => failure.0 = Some(StepFailure::Jacobian { worm: e.block }),
    }
}

/// `Iterate`: the multipliers of the current unknowns.
pub fn unpack_multipliers(progress: Res<ConstraintProgress>, mut arrays: ResMut<SolverArrays>) {
    for (j, l) in arrays.multipliers.iter_mut().enumerate() {
        *l = vector_at(&progress.unknowns, j);
    }
}

/// `Advance`: tentative kinematics from the current motion.
pub fn advance_explicit(
    config: Res<SolverConfig>,
    clock: Res<SimClock>,
    mut arrays: ResMut<SolverArrays>,
) {
    let SolverArrays {
        positions,
        tangents,
        motion,
        history,
        trial_positions,
        trial_tangents,
        trial_rotations,
        ..
    } = &mut *arrays;
    let input = StepInput {
        scheme: config.scheme,
        dt: clock.step_dt(),
        positions,
        tangents,
        motion,
        previous: history.as_ref().map(|h| &h.motion),
    };
    advance(&input, trial_positions, trial_tangents, trial_rotations);
}

/// `Residual`: g_j of the tentative configuration; accept, or update.
pub fn explicit_residual_and_update(
    config: Res<SolverConfig>,
    mut arrays: ResMut<SolverArrays>,
    mut progress: ResMut<ConstraintProgress>,
    mut diagnostics: ResMut<StepDiagnostics>,
) {
    let SolverArrays {
        worms,
        trial_positions,
        trial_tangents,
        residuals,
        ..
    } = &mut *arrays;
    link_residuals(worms, trial_positions, trial_tangents, residuals);
    progress.max_residual_over_dl = arrays.max_residual_over_dl();
    let largest = progress.max_residual_over_dl;
    record_evaluation(&mut progress, &mut diagnostics, largest);
    progress.converged = progress.max_residual_over_dl < config.tolerance;
    broyden_iterate(&mut progress, flatten(&arrays.residuals), Vec::new());
}
