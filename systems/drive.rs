//! The `Drive` stage: the muscles as a preferred curvature (MODEL.md section 2, "Gait").
//! Link j carries the moment -K_b kappa(s_j, t) z at its midpoint s_j = (j + 1/2) dL, and
//! its jump gives tau^D_n = K_b (kappa_{n-1} - kappa_n) z.

use crate::Vec3;
use crate::arrays::{SolverArrays, WormLayout};
use crate::resources::SimClock;
use crate::systems::elastic::apply_link_moment;
use bevy_ecs::prelude::*;

/// Add tau^D of one worm at time `time` to `torques` (particle-indexed).
pub fn add_drive_torques(worm: &WormLayout, time: f64, torques: &mut [Vec3]) {
    let length = worm.length();
    for (j, n) in (worm.beads.start..worm.beads.end.saturating_sub(1)).enumerate() {
        let s_j = (j as f64 + 0.5) * worm.link_length;
        let kappa = worm.gait.curvature(s_j, time, length);
        if kappa != 0.0 {
            apply_link_moment(torques, n, -worm.bending_modulus * kappa * Vec3::z());
        }
    }
}

/// The explicit schemes' `Drive` system: tau^D at the current time t^n.
pub fn drive_torques(clock: Res<SimClock>, mut arrays: ResMut<SolverArrays>) {
    let SolverArrays {
        worms,
        internal_torques,
        ..
    } = &mut *arrays;
    for worm in worms.iter() {
        add_drive_torques(worm, clock.time, internal_torques);
    }
}
