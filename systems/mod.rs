//! The physics stages of one time step, one module each (MODEL.md sections 2-4):
//! elastic moments and drive, steric barrier, inextensibility constraints, the
//! hydrodynamics backends and the time integrator.

pub mod hydro;
