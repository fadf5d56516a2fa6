//! The physics stages of one time step, one module each (MODEL.md sections 2-4), in the
//! order they run: gathering the components (`prepare`), the passive spheres' constant
//! loads, elastic moments and drive, steric barrier, the inextensibility constraints
//! and their Broyden solve (`solve`, with the schemes in `explicit` and `implicit`, when an
//! implicit iterate may end its step in `acceptance`, and
//! the implicit Jacobian model in `implicit_model`, with its held pillars' and rigid beads' parts in
//! `held_model` and `rigid_model`, the worms it models together in `clusters`, and the
//! inner-solve accuracy of its early iterates in `inexact`),
//! the hydrodynamics backends, the time integrator and `commit`.

pub mod acceptance;
pub mod barrier;
pub mod broyden;
pub mod clusters;
pub mod commit;
pub mod constraint;
pub mod drive;
pub mod elastic;
pub mod explicit;
pub mod held_model;
pub mod hydro;
pub mod implicit;
pub mod implicit_model;
pub mod inexact;
pub mod integrate;
pub mod prepare;
pub mod rigid_model;
pub mod solve;
pub mod spheres;
