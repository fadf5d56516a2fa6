//! Extending wormsim with a system of your own, without touching the engine: a constant
//! pull on each worm's head bead, added as a component on the worm and a system in the
//! `External` stage. Run it with
//!
//!     cargo run --release --example head_pull -- scenes/free_swimmer.ron
//!
//! and it prints how far each worm's centre of mass moved.

use bevy_ecs::prelude::*;
use std::path::Path;
use wormsim::arrays::SolverArrays;
use wormsim::components::{Beads, ParticleIndex, WormIndex};
use wormsim::{Simulation, StepSystems, Vec3};

/// A constant force on the worm's head bead (bead 0).
#[derive(Component, Debug, Clone, Copy)]
pub struct HeadPull(pub Vec3);

/// The `External` stage system: add each worm's `HeadPull` to its head bead's applied
/// force (the bead's `ParticleIndex` is its place in the solver's arrays).
pub fn pull_heads(
    worms: Query<(&HeadPull, &Beads)>,
    beads: Query<&ParticleIndex>,
    mut arrays: ResMut<SolverArrays>,
) {
    let load = arrays.load_point();
    for (pull, worm_beads) in &worms {
        if let Some(head) = worm_beads.0.first().and_then(|&head| beads.get(head).ok()) {
            load.forces[head.0] += pull.0;
        }
    }
}

/// Give every worm of `simulation` a head pull `force` and schedule the system.
pub fn add_head_pull(
    simulation: &mut Simulation,
    force: Vec3,
) -> Result<(), wormsim::engine::BuildError> {
    let world = simulation.world_mut();
    let mut worms = world.query_filtered::<Entity, With<WormIndex>>();
    let entities: Vec<Entity> = worms.iter(world).collect();
    for entity in entities {
        world.entity_mut(entity).insert(HeadPull(force));
    }
    simulation.add_systems(StepSystems::External, pull_heads)?;
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "scenes/free_swimmer.ron".into());
    let scene = wormsim::scene::load(Path::new(&path))?;
    let mut simulation = Simulation::new(&scene)?;
    add_head_pull(&mut simulation, Vec3::new(100.0, 0.0, 0.0))?;
    let start = simulation.worm_positions();
    for _ in 0..scene.steps {
        simulation.step()?;
    }
    for (w, (before, after)) in start.iter().zip(simulation.worm_positions()).enumerate() {
        let n = before.len() as f64;
        let moved = (after.iter().sum::<Vec3>() - before.iter().sum::<Vec3>()) / n;
        println!("worm {w}: centre of mass moved by {:?}", moved.as_slice());
    }
    Ok(())
}
