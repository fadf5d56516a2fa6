//! The `Commit` stage (MODEL.md section 4): accept the converged iterate, scatter the
//! new configuration, motion and multipliers to the components (the one home of the
//! accepted state: the arrays' copy is gathered again by the next `Prepare`), record
//! the multistep history, advance the clock, and measure the step's viscous dissipation
//! rate.

use crate::Vec3;
use crate::arrays::{History, SolverArrays};
use crate::components::{AngularVelocity, Multipliers, ParticleIndex, Position, Tangent, Velocity};
use crate::mobility::Motion;
use crate::resources::{SimClock, StepDiagnostics};
use crate::systems::solve::ConstraintProgress;
use bevy_ecs::prelude::*;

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
        trial_rotations,
        motion,
        forces,
        torques,
        history,
        ..
    } = &mut *arrays;
    *history = Some(History {
        positions: positions.clone(),
        rotations: trial_rotations.clone(),
        motion: motion.clone(),
    });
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
