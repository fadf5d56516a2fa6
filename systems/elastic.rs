//! The `Elastic` stage: bending moments of every link and their torque jumps on the
//! beads (MODEL.md section 2, "Link moment", bending part; the seed's eq. 8).
//! M_j = K_b t_j x t_{j+1} / dL on link j, and tau^E_n = M_n - M_{n-1} with free ends.

use crate::components::{Beads, BendingModulus, LinkLength, Tangent, Torque};
use bevy_ecs::prelude::*;

/// Add tau^E to every bead's `Torque`.
pub fn elastic_torques(
    worms: Query<(&Beads, &BendingModulus, &LinkLength)>,
    tangents: Query<&Tangent>,
    mut torques: Query<&mut Torque>,
) {
    for (beads, bending, link) in &worms {
        for pair in beads.0.windows(2) {
            let (Ok(t_j), Ok(t_next)) = (tangents.get(pair[0]), tangents.get(pair[1])) else {
                continue;
            };
            let moment = bending.0 / link.0 * t_j.0.cross(&t_next.0);
            apply_link_moment(&mut torques, pair[0], pair[1], moment);
        }
    }
}

/// A link moment M_j acting on its two beads: +M_j on bead j, -M_j on bead j+1.
pub fn apply_link_moment(
    torques: &mut Query<&mut Torque>,
    bead: Entity,
    next: Entity,
    moment: crate::Vec3,
) {
    if let Ok(mut torque) = torques.get_mut(bead) {
        torque.0 += moment;
    }
    if let Ok(mut torque) = torques.get_mut(next) {
        torque.0 -= moment;
    }
}
