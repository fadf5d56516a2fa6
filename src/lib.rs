//! wormsim: undulatory swimmers at low Reynolds number. Worms are chains of beads with
//! bending elasticity and a travelling wave of preferred curvature, held inextensible by
//! Lagrange multipliers, moving through a viscous fluid among fixed pillars. The physics
//! contract is MODEL.md; this crate is the engine (ECS world, schedule, scene loading,
//! output) and `systems/` holds the physics stages.

pub mod mobility;
#[path = "../systems/mod.rs"]
pub mod systems;
pub mod validate;

/// Every vector in the engine: 3-D, f64.
pub type Vec3 = nalgebra::Vector3<f64>;
