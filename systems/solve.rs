//! The constraint solve shared by every scheme (MODEL.md section 4): the unknowns'
//! progress, the extrapolated initial multipliers, the loop that runs the staged
//! `ConstraintIteration` schedule until the residuals are below tolerance, the
//! constraint loads F^C(lambda), tau^C(lambda) added to the applied loads at every
//! iterate, and Broyden's secant update. What the unknowns are, and how an iterate is
//! advanced and judged, is the scheme's: `explicit` for `Euler` and `Ab2`, `implicit`
//! for `Bdf2`.

use crate::Vec3;
use crate::arrays::{SolverArrays, pick};
use crate::components::Multipliers;
use crate::failure::StepFailure;
use crate::resources::ConstraintIteration;
use crate::resources::{Failure, SolverConfig, StepDiagnostics};
use crate::systems::broyden::{Broyden, Factored};
use crate::systems::constraint::add_constraint_loads;
use crate::systems::inexact::InnerAccuracy;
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
    /// The latest iterate's largest kinematic residual (`Bdf2` only, else 0).
    pub kinematic_residual: f64,
    /// Whether the latest iterate is accepted.
    pub converged: bool,
    /// The inner-solve tolerances of this step's iterates (`Bdf2` only).
    pub inner: InnerAccuracy,
    /// `Bdf2`: each contact cluster's residual over its tolerance at the latest iterate
    /// (`implicit::lagging_clusters`).
    pub cluster_residuals: Vec<f64>,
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

/// How many times in a row a Broyden step is halved because its iterate put a particle
/// inside a pillar, before the contact fails the attempt (which is then retried in
/// substeps, `Simulation::step`).
pub const CONTACT_STEP_HALVINGS: usize = 4;

impl ConstraintProgress {
    /// Take back half of the last Broyden step, so that the next iterate lies halfway
    /// between the last evaluated one and the rejected one; its secant pair is then the
    /// halved step. False when there is no step to halve (the initial guess).
    fn halve_last_step(&mut self) -> bool {
        let Some((_, step)) = self.last.as_mut() else {
            return false;
        };
        *step *= 0.5;
        self.unknowns -= &*step;
        true
    }
}

/// Drive the `ConstraintIteration` schedule until the iterate is accepted. An iterate
/// that puts a particle inside a pillar is not evaluated (the hydrodynamics stage stops
/// before its solve): the Broyden step that led to it is halved, up to
/// `CONTACT_STEP_HALVINGS` times in a row, before the contact fails the attempt.
pub fn solve_constraints(world: &mut World) {
    let max_iterations = world.resource::<SolverConfig>().max_iterations;
    let mut contact_halvings = 0;
    loop {
        world.run_schedule(ConstraintIteration);
        if world.resource::<Failure>().0.is_some() {
            let contact = matches!(
                world.resource::<Failure>().0,
                Some(StepFailure::PillarContact { .. })
            );
            if contact
                && contact_halvings < CONTACT_STEP_HALVINGS
                && world.resource_mut::<ConstraintProgress>().halve_last_step()
            {
                world.resource_mut::<Failure>().0 = None;
                contact_halvings += 1;
                continue;
            }
            return;
        }
        contact_halvings = 0;
        let progress = world.resource::<ConstraintProgress>();
        if progress.converged {
            return;
        }
        // evaluations counts the initial guess, so Broyden iterations = evaluations - 1.
        if progress.evaluations > max_iterations {
            let residual = progress.max_residual_over_dl;
            let kinematic_residual = progress.kinematic_residual;
            world.resource_mut::<Failure>().0 = Some(StepFailure::NotConverged {
                iterations: max_iterations,
                max_residual_over_dl: residual,
                kinematic_residual,
            });
            return;
        }
    }
}

/// `ApplyMultipliers`: the iterate's total loads, F^C and tau^C of its multipliers (with
/// the load configuration's tangents) on top of the applied loads: torques are the
/// applied ones plus tau^C, forces F^C plus the applied ones (the order of each sum is
/// fixed, so results are reproducible to the bit).
pub fn apply_multipliers(mut arrays: ResMut<SolverArrays>) {
    let arrays = &mut *arrays;
    arrays.forces.fill(Vec3::zeros());
    arrays.torques.copy_from_slice(&arrays.applied_torques);
    add_constraint_loads(
        &arrays.worms,
        pick(
            arrays.loads_at_iterate,
            &arrays.tangents,
            &arrays.trial_tangents,
        ),
        &arrays.multipliers,
        &mut arrays.forces,
        &mut arrays.torques,
    );
    for (force, applied) in arrays.forces.iter_mut().zip(&arrays.applied_forces) {
        *force += applied;
    }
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
/// the iterate is accepted; the blocks of J_0 in `rebuilt` (block index, factors at this
/// iterate) replace the step's after the update (`Broyden::replace_block`).
pub fn broyden_iterate(
    progress: &mut ConstraintProgress,
    residual: DVector<f64>,
    rebuilt: Vec<(usize, Factored)>,
) {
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
    for (block, factored) in rebuilt {
        broyden.replace_block(block, factored);
    }
    let s = broyden.step(&residual);
    *unknowns += &s;
    *last = Some((residual, s));
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Halving puts the next iterate halfway back along the last step and keeps the
    /// halved step as the secant pair's; the initial guess has no step to halve.
    #[test]
    fn halving_the_last_step_goes_halfway_back() {
        let before = DVector::from_vec(vec![1.0, -2.0, 0.5]);
        let step = DVector::from_vec(vec![0.4, 0.8, -1.2]);
        let residual = DVector::from_vec(vec![3.0, 1.0, 2.0]);
        let mut progress = ConstraintProgress {
            unknowns: &before + &step,
            last: Some((residual.clone(), step.clone())),
            ..ConstraintProgress::default()
        };
        assert!(progress.halve_last_step());
        assert_eq!(progress.unknowns, &before + &step * 0.5);
        let (kept_residual, kept_step) = progress.last.clone().expect("pair");
        assert_eq!((kept_residual, kept_step), (residual, step * 0.5));
        let mut first = ConstraintProgress::default();
        assert!(!first.halve_last_step());
    }
}
