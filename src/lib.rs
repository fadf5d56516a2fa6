//! wormsim: undulatory swimmers at low Reynolds number. Worms are chains of beads with
//! bending elasticity and a travelling wave of preferred curvature, held inextensible by
//! Lagrange multipliers, moving through a viscous fluid among fixed pillars. The physics
//! contract is MODEL.md; this crate is the engine (ECS world, schedule, scene loading,
//! output) and `systems/` holds the physics stages.

pub mod arrays;
pub mod checkpoint;
pub mod components;
pub mod engine;
pub mod health;
pub mod memory;
pub mod mobility;
pub mod output;
pub mod resources;
pub mod run;
pub mod scene;
pub mod schedule;
pub mod signals;
pub mod snapshot;
#[path = "../systems/mod.rs"]
pub mod systems;
pub mod validate;

/// Every vector in the engine: 3-D, f64.
pub type Vec3 = nalgebra::Vector3<f64>;

pub use engine::Simulation;
pub use schedule::StepSet;
