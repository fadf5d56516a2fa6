//! The schedules of one time step (DESIGN.md, "One time step as a schedule"), built for
//! the scene's scheme so that what is listed is what runs. The outer [`StepSchedule`]
//! runs the chained [`StepSystems`]; inside `Constraint`, the nonlinear solve runs the
//! [`ConstraintIteration`] schedule once per Broyden iteration, its
//! [`IterationSystems`] chained. The load stages (`Elastic`, `Drive`, `Barrier`,
//! `External`) sit where the scheme evaluates its loads:
//!
//! explicit schemes (`Euler`, `Ab2`), loads once per step at Y^n, t^n:
//!   1. Control  2. Prepare  3. Elastic  4. Drive  5. Barrier  6. External
//!   7. Constraint [Iterate -> ApplyMultipliers -> Hydrodynamics -> Advance -> Residual]
//!   8. Commit  9. Output
//!
//! `Bdf2`, loads at every iterate at Y^{n+1}, t^{n+1}:
//!   1. Control  2. Prepare
//!   3. Constraint [Iterate -> Elastic -> Drive -> Barrier -> External
//!      -> ApplyMultipliers -> Hydrodynamics -> Residual]
//!   4. Commit  5. Output
//!
//! Both use the single-threaded executor with ambiguity detection set to error:
//! parallelism lives inside the heavy systems, so results never depend on scheduling.

use crate::health;
use crate::output;
use crate::resources::{no_failure, whole_step_completed};
use crate::scene::schema::SchemeSpec;
use crate::systems::{
    barrier, commit, drive, elastic, explicit, hydro, implicit, prepare, solve, spheres,
};
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{LogLevel, ScheduleBuildSettings, ScheduleLabel, SingleThreadedExecutor};

/// The outer schedule: one accepted time step.
#[derive(ScheduleLabel, Debug, Clone, PartialEq, Eq, Hash)]
pub struct StepSchedule;

pub use crate::resources::ConstraintIteration;

/// The stages of a time step. Edit components between steps in `Control` (a gait, a
/// stiffness); add a force or torque of your own to `External` (or beside the built-in
/// one in `Elastic`, `Drive` or `Barrier`), reading the load configuration and adding to
/// the applied loads through `SolverArrays::load_point`; a diagnostic to `Output`.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StepSystems {
    /// User systems that change components before the step (empty by default).
    Control,
    /// Gather the components into the solver's arrays (and, for the explicit schemes,
    /// start the applied loads at the accepted configuration).
    Prepare,
    /// Bending torques tau^E.
    Elastic,
    /// Muscle (preferred-curvature) torques tau^D.
    Drive,
    /// Steric barrier forces F^B.
    Barrier,
    /// User forces and torques (empty unless an extension adds to it).
    External,
    /// Start the unknowns and solve the constraints.
    Constraint,
    /// Accept the step and scatter it back.
    Commit,
    /// Write frames and diagnostics.
    Output,
}

/// The former name of [`StepSystems`].
#[deprecated(note = "renamed to `StepSystems`, after Bevy's `*Systems` set naming")]
pub type StepSet = StepSystems;

/// The stages of one constraint iteration that are not load stages.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum IterationSystems {
    /// The iterate from the unknowns (and, for `Bdf2`, the applied loads started).
    Iterate,
    /// Total loads: applied plus the constraint loads of the iterate's multipliers.
    ApplyMultipliers,
    /// One mobility solve.
    Hydrodynamics,
    /// Tentative kinematics (explicit schemes; `Bdf2`'s iterate is the configuration).
    Advance,
    /// Residuals and the Broyden update.
    Residual,
}

impl StepSystems {
    /// Whether this is a load stage, evaluated wherever the scheme evaluates its loads.
    pub fn is_load_stage(self) -> bool {
        matches!(
            self,
            Self::Elastic | Self::Drive | Self::Barrier | Self::External
        )
    }
}

/// Which schedule holds the load stages under `scheme`.
pub fn load_stage_schedule(scheme: SchemeSpec) -> bevy_ecs::intern::Interned<dyn ScheduleLabel> {
    if scheme.is_implicit() {
        ConstraintIteration.intern()
    } else {
        StepSchedule.intern()
    }
}

fn settings() -> ScheduleBuildSettings {
    ScheduleBuildSettings {
        ambiguity_detection: LogLevel::Error,
        ..Default::default()
    }
}

/// The engine's own load stages, in the schedule that evaluates the loads.
fn add_load_systems(schedule: &mut Schedule) {
    schedule.add_systems((
        elastic::elastic_torques.in_set(StepSystems::Elastic),
        drive::drive_torques.in_set(StepSystems::Drive),
        barrier::barrier_forces.in_set(StepSystems::Barrier),
    ));
}

/// The outer schedule with the engine's own systems for `scheme`.
pub fn step_schedule(scheme: SchemeSpec) -> Schedule {
    let mut schedule = Schedule::new(StepSchedule);
    schedule.set_executor(SingleThreadedExecutor::new());
    schedule.set_build_settings(settings());
    let gather = (
        prepare::gather_configuration,
        prepare::gather_worm_parameters,
        barrier::gather_barrier_strengths,
    )
        .chain();
    let solve_step = (
        solve::solve_constraints.run_if(no_failure),
        health::check_converged_iterate.run_if(no_failure),
    );
    if scheme.is_implicit() {
        schedule.configure_sets(
            (
                StepSystems::Control,
                StepSystems::Prepare,
                StepSystems::Constraint,
                StepSystems::Commit,
                StepSystems::Output,
            )
                .chain(),
        );
        schedule.add_systems((
            gather.in_set(StepSystems::Prepare),
            (
                solve::initial_multipliers,
                implicit::start_implicit_solve,
                solve_step.chain(),
            )
                .chain()
                .in_set(StepSystems::Constraint),
        ));
    } else {
        schedule.configure_sets(
            (
                StepSystems::Control,
                StepSystems::Prepare,
                StepSystems::Elastic,
                StepSystems::Drive,
                StepSystems::Barrier,
                StepSystems::External,
                StepSystems::Constraint,
                StepSystems::Commit,
                StepSystems::Output,
            )
                .chain(),
        );
        schedule.add_systems((
            (
                gather,
                explicit::load_at_accepted_state,
                spheres::start_applied_loads,
            )
                .chain()
                .in_set(StepSystems::Prepare),
            (
                solve::initial_multipliers,
                explicit::start_explicit_solve,
                solve_step.chain(),
            )
                .chain()
                .in_set(StepSystems::Constraint),
        ));
        add_load_systems(&mut schedule);
    }
    schedule.configure_sets((StepSystems::Commit, StepSystems::Output).run_if(no_failure));
    schedule.configure_sets(StepSystems::Output.run_if(whole_step_completed));
    schedule.add_systems((
        (commit::commit_step, hydro::pillars::commit_holding)
            .chain()
            .in_set(StepSystems::Commit),
        output::write_output.in_set(StepSystems::Output),
    ));
    schedule
}

/// The inner schedule with the engine's own systems for `scheme`.
pub fn iteration_schedule(scheme: SchemeSpec) -> Schedule {
    let mut schedule = Schedule::new(ConstraintIteration);
    schedule.set_executor(SingleThreadedExecutor::new());
    schedule.set_build_settings(settings());
    schedule
        .configure_sets((IterationSystems::Advance, IterationSystems::Residual).run_if(no_failure));
    schedule.add_systems((
        solve::apply_multipliers.in_set(IterationSystems::ApplyMultipliers),
        hydro::stage::mobility_solve.in_set(IterationSystems::Hydrodynamics),
    ));
    if scheme.is_implicit() {
        schedule.configure_sets(
            (
                IterationSystems::Iterate,
                StepSystems::Elastic,
                StepSystems::Drive,
                StepSystems::Barrier,
                StepSystems::External,
                IterationSystems::ApplyMultipliers,
                IterationSystems::Hydrodynamics,
                IterationSystems::Residual,
            )
                .chain(),
        );
        schedule.add_systems((
            (implicit::unpack_iterate, spheres::start_applied_loads)
                .chain()
                .in_set(IterationSystems::Iterate),
            implicit::implicit_residual_and_update.in_set(IterationSystems::Residual),
        ));
        add_load_systems(&mut schedule);
    } else {
        schedule.configure_sets(
            (
                IterationSystems::Iterate,
                IterationSystems::ApplyMultipliers,
                IterationSystems::Hydrodynamics,
                IterationSystems::Advance,
                IterationSystems::Residual,
            )
                .chain(),
        );
        schedule.add_systems((
            explicit::unpack_multipliers.in_set(IterationSystems::Iterate),
            explicit::advance_explicit.in_set(IterationSystems::Advance),
            explicit::explicit_residual_and_update.in_set(IterationSystems::Residual),
        ));
    }
    schedule
}
