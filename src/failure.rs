//! What stops a step: the failure a stage records in the run's `Failure` slot (a failed
//! mobility solve, a constraint solve that did not converge, a non-finite iterate, a
//! particle inside a pillar, a stresslet solve that missed its tolerance, an output
//! error) and the step error the step loop reports with when and where it happened.
//! The stages in `systems/` and the engine both depend on this module and on nothing
//! of each other for it.

use crate::mobility::MobilityError;
use thiserror::Error;

/// What stopped a step, as recorded by the stage that failed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum StepFailure {
    /// The mobility solve failed.
    #[error("stage Hydrodynamics: {0}")]
    Hydrodynamics(MobilityError),
    /// Broyden's method did not bring the constraints below tolerance.
    #[error(
        "stage Constraint: Broyden's method did not converge in {iterations} iterations \
         (max |g_j|/dL = {max_residual_over_dl:.3e}, largest kinematic residual = \
         {kinematic_residual:.3e}); the time step is probably too large"
    )]
    NotConverged {
        /// Iterations allowed.
        iterations: usize,
        /// The last residual.
        max_residual_over_dl: f64,
        /// The last iterate's largest kinematic residual (`Bdf2`: position residuals in
        /// units of dL, rotation residuals in radians; 0 for the explicit schemes).
        kinematic_residual: f64,
    },
    /// Writing the output failed.
    #[error("stage Output: {0}")]
    Output(String),
    /// The initial Jacobian of a worm was not positive definite.
    #[error("stage Constraint: the initial Jacobian of worm {worm} is not positive definite")]
    Jacobian {
        /// Worm index.
        worm: usize,
    },
    /// The converged iterate holds a non-finite bead position or tangent.
    #[error("stage Commit: the new {what} is not finite ({value})")]
    NonFinite {
        /// The bead, in particle order.
        particle: usize,
        /// "position" or "tangent".
        what: &'static str,
        /// The offending vector.
        value: String,
    },
    /// A bead's or sphere's centre came inside a pillar (or the pillar's inside the
    /// sphere): closer than `arrays::entry_distance`, max(a, R).
    #[error(
        "stage {stage}: a particle entered pillar {pillar} (centre distance {distance:.6} < \
         max(a, R) = {limit:.6}: its centre is inside the pillar)"
    )]
    PillarContact {
        /// The stage that found it.
        stage: &'static str,
        /// The bead, in particle order.
        particle: usize,
        /// The pillar's index.
        pillar: usize,
        /// Distance between the centres.
        distance: f64,
        /// max(a, R).
        limit: f64,
    },
}

/// A step failed: when, and why.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("step {step} (t = {time:.6}){location} failed: {failure}")]
pub struct StepError {
    /// The step being attempted (1-based count of steps after it).
    pub step: u64,
    /// Time at the start of the failed step.
    pub time: f64,
    /// What failed.
    pub failure: StepFailure,
    /// Where, as ", worm W bead B" when a particle is known (", worm W link J" for
    /// the worst constraint of a solve that did not converge).
    pub location: String,
}
