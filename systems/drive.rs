//! The `Drive` stage: the muscles as a preferred curvature (MODEL.md section 2, "Gait").
//! Link j carries the moment -K_b kappa(s_j, t) z at its midpoint s_j = (j + 1/2) dL, and
//! its jump gives tau^D_n = K_b (kappa_{n-1} - kappa_n) z, at the load time (t^n for the
//! explicit schemes, t^{n+1} under `Bdf2`) with each worm's gait as `Prepare` gathered it.

use crate::Vec3;
use crate::arrays::{SolverArrays, WormLayout};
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

/// The `Drive` system: tau^D at the load time into the applied torques.
pub fn drive_torques(mut arrays: ResMut<SolverArrays>) {
    let load = arrays.load_point();
    for worm in load.worms {
        add_drive_torques(worm, load.time, load.torques);
    }
}
