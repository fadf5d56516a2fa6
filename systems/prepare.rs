//! The `Prepare` stage: gather the components into the solver's arrays once per step.
//! Bead and sphere positions, tangents and radii go to the particle arrays; each worm's
//! `Gait`, `BendingModulus` and `LinkLength` go to its layout, so a user system that
//! edits them between steps (in `StepSystems::Control`) changes the physics from the
//! next step on.

use crate::arrays::SolverArrays;
use crate::components::{
    BendingModulus, Gait, LinkLength, ParticleIndex, Position, Radius, Tangent,
};
use bevy_ecs::prelude::*;

/// Copy the accepted configuration into the particle arrays.
pub fn gather_configuration(
    mut arrays: ResMut<SolverArrays>,
    beads: Query<(&ParticleIndex, &Position, &Tangent, &Radius)>,
) {
    for (index, position, tangent, radius) in &beads {
        let p = index.0;
        arrays.positions[p] = position.0;
        arrays.tangents[p] = tangent.0;
        arrays.radii[p] = radius.0;
    }
}

/// Copy each worm's gait, bending modulus K_b and link length dL into its layout.
pub fn gather_worm_parameters(
    mut arrays: ResMut<SolverArrays>,
    worms: Query<(&Gait, &BendingModulus, &LinkLength)>,
) {
    for layout in &mut arrays.worms {
        if let Ok((gait, modulus, link_length)) = worms.get(layout.entity) {
            layout.gait = *gait;
            layout.bending_modulus = modulus.0;
            layout.link_length = link_length.0;
        }
    }
}
