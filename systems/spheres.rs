//! Passive spheres' own loads: each sphere's constant external force and torque (its
//! `ConstantLoad`, e.g. buoyancy-corrected gravity), added in `Prepare` once the loads
//! are cleared, so the user systems of the later stages add to them. The
//! spheres then move with whatever the hydrodynamics gives them, like beads without
//! constraints.

use crate::components::{ConstantLoad, Force, Torque};
use bevy_ecs::prelude::*;

/// Add every sphere's constant force and torque to its `Force` and `Torque`.
pub fn add_constant_loads(mut spheres: Query<(&ConstantLoad, &mut Force, &mut Torque)>) {
    for (load, mut force, mut torque) in &mut spheres {
        force.0 += load.force;
        torque.0 += load.torque;
    }
}
