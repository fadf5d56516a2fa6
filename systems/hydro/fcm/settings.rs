//! The user-facing knobs of the FCM backend (`FcmSettings`, the scene's
//! `Hydrodynamics::Fcm(...)`): the method (the exact solve or the fast split of
//! docs/fcm.md section 7 with its accuracy target), grid, truncation and stresslet
//! iteration, and the errors its construction reports, each naming the offending value.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// How the FCM mobility is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum FcmMethod {
    /// Every particle spread with its own Gaussians on a grid that resolves sigma_X of
    /// the smallest one (`grid_spacing_factor`): the reference.
    #[default]
    Exact,
    /// The fast split (docs/fcm.md section 7): wide Gaussians on a coarse grid, the
    /// monopole's Laplacian correction, and closed-form corrections of every pair within
    /// a cutoff and of every self term; grid, widths, window and cutoff follow from
    /// `accuracy`.
    Fast,
}

/// Smallest and largest accepted `accuracy` of the fast method.
pub const ACCURACY_RANGE: [f64; 2] = [1e-10, 1e-2];

/// Numerical settings of the FCM solver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FcmSettings {
    /// `Exact` (default) or `Fast`.
    pub method: FcmMethod,
    /// Relative mobility error the fast method is sized for, in [1e-10, 1e-2]; it sets
    /// the grid, the Gaussian windows and the pair cutoff (docs/fcm.md section 7; the
    /// exact method ignores it). Default: 1e-5.
    pub accuracy: f64,
    /// Width Sigma of the fast method's wide Gaussian for the smallest particle; None
    /// picks the Sigma of the cheapest modelled solve (docs/fcm.md section 7), or with
    /// explicit `cells` the narrowest they resolve. Must be at least sigma_D of the
    /// smallest particle, and its smallest pair's cutoff at most the box's longest edge.
    /// Default: None.
    pub fast_sigma: Option<f64>,
    /// Largest grid spacing as a multiple of sigma_X of the smallest particle:
    /// dx <= factor * a_min / (6 sqrt(pi))^(1/3) on every axis (MODEL.md section 3).
    /// Default: 2/3.
    pub grid_spacing_factor: f64,
    /// Explicit cell counts (x, y, z) overriding the spacing rule; any positive sizes are
    /// accepted, FFT-friendly ones (2^i 3^j 5^k) are fastest. Default: None.
    pub cells: Option<[usize; 3]>,
    /// Relative level at which the Gaussian envelopes are truncated: a 1-D factor is kept
    /// while exp(-x^2 / (2 sigma^2)) is above it, in real and in Fourier space.
    /// Default: 1e-7.
    pub gaussian_tolerance: f64,
    /// Spread and read back particles whose envelopes cost fewer operations as Fourier
    /// factors (large radii, such as pillars) directly on the spectrum instead of on the
    /// grid. Turning it off changes the result only at the level of the truncation.
    /// Default: true.
    pub fourier_spreading: bool,
    /// Add the stresslet of every particle so that its Xi-weighted strain rate vanishes
    /// (rigid particles, MODEL.md section 3). Default: false.
    pub stresslets: bool,
    /// Relative residual at which the stresslet conjugate-gradient iteration stops: the
    /// preconditioned norm of the remaining Xi-weighted strain rate over the larger of its
    /// first value and the strain-rate scale of the motion (|V_p|/a_p and |Omega_p| of
    /// the solve without stresslets). None (default): tied to the constraint solve,
    /// [`STRESSLET_TOLERANCE_PER_KINEMATIC`] times the solver's `kinematic_tolerance`
    /// (1e-5 at its default 1e-7; docs/fcm.md section 4 says why that suffices).
    pub stresslet_tolerance: Option<f64>,
    /// Most conjugate-gradient iterations (each one Stokes solve) per mobility solve.
    /// Default: 100.
    pub stresslet_max_iterations: usize,
    /// Start the stresslet iteration from the stresslets of the previous solve (of the
    /// same particles): they are spread with the forces and torques in the first Stokes
    /// solve, so the warm start costs nothing, and consecutive solves of a constraint
    /// iteration or a step need fewer iterations. The result then depends on the previous
    /// solve at the level of `stresslet_tolerance` (the held-pillar iteration's slip
    /// tolerance follows it; restarts carry the warm start, so they stay bit-identical).
    /// Default: true.
    pub stresslet_warm_start: bool,
    /// Under `Bdf2`, let the early constraint iterates of a step stop the stresslet
    /// iteration at a looser tolerance tied to their own residual (systems/inexact.rs,
    /// docs/fcm.md section 2); the iterate that ends the step always meets
    /// `stresslet_tolerance`. Default: true.
    pub stresslet_inexact_early_iterates: bool,
    /// Under `Bdf2`, make the stresslets of the moving particles unknowns of the implicit
    /// step itself, with their Xi-weighted strain rates as residuals (systems/implicit.rs,
    /// docs/fcm.md section 2, "Stresslets in the step"), instead of solving for them by
    /// conjugate gradients inside each mobility solve: every constraint iterate then costs
    /// one Stokes solve, and the held pillars are made rigid inside it. The step ends
    /// when the strain residuals, like the kinematic ones, are below
    /// `kinematic_tolerance`. Needs the pillars held inside the solve (spread in Fourier
    /// space), else the step falls back to the iteration. Default: true.
    pub stresslets_in_step: bool,
}

/// The stresslet tolerance per unit of the constraint solve's kinematic tolerance, when
/// the scene leaves it to the solver: the motion's error is then far below what the
/// kinematic residuals resolve (docs/fcm.md section 4).
pub const STRESSLET_TOLERANCE_PER_KINEMATIC: f64 = 100.0;

/// The kinematic tolerance that a backend built outside a scene ties its stresslet
/// tolerance to (the solver's default).
const DEFAULT_KINEMATIC_TOLERANCE: f64 = 1e-7;

impl Default for FcmSettings {
    fn default() -> Self {
        Self {
            method: FcmMethod::Exact,
            accuracy: 1e-5,
            fast_sigma: None,
            grid_spacing_factor: 2.0 / 3.0,
            cells: None,
            gaussian_tolerance: 1e-7,
            fourier_spreading: true,
            stresslets: false,
            stresslet_tolerance: None,
            stresslet_max_iterations: 100,
            stresslet_warm_start: true,
            stresslet_inexact_early_iterates: true,
            stresslets_in_step: true,
        }
    }
}

/// Why an FCM backend could not be built.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum FcmError {
    #[error("FCM viscosity must be positive and finite, got {0}")]
    Viscosity(f64),
    #[error("FCM box edge {axis} must be positive and finite, got {length}")]
    BoxLength { axis: usize, length: f64 },
    #[error("FCM needs at least one particle radius to size its grid")]
    NoParticles,
    #[error("FCM particle {index} has radius {radius}; radii must be positive and finite")]
    Radius { index: usize, radius: f64 },
    #[error("FCM grid_spacing_factor must be positive and finite, got {0}")]
    GridSpacingFactor(f64),
    #[error("FCM cells must all be at least 2, got {0:?}")]
    Cells([usize; 3]),
    #[error("FCM gaussian_tolerance must lie in (0, 1), got {0}")]
    GaussianTolerance(f64),
    #[error("FCM stresslet_tolerance must be positive and finite, got {0}")]
    StressletTolerance(f64),
    #[error("FCM stresslet_max_iterations must be at least 1, got {0}")]
    StressletMaxIterations(usize),
    #[error("FCM accuracy must lie in [1e-10, 1e-2], got {0}")]
    Accuracy(f64),
    #[error("FCM fast_sigma must be positive and finite, got {0}")]
    FastSigma(f64),
    #[error(
        "FCM fast_sigma {sigma} is below sigma_D = {sigma_monopole} of the smallest radius \
         {radius}: the wide Gaussian cannot be narrower than the particle's own"
    )]
    FastSigmaBelowParticle {
        sigma: f64,
        radius: f64,
        sigma_monopole: f64,
    },
    #[error(
        "FCM fast pair cutoff {cutoff} (from fast_sigma {sigma} and accuracy {accuracy}) \
         exceeds the box's longest edge, {longest_edge}: give a smaller fast_sigma or leave \
         it out"
    )]
    FastCutoff {
        cutoff: f64,
        sigma: f64,
        accuracy: f64,
        longest_edge: f64,
    },
    #[error(
        "FCM method Fast has cells {cells:?}, but Sigma = {sigma} (the given fast_sigma, \
         or without one the widest whose pair cutoff stays within the box) needs a spacing \
         of at most {max_spacing} for accuracy {accuracy}: leave cells out or give more"
    )]
    FastUnresolved {
        cells: [usize; 3],
        sigma: f64,
        max_spacing: f64,
        accuracy: f64,
    },
}

impl FcmError {
    /// The `FcmSettings` field (or the scene quantity) the error is about.
    pub fn field(&self) -> &'static str {
        match self {
            Self::Viscosity(_) => "viscosity",
            Self::BoxLength { .. } => "periodic_box",
            Self::NoParticles | Self::Radius { .. } => "radii",
            Self::GridSpacingFactor(_) => "grid_spacing_factor",
            Self::Cells(_) | Self::FastUnresolved { .. } => "cells",
            Self::GaussianTolerance(_) => "gaussian_tolerance",
            Self::StressletTolerance(_) => "stresslet_tolerance",
            Self::StressletMaxIterations(_) => "stresslet_max_iterations",
            Self::Accuracy(_) => "accuracy",
            Self::FastSigma(_) | Self::FastSigmaBelowParticle { .. } | Self::FastCutoff { .. } => {
                "fast_sigma"
            }
        }
    }

    /// The offending value, as the scene would write it.
    pub fn value(&self) -> String {
        match self {
            Self::Viscosity(v)
            | Self::GridSpacingFactor(v)
            | Self::GaussianTolerance(v)
            | Self::StressletTolerance(v)
            | Self::Accuracy(v)
            | Self::FastSigma(v) => v.to_string(),
            Self::BoxLength { length, .. } => length.to_string(),
            Self::NoParticles => "[]".into(),
            Self::Radius { radius, .. } => radius.to_string(),
            Self::Cells(cells) | Self::FastUnresolved { cells, .. } => format!("{cells:?}"),
            Self::StressletMaxIterations(n) => n.to_string(),
            Self::FastSigmaBelowParticle { sigma, .. } | Self::FastCutoff { sigma, .. } => {
                sigma.to_string()
            }
        }
    }
}

impl FcmSettings {
    /// These settings with an unset stresslet tolerance tied to `kinematic_tolerance`.
    pub fn tied_to(&self, kinematic_tolerance: f64) -> Self {
        Self {
            stresslet_tolerance: Some(
                self.stresslet_tolerance
                    .unwrap_or(STRESSLET_TOLERANCE_PER_KINEMATIC * kinematic_tolerance),
            ),
            ..self.clone()
        }
    }

    /// The stresslet tolerance in force: the set one, or the one tied to the solver's
    /// default kinematic tolerance.
    pub fn effective_stresslet_tolerance(&self) -> f64 {
        self.stresslet_tolerance
            .unwrap_or(STRESSLET_TOLERANCE_PER_KINEMATIC * DEFAULT_KINEMATIC_TOLERANCE)
    }

    /// Check every field, returning the first offending value.
    pub fn validate(&self) -> Result<(), FcmError> {
        let f = self.grid_spacing_factor;
        if !(f.is_finite() && f > 0.0) {
            return Err(FcmError::GridSpacingFactor(f));
        }
        if let Some(cells) = self.cells
            && cells.iter().any(|&n| n < 2)
        {
            return Err(FcmError::Cells(cells));
        }
        let t = self.gaussian_tolerance;
        if !(t > 0.0 && t < 1.0) {
            return Err(FcmError::GaussianTolerance(t));
        }
        if let Some(s) = self.stresslet_tolerance
            && !(s.is_finite() && s > 0.0)
        {
            return Err(FcmError::StressletTolerance(s));
        }
        if self.stresslet_max_iterations == 0 {
            return Err(FcmError::StressletMaxIterations(0));
        }
        let e = self.accuracy;
        if !(ACCURACY_RANGE[0]..=ACCURACY_RANGE[1]).contains(&e) {
            return Err(FcmError::Accuracy(e));
        }
        if let Some(sigma) = self.fast_sigma
            && !(sigma.is_finite() && sigma > 0.0)
        {
            return Err(FcmError::FastSigma(sigma));
        }
        Ok(())
    }
}
