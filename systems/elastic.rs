//! The `Elastic` stage: bending moments of every link and their torque jumps on the
//! beads (MODEL.md section 2, "Link moment", bending part; the seed's eq. 8).
//! M_j = K_b t_j x t_{j+1} / dL on link j, and tau^E_n = M_n - M_{n-1} with free ends,
//! evaluated at the load configuration (t^n for the explicit schemes, every iterate's
//! tangents under `Bdf2`).

use crate::Vec3;
use crate::arrays::{SolverArrays, WormLayout};
use bevy_ecs::prelude::*;

/// A link moment M_j acting on its two beads: +M_j on bead n = j, -M_j on bead j+1.
pub fn apply_link_moment(torques: &mut [Vec3], bead: usize, moment: Vec3) {
    torques[bead] += moment;
    torques[bead + 1] -= moment;
}

/// Add tau^E of one worm with tangents `tangents` (particle-indexed) to `torques`.
pub fn add_bending_torques(worm: &WormLayout, tangents: &[Vec3], torques: &mut [Vec3]) {
    let scale = worm.bending_modulus / worm.link_length;
    for n in worm.beads.start..worm.beads.end.saturating_sub(1) {
        apply_link_moment(torques, n, scale * tangents[n].cross(&tangents[n + 1]));
    }
}

/// The `Elastic` system: tau^E at the load configuration into the applied torques.
pub fn elastic_torques(mut arrays: ResMut<SolverArrays>) {
    let load = arrays.load_point();
    for worm in load.worms {
        add_bending_torques(worm, load.tangents, load.torques);
    }
}
