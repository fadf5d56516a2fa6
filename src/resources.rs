//! The ECS resources: the clock, the fluid and box, the solver settings, the
//! hydrodynamics backend, per-step diagnostics and the run's failure slot. Everything a
//! system needs that is not attached to a bead, worm or pillar lives here.

use crate::mobility::Mobility;
use crate::scene::schema::{InitialJacobianSpec, SchemeSpec};
use bevy_ecs::prelude::*;
use std::time::{Duration, Instant};

/// Simulated time.
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub struct SimClock {
    /// Time t of the current (last accepted) configuration.
    pub time: f64,
    /// Time step dt.
    pub dt: f64,
    /// Number of accepted steps so far.
    pub step: u64,
}

/// The fluid.
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub struct Fluid {
    /// Dynamic viscosity eta.
    pub viscosity: f64,
}

/// The triply periodic box, if any (edges along x, y, z).
#[derive(Resource, Debug, Clone, Copy, PartialEq, Default)]
pub struct PeriodicBox(pub Option<[f64; 3]>);

/// The barrier's range R_ref / (a_n + a_m).
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub struct BarrierRange(pub f64);

/// Settings of the constraint solve and the integrator.
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub struct SolverConfig {
    /// Accept when every |g_j| < tolerance * dL.
    pub tolerance: f64,
    /// Broyden iterations allowed per step.
    pub max_iterations: usize,
    /// The time integrator.
    pub scheme: SchemeSpec,
    /// Broyden's initial Jacobian.
    pub initial_jacobian: InitialJacobianSpec,
    /// Extrapolate the multipliers from the last three steps (seed eq. 14).
    pub extrapolate: bool,
}

/// The hydrodynamics backend, owned once and reused by every solve.
#[derive(Resource)]
pub struct Hydrodynamics(pub Box<dyn Mobility>);

/// What the last accepted step cost and how well it converged.
#[derive(Resource, Debug, Clone, Copy, PartialEq, Default)]
pub struct StepDiagnostics {
    /// Broyden iterations (residual evaluations after the initial guess).
    pub iterations: usize,
    /// Mobility solves (one per residual evaluation, the initial one included).
    pub mobility_solves: usize,
    /// max_j |g_j| / dL of the accepted configuration.
    pub max_residual_over_dl: f64,
    /// Wall-clock time of the whole step.
    pub wall: Duration,
    /// When the step in progress began.
    pub started: Option<Instant>,
}

/// `Prepare`: note when the step begins (its wall time is taken at `Commit`).
pub fn start_step_timer(mut diagnostics: ResMut<StepDiagnostics>) {
    diagnostics.started = Some(Instant::now());
}

/// Set by a stage that cannot go on; the step loop stops the run and reports it.
#[derive(Resource, Debug, Default)]
pub struct Failure(pub Option<crate::engine::StepFailure>);

/// Whether no stage has failed this step (a run condition for the later stages).
pub fn no_failure(failure: Res<Failure>) -> bool {
    failure.0.is_none()
}
