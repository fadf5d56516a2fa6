//! The `Constraint` stage as systems (MODEL.md section 4): gather the step's arrays,
//! start the multipliers from the seed's extrapolation, then run the staged
//! `ConstraintIteration` schedule (apply multipliers -> Hydrodynamics -> advance ->
//! residual and Broyden update) until every |g_j| < tolerance dL; `Commit` then scatters
//! the accepted configuration back to the components.

use crate::Vec3;
use crate::arrays::SolverArrays;
use crate::components::{
    AngularVelocity, Force, Multipliers, ParticleIndex, Position, Radius, Tangent, Torque, Velocity,
};
use crate::engine::StepFailure;
use crate::resources::{Failure, Fluid, SimClock, SolverConfig, StepDiagnostics};
use crate::scene::schema::InitialJacobianSpec;
use crate::schedule::ConstraintIteration;
use crate::systems::broyden::Broyden;
use crate::systems::constraint::{apply_multipliers, link_residuals, local_drag_jacobian};
use crate::systems::hydro::local::LocalDrag;
use crate::systems::integrate::{StepInput, advance, velocity_weights};
use bevy_ecs::prelude::*;
use nalgebra::DVector;

/// Progress of the current step's constraint solve.
#[derive(Resource, Default)]
pub struct ConstraintProgress {
    /// Broyden's inverse-Jacobian estimate for this step.
    pub broyden: Option<Broyden>,
    /// Residual evaluations so far this step (the initial guess's included).
    pub evaluations: usize,
    /// Mobility solves so far this step.
    pub mobility_solves: usize,
    /// The last residual vector and the step that produced it (for the secant update).
    pub last: Option<(DVector<f64>, DVector<f64>)>,
    /// max_j |g_j| / dL of the latest iterate.
    pub max_residual_over_dl: f64,
    /// Whether the latest iterate satisfies every constraint.
    pub converged: bool,
}

/// Copy the accepted configuration and this step's external loads into the arrays.
pub fn gather_step(
    mut arrays: ResMut<SolverArrays>,
    beads: Query<(
        &ParticleIndex,
        &Position,
        &Tangent,
        &Radius,
        &Force,
        &Torque,
    )>,
) {
    for (index, position, tangent, radius, force, torque) in &beads {
        let p = index.0;
        arrays.positions[p] = position.0;
        arrays.tangents[p] = tangent.0;
        arrays.radii[p] = radius.0;
        arrays.external_forces[p] = force.0;
        arrays.external_torques[p] = torque.0;
    }
}

/// Initial multipliers: lambda = 3 l(n-1) - 3 l(n-2) + l(n-3) when three steps of history
/// exist and extrapolation is on, else the last step's (or zero at the start).
pub fn initial_multipliers(
    config: Res<SolverConfig>,
    mut arrays: ResMut<SolverArrays>,
    worms: Query<&Multipliers>,
) {
    let layouts = arrays.worms.clone();
    for layout in &layouts {
        let Ok(multipliers) = worms.get(layout.entity) else {
            continue;
        };
        let history = &multipliers.history;
        let target = &mut arrays.multipliers[layout.links.clone()];
        match history.as_slice() {
            [l1, l2, l3, ..] if config.extrapolate => {
                for (j, l) in target.iter_mut().enumerate() {
                    *l = 3.0 * l1[j] - 3.0 * l2[j] + l3[j];
                }
            }
            [l1, ..] => target.copy_from_slice(l1),
            [] => target.fill(Vec3::zeros()),
        }
    }
}

/// Build this step's Broyden state from the initial Jacobian of the configuration.
pub fn start_broyden(
    config: Res<SolverConfig>,
    clock: Res<SimClock>,
    fluid: Res<Fluid>,
    arrays: Res<SolverArrays>,
    mut progress: ResMut<ConstraintProgress>,
    mut failure: ResMut<Failure>,
) {
    let (weight, _) = velocity_weights(config.scheme, arrays.previous_motion.is_some());
    let drag = LocalDrag::new(fluid.viscosity);
    let dt_weight = weight * clock.dt;
    let broyden = match config.initial_jacobian {
        InitialJacobianSpec::LocalDrag => {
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
                    (3 * w.links.start..3 * w.links.end, matrix)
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
    *progress = ConstraintProgress::default();
    match broyden {
        Ok(b) => progress.broyden = Some(b),
        Err(e) => {
            failure.0 = Some(StepFailure::Jacobian { worm: e.block });
        }
    }
}

/// Drive the `ConstraintIteration` schedule until the constraints hold.
pub fn solve_constraints(world: &mut World) {
    let max_iterations = world.resource::<SolverConfig>().max_iterations;
    loop {
        world.run_schedule(ConstraintIteration);
        if world.resource::<Failure>().0.is_some() {
            return;
        }
        let progress = world.resource::<ConstraintProgress>();
        if progress.converged {
            return;
        }
        // evaluations counts the initial guess, so Broyden iterations = evaluations - 1.
        if progress.evaluations > max_iterations {
            let residual = progress.max_residual_over_dl;
            world.resource_mut::<Failure>().0 = Some(StepFailure::NotConverged {
                iterations: max_iterations,
                max_residual_over_dl: residual,
            });
            return;
        }
    }
}

/// Iteration stage 1: total loads from the current multipliers.
pub fn apply_constraint_loads(mut arrays: ResMut<SolverArrays>) {
    apply_multipliers(&mut arrays);
}

/// Iteration stage 3: tentative kinematics from the current motion.
pub fn advance_trial(
    config: Res<SolverConfig>,
    clock: Res<SimClock>,
    mut arrays: ResMut<SolverArrays>,
) {
    let SolverArrays {
        positions,
        tangents,
        motion,
        previous_motion,
        trial_positions,
        trial_tangents,
        ..
    } = &mut *arrays;
    let input = StepInput {
        scheme: config.scheme,
        dt: clock.dt,
        positions,
        tangents,
        motion,
        previous: previous_motion.as_ref(),
    };
    advance(&input, trial_positions, trial_tangents);
}

fn flatten(vectors: &[Vec3]) -> DVector<f64> {
    DVector::from_iterator(
        3 * vectors.len(),
        vectors.iter().flat_map(|v| v.iter().copied()),
    )
}

/// Iteration stage 4: residuals of the tentative configuration; if they are not yet
/// small enough, the secant update and the next multipliers.
pub fn residual_and_update(
    config: Res<SolverConfig>,
    mut arrays: ResMut<SolverArrays>,
    mut progress: ResMut<ConstraintProgress>,
) {
    let SolverArrays {
        worms,
        trial_positions,
        trial_tangents,
        residuals,
        ..
    } = &mut *arrays;
    link_residuals(worms, trial_positions, trial_tangents, residuals);
    progress.evaluations += 1;
    progress.max_residual_over_dl = arrays.max_residual_over_dl();
    progress.converged = progress.max_residual_over_dl < config.tolerance;
    if progress.converged {
        return;
    }
    let g = flatten(&arrays.residuals);
    let ConstraintProgress { broyden, last, .. } = &mut *progress;
    let Some(broyden) = broyden.as_mut() else {
        return;
    };
    if let Some((g_previous, s)) = last.take() {
        broyden.update(&s, &(&g - g_previous));
    }
    let s = broyden.step(&g);
    for (j, l) in arrays.multipliers.iter_mut().enumerate() {
        *l += nalgebra::Vector3::new(s[3 * j], s[3 * j + 1], s[3 * j + 2]);
    }
    *last = Some((g, s));
}

/// `Commit`: accept the step; scatter the new configuration and motion to the
/// components, push the multiplier history, advance the clock, record diagnostics.
#[allow(clippy::too_many_arguments)]
pub fn commit_step(
    mut clock: ResMut<SimClock>,
    mut arrays: ResMut<SolverArrays>,
    progress: Res<ConstraintProgress>,
    mut diagnostics: ResMut<StepDiagnostics>,
    mut beads: Query<(
        &ParticleIndex,
        &mut Position,
        &mut Tangent,
        &mut Velocity,
        &mut AngularVelocity,
    )>,
    mut worms: Query<&mut Multipliers>,
) {
    for (index, mut position, mut tangent, mut velocity, mut angular) in &mut beads {
        let p = index.0;
        position.0 = arrays.trial_positions[p];
        tangent.0 = arrays.trial_tangents[p];
        velocity.0 = arrays.motion.velocities[p];
        angular.0 = arrays.motion.angular_velocities[p];
    }
    for layout in &arrays.worms {
        if let Ok(mut multipliers) = worms.get_mut(layout.entity) {
            multipliers
                .history
                .insert(0, arrays.multipliers[layout.links.clone()].to_vec());
            multipliers.history.truncate(3);
        }
    }
    let SolverArrays {
        positions,
        tangents,
        trial_positions,
        trial_tangents,
        motion,
        previous_motion,
        ..
    } = &mut *arrays;
    positions.copy_from_slice(trial_positions);
    tangents.copy_from_slice(trial_tangents);
    match previous_motion {
        Some(previous) => previous.clone_from(motion),
        None => *previous_motion = Some(motion.clone()),
    }
    clock.step += 1;
    clock.time = clock.step as f64 * clock.dt;
    diagnostics.iterations = progress.evaluations.saturating_sub(1);
    diagnostics.mobility_solves = progress.mobility_solves;
    diagnostics.max_residual_over_dl = progress.max_residual_over_dl;
    diagnostics.wall = diagnostics.started.map(|t| t.elapsed()).unwrap_or_default();
}
