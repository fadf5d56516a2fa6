//! The `Barrier` stage: steric repulsion (MODEL.md section 2, "Barrier", the seed's
//! eq. 19 with the sign that repels) between beads and pillars, between beads of
//! different worms and between non-adjacent beads of one worm. With a periodic box the
//! nearest image is used. F_ref is the bead's worm's; between two worms the larger of
//! the two, so that every pair force is equal and opposite.

use crate::Vec3;
use crate::components::{BarrierStrength, BeadOf, Fixed, Force, Position, Radius};
use crate::resources::{BarrierRange, PeriodicBox};
use crate::scene::resolve::separation;
use bevy_ecs::prelude::*;

/// The barrier force on particle n from particle m, for separation `r_nm = Y_n - Y_m`,
/// radii sum `contact = a_n + a_m`, range factor `range` (R_ref = range * contact) and
/// force scale `force_ref`. Zero beyond R_ref.
pub fn barrier_force(r_nm: Vec3, contact: f64, range: f64, force_ref: f64) -> Vec3 {
    let r_ref = range * contact;
    let r2 = r_nm.norm_squared();
    if r2 > r_ref * r_ref {
        return Vec3::zeros();
    }
    let ratio = (r_ref * r_ref - r2) / (r_ref * r_ref - contact * contact);
    force_ref / contact * ratio.powi(4) * r_nm
}

/// One particle as the barrier sees it.
struct Body {
    entity: Entity,
    position: Vec3,
    radius: f64,
    /// (worm entity, bead index, F_ref) for beads; `None` for pillars.
    bead: Option<(Entity, usize, f64)>,
}

/// Add F^B to every bead's `Force` (pillars' reactions are carried by their holding
/// forces, which the pillar stage accounts for).
pub fn barrier_forces(
    range: Res<BarrierRange>,
    periodic_box: Res<PeriodicBox>,
    beads: Query<(Entity, &Position, &Radius, &BeadOf)>,
    pillars: Query<(Entity, &Position, &Radius), With<Fixed>>,
    strengths: Query<&BarrierStrength>,
    mut forces: Query<&mut Force>,
) {
    let mut bodies: Vec<Body> = beads
        .iter()
        .map(|(entity, position, radius, of)| Body {
            entity,
            position: position.0,
            radius: radius.0,
            bead: Some((
                of.worm,
                of.index,
                strengths.get(of.worm).map(|s| s.0).unwrap_or(0.0),
            )),
        })
        .collect();
    bodies.extend(pillars.iter().map(|(entity, position, radius)| Body {
        entity,
        position: position.0,
        radius: radius.0,
        bead: None,
    }));
    for (n, body) in bodies.iter().enumerate() {
        let Some((worm, index, own_ref)) = body.bead else {
            continue;
        };
        let mut total = Vec3::zeros();
        for (m, other) in bodies.iter().enumerate() {
            if m == n {
                continue;
            }
            let force_ref = match other.bead {
                Some((other_worm, other_index, _)) if other_worm == worm => {
                    if other_index.abs_diff(index) <= 1 {
                        continue;
                    }
                    own_ref
                }
                Some((_, _, other_ref)) => own_ref.max(other_ref),
                None => own_ref,
            };
            let r_nm = separation(body.position, other.position, periodic_box.0);
            total += barrier_force(r_nm, body.radius + other.radius, range.0, force_ref);
        }
        if let Ok(mut force) = forces.get_mut(body.entity) {
            force.0 += total;
        }
    }
}
