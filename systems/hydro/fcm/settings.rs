//! The user-facing knobs of the FCM backend (`FcmSettings`, the scene's
//! `Hydrodynamics::Fcm(...)`) and the errors its construction reports, each naming the
//! offending value.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Numerical settings of the FCM solver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FcmSettings {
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
    /// the solve without stresslets). Default: 1e-6.
    pub stresslet_tolerance: f64,
    /// Most conjugate-gradient iterations (each one Stokes solve) per mobility solve.
    /// Default: 100.
    pub stresslet_max_iterations: usize,
}

impl Default for FcmSettings {
    fn default() -> Self {
        Self {
            grid_spacing_factor: 2.0 / 3.0,
            cells: None,
            gaussian_tolerance: 1e-7,
            fourier_spreading: true,
            stresslets: false,
            stresslet_tolerance: 1e-6,
            stresslet_max_iterations: 100,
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
}

impl FcmSettings {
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
        let s = self.stresslet_tolerance;
        if !(s.is_finite() && s > 0.0) {
            return Err(FcmError::StressletTolerance(s));
        }
        if self.stresslet_max_iterations == 0 {
            return Err(FcmError::StressletMaxIterations(0));
        }
        Ok(())
    }
}
