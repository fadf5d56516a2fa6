//! wormsim: undulatory swimmers at low Reynolds number. Worms are chains of beads with
//! bending elasticity and a travelling wave of preferred curvature, held inextensible by
//! Lagrange multipliers, moving through a viscous fluid among fixed pillars. The physics
//! contract is MODEL.md; this crate is the engine (ECS world, schedule, scene loading,
//! output) and `systems/` holds the physics stages.
//!
//! Running a scene from the library:
//!
//! ```
//! use std::path::Path;
//! use wormsim::{Simulation, scene};
//!
//! let text = r#"Scene(
//!     worms: [(beads: 6, bending: WormNumber(20.0),
//!              gait: Wave((amplitude_times_length: 8.0, wavelengths_per_body: 0.75)))],
//!     hydrodynamics: Rpy,
//!     time: (step: StepsPerPeriod(300), duration: Periods(0.1)),
//! )"#;
//! let resolved = scene::resolve::resolve(&scene::parse(text, Path::new("<doc>"))?)?;
//! let mut simulation = Simulation::new(&resolved)?;
//! for _ in 0..resolved.steps {
//!     simulation.step()?;
//! }
//! assert_eq!(simulation.clock().step, 30);
//! assert!(simulation.diagnostics().max_residual_over_dl < 3.1e-4);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod analysis;
pub mod arrays;
pub mod boundary;
pub mod checkpoint;
pub mod components;
pub mod engine;
pub mod failure;
pub mod geometry;
pub mod health;
pub mod hydrodynamics;
pub mod memory;
pub mod mobility;
pub mod output;
pub mod print;
pub mod render;
pub mod resources;
pub mod run;
pub mod run_lock;
pub mod scene;
pub mod schedule;
pub mod signals;
pub mod slurm;
pub mod snapshot;
pub mod status;
pub mod sweep;
#[path = "../systems/mod.rs"]
pub mod systems;
pub mod threads;
pub mod validate;

/// Every vector in the engine: 3-D, f64.
pub type Vec3 = nalgebra::Vector3<f64>;

pub use engine::Simulation;
#[allow(deprecated)]
pub use schedule::StepSet;
pub use schedule::StepSystems;
