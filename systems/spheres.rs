//! Passive spheres' own loads: each sphere's constant external force and torque (its
//! `ConstantLoad`, e.g. buoyancy-corrected gravity), added to the applied loads right
//! after they are cleared, before the load stages, so the user systems of `External`
//! add to them. The spheres then move with whatever the hydrodynamics gives them, like
//! beads without constraints.

use crate::arrays::SolverArrays;
use crate::components::{ConstantLoad, ParticleIndex};
use bevy_ecs::prelude::*;

/// Clear the applied loads and add every sphere's constant force and torque.
pub fn start_applied_loads(
    spheres: Query<(&ParticleIndex, &ConstantLoad)>,
    mut arrays: ResMut<SolverArrays>,
) {
    arrays.clear_applied_loads();
    for (index, load) in &spheres {
        arrays.applied_forces[index.0] += load.force;
        arrays.applied_torques[index.0] += load.torque;
    }
}
