//! The physics stages of one time step, one module each (MODEL.md sections 2-4):
//! elastic moments and drive, steric barrier, inextensibility constraints and their
//! Broyden solve, the hydrodynamics backends, the time integrator and the passive
//! spheres' loads.

pub mod barrier;
pub mod broyden;
pub mod constraint;
pub mod drive;
pub mod elastic;
pub mod hydro;
pub mod implicit;
pub mod integrate;
pub mod solve;
pub mod spheres;
