//! The schedules of one time step (DESIGN.md, "One time step as a schedule"). The outer
//! [`StepSchedule`] runs the chained [`StepSet`]s in order:
//! `Prepare -> Elastic -> Drive -> Barrier -> External -> Constraint -> Commit -> Output`.
//! Inside `Constraint`, the nonlinear solve runs the [`ConstraintIteration`] schedule once
//! per Broyden iteration, its [`IterationSet`]s chained as
//! `ApplyMultipliers -> Hydrodynamics -> Advance -> Residual`.
//! Both use the single-threaded executor with ambiguity detection set to error:
//! parallelism lives inside the heavy systems, so results never depend on scheduling.

use crate::output;
use crate::resources::{no_failure, start_step_timer};
use crate::systems::{barrier, drive, elastic, hydro, solve};
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{LogLevel, ScheduleBuildSettings, ScheduleLabel, SingleThreadedExecutor};

/// The outer schedule: one accepted time step.
#[derive(ScheduleLabel, Debug, Clone, PartialEq, Eq, Hash)]
pub struct StepSchedule;

/// The inner schedule: one iteration of the constraint solve.
#[derive(ScheduleLabel, Debug, Clone, PartialEq, Eq, Hash)]
pub struct ConstraintIteration;

/// The stages of a time step, in order. Add a force or torque of your own to
/// `External` (or beside the built-in one in `Elastic`, `Drive` or `Barrier`), a
/// diagnostic to `Output`.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StepSet {
    /// Clear the per-step accumulators (`Force`, `Torque`).
    Prepare,
    /// Bending torques.
    Elastic,
    /// Muscle (preferred-curvature) torques.
    Drive,
    /// Steric barrier forces.
    Barrier,
    /// User forces and torques (empty unless an extension adds to it).
    External,
    /// Gather, start the multipliers, solve the constraints.
    Constraint,
    /// Accept the step and scatter it back.
    Commit,
    /// Write frames and diagnostics.
    Output,
}

/// The stages of one constraint iteration, in order.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum IterationSet {
    /// Total loads from the current multipliers.
    ApplyMultipliers,
    /// One mobility solve.
    Hydrodynamics,
    /// Tentative kinematics.
    Advance,
    /// Residuals and the Broyden update.
    Residual,
}

fn settings() -> ScheduleBuildSettings {
    ScheduleBuildSettings {
        ambiguity_detection: LogLevel::Error,
        ..Default::default()
    }
}

/// Zero every bead's `Force` and `Torque`.
pub fn clear_loads(
    mut loads: Query<(
        &mut crate::components::Force,
        &mut crate::components::Torque,
    )>,
) {
    for (mut force, mut torque) in &mut loads {
        force.0 = crate::Vec3::zeros();
        torque.0 = crate::Vec3::zeros();
    }
}

/// The outer schedule with the engine's own systems.
pub fn step_schedule() -> Schedule {
    let mut schedule = Schedule::new(StepSchedule);
    schedule.set_executor(SingleThreadedExecutor::new());
    schedule.set_build_settings(settings());
    schedule.configure_sets(
        (
            StepSet::Prepare,
            StepSet::Elastic,
            StepSet::Drive,
            StepSet::Barrier,
            StepSet::External,
            StepSet::Constraint,
            StepSet::Commit,
            StepSet::Output,
        )
            .chain(),
    );
    schedule.configure_sets((StepSet::Commit, StepSet::Output).run_if(no_failure));
    schedule.add_systems((
        (start_step_timer, clear_loads).in_set(StepSet::Prepare),
        elastic::elastic_torques.in_set(StepSet::Elastic),
        drive::drive_torques.in_set(StepSet::Drive),
        barrier::barrier_forces.in_set(StepSet::Barrier),
        (
            solve::gather_step,
            solve::initial_multipliers,
            solve::start_broyden,
            solve::solve_constraints.run_if(no_failure),
        )
            .chain()
            .in_set(StepSet::Constraint),
        solve::commit_step.in_set(StepSet::Commit),
        output::write_output.in_set(StepSet::Output),
    ));
    schedule
}

/// The inner schedule with the engine's own systems.
pub fn iteration_schedule() -> Schedule {
    let mut schedule = Schedule::new(ConstraintIteration);
    schedule.set_executor(SingleThreadedExecutor::new());
    schedule.set_build_settings(settings());
    schedule.configure_sets(
        (
            IterationSet::ApplyMultipliers,
            IterationSet::Hydrodynamics,
            IterationSet::Advance,
            IterationSet::Residual,
        )
            .chain(),
    );
    schedule.configure_sets((IterationSet::Advance, IterationSet::Residual).run_if(no_failure));
    schedule.add_systems((
        solve::apply_constraint_loads.in_set(IterationSet::ApplyMultipliers),
        hydro::stage::mobility_solve.in_set(IterationSet::Hydrodynamics),
        solve::advance_trial.in_set(IterationSet::Advance),
        solve::residual_and_update.in_set(IterationSet::Residual),
    ));
    schedule
}
