//! `LocalDrag`: every particle feels only its own Stokes drag, V = F / (6 pi eta a) and
//! Omega = T / (8 pi eta a^3), with no hydrodynamic interactions. It is the cheapest
//! backend, the physics of the constraint solver's initial Jacobian, and the control case
//! for Purcell's point that isotropic local drag cannot propel a swimmer.

use crate::mobility::{InitialJacobianSpec, Loads, Mobility, MobilityError, Motion, check_loads};
use std::f64::consts::PI;

/// Isotropic single-particle drag in a fluid of viscosity `viscosity`.
#[derive(Debug, Clone)]
pub struct LocalDrag {
    viscosity: f64,
}

impl LocalDrag {
    /// A local-drag backend for fluid viscosity eta.
    pub fn new(viscosity: f64) -> Self {
        Self { viscosity }
    }

    /// Translational self-mobility 1 / (6 pi eta a).
    pub fn translational(&self, radius: f64) -> f64 {
        1.0 / (6.0 * PI * self.viscosity * radius)
    }

    /// Rotational self-mobility 1 / (8 pi eta a^3).
    pub fn rotational(&self, radius: f64) -> f64 {
        1.0 / (8.0 * PI * self.viscosity * radius.powi(3))
    }
}

impl Mobility for LocalDrag {
    fn name(&self) -> &'static str {
        "LocalDrag"
    }

    fn default_jacobian_model(&self) -> InitialJacobianSpec {
        InitialJacobianSpec::LocalDrag
    }

    fn apply(&mut self, loads: &Loads<'_>, motion: &mut Motion) -> Result<(), MobilityError> {
        check_loads(loads)?;
        motion.reset(loads.len());
        for p in 0..loads.len() {
            let a = loads.radii[p];
            motion.velocities[p] = loads.forces[p] * self.translational(a);
            motion.angular_velocities[p] = loads.torques[p] * self.rotational(a);
        }
        Ok(())
    }
}
