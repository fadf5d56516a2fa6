//! The `Constraint` and `Commit` stages as systems (MODEL.md section 4): gather the step's
//! arrays, start the unknowns (the multipliers, and for the implicit scheme the new
//! configuration too) from extrapolation, then run the staged `ConstraintIteration`
//! schedule (apply loads -> Hydrodynamics -> advance -> residual and Broyden update)
//! until the residuals are below tolerance; `Commit` then scatters the accepted
//! configuration back to the components and records the multistep history. The explicit
//! schemes' iteration systems live here, the implicit scheme's in `implicit`.

use crate::Vec3;
use crate::arrays::{History, SolverArrays};
use crate::components::{
    AngularVelocity, Force, Multipliers, ParticleIndex, Position, Radius, Tangent, Torque, Velocity,
};
use crate::engine::StepFailure;
use crate::mobility::Motion;
use crate::resources::{Failure, Fluid, SimClock, SolverConfig, StepDiagnostics};
use crate::scene::schema::InitialJacobianSpec;
use crate::schedule::ConstraintIteration;
use crate::systems::broyden::Broyden;
use crate::systems::constraint::{add_constraint_loads, link_residuals, local_drag_jacobian};
use crate::systems::hydro::local::LocalDrag;
use crate::systems::integrate::{StepInput, advance, velocity_weights};
use bevy_ecs::prelude::*;
use nalgebra::DVector;

/// Progress of the current step's nonlinear solve.
#[derive(Resource, Default)]
pub struct ConstraintProgress {
    /// Broyden's inverse-Jacobian estimate for this step.
    pub broyden: Option<Broyden>,
    /// The unknowns of the current iterate, scaled (the scheme decides their layout).
    pub unknowns: DVector<f64>,
    /// Residual evaluations so far this step (the initial guess's included).
    pub evaluations: usize,
    /// The last residual vector and the step that produced it (for the secant update).
    pub last: Option<(DVector<f64>, DVector<f64>)>,
    /// max_j |g_j| / dL of the latest iterate.
    pub max_residual_over_dl: f64,
    /// Whether the latest iterate is accepted.
    pub converged: bool,
}

/// Flatten 3-vectors into one column.
pub fn flatten(vectors: &[Vec3]) -> DVector<f64> {
    DVector::from_iterator(
        3 * vectors.len(),
        vectors.iter().flat_map(|v| v.iter().copied()),
    )
}

/// The 3-vector at `index` of a flattened column.
pub fn vector_at(column: &DVector<f64>, index: usize) -> Vec3 {
    Vec3::new(
        column[3 * index],
        column[3 * index + 1],
        column[3 * index + 2],
    )
}

/// `Prepare`: copy the accepted configuration into the arrays and clear the internal
/// torques (the explicit `Elastic` and `Drive` stages refill them).
pub fn gather_configuration(
    mut arrays: ResMut<SolverArrays>,
    beads: Query<(&ParticleIndex, &Position, &Tangent, &Radius)>,
) {
    for (index, position, tangent, radius) in &beads {
        let p = index.0;
        arrays.positions[p] = position.0;
        arrays.tangents[p] = tangent.0;
        arrays.radii[p] = radius.0;
    }
    arrays.internal_torques.fill(Vec3::zeros());
}

/// `Constraint`, first: this step's external loads (barrier, user) into the arrays.
pub fn gather_external_loads(
    mut arrays: ResMut<SolverArrays>,
    beads: Query<(&ParticleIndex, &Force, &Torque)>,
) {
    for (index, force, torque) in &beads {
        arrays.external_forces[index.0] = force.0;
        arrays.external_torques[index.0] = torque.0;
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
        InitialJacobianSpec::LocalDrag | InitialJacobianSpec::Rpy | InitialJacobianSpec::Auto => {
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
    *progress = ConstraintProgress {
        unknowns: flatten(&arrays.multipliers),
        ..Default::default()
    };
    match broyden {
        Ok(b) => progress.broyden = Some(b),
        Err(e) => failure.0 = Some(StepFailure::Jacobian { worm: e.block }),
    }
}

/// Drive the `ConstraintIteration` schedule until the iterate is accepted.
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

/// Explicit iteration stage 1: multipliers from the unknowns; total loads at t^n.
pub fn apply_explicit_loads(progress: Res<ConstraintProgress>, mut arrays: ResMut<SolverArrays>) {
    let SolverArrays {
        worms,
        tangents,
        external_forces,
        external_torques,
        internal_torques,
        forces,
        torques,
        multipliers,
        ..
    } = &mut *arrays;
    for (j, l) in multipliers.iter_mut().enumerate() {
        *l = vector_at(&progress.unknowns, j);
    }
    forces.copy_from_slice(external_forces);
    for ((t, external), internal) in torques
        .iter_mut()
        .zip(&*external_torques)
        .zip(&*internal_torques)
    {
        *t = external + internal;
    }
    add_constraint_loads(worms, tangents, multipliers, forces, torques);
}

/// Explicit iteration stage 3: tentative kinematics from the current motion.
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

/// Count an evaluation of the residual whose largest scaled entry is `largest`.
pub fn record_evaluation(
    progress: &mut ConstraintProgress,
    diagnostics: &mut StepDiagnostics,
    largest: f64,
) {
    if progress.evaluations > 0 {
        diagnostics.iterations += 1;
    }
    progress.evaluations += 1;
    diagnostics.residual_history.push(largest);
}

/// The secant update and the next unknowns, given the iterate's residual vector, unless
/// the iterate is accepted.
pub fn broyden_iterate(progress: &mut ConstraintProgress, residual: DVector<f64>) {
    if progress.converged {
        return;
    }
    let ConstraintProgress {
        broyden,
        last,
        unknowns,
        ..
    } = progress;
    let Some(broyden) = broyden.as_mut() else {
        return;
    };
    if let Some((previous, s)) = last.take() {
        broyden.update(&s, &(&residual - previous));
    }
    let s = broyden.step(&residual);
    *unknowns += &s;
    *last = Some((residual, s));
}

/// Explicit iteration stage 4: g_j of the tentative configuration; accept, or update.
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
    broyden_iterate(&mut progress, flatten(&arrays.residuals));
}

/// `Commit`: accept the step; scatter the new configuration and motion to the
/// components, record the multistep history and the multipliers, advance the clock.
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
        trial_rotations,
        motion,
        forces,
        torques,
        external_forces,
        external_torques,
        history,
        ..
    } = &mut *arrays;
    *history = Some(History {
        positions: positions.clone(),
        rotations: trial_rotations.clone(),
        motion: motion.clone(),
        external_forces: external_forces.clone(),
        external_torques: external_torques.clone(),
    });
    positions.copy_from_slice(trial_positions);
    tangents.copy_from_slice(trial_tangents);
    clock.substep += 1;
    if clock.substep >= clock.substeps {
        clock.substep = 0;
        clock.step += 1;
    }
    clock.time = clock.step as f64 * clock.dt + clock.substep as f64 * clock.step_dt();
    diagnostics.dissipation = dissipation_rate(forces, torques, motion);
    diagnostics.wall = diagnostics.started.map(|t| t.elapsed()).unwrap_or_default();
    diagnostics.max_residual_over_dl = diagnostics
        .max_residual_over_dl
        .max(progress.max_residual_over_dl);
}

/// The power the particles put into the fluid, sum_p F_p . V_p + T_p . Omega_p: the
/// viscous dissipation rate D of MODEL.md section 5. Fixed particles (V = Omega = 0) add
/// nothing, so the moving beads' sum is the whole of it.
pub fn dissipation_rate(forces: &[Vec3], torques: &[Vec3], motion: &Motion) -> f64 {
    let translation: f64 = forces
        .iter()
        .zip(&motion.velocities)
        .map(|(f, v)| f.dot(v))
        .sum();
    let rotation: f64 = torques
        .iter()
        .zip(&motion.angular_velocities)
        .map(|(t, w)| t.dot(w))
        .sum();
    translation + rotation
}
