//! The ECS resources: the clock, the fluid and box, the solver settings (with the scene
//! types they hold), the hydrodynamics backend and the worker pool its solves run in,
//! per-step diagnostics, the run's failure slot and the constraint iteration's schedule
//! label. Everything a
//! system needs that is not attached to a bead, worm or pillar lives here.

use crate::mobility::Mobility;
pub use crate::scene::schema::{InitialJacobianSpec, SchemeSpec};
use crate::threads::WorkerPool;
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::ScheduleLabel;
use std::time::{Duration, Instant};

/// The label of the inner schedule, one iteration of the constraint solve (built in
/// `schedule`, run by the `Constraint` stage until the iterate is accepted).
#[derive(ScheduleLabel, Debug, Clone, PartialEq, Eq, Hash)]
pub struct ConstraintIteration;

/// Simulated time. A step that does not converge is retried as `substeps` substeps of
/// dt / substeps; `step` counts whole steps, so frames and time stay on the dt grid.
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub struct SimClock {
    /// Time t of the current (last accepted) configuration.
    pub time: f64,
    /// Time step dt.
    pub dt: f64,
    /// Number of accepted steps so far.
    pub step: u64,
    /// Substeps the current step is divided into (1 unless it is being retried).
    pub substeps: u32,
    /// Substeps of the current step already accepted.
    pub substep: u32,
}

impl SimClock {
    /// A clock at t = 0.
    pub fn new(dt: f64) -> Self {
        Self {
            time: 0.0,
            dt,
            step: 0,
            substeps: 1,
            substep: 0,
        }
    }

    /// The step the integrator takes now: dt / substeps.
    pub fn step_dt(&self) -> f64 {
        self.dt / self.substeps as f64
    }
}

/// The fluid.
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub struct Fluid {
    /// Dynamic viscosity eta.
    pub viscosity: f64,
}

/// Whether motion is kept in planes z = const (`Scene::planar_motion`).
#[derive(Resource, Debug, Clone, Copy, PartialEq, Default)]
pub struct PlanarMotion(pub bool);

/// The triply periodic box, if any (edges along x, y, z).
#[derive(Resource, Debug, Clone, Copy, PartialEq, Default)]
pub struct PeriodicBox(pub Option<[f64; 3]>);

/// Settings of the constraint solve and the integrator.
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub struct SolverConfig {
    /// Accept when every |g_j| < tolerance * dL.
    pub tolerance: f64,
    /// Implicit scheme: bound on the scaled kinematic residuals.
    pub kinematic_tolerance: f64,
    /// Broyden iterations allowed per step.
    pub max_iterations: usize,
    /// Times a step may be halved before the run fails.
    pub max_halvings: u32,
    /// The time integrator.
    pub scheme: SchemeSpec,
    /// Broyden's initial Jacobian.
    pub initial_jacobian: InitialJacobianSpec,
    /// Extrapolate the multipliers from the last three steps (seed eq. 14).
    pub extrapolate: bool,
    /// Implicit scheme: steps an inverted initial Jacobian may be reused for.
    pub jacobian_reuse_steps: usize,
}

/// The hydrodynamics backend, owned once and reused by every solve.
#[derive(Resource)]
pub struct Hydrodynamics(pub Box<dyn Mobility>);

/// The simulation's worker pool, sized by its thread count: the backend's solves (the
/// `Hydrodynamics` stage, the flow sampling) run inside it, not on rayon's global pool.
#[derive(Resource, Debug, Clone)]
pub struct Workers(pub WorkerPool);

/// What the last accepted step cost and how well it converged, summed over its
/// substeps and over the attempts that failed and were retried (their work is real).
#[derive(Resource, Debug, Clone, PartialEq, Default)]
pub struct StepDiagnostics {
    /// Broyden iterations (residual evaluations after each initial guess).
    pub iterations: usize,
    /// Mobility solves (one per residual evaluation, the initial ones included).
    pub mobility_solves: usize,
    /// The largest scaled residual of every evaluation, in order (|g_j|/dL; for `Bdf2`
    /// also the position residuals over dL and the rotation residuals).
    pub residual_history: Vec<f64>,
    /// The largest accepted max_j |g_j| / dL.
    pub max_residual_over_dl: f64,
    /// Held pillars: max(|V_p|, |Omega_p| R_p) of the accepted solve over the fastest
    /// particle's speed (the largest over the step's substeps; 0 without pillars).
    pub pillar_slip: f64,
    /// `Bdf2`: the contact clusters whose Jacobian model was rebuilt at a later iterate
    /// of the step because they lagged far behind the rest (`implicit::LAGGING_FACTOR`).
    pub model_rebuilds: usize,
    /// Substeps the step finally took (1 unless it was retried in halves).
    pub substeps: u32,
    /// Viscous dissipation rate of the accepted iterate (of the last substep), the power
    /// the particles put into the fluid: D = sum_p F_p . V_p + T_p . Omega_p, which is
    /// >= 0 because the mobility is positive definite (MODEL.md section 5, efficiency).
    pub dissipation: f64,
    /// Inner iterations of the backend's own solves (FCM stresslet conjugate-gradient
    /// steps) over the step's mobility solves; 0 for direct backends.
    pub hydrodynamics_iterations: usize,
    /// Wall-clock time of the whole step.
    pub wall: Duration,
    /// When the step began.
    pub started: Option<Instant>,
}

impl StepDiagnostics {
    /// Fresh diagnostics for a step starting now.
    pub fn starting_now() -> Self {
        Self {
            substeps: 1,
            started: Some(Instant::now()),
            ..Default::default()
        }
    }
}

/// Whether the last commit completed a whole step (a run condition for `Output`).
pub fn whole_step_completed(clock: Res<SimClock>) -> bool {
    clock.substep == 0
}

/// Set by a stage that cannot go on; the step loop stops the run and reports it.
#[derive(Resource, Debug, Default)]
pub struct Failure(pub Option<crate::failure::StepFailure>);

/// Whether no stage has failed this step (a run condition for the later stages).
pub fn no_failure(failure: Res<Failure>) -> bool {
    failure.0.is_none()
}
