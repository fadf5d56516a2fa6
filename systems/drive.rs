//! The `Drive` stage: the muscles as a preferred curvature (MODEL.md section 2, "Gait").
//! Link j carries the moment -K_b kappa(s_j, t) z at its midpoint s_j = (j + 1/2) dL, and
//! its jump gives tau^D_n = K_b (kappa_{n-1} - kappa_n) z, evaluated at the current time
//! (explicit in the paper's scheme).

use crate::Vec3;
use crate::components::{Beads, BendingModulus, Gait, LinkLength, Torque};
use crate::resources::SimClock;
use crate::systems::elastic::apply_link_moment;
use bevy_ecs::prelude::*;

/// Add tau^D to every bead's `Torque`.
pub fn drive_torques(
    clock: Res<SimClock>,
    worms: Query<(&Beads, &BendingModulus, &LinkLength, &Gait)>,
    mut torques: Query<&mut Torque>,
) {
    for (beads, bending, link, gait) in &worms {
        let length = beads.0.len() as f64 * link.0;
        for (j, pair) in beads.0.windows(2).enumerate() {
            let s_j = (j as f64 + 0.5) * link.0;
            let kappa = gait.curvature(s_j, clock.time, length);
            if kappa != 0.0 {
                let moment = -bending.0 * kappa * Vec3::z();
                apply_link_moment(&mut torques, pair[0], pair[1], moment);
            }
        }
    }
}
