//! The schedules of one time step (DESIGN.md, "One time step as a schedule"). The outer
//! [`StepSchedule`] runs the chained [`StepSet`]s in order:
//! `Prepare -> Elastic -> Drive -> Barrier -> External -> Constraint -> Commit -> Output`.
//! Inside `Constraint`, the nonlinear solve runs the [`ConstraintIteration`] schedule once
//! per Broyden iteration, its [`IterationSet`]s chained as
//! `ApplyMultipliers -> Hydrodynamics -> Advance -> Residual` (the implicit scheme's
//! iterate is itself the tentative configuration, so it has no `Advance` system).
//! Both use the single-threaded executor with ambiguity detection set to error:
//! parallelism lives inside the heavy systems, so results never depend on scheduling.

use crate::Vec3;
use crate::components::{Force, Torque};
use crate::health;
use crate::output;
use crate::resources::{explicit_scheme, implicit_scheme, no_failure, whole_step_completed};
use crate::systems::{barrier, drive, elastic, hydro, implicit, solve, spheres};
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
pub fn clear_loads(mut loads: Query<(&mut Force, &mut Torque)>) {
    for (mut force, mut torque) in &mut loads {
        force.0 = Vec3::zeros();
        torque.0 = Vec3::zeros();
    }
}

/// The outer schedule with the engine's own systems. The explicit schemes evaluate the
/// bending and drive torques once per step in `Elastic` and `Drive`; the implicit one
/// evaluates them at every iterate inside the constraint iteration instead.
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
    schedule.configure_sets(StepSet::Output.run_if(whole_step_completed));
    schedule.add_systems((
        (
            (clear_loads, spheres::add_constant_loads).chain(),
            solve::gather_configuration,
        )
            .in_set(StepSet::Prepare),
        elastic::elastic_torques
            .run_if(explicit_scheme)
            .in_set(StepSet::Elastic),
        drive::drive_torques
            .run_if(explicit_scheme)
            .in_set(StepSet::Drive),
        barrier::barrier_forces
            .run_if(explicit_scheme)
            .in_set(StepSet::Barrier),
        (
            solve::gather_external_loads,
            solve::initial_multipliers,
            (
                solve::start_explicit_solve.run_if(explicit_scheme),
                implicit::start_implicit_solve.run_if(implicit_scheme),
            )
                .chain(),
            solve::solve_constraints.run_if(no_failure),
            health::check_converged_iterate.run_if(no_failure),
        )
            .chain()
            .in_set(StepSet::Constraint),
        (solve::commit_step, hydro::pillars::commit_holding)
            .chain()
            .in_set(StepSet::Commit),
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
        (
            solve::apply_explicit_loads.run_if(explicit_scheme),
            implicit::apply_implicit_loads.run_if(implicit_scheme),
        )
            .chain()
            .in_set(IterationSet::ApplyMultipliers),
        hydro::stage::mobility_solve.in_set(IterationSet::Hydrodynamics),
        solve::advance_explicit
            .run_if(explicit_scheme)
            .in_set(IterationSet::Advance),
        (
            solve::explicit_residual_and_update.run_if(explicit_scheme),
            implicit::implicit_residual_and_update.run_if(implicit_scheme),
        )
            .chain()
            .in_set(IterationSet::Residual),
    ));
    schedule
}
