//! The hydrodynamics backends behind the [`crate::mobility::Mobility`] interface:
//! `local` (isotropic self-drag), `rpy` (free-space Rotne-Prager-Yamakawa) and `fcm`
//! (the force-coupling method in a triply periodic box, MODEL.md section 3), the held
//! pillars solved with any of them (`pillars`), and the `Hydrodynamics` stage that calls
//! whichever the scene chose.

pub mod fcm;
pub mod fcm_grand_pair;
pub mod fcm_unbounded;
pub mod local;
pub mod pillars;
pub mod rpy;
pub mod stage;
